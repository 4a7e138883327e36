//! `strapsim denoise`: an IMU CSV through a denoiser (SPEC §7), offline or through the live
//! stage's block stream, with SNR against a clean reference and the chapter's table 3.5.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use serde::Deserialize;
use strapsim_config::{Source, Value};
use strapsim_denoise::{
    AutoLevel, DenoiseConfig, DenoiseSettings, DenoiseSpec, MethodKind, Mode, Sigma, Threshold, Wavelet,
    auto_level, snr_db,
};
use strapsim_protocol::csv::{IMU_SENSOR_COLUMNS, read_all, write_all};
use strapsim_protocol::{ImuSample, Stage, ns_to_s};

use crate::args::{LiveArgs, Overrides};
use crate::cmd::stage::StageArgs;

/// Sample counts of the chapter's table 3.5.
const TABLE_ROWS: [usize; 5] = [1000, 2000, 3000, 4000, 5000];

#[derive(Debug, clap::Args)]
#[command(after_long_help = "\
Defaults: the chapter's method, --method wavelet --wavelet db4 --level 3 --threshold approx
--mode symmetric. --config reads the [denoise] table of a TOML file (a scenario file works);
flags override it. The sample rate is taken from the file's time_s column.

--snr-table: each prefix of 1000, 2000, ... 5000 samples is denoised as a record of its own with
the wavelet settings and with the Butterworth low-pass (--order, --cutoff-hz; the cutoff defaults
to rate/2^(level+1), the band edge of the level-L approximation), and scored against
--reference: SNR = 10 log10(sum s^2 / sum (x - s)^2) in dB; n/a for a column whose reference is
all zero (no signal to compare with).

--level auto (offline, wavelet only): per column, the chapter's criterion (§3.12.2) as a test:
decompose to the maximum level; test each level's detail coefficients from level 2 on (borders left out) in
pairs for a zero mean against the noise σ of the finest level (chi-square, alpha 0.001);
use the level above the first whose mean is non-zero (deeper would take trends for noise),
the maximum level if none is. The chosen level and the t statistics
are printed per column (per prefix with --snr-table). See strapsim_denoise::auto_level for
where it fails.")]
pub struct DenoiseArgs {
    /// IMU CSV to denoise (protocol layout).
    #[arg(required_unless_present = "live")]
    pub input: Option<PathBuf>,
    /// Denoised IMU CSV to write.
    #[arg(long, required_unless_present_any = ["snr_table", "delay_table", "live"])]
    pub out: Option<PathBuf>,
    /// TOML file whose [denoise] table gives the settings; flags override them.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// wavelet, lowpass, moving-average or none.
    #[arg(long)]
    pub method: Option<MethodKind>,
    /// Daubechies wavelet db1 … db20.
    #[arg(long)]
    pub wavelet: Option<String>,
    /// Decomposition level, `max` (pywt dwt_max_level of the record) or `auto` (the chapter's
    /// zero-mean criterion per column; offline only).
    #[arg(long, value_parser = parse_level)]
    pub level: Option<LevelArg>,
    /// approx (details zeroed), soft or hard (universal threshold).
    #[arg(long)]
    pub threshold: Option<Threshold>,
    /// Noise estimate of soft/hard: finest (σ from cD1) or per-level.
    #[arg(long)]
    pub sigma: Option<Sigma>,
    /// Border mode: symmetric or periodization (PyWavelets' meaning).
    #[arg(long)]
    pub mode: Option<Mode>,
    /// Low-pass cutoff (−3 dB), Hz.
    #[arg(long)]
    pub cutoff_hz: Option<f64>,
    /// Butterworth order.
    #[arg(long)]
    pub order: Option<usize>,
    /// Moving-average window, samples (odd).
    #[arg(long)]
    pub window: Option<usize>,
    /// Live block: outputs per wavelet transform (with --stream).
    #[arg(long)]
    pub block: Option<usize>,
    /// Run the live stage (block stream, causal low-pass) over the file instead of the
    /// whole-record transform.
    #[arg(long)]
    pub stream: bool,
    /// Clean IMU CSV with the same rows (e.g. the ideal IMU): print SNR before/after per column.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Print table 3.5's layout (SNR of the first 1000 … 5000 samples), wavelet vs low-pass.
    #[arg(long, requires = "reference")]
    pub snr_table: bool,
    /// Print the delay / noise-reduction table of the live denoisers (wavelet blocks down to 1,
    /// causal Butterworth, moving average) against --reference, to choose one for HIL.
    #[arg(long, requires = "reference")]
    pub delay_table: bool,
    /// The scenario whose `[denoise]` table the live stage uses (→ imu/clean).
    #[arg(long, required_if_eq("live", "true"))]
    pub scenario: Option<String>,
    /// Override the scenario's rate and duration (live).
    #[command(flatten)]
    pub overrides: Overrides,
    #[command(flatten)]
    pub live: LiveArgs,
}

