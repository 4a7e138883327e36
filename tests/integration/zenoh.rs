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
        "record", "--zenoh", "--run", &name, "--topics", "nav,imu/raw", "--listen", &ep, "--out", &remote,
        "--from-start",
    ]);
    let o = run(&[
        "run", "demo", "--duration", "120", "--name", &name, "--out", &local, "--record", "nav,imu/raw",
        "--bridge", "nav,imu/raw", "--connect", &ep,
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
    assert!(log.contains(&format!("nav: 12002 samples in")), "{log}");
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
        "bridge", "--from-zenoh", "--run", &there, "--zenoh-run", &here, "--topics", "imu/raw", "--listen", &ep,
    ]);
    let local = dir.arg("here");
    let o = run(&[
        "run", "demo", "--duration", "120", "--name", &here, "--out", &local, "--record", "nav", "--bridge",
        "imu/raw", "--connect", &ep,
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
fn bad_bridge_arguments_are_refused_before_anything_opens() {
    let e = run_err(&["bridge", "--run", "r", "--topics", "nav"]);
    assert!(e.contains("name the other side: --connect tcp/HOST:PORT"), "{e}");
    let e = run_err(&["bridge", "--run", "r", "--topics", "nav", "--connect", "udp/127.0.0.1:7447"]);
    assert!(e.contains("--connect: endpoint `udp/127.0.0.1:7447`: expected tcp/HOST:PORT"), "{e}");
    let e = run_err(&["bridge", "--run", "r", "--topics", "nav", "--listen", "tcp/127.0.0.1:0"]);
    assert!(e.contains("--listen: endpoint `tcp/127.0.0.1:0`"), "{e}");
    let e = run_err(&[
        "bridge", "--run", "r", "--topics", "nav", "--connect", "tcp/127.0.0.1:9", "--listen", "tcp/127.0.0.1:9",
    ]);
    assert!(e.contains("give one of --connect, --listen and --zenoh-config"), "{e}");
    let e = run_err(&["bridge", "--run", "a/b", "--topics", "nav", "--connect", "tcp/127.0.0.1:9"]);
    assert!(e.contains("`a/b` is not a valid run name"), "{e}");
    let e = run_err(&["record", "--run", "r", "--topic", "nav", "--out", "x", "--connect", "tcp/127.0.0.1:9"]);
    assert!(e.contains("are for --zenoh"), "{e}");
    let e = run_err(&["run", "straight", "--bridge", "imu/raw", "--connect", "tcp/127.0.0.1:9"]);
    assert!(e.contains("--bridge: this scenario's chain has no `imu/raw` topic"), "{e}");
    let e = run_err(&["bridge", "--run", "r", "--topics", "nav", "--zenoh-config", "no/such.json5"]);
    assert!(e.contains("no/such.json5: "), "{e}");
}
