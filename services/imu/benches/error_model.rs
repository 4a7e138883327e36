//! Throughput of the full error model on one core: `cargo bench -p strapsim-imu`.
//!
//! Method: the STIM300 preset with every other term switched on as well (temperature ramp with
//! bias and scale-factor polynomials, run-to-run bias, rate random walk, rate ramp,
//! g²-sensitivity, lever arm, quantization, range, one vibration sinusoid per triad), so each
//! sample draws 18 normal variates (white noise, Gauss–Markov and random walk on six axes).
//! Samples at 100 Hz from a ring of 4096 moving samples built before the clock starts (as they
//! sit in shared memory or a file buffer in a real run), so the temperature of the ramp changes
//! at every sample; each run processes N samples in one thread, `black_box` on input and
//! output; the best and median of R runs are printed as samples per second of the thread's CPU
//! time (Linux schedstat; wall time elsewhere), since the machine may be shared and wall time
//! would count other processes' slices.
//! `IMU_BENCH_BREAKDOWN=all` first prints the cost as the terms are switched on one by one;
//! `IMU_BENCH_SAMPLES=N` sets N (default 2·10⁷).

use std::hint::black_box;
use std::time::Instant;

use strapsim_imu::{ImuConfig, ImuErrorModel, Quantization, TemperatureProfile, Vibration};
use strapsim_protocol::{ImuSample, SampleHeader};

fn config() -> ImuConfig {
    let mut c = ImuConfig::preset("stim300").expect("preset");
    c.temperature = TemperatureProfile::Ramp { start_s: 0.0, duration_s: 3600.0, start_c: 20.0, end_c: 40.0 };
    for t in [&mut c.gyro.triad, &mut c.accel.triad] {
        t.rate_random_walk = [1e-6; 3];
        t.rate_ramp = [1e-9; 3];
        t.bias_temp_poly = [[1e-6, 1e-8, 1e-10]; 3];
        t.scale_factor_temp_poly = [[1e-5, 1e-7, 1e-9]; 3];
        t.bias_run_to_run = [1e-5; 3];
        t.quantization = Quantization::Increment([1e-7; 3]);
        t.vibration = vec![Vibration { frequency_hz: 31.0, amplitude: [1e-3; 3], phase_rad: [0.0; 3] }];
    }
    c.gyro.g2_sensitivity = [1e-7; 3];
    c.accel.lever_arm_m = [[0.01, 0.02, -0.01], [0.02, 0.01, 0.0], [0.0, -0.01, 0.03]];
    c
}

/// CPU time this thread has run, ns (Linux `/proc/thread-self/schedstat`), if available: unlike
/// wall time it excludes the time the scheduler gave to other processes on a shared machine.
fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat").ok()?.split_whitespace().next()?.parse().ok()
}

/// (best, median) samples per second of `runs` runs of `n` samples; per CPU second where the
/// thread's CPU time is available, else per wall second.
fn measure(cfg: &ImuConfig, n: u64, runs: usize) -> (f64, f64) {
    // The inputs are in memory before the clock starts, as they are in the shared-memory
    // segment or the file buffer of a real run: a ring of RING samples (the simulated time
    // wraps every RING samples, which changes no cost).
    const RING: usize = 4096;
    let period_ns = 10_000_000i64;
    let inputs: Vec<ImuSample> = (0..RING)
        .map(|k| {
            let t = k as f64 * 0.01;
            ImuSample {
                header: SampleHeader::new(k as u64, (k as i64 + 1) * period_ns),
                gyro_rad_s: [0.1 * t.sin(), -0.05, 0.02 * (3.0 * t).cos()],
                accel_m_s2: [0.3 * t.cos(), 0.1, -9.8 + 0.01 * t],
                temperature_c: 25.0,
            }
        })
        .collect();
    let mut rates = Vec::new();
    for _ in 0..runs {
        let mut m = ImuErrorModel::new(cfg, 1, 100.0).expect("model");
        let mut acc = 0.0;
        let cpu0 = thread_cpu_ns();
        let start = Instant::now();
        for k in 0..n {
            let out = m.process(black_box(&inputs[k as usize % RING]));
            acc += black_box(out).gyro_rad_s[0];
        }
        let wall = start.elapsed().as_secs_f64();
        let secs = match (cpu0, thread_cpu_ns()) {
            (Some(a), Some(b)) => (b - a) as f64 * 1e-9,
            _ => wall,
        };
        black_box(acc);
        rates.push(n as f64 / secs);
    }
    rates.sort_by(f64::total_cmp);
    (rates[runs - 1], rates[runs / 2])
}

