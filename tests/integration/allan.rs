//! `strapsim allan` as a user runs it: the real binary on files written here.

use std::path::{Path, PathBuf};
use std::process::Output;

use strapsim_protocol::csv::{IMU_HEADER, write_all};
use strapsim_protocol::raw::RawWriter;
use strapsim_protocol::{ImuSample, SampleHeader};

use crate::common::{TempDir, p, run as strapsim, text};

fn dir(tag: &str) -> TempDir {
    TempDir::new(&format!("allan-{tag}"))
}

/// Deterministic noise in [−0.5, 0.5) (xorshift64*), enough for a curve to exist.
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

fn samples(rows: usize) -> Vec<ImuSample> {
    let mut n = Noise(0x5eed);
    (0..rows)
        .map(|k| ImuSample {
            header: SampleHeader::new(k as u64, (k as i64 + 1) * 10_000_000),
            gyro_rad_s: [1e-3 * n.next(), 1e-3 * n.next(), 7.29e-5 + 1e-3 * n.next()],
            accel_m_s2: [1e-2 * n.next(), 1e-2 * n.next(), -9.80665 + 1e-2 * n.next()],
            temperature_c: 25.0,
        })
        .collect()
}

/// `rows` as the IMU CSV `name` in `dir`.
fn imu_csv(dir: &TempDir, name: &str, rows: &[ImuSample]) -> PathBuf {
    let path = dir.path(name);
    write_all(&path, rows).unwrap();
    path
}

/// The error line of a failed run, with the file path replaced by `FILE`.
fn failure(o: &Output, path: &str) -> String {
    assert!(!o.status.success(), "expected a failure, stdout: {}", text(&o.stdout));
    assert_eq!(o.status.code(), Some(1));
    text(&o.stderr).trim().replace(path, "FILE")
}

