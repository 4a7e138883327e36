//! Reading the sensor columns of an IMU record for Allan analysis: the protocol IMU CSV
//! (`strapsim_protocol::csv`) or the recorder's raw binary dump (`strapsim_protocol::raw`,
//! detected by its `STRAPRAW` magic).
//!
//! The CSV reader is specialised for this one job, because a day at 100 Hz is 8.64 M rows and
//! 1.3 GB:
//!
//! - **Input.** A regular file is mapped read-only (no copy through a read buffer; the threads
//!   fault its pages in in parallel) and the pages of each parsed task are dropped from the
//!   mapping again (`MADV_DONTNEED`), so the resident set stays at the columns; pipes and
//!   special files are read into memory.
//! - **Tasks.** The body is cut into 8 MiB tasks at line starts, taken in order by `threads`
//!   workers (the calling thread is one) and appended to the columns strictly in file order as
//!   they finish, so the first error in the file is the one reported, whichever thread found
//!   it. At most 2 × `threads` finished tasks wait for an earlier one.
//! - **Rows.** A row of the protocol writer's form (plain cells, `\n` or `\r\n`) takes a fast
//!   path: cells are split and numbers parsed in one pass by `fastnum` (exact, the value Rust's
//!   parser gives; the protocol's own layout has an unrolled parser). Anything else (blank
//!   lines, blanks around a cell, `+1`, `.5`, NaN, more than 19 digits, a wrong number of cells,
//!   errors) goes through the general path: the protocol's `parse_finite` per cell, so values,
//!   accepted syntax and every error (`file:line: column: what was wrong`) are those of the
//!   protocol reader.
//! - **Columns.** Only `time_s` and the requested columns are parsed; the others (`seq`,
//!   `temperature_c`, unrequested sensor columns) are only split off, so a bad cell there is not
//!   reported (the protocol reader would reject it): they take no part in the analysis, and a
//!   row must still have the header's number of cells. The header may hold the protocol columns
//!   in any order and any subset, as long as the requested ones (and `time_s`, unless the rate
//!   is given) are there.
//!
//! **Time.** Without `--rate`, the rate is `1/period` with the period
//! `(t_last − t_first)/(N − 1)`, and the samples must be uniform: every interval must be within
//! [`TIME_TOLERANCE`] (1 %) of the first one, else the error names the first bad line. A
//! missing sample is a 100 % deviation; clock jitter of real recorders is far below 1 %. With
//! `--rate` the time column is not read at all. The first interval is taken from the first two
//! rows before the tasks start, so that every task checks its own intervals; the interval
//! across two tasks is checked when the later one is appended.

use std::fs::File;
use std::io::{self, Read};
use std::path::Path;
use std::sync::{Condvar, Mutex};

use strapsim_protocol::csv::IMU_SENSOR_COLUMNS;
use strapsim_protocol::raw::{self, HEADER_LEN, RawError};
use strapsim_protocol::{ImuSample, ns_to_s, s_to_ns};
use zerocopy::FromBytes;

use super::{SensorKind, fastnum};

/// Largest relative deviation of a sample interval from the first one.
pub const TIME_TOLERANCE: f64 = 0.01;
/// Bytes of CSV per parse task.
const TASK: usize = 8 << 20;

/// What went wrong reading a record. Display is `file:line: column: message` where a line is
/// known.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The file could not be opened or read.
    #[error("{path}: {source}")]
    Io { path: String, source: io::Error },
    /// A requested column name is not one of the six sensor columns.
    #[error("--columns: `{name}` is not a sensor column of the IMU layout (expected some of {})", IMU_SENSOR_COLUMNS.join(","))]
    UnknownColumn { name: String },
    /// The header line lacks a column that is needed.
    #[error("{path}:1: header: no column `{column}` (the header is `{found}`)")]
    MissingColumn { path: String, column: &'static str, found: String },
    /// A row has the wrong number of cells.
    #[error("{path}:{line}: expected {expected} columns, found {found}")]
    Width { path: String, line: u64, expected: usize, found: usize },
    /// A cell could not be used (not a number, not finite, time not uniform, ...).
    #[error("{path}:{line}: {column}: {message}")]
    Field { path: String, line: u64, column: &'static str, message: String },
    /// A record of a raw file could not be used.
    #[error("{path}: record {record}: {column}: {message}")]
    Record { path: String, record: u64, column: &'static str, message: String },
    /// The raw file's header or size is wrong.
    #[error(transparent)]
    Raw(#[from] RawError),
    /// Fewer than 3 samples: no τ has the two second differences it needs.
    #[error(
        "{path}:{line}: only {samples} samples; the Allan deviation needs at least 3 (m = 1 needs N − 2m + 1 ≥ 2)"
    )]
    TooFewSamples { path: String, line: u64, samples: usize },
    /// The given rate is not a positive finite number.
    #[error("--rate: expected a rate > 0 Hz, found {rate}")]
    BadRate { rate: f64 },
}

/// How to read a record.
#[derive(Debug, Clone, Default)]
pub struct ReadOptions {
    /// Sensor columns to read, by protocol name; empty: all six.
    pub columns: Vec<String>,
    /// The sample rate, Hz; `None`: from `time_s`.
    pub rate_hz: Option<f64>,
    /// Parser threads (0 or 1: one).
    pub threads: usize,
    /// Bytes of CSV per parse task (0: 8 MiB). Small values exercise the task seams in tests.
    pub chunk_bytes: usize,
}

/// The file format of a record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Csv,
    Raw,
}

impl Format {
    pub fn name(self) -> &'static str {
        match self {
            Format::Csv => "csv",
            Format::Raw => "raw",
        }
    }
}

