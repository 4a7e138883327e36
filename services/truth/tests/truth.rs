//! The truth generator against closed forms and against itself under refinement.

use strapsim_config::Source;
use strapsim_nav::earth::{EarthFrame, gravity};
use strapsim_nav::{Body, State, Vec3};
use strapsim_protocol::{ImuSample, TruthSample};
use strapsim_truth::{Trajectory, TrajectoryDoc, TruthGenerator};

fn trajectory(text: &str) -> Trajectory {
    TrajectoryDoc::parse(&Source::new("test.toml", text)).unwrap_or_else(|e| panic!("{e}"))
}

fn run(g: &mut TruthGenerator) -> Vec<(ImuSample, TruthSample)> {
    let mut out = Vec::new();
    while let Some(s) = g.step().unwrap() {
        out.push(s);
    }
    out
}

const TURN: &str = r#"
imu_rate_hz = 100.0
[initial]
lat_deg = 45.0
lon_deg = 7.0
alt_m = 1000.0
speed_m_s = 100.0
heading_deg = 30.0
[[segment]]
kind = "cruise"
duration_s = 5.0
[[segment]]
kind = "turn"
heading_change_deg = 180.0
bank_deg = 25.0
roll_time_s = 3.0
[[segment]]
kind = "climb"
altitude_change_m = 100.0
pitch_deg = 5.0
[[segment]]
kind = "body"
duration_s = 4.0
body_rates_deg_s = [3.0, -2.0, 1.0]
accel_m_s2 = [1.0, 0.5, -0.2]
"#;

/// The largest differences between two runs' samples, pair by pair: IMU in rad/s and m/s²,
/// position in m, velocity in m/s, attitude in rad.
struct Worst {
    gyro: f64,
    accel: f64,
    pos: f64,
    vel: f64,
    att: f64,
}

fn worst(a: &[(ImuSample, TruthSample)], b: &[(ImuSample, TruthSample)]) -> Worst {
    let mut w = Worst { gyro: 0.0, accel: 0.0, pos: 0.0, vel: 0.0, att: 0.0 };
    for ((ia, ta), (ib, tb)) in a.iter().zip(b) {
        for i in 0..3 {
            w.gyro = w.gyro.max((ia.gyro_rad_s[i] - ib.gyro_rad_s[i]).abs());
            w.accel = w.accel.max((ia.accel_m_s2[i] - ib.accel_m_s2[i]).abs());
            w.vel = w.vel.max((ta.state.vel_ned_m_s[i] - tb.state.vel_ned_m_s[i]).abs());
        }
        let (sa, sb) = (State::from_wire(&ta.state), State::from_wire(&tb.state));
        let north = (sa.pos.lat_rad - sb.pos.lat_rad) * 6.4e6;
        let east = (sa.pos.lon_rad - sb.pos.lon_rad) * 6.4e6;
        w.pos = w.pos.max(north.hypot(east)).max((sa.pos.alt_m - sb.pos.alt_m).abs());
        w.att = w.att.max(sa.att.angle_to(&sb.att));
    }
    w
}

/// [`worst`] of the trajectory `toml` flown with the default substep and with it divided by
/// `divisor` (the same number of samples).
fn against_shorter_substeps(toml: &str, divisor: f64) -> Worst {
    let t = trajectory(toml);
    let a = run(&mut TruthGenerator::new(&t).unwrap());
    let b = run(&mut TruthGenerator::new(&t)
        .unwrap()
        .with_max_substep(TruthGenerator::DEFAULT_MAX_SUBSTEP_S / divisor));
    assert_eq!(a.len(), b.len());
    worst(&a, &b)
}

