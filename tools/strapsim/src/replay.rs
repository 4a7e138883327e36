//! Recorded IMU logs as a source of the chain: `strapsim replay` and `strapsim run --replay`.
//!
//! Three layouts, told apart by their first bytes:
//!
//! - the protocol IMU CSV (`imu_raw.csv` of a run: `seq,time_s,gyro_x_rad_s,...`), published with
//!   its own times; the driver numbers the samples from 0 as every source does;
//! - the raw dump (`imu_raw.raw`, `STRAPRAW` header), the same, flags included;
//! - the EuRoC `imu0/data.csv` layout (`#timestamp [ns],w_RS_S_x [rad s^-1],...,a_RS_S_z
//!   [m s^-2]`). A EuRoC row is the instantaneous rate and specific force at its stamp; the
//!   protocol's sample is the average over `(t_{k-1}, t_k]`. The replay publishes, for every row
//!   k ≥ 1, the trapezoid average of rows k−1 and k as the interval sample ending at `t_k`, with
//!   times relative to the first stamp (so the first interval starts at 0 and N rows give N−1
//!   samples); the temperature is the error models' reference 25 °C (EuRoC records none). The
//!   trapezoid is exact for a rate that is linear over the interval (second order in Δt).
//!
//! Time base: stamps must increase strictly; an interval longer than [`GAP_FACTOR`] × the median
//! interval (of the first [`MEDIAN_WINDOW`] intervals) is a gap. Both are errors that name the
//! file and line (the record of a raw file); with `allow_gaps` a gap is reported on stderr and
//! replayed as it is (the INS integrates the long interval as one step).

use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use strapsim_protocol::csv::{CsvReader, IMU_HEADER, parse_finite};
use strapsim_protocol::{ImuSample, SampleHeader, Source, StageError, ns_to_s};

/// An interval longer than this many median intervals is a gap.
pub const GAP_FACTOR: f64 = 1.5;
/// How many intervals the median period is taken over (the start of the log).
pub const MEDIAN_WINDOW: usize = 1000;
/// Gaps reported one by one with `allow_gaps`; the rest are counted.
const GAPS_REPORTED: u64 = 10;

/// The layout of an IMU log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    Protocol,
    Raw,
    Euroc,
}

impl Layout {
    pub fn name(self) -> &'static str {
        match self {
            Layout::Protocol => "protocol IMU CSV",
            Layout::Raw => "strapsim raw",
            Layout::Euroc => "EuRoC imu0/data.csv",
        }
    }
}

/// The EuRoC header's column names (each cell starts with one; units follow in brackets).
const EUROC_COLUMNS: [&str; 7] =
    ["#timestamp", "w_RS_S_x", "w_RS_S_y", "w_RS_S_z", "a_RS_S_x", "a_RS_S_y", "a_RS_S_z"];

/// One row of a log as read: where it is, its stamp, its values.
#[derive(Debug, Clone, Copy)]
struct Row {
    /// Line of a CSV file (1 = header), record of a raw file (1 = the first).
    at: u64,
    sample: ImuSample,
}

/// The rows of a log in file order, with cell checks (and, for the protocol CSV, its own time
/// and sequence checks).
enum Rows {
    Protocol(CsvReader<File, ImuSample>),
    Raw {
        file: BufReader<File>,
        header: Vec<u8>,
        record: u64,
        path: String,
    },
    /// `crlf`: the csv crate puts a record of a CRLF file on the line before its own (it counts
    /// the previous row's `\n` when it skips it).
    Euroc {
        reader: csv::Reader<BufReader<File>>,
        record: csv::ByteRecord,
        path: String,
        crlf: bool,
    },
}

