//! The calibration recovers the model's errors: exactly from a noise-free IMU, and within its
//! stated uncertainty from the chapter3 and adis16465 presets over many seeds.

use std::collections::BTreeMap;

use strapsim_calibrate::{Procedure, calibrate};
use strapsim_imu::ImuConfig;

fn procedure() -> Procedure {
    Procedure::new(vec![-20.0, 0.0, 20.0, 40.0], [10.0f64, 50.0, 100.0].map(f64::to_radians).to_vec(), 60.0)
}

#[test]
fn a_noise_free_imu_is_recovered_exactly_with_its_temperature_polynomials() {
    // Every deterministic term the calibration estimates, cubic in temperature, no noise.
    let mut cfg = ImuConfig::default();
    let t = &mut cfg.gyro.triad;
    t.bias = [1e-4, -2e-4, 3e-5];
    t.bias_run_to_run = [1e-4, 0.0, 2e-5];
    t.scale_factor = [0.0294, 0.0137, -0.0162];
    t.misalignment = [[0.0, 4e-5, -3e-4], [2.7e-4, 0.0, 1e-4], [-1.7e-4, 1.7e-4, 0.0]];
    t.bias_temp_poly = [[8.6e-5, 0.0, 0.0], [3.1e-4, 0.0, 0.0], [-3.05e-4, 8.7e-6, 0.0]];
    t.scale_factor_temp_poly =
        [[1.8e-3, 1.2e-5, 1.8e-7], [-1.4e-3, -9.5e-6, -1.4e-7], [1.1e-3, 7.1e-6, 1.1e-7]];
    cfg.gyro.g_sensitivity = [[6.4e-8, 2e-8, 0.0], [0.0, 9.5e-8, -1e-8], [3e-8, 0.0, 6.2e-8]];
    let a = &mut cfg.accel.triad;
    a.bias = [1.0e-2, 9.9e-3, -9.6e-3];
    a.bias_run_to_run = [1e-3, 1e-3, 0.0];
    a.scale_factor = [0.0021, 0.0008, -0.0002];
    a.misalignment = [[0.0, 3.3e-4, 3.3e-4], [-2.5e-4, 0.0, -2.5e-4], [2.8e-4, 2.8e-4, 0.0]];
    a.bias_temp_poly = [[-2.9e-4, -7.8e-6, 4.1e-7], [6.5e-4, 1.8e-5, 0.0], [-7.6e-3, -1.6e-5, 1.8e-6]];
    a.scale_factor_temp_poly =
        [[5.9e-4, 4.0e-6, 5.9e-8], [-4.7e-4, -3.2e-6, -4.7e-8], [3.6e-4, 2.4e-6, 3.5e-8]];
    let r = calibrate(&cfg, 11, &procedure()).unwrap();
    // The run-to-run draw is part of the unit's bias.
    assert_ne!(r.truth.gyro.bias, cfg.gyro.triad.bias);
    for c in r.checks() {
        assert!(
            (c.estimate.value - c.truth).abs() < 1e-9,
            "{} at {} °C: {} vs {}",
            c.name,
            c.temperature_c,
            c.estimate.value,
            c.truth
        );
    }
    let flat = |c: &strapsim_imu::Calibration| -> Vec<f64> {
        let mut v = Vec::new();
        for t in [&c.gyro, &c.accel] {
            v.extend(t.bias);
            v.extend(t.scale_factor);
            v.extend(t.bias_temp_poly.iter().flatten());
            v.extend(t.scale_factor_temp_poly.iter().flatten());
            v.extend(t.misalignment.iter().flatten());
        }
        v.extend(c.g_sensitivity.iter().flatten());
        v
    };
    for (k, (e, t)) in flat(&r.calibration).iter().zip(flat(&r.truth)).enumerate() {
        assert!((e - t).abs() < 1e-9, "number {k}: {e} vs {t}");
    }
    // The file reads back as the compensation of the unit.
    let back = strapsim_imu::Calibration::parse("cal.toml", &r.to_toml("imu \"a\\b\"\t.toml", 11)).unwrap();
    for (e, t) in flat(&back).iter().zip(flat(&r.calibration)) {
        assert!((e - t).abs() <= 1e-15 * t.abs(), "{e} vs {t}");
    }
}

