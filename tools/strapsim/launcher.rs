//! `strapsim run`: launches the chain of a scenario as one process per stage plus the
//! recorder, watches them, and writes the run folder (CSV per topic, the scenario, summary).

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use serde_json::json;
use strapsim_analysis::metrics::compare;
use strapsim_bus::{cleanup_dead_nodes, stop_requested};
use strapsim_protocol::csv::{StateRow, read_all};
use strapsim_protocol::{NavSample, Topic, TruthSample};
use strapsim_record::{Format, TopicSummary, topic_path};

use crate::chain::{Topology, run_offline};
use crate::offline::{comparison_json, comparison_text, generator};
use crate::scenario::Scenario;

/// Options of `strapsim run`.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub scenario: String,
    pub out: Option<PathBuf>,
    pub name: Option<String>,
    pub offline: bool,
    pub record: Option<Vec<Topic>>,
    pub format: Format,
    pub rate: Option<f64>,
    pub duration: Option<f64>,
    pub mode: LiveMode,
}

/// One child process of a live run.
#[derive(Debug)]
pub struct Stage {
    pub name: &'static str,
    pub child: Child,
    pub log: PathBuf,
    exit: Option<Exit>,
}

/// How a child ended, and what it cost.
#[derive(Debug, Clone, Copy)]
struct Exit {
    code: Option<i32>,
    signal: Option<i32>,
    user_s: f64,
    sys_s: f64,
}

impl Exit {
    fn ok(&self) -> bool {
        self.code == Some(0)
    }

    fn describe(&self) -> String {
        match (self.code, self.signal) {
            (Some(c), _) => format!("exited with status {c}"),
            (None, Some(s)) => format!("was killed by signal {s} ({})", signal_name(s)),
            _ => "ended".into(),
        }
    }
}

fn signal_name(s: i32) -> &'static str {
    match s {
        libc::SIGKILL => "SIGKILL",
        libc::SIGTERM => "SIGTERM",
        libc::SIGINT => "SIGINT",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        _ => "signal",
    }
}

/// Reaps `pid` if it has ended (or waits for it when `block`), with its CPU usage.
fn reap(pid: u32, block: bool) -> Option<Exit> {
    let mut status = 0;
    // SAFETY: rusage is plain data; wait4 writes it and `status` for our own child.
    let mut usage: libc::rusage = unsafe { core::mem::zeroed() };
    let flags = if block { 0 } else { libc::WNOHANG };
    // SAFETY: pid is a child of this process that has not been reaped yet.
    let r = unsafe { libc::wait4(pid as libc::pid_t, &mut status, flags, &mut usage) };
    if r <= 0 {
        return None;
    }
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    Some(Exit {
        code: libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status)),
        signal: libc::WIFSIGNALED(status).then(|| libc::WTERMSIG(status)),
        user_s: secs(usage.ru_utime),
        sys_s: secs(usage.ru_stime),
    })
}

fn unique_run_name(scenario: &str) -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let base: String = scenario
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' })
        .take(32)
        .collect();
    format!("{base}-{secs}-{}", std::process::id())
}

fn spawn(name: &'static str, args: &[String], logs: &Path) -> Result<Stage> {
    let exe = std::env::current_exe().context("cannot find the strapsim executable")?;
    let log = logs.join(format!("{name}.log"));
    let out = File::create(&log).with_context(|| format!("cannot create {}", log.display()))?;
    let err = out.try_clone()?;
    let child = Command::new(exe)
        .args(args)
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err)
        .spawn()
        .with_context(|| format!("cannot start the {name} process"))?;
    Ok(Stage { name, child, log, exit: None })
}

