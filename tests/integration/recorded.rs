//! Recorded trajectories in: `strapsim truth --from-csv` on a protocol truth CSV, a plain table,
//! gnss-ins-sim results, and its errors.

use crate::common::*;

fn metric(json: &serde_json::Value, quantity: &str) -> f64 {
    json["metrics"][quantity]["max_abs"].as_f64().unwrap_or_else(|| panic!("no {quantity} in {json}"))
}

/// The cells of a protocol truth CSV's data rows.
fn rows(path: &std::path::Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines().skip(1).map(|l| l.split(',').map(str::to_owned).collect()).collect()
}

/// Regenerates the IMU of `recorded` at 100 Hz, integrates it from `truth`'s initial state and
/// returns the largest horizontal (m) and attitude (°) error against `truth`.
fn fed_back(dir: &TempDir, recorded: &str, truth: &str) -> (f64, f64) {
    let (t, imu, nav) = (dir.arg("fit_truth.csv"), dir.arg("fit_imu.csv"), dir.arg("fit_nav.csv"));
    run_ok(&["truth", "--from-csv", recorded, "--rate", "100", "--truth-out", &t, "--imu-out", &imu]);
    run_ok(&["ins", &imu, "--init-from", truth, "--out", &nav]);
    let report: serde_json::Value =
        serde_json::from_str(&run_ok(&["compare", &nav, truth, "--json"])).unwrap();
    assert_eq!(report["rows_matched"], 2852, "every 10 Hz truth row over 285.1 s: {report}");
    (metric(&report, "horizontal_m"), metric(&report, "attitude_deg"))
}

#[test]
fn a_10_hz_truth_of_turn180_fed_back_at_100_hz_navigates_within_half_a_metre_and_a_hundredth_of_a_degree() {
    let dir = TempDir::new("recorded-turn180");
    let (t10, i10) = (dir.arg("t10.csv"), dir.arg("i10.csv"));
    run_ok(&["truth", "turn180", "--rate", "10", "--truth-out", &t10, "--imu-out", &i10]);
    let (h, a) = fed_back(&dir, &t10, &t10);
    println!(
        "turn180, protocol truth CSV at 10 Hz -> IMU at 100 Hz -> ins: max horizontal {h:.4e} m, max attitude {a:.4e} deg"
    );
    assert!(h < 0.5 && a < 0.01, "horizontal {h} m, attitude {a} deg");
    let imu = std::fs::read_to_string(dir.path("fit_imu.csv")).unwrap();
    assert_eq!(imu.lines().count(), 28_511, "100 Hz over 285.1 s");

    // The same record as a plain table: no velocity, it comes from the position fit.
    let mut plain = String::from("time_s,lat_deg,lon_deg,alt_m,roll_deg,pitch_deg,yaw_deg\n");
    for r in rows(&dir.path("t10.csv")) {
        plain += &format!("{},{},{},{},{},{},{}\n", r[1], r[2], r[3], r[4], r[8], r[9], r[10]);
    }
    let table = dir.write("plain.csv", &plain);
    let (h, a) = fed_back(&dir, &table, &t10);
    println!(
        "turn180, plain table at 10 Hz -> IMU at 100 Hz -> ins: max horizontal {h:.4e} m, max attitude {a:.4e} deg"
    );
    assert!(h < 0.5 && a < 0.01, "horizontal {h} m, attitude {a} deg");
}

#[test]
fn gnss_ins_sim_reference_trajectories_are_accepted() {
    let dir = TempDir::new("recorded-gis");
    let (t10, i10) = (dir.arg("t10.csv"), dir.arg("i10.csv"));
    run_ok(&["truth", "straight", "--rate", "10", "--duration", "5", "--truth-out", &t10, "--imu-out", &i10]);
    let r = rows(&dir.path("t10.csv"));
    // A results folder of gnss-ins-sim (ref_frame = 0): one file per quantity, degrees.
    let folder = dir.path("gis");
    std::fs::create_dir_all(&folder).unwrap();
    let write = |file: &str, header: &str, cells: &dyn Fn(&[String]) -> String| {
        let body: String = r.iter().map(|c| cells(c) + "\n").collect();
        std::fs::write(folder.join(file), format!("{header}\n{body}")).unwrap();
    };
    write("time.csv", "time (sec)", &|c| c[1].clone());
    write("ref_pos.csv", "ref_pos_lat (deg),ref_pos_lon (deg),ref_pos_alt (m)", &|c| c[2..5].join(","));
    write("ref_att_euler.csv", "ref_Yaw (deg),ref_Pitch (deg),ref_Roll (deg)", &|c| {
        format!("{},{},{}", c[10], c[9], c[8])
    });
    write("ref_vel.csv", "ref_vel_x (m/s),ref_vel_y (m/s),ref_vel_z (m/s)", &|c| c[5..8].join(","));
    // The same columns in one file, in gnss-ins-sim's order and names, with a column not read.
    let mut one = String::from(
        "time (sec),ref_pos_lat (deg),ref_pos_lon (deg),ref_pos_alt (m),ref_vel_x (m/s),ref_Yaw (deg),ref_Pitch (deg),ref_Roll (deg)\n",
    );
    for c in &r {
        one += &format!("{},{},{},{},{},{},{},{}\n", c[1], c[2], c[3], c[4], c[5], c[10], c[9], c[8]);
    }
    let one = dir.write("gis.csv", &one);
    for src in [p(&folder).to_owned(), one] {
        let (t, imu, nav) = (dir.arg("t.csv"), dir.arg("imu.csv"), dir.arg("nav.csv"));
        let err = succeeds(&run(&[
            "truth",
            "--from-csv",
            &src,
            "--rate",
            "50",
            "--truth-out",
            &t,
            "--imu-out",
            &imu,
        ]));
        assert!(err.contains("51 recorded states, 250 IMU samples at 50 Hz (0 s to 5 s)"), "{err}");
        run_ok(&["ins", &imu, "--init-from", &t10, "--out", &nav]);
        let report: serde_json::Value =
            serde_json::from_str(&run_ok(&["compare", &nav, &t10, "--json"])).unwrap();
        assert!(metric(&report, "horizontal_m") < 0.01, "{src}: {report}");
        // The fitted truth passes through the recorded states.
        let fitted = std::fs::read_to_string(&t).unwrap();
        let line5 = fitted.lines().nth(1 + 5 * 5).unwrap();
        let cells: Vec<f64> = line5.split(',').map(|c| c.parse().unwrap()).collect();
        let want: Vec<f64> = r[5].iter().map(|c| c.parse().unwrap()).collect();
        assert_eq!(cells[1], want[1], "time");
        assert!(
            (cells[2] - want[2]).abs() < 1e-12 && (cells[3] - want[3]).abs() < 1e-12,
            "{line5} vs {:?}",
            r[5]
        );
    }
}

