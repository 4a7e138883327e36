//! `strapsim montecarlo`: identical files for any --jobs and when run twice, every run the
//! offline run of its seed, the envelope consistent with the per-run errors, and a scenario
//! without random errors refused.

use crate::common::{TempDir, fails_with, run, run_ok, summary};

/// The files of a Monte Carlo output folder.
const FILES: [&str; 6] = [
    "runs.csv",
    "runs.json",
    "envelope.csv",
    "envelope_nav_position.svg",
    "envelope_nav_velocity.svg",
    "envelope_nav_attitude.svg",
];

fn montecarlo(dir: &TempDir, name: &str, extra: &[&str]) -> String {
    let out = dir.arg(name);
    let mut args = vec!["montecarlo", "turn180", "--preset", "chapter3", "--duration", "10", "--out", &out];
    args.extend(extra);
    run_ok(&args)
}

#[test]
fn montecarlo_files_are_identical_when_run_twice_and_for_any_jobs() {
    let dir = TempDir::new("mc-determinism");
    let a = montecarlo(&dir, "a", &["--runs", "5", "--jobs", "2"]);
    let b = montecarlo(&dir, "b", &["--runs", "5", "--jobs", "2"]);
    let c = montecarlo(&dir, "c", &["--runs", "5", "--jobs", "1"]);
    assert_eq!(a, b);
    assert_eq!(a, c);
    assert!(a.starts_with("montecarlo turn180: 5 runs, seeds 0..=4, IMU preset chapter3\n"), "{a}");
    for f in FILES {
        let bytes = std::fs::read(dir.path("a").join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(!bytes.is_empty(), "{f} is empty");
        for other in ["b", "c"] {
            assert!(bytes == std::fs::read(dir.path(other).join(f)).unwrap(), "{f} differs in {other}");
        }
    }
    let runs = std::fs::read_to_string(dir.path("a").join("runs.csv")).unwrap();
    let lines: Vec<&str> = runs.lines().collect();
    assert_eq!(lines.len(), 6, "{runs}");
    assert!(lines[0].starts_with("run,seed,topic,rows_matched,horizontal_m_rmse,"), "{}", lines[0]);
    assert!(lines[3].starts_with("2,2,nav,1001,"), "{}", lines[3]);
    // 10 s at 10 envelope times per second, both ends included.
    let envelope = std::fs::read_to_string(dir.path("a").join("envelope.csv")).unwrap();
    assert_eq!(envelope.lines().count(), 1 + 101);
    for f in &FILES[3..] {
        let svg = std::fs::read_to_string(dir.path("a").join(f)).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{f}");
        // Sample paths, mean and bands of three panels: lines with points.
        assert!(svg.matches("<polyline").count() >= 3 * 6, "{f} has too few lines");
    }
}

#[test]
fn every_montecarlo_run_is_the_offline_run_of_its_seed() {
    let dir = TempDir::new("mc-seeds");
    let out = dir.arg("mc");
    // The aided scenario: the imu, gnss and ekf stages all draw from the seed.
    run_ok(&["montecarlo", "aided", "--runs", "2", "--seed", "40", "--duration", "12", "--out", &out]);
    let runs: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path("mc").join("runs.json")).unwrap()).unwrap();
    assert_eq!(runs["schema"], "strapsim.montecarlo/1");
    assert_eq!(runs["topics"], serde_json::json!(["nav", "nav/aided"]));
    let second = &runs["per_run"][1];
    assert_eq!(second["seed"], 41);
    let single = dir.arg("single");
    run_ok(&["run", "aided", "--offline", "--seed", "41", "--duration", "12", "--out", &single]);
    let s = summary(&dir.path("single"));
    assert_eq!(s["seed"], 41);
    for (topic, key) in [("nav", "ins_errors"), ("nav/aided", "aided_errors")] {
        let mc = &second["topics"][topic];
        assert_eq!(mc["rows_matched"], s[key]["rows_matched"], "{topic}");
        let metrics = s[key]["metrics"].as_object().unwrap();
        assert_eq!(metrics.len(), 14);
        for (q, m) in metrics {
            assert_eq!(&mc["metrics"][q], m, "{topic} {q}");
        }
    }
    // Another seed, other errors.
    assert_ne!(runs["per_run"][0]["topics"]["nav"]["metrics"], second["topics"]["nav"]["metrics"]);
}

