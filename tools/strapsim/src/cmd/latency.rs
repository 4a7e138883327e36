//! `strapsim latency`: the hardware-in-the-loop test. Runs the chain of a scenario in real time
//! with a latency probe (this process, subscribed to every IMU topic and `nav` as a chain
//! member), and in the same invocation the bare iceoryx2 hop with the same wait strategy and
//! placement as the baseline; prints per-hop and end-to-end percentiles, pacing jitter,
//! deadline misses, lost samples and CPU per stage (see `strapsim_analysis::latency`).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use serde::Serialize;
use strapsim_analysis::latency::{Distribution, Summary, Tracker};
use strapsim_bus::{Bus, Flow, Inlet, SinkEvent, SinkOptions, WaitStrategy, chain_port, mono_ns, run_sink};
use strapsim_protocol::Topic;

use crate::args::{FormatArg, Overrides, PaceArgs, PinArgs, RtArgs, WaitArg, WaitArgs};
use crate::chain::Chain;
use crate::procs::{self, ChainSpec, StopReason};
use crate::report::{PacingReport, StageRow};
use crate::scenario::Scenario;

#[derive(Debug, clap::Args)]
pub struct LatencyArgs {
    /// A built-in scenario or a TOML file [default: straight: truth → ins, two consumers, so
    /// that even busy polling fits on two cores].
    pub scenario: Option<String>,
    /// IMU rate, Hz.
    #[arg(long, default_value_t = 1000.0)]
    pub rate: f64,
    /// Real-time duration of the chain run, s.
    #[arg(long, default_value_t = 10.0)]
    pub duration: f64,
    /// Samples of the bare-hop baseline [default: rate × duration, at most 10 000]. Over
    /// iceoryx2, half of them run before the chain and half after it, so that the baseline
    /// spans the chain's run.
    #[arg(long)]
    pub baseline_samples: Option<u64>,
    #[command(flatten)]
    pub wait: WaitArgs,
    /// CPU per process (`truth=0,ins=1,probe=1`, or `all=0`); the baseline publisher runs where
    /// truth does and its subscriber where the first stage after truth does; a stage not named
    /// runs on every CPU this process was given. `bridge`, `record` and `baseline` are refused
    /// (none runs). --via zenoh: `bridge` places the bridge and the bare Zenoh hop's publisher,
    /// `probe` this process (the Zenoh subscriber of both).
    #[command(flatten)]
    pub pins: PinArgs,
    #[command(flatten)]
    pub rt: RtArgs,
    /// Print JSON (schema `strapsim.latency/1`, see README).
    #[arg(long)]
    pub json: bool,
    /// Write an SVG of the latency distributions (CDF per hop, baseline and end to end).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Run folder for logs and pacing statistics [default: runs/latency-<pid>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// What to measure: the chain over iceoryx2 against the bare iceoryx2 hop, or `zenoh`: the
    /// Zenoh bridge's hop against a bare Zenoh put → subscriber on loopback, and the lossless
    /// throughput across the bridge.
    #[arg(long, value_enum, default_value_t = Via::Iceoryx2)]
    pub via: Via,
    /// --via zenoh: samples of the throughput run.
    #[arg(long, default_value_t = 1_000_000, value_name = "N")]
    pub throughput_samples: u64,
}

/// The transport `strapsim latency` measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Via {
    Iceoryx2,
    Zenoh,
}

/// Processes `--pin` may name that the local `strapsim latency` does not run: no recorder, no
/// bridge (the baseline runs where truth and the first stage do).
const UNUSED_PINS: [&str; 2] = ["bridge", "record"];

/// The baseline's subscriber in this process, pinned to `cpu` if given (and its bus). Its wait
/// for the first publisher ends if `publisher` exits first.
fn baseline_subscriber(
    run: &str,
    cpu: Option<usize>,
    fifo: Option<i32>,
    publisher: &mut Child,
) -> Result<(Bus, Box<dyn Inlet>)> {
    if let Some(cpu) = cpu {
        procs::pin(0, cpu)?;
    }
    if let Some(prio) = fifo {
        procs::set_scheduler(Some(prio))?;
    }
    let bus = Bus::new(run, "baseline")?;
    let mut exited = || match publisher.try_wait() {
        Ok(Some(status)) => Some(format!("the baseline publisher exited first, {status}")),
        Ok(None) => None,
        Err(e) => Some(format!("cannot wait for the baseline publisher: {e}")),
    };
    let sub = bus.inlet_while(Topic::IMU_IDEAL, &chain_port("baseline"), true, &mut exited)?;
    Ok((bus, sub))
}

