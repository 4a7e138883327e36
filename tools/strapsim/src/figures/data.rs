//! What a report is made of, read back from a run folder: the recorded truth, navigation and
//! IMU files (CSV or raw), `scenario.toml` and `summary.json`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use strapsim_analysis::metrics::{Comparison, compare, row_errors};
use strapsim_protocol::csv::{StateRow, read_all};
use strapsim_protocol::{ImuSample, NavSample, PayloadKind, Topic, TruthSample};

use crate::chain::Chain;
use crate::report::RunSummary;
use crate::scenario::Scenario;

/// A recorded file of a run folder.
#[derive(Debug, Clone)]
pub struct Recorded {
    pub topic: Topic,
    pub path: PathBuf,
}

/// One navigation solution against the truth.
#[derive(Debug)]
pub struct NavRun {
    pub topic: Topic,
    /// What produced it: `ins on imu/clean`.
    pub label: String,
    pub rows: Vec<StateRow>,
    /// The metrics of SPEC §8 over the whole run (when there is a truth).
    pub comparison: Option<Comparison>,
    /// Per matched row: time, s, and the errors in `metrics::QUANTITIES` order.
    pub errors: Vec<(f64, [f64; 14])>,
}

/// Everything of a run folder the report shows.
#[derive(Debug)]
pub struct RunData {
    pub dir: PathBuf,
    pub summary: Option<RunSummary>,
    pub scenario: Option<Scenario>,
    /// The scenario's stage tables as TOML, for the run table.
    pub scenario_toml: Option<toml::Table>,
    pub truth: Option<Vec<StateRow>>,
    pub navs: Vec<NavRun>,
    /// `imu/ideal`, `imu/raw`, `imu/clean` and instance topics of IMU payload, in topic order.
    pub imus: Vec<(Topic, Vec<ImuSample>)>,
    pub files: Vec<Recorded>,
}

/// The recorded topic files of `dir` (one per topic; CSV preferred over raw).
pub fn recorded_files(dir: &Path) -> Result<Vec<Recorded>> {
    let mut out: Vec<Recorded> = Vec::new();
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("cannot read the run folder {}", dir.display()))?;
    for e in entries {
        let path = e?.path();
        let ext = path.extension().and_then(|x| x.to_str()).unwrap_or("");
        if ext != "csv" && ext != "raw" {
            continue;
        }
        let Some(topic) = path.file_stem().and_then(|s| s.to_str()).and_then(Topic::parse) else { continue };
        match out.iter_mut().find(|r| r.topic == topic) {
            Some(r) if ext == "csv" => r.path = path,
            Some(_) => {}
            None => out.push(Recorded { topic, path }),
        }
    }
    out.sort_by_key(|r| r.topic);
    Ok(out)
}

fn is_raw(path: &Path) -> bool {
    path.extension().is_some_and(|x| x == "raw")
}

fn state_rows(r: &Recorded) -> Result<Vec<StateRow>> {
    let p = &r.path;
    let rows = match (is_raw(p), r.topic.payload()) {
        (false, _) => read_all::<StateRow>(p)?,
        (true, PayloadKind::Truth) => strapsim_protocol::raw::read_all::<TruthSample>(p)?
            .iter()
            .map(|s| strapsim_nav::row_from_wire(s.header.seq, s.header.sim_time_ns, &s.state))
            .collect(),
        (true, _) => strapsim_protocol::raw::read_all::<NavSample>(p)?
            .iter()
            .map(|s| strapsim_nav::row_from_wire(s.header.seq, s.header.sim_time_ns, &s.state))
            .collect(),
    };
    Ok(rows)
}

fn imu_rows(r: &Recorded) -> Result<Vec<ImuSample>> {
    Ok(if is_raw(&r.path) { strapsim_protocol::raw::read_all(&r.path)? } else { read_all(&r.path)? })
}

/// The errors of `est` against `truth` at the rows of equal time.
fn matched_errors(est: &[StateRow], truth: &[StateRow]) -> Vec<(f64, [f64; 14])> {
    let mut out = Vec::with_capacity(est.len().min(truth.len()));
    let (mut i, mut j) = (0, 0);
    while i < est.len() && j < truth.len() {
        match est[i].sim_time_ns.cmp(&truth[j].sim_time_ns) {
            core::cmp::Ordering::Less => i += 1,
            core::cmp::Ordering::Greater => j += 1,
            core::cmp::Ordering::Equal => {
                out.push((est[i].time_s(), row_errors(&est[i], &truth[j])));
                i += 1;
                j += 1;
            }
        }
    }
    out
}

