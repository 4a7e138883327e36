//! The filter against closed forms: exact fixes on an ideal IMU, the observability of a static
//! vehicle, a day at 100 Hz, and the stage's merge of its two inputs.

// Covariance checks index rows and columns by state number.
#![allow(clippy::needless_range_loop)]

use strapsim_config::Source;
use strapsim_ekf::{ATT, BA, BG, Ekf, EkfConfig, EkfStage, POS, ReceiverModel, SensorModel, VEL};
use strapsim_gnss::{GnssConfig, Receiver, Schedule};
use strapsim_imu::{ImuConfig, ImuErrorModel};
use strapsim_nav::earth::{EarthFrame, OMEGA_IE, radii};
use strapsim_nav::{Attitude, Euler, Vec3};
use strapsim_protocol::{
    Driver, Either, EkfStateSample, GnssSample, ImuSample, NavSample, NavState, Sample, SampleHeader, Stage,
    TruthSample,
};
use strapsim_truth::{TrajectoryDoc, TruthGenerator};

const PERIOD_NS: i64 = 10_000_000;

/// Horizontal and vertical distance between two states, m.
fn distance(a: &NavState, b: &NavState) -> (f64, f64) {
    let r = radii(b.lat_rad);
    let north = (a.lat_rad - b.lat_rad) * (r.meridian_m + b.alt_m);
    let east = (a.lon_rad - b.lon_rad) * (r.prime_vertical_m + b.alt_m) * b.lat_rad.cos();
    (north.hypot(east), (a.alt_m - b.alt_m).abs())
}

/// A flight with accelerations, turns and a climb (every error state excited).
const MANOEUVRES: &str = "imu_rate_hz = 100.0\n[initial]\nlat_deg = 45.0\nlon_deg = 7.0\nalt_m = 300.0\n\
speed_m_s = 60.0\n[[segment]]\nkind = \"cruise\"\nduration_s = 20.0\n[[segment]]\nkind = \"accelerate\"\n\
duration_s = 10.0\nspeed_change_m_s = 10.0\n[[segment]]\nkind = \"turn\"\nheading_change_deg = 90.0\n\
bank_deg = 25.0\n[[segment]]\nkind = \"climb\"\naltitude_change_m = 100.0\npitch_deg = 5.0\n\
[[segment]]\nkind = \"turn\"\nheading_change_deg = -120.0\nbank_deg = 25.0\n[[segment]]\nkind = \"cruise\"\n\
duration_s = 30.0\n";

fn generator(text: &str) -> TruthGenerator {
    TruthGenerator::new(&TrajectoryDoc::parse(&Source::new("t.toml", text)).unwrap()).unwrap()
}