fn main() {
    let n: u64 = std::env::var("IMU_BENCH_SAMPLES").ok().and_then(|s| s.parse().ok()).unwrap_or(20_000_000);
    let runs = 5;
    let full = config();
    if std::env::var_os("IMU_BENCH_BREAKDOWN").is_some() {
        let mut c = ImuConfig { temperature: TemperatureProfile::default(), ..full.clone() };
        let strip = |c: &mut ImuConfig, f: &dyn Fn(&mut strapsim_imu::TriadConfig)| {
            f(&mut c.gyro.triad);
            f(&mut c.accel.triad);
        };
        strip(&mut c, &|t| {
            t.white_noise = [0.0; 3];
            t.bias_instability = [0.0; 3];
            t.rate_random_walk = [0.0; 3];
            t.quantization = Quantization::Off;
            t.vibration.clear();
        });
        let mut steps: Vec<(&str, ImuConfig)> = vec![("deterministic terms only", c.clone())];
        strip(&mut c, &|t| t.white_noise = [1e-4; 3]);
        steps.push(("+ white noise", c.clone()));
        strip(&mut c, &|t| t.bias_instability = [1e-5; 3]);
        steps.push(("+ Gauss-Markov", c.clone()));
        strip(&mut c, &|t| t.rate_random_walk = [1e-6; 3]);
        steps.push(("+ rate random walk", c.clone()));
        strip(&mut c, &|t| t.quantization = Quantization::Increment([1e-7; 3]));
        steps.push(("+ quantization", c.clone()));
        steps.push(("+ vibration", ImuConfig { temperature: TemperatureProfile::default(), ..full.clone() }));
        let mut r = full.clone();
        r.gyro.triad.bias_temp_poly = [[0.0; 3]; 3];
        r.gyro.triad.scale_factor_temp_poly = [[0.0; 3]; 3];
        r.accel.triad.bias_temp_poly = [[0.0; 3]; 3];
        r.accel.triad.scale_factor_temp_poly = [[0.0; 3]; 3];
        steps.push(("+ temperature ramp", r));
        steps.push(("+ temperature polynomials (full)", full.clone()));
        let only: Option<usize> = std::env::var("IMU_BENCH_BREAKDOWN").ok().and_then(|s| s.parse().ok());
        for (i, (name, c)) in steps.iter().enumerate() {
            if only.is_some_and(|o| o != i) {
                continue;
            }
            let (best, _) = measure(c, n / 4, 3);
            println!("  {name:<40} {:>6.2} M samples/s ({:>5.1} ns/sample)", best / 1e6, 1e9 / best);
        }
        if only.is_some() {
            return;
        }
    }
    let shipped = ImuConfig::preset("stim300").expect("preset");
    let (best, _) = measure(&shipped, n / 4, 3);
    println!(
        "stim300 preset as shipped (white + Gauss-Markov, no quantization): {:.2} M samples/s",
        best / 1e6
    );
    let (best, median) = measure(&full, n, runs);
    println!(
        "imu error model (stim300 + every term, 100 Hz): {n} samples/run, {runs} runs, one thread: \
         best {:.2} M samples/s, median {:.2} M samples/s ({:.1} ns/sample best), per {} second",
        best / 1e6,
        median / 1e6,
        1e9 / best,
        if thread_cpu_ns().is_some() { "CPU" } else { "wall" }
    );
}
