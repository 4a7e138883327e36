//! The bound between [`strapsim_ins::Ins`] and the one-call-per-equation
//! [`strapsim_ins::reference::Ins`]: both fed the ideal IMU of the built-in scenarios (the demo at
//! its 100 Hz, the demo for 1 h at 100 Hz, the demo for 10 min at 1 kHz, and the other built-in
//! scenarios at their rates), compared at every sample, with every sample convention and scheme.
//!
//! The bound, 1e-12 relative, with these scales:
//! - horizontal position: the latitude difference and the longitude difference times cos φ, in
//!   rad, i.e. relative to the Earth's radius (1e-12 rad ≈ 6.4 µm);
//! - height: |Δh| / (|h| + 1 m);
//! - velocity: |Δv| / (|v| + 1 m/s), |·| the Euclidean norm of the NED vector;
//! - attitude: the rotation angle between the two attitudes, rad (relative to 1 rad).

use strapsim_config::Source;
use strapsim_ins::{Ins, InsConfig, SampleConvention, Scheme, reference};
use strapsim_nav::frame::Attitude;
use strapsim_protocol::NavState;
use strapsim_truth::{TrajectoryDoc, TruthGenerator};

const BOUND: f64 = 1e-12;

/// The trajectory part of a scenario file: `imu_rate_hz`, `[initial]` and the segments (the
/// other keys and tables are the scenario's, not the trajectory's).
fn trajectory_text(scenario: &str) -> String {
    let mut out = String::new();
    let mut keep = true;
    for line in scenario.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            keep = t == "[initial]" || t == "[[segment]]";
        } else if !keep || t.is_empty() || t.starts_with('#') {
            continue;
        }
        let top_level = !out.contains('[');
        if keep && (!top_level || t.starts_with('[') || t.starts_with("imu_rate_hz")) {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// Worst relative differences over a run: horizontal, height, velocity, attitude.
#[derive(Debug, Default, Clone, Copy)]
struct Worst([f64; 4]);

impl Worst {
    fn add(&mut self, a: &NavState, b: &NavState) {
        let horizontal = (a.lat_rad - b.lat_rad).abs().max((a.lon_rad - b.lon_rad).abs() * b.lat_rad.cos());
        let height = (a.alt_m - b.alt_m).abs() / (b.alt_m.abs() + 1.0);
        let dv = (0..3).map(|i| (a.vel_ned_m_s[i] - b.vel_ned_m_s[i]).powi(2)).sum::<f64>().sqrt();
        let speed = b.vel_ned_m_s.iter().map(|v| v * v).sum::<f64>().sqrt();
        let velocity = dv / (speed + 1.0);
        let attitude = Attitude::from_wxyz(a.q_nb).angle_to(&Attitude::from_wxyz(b.q_nb));
        for (w, x) in self.0.iter_mut().zip([horizontal, height, velocity, attitude]) {
            *w = w.max(x);
        }
    }
}

fn run(name: &str, scenario: &str, rate_hz: Option<f64>, duration_s: Option<f64>) -> Vec<(String, Worst)> {
    let mut text = trajectory_text(scenario);
    if let Some(r) = rate_hz {
        text = text
            .lines()
            .map(|l| if l.starts_with("imu_rate_hz") { format!("imu_rate_hz = {r}") } else { l.to_string() })
            .collect::<Vec<_>>()
            .join("\n");
    }
    let t = TrajectoryDoc::parse(&Source::new(name, &text)).expect("a valid trajectory");
    let mut g = TruthGenerator::new(&t).expect("flyable");
    if let Some(d) = duration_s {
        g = g.with_duration(d);
    }
    let period_ns = g.period_ns();
    let init = g.initial().state;
    let mut imu = Vec::new();
    while let Some((s, _)) = g.step().expect("generates") {
        imu.push(s);
    }
    let mut out = Vec::new();
    for scheme in [Scheme::Default, Scheme::FirstOrder] {
        for convention in [SampleConvention::Interval, SampleConvention::Instantaneous] {
            let config = InsConfig { scheme, convention, sample_period_ns: period_ns };
            // Instantaneous samples start their interval at their own stamp.
            let t0 = if convention == SampleConvention::Instantaneous { period_ns } else { 0 };
            let mut fast = Ins::new(&init, t0, config);
            let mut slow = reference::Ins::new(&init, t0, config);
            let mut worst = Worst::default();
            for s in &imu {
                let a = fast.step(s).expect("a valid sample");
                let b = slow.step(s).expect("a valid sample");
                assert_eq!(a.header, b.header);
                worst.add(&a.state, &b.state);
            }
            out.push((format!("{name} {scheme:?} {convention:?}"), worst));
        }
    }
    out
}

/// The demo's own duration (its `duration_s`, which cuts its last segment).
const DEMO_DURATION_S: f64 = 600.0;

fn check(results: Vec<(String, Worst)>) {
    for (what, w) in &results {
        let [h, v, vel, att] = w.0;
        eprintln!(
            "{what}: horizontal {h:.2e} rad, height {v:.2e}, velocity {vel:.2e}, attitude {att:.2e} rad"
        );
    }
    for (what, w) in &results {
        assert!(w.0.iter().all(|&x| x <= BOUND), "{what}: {:?} exceeds {BOUND}", w.0);
    }
}

const DEMO: &str = include_str!("../../../scenarios/demo.toml");

#[test]
fn the_demo_at_100_hz_stays_within_the_bound() {
    assert!(DEMO.contains(&format!("\nduration_s = {DEMO_DURATION_S:?}\n")));
    check(run("demo.toml", DEMO, None, Some(DEMO_DURATION_S)));
}

#[test]
fn the_demo_for_an_hour_at_100_hz_stays_within_the_bound() {
    check(run("demo.toml", DEMO, Some(100.0), Some(3600.0)));
}

#[test]
fn the_demo_for_ten_minutes_at_1_khz_stays_within_the_bound() {
    check(run("demo.toml", DEMO, Some(1000.0), Some(600.0)));
}

#[test]
fn the_other_built_in_scenarios_stay_within_the_bound() {
    let mut all = Vec::new();
    for (name, text) in [
        ("straight.toml", include_str!("../../../scenarios/straight.toml")),
        ("heading-altitude.toml", include_str!("../../../scenarios/heading-altitude.toml")),
        ("turn180.toml", include_str!("../../../scenarios/turn180.toml")),
        ("turn180-pitch-up.toml", include_str!("../../../scenarios/turn180-pitch-up.toml")),
    ] {
        all.extend(run(name, text, None, None));
    }
    check(all);
}

#[test]
fn the_trajectory_text_keeps_the_rate_the_initial_state_and_the_segments() {
    let t = trajectory_text(
        "name = \"x\"\nseed = 3\nimu_rate_hz = 50.0\n[initial]\nlat_deg = 1.0\n[imu]\npreset = \"y\"\n\
         [[segment]]\nkind = \"cruise\"\n",
    );
    assert_eq!(t, "imu_rate_hz = 50.0\n[initial]\nlat_deg = 1.0\n[[segment]]\nkind = \"cruise\"\n");
}
