//! Filter throughput on one core: prediction steps/s (one per IMU sample: bias removal, the INS
//! step, the accumulation for the covariance, and the covariance propagation every
//! `covariance_interval_s`, amortised) and updates/s (a position + velocity fix with lever arm:
//! propagation to the fix, Joseph update, feedback), on the ideal IMU of a manoeuvring flight at
//! 1 kHz with the ADIS16465's noise model, best of 5 rounds; the bare INS step for reference.
//!
//! Run: `cargo bench -p strapsim-ekf --bench ekf_steps`

use std::hint::black_box;
use std::time::Instant;

use strapsim_config::Source;
use strapsim_ekf::{Ekf, EkfConfig, ReceiverModel, SensorModel};
use strapsim_gnss::{GnssConfig, Receiver};
use strapsim_imu::ImuConfig;
use strapsim_ins::{Ins, InsConfig, SampleConvention, Scheme};
use strapsim_protocol::{GnssSample, SampleHeader, Stage, TruthSample};
use strapsim_truth::{TrajectoryDoc, TruthGenerator};

const FLIGHT: &str = r#"
imu_rate_hz = 1000.0
[initial]
lat_deg = 45.0
lon_deg = 7.0
alt_m = 1000.0
speed_m_s = 100.0
[[segment]]
kind = "turn"
heading_change_deg = 180.0
bank_deg = 25.0
[[segment]]
kind = "climb"
altitude_change_m = 300.0
pitch_deg = 6.0
[[segment]]
kind = "cruise"
duration_s = 60.0
"#;

const PERIOD_NS: i64 = 1_000_000;

fn main() {
    let t = TrajectoryDoc::parse(&Source::new("bench.toml", FLIGHT)).expect("valid trajectory");
    let mut g = TruthGenerator::new(&t).expect("flyable");
    let init = g.initial();
    let mut imu = Vec::new();
    let mut fixes: Vec<GnssSample> = Vec::new();
    let gnss = GnssConfig { lever_arm_m: [1.0, 0.0, -0.8], ..GnssConfig::preset("single-point").unwrap() };
    let mut rx = Receiver::new(&gnss, 1, 1000.0).expect("a receiver");
    rx.step(&init, &mut |f| fixes.push(f)).unwrap();
    let mut k = 1;
    while let Some((s, truth)) = g.step().expect("generates") {
        imu.push(s);
        let truth = TruthSample { header: SampleHeader::new(k, truth.header.sim_time_ns), ..truth };
        rx.step(&truth, &mut |f| fixes.push(f)).unwrap();
        k += 1;
    }
    let imu_cfg = ImuConfig::preset("adis16465").unwrap();
    let cfg = EkfConfig::default();
    let model = SensorModel::from_imu(&imu_cfg, &cfg);
    let receiver = ReceiverModel::from_gnss(&gnss);
    let filter = || Ekf::new(&init.state, 0, PERIOD_NS, &cfg, model, &receiver, 1);
    println!(
        "ekf_steps: {} IMU samples of a manoeuvring flight at 1 kHz, {} fixes, {} states, covariance every {} s, one core",
        imu.len(),
        fixes.len(),
        filter().dim(),
        cfg.covariance_interval_s
    );
    let best = |f: &mut dyn FnMut() -> f64| (0..5).map(|_| f()).fold(f64::INFINITY, f64::min);

    let ins_cfg = InsConfig {
        scheme: Scheme::Default,
        convention: SampleConvention::Interval,
        sample_period_ns: PERIOD_NS,
    };
    let ins_s = best(&mut || {
        let mut ins = Ins::new(&init.state, 0, ins_cfg);
        let start = Instant::now();
        for s in &imu {
            black_box(ins.step(black_box(s)).expect("valid sample"));
        }
        start.elapsed().as_secs_f64()
    });
    let predict_s = best(&mut || {
        let mut ekf = filter();
        let start = Instant::now();
        for s in &imu {
            black_box(ekf.predict(black_box(s)).expect("valid sample"));
        }
        start.elapsed().as_secs_f64()
    });
    // Updates alone: the same filter state each time, one fix after another at its time.
    let mut ekf = filter();
    for s in &imu[..1000] {
        ekf.predict(s).unwrap();
    }
    let fix =
        GnssSample { header: SampleHeader::new(1, 1_000_000_000), valid_time_ns: 1_000_000_000, ..fixes[1] };
    let n_upd = 20_000;
    let update_s = best(&mut || {
        let mut e = ekf.clone();
        let start = Instant::now();
        for _ in 0..n_upd {
            black_box(e.update(black_box(&fix)).expect("an update"));
        }
        start.elapsed().as_secs_f64()
    });
    let whole_s = best(&mut || {
        let mut ekf = filter();
        let mut next = fixes.iter().peekable();
        let start = Instant::now();
        for s in &imu {
            ekf.predict(s).unwrap();
            while let Some(f) = next.next_if(|f| f.header.sim_time_ns <= s.header.sim_time_ns) {
                black_box(ekf.update(f).unwrap());
            }
        }
        start.elapsed().as_secs_f64()
    });
    let n = imu.len() as f64;
    println!("  INS step alone:        {:.2} M steps/s ({:.0} ns/step)", n / ins_s / 1e6, 1e9 * ins_s / n);
    println!(
        "  EKF prediction:        {:.2} M steps/s ({:.0} ns/step)",
        n / predict_s / 1e6,
        1e9 * predict_s / n
    );
    println!(
        "  EKF update (pos + vel): {:.0} k updates/s ({:.1} µs/update)",
        n_upd as f64 / update_s / 1e3,
        1e6 * update_s / n_upd as f64
    );
    println!(
        "  whole filter, 1 kHz IMU + 1 Hz fixes: {:.2} M IMU samples/s ({:.0}x real time)",
        n / whole_s / 1e6,
        n / whole_s / 1000.0
    );
}
