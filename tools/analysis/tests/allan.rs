//! Allan analysis through the public API: synthetic noise of known coefficients (fixed seeds),
//! an exact reference for precision, the allantools fixture, the reader, the reports.
//!
//! Every identification tolerance is computed from the record: 3 × the chapter's relative
//! error 1/√(2(N/m − 1)) (eq. 3.28) at the curve point nearest the τ where the coefficient is
//! read.

use std::path::{Path, PathBuf};

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use strapsim_analysis::allan::input::{self, Column, Format, InputError, ReadOptions};
use strapsim_analysis::allan::{
    self, AllanCurve, ColumnAnalysis, PlotUnits, SensorKind, Source, TauSet, Term, cluster_sizes, fit,
    identify, oadev,
};
use strapsim_protocol::csv::{CsvWriter, IMU_HEADER};
use strapsim_protocol::raw::RawWriter;
use strapsim_protocol::{ImuSample, SampleHeader};

/// Standard normal samples (Box–Muller on ChaCha8 uniforms).
struct Gauss(ChaCha8Rng);

impl Gauss {
    fn new(seed: u64) -> Self {
        Gauss(ChaCha8Rng::seed_from_u64(seed))
    }
    fn uniform(&mut self) -> f64 {
        ((self.0.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn next(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// White rate noise of angle random walk `n` (unit/√s) at `rate` Hz.
fn white(n: f64, rate: f64, len: usize, seed: u64) -> Vec<f64> {
    let sd = n * rate.sqrt();
    let mut g = Gauss::new(seed);
    (0..len).map(|_| sd * g.next()).collect()
}

/// Rate random walk `k` (unit/s/√s) as an IMU with the interval convention (SPEC §1) sees it:
/// each sample is the exact average over its interval of a Wiener process of intensity k², i.e.
/// `W_{k−1} + ΔW/2 + k·√(τ0/12)·z` (the average is jointly Gaussian with the increment ΔW).
/// Point samples of W would raise σ at m = 1 by 22 % (σ²(m) = k²τ0 (2m² + 1)/(6m)).
fn random_walk(k: f64, rate: f64, len: usize, seed: u64) -> Vec<f64> {
    let tau0 = 1.0 / rate;
    let mut g = Gauss::new(seed);
    let mut w = 0.0;
    (0..len)
        .map(|_| {
            let dw = k * tau0.sqrt() * g.next();
            let avg = w + dw / 2.0 + k * (tau0 / 12.0).sqrt() * g.next();
            w += dw;
            avg
        })
        .collect()
}

/// A pulse-counting gyro with angle LSB `q` and non-subtractive uniform dither, turning at a
/// constant rate: the output is a whole number of pulses per sample, so the rate is quantized
/// to q/τ0. The angle error is white with mean variance q²/6 (dither over an equidistributed
/// fraction), so Q = q/√6 (σ² = 3Q²/τ², IEEE Std 952).
fn quantized(q: f64, omega: f64, rate: f64, len: usize, seed: u64) -> Vec<f64> {
    let mut g = Gauss::new(seed);
    let tau0 = 1.0 / rate;
    let mut last = 0.0f64;
    (1..=len)
        .map(|k| {
            let theta = omega * k as f64 * tau0;
            let counts = (theta / q + g.uniform()).floor();
            let out = (counts - last) * q / tau0;
            last = counts;
            out
        })
        .collect()
}

/// 3 × eq. 3.28 at the curve point nearest `tau`.
fn tolerance(curve: &AllanCurve, tau: f64) -> f64 {
    let p = curve
        .points
        .iter()
        .min_by(|a, b| (a.tau_s / tau).ln().abs().total_cmp(&(b.tau_s / tau).ln().abs()))
        .expect("a nonempty curve");
    3.0 * p.err
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("strapsim-allan-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn octave_and_decade_grids_stop_at_half_the_record() {
    assert_eq!(cluster_sizes(2, &TauSet::Octave), Vec::<usize>::new());
    assert_eq!(cluster_sizes(3, &TauSet::Octave), vec![1]);
    assert_eq!(cluster_sizes(17, &TauSet::Octave), vec![1, 2, 4, 8]);
    assert_eq!(cluster_sizes(16, &TauSet::Octave), vec![1, 2, 4]);
    assert_eq!(cluster_sizes(1000, &TauSet::Decade), vec![1, 2, 4, 10, 20, 40, 100, 200, 400]);
    assert_eq!(cluster_sizes(11, &TauSet::All), vec![1, 2, 3, 4, 5]);
    assert_eq!(cluster_sizes(1000, &TauSet::PerDecade(3)), vec![1, 2, 5, 10, 22, 46, 100, 215, 464]);
    assert_eq!("octave".parse::<TauSet>(), Ok(TauSet::Octave));
    assert_eq!("7".parse::<TauSet>(), Ok(TauSet::PerDecade(7)));
    assert!("weekly".parse::<TauSet>().is_err());
}

#[test]
fn white_noise_gives_its_angle_random_walk_within_the_statistical_tolerance() {
    let (n_true, rate) = (2.5e-4, 100.0);
    let curve = oadev(&white(n_true, rate, 400_000, 1), rate, &TauSet::Octave);
    let tol = tolerance(&curve, 1.0);
    let id = identify(&curve);
    let reading = id.value(Term::RandomWalk).expect("N is identifiable on white noise");
    assert!(rel(reading, n_true) <= tol, "IEEE 952 N = {reading:e}, true {n_true:e}, tolerance {tol}");
    let f = fit(&curve);
    assert!(
        rel(f.value(Term::RandomWalk), n_true) <= tol,
        "fit N = {:e}, tolerance {tol}",
        f.value(Term::RandomWalk)
    );
    // The slope −½ covers the whole curve: no other line, no minimum.
    for t in [Term::Quantization, Term::BiasInstability, Term::RateRandomWalk, Term::RateRamp] {
        assert_eq!(id.value(t), None, "{t:?} on white noise: {:?}", id.get(t));
    }
    println!(
        "white: N reading {:.2e}, fit {:.2e} (rel), tolerance {tol:.2e}",
        rel(reading, n_true),
        rel(f.value(Term::RandomWalk), n_true)
    );
    let r = id.get(Term::RandomWalk);
    assert!(r.region_tau_s.unwrap().0 <= 0.01 + 1e-12 && !r.extrapolated, "{r:?}");
}

#[test]
fn rate_random_walk_gives_its_coefficient_within_the_statistical_tolerance() {
    let (k_true, rate) = (3e-6, 10.0);
    let curve = oadev(&random_walk(k_true, rate, 400_000, 2), rate, &TauSet::Octave);
    let tol = tolerance(&curve, 3.0);
    let id = identify(&curve);
    let reading = id.value(Term::RateRandomWalk).expect("K is identifiable on a random walk");
    assert!(rel(reading, k_true) <= tol, "IEEE 952 K = {reading:e}, true {k_true:e}, tolerance {tol}");
    let f = fit(&curve);
    assert!(
        rel(f.value(Term::RateRandomWalk), k_true) <= tol,
        "fit K = {:e}, tolerance {tol}",
        f.value(Term::RateRandomWalk)
    );
    assert_eq!(id.value(Term::RandomWalk), None, "{:?}", id.get(Term::RandomWalk));
    println!(
        "random walk: K reading {:.2e}, fit {:.2e} (rel), tolerance {tol:.2e}",
        rel(reading, k_true),
        rel(f.value(Term::RateRandomWalk), k_true)
    );
}

#[test]
fn quantized_rate_gives_its_quantization_coefficient_within_the_statistical_tolerance() {
    let (q, rate) = (1e-5, 100.0);
    let q_true = q / 6f64.sqrt();
    let curve = oadev(&quantized(q, 0.0123456789, rate, 200_000, 3), rate, &TauSet::Octave);
    let tol = tolerance(&curve, 3f64.sqrt());
    // The pulse counter's dither is inside it, invisible in the record: with no white rate
    // noise that could dither a quantizer, the line reading refuses Q (an undithered quantizer's
    // −1 line does not give its step); the fit gives it.
    let id = identify(&curve);
    let r = id.get(Term::Quantization);
    assert!(r.value.is_none() && r.note.contains("not white"), "{r:?}");
    let f = fit(&curve);
    assert!(
        rel(f.value(Term::Quantization), q_true) <= tol,
        "fit Q = {:e}, tolerance {tol}",
        f.value(Term::Quantization)
    );
    println!("quantized: Q fit {:.2e} (rel), tolerance {tol:.2e}", rel(f.value(Term::Quantization), q_true));
}

#[test]
fn a_mixture_of_white_noise_and_rate_random_walk_is_separated_by_readings_and_fit() {
    // N and K cross at τ = 3N²/K² = 10 s.
    let (n_true, rate) = (1e-3, 50.0);
    let k_true = n_true * (3.0f64 / 10.0).sqrt();
    let len = 1_000_000;
    let w = white(n_true, rate, len, 4);
    let r = random_walk(k_true, rate, len, 5);
    let data: Vec<f64> = w.iter().zip(&r).map(|(a, b)| a + b).collect();
    let curve = oadev(&data, rate, &TauSet::Octave);
    let id = identify(&curve);
    let f = fit(&curve);
    let n_read = id.value(Term::RandomWalk).expect("N region");
    let tn = tolerance(&curve, 1.0);
    assert!(rel(n_read, n_true) <= tn, "IEEE N {n_read:e} vs {n_true:e} tol {tn}");
    assert!(rel(f.value(Term::RandomWalk), n_true) <= tn, "fit N {:e} tol {tn}", f.value(Term::RandomWalk));
    // K is read at 3 s by extending the +½ line from the region where it shows, beyond the
    // crossover: the τ used is the region's point nearest 3 s, and so is the tolerance.
    let k = id.get(Term::RateRandomWalk);
    let k_read = k.value.expect("K region");
    assert!(k.extrapolated && k.region_tau_s.unwrap().0 > 10.0, "{k:?}");
    let tk = 3.0 * k.rel_err.unwrap();
    assert!(rel(k_read, k_true) <= tk, "IEEE K {k_read:e} vs {k_true:e} tol {tk}");
    assert!(
        rel(f.value(Term::RateRandomWalk), k_true) <= tk,
        "fit K {:e} vs {k_true:e} tol {tk}",
        f.value(Term::RateRandomWalk)
    );
    println!(
        "mixture: N reading {:.2e}, fit {:.2e}, tolerance {tn:.2e}; K reading {:.2e}, fit {:.2e}, tolerance {tk:.2e}",
        rel(n_read, n_true),
        rel(f.value(Term::RandomWalk), n_true),
        rel(k_read, k_true),
        rel(f.value(Term::RateRandomWalk), k_true)
    );
}

#[test]
fn a_constant_signal_has_zero_deviation_and_nothing_identifiable() {
    for c in [0.0, 0.1, -9.80665, 1e300] {
        let curve = oadev(&vec![c; 1000], 100.0, &TauSet::Octave);
        assert_eq!(curve.points.len(), 9);
        assert!(curve.points.iter().all(|p| p.adev == 0.0 && p.adev_err_allantools == 0.0), "{c}: {curve:?}");
        let id = identify(&curve);
        assert!(id.readings.iter().all(|r| r.value.is_none()));
        let f = fit(&curve);
        assert!(f.terms.iter().all(|t| t.value == 0.0 && t.std.is_none()) && f.chi2_per_dof == 0.0);
        let a = ColumnAnalysis { name: "gyro_x_rad_s", kind: SensorKind::Gyro, curve, ieee952: id, fit: f };
        let src = Source {
            path: "c.csv",
            format: "csv",
            rate_hz: 100.0,
            rate_from_time: true,
            samples: 1000,
            taus: TauSet::Octave,
        };
        let text = serde_json::to_string(&allan::json(&src, std::slice::from_ref(&a))).unwrap();
        assert!(!text.contains("NaN") && !text.contains("inf"), "{text}");
        assert!(!allan::svg(&[a], PlotUnits::Si, "c").contains("NaN"));
    }
}

/// σ(τ) from window sums of exact differences: for data within a factor 2 of each other
/// every `x_a − x_b` is exact (Sterbenz), so the only rounding is in compensated sums.
#[test]
fn the_threaded_analysis_gives_the_single_threaded_curve_to_the_bit() {
    // Long enough for several tasks of second-difference sums per column (256 tiles of 2048),
    // three columns side by side in one integration pass, and a constant column among them.
    let rate = 100.0;
    let len = 600_001;
    let data = [
        white(2e-4, rate, len, 31),
        random_walk(1e-5, rate, len, 32).iter().map(|x| x - 9.80665).collect::<Vec<_>>(),
        vec![7.25; len],
        white(3e-3, rate, len, 33),
    ];
    let cols: Vec<Column> = data
        .iter()
        .map(|d| Column { name: "gyro_x_rad_s", kind: SensorKind::Gyro, data: d.clone() })
        .collect();
    for threads in [1, 2, 3, 5] {
        let got = allan::analyze(cols.clone(), rate, &TauSet::Octave, threads);
        for (a, d) in got.iter().zip(&data) {
            let want = oadev(d, rate, &TauSet::Octave);
            assert_eq!(a.curve, want, "threads {threads}");
            assert!(want.points.len() >= 18);
        }
    }
}

fn exact_reference(x: &[f64], m: usize, rate: f64) -> f64 {
    fn neumaier(it: impl Iterator<Item = f64>) -> f64 {
        let (mut s, mut c) = (0.0f64, 0.0f64);
        for v in it {
            let t = s + v;
            c += if s.abs() >= v.abs() { (s - t) + v } else { (v - t) + s };
            s = t;
        }
        s + c
    }
    let n = x.len() + 1 - 2 * m;
    // θ_k = Σ_{j<k} x_j, so θ_{k+2m} − 2θ_{k+m} + θ_k = Σ_{j<m} (x_{k+m+j} − x_{k+j}).
    let sq = neumaier((0..n).map(|k| {
        let d = neumaier((0..m).map(|j| x[k + m + j] - x[k + j]));
        d * d
    }));
    let _ = rate;
    (sq / (2.0 * n as f64)).sqrt() / m as f64
}

#[test]
fn a_large_mean_costs_no_precision() {
    // An accelerometer z axis: −9.8 m/s² with 100 µg noise and a slow drift.
    let rate = 100.0;
    let w = white(1e-4, rate, 6000, 6);
    let r = random_walk(1e-5, rate, 6000, 7);
    let x: Vec<f64> = w.iter().zip(&r).map(|(a, b)| -9.80665 + a + b).collect();
    let curve = oadev(&x, rate, &TauSet::Octave);
    assert_eq!(allan::oadev_owned(x.clone(), rate, &TauSet::Octave), curve, "in place = copied");
    let mut worst: f64 = 0.0;
    for p in &curve.points {
        let e = exact_reference(&x, p.m, rate);
        worst = worst.max(rel(p.adev, e));
    }
    assert!(worst <= 1e-12, "worst relative error {worst:e}");
    println!("large mean: worst relative error against the exact reference {worst:e}");
}

// ---------------------------------------------------------------- allantools fixture

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name)
}

#[test]
fn oadev_agrees_with_allantools_to_1e_9_on_the_committed_fixture() {
    let expected: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixture("allantools_oadev.json")).unwrap()).unwrap();
    let record = input::read(&fixture("allantools_input.csv"), &ReadOptions::default()).unwrap();
    let rate = expected["rate_hz"].as_f64().unwrap();
    assert_eq!(record.rate_hz, rate);
    let mut worst: f64 = 0.0;
    let mut compared = 0;
    for (grid, taus) in [("octave", TauSet::Octave), ("decade", TauSet::Decade)] {
        for col in &record.columns {
            let e = &expected["columns"][col.name][grid];
            let curve = oadev(&col.data, record.rate_hz, &taus);
            let f = |k: &str| -> Vec<f64> {
                e[k].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect()
            };
            let (taus_s, adev, adev_err, ns) = (f("taus"), f("adev"), f("adev_err"), f("n"));
            assert_eq!(curve.points.len(), taus_s.len(), "{} {grid}: number of taus", col.name);
            for (i, p) in curve.points.iter().enumerate() {
                assert!(rel(p.tau_s, taus_s[i]) <= 1e-15, "{} tau {} vs {}", col.name, p.tau_s, taus_s[i]);
                assert_eq!(p.n_allantools as f64, ns[i], "{} {grid} n at tau {}", col.name, p.tau_s);
                assert_eq!(p.n, p.n_allantools);
                let d = rel(p.adev, adev[i]);
                assert!(
                    d <= 1e-9,
                    "{} {grid} tau {}: {} vs allantools {} (rel {d:e})",
                    col.name,
                    p.tau_s,
                    p.adev,
                    adev[i]
                );
                assert!(rel(p.adev_err_allantools, adev_err[i]) <= 1e-9);
                worst = worst.max(d);
                compared += 1;
            }
        }
    }
    assert!(compared >= 6 * 20, "{compared} points compared");
    println!("allantools agreement: max relative difference {worst:e} over {compared} points");
}

// ---------------------------------------------------------------- reader

fn imu_rows(len: usize, period_ns: i64) -> Vec<ImuSample> {
    let mut g = Gauss::new(9);
    (0..len)
        .map(|k| ImuSample {
            header: SampleHeader::new(k as u64, (k as i64 + 1) * period_ns),
            gyro_rad_s: [g.next() * 1e-3, g.next() * 1e-3, 7.29e-5 + g.next() * 1e-3],
            accel_m_s2: [g.next() * 1e-2, g.next() * 1e-2, -9.80665 + g.next() * 1e-2],
            temperature_c: 25.0,
        })
        .collect()
}

fn write_csv(path: &Path, rows: &[ImuSample]) {
    let mut w = CsvWriter::create::<ImuSample>(path).unwrap();
    for r in rows {
        w.write(r).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn csv_and_raw_files_of_the_same_samples_read_identically_across_chunk_seams() {
    let dir = temp_dir("read");
    let rows = imu_rows(3001, 10_000_000);
    let (csv, raw) = (dir.join("imu.csv"), dir.join("imu.raw"));
    write_csv(&csv, &rows);
    let mut w = RawWriter::<ImuSample>::create(&raw).unwrap();
    rows.iter().for_each(|r| w.write(r).unwrap());
    w.finish().unwrap();
    let want: Vec<Vec<f64>> = (0..6)
        .map(|c| rows.iter().map(|r| if c < 3 { r.gyro_rad_s[c] } else { r.accel_m_s2[c - 3] }).collect())
        .collect();
    for (threads, chunk) in [(1, 0), (2, 0), (2, 4096), (3, 777)] {
        let opts = ReadOptions { threads, chunk_bytes: chunk, ..Default::default() };
        let rec = input::read(&csv, &opts).unwrap();
        assert_eq!(rec.format, Format::Csv);
        assert_eq!(rec.rate_hz, 100.0);
        let got: Vec<Vec<f64>> = rec.columns.iter().map(|c| c.data.clone()).collect();
        assert_eq!(got, want, "threads {threads}, chunk {chunk}");
    }
    let rec = input::read(&raw, &ReadOptions::default()).unwrap();
    assert_eq!(rec.format, Format::Raw);
    assert_eq!(rec.rate_hz, 100.0);
    assert_eq!(rec.columns.iter().map(|c| c.data.clone()).collect::<Vec<_>>(), want);
    let sub =
        ReadOptions { columns: vec!["accel_z_m_s2".into(), "gyro_x_rad_s".into()], ..Default::default() };
    let rec = input::read(&raw, &sub).unwrap();
    assert_eq!(rec.columns.iter().map(|c| c.name).collect::<Vec<_>>(), ["accel_z_m_s2", "gyro_x_rad_s"]);
    assert_eq!(rec.columns[0].data, want[5]);
    std::fs::remove_dir_all(&dir).unwrap();
}

fn read_err(text: &str, opts: &ReadOptions) -> String {
    let dir = temp_dir("err");
    let p = dir.join(format!("bad-{}.csv", text.len()));
    std::fs::write(&p, text).unwrap();
    let e = input::read(&p, opts).unwrap_err();
    std::fs::remove_file(&p).unwrap();
    format!("{e}").replace(&p.display().to_string(), "f.csv")
}

fn good_rows(from: usize, to: usize) -> String {
    (from..to).map(|k| format!("{k},{},0.1,0.2,0.3,0.4,0.5,-9.8,25\n", (k + 1) as f64 * 0.01)).collect()
}

#[test]
fn reader_errors_name_file_line_and_column() {
    let d = ReadOptions::default();
    let header_only_gyro = "seq,time_s,gyro_x_rad_s\n0,0.01,1\n1,0.02,2\n2,0.03,3\n";
    assert_eq!(
        read_err(header_only_gyro, &d),
        "f.csv:1: header: no column `gyro_y_rad_s` (the header is `seq,time_s,gyro_x_rad_s`)"
    );
    let one = ReadOptions { columns: vec!["gyro_x_rad_s".into()], ..Default::default() };
    assert_eq!(input::read(&write_tmp(header_only_gyro), &one).unwrap().samples(), 3);
    let bad_cell = format!("{IMU_HEADER}\n{}3,0.04,0.1,abc,0.3,0.4,0.5,-9.8,25\n", good_rows(0, 3));
    assert_eq!(read_err(&bad_cell, &d), "f.csv:5: gyro_y_rad_s: expected a number, found `abc`");
    let inf = format!("{IMU_HEADER}\n{}3,0.04,0.1,0.2,0.3,inf,0.5,-9.8,25\n", good_rows(0, 3));
    assert_eq!(read_err(&inf, &d), "f.csv:5: accel_x_m_s2: expected a finite number, found `inf`");
    let short = format!("{IMU_HEADER}\n{}3,0.04,0.1\n", good_rows(0, 3));
    assert_eq!(read_err(&short, &d), "f.csv:5: expected 9 columns, found 3");
    let gap = format!("{IMU_HEADER}\n{}{}", good_rows(0, 5), good_rows(6, 9));
    assert!(
        read_err(&gap, &d).starts_with(
            "f.csv:7: time_s: not uniformly sampled: the interval from 0.05 s to 0.07 s is 0.02 s"
        ),
        "{}",
        read_err(&gap, &d)
    );
    let jitter = format!("{IMU_HEADER}\n{}5,0.0602,0,0,0,0,0,0,25\n", good_rows(0, 5));
    assert!(read_err(&jitter, &d).starts_with("f.csv:7: time_s: not uniformly sampled"));
    let back = format!("{IMU_HEADER}\n{}5,0.05,0,0,0,0,0,0,25\n", good_rows(0, 5));
    assert!(read_err(&back, &d).starts_with("f.csv:7: time_s: time must increase"));
    let few = format!("{IMU_HEADER}\n{}", good_rows(0, 2));
    assert_eq!(
        read_err(&few, &d),
        "f.csv:3: only 2 samples; the Allan deviation needs at least 3 (m = 1 needs N − 2m + 1 ≥ 2)"
    );
    // With --rate, time is not read: the gap is accepted.
    let rated = ReadOptions { rate_hz: Some(100.0), ..Default::default() };
    assert_eq!(input::read(&write_tmp(&gap), &rated).unwrap().samples(), 8);
    // Blank lines and CRLF are tolerated, and later line numbers still count them.
    let crlf = format!(
        "{IMU_HEADER}\r\n0,0.01,1,1,1,1,1,1,25\r\n\r\n1,0.02,1,1,1,1,1,1,25\r\n2,0.03,1,x,1,1,1,1,25\r\n"
    );
    assert_eq!(read_err(&crlf, &d), "f.csv:5: gyro_y_rad_s: expected a number, found `x`");
    let unknown = ReadOptions { columns: vec!["gyro_w".into()], ..Default::default() };
    assert!(matches!(input::read(&write_tmp(&gap), &unknown), Err(InputError::UnknownColumn { .. })));
}

#[test]
fn reader_reports_the_first_bad_line_of_a_later_chunk_part() {
    let mut text = format!("{IMU_HEADER}\n{}", good_rows(0, 5000));
    text += "5000,50.01,0.1,0.2,0.3,0.4,0.5,oops,25\n";
    text += &good_rows(5001, 6000).replace("0.1,", "x,");
    for (threads, chunk) in [(1, 0), (2, 0), (2, 10_000)] {
        let opts = ReadOptions { threads, chunk_bytes: chunk, ..Default::default() };
        assert_eq!(read_err(&text, &opts), "f.csv:5002: accel_z_m_s2: expected a number, found `oops`");
    }
}

#[test]
fn reader_reads_every_magnitude_and_syntax_like_the_protocol_reader() {
    // Protocol-writer rows over the whole finite range (fixed and exponent forms of ryu), then
    // rows in syntax only the general path reads (blanks, `+`, `.5`, `5.`, `1E3`, more than 19
    // digits, NaN-free extremes), CRLF and blank lines: values must equal the protocol reader's.
    let mut g = ChaCha8Rng::seed_from_u64(21);
    let mut rows: Vec<ImuSample> = (0..4000)
        .map(|k| {
            let mut v = [0.0f64; 6];
            for x in &mut v {
                let bits = g.next_u64();
                let y = f64::from_bits(bits);
                *x = if y.is_finite() { y } else { (bits >> 11) as f64 * 1e-300 };
            }
            ImuSample {
                header: SampleHeader::new(k, (k as i64 + 1) * 10_000_000),
                gyro_rad_s: [v[0], v[1], v[2]],
                accel_m_s2: [v[3], v[4], v[5]],
                temperature_c: 25.0,
            }
        })
        .collect();
    rows[7].gyro_rad_s = [1e-5, 9.999999999999999e-6, -0.0];
    let dir = temp_dir("syntax");
    let csv = dir.join("imu.csv");
    write_csv(&csv, &rows);
    let mut text = std::fs::read_to_string(&csv).unwrap();
    text += "4000,40.01, 1.5 ,+2.5,.5,5.,1E3,0.12345678901234567890123,25\r\n\n";
    text += "4001,40.02,-0.000000000,4.4e-115,1.7976931348623157e308,2.2250738585072014e-308,5e-324,-7,25\n";
    text += "4002,40.03,1e0,1e+1,1e-1,00.5,-00.0,1.0000000000000000000000001,25";
    std::fs::write(&csv, &text).unwrap();
    let want = strapsim_protocol::csv::read_all::<ImuSample>(&csv).unwrap();
    assert_eq!(want.len(), 4003);
    let cols = |r: &ImuSample, c: usize| if c < 3 { r.gyro_rad_s[c] } else { r.accel_m_s2[c - 3] };
    for (threads, chunk) in [(1, 0), (2, 0), (2, 4096), (3, 777)] {
        let opts = ReadOptions { threads, chunk_bytes: chunk, ..Default::default() };
        let rec = input::read(&csv, &opts).unwrap();
        for (c, col) in rec.columns.iter().enumerate() {
            assert_eq!(col.data.len(), want.len());
            for (k, (got, r)) in col.data.iter().zip(&want).enumerate() {
                assert_eq!(
                    got.to_bits(),
                    cols(r, c).to_bits(),
                    "row {k} column {c}, threads {threads}, chunk {chunk}"
                );
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn reader_reports_the_first_bad_interval_wherever_the_parse_tasks_split() {
    // A gap after row 69 (line 72) and a time that goes back at row 120: whatever task a row falls in (or
    // whether it starts a task), the gap's line is reported; and with --rate, nothing.
    let mut text = format!("{IMU_HEADER}\n{}{}", good_rows(0, 70), good_rows(71, 120));
    text += "120,0.5,0,0,0,0,0,0,25\n";
    text += &good_rows(121, 200);
    let gap = "f.csv:72: time_s: not uniformly sampled: the interval from 0.7 s to 0.72 s is 0.02 s";
    for threads in [1, 2, 3] {
        for chunk in (40..700).step_by(37) {
            let opts = ReadOptions { threads, chunk_bytes: chunk, ..Default::default() };
            let e = read_err(&text, &opts);
            assert!(e.starts_with(gap), "threads {threads}, chunk {chunk}: {e}");
        }
    }
    let back = format!("{IMU_HEADER}\n{}120,0.5,0,0,0,0,0,0,25\n{}", good_rows(0, 120), good_rows(121, 200));
    for chunk in (40..700).step_by(53) {
        let opts = ReadOptions { threads: 2, chunk_bytes: chunk, ..Default::default() };
        assert!(read_err(&back, &opts).starts_with("f.csv:122: time_s: time must increase"), "chunk {chunk}");
        let rated = ReadOptions { rate_hz: Some(100.0), ..opts };
        assert_eq!(input::read(&write_tmp(&back), &rated).unwrap().samples(), 200);
    }
    // A bad time in the same row as a bad cell is reported first, as by the protocol reader.
    let both = format!("{IMU_HEADER}\n{}5,0.09,0,x,0,0,0,0,25\n", good_rows(0, 5));
    assert!(read_err(&both, &ReadOptions::default()).starts_with("f.csv:7: time_s: not uniformly sampled"));
}

fn write_tmp(text: &str) -> PathBuf {
    let dir = temp_dir("ok");
    let p = dir.join(format!("ok-{}.csv", text.len()));
    std::fs::write(&p, text).unwrap();
    p
}

// ---------------------------------------------------------------- reports

fn small_analysis() -> Vec<ColumnAnalysis> {
    let rate = 100.0;
    let cols = vec![
        Column { name: "gyro_z_rad_s", kind: SensorKind::Gyro, data: white(2e-4, rate, 50_000, 11) },
        Column {
            name: "accel_x_m_s2",
            kind: SensorKind::Accel,
            data: white(1e-3, rate, 50_000, 12)
                .iter()
                .zip(random_walk(1e-4, rate, 50_000, 13))
                .map(|(a, b)| a + b)
                .collect(),
        },
    ];
    allan::analyze(cols, rate, &TauSet::Octave, 2)
}

#[test]
fn json_report_follows_the_documented_schema() {
    let a = small_analysis();
    let src = Source {
        path: "x.csv",
        format: "csv",
        rate_hz: 100.0,
        rate_from_time: true,
        samples: 50_000,
        taus: TauSet::Octave,
    };
    let v = allan::json(&src, &a);
    let text = serde_json::to_string_pretty(&v).unwrap();
    assert!(!text.contains("NaN") && serde_json::from_str::<serde_json::Value>(&text).is_ok());
    assert_eq!(v["schema"], "strapsim.allan/1");
    for key in ["file", "format", "rate_hz", "rate_source", "samples", "duration_s", "taus", "columns"] {
        assert!(!v[key].is_null(), "top-level `{key}`");
    }
    assert_eq!(v["rate_source"], "time_s");
    let cols = v["columns"].as_array().unwrap();
    assert_eq!(cols.len(), 2);
    assert_eq!(cols[0]["name"], "gyro_z_rad_s");
    assert_eq!(cols[1]["kind"], "accel");
    for c in cols {
        let len = c["taus_s"].as_array().unwrap().len();
        assert_eq!(len, 15);
        for key in ["m", "adev", "n", "n_allantools", "err", "adev_err_allantools"] {
            assert_eq!(c[key].as_array().unwrap().len(), len, "`{key}`");
        }
        for sym in ["Q", "N", "B", "K", "R"] {
            let r = &c["ieee952"][sym];
            assert!(r["identifiable"].is_boolean(), "ieee952.{sym}");
            for key in [
                "value_si",
                "unit_si",
                "value_datasheet",
                "unit_datasheet",
                "rel_err",
                "slope",
                "region_tau_s",
                "points",
                "extrapolated",
                "note",
                "read_at_tau_s",
            ] {
                assert!(r.get(key).is_some(), "ieee952.{sym}.{key}");
            }
            assert_eq!(r["identifiable"].as_bool().unwrap(), r["value_si"].is_number());
            let f = &c["fit"][sym];
            assert!(f["value_si"].as_f64().unwrap() >= 0.0);
            for key in ["unit_si", "value_datasheet", "unit_datasheet", "std_si", "rel_err"] {
                assert!(f.get(key).is_some(), "fit.{sym}.{key}");
            }
        }
        assert!(c["ieee952"]["slope_tolerance"]["min"].is_number());
        assert!(c["fit"]["points"].as_u64().unwrap() > 0);
    }
    // Datasheet units: N of the gyro in deg/√h is 180/π · 60 times the SI value.
    let n = &cols[0]["ieee952"]["N"];
    assert_eq!(n["unit_datasheet"], "deg/√h");
    let ratio = n["value_datasheet"].as_f64().unwrap() / n["value_si"].as_f64().unwrap();
    assert!(rel(ratio, 180.0 / std::f64::consts::PI * 60.0) < 1e-15);
    assert_eq!(cols[1]["fit"]["B"]["unit_datasheet"], "µg");
}

#[test]
fn text_report_and_plot_show_every_column_and_fitted_term() {
    let a = small_analysis();
    let src = Source {
        path: "x.csv",
        format: "csv",
        rate_hz: 100.0,
        rate_from_time: true,
        samples: 50_000,
        taus: TauSet::Octave,
    };
    let t = allan::text(&src, &a, true);
    assert!(t.contains("gyro_z_rad_s") && t.contains("accel_x_m_s2"), "{t}");
    assert!(t.contains("deg/√h") && t.contains("m/s/h/√h"), "{t}");
    assert!(t.contains("not identifiable"), "{t}");
    let svg = allan::svg(&a, PlotUnits::Datasheet, "x.csv");
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert_eq!(svg.matches("<clipPath").count(), 2);
    assert!(svg.contains("N = ") && svg.contains("K = "), "fitted terms are labelled");
    assert!(!svg.contains("NaN") && !svg.contains("inf"));
    // One error bar per plotted point.
    let points: usize = a.iter().map(|c| c.curve.points.len()).sum();
    assert_eq!(svg.matches("<circle").count(), points);
}
