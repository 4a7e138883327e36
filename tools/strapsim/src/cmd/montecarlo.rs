//! `strapsim montecarlo`: N seeds of a scenario's offline twin in parallel, the per-run error
//! metrics of every navigation topic, and the envelope (mean, ±1σ, ±3σ over the runs) of the
//! position, velocity and attitude errors vs time, with plots.
//!
//! Run k (0-based) is the scenario with seed `S + k` (wrapping), S the `--seed` or the
//! scenario's own: exactly `strapsim run SCENARIO --offline --seed S+k` (with the same
//! `--preset`, `--rate`, `--duration`), whose summary has the same metrics. Every stage that
//! draws random numbers (imu, gnss, ekf) derives its streams from that one seed.
//!
//! Determinism: each worker thread runs whole runs (single-threaded, the offline twin); the
//! main thread folds the runs into the envelope in seed order whatever finished first, so the
//! files are byte-identical for any `--jobs`. Memory: a worker holds one run's navigation and
//! truth rows; the envelope is a running Welford sum at the envelope times; at most 2 × J
//! finished runs wait for their turn (a worker does not start a run further ahead).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Condvar, Mutex, mpsc};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use strapsim_analysis::metrics::{Comparison, ErrorStats, QUANTITIES, compare, row_errors};
use strapsim_protocol::csv::StateRow;
use strapsim_protocol::{AnySample, PayloadKind, Topic};

use crate::args::Overrides;
use crate::chain::{Chain, run_twin};
use crate::progress::{Progress, Unit};
use crate::report::MetricReport;
use crate::scenario::Scenario;

