//! strapsim-calibrate: the laboratory calibration of an IMU, simulated on strapsim's IMU error
//! model: six static positions and a rate table at a list of chamber temperatures, least-squares
//! estimates of bias, scale factor, misalignment (and the gyro's g-sensitivity) per temperature,
//! and the temperature polynomials of bias and scale factor (the chapter's figure 3.1 and
//! eq. 3.5/3.8 procedure). `strapsim calibrate` is its command line.
//!
//! ```
//! use strapsim_calibrate::{Procedure, calibrate};
//! use strapsim_imu::ImuConfig;
//!
//! let cfg = ImuConfig::preset("chapter3").unwrap();
//! let p = Procedure::new(vec![0.0, 25.0], vec![10f64.to_radians(), 50f64.to_radians()], 2.0);
//! let r = calibrate(&cfg, 7, &p)?;
//! let sf = r.calibration.gyro.scale_factor[0];
//! assert!((sf - 0.0294).abs() < 1e-4, "{sf}");
//! # Ok::<(), strapsim_calibrate::CalibrateError>(())
//! ```
//!
//! # The procedure ([`procedure`])
//!
//! Per temperature, in this order: the six static positions (body x, y, z pointing up, then
//! down; the next axis north), then for each axis pointing up each rate of the rate table
//! turned + and − about it, each position held for `hold_s`. The ideal IMU of every position is
//! exact in closed form (normal gravity and Earth rate of the WGS84 models of `strapsim-nav` at
//! the laboratory's latitude and height; the turning Earth rate averaged over each interval)
//! and goes through [`strapsim_imu::ImuErrorModel`], the code of `strapsim imu`, at the chamber
//! temperature. See [`procedure::simulate`] for how the unit and its noise are drawn.
//!
//! # The estimates ([`estimate`])
//!
//! The model's convention (SPEC §4): `y_a = (I + S_a + M_a)·f + b_a` and
//! `y_g = (I + S_g + M_g)·ω + G·f + b_g`, rows = sensors. Per temperature and sensor, one
//! linear least-squares fit over the position means (regressors: the ideal means, known
//! exactly): the sensor's row of I + S + M, its bias, and for a gyro its row of G (the
//! g-sensitivity would otherwise alias into the bias of the up/down pairs). The 1σ of each
//! value is from the residuals: `s²·(XᵀX)⁻¹`, `s² = rᵀr/(n − p)`. The in-run terms (white
//! noise, Gauss–Markov, random walk, ramp) are what scatters the position means; what does not
//! scatter them is not in the uncertainty (a constant offset, such as a ramp's mean over the
//! record, is indistinguishable from the bias). Then over the temperatures, per axis: bias and
//! scale factor as polynomials of `poly_order` in ΔT = T − 25 °C (weighted least squares), the
//! misalignment and G as weighted means. The result is a [`strapsim_imu::Calibration`], whose
//! file the `imu` stage applies as compensation.
//!
//! # Significance ([`significance`])
//!
//! A number of the calibration is compensated only where it is significant against its 1σ:
//! `|value| ≥ k·σ` with k = [`Procedure::min_significance`] (default
//! [`DEFAULT_MIN_SIGNIFICANCE`] = 3; 0 keeps every estimate). The others are written as 0 in
//! `[gyro]`/`[accel]`, listed in `[significance] dropped`, and kept in `[estimated.*]`. A term
//! the unit does not have (the adis16465's constant bias, scale factor and g-sensitivity) is
//! estimated as the in-run noise of the session (its Gauss–Markov bias, mostly): compensating
//! it would fix that noise into every later run as a constant error. k = 3 drops a term that is
//! truly zero with probability 99.7 % and keeps one of 5σ or more nearly always; a real term
//! between 0 and 3σ is lost, which costs at most what keeping the noise would.
//!
//! # Not estimated
//!
//! g²-sensitivity (zero in these positions: f has one non-zero component), lever arms (the rate
//! table turns about the reference point; with a `lever_arm_m` the centripetal term of the
//! turning positions biases the accelerometer estimates), vibration, the noise terms
//! themselves (that is `strapsim allan`).