#[test]
fn the_envelope_is_the_mean_and_spread_of_the_runs_errors() {
    let dir = TempDir::new("mc-envelope");
    montecarlo(&dir, "mc", &["--runs", "4", "--seed", "7"]);
    let runs: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path("mc").join("runs.json")).unwrap()).unwrap();
    let finals: Vec<f64> = (0..4)
        .map(|k| runs["per_run"][k]["topics"]["nav"]["metrics"]["north_m"]["final"].as_f64().unwrap())
        .collect();
    let mean = finals.iter().sum::<f64>() / 4.0;
    let std = (finals.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 3.0).sqrt();
    assert!(std > 0.0, "the seeds give different errors: {finals:?}");
    // The last envelope time is the last row (10 s), where the final errors are.
    let envelope = std::fs::read_to_string(dir.path("mc").join("envelope.csv")).unwrap();
    let head: Vec<&str> = envelope.lines().next().unwrap().split(',').collect();
    let last: Vec<&str> = envelope.lines().last().unwrap().split(',').collect();
    let col = |name: &str| -> f64 {
        let i = head.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
        last[i].parse().unwrap()
    };
    assert_eq!((last[0], last[1], last[2]), ("nav", "10.0", "4"));
    assert!(
        (col("north_m_mean") - mean).abs() <= 1e-12 * mean.abs().max(1.0),
        "{} vs {mean}",
        col("north_m_mean")
    );
    assert!((col("north_m_std") - std).abs() <= 1e-9 * std, "{} vs {std}", col("north_m_std"));
    let hi3 = col("north_m_mean_plus_3sigma");
    assert!((hi3 - (mean + 3.0 * std)).abs() <= 1e-9 * hi3.abs().max(1.0));
    // The first row is the start: no error yet.
    let first: Vec<&str> = envelope.lines().nth(1).unwrap().split(',').collect();
    assert_eq!((first[1], first[3], first[4]), ("0.0", "0.0", "0.0"));
}

#[test]
fn a_scenario_without_random_errors_is_refused_and_bad_counts_are_errors() {
    let o = run(&["montecarlo", "turn180", "--runs", "3"]);
    fails_with(&o, "scenario turn180 has no stage that draws random numbers (imu, gnss, ekf)");
    fails_with(&o, "--preset NAME");
    fails_with(
        &run(&["montecarlo", "turn180", "--preset", "chapter3", "--runs", "0"]),
        "--runs: expected at least 1 and at most 1000000 runs, found 0",
    );
    fails_with(
        &run(&["montecarlo", "turn180", "--preset", "chapter3", "--runs", "2", "--jobs", "0"]),
        "--jobs: expected at least 1 and at most 1024 threads, found 0",
    );
    fails_with(&run(&["montecarlo", "turn180", "--preset", "nope", "--runs", "2"]), "unknown preset `nope`");
}

#[test]
fn seed_and_preset_reach_the_live_stages_as_they_do_the_offline_twin() {
    let dir = TempDir::new("mc-live-overrides");
    let (live, offline) = (dir.arg("live"), dir.arg("offline"));
    let name = crate::common::run_name("mc-live-overrides");
    let common = ["--preset", "chapter3", "--seed", "11", "--duration", "5"];
    let mut args = vec!["run", "turn180", "--name", &name, "--out", &live];
    args.extend(common);
    run_ok(&args);
    let mut args = vec!["run", "turn180", "--offline", "--out", &offline];
    args.extend(common);
    run_ok(&args);
    for f in ["imu_raw.csv", "imu_errors.csv", "nav.csv"] {
        let a = std::fs::read(dir.path("live").join(f)).unwrap_or_else(|e| panic!("live {f}: {e}"));
        assert!(a == std::fs::read(dir.path("offline").join(f)).unwrap(), "{f} differs");
    }
    assert_eq!(summary(&dir.path("live"))["seed"], 11);
    // Another seed, another IMU.
    let other = dir.arg("other");
    run_ok(&[
        "run",
        "turn180",
        "--offline",
        "--out",
        &other,
        "--preset",
        "chapter3",
        "--seed",
        "12",
        "--duration",
        "5",
    ]);
    assert!(
        std::fs::read(dir.path("other").join("imu_raw.csv")).unwrap()
            != std::fs::read(dir.path("offline").join("imu_raw.csv")).unwrap()
    );
}