/// `--level`: a number, `max` (`Level(None)`) or `auto`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LevelArg {
    Level(Option<usize>),
    Auto,
}

fn parse_level(s: &str) -> Result<LevelArg, String> {
    match s {
        "max" => return Ok(LevelArg::Level(None)),
        "auto" => return Ok(LevelArg::Auto),
        _ => {}
    }
    match s.parse::<usize>() {
        Ok(l) if l >= 1 => Ok(LevelArg::Level(Some(l))),
        _ => Err(format!("expected a level ≥ 1, `max` or `auto`, found `{s}`")),
    }
}

/// A TOML file with a `[denoise]` table; other tables (a scenario's) are not looked at.
#[derive(Debug, Deserialize)]
struct ConfigFile {
    denoise: Value<DenoiseSpec>,
}

fn settings(args: &DenoiseArgs) -> Result<DenoiseSettings> {
    let mut s = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
            let name = path.display().to_string();
            let src = Source::new(&name, &text);
            let file: ConfigFile = src.parse()?;
            DenoiseSettings::from_spec(&src, &file.denoise)?
        }
        None => DenoiseSettings::default(),
    };
    if let Some(m) = args.method {
        s.method = m;
    }
    if let Some(w) = &args.wavelet {
        s.wavelet = w.clone();
    }
    if let Some(LevelArg::Level(l)) = args.level {
        s.level = l;
    }
    if let Some(t) = args.threshold {
        s.threshold = t;
    }
    if let Some(v) = args.sigma {
        s.sigma = v;
    }
    if let Some(m) = args.mode {
        s.mode = m;
    }
    if args.cutoff_hz.is_some() {
        s.cutoff_hz = args.cutoff_hz;
    }
    if let Some(o) = args.order {
        s.order = o;
    }
    if let Some(w) = args.window {
        s.window = w;
    }
    if let Some(b) = args.block {
        s.block = b;
    }
    Ok(s)
}

/// The sample rate of a record, from its `time_s`; the intervals must be uniform to 0.1 %.
fn sample_rate_hz(rows: &[ImuSample], path: &Path) -> Result<f64> {
    if rows.len() < 2 {
        bail!("{}: one row is not enough to know the sample rate", path.display());
    }
    let dt0 = rows[1].header.sim_time_ns - rows[0].header.sim_time_ns;
    for (k, w) in rows.windows(2).enumerate() {
        let dt = w[1].header.sim_time_ns - w[0].header.sim_time_ns;
        if (dt - dt0).abs() as f64 > 1e-3 * dt0 as f64 {
            bail!(
                "{}:{}: time_s: not uniformly sampled: interval {} s after {} s intervals (denoising needs a constant rate)",
                path.display(),
                k + 3,
                ns_to_s(dt),
                ns_to_s(dt0)
            );
        }
    }
    Ok(1.0 / ns_to_s(dt0))
}

/// Sensor column `c` of `rows` (gyro x, y, z, accel x, y, z).
pub(crate) fn column(rows: &[ImuSample], c: usize) -> Vec<f64> {
    rows.iter().map(|s| if c < 3 { s.gyro_rad_s[c] } else { s.accel_m_s2[c - 3] }).collect()
}

/// The six sensor columns of `rows`.
pub(crate) fn columns(rows: &[ImuSample]) -> Vec<Vec<f64>> {
    (0..6).map(|c| column(rows, c)).collect()
}

fn with_columns(rows: &[ImuSample], cols: &[Vec<f64>]) -> Vec<ImuSample> {
    rows.iter()
        .enumerate()
        .map(|(k, s)| ImuSample {
            gyro_rad_s: [cols[0][k], cols[1][k], cols[2][k]],
            accel_m_s2: [cols[3][k], cols[4][k], cols[5][k]],
            ..*s
        })
        .collect()
}

