//! What a report is made of, read back from a run folder: the recorded truth, navigation and
//! IMU files (CSV or raw), `scenario.toml` and `summary.json`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use strapsim_analysis::metrics::{Comparison, compare, row_errors};
use strapsim_protocol::csv::StateRow;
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
    /// Every `stride`-th row of each file was read (1: every row; see [`MAX_ROWS`]).
    pub stride: u64,
    /// The most data rows of a recorded file.
    pub max_rows: u64,
}

/// The recorded topic files of `dir` (one per topic; CSV preferred over raw).
pub fn recorded_files(dir: &Path) -> Result<Vec<Recorded>> {
    recorded_files_where(dir, |_| true)
}

/// [`recorded_files`] among the files whose name `keep` accepts.
fn recorded_files_where(dir: &Path, keep: impl Fn(&str) -> bool) -> Result<Vec<Recorded>> {
    let mut out: Vec<Recorded> = Vec::new();
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("cannot read the run folder {}", dir.display()))?;
    for e in entries {
        let path = e?.path();
        if !path.file_name().and_then(|f| f.to_str()).is_some_and(&keep) {
            continue;
        }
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

/// The most rows of one file a report reads: longer recordings are read every k-th row (the
/// same k for every file of the run), so that memory stays bounded (some 100 B per row).
pub const MAX_ROWS: u64 = 500_000;

/// Data rows of a recorded file: counted (CSV) or from its size (raw).
fn count_rows(r: &Recorded) -> Result<u64> {
    use std::io::BufRead;
    let p = &r.path;
    if is_raw(p) {
        let len = std::fs::metadata(p).with_context(|| format!("cannot read {}", p.display()))?.len();
        return Ok(
            len.saturating_sub(strapsim_protocol::raw::HEADER_LEN as u64) / r.topic.payload().size() as u64
        );
    }
    let f = std::fs::File::open(p).with_context(|| format!("cannot open {}", p.display()))?;
    let mut rd = std::io::BufReader::with_capacity(1 << 16, f);
    let mut lines = 0u64;
    loop {
        let buf = rd.fill_buf()?;
        if buf.is_empty() {
            break;
        }
        lines += buf.iter().filter(|&&b| b == b'\n').count() as u64;
        let n = buf.len();
        rd.consume(n);
    }
    Ok(lines.saturating_sub(1))
}

/// Every `stride`-th record of a raw file (streamed: the file is not loaded whole).
fn raw_strided<T: strapsim_protocol::Sample>(path: &Path, stride: u64) -> Result<Vec<T>> {
    use std::io::Read;
    let name = path.display().to_string();
    let mut f = std::io::BufReader::with_capacity(
        1 << 16,
        std::fs::File::open(path).with_context(|| format!("cannot open {name}"))?,
    );
    let mut head = vec![0u8; strapsim_protocol::raw::HEADER_LEN];
    f.read_exact(&mut head).with_context(|| format!("{name}: shorter than a raw-file header"))?;
    // Checks the header (magic, version, record type).
    strapsim_protocol::raw::decode::<T>(&head, &name)?;
    let mut rec = vec![0u8; size_of::<T>()];
    let mut out = Vec::new();
    let mut k = 0u64;
    loop {
        match f.read_exact(&mut rec) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
            Err(e) => return Err(e).with_context(|| format!("reading {name}")),
        }
        if k.is_multiple_of(stride) {
            let mut one = head.clone();
            one.extend_from_slice(&rec);
            out.extend(strapsim_protocol::raw::decode::<T>(&one, &name)?);
        }
        k += 1;
    }
    Ok(out)
}

/// Every `stride`-th row of a CSV file.
fn csv_strided<T: strapsim_protocol::csv::CsvRecord>(path: &Path, stride: u64) -> Result<Vec<T>> {
    let mut out = Vec::new();
    for (k, row) in strapsim_protocol::csv::CsvReader::<_, T>::open(path)?.enumerate() {
        let row = row?;
        if (k as u64).is_multiple_of(stride) {
            out.push(row);
        }
    }
    Ok(out)
}

fn state_rows(r: &Recorded, stride: u64) -> Result<Vec<StateRow>> {
    let p = &r.path;
    let rows = match (is_raw(p), r.topic.payload()) {
        (false, _) => csv_strided::<StateRow>(p, stride)?,
        (true, PayloadKind::Truth) => raw_strided::<TruthSample>(p, stride)?
            .iter()
            .map(|s| strapsim_nav::row_from_wire(s.header.seq, s.header.sim_time_ns, &s.state))
            .collect(),
        (true, _) => raw_strided::<NavSample>(p, stride)?
            .iter()
            .map(|s| strapsim_nav::row_from_wire(s.header.seq, s.header.sim_time_ns, &s.state))
            .collect(),
    };
    Ok(rows)
}

fn imu_rows(r: &Recorded, stride: u64) -> Result<Vec<ImuSample>> {
    if is_raw(&r.path) { raw_strided(&r.path, stride) } else { csv_strided(&r.path, stride) }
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
    // A run's summary lists the files it wrote: others in the folder (an earlier run's into the
    // same --out, in another format or of other topics) are not this run's.
    let files = match &summary {
        Some(s) => {
            recorded_files_where(dir, |name| s.recorded.iter().any(|row| row.file.as_deref() == Some(name)))?
        }
        None => recorded_files(dir)?,
    };
    let mut max_rows = 0;
    for r in files
        .iter()
        .filter(|r| matches!(r.topic.payload(), PayloadKind::Truth | PayloadKind::Nav | PayloadKind::Imu))
    {
        max_rows = max_rows.max(count_rows(r)?);
    }
    let stride = max_rows.div_ceil(MAX_ROWS).max(1);
    let read = |r: &Recorded| state_rows(r, stride).with_context(|| format!("reading {}", r.path.display()));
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
        imus.push((r.topic, imu_rows(r, stride).with_context(|| format!("reading {}", r.path.display()))?));
    }
    Ok(RunData {
        dir: dir.to_owned(),
        summary,
        scenario,
        scenario_toml,
        truth,
        navs,
        imus,
        files,
        stride,
        max_rows,
    })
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
