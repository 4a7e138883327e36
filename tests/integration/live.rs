//! The live chain: real processes over real iceoryx2 shared memory. Every test uses its own run
//! name, so tests run in parallel without seeing each other's samples.

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use crate::common::{
    Proc, TempDir, assert_no_topics_left, children, cpus_allowed, owns_cpus_0_and_1, read_stderr, run,
    run_err, run_kill, run_name, run_ok, sched_of, start_flowing_run, strapsim, summary, wait_with_limit,
};

#[test]
fn run_launches_one_process_per_stage_and_writes_the_run_folder() {
    let dir = TempDir::new("run-processes");
    let name = run_name("processes");
    let out = dir.arg("run");
    let mut launcher = strapsim()
        .args(["run", "demo", "--rate", "1000", "--duration", "300", "--name", &name, "--out", &out])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("launcher starts");
    // While it runs: the stages are separate child processes of the launcher.
    let mut seen = Vec::new();
    let start = Instant::now();
    while seen.len() < 5 && start.elapsed() < Duration::from_secs(60) {
        for (pid, args) in children(launcher.id()) {
            let stage = ["truth", "imu", "denoise", "ins", "record"]
                .into_iter()
                .find(|s| args.contains(&format!(" {s} ")));
            if let Some(stage) = stage
                && !seen.iter().any(|(p, _)| *p == pid)
            {
                seen.push((pid, stage));
            }
        }
        if launcher.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let status = wait_with_limit(&mut launcher, Duration::from_secs(120));
    assert!(status.success(), "strapsim run failed");
    let mut stages: Vec<&str> = seen.iter().map(|(_, s)| *s).collect();
    stages.sort();
    assert_eq!(stages, ["denoise", "imu", "ins", "record", "truth"], "seen while running: {seen:?}");
    let s = summary(Path::new(&out));
    let pids: Vec<u64> =
        s["stages"].as_array().unwrap().iter().map(|st| st["pid"].as_u64().unwrap()).collect();
    assert_eq!(pids.len(), 5);
    for (pid, _) in &seen {
        assert!(pids.contains(&u64::from(*pid)), "ps saw pid {pid}, summary has {pids:?}");
        assert_ne!(*pid, launcher.id());
    }
    assert_eq!(s["mode"], "live");
    assert_eq!(s["samples"], 300_000);
    for f in [
        "truth.csv",
        "imu_ideal.csv",
        "imu_raw.csv",
        "imu_clean.csv",
        "nav.csv",
        "scenario.toml",
        "summary.json",
        "summary.txt",
    ] {
        assert!(Path::new(&out).join(f).exists(), "{f} missing from the run folder");
    }
    assert_eq!(s["ins_errors"]["rows_matched"], 300_001);
    assert_no_topics_left(&name);
}

#[test]
fn live_and_offline_runs_write_byte_identical_files() {
    let dir = TempDir::new("twin");
    let (live, offline) = (dir.arg("live"), dir.arg("offline"));
    // The demo's chain has every stage: truth, imu (seeded errors), denoise (block wavelet), ins.
    run_ok(&["run", "demo", "--name", &run_name("twin"), "--out", &live]);
    run_ok(&["run", "demo", "--offline", "--out", &offline]);
    for f in ["truth.csv", "imu_ideal.csv", "imu_raw.csv", "imu_clean.csv", "nav.csv"] {
        let a = std::fs::read(Path::new(&live).join(f)).unwrap();
        let b = std::fs::read(Path::new(&offline).join(f)).unwrap();
        assert!(a.len() > 1000, "{f} is nearly empty");
        assert!(a == b, "{f} differs between the live and the offline run");
    }
}

#[test]
fn standalone_live_stages_take_their_seed_flags() {
    // `imu --live --seed` and `gnss --live --seed` used to run on the scenario's seed.
    let dir = TempDir::new("live-seed");
    let name = run_name("live-seed");
    let live = dir.arg("live");
    let common = ["--live", "--run", &name, "--duration", "3"];
    let mut truth = strapsim()
        .args(["truth", "aided", "--expect", "imu/ideal=1,truth=1"])
        .args(common)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut imu = strapsim()
        .args(["imu", "--scenario", "aided", "--seed", "7", "--expect", "imu/raw=1"])
        .args(common)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut gnss = strapsim()
        .args(["gnss", "--scenario", "aided", "--seed", "7", "--live", "--run", &name, "--expect", "gnss=1"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let rec = run(&["record", "--run", &name, "--topic", "imu/raw,gnss", "--out", &live, "--from-start"]);
    for (stage, child) in [("truth", &mut truth), ("imu", &mut imu), ("gnss", &mut gnss)] {
        let status = wait_with_limit(child, Duration::from_secs(120));
        assert!(status.success(), "{stage}: {}", read_stderr(child));
    }
    assert!(rec.status.success(), "record: {}", String::from_utf8_lossy(&rec.stderr));
    let offline = dir.arg("offline");
    run_ok(&[
        "run",
        "aided",
        "--offline",
        "--seed",
        "7",
        "--duration",
        "3",
        "--record",
        "imu/raw,gnss",
        "--out",
        &offline,
    ]);
    let default_seed = dir.arg("default-seed");
    run_ok(&[
        "run",
        "aided",
        "--offline",
        "--duration",
        "3",
        "--record",
        "imu/raw,gnss",
        "--out",
        &default_seed,
    ]);
    for f in ["imu_raw.csv", "gnss.csv"] {
        let a = std::fs::read(Path::new(&live).join(f)).unwrap();
        let b = std::fs::read(Path::new(&offline).join(f)).unwrap();
        let c = std::fs::read(Path::new(&default_seed).join(f)).unwrap();
        assert!(a.len() > 200, "{f} is nearly empty");
        assert!(a == b, "{f}: the live stage with --seed 7 differs from `run --offline --seed 7`");
        assert!(b != c, "{f}: seed 7 and the scenario's seed give the same file");
    }
    assert_no_topics_left(&name);
}

#[test]
fn two_runs_at_the_same_time_keep_their_samples_apart() {
    let dir = TempDir::new("two-runs");
    let (a, b) = (dir.arg("a"), dir.arg("b"));
    let spawn = |scenario: &str, name: String, out: &str| {
        strapsim()
            .args(["run", scenario, "--rate", "500", "--name", &name, "--out", out])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    };
    let mut ra = spawn("turn180", run_name("two-a"), &a);
    let mut rb = spawn("straight", run_name("two-b"), &b);
    assert!(wait_with_limit(&mut ra, Duration::from_secs(120)).success());
    assert!(wait_with_limit(&mut rb, Duration::from_secs(120)).success());
    for (scenario, out) in [("turn180", &a), ("straight", &b)] {
        let twin = dir.arg(&format!("{scenario}-offline"));
        run_ok(&["run", scenario, "--rate", "500", "--offline", "--out", &twin]);
        for f in ["truth.csv", "nav.csv"] {
            let live = std::fs::read(Path::new(out).join(f)).unwrap();
            let off = std::fs::read(Path::new(&twin).join(f)).unwrap();
            assert!(live == off, "{scenario}: {f} of the concurrent run differs from its offline twin");
        }
    }
}

#[test]
fn ten_million_samples_pass_the_chain_without_a_gap() {
    // truth → ins → recorder at 1 kHz for 10 000 s: 10 M IMU samples. The INS checks the
    // sequence of its input and the run's recorder that of nav: any gap, reorder or duplicate
    // fails the run. The file must hold every nav sample.
    let dir = TempDir::new("lossless");
    let out = dir.arg("run");
    let name = run_name("lossless");
    run_ok(&[
        "run",
        "straight",
        "--rate",
        "1000",
        "--duration",
        "10000",
        "--record",
        "nav",
        "--format",
        "raw",
        "--name",
        &name,
        "--out",
        &out,
    ]);
    let s = summary(Path::new(&out));
    assert_eq!(s["samples"], 10_000_000);
    let rows = s["recorded"][0]["rows"].as_u64().unwrap();
    assert_eq!(rows, 10_000_001, "initial state plus one nav sample per IMU sample");
    let len = std::fs::metadata(Path::new(&out).join("nav.raw")).unwrap().len();
    assert_eq!(len, 64 + 10_000_001 * 120);
    for log in ["ins", "record"] {
        let text = std::fs::read_to_string(Path::new(&out).join(format!("logs/{log}.log"))).unwrap();
        assert!(!text.contains("gap") && !text.contains("error"), "{log}: {text}");
    }
    eprintln!("lossless: {} samples/s through truth → ins → recorder", s["throughput_samples_per_s"]);
}

#[test]
fn a_killed_stage_stops_the_run_and_is_named_and_the_next_run_works() {
    let dir = TempDir::new("kill-stage");
    let name = run_name("kill");
    let out = dir.arg("run");
    let mut launcher = start_flowing_run(&name, &out, 100000, Stdio::piped());
    // The chain flows: kill -9 the INS.
    let ins = children(launcher.id()).into_iter().find(|(_, a)| a.contains(" ins ")).expect("an ins process");
    let killed_at = Instant::now();
    run_kill(ins.0, "-KILL");
    let status = wait_with_limit(&mut launcher, Duration::from_secs(20));
    let took = killed_at.elapsed();
    let stderr = read_stderr(&mut launcher);
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("stage `ins`") && stderr.contains("signal 9 (SIGKILL)"), "{stderr}");
    eprintln!("launcher exited {took:?} after the kill");
    assert_no_topics_left(&name);
    // The next run starts and completes normally.
    let next = dir.arg("next");
    run_ok(&["run", "straight", "--duration", "20", "--name", &run_name("after-kill"), "--out", &next]);
    assert_eq!(summary(Path::new(&next))["samples"], 2000);
}

#[test]
fn a_killed_attached_recorder_does_not_stall_the_chain() {
    let dir = TempDir::new("kill-recorder");
    let name = run_name("kill-rec");
    let out = dir.arg("run");
    let mut launcher = start_flowing_run(&name, &out, 3000, Stdio::null());
    // A user's recorder attaches to the running chain ...
    let mut tap = strapsim()
        .args(["record", "--run", &name, "--topic", "truth,nav", "--out", &dir.arg("tap")])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    // ... and dies without a word.
    run_kill(tap.id(), "-KILL");
    let _ = tap.wait();
    let status = wait_with_limit(&mut launcher, Duration::from_secs(120));
    assert!(status.success(), "the run did not complete after its tap was killed");
    assert_eq!(summary(Path::new(&out))["samples"], 3_000_000);
}

#[test]
fn a_late_recorder_reports_what_it_missed() {
    let dir = TempDir::new("late-recorder");
    let name = run_name("late");
    let out = dir.arg("run");
    let mut launcher = start_flowing_run(&name, &out, 2000, Stdio::null());
    let tap = dir.arg("tap");
    let rec = run(&["record", "--run", &name, "--topic", "nav", "--out", &tap, "--lossless"]);
    let stderr = String::from_utf8_lossy(&rec.stderr);
    assert!(rec.status.success(), "{stderr}");
    assert!(stderr.contains("attached after"), "{stderr}");
    assert!(!stderr.contains("MISSED"), "a lossless recorder misses nothing after attaching: {stderr}");
    assert!(wait_with_limit(&mut launcher, Duration::from_secs(120)).success());
    // What it recorded is exactly the tail of the run's own recording.
    let own = std::fs::read_to_string(Path::new(&out).join("summary.json")).unwrap();
    assert!(own.contains("nav.raw"));
    let tail = std::fs::read_to_string(Path::new(&tap).join("nav.csv")).unwrap();
    assert!(tail.lines().count() > 10);
    assert!(tail.lines().last().unwrap().starts_with("2000000,2000.0,"), "{}", tail.lines().last().unwrap());
}

#[test]
fn interrupting_the_launcher_stops_every_stage_and_leaves_no_topics() {
    let dir = TempDir::new("sigint");
    let name = run_name("sigint");
    let out = dir.arg("run");
    let mut launcher = start_flowing_run(&name, &out, 100000, Stdio::piped());
    let stages: Vec<u32> = children(launcher.id()).into_iter().map(|(p, _)| p).collect();
    assert_eq!(stages.len(), 3, "straight has truth, ins and the recorder");
    run_kill(launcher.id(), "-INT");
    let status = wait_with_limit(&mut launcher, Duration::from_secs(20));
    let stderr = read_stderr(&mut launcher);
    assert!(!status.success());
    assert!(stderr.contains("interrupted"), "{stderr}");
    for pid in stages {
        assert!(!Path::new(&format!("/proc/{pid}")).exists(), "stage {pid} still runs");
    }
    assert_no_topics_left(&name);
}

#[test]
fn a_real_time_run_publishes_every_sample_and_reports_its_pacing() {
    // Behaviour only: every sample arrives, the pacing statistics exist and count all samples.
    // Timing figures are the benchmark's business (`strapsim latency`).
    let dir = TempDir::new("realtime");
    let out = dir.arg("run");
    run_ok(&[
        "run",
        "straight",
        "--realtime",
        "--rate",
        "200",
        "--duration",
        "2",
        "--name",
        &run_name("rt"),
        "--out",
        &out,
    ]);
    let s = summary(Path::new(&out));
    assert_eq!(s["samples"], 400);
    assert_eq!(s["pacing"]["schema"], "strapsim.pacing/1");
    assert_eq!(s["pacing"]["samples"], 400);
    assert!(s["pacing"]["deadline_misses"].as_u64().is_some());
    let twin = dir.arg("offline");
    run_ok(&["run", "straight", "--rate", "200", "--duration", "2", "--offline", "--out", &twin]);
    for f in ["truth.csv", "nav.csv"] {
        let a = std::fs::read(Path::new(&out).join(f)).unwrap();
        let b = std::fs::read(Path::new(&twin).join(f)).unwrap();
        assert!(a == b, "{f}: real-time pacing changed the data");
    }
}

#[test]
fn the_latency_test_reports_every_hop_with_no_sample_lost() {
    let dir = TempDir::new("latency");
    let out = dir.arg("run");
    let plot = dir.arg("latency.svg");
    let text = run_ok(&[
        "latency",
        "demo",
        "--rate",
        "200",
        "--duration",
        "2",
        "--baseline-samples",
        "200",
        "--json",
        "--plot",
        &plot,
        "--out",
        &out,
    ]);
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["schema"], "strapsim.latency/1");
    assert_eq!(v["samples_lost"], 0);
    assert_eq!(v["baseline"]["count"], 200);
    // Half of the baseline before the chain, half after it.
    assert_eq!(v["baseline_before_chain"]["count"], 100);
    assert_eq!(v["baseline_after_chain"]["count"], 100);
    assert_eq!(v["baseline_after_chain_error"], serde_json::Value::Null);
    let hops: Vec<&str> = v["hops"].as_array().unwrap().iter().map(|h| h["name"].as_str().unwrap()).collect();
    assert_eq!(hops, ["imu", "denoise", "ins", "probe"]);
    // Every sample of every hop was measured, but the block denoiser's last outputs, which the
    // end of the stream flushed without a completing input, in its hop and in the hops after
    // it (a burst, not a real-time hop), and ins's initial state, in its hop and the probe's
    // (published as ins starts, before the stream); its delay is reported apart.
    assert_eq!(v["algorithmic_delay_samples"], 112);
    for h in v["hops"].as_array().unwrap() {
        let n = h["latency"]["count"].as_u64().unwrap();
        let (want, left_out) = match h["name"].as_str().unwrap() {
            "imu" => (400, 0),
            "denoise" => (400 - 112, 112),
            "ins" => (400 - 112, 113),
            "probe" => (400 - 112, 113),
            other => panic!("hop {other}"),
        };
        assert_eq!((n, h["left_out"].as_u64().unwrap()), (want, left_out), "{}", h["name"]);
    }
    assert_eq!(v["pacing"]["samples"], 400);
    // Beyond the delay: measured from truth's publish of the completing input, so well under
    // the 112 samples (560 ms at 200 Hz) of end to end.
    let beyond = &v["end_to_end_beyond_delay"];
    assert_eq!(beyond["count"], 400 - 112);
    let e2e = v["end_to_end"]["p50_us"].as_f64().unwrap();
    assert!(e2e > 112.0 / 200.0 * 1e6, "{e2e}");
    assert!(beyond["p50_us"].as_f64().unwrap() < e2e - 500_000.0, "{beyond}");
    assert_eq!(v["rt_priority"], serde_json::Value::Null);
    let svg = std::fs::read_to_string(&plot).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("end to end") && svg.contains("bare hop"));
}