/// Runs the ekf stage on `g`'s ideal IMU (through `imu` when given) and `receiver`'s fixes,
/// the inputs pushed in the order a live chain might deliver them (every fix late); returns
/// (nav/aided with its truth, ekf/state).
fn run_chain(
    mut g: TruthGenerator,
    gnss: &GnssConfig,
    ekf_cfg: &EkfConfig,
    imu: Option<&ImuConfig>,
    seed: u64,
) -> (Vec<(NavSample, NavState)>, Vec<EkfStateSample>) {
    let imu_cfg = imu.cloned().unwrap_or_default();
    let truth0 = g.initial();
    let model = SensorModel::from_imu(&imu_cfg, ekf_cfg);
    let ekf = Ekf::new(&truth0.state, 0, PERIOD_NS, ekf_cfg, model, &ReceiverModel::from_gnss(gnss), seed);
    let schedule = Schedule::new(gnss.rate_hz, gnss.latency_s, 100.0).unwrap();
    let mut stage = Driver::new(EkfStage::new(ekf, Some(schedule)));
    let mut receiver = Driver::new(Receiver::new(gnss, seed, 100.0).unwrap());
    let mut errors = imu.map(|c| ImuErrorModel::new(c, seed, 100.0).unwrap());
    let mut truths = vec![truth0.state];
    let mut fixes: Vec<GnssSample> = Vec::new();
    let (mut nav, mut states) = (Vec::new(), Vec::new());
    let mut collect = |o: Either<NavSample, EkfStateSample>| match o {
        Either::First(n) if !n.header.is_end_of_stream() => nav.push(n),
        Either::Second(s) if !s.header.is_end_of_stream() => states.push(s),
        _ => {}
    };
    receiver.push(&truth0, &mut |f| fixes.push(f)).unwrap();
    let (mut k_imu, mut k_truth) = (0u64, 1u64);
    while let Some((ideal, truth)) = g.step().unwrap() {
        let mut imu = ideal;
        if let Some(m) = &mut errors {
            imu = m.process(&ideal);
        }
        imu.header.seq = k_imu;
        k_imu += 1;
        stage.push(&Either::First(imu), &mut collect).unwrap();
        let truth = TruthSample { header: SampleHeader::new(k_truth, truth.header.sim_time_ns), ..truth };
        k_truth += 1;
        truths.push(truth.state);
        receiver.push(&truth, &mut |f| fixes.push(f)).unwrap();
        for f in fixes.drain(..) {
            stage.push(&Either::Second(f), &mut collect).unwrap();
        }
    }
    stage
        .push(&<Either<ImuSample, GnssSample> as strapsim_protocol::Ports>::marker(0, k_imu, 0), &mut collect)
        .unwrap();
    let end = TruthSample::end_of_stream(k_truth, 0);
    receiver.push(&end, &mut |f| fixes.push(f)).unwrap();
    for f in fixes.drain(..) {
        stage.push(&Either::Second(f), &mut collect).unwrap();
    }
    assert!(stage.has_ended());
    assert_eq!(nav.len(), truths.len(), "one navigation sample per IMU sample and the initial one");
    let paired = nav.into_iter().zip(truths).collect();
    (paired, states)
}

#[test]
fn exact_fixes_and_an_ideal_imu_keep_the_filter_within_a_millimetre() {
    // A perfect receiver with a lever arm and a latency; the filter starts off (3 m, 0.3 m/s,
    // 0.1° tilt, 1° heading) and must converge to the truth and stay there.
    let gnss =
        GnssConfig { lever_arm_m: [1.0, 0.2, -0.8], latency_s: 0.05, rate_hz: 5.0, ..GnssConfig::default() };
    let cfg = EkfConfig::default();
    let (nav, _) = run_chain(generator(MANOEUVRES), &gnss, &cfg, None, 3);
    let after = |t: f64| nav.iter().filter(move |(n, _)| n.header.time_s() >= t);
    let (h0, _) = distance(&nav[0].0.state, &nav[0].1);
    assert!(h0 > 0.5, "the filter started {h0} m off");
    let worst = after(60.0)
        .map(|(n, t)| distance(&n.state, t))
        .fold((0f64, 0f64), |a, b| (a.0.max(b.0), a.1.max(b.1)));
    let worst_att = after(60.0)
        .map(|(n, t)| Attitude::from_wxyz(n.state.q_nb).angle_to(&Attitude::from_wxyz(t.q_nb)))
        .fold(0f64, f64::max);
    eprintln!(
        "after 60 s: horizontal {:.3e} m, vertical {:.3e} m, attitude {:.3e} rad",
        worst.0, worst.1, worst_att
    );
    assert!(worst.0 < 1e-3 && worst.1 < 1e-3, "{worst:?}");
    // And from a perfect start it never leaves the millimetre.
    let exact = EkfConfig { init_errors: false, ..EkfConfig::default() };
    let (nav, _) = run_chain(generator(MANOEUVRES), &gnss, &exact, None, 3);
    let worst = nav
        .iter()
        .map(|(n, t)| distance(&n.state, t))
        .fold((0f64, 0f64), |a, b| (a.0.max(b.0), a.1.max(b.1)));
    assert!(worst.0 < 1e-3 && worst.1 < 1e-3, "{worst:?}");
}

