//! What each table of an IMU config can give, as data: one row per quantity, with the field it
//! fills (which fixes the shape of its value), its range, and every key that spells it in the
//! gyro's and in the accelerometer's table, each with its unit factor to SI (from
//! [`units`](crate::units)). [`spec`](crate::spec) reads a TOML table by these rows and
//! [`ImuConfig::from_spec`](crate::ImuConfig::from_spec) checks and converts it by them, one
//! reader for every table. A new spelling is one `(key, factor)` here, and a line in
//! `docs/imu-units.md` (a test holds the two together).
//!
//! Each row also bounds its quantity ([`Limit`], SI, per triad), so that no key accepts an
//! absurd number (1e300 °/h); [`Quantity::range`] is that bound in the unit of one key, as its
//! errors show it.
//!
//! Rows are in the order that errors list the keys of a table and that validation reads them.

use crate::units::*;

/// One quantity of a table, for the gyro and the accelerometer triad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantity {
    /// What errors call it ("two spellings of the bias").
    pub what: &'static str,
    pub field: Field,
    /// What every number must satisfy, as written (a factor changes neither sign nor finiteness).
    pub check: Check,
    /// The largest magnitude of the quantity in SI, for the gyro's table and for the
    /// accelerometer's: [`Quantity::range`] turns it into the range of each key.
    pub limit: Limit,
    /// The keys of the gyro's table that give it, each with the unit it names (none: the gyro
    /// has no such quantity); at most one may be given.
    pub gyro: &'static [(&'static str, Conv)],
    /// The same for the accelerometer.
    pub accel: &'static [(&'static str, Conv)],
    /// Its table is incomplete without it (the parser reports a missing field).
    pub required: bool,
}

/// Which triad a table belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Triad {
    Gyro,
    Accel,
}

impl Quantity {
    /// Its keys in a table of `triad`.
    pub fn keys(&self, triad: Triad) -> &'static [(&'static str, Conv)] {
        match triad {
            Triad::Gyro => self.gyro,
            Triad::Accel => self.accel,
        }
    }

    /// The numbers a key of this quantity accepts as written, in the key's unit: the row's SI
    /// limit (from `check`'s lower end) turned into the unit by `conv`, each end rounded inwards
    /// to three significant digits so that the range reads as a datasheet figure.
    pub fn range(&self, triad: Triad, conv: Conv) -> strapsim_config::Range {
        let m = match triad {
            Triad::Gyro => self.limit.gyro,
            Triad::Accel => self.limit.accel,
        };
        let (lo_si, lo_open) = match self.check {
            Check::Finite => (-m, false),
            Check::NonNegative => (0.0, false),
            Check::Positive => (0.0, true),
        };
        strapsim_config::Range {
            lo: round_inwards(conv.invert(lo_si), true),
            hi: round_inwards(conv.invert(m), false),
            lo_open,
            hi_open: false,
        }
    }

    const fn new(what: &'static str, field: Field, check: Check, limit: Limit) -> Quantity {
        Quantity { what, field, check, limit, gyro: &[], accel: &[], required: false }
    }

    const fn gyro(self, keys: &'static [(&'static str, Conv)]) -> Quantity {
        Quantity { gyro: keys, ..self }
    }

    const fn accel(self, keys: &'static [(&'static str, Conv)]) -> Quantity {
        Quantity { accel: keys, ..self }
    }

    /// The same keys for both triads.
    const fn both(self, keys: &'static [(&'static str, Conv)]) -> Quantity {
        Quantity { gyro: keys, accel: keys, ..self }
    }

    const fn required(self) -> Quantity {
        Quantity { required: true, ..self }
    }
}

/// Where a quantity goes, and so the shape of its value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    /// One number for all axes, or `[x, y, z]`.
    PerAxis(PerAxis),
    /// `[a, b, c]` (read as [`Form`] says) or three rows `[[..], [..], [..]]`.
    Matrix(Matrix, Form),
    /// Per axis, as `PerAxis`; the key's [`Conv`] says whether it is the LSB of the increment,
    /// the Allan coefficient Q, or the LSB of the rate.
    Quantization,
    /// One number.
    Frequency,
    /// A list of tables (`[[gyro.vibration]]`), each read by the rows of the item kind.
    Vibration,
}

/// The per-axis fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum PerAxis {
    ScaleFactor,
    Bias,
    BiasRunToRun,
    WhiteNoise,
    BiasInstability,
    BiasInstabilityTau,
    RateRandomWalk,
    RateRamp,
    Range,
    /// Gyro only.
    G2Sensitivity,
    /// Of a vibration term.
    Amplitude,
    /// Of a vibration term.
    Phase,
}