/// What publishes `topic` in the chain, for labels: `ins on imu/clean`.
fn producer(chain: Option<&Chain>, topic: Topic) -> String {
    let m = chain.and_then(|c| c.members.iter().find(|m| m.outputs.contains(&topic)));
    match m {
        Some(m) if m.inputs.is_empty() => m.name().to_owned(),
        Some(m) => format!("{} on {}", m.name(), Chain::join(&m.inputs)),
        None => String::new(),
    }
}

/// Reads the run folder `dir`.
pub fn load(dir: &Path) -> Result<RunData> {
    let summary_path = dir.join("summary.json");
    let summary = if summary_path.exists() { Some(RunSummary::read(dir)?) } else { None };
    let scenario_path = dir.join("scenario.toml");
    let (scenario, scenario_toml) = if scenario_path.exists() {
        let text = std::fs::read_to_string(&scenario_path)
            .with_context(|| format!("cannot read {}", scenario_path.display()))?;
        let origin = scenario_path.display().to_string();
        let s = Scenario::parse(&origin, &text)?;
        let t: toml::Table = toml::from_str(&text).with_context(|| format!("{origin}: not TOML"))?;
        (Some(s), Some(t))
    } else {
        (None, None)
    };
    let chain = scenario.as_ref().and_then(|s| Chain::of(s).ok());
    let files = recorded_files(dir)?;
    let read = |r: &Recorded| state_rows(r).with_context(|| format!("reading {}", r.path.display()));
    let truth = match files.iter().find(|r| r.topic == Topic::TRUTH) {
        Some(r) => Some(read(r)?),
        None => None,
    };
    let mut navs = Vec::new();
    for r in files.iter().filter(|r| r.topic.payload() == PayloadKind::Nav) {
        let rows = read(r)?;
        let (comparison, errors) = match &truth {
            Some(t) => (Some(compare(&rows, t)), matched_errors(&rows, t)),
            None => (None, Vec::new()),
        };
        navs.push(NavRun {
            topic: r.topic,
            label: producer(chain.as_ref(), r.topic),
            rows,
            comparison,
            errors,
        });
    }
    let mut imus = Vec::new();
    for r in files.iter().filter(|r| r.topic.payload() == PayloadKind::Imu) {
        imus.push((r.topic, imu_rows(r).with_context(|| format!("reading {}", r.path.display()))?));
    }
    Ok(RunData { dir: dir.to_owned(), summary, scenario, scenario_toml, truth, navs, imus, files })
}

impl RunData {
    pub fn imu(&self, topic: Topic) -> Option<&[ImuSample]> {
        self.imus.iter().find(|(t, _)| *t == topic).map(|(_, v)| v.as_slice())
    }

    pub fn file(&self, topic: Topic) -> Option<&Path> {
        self.files.iter().find(|r| r.topic == topic).map(|r| r.path.as_path())
    }

    /// Whether the truth never moves (a static run, e.g. for Allan analysis): speed below
    /// 1 mm/s and attitude within 0.001° of the first row throughout.
    pub fn is_static(&self) -> bool {
        let Some(t) = &self.truth else { return false };
        let Some(first) = t.first() else { return false };
        t.iter().all(|r| {
            let v = r.vel_ned_m_s;
            (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() < 1e-3
                && (r.roll_deg - first.roll_deg).abs() < 1e-3
                && (r.pitch_deg - first.pitch_deg).abs() < 1e-3
                && strapsim_nav::wrap_deg(r.yaw_deg - first.yaw_deg).abs() < 1e-3
        })
    }

    /// The recorded time span of the truth (or the first IMU record), s.
    pub fn duration_s(&self) -> f64 {
        let span = |a: f64, b: f64| b - a;
        if let Some(t) = self.truth.as_ref().filter(|t| t.len() > 1) {
            return span(t[0].time_s(), t[t.len() - 1].time_s());
        }
        self.imus
            .first()
            .filter(|(_, v)| v.len() > 1)
            .map_or(0.0, |(_, v)| span(v[0].header.time_s(), v[v.len() - 1].header.time_s()))
    }
}
