//! Standard output and error that never panic: `outln!`/`out!` write to stdout, and a reader
//! that went away (`strapsim presets | head -1`) ends the process quietly with status 0, as
//! ripgrep does; any other write error (a full disk, a closed descriptor) is reported with the
//! OS error and status 1. `note!` writes to stderr and ignores failures: a process whose log
//! cannot be written still does its work and reports through its exit status.

use std::io::Write;

/// Writes to stdout (see the module docs).
pub fn write(args: core::fmt::Arguments<'_>) {
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|()| out.flush()) {
        fail(e);
    }
}

fn fail(e: std::io::Error) -> ! {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        std::process::exit(0);
    }
    let _ = writeln!(std::io::stderr(), "strapsim: error: cannot write to standard output: {e}");
    std::process::exit(1);
}

/// Writes to stderr, ignoring failures.
pub fn write_err(args: core::fmt::Arguments<'_>) {
    let _ = std::io::stderr().lock().write_fmt(args);
}

/// `print!` that never panics (see [`crate::out`]).
#[allow(unused_macros)]
macro_rules! out {
    ($($t:tt)*) => { $crate::out::write(format_args!($($t)*)) };
}

/// `println!` that never panics (see [`crate::out`]).
macro_rules! outln {
    () => { $crate::out::write(format_args!("\n")) };
    ($($t:tt)*) => { $crate::out::write(format_args!("{}\n", format_args!($($t)*))) };
}

/// `eprintln!` that never panics (see [`crate::out`]).
macro_rules! note {
    ($($t:tt)*) => { $crate::out::write_err(format_args!("{}\n", format_args!($($t)*))) };
}