const STATIC_10MIN: &str = "imu_rate_hz = 100.0\n[initial]\nlat_deg = 45.0\nlon_deg = 7.0\nalt_m = 300.0\n\
heading_deg = 30.0\n[[segment]]\nkind = \"hold\"\nduration_s = 600.0\n";

#[test]
fn a_static_vehicle_observes_tilt_and_vertical_accelerometer_bias_but_hardly_heading() {
    // Position and velocity fixes on a vehicle at rest, an ADIS16465. Theory (SPEC §9 error
    // equations with f = (0, 0, −g)): δv̇_N = −g ψ_E + b_aN and δv̇_E = g ψ_N + b_aE, so only
    // these sums are observed: each tilt is known to the accelerometer bias's prior σ over g,
    // and that bias only to its own prior; the vertical bias is observed directly (δv̇_D =
    // b_aD). Heading enters only through the Earth rate, ψ̇_E ∋ Ω cos φ ψ_D, against the gyro
    // bias: gyrocompassing can do no better than σ_bg / (Ω cos φ), several degrees for this
    // IMU, so heading stays near its prior.
    let imu = ImuConfig::preset("adis16465").unwrap();
    let gnss = GnssConfig {
        sigma_h_m: 0.5,
        sigma_v_m: 0.5,
        vel_sigma_h_m_s: 0.02,
        vel_sigma_v_m_s: 0.02,
        ..GnssConfig::default()
    };
    let cfg = EkfConfig {
        init_sigma_tilt_rad: 1f64.to_radians(),
        init_sigma_yaw_rad: 5f64.to_radians(),
        ..EkfConfig::default()
    };
    let model = SensorModel::from_imu(&imu, &cfg);
    let (nav, states) = run_chain(generator(STATIC_10MIN), &gnss, &cfg, Some(&imu), 8);
    let last = states.last().unwrap();
    let g = 9.806;
    let s = |x: [f64; 3], i: usize| x[i];
    let sa0 = model.accel.bias_sigma0;
    for i in 0..2 {
        let tilt = s(last.att_sigma_rad, i);
        let want = sa0[1 - i] / g;
        eprintln!(
            "tilt {i}: σ {tilt:.3e} rad (prior {:.3e}), bias prior / g {want:.3e}",
            cfg.init_sigma_tilt_rad
        );
        assert!(tilt < 0.2 * cfg.init_sigma_tilt_rad, "tilt {i} observed: {tilt}");
        assert!(tilt > 0.5 * want && tilt < 1.5 * want, "tilt {i}: {tilt} vs {want}");
        let b = s(last.accel_bias_sigma_m_s2, i);
        assert!(b > 0.5 * sa0[i], "horizontal accelerometer bias {i} stays unseparated: {b} vs {}", sa0[i]);
    }
    let bz = s(last.accel_bias_sigma_m_s2, 2);
    assert!(bz < 0.05 * sa0[2], "vertical accelerometer bias observed: {bz} vs {}", sa0[2]);
    let yaw = s(last.att_sigma_rad, 2);
    let limit = model.gyro.bias_sigma0[0] / (OMEGA_IE * 45f64.to_radians().cos());
    eprintln!(
        "heading σ {:.3}° (prior 5°, gyrocompassing limit {:.1}°)",
        yaw.to_degrees(),
        limit.to_degrees()
    );
    // Weakly observable: ten minutes take heading from 5° to about 3° (the averaging of the
    // Gauss–Markov gyro bias over several τ), while the tilt fell forty-fold within seconds.
    assert!(yaw > 0.4 * cfg.init_sigma_yaw_rad, "heading weakly observable: {yaw}");
    assert!(yaw > 50.0 * s(last.att_sigma_rad, 0), "heading far less observable than tilt");
    // The filter's own errors are within its 3σ at the end.
    let (n, t) = nav.last().unwrap();
    let (h, _) = distance(&n.state, t);
    assert!(h < 3.0 * last.pos_sigma_ned_m[0].hypot(last.pos_sigma_ned_m[1]), "{h}");
}

