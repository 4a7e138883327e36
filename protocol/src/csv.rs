//! The CSV layouts of the protocol: one header line with the exact column names below, then one
//! row per sample, every float in the shortest form that parses back to the same f64.
//!
//! | file | columns |
//! |---|---|
//! | IMU | [`IMU_HEADER`] |
//! | truth, nav | [`STATE_HEADER`] |
//! | gnss, imu errors, filter state | [`aided`]: [`GNSS_HEADER`], [`IMU_ERRORS_HEADER`], [`EKF_STATE_HEADER`] |
//!
//! An IMU row at `time_s` holds the average rate and specific force over `(time_s − dt, time_s]`;
//! a truth/nav row is the state at `time_s` (SPEC §1). Readers accept every float syntax Rust's
//! parser accepts (`-0.000000000`, `4.4e-115`), reject NaN and infinities, require `time_s` and
//! `seq` to increase strictly from row to row (`seq` may skip numbers: a tap that lost samples
//! records a gap; a repeated, decreasing or restarted `seq` is two records mixed up), and report
//! a bad row as `file:line: column: what was wrong`.

use std::fs::File;
use std::io::{self, BufWriter, Read, Write};
use std::path::Path;

use crate::{ImuSample, SampleHeader, ns_to_s, s_to_ns};

pub mod aided;
pub mod fastnum;
pub use aided::{EKF_STATE_HEADER, GNSS_HEADER, IMU_ERRORS_HEADER};

/// Header of an IMU file.
pub const IMU_HEADER: &str =
    "seq,time_s,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,accel_x_m_s2,accel_y_m_s2,accel_z_m_s2,temperature_c";
/// Header of a truth or nav file.
pub const STATE_HEADER: &str =
    "seq,time_s,lat_deg,lon_deg,alt_m,vel_n_m_s,vel_e_m_s,vel_d_m_s,roll_deg,pitch_deg,yaw_deg";

/// The six sensor columns of an IMU file, in file order.
pub const IMU_SENSOR_COLUMNS: [&str; 6] =
    ["gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s", "accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2"];

/// A row of a truth or nav file, in the file's units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StateRow {
    pub seq: u64,
    /// Simulation time, ns (the file holds `time_s`).
    pub sim_time_ns: i64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
    pub vel_ned_m_s: [f64; 3],
    pub roll_deg: f64,
    pub pitch_deg: f64,
    pub yaw_deg: f64,
}

impl StateRow {
    /// The row's values after `seq` and `time_s`, in file order.
    fn values(&self) -> [f64; 9] {
        let [vn, ve, vd] = self.vel_ned_m_s;
        [self.lat_deg, self.lon_deg, self.alt_m, vn, ve, vd, self.roll_deg, self.pitch_deg, self.yaw_deg]
    }

    pub fn time_s(&self) -> f64 {
        ns_to_s(self.sim_time_ns)
    }
}

