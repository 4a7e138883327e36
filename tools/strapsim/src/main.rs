//! The `strapsim` binary: parse the command line, run the command, report errors.

use std::process::ExitCode;

use clap::Parser;
use strapsim::cli;

fn main() -> ExitCode {
    strapsim::register_topics();
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(code) => code,
        Err(err) => {
            strapsim::note(&format!("strapsim: error: {}", strapsim::error_text(&err)));
            // Stopped by a signal: the conventional status (130 SIGINT, 143 SIGTERM, 129 SIGHUP).
            match strapsim_bus::stop_signal() {
                Some(s) => ExitCode::from(strapsim_bus::signal_exit_code(s)),
                None => ExitCode::FAILURE,
            }
        }
    }
}
