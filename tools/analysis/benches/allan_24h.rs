//! Scale benchmark of `strapsim allan`: a 24 h IMU record at 100 Hz
//! (8.64 M rows × 6 sensor columns), end to end in process: CSV parse, octave ADEV of six
//! columns, IEEE 952 readings, NNLS fit, SVG plot, JSON. Prints what it measured; asserts
//! nothing.
//!
//!     cargo bench -p strapsim-analysis --bench allan_24h [-- FILE] [--generate-only]
//!
//! FILE (default `$TMPDIR/strapsim-allan-24h.csv`) is written first if it does not exist:
//! a protocol IMU CSV (the protocol writer, shortest round-trip floats) of a static ADIS16465-
//! class IMU: gyro ARW 0.15 deg/√h and RRW 2 deg/h/√h on Earth rate, accel VRW 0.03 m/s/√h and
//! 0.3 m/s/h/√h on gravity, from fixed seeds, with the same samples as a raw dump next to it
//! (`FILE` with extension `.raw`). The whole-process comparison with allantools
//! (wall time and peak RSS of both) is `allan_24h.sh` next to this file.

use std::path::PathBuf;
use std::time::Instant;

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use strapsim_analysis::allan::input::{self, ReadOptions};
use strapsim_analysis::allan::{self, PlotUnits, Source, TauSet};
use strapsim_protocol::csv::CsvWriter;
use strapsim_protocol::raw::RawWriter;
use strapsim_protocol::{ImuSample, SampleHeader};

const RATE_HZ: f64 = 100.0;
const ROWS: usize = 8_640_000;

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    let u = |r: &mut ChaCha8Rng| ((r.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    let (u1, u2) = (u(rng), u(rng));
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

fn generate(path: &std::path::Path) {
    let t = Instant::now();
    let deg = std::f64::consts::PI / 180.0;
    let tau0 = 1.0 / RATE_HZ;
    // (mean, N per √s, K per s/√s) per column, SI.
    let gyro = (0.15 * deg / 60.0, 2.0 * deg / 3600.0 / 60.0);
    let accel = (0.03 / 60.0, 0.3 / 3600.0 / 60.0);
    let spec = [
        (7.2921e-5 * 0.7, gyro),
        (0.0, gyro),
        (-7.2921e-5 * 0.7, gyro),
        (0.0, accel),
        (0.0, accel),
        (-9.80665, accel),
    ];
    let mut rngs: Vec<ChaCha8Rng> = (0..6).map(|c| ChaCha8Rng::seed_from_u64(100 + c)).collect();
    let mut walk = [0.0f64; 6];
    let mut w = CsvWriter::create::<ImuSample>(path).expect("create the benchmark file");
    let mut raw = RawWriter::<ImuSample>::create(&path.with_extension("raw")).expect("create the raw twin");
    for k in 0..ROWS {
        let mut v = [0.0f64; 6];
        for c in 0..6 {
            let (mean, (n, kk)) = spec[c];
            let r = &mut rngs[c];
            let dw = kk * tau0.sqrt() * gauss(r);
            let avg = walk[c] + dw / 2.0 + kk * (tau0 / 12.0).sqrt() * gauss(r);
            walk[c] += dw;
            v[c] = mean + avg + n / tau0.sqrt() * gauss(r);
        }
        let s = ImuSample {
            header: SampleHeader::new(k as u64, (k as i64 + 1) * 10_000_000),
            gyro_rad_s: [v[0], v[1], v[2]],
            accel_m_s2: [v[3], v[4], v[5]],
            temperature_c: 25.0,
        };
        w.write(&s).expect("write a row");
        raw.write(&s).expect("write a record");
    }
    w.finish().expect("flush");
    raw.finish().expect("flush");
    let size = std::fs::metadata(path).map_or(0, |m| m.len());
    println!(
        "generated {} ({ROWS} rows, {:.2} GB) in {:.1} s",
        path.display(),
        size as f64 / 1e9,
        t.elapsed().as_secs_f64()
    );
}

fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let path = args
        .iter()
        .find(|a| !a.starts_with("--"))
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("strapsim-allan-24h.csv"));
    if !path.exists() {
        generate(&path);
    }
    if args.iter().any(|a| a == "--generate-only") {
        return;
    }
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let t0 = Instant::now();
    let record = input::read(&path, &ReadOptions { threads, ..Default::default() }).expect("read the record");
    let t_read = t0.elapsed().as_secs_f64();
    let (samples, rate, name) = (record.samples(), record.rate_hz, record.path.clone());
    let t1 = Instant::now();
    let analyses = allan::analyze(record.columns, rate, &TauSet::Octave, threads);
    let t_adev = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    let svg = allan::svg(&analyses, PlotUnits::Datasheet, &name);
    let src = Source {
        path: &name,
        format: "csv",
        rate_hz: rate,
        rate_from_time: true,
        samples,
        taus: TauSet::Octave,
    };
    let json = serde_json::to_string(&allan::json(&src, &analyses)).expect("json");
    let t_out = t2.elapsed().as_secs_f64();
    let total = t0.elapsed().as_secs_f64();
    println!("allan_24h: {samples} samples × {} columns at {rate} Hz, {threads} threads", analyses.len());
    println!("  read CSV          {t_read:8.3} s  ({:.0} k rows/s)", samples as f64 / t_read / 1e3);
    println!(
        "  ADEV+IEEE952+fit  {t_adev:8.3} s  ({} octave taus per column)",
        analyses[0].curve.points.len()
    );
    println!("  plot+JSON         {t_out:8.3} s  ({} + {} bytes)", svg.len(), json.len());
    println!("  total             {total:8.3} s, peak RSS {:.0} MB", peak_rss_mb());
    for a in &analyses {
        let n = a.fit.value(allan::Term::RandomWalk);
        let k = a.fit.value(allan::Term::RateRandomWalk);
        let (nu, ku) =
            (a.kind.datasheet(allan::Term::RandomWalk), a.kind.datasheet(allan::Term::RateRandomWalk));
        println!("  {:<13} fit N = {:.4} {}, K = {:.4} {}", a.name, nu.of(n), nu.name, ku.of(k), ku.name);
    }
}