/// One sensor column.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    pub name: &'static str,
    pub kind: SensorKind,
    pub data: Vec<f64>,
}

/// The columns of a record and its rate.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    pub path: String,
    pub format: Format,
    pub rate_hz: f64,
    /// Whether the rate came from `time_s` (else from the options).
    pub rate_from_time: bool,
    pub columns: Vec<Column>,
}

impl Record {
    pub fn samples(&self) -> usize {
        self.columns.first().map_or(0, |c| c.data.len())
    }
}

fn selected(opts: &ReadOptions) -> Result<Vec<&'static str>, InputError> {
    if opts.columns.is_empty() {
        return Ok(IMU_SENSOR_COLUMNS.to_vec());
    }
    let mut out: Vec<&'static str> = Vec::new();
    for name in &opts.columns {
        let Some(&c) = IMU_SENSOR_COLUMNS.iter().find(|c| **c == name.trim()) else {
            return Err(InputError::UnknownColumn { name: name.clone() });
        };
        if !out.contains(&c) {
            out.push(c);
        }
    }
    Ok(out)
}

/// Reads the requested columns of the CSV or raw file at `path`.
pub fn read(path: &Path, opts: &ReadOptions) -> Result<Record, InputError> {
    if let Some(r) = opts.rate_hz
        && !(r.is_finite() && r > 0.0)
    {
        return Err(InputError::BadRate { rate: r });
    }
    let name = path.display().to_string();
    let io = |source| InputError::Io { path: name.clone(), source };
    let mut file = File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    let mut head = Vec::with_capacity(HEADER_LEN);
    (&mut file).take(HEADER_LEN as u64).read_to_end(&mut head).map_err(io)?;
    let columns = selected(opts)?;
    if raw::is_raw(&head) {
        read_raw(file, head, len, name, &columns, opts)
    } else {
        read_csv(file, head, len, name, &columns, opts)
    }
}

/// Checks uniform time and counts samples, across chunks.
#[derive(Debug, Default)]
struct TimeCheck {
    first_ns: Option<i64>,
    last_ns: i64,
    ref_dt_ns: i64,
    count: u64,
}

impl TimeCheck {
    /// Feeds one time; `Err(message)` if it breaks the rules.
    fn push(&mut self, t_ns: i64) -> Result<(), String> {
        self.count += 1;
        let Some(_) = self.first_ns else {
            self.first_ns = Some(t_ns);
            self.last_ns = t_ns;
            return Ok(());
        };
        // The first interval is the reference of the ones after it.
        let ref_dt = (self.count > 2).then_some(self.ref_dt_ns);
        if let Some(message) = interval_error(self.last_ns, t_ns, ref_dt) {
            return Err(message);
        }
        if self.count == 2 {
            self.ref_dt_ns = t_ns - self.last_ns;
        }
        self.last_ns = t_ns;
        Ok(())
    }

    fn rate_hz(&self) -> f64 {
        let span = (self.last_ns - self.first_ns.unwrap_or(self.last_ns)) as f64;
        // An integer-ns period divides exactly, so 100 Hz comes out as exactly 100.
        1e9 / (span / (self.count - 1) as f64)
    }
}

