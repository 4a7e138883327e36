//! `strapsim denoise`: real runs of the binary on small generated CSV files.

use std::path::{Path, PathBuf};

use strapsim_protocol::csv::IMU_HEADER;

use crate::common::{TempDir, fails_with, p, run as strapsim, succeeds, text};

/// A fresh directory for one test, removed at its end.
fn scratch(name: &str) -> TempDir {
    TempDir::new(&format!("denoise-{name}"))
}

/// Writes an ideal IMU file (slow sines, gravity) and a noisy copy (fixed-seed uniform noise).
fn write_pair(dir: &Path, n: usize) -> (PathBuf, PathBuf) {
    let (ideal, raw) = (dir.join("ideal.csv"), dir.join("raw.csv"));
    let mut a = format!("{IMU_HEADER}\n");
    let mut b = a.clone();
    let mut s: u64 = 12345;
    let mut noise = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0
    };
    for k in 0..n {
        let t = (k + 1) as f64 * 0.01;
        let clean = [0.1 * (0.3 * t).sin(), 0.05 * (0.2 * t).cos(), 0.02, 0.5 * (0.1 * t).sin(), 0.1, -9.8];
        let cells = |v: &[f64]| v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(",");
        let noisy: Vec<f64> = clean.iter().map(|c| c + 0.5 * c.abs().max(0.02) * noise()).collect();
        a += &format!("{k},{t:?},{},25\n", cells(&clean));
        b += &format!("{k},{t:?},{},25\n", cells(&noisy));
    }
    std::fs::write(&ideal, a).unwrap();
    std::fs::write(&raw, b).unwrap();
    (ideal, raw)
}

#[test]
fn denoise_writes_an_imu_csv_with_the_input_rows_and_reports_snr_per_column() {
    let dir = scratch("snr");
    let (ideal, raw) = write_pair(&dir, 3000);
    let out = dir.join("clean.csv");
    let o = strapsim(&["denoise", p(&raw), "--reference", p(&ideal), "--out", p(&out)]);
    succeeds(&o);
    let clean = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = clean.lines().collect();
    assert_eq!(lines[0], IMU_HEADER);
    assert_eq!(lines.len(), 3001);
    assert!(lines[1].starts_with("0,0.01,") && lines[1].ends_with(",25.0"), "{}", lines[1]);
    let stdout = text(&o.stdout);
    assert!(stdout.starts_with("column"), "{stdout}");
    for line in stdout.lines().skip(1) {
        let cells: Vec<f64> = line.split_whitespace().skip(1).map(|c| c.parse().unwrap()).collect();
        assert!(cells[2] > 3.0, "improvement below 3 dB: {line}");
    }
}

#[test]
fn the_live_stage_over_a_file_equals_the_offline_transform_in_symmetric_mode() {
    let dir = scratch("stream");
    let (_, raw) = write_pair(&dir, 1500);
    let (a, b) = (dir.join("offline.csv"), dir.join("stream.csv"));
    assert!(strapsim(&["denoise", p(&raw), "--out", p(&a)]).status.success());
    let o = strapsim(&["denoise", p(&raw), "--stream", "--block", "16", "--out", p(&b)]);
    let err = succeeds(&o);
    assert!(err.contains("latency 64 samples (0.64 s)"), "{err}");
    let parse = |f: &Path| -> Vec<f64> {
        std::fs::read_to_string(f)
            .unwrap()
            .lines()
            .skip(1)
            .flat_map(|l| l.split(',').skip(2).map(|c| c.parse::<f64>().unwrap()).collect::<Vec<_>>())
            .collect()
    };
    let (x, y) = (parse(&a), parse(&b));
    assert_eq!(x.len(), y.len());
    let e = x.iter().zip(&y).map(|(u, v)| (u - v).abs()).fold(0.0, f64::max);
    assert!(e <= 1e-12, "{e:e}");
}

#[test]
fn snr_table_has_the_layout_of_table_3_5() {
    let dir = scratch("table");
    let (ideal, raw) = write_pair(&dir, 3500);
    let o = strapsim(&["denoise", p(&raw), "--reference", p(&ideal), "--snr-table"]);
    succeeds(&o);
    let stdout = text(&o.stdout);
    assert!(stdout.contains("lowpass: lowpass Butterworth order 4, cutoff 6.25 Hz"), "{stdout}");
    let gyro_y = stdout.split("gyro_y_rad_s\n").nth(1).expect("a block per column");
    let rows: Vec<&str> = gyro_y.lines().skip(1).take_while(|l| !l.is_empty()).collect();
    let counts: Vec<&str> = rows.iter().map(|l| l.split_whitespace().next().unwrap()).collect();
    assert_eq!(counts, ["1000", "2000", "3000"], "{gyro_y}");
}

#[test]
fn an_unknown_wavelet_is_a_clear_error() {
    let dir = scratch("wavelet");
    let (_, raw) = write_pair(&dir, 200);
    let o = strapsim(&["denoise", p(&raw), "--wavelet", "db42", "--out", p(&dir.join("o.csv"))]);
    fails_with(&o, "unknown wavelet `db42`: expected db1 … db20");
}

#[test]
fn a_level_too_deep_for_the_record_is_a_clear_error() {
    let dir = scratch("level");
    let (_, raw) = write_pair(&dir, 100);
    let o = strapsim(&["denoise", p(&raw), "--level", "5", "--out", p(&dir.join("o.csv"))]);
    fails_with(&o, "gyro_x_rad_s: level 5 is too deep for 100 samples with db4: at most 3");
}