/// What went wrong reading or writing a protocol CSV file.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io { path: String, source: io::Error },
    /// The first line is not the layout's header.
    #[error("{path}:1: header: expected `{expected}`, found `{found}`")]
    Header { path: String, expected: &'static str, found: String },
    /// A row has the wrong number of cells.
    #[error("{path}:{line}: expected {expected} columns, found {found}")]
    Width { path: String, line: u64, expected: usize, found: usize },
    /// A cell could not be used.
    #[error("{path}:{line}: {column}: {message}")]
    Field { path: String, line: u64, column: &'static str, message: String },
    /// The file holds no data rows.
    #[error("{path}: no data rows after the header")]
    Empty { path: String },
    /// A row to write holds a NaN or infinite value.
    #[error("{path}: row seq {seq}: {column} is {value}, not a finite number (the row was not written)")]
    NonFinite { path: String, seq: String, column: &'static str, value: String },
}

/// A record with a protocol CSV layout.
pub trait CsvRecord: Sized {
    /// The exact header line.
    const HEADER: &'static str;
    /// The column names, in order.
    const COLUMNS: &'static [&'static str];
    /// Simulation time of the record, ns.
    fn sim_time_ns(&self) -> i64;
    /// Appends the row (without line break) to `out`.
    fn write_row(&self, out: &mut Vec<u8>);
    /// Builds the record from parsed cells: `seq`, then every other column as a finite f64
    /// (`time_s` already converted to ns).
    fn from_cells(seq: u64, sim_time_ns: i64, values: &[f64]) -> Self;
    /// Checks what `from_cells` will be given beyond finiteness (integer codes, signs, orders):
    /// `Err((k, message))` names the column `COLUMNS[k]`. Every value is fine by default.
    fn check_cells(_sim_time_ns: i64, _values: &[f64]) -> Result<(), (usize, String)> {
        Ok(())
    }
    /// Whether every value the row writes is finite, where the layout can tell from its values;
    /// `None` (the default) has the writer look for `NaN` and `inf` in the row's text instead.
    fn all_finite(&self) -> Option<bool> {
        None
    }
}

const IMU_COLUMNS: [&str; 9] = [
    "seq",
    "time_s",
    "gyro_x_rad_s",
    "gyro_y_rad_s",
    "gyro_z_rad_s",
    "accel_x_m_s2",
    "accel_y_m_s2",
    "accel_z_m_s2",
    "temperature_c",
];
const STATE_COLUMNS: [&str; 11] = [
    "seq",
    "time_s",
    "lat_deg",
    "lon_deg",
    "alt_m",
    "vel_n_m_s",
    "vel_e_m_s",
    "vel_d_m_s",
    "roll_deg",
    "pitch_deg",
    "yaw_deg",
];

/// Appends `v` in the protocol's float form: the shortest decimal that parses back to the same
/// f64, laid out as ryu 1.x lays it out (`0.0`, `-0.0`, `25.0`, `0.00007106030663338073`,
/// `-3.560081812200538e-6`, `1e16`, `1.7976931348623157e308`; non-finite values as `NaN`, `inf`,
/// `-inf`), which is what every file written so far holds.
///
/// The digits come from zmij (Schubfach, the same shortest, correctly rounded digits as Ryū,
/// about twice as fast); zmij writes the same layout but with a `+` in a positive exponent
/// (`1e+16`), which is dropped here. The tests hold this to `ryu::Buffer::format` on millions of
/// values.
pub fn push_float(out: &mut Vec<u8>, v: f64) {
    push_text(out, zmij::Buffer::new().format(v).as_bytes());
}

/// Appends zmij's text `s` of a float without the `+` of a positive exponent.
#[inline(always)]
fn push_text(out: &mut Vec<u8>, s: &[u8]) {
    let n = s.len();
    // A positive exponent has 2 or 3 digits (the plain layout covers |v| < 1e16): `e+16`..`e+308`.
    let plus = if n > 3 && s[n - 3] == b'+' {
        n - 3
    } else if n > 4 && s[n - 4] == b'+' {
        n - 4
    } else {
        n
    };
    if plus < n {
        out.extend_from_slice(&s[..plus]);
        out.extend_from_slice(&s[plus + 1..]);
    } else {
        extend_short(out, s);
    }
}

fn push_f64(out: &mut Vec<u8>, v: f64) {
    out.push(b',');
    push_float(out, v);
}

/// `,` and each of `values` as [`push_f64`] writes them, formatting all of them before copying
/// any: copied right after its formatting, a number's text took 10 % of the recorder's CPU in
/// `memcpy` (most likely waiting for the formatter's stores); formatted together, a row takes
/// 0.96 of the time.
fn push_f64s<const N: usize>(out: &mut Vec<u8>, values: &[f64; N]) {
    let mut buffers = [(); N].map(|()| zmij::Buffer::new());
    let mut free = buffers.iter_mut();
    let texts: [&[u8]; N] = core::array::from_fn(|i| match free.next() {
        Some(b) => b.format(values[i]).as_bytes(),
        None => unreachable!("one buffer per value"),
    });
    // A comma and at most 24 bytes per value.
    out.reserve(N * 25);
    for s in texts {
        out.push(b',');
        push_text(out, s);
    }
}

/// `out.extend_from_slice(s)` for a float's text (at most 24 bytes; up to 32 copied this way),
/// as two overlapping copies of a fixed size instead of a `memcpy` call of a variable length.
#[inline(always)]
fn extend_short(out: &mut Vec<u8>, s: &[u8]) {
    let (len, n) = (out.len(), s.len());
    let mut two = |k: usize| {
        out.extend_from_slice(&s[..k]);
        out.truncate(len + n - k);
        out.extend_from_slice(&s[n - k..]);
    };
    match n {
        16..=32 => two(16),
        8..=15 => two(8),
        4..=7 => two(4),
        _ => out.extend_from_slice(s),
    }
}

fn push_u64(out: &mut Vec<u8>, v: u64) {
    out.extend_from_slice(itoa::Buffer::new().format(v).as_bytes());
}

/// Appends `,` and `ns_to_s(ns)` in the protocol's float form, straight from the integer where
/// that form is plain decimal digits: from 1 ms to 10^15 ns (11.6 days) the shortest decimal of
/// `ns / 1e9` (one correctly rounded division) is `ns / 1e9` itself with its trailing zeros
/// trimmed (it has at most 15 significant digits, and two decimals of at most 15 digits never
/// round to the same f64), and ryu lays such a value out as `12.34`, `0.001`, `100.0`. Other
/// times go through [`push_float`]. Tested against ryu.
fn push_time(out: &mut Vec<u8>, ns: i64) {
    const NS_MIN: i64 = 1_000_000;
    const NS_END: i64 = 1_000_000_000_000_000;
    out.push(b',');
    if !(NS_MIN..NS_END).contains(&ns) {
        push_float(out, ns_to_s(ns));
        return;
    }
    let (whole, frac) = ((ns / 1_000_000_000) as u64, (ns % 1_000_000_000) as u32);
    out.extend_from_slice(itoa::Buffer::new().format(whole).as_bytes());
    out.push(b'.');
    if frac == 0 {
        out.push(b'0');
        return;
    }
    // The fraction's digits without its trailing zeros, zero-padded on the left to `n`.
    let (mut f, mut n) = (frac, 9);
    while f % 10 == 0 {
        f /= 10;
        n -= 1;
    }
    let mut digits = [b'0'; 9];
    for d in digits[..n].iter_mut().rev() {
        *d = b'0' + (f % 10) as u8;
        f /= 10;
    }
    out.extend_from_slice(&digits[..n]);
}

fn push_head(out: &mut Vec<u8>, seq: u64, sim_time_ns: i64) {
    push_u64(out, seq);
    push_time(out, sim_time_ns);
}

impl ImuSample {
    /// The row's values after `seq` and `time_s`, in file order.
    fn values(&self) -> [f64; 7] {
        let ([gx, gy, gz], [ax, ay, az]) = (self.gyro_rad_s, self.accel_m_s2);
        [gx, gy, gz, ax, ay, az, self.temperature_c]
    }
}

impl CsvRecord for ImuSample {
    const HEADER: &'static str = IMU_HEADER;
    const COLUMNS: &'static [&'static str] = &IMU_COLUMNS;
    fn sim_time_ns(&self) -> i64 {
        self.header.sim_time_ns
    }
    fn write_row(&self, out: &mut Vec<u8>) {
        push_head(out, self.header.seq, self.header.sim_time_ns);
        push_f64s(out, &self.values());
    }
    fn all_finite(&self) -> Option<bool> {
        Some(self.values().iter().all(|v| v.is_finite()))
    }
    fn from_cells(seq: u64, sim_time_ns: i64, v: &[f64]) -> Self {
        ImuSample {
            header: SampleHeader::new(seq, sim_time_ns),
            gyro_rad_s: [v[0], v[1], v[2]],
            accel_m_s2: [v[3], v[4], v[5]],
            temperature_c: v[6],
        }
    }
}

impl CsvRecord for StateRow {
    const HEADER: &'static str = STATE_HEADER;
    const COLUMNS: &'static [&'static str] = &STATE_COLUMNS;
    fn sim_time_ns(&self) -> i64 {
        self.sim_time_ns
    }
    fn write_row(&self, out: &mut Vec<u8>) {
        push_head(out, self.seq, self.sim_time_ns);
        push_f64s(out, &self.values());
    }
    fn all_finite(&self) -> Option<bool> {
        Some(self.values().iter().all(|v| v.is_finite()))
    }
    fn from_cells(seq: u64, sim_time_ns: i64, v: &[f64]) -> Self {
        StateRow {
            seq,
            sim_time_ns,
            lat_deg: v[0],
            lon_deg: v[1],
            alt_m: v[2],
            vel_ned_m_s: [v[3], v[4], v[5]],
            roll_deg: v[6],
            pitch_deg: v[7],
            yaw_deg: v[8],
        }
    }
}