fn finish(
    path: String,
    format: Format,
    names: &[&'static str],
    data: Vec<Vec<f64>>,
    time: &TimeCheck,
    opts: &ReadOptions,
    last_line: u64,
) -> Result<Record, InputError> {
    let samples = data.first().map_or(0, Vec::len);
    if samples < 3 {
        return Err(InputError::TooFewSamples { path, line: last_line, samples });
    }
    let (rate_hz, rate_from_time) = match opts.rate_hz {
        Some(r) => (r, false),
        None => (time.rate_hz(), true),
    };
    let columns = names
        .iter()
        .zip(data)
        .map(|(&name, data)| Column {
            name,
            kind: SensorKind::of_column(name).expect("a sensor column"),
            data,
        })
        .collect();
    Ok(Record { path, format, rate_hz, rate_from_time, columns })
}

fn read_raw(
    mut file: File,
    head: Vec<u8>,
    len: u64,
    path: String,
    names: &[&'static str],
    opts: &ReadOptions,
) -> Result<Record, InputError> {
    raw::decode::<ImuSample>(&head, &path)?;
    let size = size_of::<ImuSample>() as u64;
    let body = len - HEADER_LEN as u64;
    if !body.is_multiple_of(size) {
        return Err(RawError::Format {
            path,
            message: format!(
                "truncated: {body} bytes of records is not a multiple of the record size {size}"
            ),
        }
        .into());
    }
    let count = (body / size) as usize;
    let slots: Vec<usize> = names
        .iter()
        .map(|n| IMU_SENSOR_COLUMNS.iter().position(|c| c == n).expect("a sensor column"))
        .collect();
    let mut data: Vec<Vec<f64>> = names.iter().map(|_| Vec::with_capacity(count)).collect();
    let mut time = TimeCheck::default();
    let mut buf = vec![0u8; 8192 * size as usize];
    let mut record = 0u64;
    let mut left = count;
    while left > 0 {
        let k = left.min(8192);
        let bytes = &mut buf[..k * size as usize];
        file.read_exact(bytes).map_err(|source| InputError::Io { path: path.clone(), source })?;
        for chunk in bytes.chunks_exact(size as usize) {
            let s = ImuSample::read_from_bytes(chunk).expect("chunk has the record size");
            let values = [
                s.gyro_rad_s[0],
                s.gyro_rad_s[1],
                s.gyro_rad_s[2],
                s.accel_m_s2[0],
                s.accel_m_s2[1],
                s.accel_m_s2[2],
            ];
            for (col, &slot) in data.iter_mut().zip(&slots) {
                let v = values[slot];
                if !v.is_finite() {
                    return Err(InputError::Record {
                        path,
                        record,
                        column: IMU_SENSOR_COLUMNS[slot],
                        message: format!("expected a finite number, found {v}"),
                    });
                }
                col.push(v);
            }
            if opts.rate_hz.is_none() {
                time.push(s.header.sim_time_ns).map_err(|message| InputError::Record {
                    path: path.clone(),
                    record,
                    column: "sim_time_ns",
                    message,
                })?;
            }
            record += 1;
        }
        left -= k;
    }
    finish(path, Format::Raw, names, data, &time, opts, count as u64)
}

/// What each header field is used for.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Slot {
    Skip,
    Time,
    Column(usize),
}

#[derive(Debug)]
struct Plan {
    slots: Vec<Slot>,
    /// Header name of each field (for errors).
    names: Vec<&'static str>,
    /// Whether `time_s` is read (no `--rate`).
    timed: bool,
    /// Whether the fields are the protocol's own IMU layout with every sensor column requested
    /// in order (`seq,time_s,gyro_x…accel_z,temperature_c`): [`fast_row_imu`] then applies.
    imu_layout: bool,
}

impl Plan {
    fn new(slots: Vec<Slot>, names: Vec<&'static str>, timed: bool) -> Self {
        let mut imu = vec![Slot::Skip, if timed { Slot::Time } else { Slot::Skip }];
        imu.extend((0..IMU_SENSOR_COLUMNS.len()).map(Slot::Column));
        imu.push(Slot::Skip);
        let imu_layout = slots == imu;
        Plan { slots, names, timed, imu_layout }
    }
}

/// The values of one row: the requested columns in request order, and the time in ns.
#[derive(Debug, Clone, Copy, Default)]
struct Row {
    values: [f64; IMU_SENSOR_COLUMNS.len()],
    time_ns: i64,
}

/// What one parse task found in its lines.
#[derive(Debug, Default)]
struct Part {
    /// The requested columns of its rows, row by row (as many values of each as columns).
    data: Vec<[f64; IMU_SENSOR_COLUMNS.len()]>,
    /// Lines consumed (rows and blank lines).
    lines: u64,
    /// Bytes consumed.
    bytes: usize,
    /// Time of the first row and its local line (1-based).
    first_time: Option<(i64, u64)>,
    /// The interval between the first two rows.
    first_dt: Option<i64>,
    /// Time of the last row.
    last_ns: i64,
    /// Rows parsed.
    rows: usize,
    /// The first error: local line (1-based) and what. Every row before it was checked.
    error: Option<(u64, PartError)>,
}

#[derive(Debug)]
enum PartError {
    Width(usize),
    Field(&'static str, String),
}

impl Part {
    fn clear(&mut self) {
        self.data.clear();
        self.lines = 0;
        self.bytes = 0;
        self.first_time = None;
        self.first_dt = None;
        self.last_ns = 0;
        self.rows = 0;
        self.error = None;
    }

    /// Takes the time of the next row (at local line `self.lines`), checking its interval from
    /// the previous row against `ref_dt`, the file's first interval.
    #[inline(always)]
    fn push_time(&mut self, t_ns: i64, ref_dt: Option<i64>) -> Result<(), PartError> {
        match self.first_time {
            None => self.first_time = Some((t_ns, self.lines)),
            Some((first, _)) => {
                if let Some(message) = interval_error(self.last_ns, t_ns, ref_dt) {
                    return Err(PartError::Field("time_s", message));
                }
                if self.first_dt.is_none() {
                    self.first_dt = Some(t_ns - first);
                }
            }
        }
        self.last_ns = t_ns;
        Ok(())
    }
}

/// What is wrong with the interval from `prev_ns` to `t_ns`, if anything: it must be positive
/// and, once the file's first interval `ref_dt` is known, within [`TIME_TOLERANCE`] of it. The
/// check of [`TimeCheck`] row by row, and of the parse tasks part by part.
#[inline(always)]
fn interval_error(prev_ns: i64, t_ns: i64, ref_dt: Option<i64>) -> Option<String> {
    let dt = t_ns - prev_ns;
    if dt <= 0 {
        return Some(format!(
            "time must increase from row to row: {} s follows {} s",
            ns_to_s(t_ns),
            ns_to_s(prev_ns)
        ));
    }
    let r = ref_dt?;
    ((dt - r).unsigned_abs() as f64 > TIME_TOLERANCE * r as f64).then(|| {
        format!(
            "not uniformly sampled: the interval from {} s to {} s is {} s, the first interval is {} s \
             (tolerance {}%): a gap or jitter; resample the record, or pass --rate to ignore time_s",
            ns_to_s(prev_ns),
            ns_to_s(t_ns),
            ns_to_s(dt),
            ns_to_s(r),
            TIME_TOLERANCE * 100.0
        )
    })
}

fn parse_cell(cell: &[u8], column: &'static str) -> Result<f64, PartError> {
    let Ok(text) = std::str::from_utf8(cell) else {
        return Err(PartError::Field(column, "expected a number, found bytes that are not UTF-8".into()));
    };
    strapsim_protocol::csv::parse_finite(text).map_err(|m| PartError::Field(column, m))
}

/// End of the cell starting at `pos` (the next comma or the line end).
#[inline(always)]
fn cell_end(line: &[u8], pos: usize) -> usize {
    memchr::memchr(b',', &line[pos..]).map_or(line.len(), |i| pos + i)
}

/// A float cell at `pos` of a line: the value and the end of the cell. The fast parser if it
/// decides and the cell ends there, else the protocol's `parse_finite` on the whole cell, so
/// values and messages are exactly the protocol reader's.
fn float_cell(line: &[u8], pos: usize, column: &'static str) -> Result<(f64, usize), PartError> {
    if let Some((v, len)) = fastnum::parse(&line[pos..])
        && line.get(pos + len).is_none_or(|&b| b == b',')
    {
        return Ok((v, pos + len));
    }
    let end = cell_end(line, pos);
    parse_cell(&line[pos..end], column).map(|v| (v, end))
}

const TIME_SCALE: [i64; 10] =
    [1_000_000_000, 100_000_000, 10_000_000, 1_000_000, 100_000, 10_000, 1000, 100, 10, 1];

/// `time_s` in ns for plain decimals `123.456789` with at most 9 decimals and less than 2e6 s,
/// which is exact and equal to `s_to_ns(parse(text))`; the value and its length. Integer parts
/// of up to 7 digits and fractions of up to 7 are read 8 bytes at a time, the rest byte by byte
/// (the same values).
#[inline(always)]
fn plain_time(s: &[u8]) -> Option<(i64, usize)> {
    if s.len() >= 17 {
        let (int, a) = fastnum::digit_run8(s);
        if (1..=7).contains(&a) {
            if int >= 2_000_000 {
                return None;
            }
            let int = int as i64 * 1_000_000_000;
            if s[a] != b'.' {
                return Some((int, a));
            }
            let (frac, b) = fastnum::digit_run8(&s[a + 1..]);
            if b < 8 {
                return Some((int + frac as i64 * TIME_SCALE[b], a + 1 + b));
            }
        }
    }
    plain_time_bytes(s)
}

/// [`plain_time`] byte by byte.
fn plain_time_bytes(s: &[u8]) -> Option<(i64, usize)> {
    let mut i = 0;
    let mut int: i64 = 0;
    while i < s.len() && s[i].is_ascii_digit() && i < 7 {
        int = int * 10 + i64::from(s[i] - b'0');
        i += 1;
    }
    if i == 0 || int >= 2_000_000 {
        return None;
    }
    let mut frac: i64 = 0;
    let mut digits = 0u32;
    if s.get(i) == Some(&b'.') {
        i += 1;
        while i < s.len() && s[i].is_ascii_digit() && digits < 9 {
            frac = frac * 10 + i64::from(s[i] - b'0');
            digits += 1;
            i += 1;
        }
    }
    Some((int * 1_000_000_000 + frac * TIME_SCALE[digits as usize], i))
}

/// `time_s` of a line in ns: [`plain_time`] if the cell ends there, else through the float.
fn time_cell(line: &[u8], pos: usize) -> Result<(i64, usize), PartError> {
    if let Some((t, len)) = plain_time(&line[pos..])
        && line.get(pos + len).is_none_or(|&b| b == b',')
    {
        return Ok((t, pos + len));
    }
    float_cell(line, pos, "time_s").map(|(t, end)| (s_to_ns(t), end))
}

/// The general row parser: one non-blank line (without its line break), every syntax the
/// protocol reader accepts and its messages. `time` is set as soon as the time cell is read,
/// so that a bad time is reported before a bad cell later in the same row.
fn slow_row(line: &[u8], plan: &Plan, row: &mut Row, time: &mut bool) -> Result<(), PartError> {
    let mut pos = 0usize;
    let width = plan.slots.len();
    let width_error = || PartError::Width(line.split(|&b| b == b',').count());
    for (field, slot) in plan.slots.iter().enumerate() {
        let end = match *slot {
            Slot::Skip => cell_end(line, pos),
            Slot::Time => {
                let (t, end) = time_cell(line, pos)?;
                row.time_ns = t;
                *time = true;
                end
            }
            Slot::Column(k) => {
                let (v, end) = float_cell(line, pos, plan.names[field])?;
                row.values[k] = v;
                end
            }
        };
        let last = field + 1 == width;
        if end >= line.len() {
            return if last { Ok(()) } else { Err(width_error()) };
        }
        if last {
            return Err(width_error());
        }
        pos = end + 1; // past the comma
    }
    Ok(())
}

/// The end of a skipped cell starting at `pos`: the next `,` or `\n` (or the end of the data).
#[inline(always)]
fn skip_cell(bytes: &[u8], mut pos: usize) -> usize {
    // 8 bytes at a time: the lowest byte that is `,` or `\n` (the zero-byte test marks the
    // first zero byte exactly; a mark above it can be false, and is not used).
    const ONES: u64 = 0x0101_0101_0101_0101;
    const HIGH: u64 = 0x8080_8080_8080_8080;
    let zero_bytes = |x: u64| x.wrapping_sub(ONES) & !x & HIGH;
    while let Some(chunk) = bytes.get(pos..pos + 8) {
        let v = u64::from_le_bytes(chunk.try_into().expect("8 bytes"));
        let marks = zero_bytes(v ^ (ONES * u64::from(b','))) | zero_bytes(v ^ (ONES * u64::from(b'\n')));
        if marks != 0 {
            return pos + (marks.trailing_zeros() / 8) as usize;
        }
        pos += 8;
    }
    while pos < bytes.len() && bytes[pos] != b',' && bytes[pos] != b'\n' {
        pos += 1;
    }
    pos
}

/// Where the next line starts after a row whose last cell ends at `end`: past `\n` or `\r\n`,
/// or at the end of the data; `None` if anything else follows.
#[inline(always)]
fn after_row(bytes: &[u8], end: usize) -> Option<usize> {
    match bytes.get(end) {
        None => Some(end),
        Some(b'\n') => Some(end + 1),
        Some(b'\r') if bytes.get(end + 1) == Some(&b'\n') => Some(end + 2),
        _ => None,
    }
}

/// [`fast_row`] unrolled for [`Plan::imu_layout`], the layout the protocol writer produces.
#[inline(always)]
fn fast_row_imu<const SSE41: bool>(bytes: &[u8], pos: usize, timed: bool, row: &mut Row) -> Option<usize> {
    let mut i = skip_cell(bytes, pos);
    if bytes.get(i) != Some(&b',') {
        return None;
    }
    i += 1;
    if timed {
        let (t, len) = plain_time(&bytes[i..])?;
        row.time_ns = t;
        i += len;
    } else {
        i = skip_cell(bytes, i);
    }
    for v in &mut row.values {
        if bytes.get(i) != Some(&b',') {
            return None;
        }
        let (x, len) = number::<SSE41>(&bytes[i + 1..])?;
        *v = x;
        i += 1 + len;
    }
    if bytes.get(i) != Some(&b',') {
        return None;
    }
    after_row(bytes, skip_cell(bytes, i + 1))
}

/// The fast row parser: a row of the protocol writer's form starting at `bytes[pos]` (cells of
/// [`fastnum`]'s and [`plain_time`]'s syntax, exactly the header's number of fields, `\n` or
/// `\r\n` or the end of the data after the last). Returns where the next line starts, or `None`
/// for anything else (blank lines, errors, unusual syntax), which then goes to [`slow_row`].
/// It never accepts a row that [`slow_row`] would read differently.
#[inline(always)]
fn fast_row<const SSE41: bool>(bytes: &[u8], mut pos: usize, plan: &Plan, row: &mut Row) -> Option<usize> {
    let last = plan.slots.len() - 1;
    for (field, slot) in plan.slots.iter().enumerate() {
        let end = match *slot {
            Slot::Skip => skip_cell(bytes, pos),
            Slot::Time => {
                let (t, len) = plain_time(&bytes[pos..])?;
                row.time_ns = t;
                pos + len
            }
            Slot::Column(k) => {
                let (v, len) = number::<SSE41>(&bytes[pos..])?;
                row.values[k] = v;
                pos + len
            }
        };
        if field < last {
            if bytes.get(end) != Some(&b',') {
                return None;
            }
            pos = end + 1;
        } else {
            return after_row(bytes, end);
        }
    }
    None
}

/// The lines [`parse_lines`] parses: those that start in `bytes[begin..end]`, checked against
/// the interval `ref_dt`, at most `max_rows` rows.
#[derive(Debug, Clone, Copy)]
struct Lines<'a> {
    bytes: &'a [u8],
    begin: usize,
    end: usize,
    plan: &'a Plan,
    ref_dt: Option<i64>,
    max_rows: usize,
}

/// [`fastnum::parse`], or its SSE4.1 variant inside [`parse_lines_sse41`].
#[inline(always)]
fn number<const SSE41: bool>(s: &[u8]) -> Option<(f64, usize)> {
    #[cfg(target_arch = "x86_64")]
    if SSE41 {
        // SAFETY: `SSE41` is true only in `parse_lines_sse41`, called once the features were
        // detected, and this inlines into it.
        return unsafe { fastnum::parse_sse41(s) };
    }
    fastnum::parse(s)
}

/// Parses the lines that start in `bytes[begin..end]` into `out` (cleared first), checking
/// time against `ref_dt` (see [`Part::push_time`]); stops at the first error, or after
/// `max_rows` rows. With SSSE3 and SSE4.1 (Intel since 2008, AMD since 2011), the numbers'
/// digits are converted by vector instructions; the values are the same.
fn parse_lines(lines: &Lines<'_>, out: &mut Part) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("ssse3") && std::arch::is_x86_feature_detected!("sse4.1") {
        // SAFETY: the features were just detected.
        return unsafe { parse_lines_sse41(lines, out) };
    }
    parse_lines_with::<false>(lines, out);
}