#[test]
fn a_cutoff_at_or_above_nyquist_is_a_clear_error() {
    let dir = scratch("cutoff");
    let (_, raw) = write_pair(&dir, 200);
    let o = strapsim(&[
        "denoise",
        p(&raw),
        "--method",
        "lowpass",
        "--cutoff-hz",
        "50",
        "--out",
        p(&dir.join("o.csv")),
    ]);
    fails_with(&o, "cutoff 50 Hz is not below the Nyquist frequency 50 Hz of 100 Hz samples");
    let o = strapsim(&["denoise", p(&raw), "--method", "lowpass", "--out", p(&dir.join("o.csv"))]);
    fails_with(&o, "needs a cutoff frequency");
    let o = strapsim(&[
        "denoise",
        p(&raw),
        "--method",
        "lowpass",
        "--cutoff-hz",
        "5",
        "--order",
        "0",
        "--out",
        "o.csv",
    ]);
    fails_with(&o, "Butterworth order 0 is not in 1 ..= 20");
}

#[test]
fn a_bad_csv_row_is_reported_with_file_and_line() {
    let dir = scratch("csv");
    let raw = dir.join("raw.csv");
    std::fs::write(&raw, format!("{IMU_HEADER}\n0,0.01,0,0,0,0,0,-9.8,25\n1,0.02,0,x,0,0,0,-9.8,25\n"))
        .unwrap();
    let o = strapsim(&["denoise", p(&raw), "--out", p(&dir.join("o.csv"))]);
    fails_with(&o, &format!("{}:3: gyro_y_rad_s: expected a number, found `x`", raw.display()));
}

#[test]
fn a_reference_with_other_rows_is_a_clear_error() {
    let dir = scratch("reference");
    let (ideal, raw) = write_pair(&dir, 300);
    let short = dir.join("short.csv");
    let text_ideal = std::fs::read_to_string(&ideal).unwrap();
    std::fs::write(&short, text_ideal.lines().take(101).collect::<Vec<_>>().join("\n") + "\n").unwrap();
    let o = strapsim(&["denoise", p(&raw), "--reference", p(&short), "--out", p(&dir.join("o.csv"))]);
    fails_with(&o, "100 rows, but");
}

#[test]
fn config_file_errors_name_line_column_and_key() {
    let dir = scratch("config");
    let (_, raw) = write_pair(&dir, 200);
    let cfg = dir.join("d.toml");
    std::fs::write(&cfg, "name = \"a scenario\"\n[denoise]\nwavelet = \"db4\"\nlevel = -2\n").unwrap();
    let o = strapsim(&["denoise", p(&raw), "--config", p(&cfg), "--out", p(&dir.join("o.csv"))]);
    fails_with(&o, &format!("{}:4:9: denoise.level: expected a level in 1 ..= 16", cfg.display()));
    std::fs::write(&cfg, "[denoise]\nmethod = \"moving-average\"\nwindow = 7\n").unwrap();
    let out = dir.join("o.csv");
    let o = strapsim(&["denoise", p(&raw), "--config", p(&cfg), "--out", p(&out)]);
    let err = succeeds(&o);
    assert!(err.contains("moving-average window 7"), "{err}");
}

/// The row of `table` whose denoiser name starts with `name`: its numeric cells.
fn delay_row(table: &str, name: &str) -> Vec<f64> {
    let line =
        table.lines().find(|l| l.starts_with(name)).unwrap_or_else(|| panic!("no row `{name}` in\n{table}"));
    line[name.len()..].split_whitespace().filter_map(|c| c.parse().ok()).collect()
}

#[test]
fn the_delay_table_gives_each_live_denoiser_its_delay_lag_and_noise_reduction() {
    let dir = scratch("delay-table");
    let (ideal, raw) = write_pair(&dir, 3000);
    let o = strapsim(&["denoise", p(&raw), "--reference", p(&ideal), "--delay-table"]);
    succeeds(&o);
    let table = text(&o.stdout);
    // Columns: delay, delay_ms, lag, gyro_db, accel_db, gyro_db@lag, accel_db@lag.
    let none = delay_row(&table, "none");
    assert_eq!(none, vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], "{table}");
    // db4 at level 3: the filter's support (8 − 1)(2³ − 1) = 49 samples at block 1; a block of
    // 64 outputs adds what a block waits for; the output is the same at every block.
    let block1 = delay_row(&table, "wavelet db4 L3 approx, block 1 ");
    let block64 = delay_row(&table, "wavelet db4 L3 approx, block 64");
    assert_eq!(block1[0], 49.0, "{table}");
    assert_eq!(block1[1], 490.0, "{table}");
    assert!(block64[0] > block1[0], "{table}");
    assert_eq!(block1[3..], block64[3..], "{table}");
    assert!(block1[3] > 3.0 && block1[4] > 3.0, "the wavelet reduces the noise: {table}");
    // A causal low-pass holds nothing back but lags: aligned, it reduces the noise.
    let butter = delay_row(&table, "causal Butterworth order 4, 6.25 Hz");
    assert_eq!(butter[0], 0.0, "{table}");
    assert!(butter[2] >= 1.0, "a phase lag of a few samples: {table}");
    assert!(butter[5] > butter[3], "aligning removes the lag's error: {table}");
    // A centred moving average of 2h + 1 samples waits for h.
    assert_eq!(delay_row(&table, "moving average, 9 samples")[0], 4.0, "{table}");
}
