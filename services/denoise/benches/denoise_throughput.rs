//! Throughput of db4 level 3 denoising on one core, offline (whole record) and streaming (the
//! live block stream, and the six-column stage), in samples per second, with the PyWavelets
//! anchor (`pywt_bench.py` beside this file) timed in the same run on the same data, and the
//! ratios. See `README.md` here for the method.
//!
//!     cargo bench -p strapsim-denoise --bench denoise_throughput
//!
//! Environment: `PYTHON` a Python with PyWavelets and numpy (default: a venv made once under
//! `target/bench-venv` with `python3 -m venv` and `pip install PyWavelets numpy`), `ROUNDS` the
//! number of rounds (default 3), `NO_ANCHOR=1` strapsim alone.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use strapsim_denoise::{BlockWavelet, DenoiseConfig, DenoiseSettings, Threshold, Wavelet, WaveletDenoiser};
use strapsim_protocol::{ImuSample, SampleHeader, Stage};

const N: usize = 1 << 20;
const REPS: usize = 10;
const STREAM_REPS: usize = 5;
const BLOCKS: [usize; 5] = [1, 16, 64, 256, 1024];

/// splitmix64 → uniform in [−0.5, 0.5), plus a slow sine: the same numbers as pywt_bench.py.
fn data(n: usize) -> Vec<f64> {
    let mut s: u64 = 2026;
    (0..n)
        .map(|k| {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (k as f64 * 0.001).sin() + ((z >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
        })
        .collect()
}

/// Best of `reps` wall-clock runs of `f`, in seconds, and its last output. Each output but the
/// last is dropped before the next run, as a caller that uses the result and moves on would.
fn best(reps: usize, mut f: impl FnMut() -> Vec<f64>) -> (f64, Vec<f64>) {
    let mut t_best = f64::INFINITY;
    for rep in 1..=reps {
        let t = Instant::now();
        let y = black_box(f());
        t_best = t_best.min(t.elapsed().as_secs_f64());
        if rep == reps {
            return (t_best, y);
        }
    }
    unreachable!("reps ≥ 1")
}

fn report(what: &str, samples: usize, t: f64, y: &[f64]) -> f64 {
    let rate = samples as f64 / t;
    let sum: f64 = y.iter().sum();
    println!(
        "  {what:<46} {:>8.1} Msamples/s  ({:.2} ms per {samples} samples, checksum {sum:.9e})",
        rate / 1e6,
        t * 1e3
    );
    rate
}

/// One round's rates, samples per second.
#[derive(Default)]
struct Round {
    approx: f64,
    soft: f64,
    /// Per block of [`BLOCKS`].
    stream: Vec<f64>,
    /// ImuSamples per second.
    stage: f64,
    pywt: Option<(f64, f64)>,
}

struct Anchor {
    python: PathBuf,
    versions: String,
    dir: PathBuf,
}

fn target_dir() -> PathBuf {
    // The bench binary is target/<profile>/deps/denoise_throughput-<hash>.
    let exe = std::env::current_exe().expect("the bench binary's path");
    exe.ancestors().nth(3).expect("target/<profile>/deps/<bench>").to_path_buf()
}

fn has_pywt(python: &Path) -> Option<String> {
    let out = Command::new(python)
        .args([
            "-c",
            // The installed distribution's version: PyWavelets 1.9.0's wheel reports 1.8.0 as
            // `pywt.__version__`, so the module's own is shown only where it differs.
            "import numpy, pywt; from importlib.metadata import version; w = version('PyWavelets'); \
             m = '' if w == pywt.__version__ else f' (pywt.__version__ {pywt.__version__})'; \
             print(f'PyWavelets {w}{m}, numpy {numpy.__version__}')",
        ])
        .output()
        .ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_owned())
}

/// The Python to run the anchor with: `PYTHON`, else target/bench-venv (made if missing).
fn anchor() -> Result<Anchor, String> {
    let dir = target_dir().join("bench-denoise");
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    if let Some(p) = std::env::var_os("PYTHON") {
        let python = PathBuf::from(p);
        let versions = has_pywt(&python)
            .ok_or_else(|| format!("PYTHON={} cannot import pywt and numpy", python.display()))?;
        return Ok(Anchor { python, versions, dir });
    }
    let venv = target_dir().join("bench-venv");
    let python = venv.join("bin").join("python");
    if let Some(versions) = has_pywt(&python) {
        return Ok(Anchor { python, versions, dir });
    }
    eprintln!("making {} (python3 -m venv; pip install PyWavelets numpy) ...", venv.display());
    let run = |cmd: &mut Command| -> Result<(), String> {
        let what = format!("{cmd:?}");
        match cmd.status() {
            Ok(s) if s.success() => Ok(()),
            Ok(s) => Err(format!("{what}: {s}")),
            Err(e) => Err(format!("{what}: {e}")),
        }
    };
    run(Command::new("python3").arg("-m").arg("venv").arg(&venv))?;
    run(Command::new(venv.join("bin").join("pip")).args(["install", "-q", "PyWavelets", "numpy"]))?;
    let versions = has_pywt(&python).ok_or("the new venv cannot import pywt and numpy")?;
    Ok(Anchor { python, versions, dir })
}

/// Runs pywt_bench.py on the signal in `input`: (approx, soft) in samples per second.
fn run_pywt(a: &Anchor, input: &Path) -> Result<(f64, f64), String> {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/pywt_bench.py");
    let out = Command::new(&a.python)
        .arg(script)
        .arg("--input")
        .arg(input)
        .args(["--reps", &REPS.to_string(), "--json", "--out"])
        .arg(a.dir.join("pywt"))
        .output()
        .map_err(|e| format!("{}: {e}", a.python.display()))?;
    let text = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(format!("pywt_bench.py failed: {}{}", text, String::from_utf8_lossy(&out.stderr)));
    }
    let mut lines: Vec<&str> = text.lines().collect();
    let json: serde_json::Value = serde_json::from_str(lines.pop().unwrap_or_default())
        .map_err(|e| format!("pywt_bench.py output: {e}"))?;
    for l in &lines[1..] {
        println!("  {l}");
    }
    let rate = |k: &str| json[k]["seconds"].as_f64().map(|t| N as f64 / t).ok_or(format!("no {k} in {json}"));
    Ok((rate("approx")?, rate("soft")?))
}