/// [`parse_lines`] compiled with SSSE3 and SSE4.1.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "ssse3,sse4.1")]
unsafe fn parse_lines_sse41(lines: &Lines<'_>, out: &mut Part) {
    parse_lines_with::<true>(lines, out);
}

#[inline(always)]
fn parse_lines_with<const SSE41: bool>(lines: &Lines<'_>, out: &mut Part) {
    let Lines { bytes, begin, end, plan, ref_dt, max_rows } = *lines;
    out.clear();
    let mut row = Row::default();
    let mut pos = begin;
    while pos < end && out.rows < max_rows {
        out.lines += 1;
        let fast = if plan.imu_layout {
            fast_row_imu::<SSE41>(bytes, pos, plan.timed, &mut row)
        } else {
            fast_row::<SSE41>(bytes, pos, plan, &mut row)
        };
        let next = match fast {
            Some(next) => next,
            None => {
                let line_end = memchr::memchr(b'\n', &bytes[pos..]).map_or(bytes.len(), |i| pos + i);
                let next = (line_end + 1).min(bytes.len());
                let line = &bytes[pos..line_end];
                let line = line.strip_suffix(b"\r").unwrap_or(line);
                if line.trim_ascii().is_empty() {
                    pos = next;
                    continue;
                }
                let mut timed = false;
                let result = slow_row(line, plan, &mut row, &mut timed);
                // A row's time is checked before a bad cell after it in the same row.
                if timed
                    && result.is_err()
                    && let Err(e) = out.push_time(row.time_ns, ref_dt)
                {
                    out.error = Some((out.lines, e));
                    break;
                }
                if let Err(e) = result {
                    out.error = Some((out.lines, e));
                    break;
                }
                next
            }
        };
        if plan.timed
            && let Err(e) = out.push_time(row.time_ns, ref_dt)
        {
            out.error = Some((out.lines, e));
            break;
        }
        out.data.push(row.values);
        out.rows += 1;
        pos = next;
    }
    out.bytes = pos - begin;
}