#[test]
fn bad_recorded_trajectories_are_rejected_with_file_line_and_column() {
    let dir = TempDir::new("recorded-bad");
    let head = "time_s,lat_deg,lon_deg,alt_m,roll_deg,pitch_deg,yaw_deg\n";
    let row = |t: f64| format!("{t},45,7,100,0,0,90\n");
    let table = |times: &[f64]| head.to_owned() + &times.iter().map(|&t| row(t)).collect::<String>();
    let (t, imu) = (dir.arg("t.csv"), dir.arg("i.csv"));
    let cases: [(&str, String, &str); 8] = [
        (
            "back.csv",
            table(&[0.0, 0.1, 0.2, 0.15, 0.3]),
            "back.csv:5:1: time_s: time must increase from row to row: 0.15 s follows 0.2 s",
        ),
        (
            "slow.csv",
            table(&[0.0, 2.0, 4.0, 6.0]),
            "the rows are 2 s apart (median): a recorded trajectory needs at least 1 Hz",
        ),
        (
            "gap.csv",
            table(&[0.0, 0.1, 0.2, 0.3, 0.6, 0.7]),
            "gap.csv:6:1: time_s: gap: 0.3 s from 0.3 s to 0.6 s, more than 1.5 x the median interval 0.1 s",
        ),
        (
            "cell.csv",
            head.to_owned() + &row(0.0) + "0.1,45,7,abc,0,0,90\n",
            "cell.csv:3:4: alt_m: expected a number, found `abc`",
        ),
        (
            "cols.csv",
            "time_s,lat_deg,lon_deg,alt_m,roll_deg,pitch_deg\n0,1,2,3,4,5\n".into(),
            "cols.csv:1: header: no yaw_deg column (named `yaw_deg` or `ref_Yaw (deg)`)",
        ),
        ("one.csv", table(&[0.0]), "one.csv: 1 row(s): a trajectory needs at least two"),
        (
            "pole.csv",
            head.to_owned() + &row(0.0) + "0.1,95,7,100,0,0,90\n",
            "pole.csv:3: lat_deg: expected a latitude within ±89.9° (the navigation frame is singular at the poles), found 95",
        ),
        (
            "deep.csv",
            head.to_owned() + &row(0.0) + "0.1,45,7,-1e7,0,0,90\n",
            "deep.csv:3: alt_m: expected a height in [-1000, 100000] m, found -10000000",
        ),
    ];
    for (file, text, message) in &cases {
        let path = dir.write(file, text);
        fails_with(&run(&["truth", "--from-csv", &path, "--truth-out", &t, "--imu-out", &imu]), message);
    }
    // A protocol truth CSV's own row checks, with their line.
    let (t10, i10) = (dir.arg("t10.csv"), dir.arg("i10.csv"));
    run_ok(&["truth", "straight", "--rate", "10", "--duration", "2", "--truth-out", &t10, "--imu-out", &i10]);
    let text = std::fs::read_to_string(&t10).unwrap().replace("\n3,0.3,", "\n3,0.3x,");
    let bad = dir.write("bad_truth.csv", &text);
    fails_with(
        &run(&["truth", "--from-csv", &bad, "--truth-out", &t, "--imu-out", &imu]),
        "bad_truth.csv:5: time_s: expected a number, found `0.3x`",
    );
    fails_with(
        &run(&["truth", "--from-csv", &t10, "--duration", "3", "--truth-out", &t, "--imu-out", &imu]),
        "--duration: a recorded trajectory lasts as long as its record",
    );
}