impl Rows {
    fn open(path: &Path) -> Result<(Layout, Rows)> {
        let name = path.display().to_string();
        let file = File::open(path).with_context(|| format!("cannot open the IMU log {name}"))?;
        let mut file = BufReader::with_capacity(1 << 16, file);
        let start = file.fill_buf().with_context(|| format!("cannot read {name}"))?;
        if strapsim_protocol::raw::is_raw(start) || start.starts_with(b"STRAPRAW") {
            let mut header = vec![0u8; strapsim_protocol::raw::HEADER_LEN];
            file.read_exact(&mut header).with_context(|| format!("{name}: truncated raw header"))?;
            strapsim_protocol::raw::decode::<ImuSample>(&header, &name)?;
            return Ok((Layout::Raw, Rows::Raw { file, header, record: 0, path: name }));
        }
        let first_line = start.split(|&b| b == b'\n').next().unwrap_or(&[]);
        let crlf = first_line.ends_with(b"\r");
        let first_line = String::from_utf8_lossy(first_line).trim_end_matches('\r').to_owned();
        if first_line == IMU_HEADER {
            drop(file);
            return Ok((Layout::Protocol, Rows::Protocol(CsvReader::open(path)?)));
        }
        if first_line.starts_with("#timestamp") {
            let mut reader = csv::ReaderBuilder::new().has_headers(false).flexible(true).from_reader(file);
            let mut record = csv::ByteRecord::new();
            reader.read_byte_record(&mut record).with_context(|| format!("cannot read {name}"))?;
            let cells: Vec<String> =
                record.iter().map(|c| String::from_utf8_lossy(c).trim().to_owned()).collect();
            let ok = cells.len() == EUROC_COLUMNS.len()
                && cells.iter().zip(EUROC_COLUMNS).all(|(c, want)| c.starts_with(want));
            if !ok {
                bail!(
                    "{name}:1: header: expected the EuRoC imu0/data.csv columns `#timestamp [ns],w_RS_S_x \
                     [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],\
                     a_RS_S_z [m s^-2]`, found `{first_line}`"
                );
            }
            return Ok((Layout::Euroc, Rows::Euroc { reader, record, path: name, crlf }));
        }
        bail!(
            "{name}:1: header: expected the protocol IMU header `{IMU_HEADER}`, the EuRoC imu0/data.csv \
             header `#timestamp [ns],w_RS_S_x [rad s^-1],...`, or a strapsim raw file (STRAPRAW); \
             found `{}`",
            first_line.chars().take(120).collect::<String>()
        )
    }

    fn next(&mut self) -> Result<Option<Row>> {
        match self {
            Rows::Protocol(r) => Ok(r.next().transpose()?.map(|sample| Row { at: r.last_line(), sample })),
            Rows::Raw { file, header, record, path } => {
                let size = size_of::<ImuSample>();
                let mut buf = header.clone();
                let got = file
                    .by_ref()
                    .take(size as u64)
                    .read_to_end(&mut buf)
                    .with_context(|| format!("cannot read {path}"))?;
                if got == 0 {
                    return Ok(None);
                }
                *record += 1;
                if got < size {
                    bail!("{path}: record {record}: truncated: {got} of its {size} bytes");
                }
                let sample = strapsim_protocol::raw::decode::<ImuSample>(&buf, path)?[0];
                if sample.header.is_end_of_stream() {
                    return Ok(None);
                }
                Ok(Some(Row { at: *record, sample }))
            }
            Rows::Euroc { reader, record, path, crlf } => {
                let got = reader.read_byte_record(record).with_context(|| format!("cannot read {path}"))?;
                if !got {
                    return Ok(None);
                }
                let line = record.position().map_or(0, |p| p.line()) + u64::from(*crlf);
                if record.len() == 1 && record[0].iter().all(u8::is_ascii_whitespace) {
                    return Ok(None);
                }
                if record.len() != EUROC_COLUMNS.len() {
                    bail!("{path}:{line}: expected {} columns, found {}", EUROC_COLUMNS.len(), record.len());
                }
                let text = |i: usize| String::from_utf8_lossy(&record[i]).trim().to_owned();
                let stamp = text(0);
                let t_ns: i64 = stamp.parse().map_err(|_| {
                    anyhow::anyhow!(
                        "{path}:{line}: #timestamp [ns]: expected an integer of ns, found `{stamp}`"
                    )
                })?;
                let mut v = [0.0; 6];
                for (k, value) in v.iter_mut().enumerate() {
                    *value = parse_finite(&text(k + 1))
                        .map_err(|m| anyhow::anyhow!("{path}:{line}: {}: {m}", EUROC_COLUMNS[k + 1]))?;
                }
                let sample = ImuSample {
                    header: SampleHeader::new(0, t_ns),
                    gyro_rad_s: [v[0], v[1], v[2]],
                    accel_m_s2: [v[3], v[4], v[5]],
                    temperature_c: strapsim_truth::IDEAL_TEMPERATURE_C,
                };
                Ok(Some(Row { at: line, sample }))
            }
        }
    }
}