fn offline(config: &DenoiseConfig, rows: &[ImuSample], path: &Path) -> Result<Vec<Vec<f64>>> {
    columns(rows)
        .iter()
        .zip(IMU_SENSOR_COLUMNS)
        .map(|(x, name)| config.denoise(x).map_err(|e| anyhow!("{}: {name}: {e}", path.display())))
        .collect()
}

fn streamed(config: &DenoiseConfig, rows: &[ImuSample]) -> Result<Vec<Vec<f64>>> {
    let mut stage = config.stage()?;
    note!("strapsim denoise: live stage: {}", stage.describe());
    let mut out = Vec::with_capacity(rows.len());
    for s in rows {
        stage.step(s, &mut |o| out.push(o)).map_err(|e| anyhow!("{e}"))?;
    }
    stage.finish(&mut |o| out.push(o)).map_err(|e| anyhow!("{e}"))?;
    Ok(columns(&out))
}

fn read_reference(path: &Path, raw: &[ImuSample], raw_path: &Path) -> Result<Vec<ImuSample>> {
    let reference: Vec<ImuSample> = read_all(path)?;
    if reference.len() != raw.len() {
        bail!(
            "{}: {} rows, but {} has {}: the reference must have the same rows",
            path.display(),
            reference.len(),
            raw_path.display(),
            raw.len()
        );
    }
    for (k, (r, x)) in reference.iter().zip(raw).enumerate() {
        if r.header.sim_time_ns != x.header.sim_time_ns {
            bail!(
                "{}:{}: time_s: {} s, but {} has {} s on that line: the reference must have the same rows",
                path.display(),
                k + 2,
                r.header.time_s(),
                raw_path.display(),
                x.header.time_s()
            );
        }
    }
    Ok(reference)
}

/// An SNR in dB; "n/a" for −∞ (a reference that is all zero has no signal to compare with).
fn db(v: f64) -> String {
    if v == f64::NEG_INFINITY { "n/a".into() } else { format!("{v:.3}") }
}

/// An SNR difference; "n/a" when both are infinite (a column whose clean signal is all zero).
fn gain(after: f64, before: f64) -> String {
    let d = after - before;
    if d.is_nan() { "n/a".into() } else { db(d) }
}

pub fn run(args: &DenoiseArgs) -> Result<()> {
    if args.live.live {
        let Some(scenario) = &args.scenario else { bail!("--live needs --scenario") };
        return crate::cmd::stage::run(&StageArgs::from_live(
            "denoise",
            scenario,
            &args.live,
            args.overrides,
        )?);
    }
    let Some(input) = &args.input else { bail!("offline denoise needs an IMU CSV (or --live)") };
    if let Some(out) = &args.out {
        let mut inputs = vec![("the input", input.as_path())];
        inputs.extend(args.reference.as_deref().map(|r| ("--reference", r)));
        inputs.extend(args.config.as_deref().map(|c| ("--config", c)));
        crate::args::ensure_distinct(&inputs, &[("--out", out)])?;
    }
    let settings = settings(args)?;
    let auto = matches!(args.level, Some(LevelArg::Auto));
    if auto && (args.stream || settings.method != MethodKind::Wavelet) {
        bail!("--level auto: only for the offline wavelet transform (the live stage needs a fixed --level)");
    }
    let raw: Vec<ImuSample> = crate::progress::read_all(input, "denoise: reading")?;
    let rate_hz = sample_rate_hz(&raw, input)?;
    let config = DenoiseConfig::new(&settings, rate_hz)?;
    let reference = args.reference.as_deref().map(|p| read_reference(p, &raw, input)).transpose()?;

    if let Some(out_path) = &args.out {
        let (clean, described) = if auto {
            let (clean, levels) = offline_auto(&settings, rate_hz, &raw, input)?;
            print_auto_levels(&levels);
            let chosen: Vec<String> =
                IMU_SENSOR_COLUMNS.iter().zip(&levels).map(|(n, a)| format!("{n} {}", a.level)).collect();
            let d = config.describe();
            let d = match settings.level {
                Some(l) => d.replacen(&format!("level {l}"), "level auto", 1),
                None => d,
            };
            (clean, format!("{d} ({})", chosen.join(", ")))
        } else if args.stream {
            (streamed(&config, &raw)?, config.describe())
        } else {
            (offline(&config, &raw, input)?, config.describe())
        };
        write_all(out_path, &with_columns(&raw, &clean))?;
        note!(
            "strapsim denoise: {}: {} samples at {rate_hz} Hz, {}{} -> {}",
            input.display(),
            raw.len(),
            described,
            if args.stream { " (live stage)" } else { "" },
            out_path.display()
        );
        if let Some(reference) = &reference {
            outln!("{:<14} {:>10} {:>10} {:>14}", "column", "before_db", "after_db", "improvement_db");
            for (c, name) in IMU_SENSOR_COLUMNS.iter().enumerate() {
                let s = column(reference, c);
                let before = snr_db(&s, &column(&raw, c))?;
                let after = snr_db(&s, &clean[c])?;
                outln!("{name:<14} {:>10} {:>10} {:>14}", db(before), db(after), gain(after, before));
            }
        }
    }
    if args.delay_table {
        let reference = reference.as_deref().expect("clap requires --reference");
        crate::cmd::denoise_delay::delay_table(rate_hz, &raw, reference)?;
    }
    if args.snr_table {
        let reference = reference.as_deref().expect("clap requires --reference");
        snr_table(&settings, rate_hz, &raw, reference, args, auto)?;
    }
    Ok(())
}

