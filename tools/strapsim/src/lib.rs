//! The `strapsim` command line as a library: `main.rs` parses, calls [`cli::run`] and reports
//! errors; the fuzz targets and tests reach the scenario parser through here.
//!
//! - `cli`: the commands and their dispatch; `cmd/`: one module per command;
//! - `args`: the argument groups commands share;
//! - `stages`: the stage table, every stage of a chain declared once;
//! - `chain`: a scenario's chain from that table, and its offline twin;
//! - `replay`: recorded IMU logs as a source; `fitted`: recorded trajectories read for `truth --from-csv`;
//! - `procs`: the processes of a live run; `scenario`: scenario files; `report`: JSON documents;
//! - `figures`: the run report (plots and tables of a run folder); `envelope_plot`: the Monte
//!   Carlo envelope plots (SVG);
//! - `out`: standard output and error that never panic; `progress`: progress bars on a TTY.

#[macro_use]
mod out;
mod args;
mod chain;
pub mod cli;
mod cmd;
mod envelope_plot;
mod figures;
mod fitted;
mod procs;
mod progress;
mod replay;
mod report;
pub mod scenario;
mod stages;

pub use stages::register_topics;

/// Writes to stderr, never panicking (see `out`).
pub fn note(message: &str) {
    note!("{message}");
}
