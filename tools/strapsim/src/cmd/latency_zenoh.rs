//! `strapsim latency --via zenoh`: the bridge hop against the bare Zenoh hop, over the same
//! loopback in the same invocation, and the lossless throughput across the bridge.
//!
//! 1. Bare Zenoh: a paced publisher process (`strapsim bench zenoh-pub`) puts one `nav`
//!    sample per period (congestion control Block, express), this process subscribes: the
//!    latency is receive time − the sample's publish stamp. Half of its samples run before the
//!    bridge hop and half after it, as the local `latency`'s baseline does, so that a change of
//!    the machine's speed during the run moves the anchor as it moves the bridge hop.
//! 2. The bridge hop: the scenario's chain in real time with a lossless `strapsim bridge` of
//!    `nav` (`run --bridge`), this process subscribed to its key: receive time − the `ins`
//!    stage's publish stamp, i.e. iceoryx2 to the bridge, the bridge, and Zenoh.
//! 3. Throughput: the same chain as fast as possible; nav samples received per second between
//!    the first and the last arrival.
//!
//! Every session is a peer on an explicit `tcp/127.0.0.1:PORT` endpoint (a free port): this
//! process listens, the publishers connect; no scouting.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use serde::Serialize;
use strapsim_analysis::latency::{Distribution, Summary};
use strapsim_bridge::{Arrival, DEFAULT_IDLE_LIMIT, GapCounter, Intake, Link, Received};
use strapsim_bus::{mono_ns, stop_requested};
use strapsim_protocol::Topic;

use crate::args::{FormatArg, LinkArgs, Overrides, PaceArgs, PinArgs};
use crate::chain::Chain;
use crate::cmd::latency::{LatencyArgs, PinRow, baseline_after, baseline_moved, ratio};
use crate::procs::{self, ChainSpec, Extra, StopReason};
use crate::scenario::Scenario;

/// A listening endpoint on a loopback port that was free a moment ago.
fn loopback_endpoint() -> Result<String> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
    Ok(format!("tcp/127.0.0.1:{port}"))
}

/// Where this process (the probe: it subscribes on Zenoh) runs: `--pin probe=N`, set on all its
/// threads once its children are spawned, and lifted while it spawns them, so that an unpinned
/// child does not inherit CPU N.
struct Probe {
    cpu: Option<usize>,
    /// The CPUs this process was given.
    free: libc::cpu_set_t,
}

impl Probe {
    fn new(pins: &PinArgs) -> Result<Probe> {
        Ok(Probe { cpu: pins.cpu_of("probe"), free: procs::affinity()? })
    }

    /// Before spawning children: this process back on its CPUs.
    fn release(&self) -> Result<()> {
        if self.cpu.is_some() { procs::set_process_affinity(&self.free) } else { Ok(()) }
    }

    /// After spawning children: this process on the probe's CPU.
    fn pin(&self) -> Result<()> {
        self.cpu.map_or(Ok(()), |cpu| procs::set_process_affinity(&procs::one_cpu(cpu)))
    }
}

/// Receives `nav` of run `run` on `intake` until its end of stream, calling `on` with each
/// data sample's publish stamp and receive time; `poll` is called on every idle wait and may
/// fail. Returns the gap accounting.
fn receive(
    intake: &mut Intake,
    mut on: impl FnMut(u64, u64),
    mut poll: impl FnMut() -> Result<()>,
) -> Result<GapCounter> {
    let mut gaps = GapCounter::from_start();
    loop {
        if stop_requested() {
            bail!("stopped by a termination signal");
        }
        let frame = match intake.next(Duration::from_millis(100), DEFAULT_IDLE_LIMIT)? {
            Some(Received::Frame(frame)) => frame,
            Some(Received::Sender { .. }) => continue,
            None => {
                poll()?;
                continue;
            }
        };
        let now = mono_ns();
        for s in frame.samples.with_context(|| format!("key {}", intake.key(0)))? {
            let h = *s.header();
            if let Arrival::After(gap) = gaps.observe(h.seq) {
                bail!("key {}: {gap}", intake.key(0));
            }
            if h.is_end_of_stream() {
                intake.finish()?;
                return Ok(gaps);
            }
            on(h.publish_mono_ns, now);
        }
    }
}