/// The bare hop: a paced publisher process (`strapsim bench hop-pub`) and a subscriber here.
/// `part` names the run's service (one per part of the baseline).
fn baseline(
    part: &str,
    samples: u64,
    rate: f64,
    strategy: WaitStrategy,
    pins: &PinArgs,
    sub_cpu: Option<usize>,
    fifo: Option<i32>,
) -> Result<Distribution> {
    let run = format!("lat-hop-{}-{part}", std::process::id());
    let exe = std::env::current_exe()?;
    let mut cmd = Command::new(exe);
    cmd.args(["bench", "hop-pub", "--run", &run, "--rate", &rate.to_string()])
        .args(["--samples", &samples.to_string()])
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    if let Some(prio) = fifo {
        procs::fifo_at_start(&mut cmd, prio);
    }
    let mut publisher = procs::spawn_on(&mut cmd, pins.cpu_of("truth"), "the baseline publisher")?;
    // This process subscribes (pinned only now: the publisher would inherit its affinity).
    let subscribed = baseline_subscriber(&run, sub_cpu, fifo.map(|p| p + 1), &mut publisher);
    let (_bus, sub) = procs::stop_on_error(&mut publisher, subscribed)?;
    let mut hop = Distribution::new();
    let opts = SinkOptions { strategy, check_upstream: false };
    let result = run_sink(&[sub.as_ref()], &opts, |e| -> Result<Flow> {
        if let SinkEvent::Sample { sample, .. } = e {
            let now = mono_ns();
            let h = sample.header();
            if !h.is_end_of_stream() {
                hop.record(now as i64 - h.publish_mono_ns as i64);
            }
        }
        Ok(Flow::Continue)
    });
    // A stopped subscriber (SIGTERM) leaves the publisher blocked on its full buffer: stop it.
    procs::stop_on_error(&mut publisher, result)?;
    let status = publisher.wait()?;
    if !status.success() {
        bail!("the baseline publisher failed");
    }
    Ok(hop)
}