/// Stops the children that still run: SIGTERM, then SIGKILL after `grace`.
fn stop_all(stages: &mut [Stage], grace: Duration) {
    for s in stages.iter().filter(|s| s.exit.is_none()) {
        // SAFETY: signalling our own, not yet reaped, child.
        unsafe { libc::kill(s.child.id() as libc::pid_t, libc::SIGTERM) };
    }
    let start = Instant::now();
    while stages.iter().any(|s| s.exit.is_none()) && start.elapsed() < grace {
        for s in stages.iter_mut().filter(|s| s.exit.is_none()) {
            s.exit = reap(s.child.id(), false);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    for s in stages.iter_mut().filter(|s| s.exit.is_none()) {
        let _ = s.child.kill();
        s.exit = reap(s.child.id(), true);
    }
    cleanup_dead_nodes();
}

fn log_tail(path: &Path, lines: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let all: Vec<&str> = text.lines().collect();
    all[all.len().saturating_sub(lines)..].iter().map(|l| format!("    {l}\n")).collect()
}

pub fn run(opts: &RunOptions) -> Result<ExitCode> {
    strapsim_bus::init();
    let mut opts = opts.clone();
    let opts = &mut opts;
    let mut scenario = Scenario::load(&opts.scenario)?;
    let truth_gen = generator(&mut scenario, opts.rate, opts.duration)?;
    let run = opts.name.clone().unwrap_or_else(|| unique_run_name(&scenario.name));
    if !strapsim_protocol::is_valid_run_name(&run) {
        bail!("--name: `{run}` is not a valid run name (1-64 characters of [A-Za-z0-9_.-])");
    }
    let dir = opts.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(&run));
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs)
        .with_context(|| format!("cannot create the run folder {}", dir.display()))?;
    let scenario_path = dir.join("scenario.toml");
    std::fs::write(&scenario_path, &scenario.text)
        .with_context(|| format!("cannot write {}", scenario_path.display()))?;
    if opts.mode.realtime.is_some() {
        if opts.offline {
            bail!("--realtime paces the live chain; it has no meaning with --offline");
        }
        opts.mode.pacing_out = Some(dir.join("pacing.json"));
    }
    let topo = Topology::of(&scenario);
    let recorded = opts.record.clone().unwrap_or_else(|| topo.topics.clone());
    for t in &recorded {
        if !topo.topics.contains(t) {
            bail!("--record: this scenario's chain has no `{t}` topic (it has {})", join(&topo.topics));
        }
    }
    let samples_planned = truth_gen.planned_samples();
    let start = Instant::now();
    let mut rows = Vec::new();
    let (samples, summaries) = if opts.offline {
        let (n, summaries) = run_offline(&scenario, truth_gen, &dir, &recorded, opts.format)?;
        // SAFETY: rusage is plain data written by getrusage.
        let mut u: libc::rusage = unsafe { core::mem::zeroed() };
        // SAFETY: RUSAGE_SELF of this process.
        unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
        let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        rows.push(json!({"name": "offline", "pid": std::process::id(), "exit": 0,
            "user_s": secs(u.ru_utime), "sys_s": secs(u.ru_stime), "cpu_s": secs(u.ru_utime) + secs(u.ru_stime)}));
        (n, summaries)
    } else {
        drop(truth_gen);
        let summaries = run_live(&run, &scenario_path, &dir, &logs, &topo, &recorded, opts, &mut rows)?;
        let samples =
            summaries.iter().find(|s| s.topic == topo.ins_input).map_or(samples_planned, |s| s.rows);
        (samples, summaries)
    };
    let wall = start.elapsed().as_secs_f64();
    write_summary(&run, &scenario, &dir, opts, samples, wall, &rows, &summaries)?;
    Ok(ExitCode::SUCCESS)
}

fn join(topics: &[Topic]) -> String {
    topics.iter().map(|t| t.as_str()).collect::<Vec<_>>().join(", ")
}

/// How the processes of a live chain run: pacing, waiting, placement.
#[derive(Debug, Clone, Default)]
pub struct LiveMode {
    /// Real-time pacing of truth at this speed (None: as fast as possible).
    pub realtime: Option<f64>,
    /// `--wait` and `--spin-us` of every consumer.
    pub wait: Vec<String>,
    /// CPU of each process by name (`truth`, `ins`, ..., `record`, `probe`); `all` for every one.
    pub pins: Vec<(String, usize)>,
    /// Where truth writes its pacing statistics (real time only).
    pub pacing_out: Option<PathBuf>,
}

impl LiveMode {
    /// The CPU `name` is pinned to, if any.
    pub fn cpu_of(&self, name: &str) -> Option<usize> {
        self.pins
            .iter()
            .find(|(n, _)| n == name)
            .or_else(|| self.pins.iter().find(|(n, _)| n == "all"))
            .map(|(_, c)| *c)
    }
}