// Matrix rows and columns are indexed as the equations write them.
#![allow(clippy::needless_range_loop)]

pub mod estimate;
pub mod lsq;
pub mod procedure;
pub mod significance;

use strapsim_config::units::{DEG_H, DEG_H_G, MG};
use strapsim_imu::{Calibration, ImuConfig, ModelError};

pub use estimate::{Estimate, TemperatureEstimate, TriadEstimate};
pub use procedure::{Position, Procedure, TemperatureRecord, TrueTerms};
pub use significance::{DEFAULT_MIN_SIGNIFICANCE, Term};

/// Why a calibration cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrateError {
    #[error("{0}")]
    Procedure(String),
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// A calibration: the per-temperature estimates, the combined calibration with its 1σ, and the
/// model's own values in the same layout.
#[derive(Debug, Clone)]
pub struct CalibrationResult {
    pub procedure: Procedure,
    pub per_temperature: Vec<TemperatureEstimate>,
    /// The compensation: `estimated` with the numbers that are not significant (|value| <
    /// `procedure.min_significance`·σ) set to 0.
    pub calibration: Calibration,
    /// Every estimate, significant or not.
    pub estimated: Calibration,
    /// The 1σ of every number of `estimated`.
    pub sigma: Calibration,
    /// The numbers below 3σ or below `min_significance`·σ, in file order (`dropped` says which
    /// were set to 0).
    pub insignificant: Vec<Term>,
    /// The model's values: the unit's constant biases (fixed + the run-to-run draw), the
    /// config's scale factors, misalignments, g-sensitivity and temperature polynomials.
    pub truth: Calibration,
}

/// Runs the procedure on the IMU of `cfg` (seed `seed`) and estimates its calibration.
pub fn calibrate(cfg: &ImuConfig, seed: u64, p: &Procedure) -> Result<CalibrationResult, CalibrateError> {
    let records = procedure::simulate(cfg, seed, p)?;
    let per_temperature = records
        .iter()
        .map(|r| estimate::estimate_at(r, cfg, p.samples_per_position() as f64 / p.sample_rate_hz))
        .collect::<Result<Vec<_>, _>>()?;
    let (estimated, sigma) = estimate::combine(&per_temperature, p.poly_order);
    let (calibration, insignificant) = significance::apply(&estimated, &sigma, p.min_significance);
    let (gb, ab) = procedure::realized_constant_bias(cfg, seed, p.sample_rate_hz)?;
    let truth_triad = |t: &strapsim_imu::TriadConfig, bias: [f64; 3]| strapsim_imu::TriadCalibration {
        bias,
        bias_temp_poly: t.bias_temp_poly,
        scale_factor: t.scale_factor,
        scale_factor_temp_poly: t.scale_factor_temp_poly,
        misalignment: t.misalignment,
    };
    let truth = Calibration {
        gyro: truth_triad(&cfg.gyro.triad, gb),
        g_sensitivity: cfg.gyro.g_sensitivity,
        accel: truth_triad(&cfg.accel.triad, ab),
    };
    Ok(CalibrationResult {
        procedure: p.clone(),
        per_temperature,
        calibration,
        estimated,
        sigma,
        insignificant,
        truth,
    })
}

/// One estimated quantity beside the model's value.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    pub temperature_c: f64,
    /// `gyro bias x`, `accel misalignment yz`, ...
    pub name: String,
    pub estimate: Estimate,
    pub truth: f64,
}

impl Check {
    /// (estimate − truth)/σ (infinite for σ = 0 and a difference; 0 for none).
    pub fn z(&self) -> f64 {
        let d = self.estimate.value - self.truth;
        if d == 0.0 { 0.0 } else { d / self.estimate.sigma }
    }
}

const AXES: [&str; 3] = ["x", "y", "z"];