#[test]
fn the_covariance_stays_symmetric_positive_definite_over_24_h_at_100_hz() {
    // A static ADIS16465 for a day: 8.64 M predictions and 86 401 updates (1 Hz single-point
    // fixes from t = 0); P is checked at every update.
    let imu_cfg = ImuConfig::preset("adis16465").unwrap();
    let gnss = GnssConfig::preset("single-point").unwrap();
    let cfg = EkfConfig::default();
    let lat = 45f64.to_radians();
    let truth = NavState {
        lat_rad: lat,
        lon_rad: 0.1,
        alt_m: 100.0,
        vel_ned_m_s: [0.0; 3],
        q_nb: Attitude::from_euler(Euler::from_degrees(1.0, -2.0, 40.0)).to_wxyz(),
    };
    let att = Attitude::from_wxyz(truth.q_nb);
    let e = EarthFrame::at(lat, 100.0);
    let w_b = att.inverse() * e.omega_ie_n();
    let f_b = att.inverse() * -e.gravity_n();
    let model = SensorModel::from_imu(&imu_cfg, &cfg);
    let mut ekf = Ekf::new(&truth, 0, PERIOD_NS, &cfg, model, &ReceiverModel::from_gnss(&gnss), 1);
    let mut imu = ImuErrorModel::new(&imu_cfg, 1, 100.0).unwrap();
    let mut rx = Receiver::new(&gnss, 1, 100.0).unwrap();
    let n = ekf.dim();
    let mut fixes = Vec::new();
    let ts = |k: u64| TruthSample { header: SampleHeader::new(k, k as i64 * PERIOD_NS), state: truth };
    rx.step(&ts(0), &mut |f| fixes.push(f)).unwrap();
    let (mut checked, mut worst_asym) = (0u64, 0f64);
    for k in 1..=8_640_000u64 {
        let ideal = ImuSample {
            header: SampleHeader::new(k - 1, k as i64 * PERIOD_NS),
            gyro_rad_s: w_b.to_array(),
            accel_m_s2: f_b.to_array(),
            temperature_c: 25.0,
        };
        ekf.predict(&imu.process(&ideal)).unwrap();
        rx.step(&ts(k), &mut |f| fixes.push(f)).unwrap();
        for f in fixes.drain(..) {
            ekf.update(&f).unwrap();
            let p = ekf.covariance();
            for i in 0..n {
                for j in 0..i {
                    worst_asym = worst_asym.max((p[i][j] - p[j][i]).abs());
                }
            }
            assert!(cholesky_ok(p, n), "P not positive definite at t = {} s", k as f64 / 100.0);
            checked += 1;
        }
    }
    assert_eq!(checked, 86_401);
    assert_eq!(worst_asym, 0.0, "P is symmetric by construction");
    let p = ekf.covariance();
    let sd = |i: usize| p[i][i].sqrt();
    eprintln!(
        "after 24 h: σ pos {:.2} m, vel {:.3} m/s, tilt {:.4}°, heading {:.2}°, gyro bias {:.2}°/h, accel bias {:.1} µg",
        sd(POS),
        sd(VEL),
        sd(ATT).to_degrees(),
        sd(ATT + 2).to_degrees(),
        sd(BG) * 3600f64.to_degrees(),
        sd(BA + 2) / 9.80665e-6
    );
    let (h, _) = distance(&ekf.current().state, &truth);
    assert!(h < 3.0 * (sd(POS).hypot(sd(POS + 1))), "{h} m");
}