/// Pins process `pid` (0: this one) to `cpu`.
pub fn pin(pid: u32, cpu: usize) -> Result<()> {
    // SAFETY: cpu_set_t is plain data; CPU_ZERO/CPU_SET write within it.
    let mut set: libc::cpu_set_t = unsafe { core::mem::zeroed() };
    unsafe {
        libc::CPU_ZERO(&mut set);
        libc::CPU_SET(cpu, &mut set);
    }
    // SAFETY: a valid cpu set for an existing process.
    let r = unsafe { libc::sched_setaffinity(pid as libc::pid_t, size_of::<libc::cpu_set_t>(), &set) };
    if r != 0 {
        bail!("cannot pin pid {pid} to CPU {cpu}: {}", std::io::Error::last_os_error());
    }
    Ok(())
}

/// What a live chain consists of.
#[derive(Debug, Clone)]
pub struct ChainSpec<'a> {
    pub run: &'a str,
    pub scenario_path: &'a Path,
    pub logs: &'a Path,
    pub topo: &'a Topology,
    /// Topics the run's recorder records into `record_dir` (none: no recorder).
    pub recorded: &'a [Topic],
    pub record_dir: &'a Path,
    pub format: Format,
    /// Topics another chain member (the latency probe) subscribes to.
    pub probed: &'a [Topic],
    pub rate: Option<f64>,
    pub duration: Option<f64>,
    pub mode: &'a LiveMode,
}