pub fn run(args: &LatencyArgs) -> Result<ExitCode> {
    if let Some(p) = args.rt.rt_priority
        && args.via == Via::Zenoh
    {
        bail!("--rt-priority {p}: only over iceoryx2 (the Zenoh bridge runs under the normal scheduler)");
    }
    if args.via == Via::Zenoh {
        #[cfg(feature = "zenoh")]
        return crate::cmd::latency_zenoh::run(args, args.throughput_samples);
        #[cfg(not(feature = "zenoh"))]
        bail!("--via zenoh: this strapsim was built without its `zenoh` feature");
    }
    if let Some((process, cpu)) = args.pins.pin.iter().find(|(n, _)| UNUSED_PINS.contains(&n.as_str())) {
        bail!(
            "--pin {process}={cpu}: `strapsim latency` over iceoryx2 runs no {process}; it pins the \
             chain's stages, `probe` (this process) and `all` (`bridge` is for --via zenoh)"
        );
    }
    strapsim_bus::init();
    // The CPUs this process was given: it runs the baseline's subscriber where the first stage
    // runs, and is back on all of them before it spawns the chain, whose unpinned stages inherit
    // its affinity.
    let free = procs::affinity()?;
    let name = args.scenario.clone().unwrap_or_else(|| "straight".into());
    let overrides =
        Overrides { rate: Some(args.rate), duration: Some(args.duration), ..Overrides::default() };
    let scenario = Scenario::load_with(&name, &overrides)?;
    let chain = Chain::of(&scenario)?;
    let (samples, rate_hz) = {
        let g = scenario.generator()?;
        (g.planned_samples(), g.trajectory().imu_rate_hz)
    };
    let strategy = args.wait.strategy();
    let path = chain.imu_path();
    let first_stage = path.first().map_or("ins", |m| m.name());
    // The probe runs above the deepest stage.
    let probe_level = chain.max_depth() + 1;
    let fifo = args.rt.check(&args.wait, probe_level)?;

    let run = format!("latency-{}", std::process::id());
    let dir = args.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(&run));
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", dir.display()))?;
    let scenario_path = dir.join("scenario.toml");
    std::fs::write(&scenario_path, &scenario.text)?;
    let pacing_path = dir.join("pacing.json");

    // 1. The bare iceoryx2 hop, same strategy and placement: half of its samples now, half
    // after the chain, so that a change of the machine's speed during the run (a shared VM's
    // slow phases move the bare hop by 2× and more) moves the anchor as it moves the chain.
    let base_n = args.baseline_samples.unwrap_or(samples.min(10_000));
    let (before_n, after_n) = (base_n - base_n / 2, base_n / 2);
    // The baseline's subscriber pins this process and sets its scheduler: both are undone
    // whether the part succeeds or not (the part's own error first).
    let bare_part = |part: &str, n: u64| -> Result<Distribution> {
        let d = baseline(part, n, args.rate, strategy, &args.pins, args.pins.cpu_of(first_stage), fifo);
        let restored = procs::set_process_affinity(&free)
            .and_then(|()| if fifo.is_some() { procs::set_scheduler(None) } else { Ok(()) });
        let d = d?;
        restored?;
        Ok(d)
    };
    note!(
        "strapsim latency: baseline: {before_n} of its {base_n} samples over the bare iceoryx2 hop at {} Hz",
        args.rate
    );
    let bare_before = bare_part("before", before_n)?;

    // 2. The chain in real time, with this process as the probe: every topic of the IMU path.
    let mut probed: Vec<Topic> = vec![Topic::IMU_IDEAL];
    probed.extend(path.iter().map(|m| m.outputs[0]));
    note!("strapsim latency: chain {} in real time for {} s", join_stages(&chain), args.duration);
    let spec = ChainSpec {
        run: &run,
        scenario_path: &scenario_path,
        logs: &logs,
        chain: &chain,
        recorded: &[],
        record_dir: &dir,
        format: FormatArg::Raw,
        probed: &probed,
        overrides,
        wait: args.wait,
        pins: &args.pins,
        pace: PaceArgs { realtime: true, speed: 1.0 },
        pacing_out: Some(pacing_path.clone()),
        stall_timeout_s: strapsim_bus::DEFAULT_STALL_TIMEOUT.as_secs_f64(),
        fifo,
        extra: &[],
    };
    let mut children = procs::spawn_chain(&spec)?;
    // Only once the chain runs, so that no unpinned stage inherits the probe's CPU.
    if let Some(cpu) = args.pins.cpu_of("probe") {
        procs::set_process_affinity(&procs::one_cpu(cpu))?;
    }
    if let Some(base) = fifo
        && let Err(e) = procs::set_scheduler(Some(base + probe_level as i32))
    {
        let _ = procs::fail_run(&run, &mut children, StopReason::LauncherFailed);
        return Err(e);
    }
    let hops: Vec<(Topic, &str)> = {
        let mut c: Vec<(Topic, &str)> = path.iter().map(|m| (m.inputs[0], m.name())).collect();
        c.push((*probed.last().expect("the path ends in a topic"), ""));
        c
    };
    let mut tracker = Tracker::new(&hops, rate_hz);
    let probe_start = Instant::now();
    let result = (|| -> Result<()> {
        let bus = Bus::new(&run, "probe")?;
        // Woken by the last topic only, which is drained first so that its receive stamp is not
        // delayed by the others; the intermediate ones are read quietly after it, so that the
        // probe adds no wake-ups to the hops it measures.
        let last = probed.len() - 1;
        let mut inlets = Vec::with_capacity(probed.len());
        for (i, &t) in probed.iter().enumerate().rev() {
            inlets.push(bus.inlet(t, &chain_port("probe"), i == last)?);
        }
        let refs: Vec<&dyn strapsim_bus::Inlet> = inlets.iter().map(|i| i.as_ref()).collect();
        let mut failed = None;
        let opts = SinkOptions { strategy, check_upstream: false };
        run_sink(&refs, &opts, |e| -> Result<Flow> {
            match e {
                SinkEvent::Tick => {
                    failed = procs::poll(&mut children);
                    Ok(if failed.is_some() { Flow::Stop } else { Flow::Continue })
                }
                SinkEvent::Sample { inlet, sample } => {
                    tracker.push(refs[inlet].topic(), sample.header(), mono_ns());
                    Ok(if tracker.all_ended() { Flow::Stop } else { Flow::Continue })
                }
                SinkEvent::Drained { .. } => Ok(Flow::Continue),
            }
        })?;
        if let Some(i) = failed {
            return Err(procs::fail_run(&run, &mut children, StopReason::Failed(i)));
        }
        Ok(())
    })();
    if fifo.is_some() {
        procs::set_scheduler(None)?;
    }
    if let Err(e) = result {
        if !procs::all_ended(&children) {
            let _ = procs::fail_run(&run, &mut children, StopReason::LauncherFailed);
        }
        return Err(e);
    }
    // The stages exit after the end of the stream.
    procs::wait_all_ended(&run, &mut children, Duration::from_secs(10))?;
    let probe_s = probe_start.elapsed().as_secs_f64();
    let pacing = PacingReport::read(&pacing_path).context("truth wrote no pacing statistics")?;
    // 3. The rest of the baseline, the probe's placement undone first (its publisher would
    // inherit it). If it fails, the chain's measurement is still reported, against the first
    // part alone (a stop request still stops).
    let (bare_after, after_error) =
        baseline_after(after_n, "samples over the bare iceoryx2 hop", "the chain", || {
            procs::set_process_affinity(&free).and_then(|()| bare_part("after", after_n))
        })?;
    let bare = bare_before.merged(&bare_after);
    let report = Report {
        scenario: &scenario,
        args,
        chain: &chain,
        bare: &bare,
        bare_parts: [&bare_before, &bare_after],
        after_error,
        tracker: &tracker,
        pacing,
        stages: procs::rows(&children),
        probe_s,
    };
    let json = report.json();
    crate::report::write_json(&dir.join("latency.json"), &json)?;
    if let Some(path) = &args.plot {
        std::fs::write(path, report.svg()).with_context(|| format!("cannot write {}", path.display()))?;
    }
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&json)?);
    } else {
        out!("{}", report.text());
    }
    let lost: u64 = tracker.lost.values().sum();
    if lost > 0 {
        bail!("{lost} samples were lost in a real-time run");
    }
    Ok(ExitCode::SUCCESS)
}