fn cholesky_ok(p: &strapsim_ekf::Mat, n: usize) -> bool {
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let mut x = p[i][j];
            for k in 0..j {
                x -= l[i][k] * l[j][k];
            }
            if i == j {
                if x.is_nan() || x <= 0.0 {
                    return false;
                }
                l[i][i] = x.sqrt();
            } else {
                l[i][j] = x / l[j][j];
            }
        }
    }
    true
}

#[test]
fn the_stage_lets_imu_samples_flow_until_the_next_scheduled_fix_and_updates_in_time_order() {
    let gnss = GnssConfig { rate_hz: 1.0, latency_s: 0.2, ..GnssConfig::default() };
    let schedule = Schedule::new(1.0, 0.2, 100.0).unwrap();
    let truth = generator(MANOEUVRES).initial().state;
    let cfg = EkfConfig { init_errors: false, ..EkfConfig::default() };
    let model = SensorModel::from_imu(&ImuConfig::default(), &cfg);
    let ekf = Ekf::new(&truth, 0, PERIOD_NS, &cfg, model, &ReceiverModel::from_gnss(&gnss), 0);
    let stage = EkfStage::new(ekf, Some(schedule));
    // The first fix is published at 0.2 s, each next one 1 s later.
    assert_eq!(stage.horizon_ns(1, None), 200_000_000);
    assert_eq!(stage.horizon_ns(1, Some(&SampleHeader::new(0, 200_000_000))), 1_200_000_000);
    let mut d = Driver::new(stage);
    let mut out = Vec::new();
    let mut g = generator(MANOEUVRES);
    for k in 0..50u64 {
        let (mut imu, _) = g.step().unwrap().unwrap();
        imu.header.seq = k;
        d.push(&Either::First(imu), &mut |o| out.push(o)).unwrap();
    }
    // 50 IMU samples in, no fix yet: the 19 before 0.2 s and the initial state went out; the
    // navigation sample of 0.2 s waits for the fix of its time.
    let navs = out.iter().filter(|o| matches!(o, Either::First(_))).count();
    assert_eq!(navs, 20);
}

#[test]
fn a_static_gyro_bias_shows_psi_growing_as_c_nb_b_g_t() {
    // SPEC §9's derivation check: the free error dynamics of a constant gyro bias on a
    // static vehicle give ψ = C_nb b_g t (to first order, over a minute).
    let lat = 30f64.to_radians();
    let truth = NavState {
        lat_rad: lat,
        lon_rad: 0.0,
        alt_m: 0.0,
        vel_ned_m_s: [0.0; 3],
        q_nb: Attitude::from_euler(Euler::from_degrees(0.0, 0.0, 90.0)).to_wxyz(),
    };
    let att = Attitude::from_wxyz(truth.q_nb);
    let e = EarthFrame::at(lat, 0.0);
    let b_g = Vec3::new(1e-5, -2e-5, 3e-5);
    let cfg = EkfConfig { init_errors: false, ..EkfConfig::default() };
    let model = SensorModel::from_imu(&ImuConfig::default(), &cfg);
    let mut ekf =
        Ekf::new(&truth, 0, PERIOD_NS, &cfg, model, &ReceiverModel::from_gnss(&GnssConfig::default()), 0);
    for k in 1..=6000u64 {
        let s = ImuSample {
            header: SampleHeader::new(k - 1, k as i64 * PERIOD_NS),
            gyro_rad_s: (att.inverse() * e.omega_ie_n() + b_g).to_array(),
            accel_m_s2: (att.inverse() * -e.gravity_n()).to_array(),
            temperature_c: 25.0,
        };
        ekf.predict(&s).unwrap();
    }
    // Ĉ = (I + [ψ×]) C: ψ is the rotation vector of Ĉ Cᵀ.
    let d = ekf.attitude() * att.inverse();
    let psi = d.quaternion().scaled_axis();
    let want = (att * b_g) * 60.0;
    for i in 0..3 {
        assert!((psi[i] - want.to_array()[i]).abs() < 0.02 * want.norm(), "{psi:?} vs {want:?}");
    }
}