/// The bytes of a file: mapped read-only where possible (no copy through a read buffer; the
/// parse threads fault pages in in parallel), else read into memory (pipes, special files).
#[derive(Debug)]
enum FileBytes {
    Mapped(Mapping),
    Read(Vec<u8>),
}

impl FileBytes {
    fn bytes(&self) -> &[u8] {
        match self {
            FileBytes::Mapped(m) => m.bytes(),
            FileBytes::Read(v) => v,
        }
    }

    /// Drops the pages wholly inside `range` from this process's mapping once parsed, so that
    /// the resident set stays at the columns (the pages stay in the page cache; a later access
    /// would fault them in again with the same contents).
    fn release(&self, range: std::ops::Range<usize>) {
        if let FileBytes::Mapped(m) = self {
            m.release(range);
        }
    }
}

/// A read-only private mapping of a whole file (libc, already a dependency of the workspace).
/// As for any reader that maps files, the file must not be modified while it is read (a
/// truncation raises SIGBUS); it is only read.
#[derive(Debug)]
struct Mapping {
    ptr: *mut libc::c_void,
    len: usize,
}

// SAFETY: the mapping is read-only memory owned by this value; shared references only read it.
unsafe impl Send for Mapping {}
// SAFETY: as above; nothing writes through the mapping.
unsafe impl Sync for Mapping {}

