//! The INS against closed forms: a stationary vehicle, held (instantaneous) samples of
//! piecewise-constant motions, and bad input.

use strapsim_config::Source;
use strapsim_ins::{Ins, InsConfig, InsError, SampleConvention, Scheme};
use strapsim_nav::earth::{EarthFrame, Radii, radii};
use strapsim_nav::frame::{Attitude, Euler};
use strapsim_nav::{Body, Geodetic, State, Vec3};
use strapsim_protocol::{ImuSample, NavState, SampleHeader};
use strapsim_truth::{TrajectoryDoc, TruthGenerator};

const PERIOD_NS: i64 = 10_000_000;

fn config(scheme: Scheme, convention: SampleConvention) -> InsConfig {
    InsConfig { scheme, convention, sample_period_ns: PERIOD_NS }
}

/// Horizontal and vertical distance between two states, m.
fn distance(a: &NavState, b: &NavState) -> (f64, f64) {
    let Radii { meridian_m: r_m, prime_vertical_m: r_n } = radii(b.lat_rad);
    let north = (a.lat_rad - b.lat_rad) * (r_m + b.alt_m);
    let east = (a.lon_rad - b.lon_rad) * (r_n + b.alt_m) * b.lat_rad.cos();
    (north.hypot(east), (a.alt_m - b.alt_m).abs())
}

#[test]
fn stationary_vehicle_drifts_less_than_a_millimetre_in_an_hour() {
    let t = TrajectoryDoc::parse(&Source::new(
        "stationary.toml",
        "imu_rate_hz = 100.0\n[initial]\nlat_deg = 45.0\nlon_deg = 7.0\nalt_m = 300.0\nheading_deg = 60.0\n\
         pitch_deg = 2.0\nroll_deg = -1.0\n[[segment]]\nkind = \"hold\"\nduration_s = 3600.0\n",
    ))
    .unwrap();
    let mut g = TruthGenerator::new(&t).unwrap();
    let truth0 = g.initial();
    let mut ins = Ins::new(&truth0.state, 0, config(Scheme::Default, SampleConvention::Interval));
    let (mut worst_h, mut worst_v_600) = (0f64, 0f64);
    while let Some((imu, truth)) = g.step().unwrap() {
        let nav = ins.step(&imu).unwrap();
        assert_eq!(nav.header.sim_time_ns, truth.header.sim_time_ns);
        let (h, v) = distance(&nav.state, &truth.state);
        worst_h = worst_h.max(h);
        if truth.header.time_s() <= 600.0 {
            worst_v_600 = worst_v_600.max(v);
        }
    }
    // The vertical channel of a free INS diverges (time constant √(R/2g) ≈ 570 s); from an
    // exact start and ideal IMU only rounding feeds it.
    eprintln!("stationary 1 h: horizontal {worst_h:e} m, vertical over 600 s {worst_v_600:e} m");
    assert!(worst_h < 1e-3, "horizontal drift {worst_h} m");
    assert!(worst_v_600 < 1e-6, "vertical drift over 600 s {worst_v_600} m");
}

fn stationary_start(lat_deg: f64, yaw_deg: f64) -> NavState {
    State {
        pos: Geodetic { lat_rad: lat_deg.to_radians(), lon_rad: 0.1, alt_m: 0.0 },
        vel_n: Vec3::zero(),
        att: Attitude::from_euler(Euler::from_degrees(0.0, 0.0, yaw_deg)),
    }
    .to_wire()
}

fn sample(k: u64, t_ns: i64, gyro: Vec3<Body>, accel: Vec3<Body>) -> ImuSample {
    ImuSample {
        header: SampleHeader::new(k, t_ns),
        gyro_rad_s: gyro.to_array(),
        accel_m_s2: accel.to_array(),
        temperature_c: 25.0,
    }
}

