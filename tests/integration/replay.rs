//! Replay of recorded and real IMU logs: `strapsim run --replay`, `strapsim replay` joining a run
//! started stage by stage, the EuRoC layout, and the time-base checks.

use std::process::Stdio;
use std::time::Duration;

use crate::common::*;

const EUROC_HEADER: &str = "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],\
                            a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]";
/// The first stamp of EuRoC's MH_01_easy imu0/data.csv.
const EUROC_T0_NS: i64 = 1_403_636_579_758_555_392;

/// A synthetic EuRoC imu0/data.csv at 200 Hz: `n` rows whose values change linearly, CRLF line
/// ends as in the dataset; `stamp(k)` gives row k's stamp.
fn euroc(n: usize, stamp: impl Fn(usize) -> i64) -> (String, Vec<[f64; 6]>) {
    let mut text = format!("{EUROC_HEADER}\r\n");
    let mut rows = Vec::new();
    for k in 0..n {
        let x = k as f64;
        let v = [0.01 * x, -0.002 * x, 0.3, 0.05 * x, 0.1, -9.8 + 0.001 * x];
        text += &format!("{},{},{},{},{},{},{}\r\n", stamp(k), v[0], v[1], v[2], v[3], v[4], v[5]);
        rows.push(v);
    }
    (text, rows)
}

fn regular(k: usize) -> i64 {
    EUROC_T0_NS + 5_000_000 * k as i64
}

/// A scenario at rate `hz`, standing still, with no IMU errors and no denoiser (the replay's
/// topic goes straight to the ins).
fn still_scenario(hz: u32) -> String {
    format!("imu_rate_hz = {hz}\nduration_s = 1\n[initial]\nlat_deg = 47.4\nlon_deg = 8.5\nalt_m = 500\n")
}

#[test]
fn a_replayed_imu_raw_csv_of_a_live_demo_run_gives_a_byte_identical_nav_csv() {
    let dir = TempDir::new("replay-demo");
    let (orig, again, raw, again_raw) =
        (dir.arg("orig"), dir.arg("again"), dir.arg("raw"), dir.arg("again-raw"));
    run_ok(&["run", "demo", "--name", &run_name("replay-orig"), "--out", &orig]);
    let imu_raw = dir.path("orig").join("imu_raw.csv");
    let out =
        run(&["run", "demo", "--replay", p(&imu_raw), "--name", &run_name("replay-again"), "--out", &again]);
    let err = succeeds(&out);
    assert!(err.contains("started record, denoise, ins, replay"), "{err}");
    for file in ["nav.csv", "imu_clean.csv", "imu_raw.csv"] {
        let a = std::fs::read(dir.path("orig").join(file)).unwrap();
        let b = std::fs::read(dir.path("again").join(file)).unwrap();
        assert!(a == b, "{file} of the replayed run differs from the original's");
    }
    assert!(!dir.path("again").join("truth.csv").exists(), "a replay has no truth");
    let scenario = std::fs::read_to_string(dir.path("again").join("scenario.toml")).unwrap();
    assert!(scenario.contains("[replay]") && scenario.contains("topic = \"imu/raw\""), "{scenario}");

    // The raw dump of a run, replayed live.
    run_ok(&[
        "run",
        "demo",
        "--format",
        "raw",
        "--record",
        "imu/raw",
        "--name",
        &run_name("replay-r"),
        "--out",
        &raw,
    ]);
    let imu_raw = dir.path("raw").join("imu_raw.raw");
    run_ok(&["run", "demo", "--replay", p(&imu_raw), "--name", &run_name("replay-r2"), "--out", &again_raw]);
    let a = std::fs::read(dir.path("orig").join("nav.csv")).unwrap();
    assert!(
        a == std::fs::read(dir.path("again-raw").join("nav.csv")).unwrap(),
        "nav of the raw replay differs"
    );
}