/// Rows are formatted straight into one buffer of this size and handed to the inner writer
/// whenever it is nearly full: a live recording reaches its file in chunks of about 64 KiB, so a
/// consumer following the file (or a test waiting for rows) sees it grow.
const WRITE_CHUNK: usize = 1 << 16;
/// Rows are handed over once more than this is buffered (the longest row is far shorter than
/// the margin, so the buffer never grows).
const DRAIN_AT: usize = WRITE_CHUNK - 4096;
/// Capacity of the `BufWriter` of a file: below every chunk [`CsvWriter`] hands it.
const PASS_THROUGH: usize = 4096;

/// Writes records of one layout, header first. Dropping it without [`CsvWriter::finish`] still
/// writes the rows it holds (errors then go unreported).
#[derive(Debug)]
pub struct CsvWriter<W: Write> {
    /// `None` only after `finish` took it.
    out: Option<W>,
    path: String,
    /// Rows not yet handed to `out`, each ending in `\n`.
    buf: Vec<u8>,
}

impl CsvWriter<BufWriter<File>> {
    /// Creates (or truncates) `path` and writes the header of layout `T`.
    pub fn create<T: CsvRecord>(path: &Path) -> Result<Self, CsvError> {
        let name = path.display().to_string();
        let file = File::create(path).map_err(|source| CsvError::Io { path: name.clone(), source })?;
        // The rows reach the `BufWriter` in chunks larger than its buffer, which it hands to the
        // file without copying them (it only buffers writes smaller than its capacity).
        Self::new::<T>(BufWriter::with_capacity(PASS_THROUGH, file), name)
    }
}

/// Whether a formatted row holds a non-finite value. Finite numbers are digits, '.', 'e', '-', ',':
/// "NaN" and "inf" are the only letters. A branch-free fold, so it runs vectorised over the row.
fn has_non_finite_text(row: &[u8]) -> bool {
    row.iter().fold(false, |acc, &b| acc | (b == b'N') | (b == b'i'))
}

impl<W: Write> CsvWriter<W> {
    /// Wraps `out`; `name` appears in error messages.
    pub fn new<T: CsvRecord>(out: W, name: String) -> Result<Self, CsvError> {
        let mut buf = Vec::with_capacity(WRITE_CHUNK);
        buf.extend_from_slice(T::HEADER.as_bytes());
        buf.push(b'\n');
        Ok(Self { out: Some(out), path: name, buf })
    }

    fn io_err(&self, source: io::Error) -> CsvError {
        CsvError::Io { path: self.path.clone(), source }
    }

    /// Hands the buffered rows to the inner writer.
    fn drain(&mut self) -> Result<(), CsvError> {
        if let Some(out) = self.out.as_mut() {
            let r = out.write_all(&self.buf);
            self.buf.clear();
            r.map_err(|e| self.io_err(e))?;
        }
        Ok(())
    }

    /// Writes one row; a NaN or infinite value is an error naming the row and the column (the
    /// row is not written).
    pub fn write<T: CsvRecord>(&mut self, record: &T) -> Result<(), CsvError> {
        let start = self.buf.len();
        record.write_row(&mut self.buf);
        let non_finite = match record.all_finite() {
            Some(finite) => !finite,
            None => has_non_finite_text(&self.buf[start..]),
        };
        if non_finite {
            let text = String::from_utf8_lossy(&self.buf[start..]).into_owned();
            self.buf.truncate(start);
            let cells: Vec<&str> = text.split(',').collect();
            let k = cells.iter().position(|c| c.contains(['N', 'i'])).unwrap_or(0);
            return Err(CsvError::NonFinite {
                path: self.path.clone(),
                seq: cells[0].to_owned(),
                column: T::COLUMNS.get(k).copied().unwrap_or("?"),
                value: cells.get(k).map_or(String::new(), |c| (*c).to_owned()),
            });
        }
        self.buf.push(b'\n');
        if self.buf.len() > DRAIN_AT {
            self.drain()?;
        }
        Ok(())
    }

    /// Writes what is buffered, flushes and returns the inner writer.
    pub fn finish(mut self) -> Result<W, CsvError> {
        self.drain()?;
        let mut out = self.out.take().expect("the writer is only taken here");
        out.flush().map_err(|e| self.io_err(e))?;
        Ok(out)
    }
}

impl<W: Write> Drop for CsvWriter<W> {
    fn drop(&mut self) {
        if let Some(out) = self.out.as_mut() {
            let _ = out.write_all(&self.buf);
            let _ = out.flush();
        }
    }
}

/// The largest |time_s| a reader accepts, s: its time in ns must fit an i64 (292 years).
pub const MAX_TIME_S: f64 = 9.2e9;

/// Reads records of layout `T`, checking header, cells, time order and sequence order. An iterator of results;
/// it stops after the first error.
#[derive(Debug)]
pub struct CsvReader<R: Read, T: CsvRecord> {
    inner: csv::Reader<R>,
    path: String,
    record: csv::ByteRecord,
    values: Vec<f64>,
    last_time_ns: Option<i64>,
    last_seq: Option<u64>,
    rows: u64,
    /// Whether the header ended in CRLF (see [`CsvReader::last_line`]).
    crlf: bool,
    /// The file line of the last record read.
    line: u64,
    done: bool,
    _t: core::marker::PhantomData<T>,
}

impl<T: CsvRecord> CsvReader<File, T> {
    /// Opens `path` and checks its header.
    pub fn open(path: &Path) -> Result<Self, CsvError> {
        let name = path.display().to_string();
        let file = File::open(path).map_err(|source| CsvError::Io { path: name.clone(), source })?;
        Self::new(file, name)
    }
}

