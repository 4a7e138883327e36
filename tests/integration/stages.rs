//! The stage table: a stage added as a pure crate plus one row runs live (its own process) and
//! in the offline twin, with byte-identical outputs.

use std::path::Path;

use crate::common::{TempDir, run_ok};

/// `straight` for 5 s with the fixture stage (`[fixture]`, a fixed gain on imu/ideal).
const SCENARIO: &str = "\
imu_rate_hz = 100.0
duration_s = 5.0
[initial]
lat_deg = 12.9716
lon_deg = 80.0440
alt_m = 1500.0
speed_m_s = 90.0
[[segment]]
kind = \"turn\"
heading_change_deg = 30.0
bank_deg = 20.0
[fixture]
gain = 2.0
";

fn rows(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect()
}

#[test]
fn a_stage_added_as_one_row_runs_live_and_offline_with_identical_output() {
    let dir = TempDir::new("fixture-stage");
    let scenario = dir.write("fixture.toml", SCENARIO);
    let (live, offline) = (dir.arg("live"), dir.arg("offline"));
    let name = format!("t-fixture-{}", std::process::id());
    run_ok(&["run", &scenario, "--name", &name, "--out", &live]);
    run_ok(&["run", &scenario, "--offline", "--out", &offline]);
    // The fixture ran as a process of its own, next to truth and ins.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(Path::new(&live).join("summary.json")).unwrap())
            .unwrap();
    let names: Vec<&str> =
        summary["stages"].as_array().unwrap().iter().map(|s| s["name"].as_str().unwrap()).collect();
    assert!(names.contains(&"fixture"), "{names:?}");
    for f in ["imu_fixture.csv", "imu_ideal.csv", "nav.csv", "truth.csv"] {
        let a = std::fs::read(Path::new(&live).join(f)).unwrap();
        let b = std::fs::read(Path::new(&offline).join(f)).unwrap();
        assert!(a == b, "{f} differs between the live and the offline run");
    }
    // And it did its job: every sensor value doubled, seq, time and temperature kept.
    let (ideal, scaled) =
        (rows(&Path::new(&live).join("imu_ideal.csv")), rows(&Path::new(&live).join("imu_fixture.csv")));
    assert_eq!(ideal.len(), 500);
    assert_eq!(ideal.len(), scaled.len());
    for (i, s) in ideal.iter().zip(&scaled) {
        assert_eq!((i[0], i[1], i[8]), (s[0], s[1], s[8]));
        for c in 2..8 {
            assert_eq!(s[c], 2.0 * i[c]);
        }
    }
}