#[test]
fn halving_the_substep_changes_the_output_by_less_than_1e_12_relative() {
    let Worst { gyro, accel, pos, vel, att } = against_shorter_substeps(TURN, 2.0);
    // Position in m, velocity in m/s, attitude in rad, IMU in rad/s and m/s² (|f| ≈ 10 m/s²).
    assert!(gyro < 1e-12 && accel < 1e-11, "gyro {gyro:e}, accel {accel:e}");
    assert!(pos < 1e-9 && vel < 1e-11 && att < 1e-12, "pos {pos:e} m, vel {vel:e} m/s, att {att:e} rad");
}

/// At 400 Hz an interval is one RK4 step of 2.5 ms (fewer evaluations than RK6); a quarter of
/// the substep makes it one RK6 step of the same length. Their difference is RK4's error at
/// 2.5 ms (measured: 2.5e-13 rad/s, 6.0e-12 m/s²), held to the old halving test's bounds.
#[test]
fn at_400_hz_the_rk4_steps_agree_with_rk6_steps() {
    let turn_400_hz = TURN.replace("imu_rate_hz = 100.0", "imu_rate_hz = 400.0");
    let Worst { gyro, accel, pos, vel, att } = against_shorter_substeps(&turn_400_hz, 4.0);
    assert!(gyro < 1e-12 && accel < 1e-11, "gyro {gyro:e}, accel {accel:e}");
    assert!(pos < 1e-9 && vel < 1e-11 && att < 1e-12, "pos {pos:e} m, vel {vel:e} m/s, att {att:e} rad");
    // And they are two different methods: RK4 at 2.5 ms is not within RK6's error.
    assert!(accel > 1e-13, "accel {accel:e}: the same method twice?");
}

#[test]
fn stationary_vehicle_senses_earth_rate_and_gravity_exactly() {
    let t = trajectory(
        "imu_rate_hz = 100.0\n[initial]\nlat_deg = 52.0\nlon_deg = 4.0\nalt_m = 20.0\nheading_deg = 40.0\npitch_deg = 3.0\n\
         roll_deg = -2.0\n[[segment]]\nkind = \"hold\"\nduration_s = 10.0\n",
    );
    let mut g = TruthGenerator::new(&t).unwrap();
    let init = State::from_wire(&g.initial().state);
    let e = EarthFrame::at(init.pos.lat_rad, init.pos.alt_m);
    let c_bn = init.att.inverse();
    let w = (c_bn * e.omega_ie_n()).to_array();
    let f = (c_bn * -e.gravity_n()).to_array();
    let samples = run(&mut g);
    assert_eq!(samples.len(), 1000);
    for (imu, truth) in &samples {
        for i in 0..3 {
            assert!((imu.gyro_rad_s[i] - w[i]).abs() < 1e-19, "{:?} vs {:?}", imu.gyro_rad_s, w);
            // RK4 averages four evaluations: a few ulp of 9.8 m/s².
            assert!((imu.accel_m_s2[i] - f[i]).abs() < 1e-13, "{:?} vs {:?}", imu.accel_m_s2, f);
        }
        assert_eq!(truth.state.vel_ned_m_s, [0.0; 3]);
        assert_eq!(truth.state.lat_rad, init.pos.lat_rad);
    }
}

/// Expected average ω_ib_b and f_b over an interval for a vehicle whose body rates ω_nb_b and
/// kinematic acceleration in body axes are known, from the truth states at both ends.
fn expected(
    s0: &TruthSample,
    s1: &TruthSample,
    w_nb_b: impl Fn(&State) -> Vec3<Body>,
    a_b: impl Fn(&State) -> Vec3<Body>,
) -> ([f64; 3], [f64; 3]) {
    let one = |s: &TruthSample| {
        let st = State::from_wire(&s.state);
        let e = EarthFrame::at(st.pos.lat_rad, st.pos.alt_m);
        let (w_ie, w_en) = (e.omega_ie_n(), e.omega_en_n(st.vel_n));
        let c_bn = st.att.inverse();
        let gyro = w_nb_b(&st) + c_bn * (w_ie + w_en);
        let cor = (w_ie * 2.0 + w_en).cross(&st.vel_n) - e.gravity_n();
        let accel = a_b(&st) + c_bn * cor;
        (gyro, accel)
    };
    let (g0, a0) = one(s0);
    let (g1, a1) = one(s1);
    (((g0 + g1) * 0.5).to_array(), ((a0 + a1) * 0.5).to_array())
}