/// The bare Zenoh hop: `samples` puts at `rate` from a publisher process; `part` names its run
/// (each part has its own key expressions).
fn bare(part: &str, samples: u64, rate: f64, pins: &PinArgs, probe: &Probe) -> Result<Distribution> {
    let run = format!("lat-zenoh-hop-{part}-{}", std::process::id());
    let ep = loopback_endpoint()?;
    let session = Link::Listen(vec![ep.clone()]).open()?;
    let mut intake = Intake::declare(&session, &run, &[Topic::NAV])?;
    probe.release()?;
    let mut cmd = Command::new(std::env::current_exe()?);
    cmd.args(["bench", "zenoh-pub", "--run", &run, "--connect", &ep, "--rate", &rate.to_string()])
        .args(["--samples", &samples.to_string()])
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    // The publisher puts on Zenoh like the bridge does: it runs where the bridge does, every
    // thread of its Zenoh runtime included.
    let mut publisher = procs::spawn_on(&mut cmd, pins.cpu_of("bridge"), "the bare Zenoh publisher")?;
    procs::stop_on_error(&mut publisher, probe.pin())?;
    let mut hop = Distribution::new();
    let result = receive(
        &mut intake,
        |published, now| hop.record(now as i64 - published as i64),
        || match publisher.try_wait()? {
            Some(s) if !s.success() => bail!("the bare Zenoh publisher failed ({s})"),
            _ => Ok(()),
        },
    );
    if result.is_err() {
        // A publisher that failed is the cause; the receiver's error (its sender went away)
        // only follows from it.
        if let Some(s) = publisher.try_wait()?.filter(|s| !s.success()) {
            bail!("the bare Zenoh publisher failed ({s})");
        }
        let _ = publisher.kill();
    }
    let status = publisher.wait()?;
    result?;
    if !status.success() {
        bail!("the bare Zenoh publisher failed ({status})");
    }
    drop(intake);
    strapsim_bridge::close(session)?;
    Ok(hop)
}