impl<R: Read, T: CsvRecord> CsvReader<R, T> {
    /// Wraps `input`; `name` appears in error messages (`name:line: column: ...`).
    pub fn new(input: R, name: String) -> Result<Self, CsvError> {
        let mut inner = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .buffer_capacity(READ_BUFFER)
            .from_reader(input);
        let mut record = csv::ByteRecord::new();
        let io_err =
            |e: csv::Error, path: &str| CsvError::Io { path: path.to_owned(), source: io::Error::other(e) };
        let got = inner.read_byte_record(&mut record).map_err(|e| io_err(e, &name))?;
        let found = if got { String::from_utf8_lossy(&join(&record)).into_owned() } else { String::new() };
        if !got || found != T::HEADER {
            return Err(CsvError::Header { path: name, expected: T::HEADER, found });
        }
        // After a header ending in `\n` the reader is on line 2; after `\r\n`, still on line 1
        // (the csv crate stops at the `\r` and consumes the `\n` with the next record).
        let crlf = inner.position().line() == 1 && !inner.is_done();
        Ok(Self {
            inner,
            path: name,
            record,
            values: Vec::with_capacity(T::COLUMNS.len()),
            last_time_ns: None,
            last_seq: None,
            rows: 0,
            crlf,
            line: 1,
            done: false,
            _t: core::marker::PhantomData,
        })
    }

    /// Number of data rows returned so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// The line of the file that the last row returned (or the row that failed) is on, counting
    /// the blank lines the reader skips, in files with `\n` or `\r\n` line ends. The csv crate's
    /// record position is the reader's position before the record (before the blank lines it skips,
    /// and in a CRLF file before the previous line's `\n`); its position after the record counts
    /// every `\n` consumed: the record's own with `\n` ends, not yet with `\r\n`. One case stays
    /// ambiguous: a last line without a line end right after blank lines is named one line early;
    /// and a file that mixes `\n` and `\r\n` ends is numbered as its header line ends.
    pub fn last_line(&self) -> u64 {
        self.line
    }

    /// The next row with its [`last_line`](Self::last_line).
    pub fn next_numbered(&mut self) -> Option<Result<(u64, T), CsvError>> {
        self.next().map(|row| row.map(|r| (self.line, r)))
    }

    /// The rows left, each with its [`last_line`](Self::last_line).
    pub fn numbered(mut self) -> impl Iterator<Item = Result<(u64, T), CsvError>> {
        std::iter::from_fn(move || self.next_numbered())
    }

    fn record_line(&self) -> u64 {
        let before = self.record.position().map_or(0, |p| p.line());
        let after = self.inner.position().line();
        if self.crlf { after } else { before.max(after.saturating_sub(1)) }
    }

    fn field_err(&self, line: u64, column: &'static str, message: String) -> CsvError {
        CsvError::Field { path: self.path.clone(), line, column, message }
    }

    fn next_record(&mut self) -> Result<Option<T>, CsvError> {
        let got = self
            .inner
            .read_byte_record(&mut self.record)
            .map_err(|e| CsvError::Io { path: self.path.clone(), source: io::Error::other(e) })?;
        if !got {
            return Ok(None);
        }
        let line = self.record_line();
        self.line = line;
        if self.record.len() != T::COLUMNS.len() {
            return Err(CsvError::Width {
                path: self.path.clone(),
                line,
                expected: T::COLUMNS.len(),
                found: self.record.len(),
            });
        }
        let seq = match plain_u64(&self.record[0]) {
            Some(seq) => seq,
            None => {
                let seq_text = String::from_utf8_lossy(&self.record[0]).into_owned();
                seq_text.trim().parse::<u64>().map_err(|_| {
                    self.field_err(
                        line,
                        "seq",
                        format!("expected a non-negative integer, found `{seq_text}`"),
                    )
                })?
            }
        };
        self.values.clear();
        for (i, column) in T::COLUMNS.iter().enumerate().skip(1) {
            let cell = &self.record[i];
            // The writer's form takes the exact fast parser; anything else (blanks, `+`, `.5`,
            // NaN, errors) the standard one, with its messages.
            let v = match fastnum::parse(cell) {
                Some((v, len)) if len == cell.len() => v,
                _ => {
                    let text = std::str::from_utf8(cell).map_err(|_| {
                        self.field_err(
                            line,
                            column,
                            "expected a number, found bytes that are not UTF-8".into(),
                        )
                    })?;
                    parse_finite(text).map_err(|m| self.field_err(line, column, m))?
                }
            };
            self.values.push(v);
        }
        // A repeated seq is named as such whatever its time: the likeliest cause is a row written
        // twice, which the time check would only call a time that does not increase.
        if self.last_seq == Some(seq) {
            return Err(self.field_err(
                line,
                "seq",
                format!(
                    "seq must increase from row to row: {seq} repeats the previous row's (a duplicated row?)"
                ),
            ));
        }
        let time_s = self.values[0];
        if time_s.abs() > MAX_TIME_S {
            return Err(self.field_err(
                line,
                "time_s",
                format!("expected a time within ±{MAX_TIME_S:e} s (an i64 of ns), found {time_s:e}"),
            ));
        }
        let ns = s_to_ns(time_s);
        if let Some(last) = self.last_time_ns
            && ns <= last
        {
            return Err(self.field_err(
                line,
                "time_s",
                format!("time must increase from row to row: {time_s} s follows {} s", ns_to_s(last)),
            ));
        }
        if let Some(last) = self.last_seq
            && seq < last
        {
            let message = if seq == 0 {
                format!(
                    "seq must increase from row to row: it restarts at 0 after {last} (two records joined?)"
                )
            } else {
                format!("seq must increase from row to row: {seq} follows {last}")
            };
            return Err(self.field_err(line, "seq", message));
        }
        if let Err((k, message)) = T::check_cells(ns, &self.values[1..]) {
            return Err(self.field_err(line, T::COLUMNS[k], message));
        }
        self.last_time_ns = Some(ns);
        self.last_seq = Some(seq);
        self.rows += 1;
        Ok(Some(T::from_cells(seq, ns, &self.values[1..])))
    }
}

impl<R: Read, T: CsvRecord> Iterator for CsvReader<R, T> {
    type Item = Result<T, CsvError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let r = self.next_record().transpose();
        if !matches!(r, Some(Ok(_))) {
            self.done = true;
        }
        r
    }
}