fn read_f64(path: &Path) -> Vec<f64> {
    let bytes = std::fs::read(path).unwrap_or_default();
    bytes.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().unwrap())).collect()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    if a.len() != b.len() {
        return f64::NAN;
    }
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 }
}

/// `median suffix (min–max)`, in units of `unit`.
fn spread(v: &[f64], unit: f64, digits: usize, suffix: &str) -> String {
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min) / unit;
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max) / unit;
    format!("{:.*}{suffix} ({lo:.digits$}–{hi:.digits$})", digits, median(v.to_vec()) / unit)
}

fn main() {
    let rounds: usize = std::env::var("ROUNDS").ok().and_then(|r| r.parse().ok()).unwrap_or(3).max(1);
    let x = data(N);
    let db4 = Wavelet::daubechies(4).unwrap();
    let approx = WaveletDenoiser::approx(db4.clone(), 3);
    let soft = WaveletDenoiser { threshold: Threshold::Soft, ..approx.clone() };
    let config = DenoiseConfig::new(&DenoiseSettings::default(), 100.0).unwrap();
    let samples: Vec<ImuSample> = x
        .chunks_exact(6)
        .enumerate()
        .map(|(k, c)| ImuSample {
            header: SampleHeader::new(k as u64, k as i64 * 10_000_000),
            gyro_rad_s: [c[0], c[1], c[2]],
            accel_m_s2: [c[3], c[4], c[5]],
            temperature_c: 25.0,
        })
        .collect();

    let anchor = if std::env::var_os("NO_ANCHOR").is_some() {
        None
    } else {
        match anchor() {
            Ok(a) => Some(a),
            Err(e) => {
                eprintln!("no PyWavelets anchor: {e}");
                None
            }
        }
    };
    let input = anchor.as_ref().map(|a| {
        let path = a.dir.join("x.f64");
        let bytes: Vec<u8> = x.iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(&path, bytes).expect("write the signal for pywt_bench.py");
        path
    });
    println!(
        "strapsim-denoise: {N} samples, db4 level 3 symmetric, one core; best of {REPS} runs (streams: \
         {STREAM_REPS}) per figure, {rounds} round(s)"
    );
    if let Some(a) = &anchor {
        println!("anchor: {} ({})", a.versions, a.python.display());
    }

    let mut all: Vec<Round> = Vec::new();
    for round in 1..=rounds {
        println!("round {round} of {rounds}");
        let mut r = Round::default();
        let (t, y_approx) = best(REPS, || approx.denoise(black_box(&x)).unwrap());
        r.approx = report("offline approx (wavedec, zero details, waverec)", N, t, &y_approx);
        let (t, y_soft) = best(REPS, || soft.denoise(black_box(&x)).unwrap());
        r.soft = report("offline soft universal threshold", N, t, &y_soft);
        for block in BLOCKS {
            let (t, y) = best(STREAM_REPS, || {
                let mut s = BlockWavelet::new(&approx, block).unwrap();
                let mut y: Vec<f64> = Vec::with_capacity(N);
                y.extend(x.iter().filter_map(|&v| s.push(black_box(v))));
                y.extend(s.finish());
                y
            });
            let s = BlockWavelet::new(&approx, block).unwrap();
            r.stream.push(report(
                &format!("stream approx, block {block} (latency {})", s.delay_samples()),
                N,
                t,
                &y,
            ));
        }
        let (t, _) = best(STREAM_REPS, || {
            let mut stage = config.stage().unwrap();
            let mut y = Vec::with_capacity(samples.len());
            for s in &samples {
                stage.step(black_box(s), &mut |o| y.push(o.gyro_rad_s[0])).unwrap();
            }
            stage.finish(&mut |o| y.push(o.gyro_rad_s[0])).unwrap();
            y
        });
        r.stage = samples.len() as f64 / t;
        println!(
            "  {:<46} {:>8.1} MImuSamples/s ({:.1} Msamples/s of columns)",
            "DenoiseStage, default [denoise] (block 64)",
            r.stage / 1e6,
            6.0 * r.stage / 1e6
        );
        if let (Some(a), Some(input)) = (&anchor, &input) {
            match run_pywt(a, input) {
                Ok((pa, ps)) => {
                    let b64 = r.stream[BLOCKS.iter().position(|&b| b == 64).unwrap()];
                    println!(
                        "  ratios: approx {:.2}×, soft {:.2}×, stream block 64 / pywt approx {:.2}×",
                        r.approx / pa,
                        r.soft / ps,
                        b64 / pa
                    );
                    if round == 1 {
                        let da = max_diff(&y_approx, &read_f64(&a.dir.join("pywt-approx.f64")));
                        let ds = max_diff(&y_soft, &read_f64(&a.dir.join("pywt-soft.f64")));
                        println!("  max |strapsim − pywt|: approx {da:.1e}, soft {ds:.1e}");
                    }
                    r.pywt = Some((pa, ps));
                }
                Err(e) => eprintln!("  PyWavelets: {e}"),
            }
        }
        all.push(r);
    }

    summary(&all, anchor.as_ref().map(|a| a.versions.as_str()));
}

