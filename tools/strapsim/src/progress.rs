//! Progress bars on stderr for long work: offline runs and tools (samples or bytes), live
//! as-fast-as-possible runs (simulation seconds recorded), Monte Carlo (runs).
//!
//! A bar is drawn only when stderr is a terminal and `--quiet` was not given: piped or
//! redirected stderr (CI logs, files) never sees one, and stdout and the output files never
//! do. It redraws at most [`REDRAW_HZ`] times a second and is cleared when done, so what the
//! command prints afterwards is unchanged. Updating a bar is an atomic store and a clock read;
//! callers update it every few hundred samples, not per sample.

use std::fs::File;
use std::io::IsTerminal;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};
use strapsim_protocol::csv::{CsvError, CsvReader, CsvRecord};

/// The most redraws a second.
pub const REDRAW_HZ: u8 = 10;

static QUIET: AtomicBool = AtomicBool::new(false);

/// `--quiet`: no progress bars for the rest of the process.
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, Ordering::Relaxed);
}

/// Whether bars are drawn: stderr is a terminal and `--quiet` was not given.
pub fn enabled() -> bool {
    !QUIET.load(Ordering::Relaxed) && std::io::stderr().is_terminal()
}

/// What a bar counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// Samples of the first source (IMU samples).
    Samples,
    /// Bytes of an input file.
    Bytes,
    /// Simulation time, in ms (shown in s, with the speed against real time: `x1500`).
    SimMs,
    /// Monte Carlo runs.
    Runs,
}

/// A progress bar, or nothing (see the module docs).
#[derive(Debug)]
pub struct Progress {
    bar: Option<ProgressBar>,
}

impl Progress {
    /// A bar named `label` that ends at `total` `unit`s; hidden unless [`enabled`].
    pub fn new(label: &str, total: u64, unit: Unit) -> Progress {
        if !enabled() {
            return Progress { bar: None };
        }
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr_with_hz(REDRAW_HZ));
        let template = match unit {
            Unit::Samples => "{prefix} [{bar:24}] {human_pos}/{human_len} samples, {rate}/s, ETA {eta}",
            Unit::Bytes => "{prefix} [{bar:24}] {bytes}/{total_bytes}, {bytes_per_sec}, ETA {eta}",
            Unit::SimMs => "{prefix} [{bar:24}] {sim}, {speed}, ETA {eta}",
            Unit::Runs => "{prefix} [{bar:24}] {pos}/{len} runs, {rate}/s, ETA {eta}",
        };
        let style = ProgressStyle::with_template(template)
            .expect("the templates are valid")
            .progress_chars("=> ")
            .with_key("rate", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{}", rate(s.pos(), s.elapsed()));
            })
            .with_key("sim", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(
                    w,
                    "{:.1}/{:.1} s simulated",
                    s.pos() as f64 / 1e3,
                    s.len().unwrap_or(0) as f64 / 1e3
                );
            })
            .with_key("speed", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "x{}", rate(s.pos() / 1000, s.elapsed()));
            });
        bar.set_style(style);
        bar.set_prefix(label.to_owned());
        // Drawn at once (a short run shows it too), and redrawn while it waits for updates.
        bar.tick();
        bar.enable_steady_tick(Duration::from_millis(1000 / u64::from(REDRAW_HZ)));
        Progress { bar: Some(bar) }
    }

    /// Sets the position, in the bar's unit.
    pub fn set(&self, position: u64) {
        if let Some(b) = &self.bar {
            b.set_position(position);
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}

/// `n` per `elapsed` as a short figure: `0.52`, `17.6`, `950`, `41.3k`, `2.10M`.
fn rate(n: u64, elapsed: Duration) -> String {
    let secs = elapsed.as_secs_f64();
    let r = if secs > 0.0 { n as f64 / secs } else { 0.0 };
    match r {
        r if r < 10.0 => format!("{r:.2}"),
        r if r < 100.0 => format!("{r:.1}"),
        r if r < 1e4 => format!("{r:.0}"),
        r if r < 1e7 => format!("{:.1}k", r / 1e3),
        r => format!("{:.2}M", r / 1e6),
    }
}

/// A reader that counts the bytes read through it into a bar of [`Unit::Bytes`].
#[derive(Debug)]
pub struct CountingReader<R> {
    inner: R,
    bar: Progress,
    read: u64,
    shown: u64,
}

impl CountingReader<File> {
    /// Opens `path` with a bar named `label` over its length.
    pub fn open(path: &Path, label: &str) -> std::io::Result<Self> {
        let file = File::open(path)?;
        let len = file.metadata().map_or(0, |m| m.len());
        Ok(CountingReader { inner: file, bar: Progress::new(label, len, Unit::Bytes), read: 0, shown: 0 })
    }
}

impl<R: std::io::Read> std::io::Read for CountingReader<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.read += n as u64;
        // The CSV reader reads 8 KiB or more at a time; update every 256 KiB at most.
        if self.read - self.shown >= 1 << 18 || n == 0 {
            self.bar.set(self.read);
            self.shown = self.read;
        }
        Ok(n)
    }
}

/// Opens the CSV `path` of layout `T` with a bar over its bytes (the reader's errors as
/// [`CsvReader::open`]'s).
pub fn open_csv<T: CsvRecord>(
    path: &Path,
    label: &str,
) -> Result<CsvReader<CountingReader<File>, T>, CsvError> {
    let name = path.display().to_string();
    let file =
        CountingReader::open(path, label).map_err(|source| CsvError::Io { path: name.clone(), source })?;
    CsvReader::new(file, name)
}

/// [`strapsim_protocol::csv::read_all`] with a bar over the file's bytes.
pub fn read_all<T: CsvRecord>(path: &Path, label: &str) -> Result<Vec<T>, CsvError> {
    let rows = open_csv::<T>(path, label)?.collect::<Result<Vec<T>, _>>()?;
    if rows.is_empty() {
        return Err(CsvError::Empty { path: path.display().to_string() });
    }
    Ok(rows)
}

/// The simulation time of the last complete sample of a recording that is being written (a
/// CSV's last full line, a raw file's last whole record), ns; `None` before the first one.
/// Reads only the file's tail.
pub fn last_recorded_time_ns(
    path: &Path,
    format: strapsim_record::Format,
    record_size: usize,
) -> Option<i64> {
    use std::io::{Read, Seek, SeekFrom};
    let mut f = File::open(path).ok()?;
    let len = f.metadata().ok()?.len();
    match format {
        strapsim_record::Format::Csv => {
            let from = len.saturating_sub(4096);
            f.seek(SeekFrom::Start(from)).ok()?;
            let mut tail = Vec::with_capacity((len - from) as usize);
            f.read_to_end(&mut tail).ok()?;
            // The last line ending in a newline (a partly written one is left out).
            let end = tail.iter().rposition(|&b| b == b'\n')?;
            let start = tail[..end].iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
            let line = std::str::from_utf8(&tail[start..end]).ok()?;
            let time_s: f64 = line.split(',').nth(1)?.trim().parse().ok()?;
            Some((time_s * 1e9).round() as i64)
        }
        strapsim_record::Format::Raw => {
            let head = strapsim_protocol::raw::HEADER_LEN as u64;
            let size = record_size as u64;
            let records = len.checked_sub(head)? / size;
            let last = head + records.checked_sub(1)? * size;
            // A record starts with its SampleHeader: seq (u64), then sim_time_ns (i64).
            f.seek(SeekFrom::Start(last + 8)).ok()?;
            let mut t = [0u8; 8];
            f.read_exact(&mut t).ok()?;
            Some(i64::from_le_bytes(t))
        }
    }
}