/// The chapter's level per column (see [`auto_level`]) and the record denoised with it.
fn offline_auto(
    settings: &DenoiseSettings,
    rate_hz: f64,
    rows: &[ImuSample],
    path: &Path,
) -> Result<(Vec<Vec<f64>>, Vec<AutoLevel>)> {
    let wavelet = Wavelet::from_name(&settings.wavelet)?;
    let mut clean = Vec::new();
    let mut levels = Vec::new();
    for (x, name) in columns(rows).iter().zip(IMU_SENSOR_COLUMNS) {
        let (y, a) = denoise_auto(settings, rate_hz, &wavelet, x)
            .map_err(|e| anyhow!("{}: {name}: {e}", path.display()))?;
        clean.push(y);
        levels.push(a);
    }
    Ok((clean, levels))
}

/// `x` denoised at the level the chapter's criterion picks for it.
fn denoise_auto(
    settings: &DenoiseSettings,
    rate_hz: f64,
    wavelet: &Wavelet,
    x: &[f64],
) -> Result<(Vec<f64>, AutoLevel)> {
    let a = auto_level(x, wavelet, settings.mode)?;
    let config = DenoiseConfig::new(&DenoiseSettings { level: Some(a.level), ..settings.clone() }, rate_hz)?;
    Ok((config.denoise(x)?, a))
}

fn print_auto_levels(levels: &[AutoLevel]) {
    outln!(
        "level auto (chapter §3.12.2: the level above the first whose details' block means are non-zero, α = 0.001):"
    );
    for (name, a) in IMU_SENSOR_COLUMNS.iter().zip(levels) {
        let t: Vec<String> = a.tests.iter().map(|t| format!("{:.1}/{:.1}", t.chi2, t.critical)).collect();
        outln!("  {name:<14} level {:>2}  chi2/critical by level [{}]: {}", a.level, t.join(", "), a.reason);
    }
}

/// Table 3.5: SNR before/after for the first 1000 … 5000 samples, wavelet vs low-pass.
fn snr_table(
    settings: &DenoiseSettings,
    rate_hz: f64,
    raw: &[ImuSample],
    reference: &[ImuSample],
    args: &DenoiseArgs,
    auto: bool,
) -> Result<()> {
    let input = args.input.as_deref().expect("checked by run");
    let wavelet =
        DenoiseConfig::new(&DenoiseSettings { method: MethodKind::Wavelet, ..settings.clone() }, rate_hz)?;
    let cutoff_of = |level: Option<usize>| -> Result<f64> {
        Ok(match (settings.cutoff_hz, level) {
            (Some(c), _) => c,
            (None, Some(l)) => rate_hz / f64::from(1u32 << (l + 1).min(31)),
            (None, None) => bail!("--snr-table with --level max needs --cutoff-hz for the low-pass"),
        })
    };
    let lowpass_at = |cutoff_hz: f64| {
        DenoiseConfig::new(
            &DenoiseSettings { method: MethodKind::Lowpass, cutoff_hz: Some(cutoff_hz), ..settings.clone() },
            rate_hz,
        )
    };
    let lowpass = lowpass_at(cutoff_of(settings.level)?)?;
    if auto {
        return snr_table_auto(settings, rate_hz, raw, reference, args, &cutoff_of, &lowpass_at);
    }
    let rows: Vec<usize> = TABLE_ROWS.iter().copied().filter(|&n| n <= raw.len()).collect();
    if rows.is_empty() {
        bail!("{}: {} samples, the table needs at least {}", input.display(), raw.len(), TABLE_ROWS[0]);
    }
    outln!(
        "SNR in dB of the first N samples of {} against {} (each prefix denoised as its own record)",
        input.display(),
        args.reference.as_deref().map(Path::display).expect("checked")
    );
    outln!("wavelet: {}", wavelet.describe());
    outln!("lowpass: {}", lowpass.describe());
    for (c, name) in IMU_SENSOR_COLUMNS.iter().enumerate() {
        let x = column(raw, c);
        let s = column(reference, c);
        outln!();
        outln!("{name}");
        outln!(
            "{:>8} {:>10} {:>12} {:>12} {:>12} {:>12}",
            "samples",
            "before",
            "wavelet",
            "improvement",
            "lowpass",
            "improvement"
        );
        for &n in &rows {
            let before = snr_db(&s[..n], &x[..n])?;
            let w = wavelet.denoise(&x[..n]).map_err(|e| anyhow!("{name}, first {n} samples: {e}"))?;
            let l = lowpass.denoise(&x[..n]).map_err(|e| anyhow!("{name}, first {n} samples: {e}"))?;
            let (w, l) = (snr_db(&s[..n], &w)?, snr_db(&s[..n], &l)?);
            outln!(
                "{n:>8} {:>10} {:>12} {:>12} {:>12} {:>12}",
                db(before),
                db(w),
                gain(w, before),
                db(l),
                gain(l, before)
            );
        }
    }
    Ok(())
}