const PAGE: usize = 4096;

impl Mapping {
    fn new(file: &File, len: usize) -> io::Result<Self> {
        use std::os::fd::AsRawFd;
        // SAFETY: a fresh mapping of `len` > 0 bytes of an open file, read-only and private; the
        // kernel chooses the address, so no existing memory is affected.
        let ptr = unsafe {
            libc::mmap(std::ptr::null_mut(), len, libc::PROT_READ, libc::MAP_PRIVATE, file.as_raw_fd(), 0)
        };
        if ptr == libc::MAP_FAILED {
            return Err(io::Error::last_os_error());
        }
        Ok(Mapping { ptr, len })
    }

    fn bytes(&self) -> &[u8] {
        // SAFETY: `ptr` is a live mapping of `len` readable bytes until `drop`, and nothing
        // writes to it (PROT_READ, MAP_PRIVATE).
        unsafe { std::slice::from_raw_parts(self.ptr.cast::<u8>(), self.len) }
    }

    fn release(&self, range: std::ops::Range<usize>) {
        let start = range.start.div_ceil(PAGE) * PAGE;
        let end = range.end.min(self.len) / PAGE * PAGE;
        if end > start {
            // SAFETY: the pages lie inside the mapping. MADV_DONTNEED on a read-only private file
            // mapping only unmaps them: a later read faults the same file contents back in, so
            // the bytes that `bytes()` hands out never change. Failure is harmless (advice).
            unsafe {
                libc::madvise(self.ptr.cast::<u8>().add(start).cast(), end - start, libc::MADV_DONTNEED)
            };
        }
    }
}

impl Drop for Mapping {
    fn drop(&mut self) {
        // SAFETY: unmaps exactly the mapping made in `new`; no references outlive `self`.
        unsafe { libc::munmap(self.ptr, self.len) };
    }
}

/// The file's rows in task order, as the parse tasks finish.
#[derive(Debug, Default)]
struct Merge {
    next_task: usize,
    next_commit: usize,
    pending: Vec<Option<Part>>,
    pool: Vec<Part>,
    data: Vec<Vec<f64>>,
    /// First and last time and row count of the rows committed so far.
    time: TimeCheck,
    /// Lines before the next part to commit (the header: 1).
    line_base: u64,
    error: Option<InputError>,
}

impl Merge {
    /// Appends `part` (the next in file order); `Err` on the first problem of the file.
    fn commit(
        &mut self,
        part: &Part,
        plan: &Plan,
        ref_dt: Option<i64>,
        path: &str,
        body_len: usize,
    ) -> Result<(), InputError> {
        if let Some((t0, line0)) = part.first_time {
            match self.time.first_ns {
                None => self.time.first_ns = Some(t0),
                Some(_) => {
                    if let Some(message) = interval_error(self.time.last_ns, t0, ref_dt) {
                        return Err(InputError::Field {
                            path: path.to_owned(),
                            line: self.line_base + line0,
                            column: "time_s",
                            message,
                        });
                    }
                }
            }
            self.time.last_ns = part.last_ns;
            self.time.count += part.rows as u64;
        }
        if let Some((local, e)) = &part.error {
            let (path, line) = (path.to_owned(), self.line_base + local);
            return Err(match e {
                PartError::Width(found) => {
                    InputError::Width { path, line, expected: plan.slots.len(), found: *found }
                }
                PartError::Field(column, message) => {
                    InputError::Field { path, line, column, message: message.clone() }
                }
            });
        }
        if self.data.first().is_none_or(|c| c.capacity() == 0) && part.rows > 0 {
            // Reserve once for the whole file from the bytes per row of the first rows (2 %
            // over: the pages never written cost nothing).
            let per_row = (part.bytes as f64 / part.rows as f64).max(1.0);
            let estimate = (body_len as f64 / per_row * 1.02) as usize + 1024;
            for c in &mut self.data {
                c.reserve_exact(estimate);
            }
        }
        for (k, dst) in self.data.iter_mut().enumerate() {
            populate_spare(dst, part.rows);
            dst.extend(part.data.iter().map(|r| r[k]));
        }
        self.line_base += part.lines;
        Ok(())
    }
}