/// Bytes the CSV reader asks its input for at a time.
const READ_BUFFER: usize = 1 << 18;

/// A cell of 1 to 19 ASCII digits as its u64 (what `str::parse::<u64>` gives for it); `None`
/// for anything else, which the general path then reads.
fn plain_u64(cell: &[u8]) -> Option<u64> {
    if cell.is_empty() || cell.len() > 19 || !cell.iter().all(u8::is_ascii_digit) {
        return None;
    }
    Some(cell.iter().fold(0u64, |n, &d| n * 10 + u64::from(d - b'0')))
}

/// Parses a finite f64 with Rust's float syntax (surrounding blanks allowed).
pub fn parse_finite(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("expected a finite number, found `{text}`")),
        Err(_) => Err(format!("expected a number, found `{text}`")),
    }
}

fn join(record: &csv::ByteRecord) -> Vec<u8> {
    let mut out = Vec::new();
    for (i, f) in record.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        out.extend_from_slice(f);
    }
    out
}

/// Reads a whole file of layout `T`; an empty file (header only) is an error.
pub fn read_all<T: CsvRecord>(path: &Path) -> Result<Vec<T>, CsvError> {
    let rows = CsvReader::<File, T>::open(path)?.collect::<Result<Vec<T>, _>>()?;
    if rows.is_empty() {
        return Err(CsvError::Empty { path: path.display().to_string() });
    }
    Ok(rows)
}

