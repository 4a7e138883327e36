//! `strapsim imu` (an ideal IMU CSV through the error model of SPEC §4) and `strapsim presets`
//! (the built-in IMU presets and their key figures).

use std::path::PathBuf;

use anyhow::{Context, Result, anyhow, bail};
use strapsim_config::Source;
use strapsim_imu::units::{DEG, DEG_H, DEG_SQRT_H, G0, M_S_SQRT_H, UG};
use strapsim_imu::{Calibration, Compensation, ImuConfig, ImuSpec, ImuStage, PRESETS, TriadConfig, presets};
use strapsim_protocol::csv::CsvWriter;
use strapsim_protocol::{Either, ImuErrorsSample, ImuSample, Stage, ns_to_s};

use crate::args::{LiveArgs, Overrides};
use crate::cmd::stage::StageArgs;

#[derive(Debug, clap::Args)]
#[command(after_long_help = "\
The IMU config is TOML with units in its key names (docs/imu-units.md has the conversion
table): a [temperature] profile, [gyro] and [accel] tables, optionally `preset = \"NAME\"` to
start from a preset that the other keys override. `strapsim presets NAME` prints a preset as a
file to start from. Every number has a range (docs/imu-units.md, Ranges); a number outside
it is an error naming the range in the unit of its key.

The sample rate is taken from the first two rows' time_s (or --rate); every row must follow at
that period. Output rows keep the input's seq and time_s; temperature_c is the profile's.

