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

/// A run folder held by one writer: an exclusive `flock` on the folder itself (no file is added
/// to it), released when dropped or when the process ends, however it ends (a SIGKILLed run does
/// not keep the folder). Two runs, or a run and a `strapsim record`, writing one folder would
/// truncate each other's files.
#[derive(Debug)]
pub struct FolderLock {
    _dir: std::fs::File,
}

impl FolderLock {
    /// Takes the lock of `dir` (which must exist), or fails naming the process that holds it. On
    /// a file system without `flock` (some FUSE mounts) the folder is used unlocked, with a note.
    pub fn take(dir: &std::path::Path) -> anyhow::Result<Option<FolderLock>> {
        use std::os::fd::AsRawFd;
        let file =
            std::fs::File::open(dir).map_err(|e| anyhow::anyhow!("{}: cannot open: {e}", dir.display()))?;
        // SAFETY: flock on a descriptor this function owns.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
            return Ok(Some(FolderLock { _dir: file }));
        }
        let e = std::io::Error::last_os_error();
        match e.raw_os_error() {
            Some(libc::EWOULDBLOCK) => {}
            Some(libc::ENOSYS | libc::EOPNOTSUPP | libc::ENOLCK | libc::EINVAL) => {
                crate::note(&format!(
                    "strapsim: note: {}: cannot lock the folder ({e}); nothing keeps another run from writing into it",
                    dir.display()
                ));
                return Ok(None);
            }
            _ => anyhow::bail!("{}: cannot lock the folder: {e}", dir.display()),
        }
        let holder = file.metadata().ok().and_then(|m| {
            use std::os::unix::fs::MetadataExt;
            lock_holder(m.dev(), m.ino())
        });
        anyhow::bail!(
            "{}: {} is writing into this folder; give another --out (or wait until it ends)",
            dir.display(),
            holder.as_deref().unwrap_or("another strapsim process")
        )
    }
}

/// `pid N (strapsim run demo …)` of the process holding a `flock` on the file `dev`, `ino`, from
/// /proc/locks (`1: FLOCK  ADVISORY  WRITE 9614 08:01:123456 0 EOF`: major and minor in hex).
fn lock_holder(dev: u64, ino: u64) -> Option<String> {
    let locks = std::fs::read_to_string("/proc/locks").ok()?;
    let id = format!("{:02x}:{:02x}:{ino}", libc::major(dev), libc::minor(dev));
    let pid = locks.lines().find_map(|l| {
        let f: Vec<&str> = l.split_whitespace().collect();
        (f.get(1) == Some(&"FLOCK") && f.get(5) == Some(&id.as_str())).then(|| f[4].to_owned())
    })?;
    let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
    let words: Vec<String> = cmdline
        .split(|&b| b == 0)
        .filter(|w| !w.is_empty())
        .take(6)
        .map(|w| String::from_utf8_lossy(w).into_owned())
        .collect();
    Some(if words.is_empty() { format!("pid {pid}") } else { format!("pid {pid} ({} …)", words.join(" ")) })
}