/// The 3×3 fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Matrix {
    Misalignment,
    BiasTempPoly,
    ScaleFactorTempPoly,
    /// Gyro only.
    GSensitivity,
    /// Accelerometer only.
    LeverArm,
}

/// What three numbers `[a, b, c]` mean for a 3×3 quantity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Form {
    /// The diagonal.
    Diagonal,
    /// Every row (one polynomial for all axes, one point for all accelerometers).
    EveryRow,
    /// Nothing: only the 3×3 form, whose diagonal must be zero (a misalignment).
    OffDiagonal,
}

/// How a key's number becomes SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Conv {
    /// `value · factor`.
    Times(f64),
    /// A total factor 1 + s, as the chapter's tables give it: s = value − 1.
    TotalFactor,
    /// The Allan quantization coefficient Q in a unit: the increment LSB is `(value · factor) · √12`.
    AllanQ(f64),
    /// The LSB of the rate (specific force), `value · factor`; the increment LSB is that · Δt.
    RateLsb(f64),
}

impl Conv {
    pub fn apply(self, x: f64) -> f64 {
        match self {
            Conv::Times(f) | Conv::RateLsb(f) => x * f,
            Conv::TotalFactor => x - 1.0,
            Conv::AllanQ(f) => x * f * SQRT_12,
        }
    }

    /// The number as written that [`Conv::apply`] turns into `si`.
    pub fn invert(self, si: f64) -> f64 {
        match self {
            Conv::Times(f) | Conv::RateLsb(f) => si / f,
            Conv::TotalFactor => si + 1.0,
            Conv::AllanQ(f) => si / (f * SQRT_12),
        }
    }
}

/// `x` to three significant digits, rounded up (`up`) or down unless it already has three
/// (to 1e-9 relative, so that `1000 °/s` in °/h is 3.6e6, not 3.59e6).
fn round_inwards(x: f64, up: bool) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let k = 2 - x.abs().log10().floor() as i32;
    // Scaling by an exact power of ten (and dividing by it, never multiplying by its inverse)
    // leaves the nearest f64 to the three-digit decimal.
    let p = 10f64.powi(k.abs());
    let scaled = if k >= 0 { x * p } else { x / p };
    let r = scaled.round();
    let q = if (scaled - r).abs() <= 1e-9 * scaled.abs() {
        r
    } else if up {
        scaled.ceil()
    } else {
        scaled.floor()
    };
    if k >= 0 { q / p } else { q * p }
}

/// The largest magnitude of a quantity in SI (its unit `U` is rad/s for the gyro, m/s² for the
/// accelerometer), per triad: wide enough for any sensor, narrow enough that every product the
/// error model forms from it stays finite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    pub gyro: f64,
    pub accel: f64,
}

const fn limit(gyro: f64, accel: f64) -> Limit {
    Limit { gyro, accel }
}

/// The range of a quantity's numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Check {
    Finite,
    NonNegative,
    Positive,
}

impl Check {
    pub fn ok(self, x: f64) -> bool {
        x.is_finite()
            && match self {
                Check::Finite => true,
                Check::NonNegative => x >= 0.0,
                Check::Positive => x > 0.0,
            }
    }

    /// What it expects of several numbers (`one`: of one number).
    pub fn expected(self, one: bool) -> &'static str {
        match (self, one) {
            (Check::Finite, false) => "finite numbers",
            (Check::NonNegative, false) => "finite numbers ≥ 0",
            (Check::Positive, false) => "finite numbers > 0",
            (Check::Finite, true) => "a finite number",
            (Check::NonNegative, true) => "a finite number ≥ 0",
            (Check::Positive, true) => "a finite number > 0",
        }
    }
}

use Check::{Finite, NonNegative, Positive};
use Conv::{AllanQ, RateLsb, Times, TotalFactor};
use Matrix::*;
use PerAxis::*;

const fn axes(what: &'static str, f: PerAxis, check: Check, limit: Limit) -> Quantity {
    Quantity::new(what, Field::PerAxis(f), check, limit)
}

const fn matrix(what: &'static str, m: Matrix, form: Form, limit: Limit) -> Quantity {
    Quantity::new(what, Field::Matrix(m, form), Finite, limit)
}

/// A bias-like quantity (U): 1000 °/s, 100 g.
const BIAS: Limit = limit(1000.0 * DEG_S, 100.0 * G0);
/// A dimensionless factor: 1 (100 %, 1e6 ppm).
const FACTOR: Limit = limit(1.0, 1.0);

