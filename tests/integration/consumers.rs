//! Custom consumers from outside the chain: the Rust example (`examples/nav_error.rs`) and the
//! Python one (`examples/python/nav_consumer.py`, iceoryx2 from PyPI) follow a live run; the
//! Rust example stops on Ctrl-Z like the run's own processes.

use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{Proc, TempDir, example, run_ok, wait_with_limit};

/// The Python with the `iceoryx2` package: `STRAPSIM_PYTHON` (set by .ci/run, which installs it
/// in a venv). In CI its absence is a failure; elsewhere the Python tests say they did not run.
fn python() -> Option<String> {
    match std::env::var("STRAPSIM_PYTHON") {
        Ok(p) if !p.is_empty() => Some(p),
        _ if std::env::var_os("CI").is_some() => {
            panic!("CI must set STRAPSIM_PYTHON to a python with iceoryx2")
        }
        _ => {
            eprintln!("STRAPSIM_PYTHON is not set: the Python consumer was not exercised (run .ci/run)");
            None
        }
    }
}

fn script() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/examples/python/nav_consumer.py").to_owned()
}

fn scorer() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/examples/python/filter_score.py").to_owned()
}

/// Starts `consumer`, waits until it says it is waiting for the run, starts the run; returns
/// the consumer's stdout.
fn follow_a_run(mut consumer: Command, run: &str, dir: &TempDir) -> String {
    let mut child = consumer.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("consumer starts");
    let mut stdout = BufReader::new(child.stdout.take().expect("piped stdout"));
    let mut first = String::new();
    stdout.read_line(&mut first).expect("consumer prints");
    assert!(first.starts_with("waiting for run"), "{first}");
    run_ok(&[
        "run",
        "straight",
        "--rate",
        "1000",
        "--duration",
        "60",
        "--record",
        "nav",
        "--format",
        "raw",
        "--name",
        run,
        "--out",
        &dir.arg("run"),
    ]);
    let mut rest = String::new();
    stdout.read_to_string(&mut rest).expect("consumer output");
    let status = child.wait().expect("consumer finishes");
    let mut err = String::new();
    let _ = child.stderr.take().map(|mut e| e.read_to_string(&mut err));
    assert!(status.success(), "consumer failed: {first}{rest}\n{err}");
    first + &rest
}

/// The consumer followed the run: every one of the run's 60 001 nav samples is either received,
/// reported lost in a gap, or before the sequence number it joined at.
fn assert_followed(stdout: &str) {
    let last = stdout.lines().last().unwrap_or_default();
    let numbers: Vec<u64> =
        last.split(|c: char| !c.is_ascii_digit()).filter_map(|w| w.parse().ok()).collect();
    assert!(last.starts_with("nav samples: ") && numbers.len() == 3, "{stdout}");
    let (received, lost) = (numbers[0], numbers[1]);
    let joined: u64 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("joined at seq "))
        .and_then(|n| n.parse().ok())
        .expect("the consumer says where it joined");
    let reported: u64 = stdout
        .lines()
        .filter_map(|l| l.strip_prefix("lost "))
        .map(|l| l.split(' ').next().unwrap().parse::<u64>().unwrap())
        .sum();
    assert_eq!(reported, lost, "{stdout}");
    assert_eq!(lost, 0, "a lossless consumer loses nothing: {stdout}");
    assert_eq!(joined + received + lost, 60_001, "{stdout}");
    assert!(received > 1000, "received only {received} nav samples");
    assert!(stdout.lines().any(|l| l.contains("horizontal error")), "{stdout}");
}

#[test]
fn the_rust_example_follows_a_live_run() {
    let dir = TempDir::new("rust-consumer");
    let run = format!("t-rust-consumer-{}", std::process::id());
    let mut c = Command::new(example("nav_error"));
    strapsim_bus::with_default_signals(&mut c);
    c.args([run.as_str(), "--lossless"]);
    assert_followed(&follow_a_run(c, &run, &dir));
}

/// The `SigIgn` and `SigCgt` masks of process `pid`, if it runs (bit `n - 1` for signal `n`).
fn signal_masks(pid: u32) -> Option<(u64, u64)> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let mask = |key: &str| {
        status.lines().find_map(|l| l.strip_prefix(key)).and_then(|m| u64::from_str_radix(m.trim(), 16).ok())
    };
    Some((mask("SigIgn:")?, mask("SigCgt:")?))
}

