//! `strapsim run`: launches the chain of a scenario as one process per stage plus the
//! recorder, watches them, and writes the run folder (CSV per topic, the scenario, summary).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use strapsim_analysis::metrics::compare;
use strapsim_bus::{cleanup_dead_nodes, stop_requested};
use strapsim_protocol::csv::{StateRow, read_all};
use strapsim_protocol::{NavSample, Topic, TruthSample};
use strapsim_record::{Format, TopicSummary, topic_path};

use crate::args::{FormatArg, Overrides, PaceArgs, PinArgs, WaitArgs, parse_topic};
use crate::chain::{Chain, run_offline};
use crate::procs::{self, ChainSpec};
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

pub fn run(a: &RunArgs) -> Result<ExitCode> {
    strapsim_bus::init();
    let speed = a.pace.speed()?;
    let arg = a.scenario.as_deref().unwrap_or(scenario::DEFAULT);
    let scenario = Scenario::load_with(arg, &a.overrides)?;
    let chain = Chain::of(&scenario)?;
    let samples_planned = scenario.generator()?.planned_samples();
    let run = a.name.clone().unwrap_or_else(|| unique_run_name(&scenario.name));
    if !strapsim_protocol::is_valid_run_name(&run) {
        bail!("--name: `{run}` is not a valid run name (1-64 characters of [A-Za-z0-9_.-])");
    }
    let dir = a.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(&run));
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs)
        .with_context(|| format!("cannot create the run folder {}", dir.display()))?;
    let scenario_path = dir.join("scenario.toml");
    std::fs::write(&scenario_path, &scenario.text)
        .with_context(|| format!("cannot write {}", scenario_path.display()))?;
    if speed.is_some() && a.offline {
        bail!("--realtime paces the live chain; it has no meaning with --offline");
    }
    let pacing_out = speed.map(|_| dir.join("pacing.json"));
    let recorded = a.record.clone().unwrap_or_else(|| chain.topics.clone());
    for t in &recorded {
        if !chain.topics.contains(t) {
            bail!(
                "--record: this scenario's chain has no `{t}` topic (it has {})",
                Chain::join(&chain.topics)
            );
        }
    }
    let format: Format = a.format.into();
    let start = Instant::now();
    let (samples, summaries, stages) = if a.offline {
        let (n, summaries) = run_offline(&scenario, &chain, &dir, &recorded, format)?;
        (n, summaries, vec![procs::own_usage("offline")])
    } else {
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
        };
        let (summaries, stages) = run_live(&spec, &dir, &recorded, format)?;
        let ins_input = chain.member("ins").and_then(|m| m.inputs.first().copied());
        let samples =
            summaries.iter().find(|s| Some(s.topic) == ins_input).map_or(samples_planned, |s| s.rows);
        (samples, summaries, stages)
    };
    let wall = start.elapsed().as_secs_f64();
    let pacing = pacing_out.as_deref().and_then(|p| PacingReport::read(p).ok());
    write_summary(&run, &scenario, &dir, a, format, samples, wall, stages, &summaries, pacing)?;
    Ok(ExitCode::SUCCESS)
}

fn run_live(
    spec: &ChainSpec<'_>,
    dir: &Path,
    recorded: &[Topic],
    format: Format,
) -> Result<(Vec<TopicSummary>, Vec<StageRow>)> {
    let mut children = procs::spawn_chain(spec)?;
    let mut last_cleanup = Instant::now();
    while !procs::all_ended(&children) {
        if let Some(i) = procs::poll(&mut children) {
            return Err(procs::fail_run(spec.run, &mut children, Some(i)));
        }
        if stop_requested() {
            return Err(procs::fail_run(spec.run, &mut children, None));
        }
        if last_cleanup.elapsed() > strapsim_bus::LIVENESS_TICK {
            cleanup_dead_nodes();
            last_cleanup = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let summaries = recorded
        .iter()
        .map(|&t| {
            let path = topic_path(dir, t, format);
            let rows = count_rows(&path, format, t).unwrap_or(0);
            TopicSummary { topic: t, path, rows, missed_before_attach: 0, missed_in_gaps: 0, ended: true }
        })
        .collect();
    Ok((summaries, procs::rows(&children)))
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
        Format::Raw if topic == Topic::TRUTH => strapsim_protocol::raw::read_all::<TruthSample>(&path)?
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
    a: &RunArgs,
    format: Format,
    samples: u64,
    wall_s: f64,
    stages: Vec<StageRow>,
    recorded: &[TopicSummary],
    pacing: Option<PacingReport>,
) -> Result<()> {
    let has = |t| recorded.iter().any(|s| s.topic == t);
    let comparison = if has(Topic::TRUTH) && has(Topic::NAV) {
        let nav = state_rows(dir, Topic::NAV, format)?;
        let truth = state_rows(dir, Topic::TRUTH, format)?;
        Some(compare(&nav, &truth))
    } else {
        None
    };
    let nav_path = topic_path(dir, Topic::NAV, format);
    let truth_path = topic_path(dir, Topic::TRUTH, format);
    let summary = RunSummary {
        schema: RunSummary::SCHEMA.into(),
        run: run.into(),
        mode: if a.offline { "offline" } else { "live" }.into(),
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
        pacing,
    };
    crate::report::write_json(&dir.join("summary.json"), &summary)?;

    let mut text = format!(
        "run {run} ({}, scenario {}, seed {}): {samples} IMU samples at {} Hz\n\
         wall {wall_s:.3} s, {:.0} samples/s through the chain\n\n{:<8} {:>8} {:>8} {:>9} {:>9} {:>9}\n",
        if a.offline { "offline, one process" } else { "live, one process per stage" },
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
    let txt_path = dir.join("summary.txt");
    std::fs::write(&txt_path, &text).with_context(|| format!("cannot write {}", txt_path.display()))?;
    print!("{text}");
    eprintln!("strapsim run: wrote {}", dir.display());
    Ok(())
}
