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

/// `strapsim ARGS`, its stderr piped; stopped if the test fails before it ends.
fn spawn(args: &[&str]) -> Proc {
    Proc::spawn(strapsim().args(args).stdout(Stdio::null()).stderr(Stdio::piped()))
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
fn a_lossless_bridge_ends_cleanly_after_a_receiver_that_has_everything_left() {
    // A receiver leaves once its topics have ended; a lossless bridge of further topics goes on
    // and, at the end of the run, does not wait for that receiver. By hand, so that imu/raw ends
    // and its receiver leaves before nav flows: ins waits for a second nav reader (the local
    // recorder), started only then; the first second of demo (100 samples) fits in the buffers
    // of the links ins does not read yet.
    let dir = TempDir::new("zenoh-left");
    let (ep_nav, ep_imu) = (endpoint(), endpoint());
    let name = run_name("zenoh-left");
    let receiver = |topic: &str, ep: &str, out: &str| {
        let out = dir.arg(out);
        spawn(&[
            "record",
            "--zenoh",
            "--run",
            &name,
            "--topics",
            topic,
            "--listen",
            ep,
            "--out",
            &out,
            "--from-start",
        ])
    };
    let mut nav_rx = receiver("nav", &ep_nav, "remote");
    let mut imu_rx = receiver("imu/raw", &ep_imu, "remote-imu");
    let both = format!("{ep_nav},{ep_imu}");
    let mut bridge =
        spawn(&["bridge", "--lossless", "--run", &name, "--topics", "nav,imu/raw", "--connect", &both]);
    let stage = |s: &str, expect: &str| {
        spawn(&["stage", s, "--scenario", "demo", "--run", &name, "--duration", "1", "--expect", expect])
    };
    let mut ins = stage("ins", "nav=2");
    let mut denoise = stage("denoise", "imu/clean=1");
    let mut imu = stage("imu", "imu/raw=2");
    let mut truth = stage("truth", "imu/ideal=1");
    let err = finish("the imu/raw receiver", &mut imu_rx);
    assert!(err.contains("imu/raw: 100 rows"), "{err}");
    let mut local =
        spawn(&["record", "--run", &name, "--topic", "nav", "--out", &dir.arg("local"), "--from-start"]);
    for (n, c) in [("truth", &mut truth), ("imu", &mut imu), ("denoise", &mut denoise), ("ins", &mut ins)] {
        finish(n, c);
    }
    finish("the local recorder", &mut local);
    let log = finish("bridge --lossless", &mut bridge);
    assert!(log.contains("nav: 102 samples in"), "{log}");
    let err = finish("the nav receiver", &mut nav_rx);
    assert!(err.contains("nav: 101 rows"), "{err}");
    same_file(&dir.path("local").join("nav.csv"), &dir.path("remote").join("nav.csv"));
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
    let mut launcher = Proc::spawn(
        strapsim()
            .args(["run", "straight", "--rate", "200", "--duration", "30", "--realtime", "--record", "nav"])
            .args([
                "--name",
                &name,
                "--out",
                &local,
                "--bridge",
                "nav",
                "--connect",
                &ep,
                "--stall-timeout",
                "1",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::piped()),
    );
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
fn a_lossless_bridge_whose_receiver_never_appears_fails_the_run_saying_what_to_do() {
    // Nothing listens on the endpoint: the bridge waits for a Zenoh subscriber, and the stages
    // upstream of it wait for the bridge to subscribe, sleeping, until the bridge gives up.
    let dir = TempDir::new("zenoh-absent");
    let ep = endpoint();
    let name = run_name("zenoh-absent");
    let local = dir.arg("local");
    let mut launcher = Proc::spawn(
        strapsim()
            .args(["run", "straight", "--duration", "5", "--name", &name, "--out", &local])
            .args(["--bridge", "nav", "--connect", &ep, "--stall-timeout", "1", "--start-timeout", "4"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped()),
    );
    let status = wait_with_limit(&mut launcher, Duration::from_secs(120));
    let err = read_stderr(&mut launcher);
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("stage `bridge` (pid "), "{err}");
    assert!(
        err.contains(&format!(
            "bridge: no Zenoh subscriber of key strapsim/v1/{name}/nav appeared within 4.0 s"
        )),
        "what it waited for, how long: {err}"
    );
    assert!(err.contains("start the receiver first"), "{err}");
    assert!(
        err.contains("--start-timeout (by default the bridge waits the longer of --stall-timeout and 10 s)"),
        "{err}"
    );
    assert!(!err.contains("InternalError") && !err.contains("panicked"), "{err}");
    // The processes that waited for the bridge slept: far less CPU than the wait lasted (each
    // spends 0.02–0.06 s starting, allowed 0.25 s; one that polls every millisecond, as the
    // stages' start barrier once did, uses 20–40 % of the wait, and a waitset left with a
    // pending wake-up, as the recorder's once was, all of it).
    let summary = summary(&dir.path("local"));
    let wall = summary["wall_s"].as_f64().unwrap();
    for stage in summary["stages"].as_array().unwrap() {
        let cpu = stage["cpu_s"].as_f64().unwrap();
        assert!(
            cpu < 0.05 * wall + 0.25,
            "stage {} used {cpu:.1} s of CPU in a {wall:.1} s run: {summary}",
            stage["name"]
        );
    }
    assert_no_topics_left(&name);
}

#[test]
fn a_tap_bridge_goes_on_when_the_remote_side_dies_and_reports_the_gap_when_it_is_back() {
    let dir = TempDir::new("zenoh-kill-tap");
    let ep = endpoint();
    let name = run_name("zenoh-kt");
    let local = dir.arg("local");
    let mut launcher = Proc::spawn(
        strapsim()
            .args(["run", "straight", "--rate", "200", "--duration", "15", "--realtime", "--record", "nav"])
            .args(["--name", &name, "--out", &local])
            .stdout(Stdio::null())
            .stderr(Stdio::piped()),
    );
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
/// A Python that cannot import both fails the test at once (the consumer would fail at start,
/// and the run would wait for it).
fn python() -> Option<String> {
    let py = match std::env::var("STRAPSIM_PYTHON") {
        Ok(p) if !p.is_empty() => p,
        _ if std::env::var_os("CI").is_some() => panic!("CI must set STRAPSIM_PYTHON"),
        _ => {
            eprintln!(
                "STRAPSIM_PYTHON is not set: the Python Zenoh consumer was not exercised (run .ci/run)"
            );
            return None;
        }
    };
    for (module, package) in [("zenoh", "eclipse-zenoh==1.10.2"), ("iceoryx2", "iceoryx2==0.10.0")] {
        let o = std::process::Command::new(&py)
            .args(["-c", &format!("import {module}")])
            .output()
            .unwrap_or_else(|e| panic!("STRAPSIM_PYTHON={py} does not run: {e}"));
        assert!(
            o.status.success(),
            "STRAPSIM_PYTHON={py} cannot import the Python module `{module}`, which \
             examples/python/zenoh_consumer.py needs: install it with `{py} -m pip install {package}` \
             (.ci/run makes a venv with it)\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    Some(py)
}

#[test]
fn the_python_zenoh_consumer_receives_every_sample_with_contiguous_sequence_numbers() {
    let Some(py) = python() else { return };
    let dir = TempDir::new("zenoh-python");
    let ep = endpoint();
    let name = run_name("zenoh-py");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/python/zenoh_consumer.py");
    let mut consumer = Proc::spawn(
        std::process::Command::new(py)
            .args([script, &name, "--topics", "nav,imu/raw", "--listen", &ep, "--from-start"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
    );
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
    let mut child = Proc::spawn(
        std::process::Command::new(example("zenoh_nav"))
            .args([&name, &ep])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
    );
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
    let tap = ["bridge", "--run", "r", "--topics", "nav", "--connect", "tcp/127.0.0.1:9"];
    let e = run_err(&[&tap[..], &["--start-timeout", "3"]].concat());
    assert!(e.contains("--start-timeout is for --lossless"), "{e}");
    let e = run_err(&[&tap[..], &["--lossless", "--start-timeout", "0"]].concat());
    assert!(e.contains("--start-timeout: expected a time in [0.001, 86400] s, found 0"), "{e}");
    let o = run(&["run", "straight", "--start-timeout", "3"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "a usage error: {e}");
    assert!(e.contains("--bridge"), "{e}");
}

/// A file for a child's stderr, read while the child runs.
fn log_file(dir: &TempDir, name: &str) -> (std::path::PathBuf, Stdio) {
    let path = dir.path(name);
    let file = std::fs::File::create(&path).unwrap();
    (path, Stdio::from(file))
}

/// Waits until the text of `path` contains `what` (a guard against hanging, not a timing check).
fn wait_for_line(path: &Path, what: &str, limit: Duration) {
    let start = Instant::now();
    loop {
        let text = std::fs::read_to_string(path).unwrap_or_default();
        if text.contains(what) {
            return;
        }
        assert!(start.elapsed() < limit, "{} never said `{what}`:\n{text}", path.display());
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn receivers_fail_naming_the_key_when_the_sender_is_killed_before_the_end_of_stream() {
    let dir = TempDir::new("zenoh-sender-killed");
    let (ep_rec, ep_in) = (endpoint(), endpoint());
    let here = run_name("zenoh-sk");
    let there = run_name("zenoh-sk-there");
    // The two receivers listen, each on its own endpoint; an idle limit far beyond the guards
    // below, so that only the sender's liveliness can end them.
    let (rec_log, rec_err) = log_file(&dir, "record.log");
    let mut rec = Proc::spawn(
        strapsim()
            .args(["record", "--zenoh", "--run", &here, "--topics", "nav", "--listen", &ep_rec])
            .args(["--out", &dir.arg("remote"), "--idle-timeout-s", "3600"])
            .stdout(Stdio::null())
            .stderr(rec_err),
    );
    // The chain reader the bridge into run `there` waits for (--expect: a chain subscriber).
    let there_out = dir.arg("there");
    let mut local =
        spawn(&["record", "--run", &there, "--topic", "nav", "--out", &there_out, "--from-start"]);
    let (in_log, in_err) = log_file(&dir, "from-zenoh.log");
    let mut into = Proc::spawn(
        strapsim()
            .args(["bridge", "--from-zenoh", "--run", &there, "--zenoh-run", &here, "--topics", "nav"])
            .args(["--listen", &ep_in, "--idle-timeout-s", "3600"])
            .stdout(Stdio::null())
            .stderr(in_err),
    );
    let mut launcher = Proc::spawn(
        strapsim()
            .args(["run", "straight", "--rate", "200", "--duration", "600", "--realtime", "--record", "nav"])
            .args(["--name", &here, "--out", &dir.arg("local")])
            .stdout(Stdio::null())
            .stderr(Stdio::piped()),
    );
    // A tap of the run, linked to both receivers.
    let mut tap =
        spawn(&["bridge", "--run", &here, "--topics", "nav", "--connect", &format!("{ep_rec},{ep_in}")]);
    let key = format!("key strapsim/v1/{here}/nav");
    wait_for_line(
        &rec_log,
        &format!("{key}: the sender is there (strapsim/v1/{here}/@live/nav)"),
        Duration::from_secs(60),
    );
    wait_for_line(&in_log, &format!("{key}: the sender is there"), Duration::from_secs(60));
    wait_for_bytes(&dir.path("remote").join("nav.csv"), 20_000);
    run_kill(tap.id(), "-KILL");
    tap.wait().unwrap();
    let gone = format!(
        "{key}: the sender went away before the end of the stream (its liveliness token strapsim/v1/{here}/@live/nav is gone); the last seq received: "
    );
    for (name, child, log) in
        [("record --zenoh", &mut rec, &rec_log), ("bridge --from-zenoh", &mut into, &in_log)]
    {
        let status = wait_with_limit(child, Duration::from_secs(120));
        let err = std::fs::read_to_string(log).unwrap();
        assert_eq!(status.code(), Some(1), "{name}: {err}");
        assert!(err.contains(&gone), "{name}: {err}");
        assert!(!err.contains("nothing arrived") && !err.contains("panicked"), "{name}: {err}");
    }
    // What arrived is in the file, up to the last seq named, in whole rows.
    let err = std::fs::read_to_string(&rec_log).unwrap();
    let last: u64 = err.split(&gone).nth(1).unwrap().split_whitespace().next().unwrap().parse().unwrap();
    let csv = std::fs::read_to_string(dir.path("remote").join("nav.csv")).unwrap();
    assert!(csv.ends_with('\n'), "the recording ends in a whole row");
    assert!(csv.lines().count() > 10 && last > 10, "{last}");
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "seq").expect("a seq column");
    let last_row: u64 = csv.lines().last().unwrap().split(',').nth(col).unwrap().parse().unwrap();
    assert_eq!(last_row, last, "the last row is the last seq received");
    assert!(
        err.contains("strapsim record: nav: ") && err.contains(" rows -> "),
        "the summary is printed: {err}"
    );
    // The chain does not wait for a tap: stop it.
    run_kill(launcher.id(), "-INT");
    wait_with_limit(&mut launcher, Duration::from_secs(30));
    wait_with_limit(&mut local, Duration::from_secs(30));
    assert_no_topics_left(&here);
    assert_no_topics_left(&there);
}

#[test]
fn a_lossless_bridge_fails_naming_the_key_when_its_receiver_never_confirms_the_end_of_stream() {
    let dir = TempDir::new("zenoh-unconfirmed");
    let ep = endpoint();
    let name = run_name("zenoh-unconf");
    let (rec_log, rec_err) = log_file(&dir, "record.log");
    let mut rec = Proc::spawn(
        strapsim()
            .args(["record", "--zenoh", "--run", &name, "--topics", "nav", "--listen", &ep])
            .args(["--out", &dir.arg("remote")])
            .stdout(Stdio::null())
            .stderr(rec_err),
    );
    // Paced, 3 s: the receiver is stopped once rows arrive, so the rest (a small tail, which
    // the link's buffers hold) is put but cannot be delivered.
    let mut launcher = Proc::spawn(
        strapsim()
            .args(["run", "straight", "--rate", "200", "--duration", "3", "--realtime", "--record", "nav"])
            .args(["--name", &name, "--out", &dir.arg("local"), "--bridge", "nav", "--connect", &ep])
            .args(["--stall-timeout", "2"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped()),
    );
    wait_for_bytes(&dir.path("remote").join("nav.csv"), 20_000);
    run_kill(rec.id(), "-STOP");
    let status = wait_with_limit(&mut launcher, Duration::from_secs(120));
    let err = read_stderr(&mut launcher);
    run_kill(rec.id(), "-KILL");
    rec.wait().unwrap();
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("stage `bridge` (pid "), "{err}");
    assert!(
        err.contains(&format!("bridge: key strapsim/v1/{name}/nav (1 of 1 receiver(s): ")),
        "the key is named: {err}"
    );
    assert!(err.contains("confirm"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let log = std::fs::read_to_string(&rec_log).unwrap();
    assert!(!log.contains("panicked"), "{log}");
    assert_no_topics_left(&name);
}

/// A peer's Zenoh configuration for loopback: one endpoint, no scouting, and a lease and a
/// Block wait long enough for a receiver that the test stops with SIGSTOP.
fn patient_config(dir: &TempDir, name: &str, listen: Option<&str>, connect: Option<&str>) -> String {
    let list = |e: Option<&str>| e.map_or("[]".to_owned(), |e| format!("[\"{e}\"]"));
    dir.write(
        name,
        &format!(
            r#"{{
  mode: "peer",
  listen: {{ endpoints: {} }},
  connect: {{ endpoints: {} }},
  scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},
  transport: {{ link: {{ tx: {{ lease: 600000, queue: {{ congestion_control: {{ block: {{ wait_before_close: 600000000 }} }} }} }} }} }},
}}"#,
            list(listen),
            list(connect)
        ),
    )
}

#[test]
fn a_taps_end_of_stream_is_not_dropped_when_the_link_is_full() {
    let dir = TempDir::new("zenoh-tap-eos");
    let ep = endpoint();
    let name = run_name("zenoh-eos");
    let recv = patient_config(&dir, "recv.json5", Some(&ep), None);
    let send = patient_config(&dir, "send.json5", None, Some(&ep));
    let (rec_log, rec_err) = log_file(&dir, "record.log");
    let mut rec = Proc::spawn(
        strapsim()
            .args(["record", "--zenoh", "--run", &name, "--topics", "nav", "--zenoh-config", &recv])
            .args(["--out", &dir.arg("remote")])
            .stdout(Stdio::null())
            .stderr(rec_err),
    );
    let (tap_log, tap_err) = log_file(&dir, "bridge.log");
    let mut tap = Proc::spawn(
        strapsim()
            .args(["bridge", "--run", &name, "--topics", "nav", "--zenoh-config", &send])
            .stdout(Stdio::null())
            .stderr(tap_err),
    );
    wait_for_line(&rec_log, "the sender is there", Duration::from_secs(60));
    // 1 M nav samples as fast as possible: 120 MB, far more than the link's buffers hold.
    let mut launcher = Proc::spawn(
        strapsim()
            .args(["run", "straight", "--rate", "1000", "--duration", "1000", "--record", "nav"])
            .args(["--format", "raw", "--name", &name, "--out", &dir.arg("local")])
            .stdout(Stdio::null())
            .stderr(Stdio::piped()),
    );
    // Samples reach the receiver (its subscription is in place); then it stops reading.
    wait_for_bytes(&dir.path("remote").join("nav.csv"), 20_000);
    run_kill(rec.id(), "-STOP");
    let status = wait_with_limit(&mut launcher, Duration::from_secs(300));
    assert!(status.success(), "{}", read_stderr(&mut launcher));
    // The tap reaches the end of stream with the link full, and waits for room.
    wait_for_line(&tap_log, "putting the end of stream", Duration::from_secs(120));
    run_kill(rec.id(), "-CONT");
    let status = wait_with_limit(&mut rec, Duration::from_secs(120));
    let err = std::fs::read_to_string(&rec_log).unwrap();
    assert!(status.success(), "the receiver gets the end of stream: {err}");
    assert!(err.contains(", MISSED "), "the link was full, the tap dropped samples: {err}");
    assert!(!err.contains("did not end"), "{err}");
    let status = wait_with_limit(&mut tap, Duration::from_secs(60));
    assert!(status.success(), "{}", std::fs::read_to_string(&tap_log).unwrap());
    assert_no_topics_left(&name);
}

#[test]
fn a_silent_link_ends_a_receiver_after_its_idle_timeout() {
    let dir = TempDir::new("zenoh-idle");
    let name = run_name("zenoh-idle");
    // Nobody sends: with --idle-timeout-s the wait for the first sample is bounded too.
    let o = run(&[
        "record",
        "--zenoh",
        "--run",
        &name,
        "--topics",
        "nav",
        "--listen",
        &endpoint(),
        "--out",
        &dir.arg("remote"),
        "--idle-timeout-s",
        "0.5",
    ]);
    fails_with(
        &o,
        &format!(
            "key strapsim/v1/{name}/nav: nothing arrived for 0.5 s (the idle timeout) since the receiver subscribed; no sample was received"
        ),
    );
    let e =
        run_err(&["record", "--run", "r", "--topic", "nav", "--out", &dir.arg("x"), "--idle-timeout-s", "1"]);
    assert!(e.contains("--idle-timeout-s is for --zenoh"), "{e}");
    let e = run_err(&[
        "bridge",
        "--run",
        "r",
        "--topics",
        "nav",
        "--connect",
        "tcp/127.0.0.1:9",
        "--idle-timeout-s",
        "1",
    ]);
    assert!(e.contains("--idle-timeout-s is for --from-zenoh"), "{e}");
    let e = run_err(&[
        "bridge",
        "--from-zenoh",
        "--run",
        "r",
        "--topics",
        "nav",
        "--connect",
        "tcp/127.0.0.1:9",
        "--idle-timeout-s",
        "0",
    ]);
    assert!(e.contains("--idle-timeout-s: expected a time in [0.001, 86400] s, found 0"), "{e}");
}

#[test]
fn latency_via_zenoh_pins_the_bridge_and_the_bare_publisher() {
    // Pins to CPUs 0 and 1: both must be ours.
    if !owns_cpus_0_and_1() {
        return;
    }
    let dir = TempDir::new("zenoh-latency-pin");
    let mut latency = Proc::spawn(
        strapsim()
            .args([
                "latency",
                "--via",
                "zenoh",
                "--rate",
                "200",
                "--duration",
                "3",
                "--baseline-samples",
                "400",
            ])
            .args([
                "--throughput-samples",
                "2000",
                "--pin",
                "bridge=1,probe=0",
                "--json",
                "--out",
                &dir.arg("lat"),
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
    );
    // Every child that puts on Zenoh (the bare hop's publisher, the bridge) is seen on CPU 1, not
    // where this process (the probe, CPU 0) runs and its children would inherit.
    // The unpinned children (the stages) do not inherit the probe's CPU.
    let mut pinned: Vec<&str> = Vec::new();
    let mut on_probe_cpu: Vec<String> = Vec::new();
    // The Zenoh children in the order they came: the baseline's publisher runs before the
    // real-time bridge and again after it (then the throughput run's bridge, which may come and
    // go between two looks).
    let mut seen: Vec<(u32, &str)> = Vec::new();
    let start = Instant::now();
    while latency.try_wait().unwrap().is_none() && start.elapsed() < Duration::from_secs(300) {
        for (pid, args) in children(latency.id()) {
            if args.contains(" stage ")
                && cpus_allowed(pid).as_deref() == Some("0")
                && !on_probe_cpu.contains(&args)
            {
                on_probe_cpu.push(args.clone());
            }
            let what = if args.contains("bench zenoh-pub") {
                "zenoh-pub"
            } else if args.contains(" bridge ") {
                "bridge"
            } else {
                continue;
            };
            if !seen.iter().any(|&(p, _)| p == pid) {
                seen.push((pid, what));
            }
            if !pinned.contains(&what) && cpus_allowed(pid).as_deref() == Some("1") {
                pinned.push(what);
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = wait_with_limit(&mut latency, Duration::from_secs(300));
    let mut out = String::new();
    std::io::Read::read_to_string(latency.stdout.as_mut().unwrap(), &mut out).unwrap();
    assert!(status.success(), "{}", read_stderr(&mut latency));
    pinned.sort();
    assert_eq!(pinned, ["bridge", "zenoh-pub"]);
    assert!(on_probe_cpu.is_empty(), "unpinned children on the probe's CPU 0: {on_probe_cpu:?}");
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        report["pins"],
        serde_json::json!([{"process": "bridge", "cpu": 1}, {"process": "probe", "cpu": 0}])
    );
    let order: Vec<&str> = seen.iter().map(|&(_, w)| w).collect();
    assert!(order.starts_with(&["zenoh-pub", "bridge", "zenoh-pub"]), "{seen:?}");
    let count = |k: &str| report[k]["count"].as_u64().unwrap();
    assert_eq!(
        [count("bare_zenoh_before_bridge"), count("bare_zenoh_after_bridge"), count("bare_zenoh")],
        [200, 200, 400]
    );
    assert!(report["bare_zenoh_after_bridge_error"].is_null(), "{report}");
}