impl CalibrationResult {
    /// Every per-temperature estimate beside the model's value: per triad the biases, scale
    /// factors and misalignments, and the gyro's g-sensitivity.
    pub fn checks(&self) -> Vec<Check> {
        let mut out = Vec::new();
        for e in &self.per_temperature {
            let t = e.temperature_c;
            let mut push = |name: String, est: Estimate, truth: f64| {
                out.push(Check { temperature_c: t, name, estimate: est, truth });
            };
            for (triad, est, bias, sf, mis) in [
                (
                    "gyro",
                    &e.gyro,
                    e.truth.gyro_bias_rad_s,
                    e.truth.gyro_scale_factor,
                    self.truth.gyro.misalignment,
                ),
                (
                    "accel",
                    &e.accel,
                    e.truth.accel_bias_m_s2,
                    e.truth.accel_scale_factor,
                    self.truth.accel.misalignment,
                ),
            ] {
                for i in 0..3 {
                    push(format!("{triad} bias {}", AXES[i]), est.bias[i], bias[i]);
                }
                for i in 0..3 {
                    push(format!("{triad} scale factor {}", AXES[i]), est.scale_factor[i], sf[i]);
                }
                for i in 0..3 {
                    for j in (0..3).filter(|&j| j != i) {
                        push(
                            format!("{triad} misalignment {}{}", AXES[i], AXES[j]),
                            est.misalignment[i][j],
                            mis[i][j],
                        );
                    }
                }
            }
            for i in 0..3 {
                for j in 0..3 {
                    push(
                        format!("gyro g-sensitivity {}{}", AXES[i], AXES[j]),
                        e.g_sensitivity[i][j],
                        self.truth.g_sensitivity[i][j],
                    );
                }
            }
        }
        out
    }

