//! The README table "Bad input and faults: what you see": one test per row, each with the
//! message a user gets. None may panic (RUST_BACKTRACE=1 is set, so a panic would show).

use std::path::Path;
use std::process::{Output, Stdio};
use std::time::Duration;

use crate::common::{
    TempDir, fails_with, run_kill, run_name, run_ok, start_flowing_run, strapsim, text, wait_with_limit,
};

fn run_bt(args: &[&str]) -> Output {
    strapsim().args(args).env("RUST_BACKTRACE", "1").output().expect("strapsim starts")
}

/// Fails with status 1 and `message`, no panic, no backtrace.
fn rejects(args: &[&str], message: &str) -> String {
    let o = run_bt(args);
    fails_with(&o, message);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("stack backtrace") && !err.contains("RUST_BACKTRACE"), "{err}");
    err
}

#[test]
fn out_of_range_command_line_values_are_rejected_with_the_allowed_range() {
    rejects(
        &["run", "demo", "--rate", "1e-9", "--offline"],
        "--rate: expected a rate in [1, 1e6] Hz, found 1e-9",
    );
    rejects(
        &["run", "demo", "--duration", "1e300", "--offline"],
        "--duration: expected a duration in (0, 1e7] s, found 1e300",
    );
    rejects(
        &["run", "demo", "--realtime", "--speed", "1e-300"],
        "--speed: expected a speed in [0.001, 1000] × real time, found 1e-300",
    );
    rejects(
        &["truth", "demo", "--truth-out", "t.csv", "--imu-out", "i.csv", "--rate", "inf"],
        "--rate: expected a rate in [1, 1e6] Hz, found inf",
    );
}

#[test]
fn run_names_that_are_not_folder_names_or_are_live_are_refused() {
    rejects(&["run", "straight", "--name", "..", "--offline"], "--name: `..` is not a valid run name");
    rejects(&["run", "straight", "--name", "a/b"], "--name: `a/b` is not a valid run name");
    let dir = TempDir::new("live-name");
    let name = run_name("busy");
    let out = dir.arg("first");
    let mut first = start_flowing_run(&name, &out, 100_000, Stdio::null());
    let err = rejects(&["run", "straight", "--name", &name, "--out", &dir.arg("second")], "is live");
    assert!(err.contains(&format!("--name: run `{name}` is live")), "{err}");
    assert!(!Path::new(&dir.arg("second")).exists(), "nothing is written for a refused run");
    run_kill(first.id(), "-INT");
    wait_with_limit(&mut first, Duration::from_secs(20));
}

#[test]
fn an_output_that_is_an_input_is_refused_before_anything_is_written() {
    let dir = TempDir::new("same-file");
    let (truth, ideal) = (dir.arg("t.csv"), dir.arg("i.csv"));
    run_ok(&["truth", "straight", "--duration", "2", "--truth-out", &truth, "--imu-out", &ideal]);
    let before = std::fs::read(&ideal).unwrap();
    rejects(&["imu", &ideal, "--preset", "hg1700", "--out", &ideal], "is the same file as the ideal IMU");
    let odd = format!("{}/../{}/./i.csv", dir.display(), dir.file_name().unwrap().to_str().unwrap());
    rejects(
        &["imu", &ideal, "--preset", "hg1700", "--out", &odd],
        "refusing to overwrite it (nothing was written)",
    );
    rejects(&["ins", &ideal, "--init-from", &truth, "--out", &truth], "--out");
    rejects(&["denoise", &ideal, "--out", &ideal], "is the same file as the input");
    rejects(&["truth", "straight", "--truth-out", &truth, "--imu-out", &truth], "--imu-out");
    let truth_before = std::fs::read(&truth).unwrap();
    rejects(&["gnss", &truth, "--out", &truth], "--out");
    let gnss = dir.arg("g.csv");
    run_ok(&["gnss", &truth, "--out", &gnss]);
    let gnss_before = std::fs::read(&gnss).unwrap();
    let ekf = ["ekf", &ideal, "--gnss", &gnss, "--init-from", &truth, "--scenario", "aided"];
    rejects(&[&ekf[..], &["--out", &gnss]].concat(), "--out");
    rejects(&[&ekf[..], &["--out", &dir.arg("n.csv"), "--state-out", &ideal]].concat(), "--state-out");
    rejects(
        &[&ekf[..], &["--out", &dir.arg("n.csv"), "--state-out", &dir.arg("n.csv")]].concat(),
        "--state-out",
    );
    assert!(!Path::new(&dir.arg("n.csv")).exists(), "nothing is written");
    // Both outputs to /dev/null is not one file overwriting another.
    run_ok(&["truth", "straight", "--duration", "2", "--truth-out", "/dev/null", "--imu-out", "/dev/null"]);
    assert_eq!(std::fs::read(&ideal).unwrap(), before, "the input is untouched");
    assert_eq!(std::fs::read(&truth).unwrap(), truth_before, "the truth is untouched");
    assert_eq!(std::fs::read(&gnss).unwrap(), gnss_before, "the fixes are untouched");
}