--calibration FILE (or `calibration = \"FILE\"` in the config, or in a scenario's [imu] table)
compensates the output with a calibration file of `strapsim calibrate`, at each sample's
temperature: f^ = (I + S_a + M_a)^-1 (y_a - b_a), w^ = (I + S_g + M_g)^-1 (y_g - b_g - G f^).
A relative path is taken from the working directory. --errors-out still writes the sensor's
own error terms.")]
pub struct ImuArgs {
    /// Ideal IMU CSV (protocol layout, e.g. from `strapsim truth --imu-out`).
    #[arg(required_unless_present = "live")]
    pub ideal: Option<PathBuf>,
    /// IMU config file (TOML).
    #[arg(long, required_unless_present_any = ["preset", "live"], conflicts_with = "preset")]
    pub config: Option<PathBuf>,
    /// A built-in preset (see `strapsim presets`).
    #[arg(long)]
    pub preset: Option<String>,
    /// Seed of the random streams (run-to-run biases and every noise term) [default: 0; live:
    /// the scenario's].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Sample rate, Hz (default: from the first two rows).
    #[arg(long)]
    pub rate: Option<f64>,
    /// Raw IMU CSV to write.
    #[arg(long, required_unless_present = "live")]
    pub out: Option<PathBuf>,
    /// Also write the error terms of every sample (the `imu/errors` layout) here.
    #[arg(long)]
    pub errors_out: Option<PathBuf>,
    /// Compensate the output with this calibration file (`strapsim calibrate --out`); replaces
    /// the config file's `calibration` key.
    #[arg(long, value_name = "FILE", conflicts_with = "live")]
    pub calibration: Option<PathBuf>,
    /// The scenario whose `[imu]` table and seed the live stage uses (imu/ideal → imu/raw).
    #[arg(long, required_if_eq("live", "true"))]
    pub scenario: Option<String>,
    /// Override the scenario's duration, s (live).
    #[arg(long)]
    pub duration: Option<f64>,
    #[command(flatten)]
    pub live: LiveArgs,
}

#[derive(Debug, clap::Args)]
pub struct PresetsArgs {
    /// Print this preset as an IMU TOML file instead of the table.
    pub name: Option<String>,
}

pub fn run(a: &ImuArgs) -> Result<()> {
    if a.live.live {
        let Some(scenario) = &a.scenario else { bail!("--live needs --scenario") };
        let overrides =
            Overrides { rate: a.rate, duration: a.duration, seed: a.seed, ..Overrides::default() };
        return crate::cmd::stage::run(&StageArgs::from_live("imu", scenario, &a.live, overrides)?);
    }
    let (Some(ideal), Some(out)) = (&a.ideal, &a.out) else {
        bail!("offline imu needs IDEAL.csv and --out (or --live)")
    };
    let mut inputs = vec![("the ideal IMU", ideal.as_path())];
    if let Some(c) = &a.config {
        inputs.push(("--config", c.as_path()));
    }
    if let Some(c) = &a.calibration {
        inputs.push(("--calibration", c.as_path()));
    }
    let mut outputs = vec![("--out", out.as_path())];
    if let Some(e) = &a.errors_out {
        outputs.push(("--errors-out", e.as_path()));
    }
    crate::args::ensure_distinct(&inputs, &outputs)?;
    let mut calibration =
        a.calibration.as_ref().map(|c| Calibration::read(c).map_err(|e| anyhow!(e))).transpose()?;
    let (cfg, source) = match (&a.config, &a.preset) {
        (Some(path), _) => {
            let text =
                std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
            let file = path.display().to_string();
            let src = Source::new(&file, &text);
            let spec: ImuSpec = src.parse()?;
            if let (None, Some(c)) = (&calibration, &spec.calibration) {
                let cal = Calibration::read(std::path::Path::new(c.get_ref()))
                    .map_err(|e| src.error(c, "calibration", e))?;
                calibration = Some(cal);
            }
            (ImuConfig::from_spec(&src, &spec, "")?, file)
        }
        (None, Some(name)) => (
            ImuConfig::preset(name).ok_or_else(|| anyhow!(presets::unknown(name)))?,
            format!("preset {name}"),
        ),
        (None, None) => bail!("give --config FILE or --preset NAME"),
    };
    let path = ideal.display().to_string();
    let mut reader = crate::progress::open_csv::<ImuSample>(ideal, "imu")?;
    let Some((first_line, first)) = reader.next_numbered().transpose()? else {
        bail!("{path}: no data rows after the header")
    };
    let second = reader.next_numbered().transpose()?;
    let rate = match a.rate {
        Some(r) if r.is_finite() && r > 0.0 => r,
        Some(r) => bail!("--rate: expected a rate > 0 Hz, found {r}"),
        None => {
            // A lone row covers (0, t]: its time is the period (the interval convention).
            let period_ns = second
                .map_or(first.header.sim_time_ns, |(_, s)| s.header.sim_time_ns - first.header.sim_time_ns);
            if period_ns <= 0 {
                bail!("{path}: cannot take the sample rate from the first rows (give --rate)");
            }
            1e9 / period_ns as f64
        }
    };
    let rows = std::iter::once((first_line, first)).chain(second).map(Ok).chain(reader.numbered());
    let seed = a.seed.unwrap_or(0);
    let mut stage = ImuStage::new(&cfg, seed, rate)?;
    if let Some(cal) = calibration {
        stage = stage.with_compensation(Compensation::new(cal));
    }
    let mut w = CsvWriter::create::<ImuSample>(out)?;
    let mut errors = a.errors_out.as_deref().map(CsvWriter::create::<ImuErrorsSample>).transpose()?;
    // The outputs of one step (the sample and its errors), written once the step is done.
    let mut outs = Vec::with_capacity(2);
    for row in rows {
        let (line, sample) = row?;
        stage.step(&sample, &mut |o| outs.push(o)).map_err(|e| anyhow!("{path}:{line}: {e}"))?;
        for o in outs.drain(..) {
            match (o, &mut errors) {
                (Either::First(raw), _) => w.write(&raw)?,
                (Either::Second(e), Some(ew)) => ew.write(&e)?,
                (Either::Second(_), None) => {}
            }
        }
    }
    w.finish()?;
    if let Some(ew) = errors {
        ew.finish()?;
    }
    let sat = stage.saturation();
    note!(
        "strapsim imu: {} samples at {rate} Hz ({} s), {source}, seed {} -> {}; {sat}",
        sat.samples,
        ns_to_s((sat.samples as f64 * 1e9 / rate).round() as i64),
        seed,
        out.display()
    );
    Ok(())
}

/// `x` as text, or `-` for none (0 or infinite).
fn fig(x: f64, unit: f64, prec: usize) -> String {
    if x == 0.0 || !x.is_finite() { "-".to_owned() } else { format!("{:.prec$}", x / unit) }
}

/// The largest of the three axes (presets state one figure per triad, the chapter three).
fn top(v: [f64; 3]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// Bias besides the in-run instability: the larger of the run-to-run σ and the fixed bias.
fn bias_figure(t: &TriadConfig) -> f64 {
    top(t.bias_run_to_run).max(top(t.bias))
}

pub fn run_presets(a: &PresetsArgs) -> Result<()> {
    if let Some(name) = &a.name {
        let p = presets::find(name).ok_or_else(|| anyhow!(presets::unknown(name)))?;
        out!("{}", p.toml);
        return Ok(());
    }
    let head =
        ["name", "grade", "arw", "g_instab", "g_bias", "g_range", "vrw", "a_instab", "a_bias", "a_range"];
    let units = ["", "", "deg/rt-h", "deg/h", "deg/h", "deg/s", "m/s/rt-h", "ug", "ug", "g"];
    for row in [head, units] {
        outln!(
            "{:<16} {:<28} {:>9} {:>9} {:>9} {:>7} {:>9} {:>8} {:>8} {:>7}{}",
            row[0],
            row[1],
            row[2],
            row[3],
            row[4],
            row[5],
            row[6],
            row[7],
            row[8],
            row[9],
            if row[0] == "name" { "  source" } else { "" }
        );
    }
    for p in PRESETS {
        let c = ImuConfig::preset(p.name).expect("presets are valid");
        let (g, ac) = (&c.gyro.triad, &c.accel.triad);
        outln!(
            "{:<16} {:<28} {:>9} {:>9} {:>9} {:>7} {:>9} {:>8} {:>8} {:>7}  {}",
            p.name,
            p.grade,
            fig(top(g.white_noise), DEG_SQRT_H, 4),
            fig(top(g.bias_instability), DEG_H, 4),
            fig(bias_figure(g), DEG_H, 4),
            fig(top(g.range), DEG, 0),
            fig(top(ac.white_noise), M_S_SQRT_H, 5),
            fig(top(ac.bias_instability), UG, 1),
            fig(bias_figure(ac), UG, 1),
            fig(top(ac.range), G0, 0),
            p.source
        );
    }
    outln!(
        "\ninstab: sigma of the Gauss-Markov bias instability; bias: the larger of the run-to-run sigma and\n\
         the fixed bias; every figure is the largest axis. `strapsim presets NAME` prints a preset's file."
    );
    Ok(())
}
