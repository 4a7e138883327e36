//! The offline chain: `strapsim truth`, `ins`, `compare`, and their errors on bad input.

use crate::common::{TempDir, run_err, run_ok};

const BUILTINS: [&str; 5] = ["demo", "straight", "heading-altitude", "turn180", "turn180-pitch-up"];

fn metric(json: &serde_json::Value, quantity: &str) -> f64 {
    json["metrics"][quantity]["max_abs"].as_f64().unwrap_or_else(|| panic!("no {quantity} in {json}"))
}

#[test]
fn every_builtin_scenario_integrates_back_to_its_truth_within_the_bounds() {
    let dir = TempDir::new("builtins");
    for name in BUILTINS {
        let (truth, imu, nav) = (dir.arg("truth.csv"), dir.arg("imu.csv"), dir.arg("nav.csv"));
        run_ok(&["truth", name, "--truth-out", &truth, "--imu-out", &imu]);
        run_ok(&["ins", &imu, "--init-from", &truth, "--out", &nav]);
        let report: serde_json::Value =
            serde_json::from_str(&run_ok(&["compare", &nav, &truth, "--json"])).unwrap();
        assert_eq!(report["schema"], "strapsim.compare/1");
        assert_eq!(report["rows_matched"], report["rows_truth"], "{name}: every truth row has a nav row");
        let h = metric(&report, "horizontal_m");
        let v = metric(&report, "alt_m");
        let vel = ["vel_n_m_s", "vel_e_m_s", "vel_d_m_s"]
            .map(|q| metric(&report, q))
            .into_iter()
            .fold(0.0, f64::max);
        let att = metric(&report, "attitude_deg");
        eprintln!(
            "{name}: horizontal {h:.2e} m, vertical {v:.2e} m, velocity {vel:.2e} m/s, attitude {att:.2e}°"
        );
        assert!(h < 1e-3 && v < 1e-3, "{name}: position error {h} m horizontal, {v} m vertical");
        assert!(vel < 1e-5, "{name}: velocity error {vel} m/s");
        assert!(att < 1e-6, "{name}: attitude error {att}°");
    }
}

#[test]
fn truth_help_explains_the_segment_format() {
    let help = run_ok(&["truth", "--help"]);
    for kind in
        ["cruise", "accelerate", "turn", "climb", "attitude", "body", "heading_change_deg", "imu_rate_hz"]
    {
        assert!(help.contains(kind), "`truth --help` does not mention {kind}");
    }
}

#[test]
fn scenarios_lists_every_builtin() {
    let list = run_ok(&["scenarios"]);
    for name in BUILTINS {
        assert!(list.lines().any(|l| l.starts_with(name)), "{name} missing from:\n{list}");
    }
}

const GOOD: &str = "imu_rate_hz = 100.0\n[initial]\nlat_deg = 45.0\nlon_deg = 7.0\nalt_m = 100.0\nspeed_m_s = 50.0\n\
                    [[segment]]\nkind = \"cruise\"\nduration_s = 1.0\n";

#[test]
fn bad_scenarios_are_rejected_with_file_line_and_key() {
    let dir = TempDir::new("bad-scenarios");
    let out = (dir.arg("t.csv"), dir.arg("i.csv"));
    let cases = [
        (
            "unknown key",
            GOOD.replace("speed_m_s", "velocity_m_s"),
            "s.toml:6:1: initial.velocity_m_s: unknown field `velocity_m_s`",
        ),
        ("missing field", GOOD.replace("alt_m = 100.0\n", ""), "missing field `alt_m`"),
        (
            "negative rate",
            GOOD.replace("imu_rate_hz = 100.0", "imu_rate_hz = -100.0"),
            "s.toml:1:15: imu_rate_hz: expected a finite number > 0, found -100",
        ),
        (
            "negative duration",
            GOOD.replace("duration_s = 1.0", "duration_s = -1.0"),
            "s.toml:9:14: segment[1].duration_s: expected a finite number > 0",
        ),
        (
            "nan",
            GOOD.replace("lat_deg = 45.0", "lat_deg = nan"),
            "s.toml:3:11: initial.lat_deg: expected a latitude",
        ),
        (
            "inf",
            GOOD.replace("duration_s = 1.0", "duration_s = inf"),
            "segment[1].duration_s: expected a finite number > 0, found inf",
        ),
        (
            "key of another kind",
            GOOD.replace("duration_s = 1.0", "duration_s = 1.0\nbank_deg = 20.0"),
            "s.toml:10:12: segment[1].bank_deg: does not apply to a `cruise` segment",
        ),
        ("unknown kind", GOOD.replace("\"cruise\"", "\"cruse\""), "unknown variant `cruse`"),
        (
            "absurd segment duration",
            GOOD.replace("duration_s = 1.0", "duration_s = 1e300"),
            "s.toml:9:14: segment[1].duration_s: expected a duration in (0, 1e7] s, found 1e300",
        ),
        (
            "absurd scenario duration",
            GOOD.replace("imu_rate_hz = 100.0", "imu_rate_hz = 100.0\nduration_s = 1e300"),
            "s.toml:2:14: duration_s: expected a duration in (0, 1e7] s, found 1e300",
        ),
        (
            "absurd rate",
            GOOD.replace("imu_rate_hz = 100.0", "imu_rate_hz = 1e-9"),
            "s.toml:1:15: imu_rate_hz: expected a rate in [1, 1e6] Hz, found 1e-9",
        ),
        (
            "absurd speed",
            GOOD.replace("speed_m_s = 50.0", "speed_m_s = 1e308"),
            "s.toml:6:13: initial.speed_m_s: expected a speed in [0, 10000] m/s, found 1e308",
        ),
    ];
    for (what, text, want) in cases {
        let path = dir.write("s.toml", &text);
        let err = run_err(&["truth", &path, "--truth-out", &out.0, "--imu-out", &out.1]);
        let err = err.replace(&dir.arg(""), "");
        assert!(err.contains(want), "{what}: expected `{want}` in: {err}");
    }
}