/// Writes `records` to `path` with the header of layout `T`.
pub fn write_all<'a, T: CsvRecord + 'a>(
    path: &Path,
    records: impl IntoIterator<Item = &'a T>,
) -> Result<(), CsvError> {
    let mut w = CsvWriter::create::<T>(path)?;
    for r in records {
        w.write(r)?;
    }
    w.finish().map(drop)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read_str<T: CsvRecord>(text: &str) -> Result<Vec<T>, CsvError> {
        CsvReader::<_, T>::new(text.as_bytes(), "t.csv".into())?.collect()
    }

    /// SplitMix64: a fixed-seed stream of 64-bit patterns for the formatter checks.
    struct SplitMix(u64);
    impl SplitMix {
        fn next(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^ (z >> 31)
        }
    }

    /// Checks `push_float` against `ryu::Buffer::format` on `v`; returns the number of values checked.
    fn same_as_ryu(v: f64, out: &mut Vec<u8>, ryu_buf: &mut ryu::Buffer) -> u64 {
        out.clear();
        push_float(out, v);
        let want = ryu_buf.format(v);
        assert_eq!(std::str::from_utf8(out).unwrap(), want, "bits {:#018x}", v.to_bits());
        1
    }

    /// A row's values formatted together (`push_f64s`, one buffer per value, all formatted
    /// before any is copied) are the bytes of the values formatted one at a time (`push_f64`),
    /// on every text length the formatter writes and on the exponent forms whose `+` is
    /// dropped. (The two-piece copy that both use is held to ryu's text by the tests below.)
    #[test]
    fn values_formatted_together_are_the_bytes_of_each_formatted_alone() {
        let mut rng = SplitMix(7);
        let (mut together, mut alone) = (Vec::new(), Vec::new());
        let mut lengths = [0u64; 33];
        let fixed =
            [0.0, -0.0, 1.5, 25.0, -9.81, 1e-7, 1e16, -1e16, 1.25e100, 5e-324, f64::MAX, -f64::MIN_POSITIVE];
        for round in 0..(1 << 18) {
            let values: [f64; 9] = core::array::from_fn(|i| match (round, i) {
                (0, i) => fixed[i],
                (1, i) => fixed[fixed.len() - 1 - i],
                (_, i) if i % 4 == 0 => f64::from_bits(rng.next()),
                (_, i) if i % 4 == 1 => {
                    let b = rng.next();
                    let exp = 1023 - 40 + (b >> 52) % 64;
                    f64::from_bits((b & 0x800f_ffff_ffff_ffff) | (exp << 52))
                }
                (_, i) if i % 4 == 2 => (rng.next() % 100_000) as f64 / 8.0,
                _ => (rng.next() % 100_000_000_000) as f64 / 1000.0,
            });
            together.clear();
            alone.clear();
            push_f64s(&mut together, &values);
            for v in values {
                let start = alone.len();
                push_f64(&mut alone, v);
                lengths[alone.len() - start - 1] += 1;
            }
            assert_eq!(together, alone, "values {values:?}");
        }
        // Every length from 3 ("0.0") to 24 characters came up (the cases of the two-piece copy).
        assert!(lengths[3..=24].iter().all(|&n| n > 0), "lengths seen: {lengths:?}");
    }

    #[test]
    fn float_text_is_ryus_on_millions_of_values() {
        let mut out = Vec::new();
        let mut r = ryu::Buffer::new();
        let mut rng = SplitMix(2026);
        let mut n = 0;
        // Every bit pattern class: uniform random bits (all exponents, NaN payloads, ±inf).
        for _ in 0..(1 << 24) {
            n += same_as_ryu(f64::from_bits(rng.next()), &mut out, &mut r);
        }
        // Subnormals, both signs.
        for _ in 0..(1 << 20) {
            let b = rng.next();
            n += same_as_ryu(f64::from_bits(b & 0x800f_ffff_ffff_ffff), &mut out, &mut r);
        }
        // Values like the recorded files hold: |v| from 1e-12 to 1e7 with full random mantissas
        // (rates, specific forces, degrees, metres, errors), both signs.
        for _ in 0..(1 << 22) {
            let b = rng.next();
            let exp = 1023 - 40 + (b >> 52) % 64; // 2^-40 .. 2^23
            n += same_as_ryu(f64::from_bits((b & 0x800f_ffff_ffff_ffff) | (exp << 52)), &mut out, &mut r);
        }
        // Times on a 100 Hz / 1 kHz grid and the integers around the layout's limits.
        for k in 0..2_000_000_i64 {
            n += same_as_ryu(ns_to_s(k * 10_000_000), &mut out, &mut r);
            n += same_as_ryu(ns_to_s(k * 1_000_000 + 7), &mut out, &mut r);
            n += same_as_ryu(k as f64, &mut out, &mut r);
            n += same_as_ryu(-(k as f64) * 0.5, &mut out, &mut r);
        }
        for k in 0..1_000_000_u64 {
            n += same_as_ryu((1u64 << 53) as f64 - k as f64, &mut out, &mut r);
            n += same_as_ryu(1e16 + (k as f64) * 2.0 - 1e6, &mut out, &mut r);
            n += same_as_ryu(1e15 + k as f64 - 5e5, &mut out, &mut r);
        }
        // Powers of ten (where the layout switches between plain and exponent form), their
        // neighbours, and the extremes.
        for e in -330..=310 {
            let p: f64 = format!("1e{e}").parse().unwrap();
            for v in [p, p.next_up(), p.next_down(), 2.5 * p, 9.999999999999999 * p, 0.99999 * p] {
                n += same_as_ryu(v, &mut out, &mut r);
                n += same_as_ryu(-v, &mut out, &mut r);
            }
        }
        for v in [
            0.0,
            -0.0,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            f64::EPSILON,
            f64::from_bits(1),
            f64::from_bits(0x000f_ffff_ffff_ffff),
            f64::NAN,
            -f64::NAN,
            f64::from_bits(0x7ff0_0000_0000_0001),
            f64::from_bits(0xfff8_0000_dead_beef),
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.1 + 0.2,
            1.0 / 3.0,
            25.0,
            -9.80665,
            123456789012345680.0,
            1e-5,
            0.0001,
            0.00001234,
        ] {
            n += same_as_ryu(v, &mut out, &mut r);
        }
        assert!(n > 29_000_000, "{n}");
    }

    #[test]
    fn time_text_is_ryus_of_the_time_in_seconds() {
        let mut out = Vec::new();
        let mut r = ryu::Buffer::new();
        let mut check = |ns: i64| {
            out.clear();
            push_time(&mut out, ns);
            let want = format!(",{}", r.format(ns_to_s(ns)));
            assert_eq!(std::str::from_utf8(&out).unwrap(), want, "ns {ns}");
        };
        let mut rng = SplitMix(16);
        // Every grid the chains run on, far out, and random times of every magnitude (both
        // sides of the integer path's limits, 1 ms and 10^15 ns, and negative times).
        for k in 0..3_000_000_i64 {
            check(k * 10_000_000);
            check(k * 1_000_000);
            check(k * 2_500_000 + 1_000_000_000_000);
            check(k * 10_000_000 + 999_000_000_000_000 - 15_000_000_000);
        }
        for _ in 0..3_000_000 {
            let b = rng.next();
            check((b >> (b % 64)) as i64);
            check(-((b >> 20) as i64));
        }
        for ns in
            [0, 1, 9_999, 10_000, 999_999, 1_000_000, 1_000_001, 999_999_999_999_999, i64::MAX, i64::MIN]
        {
            for d in -3..=3 {
                check(ns.saturating_add(d));
            }
        }
    }

    #[test]
    fn writer_rows_hold_the_same_text_as_before() {
        // A row as the writer laid it out with ryu and `u64::to_string` (the text of every
        // recorded file): seq, then ryu's form of each float.
        let mut rng = SplitMix(7);
        let mut w = CsvWriter::new::<ImuSample>(Vec::new(), "mem".into()).unwrap();
        let mut want = format!("{IMU_HEADER}\n");
        let mut r = ryu::Buffer::new();
        for k in 0..50_000_u64 {
            let seq = k * 977 + (rng.next() >> 40);
            let t_ns = (seq as i64) * 10_000_000;
            let mut v = [0.0; 7];
            for x in &mut v {
                let b = rng.next();
                *x = f64::from_bits((b & 0x800f_ffff_ffff_ffff) | ((1023 - 30 + (b >> 52) % 40) << 52));
            }
            let s = ImuSample {
                header: SampleHeader::new(seq, t_ns),
                gyro_rad_s: [v[0], v[1], v[2]],
                accel_m_s2: [v[3], v[4], v[5]],
                temperature_c: v[6],
            };
            w.write(&s).unwrap();
            want.push_str(&seq.to_string());
            for x in std::iter::once(ns_to_s(t_ns)).chain(v) {
                want.push(',');
                want.push_str(r.format(x));
            }
            want.push('\n');
        }
        let got = w.finish().unwrap();
        assert_eq!(String::from_utf8(got).unwrap(), want);
    }

    #[test]
    fn writer_refuses_a_non_finite_row_and_keeps_the_others() {
        let mut w = CsvWriter::new::<ImuSample>(Vec::new(), "mem.csv".into()).unwrap();
        let ok = ImuSample { header: SampleHeader::new(0, 10_000_000), ..Default::default() };
        w.write(&ok).unwrap();
        let mut bad = ImuSample { header: SampleHeader::new(1, 20_000_000), ..Default::default() };
        bad.accel_m_s2[1] = f64::NEG_INFINITY;
        let err = w.write(&bad).unwrap_err().to_string();
        assert_eq!(
            err,
            "mem.csv: row seq 1: accel_y_m_s2 is -inf, not a finite number (the row was not written)"
        );
        bad.accel_m_s2[1] = f64::NAN;
        assert!(w.write(&bad).unwrap_err().to_string().contains("accel_y_m_s2 is NaN"));
        let two = ImuSample { header: SampleHeader::new(2, 30_000_000), ..Default::default() };
        w.write(&two).unwrap();
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        assert_eq!(
            text,
            format!("{IMU_HEADER}\n0,0.01,0.0,0.0,0.0,0.0,0.0,0.0,0.0\n2,0.03,0.0,0.0,0.0,0.0,0.0,0.0,0.0\n")
        );
    }

    /// Checks that layout `T`, which tells its finiteness from its values (`all_finite`),
    /// refuses a row for a NaN or an infinity in any value column, naming the column as the scan
    /// of the text does, and writes nothing of it; and that it calls the largest values finite.
    pub(crate) fn every_value_column_is_checked_for_finite_values<T: CsvRecord>() {
        let n = T::COLUMNS.len() - 2; // after seq and time_s
        assert_eq!(T::from_cells(0, 0, &vec![f64::MAX; n]).all_finite(), Some(true));
        assert_eq!(T::from_cells(0, 0, &vec![-f64::MAX; n]).all_finite(), Some(true));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for k in 0..n {
                let mut v = vec![0.5; n];
                v[k] = bad;
                let row = T::from_cells(3, 40_000_000, &v);
                assert_eq!(row.all_finite(), Some(false));
                let mut w = CsvWriter::new::<T>(Vec::new(), "mem.csv".into()).unwrap();
                let err = w.write(&row).unwrap_err().to_string();
                assert!(err.contains(&format!("seq 3: {} is {bad}", T::COLUMNS[k + 2])), "{err}");
                let text = String::from_utf8(w.finish().unwrap()).unwrap();
                assert_eq!(text, format!("{}\n", T::HEADER), "the refused row was written");
            }
        }
    }

    #[test]
    fn every_value_column_of_the_imu_and_state_rows_is_checked_for_finite_values() {
        every_value_column_is_checked_for_finite_values::<ImuSample>();
        every_value_column_is_checked_for_finite_values::<StateRow>();
    }

    #[test]
    fn a_dropped_writer_still_writes_its_rows() {
        let dir = std::env::temp_dir().join(format!("strapsim-csv-drop-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("imu.csv");
        {
            let mut w = CsvWriter::create::<ImuSample>(&path).unwrap();
            for k in 0..20_000 {
                let s = ImuSample {
                    header: SampleHeader::new(k, (k as i64 + 1) * 10_000_000),
                    ..Default::default()
                };
                w.write(&s).unwrap();
            }
        }
        let rows = read_all::<ImuSample>(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(rows.len(), 20_000);
        assert_eq!(rows[19_999].header.seq, 19_999);
    }

    #[test]
    fn imu_rows_round_trip_bit_exactly() {
        let s = ImuSample {
            header: SampleHeader::new(3, 30_000_000),
            gyro_rad_s: [1e-7, -0.0, 4.4e-115],
            accel_m_s2: [0.1 + 0.2, -9.80665, 1.0 / 3.0],
            temperature_c: 25.0,
        };
        let mut w = CsvWriter::new::<ImuSample>(Vec::new(), "mem".into()).unwrap();
        w.write(&s).unwrap();
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        assert!(text.starts_with(IMU_HEADER));
        let back: Vec<ImuSample> = read_str(&text).unwrap();
        assert_eq!(back.len(), 1);
        for (a, b) in
            back[0].gyro_rad_s.iter().chain(&back[0].accel_m_s2).zip(s.gyro_rad_s.iter().chain(&s.accel_m_s2))
        {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert_eq!(back[0].header.sim_time_ns, 30_000_000);
        assert_eq!(back[0].header.seq, 3);
    }

    #[test]
    fn reader_gives_the_written_bits_of_random_rows() {
        let mut rng = SplitMix(11);
        let mut w = CsvWriter::new::<StateRow>(Vec::new(), "mem".into()).unwrap();
        let mut rows = Vec::new();
        for k in 0..100_000_u64 {
            let mut v = [0.0; 9];
            for x in &mut v {
                let b = rng.next();
                // All magnitudes the layouts meet, and zeros, both signs.
                *x = if b.is_multiple_of(17) {
                    0.0
                } else {
                    f64::from_bits((b & 0x800f_ffff_ffff_ffff) | ((1023 - 60 + (b >> 52) % 90) << 52))
                };
            }
            let r = StateRow {
                seq: k * 4 + (rng.next() >> 62),
                sim_time_ns: (k as i64 + 1) * 10_000_000,
                lat_deg: v[0],
                lon_deg: v[1],
                alt_m: v[2],
                vel_ned_m_s: [v[3], v[4], v[5]],
                roll_deg: v[6],
                pitch_deg: v[7],
                yaw_deg: v[8],
            };
            w.write(&r).unwrap();
            rows.push(r);
        }
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        let back: Vec<StateRow> = read_str(&text).unwrap();
        assert_eq!(back.len(), rows.len());
        for (a, b) in back.iter().zip(&rows) {
            assert_eq!((a.seq, a.sim_time_ns), (b.seq, b.sim_time_ns));
            let bits = |r: &StateRow| {
                [r.lat_deg, r.lon_deg, r.alt_m, r.vel_ned_m_s[0], r.vel_ned_m_s[1], r.vel_ned_m_s[2]]
                    .into_iter()
                    .chain([r.roll_deg, r.pitch_deg, r.yaw_deg])
                    .map(f64::to_bits)
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(a), bits(b), "seq {}", b.seq);
        }
    }

    #[test]
    fn reader_accepts_blanks_and_a_plus_sign_in_seq() {
        let text = format!(
            "{IMU_HEADER}\n 7,0.01,0,0,0,0,0,0,25\n+8 ,0.02,0,0,0,0,0,0,25\n9,0.03, 1.5 ,0,0,0,0,0,25\n"
        );
        let rows: Vec<ImuSample> = read_str(&text).unwrap();
        assert_eq!(rows.iter().map(|r| r.header.seq).collect::<Vec<_>>(), [7, 8, 9]);
        assert_eq!(rows[2].gyro_rad_s[0], 1.5);
        let text = format!("{IMU_HEADER}\n12345678901234567890123,0.01,0,0,0,0,0,0,25\n");
        let err = read_str::<ImuSample>(&text).unwrap_err().to_string();
        assert_eq!(err, "t.csv:2: seq: expected a non-negative integer, found `12345678901234567890123`");
    }

    #[test]
    fn reader_accepts_any_rust_float_syntax() {
        let text = format!("{IMU_HEADER}\n0,0.01,-0.000000000,4.4e-115,1E3,+2.5,.5,5.,25\n");
        let rows: Vec<ImuSample> = read_str(&text).unwrap();
        assert_eq!(rows[0].gyro_rad_s, [-0.0, 4.4e-115, 1000.0]);
        assert_eq!(rows[0].accel_m_s2, [2.5, 0.5, 5.0]);
    }

    #[test]
    fn reader_rejects_a_wrong_header() {
        let err = read_str::<ImuSample>("seq,time,gx\n").unwrap_err().to_string();
        assert!(err.starts_with("t.csv:1: header: expected `seq,time_s,gyro_x_rad_s"), "{err}");
    }

    #[test]
    fn reader_names_line_and_column_of_a_bad_cell() {
        let text = format!("{IMU_HEADER}\n0,0.01,0,0,0,0,0,0,25\n1,0.02,0,abc,0,0,0,0,25\n");
        let err = read_str::<ImuSample>(&text).unwrap_err().to_string();
        assert_eq!(err, "t.csv:3: gyro_y_rad_s: expected a number, found `abc`");
    }

    #[test]
    fn reader_names_the_file_line_with_crlf_ends_blank_lines_and_no_last_line_end() {
        let ok = "0,0.01,0,0,0,0,0,0,25";
        let bad = "1,0.02,0,abc,0,0,0,0,25";
        let want = |line: u64| format!("t.csv:{line}: gyro_y_rad_s: expected a number, found `abc`");
        let cases = [
            (format!("{IMU_HEADER}\r\n{ok}\r\n{bad}\r\n"), 3),
            (format!("{IMU_HEADER}\r\n{ok}\r\n{bad}"), 3),
            (format!("{IMU_HEADER}\r\n{ok}\r\n\r\n\r\n{bad}\r\n"), 5),
            (format!("{IMU_HEADER}\n{ok}\n\n\n{bad}\n"), 5),
            (format!("{IMU_HEADER}\n\n{ok}\n{bad}\n2,0.03,0,0,0,0,0,0,25\n"), 4),
            (format!("{IMU_HEADER}\n{ok}\n{bad}"), 3),
            (format!("{IMU_HEADER}\r\n{ok}\r\n\r\n{bad}"), 4),
        ];
        for (text, line) in cases {
            let err = read_str::<ImuSample>(&text).unwrap_err().to_string();
            assert_eq!(err, want(line), "{text:?}");
        }
        // And the line of every row read, for the commands that name it in their own errors.
        let text = format!("{IMU_HEADER}\r\n{ok}\r\n\r\n1,0.02,0,0,0,0,0,0,25\r\n");
        let mut r = CsvReader::<_, ImuSample>::new(text.as_bytes(), "t.csv".into()).unwrap();
        let lines: Vec<u64> =
            std::iter::from_fn(|| r.next().map(|row| row.map(|_| r.last_line()).unwrap())).collect();
        assert_eq!(lines, [2, 4]);
    }

    #[test]
    fn reader_rejects_nan_and_infinity() {
        for bad in ["NaN", "inf", "-infinity"] {
            let text = format!("{IMU_HEADER}\n0,0.01,0,0,{bad},0,0,0,25\n");
            let err = read_str::<ImuSample>(&text).unwrap_err().to_string();
            assert!(err.contains("gyro_z_rad_s: expected a finite number"), "{err}");
        }
    }

    #[test]
    fn reader_rejects_time_that_does_not_increase() {
        let text = format!("{STATE_HEADER}\n0,1,0,0,0,0,0,0,0,0,0\n1,1,0,0,0,0,0,0,0,0,0\n");
        let err = read_str::<StateRow>(&text).unwrap_err().to_string();
        assert!(err.starts_with("t.csv:3: time_s: time must increase"), "{err}");
    }

    #[test]
    fn reader_rejects_a_seq_that_repeats_goes_back_or_restarts() {
        let row = |seq: u64, t: f64| format!("{seq},{t},0,0,0,0,0,0,0,0,0\n");
        let cases = [
            (
                [row(0, 0.0), row(1, 0.1), row(1, 0.2)],
                "t.csv:4: seq: seq must increase from row to row: 1 repeats the previous row's (a duplicated row?)",
            ),
            (
                // A row written twice: its seq is named, not only its time.
                [row(0, 0.0), row(1, 0.1), row(1, 0.1)],
                "t.csv:4: seq: seq must increase from row to row: 1 repeats the previous row's (a duplicated row?)",
            ),
            (
                [row(5, 0.0), row(9, 0.1), row(7, 0.2)],
                "t.csv:4: seq: seq must increase from row to row: 7 follows 9",
            ),
            (
                [row(0, 0.0), row(1, 0.1), row(0, 0.2)],
                "t.csv:4: seq: seq must increase from row to row: it restarts at 0 after 1 (two records joined?)",
            ),
            (
                [row(0, 0.0), row(0, 0.1), row(1, 0.2)],
                "t.csv:3: seq: seq must increase from row to row: 0 repeats the previous row's (a duplicated row?)",
            ),
        ];
        for (rows, want) in cases {
            let text = format!("{STATE_HEADER}\n{}", rows.concat());
            assert_eq!(read_str::<StateRow>(&text).unwrap_err().to_string(), want, "{text}");
        }
        // Gaps are allowed (a tap that lost samples).
        let text = format!("{STATE_HEADER}\n{}{}{}", row(0, 0.0), row(1, 0.1), row(1000, 0.2));
        assert_eq!(read_str::<StateRow>(&text).unwrap().len(), 3);
    }

    #[test]
    fn reader_rejects_a_time_no_nanosecond_count_can_hold() {
        let text = format!("{IMU_HEADER}\n0,1e300,0,0,0,0,0,0,25\n");
        let err = read_str::<ImuSample>(&text).unwrap_err().to_string();
        assert_eq!(err, "t.csv:2: time_s: expected a time within ±9.2e9 s (an i64 of ns), found 1e300");
        let text = format!("{IMU_HEADER}\n0,-9.2e9,0,0,0,0,0,0,25\n1,9.2e9,0,0,0,0,0,0,25\n");
        assert_eq!(read_str::<ImuSample>(&text).unwrap().len(), 2);
    }

    #[test]
    fn reader_rejects_short_rows_and_bad_sequence_numbers() {
        let text = format!("{STATE_HEADER}\n0,1,0,0\n");
        let err = read_str::<StateRow>(&text).unwrap_err().to_string();
        assert_eq!(err, "t.csv:2: expected 11 columns, found 4");
        let text = format!("{STATE_HEADER}\n-1,1,0,0,0,0,0,0,0,0,0\n");
        let err = read_str::<StateRow>(&text).unwrap_err().to_string();
        assert_eq!(err, "t.csv:2: seq: expected a non-negative integer, found `-1`");
    }
}
