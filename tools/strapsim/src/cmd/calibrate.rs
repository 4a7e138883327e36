//! `strapsim calibrate`: the laboratory calibration simulated on the IMU error model
//! (strapsim-calibrate), its tables printed and its calibration file written.

use std::path::PathBuf;

use anyhow::{Context, Result, anyhow, bail};
use strapsim_calibrate::{Procedure, calibrate};
use strapsim_config::Source;
use strapsim_imu::{ImuConfig, ImuSpec, presets};

#[derive(Debug, clap::Args)]
#[command(after_long_help = "\
Per temperature: six static positions (x, y, z up, then down), then for each axis pointing up
each rate of --rates-deg-s turned + and - about it, each held --hold-s, at rest at --lat-deg /
--alt-m (WGS84 gravity and Earth rate). The ideal IMU of each position is exact in closed form
and goes through the IMU error model (the code of `strapsim imu`) at the chamber temperature.
Each temperature's record is its own power-on (fresh in-run noise); the unit's constant bias is
the model's draw for --seed (the run-to-run bias a calibration sees).

Estimates per temperature, by least squares on the position means, in the model's convention
  y_a = (I + S_a + M_a) f + b_a,   y_g = (I + S_g + M_g) w + G f + b_g   (rows = sensors):
bias, scale factor, misalignment, and the gyro g-sensitivity G, with 1-sigma uncertainties
(the larger of the residuals' and the noise terms' covariance of the estimate). Then bias(T)
and scale(T) as polynomials of --order in dT = T - 25 C; misalignment and G as weighted means.
A number is compensated only where |estimate| >= --min-significance x its 1 sigma (default 3):
a term the unit does not have is estimated as the session's in-run noise, and compensating it
would add that noise as a constant error to every run. The others are written as 0, listed in
[significance] dropped (their estimates in [estimated.*]), and named in a warning.

Prints one table per triad (estimated, true, 1 sigma, z = (estimated - true)/sigma) and writes
the calibration file (--out): [gyro] and [accel] as the compensation uses them, plus the
uncertainties, the model's values and the per-temperature estimates. `[imu] calibration =
\"cal.toml\"` in a scenario, or `strapsim imu --calibration cal.toml`, applies it to the IMU's
output: f^ = (I + S_a + M_a)^-1 (y_a - b_a), w^ = (I + S_g + M_g)^-1 (y_g - b_g - G f^).")]
pub struct CalibrateArgs {
    /// A built-in IMU preset (see `strapsim presets`).
    #[arg(long, required_unless_present = "imu_config", conflicts_with = "imu_config", value_parser = crate::args::parse_preset)]
    pub preset: Option<&'static str>,
    /// An IMU config file (TOML, the keys of `strapsim imu --config`).
    #[arg(long, value_name = "FILE")]
    pub imu_config: Option<PathBuf>,
    /// Seed of the IMU's random streams (its run-to-run bias draw and every noise term).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Chamber temperatures, °C, in the order they are run.
    #[arg(
        long,
        value_name = "C,C,...",
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_value = "-20,0,20,40"
    )]
    pub temperatures: Vec<f64>,
    /// How long each position is held, s.
    #[arg(long, value_name = "S", default_value_t = 60.0)]
    pub hold_s: f64,
    /// Rate-table rates, deg/s (each turned + and - about each axis).
    #[arg(long, value_name = "R,R,...", value_delimiter = ',', default_value = "10,50,100")]
    pub rates_deg_s: Vec<f64>,
    /// IMU sample rate, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 100.0)]
    pub rate: f64,
    /// Latitude of the laboratory, deg.
    #[arg(long, value_name = "DEG", default_value_t = 45.0, allow_hyphen_values = true)]
    pub lat_deg: f64,
    /// Height of the laboratory above the ellipsoid, m.
    #[arg(long, value_name = "M", default_value_t = 0.0, allow_hyphen_values = true)]
    pub alt_m: f64,
    /// Order of the temperature polynomials (default: min(3, temperatures - 1)).
    #[arg(long, value_name = "N")]
    pub order: Option<usize>,
    /// Compensate a number only where |estimate| >= K x its 1 sigma; the others are written as 0
    /// (listed in the file's [significance] dropped). 0 keeps every estimate.
    #[arg(long, value_name = "K", default_value_t = strapsim_calibrate::DEFAULT_MIN_SIGNIFICANCE)]
    pub min_significance: f64,
    /// The calibration file to write (TOML).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

