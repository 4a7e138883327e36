//! The chapter's procedures on the command line: the built-in chapter scenarios, `--level auto`
//! of the wavelet denoiser, the SNR table's zero-reference columns, and `compare`'s MSE column.

use crate::common::{TempDir, run_err, run_ok};

#[test]
fn the_chapter_scenarios_are_listed_and_use_the_chapter3_sensor() {
    let list = run_ok(&["scenarios"]);
    for name in [
        "static",
        "chapter3-straight",
        "chapter3-heading-altitude",
        "chapter3-turn180",
        "chapter3-turn180-pitch-up",
    ] {
        assert!(list.lines().any(|l| l.starts_with(&format!("{name} "))), "{name} missing from:\n{list}");
    }
    assert!(list.lines().any(|l| l.starts_with("static ") && l.contains("7200.0")), "{list}");
}

/// A chapter-style record (tones under white noise, SNR ≈ 4.5 dB) and its clean signal, with
/// the accelerometer z column noise only (its clean signal all zero, as a gyro's on a straight
/// and level flight nearly is).
fn chapter_style(dir: &TempDir) -> (String, String) {
    let header = "seq,time_s,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,accel_x_m_s2,accel_y_m_s2,accel_z_m_s2,temperature_c\n";
    let (mut clean, mut noisy) = (header.to_owned(), header.to_owned());
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut gauss = || {
        let mut u = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (a, b) = (u(), u());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    };
    let tone = |t: f64, f: &[(f64, f64)]| {
        f.iter().map(|(hz, a)| a * (2.0 * std::f64::consts::PI * hz * t).sin()).sum::<f64>()
    };
    // Up to 4.4 Hz: the level-4 band of 100 Hz (3.1–6.25 Hz) has signal, level 3 only noise.
    let mix = [(0.3, 1.0), (1.1, 0.7), (2.3, 0.5), (4.4, 0.4)];
    for k in 0..4000 {
        let t = (k as f64 + 0.5) / 100.0;
        let s = tone(t, &mix);
        let row = |v: [f64; 6]| {
            format!(
                "{k},{},{},{},{},{},{},{},25.0\n",
                (k + 1) as f64 / 100.0,
                v[0],
                v[1],
                v[2],
                v[3],
                v[4],
                v[5]
            )
        };
        clean += &row([s, s, s, s, s, 0.0]);
        let n: [f64; 6] = std::array::from_fn(|_| 0.55 * gauss());
        noisy += &row([s + n[0], s + n[1], s + n[2], s + n[3], s + n[4], n[5]]);
    }
    (dir.write("clean.csv", &clean), dir.write("noisy.csv", &noisy))
}

#[test]
fn level_auto_picks_the_level_above_the_first_band_with_signal_and_prints_it() {
    let dir = TempDir::new("level-auto");
    let (clean, noisy) = chapter_style(&dir);
    let out =
        run_ok(&["denoise", &noisy, "--level", "auto", "--reference", &clean, "--out", &dir.arg("auto.csv")]);
    for col in ["gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s", "accel_x_m_s2", "accel_y_m_s2"] {
        let line = out.lines().find(|l| l.trim_start().starts_with(col)).unwrap_or_else(|| panic!("{out}"));
        assert!(line.contains("level  3") && line.contains("level-4 details have a non-zero mean"), "{line}");
    }
    // Noise only: no level's mean is non-zero down to the deepest testable level; its SNR is
    // n/a (no signal).
    let z = out.lines().find(|l| l.trim_start().starts_with("accel_z_m_s2") && l.contains("level")).unwrap();
    assert!(z.contains("too few coefficients") && !z.contains("non-zero mean ("), "{z}");
    let z_snr = out.lines().find(|l| l.starts_with("accel_z_m_s2") && !l.contains("level")).unwrap();
    assert_eq!(z_snr.split_whitespace().collect::<Vec<_>>(), ["accel_z_m_s2", "n/a", "n/a", "n/a"], "{out}");
    let table = run_ok(&["denoise", &noisy, "--level", "auto", "--reference", &clean, "--snr-table"]);
    assert!(table.contains("level auto per prefix and column"), "{table}");
    let z_rows: Vec<&str> = table.lines().skip_while(|l| *l != "accel_z_m_s2").skip(2).take(4).collect();
    assert!(z_rows.iter().all(|l| l.contains("n/a") && !l.contains("inf")), "{z_rows:?}");
    // The fixed-level table has no -inf either.
    let fixed = run_ok(&["denoise", &noisy, "--level", "3", "--reference", &clean, "--snr-table"]);
    assert!(!fixed.contains("inf") && fixed.contains("n/a"), "{fixed}");
    let e = run_err(&["denoise", &noisy, "--level", "auto", "--stream", "--out", &dir.arg("s.csv")]);
    assert!(e.contains("--level auto: only for the offline wavelet transform"), "{e}");
}

#[test]
fn compare_text_leads_with_mse_and_the_json_keeps_its_values() {
    let dir = TempDir::new("compare-mse");
    let (truth, imu, nav) = (dir.arg("truth.csv"), dir.arg("imu.csv"), dir.arg("nav.csv"));
    run_ok(&["truth", "turn180", "--duration", "30", "--truth-out", &truth, "--imu-out", &imu]);
    let raw = dir.arg("raw.csv");
    run_ok(&["imu", &imu, "--preset", "chapter3", "--seed", "1", "--out", &raw]);
    run_ok(&["ins", &raw, "--init-from", &truth, "--out", &nav]);
    let text = run_ok(&["compare", &nav, &truth]);
    let json: serde_json::Value =
        serde_json::from_str(&run_ok(&["compare", &nav, &truth, "--json"])).unwrap();
    let header = text.lines().nth(1).unwrap();
    assert_eq!(
        header.split_whitespace().collect::<Vec<_>>(),
        ["error", "mse", "rmse", "std", "max_abs", "at_s", "final"]
    );
    for line in text.lines().skip(2) {
        let f: Vec<&str> = line.split_whitespace().collect();
        let m = &json["metrics"][f[0]];
        let (mse, rmse): (f64, f64) = (f[1].parse().unwrap(), f[2].parse().unwrap());
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-4 * b.abs() + 1e-300;
        assert!(close(mse, m["mse"].as_f64().unwrap()) && close(rmse, m["rmse"].as_f64().unwrap()), "{line}");
    }
}