#[test]
fn the_presets_are_recovered_within_the_stated_uncertainty_over_ten_seeds() {
    // Per preset and kind of quantity (gyro bias, accel misalignment, ...), over 10 seeds and
    // 4 temperatures: at least 95 % of the estimates within 3σ of the model's value, and the
    // rms of (estimate − true)/σ between 0.5 and 1.5 (the σ neither understated nor so
    // generous that the check says nothing).
    for preset in ["chapter3", "adis16465"] {
        let cfg = ImuConfig::preset(preset).unwrap();
        let mut by_kind: BTreeMap<String, (usize, usize, f64)> = BTreeMap::new();
        let results: Vec<_> = (1..=10u64).map(|seed| calibrate(&cfg, seed, &procedure()).unwrap()).collect();
        for r in &results {
            for c in r.checks() {
                assert!(
                    c.estimate.sigma > 0.0 && c.estimate.sigma.is_finite(),
                    "{preset} {}: {:?}",
                    c.name,
                    c.estimate
                );
                let kind = c.name.rsplit_once(' ').unwrap().0.to_owned();
                let e = by_kind.entry(kind).or_default();
                e.0 += 1;
                e.1 += usize::from(c.z().abs() <= 3.0);
                e.2 += c.z() * c.z();
            }
        }
        assert_eq!(by_kind.len(), 7, "{by_kind:?}");
        // The temperature polynomials and the combined misalignment: within 3σ as well.
        let (mut n, mut within) = (0, 0);
        for r in &results {
            let (e, s, t) = (&r.calibration, &r.sigma, &r.truth);
            for (e, s, t) in [(&e.gyro, &s.gyro, &t.gyro), (&e.accel, &s.accel, &t.accel)] {
                let values = |c: &strapsim_imu::TriadCalibration| -> Vec<f64> {
                    let mut v = Vec::new();
                    v.extend(c.bias);
                    v.extend(c.scale_factor);
                    v.extend(c.bias_temp_poly.iter().flatten());
                    v.extend(c.scale_factor_temp_poly.iter().flatten());
                    v.extend(
                        (0..3)
                            .flat_map(|i| (0..3).filter(move |&j| j != i).map(move |j| c.misalignment[i][j])),
                    );
                    v
                };
                for ((e, s), t) in values(e).iter().zip(values(s)).zip(values(t)) {
                    n += 1;
                    within += usize::from((e - t).abs() <= 3.0 * s);
                }
            }
        }
        assert!(within as f64 >= 0.95 * n as f64, "{preset} polynomials: only {within} of {n} within 3σ");
        for (kind, (n, within, z2)) in by_kind {
            let rms = (z2 / n as f64).sqrt();
            assert!(within as f64 >= 0.95 * n as f64, "{preset} {kind}: only {within} of {n} within 3σ");
            assert!((0.5..=1.5).contains(&rms), "{preset} {kind}: rms z {rms:.2}");
        }
    }
}

#[test]
fn bad_procedures_are_errors_that_say_what_to_change() {
    let cfg = ImuConfig::preset("adis16465").unwrap();
    let mut p = procedure();
    p.rates_rad_s = vec![150f64.to_radians()];
    let e = calibrate(&cfg, 1, &p).unwrap_err().to_string();
    assert!(e.contains("150 deg/s would clip: the gyro range is ±125 deg/s"), "{e}");
    let mut p = procedure();
    p.poly_order = 4;
    let e = calibrate(&cfg, 1, &p).unwrap_err().to_string();
    assert!(e.starts_with("polynomial order: expected 0..=3"), "{e}");
    let mut p = procedure();
    p.temperatures_c = vec![20.0, 20.0];
    p.poly_order = 1;
    let e = calibrate(&cfg, 1, &p).unwrap_err().to_string();
    assert!(e.contains("20 °C is given twice"), "{e}");
    let mut p = procedure();
    p.hold_s = 0.01;
    let e = calibrate(&cfg, 1, &p).unwrap_err().to_string();
    assert!(e.contains("less than two samples per position"), "{e}");
}

