//! `strapsim calibrate` and the compensation it feeds: a calibrated chapter3 sensor navigates
//! better than the raw one, and a bad calibration file is an error at its key.

use crate::common::{TempDir, run_err, run_ok};

/// The chapter3-straight scenario with `[imu] calibration = PATH`.
fn with_calibration(path: &str) -> String {
    let text = include_str!("../../scenarios/chapter3-straight.toml");
    assert!(text.contains("\npreset = \"chapter3\"\n"));
    text.replace("\npreset = \"chapter3\"\n", &format!("\npreset = \"chapter3\"\ncalibration = {path:?}\n"))
}

fn metrics(nav: &str, truth: &str) -> serde_json::Value {
    serde_json::from_str(&run_ok(&["compare", nav, truth, "--json"])).unwrap()
}

#[test]
fn a_calibrated_chapter3_sensor_navigates_better_than_the_raw_one() {
    let dir = TempDir::new("calibrate-ins");
    let cal = dir.arg("cal.toml");
    // The scenario's seed, so that the calibrated unit is the one that flies.
    let table = run_ok(&["calibrate", "--preset", "chapter3", "--seed", "3", "--out", &cal]);
    assert!(
        table.contains("Gyro (estimated at each temperature") && table.contains("Accelerometer"),
        "{table}"
    );
    assert!(table.contains("132 of 132 estimates within 3 sigma"), "{table}");
    let file = std::fs::read_to_string(&cal).unwrap();
    for key in
        ["[gyro]\nbias_rad_s = [", "scale_factor_temp_poly_ppm", "[uncertainty.accel]", "[[temperature]]"]
    {
        assert!(file.contains(key), "{key} missing from\n{file}");
    }
    let scenario = dir.write("chapter3-straight-cal.toml", &with_calibration(&cal));
    let mut rmse = Vec::new();
    for (name, s) in [("raw", "chapter3-straight"), ("cal", scenario.as_str())] {
        let out = dir.arg(name);
        run_ok(&["run", s, "--offline", "--record", "nav,truth", "--out", &out, "-q"]);
        let m = metrics(&format!("{out}/nav.csv"), &format!("{out}/truth.csv"));
        let get = |q: &str, k: &str| m["metrics"][q][k].as_f64().unwrap();
        eprintln!(
            "{name}: horizontal rmse {:.3} m final {:.3} m, down rmse {:.3} m, attitude rmse {:.2e} deg",
            get("horizontal_m", "rmse"),
            get("horizontal_m", "final"),
            get("down_m", "rmse"),
            get("attitude_deg", "rmse")
        );
        rmse.push([get("horizontal_m", "rmse"), get("down_m", "rmse"), get("attitude_deg", "rmse")]);
    }
    // The live chain (the imu stage as a process of its own) compensates the same way.
    let live = dir.arg("live");
    let name = crate::common::run_name("calibrate");
    run_ok(&["run", &scenario, "--record", "nav", "--out", &live, "--name", &name, "-q"]);
    let read = |p: String| std::fs::read(p).unwrap();
    assert!(
        read(format!("{live}/nav.csv")) == read(dir.arg("cal/nav.csv")),
        "live and offline nav.csv differ"
    );
    // The compensated run removes the chapter3 biases and 3 % scale factors: every error is at
    // least ten times smaller.
    for (k, q) in ["horizontal", "down", "attitude"].iter().enumerate() {
        assert!(rmse[1][k] * 10.0 < rmse[0][k], "{q}: calibrated {} vs raw {}", rmse[1][k], rmse[0][k]);
    }
}

#[test]
fn calibration_files_that_cannot_be_used_are_errors_at_their_key() {
    let dir = TempDir::new("calibrate-bad");
    let missing = dir.arg("missing.toml");
    let s = dir.write("s.toml", &with_calibration(&missing));
    let err = run_err(&["run", &s, "--offline", "--out", &dir.arg("r")]);
    assert!(err.contains("imu.calibration: cannot read calibration file"), "{err}");
    let bad = dir.write("bad.toml", "[gyro]\nbias_deg_h = [1, 2, 3]\n");
    let s = dir.write("s2.toml", &with_calibration(&bad));
    let err = run_err(&["run", &s, "--offline", "--out", &dir.arg("r")]);
    assert!(err.contains("bad.toml:2:1: gyro.bias_deg_h: unknown field `bias_deg_h`"), "{err}");
    let err =
        run_err(&["calibrate", "--preset", "adis16465", "--rates-deg-s", "200", "--out", &dir.arg("c.toml")]);
    assert!(err.contains("200 deg/s would clip"), "{err}");
}