#[test]
fn held_samples_of_a_yaw_rate_step_integrate_without_a_one_sample_lead() {
    // A level vehicle at rest starts turning at r about its z axis at t_s. Its instantaneous
    // rates at the sample times are known exactly; held over [t_k, t_k + Δt) they are exact
    // for the step (which happens at a sample time), so the yaw at t_k must be r·(t_k − t_s).
    // A one-sample lead would put it r·Δt = 0.057° ahead.
    let (r, t_s) = (0.1f64, 1.0f64);
    let lat = 45f64.to_radians();
    let e = EarthFrame::at(lat, 0.0);
    let start = stationary_start(45.0, 0.0);
    let mut ins = Ins::new(&start, 0, config(Scheme::Default, SampleConvention::Instantaneous));
    let yaw_at = |t: f64| if t > t_s { r * (t - t_s) } else { 0.0 };
    let mut worst = 0f64;
    for k in 0..2000u64 {
        let t = k as f64 * 0.01;
        let c_bn = Attitude::from_euler(Euler::new(0.0, 0.0, yaw_at(t))).inverse();
        let spin = if t >= t_s { r } else { 0.0 };
        let gyro = Vec3::new(0.0, 0.0, spin) + c_bn * e.omega_ie_n();
        let accel = -(c_bn * e.gravity_n());
        let nav = ins.step(&sample(k, k as i64 * PERIOD_NS, gyro, accel)).unwrap();
        let t_end = nav.header.time_s();
        assert_eq!(nav.header.sim_time_ns, (k as i64 + 1) * PERIOD_NS);
        let yaw = State::from_wire(&nav.state).att.euler().yaw;
        let err = strapsim_nav::wrap_deg((yaw - yaw_at(t_end)).to_degrees()).abs();
        worst = worst.max(err);
    }
    assert!(worst < 1e-6, "yaw error {worst}°, a one-sample lead would be {}°", (r * 0.01).to_degrees());
}

#[test]
fn held_samples_of_an_acceleration_step_integrate_without_a_one_sample_lead() {
    // At rest, then a constant northward acceleration a from t_s on. The instantaneous specific
    // force is exact at the sample times; held, its only error is the linear growth of the
    // Coriolis term over one interval (≈ ω_ie·a·Δt ≈ 4e-7 m/s², i.e. ≈ 4e-5 m/s after 100 s).
    // A one-sample lead would be a·Δt = 5e-3 m/s ahead. The vehicle is level and heads north,
    // so its body axes are the NED axes.
    let (a, t_s) = (0.5f64, 1.0f64);
    let lat0 = 45f64.to_radians();
    let start = stationary_start(45.0, 0.0);
    let mut ins = Ins::new(&start, 0, config(Scheme::Default, SampleConvention::Instantaneous));
    let v_at = |t: f64| if t > t_s { a * (t - t_s) } else { 0.0 };
    let mut worst = 0f64;
    let mut lat = lat0;
    for k in 0..10_000u64 {
        let t = k as f64 * 0.01;
        let v_n = Vec3::new(v_at(t), 0.0, 0.0);
        let e = EarthFrame::at(lat, 0.0);
        let acc = if t >= t_s { a } else { 0.0 };
        let f_n =
            Vec3::new(acc, 0.0, 0.0) + (e.omega_ie_n() * 2.0 + e.omega_en_n(v_n)).cross(&v_n) - e.gravity_n();
        let c_bn = Attitude::identity().inverse();
        let gyro = c_bn * (e.omega_ie_n() + e.omega_en_n(v_n));
        let nav = ins.step(&sample(k, k as i64 * PERIOD_NS, gyro, c_bn * f_n)).unwrap();
        // Exact latitude for the next sample: φ̇ = v/(R_M + h), integrated by the midpoint rule.
        let t1 = t + 0.01;
        lat += 0.01 * 0.5 * (v_at(t) + v_at(t1)) / (e.r_m);
        let err = (nav.state.vel_ned_m_s[0] - v_at(nav.header.time_s())).abs();
        worst = worst.max(err);
    }
    assert!(worst < 1e-4, "north velocity error {worst} m/s; a one-sample lead would be {}", a * 0.01);
}