/// Starts the processes of a chain (recorder first, truth last), pinned as asked.
pub fn spawn_chain(c: &ChainSpec<'_>) -> Result<Vec<Stage>> {
    let scen = c.scenario_path.display().to_string();
    let mut overrides = Vec::new();
    if let Some(r) = c.rate {
        overrides.extend(["--rate".to_string(), r.to_string()]);
    }
    if let Some(d) = c.duration {
        overrides.extend(["--duration".to_string(), d.to_string()]);
    }
    overrides.extend(c.mode.wait.iter().cloned());
    let expect = |topics: &[Topic]| -> String {
        topics
            .iter()
            .map(|t| {
                format!(
                    "{t}={}",
                    c.topo.expected_subscribers(*t, c.recorded) + usize::from(c.probed.contains(t))
                )
            })
            .collect::<Vec<_>>()
            .join(",")
    };
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<String>>();
    let mut specs: Vec<(&'static str, Vec<String>)> = Vec::new();
    if !c.recorded.is_empty() {
        let format = c.format.extension();
        let topics = join(c.recorded).replace(' ', "");
        let dir = c.record_dir.display().to_string();
        let mut args = s(&[
            "record",
            "--run",
            c.run,
            "--topic",
            &topics,
            "--out",
            &dir,
            "--format",
            format,
            "--from-start",
        ]);
        args.extend(c.mode.wait.iter().take(2).cloned());
        specs.push(("record", args));
    }
    for (kind, _) in &c.topo.imu_stages {
        let mut args = s(&[
            kind.name(),
            "--live",
            "--scenario",
            &scen,
            "--run",
            c.run,
            "--expect",
            &expect(&[kind.output()]),
        ]);
        args.extend(overrides.iter().cloned());
        specs.push((kind.name(), args));
    }
    let mut ins = s(&["ins", "--live", "--scenario", &scen, "--run", c.run]);
    ins.extend(s(&["--input", c.topo.ins_input.as_str(), "--expect", &expect(&[Topic::Nav])]));
    ins.extend(overrides.iter().cloned());
    specs.push(("ins", ins));
    let mut truth =
        s(&["truth", &scen, "--live", "--run", c.run, "--expect", &expect(&[Topic::Truth, Topic::ImuIdeal])]);
    truth.extend(overrides.iter().cloned());
    if let Some(speed) = c.mode.realtime {
        truth.extend(s(&["--realtime", "--speed", &speed.to_string()]));
        if let Some(p) = &c.mode.pacing_out {
            truth.extend(s(&["--pacing-out", &p.display().to_string()]));
        }
    }
    specs.push(("truth", truth));

    let mut stages = Vec::new();
    for (name, args) in specs {
        let started = spawn(name, &args, c.logs).and_then(|st| {
            if let Some(cpu) = c.mode.cpu_of(name) {
                pin(st.child.id(), cpu)?;
            }
            Ok(st)
        });
        match started {
            Ok(st) => stages.push(st),
            Err(e) => {
                stop_all(&mut stages, Duration::from_millis(500));
                return Err(e);
            }
        }
    }
    eprintln!(
        "strapsim run {}: started {} (pids {})",
        c.run,
        stages.iter().map(|s| s.name).collect::<Vec<_>>().join(", "),
        stages.iter().map(|s| s.child.id().to_string()).collect::<Vec<_>>().join(", ")
    );
    Ok(stages)
}

/// Reaps the children that have ended; returns the index of the first that failed.
pub fn poll_stages(stages: &mut [Stage]) -> Option<usize> {
    let mut failed = None;
    for (i, s) in stages.iter_mut().enumerate().filter(|(_, s)| s.exit.is_none()) {
        s.exit = reap(s.child.id(), false);
        if matches!(s.exit, Some(e) if !e.ok()) && failed.is_none() {
            failed = Some(i);
        }
    }
    failed
}

/// Whether every child has ended.
pub fn all_ended(stages: &[Stage]) -> bool {
    stages.iter().all(|s| s.exit.is_some())
}

/// Stops the chain after a failure or an interruption and says why.
pub fn fail_run(run: &str, stages: &mut [Stage], failed: Option<usize>) -> anyhow::Error {
    stop_all(stages, Duration::from_millis(1500));
    match failed {
        Some(i) => {
            let s = &stages[i];
            let e = s.exit.expect("reaped");
            anyhow::anyhow!(
                "stage `{}` (pid {}) {}; the run was stopped. Last lines of {}:\n{}",
                s.name,
                s.child.id(),
                e.describe(),
                s.log.display(),
                log_tail(&s.log, 8)
            )
        }
        None => anyhow::anyhow!("interrupted: every stage of run {run} was stopped"),
    }
}

/// The `stages` rows of summary.json.
pub fn stage_rows(stages: &[Stage]) -> Vec<serde_json::Value> {
    stages
        .iter()
        .map(|s| {
            let e = s.exit.unwrap_or(Exit { code: None, signal: None, user_s: 0.0, sys_s: 0.0 });
            json!({
                "name": s.name, "pid": s.child.id(), "exit": e.code, "signal": e.signal,
                "user_s": e.user_s, "sys_s": e.sys_s, "cpu_s": e.user_s + e.sys_s,
                "log": s.log.display().to_string(),
            })
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn run_live(
    run: &str,
    scenario_path: &Path,
    dir: &Path,
    logs: &Path,
    topo: &Topology,
    recorded: &[Topic],
    opts: &RunOptions,
    stage_rows_out: &mut Vec<serde_json::Value>,
) -> Result<Vec<TopicSummary>> {
    let spec = ChainSpec {
        run,
        scenario_path,
        logs,
        topo,
        recorded,
        record_dir: dir,
        format: opts.format,
        probed: &[],
        rate: opts.rate,
        duration: opts.duration,
        mode: &opts.mode,
    };
    let mut stages = spawn_chain(&spec)?;
    let mut last_cleanup = Instant::now();
    while !all_ended(&stages) {
        if let Some(i) = poll_stages(&mut stages) {
            let e = fail_run(run, &mut stages, Some(i));
            stage_rows_out.extend(stage_rows(&stages));
            return Err(e);
        }
        if stop_requested() {
            return Err(fail_run(run, &mut stages, None));
        }
        if last_cleanup.elapsed() > strapsim_bus::LIVENESS_TICK {
            cleanup_dead_nodes();
            last_cleanup = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    stage_rows_out.extend(stage_rows(&stages));
    let summaries = recorded
        .iter()
        .map(|&t| {
            let path = topic_path(dir, t, opts.format);
            let rows = count_rows(&path, opts.format, t).unwrap_or(0);
            TopicSummary { topic: t, path, rows, missed_before_attach: 0, missed_in_gaps: 0, ended: true }
        })
        .collect();
    Ok(summaries)
}

/// Data rows of a recorded file (a CSV is streamed, not loaded: a recording can be gigabytes).
fn count_rows(path: &Path, format: Format, topic: Topic) -> Result<u64> {
    Ok(match format {
        Format::Csv => {
            let mut r = std::io::BufReader::with_capacity(1 << 16, std::fs::File::open(path)?);
            let mut lines = 0u64;
            loop {
                let buf = std::io::BufRead::fill_buf(&mut r)?;
                if buf.is_empty() {
                    break;
                }
                lines += buf.iter().filter(|&&b| b == b'\n').count() as u64;
                let n = buf.len();
                std::io::BufRead::consume(&mut r, n);
            }
            lines.saturating_sub(1)
        }
        Format::Raw => {
            let len =
                std::fs::metadata(path)?.len().saturating_sub(strapsim_protocol::raw::HEADER_LEN as u64);
            len / topic.payload().size() as u64
        }
    })
}

/// Reads a recorded truth or nav file as rows.
fn state_rows(dir: &Path, topic: Topic, format: Format) -> Result<Vec<StateRow>> {
    let path = topic_path(dir, topic, format);
    Ok(match format {
        Format::Csv => read_all::<StateRow>(&path)?,
        Format::Raw if topic == Topic::Truth => strapsim_protocol::raw::read_all::<TruthSample>(&path)?
            .iter()
            .map(|s| strapsim_nav::row_from_wire(s.header.seq, s.header.sim_time_ns, &s.state))
            .collect(),
        Format::Raw => strapsim_protocol::raw::read_all::<NavSample>(&path)?
            .iter()
            .map(|s| strapsim_nav::row_from_wire(s.header.seq, s.header.sim_time_ns, &s.state))
            .collect(),
    })
}

#[allow(clippy::too_many_arguments)]
fn write_summary(
    run: &str,
    scenario: &Scenario,
    dir: &Path,
    opts: &RunOptions,
    samples: u64,
    wall_s: f64,
    stages: &[serde_json::Value],
    recorded: &[TopicSummary],
) -> Result<()> {
    let has = |t| recorded.iter().any(|s| s.topic == t);
    let comparison = if has(Topic::Truth) && has(Topic::Nav) {
        let nav = state_rows(dir, Topic::Nav, opts.format)?;
        let truth = state_rows(dir, Topic::Truth, opts.format)?;
        Some(compare(&nav, &truth))
    } else {
        None
    };
    let nav_path = topic_path(dir, Topic::Nav, opts.format);
    let truth_path = topic_path(dir, Topic::Truth, opts.format);
    let summary = json!({
        "schema": "strapsim.run/1",
        "run": run,
        "mode": if opts.offline { "offline" } else { "live" },
        "scenario": scenario.name,
        "seed": scenario.seed,
        "imu_rate_hz": scenario.trajectory.imu_rate_hz,
        "samples": samples,
        "wall_s": wall_s,
        "throughput_samples_per_s": samples as f64 / wall_s,
        "stages": stages,
        "recorded": recorded.iter().map(|s| json!({
            "topic": s.topic.as_str(), "file": s.path.file_name().map(|f| f.to_string_lossy().into_owned()), "rows": s.rows,
        })).collect::<Vec<_>>(),
        "ins_errors": comparison.as_ref().map(|c| comparison_json(c, &nav_path, &truth_path)),
        "pacing": opts.mode.pacing_out.as_ref().and_then(|p| std::fs::read_to_string(p).ok()).and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok()),
    });
    let json_path = dir.join("summary.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("cannot write {}", json_path.display()))?;

    let mut text = format!(
        "run {run} ({}, scenario {}, seed {}): {samples} IMU samples at {} Hz\n\
         wall {wall_s:.3} s, {:.0} samples/s through the chain\n\n{:<8} {:>8} {:>8} {:>9} {:>9} {:>9}\n",
        if opts.offline { "offline, one process" } else { "live, one process per stage" },
        scenario.name,
        scenario.seed,
        scenario.trajectory.imu_rate_hz,
        samples as f64 / wall_s,
        "stage",
        "pid",
        "exit",
        "cpu_s",
        "user_s",
        "sys_s"
    );
    for s in stages {
        text += &format!(
            "{:<8} {:>8} {:>8} {:>9.3} {:>9.3} {:>9.3}\n",
            s["name"].as_str().unwrap_or("?"),
            s["pid"].to_string(),
            match (s["exit"].as_i64(), s["signal"].as_i64()) {
                (Some(c), _) => c.to_string(),
                (None, Some(sig)) => format!("sig {sig}"),
                _ => "-".into(),
            },
            s["cpu_s"].as_f64().unwrap_or(0.0),
            s["user_s"].as_f64().unwrap_or(0.0),
            s["sys_s"].as_f64().unwrap_or(0.0)
        );
    }
    text += "\nrecorded:";
    for s in recorded {
        text += &format!(
            " {} ({} rows)",
            s.path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default(),
            s.rows
        );
    }
    text += "\n";
    if let Some(c) = &comparison {
        text += "\nINS errors vs truth:\n";
        text += &comparison_text(c, &nav_path.display().to_string(), &truth_path.display().to_string());
    }
    let txt_path = dir.join("summary.txt");
    std::fs::write(&txt_path, &text).with_context(|| format!("cannot write {}", txt_path.display()))?;
    print!("{text}");
    eprintln!("strapsim run: wrote {}", dir.display());
    Ok(())
}