/// `[gyro]` (SPEC eq. 3.4, rad/s inside) and `[accel]` (eq. 3.6, m/s² inside).
pub const TRIAD: &[Quantity] = &[
    axes("scale-factor error", ScaleFactor, Finite, FACTOR).both(&[
        ("scale_factor_ppm", Times(PPM)),
        ("scale_factor_pct", Times(PCT)),
        ("scale_factor", TotalFactor),
    ]),
    // Row i: how sensor i senses the other axes.
    // 1 rad: 57°, 100 % cross-coupling.
    matrix("misalignment", Misalignment, Form::OffDiagonal, limit(1.0, 1.0)).both(&[
        ("misalignment_mrad", Times(MRAD)),
        ("misalignment_deg", Times(DEG)),
        ("misalignment_rad", Times(1.0)),
        ("cross_axis_pct", Times(PCT)),
    ]),
    axes("bias", Bias, Finite, BIAS)
        .gyro(&[("bias_deg_h", Times(DEG_H)), ("bias_deg_s", Times(DEG_S)), ("bias_rad_s", Times(1.0))])
        .accel(&[("bias_mg", Times(MG)), ("bias_ug", Times(UG)), ("bias_m_s2", Times(1.0))]),
    // Drawn once per run from the seed.
    axes("run-to-run bias σ", BiasRunToRun, NonNegative, BIAS)
        .gyro(&[
            ("bias_run_to_run_deg_h", Times(DEG_H)),
            ("bias_run_to_run_deg_s", Times(DEG_S)),
            ("bias_run_to_run_rad_s", Times(1.0)),
        ])
        .accel(&[
            ("bias_run_to_run_mg", Times(MG)),
            ("bias_run_to_run_ug", Times(UG)),
            ("bias_run_to_run_m_s2", Times(1.0)),
        ]),
    // G_g, rows = gyros; `[x, y, z]` is the diagonal.
    matrix("g-sensitivity", GSensitivity, Form::Diagonal, limit(100.0 * DEG_S_G, 0.0)).gyro(&[
        ("g_sensitivity_deg_h_g", Times(DEG_H_G)),
        ("g_sensitivity_deg_s_g", Times(DEG_S_G)),
        ("g_sensitivity_rad_s_m_s2", Times(1.0)),
    ]),
    // The chapter's per-axis form `[G2x fx fz, G2y fy fz, G2z fz fy]`.
    axes("g²-sensitivity", G2Sensitivity, Finite, limit(100.0 * DEG_S_G2, 0.0))
        .gyro(&[("g2_sensitivity_deg_h_g2", Times(DEG_H_G2)), ("g2_sensitivity_deg_s_g2", Times(DEG_S_G2))]),
    // Row i: where accelerometer i sits relative to the IMU reference point, body axes (CG
    // offset, chapter eq. 3.7); `[x, y, z]` is one point for all three.
    matrix("lever arm", LeverArm, Form::EveryRow, limit(0.0, 10.0)).accel(&[("lever_arm_m", Times(1.0))]),
    // `[c1, c2, c3]` of `c1 ΔT + c2 ΔT² + c3 ΔT³` (SPEC eq. 3.2), the bias unit per °Cⁿ.
    matrix("bias temperature polynomial", BiasTempPoly, Form::EveryRow, BIAS)
        .gyro(&[
            ("bias_temp_poly_deg_s", Times(DEG_S)),
            ("bias_temp_poly_deg_h", Times(DEG_H)),
            ("bias_temp_poly_rad_s", Times(1.0)),
        ])
        .accel(&[("bias_temp_poly_mg", Times(MG)), ("bias_temp_poly_m_s2", Times(1.0))]),
    // `[d1, d2, d3]` of `d1 ΔT + d2 ΔT² + d3 ΔT³` (SPEC eq. 3.3), per °Cⁿ.
    matrix("scale-factor temperature polynomial", ScaleFactorTempPoly, Form::EveryRow, FACTOR)
        .both(&[("scale_factor_temp_poly", Times(1.0)), ("scale_factor_temp_poly_ppm", Times(PPM))]),
    // 10 (°/s)/√Hz = 600 °/√h.
    axes("white rate noise (angle random walk)", WhiteNoise, NonNegative, limit(10.0 * DEG_S_SQRT_HZ, 0.0))
        .gyro(&[
            ("arw_deg_sqrt_h", Times(DEG_SQRT_H)),
            ("noise_density_deg_s_sqrt_hz", Times(DEG_S_SQRT_HZ)),
            ("noise_density_deg_h_sqrt_hz", Times(DEG_H_SQRT_HZ)),
            ("noise_density_rad_s_sqrt_hz", Times(1.0)),
        ]),
    // 1 g/√Hz.
    axes("white specific-force noise (velocity random walk)", WhiteNoise, NonNegative, limit(0.0, G0)).accel(
        &[
            ("vrw_m_s_sqrt_h", Times(M_S_SQRT_H)),
            ("noise_density_ug_sqrt_hz", Times(UG_SQRT_HZ)),
            ("noise_density_m_s2_sqrt_hz", Times(1.0)),
        ],
    ),
    // σ_B of the first-order Gauss–Markov bias (SPEC §4); it needs its τ.
    axes("bias instability σ", BiasInstability, NonNegative, BIAS)
        .gyro(&[
            ("bias_instability_deg_h", Times(DEG_H)),
            ("bias_instability_deg_s", Times(DEG_S)),
            ("bias_instability_rad_s", Times(1.0)),
        ])
        .accel(&[
            ("bias_instability_ug", Times(UG)),
            ("bias_instability_mg", Times(MG)),
            ("bias_instability_m_s2", Times(1.0)),
        ]),
    // 1e9 s: 30 years, a random constant in all but name.
    axes("bias instability correlation time", BiasInstabilityTau, Positive, limit(1e9, 1e9))
        .both(&[("bias_instability_tau_s", Times(1.0))]),
    // K, a random walk of the bias.
    axes("rate random walk", RateRandomWalk, NonNegative, limit(1e6 * DEG_H_SQRT_H, 1e6 * M_S_H_SQRT_H))
        .gyro(&[("rrw_deg_h_sqrt_h", Times(DEG_H_SQRT_H)), ("random_walk_rad_s2_sqrt_hz", Times(1.0))])
        .accel(&[("rrw_m_s_h_sqrt_h", Times(M_S_H_SQRT_H)), ("random_walk_m_s3_sqrt_hz", Times(1.0))]),
    // R·t.
    axes("rate ramp", RateRamp, Finite, limit(1e8 * DEG_H2, 1e8 * M_S_H2))
        .gyro(&[("rate_ramp_deg_h2", Times(DEG_H2)), ("rate_ramp_rad_s2", Times(1.0))])
        .accel(&[("rate_ramp_m_s_h2", Times(M_S_H2)), ("rate_ramp_m_s3", Times(1.0))]),
    // Of the cumulative angle (velocity).
    // 1 rad (rad/s) and 1 g·s (g): an LSB as coarse as the whole range of a sensor.
    Quantity::new("quantization", Field::Quantization, NonNegative, limit(1.0, G0))
        .gyro(&[
            ("quantization_lsb_rad", Times(1.0)),
            ("quantization_lsb_urad", Times(URAD)),
            ("quantization_lsb_arcsec", Times(ARCSEC)),
            ("quantization_q_arcsec", AllanQ(ARCSEC)),
            ("quantization_q_rad", AllanQ(1.0)),
            ("resolution_deg_s", RateLsb(DEG_S)),
            ("resolution_rad_s", RateLsb(1.0)),
        ])
        .accel(&[
            ("quantization_lsb_m_s", Times(1.0)),
            ("quantization_lsb_mm_s", Times(MM_S)),
            ("quantization_q_m_s", AllanQ(1.0)),
            ("resolution_mg", RateLsb(MG)),
            ("resolution_m_s2", RateLsb(1.0)),
        ]),
    // Clipped to ±range (flagged and counted).
    axes("measurement range", Range, Positive, limit(1e5 * DEG_S, 1e4 * G0))
        .gyro(&[("range_deg_s", Times(DEG_S)), ("range_rad_s", Times(1.0))])
        .accel(&[("range_g", Times(G0)), ("range_m_s2", Times(1.0))]),
    Quantity::new("vibration", Field::Vibration, Finite, limit(0.0, 0.0)).both(&[("vibration", Times(1.0))]),
];

/// `[[gyro.vibration]]`, `[[accel.vibration]]`: `A·sin(2πf·t + φ)` added to the rate (specific
/// force), interval-averaged; the amplitude is required.
pub const VIBRATION_TERM: &[Quantity] = &[
    Quantity::new("vibration frequency", Field::Frequency, Positive, limit(1e6, 1e6))
        .both(&[("frequency_hz", Times(1.0))])
        .required(),
    axes("vibration amplitude", Amplitude, Finite, BIAS)
        .gyro(&[("amplitude_deg_s", Times(DEG_S)), ("amplitude_rad_s", Times(1.0))])
        .accel(&[("amplitude_m_s2", Times(1.0)), ("amplitude_g", Times(G0)), ("amplitude_mg", Times(MG))]),
    // At t = 0.
    axes("phase", Phase, Finite, limit(3600.0 * DEG, 3600.0 * DEG)).both(&[("phase_deg", Times(DEG))]),
];