/// Asks the kernel to back the next `rows` elements of `v`'s reserved capacity with pages in
/// one call (`MADV_POPULATE_WRITE`, Linux 5.14), instead of one page fault per 4 KiB as they are
/// written: 415 MB of columns for a day at 100 Hz, 101 k faults. Advice only: where it fails
/// (older kernels), the writes fault as before.
#[cfg(target_os = "linux")]
fn populate_spare(v: &mut Vec<f64>, rows: usize) {
    let spare = v.spare_capacity_mut();
    let rows = rows.min(spare.len());
    if rows == 0 {
        return;
    }
    let start = spare.as_mut_ptr() as usize;
    let bytes = rows * std::mem::size_of::<f64>();
    let (begin, end) = (start / PAGE * PAGE, (start + bytes).div_ceil(PAGE) * PAGE);
    // SAFETY: the call changes no byte of memory: it only maps in the pages of the range that
    // are not yet present (zero-fill or a copy-on-write break, as a write fault would) and
    // leaves present ones as they are. Every page of the range holds a byte of the next rows,
    // which lie inside the allocation (`rows` ≤ the spare capacity), so the range lies in its
    // writable mapping; bytes of other objects on the two edge pages are not changed. With
    // pages other than 4 KiB the call fails (EINVAL) and the writes fault as before.
    unsafe { libc::madvise(begin as *mut libc::c_void, end - begin, libc::MADV_POPULATE_WRITE) };
}

#[cfg(not(target_os = "linux"))]
fn populate_spare(_: &mut Vec<f64>, _: usize) {}

/// Where the lines of task `i` (those starting in `[i·task, (i+1)·task)`) begin.
fn task_begin(body: &[u8], i: usize, task: usize) -> usize {
    let at = i.saturating_mul(task);
    if at == 0 {
        0
    } else if at >= body.len() {
        body.len()
    } else {
        memchr::memchr(b'\n', &body[at - 1..]).map_or(body.len(), |j| at + j)
    }
}