#[test]
fn a_full_disk_is_an_error_naming_the_file_and_the_os_error() {
    let dir = TempDir::new("disk-full");
    let (truth, ideal) = (dir.arg("t.csv"), dir.arg("i.csv"));
    run_ok(&["truth", "straight", "--duration", "20", "--truth-out", &truth, "--imu-out", &ideal]);
    rejects(
        &["imu", &ideal, "--preset", "hg1700", "--out", "/dev/full"],
        "/dev/full: No space left on device",
    );
    let err = rejects(
        &["ins", &ideal, "--init-from", &truth, "--out", "/dev/full"],
        "/dev/full: No space left on device",
    );
    assert_eq!(err.matches("No space left on device").count(), 1, "the OS error once: {err}");
    // Standard output on a full disk.
    let o = strapsim().arg("presets").stdout(std::fs::File::create("/dev/full").unwrap()).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("cannot write to standard output: No space left on device"),
        "{}",
        text(&o.stderr)
    );
    // A standard error that cannot be written: still a clean failure, not a panic (status 101).
    let o = strapsim()
        .args(["imu", "/nonexistent.csv", "--preset", "hg1700", "--out", &dir.arg("x.csv")])
        .stderr(std::fs::File::create("/dev/full").unwrap())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
}

#[test]
fn a_reader_that_goes_away_ends_the_output_quietly() {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = strapsim().arg("presets").stdout(writer).env("RUST_BACKTRACE", "1").output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert!(o.stderr.is_empty(), "{}", text(&o.stderr));
}

#[test]
fn a_stage_that_would_write_a_non_finite_value_fails_naming_the_row_and_the_column() {
    let dir = TempDir::new("non-finite");
    let (truth, ideal) = (dir.arg("t.csv"), dir.arg("i.csv"));
    run_ok(&["truth", "straight", "--duration", "1", "--truth-out", &truth, "--imu-out", &ideal]);
    // A finite but absurd specific force: the INS's velocity overflows to infinity.
    let text_in = std::fs::read_to_string(&ideal).unwrap();
    let mut lines: Vec<String> = text_in.lines().map(str::to_owned).collect();
    let mut cells: Vec<String> = lines[3].split(',').map(str::to_owned).collect();
    cells[5] = "1e308".into();
    lines[3] = cells.join(",");
    let bad = dir.write("bad.csv", &(lines.join("\n") + "\n"));
    let err =
        rejects(&["ins", &bad, "--init-from", &truth, "--out", &dir.arg("nav.csv")], "not a finite number");
    assert!(
        err.contains("nav.csv: row seq 4: lat_deg is NaN, not a finite number (the row was not written)"),
        "{err}"
    );
}

