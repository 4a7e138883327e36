//! The `strapsim` binary: parse the command line, run the command, report errors.
//!
//! - `cli`: the commands and their dispatch; `cmd/`: one module per command;
//! - `args`: the argument groups commands share;
//! - `stages`: the stage table, every stage of a chain declared once;
//! - `chain`: a scenario's chain from that table, and its offline twin;
//! - `procs`: the processes of a live run; `scenario`: scenario files; `report`: JSON documents.

#[macro_use]
mod out;
mod args;
mod chain;
mod cli;
mod cmd;
mod procs;
mod report;
mod scenario;
mod stages;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    stages::register_topics();
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(code) => code,
        Err(err) => {
            note!("strapsim: error: {err:#}");
            // Stopped by a signal: the conventional status (130 SIGINT, 143 SIGTERM, 129 SIGHUP).
            match strapsim_bus::stop_signal() {
                Some(s) => ExitCode::from(strapsim_bus::signal_exit_code(s)),
                None => ExitCode::FAILURE,
            }
        }
    }
}
