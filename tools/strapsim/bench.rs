//! `strapsim bench chain`: as-fast-as-possible throughput of the live chain, next to the bare
//! iceoryx2 hop it is built on, measured in the same invocation on the same machine.
//!
//! - Hop: one publisher process → one subscriber process, the bus's lossless settings (safe
//!   overflow off, retry until delivered, buffer 1024, notifications every 128 samples, WaitSet
//!   wake-ups), `ImuSample` payloads, no computation.
//! - Chain: `strapsim run straight --rate 1000` with `--record nav --format raw`:
//!   truth → ins → recorder as separate processes.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use strapsim_bus::{Bus, BusError, DEFAULT_NOTIFY_BATCH, Flow, WaitStrategy, Wake, chain_port, wait_loop};
use strapsim_protocol::{ImuSample, SampleHeader, SeqCheck, Topic};

/// Receives `samples` from the hop publisher and prints the rate it saw.
pub fn hop_subscriber(run: &str) -> Result<()> {
    let bus = Bus::new(run, "bench-sub")?;
    let sub = bus.subscriber::<ImuSample>(Topic::ImuIdeal, &chain_port("bench"))?;
    let mut seq = SeqCheck::from_start();
    let mut start = None;
    wait_loop(&[sub.listener()], WaitStrategy::Event, |wake| {
        if wake == Wake::Tick {
            return Ok(Flow::Continue);
        }
        let (n, ended) = sub.drain(|s| -> Result<bool, BusError> {
            seq.check(s.header.seq)
                .map_err(|e| BusError::Port { topic: Topic::ImuIdeal, message: e.to_string() })?;
            start.get_or_insert_with(Instant::now);
            Ok(s.header.is_end_of_stream())
        })?;
        Ok(Flow::after_drain(n, ended))
    })?;
    let secs = start.map_or(0.0, |s| s.elapsed().as_secs_f64());
    // Data samples: every one received but the end-of-stream marker.
    println!("{} {secs}", seq.received - 1);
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
    let mut p = bus.publisher::<ImuSample>(Topic::ImuIdeal, DEFAULT_NOTIFY_BATCH)?;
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
    let text = String::from_utf8_lossy(&out.stdout);
    let got: u64 = text.split_whitespace().next().and_then(|n| n.parse().ok()).unwrap_or(0);
    if got != samples {
        bail!("the hop subscriber received {got} of {samples} samples");
    }
    Ok((samples as f64 / secs, secs))
}

pub fn chain(samples: u64, dir: &Path) -> Result<()> {
    println!(
        "strapsim bench chain: {samples} samples, lossless, as fast as possible, this machine ({} cores)",
        cores()
    );
    let (hop_rate, hop_s) = hop(samples)?;
    println!(
        "  bare iceoryx2 hop (1 publisher → 1 subscriber process): {:.0} samples/s ({hop_s:.2} s)",
        hop_rate
    );
    let out = dir.join("bench-chain");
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
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json"))?)?;
    let rate = s["throughput_samples_per_s"].as_f64().unwrap_or(0.0);
    println!(
        "  chain truth → ins → recorder (3 processes): {rate:.0} samples/s ({:.2} s wall incl. start-up), {:.2} of the hop",
        s["wall_s"].as_f64().unwrap_or(0.0),
        rate / hop_rate
    );
    for st in s["stages"].as_array().into_iter().flatten() {
        let cpu = st["cpu_s"].as_f64().unwrap_or(0.0);
        println!(
            "    {:<8} cpu {cpu:7.3} s  ({:.0} ns/sample; user {:.3} s, sys {:.3} s)",
            st["name"].as_str().unwrap_or("?"),
            cpu / samples as f64 * 1e9,
            st["user_s"].as_f64().unwrap_or(0.0),
            st["sys_s"].as_f64().unwrap_or(0.0)
        );
    }
    let _ = std::fs::remove_dir_all(&out);
    Ok(())
}

fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}