fn join_stages(chain: &Chain) -> String {
    let mut s = vec!["truth"];
    s.extend(chain.imu_path().iter().map(|m| m.name()));
    s.join(" → ")
}

/// `strapsim.latency/1`.
#[derive(Debug, Serialize)]
struct LatencyReport {
    schema: &'static str,
    scenario: String,
    chain: String,
    rate_hz: f64,
    duration_s: f64,
    wait: &'static str,
    spin_us: u64,
    pins: Vec<PinRow>,
    /// `--rt-priority`: the sources' SCHED_FIFO priority (null: the normal scheduler).
    rt_priority: Option<u8>,
    pacing: PacingReport,
    samples_lost: u64,
    /// The bare hop, both parts: the ratios' denominator.
    baseline: Summary,
    /// Its part measured before the chain and the part after it.
    baseline_before_chain: Summary,
    baseline_after_chain: Summary,
    /// Why the part after the chain failed (null: it did not; the ratios then take the part
    /// before only).
    baseline_after_chain_error: Option<String>,
    hops: Vec<HopRow>,
    end_to_end: Summary,
    /// End to end from truth's publish of the input that completed each output.
    end_to_end_beyond_delay: Summary,
    algorithmic_delay_samples: u32,
    algorithmic_delay_s: f64,
    stages: Vec<StageRow>,
    probe_wall_s: f64,
}

#[derive(Debug, Serialize)]
pub(crate) struct PinRow {
    pub process: String,
    pub cpu: usize,
}