#[test]
fn the_default_scheme_beats_the_first_order_scheme_on_a_turn() {
    let t = TrajectoryDoc::parse(&Source::new(
        "turn.toml",
        "imu_rate_hz = 100.0\n[initial]\nlat_deg = 30.0\nlon_deg = 7.0\nalt_m = 300.0\nspeed_m_s = 80.0\n\
         [[segment]]\nkind = \"turn\"\nheading_change_deg = 180.0\nbank_deg = 25.0\n[[segment]]\nkind = \"cruise\"\n\
         duration_s = 30.0\n",
    ))
    .unwrap();
    let mut worst = [0f64; 2];
    for (i, scheme) in [Scheme::Default, Scheme::FirstOrder].into_iter().enumerate() {
        let mut g = TruthGenerator::new(&t).unwrap();
        let mut ins = Ins::new(&g.initial().state, 0, config(scheme, SampleConvention::Interval));
        while let Some((imu, truth)) = g.step().unwrap() {
            let nav = ins.step(&imu).unwrap();
            worst[i] = worst[i].max(distance(&nav.state, &truth.state).0);
        }
    }
    assert!(worst[0] < 1e-3, "default scheme: {} m", worst[0]);
    assert!(worst[1] > 100.0 * worst[0], "first-order {} m vs default {} m", worst[1], worst[0]);
}

#[test]
fn samples_that_do_not_advance_in_time_are_rejected() {
    let mut ins =
        Ins::new(&stationary_start(10.0, 0.0), 0, config(Scheme::Default, SampleConvention::Interval));
    let s = sample(0, 0, Vec3::zero(), Vec3::new(0.0, 0.0, -9.8));
    assert!(matches!(ins.step(&s), Err(InsError::TimeNotIncreasing { .. })));
    let mut bad = sample(0, PERIOD_NS, Vec3::zero(), Vec3::zero());
    bad.gyro_rad_s[1] = f64::NAN;
    assert!(matches!(ins.step(&bad), Err(InsError::NonFinite { .. })));
    let mut held =
        Ins::new(&stationary_start(10.0, 0.0), 0, config(Scheme::Default, SampleConvention::Instantaneous));
    let late = sample(0, 3 * PERIOD_NS, Vec3::zero(), Vec3::zero());
    let err = held.step(&late).unwrap_err();
    assert!(matches!(err, InsError::NotContiguous { .. }), "{err}");
}

#[test]
fn a_correction_removes_the_errors_it_is_given() {
    use strapsim_nav::{Attitude, Euler, Ned, Vec3};
    let truth = strapsim_protocol::NavState {
        lat_rad: 0.7,
        lon_rad: 1.2,
        alt_m: 500.0,
        vel_ned_m_s: [50.0, -5.0, 1.0],
        q_nb: Attitude::from_euler(Euler::from_degrees(5.0, -2.0, 30.0)).to_wxyz(),
    };
    let config = strapsim_ins::InsConfig {
        scheme: strapsim_ins::Scheme::Default,
        convention: strapsim_ins::SampleConvention::Interval,
        sample_period_ns: 10_000_000,
    };
    // An INS started 3 m north, 1 m low, 0.2 m/s fast east and 1 mrad off about down.
    let e = strapsim_nav::EarthFrame::at(truth.lat_rad, truth.alt_m);
    let psi = Vec3::<Ned>::new(0.0, 0.0, 1e-3);
    let att = Attitude::from_wxyz(truth.q_nb).then_rotate_target(-psi);
    let wrong = strapsim_protocol::NavState {
        lat_rad: truth.lat_rad + 3.0 / (e.r_m + truth.alt_m),
        alt_m: truth.alt_m - 1.0,
        vel_ned_m_s: [50.0, -4.8, 1.0],
        q_nb: att.to_wxyz(),
        ..truth
    };
    let mut ins = strapsim_ins::Ins::new(&wrong, 0, config);
    ins.correct(Vec3::new(3.0, 0.0, 1.0), Vec3::new(0.0, 0.2, 0.0), psi);
    let s = ins.state();
    // The radii at the wrong height (1 m off) change the conversion by 3 m · 1 m / R: 0.5 µm.
    assert!((s.pos.lat_rad - truth.lat_rad).abs() * e.r_m < 1e-6);
    assert!((s.pos.alt_m - truth.alt_m).abs() < 1e-12);
    assert!((s.vel_n - Vec3::from_array(truth.vel_ned_m_s)).norm() < 1e-12);
    assert!(s.att.angle_to(&Attitude::from_wxyz(truth.q_nb)) < 1e-12);
    assert_eq!(ins.time_ns(), 0);
}
