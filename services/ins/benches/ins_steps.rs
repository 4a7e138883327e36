//! INS throughput on one core: steps/s of the default and the first-order scheme over the ideal
//! IMU of a manoeuvring flight (turns, climb), after one warm-up pass, against
//! [`strapsim_ins::reference`] in alternating rounds of the same run.
//!
//! Run: `cargo bench -p strapsim-ins --bench ins_steps [-- default | first-order]`

use std::hint::black_box;
use std::time::Instant;

use strapsim_config::Source;
use strapsim_ins::{Ins, InsConfig, SampleConvention, Scheme, reference};
use strapsim_protocol::{ImuSample, NavSample};
use strapsim_truth::{TrajectoryDoc, TruthGenerator};

const FLIGHT: &str = r#"
imu_rate_hz = 100.0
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
kind = "turn"
heading_change_deg = -90.0
bank_deg = 20.0
[[segment]]
kind = "cruise"
duration_s = 300.0
"#;

const ROUNDS: usize = 7;
/// Steps per timed chunk: short enough (~0.5 ms) that most chunks run without a preemption on
/// a shared machine.
const CHUNK: usize = 2048;

/// Seconds per chunk of one pass of `step` over every sample.
fn time_chunks(imu: &[ImuSample], mut step: impl FnMut(&ImuSample) -> NavSample) -> Vec<f64> {
    imu.chunks(CHUNK)
        .map(|chunk| {
            let start = Instant::now();
            for s in chunk {
                black_box(step(black_box(s)));
            }
            start.elapsed().as_secs_f64()
        })
        .collect()
}

/// The pass time of the fastest round of each chunk, summed, and the median pass time.
fn summarize(rounds: &[Vec<f64>]) -> (f64, f64) {
    let best = (0..rounds[0].len()).map(|c| rounds.iter().map(|r| r[c]).fold(f64::INFINITY, f64::min)).sum();
    let mut totals: Vec<f64> = rounds.iter().map(|r| r.iter().sum()).collect();
    totals.sort_by(f64::total_cmp);
    (best, totals[totals.len() / 2])
}

fn main() {
    let t = TrajectoryDoc::parse(&Source::new("bench.toml", FLIGHT)).expect("valid trajectory");
    let mut g = TruthGenerator::new(&t).expect("flyable");
    let init = g.initial();
    let mut imu = Vec::new();
    while let Some((s, _)) = g.step().expect("generates") {
        imu.push(s);
    }
    let n = imu.len() as f64;
    println!("ins_steps: {} IMU samples of a manoeuvring flight at 100 Hz, one core", imu.len());
    // `cargo bench -p strapsim-ins --bench ins_steps -- first-order` runs one scheme only.
    let only: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with('-')).collect();
    for (name, scheme) in [("default", Scheme::Default), ("first-order", Scheme::FirstOrder)] {
        if !only.is_empty() && !only.iter().any(|o| o == name) {
            continue;
        }
        let config =
            InsConfig { scheme, convention: SampleConvention::Interval, sample_period_ns: 10_000_000 };
        // Warm-up, then the reference implementation and this crate's alternately, round by round.
        time_chunks(&imu, |s| Ins::new(&init.state, 0, config).step(s).expect("valid sample"));
        let (mut fast, mut slow) = (Vec::new(), Vec::new());
        for _ in 0..ROUNDS {
            let mut ins = reference::Ins::new(&init.state, 0, config);
            slow.push(time_chunks(&imu, |s| ins.step(s).expect("valid sample")));
            let mut ins = Ins::new(&init.state, 0, config);
            fast.push(time_chunks(&imu, |s| ins.step(s).expect("valid sample")));
        }
        let ((fast_best, fast_median), (slow_best, slow_median)) = (summarize(&fast), summarize(&slow));
        println!(
            "  {scheme:?}: {:.2} M steps/s ({:.1} ns/step); reference {:.2} M steps/s ({:.1} ns/step); \
             ratio {:.2} (fastest of {ROUNDS} alternating rounds per {CHUNK}-step chunk); \
             medians of the rounds {:.1} / {:.1} ns/step, ratio {:.2}",
            n / fast_best / 1e6,
            1e9 * fast_best / n,
            n / slow_best / 1e6,
            1e9 * slow_best / n,
            slow_best / fast_best,
            1e9 * fast_median / n,
            1e9 * slow_median / n,
            slow_median / fast_median
        );
    }
}