#[test]
fn constant_yaw_rate_produces_the_analytic_body_rates() {
    // A stationary, level vehicle spinning about its z axis at r: the interval average of
    // ω_ib_b = [0, 0, r] + Rz(ψ)ᵀ ω_ie_n has a closed form (v = 0: no transport rate).
    let r = 10f64.to_radians();
    let t = trajectory(
        "imu_rate_hz = 100.0\n[initial]\nlat_deg = 30.0\nlon_deg = 0.0\nalt_m = 0.0\n[[segment]]\nkind = \"body\"\n\
         duration_s = 20.0\nramp_s = 2.0\nbody_rates_deg_s = [0.0, 0.0, 10.0]\n",
    );
    let mut g = TruthGenerator::new(&t).unwrap();
    let e = EarthFrame::at(30f64.to_radians(), 0.0);
    let (w_n, w_d) = (e.omega_ie_n().x(), e.omega_ie_n().z());
    let mut prev = g.initial();
    let mut checked = 0;
    while let Some((imu, truth)) = g.step().unwrap() {
        let t_s = imu.header.time_s();
        if (2.01..17.99).contains(&t_s) {
            let yaw = |s: &TruthSample| State::from_wire(&s.state).att.euler().yaw;
            let (y0, y1) = (yaw(&prev), yaw(&truth));
            let dy =
                (y1 - y0 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            // Averages of cos ψ and sin ψ over a linear ψ ramp.
            let cos_avg = (y1.sin() - y0.sin()) / dy;
            let sin_avg = -(y1.cos() - y0.cos()) / dy;
            let want = [w_n * cos_avg, -w_n * sin_avg, r + w_d];
            for i in 0..3 {
                assert!(
                    (imu.gyro_rad_s[i] - want[i]).abs() < 1e-15,
                    "t {t_s}: {:?} vs {want:?}",
                    imu.gyro_rad_s
                );
            }
            assert!((dy - r * 0.01).abs() < 1e-13, "t {t_s}: yaw step {dy}");
            let g_local = e.gravity_n().z();
            assert!(imu.accel_m_s2[0].abs() < 1e-14 && imu.accel_m_s2[1].abs() < 1e-14);
            assert!((imu.accel_m_s2[2] + g_local).abs() < 1e-13);
            checked += 1;
        }
        prev = truth;
    }
    assert!(checked > 1500);
}

#[test]
fn coordinated_turn_produces_the_analytic_body_rates_and_no_sideslip_force() {
    let t = trajectory(TURN);
    let mut g = TruthGenerator::new(&t).unwrap();
    let plan = strapsim_truth::plan(&t).unwrap();
    let turn = &plan[1];
    let bank = 25f64.to_radians();
    let mut prev = g.initial();
    let mut g0 = None;
    let mut checked = 0;
    while let Some((imu, truth)) = g.step().unwrap() {
        let t_s = imu.header.time_s();
        if g0.is_none() && t_s >= turn.start_s {
            let s = State::from_wire(&prev.state);
            g0 = Some((gravity(s.pos.lat_rad, s.pos.alt_m), s.vel_n.norm()));
        }
        // The steady part of the turn: after the roll-in, before the roll-out.
        if t_s > turn.start_s + 3.01 && t_s < turn.start_s + turn.duration_s - 3.01 {
            let (g_turn, v) = g0.unwrap();
            let psi_dot = g_turn * bank.tan() / v;
            let w = Vec3::<Body>::new(0.0, psi_dot * bank.sin(), psi_dot * bank.cos());
            let (gyro, accel) = expected(
                &prev,
                &truth,
                |_| w,
                |s: &State| {
                    let v_b = s.att.inverse() * s.vel_n;
                    w.cross(&v_b)
                },
            );
            for i in 0..3 {
                assert!(
                    (imu.gyro_rad_s[i] - gyro[i]).abs() < 1e-10,
                    "t {t_s}: {:?} vs {gyro:?}",
                    imu.gyro_rad_s
                );
                assert!(
                    (imu.accel_m_s2[i] - accel[i]).abs() < 1e-7,
                    "t {t_s}: {:?} vs {accel:?}",
                    imu.accel_m_s2
                );
            }
            // Coordinated: the lateral specific force is only the tiny Coriolis part.
            assert!(imu.accel_m_s2[1].abs() < 0.02, "t {t_s}: lateral {}", imu.accel_m_s2[1]);
            checked += 1;
        }
        prev = truth;
    }
    assert!(checked > 1000, "{checked}");
}

#[test]
fn turns_and_climbs_reach_their_heading_and_altitude() {
    let t = trajectory(TURN);
    let plan = strapsim_truth::plan(&t).unwrap();
    let mut g = TruthGenerator::new(&t).unwrap();
    let h0 = g.initial().state.alt_m;
    let samples = run(&mut g);
    let at = |t_s: f64| {
        let k = (t_s * 100.0).round() as usize;
        State::from_wire(&samples[k - 1].1.state)
    };
    let after_turn = at(plan[1].start_s + plan[1].duration_s);
    assert!(
        (after_turn.att.euler().yaw.to_degrees() - (30.0 - 180.0)).abs() < 1e-6,
        "{:?}",
        after_turn.att.euler()
    );
    assert!(after_turn.att.euler().roll.abs() < 1e-9);
    let after_climb = at(plan[2].start_s + plan[2].duration_s);
    assert!((after_climb.pos.alt_m - h0 - 100.0).abs() < 1e-6, "{}", after_climb.pos.alt_m - h0);
    assert!(after_climb.att.euler().pitch.abs() < 1e-9);
    let _: Vec3<strapsim_nav::Ned> = after_climb.vel_n;
}

#[test]
fn rates_and_accelerations_are_continuous_across_segment_boundaries() {
    // Segments start and end with zero commanded rate and acceleration and zero derivatives of
    // them, so around a boundary the IMU signal changes no faster than next to it: the step
    // across the boundary is no larger than the steps on either side. A discontinuity in rate
    // or acceleration would make it the largest.
    let t = trajectory(TURN);
    let plan = strapsim_truth::plan(&t).unwrap();
    let samples = run(&mut TruthGenerator::new(&t).unwrap());
    let value = |k: usize, i: usize| {
        let s = &samples[k].0;
        if i < 3 { s.gyro_rad_s[i] } else { s.accel_m_s2[i - 3] }
    };
    for seg in &plan[1..] {
        // Sample k covers (k/100, (k+1)/100]; the boundary lies in the interval of sample k.
        let k = ((seg.start_s * 100.0).ceil() as usize).max(1) - 1;
        for i in 0..6 {
            let across = (value(k, i) - value(k - 1, i)).abs().max((value(k + 1, i) - value(k, i)).abs());
            let beside =
                (value(k - 1, i) - value(k - 2, i)).abs().max((value(k + 2, i) - value(k + 1, i)).abs());
            assert!(
                across <= beside + 1e-12,
                "{} at {} s, channel {i}: step {across:e} beside {beside:e}",
                seg.kind,
                seg.start_s
            );
        }
    }
}

#[test]
fn segments_that_cannot_be_flown_are_reported_with_their_origin() {
    let t = trajectory(
        "imu_rate_hz = 100.0\n[initial]\nlat_deg = 1.0\nlon_deg = 2.0\nalt_m = 3.0\n\n[[segment]]\nkind = \"turn\"\n\
         heading_change_deg = 90.0\nbank_deg = 20.0\n",
    );
    let err = TruthGenerator::new(&t).unwrap_err().to_string();
    assert!(err.starts_with("test.toml:7: segment 1 (turn)"), "{err}");
    assert!(err.contains("needs a speed"), "{err}");
}

#[test]
fn segments_that_would_last_too_long_or_fly_too_fast_are_reported() {
    let head = "imu_rate_hz = 100.0\n[initial]\nlat_deg = 1.0\nlon_deg = 2.0\nalt_m = 3.0\nspeed_m_s = 100\n";
    let cases = [
        (
            "[[segment]]\nkind = \"turn\"\nheading_change_deg = 3600\nbank_deg = 1e-9\n",
            "test.toml:7: segment 1 (turn) starting at t = 0.000 s: turning 3600.00° at 0.0° bank and 100.000 m/s \
             would take",
        ),
        (
            "[[segment]]\nkind = \"climb\"\naltitude_change_m = 1e6\npitch_deg = 1e-9\n",
            "test.toml:7: segment 1 (climb) starting at t = 0.000 s: climbing 1000000 m at 0.0° pitch and 100.000 m/s \
             would take",
        ),
        (
            "[[segment]]\nkind = \"accelerate\"\nduration_s = 1\nspeed_change_m_s = 9950\n",
            "test.toml:7: segment 1 (accelerate) starting at t = 0.000 s: the speed would end at 10050.000 m/s (it \
             starts at 100.000 m/s); speeds are at most 10000 m/s",
        ),
        (
            "[[segment]]\nkind = \"body\"\nduration_s = 1e4\naccel_m_s2 = [1, 0, 0]\n",
            "test.toml:7: segment 1 (body) starting at t = 0.000 s: the speed would reach 10099 m/s by the end of the \
             segment; speeds are at most 10000 m/s",
        ),
        (
            "[[segment]]\nkind = \"cruise\"\nduration_s = 6e6\n[[segment]]\nkind = \"cruise\"\nduration_s = 6e6\n",
            "test.toml:10: segment 2 (cruise) starting at t = 6000000.000 s: the scenario would end at t = 1.2e7 s or \
             later, after the longest scenario (1e7 s)",
        ),
    ];
    for (segments, want) in cases {
        let t = trajectory(&format!("{head}{segments}"));
        let err = strapsim_truth::plan(&t).unwrap_err().to_string();
        assert!(err.starts_with(want), "{segments}\n gave {err}\nwanted {want}");
        assert_eq!(TruthGenerator::new(&t).unwrap_err().to_string(), err);
    }
}

#[test]
fn duration_override_cruises_on_after_the_last_segment() {
    let t = trajectory(TURN);
    let mut g = TruthGenerator::new(&t).unwrap().with_duration(200.0);
    assert_eq!(g.planned_samples(), 20_000);
    let samples = run(&mut g);
    assert_eq!(samples.len(), 20_000);
    let last = &samples.last().unwrap().1;
    assert_eq!(last.header.sim_time_ns, 200_000_000_000);
}

#[test]
fn a_trajectory_that_leaves_the_models_domain_fails_naming_the_segment_and_the_time() {
    let cases = [
        // Decelerating through zero speed: the plan's speed check cannot see it (it clamps at 0).
        (
            "lat_deg = 1.0\nspeed_m_s = 100\n[[segment]]\nkind = \"body\"\nduration_s = 1000\naccel_m_s2 = [-5000, 0, 0]\n",
            "test.toml:7: segment 1 (body) starting at t = 0.000 s: at t = ",
            "m/s, above 10000 m/s",
        ),
        (
            "lat_deg = 89.0\nspeed_m_s = 200\n[[segment]]\nkind = \"cruise\"\nduration_s = 600\n",
            "test.toml:7: segment 1 (cruise) starting at t = 0.000 s: at t = ",
            "beyond ±89.9° (the navigation frame is singular at the poles)",
        ),
        (
            "lat_deg = 1.0\nspeed_m_s = 100\n[[segment]]\nkind = \"climb\"\naltitude_change_m = -1e6\npitch_deg = 10\n",
            "test.toml:7: segment 1 (climb) starting at t = 0.000 s: at t = ",
            "m, outside [-1000, 100000] m",
        ),
    ];
    // On a bound of the domain (the lowest initial height) a turn rounds to just past it: fine.
    let t = trajectory(
        "imu_rate_hz = 100.0\n[initial]\nlat_deg = 1.0\nlon_deg = 2.0\nalt_m = -1000\nspeed_m_s = 100\n\
         [[segment]]\nkind = \"turn\"\nheading_change_deg = 180\nbank_deg = 30\n",
    );
    assert!(!run(&mut TruthGenerator::new(&t).unwrap()).is_empty());
    for (body, start, end) in cases {
        let t = trajectory(&format!("imu_rate_hz = 100.0\n[initial]\nlon_deg = 2.0\nalt_m = 3.0\n{body}"));
        let mut g = TruthGenerator::new(&t).unwrap();
        let err = loop {
            match g.step() {
                Ok(Some(_)) => {}
                Ok(None) => panic!("{body}: generated to the end"),
                Err(e) => break e.to_string(),
            }
        };
        assert!(err.starts_with(start) && err.ends_with(end), "{body}\n gave {err}");
    }
}

/// The default 100 Hz generation (Butcher's RK6 in 10 ms steps, see `TruthGenerator::integrate`)
/// against the same trajectory at 1 kHz (classical RK4 in 1 ms steps, a different method on a
/// finer grid), its IMU samples averaged in tens: both integrate the same ODE, so they agree to
/// their truncation errors (RK4's at 1 ms: about 1.5e-13 m/s², 6e-15 rad/s).
#[test]
fn the_100_hz_rk6_steps_agree_with_1_khz_rk4_steps() {
    let t100 = trajectory(TURN);
    let t1k = trajectory(&TURN.replace("imu_rate_hz = 100.0", "imu_rate_hz = 1000.0"));
    let a = run(&mut TruthGenerator::new(&t100).unwrap());
    let b = run(&mut TruthGenerator::new(&t1k).unwrap());
    // Both end with the first sample at or after the end: the 100 Hz run up to 9 ms later.
    assert_eq!(a.len(), b.len().div_ceil(10));
    let averaged: Vec<(ImuSample, TruthSample)> = b
        .chunks_exact(10)
        .map(|tens| {
            let mean = |f: &dyn Fn(&ImuSample) -> [f64; 3]| -> [f64; 3] {
                std::array::from_fn(|i| tens.iter().map(|(s, _)| f(s)[i]).sum::<f64>() / 10.0)
            };
            let imu = ImuSample {
                gyro_rad_s: mean(&|s| s.gyro_rad_s),
                accel_m_s2: mean(&|s| s.accel_m_s2),
                ..tens[9].0
            };
            (imu, tens[9].1)
        })
        .collect();
    for ((_, ta), (_, tb)) in a.iter().zip(&averaged) {
        assert_eq!(ta.header.sim_time_ns, tb.header.sim_time_ns);
    }
    let Worst { gyro, accel, pos, vel, att } = worst(&a[..averaged.len()], &averaged);
    // Measured: 9.0e-15 rad/s, 3.5e-13 m/s², 7.1e-10 m (an ulp of latitude), 3.3e-13 m/s,
    // 1.1e-13 rad; RK4 in 10 ms steps would be 6e-11 rad/s and 1.5e-9 m/s² off.
    assert!(gyro < 2e-14 && accel < 1e-12, "gyro {gyro:e}, accel {accel:e}");
    assert!(pos < 2e-9 && vel < 1e-12 && att < 5e-13, "pos {pos:e} m, vel {vel:e} m/s, att {att:e} rad");
}