fn set_cell(line: &mut String, column: usize, value: &str) {
    let mut cells: Vec<&str> = line.split(',').collect();
    cells[column] = value;
    *line = cells.join(",");
}

#[test]
fn bad_csv_input_is_rejected_with_file_line_and_column() {
    let dir = TempDir::new("bad-csv");
    let scenario = dir.write("s.toml", GOOD);
    let (truth, imu, nav) = (dir.arg("truth.csv"), dir.arg("imu.csv"), dir.arg("nav.csv"));
    run_ok(&["truth", &scenario, "--truth-out", &truth, "--imu-out", &imu]);
    let good = std::fs::read_to_string(&imu).unwrap();
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    type Edit = Box<dyn Fn(&mut Vec<String>)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "wrong header",
            Box::new(|l| l[0] = l[0].replace("gyro_x_rad_s", "gx")),
            ":1: header: expected `seq,time_s,gyro_x_rad_s",
        ),
        (
            "bad cell",
            Box::new(|l| set_cell(&mut l[5], 2, "1.2.3")),
            ":6: gyro_x_rad_s: expected a number, found `1.2.3`",
        ),
        ("non-monotonic time", Box::new(|l| l.swap(7, 8)), ":9: time_s: time must increase"),
        ("short row", Box::new(|l| l[3] = "2,0.03,1".into()), ":4: expected 9 columns, found 3"),
        (
            "nan cell",
            Box::new(|l| set_cell(&mut l[2], 8, "NaN")),
            ":3: temperature_c: expected a finite number, found `NaN`",
        ),
        (
            "duplicated seq",
            Box::new(|l| set_cell(&mut l[5], 0, "3")),
            ":6: seq: seq must increase from row to row: 3 repeats the previous row's (a duplicated row?)",
        ),
        (
            "seq restarted",
            Box::new(|l| set_cell(&mut l[6], 0, "0")),
            ":7: seq: seq must increase from row to row: it restarts at 0 after 4 (two records joined?)",
        ),
        (
            "seq backwards",
            Box::new(|l| set_cell(&mut l[6], 0, "2")),
            ":7: seq: seq must increase from row to row: 2 follows 4",
        ),
    ];
    for (what, edit, want) in cases {
        lines.clone_from(&good.lines().map(String::from).collect());
        edit(&mut lines);
        let bad = dir.write("bad.csv", &(lines.join("\n") + "\n"));
        let err = run_err(&["ins", &bad, "--init-from", &truth, "--out", &nav]);
        assert!(err.contains(&format!("bad.csv{want}")), "{what}: expected `bad.csv{want}` in: {err}");
    }
    // A truth file without the starting row of the IMU data.
    let late = dir.write(
        "late.csv",
        &good.lines().enumerate().filter(|(i, _)| *i != 1).map(|(_, l)| l).collect::<Vec<_>>().join("\n"),
    );
    let trimmed_truth: String =
        std::fs::read_to_string(&truth).unwrap().lines().take(2).collect::<Vec<_>>().join("\n");
    let t2 = dir.write("t2.csv", &trimmed_truth);
    let err = run_err(&["ins", &late, "--init-from", &t2, "--out", &nav]);
    assert!(err.contains("no row at t = 0.01 s"), "{err}");
}

#[test]
fn instantaneous_files_start_at_their_first_sample() {
    // The same samples read as instantaneous start one period earlier: the initial state must
    // then be the truth row at the first sample's own time.
    let dir = TempDir::new("instantaneous");
    let scenario = dir.write("s.toml", GOOD);
    let (truth, imu, nav) = (dir.arg("truth.csv"), dir.arg("imu.csv"), dir.arg("nav.csv"));
    run_ok(&["truth", &scenario, "--truth-out", &truth, "--imu-out", &imu]);
    run_ok(&["ins", &imu, "--init-from", &truth, "--sample-convention", "instantaneous", "--out", &nav]);
    let rows: Vec<_> = std::fs::read_to_string(&nav).unwrap().lines().skip(1).map(String::from).collect();
    assert!(rows[0].starts_with("0,0.01,"), "first nav row is the state at the first sample: {}", rows[0]);
    assert!(rows[1].starts_with("1,0.02,"), "{}", rows[1]);
}
