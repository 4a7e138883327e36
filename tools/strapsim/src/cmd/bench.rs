//! `strapsim bench chain`: as-fast-as-possible throughput of the live chain, next to the bare
//! iceoryx2 hop it is built on, measured in the same invocation on the same machine.
//!
//! - Hop: one publisher process → one subscriber process, the bus's lossless settings (safe
//!   overflow off, retry until delivered, buffer 1024, notifications every 128 samples, WaitSet
//!   wake-ups), `ImuSample` payloads, no computation.
//! - Chain: `strapsim run straight --rate 1000` with `--record nav --format raw`:
//!   truth → ins → recorder as separate processes.
//!
//! `strapsim bench record`: the demo chain as fast as possible recording CSV (every topic, and
//! the five topics without the IMU error terms), next to the same bare hop, medians of rounds.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use serde::{Deserialize, Serialize};
use strapsim_bus::pacing::{Monotonic, Pacer};
use strapsim_bus::{
    Bus, BusError, DEFAULT_NOTIFY_BATCH, Flow, SinkEvent, SinkOptions, WaitStrategy, chain_port, mono_ns,
    run_sink,
};
use strapsim_protocol::{ImuSample, SampleHeader, SeqCheck, Topic};

use crate::procs;
use crate::report::RunSummary;

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Live chain throughput (truth → ins → recorder) next to the bare iceoryx2 hop.
    Chain(ChainArgs),
    /// The demo chain (truth → imu → denoise → ins → recorder) recording as CSV, every topic and
    /// the five of the plain chain, next to the bare iceoryx2 hop; medians of several rounds.
    Record(RecordBenchArgs),
    /// What consumers and signals cost a run: a tap that never reads, a lossless consumer that
    /// stops, a stopped stage, a killed launcher, Ctrl-C in every mode.
    Faults(FaultsArgs),
    /// (internal) the subscriber process of the hop benchmark.
    #[command(hide = true)]
    HopSub {
        #[arg(long)]
        run: String,
    },
    /// (internal) the paced publisher of the latency baseline.
    #[command(hide = true)]
    HopPub {
        #[arg(long)]
        run: String,
        #[arg(long)]
        rate: f64,
        #[arg(long)]
        samples: u64,
    },
    /// The bare Zenoh hop's publisher (for `latency --via zenoh`): `samples` nav samples put on
    /// `strapsim/v1/<run>/nav` at `rate`, one put each, once a subscriber matches.
    #[cfg(feature = "zenoh")]
    ZenohPub {
        #[arg(long)]
        run: String,
        #[arg(long, value_name = "ENDPOINT")]
        connect: String,
        #[arg(long)]
        rate: f64,
        #[arg(long)]
        samples: u64,
    },
}

#[derive(Debug, Args)]
pub struct ChainArgs {
    /// Samples to push through.
    #[arg(long, default_value_t = 2_000_000)]
    pub samples: u64,
    /// Scratch folder for the run.
    #[arg(long, default_value = "runs")]
    pub dir: PathBuf,
}

pub fn run(c: &BenchCommand) -> Result<()> {
    match c {
        BenchCommand::Chain(a) => chain(a),
        BenchCommand::Record(a) => record(a),
        BenchCommand::Faults(a) => faults(a),
        BenchCommand::HopSub { run } => hop_subscriber(run),
        BenchCommand::HopPub { run, rate, samples } => hop_publisher(run, *rate, *samples),
        #[cfg(feature = "zenoh")]
        BenchCommand::ZenohPub { run, connect, rate, samples } => {
            zenoh_publisher(run, connect, *rate, *samples)
        }
    }
}

/// What the hop subscriber reports on stdout.
#[derive(Debug, Serialize, Deserialize)]
struct HopResult {
    received: u64,
    seconds: f64,
}

