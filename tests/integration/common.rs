//! Helpers shared by the integration tests.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The binary under test, with the signals the tests send at their default, as a foreground
/// command of an interactive shell gets them, even where this test process inherited them
/// ignored (a strapsim process keeps what it inherited ignored).
pub fn strapsim() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_strapsim"));
    strapsim_bus::with_default_signals(&mut cmd);
    cmd
}

/// A child process that is stopped when the handle is dropped (a failing assertion unwinds
/// through it): SIGTERM, which every strapsim process handles like a Ctrl-C (a launcher stops
/// its stages), then SIGKILL if it has not ended within 5 s; then it is reaped. Derefs to the
/// `Child`.
pub struct Proc(Child);

impl Proc {
    /// Starts `cmd` under the guard.
    pub fn spawn(cmd: &mut Command) -> Proc {
        Proc(cmd.spawn().expect("the process starts"))
    }
}

impl std::ops::Deref for Proc {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl std::ops::DerefMut for Proc {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if !matches!(self.0.try_wait(), Ok(None)) {
            return;
        }
        let pid = self.0.id().to_string();
        // A stopped process (SIGSTOP in a test) handles SIGTERM only once continued.
        let _ = Command::new("kill").args(["-TERM", &pid]).status();
        let _ = Command::new("kill").args(["-CONT", &pid]).status();
        let start = Instant::now();
        while matches!(self.0.try_wait(), Ok(None)) {
            if start.elapsed() > Duration::from_secs(5) {
                let _ = self.0.kill();
                let _ = self.0.wait();
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

/// The example binary `name` of this package, built first in this test's profile and features
/// (`cargo build --example NAME`, which does nothing when it is up to date): `cargo test
/// --test integration` builds the integration tests alone, no example.
pub fn example(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable");
    // <target dir>/<profile>/deps/<this test>
    let profile_dir = exe.parent().and_then(|d| d.parent()).expect("target profile dir");
    let target_dir = profile_dir.parent().expect("target dir");
    let profile = match profile_dir.file_name().and_then(|p| p.to_str()) {
        Some("debug") => "dev",
        Some(p) => p,
        None => panic!("{}: no profile directory name", profile_dir.display()),
    };
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut build = Command::new(cargo);
    build
        .args(["build", "--quiet", "--example", name, "--profile", profile, "--manifest-path"])
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml"))
        .arg("--target-dir")
        .arg(target_dir);
    if !cfg!(feature = "zenoh") {
        build.arg("--no-default-features");
    }
    let out = build.output().expect("cargo starts");
    assert!(out.status.success(), "building example {name} failed: {}", String::from_utf8_lossy(&out.stderr));
    let path = profile_dir.join("examples").join(name);
    assert!(path.is_file(), "{} was not built", path.display());
    path
}

/// Runs `strapsim` with `args`, returning its output.
pub fn run(args: &[&str]) -> Output {
    strapsim().args(args).output().expect("strapsim starts")
}

/// Runs `strapsim` and panics with its stderr unless it succeeds; returns stdout.
pub fn run_ok(args: &[&str]) -> String {
    let out = run(args);
    assert!(out.status.success(), "strapsim {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).expect("utf-8 output")
}

/// Runs `strapsim`, expects failure (exit 1, not a panic or a signal), returns stderr.
pub fn run_err(args: &[&str]) -> String {
    let out = run(args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "strapsim {args:?} should fail cleanly, stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "strapsim {args:?} panicked: {stderr}");
    stderr
}

/// A fresh directory under the target dir, removed when dropped.
pub struct TempDir(PathBuf);

impl TempDir {
    pub fn new(name: &str) -> TempDir {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        TempDir(dir)
    }

    pub fn path(&self, file: &str) -> PathBuf {
        self.0.join(file)
    }

    /// `path(file)` as a `String`, for argument lists.
    pub fn arg(&self, file: &str) -> String {
        self.path(file).display().to_string()
    }

    pub fn write(&self, file: &str, text: &str) -> String {
        std::fs::write(self.path(file), text).expect("write test file");
        self.arg(file)
    }
}

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Output bytes as text.
pub fn text(o: &[u8]) -> String {
    String::from_utf8_lossy(o).into_owned()
}

/// A path as an argument.
pub fn p(path: &Path) -> &str {
    path.to_str().expect("test paths are UTF-8")
}

/// Asserts a clean failure: non-zero exit, the message, no panic.
pub fn fails_with(o: &Output, message: &str) {
    let err = text(&o.stderr);
    assert!(!o.status.success(), "expected failure, got success; stderr: {err}");
    assert!(err.contains(message), "stderr lacks `{message}`:\n{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// Asserts success; returns stderr (where the commands report what they did).
pub fn succeeds(o: &Output) -> String {
    let err = text(&o.stderr);
    assert!(o.status.success(), "failed: {err}");
    err
}

pub fn run_name(test: &str) -> String {
    format!("t-{test}-{}", std::process::id())
}

pub fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json written");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

/// PIDs and command lines of the children of `pid`.
pub fn children(pid: u32) -> Vec<(u32, String)> {
    let out =
        Command::new("ps").args(["-o", "pid=,args=", "--ppid", &pid.to_string()]).output().expect("ps runs");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| {
            let l = l.trim();
            let (p, args) = l.split_once(' ')?;
            Some((p.parse().ok()?, args.to_owned()))
        })
        .collect()
}

/// Waits for `child` to exit, at most `limit` (generous: a hang guard, not a timing check).
pub fn wait_with_limit(child: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(s) = child.try_wait().expect("wait works") {
            return s;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("process {} did not finish within {limit:?}", child.id());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Starts `straight` at 1 kHz for `duration_s`, recording nav as raw into `out`, and returns
/// once nav samples are being written (the chain flows).
pub fn start_flowing_run(name: &str, out: &str, duration_s: u32, stderr: Stdio) -> Proc {
    let d = duration_s.to_string();
    let args = ["run", "straight", "--rate", "1000", "--duration", &d, "--record", "nav", "--format", "raw"];
    let launcher = Proc::spawn(
        strapsim().args(args).args(["--name", name, "--out", out]).stdout(Stdio::null()).stderr(stderr),
    );
    let nav = Path::new(out).join("nav.raw");
    let start = Instant::now();
    while std::fs::metadata(&nav).map_or(0, |m| m.len()) < 100_000 {
        assert!(start.elapsed() < Duration::from_secs(60), "the chain never started");
        std::thread::sleep(Duration::from_millis(5));
    }
    launcher
}

/// No strapsim topic of `run` is left on the machine.
pub fn assert_no_topics_left(run: &str) {
    let list = run_ok(&["topics"]);
    assert!(!list.contains(run), "topics of {run} are left over:\n{list}");
}

pub fn run_kill(pid: u32, signal: &str) {
    let st = Command::new("kill").args([signal, &pid.to_string()]).status().unwrap();
    assert!(st.success());
}

pub fn read_stderr(child: &mut Child) -> String {
    use std::io::Read;
    let mut s = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut s);
    }
    s
}

/// The CPUs process `pid` may run on (`/proc/PID/status`), if it still runs.
pub fn cpus_allowed(pid: u32) -> Option<String> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status.lines().find_map(|l| l.strip_prefix("Cpus_allowed_list:")).map(|c| c.trim().to_owned())
}

/// The scheduling policy and real-time priority of process `pid` (`/proc/PID/stat` fields 41
/// and 40: policy 1 is SCHED_FIFO, 0 the normal scheduler).
pub fn sched_of(pid: u32) -> Option<(u32, u32)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name, which is in parentheses and may hold spaces.
    let rest: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    // `rest[0]` is field 3 (state).
    Some((rest.get(41 - 3)?.parse().ok()?, rest.get(40 - 3)?.parse().ok()?))
}

/// Whether this process may run on CPUs 0 and 1 (a test that pins to them is skipped, with a
/// note, where it may not).
pub fn owns_cpus_0_and_1() -> bool {
    let ours = cpus_allowed(std::process::id()).unwrap_or_default();
    let owns = ours == "0-1" || ours.starts_with("0-") || ours.starts_with("0,1");
    if !owns {
        eprintln!("skipped: this test pins to CPUs 0 and 1, and this process may run on {ours:?}");
    }
    owns
}