/// What a replay found in its log's time base.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TimeBase {
    /// The median interval between stamps, ns.
    pub period_ns: i64,
    /// Gaps (reported with `allow_gaps`).
    pub gaps: u64,
}

/// A recorded IMU log, checked row by row as it is read: a [`Source`] of the chain.
pub struct Replay {
    path: String,
    layout: Layout,
    rows: Rows,
    ahead: VecDeque<Row>,
    allow_gaps: bool,
    period_ns: i64,
    last: Option<Row>,
    /// EuRoC: the first stamp (times are relative to it).
    t0_ns: i64,
    gaps: u64,
    samples: u64,
}

impl core::fmt::Debug for Replay {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Replay")
            .field("path", &self.path)
            .field("layout", &self.layout)
            .field("period_ns", &self.period_ns)
            .finish_non_exhaustive()
    }
}

impl Replay {
    /// Opens `path`, recognises its layout and reads the first intervals for the median period.
    pub fn open(path: &Path, allow_gaps: bool) -> Result<Replay> {
        let (layout, mut rows) = Rows::open(path)?;
        let name = path.display().to_string();
        let mut ahead = VecDeque::new();
        while ahead.len() <= MEDIAN_WINDOW {
            match rows.next()? {
                Some(r) => ahead.push_back(r),
                None => break,
            }
        }
        if ahead.len() < 2 {
            bail!(
                "{name}: {} data row(s): a replay needs at least two to know the sample period",
                ahead.len()
            );
        }
        let mut deltas: Vec<i64> = ahead
            .iter()
            .zip(ahead.iter().skip(1))
            .map(|(a, b)| b.sample.header.sim_time_ns - a.sample.header.sim_time_ns)
            .collect();
        deltas.sort_unstable();
        let period_ns = deltas[deltas.len() / 2];
        if period_ns <= 0 {
            // Most intervals are not positive: the row check below names the first bad one.
            let mut check = Replay::new(name.clone(), layout, rows, ahead.clone(), true, i64::MAX / 4);
            while check.next_row()?.is_some() {}
            bail!("{name}: the median interval between stamps is {period_ns} ns, not positive");
        }
        let t0_ns = ahead[0].sample.header.sim_time_ns;
        let mut r = Replay::new(name, layout, rows, ahead, allow_gaps, period_ns);
        r.t0_ns = t0_ns;
        Ok(r)
    }

    fn new(
        path: String,
        layout: Layout,
        rows: Rows,
        ahead: VecDeque<Row>,
        allow_gaps: bool,
        period_ns: i64,
    ) -> Replay {
        Replay { path, layout, rows, ahead, allow_gaps, period_ns, last: None, t0_ns: 0, gaps: 0, samples: 0 }
    }

    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// The median interval between the log's stamps, ns.
    pub fn period_ns(&self) -> i64 {
        self.period_ns
    }

    /// The time of the first sample it publishes, ns.
    pub fn first_time_ns(&self) -> i64 {
        match self.layout {
            Layout::Euroc => self.ahead.get(1).map_or(0, |r| r.sample.header.sim_time_ns - self.t0_ns),
            Layout::Protocol | Layout::Raw => self.ahead.front().map_or(0, |r| r.sample.header.sim_time_ns),
        }
    }

    /// Where the first published interval starts, ns: the INS's initial time.
    pub fn start_time_ns(&self) -> i64 {
        match self.layout {
            Layout::Euroc => 0,
            Layout::Protocol | Layout::Raw => self.first_time_ns() - self.period_ns,
        }
    }

    pub fn time_base(&self) -> TimeBase {
        TimeBase { period_ns: self.period_ns, gaps: self.gaps }
    }

    fn at(&self, row: &Row) -> String {
        match self.layout {
            Layout::Raw => format!("{}: record {}", self.path, row.at),
            Layout::Protocol | Layout::Euroc => format!("{}:{}", self.path, row.at),
        }
    }