/// The IMU config of `--preset` or `--imu-config`, and how to name it.
fn imu_config(a: &CalibrateArgs) -> Result<(ImuConfig, String)> {
    match (&a.imu_config, a.preset) {
        (Some(path), _) => {
            let text =
                std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
            let file = path.display().to_string();
            let src = Source::new(&file, &text);
            let spec: ImuSpec = src.parse()?;
            if let Some(c) = &spec.calibration {
                return Err(src
                    .error(c, "calibration", "calibrate simulates the uncompensated sensor: remove this key")
                    .into());
            }
            Ok((ImuConfig::from_spec(&src, &spec, "")?, file))
        }
        (None, Some(name)) => Ok((
            ImuConfig::preset(name).ok_or_else(|| anyhow!(presets::unknown(name)))?,
            format!("preset {name}"),
        )),
        (None, None) => bail!("give --preset NAME or --imu-config FILE"),
    }
}

pub fn run(a: &CalibrateArgs) -> Result<()> {
    let (cfg, source) = imu_config(a)?;
    if let Some(c) = &a.imu_config {
        crate::args::ensure_distinct(&[("--imu-config", c.as_path())], &[("--out", a.out.as_path())])?;
    }
    let mut p = Procedure::new(
        a.temperatures.clone(),
        a.rates_deg_s.iter().map(|r| r.to_radians()).collect(),
        a.hold_s,
    );
    p.lat_rad = a.lat_deg.to_radians();
    p.alt_m = a.alt_m;
    p.sample_rate_hz = a.rate;
    if let Some(o) = a.order {
        p.poly_order = o;
    }
    p.min_significance = a.min_significance;
    if cfg.accel.lever_arm_m != [[0.0; 3]; 3] {
        note!(
            "strapsim calibrate: note: the IMU has accelerometer lever arms, which the calibration does not \
             estimate: their centripetal term on the rate table biases the accelerometer estimates"
        );
    }
    let r = calibrate(&cfg, a.seed, &p)?;
    outln!(
        "strapsim calibrate: {source}, seed {}, {} positions x {} s at {} C, {} Hz\n",
        a.seed,
        p.positions().len(),
        p.hold_s,
        p.temperatures_c.iter().map(|t| t.to_string()).collect::<Vec<_>>().join(", "),
        p.sample_rate_hz
    );
    out!("{}", r.table());
    // One warning per key: each index with its |estimate|/sigma.
    let mut i = 0;
    while i < r.insignificant.len() {
        let key = |t: &strapsim_calibrate::Term| t.name.split('[').next().unwrap_or_default().to_owned();
        let (k, dropped) = (key(&r.insignificant[i]), r.insignificant[i].dropped);
        let mut items = Vec::new();
        while i < r.insignificant.len()
            && key(&r.insignificant[i]) == k
            && r.insignificant[i].dropped == dropped
        {
            let t = &r.insignificant[i];
            items.push(format!("{} {:.2}", &t.name[k.len()..], t.significance()));
            i += 1;
        }
        note!(
            "strapsim calibrate: warning: {k}: not significant (|estimate|/1sigma: {}): {}",
            items.join(", "),
            if dropped { "written as 0" } else { "kept (--min-significance is lower)" }
        );
    }
    std::fs::write(&a.out, r.to_toml(&source, a.seed))
        .with_context(|| format!("cannot write {}", a.out.display()))?;
    note!("strapsim calibrate: wrote {}", a.out.display());
    Ok(())
}
