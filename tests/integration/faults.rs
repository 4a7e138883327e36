//! Delivery policy and lifecycle: what a consumer that stops reading, a stopped or killed
//! process, and a signal do to a run. Behaviour only: how fast things happen is measured by
//! `strapsim bench faults`, the limits here are hang guards.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{
    TempDir, assert_no_topics_left, children, read_stderr, run_kill, run_name, run_ok, strapsim, summary,
    wait_with_limit,
};

/// Starts `strapsim ARGS` with stdout discarded and stderr piped.
fn spawn(args: &[&str]) -> Child {
    strapsim().args(args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().expect("strapsim starts")
}

/// Waits until `strapsim topics` shows a subscriber with port `port` on `topic` of `run`.
fn wait_for_subscriber(run: &str, topic: &str, port: &str) {
    let start = Instant::now();
    loop {
        let list = run_ok(&["topics"]);
        let mut in_topic = false;
        for line in list.lines() {
            if !line.starts_with(' ') {
                let mut cols = line.split_whitespace();
                in_topic = cols.next() == Some(run) && cols.next() == Some(topic);
            } else if in_topic && line.split_whitespace().next() == Some(port) {
                return;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no subscriber {port} on {topic} of {run}:\n{list}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn assert_same_files(a: &str, b: &str, files: &[&str]) {
    for f in files {
        let x = std::fs::read(Path::new(a).join(f)).unwrap();
        let y = std::fs::read(Path::new(b).join(f)).unwrap();
        assert!(x.len() > 1000, "{f} is nearly empty");
        assert!(x == y, "{f} differs between {a} and {b}");
    }
}

const DEMO_FILES: [&str; 5] = ["truth.csv", "imu_ideal.csv", "imu_raw.csv", "imu_clean.csv", "nav.csv"];

/// The demo flight for 300 s at 20× real time (15 s of wall time), live and as its offline twin:
/// long enough that every process of the run still exists after the pauses a test makes (a
/// paced source catches up at once after a stop, so pauses do not lengthen the run).
fn paced_demo(dir: &TempDir, name: &str) -> (Child, String) {
    paced_demo_at(dir, name, "20")
}

/// [`paced_demo`] at `speed` × real time (300 s of scenario: 15 s of wall time at 20×).
fn paced_demo_at(dir: &TempDir, name: &str, speed: &str) -> (Child, String) {
    let (mut cmd, out) = paced_demo_command(dir, name, speed);
    (cmd.spawn().unwrap(), out)
}

/// The command of [`paced_demo_at`], not started yet, and its run folder.
fn paced_demo_command(dir: &TempDir, name: &str, speed: &str) -> (Command, String) {
    let out = dir.arg("live");
    let args = ["run", "demo", "--duration", "300", "--realtime", "--speed", speed, "--stall-timeout", "1"];
    let mut cmd = strapsim();
    cmd.args(args).args(["--name", name, "--out", &out]).stdout(Stdio::null()).stderr(Stdio::piped());
    (cmd, out)
}

fn offline_demo(dir: &TempDir) -> String {
    let twin = dir.arg("offline");
    run_ok(&["run", "demo", "--duration", "300", "--offline", "--out", &twin]);
    twin
}

#[test]
fn a_tap_that_stops_reading_loses_samples_alone_and_the_chain_output_is_unchanged() {
    let dir = TempDir::new("tap");
    let name = run_name("tap");
    let (mut launcher, live) = paced_demo(&dir, &name);
    let mut tap = spawn(&["record", "--run", &name, "--topic", "imu/ideal", "--out", &dir.arg("tap")]);
    wait_for_subscriber(&name, "imu/ideal", "record");
    // The tap stops reading for a second: its buffer (128 blocks, one sample each in real time)
    // fills in 0.064 s at 2 kHz.
    run_kill(tap.id(), "-STOP");
    std::thread::sleep(Duration::from_secs(1));
    run_kill(tap.id(), "-CONT");
    assert!(
        wait_with_limit(&mut launcher, Duration::from_secs(120)).success(),
        "{}",
        read_stderr(&mut launcher)
    );
    let tap_status = wait_with_limit(&mut tap, Duration::from_secs(60));
    let tap_err = read_stderr(&mut tap);
    assert!(tap_status.success(), "{tap_err}");
    // Its own reader sees the loss as a gap, counted.
    assert!(tap_err.contains("MISSED"), "{tap_err}");
    assert_same_files(&live, &offline_demo(&dir), &DEMO_FILES);
}

#[test]
fn a_lossless_consumer_that_stops_reading_fails_the_run_naming_it() {
    let dir = TempDir::new("stall");
    let name = run_name("stall");
    let out = dir.arg("run");
    let args =
        ["run", "straight", "--rate", "1000", "--duration", "100000", "--record", "nav", "--format", "raw"];
    let mut launcher = strapsim()
        .args(args)
        .args(["--stall-timeout", "1", "--name", &name, "--out", &out])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut consumer =
        spawn(&["record", "--run", &name, "--topic", "nav", "--out", &dir.arg("c"), "--lossless"]);
    wait_for_subscriber(&name, "nav", "lossless/record");
    run_kill(consumer.id(), "-STOP");
    let status = wait_with_limit(&mut launcher, Duration::from_secs(60));
    let stderr = read_stderr(&mut launcher);
    run_kill(consumer.id(), "-KILL");
    let _ = consumer.wait();
    assert_eq!(status.code(), Some(1), "{stderr}");
    let pid = consumer.id().to_string();
    for part in ["stage `ins`", "topic nav", "subscriber `lossless/record`", "pid ", &pid, "stall limit"] {
        assert!(stderr.contains(part), "`{part}` missing from:\n{stderr}");
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
    let s = summary(Path::new(&out));
    assert_eq!(s["complete"], false);
    assert!(s["reason"].as_str().unwrap().contains("lossless/record"), "{s}");
}

#[test]
fn stopping_and_continuing_any_process_of_a_run_leaves_its_outputs_identical() {
    let dir = TempDir::new("sigstop");
    let name = run_name("sigstop");
    // 30 s of wall time: the pauses below take 4 s, and a loaded machine (the whole test suite
    // on 2 cores) may take many seconds to start the five processes; every stage must still be
    // running when its turn comes.
    let (mut launcher, live) = paced_demo_at(&dir, &name, "10");
    // Until the chain flows, every process is stopped and continued again and again, so that
    // some of the pauses fall while it creates its node, services and ports (a SIGCONT then
    // interrupts the call that waits for a service another process is creating). A start-up
    // takes 20–30 such rounds; after 60 the chain is left to start (on a loaded machine the
    // pauses would otherwise slow it without end).
    let nav = Path::new(&live).join("nav.csv");
    let mut rounds = 0;
    wait_until_flowing(&mut launcher, &nav, |stages| {
        if rounds < 60 {
            for &pid in stages {
                // SAFETY: kill has no memory effects; a process that has just exited is no error.
                unsafe { libc::kill(pid as i32, libc::SIGSTOP) };
                std::thread::sleep(Duration::from_millis(2));
                unsafe { libc::kill(pid as i32, libc::SIGCONT) };
            }
            rounds += 1;
        }
    });
    let start = Instant::now();
    // Each process in turn, in chain order; the denoiser long enough (its input buffer holds
    // 128 samples, 0.064 s) for imu to wait past the stall limit (1 s), so that imu's publisher reports the wait
    // and goes on waiting.
    for (stage, pause_ms) in [("truth", 300), ("imu", 300), ("denoise", 2500), ("ins", 300), ("record", 300)]
    {
        // A child just forked shows the launcher's command line until it has exec'd: look for
        // the stage by its own until it appears.
        let pid = loop {
            let found = children(launcher.id()).into_iter().find(|(_, a)| a.contains(&format!(" {stage} ")));
            if let Some((pid, _)) = found {
                break pid;
            }
            if let Some(status) = launcher.try_wait().unwrap() {
                panic!(
                    "the run ended ({status}) before {stage} could be stopped: {}",
                    read_stderr(&mut launcher)
                );
            }
            assert!(start.elapsed() < Duration::from_secs(60), "no {stage} process");
            std::thread::sleep(Duration::from_millis(10));
        };
        run_kill(pid, "-STOP");
        std::thread::sleep(Duration::from_millis(pause_ms));
        run_kill(pid, "-CONT");
    }
    let status = wait_with_limit(&mut launcher, Duration::from_secs(120));
    assert!(status.success(), "{}", read_stderr(&mut launcher));
    let imu_log = std::fs::read_to_string(Path::new(&live).join("logs/imu.log")).unwrap();
    assert!(imu_log.contains("waiting for chain member subscriber `chain/denoise`"), "{imu_log}");
    assert_same_files(&live, &offline_demo(&dir), &DEMO_FILES);
    // How often the start-up pauses hit a creation call (informative: where the pauses fall
    // depends on the scheduler; services/bus/tests/interrupted.rs makes it happen every time).
    let retried: usize = std::fs::read_dir(Path::new(&live).join("logs"))
        .unwrap()
        .map(|e| std::fs::read_to_string(e.unwrap().path()).unwrap())
        .map(|log| log.matches("interrupted by a signal").count())
        .sum();
    eprintln!("{rounds} rounds of stop and continue during start-up; {retried} interrupted call(s) retried");
}

/// The state letter of process `pid` (`/proc/PID/stat`: `R`, `S`, `T` stopped, `Z`, ...), if it
/// exists.
fn process_state(pid: u32) -> Option<char> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    stat.rsplit_once(')')?.1.trim_start().chars().next()
}

/// The process group of a run that a test signals: dropped before [`RunGroup::done`] (a failed
/// assertion), it sends the group SIGTERM and SIGCONT, so that no process goes on or stays
/// stopped.
struct RunGroup(Option<i32>);

impl RunGroup {
    fn signal(&self, signal: libc::c_int) {
        if let Some(pgid) = self.0 {
            // SAFETY: kill has no memory effects; the group is this test's run.
            assert_eq!(unsafe { libc::kill(-pgid, signal) }, 0, "kill(-{pgid}, {signal})");
        }
    }

    fn done(mut self) {
        self.0 = None;
    }
}

impl Drop for RunGroup {
    fn drop(&mut self) {
        if let Some(pgid) = self.0 {
            // SAFETY: as in `signal`; errors (the group has gone) do not matter here.
            unsafe {
                libc::kill(-pgid, libc::SIGTERM);
                libc::kill(-pgid, libc::SIGCONT);
            }
        }
    }
}

#[test]
fn ctrl_z_stops_the_launcher_and_every_stage_and_fg_resumes_the_run_losslessly() {
    use std::os::unix::process::CommandExt;
    let dir = TempDir::new("sigtstp");
    let name = run_name("sigtstp");
    // The run in a process group of its own, as a shell puts a job: the group's SIGTSTP must
    // not stop the test harness. Its parent (this test) is in another group of the same
    // session, so the group is not orphaned and the kernel delivers its stop signals.
    let (mut cmd, live) = paced_demo_command(&dir, &name, "20");
    let mut launcher = cmd.process_group(0).spawn().unwrap();
    let group = RunGroup(Some(launcher.id() as i32));
    let nav = Path::new(&live).join("nav.csv");
    wait_until_flowing(&mut launcher, &nav, |_| ());
    let mut pids = vec![launcher.id()];
    pids.extend(stage_pids(launcher.id()));
    // Ctrl-Z: SIGTSTP to the foreground group. Each process stops (iceoryx2 catches SIGTSTP
    // and would ignore it: every process of the run would go on).
    group.signal(libc::SIGTSTP);
    let stopped = Instant::now();
    loop {
        let states: Vec<_> = pids.iter().map(|&p| (p, process_state(p))).collect();
        if states.iter().all(|(_, s)| *s == Some('T')) {
            break;
        }
        // A hang guard: the kernel stops a process as soon as the signal is delivered.
        assert!(stopped.elapsed() < Duration::from_secs(30), "not every process stopped: {states:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
    // Stopped for 2 s: past the stall limit (1 s) of every publisher, and nothing is written.
    let rows = std::fs::metadata(&nav).unwrap().len();
    std::thread::sleep(Duration::from_secs(2));
    assert_eq!(std::fs::metadata(&nav).unwrap().len(), rows, "nav.csv grew while the run was stopped");
    assert!(pids.iter().all(|&p| process_state(p) == Some('T')), "a process of the run went on");
    // fg: SIGCONT to the group. The launcher does not take its stopped stages for failed or
    // stalled ones; the run completes as its offline twin.
    group.signal(libc::SIGCONT);
    let status = wait_with_limit(&mut launcher, Duration::from_secs(120));
    let stderr = read_stderr(&mut launcher);
    group.done();
    assert!(status.success(), "{stderr}");
    assert_same_files(&live, &offline_demo(&dir), &DEMO_FILES);
    assert_eq!(summary(Path::new(&live))["complete"], true);
}

#[test]
fn ctrl_backslash_ends_the_launcher_and_every_stage_and_the_name_can_be_used_again() {
    use std::os::unix::process::{CommandExt, ExitStatusExt};
    let dir = TempDir::new("sigquit");
    let name = run_name("sigquit");
    let out = dir.arg("run");
    let args =
        ["run", "demo", "--rate", "1000", "--duration", "100000", "--record", "nav", "--format", "raw"];
    let mut cmd = strapsim();
    cmd.args(args).args(["--name", &name, "--out", &out]).stdout(Stdio::null()).stderr(Stdio::piped());
    // SAFETY: between fork and exec only setrlimit, which is async-signal-safe. No core files:
    // SIGQUIT's default writes one into the working directory where core dumps are enabled.
    unsafe {
        cmd.pre_exec(|| {
            let none = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
            libc::setrlimit(libc::RLIMIT_CORE, &none);
            Ok(())
        });
    }
    let mut launcher = cmd.process_group(0).spawn().unwrap();
    let group = RunGroup(Some(launcher.id() as i32));
    let nav = Path::new(&out).join("nav.raw");
    wait_until_flowing(&mut launcher, &nav, |_| ());
    let stages = stage_pids(launcher.id());
    // Ctrl-\: SIGQUIT to the foreground group (iceoryx2 catches it and would ignore it).
    group.signal(libc::SIGQUIT);
    let status = wait_with_limit(&mut launcher, Duration::from_secs(30));
    assert_eq!(status.signal(), Some(libc::SIGQUIT), "{status}: {}", read_stderr(&mut launcher));
    assert_all_exit(&stages, "SIGQUIT");
    group.done();
    run_ok(&["run", "straight", "--duration", "5", "--name", &name, "--out", &dir.arg("again")]);
    assert_no_topics_left(&name);
}

/// Waits until none of `pids` exists any more.
fn assert_all_exit(pids: &[u32], what: &str) {
    let start = Instant::now();
    while pids.iter().any(|p| Path::new(&format!("/proc/{p}")).exists()) {
        // Zombies of the killed launcher's children are reaped by init; a zombie has exited.
        let alive: Vec<_> = pids
            .iter()
            .filter(|p| {
                std::fs::read_to_string(format!("/proc/{p}/stat"))
                    .is_ok_and(|s| s.rsplit_once(')').is_some_and(|(_, r)| !r.trim_start().starts_with('Z')))
            })
            .collect();
        if alive.is_empty() {
            return;
        }
        assert!(start.elapsed() < Duration::from_secs(20), "{what}: processes {alive:?} still run");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn the_stages_die_with_their_launcher_and_the_name_can_be_used_again() {
    let dir = TempDir::new("kill-launcher");
    for (signal, after_ms) in [("-KILL", 300), ("-KILL", 1000), ("-KILL", 2000), ("-HUP", 1000)] {
        let name = run_name(&format!("launcher{after_ms}{signal}"));
        let out = dir.arg(&format!("run{after_ms}{signal}"));
        let args =
            ["run", "demo", "--rate", "1000", "--duration", "100000", "--record", "nav", "--format", "raw"];
        let mut launcher = spawn(&[&args[..], &["--name", &name, "--out", &out]].concat());
        std::thread::sleep(Duration::from_millis(after_ms));
        let stages = stage_pids(launcher.id());
        run_kill(launcher.id(), signal);
        let _ = launcher.wait();
        assert_all_exit(&stages, &format!("{signal} after {after_ms} ms"));
        // The same name again: a short run that completes.
        run_ok(&[
            "run",
            "straight",
            "--duration",
            "5",
            "--name",
            &name,
            "--out",
            &dir.arg(&format!("again{after_ms}{signal}")),
        ]);
        assert_no_topics_left(&name);
    }
}

/// Every line of a CSV file ends with a newline and has the header's number of columns.
fn assert_complete_rows(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(text.ends_with('\n'), "{} ends in a partial row", path.display());
    let mut lines = text.lines();
    let columns = lines.next().expect("a header").split(',').count();
    let mut n = 0;
    for l in lines {
        assert_eq!(l.split(',').count(), columns, "{}: partial row `{l}`", path.display());
        n += 1;
    }
    assert!(n > 0, "{} has no rows", path.display());
}

/// Sends SIGINT to `child` once `ready` holds, and returns its exit status.
fn interrupt(child: &mut Child, ready: impl Fn() -> bool) -> std::process::ExitStatus {
    let start = Instant::now();
    while !ready() {
        assert!(start.elapsed() < Duration::from_secs(60), "never got ready");
        std::thread::sleep(Duration::from_millis(10));
    }
    run_kill(child.id(), "-INT");
    wait_with_limit(child, Duration::from_secs(20))
}

fn has_rows(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| m.len() > 100_000)
}

/// The pids of the launcher's children (its stages).
fn stage_pids(launcher: u32) -> Vec<u32> {
    children(launcher).into_iter().map(|(p, _)| p).collect()
}

/// Waits until the launcher runs its five stages and `output` has rows (the chain flows),
/// calling `each_poll` with the stages' pids at every poll. Fails if the run ends first, and
/// after 120 s (a guard against hanging, not a timing).
fn wait_until_flowing(launcher: &mut Child, output: &Path, mut each_poll: impl FnMut(&[u32])) {
    let start = Instant::now();
    loop {
        let stages = stage_pids(launcher.id());
        if stages.len() >= 5 && has_rows(output) {
            return;
        }
        if let Some(status) = launcher.try_wait().unwrap() {
            panic!("the run ended ({status}) before it flowed: {}", read_stderr(launcher));
        }
        assert!(start.elapsed() < Duration::from_secs(120), "the chain did not start");
        each_poll(&stages);
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn sigint_stops_every_mode_with_status_130_and_complete_rows() {
    let dir = TempDir::new("sigint-modes");
    for mode in ["live", "realtime", "offline"] {
        let name = run_name(&format!("int-{mode}"));
        let out = dir.arg(mode);
        let mut args =
            vec!["run", "demo", "--rate", "1000", "--duration", "100000", "--name", &name, "--out", &out];
        match mode {
            "realtime" => args.extend(["--realtime", "--speed", "2"]),
            "offline" => args.push("--offline"),
            _ => {}
        }
        let mut launcher = spawn(&args);
        let nav = Path::new(&out).join("nav.csv");
        let status = interrupt(&mut launcher, || has_rows(&nav));
        let stderr = read_stderr(&mut launcher);
        assert_eq!(status.code(), Some(130), "{mode}: {stderr}");
        assert!(stderr.contains("interrupted by SIGINT"), "{mode}: {stderr}");
        for f in DEMO_FILES {
            assert_complete_rows(&Path::new(&out).join(f));
        }
        let s = summary(Path::new(&out));
        assert_eq!(s["complete"], false, "{mode}");
        assert_eq!(s["reason"], "interrupted by SIGINT", "{mode}");
        assert_no_topics_left(&name);
    }
    // A standalone real-time truth, and a recorder attached to a run.
    let name = run_name("int-truth");
    let mut truth = spawn(&[
        "truth",
        "demo",
        "--live",
        "--run",
        &name,
        "--expect",
        "imu/ideal=0,truth=0",
        "--realtime",
        "--rate",
        "1000",
    ]);
    let mut rec = spawn(&["record", "--run", &name, "--topic", "imu/ideal,truth", "--out", &dir.arg("rec")]);
    let recorded = dir.path("rec").join("imu_ideal.csv");
    let status = interrupt(&mut rec, || std::fs::metadata(&recorded).is_ok_and(|m| m.len() > 10_000));
    assert_eq!(status.code(), Some(130), "record: {}", read_stderr(&mut rec));
    assert_complete_rows(&recorded);
    let status = interrupt(&mut truth, || true);
    assert_eq!(status.code(), Some(130), "truth: {}", read_stderr(&mut truth));
}