/// Receives the hop publisher's samples (checking their sequence) and prints what it saw.
fn hop_subscriber(run: &str) -> Result<()> {
    let bus = Bus::new(run, "bench-sub")?;
    let sub = bus.inlet(Topic::IMU_IDEAL, &chain_port("bench"), true)?;
    let mut seq = SeqCheck::from_start();
    let mut start = None;
    let opts = SinkOptions { strategy: WaitStrategy::Event, check_upstream: false };
    run_sink(&[sub.as_ref()], &opts, |e| -> Result<Flow> {
        if let SinkEvent::Sample { sample, .. } = e {
            seq.check(sample.header().seq).context("topic imu/ideal")?;
            start.get_or_insert_with(Instant::now);
        }
        Ok(Flow::Continue)
    })?;
    let seconds = start.map_or(0.0, |s| s.elapsed().as_secs_f64());
    // Data samples: every one received but the end-of-stream marker.
    outln!("{}", serde_json::to_string(&HopResult { received: seq.received - 1, seconds })?);
    Ok(())
}

/// The hop of `samples` ImuSamples from this process to a subscriber process, in blocks of
/// `block` samples (1: one sample per loan, the plain iceoryx2 hop). Returns (samples/s, s).
fn hop(samples: u64, block: usize) -> Result<(f64, f64)> {
    let run = format!("bench-hop-{}", std::process::id());
    let exe = std::env::current_exe()?;
    let mut child = Command::new(exe)
        .args(["bench", "hop-sub", "--run", &run])
        .stdout(Stdio::piped())
        .spawn()
        .context("cannot start the hop subscriber")?;
    let bus = procs::stop_on_error(&mut child, Bus::new(&run, "bench-pub").map_err(Into::into))?;
    let p = bus.publisher_with_blocks::<ImuSample>(Topic::IMU_IDEAL, DEFAULT_NOTIFY_BATCH, block);
    let mut p = procs::stop_on_error(&mut child, p.map_err(Into::into))?;
    // Waits for the subscriber, unless its process ends first.
    loop {
        match p.wait_for_subscribers(1, Some(Duration::from_millis(200))) {
            Ok(()) => break,
            Err(BusError::SubscriberTimeout { .. }) => {
                if let Some(status) = child.try_wait()? {
                    bail!("the hop subscriber exited before it subscribed, {status}");
                }
            }
            Err(e) => return procs::stop_on_error(&mut child, Err(e.into())),
        }
    }
    let start = Instant::now();
    for k in 0..samples {
        p.send(ImuSample { header: SampleHeader::new(k, k as i64), ..Default::default() })?;
    }
    p.end_of_stream(samples, samples as i64)?;
    let out = child.wait_with_output()?;
    let secs = start.elapsed().as_secs_f64();
    if !out.status.success() {
        bail!("the hop subscriber failed");
    }
    let got: HopResult =
        serde_json::from_slice(&out.stdout).context("the hop subscriber printed no result")?;
    if got.received != samples {
        bail!("the hop subscriber received {} of {samples} samples", got.received);
    }
    Ok((samples as f64 / secs, secs))
}

/// `strapsim bench hop-pub`: publishes `samples` IMU samples paced at `rate`, one wake-up each.
pub fn hop_publisher(run: &str, rate: f64, samples: u64) -> Result<()> {
    let bus = Bus::new(run, "bench-pub")?;
    let mut p = bus.publisher::<ImuSample>(Topic::IMU_IDEAL, 1)?;
    p.wait_for_subscribers(1, None)?;
    let period = 1e9 / rate;
    let pacer = Pacer::new(Monotonic, mono_ns() + 5 * period as u64, 1.0, Duration::from_micros(100));
    for k in 0..samples {
        let t = (k as f64 * period) as i64;
        if pacer.wait(t).is_none() {
            bail!("stopped by a termination signal");
        }
        let now = mono_ns();
        p.send(ImuSample {
            header: SampleHeader { origin_mono_ns: now, ..SampleHeader::new(k, t) },
            ..Default::default()
        })?;
    }
    p.end_of_stream(samples, 0)?;
    Ok(())
}