#[derive(Debug, Serialize)]
struct HopRow {
    name: String,
    from: &'static str,
    to: &'static str,
    latency: Summary,
    p50_ratio: f64,
    p99_ratio: f64,
    /// Outputs not measured: those a block stage flushed at the end of the stream, which no
    /// input of the source completed (a burst, not the hop's latency in real time), in every hop
    /// below it; a stage's initial state, which no input completed, in the stage's own hop and
    /// the probe's (it is published as the stage starts: its delivery measures the probe's
    /// start); any whose input the probe lost.
    left_out: u64,
}

struct Report<'a> {
    scenario: &'a Scenario,
    args: &'a LatencyArgs,
    chain: &'a Chain,
    bare: &'a Distribution,
    /// Before and after the chain.
    bare_parts: [&'a Distribution; 2],
    /// Why the part after the chain failed, if it did.
    after_error: Option<String>,
    tracker: &'a Tracker,
    pacing: PacingReport,
    stages: Vec<StageRow>,
    probe_s: f64,
}

pub(crate) fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 { a / b } else { f64::NAN }
}

impl Report<'_> {
    fn hop_rows(&self) -> Vec<(String, Summary)> {
        self.tracker
            .hops()
            .iter()
            .enumerate()
            .map(|(i, h)| {
                let label = match h.output {
                    Some(o) => format!("{} ({} → {})", h.name, h.input, o),
                    None => format!("probe ({} → probe)", h.input),
                };
                (label, self.tracker.hop_latency(i).summary())
            })
            .collect()
    }

    fn placement(&self) -> String {
        match self.args.rt.rt_priority {
            Some(p) => format!("{}, SCHED_FIFO from {p}", self.args.pins.describe()),
            None => self.args.pins.describe(),
        }
    }

    fn wait(&self) -> String {
        match self.args.wait.wait {
            WaitArg::Event => "event (WaitSet)".into(),
            WaitArg::Spin => "spin".into(),
            WaitArg::SpinThenBlock => format!("spin-then-block ({} µs)", self.args.wait.spin_us),
        }
    }

    fn json(&self) -> LatencyReport {
        let bare = self.bare.summary();
        let hops = self
            .tracker
            .hops()
            .iter()
            .enumerate()
            .map(|(i, h)| {
                let s = self.tracker.hop_latency(i).summary();
                HopRow {
                    name: h.name.clone(),
                    from: h.input.as_str(),
                    to: h.output.map_or("probe", Topic::as_str),
                    latency: s,
                    p50_ratio: ratio(s.p50_us, bare.p50_us),
                    p99_ratio: ratio(s.p99_us, bare.p99_us),
                    left_out: self.tracker.left_out(i),
                }
            })
            .collect();
        let delay = self.tracker.algorithmic_delay_samples;
        LatencyReport {
            schema: "strapsim.latency/1",
            scenario: self.scenario.name.clone(),
            chain: join_stages(self.chain),
            rate_hz: self.args.rate,
            duration_s: self.args.duration,
            wait: self.args.wait.name(),
            spin_us: self.args.wait.spin_us,
            pins: self.args.pins.pin.iter().map(|(n, c)| PinRow { process: n.clone(), cpu: *c }).collect(),
            rt_priority: self.args.rt.rt_priority,
            pacing: self.pacing.clone(),
            samples_lost: self.tracker.lost.values().sum::<u64>(),
            baseline: bare,
            baseline_before_chain: self.bare_parts[0].summary(),
            baseline_after_chain: self.bare_parts[1].summary(),
            baseline_after_chain_error: self.after_error.clone(),
            hops,
            end_to_end: self.tracker.end_to_end().summary(),
            end_to_end_beyond_delay: self.tracker.beyond_delay().summary(),
            algorithmic_delay_samples: delay,
            algorithmic_delay_s: f64::from(delay) / self.args.rate,
            stages: self.stages.clone(),
            probe_wall_s: self.probe_s,
        }
    }

    fn text(&self) -> String {
        let bare = self.bare.summary();
        let p = &self.pacing;
        let late = &p.lateness;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "strapsim latency: {} ({}), {} Hz in real time for {} s; wait {}; {}",
            self.scenario.name,
            join_stages(self.chain),
            self.args.rate,
            self.args.duration,
            self.wait(),
            self.placement()
        );
        let _ = writeln!(
            out,
            "pacing: {} samples, mean period error {:.4} µs, lateness p50 {:.1} p99 {:.1} max {:.1} µs, deadline misses {}",
            p.samples,
            p.mean_period_error_ns / 1e3,
            late.p50_us,
            late.p99_us,
            late.max_us,
            p.deadline_misses
        );
        let _ = writeln!(out, "samples lost: {}", self.tracker.lost.values().sum::<u64>());
        let _ = writeln!(
            out,
            "\n{:<34} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}  {:>8} {:>8}",
            "latency, µs", "count", "p50", "p90", "p99", "p99.9", "max", "p50/bare", "p99/bare"
        );
        let row = |out: &mut String, label: &str, s: &Summary, ratios: bool| {
            let (r50, r99) = if ratios {
                (
                    format!("{:.2}", ratio(s.p50_us, bare.p50_us)),
                    format!("{:.2}", ratio(s.p99_us, bare.p99_us)),
                )
            } else {
                (String::new(), String::new())
            };
            let _ = writeln!(
                out,
                "{label:<34} {:>8} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>8.1}  {r50:>8} {r99:>8}",
                s.count, s.p50_us, s.p90_us, s.p99_us, s.p999_us, s.max_us
            );
        };
        row(&mut out, "bare iceoryx2 hop (baseline)", &bare, false);
        let [before, after] = self.bare_parts.map(Distribution::summary);
        if let Some(e) = &self.after_error {
            let _ = writeln!(
                out,
                "  (the part after the chain failed, {e}: the ratios take the part before it only)"
            );
        }
        if after.count > 0 {
            row(&mut out, "  before the chain", &before, false);
            row(&mut out, "  after the chain", &after, false);
            if let Some(line) = baseline_moved(&before, &after) {
                let _ = writeln!(out, "{line}");
            }
        }
        for (label, s) in self.hop_rows() {
            row(&mut out, &label, &s, true);
        }
        row(&mut out, "end to end (truth → probe)", &self.tracker.end_to_end().summary(), false);
        let delay = self.tracker.algorithmic_delay_samples;
        if delay > 0 {
            row(&mut out, "  beyond the algorithmic delay", &self.tracker.beyond_delay().summary(), false);
            let _ = writeln!(
                out,
                "  (end to end includes {delay} samples = {:.3} s of algorithmic delay; hops are measured from the input that completed each output)",
                f64::from(delay) / self.args.rate
            );
        }
        let left_out: Vec<String> = self
            .tracker
            .hops()
            .iter()
            .enumerate()
            .filter_map(|(i, h)| {
                Some(self.tracker.left_out(i)).filter(|&n| n > 0).map(|n| format!("{} {n}", h.name))
            })
            .collect();
        if !left_out.is_empty() {
            let _ = writeln!(
                out,
                "  (the hops leave out the outputs no input completed: the end of the stream's flush out of a block \
                 stage, and a stage's initial state, in its own hop and the probe's; {})",
                left_out.join(", ")
            );
        }
        let _ = writeln!(out, "\ncpu per process over the run (s):");
        for s in &self.stages {
            let _ = writeln!(out, "  {:<8} {:>8.3}", s.name, s.cpu_s);
        }
        out
    }

    /// CDFs on a log latency axis: baseline, each hop, end to end.
    fn svg(&self) -> String {
        let mut series: Vec<(String, Vec<(f64, f64)>)> = vec![("bare hop".into(), self.bare.cdf())];
        for (i, h) in self.tracker.hops().iter().enumerate() {
            series.push((h.name.clone(), self.tracker.hop_latency(i).cdf()));
        }
        series.push(("end to end".into(), self.tracker.end_to_end().cdf()));
        let all: Vec<f64> =
            series.iter().flat_map(|(_, c)| c.iter().map(|p| p.0)).filter(|v| *v > 0.0).collect();
        let lo = all.iter().copied().fold(f64::INFINITY, f64::min).max(0.1).log10().floor();
        let hi = all.iter().copied().fold(0.0, f64::max).max(1.0).log10().ceil().max(lo + 1.0);
        let (w, h, ml, mr, mt, mb) = (760.0, 420.0, 60.0, 170.0, 36.0, 46.0);
        let x = |v: f64| ml + (v.max(1e-3).log10() - lo) / (hi - lo) * (w - ml - mr);
        let y = |p: f64| mt + (1.0 - p) * (h - mt - mb);
        let colors = ["#000000", "#1f77b4", "#2ca02c", "#ff7f0e", "#d62728", "#9467bd", "#8c564b"];
        let mut s = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n\
             <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
             <text x=\"{ml}\" y=\"20\" font-size=\"14\">strapsim latency: {} at {} Hz, wait {}, {}</text>\n",
            self.scenario.name,
            self.args.rate,
            self.wait(),
            self.placement()
        );
        for k in (lo as i32)..=(hi as i32) {
            let xv = x(10f64.powi(k));
            let _ =
                writeln!(s, "<line x1=\"{xv}\" y1=\"{mt}\" x2=\"{xv}\" y2=\"{}\" stroke=\"#ddd\"/>", h - mb);
            let _ = writeln!(
                s,
                "<text x=\"{xv}\" y=\"{}\" text-anchor=\"middle\">1e{k} µs</text>",
                h - mb + 16.0
            );
        }
        for q in [0.0, 0.5, 0.9, 0.99, 1.0] {
            let yv = y(q);
            let _ =
                writeln!(s, "<line x1=\"{ml}\" y1=\"{yv}\" x2=\"{}\" y2=\"{yv}\" stroke=\"#ddd\"/>", w - mr);
            let _ = writeln!(s, "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{q}</text>", ml - 6.0, yv + 4.0);
        }
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">latency (log)</text>",
            (ml + w - mr) / 2.0,
            h - 8.0
        );
        for (i, (name, cdf)) in series.iter().enumerate() {
            let c = colors[i % colors.len()];
            let pts: Vec<String> = cdf.iter().map(|(v, p)| format!("{:.1},{:.1}", x(*v), y(*p))).collect();
            if !pts.is_empty() {
                let _ = writeln!(
                    s,
                    "<polyline fill=\"none\" stroke=\"{c}\" stroke-width=\"1.5\" points=\"{}\"/>",
                    pts.join(" ")
                );
            }
            let ly = mt + 16.0 * i as f64 + 8.0;
            let _ = writeln!(
                s,
                "<line x1=\"{}\" y1=\"{ly}\" x2=\"{}\" y2=\"{ly}\" stroke=\"{c}\" stroke-width=\"2\"/>",
                w - mr + 10.0,
                w - mr + 30.0
            );
            let _ = writeln!(s, "<text x=\"{}\" y=\"{}\">{}</text>", w - mr + 36.0, ly + 4.0, esc(name));
        }
        s + "</svg>\n"
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// The baseline's part after the measurement (`n` of its samples; `what` they are, `after` what
/// they follow): its distribution, or, if it fails, an empty one and the error's text, so that
/// the measurement before it is still reported against the first part (a stop request still
/// stops).
pub(crate) fn baseline_after(
    n: u64,
    what: &str,
    after: &str,
    part: impl FnOnce() -> Result<Distribution>,
) -> Result<(Distribution, Option<String>)> {
    if n == 0 {
        return Ok((Distribution::new(), None));
    }
    note!("strapsim latency: baseline: the other {n} {what}");
    match part() {
        Ok(d) => Ok((d, None)),
        Err(e) if strapsim_bus::stop_requested() => Err(e),
        Err(e) => {
            note!(
                "strapsim latency: warning: the baseline's part after {after} failed ({e:#}); the ratios take the part before it only"
            );
            Ok((Distribution::new(), Some(format!("{e:#}"))))
        }
    }
}

/// The report's line when the baseline's two parts differ by more than 1.5× at p50 or p99.
pub(crate) fn baseline_moved(before: &Summary, after: &Summary) -> Option<String> {
    let moved = |a: f64, b: f64| !(2.0 / 3.0..=1.5).contains(&ratio(a, b));
    (moved(after.p50_us, before.p50_us) || moved(after.p99_us, before.p99_us)).then(|| {
        format!(
            "  (the bare hop moved between its parts, p50 {:.1} → {:.1} µs, p99 {:.1} → {:.1} µs: \
             the machine's speed changed during the run; the ratios take both parts)",
            before.p50_us, after.p50_us, before.p99_us, after.p99_us
        )
    })
}