#[test]
fn strapsim_imu_applies_a_calibration_file() {
    // Noise-free deterministic errors, calibrated and compensated: the output is the ideal IMU.
    let dir = TempDir::new("calibrate-imu");
    let imu = dir.write(
        "imu.toml",
        "[gyro]\nbias_deg_h = [10, -5, 3]\nscale_factor_ppm = [2000, -1000, 500]\n\
         misalignment_mrad = [[0, 0.5, -0.3], [0.2, 0, 0.4], [-0.1, 0.6, 0]]\n\
         [accel]\nbias_mg = [2, -1, 0.5]\nscale_factor_ppm = [300, 200, -100]\n",
    );
    let cal = dir.arg("cal.toml");
    run_ok(&["calibrate", "--imu-config", &imu, "--temperatures", "25", "--hold-s", "2", "--out", &cal]);
    let (truth, ideal) = (dir.arg("truth.csv"), dir.arg("ideal.csv"));
    run_ok(&["truth", "turn180", "--truth-out", &truth, "--imu-out", &ideal, "--duration", "20"]);
    let (raw, comp) = (dir.arg("raw.csv"), dir.arg("comp.csv"));
    run_ok(&["imu", &ideal, "--config", &imu, "--out", &raw]);
    run_ok(&["imu", &ideal, "--config", &imu, "--calibration", &cal, "--out", &comp]);
    let rows = |p: &str| -> Vec<Vec<f64>> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').skip(2).take(6).map(|x| x.parse().unwrap()).collect())
            .collect()
    };
    let (ideal, raw, comp) = (rows(&ideal), rows(&raw), rows(&comp));
    assert_eq!((ideal.len(), comp.len()), (2000, 2000));
    let worst = |a: &[Vec<f64>]| {
        a.iter()
            .zip(&ideal)
            .flat_map(|(r, i)| r.iter().zip(i).map(|(x, y)| (x - y).abs()))
            .fold(0.0, f64::max)
    };
    assert!(worst(&raw) > 1e-3, "the raw IMU has errors: {}", worst(&raw));
    assert!(worst(&comp) < 1e-9, "compensated: {}", worst(&comp));
}

#[test]
fn a_noise_free_adis16465_compensated_navigates_as_the_ideal_imu() {
    // The demo with the adis16465's misalignment (a 0.0167° rotation of both triads) and its
    // noise terms zeroed: compensated, the INS error is the ideal IMU's (the mechanization's own
    // error), to far below a millimetre; raw, the misalignment alone costs metres.
    let dir = TempDir::new("calibrate-nf");
    let demo = include_str!("../../scenarios/demo.toml");
    let imu = |calibration: &str, misalignment: &str| {
        format!(
            "[imu]\npreset = \"adis16465\"\n{calibration}\
             [imu.gyro]\narw_deg_sqrt_h = 0\nbias_instability_deg_h = 0\n{misalignment}\
             [imu.accel]\nbias_instability_ug = 0\nvrw_m_s_sqrt_h = 0\n{misalignment}"
        )
    };
    let table = "[imu]\npreset = \"adis16465\"\n";
    assert!(demo.contains(table));
    let imu_cfg = dir.write(
        "imu.toml",
        "preset = \"adis16465\"\n[gyro]\narw_deg_sqrt_h = 0\nbias_instability_deg_h = 0\n\
         [accel]\nbias_instability_ug = 0\nvrw_m_s_sqrt_h = 0\n",
    );
    let cal = dir.arg("cal.toml");
    run_ok(&["calibrate", "--imu-config", &imu_cfg, "--seed", "2026", "--out", &cal]);
    let zero = "misalignment_deg = [[0, 0, 0], [0, 0, 0], [0, 0, 0]]\n";
    let mut h = Vec::new();
    for (name, t) in [
        ("raw", imu("", "")),
        ("cal", imu(&format!("calibration = {cal:?}\n"), "")),
        ("ideal", imu("", zero)),
    ] {
        let s = dir.write(&format!("{name}.scenario.toml"), &demo.replace(table, &t));
        let out = dir.arg(name);
        run_ok(&["run", &s, "--offline", "--duration", "120", "--record", "nav,truth", "--out", &out, "-q"]);
        let m = metrics(&format!("{out}/nav.csv"), &format!("{out}/truth.csv"));
        h.push(m["metrics"]["horizontal_m"]["rmse"].as_f64().unwrap());
    }
    eprintln!("horizontal rmse: raw {:e} m, calibrated {:e} m, ideal {:e} m", h[0], h[1], h[2]);
    assert!(h[0] > 1.0, "raw: {}", h[0]);
    assert!((h[1] - h[2]).abs() < 1e-6, "calibrated {} vs ideal {}", h[1], h[2]);
}