#[test]
fn ctrl_z_stops_the_rust_example() {
    use std::os::unix::process::CommandExt;
    let bit = |signal: libc::c_int| 1u64 << (signal - 1);
    // A run that never comes: the example waits for it. In a process group of its own, as a
    // shell puts a job (its parent, this test, is in another group of the session, so the
    // kernel delivers the group's stop signals).
    let run = format!("t-rust-ctrl-z-{}", std::process::id());
    let mut c = Command::new(example("nav_error"));
    strapsim_bus::with_default_signals(&mut c);
    c.arg(&run).stdout(Stdio::null()).stderr(Stdio::piped()).process_group(0);
    let mut child = Proc::spawn(&mut c);
    let pid = child.id();
    // iceoryx2's handlers are in (it catches SIGCONT) once its signal handler is in use, and
    // `strapsim_bus::init` gives SIGTSTP and SIGQUIT their default back a few calls later: wait
    // for both (without `init`, SIGTSTP stays caught and this fails).
    let start = Instant::now();
    loop {
        let (ignored, caught) = signal_masks(pid).expect("the example runs");
        let job_control = (ignored | caught) & (bit(libc::SIGTSTP) | bit(libc::SIGQUIT));
        if caught & bit(libc::SIGCONT) != 0 && job_control == 0 {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "SIGTSTP or SIGQUIT caught or ignored once iceoryx2's handlers are in: ignored {ignored:#x}, caught {caught:#x}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    // SAFETY: kill has no memory effects; the pid is this test's child.
    assert_eq!(unsafe { libc::kill(pid as libc::pid_t, libc::SIGTSTP) }, 0);
    let state = || {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
        stat.rsplit_once(") ").and_then(|(_, rest)| rest.chars().next())
    };
    while state() != Some('T') {
        // A hang guard: the kernel stops a process as soon as the signal is delivered.
        assert!(start.elapsed() < Duration::from_secs(60), "Ctrl-Z did not stop the example");
        std::thread::sleep(Duration::from_millis(5));
    }
    // Continued and ended by Ctrl-C: node.wait reports the termination request.
    // SAFETY: as above.
    unsafe {
        libc::kill(pid as libc::pid_t, libc::SIGCONT);
        libc::kill(pid as libc::pid_t, libc::SIGINT);
    }
    let status = wait_with_limit(&mut child, Duration::from_secs(60));
    assert!(!status.success(), "the example reported success without a run: {status}");
    drop(child);
}

#[test]
fn the_python_consumer_follows_a_live_run() {
    let Some(py) = python() else { return };
    let dir = TempDir::new("python-consumer");
    let run = format!("t-py-consumer-{}", std::process::id());
    let mut c = Command::new(py);
    c.args([script().as_str(), run.as_str(), "--every", "2000", "--lossless"]);
    assert_followed(&follow_a_run(c, &run, &dir));
}

#[test]
fn the_python_structures_match_the_protocol_layout() {
    let Some(py) = python() else { return };
    let dir = TempDir::new("python-layout");
    let layout = dir.write("layout.json", &run_ok(&["protocol", "--describe", "--json"]));
    let out = Command::new(py).args([script().as_str(), "--check-layout", layout.as_str()]).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    for t in ["strapsim::ImuSample", "strapsim::TruthSample", "strapsim::NavSample"] {
        assert!(stdout.contains(&format!("{t}: size")), "{stdout}");
    }
    let out = Command::new(python().unwrap())
        .args([scorer().as_str(), "--check-layout", layout.as_str()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    for t in ["strapsim::ImuErrorsSample", "strapsim::GnssSample", "strapsim::EkfStateSample"] {
        assert!(stdout.contains(&format!("{t}: size")), "{stdout}");
    }
}

#[test]
fn the_python_filter_scorer_scores_a_running_filter_against_imu_errors() {
    let Some(py) = python() else { return };
    let dir = TempDir::new("python-scorer");
    let run = format!("t-py-scorer-{}", std::process::id());
    let mut child = Command::new(py)
        .args([scorer().as_str(), run.as_str(), "--every", "20"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("scorer starts");
    let mut stdout = BufReader::new(child.stdout.take().expect("piped stdout"));
    let mut first = String::new();
    stdout.read_line(&mut first).expect("scorer prints");
    assert!(first.starts_with("waiting for run"), "{first}");
    // 120 s of the aided flight at 20× real time: 12 000 imu/errors samples, 120 filter states.
    run_ok(&[
        "run",
        "aided",
        "--duration",
        "120",
        "--realtime",
        "--speed",
        "20",
        "--record",
        "truth",
        "--name",
        &run,
        "--out",
        &dir.arg("run"),
    ]);
    let mut rest = String::new();
    stdout.read_to_string(&mut rest).expect("scorer output");
    let status = child.wait().expect("scorer finishes");
    assert!(status.success(), "scorer failed: {first}{rest}");
    let scored: u64 = rest
        .lines()
        .find_map(|l| l.strip_prefix("scored "))
        .and_then(|l| l.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no summary: {rest}"));
    assert!(scored >= 60, "scored only {scored} of 120 filter states: {rest}");
    let shares: Vec<f64> = rest
        .lines()
        .filter(|l| l.contains("bias within 3 sigma: "))
        .map(|l| l.rsplit(' ').nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(shares.len(), 6, "{rest}");
    assert!(shares.iter().all(|s| *s >= 90.0), "{rest}");
}

#[test]
fn protocol_describe_lists_every_payload_with_its_type_name() {
    let v: serde_json::Value = serde_json::from_str(&run_ok(&["protocol", "--describe", "--json"])).unwrap();
    let names: Vec<&str> =
        v["types"].as_array().unwrap().iter().map(|t| t["type_name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "strapsim::ImuSample",
            "strapsim::TruthSample",
            "strapsim::NavSample",
            "strapsim::ImuErrorsSample",
            "strapsim::GnssSample",
            "strapsim::EkfStateSample"
        ]
    );
    assert_eq!(v["types"][1]["size"], 120);
}