/// Table 3.5 with `--level auto`: the level the criterion picks for each prefix and column, the
/// low-pass at that level's band edge (unless --cutoff-hz).
fn snr_table_auto(
    settings: &DenoiseSettings,
    rate_hz: f64,
    raw: &[ImuSample],
    reference: &[ImuSample],
    args: &DenoiseArgs,
    cutoff_of: &dyn Fn(Option<usize>) -> Result<f64>,
    lowpass_at: &dyn Fn(f64) -> Result<DenoiseConfig, strapsim_denoise::DenoiseError>,
) -> Result<()> {
    let input = args.input.as_deref().expect("checked by run");
    let wavelet = Wavelet::from_name(&settings.wavelet)?;
    let rows: Vec<usize> = TABLE_ROWS.iter().copied().filter(|&n| n <= raw.len()).collect();
    if rows.is_empty() {
        bail!("{}: {} samples, the table needs at least {}", input.display(), raw.len(), TABLE_ROWS[0]);
    }
    outln!(
        "SNR in dB of the first N samples of {} against {} (each prefix denoised as its own record)",
        input.display(),
        args.reference.as_deref().map(Path::display).expect("checked")
    );
    let describe =
        DenoiseConfig::new(&DenoiseSettings { level: Some(1), ..settings.clone() }, rate_hz)?.describe();
    outln!("wavelet: {} (level auto per prefix and column)", describe.replacen("level 1", "level auto", 1));
    outln!(
        "lowpass: Butterworth order {}, cutoff {}",
        settings.order,
        match settings.cutoff_hz {
            Some(c) => format!("{c} Hz"),
            None => "rate/2^(level+1) of the chosen level".to_owned(),
        }
    );
    for (c, name) in IMU_SENSOR_COLUMNS.iter().enumerate() {
        let x = column(raw, c);
        let s = column(reference, c);
        outln!();
        outln!("{name}");
        outln!(
            "{:>8} {:>6} {:>10} {:>12} {:>12} {:>12} {:>12}",
            "samples",
            "level",
            "before",
            "wavelet",
            "improvement",
            "lowpass",
            "improvement"
        );
        for &n in &rows {
            let before = snr_db(&s[..n], &x[..n])?;
            let (w, a) = denoise_auto(settings, rate_hz, &wavelet, &x[..n])
                .map_err(|e| anyhow!("{name}, first {n} samples: {e}"))?;
            let lowpass = lowpass_at(cutoff_of(Some(a.level))?)?;
            let l = lowpass.denoise(&x[..n]).map_err(|e| anyhow!("{name}, first {n} samples: {e}"))?;
            let (w, l) = (snr_db(&s[..n], &w)?, snr_db(&s[..n], &l)?);
            outln!(
                "{n:>8} {:>6} {:>10} {:>12} {:>12} {:>12} {:>12}",
                a.level,
                db(before),
                db(w),
                gain(w, before),
                db(l),
                gain(l, before)
            );
        }
    }
    Ok(())
}