#[test]
fn latency_pins_its_stages_and_probe_and_leaves_the_others_on_every_cpu() {
    if !owns_cpus_0_and_1() {
        return;
    }
    let ours = cpus_allowed(std::process::id()).unwrap();
    let dir = TempDir::new("latency-pin");
    // The baseline's subscriber runs where ins does (CPU 1), the probe too: neither placement
    // may leak into the stages spawned after.
    let mut latency = Proc::spawn(
        strapsim()
            .args(["latency", "--rate", "200", "--duration", "3", "--baseline-samples", "400"])
            .args(["--pin", "ins=1,probe=1", "--json", "--out", &dir.arg("lat")])
            .stdout(Stdio::null())
            .stderr(Stdio::piped()),
    );
    // Each stage with the CPUs it was seen allowed on, and what ran in turn: the baseline's
    // publisher, the chain.
    let mut seen: Vec<(String, String)> = Vec::new();
    let mut phases: Vec<&str> = Vec::new();
    let start = Instant::now();
    while latency.try_wait().unwrap().is_none() && start.elapsed() < Duration::from_secs(300) {
        let now = children(latency.id());
        let phase = if now.iter().any(|(_, a)| a.contains(" hop-pub ")) {
            Some("baseline")
        } else if now.iter().any(|(_, a)| a.contains(" stage ")) {
            Some("chain")
        } else {
            None
        };
        if let Some(p) = phase
            && phases.last() != Some(&p)
        {
            phases.push(p);
        }
        for (pid, args) in now {
            let stage = if args.contains(" hop-pub ") {
                "baseline publisher"
            } else if let Some(stage) = args.split_once(" stage ").and_then(|(_, a)| a.split(' ').next()) {
                stage
            } else {
                continue;
            };
            if let Some(cpus) = cpus_allowed(pid)
                && !seen.iter().any(|(s, c)| s == stage && *c == cpus)
            {
                seen.push((stage.to_owned(), cpus));
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = wait_with_limit(&mut latency, Duration::from_secs(300));
    assert!(status.success(), "{}", read_stderr(&mut latency));
    seen.sort();
    // The publisher of the baseline's second part does not inherit the probe's CPU either.
    assert_eq!(
        seen,
        [
            ("baseline publisher".to_owned(), ours.clone()),
            ("ins".to_owned(), "1".to_owned()),
            ("truth".to_owned(), ours)
        ]
    );
    assert_eq!(
        phases,
        ["baseline", "chain", "baseline"],
        "half of the baseline before the chain, half after"
    );
}

/// Whether a command's error says that SCHED_FIFO is not permitted here (a test of
/// --rt-priority checks that message and stops where the machine allows no real-time policy).
fn fifo_not_permitted(stderr: &str) -> bool {
    let refused = stderr.contains("cannot run under SCHED_FIFO priority")
        && stderr.contains("needs root, CAP_SYS_NICE or `ulimit -r`");
    if refused {
        eprintln!("skipped: this machine refuses SCHED_FIFO to the tests:\n{stderr}");
    }
    refused
}

#[test]
fn rt_priority_runs_each_stage_one_above_its_producer_and_the_recorder_normally() {
    let dir = TempDir::new("rt-priority");
    let mut run = Proc::spawn(
        strapsim()
            .args(["run", "demo", "--realtime", "--rate", "200", "--duration", "3", "--record", "nav"])
            .args(["--rt-priority", "20", "--out", &dir.arg("run")])
            .stdout(Stdio::null())
            .stderr(Stdio::piped()),
    );
    // (process, policy, priority) as seen while it runs.
    let mut seen: Vec<(String, u32, u32)> = Vec::new();
    let start = Instant::now();
    while run.try_wait().unwrap().is_none() && start.elapsed() < Duration::from_secs(300) {
        for (pid, args) in children(run.id()) {
            let name = match args.split_once(" stage ") {
                Some((_, a)) => a.split(' ').next().unwrap_or_default(),
                None if args.contains(" record ") => "record",
                None => continue,
            };
            if let Some((policy, prio)) = sched_of(pid)
                && !seen.iter().any(|(s, _, _)| s == name)
            {
                seen.push((name.to_owned(), policy, prio));
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = wait_with_limit(&mut run, Duration::from_secs(300));
    let stderr = read_stderr(&mut run);
    if !status.success() && fifo_not_permitted(&stderr) {
        return;
    }
    assert!(status.success(), "{stderr}");
    seen.sort();
    let fifo = |name: &str, prio| (name.to_owned(), 1, prio);
    // truth → imu → denoise → ins, the recorder under the normal scheduler.
    let want = [
        fifo("denoise", 22),
        fifo("imu", 21),
        fifo("ins", 23),
        ("record".to_owned(), 0, 0),
        fifo("truth", 20),
    ];
    assert_eq!(seen, want);
}

#[test]
fn the_latency_test_runs_its_baseline_and_chain_under_rt_priority() {
    let dir = TempDir::new("latency-rt");
    let o = run(&[
        "latency",
        "--rate",
        "200",
        "--duration",
        "1",
        "--baseline-samples",
        "100",
        "--rt-priority",
        "10",
        "--json",
        "--out",
        &dir.arg("run"),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    if !o.status.success() && fifo_not_permitted(&stderr) {
        return;
    }
    assert!(o.status.success(), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["rt_priority"], 10);
    assert_eq!(v["samples_lost"], 0);
    assert_eq!(v["baseline"]["count"], 100);
    let ins = std::fs::read_to_string(dir.path("run/logs/ins.log")).unwrap();
    assert!(ins.contains("200 samples in"), "{ins}");
}

#[test]
fn a_termination_signal_during_the_latency_baseline_stops_its_publisher_too() {
    let dir = TempDir::new("latency-term");
    let mut latency = Proc::spawn(
        strapsim()
            .args(["latency", "--rate", "200", "--duration", "1", "--baseline-samples", "1000"])
            .args(["--out", &dir.arg("run")])
            .stdout(Stdio::null())
            .stderr(Stdio::piped()),
    );
    let start = Instant::now();
    let publisher = loop {
        if let Some((pid, _)) = children(latency.id()).into_iter().find(|(_, a)| a.contains(" hop-pub ")) {
            break pid;
        }
        assert!(start.elapsed() < Duration::from_secs(120), "no baseline publisher started");
        std::thread::sleep(Duration::from_millis(20));
    };
    std::thread::sleep(Duration::from_millis(300));
    run_kill(latency.id(), "-TERM");
    // Before, the subscriber stopped reading and waited for the publisher, which waited for it.
    let status = wait_with_limit(&mut latency, Duration::from_secs(60));
    let stderr = read_stderr(&mut latency);
    assert_eq!(status.code(), Some(143), "{stderr}");
    assert!(stderr.contains("stopped by a termination signal"), "{stderr}");
    assert!(!Path::new(&format!("/proc/{publisher}")).exists(), "the baseline publisher {publisher} runs on");
}

#[test]
fn rt_priority_is_refused_where_it_cannot_work() {
    let e = run_err(&["run", "straight", "--rt-priority", "10"]);
    assert!(e.contains("--rt-priority 10: only with --realtime"), "{e}");
    for wait in ["spin", "spin-then-block"] {
        let e = run_err(&["latency", "--rt-priority", "10", "--wait", wait]);
        assert!(e.contains(&format!("--rt-priority with --wait {wait}: a polling process")), "{e}");
    }
    // straight: truth, ins one above, the probe above that.
    let e = run_err(&["latency", "--rt-priority", "98"]);
    assert!(e.contains("the chain needs 2 priorities above it, up to 100, and SCHED_FIFO ends at 99"), "{e}");
    assert!(e.contains("use --rt-priority 97 or lower"), "{e}");
    let o = run(&["latency", "--rt-priority", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn latency_over_iceoryx2_refuses_to_pin_what_it_does_not_run() {
    for process in ["bridge", "record"] {
        let e = run_err(&["latency", "--pin", &format!("{process}=1")]);
        assert!(
            e.contains(&format!("--pin {process}=1: `strapsim latency` over iceoryx2 runs no {process}")),
            "{e}"
        );
    }
    // No command runs a process of that name: a usage error (status 2).
    let o = run(&["latency", "--pin", "baseline=1"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("unknown process `baseline`"), "{e}");
}