/// `strapsim bench zenoh-pub`: `samples` nav samples paced at `rate`, one put each, publish
/// stamp set just before the put.
#[cfg(feature = "zenoh")]
pub fn zenoh_publisher(run: &str, connect: &str, rate: f64, samples: u64) -> Result<()> {
    use strapsim_bridge::{Delivery, Link, Outlet};
    use strapsim_protocol::{NavSample, Sample};
    strapsim_bus::init();
    let link = Link::Connect(vec![connect.to_owned()]);
    link.entries()?;
    let session = link.open()?;
    let mut out = Outlet::declare(&session, run, Topic::NAV, Delivery::Lossless, 1)?;
    while !out.matching() {
        if strapsim_bus::stop_requested() {
            bail!("stopped by a termination signal");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let period = 1e9 / rate;
    let pacer = Pacer::new(Monotonic, mono_ns() + 5 * period as u64, 1.0, Duration::from_micros(100));
    for k in 0..samples {
        let t = (k as f64 * period) as i64;
        if pacer.wait(t).is_none() {
            bail!("stopped by a termination signal");
        }
        let now = mono_ns();
        let s = NavSample {
            header: SampleHeader { origin_mono_ns: now, publish_mono_ns: now, ..SampleHeader::new(k, t) },
            ..Default::default()
        };
        out.push(&s.into_any())?;
    }
    out.push(&NavSample::end_of_stream(samples, 0).into_any())?;
    strapsim_bridge::close(session)?;
    Ok(())
}

fn chain(a: &ChainArgs) -> Result<()> {
    let samples = a.samples;
    outln!(
        "strapsim bench chain: {samples} samples, lossless, as fast as possible, this machine ({} cores)",
        cores()
    );
    let (hop_rate, hop_s) = hop(samples, 1)?;
    outln!(
        "  bare iceoryx2 hop, one sample per loan (1 publisher → 1 subscriber process): {:.0} samples/s ({hop_s:.2} s)",
        hop_rate
    );
    let (block_rate, block_s) = hop(samples, strapsim_bus::BLOCK)?;
    outln!(
        "  the same hop in blocks of {} samples (what the chain sends): {block_rate:.0} samples/s ({block_s:.2} s)",
        strapsim_bus::BLOCK
    );
    let out = a.dir.join("bench-chain");
    let duration = samples as f64 / 1000.0;
    let exe = std::env::current_exe()?;
    let status = Command::new(exe)
        .args([
            "run",
            "straight",
            "--rate",
            "1000",
            "--duration",
            &duration.to_string(),
            "--record",
            "nav",
            "--format",
            "raw",
        ])
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .status()?;
    if !status.success() {
        bail!("the chain run failed (see {})", out.join("logs").display());
    }
    let s = RunSummary::read(&out)?;
    let rate = s.throughput_samples_per_s;
    outln!(
        "  chain truth → ins → recorder (3 processes): {rate:.0} samples/s ({:.2} s wall incl. start-up), {:.2} of the one-sample hop",
        s.wall_s,
        rate / hop_rate
    );
    for st in &s.stages {
        outln!(
            "    {:<8} cpu {:7.3} s  ({:.0} ns/sample; user {:.3} s, sys {:.3} s)",
            st.name,
            st.cpu_s,
            st.cpu_s / samples as f64 * 1e9,
            st.user_s,
            st.sys_s
        );
    }
    let _ = std::fs::remove_dir_all(&out);
    Ok(())
}

#[derive(Debug, Args)]
pub struct RecordBenchArgs {
    /// IMU samples per run (the demo runs at 100 Hz: 600 000 samples are 6000 s of flight).
    #[arg(long, default_value_t = 600_000)]
    pub samples: u64,
    /// Rounds (each: the hop, then both recordings); the medians are printed.
    #[arg(long, default_value_t = 3)]
    pub rounds: usize,
    /// Scratch folder for the runs.
    #[arg(long, default_value = "runs")]
    pub dir: PathBuf,
}

/// The topics of the demo chain without the error terms of the IMU model.
const FIVE_TOPICS: &str = "truth,imu/ideal,imu/raw,imu/clean,nav";

/// `strapsim bench record`: throughput of the demo chain writing CSV, against the bare hop.
fn record(a: &RecordBenchArgs) -> Result<()> {
    if a.rounds == 0 || a.samples < 100 {
        bail!("--rounds must be at least 1 and --samples at least 100");
    }
    let samples = a.samples;
    outln!(
        "strapsim bench record: demo chain as fast as possible, {samples} samples, recording as CSV, {} rounds, this machine ({} cores)",
        a.rounds,
        cores()
    );
    let duration = (samples as f64 / 100.0).to_string();
    let variants: [(&str, Option<&str>); 2] =
        [("every topic (6 files)", None), ("truth, imu/ideal, imu/raw, imu/clean, nav", Some(FIVE_TOPICS))];
    let mut hops = Vec::new();
    let mut rates = vec![Vec::new(); variants.len()];
    let mut rec_ns = vec![Vec::new(); variants.len()];
    let mut rows = vec![0u64; variants.len()];
    let id = std::process::id();
    for k in 0..a.rounds {
        hops.push(hop(samples, 1)?.0);
        for (v, (_, topics)) in variants.iter().enumerate() {
            let name = format!("bench-record-{id}-{k}-{v}");
            let out = a.dir.join(&name);
            let mut args =
                vec!["run", "demo", "-q", "--name", &name, "--duration", &duration, "--format", "csv"];
            if let Some(t) = topics {
                args.extend(["--record", t]);
            }
            let status = Command::new(std::env::current_exe()?)
                .args(&args)
                .arg("--out")
                .arg(&out)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()?;
            if !status.success() {
                bail!("the recording run failed (see {})", out.join("logs").display());
            }
            let s = RunSummary::read(&out)?;
            rates[v].push(s.throughput_samples_per_s);
            rows[v] = s.recorded.iter().map(|r| r.rows).sum();
            if let Some(rec) = s.stages.iter().find(|st| st.name == "record") {
                rec_ns[v].push(rec.cpu_s / rows[v].max(1) as f64 * 1e9);
            }
            let _ = std::fs::remove_dir_all(&out);
        }
    }
    let hop = median(hops);
    outln!("  bare iceoryx2 hop, one sample per loan: {hop:.0} samples/s (median)");
    for (v, (label, _)) in variants.iter().enumerate() {
        let rate = median(rates[v].clone());
        let lo = rates[v].iter().copied().fold(f64::INFINITY, f64::min);
        let hi = rates[v].iter().copied().fold(0.0, f64::max);
        outln!(
            "  recording {label}: {rate:.0} samples/s (median; {lo:.0}–{hi:.0}), {:.2} of the hop; recorder {:.0} ns CPU per row ({} rows per run)",
            rate / hop,
            median(rec_ns[v].clone()),
            rows[v]
        );
    }
    Ok(())
}

fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

#[derive(Debug, Args)]
pub struct FaultsArgs {
    /// Runs of each comparison (the medians are printed).
    #[arg(long, default_value_t = 3)]
    pub rounds: usize,
    /// Scratch folder for the runs.
    #[arg(long, default_value = "runs")]
    pub dir: PathBuf,
    /// How long a stage is stopped (SIGSTOP) in the stopped-stage case, s.
    #[arg(long, default_value_t = 10.0)]
    pub stop_s: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Starts a run this benchmark signals (SIGINT, SIGHUP): with those at their default, as from
/// an interactive shell, even if this process inherited them ignored
/// ([`strapsim_bus::with_default_signals`]).
fn launch(args: &[String]) -> Result<std::process::Child> {
    let mut cmd = Command::new(std::env::current_exe()?);
    cmd.args(args).stdout(Stdio::null()).stderr(Stdio::null());
    strapsim_bus::with_default_signals(&mut cmd);
    Ok(cmd.spawn()?)
}

fn signal(pid: u32, sig: i32) {
    // SAFETY: signalling a child of ours (or one it started).
    unsafe { libc::kill(pid as libc::pid_t, sig) };
}

fn children_of(pid: u32) -> Vec<u32> {
    std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/children"))
        .unwrap_or_default()
        .split_whitespace()
        .filter_map(|p| p.parse().ok())
        .collect()
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .is_ok_and(|s| s.rsplit_once(')').is_some_and(|(_, r)| !r.trim_start().starts_with('Z')))
}

/// Waits for a subscriber named `port` on `topic` of `run`.
fn wait_for_port(run: &str, topic: Topic, port: &str) -> Result<()> {
    let start = Instant::now();
    loop {
        let found = strapsim_bus::list_topics()?.iter().any(|t| {
            t.run == run && t.topic == topic && t.subscriber_details.iter().any(|s| s.port_name == port)
        });
        if found {
            return Ok(());
        }
        if start.elapsed() > Duration::from_secs(60) {
            bail!("no subscriber {port} on {topic} of run {run}");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn run_args(name: &str, dir: &std::path::Path, extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = ["run", "demo", "--name", name, "--out"].iter().map(|s| s.to_string()).collect();
    v.push(dir.display().to_string());
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

fn faults(a: &FaultsArgs) -> Result<()> {
    strapsim_bus::init();
    let id = std::process::id();
    outln!("strapsim bench faults: {} rounds per comparison, this machine ({} cores)", a.rounds, cores());
    // 1. A tap on imu/ideal that never reads, against no tap: demo for 6000 s (600 000 samples).
    let (mut plain, mut tapped, mut lost) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..a.rounds {
        for with_tap in [false, true] {
            let name = format!("bench-tap-{id}-{k}-{with_tap}");
            let out = a.dir.join(&name);
            let mut child = launch(&run_args(
                &name,
                &out,
                &["--duration", "6000", "--record", "nav", "--format", "raw"],
            ))?;
            let tap = if with_tap {
                let bus = Bus::new(&name, "bench-tap")?;
                Some((bus.inlet(Topic::IMU_IDEAL, "tap", false)?, bus))
            } else {
                None
            };
            let status = child.wait()?;
            if !status.success() {
                bail!("the run failed (see {})", out.join("logs").display());
            }
            let wall = RunSummary::read(&out)?.wall_s;
            if let Some((inlet, _bus)) = tap {
                // What it has: the samples its buffer held when it filled; the rest was lost.
                let mut seq = SeqCheck::from_any();
                inlet.drain_any(true, &mut |s| {
                    let _ = seq.check_lenient(s.header().seq);
                    false
                })?;
                lost.push((600_000 - seq.missed_before_attach - seq.received) as f64);
                tapped.push(wall);
            } else {
                plain.push(wall);
            }
            let _ = std::fs::remove_dir_all(&out);
        }
    }
    let (p, t) = (median(plain), median(tapped));
    outln!(
        "  tap on imu/ideal that never reads: demo 6000 s, wall {t:.2} s vs {p:.2} s without it ({:+.1} %); its reader lost {:.0} samples after its buffer filled",
        (t / p - 1.0) * 100.0,
        median(lost)
    );
    // 2. A lossless consumer that stops reading: from its stop to the failed run.
    let mut fail = Vec::new();
    for k in 0..a.rounds {
        let name = format!("bench-stall-{id}-{k}");
        let out = a.dir.join(&name);
        let mut child = launch(&run_args(
            &name,
            &out,
            &[
                "--rate",
                "1000",
                "--duration",
                "100000",
                "--record",
                "nav",
                "--format",
                "raw",
                "--stall-timeout",
                "5",
            ],
        ))?;
        let mut consumer = launch(
            &["record", "--run", &name, "--topic", "nav", "--lossless", "--out"]
                .iter()
                .map(|s| s.to_string())
                .chain([out.join("c").display().to_string()])
                .collect::<Vec<_>>(),
        )?;
        wait_for_port(&name, Topic::NAV, "lossless/record")?;
        signal(consumer.id(), libc::SIGSTOP);
        let stopped = Instant::now();
        let status = child.wait()?;
        fail.push(stopped.elapsed().as_secs_f64());
        signal(consumer.id(), libc::SIGKILL);
        let _ = consumer.wait();
        if status.success() {
            bail!("the run with a stopped lossless consumer did not fail");
        }
        let _ = std::fs::remove_dir_all(&out);
    }
    outln!(
        "  lossless consumer stopped (stall limit 5 s): the run failed {:.2} s after the stop (limit + {:.2} s)",
        median(fail.clone()),
        median(fail) - 5.0
    );
    // 3. A stage stopped for a while: the run goes on afterwards, outputs unchanged (tested).
    let mut stops = Vec::new();
    for k in 0..a.rounds.min(2) {
        let name = format!("bench-sigstop-{id}-{k}");
        let out = a.dir.join(&name);
        let mut child =
            launch(&run_args(&name, &out, &["--duration", "600", "--realtime", "--speed", "20"]))?;
        std::thread::sleep(Duration::from_secs(2));
        let pids = children_of(child.id());
        let Some(&ins) = pids.get(pids.len().saturating_sub(2)) else { bail!("no stage to stop") };
        signal(ins, libc::SIGSTOP);
        std::thread::sleep(Duration::from_secs_f64(a.stop_s));
        signal(ins, libc::SIGCONT);
        let started = Instant::now();
        let status = child.wait()?;
        if !status.success() {
            bail!("the run did not survive a stopped stage (see {})", out.join("logs").display());
        }
        stops.push(started.elapsed().as_secs_f64());
        let _ = std::fs::remove_dir_all(&out);
    }
    outln!(
        "  a stage stopped for {} s then continued: the run completed, {:.2} s after SIGCONT",
        a.stop_s,
        median(stops)
    );
    // 4. The launcher killed: every stage gone after.
    for (sig, label) in [(libc::SIGKILL, "SIGKILL"), (libc::SIGHUP, "SIGHUP")] {
        let mut gone = Vec::new();
        for k in 0..a.rounds {
            let name = format!("bench-kill-{id}-{k}-{label}");
            let out = a.dir.join(&name);
            let mut child = launch(&run_args(&name, &out, &["--rate", "1000", "--duration", "100000"]))?;
            std::thread::sleep(Duration::from_millis(300 + 700 * k as u64));
            let stages = children_of(child.id());
            signal(child.id(), sig);
            let t = Instant::now();
            let _ = child.wait();
            while stages.iter().any(|&p| alive(p)) && t.elapsed() < Duration::from_secs(30) {
                std::thread::sleep(Duration::from_millis(1));
            }
            gone.push(t.elapsed().as_secs_f64());
            let _ = std::fs::remove_dir_all(&out);
        }
        outln!(
            "  launcher {label} 0.3/1/2 s into a run: its stages were gone {:.3} s later (median; max {:.3} s)",
            median(gone.clone()),
            gone.iter().copied().fold(0.0, f64::max)
        );
    }
    // 5. Ctrl-C: from SIGINT to the exit, per mode.
    for (mode, extra) in [("live", vec![]), ("realtime", vec!["--realtime"]), ("offline", vec!["--offline"])]
    {
        let mut exits = Vec::new();
        for k in 0..a.rounds {
            let name = format!("bench-int-{id}-{k}-{mode}");
            let out = a.dir.join(&name);
            let mut args = vec!["--rate", "1000", "--duration", "100000"];
            args.extend(extra.iter().copied());
            let mut child = launch(&run_args(&name, &out, &args))?;
            std::thread::sleep(Duration::from_millis(1500));
            signal(child.id(), libc::SIGINT);
            let t = Instant::now();
            let status = child.wait()?;
            exits.push(t.elapsed().as_secs_f64());
            if status.code() != Some(130) {
                bail!("{mode}: exit status {status} after SIGINT, expected 130");
            }
            let _ = std::fs::remove_dir_all(&out);
        }
        outln!(
            "  SIGINT to run ({mode}): exited with 130 after {:.3} s (median; max {:.3} s)",
            median(exits.clone()),
            exits.iter().copied().fold(0.0, f64::max)
        );
    }
    Ok(())
}