#[test]
fn recording_a_topic_twice_records_it_once() {
    let dir = TempDir::new("record-twice");
    let out = dir.arg("run");
    run_ok(&[
        "run",
        "straight",
        "--duration",
        "5",
        "--record",
        "nav,nav,truth,nav",
        "--offline",
        "--out",
        &out,
    ]);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(Path::new(&out).join("summary.json")).unwrap())
            .unwrap();
    let topics: Vec<&str> =
        s["recorded"].as_array().unwrap().iter().map(|r| r["topic"].as_str().unwrap()).collect();
    assert_eq!(topics, ["truth", "nav"]);
}

#[test]
fn unknown_stages_and_topics_are_named_with_the_choices() {
    rejects(
        &["stage", "gyro", "--scenario", "demo", "--run", "r"],
        "no stage `gyro` (the stages: truth, imu, denoise, ins",
    );
    rejects(
        &["stage", "imu", "--scenario", "straight", "--run", "r"],
        "scenario straight has no `imu` stage: it runs when the scenario has a [imu] table",
    );
    let o = run_bt(&["run", "demo", "--record", "gyro"]);
    assert_eq!(o.status.code(), Some(2), "clap's usage error");
    assert!(
        text(&o.stderr).contains("unknown topic `gyro` (truth, imu/ideal, imu/raw, imu/errors, imu/clean, nav, gnss, nav/aided, ekf/state)"),
        "{}",
        text(&o.stderr)
    );
}

/// Runs `sh -c SCRIPT` in a mount namespace of its own, if this process may make one (root in
/// CI); None otherwise.
fn in_own_mount_namespace(script: &str) -> Option<Output> {
    let probe = std::process::Command::new("unshare").args(["-m", "true"]).output().ok()?;
    if !probe.status.success() {
        return None;
    }
    Some(std::process::Command::new("unshare").args(["-m", "sh", "-c", script]).output().unwrap())
}

#[test]
fn a_dev_shm_too_small_is_named_with_what_the_run_needs_before_any_sample() {
    let dir = TempDir::new("small-shm");
    let bin = env!("CARGO_BIN_EXE_strapsim");
    let script = format!(
        "mount -t tmpfs -o size=1m tmpfs /dev/shm && RUST_BACKTRACE=1 {bin} run demo --duration 5 --out {}",
        dir.arg("run")
    );
    let Some(o) = in_own_mount_namespace(&script) else {
        eprintln!("skipped: unshare -m needs root (CI runs as root)");
        return;
    };
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("/dev/shm has 1.0 MB free, the samples of 6 topic(s) need about"), "{err}");
    assert!(err.contains("mount -o remount,size=256M /dev/shm"), "{err}");
    assert!(!err.contains("panicked") && !err.contains("SIGBUS"), "{err}");
}

#[test]
fn a_folder_being_written_is_refused_and_a_reused_one_describes_only_the_new_run() {
    let dir = TempDir::new("folder-lock");
    let out = dir.arg("run");
    let name = run_name("lock");
    let mut first = start_flowing_run(&name, &out, 100_000, Stdio::null());
    let err = rejects(
        &["run", "straight", "--offline", "--duration", "2", "--out", &out],
        "is writing into this folder; give another --out (or wait until it ends)",
    );
    assert!(err.contains(&format!("--out: {out}: pid {} (", first.id())), "{err}");
    rejects(&["record", "--run", &name, "--topic", "nav", "--out", &out], "is writing into this folder");
    // --from-start is the run's own recorder's flag, not a way in.
    rejects(
        &["record", "--run", &name, "--topic", "nav", "--from-start", "--out", &out],
        "is writing into this folder",
    );
    run_kill(first.id(), "-INT");
    wait_with_limit(&mut first, Duration::from_secs(20));
    // The folder again, twice: the report of the second run names its own files only.
    run_ok(&["run", "demo", "--offline", "--duration", "20", "--out", &out]);
    run_ok(&["run", "straight", "--offline", "--duration", "10", "--format", "raw", "--out", &out]);
    let md = std::fs::read_to_string(Path::new(&out).join("report.md")).unwrap();
    assert!(md.contains("| recorded files | truth.raw, imu_ideal.raw, nav.raw |"), "{md}");
    assert!(md.contains("| recorded duration, s | 10.00 |"), "{md}");
}
