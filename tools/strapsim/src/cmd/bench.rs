//! `strapsim bench chain`: as-fast-as-possible throughput of the live chain, next to the bare
//! iceoryx2 hop it is built on, measured in the same invocation on the same machine.
//!
//! - Hop: one publisher process → one subscriber process, the bus's lossless settings (safe
//!   overflow off, retry until delivered, buffer 1024, notifications every 128 samples, WaitSet
//!   wake-ups), `ImuSample` payloads, no computation.
//! - Chain: `strapsim run straight --rate 1000` with `--record nav --format raw`:
//!   truth → ins → recorder as separate processes.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use serde::{Deserialize, Serialize};
use strapsim_bus::pacing::{Monotonic, Pacer};
use strapsim_bus::{
    Bus, DEFAULT_NOTIFY_BATCH, Flow, SinkEvent, SinkOptions, WaitStrategy, chain_port, mono_ns, run_sink,
};
use strapsim_protocol::{ImuSample, SampleHeader, SeqCheck, Topic};

use crate::report::RunSummary;

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Live chain throughput (truth → ins → recorder) next to the bare iceoryx2 hop.
    Chain(ChainArgs),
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
        BenchCommand::HopSub { run } => hop_subscriber(run),
        BenchCommand::HopPub { run, rate, samples } => hop_publisher(run, *rate, *samples),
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

fn hop(samples: u64) -> Result<(f64, f64)> {
    let run = format!("bench-hop-{}", std::process::id());
    let exe = std::env::current_exe()?;
    let child = Command::new(exe)
        .args(["bench", "hop-sub", "--run", &run])
        .stdout(Stdio::piped())
        .spawn()
        .context("cannot start the hop subscriber")?;
    let bus = Bus::new(&run, "bench-pub")?;
    let mut p = bus.publisher::<ImuSample>(Topic::IMU_IDEAL, DEFAULT_NOTIFY_BATCH)?;
    p.wait_for_subscribers(1, None)?;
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

fn chain(a: &ChainArgs) -> Result<()> {
    let samples = a.samples;
    outln!(
        "strapsim bench chain: {samples} samples, lossless, as fast as possible, this machine ({} cores)",
        cores()
    );
    let (hop_rate, hop_s) = hop(samples)?;
    outln!(
        "  bare iceoryx2 hop (1 publisher → 1 subscriber process): {:.0} samples/s ({hop_s:.2} s)",
        hop_rate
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
        "  chain truth → ins → recorder (3 processes): {rate:.0} samples/s ({:.2} s wall incl. start-up), {:.2} of the hop",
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

fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}