fn read_csv(
    mut file: File,
    head: Vec<u8>,
    len: u64,
    path: String,
    names: &[&'static str],
    opts: &ReadOptions,
) -> Result<Record, InputError> {
    let io = |source, path: &str| InputError::Io { path: path.to_owned(), source };
    let regular = file.metadata().map_err(|e| io(e, &path))?.is_file();
    let mapped = match usize::try_from(len) {
        Ok(n) if regular && n > 0 => Mapping::new(&file, n).ok(),
        _ => None,
    };
    let source = match mapped {
        Some(m) => FileBytes::Mapped(m),
        None => {
            // Not mappable (a pipe, a special file, a file system without mmap): read it all.
            let mut all = head;
            file.read_to_end(&mut all).map_err(|e| io(e, &path))?;
            FileBytes::Read(all)
        }
    };
    let bytes = source.bytes();
    // The header line.
    let header_end = memchr::memchr(b'\n', bytes);
    let header_bytes = &bytes[..header_end.unwrap_or(bytes.len())];
    let header =
        String::from_utf8_lossy(header_bytes.strip_suffix(b"\r").unwrap_or(header_bytes)).into_owned();
    let fields: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut slots = vec![Slot::Skip; fields.len()];
    let mut field_names: Vec<&'static str> = vec![""; fields.len()];
    let mut needed: Vec<&'static str> = names.to_vec();
    let timed = opts.rate_hz.is_none();
    if timed {
        needed.insert(0, "time_s");
    }
    for &col in &needed {
        let Some(i) = fields.iter().position(|f| *f == col) else {
            return Err(InputError::MissingColumn { path, column: col, found: header });
        };
        field_names[i] = col;
        slots[i] = match names.iter().position(|n| *n == col) {
            Some(k) if col != "time_s" => Slot::Column(k),
            _ => Slot::Time,
        };
    }
    let plan = Plan::new(slots, field_names, timed);
    let offset = header_end.map_or(bytes.len(), |i| i + 1);
    let body = &bytes[offset..];

    // The file's first interval, which every part checks its intervals against. If the file
    // has no two rows before its first error, no interval needs it (see `interval_error`).
    let ref_dt = if timed {
        let mut first = Part::default();
        parse_lines(
            &Lines { bytes: body, begin: 0, end: body.len(), plan: &plan, ref_dt: None, max_rows: 2 },
            &mut first,
        );
        first.first_dt
    } else {
        None
    };

    let threads = opts.threads.max(1);
    let task = if opts.chunk_bytes == 0 { TASK } else { opts.chunk_bytes };
    let tasks = body.len().div_ceil(task);
    let merge = Mutex::new(Merge {
        pending: (0..tasks).map(|_| None).collect(),
        data: names.iter().map(|_| Vec::new()).collect(),
        time: TimeCheck { ref_dt_ns: ref_dt.unwrap_or(0), ..Default::default() },
        line_base: 1,
        ..Default::default()
    });
    let progress = Condvar::new();
    // Tasks parsed ahead of the next one to commit are held in memory; bound them.
    let ahead = 2 * threads;
    let work = || {
        loop {
            let i = {
                let mut m = merge.lock().expect("no panics while locked");
                while m.error.is_none() && m.next_task < tasks && m.next_task >= m.next_commit + ahead {
                    m = progress.wait(m).expect("no panics while locked");
                }
                if m.error.is_some() || m.next_task >= tasks {
                    break;
                }
                m.next_task += 1;
                (m.next_task - 1, m.pool.pop().unwrap_or_default())
            };
            let (i, mut p) = i;
            let (begin, end) = (task_begin(body, i, task), task_begin(body, i + 1, task));
            parse_lines(
                &Lines { bytes: body, begin, end, plan: &plan, ref_dt, max_rows: usize::MAX },
                &mut p,
            );
            source.release(offset + i * task..offset + (i + 1) * task);
            let mut m = merge.lock().expect("no panics while locked");
            m.pending[i] = Some(p);
            while m.error.is_none() && m.next_commit < tasks {
                let k = m.next_commit;
                let Some(done) = m.pending[k].take() else { break };
                if let Err(e) = m.commit(&done, &plan, ref_dt, &path, body.len()) {
                    m.error = Some(e);
                }
                m.pool.push(done);
                m.next_commit += 1;
            }
            drop(m);
            progress.notify_all();
        }
    };
    std::thread::scope(|s| {
        for _ in 1..threads.min(tasks.max(1)) {
            s.spawn(work);
        }
        work();
    });
    let m = merge.into_inner().expect("no panics while locked");
    if let Some(e) = m.error {
        return Err(e);
    }
    finish(path, Format::Csv, names, m.data, &m.time, opts, m.line_base)
}

#[cfg(test)]
mod tests {
    use super::*;
    use strapsim_protocol::csv::CsvRecord;
    use strapsim_protocol::{ImuSample, SampleHeader};

    /// `skip_cell` and `plain_time` read 8 bytes at a time where they can: the same results as
    /// byte by byte, on cells of every length around the 8-byte boundaries, followed by `,`,
    /// `\n`, `\r`, other bytes or the end of the data.
    #[test]
    fn the_word_scans_agree_with_the_byte_scans() {
        let bytewise_skip = |b: &[u8], mut pos: usize| {
            while pos < b.len() && b[pos] != b',' && b[pos] != b'\n' {
                pos += 1;
            }
            pos
        };
        let mut state = 5u64;
        let mut next = |n: u64| {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 33) % n
        };
        let alphabet = b"0123456789.,\n\r-e x";
        for _ in 0..200_000 {
            let len = next(30) as usize;
            let mut cell: Vec<u8> = (0..len)
                .map(|_| {
                    if next(4) == 0 {
                        alphabet[next(alphabet.len() as u64) as usize]
                    } else {
                        b'0' + next(10) as u8
                    }
                })
                .collect();
            let text = String::from_utf8(cell.clone()).expect("ASCII");
            let pos = next(4) as usize;
            assert_eq!(skip_cell(&cell, pos.min(len)), bytewise_skip(&cell, pos.min(len)), "`{text}`");
            assert_eq!(plain_time(&cell), plain_time_bytes(&cell), "`{text}`");
            cell.extend_from_slice(b",1,2,3,4,5,6,7,8");
            assert_eq!(plain_time(&cell), plain_time_bytes(&cell), "`{text}` in a row");
        }
        // Times as the writer lays them out.
        for ns in [0i64, 10_000_000, 999_990_000, 86_399_990_000_000, 1_999_999_999_999_999, 123_456_789] {
            let mut text = format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000);
            while text.ends_with('0') && !text.ends_with(".0") {
                text.pop();
            }
            let row = format!("{text},0.1,0.2,0.3,0.4,0.5,0.6,25.0");
            assert_eq!(plain_time(row.as_bytes()), Some((ns, text.len())), "`{text}`");
        }
    }

    /// Rows as the protocol writer lays them out, with values of every form it writes: the
    /// common `-?D.F`, exponents, tens and more, zeros of either sign.
    fn imu_rows(count: usize) -> (Vec<u8>, Vec<[f64; 6]>) {
        let mut state = 11u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            state
        };
        let (mut text, mut values) = (Vec::new(), Vec::new());
        for k in 0..count {
            let v: [f64; 6] = std::array::from_fn(|_| {
                let r = next();
                match r % 16 {
                    0 => 0.0,
                    1 => -0.0,
                    2 => (r >> 11) as f64 * 1e-21, // exponent form
                    3 => (r >> 11) as f64 * 1e-12, // hundreds and thousands
                    _ => f64::from_bits(
                        ((r >> 4) & 1) << 63 | (1023 - 17 + (r >> 5) % 21) << 52 | next() >> 12,
                    ),
                }
            });
            let s = ImuSample {
                header: SampleHeader::new(k as u64, (k as i64 + 1) * 10_000_000),
                gyro_rad_s: [v[0], v[1], v[2]],
                accel_m_s2: [v[3], v[4], v[5]],
                temperature_c: 25.0,
            };
            s.write_row(&mut text);
            text.push(b'\n');
            values.push(v);
        }
        (text, values)
    }

    #[test]
    fn the_portable_and_the_vector_row_paths_read_the_values_rust_reads() {
        let (text, want) = imu_rows(20_000);
        let plan = Plan::new(
            [Slot::Skip, Slot::Time]
                .into_iter()
                .chain((0..6).map(Slot::Column))
                .chain([Slot::Skip])
                .collect(),
            vec![""; 9],
            true,
        );
        assert!(plan.imu_layout);
        let check = |part: &Part| {
            assert!(part.error.is_none(), "{:?}", part.error);
            assert_eq!(part.rows, want.len());
            for (row, (got, want)) in part.data.iter().zip(&want).enumerate() {
                let (got, want) = (got.map(f64::to_bits), want.map(f64::to_bits));
                assert_eq!(got, want, "row {row}");
            }
        };
        let lines = Lines {
            bytes: &text,
            begin: 0,
            end: text.len(),
            plan: &plan,
            ref_dt: Some(10_000_000),
            max_rows: usize::MAX,
        };
        let mut part = Part::default();
        parse_lines_with::<false>(&lines, &mut part);
        check(&part);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("ssse3") && std::arch::is_x86_feature_detected!("sse4.1") {
            let mut part = Part::default();
            // SAFETY: the features were just detected.
            unsafe { parse_lines_sse41(&lines, &mut part) };
            check(&part);
        }
    }
}
