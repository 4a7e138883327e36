//! Progress bars on stderr for long work: offline runs and tools (samples or bytes), live
//! as-fast-as-possible runs (simulation seconds recorded), Monte Carlo (runs).
//!
//! A bar is drawn only when stderr is a terminal and `--quiet` was not given: piped or
//! redirected stderr (CI logs, files) never sees one, and stdout and the output files never
//! do. It redraws at most [`REDRAW_HZ`] times a second and is cleared when done, so what the
//! command prints afterwards is unchanged. Updating a bar is an atomic store and a clock read;
//! callers update it every few hundred samples, not per sample.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};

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
    /// Simulation time, in ms (shown in s, with the speed against real time).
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
            Unit::Samples => "{prefix} [{bar:30}] {human_pos}/{human_len} samples, {per_sec}, ETA {eta}",
            Unit::Bytes => "{prefix} [{bar:30}] {bytes}/{total_bytes}, {bytes_per_sec}, ETA {eta}",
            Unit::SimMs => "{prefix} [{bar:30}] {sim} simulated, {speed}, ETA {eta}",
            Unit::Runs => "{prefix} [{bar:30}] {pos}/{len} runs, {per_sec}, ETA {eta}",
        };
        let style = ProgressStyle::with_template(template)
            .expect("the templates are valid")
            .progress_chars("=> ")
            .with_key("sim", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{:.1}/{:.1} s", s.pos() as f64 / 1e3, s.len().unwrap_or(0) as f64 / 1e3);
            })
            .with_key("speed", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                let wall = s.elapsed().as_secs_f64();
                let x = if wall > 0.0 { s.pos() as f64 / 1e3 / wall } else { 0.0 };
                let _ = write!(w, "x{x:.1} real time");
            });
        bar.set_style(style);
        bar.set_prefix(label.to_owned());
        // A bar that waits for its first update still shows it is alive.
        bar.enable_steady_tick(Duration::from_millis(1000 / u64::from(REDRAW_HZ)));
        Progress { bar: Some(bar) }
    }

    /// Whether a bar is drawn.
    pub fn is_shown(&self) -> bool {
        self.bar.is_some()
    }

    /// Sets the position, in the bar's unit.
    pub fn set(&self, position: u64) {
        if let Some(b) = &self.bar {
            b.set_position(position);
        }
    }

    /// Advances by `n` units.
    pub fn inc(&self, n: u64) {
        if let Some(b) = &self.bar {
            b.inc(n);
        }
    }

    /// Sets the end, in the bar's unit.
    pub fn set_total(&self, total: u64) {
        if let Some(b) = &self.bar {
            b.set_length(total);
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

/// A reader that counts the bytes read through it into a bar of [`Unit::Bytes`].
#[derive(Debug)]
pub struct CountingReader<R> {
    inner: R,
    bar: Progress,
    read: u64,
    shown: u64,
}

impl CountingReader<std::fs::File> {
    /// Opens `path` with a bar named `label` over its length.
    pub fn open(path: &std::path::Path, label: &str) -> std::io::Result<Self> {
        let file = std::fs::File::open(path)?;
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