/// The chain with a lossless bridge of `nav` to this process; `paced`: in real time, else as
/// fast as possible. Returns (bridge hop latencies, nav samples, seconds from the first to the
/// last arrival).
fn bridged(
    args: &LatencyArgs,
    name: &str,
    overrides: Overrides,
    dir: &Path,
    paced: bool,
    probe: &Probe,
) -> Result<(Distribution, u64, f64)> {
    let scenario = Scenario::load_with(name, &overrides)?;
    let chain = Chain::of(&scenario)?;
    if !chain.topics.contains(&Topic::NAV) {
        bail!("scenario {}: its chain has no `nav` topic to bridge", scenario.name);
    }
    let run = format!("lat-zenoh-{}-{}", if paced { "rt" } else { "afap" }, std::process::id());
    let logs = dir.join(format!("logs-{}", if paced { "realtime" } else { "throughput" }));
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let scenario_path = dir.join("scenario.toml");
    std::fs::write(&scenario_path, &scenario.text)?;
    let ep = loopback_endpoint()?;
    let session = Link::Listen(vec![ep.clone()]).open()?;
    let mut intake = Intake::declare(&session, &run, &[Topic::NAV])?;
    let bridge = crate::cmd::bridge::BridgeArgs {
        run: run.clone(),
        topics: vec![Topic::NAV],
        zenoh_run: None,
        link: LinkArgs { connect: vec![ep], ..LinkArgs::default() },
        lossless: true,
        from_zenoh: false,
        expect: Vec::new(),
        stall_timeout: strapsim_bus::DEFAULT_STALL_TIMEOUT.as_secs_f64(),
        start_timeout: None,
        idle: crate::args::IdleArgs::default(),
        wait: args.wait,
    };
    let extra = [Extra { name: "bridge", argv: bridge.argv(), reads: vec![Topic::NAV] }];
    let spec = ChainSpec {
        run: &run,
        scenario_path: &scenario_path,
        logs: &logs,
        chain: &chain,
        recorded: &[],
        record_dir: dir,
        format: FormatArg::Raw,
        probed: &[],
        overrides,
        wait: args.wait,
        pins: &args.pins,
        pace: PaceArgs { realtime: paced, speed: 1.0 },
        pacing_out: None,
        stall_timeout_s: strapsim_bus::DEFAULT_STALL_TIMEOUT.as_secs_f64(),
        fifo: None,
        extra: &extra,
    };
    probe.release()?;
    let mut children = procs::spawn_chain(&spec)?;
    if let Err(e) = probe.pin() {
        return Err(procs::fail_run(&run, &mut children, StopReason::LauncherFailed).context(e));
    }
    let mut hop = Distribution::new();
    let (mut first, mut last) = (None, Instant::now());
    let result = receive(
        &mut intake,
        |published, now| {
            hop.record(now as i64 - published as i64);
            first.get_or_insert_with(Instant::now);
            last = Instant::now();
        },
        || match procs::poll(&mut children) {
            Some(i) => Err(procs::fail_run(&run, &mut children, StopReason::Failed(i))),
            None => Ok(()),
        },
    );
    let gaps = match result {
        Ok(g) => g,
        Err(e) => {
            // A stage or bridge that failed is the cause; the probe's error (its sender went
            // away) only follows from it.
            if let Some(i) = procs::poll(&mut children) {
                return Err(procs::fail_run(&run, &mut children, StopReason::Failed(i)));
            }
            if !procs::all_ended(&children) {
                let _ = procs::fail_run(&run, &mut children, StopReason::LauncherFailed);
            }
            return Err(e);
        }
    };
    procs::wait_all_ended(&run, &mut children, Duration::from_secs(10))?;
    drop(intake);
    strapsim_bridge::close(session)?;
    let seconds = first.map_or(0.0, |f| (last - f).as_secs_f64());
    Ok((hop, gaps.received.saturating_sub(1), seconds))
}

/// `strapsim.latency-zenoh/1`.
#[derive(Debug, Serialize)]
struct ZenohLatencyReport {
    schema: &'static str,
    scenario: String,
    rate_hz: f64,
    duration_s: f64,
    pins: Vec<PinRow>,
    /// The bare Zenoh hop, both parts: the ratios' denominator.
    bare_zenoh: Summary,
    /// Its part measured before the bridge hop and the part after it.
    bare_zenoh_before_bridge: Summary,
    bare_zenoh_after_bridge: Summary,
    /// Why the part after the bridge hop failed (null: it did not; the ratios then take the
    /// part before only).
    bare_zenoh_after_bridge_error: Option<String>,
    bridge_hop: Summary,
    p50_ratio: f64,
    p99_ratio: f64,
    throughput_samples: u64,
    throughput_s: f64,
    throughput_samples_per_s: f64,
}