#[test]
fn allan_prints_a_table_per_column_and_writes_the_plot() {
    let d = dir("text");
    let csv = imu_csv(&d, "imu.csv", &samples(4000));
    let svg = d.join("allan.svg");
    let o = strapsim(&["allan", p(&csv), "--plot", p(&svg), "--units", "datasheet"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = String::from_utf8(o.stdout).unwrap();
    for c in strapsim_protocol::csv::IMU_SENSOR_COLUMNS {
        assert!(out.contains(&format!("\n{c} (mean")), "{c} missing:\n{out}");
    }
    assert!(out.contains("4000 csv samples at 100 Hz") && out.contains("deg/√h"), "{out}");
    let plot = std::fs::read_to_string(&svg).unwrap();
    assert!(plot.starts_with("<svg") && plot.matches("<clipPath").count() == 6);
    assert!(!d.join("allan.svg.tmp").exists());
}

#[test]
fn allan_json_holds_the_requested_columns_in_the_documented_schema() {
    let d = dir("json");
    let csv = imu_csv(&d, "imu.csv", &samples(3000));
    let o =
        strapsim(&["allan", p(&csv), "--json", "--columns", "accel_z_m_s2,gyro_x_rad_s", "--taus", "decade"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["schema"], "strapsim.allan/1");
    assert_eq!(v["taus"], "decade");
    assert_eq!(v["rate_hz"], 100.0);
    let names: Vec<&str> =
        v["columns"].as_array().unwrap().iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["accel_z_m_s2", "gyro_x_rad_s"]);
    let m: Vec<u64> = v["columns"][0]["m"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).collect();
    assert_eq!(m, [1, 2, 4, 10, 20, 40, 100, 200, 400, 1000]);
    assert_eq!(v["columns"][0]["n"][0], 3000 - 2 + 1, "N − 2m + 1 at m = 1");
    assert!(v["columns"][1]["ieee952"]["N"]["identifiable"].as_bool().unwrap());
}

#[test]
fn allan_reads_the_recorders_raw_dump_like_the_csv() {
    let d = dir("raw");
    let rows = samples(2500);
    let csv = imu_csv(&d, "imu.csv", &rows);
    let raw = d.join("imu.raw");
    let mut w = RawWriter::<ImuSample>::create(&raw).unwrap();
    rows.iter().for_each(|r| w.write(r).unwrap());
    w.finish().unwrap();
    let run = |file: &Path| -> serde_json::Value {
        let o = strapsim(&["allan", p(file), "--json"]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let (a, b) = (run(&csv), run(&raw));
    assert_eq!(b["format"], "raw");
    assert_eq!(a["columns"], b["columns"], "the CSV holds the same f64 values as the dump");
}

fn rows_text(from: usize, to: usize) -> String {
    (from..to).map(|k| format!("{k},{},0.1,0.2,0.3,0.4,0.5,-9.8,25\n", (k + 1) as f64 * 0.01)).collect()
}

#[test]
fn allan_fails_on_a_missing_column_naming_the_file_and_header_line() {
    let d = dir("missing");
    let file = d.write("imu.csv", &format!("seq,time_s,gyro_x_rad_s\n{}", "0,0.01,1\n1,0.02,2\n2,0.03,3\n"));
    let o = strapsim(&["allan", &file]);
    assert_eq!(
        failure(&o, &file),
        "strapsim: error: FILE:1: header: no column `gyro_y_rad_s` (the header is `seq,time_s,gyro_x_rad_s`)"
    );
    assert!(strapsim(&["allan", &file, "--columns", "gyro_x_rad_s"]).status.success());
}

#[test]
fn allan_fails_on_a_non_numeric_cell_naming_file_line_and_column() {
    let d = dir("cell");
    let file =
        d.write("imu.csv", &format!("{IMU_HEADER}\n{}9,0.1,0.1,0.2,n/a,0.4,0.5,-9.8,25\n", rows_text(0, 9)));
    let o = strapsim(&["allan", &file]);
    assert_eq!(failure(&o, &file), "strapsim: error: FILE:11: gyro_z_rad_s: expected a number, found `n/a`");
}

#[test]
fn allan_fails_on_too_few_samples_for_any_tau() {
    let d = dir("few");
    let file = d.write("imu.csv", &format!("{IMU_HEADER}\n{}", rows_text(0, 2)));
    let o = strapsim(&["allan", &file]);
    assert_eq!(
        failure(&o, &file),
        "strapsim: error: FILE:3: only 2 samples; the Allan deviation needs at least 3 (m = 1 needs N − 2m + 1 ≥ 2)"
    );
}

#[test]
fn allan_fails_on_non_uniform_time_naming_the_first_bad_line_unless_the_rate_is_given() {
    let d = dir("time");
    let file = d.write("imu.csv", &format!("{IMU_HEADER}\n{}{}", rows_text(0, 20), rows_text(21, 40)));
    let o = strapsim(&["allan", &file]);
    let e = failure(&o, &file);
    assert!(
        e.starts_with("strapsim: error: FILE:22: time_s: not uniformly sampled: the interval from 0.2 s to 0.22 s is 0.02 s"),
        "{e}"
    );
    let o = strapsim(&["allan", &file, "--rate", "100", "--json"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["rate_source"], "--rate");
    assert_eq!(v["samples"], 39);
}

#[test]
fn allan_rejects_an_unknown_tau_set_and_column() {
    let d = dir("args");
    let file = d.write("imu.csv", &format!("{IMU_HEADER}\n{}", rows_text(0, 10)));
    let o = strapsim(&["allan", &file, "--taus", "weekly"]);
    assert!(
        !o.status.success() && text(&o.stderr).contains("expected `octave`, `decade`, `all`"),
        "{}",
        text(&o.stderr)
    );
    let o = strapsim(&["allan", &file, "--columns", "gyro_w"]);
    assert!(failure(&o, &file).contains("--columns: `gyro_w` is not a sensor column"), "{}", text(&o.stderr));
}

/// The IMU error model's output for a known preset, fed to the
/// analysis, gives back the preset's white noise and random walk coefficients within the
/// statistical tolerance of the record: 3 × eq. 3.28's relative error 1/√(2(N/m − 1)) at the
/// middle (geometric mean τ) of the region the reading used, where a line fitted over the
/// region is as uncertain as one point there.
#[test]
fn allan_recovers_the_white_noise_and_random_walk_of_a_preset() {
    use strapsim_analysis::allan::{TauSet, Term, identify, oadev};
    use strapsim_imu::{ImuConfig, ImuErrorModel};

    // EuRoC's ADIS16448: only white noise and (rate) random walk, in Kalibr's units.
    let cfg = ImuConfig::preset("adis16448-euroc").expect("preset exists");
    let (n_gyro, k_gyro) = (1.6968e-4, 1.9393e-5); // rad/s/√Hz = rad/√s; rad/s²/√Hz = rad/s/√s
    let (n_accel, k_accel) = (2.0e-3, 3.0e-3); // m/s²/√Hz; m/s³/√Hz
    let rate = 100.0;
    let n = 2 * 3600 * 100; // 2 h
    let mut model = ImuErrorModel::new(&cfg, 7, rate).expect("valid model");
    let (mut gx, mut ax) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 1..=n as u64 {
        let ideal = ImuSample {
            header: SampleHeader::new(k - 1, k as i64 * 10_000_000),
            accel_m_s2: [0.0, 0.0, -9.81],
            temperature_c: 25.0,
            ..Default::default()
        };
        let m = model.process(&ideal);
        gx.push(m.gyro_rad_s[0]);
        ax.push(m.accel_m_s2[0]);
    }
    for (what, data, want_n, want_k) in [("gyro x", &gx, n_gyro, k_gyro), ("accel x", &ax, n_accel, k_accel)]
    {
        let id = identify(&oadev(data, rate, &TauSet::Octave));
        for (term, want) in [(Term::RandomWalk, want_n), (Term::RateRandomWalk, want_k)] {
            let r = id.get(term);
            let got = r.value.unwrap_or_else(|| panic!("{what}: {term:?} not identified: {}", r.note));
            let (lo, hi) = r.region_tau_s.expect("a reading has its region");
            let m = ((lo * hi).sqrt() * rate).round();
            let tol = 3.0 / (2.0 * (n as f64 / m - 1.0)).sqrt();
            let rel = (got - want).abs() / want;
            eprintln!(
                "{what} {term:?}: {got:.4e} vs {want:.4e} ({:.2} % off, tolerance {:.2} %, τ {lo}..{hi} s)",
                rel * 100.0,
                tol * 100.0
            );
            assert!(rel <= tol, "{what} {term:?}: {got} vs {want}: {rel} > {tol}");
        }
    }
}

#[test]
fn a_record_that_is_not_static_is_analysed_with_a_warning_and_a_static_one_without() {
    let d = dir("static-check");
    let flight = d.arg("flight");
    let o = strapsim(&["truth", "turn180", "--truth-out", &d.arg("t.csv"), "--imu-out", &flight]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let o = strapsim(&["allan", &flight]);
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("does not look static (its gyro_"), "{err}");
    assert!(err.contains("strapsim run static"), "{err}");
    let run = d.arg("static");
    let o =
        strapsim(&["run", "static", "--offline", "--duration", "120", "--record", "imu/raw", "--out", &run]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let o = strapsim(&["allan", &format!("{run}/imu_raw.csv")]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(!text(&o.stderr).contains("does not look static"), "{}", text(&o.stderr));
}