fn summary(all: &[Round], versions: Option<&str>) {
    let col = |f: &dyn Fn(&Round) -> f64| all.iter().map(f).collect::<Vec<f64>>();
    let with_pywt: Vec<&Round> = all.iter().filter(|r| r.pywt.is_some()).collect();
    let ratio = |f: &dyn Fn(&Round, (f64, f64)) -> f64| -> String {
        if with_pywt.is_empty() {
            return "—".into();
        }
        let v: Vec<f64> = with_pywt.iter().map(|r| f(r, r.pywt.unwrap())).collect();
        spread(&v, 1.0, 2, "×")
    };
    let pywt = |k: usize| -> String {
        if with_pywt.is_empty() {
            return "—".into();
        }
        let v: Vec<f64> =
            with_pywt.iter().map(|r| if k == 0 { r.pywt.unwrap().0 } else { r.pywt.unwrap().1 }).collect();
        spread(&v, 1e6, 1, " M")
    };
    println!();
    println!(
        "medians of {} round(s), (min–max); a ratio is taken within each round{}",
        all.len(),
        versions.map_or_else(String::new, |v| format!("; anchor {v}"))
    );
    println!("| measure | strapsim, samples/s | PyWavelets, same run | ratio | goal |");
    println!("|---|---|---|---|---|");
    println!(
        "| offline approx (db4 L3) | {} | {} | {} | ≥ 2× |",
        spread(&col(&|r| r.approx), 1e6, 1, " M"),
        pywt(0),
        ratio(&|r, p| r.approx / p.0)
    );
    println!(
        "| offline soft universal threshold | {} | {} | {} | ≥ 2× |",
        spread(&col(&|r| r.soft), 1e6, 1, " M"),
        pywt(1),
        ratio(&|r, p| r.soft / p.1)
    );
    for (i, block) in BLOCKS.iter().enumerate() {
        let goal = if *block == 64 { "≥ 1× of pywt approx" } else { "—" };
        println!(
            "| stream approx, block {block} | {} | pywt approx (offline) | {} | {goal} |",
            spread(&col(&|r| r.stream[i]), 1e6, 1, " M"),
            ratio(&|r, p| r.stream[i] / p.0)
        );
    }
    println!(
        "| DenoiseStage, 6 columns, block 64 | {} ImuSamples/s | — | — | — |",
        spread(&col(&|r| r.stage), 1e6, 2, " M")
    );
}