#[derive(Debug, Args)]
#[command(after_long_help = "\
Run k (0-based) uses seed S+k, S the --seed or the scenario's seed: `strapsim run SCENARIO
--offline --seed S+k` (with the same --preset/--rate/--duration) reproduces it alone. Writes
into --out: runs.csv and runs.json (per run and navigation topic: RMSE, max |error| and final
error of the position, velocity and attitude errors), envelope.csv (per topic and envelope
time: mean, σ, mean ± σ and mean ± 3σ over the runs of every error) and the plots
envelope_<topic>_{position,velocity,attitude}.svg. The files are identical for any --jobs.")]
pub struct MonteCarloArgs {
    /// A built-in scenario (see `strapsim scenarios`) or a TOML file.
    pub scenario: String,
    /// Number of runs (seeds S, S+1, ...), at most 1000000.
    #[arg(long, value_name = "N")]
    pub runs: u64,
    /// Runs at a time, one thread each [default: the number of CPUs].
    #[arg(long, value_name = "J")]
    pub jobs: Option<usize>,
    /// The output folder [default: runs/montecarlo-<scenario>-<S>-<N>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Envelope times per second of simulation time: the first navigation row of each interval
    /// of 1/HZ s.
    #[arg(long, value_name = "HZ", default_value_t = 10.0)]
    pub envelope_rate: f64,
    /// --seed is the first run's seed.
    #[command(flatten)]
    pub overrides: Overrides,
}

/// The errors of the envelope, as indices into [`QUANTITIES`].
const ENVELOPE: [usize; 11] = [3, 4, 5, 7, 8, 9, 10, 11, 12, 6, 13];
const NE: usize = ENVELOPE.len();

/// The per-run columns of runs.csv: quantities of [`QUANTITIES`] plus `velocity_m_s`, the norm
/// of the velocity error.
const RUN_COLUMNS: [&str; 10] = [
    "horizontal_m",
    "alt_m",
    "velocity_m_s",
    "vel_n_m_s",
    "vel_e_m_s",
    "vel_d_m_s",
    "attitude_deg",
    "roll_deg",
    "pitch_deg",
    "yaw_deg",
];

/// The most runs (their metrics stay in memory, about 2 KiB a run and topic).
const MAX_RUNS: u64 = 1_000_000;
/// The most worker threads.
const MAX_JOBS: usize = 1024;

/// Sample paths kept for the plots (the first runs by seed).
const PATHS: usize = 10;

/// One navigation topic of one run.
#[derive(Debug)]
struct TopicRun {
    comparison: Comparison,
    velocity: ErrorStats,
    /// Envelope times, ns.
    times_ns: Vec<i64>,
    errors: Vec<[f64; NE]>,
}

#[derive(Debug)]
struct RunOut {
    seed: u64,
    topics: Vec<TopicRun>,
}

/// Runs `base` with `seed` through the offline twin and measures every navigation topic.
fn one_run(base: &Scenario, chain: &Chain, navs: &[Topic], seed: u64, step_ns: i64) -> Result<RunOut> {
    let mut scenario = base.clone();
    scenario.seed = seed;
    let mut truth: Vec<StateRow> = Vec::new();
    let mut nav: Vec<Vec<StateRow>> = vec![Vec::new(); navs.len()];
    let mut sink = |topic: Topic, sample: &AnySample| -> Result<()> {
        if sample.header().is_end_of_stream() {
            return Ok(());
        }
        match sample {
            AnySample::Truth(s) if topic == Topic::TRUTH => {
                truth.push(strapsim_nav::row_from_wire(s.header.seq, s.header.sim_time_ns, &s.state));
            }
            AnySample::Nav(s) => {
                if let Some(i) = navs.iter().position(|&t| t == topic) {
                    nav[i].push(strapsim_nav::row_from_wire(s.header.seq, s.header.sim_time_ns, &s.state));
                }
            }
            _ => {}
        }
        Ok(())
    };
    let (_, interrupted) = run_twin(&scenario, chain, false, &mut sink, &mut |_| {})?;
    if interrupted {
        bail!("interrupted");
    }
    let topics = nav.iter().map(|rows| measure(rows, &truth, step_ns)).collect();
    Ok(RunOut { seed, topics })
}

/// The metrics of `est` against `truth`, and the errors at the envelope times (the first
/// matched row of every interval of `step_ns`).
fn measure(est: &[StateRow], truth: &[StateRow], step_ns: i64) -> TopicRun {
    let comparison = compare(est, truth);
    // The norm of the velocity error, with the statistics `compare` gives its quantities.
    let mut velocity = strapsim_analysis::metrics::Accumulator::default();
    let (mut times_ns, mut errors) = (Vec::new(), Vec::new());
    let mut last_bin = None;
    let (mut i, mut j) = (0, 0);
    while i < est.len() && j < truth.len() {
        let (a, b) = (&est[i], &truth[j]);
        match a.sim_time_ns.cmp(&b.sim_time_ns) {
            core::cmp::Ordering::Less => i += 1,
            core::cmp::Ordering::Greater => j += 1,
            core::cmp::Ordering::Equal => {
                let e = row_errors(a, b);
                let dv = (0..3).map(|k| (a.vel_ned_m_s[k] - b.vel_ned_m_s[k]).powi(2)).sum::<f64>().sqrt();
                velocity.push(dv, a.time_s());
                let bin = a.sim_time_ns.div_euclid(step_ns);
                if last_bin != Some(bin) {
                    last_bin = Some(bin);
                    times_ns.push(a.sim_time_ns);
                    errors.push(ENVELOPE.map(|q| e[q]));
                }
                i += 1;
                j += 1;
            }
        }
    }
    TopicRun { comparison, velocity: velocity.finish(), times_ns, errors }
}

/// Welford's running mean and sum of squared deviations per envelope time, folded run by run.
#[derive(Debug, Default)]
struct Envelope {
    runs: u64,
    times_ns: Vec<i64>,
    mean: Vec<[f64; NE]>,
    m2: Vec<[f64; NE]>,
    /// The first runs' errors, for the plots.
    paths: Vec<Vec<[f64; NE]>>,
}

impl Envelope {
    fn push(&mut self, r: &TopicRun, seed: u64) -> Result<()> {
        if self.runs == 0 {
            self.times_ns.clone_from(&r.times_ns);
            self.mean = vec![[0.0; NE]; r.times_ns.len()];
            self.m2 = vec![[0.0; NE]; r.times_ns.len()];
        } else if self.times_ns != r.times_ns {
            bail!(
                "seed {seed}: its navigation rows are at other times than the first run's ({} envelope \
                 times, the first run {}); a Monte Carlo needs one time grid",
                r.times_ns.len(),
                self.times_ns.len()
            );
        }
        self.runs += 1;
        let n = self.runs as f64;
        for ((m, s), x) in self.mean.iter_mut().zip(&mut self.m2).zip(&r.errors) {
            for q in 0..NE {
                let d = x[q] - m[q];
                m[q] += d / n;
                s[q] += d * (x[q] - m[q]);
            }
        }
        if self.paths.len() < PATHS {
            self.paths.push(r.errors.clone());
        }
        Ok(())
    }

    /// The sample standard deviation over the runs (n − 1; 0 for one run).
    fn std(&self, k: usize, q: usize) -> f64 {
        if self.runs < 2 { 0.0 } else { (self.m2[k][q] / (self.runs - 1) as f64).sqrt() }
    }
}

/// Everything folded so far, in seed order.
#[derive(Debug)]
struct Totals {
    navs: Vec<Topic>,
    envelopes: Vec<Envelope>,
    runs: Vec<RunOut>,
}

impl Totals {
    fn push(&mut self, mut r: RunOut) -> Result<()> {
        for (env, t) in self.envelopes.iter_mut().zip(&r.topics) {
            env.push(t, r.seed)?;
        }
        // The envelope has what it needs: keep the metrics only.
        for t in &mut r.topics {
            t.times_ns = Vec::new();
            t.errors = Vec::new();
        }
        self.runs.push(r);
        Ok(())
    }
}

pub fn run(a: &MonteCarloArgs) -> Result<()> {
    strapsim_bus::init();
    if !(1..=MAX_RUNS).contains(&a.runs) {
        bail!("--runs: expected at least 1 and at most {MAX_RUNS} runs, found {}", a.runs);
    }
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let jobs = match a.jobs {
        Some(j) if !(1..=MAX_JOBS).contains(&j) => {
            bail!("--jobs: expected at least 1 and at most {MAX_JOBS} threads, found {j}")
        }
        Some(j) => j,
        None => cpus,
    };
    if !(a.envelope_rate.is_finite() && a.envelope_rate > 0.0 && a.envelope_rate <= 1e6) {
        bail!("--envelope-rate: expected a rate in (0, 1e6] Hz, found {}", crate::args::num(a.envelope_rate));
    }
    let step_ns = ((1e9 / a.envelope_rate).round() as i64).max(1);
    let scenario = Scenario::load_with(&a.scenario, &a.overrides)?;
    let chain = Chain::of(&scenario)?;
    let seeded = ["imu", "gnss", "ekf"];
    if !chain.members.iter().any(|m| seeded.contains(&m.name())) {
        bail!(
            "scenario {} has no stage that draws random numbers (imu, gnss, ekf): every seed gives the same \
             run. Give its IMU errors with --preset NAME (see `strapsim presets`) or an [imu] table",
            scenario.name
        );
    }
    let navs: Vec<Topic> = chain.topics.iter().copied().filter(|t| t.payload() == PayloadKind::Nav).collect();
    if navs.is_empty() || !chain.topics.contains(&Topic::TRUTH) {
        bail!(
            "scenario {}: its chain publishes no navigation topic to compare with the truth",
            scenario.name
        );
    }
    let first_seed = scenario.seed;
    let dir = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("montecarlo-{}-{first_seed}-{}", scenario.name, a.runs))
    });
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("cannot create the output folder {}", dir.display()))?;

    let start = Instant::now();
    let jobs = jobs.min(usize::try_from(a.runs).unwrap_or(usize::MAX));
    let totals = run_all(&scenario, &chain, &navs, a.runs, jobs, step_ns)?;
    let wall = start.elapsed().as_secs_f64();
    let usage = crate::procs::own_usage("montecarlo");

    write_runs_csv(&dir.join("runs.csv"), &totals)?;
    write_runs_json(&dir.join("runs.json"), &scenario, a, &totals, step_ns)?;
    write_envelope_csv(&dir.join("envelope.csv"), &totals)?;
    for (t, env) in totals.navs.iter().zip(&totals.envelopes) {
        crate::envelope_plot::envelope_plots(&dir, *t, &scenario.name, env_view(env))?;
    }
    out!("{}", summary_text(&scenario, &totals, first_seed));
    note!(
        "strapsim montecarlo: {} runs ({} at a time on {cpus} CPUs) in {wall:.3} s wall, {:.3} s CPU \
         (user {:.3} + sys {:.3}): CPU/wall {:.2}; -> {}",
        a.runs,
        jobs,
        usage.cpu_s,
        usage.user_s,
        usage.sys_s,
        usage.cpu_s / wall,
        dir.display()
    );
    Ok(())
}

/// Runs every seed on `jobs` threads and folds the runs in seed order.
fn run_all(
    scenario: &Scenario,
    chain: &Chain,
    navs: &[Topic],
    runs: u64,
    jobs: usize,
    step_ns: i64,
) -> Result<Totals> {
    let mut totals = Totals {
        navs: navs.to_vec(),
        envelopes: navs.iter().map(|_| Envelope::default()).collect(),
        runs: Vec::new(),
    };
    let window = 2 * jobs as u64;
    let next = AtomicU64::new(0);
    let failed = AtomicBool::new(false);
    let folded = (Mutex::new(0u64), Condvar::new());
    let bar = Progress::new("montecarlo", runs, Unit::Runs);
    let mut error: Option<anyhow::Error> = None;
    std::thread::scope(|sc| {
        let (tx, rx) = mpsc::channel::<(u64, Result<RunOut>)>();
        for _ in 0..jobs {
            let tx = tx.clone();
            let (next, failed, folded) = (&next, &failed, &folded);
            sc.spawn(move || {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= runs || failed.load(Ordering::Relaxed) {
                        break;
                    }
                    {
                        let mut done = folded.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                        while k >= *done + window && !failed.load(Ordering::Relaxed) {
                            done = folded.1.wait(done).unwrap_or_else(std::sync::PoisonError::into_inner);
                        }
                    }
                    let seed = scenario.seed.wrapping_add(k);
                    let r = one_run(scenario, chain, navs, seed, step_ns)
                        .with_context(|| format!("run {k} (seed {seed})"));
                    if tx.send((k, r)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut pending: BTreeMap<u64, Result<RunOut>> = BTreeMap::new();
        let mut done = 0u64;
        for (k, r) in rx {
            pending.insert(k, r);
            while error.is_none() {
                let Some(r) = pending.remove(&done) else { break };
                if let Err(e) = r.and_then(|r| totals.push(r)) {
                    error = Some(e);
                    failed.store(true, Ordering::Relaxed);
                }
                done += 1;
                bar.set(done);
                *folded.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner) = done;
                folded.1.notify_all();
            }
            if error.is_some() {
                folded.1.notify_all();
            }
        }
    });
    drop(bar);
    match error {
        Some(e) if strapsim_bus::stop_requested() => Err(e.context(format!(
            "interrupted by {} after {} of {runs} runs (nothing written)",
            strapsim_bus::stop_signal().map_or("a stop request", crate::procs::signal_name),
            totals.runs.len()
        ))),
        Some(e) => Err(e),
        None => Ok(totals),
    }
}

/// A number as CSV text: the shortest form that reads back as the same number.
fn f(x: f64) -> String {
    format!("{x:?}")
}

/// The statistics of a runs.csv column.
fn stats<'a>(t: &'a TopicRun, q: &str) -> &'a ErrorStats {
    if q == "velocity_m_s" { &t.velocity } else { t.comparison.get(q).expect("a compared quantity") }
}

fn write_runs_csv(path: &Path, totals: &Totals) -> Result<()> {
    let mut text = String::from("run,seed,topic,rows_matched");
    for q in RUN_COLUMNS {
        let _ = write!(text, ",{q}_rmse,{q}_max_abs,{q}_final");
    }
    text.push('\n');
    for (k, r) in totals.runs.iter().enumerate() {
        for (topic, t) in totals.navs.iter().zip(&r.topics) {
            let _ = write!(text, "{k},{},{topic},{}", r.seed, t.comparison.rows_matched);
            for q in RUN_COLUMNS {
                let s = stats(t, q);
                let _ = write!(text, ",{},{},{}", f(s.rmse), f(s.max_abs), f(s.final_error));
            }
            text.push('\n');
        }
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// `strapsim.montecarlo/1`: runs.json.
#[derive(Debug, Serialize)]
struct MonteCarloReport {
    schema: &'static str,
    scenario: String,
    /// The `--preset` override, if any.
    preset: Option<&'static str>,
    imu_rate_hz: f64,
    first_seed: u64,
    /// How run k's seed derives from `first_seed`.
    seed_rule: &'static str,
    runs: u64,
    envelope_step_s: f64,
    topics: Vec<String>,
    /// Per navigation topic, per quantity: the statistics over the runs.
    over_runs: BTreeMap<String, BTreeMap<String, OverRuns>>,
    per_run: Vec<RunReport>,
}

/// A quantity's per-run figures across the runs.
#[derive(Debug, Serialize)]
struct OverRuns {
    rmse_mean: f64,
    rmse_std: f64,
    rmse_max: f64,
    final_mean: f64,
    final_std: f64,
    max_abs_max: f64,
}

#[derive(Debug, Serialize)]
struct RunReport {
    run: u64,
    seed: u64,
    /// Per navigation topic.
    topics: BTreeMap<String, TopicReport>,
}

#[derive(Debug, Serialize)]
struct TopicReport {
    rows_matched: u64,
    first_time_s: f64,
    last_time_s: f64,
    /// Per quantity (those of `strapsim compare`, plus `velocity_m_s`), sorted by name.
    metrics: BTreeMap<String, MetricReport>,
}

/// Every quantity of a topic run: `compare`'s and `velocity_m_s`.
fn all_metrics(t: &TopicRun) -> BTreeMap<String, MetricReport> {
    let mut m: BTreeMap<String, MetricReport> =
        t.comparison.metrics.iter().map(|(q, s)| (q.clone(), MetricReport::from(s))).collect();
    m.insert("velocity_m_s".into(), MetricReport::from(&t.velocity));
    m
}

/// Mean and sample standard deviation of `xs`, in order.
fn mean_std(xs: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut n, mut mean, mut m2) = (0.0, 0.0, 0.0);
    for x in xs {
        n += 1.0;
        let d = x - mean;
        mean += d / n;
        m2 += d * (x - mean);
    }
    (mean, if n > 1.0 { (m2 / (n - 1.0)).sqrt() } else { 0.0 })
}

fn over_runs(totals: &Totals, i: usize) -> BTreeMap<String, OverRuns> {
    let mut names: Vec<&str> = QUANTITIES.to_vec();
    names.push("velocity_m_s");
    names
        .into_iter()
        .map(|q| {
            let each = || totals.runs.iter().map(|r| stats(&r.topics[i], q));
            let (rmse_mean, rmse_std) = mean_std(each().map(|s| s.rmse));
            let (final_mean, final_std) = mean_std(each().map(|s| s.final_error));
            let o = OverRuns {
                rmse_mean,
                rmse_std,
                rmse_max: each().map(|s| s.rmse).fold(0.0, f64::max),
                final_mean,
                final_std,
                max_abs_max: each().map(|s| s.max_abs).fold(0.0, f64::max),
            };
            (q.to_owned(), o)
        })
        .collect()
}

fn write_runs_json(
    path: &Path,
    s: &Scenario,
    a: &MonteCarloArgs,
    totals: &Totals,
    step_ns: i64,
) -> Result<()> {
    let report = MonteCarloReport {
        schema: "strapsim.montecarlo/1",
        scenario: s.name.clone(),
        preset: s.imu_preset,
        imu_rate_hz: s.trajectory.imu_rate_hz,
        first_seed: s.seed,
        seed_rule: "run k (0-based) has seed first_seed + k (mod 2^64): strapsim run SCENARIO --offline --seed SEED",
        runs: a.runs,
        envelope_step_s: step_ns as f64 / 1e9,
        topics: totals.navs.iter().map(|t| t.as_str().to_owned()).collect(),
        over_runs: totals
            .navs
            .iter()
            .enumerate()
            .map(|(i, t)| (t.as_str().to_owned(), over_runs(totals, i)))
            .collect(),
        per_run: totals
            .runs
            .iter()
            .enumerate()
            .map(|(k, r)| RunReport {
                run: k as u64,
                seed: r.seed,
                topics: totals
                    .navs
                    .iter()
                    .zip(&r.topics)
                    .map(|(topic, t)| {
                        let c = &t.comparison;
                        let tr = TopicReport {
                            rows_matched: c.rows_matched,
                            first_time_s: c.first_time_s,
                            last_time_s: c.last_time_s,
                            metrics: all_metrics(t),
                        };
                        (topic.as_str().to_owned(), tr)
                    })
                    .collect(),
            })
            .collect(),
    };
    crate::report::write_json(path, &report)
}

/// The envelope's quantity names, in column order.
fn envelope_names() -> [&'static str; NE] {
    ENVELOPE.map(|q| QUANTITIES[q])
}

fn write_envelope_csv(path: &Path, totals: &Totals) -> Result<()> {
    let mut text = String::from("topic,time_s,runs");
    for q in envelope_names() {
        let _ = write!(
            text,
            ",{q}_mean,{q}_std,{q}_mean_minus_3sigma,{q}_mean_minus_1sigma,{q}_mean_plus_1sigma,{q}_mean_plus_3sigma"
        );
    }
    text.push('\n');
    for (topic, env) in totals.navs.iter().zip(&totals.envelopes) {
        for (k, &t) in env.times_ns.iter().enumerate() {
            let _ = write!(text, "{topic},{},{}", f(strapsim_protocol::ns_to_s(t)), env.runs);
            for q in 0..NE {
                let (m, s) = (env.mean[k][q], env.std(k, q));
                let _ = write!(
                    text,
                    ",{},{},{},{},{},{}",
                    f(m),
                    f(s),
                    f(m - 3.0 * s),
                    f(m - s),
                    f(m + s),
                    f(m + 3.0 * s)
                );
            }
            text.push('\n');
        }
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// What the plots need of an envelope.
fn env_view(env: &Envelope) -> crate::envelope_plot::EnvelopeView<'_> {
    crate::envelope_plot::EnvelopeView {
        runs: env.runs,
        names: envelope_names().to_vec(),
        time_s: env.times_ns.iter().map(|&t| strapsim_protocol::ns_to_s(t)).collect(),
        mean: (0..env.times_ns.len()).map(|k| env.mean[k].to_vec()).collect(),
        std: (0..env.times_ns.len()).map(|k| (0..NE).map(|q| env.std(k, q)).collect()).collect(),
        paths: env.paths.iter().map(|p| p.iter().map(|e| e.to_vec()).collect()).collect(),
    }
}

/// The table printed at the end: per topic and quantity, RMSE and final error over the runs.
fn summary_text(s: &Scenario, totals: &Totals, first_seed: u64) -> String {
    let n = totals.runs.len();
    let mut text = format!(
        "montecarlo {}: {n} runs, seeds {first_seed}..={}{}\n",
        s.name,
        first_seed.wrapping_add(n as u64 - 1),
        s.imu_preset.map_or(String::new(), |p| format!(", IMU preset {p}"))
    );
    for (i, topic) in totals.navs.iter().enumerate() {
        let o = over_runs(totals, i);
        let _ = write!(
            text,
            "\n{topic}:\n{:<14} {:>12} {:>12} {:>12} {:>12} {:>12}\n",
            "error", "rmse_mean", "rmse_std", "final_mean", "final_std", "max_abs_max"
        );
        for q in RUN_COLUMNS {
            let r = &o[q];
            let _ = writeln!(
                text,
                "{q:<14} {:>12.4e} {:>12.4e} {:>12.4e} {:>12.4e} {:>12.4e}",
                r.rmse_mean, r.rmse_std, r.final_mean, r.final_std, r.max_abs_max
            );
        }
    }
    text
}
