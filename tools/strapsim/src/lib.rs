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

/// An error and its causes as one line, `what: why: why`, like anyhow's `{:#}`, but without
/// saying a thing twice: a cause that the message before it already ends with (an error whose
/// text includes its source, `{path}: {source}`, and also returns it from `source()`:
/// `x.csv: No space left on device (os error 28): No space left on device (os error 28)`), and a
/// context that the cause after it starts with (`key K` over `key K: carries …`).
pub fn error_text(err: &anyhow::Error) -> String {
    let mut text = String::new();
    let mut last = String::new();
    for cause in err.chain() {
        let c = cause.to_string();
        if text.is_empty() {
            text.clone_from(&c);
        } else if text.ends_with(&c) {
            continue;
        } else if let Some(rest) = c.strip_prefix(last.as_str()).filter(|r| r.starts_with(": ")) {
            text.push_str(rest);
        } else {
            text.push_str(": ");
            text.push_str(&c);
        }
        last = c;
    }
    text
}

/// Writes to stderr, never panicking (see `out`).
pub fn note(message: &str) {
    note!("{message}");
}

#[cfg(test)]
mod tests {
    use super::error_text;

    #[test]
    fn error_text_says_nothing_twice() {
        /// `x.csv: {source}` that also returns its source, as thiserror's `{path}: {source}` does.
        #[derive(Debug)]
        struct Io(std::io::Error);
        impl std::fmt::Display for Io {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "x.csv: {}", self.0)
            }
        }
        impl std::error::Error for Io {
            fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
                Some(&self.0)
            }
        }
        let e = anyhow::Error::new(Io(std::io::Error::from_raw_os_error(28))).context("writing");
        assert_eq!(error_text(&e), "writing: x.csv: No space left on device (os error 28)");
        let e = anyhow::anyhow!("key K: carries a nav sample").context("key K").context("recording run R");
        assert_eq!(error_text(&e), "recording run R: key K: carries a nav sample");
        let e = anyhow::anyhow!("b").context("a");
        assert_eq!(error_text(&e), "a: b");
    }
}
