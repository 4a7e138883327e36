//! `strapsim run`: launches the chain of a scenario as one process per stage plus the
//! recorder, watches them, and writes the run folder (CSV per topic, the scenario, summary).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use strapsim_analysis::metrics::compare;
use strapsim_bus::{cleanup_dead_nodes, stop_requested};
use strapsim_protocol::csv::{CsvReader, StateRow};
use strapsim_protocol::{NavSample, Topic, TruthSample};
use strapsim_record::{Format, TopicSummary, topic_path};

use crate::args::{FormatArg, LinkArgs, Overrides, PaceArgs, PinArgs, RtArgs, WaitArgs, parse_topic};
use crate::chain::{Chain, run_offline};
use crate::procs::{self, ChainSpec, StopReason};
use crate::progress::{Progress, Unit};
use crate::report::{CompareReport, PacingReport, RecordedRow, RunSummary, StageRow, comparison_text};
use crate::scenario::{self, Scenario};

#[derive(Debug, Args)]
pub struct RunArgs {
    /// A built-in scenario (see `strapsim scenarios`) or a TOML file [default: demo].
    pub scenario: Option<String>,
    /// The run folder [default: runs/<RUN>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The run name [default: unique per invocation].
    #[arg(long)]
    pub name: Option<String>,
    /// Run the same stages in this one process, without IPC (the offline twin).
    #[arg(long)]
    pub offline: bool,
    /// Topics to record [default: every topic of the chain].
    #[arg(long, value_delimiter = ',', value_parser = parse_topic)]
    pub record: Option<Vec<Topic>>,
    #[arg(long, value_enum, default_value_t = FormatArg::Csv)]
    pub format: FormatArg,
    #[command(flatten)]
    pub overrides: Overrides,
    #[command(flatten)]
    pub pace: PaceArgs,
    #[command(flatten)]
    pub wait: WaitArgs,
    #[command(flatten)]
    pub pins: PinArgs,
    #[command(flatten)]
    pub rt: RtArgs,
    /// How long a lossless opt-in consumer (port `lossless/...`) may block the chain before the
    /// run fails naming it, s; a stalled chain member is reported after it too.
    #[arg(long, value_name = "S", default_value_t = 5.0)]
    pub stall_timeout: f64,
    #[command(flatten)]
    pub replay: RunReplayArgs,
    /// Bridge these topics to Zenoh (keys `strapsim/v1/<RUN>/<topic>`) with a lossless
    /// `strapsim bridge` process of the run, a chain member like the recorder: the run starts
    /// once a Zenoh subscriber of every key is there, and fails naming the bridge if none comes
    /// within --start-timeout, or one goes away for longer than --stall-timeout. Needs
    /// --connect, --listen or --zenoh-config.
    #[arg(long, value_delimiter = ',', value_parser = parse_topic, value_name = "TOPICS")]
    pub bridge: Option<Vec<Topic>>,
    /// With --bridge: how long the bridge waits at the start for a Zenoh subscriber of every
    /// key before the run fails, s [default: the longer of --stall-timeout and 10 s].
    #[arg(long, value_name = "S", requires = "bridge")]
    pub start_timeout: Option<f64>,
    #[command(flatten)]
    pub link: LinkArgs,
}

/// A recorded IMU log instead of the scenario's truth and IMU stages.
#[derive(Debug, Args)]
pub struct RunReplayArgs {
    /// Replay this IMU log (protocol CSV, raw, or EuRoC imu0/data.csv; see `strapsim replay
    /// --help`) on --replay-topic instead of truth (and imu): the chain's stages downstream of
    /// that topic run on it; the scenario gives their settings, its rate must be the log's.
    #[arg(long, value_name = "IMU_LOG")]
    pub replay: Option<PathBuf>,
    /// The IMU topic the log replaces (with --replay).
    #[arg(long, value_name = "TOPIC", default_value = "imu/raw", requires = "replay")]
    pub replay_topic: String,
    /// Replay a log whose time base has gaps (each reported) instead of refusing it.
    #[arg(long, requires = "replay")]
    pub allow_gaps: bool,
    /// Truth or nav CSV with the INS's initial state at the start of the log's first interval
    /// [default: the scenario's initial state, which must be at that time] (with --replay).
    #[arg(long, value_name = "TRUTH_CSV", requires = "replay")]
    pub init_from: Option<PathBuf>,
}

