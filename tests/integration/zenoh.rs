//! The Zenoh bridge: a run's topics to Zenoh and back, over loopback only (explicit
//! `tcp/127.0.0.1:PORT` endpoints on a free port, peer mode, no multicast scouting, no gossip:
//! what `--connect`/`--listen` configure), each test with its own ports and run names.

use std::net::TcpListener;
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use crate::common::*;

/// A TCP port on 127.0.0.1 that was free a moment ago (the OS picks it).
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn endpoint() -> String {
    format!("tcp/127.0.0.1:{}", free_port())
}

fn spawn(args: &[&str]) -> Child {
    strapsim().args(args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap()
}

fn finish(name: &str, child: &mut Child) -> String {
    let status = wait_with_limit(child, Duration::from_secs(180));
    let err = read_stderr(child);
    assert!(status.success(), "{name} failed: {err}");
    err
}

fn same_file(a: &Path, b: &Path) {
    let x = std::fs::read(a).unwrap_or_else(|e| panic!("{}: {e}", a.display()));
    let y = std::fs::read(b).unwrap_or_else(|e| panic!("{}: {e}", b.display()));
    assert!(x.len() > 1000, "{} is too short to compare", a.display());
    assert!(x == y, "{} and {} differ ({} vs {} bytes)", a.display(), b.display(), x.len(), y.len());
}

/// Waits until `path` holds at least `bytes`.
fn wait_for_bytes(path: &Path, bytes: u64) {
    let start = Instant::now();
    while std::fs::metadata(path).map_or(0, |m| m.len()) < bytes {
        assert!(start.elapsed() < Duration::from_secs(60), "{} never grew to {bytes} bytes", path.display());
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn a_lossless_bridge_recorded_from_zenoh_gives_the_local_recorders_files() {
    let dir = TempDir::new("zenoh-record");
    let ep = endpoint();
    let name = run_name("zenoh-rec");
    let remote = dir.arg("remote");
    let local = dir.arg("local");
    // The remote side listens; the run's bridge connects (and retries until it can).
    let mut rec = spawn(&[
        "record",
        "--zenoh",
        "--run",
        &name,
        "--topics",
        "nav,imu/raw",
        "--listen",
        &ep,
        "--out",
        &remote,
        "--from-start",
    ]);
    let o = run(&[
        "run",
        "demo",
        "--duration",
        "120",
        "--name",
        &name,
        "--out",
        &local,
        "--record",
        "nav,imu/raw",
        "--bridge",
        "nav,imu/raw",
        "--connect",
        &ep,
    ]);
    succeeds(&o);
    let err = finish("record --zenoh", &mut rec);
    assert!(err.contains("nav: 12001 rows"), "{err}");
    assert!(err.contains("imu/raw: 12000 rows"), "{err}");
    for file in ["nav.csv", "imu_raw.csv"] {
        same_file(&dir.path("local").join(file), &dir.path("remote").join(file));
    }
    let log = std::fs::read_to_string(dir.path("local").join("logs").join("bridge.log")).unwrap();
    assert!(log.contains("lossless: congestion control Block"), "{log}");
    assert!(log.contains("nav: 12002 samples in"), "{log}");
    assert_no_topics_left(&name);
}

#[test]
fn a_remote_imu_feeds_a_local_chain_through_the_bridge_from_zenoh() {
    let dir = TempDir::new("zenoh-roundtrip");
    let ep = endpoint();
    let here = run_name("zenoh-here");
    let there = run_name("zenoh-there");
    let out = dir.arg("there");
    std::fs::create_dir_all(&out).unwrap();
    // The second run, by hand: Zenoh imu/raw -> denoise -> ins -> nav, recorded.
    let mut record = spawn(&["record", "--run", &there, "--topic", "nav", "--out", &out, "--from-start"]);
    let mut ins = spawn(&["stage", "ins", "--scenario", "demo", "--run", &there, "--expect", "nav=1"]);
    let mut denoise = spawn(&["stage", "denoise", "--scenario", "demo", "--run", &there]);
    let mut bridge = spawn(&[
        "bridge",
        "--from-zenoh",
        "--run",
        &there,
        "--zenoh-run",
        &here,
        "--topics",
        "imu/raw",
        "--listen",
        &ep,
    ]);
    let local = dir.arg("here");
    let o = run(&[
        "run",
        "demo",
        "--duration",
        "120",
        "--name",
        &here,
        "--out",
        &local,
        "--record",
        "nav",
        "--bridge",
        "imu/raw",
        "--connect",
        &ep,
    ]);
    succeeds(&o);
    let err = finish("bridge --from-zenoh", &mut bridge);
    assert!(err.contains("imu/raw: 12001 samples from"), "{err}");
    assert!(!err.contains("LOST") && !err.contains("lost"), "{err}");
    for (n, c) in [("denoise", &mut denoise), ("ins", &mut ins), ("record", &mut record)] {
        finish(n, c);
    }
    same_file(&dir.path("here").join("nav.csv"), &dir.path("there").join("nav.csv"));
    assert_no_topics_left(&here);
    assert_no_topics_left(&there);
}

#[test]
fn a_lossless_bridge_whose_remote_side_is_killed_fails_the_run_naming_the_bridge() {
    let dir = TempDir::new("zenoh-kill-lossless");
    let ep = endpoint();
    let name = run_name("zenoh-kl");
    let mut rec = spawn(&[
        "record",
        "--zenoh",
        "--run",
        &name,
        "--topics",
        "nav",
        "--listen",
        &ep,
        "--out",
        &dir.arg("remote"),
    ]);
    let local = dir.arg("local");
    // Paced: 30 s of samples, so the run is still going when the remote side dies.
    let mut launcher = strapsim()
        .args(["run", "straight", "--rate", "200", "--duration", "30", "--realtime", "--record", "nav"])
        .args(["--name", &name, "--out", &local, "--bridge", "nav", "--connect", &ep, "--stall-timeout", "1"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_bytes(&dir.path("remote").join("nav.csv"), 20_000);
    rec.kill().unwrap();
    rec.wait().unwrap();
    let status = wait_with_limit(&mut launcher, Duration::from_secs(60));
    let err = read_stderr(&mut launcher);
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("stage `bridge` (pid "), "{err}");
    assert!(
        err.contains("no Zenoh subscriber for 1.0 s (--stall-timeout); a lossless bridge cannot deliver seq"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert_no_topics_left(&name);
}

#[test]
fn a_tap_bridge_goes_on_when_the_remote_side_dies_and_reports_the_gap_when_it_is_back() {
    let dir = TempDir::new("zenoh-kill-tap");
    let ep = endpoint();
    let name = run_name("zenoh-kt");
    let local = dir.arg("local");
    let mut launcher = strapsim()
        .args(["run", "straight", "--rate", "200", "--duration", "15", "--realtime", "--record", "nav"])
        .args(["--name", &name, "--out", &local])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A tap started by hand; it listens, the remote side connects (and reconnects).
    let mut bridge = spawn(&["bridge", "--run", &name, "--topics", "nav", "--listen", &ep]);
    let remote = |d: &str| {
        spawn(&[
            "record",
            "--zenoh",
            "--run",
            &name,
            "--topics",
            "nav",
            "--connect",
            &ep,
            "--out",
            &dir.arg(d),
        ])
    };
    let mut first = remote("first");
    wait_for_bytes(&dir.path("first").join("nav.csv"), 20_000);
    first.kill().unwrap();
    first.wait().unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let mut second = remote("second");
    let status = wait_with_limit(&mut launcher, Duration::from_secs(60));
    assert!(status.success(), "the chain goes on without the remote side: {}", read_stderr(&mut launcher));
    let log = finish("bridge", &mut bridge);
    assert!(log.contains("tap: congestion control Drop"), "{log}");
    assert!(log.contains("no Zenoh subscriber from seq"), "{log}");
    assert!(log.contains("a Zenoh subscriber is back at seq"), "{log}");
    assert!(log.contains("reached nobody"), "{log}");
    let err = finish("the second remote recorder", &mut second);
    assert!(err.contains("nav: ") && err.contains(", attached after "), "{err}");
    // The local recording is complete: 15 s at 200 Hz and the initial state.
    assert!(succeeds_summary(&dir.path("local")), "the run is complete");
    assert_no_topics_left(&name);
}

fn succeeds_summary(dir: &Path) -> bool {
    let s = summary(dir);
    s["complete"].as_bool() == Some(true) && s["recorded"][0]["rows"].as_u64() == Some(3001)
}

/// The Python with `iceoryx2` and `eclipse-zenoh`: `STRAPSIM_PYTHON` (set by .ci/run, which
/// installs both); without it the test says it did not run (in CI its absence is a failure).
fn python() -> Option<String> {
    match std::env::var("STRAPSIM_PYTHON") {
        Ok(p) if !p.is_empty() => Some(p),
        _ if std::env::var_os("CI").is_some() => panic!("CI must set STRAPSIM_PYTHON"),
        _ => {
            eprintln!(
                "STRAPSIM_PYTHON is not set: the Python Zenoh consumer was not exercised (run .ci/run)"
            );
            None
        }
    }
}

#[test]
fn the_python_zenoh_consumer_receives_every_sample_with_contiguous_sequence_numbers() {
    let Some(py) = python() else { return };
    let dir = TempDir::new("zenoh-python");
    let ep = endpoint();
    let name = run_name("zenoh-py");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/python/zenoh_consumer.py");
    let mut consumer = std::process::Command::new(py)
        .args([script, &name, "--topics", "nav,imu/raw", "--listen", &ep, "--from-start"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let o = run(&[
        "run",
        "demo",
        "--duration",
        "120",
        "--name",
        &name,
        "--out",
        &dir.arg("run"),
        "--record",
        "nav",
        "--bridge",
        "nav,imu/raw",
        "--connect",
        &ep,
    ]);
    succeeds(&o);
    let status = wait_with_limit(&mut consumer, Duration::from_secs(120));
    let mut out = String::new();
    std::io::Read::read_to_string(consumer.stdout.as_mut().unwrap(), &mut out).unwrap();
    let err = read_stderr(&mut consumer);
    assert!(status.success(), "{out}{err}");
    assert!(out.contains("nav: 12001 samples, seq 0..12000, contiguous, end of stream"), "{out}");
    assert!(out.contains("imu/raw: 12000 samples, seq 0..11999, contiguous, end of stream"), "{out}");
}

#[test]
fn the_rust_zenoh_example_follows_a_bridged_run() {
    let dir = TempDir::new("zenoh-example");
    let ep = endpoint();
    let name = run_name("zenoh-ex");
    let exe = std::env::current_exe().unwrap();
    let example = exe.parent().and_then(|d| d.parent()).unwrap().join("examples").join("zenoh_nav");
    let mut child = std::process::Command::new(example)
        .args([&name, &ep])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the example is built with the tests");
    let o = run(&[
        "run",
        "straight",
        "--duration",
        "20",
        "--name",
        &name,
        "--out",
        &dir.arg("run"),
        "--record",
        "nav",
        "--bridge",
        "nav",
        "--listen",
        &ep,
    ]);
    succeeds(&o);
    let status = wait_with_limit(&mut child, Duration::from_secs(60));
    let mut out = String::new();
    std::io::Read::read_to_string(child.stdout.as_mut().unwrap(), &mut out).unwrap();
    assert!(status.success(), "{out}{}", read_stderr(&mut child));
    assert!(out.contains("t =   20.000 s"), "{out}");
    assert!(out.contains("nav samples: 2001, lost: 0 in 0 gaps"), "{out}");
}

#[test]
fn bad_bridge_arguments_are_refused_before_anything_opens() {
    let e = run_err(&["bridge", "--run", "r", "--topics", "nav"]);
    assert!(e.contains("name the other side: --connect tcp/HOST:PORT"), "{e}");
    let e = run_err(&["bridge", "--run", "r", "--topics", "nav", "--connect", "udp/127.0.0.1:7447"]);
    assert!(e.contains("--connect: endpoint `udp/127.0.0.1:7447`: expected tcp/HOST:PORT"), "{e}");
    let e = run_err(&["bridge", "--run", "r", "--topics", "nav", "--listen", "tcp/127.0.0.1:0"]);
    assert!(e.contains("--listen: endpoint `tcp/127.0.0.1:0`"), "{e}");
    let e = run_err(&[
        "bridge",
        "--run",
        "r",
        "--topics",
        "nav",
        "--connect",
        "tcp/127.0.0.1:9",
        "--listen",
        "tcp/127.0.0.1:9",
    ]);
    assert!(e.contains("give one of --connect, --listen and --zenoh-config"), "{e}");
    let e = run_err(&["bridge", "--run", "a/b", "--topics", "nav", "--connect", "tcp/127.0.0.1:9"]);
    assert!(e.contains("`a/b` is not a valid run name"), "{e}");
    let e =
        run_err(&["record", "--run", "r", "--topic", "nav", "--out", "x", "--connect", "tcp/127.0.0.1:9"]);
    assert!(e.contains("are for --zenoh"), "{e}");
    let e = run_err(&["run", "straight", "--bridge", "imu/raw", "--connect", "tcp/127.0.0.1:9"]);
    assert!(e.contains("--bridge: this scenario's chain has no `imu/raw` topic"), "{e}");
    let e = run_err(&["bridge", "--run", "r", "--topics", "nav", "--zenoh-config", "no/such.json5"]);
    assert!(e.contains("no/such.json5: "), "{e}");
}
