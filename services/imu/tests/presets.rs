//! The built-in presets: each reads and validates, and carries the figures of its source.

use strapsim_imu::ImuConfig;
use strapsim_imu::presets::{PRESETS, find};
use strapsim_imu::units::*;

#[test]
fn every_preset_parses_and_validates() {
    for p in PRESETS {
        let c = ImuConfig::preset(p.name).unwrap_or_else(|| panic!("{}", p.name));
        assert_ne!(c, ImuConfig::default(), "{} models nothing", p.name);
    }
    assert!(find("nope").is_none());
}

#[test]
fn chapter3_carries_the_tables_with_their_caveats() {
    let c = ImuConfig::preset("chapter3").unwrap();
    let g = &c.gyro.triad;
    assert_eq!(g.bias, [0.15 * DEG_H, 0.09 * DEG_H, 0.12 * DEG_H]);
    assert!((g.scale_factor[0] - 0.0294).abs() < 1e-15);
    assert_eq!(g.misalignment[1], [0.0157 * DEG, 0.0, 0.0157 * DEG]);
    assert_eq!(c.gyro.g_sensitivity[2][2], 0.125 * DEG_H_G);
    assert_eq!(c.gyro.g2_sensitivity, [0.42 * DEG_H_G2; 3]);
    assert_eq!(c.accel.triad.bias, [1.0294 * MG, 1.0137 * MG, 0.9838 * MG]);
    assert_eq!(c.accel.triad.rate_random_walk, [4.5 * M_S_H_SQRT_H, 4.0 * M_S_H_SQRT_H, 1.5 * M_S_H_SQRT_H]);
    assert_eq!(c.temperature, strapsim_imu::TemperatureProfile::Constant { c: 25.0 });
}

/// `P(T) − P(25 °C)` of a polynomial in T (coefficients highest power first).
fn fit_drift(coeffs: &[f64], t_c: f64) -> f64 {
    let p = |t: f64| coeffs.iter().fold(0.0, |acc, c| acc * t + c);
    p(t_c) - p(25.0)
}

#[test]
fn chapter3_temperature_drifts_are_the_chapters_fits() {
    // Eq. 3.5 (°/s) and 3.8 (mg) with the signs the preset documents, minus their value at
    // 25 °C (b(t0)): the preset's ΔT polynomials reproduce them over −25…70 °C.
    let gyro: [&[f64]; 3] = [&[0.0049, 0.2955], &[0.0179, 0.4348], &[0.0005, -0.0425, 1.0268]];
    let accel: [&[f64]; 3] = [
        &[4.1420e-5, -0.0039, 0.0876, 0.3803],
        &[0.0018, -0.0236, 0.5370],
        &[1.7881e-4, -0.0150, -0.3564, 2.2526],
    ];
    let c = ImuConfig::preset("chapter3").unwrap();
    let model = |p: &[f64; 3], dt: f64| p[0] * dt + p[1] * dt * dt + p[2] * dt * dt * dt;
    for k in 0..=950 {
        let t = -25.0 + 0.1 * k as f64;
        for i in 0..3 {
            let (m, f) = (model(&c.gyro.triad.bias_temp_poly[i], t - 25.0), fit_drift(gyro[i], t) * DEG);
            assert!((m - f).abs() <= 1e-12 + 1e-9 * f.abs(), "gyro {i} at {t} °C: {m} vs {f}");
            let (m, f) = (model(&c.accel.triad.bias_temp_poly[i], t - 25.0), fit_drift(accel[i], t) * MG);
            assert!((m - f).abs() <= 1e-12 + 1e-9 * f.abs(), "accel {i} at {t} °C: {m} vs {f}");
        }
    }
    // The gyro z fit itself reaches the chapter's "2.5 deg/s" (2.40) at −25 °C; the
    // accelerometer drifts stay within its 0.5 m/s².
    let z = |t: f64| 0.0005 * t * t - 0.0425 * t + 1.0268;
    assert!((z(-25.0) - 2.4018).abs() < 1e-4);
    let peak_accel = (0..=950)
        .map(|k| -25.0 + 0.1 * k as f64)
        .flat_map(|t| (0..3).map(move |i| fit_drift(accel[i], t).abs() * MG))
        .fold(0.0, f64::max);
    assert!(peak_accel > 0.2 && peak_accel < 0.5, "{peak_accel}");
    // Scale factor over temperature (assumed shape): figure 3.2's 0.12 / 0.04 on x at 70 °C.
    let sf = |p: &[f64; 3]| model(p, 45.0);
    assert!((sf(&c.gyro.triad.scale_factor_temp_poly[0]) / 0.12 - 1.0).abs() < 1e-5);
    assert!((sf(&c.accel.triad.scale_factor_temp_poly[0]) / 0.04 - 1.0).abs() < 1e-5);
}

#[test]
fn chapter3_carries_every_term_the_chapter_lists() {
    // ARW/VRW, bias stability (Gauss–Markov), rate random walk, the Z ramp, quantization.
    let c = ImuConfig::preset("chapter3").unwrap();
    for t in [&c.gyro.triad, &c.accel.triad] {
        assert!(t.white_noise.iter().all(|&v| v > 0.0));
        assert!(t.bias_instability.iter().all(|&v| v > 0.0));
        assert_eq!(t.bias_instability_tau_s, [100.0; 3]);
        assert!(t.rate_random_walk.iter().all(|&v| v > 0.0));
        assert!(matches!(t.quantization, strapsim_imu::Quantization::Increment(_)));
    }
    assert_eq!(c.gyro.triad.rate_random_walk, [0.01 * DEG_H_SQRT_H; 3]);
    assert_eq!(c.accel.triad.rate_ramp, [0.0, 0.0, 1.5 * M_S_H2]);
    assert_eq!(c.gyro.triad.bias_instability, [0.005 * DEG_H; 3]);
    assert_eq!(c.accel.triad.bias_instability, [10.0 * UG; 3]);
}

#[test]
fn datasheet_presets_carry_their_headline_figures() {
    let m = ImuConfig::preset("mpu6050").unwrap();
    assert_eq!(m.gyro.triad.white_noise, [0.005 * DEG; 3]);
    assert_eq!(m.accel.triad.white_noise, [400.0 * UG; 3]);
    assert_eq!(m.gyro.triad.range, [250.0 * DEG; 3]);
    let a = ImuConfig::preset("adis16465").unwrap();
    assert_eq!(a.gyro.triad.white_noise, [0.15 * DEG_SQRT_H; 3]);
    assert_eq!(a.gyro.triad.bias_instability, [2.0 * DEG_H; 3]);
    assert_eq!(a.accel.triad.bias_instability, [3.6 * UG; 3]);
    let e = ImuConfig::preset("adis16448-euroc").unwrap();
    assert_eq!(e.gyro.triad.white_noise, [1.6968e-4; 3]);
    assert_eq!(e.accel.triad.rate_random_walk, [3.0e-3; 3]);
    let n = ImuConfig::preset("hg9900").unwrap();
    assert_eq!(n.gyro.triad.white_noise, [0.002 * DEG_SQRT_H; 3]);
}