#[test]
fn strapsim_replay_publishes_into_a_run_started_stage_by_stage() {
    let dir = TempDir::new("replay-stages");
    let orig = dir.arg("orig");
    run_ok(&["run", "demo", "--offline", "--record", "imu/raw,nav", "--out", &orig]);
    let name = run_name("replay-join");
    let out = dir.arg("live");
    std::fs::create_dir_all(&out).unwrap();
    let spawn =
        |args: &[&str]| strapsim().args(args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let mut record = spawn(&["record", "--run", &name, "--topic", "nav", "--out", &out, "--from-start"]);
    let mut ins = spawn(&["stage", "ins", "--scenario", "demo", "--run", &name, "--expect", "nav=1"]);
    let mut denoise = spawn(&["stage", "denoise", "--scenario", "demo", "--run", &name]);
    let imu_raw = dir.path("orig").join("imu_raw.csv");
    let replay = run(&["replay", p(&imu_raw), "--topic", "imu/raw", "--run", &name]);
    let err = succeeds(&replay);
    assert!(err.contains("60000 samples"), "{err}");
    for (name, child) in [("denoise", &mut denoise), ("ins", &mut ins), ("record", &mut record)] {
        let status = wait_with_limit(child, Duration::from_secs(120));
        assert!(status.success(), "{name}: {}", read_stderr(child));
    }
    let a = std::fs::read(dir.path("orig").join("nav.csv")).unwrap();
    let b = std::fs::read(dir.path("live").join("nav.csv")).unwrap();
    assert!(a == b, "nav.csv of the run fed by strapsim replay differs from the offline twin's");
    assert_no_topics_left(&name);
}

#[test]
fn a_euroc_imu_log_is_replayed_as_trapezoid_interval_averages() {
    let dir = TempDir::new("replay-euroc");
    let (text, rows) = euroc(201, regular);
    let log = dir.write("data.csv", &text);
    let check = run_ok(&["replay", &log, "--check"]);
    assert!(
        check.contains(
            "EuRoC imu0/data.csv, 200 samples from t = 0.005 s, median period 0.005 s (200 Hz), 0 gaps"
        ),
        "{check}"
    );
    let scenario = dir.write("still.toml", &still_scenario(200));
    let out = dir.arg("out");
    let o = run(&["run", &scenario, "--replay", &log, "--offline", "--out", &out]);
    succeeds(&o);
    let imu = std::fs::read_to_string(dir.path("out").join("imu_raw.csv")).unwrap();
    let lines: Vec<&str> = imu.lines().collect();
    assert_eq!(lines.len(), 201, "a header and one sample per interval");
    for (k, line) in lines[1..].iter().enumerate() {
        let cells: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
        assert_eq!(cells[0], k as f64, "seq");
        assert_eq!(cells[1], (5_000_000 * (k + 1)) as f64 / 1e9, "time_s of sample {k}");
        for axis in 0..6 {
            let want = 0.5 * (rows[k][axis] + rows[k + 1][axis]);
            assert_eq!(
                cells[2 + axis],
                want,
                "sample {k}, column {axis}: the mean of rows {k} and {}",
                k + 1
            );
        }
        assert_eq!(cells[8], 25.0, "temperature_c");
    }
    let nav = std::fs::read_to_string(dir.path("out").join("nav.csv")).unwrap();
    assert_eq!(nav.lines().count(), 202, "the initial state and one state per sample");

    // The INS's initial state from a truth CSV's row at the start of the first interval.
    let init = dir.write(
        "init.csv",
        "seq,time_s,lat_deg,lon_deg,alt_m,vel_n_m_s,vel_e_m_s,vel_d_m_s,roll_deg,pitch_deg,yaw_deg\n\
         0,0,10.5,20.25,123,1,2,3,4,5,6\n",
    );
    let (out2, aided) = (dir.arg("out2"), dir.arg("aided"));
    run_ok(&["run", &scenario, "--replay", &log, "--init-from", &init, "--offline", "--out", &out2]);
    let nav = std::fs::read_to_string(dir.path("out2").join("nav.csv")).unwrap();
    let first: Vec<f64> = nav.lines().nth(1).unwrap().split(',').map(|c| c.parse().unwrap()).collect();
    let want = [0.0, 0.0, 10.5, 20.25, 123.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    assert_eq!(first[..8], want[..8], "position and velocity of init.csv");
    assert!(first.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12), "{first:?}");
    // Stages that need truth are left out, and say so.
    let o = run(&[
        "run",
        "aided",
        "--rate",
        "200",
        "--replay",
        &log,
        "--init-from",
        &init,
        "--offline",
        "--out",
        &aided,
    ]);
    let err = succeeds(&o);
    assert!(err.contains("the replay leaves out gnss, ekf"), "{err}");

    // The scenario's rate must be the log's.
    let o = run(&["run", &scenario, "--replay", &log, "--offline", "--rate", "100", "--out", &out]);
    fails_with(&o, "its median period is 0.005 s (200 Hz), the scenario's 100 Hz: pass --rate 200");
}

#[test]
fn bad_time_bases_are_rejected_with_file_and_line_or_reported_with_allow_gaps() {
    let dir = TempDir::new("replay-timebase");
    // Row k sits on line k + 2 (the header is line 1).
    type Stamps = Box<dyn Fn(usize) -> i64>;
    let cases: [(&str, Stamps, &str); 3] = [
        (
            "dup.csv",
            Box::new(|k| regular(if k >= 50 { k - 1 } else { k })),
            "dup.csv:52: duplicate time stamp: 0.245 s again",
        ),
        (
            "back.csv",
            Box::new(|k| if k == 70 { regular(60) } else { regular(k) }),
            "back.csv:72: time goes back: 0.3 s after 0.345 s (stamps must increase)",
        ),
        (
            "gap.csv",
            Box::new(|k| regular(if k >= 100 { k + 2 } else { k })),
            "gap.csv:102: gap: 0.015 s from 0.495 s to 0.51 s, 3.0 × the median period 0.005 s (more than 1.5 ×); --allow-gaps",
        ),
    ];
    for (file, stamp, message) in &cases {
        let log = dir.write(file, &euroc(300, stamp).0);
        fails_with(&run(&["replay", &log, "--check"]), message);
        let scenario = dir.write("still.toml", &still_scenario(200));
        fails_with(&run(&["run", &scenario, "--replay", &log, "--offline", "--out", &dir.arg("o")]), message);
    }
    let gap = dir.arg("gap.csv");
    let o = run(&["replay", &gap, "--check", "--allow-gaps"]);
    let err = succeeds(&o);
    assert!(
        err.contains("gap.csv:102: gap: 0.015 s from 0.495 s to 0.51 s")
            && err.contains("replayed as one interval"),
        "{err}"
    );
    assert!(
        text(&o.stdout).contains("299 samples from t = 0.005 s, median period 0.005 s (200 Hz), 1 gaps"),
        "{}",
        text(&o.stdout)
    );

    // A protocol CSV with rows cut out, and one that is not a log at all.
    let run_dir = dir.arg("run");
    run_ok(&["run", "demo", "--offline", "--duration", "2", "--record", "imu/raw", "--out", &run_dir]);
    let full = std::fs::read_to_string(dir.path("run").join("imu_raw.csv")).unwrap();
    let cut: Vec<&str> =
        full.lines().enumerate().filter(|(i, _)| !(40..45).contains(i)).map(|(_, l)| l).collect();
    let log = dir.write("cut.csv", &(cut.join("\n") + "\n"));
    fails_with(&run(&["replay", &log, "--check"]), "cut.csv:41: gap: 0.06 s from 0.39 s to 0.45 s");
    let log = dir.write("other.csv", "time,x\n1,2\n");
    fails_with(&run(&["replay", &log, "--check"]), "other.csv:1: header: expected the protocol IMU header");
    let bad = format!("{EUROC_HEADER}\n{},0.1,0.2,x,0.4,0.5,0.6\n", EUROC_T0_NS);
    let log = dir.write("cell.csv", &bad);
    fails_with(&run(&["replay", &log, "--check"]), "cell.csv:2: w_RS_S_z: expected a number, found `x`");
}