#[test]
fn a_noise_free_adis16465_compensated_is_the_ideal_imu() {
    // The adis16465's deterministic part is its skew-symmetric misalignment (a small rotation
    // of both triads) and nothing else: with its noise terms zeroed, calibration then
    // compensation must give the ideal IMU back, in every attitude and at any rate.
    use strapsim_imu::{Compensation, ImuErrorModel};
    use strapsim_protocol::{ImuSample, SampleHeader};
    let mut cfg = ImuConfig::preset("adis16465").unwrap();
    for t in [&mut cfg.gyro.triad, &mut cfg.accel.triad] {
        t.white_noise = [0.0; 3];
        t.bias_instability = [0.0; 3];
        t.rate_random_walk = [0.0; 3];
        assert!(t.misalignment[0][1] != 0.0 && t.misalignment[0][1] == -t.misalignment[1][0]);
    }
    let r = calibrate(&cfg, 2026, &procedure()).unwrap();
    for (e, t) in [(&r.calibration.gyro, &r.truth.gyro), (&r.calibration.accel, &r.truth.accel)] {
        for i in 0..3 {
            for j in 0..3 {
                assert!((e.misalignment[i][j] - t.misalignment[i][j]).abs() < 1e-12, "{i}{j}");
            }
            assert!(e.bias[i].abs() < 1e-12 && e.scale_factor[i].abs() < 1e-12, "{e:?}");
        }
    }
    let mut model = ImuErrorModel::new(&cfg, 2026, 100.0).unwrap();
    let mut comp = Compensation::new(r.calibration);
    let mut worst = (0.0f64, 0.0f64);
    for k in 0..200u64 {
        let a = k as f64 * 0.37;
        let ideal = ImuSample {
            header: SampleHeader::new(k, (k as i64 + 1) * 10_000_000),
            gyro_rad_s: [1.5 * a.sin(), -0.7 * a.cos(), 0.2 * (2.0 * a).sin()],
            accel_m_s2: [3.0 * a.cos(), 2.0 * a.sin(), -9.8 + (3.0 * a).cos()],
            temperature_c: 25.0,
        };
        let raw = model.step(&ideal, 25.0);
        let back = comp.apply(&raw).unwrap();
        for i in 0..3 {
            worst.0 = worst.0.max((raw.gyro_rad_s[i] - ideal.gyro_rad_s[i]).abs());
            worst.1 = worst.1.max((back.gyro_rad_s[i] - ideal.gyro_rad_s[i]).abs());
            worst.1 = worst.1.max((back.accel_m_s2[i] - ideal.accel_m_s2[i]).abs());
        }
    }
    assert!(worst.0 > 1e-4, "the raw gyro is misaligned: {}", worst.0);
    assert!(worst.1 < 1e-12, "compensated: {}", worst.1);
}

#[test]
fn on_the_adis16465_the_insignificant_terms_are_dropped_and_the_misalignment_kept() {
    // The adis16465 has no constant bias, scale factor or g-sensitivity: their estimates are the
    // session's in-run noise, below 3σ, and are written as 0; its 0.0167° misalignment is
    // hundreds of σ and is kept.
    let cfg = ImuConfig::preset("adis16465").unwrap();
    for seed in [1u64, 2, 3, 2026] {
        let r = calibrate(&cfg, seed, &procedure()).unwrap();
        assert_eq!(r.procedure.min_significance, 3.0);
        for (c, e, s, name) in [
            (&r.calibration.gyro, &r.estimated.gyro, &r.sigma.gyro, "gyro"),
            (&r.calibration.accel, &r.estimated.accel, &r.sigma.accel, "accel"),
        ] {
            let unit = if name == "gyro" { "rad_s" } else { "m_s2" };
            for i in 0..3 {
                assert_ne!(e.bias[i], 0.0);
                assert!(e.bias[i].abs() < 3.0 * s.bias[i], "seed {seed} {name} bias {i}");
                assert_eq!((c.bias[i], c.scale_factor[i]), (0.0, 0.0), "seed {seed} {name} {i}");
                let dropped = r.insignificant.iter().find(|t| t.name == format!("{name}.bias_{unit}[{i}]"));
                assert!(dropped.is_some_and(|t| t.dropped), "seed {seed} {name} bias {i}: {dropped:?}");
                for j in (0..3).filter(|&j| j != i) {
                    assert!(e.misalignment[i][j].abs() > 100.0 * s.misalignment[i][j], "seed {seed}");
                    assert_eq!(c.misalignment[i][j], e.misalignment[i][j], "seed {seed} {name} {i}{j}");
                }
            }
            assert_eq!(c.bias_temp_poly, [[0.0; 3]; 3], "seed {seed} {name}");
        }
        assert_eq!(r.calibration.g_sensitivity, [[0.0; 3]; 3], "seed {seed}");
        // The file says what was dropped and reads back as the compensation.
        let text = r.to_toml("preset adis16465", seed);
        assert!(text.contains("\nmin_significance = 3.0\ndropped = [\"gyro.bias_rad_s[0]\", "), "{text}");
        assert!(
            text.contains("\n[estimated.gyro]\nbias_rad_s = [") && text.contains("\n[estimated.accel]\n")
        );
        let back = strapsim_imu::Calibration::parse("cal.toml", &text).unwrap();
        assert_eq!(back.gyro.bias, [0.0; 3]);
        assert_eq!(back.accel.misalignment, r.calibration.accel.misalignment);
    }
    // k = 0 keeps every estimate.
    let mut p = procedure();
    p.min_significance = 0.0;
    let r = calibrate(&cfg, 2026, &p).unwrap();
    assert_eq!(r.calibration, r.estimated);
    assert!(!r.insignificant.is_empty() && r.insignificant.iter().all(|t| !t.dropped));
    p.min_significance = -1.0;
    let e = calibrate(&cfg, 2026, &p).unwrap_err().to_string();
    assert!(e.starts_with("minimum significance: expected a number of sigma in [0, 100], found -1"), "{e}");
}
