//! The JSON documents strapsim writes, as serde structs named by their schema, and the text
//! tables that go with them.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use strapsim_analysis::latency::{Pacing as PacingStats, Summary};
use strapsim_analysis::metrics::{Comparison, ErrorStats};

/// `strapsim.compare/1`: the error metrics of a nav file against a truth file (`strapsim
/// compare --json`, and `ins_errors` of a run summary). Fields in alphabetical order, the order
/// of the documented layout.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CompareReport {
    pub first_time_s: f64,
    pub last_time_s: f64,
    /// Per quantity (`lat_deg`, `horizontal_m`, ...), sorted by name.
    pub metrics: std::collections::BTreeMap<String, MetricReport>,
    pub nav: String,
    pub rows_matched: u64,
    pub rows_nav: u64,
    pub rows_truth: u64,
    pub schema: String,
    pub truth: String,
}

/// The statistics of one quantity's error (estimate − truth), alphabetical.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct MetricReport {
    #[serde(rename = "final")]
    pub final_error: f64,
    pub max_abs: f64,
    pub max_abs_time_s: f64,
    pub mean: f64,
    pub mse: f64,
    pub rmse: f64,
    pub std: f64,
}

impl From<&ErrorStats> for MetricReport {
    fn from(s: &ErrorStats) -> Self {
        MetricReport {
            final_error: s.final_error,
            max_abs: s.max_abs,
            max_abs_time_s: s.max_abs_time_s,
            mean: s.mean,
            mse: s.mse,
            rmse: s.rmse,
            std: s.std,
        }
    }
}

impl CompareReport {
    pub const SCHEMA: &str = "strapsim.compare/1";

    pub fn new(c: &Comparison, nav: &Path, truth: &Path) -> Self {
        CompareReport {
            first_time_s: c.first_time_s,
            last_time_s: c.last_time_s,
            metrics: c.metrics.iter().map(|(q, s)| (q.clone(), MetricReport::from(s))).collect(),
            nav: nav.display().to_string(),
            rows_matched: c.rows_matched,
            rows_nav: c.rows_estimate,
            rows_truth: c.rows_truth,
            schema: Self::SCHEMA.into(),
            truth: truth.display().to_string(),
        }
    }
}

/// The metric table as text.
pub fn comparison_text(c: &Comparison, nav: &str, truth: &str) -> String {
    let mut out = format!(
        "{nav} vs {truth}: {} rows matched, t = {} .. {} s\n{:<14} {:>12} {:>12} {:>12} {:>12} {:>12}\n",
        c.rows_matched, c.first_time_s, c.last_time_s, "error", "rmse", "std", "max_abs", "at_s", "final"
    );
    for (q, s) in &c.metrics {
        out += &format!(
            "{q:<14} {:>12.4e} {:>12.4e} {:>12.4e} {:>12.2} {:>12.4e}\n",
            s.rmse, s.std, s.max_abs, s.max_abs_time_s, s.final_error
        );
    }
    out
}

/// The free INS's and the aided solution's errors side by side: RMSE and max |error| of every
/// quantity, with the ratio aided / free of the RMSE.
pub fn side_by_side_text(free: &Comparison, aided: &Comparison) -> String {
    let mut out = format!(
        "{:<14} {:>12} {:>12} {:>12} {:>12} {:>10}\n",
        "error", "free_rmse", "aided_rmse", "free_max", "aided_max", "aided/free"
    );
    for (q, f) in &free.metrics {
        let Some(a) = aided.get(q) else { continue };
        out += &format!(
            "{q:<14} {:>12.4e} {:>12.4e} {:>12.4e} {:>12.4e} {:>10.2e}\n",
            f.rmse,
            a.rmse,
            f.max_abs,
            a.max_abs,
            a.rmse / f.rmse
        );
    }
    out
}

/// `strapsim.pacing/1`: how a real-time source kept its schedule (`pacing.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PacingReport {
    pub schema: String,
    pub samples: u64,
    pub speed: f64,
    /// The wall-clock period, ns.
    pub period_ns: f64,
    pub mean_period_error_ns: f64,
    pub deadline_misses: u64,
    pub worst_lateness_ns: i64,
    pub lateness: Summary,
}

impl PacingReport {
    pub const SCHEMA: &str = "strapsim.pacing/1";

    pub fn new(stats: &PacingStats, pacing: &strapsim_bus::Pacing) -> Self {
        PacingReport {
            schema: Self::SCHEMA.into(),
            samples: stats.published(),
            speed: pacing.speed,
            period_ns: (pacing.period_ns as f64 / pacing.speed).round(),
            mean_period_error_ns: stats.mean_period_error_ns(),
            deadline_misses: stats.misses,
            worst_lateness_ns: stats.worst_ns,
            lateness: stats.lateness().summary(),
        }
    }

    /// The source's log line.
    pub fn line(&self, name: &str) -> String {
        let l = &self.lateness;
        format!(
            "strapsim {name}: real time x{}: mean period error {:.4} µs, lateness p50 {:.1} p99 {:.1} max {:.1} µs, {} deadline misses",
            self.speed,
            self.mean_period_error_ns / 1e3,
            l.p50_us,
            l.p99_us,
            l.max_us,
            self.deadline_misses
        )
    }

    pub fn write(&self, path: &Path) -> Result<()> {
        write_json(path, self)
    }

    pub fn read(path: &Path) -> Result<Self> {
        read_json(path)
    }
}

/// `strapsim.run/1`: `summary.json` of a run folder.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunSummary {
    pub schema: String,
    pub run: String,
    /// Whether every stream ended: false when the run was interrupted or a stage failed.
    pub complete: bool,
    /// Why the run is not complete.
    pub reason: Option<String>,
    /// `live` or `offline`.
    pub mode: String,
    pub scenario: String,
    pub seed: u64,
    pub imu_rate_hz: f64,
    pub samples: u64,
    pub wall_s: f64,
    pub throughput_samples_per_s: f64,
    pub stages: Vec<StageRow>,
    pub recorded: Vec<RecordedRow>,
    pub ins_errors: Option<CompareReport>,
    /// The aided solution (`nav/aided`) against truth, when the chain has a filter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aided_errors: Option<CompareReport>,
    pub pacing: Option<PacingReport>,
}

impl RunSummary {
    pub const SCHEMA: &str = "strapsim.run/1";

    pub fn read(dir: &Path) -> Result<Self> {
        read_json(&dir.join("summary.json"))
    }
}

/// A process of a run and what it cost.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StageRow {
    pub name: String,
    pub pid: u32,
    /// Exit status, if it exited.
    pub exit: Option<i32>,
    /// The signal that killed it, if one did.
    pub signal: Option<i32>,
    pub user_s: f64,
    pub sys_s: f64,
    pub cpu_s: f64,
    /// Its log file (none for the offline twin).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub log: Option<PathBuf>,
}

/// A recorded topic.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RecordedRow {
    pub topic: String,
    pub file: Option<String>,
    pub rows: u64,
}

/// Writes `value` as pretty JSON with a final newline.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value)? + "\n";
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// Reads a JSON document written by [`write_json`].
pub fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not the expected JSON document", path.display()))
}