pub fn run(args: &LatencyArgs, throughput_samples: u64) -> Result<ExitCode> {
    strapsim_bus::init();
    let name = args.scenario.clone().unwrap_or_else(|| "straight".into());
    let overrides =
        Overrides { rate: Some(args.rate), duration: Some(args.duration), ..Overrides::default() };
    let scenario = Scenario::load_with(&name, &overrides)?;
    let samples = scenario.generator()?.planned_samples();
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("latency-zenoh-{}", std::process::id())));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;

    let base_n = args.baseline_samples.unwrap_or(samples.min(10_000));
    let (before_n, after_n) = (base_n - base_n / 2, base_n / 2);
    note!(
        "strapsim latency: baseline: {before_n} of its {base_n} puts over the bare Zenoh hop (process to process, tcp loopback) at {} Hz",
        args.rate
    );
    // This process subscribes on Zenoh in both measurements: it runs where the probe does.
    let probe = Probe::new(&args.pins)?;
    let bare_before = bare("before", before_n, args.rate, &args.pins, &probe)?;
    note!("strapsim latency: the chain with a lossless bridge of nav, in real time for {} s", args.duration);
    let (hop, _, _) = bridged(args, &name, overrides, &dir, true, &probe)?;
    // The rest of the baseline. If it fails, the bridge hop is still reported, against the
    // first part alone.
    let (bare_after, after_error) =
        baseline_after(after_n, "puts over the bare Zenoh hop", "the bridge hop", || {
            bare("after", after_n, args.rate, &args.pins, &probe)
        })?;
    let bare = bare_before.merged(&bare_after);
    let fast = Overrides {
        rate: Some(args.rate),
        duration: Some(throughput_samples as f64 / args.rate),
        ..overrides
    };
    note!("strapsim latency: throughput: the same chain as fast as possible, {throughput_samples} samples");
    let (_, n, seconds) = bridged(args, &name, fast, &dir, false, &probe)?;

    let (b, h) = (bare.summary(), hop.summary());
    let report = ZenohLatencyReport {
        schema: "strapsim.latency-zenoh/1",
        scenario: scenario.name.clone(),
        rate_hz: args.rate,
        duration_s: args.duration,
        pins: args.pins.pin.iter().map(|(n, c)| PinRow { process: n.clone(), cpu: *c }).collect(),
        bare_zenoh: b,
        bare_zenoh_before_bridge: bare_before.summary(),
        bare_zenoh_after_bridge: bare_after.summary(),
        bare_zenoh_after_bridge_error: after_error.clone(),
        bridge_hop: h,
        p50_ratio: ratio(h.p50_us, b.p50_us),
        p99_ratio: ratio(h.p99_us, b.p99_us),
        throughput_samples: n,
        throughput_s: seconds,
        throughput_samples_per_s: if seconds > 0.0 { n as f64 / seconds } else { 0.0 },
    };
    crate::report::write_json(&dir.join("latency_zenoh.json"), &report)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let row = |name: &str, s: &Summary| {
            format!(
                "{name:<44} {:>6} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1}\n",
                s.count, s.p50_us, s.p90_us, s.p99_us, s.p999_us, s.max_us
            )
        };
        let mut t = format!(
            "scenario {} at {} Hz, {} s, {}; latencies in µs\n{:<44} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
            report.scenario,
            args.rate,
            args.duration,
            args.pins.describe(),
            "hop",
            "n",
            "p50",
            "p90",
            "p99",
            "p99.9",
            "max"
        );
        t += &row("bare Zenoh put → subscriber (loopback)", &b);
        let (before, after) = (&report.bare_zenoh_before_bridge, &report.bare_zenoh_after_bridge);
        if let Some(e) = &after_error {
            t += &format!(
                "  (the part after the bridge hop failed, {e}: the ratios take the part before it only)\n"
            );
        }
        if after.count > 0 {
            t += &row("  before the bridge hop", before);
            t += &row("  after the bridge hop", after);
            if let Some(line) = baseline_moved(before, after) {
                t += &line;
                t.push('\n');
            }
        }
        t += &row("bridge: ins publish → bridge → Zenoh → here", &h);
        t += &format!("bridge / bare: p50 {:.2}×, p99 {:.2}×\n", report.p50_ratio, report.p99_ratio);
        t += &format!(
            "throughput, lossless across the bridge: {:.0} samples/s ({} nav samples in {:.3} s)\n",
            report.throughput_samples_per_s, n, seconds
        );
        out!("{t}");
    }
    Ok(ExitCode::SUCCESS)
}