    /// The tables `strapsim calibrate` prints: per triad, every per-temperature estimate with
    /// its 1σ beside the model's value, then the fitted polynomials.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let checks = self.checks();
        for (triad, title) in [("gyro", "Gyro"), ("accel", "Accelerometer")] {
            s += &format!("{title} (estimated at each temperature; true = the model's value)\n");
            s += &format!(
                "{:>8}  {:<26} {:>14} {:>14} {:>12} {:>7}\n",
                "temp_c", "quantity", "estimated", "true", "1sigma", "z"
            );
            for c in checks.iter().filter(|c| c.name.starts_with(triad)) {
                let (unit, f) = display_unit(&c.name);
                let sigma = c.estimate.sigma / f;
                s += &format!(
                    "{:>8}  {:<26} {:>14} {:>14} {:>12} {:>7}\n",
                    c.temperature_c,
                    format!("{} {unit}", &c.name[triad.len() + 1..]),
                    to_sigma(c.estimate.value / f, sigma),
                    to_sigma(c.truth / f, sigma),
                    g6(sigma),
                    z_text(c.z())
                );
            }
            let (est, sig, tru, bu, bf) = match triad {
                "gyro" => (&self.estimated.gyro, &self.sigma.gyro, &self.truth.gyro, "deg/h", DEG_H),
                _ => (&self.estimated.accel, &self.sigma.accel, &self.truth.accel, "mg", MG),
            };
            s += &format!(
                "\n{title} temperature polynomials, order {} in dT = T - 25 C: value(T) = c0 + c1 dT + c2 dT^2 + c3 dT^3\n",
                self.procedure.poly_order
            );
            s += &format!(
                "{:<10} {:<5} {:>14} {:>14} {:>12}\n",
                "term", "coef", "estimated", "true", "1sigma"
            );
            for i in 0..3 {
                for (name, unit, f, c0, c0s, c0t, cs, css, cst) in [
                    (
                        "bias",
                        bu,
                        bf,
                        est.bias[i],
                        sig.bias[i],
                        tru.bias[i],
                        est.bias_temp_poly[i],
                        sig.bias_temp_poly[i],
                        tru.bias_temp_poly[i],
                    ),
                    (
                        "scale",
                        "ppm",
                        1e-6,
                        est.scale_factor[i],
                        sig.scale_factor[i],
                        tru.scale_factor[i],
                        est.scale_factor_temp_poly[i],
                        sig.scale_factor_temp_poly[i],
                        tru.scale_factor_temp_poly[i],
                    ),
                ] {
                    let label = format!("{name} {}", AXES[i]);
                    s += &format!(
                        "{label:<10} {:<5} {:>14} {:>14} {:>12}  {unit}\n",
                        "c0",
                        g6(c0 / f),
                        g6(c0t / f),
                        g6(c0s / f)
                    );
                    for k in 0..self.procedure.poly_order {
                        s += &format!(
                            "{label:<10} {:<5} {:>14} {:>14} {:>12}  {unit}/C^{}\n",
                            format!("c{}", k + 1),
                            g6(cs[k] / f),
                            g6(cst[k] / f),
                            g6(css[k] / f),
                            k + 1
                        );
                    }
                }
            }
            s += "\n";
        }
        let within = checks.iter().filter(|c| c.z().abs() <= 3.0).count();
        s += &format!("{within} of {} estimates within 3 sigma of the model's value\n", checks.len());
        let dropped = self.insignificant.iter().filter(|t| t.dropped).count();
        s += &format!(
            "{dropped} numbers of the calibration below {} sigma written as 0 (min_significance)\n",
            self.procedure.min_significance
        );
        s
    }

    /// The calibration file: the compensation tables, the 1σ of each number, the procedure, the
    /// model's values and every per-temperature estimate (see [`strapsim_imu::calibration`]).
    pub fn to_toml(&self, imu: &str, seed: u64) -> String {
        use strapsim_imu::calibration::{fmt3, fmt33, toml_number as n};
        let p = &self.procedure;
        let list = |v: &[f64]| format!("[{}]", v.iter().map(|x| n(*x)).collect::<Vec<_>>().join(", "));
        let mut s = String::new();
        s += "# strapsim calibration (`strapsim calibrate`). The compensation tables [gyro] and [accel]:\n";
        s += "#   y_a = (I + S_a(T) + M_a) f + b_a(T),  y_g = (I + S_g(T) + M_g) w + G f + b_g(T)\n";
        s += "#   b(T) = bias + c1 dT + c2 dT^2 + c3 dT^3 with [c1, c2, c3] per axis, dT = T - 25 C; the same for s\n";
        s += "#   (scale factor error, total factor 1 + s). M: rows = sensors, off-diagonal, rad. G: (rad/s)/(m/s^2).\n";
        s += "# `[imu] calibration = \"THIS_FILE\"` (or `strapsim imu --calibration`) applies\n";
        s += "#   f^ = (I + S_a + M_a)^-1 (y_a - b_a),  w^ = (I + S_g + M_g)^-1 (y_g - b_g - G f^)\n";
        s +=
            "# [uncertainty.*]: the 1sigma of each number; [truth.*]: the model's values; [[temperature]]:\n";
        s += "# the estimates at each temperature. Only [gyro] and [accel] are used by the compensation.\n";
        s += &format!("reference_temperature_c = {}\n\n", n(strapsim_imu::REFERENCE_TEMPERATURE_C));
        s += "[procedure]\n";
        s += &format!("imu = {}\n", toml_string(imu));
        s += &format!("seed = {seed}\n");
        s += &format!("lat_deg = {}\nalt_m = {}\n", n(p.lat_rad.to_degrees()), n(p.alt_m));
        s += &format!("temperatures_c = {}\n", list(&p.temperatures_c));
        s += &format!("hold_s = {}\n", n(p.hold_s));
        let rates: Vec<f64> = p.rates_rad_s.iter().map(|r| r.to_degrees()).collect();
        s += &format!("rates_deg_s = {}\n", list(&rates));
        s += &format!("sample_rate_hz = {}\npoly_order = {}\n", n(p.sample_rate_hz), p.poly_order);
        s += &format!("positions_per_temperature = {}\n\n", p.positions().len());
        s += "[significance]\n";
        s += "# A number is compensated where |estimate| >= min_significance x 1sigma; `dropped` are written\n";
        s += "# as 0 in [gyro] and [accel] (their estimates are in [estimated.*]).\n";
        s += &format!("min_significance = {}\n", n(p.min_significance));
        let dropped: Vec<String> =
            self.insignificant.iter().filter(|t| t.dropped).map(|t| toml_string(&t.name)).collect();
        s += &format!("dropped = [{}]\n\n", dropped.join(", "));
        s += &self.calibration.to_toml_tables("");
        s += "\n";
        s += &self.estimated.to_toml_tables("estimated.");
        s += "\n";
        s += &self.sigma.to_toml_tables("uncertainty.");
        s += "\n";
        s += &self.truth.to_toml_tables("truth.");
        for e in &self.per_temperature {
            s += "\n[[temperature]]\n";
            s += &format!("temperature_c = {}\n", n(e.temperature_c));
            for (name, t, bu, bt, sft) in [
                ("gyro", &e.gyro, "rad_s", e.truth.gyro_bias_rad_s, e.truth.gyro_scale_factor),
                ("accel", &e.accel, "m_s2", e.truth.accel_bias_m_s2, e.truth.accel_scale_factor),
            ] {
                let v = |a: &[Estimate; 3], f: f64| a.map(|x| x.value * f);
                let sg = |a: &[Estimate; 3], f: f64| a.map(|x| x.sigma * f);
                s += &format!("{name}_bias_{bu} = {}\n", fmt3(&v(&t.bias, 1.0)));
                s += &format!("{name}_bias_sigma_{bu} = {}\n", fmt3(&sg(&t.bias, 1.0)));
                s += &format!("{name}_bias_true_{bu} = {}\n", fmt3(&bt));
                s += &format!("{name}_scale_factor_ppm = {}\n", fmt3(&v(&t.scale_factor, 1e6)));
                s += &format!("{name}_scale_factor_sigma_ppm = {}\n", fmt3(&sg(&t.scale_factor, 1e6)));
                s += &format!("{name}_scale_factor_true_ppm = {}\n", fmt3(&sft.map(|x| x * 1e6)));
                s += &format!(
                    "{name}_misalignment_rad = {}\n",
                    fmt33(&t.misalignment.map(|r| r.map(|x| x.value)))
                );
                s += &format!(
                    "{name}_misalignment_sigma_rad = {}\n",
                    fmt33(&t.misalignment.map(|r| r.map(|x| x.sigma)))
                );
            }
            s += &format!(
                "gyro_g_sensitivity_rad_s_per_m_s2 = {}\n",
                fmt33(&e.g_sensitivity.map(|r| r.map(|x| x.value)))
            );
            s += &format!(
                "gyro_g_sensitivity_sigma_rad_s_per_m_s2 = {}\n",
                fmt33(&e.g_sensitivity.map(|r| r.map(|x| x.sigma)))
            );
        }
        s
    }
}