    /// The next row, its stamp checked against the previous one.
    fn next_row(&mut self) -> Result<Option<Row>> {
        let row = match self.ahead.pop_front() {
            Some(r) => r,
            None => match self.rows.next()? {
                Some(r) => r,
                None => return Ok(None),
            },
        };
        let t = row.sample.header.sim_time_ns;
        if let Some(prev) = &self.last {
            let dt = t - prev.sample.header.sim_time_ns;
            let (at, t_s, prev_s) =
                (self.at(&row), self.seconds(t), self.seconds(prev.sample.header.sim_time_ns));
            if dt == 0 {
                bail!("{at}: duplicate time stamp: {t_s} s again (the previous row's)");
            }
            if dt < 0 {
                bail!("{at}: time goes back: {t_s} s after {prev_s} s (stamps must increase)");
            }
            if dt as f64 > GAP_FACTOR * self.period_ns as f64 {
                self.gaps += 1;
                let what = format!(
                    "{at}: gap: {} s from {prev_s} s to {t_s} s, {:.1} × the median period {} s (more than {GAP_FACTOR} ×)",
                    ns_to_s(dt),
                    dt as f64 / self.period_ns as f64,
                    ns_to_s(self.period_ns)
                );
                if !self.allow_gaps {
                    bail!("{what}; --allow-gaps replays it as one long interval");
                }
                if self.gaps <= GAPS_REPORTED {
                    note!("strapsim replay: {what}; replayed as one interval");
                }
            }
        }
        self.last = Some(row);
        Ok(Some(row))
    }

    /// A stamp as the user's file has it, in s: EuRoC stamps relative to the first.
    fn seconds(&self, t_ns: i64) -> f64 {
        match self.layout {
            Layout::Euroc => ns_to_s(t_ns - self.t0_ns),
            Layout::Protocol | Layout::Raw => ns_to_s(t_ns),
        }
    }

    /// The next sample to publish.
    pub fn next_sample(&mut self) -> Result<Option<ImuSample>> {
        let sample = match self.layout {
            Layout::Protocol | Layout::Raw => self.next_row()?.map(|r| r.sample),
            Layout::Euroc => {
                if self.samples == 0 && self.last.is_none() {
                    self.next_row()?;
                }
                let Some(prev) = self.last else { return Ok(None) };
                let Some(row) = self.next_row()? else { return Ok(None) };
                let (a, b) = (&prev.sample, &row.sample);
                let mean = |x: [f64; 3], y: [f64; 3]| {
                    [0.5 * (x[0] + y[0]), 0.5 * (x[1] + y[1]), 0.5 * (x[2] + y[2])]
                };
                Some(ImuSample {
                    header: SampleHeader::new(0, b.header.sim_time_ns - self.t0_ns),
                    gyro_rad_s: mean(a.gyro_rad_s, b.gyro_rad_s),
                    accel_m_s2: mean(a.accel_m_s2, b.accel_m_s2),
                    temperature_c: b.temperature_c,
                })
            }
        };
        if sample.is_some() {
            self.samples += 1;
        } else if self.gaps > GAPS_REPORTED {
            note!("strapsim replay: {}: {} gaps in all", self.path, self.gaps);
        }
        Ok(sample)
    }

    /// Reads the whole log through the checks; the number of samples it would publish.
    pub fn check_all(mut self) -> Result<(u64, TimeBase)> {
        while self.next_sample()?.is_some() {}
        Ok((self.samples, self.time_base()))
    }
}

impl Source for Replay {
    type Out = ImuSample;

    fn step(&mut self, emit: &mut dyn FnMut(ImuSample)) -> Result<bool, StageError> {
        match self.next_sample() {
            Ok(Some(s)) => {
                emit(s);
                Ok(true)
            }
            Ok(None) => Ok(false),
            Err(e) => Err(crate::error_text(&e).into()),
        }
    }
}

/// The `[replay]` table of a scenario: the chain's IMU comes from a log instead of truth and imu.
#[derive(Debug, Clone, Default, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ReplaySpec {
    /// The log: protocol IMU CSV, raw dump or EuRoC imu0/data.csv.
    pub file: PathBuf,
    /// The IMU topic it is published on [default: imu/raw].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub topic: Option<String>,
    /// Replay gaps in the time base (reported) instead of refusing the log.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub allow_gaps: bool,
    /// A truth or nav CSV with the INS's initial state at the start of the first interval
    /// [default: the scenario's initial state].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_from: Option<PathBuf>,
}