impl RunReplayArgs {
    /// The scenario with the `[replay]` table these arguments describe (paths made absolute:
    /// the stage processes read them from the run folder's scenario.toml).
    fn apply(&self, scenario: Scenario) -> Result<Scenario> {
        let Some(file) = &self.replay else { return Ok(scenario) };
        let absolute = |p: &Path, what: &str| {
            p.canonicalize().with_context(|| format!("{what} {}: cannot open it", p.display()))
        };
        let spec = crate::replay::ReplaySpec {
            file: absolute(file, "--replay")?,
            topic: Some(self.replay_topic.clone()),
            allow_gaps: self.allow_gaps,
            init_from: self.init_from.as_deref().map(|p| absolute(p, "--init-from")).transpose()?,
        };
        let (samples, base) = crate::replay::Replay::open(&spec.file, spec.allow_gaps)?.check_all()?;
        note!(
            "strapsim run: replaying {} ({samples} samples, median period {} s{})",
            file.display(),
            strapsim_protocol::ns_to_s(base.period_ns),
            if base.gaps > 0 { format!(", {} gaps", base.gaps) } else { String::new() }
        );
        scenario.with_replay(&spec)
    }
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

/// How a run ended.
#[derive(Debug)]
enum Ended {
    Complete,
    /// By a termination signal (or stop request) to the launcher.
    Interrupted,
    /// A stage failed: the message names it.
    Failed(anyhow::Error),
}

/// Checks a run name before anything uses it: valid, and not the name of a live run.
fn check_run_name(run: &str) -> Result<()> {
    if !strapsim_protocol::is_valid_run_name(run) {
        bail!("--name: `{run}` is not a valid run name (1-64 characters of [A-Za-z0-9_.-], not only dots)");
    }
    let live: Vec<_> = strapsim_bus::list_topics()?
        .into_iter()
        .filter(|t| t.run == run && t.publishers + t.subscribers > 0)
        .collect();
    if !live.is_empty() {
        bail!(
            "--name: run `{run}` is live ({} topics with live publishers or subscribers, e.g. {}): \
             choose another name, or stop that run first (`strapsim topics` lists live runs)",
            live.len(),
            live[0].topic
        );
    }
    Ok(())
}

pub fn run(a: &RunArgs) -> Result<ExitCode> {
    strapsim_bus::init();
    // Nodes of processes that were killed (during a previous run's start, say) leave their
    // resources behind until some node cleans them: this one, now.
    cleanup_dead_nodes();
    let speed = a.pace.speed()?;
    let arg = a.scenario.as_deref().unwrap_or(scenario::DEFAULT);
    let scenario = a.replay.apply(Scenario::load_with(arg, &a.overrides)?)?;
    let chain = Chain::of(&scenario)?;
    if !chain.left_out.is_empty() {
        note!(
            "strapsim run: the replay leaves out {} (they read topics only truth and the stages it replaces publish)",
            chain.left_out.join(", ")
        );
    }
    let samples_planned = scenario.generator()?.planned_samples();
    let run = a.name.clone().unwrap_or_else(|| unique_run_name(&scenario.name));
    check_run_name(&run)?;
    if speed.is_some() && a.offline {
        bail!("--realtime paces the live chain; it has no meaning with --offline");
    }
    if let Some(p) = a.rt.rt_priority
        && speed.is_none()
    {
        bail!(
            "--rt-priority {p}: only with --realtime (a chain as fast as possible under SCHED_FIFO \
             would hold the CPUs from everything else)"
        );
    }
    let fifo = a.rt.check(&a.wait, chain.max_depth())?;
    let mut recorded = a.record.clone().unwrap_or_else(|| chain.topics.clone());
    recorded.sort();
    recorded.dedup();
    for t in &recorded {
        if !chain.topics.contains(t) {
            bail!(
                "--record: this scenario's chain has no `{t}` topic (it has {})",
                Chain::join(&chain.topics)
            );
        }
    }
    let extra = bridge_member(a, &run, &chain)?;
    let dir = a.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(&run));
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs)
        .with_context(|| format!("cannot create the run folder {}", dir.display()))?;
    let _lock = crate::out::FolderLock::take(&dir).context("--out")?;
    let scenario_text = scenario.text_with(&a.overrides)?;
    // An earlier run's summary and report in this folder would describe files this run is
    // replacing (and a run that is killed writes none of its own).
    for stale in ["summary.json", "summary.txt", "report.html", "report.md", "pacing.json"] {
        let path = dir.join(stale);
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(e).with_context(|| format!("cannot remove the earlier run's {}", path.display()));
            }
            _ => {}
        }
    }
    let scenario_path = dir.join("scenario.toml");
    std::fs::write(&scenario_path, scenario_text)
        .with_context(|| format!("cannot write {}", scenario_path.display()))?;
    let pacing_out = speed.map(|_| dir.join("pacing.json"));
    let format: Format = a.format.into();
    // The run's wall time ends with the chain: counting the recorded files' rows afterwards is
    // not the chain's time (0.3 s for the 500 MB of CSV of a 600 000-sample demo run, 15 % of
    // the time it took before).
    let start = Instant::now();
    let (samples, summaries, stages, ended, wall) = if a.offline {
        let bar = Progress::new(&format!("run {}", scenario.name), samples_planned, Unit::Samples);
        let r = run_offline(&scenario, &chain, &dir, &recorded, format, &mut |steps| bar.set(steps))?;
        let wall = start.elapsed().as_secs_f64();
        drop(bar);
        let ended = if r.interrupted { Ended::Interrupted } else { Ended::Complete };
        (r.steps, r.recorded, vec![procs::own_usage("offline")], ended, wall)
    } else {
        strapsim_bus::check_shm(&chain.topics)?;
        let spec = ChainSpec {
            run: &run,
            scenario_path: &scenario_path,
            logs: &logs,
            chain: &chain,
            recorded: &recorded,
            record_dir: &dir,
            format: a.format,
            probed: &[],
            overrides: a.overrides,
            wait: a.wait,
            pins: &a.pins,
            pace: a.pace,
            pacing_out: pacing_out.clone(),
            stall_timeout_s: a.stall_timeout,
            fifo,
            extra: &extra,
        };
        let watch = LiveProgress::new(&scenario, &dir, &recorded, format)?;
        let (stages, ended) = run_live(&spec, watch)?;
        let wall = start.elapsed().as_secs_f64();
        let summaries: Vec<TopicSummary> = recorded
            .iter()
            .map(|&t| {
                let path = topic_path(&dir, t, format);
                let rows = count_rows(&path, format, t).unwrap_or(0);
                let ended = matches!(ended, Ended::Complete);
                TopicSummary { topic: t, path, rows, missed_before_attach: 0, missed_in_gaps: 0, ended }
            })
            .collect();
        let ins_input = chain.member("ins").and_then(|m| m.inputs.first().copied());
        let samples =
            summaries.iter().find(|s| Some(s.topic) == ins_input).map_or(samples_planned, |s| s.rows);
        (samples, summaries, stages, ended, wall)
    };
    let pacing = pacing_out.as_deref().and_then(|p| PacingReport::read(p).ok());
    let reason = match &ended {
        Ended::Complete => None,
        Ended::Interrupted => Some(interruption()),
        Ended::Failed(e) => Some(crate::error_text(e)),
    };
    let run_info = RunInfo { run: &run, scenario: &scenario, dir: &dir, offline: a.offline, format };
    let summary_ended = write_summary(&run_info, samples, wall, stages, &summaries, pacing, reason)?;
    match (ended, summary_ended) {
        (Ended::Failed(e), _) => Err(e),
        (Ended::Interrupted, _) | (_, false) => {
            note!("strapsim run: {}", interruption());
            Ok(ExitCode::from(strapsim_bus::stop_signal().map_or(1, strapsim_bus::signal_exit_code)))
        }
        (Ended::Complete, true) => {
            // A termination signal after the last sample still ends the run as one: the report
            // is skipped if it comes first, and the status says it came.
            let stopped = || strapsim_bus::stop_signal().map(strapsim_bus::signal_exit_code);
            if let Some(code) = stopped() {
                note!(
                    "strapsim run: {} before the report (the recorded files and the summary are complete; `strapsim report {}` writes it)",
                    interruption(),
                    dir.display()
                );
                return Ok(ExitCode::from(code));
            }
            let w = crate::figures::write(&dir).with_context(|| {
                format!(
                    "writing the run report (the recorded files are complete; `strapsim report {}` retries)",
                    dir.display()
                )
            })?;
            note!("strapsim run: report {} ({} figures)", w.html.display(), w.svgs.len());
            if let Some(code) = stopped() {
                note!("strapsim run: {} while the report was written (it is complete)", interruption());
                return Ok(ExitCode::from(code));
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// "interrupted by SIGINT".
/// The bridge process `--bridge` asks for (none without it).
fn bridge_member(a: &RunArgs, run: &str, chain: &Chain) -> Result<Vec<procs::Extra>> {
    let Some(topics) = &a.bridge else {
        if !a.link.is_empty() {
            bail!("--connect, --listen and --zenoh-config are for --bridge");
        }
        return Ok(Vec::new());
    };
    if a.offline {
        bail!("--bridge bridges the live chain; it has no meaning with --offline");
    }
    for t in topics {
        if !chain.topics.contains(t) {
            bail!(
                "--bridge: this scenario's chain has no `{t}` topic (it has {})",
                Chain::join(&chain.topics)
            );
        }
    }
    bridge_argv(a, run, topics).map(|argv| vec![procs::Extra { name: "bridge", argv, reads: topics.clone() }])
}

#[cfg(feature = "zenoh")]
fn bridge_argv(a: &RunArgs, run: &str, topics: &[Topic]) -> Result<Vec<String>> {
    a.link.link()?;
    let b = crate::cmd::bridge::BridgeArgs {
        run: run.to_owned(),
        topics: topics.to_vec(),
        zenoh_run: None,
        link: a.link.clone(),
        lossless: true,
        from_zenoh: false,
        expect: Vec::new(),
        stall_timeout: a.stall_timeout,
        start_timeout: a.start_timeout,
        idle: crate::args::IdleArgs::default(),
        wait: a.wait,
    };
    if let Some(t) = a.start_timeout {
        crate::args::seconds("--start-timeout", t)?;
    }
    Ok(b.argv())
}

#[cfg(not(feature = "zenoh"))]
fn bridge_argv(_: &RunArgs, _: &str, _: &[Topic]) -> Result<Vec<String>> {
    bail!("--bridge: this strapsim was built without its `zenoh` feature")
}

fn interruption() -> String {
    format!("interrupted by {}", strapsim_bus::stop_signal().map_or("a stop request", procs::signal_name))
}

/// The progress of a live run on a terminal: the simulation time of the last sample the
/// recorder wrote (the tail of its file, polled), against the scenario's duration.
struct LiveProgress {
    /// Drawn from the first poll on (after the processes have started and said so).
    bar: Option<Progress>,
    label: String,
    total_ms: u64,
    file: PathBuf,
    format: Format,
    record_size: usize,
    last_poll: Option<Instant>,
}

impl LiveProgress {
    /// A bar over the recording of the chain's last topic (nav if recorded), if bars are shown
    /// and something is recorded.
    fn new(scenario: &Scenario, dir: &Path, recorded: &[Topic], format: Format) -> Result<Option<Self>> {
        let Some(&topic) = recorded.iter().find(|&&t| t == Topic::NAV).or(recorded.last()) else {
            return Ok(None);
        };
        if !crate::progress::enabled() {
            return Ok(None);
        }
        let g = scenario.generator()?;
        let total_ms = (g.planned_samples() as f64 * g.period_ns() as f64 / 1e6).round() as u64;
        Ok(Some(LiveProgress {
            bar: None,
            label: format!("run {} ({topic})", scenario.name),
            total_ms,
            file: topic_path(dir, topic, format),
            format,
            record_size: topic.payload().size(),
            last_poll: None,
        }))
    }

    fn poll(&mut self) {
        if self.last_poll.is_some_and(|t| t.elapsed() < Duration::from_millis(100)) {
            return;
        }
        self.last_poll = Some(Instant::now());
        let bar = self.bar.get_or_insert_with(|| Progress::new(&self.label, self.total_ms, Unit::SimMs));
        if let Some(t) = crate::progress::last_recorded_time_ns(&self.file, self.format, self.record_size) {
            bar.set(u64::try_from(t / 1_000_000).unwrap_or(0));
        }
    }
}

/// Runs the processes of a live chain until they all end, one fails, or a signal comes.
fn run_live(spec: &ChainSpec<'_>, mut watch: Option<LiveProgress>) -> Result<(Vec<StageRow>, Ended)> {
    let mut children = procs::spawn_chain(spec)?;
    let mut last_cleanup = Instant::now();
    let mut ended = Ended::Complete;
    while !procs::all_ended(&children) {
        if let Some(w) = &mut watch {
            w.poll();
        }
        if let Some(i) = procs::poll(&mut children) {
            ended = Ended::Failed(procs::fail_run(spec.run, &mut children, StopReason::Failed(i)));
            break;
        }
        if stop_requested() {
            procs::fail_run(spec.run, &mut children, StopReason::Interrupted);
            ended = Ended::Interrupted;
            break;
        }
        if last_cleanup.elapsed() > strapsim_bus::LIVENESS_TICK {
            cleanup_dead_nodes();
            last_cleanup = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok((procs::rows(&children), ended))
}

/// Data rows of a recorded file (a CSV is streamed, not loaded: a recording can be gigabytes).
fn count_rows(path: &Path, format: Format, topic: Topic) -> Result<u64> {
    Ok(match format {
        Format::Csv => {
            let mut file = std::fs::File::open(path)?;
            let mut buf = vec![0u8; 1 << 20];
            let mut lines = 0u64;
            loop {
                let n = match std::io::Read::read(&mut file, &mut buf) {
                    Ok(0) => break,
                    Ok(n) => n,
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                    Err(e) => return Err(e.into()),
                };
                lines += count_newlines(&buf[..n]);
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

/// The number of `\n` in `bytes`: per 32-byte block into 32 byte-wide counters (at most 255
/// blocks before they are summed), a loop the compiler turns into vector compares and adds.
fn count_newlines(bytes: &[u8]) -> u64 {
    let mut total = 0u64;
    for chunk in bytes.chunks(255 * 32) {
        let mut acc = [0u8; 32];
        let blocks = chunk.chunks_exact(32);
        let rest = blocks.remainder();
        for block in blocks {
            for (a, &b) in acc.iter_mut().zip(block) {
                *a += u8::from(b == b'\n');
            }
        }
        total += acc.iter().map(|&a| u64::from(a)).sum::<u64>();
        total += rest.iter().filter(|&&b| b == b'\n').count() as u64;
    }
    total
}

/// Reads a recorded truth or nav file as rows; `None` if a stop was requested meanwhile.
fn state_rows(dir: &Path, topic: Topic, format: Format) -> Result<Option<Vec<StateRow>>> {
    let path = topic_path(dir, topic, format);
    let rows: Vec<StateRow> = match format {
        Format::Csv => {
            let mut rows = Vec::new();
            for (k, r) in CsvReader::<_, StateRow>::open(&path)?.enumerate() {
                if k % 65_536 == 0 && stop_requested() {
                    return Ok(None);
                }
                rows.push(r?);
            }
            rows
        }
        Format::Raw if topic == Topic::TRUTH => strapsim_protocol::raw::read_all::<TruthSample>(&path)?
            .iter()
            .map(|s| strapsim_nav::row_from_wire(s.header.seq, s.header.sim_time_ns, &s.state))
            .collect(),
        Format::Raw => strapsim_protocol::raw::read_all::<NavSample>(&path)?
            .iter()
            .map(|s| strapsim_nav::row_from_wire(s.header.seq, s.header.sim_time_ns, &s.state))
            .collect(),
    };
    Ok((!stop_requested()).then_some(rows))
}

/// What a summary describes.
struct RunInfo<'a> {
    run: &'a str,
    scenario: &'a Scenario,
    dir: &'a Path,
    offline: bool,
    format: Format,
}

/// Writes summary.json and summary.txt (and prints the text). Returns false if a stop was
/// requested while it compared the files (the summary then says so and has no errors).
fn write_summary(
    info: &RunInfo<'_>,
    samples: u64,
    wall_s: f64,
    stages: Vec<StageRow>,
    recorded: &[TopicSummary],
    pacing: Option<PacingReport>,
    mut reason: Option<String>,
) -> Result<bool> {
    let &RunInfo { run, scenario, dir, offline, format } = info;
    let has = |t| recorded.iter().any(|s| s.topic == t);
    let mut summary_complete = true;
    let comparison = if has(Topic::TRUTH) && has(Topic::NAV) && reason.is_none() {
        match (state_rows(dir, Topic::NAV, format)?, state_rows(dir, Topic::TRUTH, format)?) {
            (Some(nav), Some(truth)) => Some(compare(&nav, &truth)),
            _ => {
                summary_complete = false;
                reason = Some(format!("{} while comparing nav with truth", interruption()));
                None
            }
        }
    } else {
        None
    };
    let aided = match (&comparison, has(Topic::NAV_AIDED)) {
        (Some(_), true) => match state_rows(dir, Topic::NAV_AIDED, format)? {
            Some(rows) => state_rows(dir, Topic::TRUTH, format)?.map(|truth| compare(&rows, &truth)),
            None => None,
        },
        _ => None,
    };
    let aided_path = topic_path(dir, Topic::NAV_AIDED, format);
    let nav_path = topic_path(dir, Topic::NAV, format);
    let truth_path = topic_path(dir, Topic::TRUTH, format);
    let summary = RunSummary {
        schema: RunSummary::SCHEMA.into(),
        run: run.into(),
        complete: reason.is_none(),
        reason,
        mode: if offline { "offline" } else { "live" }.into(),
        scenario: scenario.name.clone(),
        seed: scenario.seed,
        imu_rate_hz: scenario.trajectory.imu_rate_hz,
        samples,
        wall_s,
        throughput_samples_per_s: samples as f64 / wall_s,
        stages,
        recorded: recorded
            .iter()
            .map(|s| RecordedRow {
                topic: s.topic.as_str().into(),
                file: s.path.file_name().map(|f| f.to_string_lossy().into_owned()),
                rows: s.rows,
            })
            .collect(),
        ins_errors: comparison.as_ref().map(|c| CompareReport::new(c, &nav_path, &truth_path)),
        aided_errors: aided.as_ref().map(|c| CompareReport::new(c, &aided_path, &truth_path)),
        pacing,
    };
    crate::report::write_json(&dir.join("summary.json"), &summary)?;

    let mut text = format!(
        "run {run} ({}, scenario {}, seed {}): {samples} IMU samples at {} Hz\n\
         wall {wall_s:.3} s, {:.0} samples/s through the chain\n\n{:<8} {:>8} {:>8} {:>9} {:>9} {:>9}\n",
        if offline { "offline, one process" } else { "live, one process per stage" },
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
    for s in &summary.stages {
        text += &format!(
            "{:<8} {:>8} {:>8} {:>9.3} {:>9.3} {:>9.3}\n",
            s.name,
            s.pid,
            match (s.exit, s.signal) {
                (Some(c), _) => c.to_string(),
                (None, Some(sig)) => format!("sig {sig}"),
                _ => "-".into(),
            },
            s.cpu_s,
            s.user_s,
            s.sys_s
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
    if let (Some(free), Some(a)) = (&comparison, &aided) {
        text += &format!(
            "\nfree INS ({}) and aided ({}) errors vs truth:\n",
            nav_path.display(),
            aided_path.display()
        );
        text += &crate::report::side_by_side_text(free, a);
    }
    if let Some(r) = &summary.reason {
        text += &format!("\nINCOMPLETE: {r}\n");
    }
    let txt_path = dir.join("summary.txt");
    std::fs::write(&txt_path, &text).with_context(|| format!("cannot write {}", txt_path.display()))?;
    out!("{text}");
    note!("strapsim run: wrote {}", dir.display());
    Ok(summary_complete)
}

#[cfg(test)]
mod tests {
    use super::count_newlines;

    #[test]
    fn newline_count_is_the_plain_count_at_every_length_and_density() {
        let mut state = 12345u64;
        let mut bytes = Vec::new();
        for len in (0..300).chain([8159, 8160, 8161, 16320, 100_003]) {
            for density in [0u64, 3, 64, 255] {
                bytes.clear();
                for _ in 0..len {
                    state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    let r = (state >> 33) as u8;
                    bytes.push(if u64::from(r) < density { b'\n' } else { r | 1 });
                }
                let want = bytes.iter().filter(|&&b| b == b'\n').count() as u64;
                assert_eq!(count_newlines(&bytes), want, "length {len}, density {density}");
            }
        }
    }
}