/// `text` as a TOML basic string.
fn toml_string(text: &str) -> String {
    let mut s = String::from("\"");
    for c in text.chars() {
        match c {
            '"' => s.push_str("\\\""),
            '\\' => s.push_str("\\\\"),
            c if c.is_control() => s.push_str(&format!("\\u{:04X}", c as u32)),
            c => s.push(c),
        }
    }
    s.push('"');
    s
}

/// The unit a quantity is printed in, and its SI factor.
fn display_unit(name: &str) -> (&'static str, f64) {
    if name.contains("g-sensitivity") {
        ("(deg/h)/g", DEG_H_G)
    } else if name.contains("misalignment") {
        ("urad", 1e-6)
    } else if name.contains("scale factor") {
        ("ppm", 1e-6)
    } else if name.starts_with("gyro") {
        ("deg/h", DEG_H)
    } else {
        ("mg", MG)
    }
}

fn z_text(z: f64) -> String {
    if z.is_finite() { format!("{z:.2}") } else { "inf".to_owned() }
}

/// `x` with the decimals that show `sigma` to two significant digits (six significant digits
/// for σ = 0), so that an estimate and the true value beside it differ where σ says they may.
fn to_sigma(x: f64, sigma: f64) -> String {
    if !(sigma > 0.0 && sigma.is_finite()) || x.abs() / sigma > 1e12 {
        return g6(x);
    }
    let decimals = (1 - sigma.log10().floor() as i32).max(0) as usize;
    if decimals > 12 {
        return g6(x);
    }
    format!("{x:.decimals$}")
}

/// Six significant digits, fixed-point where that reads well.
pub fn g6(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let e = x.abs().log10().floor() as i32;
    if (-3..6).contains(&e) {
        let decimals = (5 - e).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.5e}")
    }
}
