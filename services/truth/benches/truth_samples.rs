//! Truth generator throughput on one core: samples/s (truth state + ideal IMU) for a
//! manoeuvring flight at 100 Hz (one RK6 step of 7 evaluations per sample) and at 1 kHz (one
//! RK4 step of 4), the median and the best of 15 passes.
//!
//! Run: `cargo bench -p strapsim-truth --bench truth_samples`

use std::hint::black_box;
use std::time::Instant;

use strapsim_config::Source;
use strapsim_truth::{TrajectoryDoc, TruthGenerator};

fn flight(rate_hz: f64) -> String {
    format!(
        "imu_rate_hz = {rate_hz}\n[initial]\nlat_deg = 45.0\nlon_deg = 7.0\nalt_m = 1000.0\nspeed_m_s = 100.0\n\
         [[segment]]\nkind = \"turn\"\nheading_change_deg = 180.0\nbank_deg = 25.0\n\
         [[segment]]\nkind = \"climb\"\naltitude_change_m = 300.0\npitch_deg = 6.0\n\
         [[segment]]\nkind = \"cruise\"\nduration_s = 60.0\n"
    )
}

/// Timed passes over the whole flight per rate.
const ROUNDS: usize = 15;

fn main() {
    println!("truth_samples: manoeuvring flight (turn, climb, cruise), one core");
    for rate in [100.0, 1000.0] {
        let text = flight(rate);
        let t = TrajectoryDoc::parse(&Source::new("bench.toml", &text)).expect("valid trajectory");
        let mut times = Vec::with_capacity(ROUNDS);
        let mut n = 0;
        for _ in 0..ROUNDS {
            let mut g = TruthGenerator::new(&t).expect("flyable");
            n = 0;
            let start = Instant::now();
            while let Some(s) = g.step().expect("generates") {
                black_box(s);
                n += 1;
            }
            times.push(start.elapsed().as_secs_f64());
        }
        times.sort_by(f64::total_cmp);
        let (best, median) = (times[0], times[ROUNDS / 2]);
        println!(
            "  {rate} Hz: {n} samples, {:.3} M samples/s median of {ROUNDS} rounds ({:.0} ns/sample), \
             best {:.3} M/s",
            n as f64 / median / 1e6,
            1e9 * median / n as f64,
            n as f64 / best / 1e6
        );
    }
}
