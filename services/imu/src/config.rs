//! The validated IMU error configuration in SI ([`ImuConfig`]), and its construction from the
//! TOML-level [`ImuSpec`] (preset, then overrides, one quantity at a time).
//!
//! Every error names `file:line:column: key` (the key path includes the table prefix, e.g.
//! `imu.gyro.arw_deg_sqrt_h` in a scenario) and says what was expected.

use strapsim_config::{ConfigError, Source, Value, start};

use crate::spec::{AccelSpec, Axes, GyroSpec, ImuSpec, Rows3, TemperatureKind, TemperatureSpec};
use crate::units::*;

/// T0 of the temperature polynomials (SPEC eq. 3.2, 3.3): ΔT = T − 25 °C.
pub const REFERENCE_TEMPERATURE_C: f64 = 25.0;

/// The sensor temperature over time.
#[derive(Debug, Clone, PartialEq)]
pub enum TemperatureProfile {
    /// Always `c` °C.
    Constant { c: f64 },
    /// `start_c` until `start_s`, linearly to `end_c` at `start_s + duration_s`, then `end_c`.
    Ramp { start_s: f64, duration_s: f64, start_c: f64, end_c: f64 },
    /// Piecewise linear through `(time_s, temp_c)` points (time strictly increasing), held
    /// before the first and after the last.
    Table { points: Vec<(f64, f64)> },
    /// The `temperature_c` of each input sample.
    Input,
}

impl Default for TemperatureProfile {
    fn default() -> Self {
        TemperatureProfile::Constant { c: REFERENCE_TEMPERATURE_C }
    }
}

impl TemperatureProfile {
    /// The temperature at `t_s`; `input_c` is the input sample's own temperature (used by
    /// [`TemperatureProfile::Input`]).
    #[inline]
    pub fn at(&self, t_s: f64, input_c: f64) -> f64 {
        match self {
            TemperatureProfile::Constant { c } => *c,
            TemperatureProfile::Ramp { start_s, duration_s, start_c, end_c } => {
                let u = ((t_s - start_s) / duration_s).clamp(0.0, 1.0);
                start_c + (end_c - start_c) * u
            }
            TemperatureProfile::Table { points } => {
                let i = points.partition_point(|p| p.0 <= t_s);
                if i == 0 {
                    points[0].1
                } else if i == points.len() {
                    points[i - 1].1
                } else {
                    let (t0, c0) = points[i - 1];
                    let (t1, c1) = points[i];
                    c0 + (c1 - c0) * ((t_s - t0) / (t1 - t0))
                }
            }
            TemperatureProfile::Input => input_c,
        }
    }
}

/// Quantization of the cumulative increment (SPEC §4): per axis, 0 = off.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Quantization {
    #[default]
    Off,
    /// LSB of the angle (rad) or velocity (m/s) increment.
    Increment([f64; 3]),
    /// LSB of the rate (rad/s) or specific force (m/s²) sample: the increment LSB is this · Δt.
    Rate([f64; 3]),
}

/// One sinusoidal term `A_i·sin(2πf·t + φ_i)` (its interval average is what is added).
#[derive(Debug, Clone, PartialEq)]
pub struct Vibration {
    pub frequency_hz: f64,
    /// Per axis, rad/s (gyro) or m/s² (accelerometer).
    pub amplitude: [f64; 3],
    pub phase_rad: [f64; 3],
}

/// The error terms both triads share (SPEC §4), SI: rad/s for the gyro, m/s² for the
/// accelerometer (call that unit `U`).
#[derive(Debug, Clone, PartialEq)]
pub struct TriadConfig {
    /// Scale-factor errors s (the total factor is 1 + s).
    pub scale_factor: [f64; 3],
    /// Off-diagonal misalignment / cross-coupling M, rad; the diagonal is zero.
    pub misalignment: [[f64; 3]; 3],
    /// Fixed bias, U.
    pub bias: [f64; 3],
    /// σ of the run-to-run bias (random constant drawn once from the seed), U.
    pub bias_run_to_run: [f64; 3],
    /// Per axis `[c1, c2, c3]`: bias `c1 ΔT + c2 ΔT² + c3 ΔT³`, U/°C^n (SPEC eq. 3.2).
    pub bias_temp_poly: [[f64; 3]; 3],
    /// Per axis `[d1, d2, d3]`: scale-factor change `d1 ΔT + d2 ΔT² + d3 ΔT³`, 1/°C^n (eq. 3.3).
    pub scale_factor_temp_poly: [[f64; 3]; 3],
    /// White noise density N: U·√s (rad/√s, (m/s²)/√Hz).
    pub white_noise: [f64; 3],
    /// σ_B of the first-order Gauss–Markov bias, U.
    pub bias_instability: [f64; 3],
    /// τ of the Gauss–Markov bias, s (used where `bias_instability` > 0).
    pub bias_instability_tau_s: [f64; 3],
    /// Rate random walk K, U/√s.
    pub rate_random_walk: [f64; 3],
    /// Rate ramp R, U/s.
    pub rate_ramp: [f64; 3],
    pub quantization: Quantization,
    /// Measurement range ±range, U; infinite = none.
    pub range: [f64; 3],
    pub vibration: Vec<Vibration>,
}

impl Default for TriadConfig {
    fn default() -> Self {
        TriadConfig {
            scale_factor: [0.0; 3],
            misalignment: [[0.0; 3]; 3],
            bias: [0.0; 3],
            bias_run_to_run: [0.0; 3],
            bias_temp_poly: [[0.0; 3]; 3],
            scale_factor_temp_poly: [[0.0; 3]; 3],
            white_noise: [0.0; 3],
            bias_instability: [0.0; 3],
            bias_instability_tau_s: [0.0; 3],
            rate_random_walk: [0.0; 3],
            rate_ramp: [0.0; 3],
            quantization: Quantization::Off,
            range: [f64::INFINITY; 3],
            vibration: Vec::new(),
        }
    }
}

/// The gyro triad (SPEC eq. 3.4).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GyroConfig {
    pub triad: TriadConfig,
    /// g-sensitive drift G_g, (rad/s)/(m/s²), rows = gyros.
    pub g_sensitivity: [[f64; 3]; 3],
    /// g²-sensitive drift per axis, (rad/s)/(m/s²)²: `[G2x fx fz, G2y fy fz, G2z fz fy]`.
    pub g2_sensitivity: [f64; 3],
}

/// The accelerometer triad (SPEC eq. 3.6).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AccelConfig {
    pub triad: TriadConfig,
    /// Row i: position of accelerometer i relative to the IMU reference point, body axes, m.
    pub lever_arm_m: [[f64; 3]; 3],
}

/// The whole IMU error configuration, SI. `ImuConfig::default()` is an ideal IMU at 25 °C.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ImuConfig {
    pub temperature: TemperatureProfile,
    pub gyro: GyroConfig,
    pub accel: AccelConfig,
}

impl ImuConfig {
    /// Validates `spec`, parsed from `src`. `table` is the key path of the spec in its file
    /// (`"imu"` for a scenario's `[imu]`, `""` for a file of its own); errors name keys under it.
    pub fn from_spec(src: &Source<'_>, spec: &ImuSpec, table: &str) -> Result<ImuConfig, ConfigError> {
        let prefix = if table.is_empty() { String::new() } else { format!("{table}.") };
        let user = partial_from_spec(src, spec, &prefix)?;
        let base = match &spec.preset {
            None => ImuPartial::default(),
            Some(name) => crate::presets::partial(name.get_ref()).ok_or_else(|| {
                src.error(name, format!("{prefix}preset"), crate::presets::unknown(name.get_ref()))
            })?,
        };
        base.overlay(user).finish()
    }

    /// Parses and validates an IMU file of its own (`file` names it in errors).
    pub fn parse(file: &str, text: &str) -> Result<ImuConfig, ConfigError> {
        let src = Source::new(file, text);
        let spec: ImuSpec = src.parse()?;
        Self::from_spec(&src, &spec, "")
    }

    /// A preset by name (see [`crate::presets`]).
    pub fn preset(name: &str) -> Option<ImuConfig> {
        crate::presets::partial(name).map(|p| p.finish().expect("presets are valid (tested)"))
    }
}

/// Where a value came from, for errors found after presets and overrides are merged.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Loc {
    file: String,
    line: usize,
    column: usize,
    key: String,
}

impl Loc {
    fn error(&self, message: impl Into<String>) -> ConfigError {
        ConfigError {
            file: self.file.clone(),
            line: self.line,
            column: self.column,
            key: self.key.clone(),
            message: message.into(),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Given<T> {
    value: T,
    at: Loc,
}

macro_rules! partial_struct {
    ($name:ident { $($field:ident : $ty:ty),* $(,)? }) => {
        #[derive(Debug, Clone, Default, PartialEq)]
        pub(crate) struct $name { $($field: Option<Given<$ty>>),* }
        impl $name {
            /// `top`'s quantities replace `self`'s.
            fn overlay(self, top: Self) -> Self {
                Self { $($field: top.$field.or(self.$field)),* }
            }
        }
    };
}

partial_struct!(TriadPartial {
    scale_factor: [f64; 3],
    misalignment: [[f64; 3]; 3],
    bias: [f64; 3],
    bias_run_to_run: [f64; 3],
    bias_temp_poly: [[f64; 3]; 3],
    scale_factor_temp_poly: [[f64; 3]; 3],
    white_noise: [f64; 3],
    bias_instability: [f64; 3],
    bias_instability_tau_s: [f64; 3],
    rate_random_walk: [f64; 3],
    rate_ramp: [f64; 3],
    quantization: Quantization,
    range: [f64; 3],
    vibration: Vec<Vibration>,
});

partial_struct!(GyroExtra { g_sensitivity: [[f64; 3]; 3], g2_sensitivity: [f64; 3] });
partial_struct!(AccelExtra { lever_arm_m: [[f64; 3]; 3] });
partial_struct!(TemperaturePartial { profile: TemperatureProfile });

/// An IMU configuration with only the quantities one source gave.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct ImuPartial {
    temperature: TemperaturePartial,
    gyro: TriadPartial,
    gyro_extra: GyroExtra,
    accel: TriadPartial,
    accel_extra: AccelExtra,
}

impl ImuPartial {
    fn overlay(self, top: Self) -> Self {
        ImuPartial {
            temperature: self.temperature.overlay(top.temperature),
            gyro: self.gyro.overlay(top.gyro),
            gyro_extra: self.gyro_extra.overlay(top.gyro_extra),
            accel: self.accel.overlay(top.accel),
            accel_extra: self.accel_extra.overlay(top.accel_extra),
        }
    }

    pub(crate) fn finish(self) -> Result<ImuConfig, ConfigError> {
        fn v<T>(g: Option<Given<T>>, d: T) -> T {
            g.map_or(d, |g| g.value)
        }
        Ok(ImuConfig {
            temperature: v(self.temperature.profile, TemperatureProfile::default()),
            gyro: GyroConfig {
                triad: finish_triad(self.gyro)?,
                g_sensitivity: v(self.gyro_extra.g_sensitivity, [[0.0; 3]; 3]),
                g2_sensitivity: v(self.gyro_extra.g2_sensitivity, [0.0; 3]),
            },
            accel: AccelConfig {
                triad: finish_triad(self.accel)?,
                lever_arm_m: v(self.accel_extra.lever_arm_m, [[0.0; 3]; 3]),
            },
        })
    }
}

fn finish_triad(p: TriadPartial) -> Result<TriadConfig, ConfigError> {
    let d = TriadConfig::default();
    let tau = p.bias_instability_tau_s.as_ref().map(|g| g.value);
    if let Some(sigma) = &p.bias_instability {
        for i in 0..3 {
            if sigma.value[i] > 0.0 && tau.is_none_or(|t| t[i].is_nan() || t[i] <= 0.0) {
                return Err(sigma.at.error(format!(
                    "a Gauss–Markov bias instability needs its correlation time: give `bias_instability_tau_s` (> 0) \
                     beside it{}",
                    if tau.is_some() { format!(", for axis {}", ["x", "y", "z"][i]) } else { String::new() }
                )));
            }
        }
    }
    macro_rules! take {
        ($f:ident) => {
            p.$f.map_or(d.$f.clone(), |g| g.value)
        };
    }
    Ok(TriadConfig {
        scale_factor: take!(scale_factor),
        misalignment: take!(misalignment),
        bias: take!(bias),
        bias_run_to_run: take!(bias_run_to_run),
        bias_temp_poly: take!(bias_temp_poly),
        scale_factor_temp_poly: take!(scale_factor_temp_poly),
        white_noise: take!(white_noise),
        bias_instability: take!(bias_instability),
        bias_instability_tau_s: take!(bias_instability_tau_s),
        rate_random_walk: take!(rate_random_walk),
        rate_ramp: take!(rate_ramp),
        quantization: take!(quantization),
        range: take!(range),
        vibration: take!(vibration),
    })
}

/// Validation context: the source and the key prefix (`"imu.gyro."`).
struct Ctx<'a> {
    src: &'a Source<'a>,
    prefix: String,
}

#[derive(Clone, Copy)]
enum Check {
    Finite,
    NonNegative,
    Positive,
}

impl Check {
    fn ok(self, x: f64) -> bool {
        x.is_finite()
            && match self {
                Check::Finite => true,
                Check::NonNegative => x >= 0.0,
                Check::Positive => x > 0.0,
            }
    }
    fn expected(self) -> &'static str {
        match self {
            Check::Finite => "finite numbers",
            Check::NonNegative => "finite numbers ≥ 0",
            Check::Positive => "finite numbers > 0",
        }
    }
}

/// How a spelling's number becomes SI.
#[derive(Clone, Copy)]
enum Conv {
    Times(f64),
    /// A total factor 1 + s: s = value − 1.
    MinusOne,
}

impl Conv {
    fn apply(self, x: f64) -> f64 {
        match self {
            Conv::Times(f) => x * f,
            Conv::MinusOne => x - 1.0,
        }
    }
}

type Opt<'s, T> = (&'static str, &'s Option<Value<T>>, Conv);
/// The spelling that was given: key, value, conversion.
type Picked<'s, T> = (&'static str, &'s Value<T>, Conv);

impl<'a> Ctx<'a> {
    fn key(&self, k: &str) -> String {
        format!("{}{k}", self.prefix)
    }

    fn loc<T>(&self, v: &Value<T>, k: &str) -> Loc {
        let (line, column) = self.src.line_col(v.span().start);
        Loc { file: self.src.file.to_owned(), line, column, key: self.key(k) }
    }

    fn err<T>(&self, v: &Value<T>, k: &str, message: impl Into<String>) -> ConfigError {
        self.src.error(v, self.key(k), message)
    }

    /// The one spelling of a quantity that was given, if any.
    fn one_of<'s, T>(&self, what: &str, opts: &[Opt<'s, T>]) -> Result<Option<Picked<'s, T>>, ConfigError> {
        let mut found: Option<Picked<'s, T>> = None;
        for (k, v, c) in opts {
            if let Some(v) = v {
                if let Some((k0, _, _)) = found {
                    return Err(self.err(
                        v,
                        k,
                        format!("`{k0}` and `{k}` are two spellings of the {what}: give only one"),
                    ));
                }
                found = Some((k, v, *c));
            }
        }
        Ok(found)
    }

    fn check_all<T>(&self, v: &Value<T>, k: &str, xs: &[f64], check: Check) -> Result<(), ConfigError> {
        if xs.iter().all(|&x| check.ok(x)) {
            Ok(())
        } else {
            Err(self.err(v, k, format!("expected {}, found {xs:?}", check.expected())))
        }
    }

    /// A per-axis quantity.
    fn axes(
        &self,
        what: &str,
        opts: &[Opt<'_, Axes>],
        check: Check,
    ) -> Result<Option<Given<[f64; 3]>>, ConfigError> {
        let Some((k, v, conv)) = self.one_of(what, opts)? else { return Ok(None) };
        let raw = v.get_ref().0;
        // The chapter-style total factor is checked as given; everything else after conversion
        // (a conversion never changes sign or finiteness).
        self.check_all(v, k, &raw, check)?;
        Ok(Some(Given { value: raw.map(|x| conv.apply(x)), at: self.loc(v, k) }))
    }

    /// A 3×3 quantity; `one` says what three numbers mean.
    fn rows(
        &self,
        what: &str,
        opts: &[Opt<'_, Rows3>],
        one: OneRow,
    ) -> Result<Option<Given<[[f64; 3]; 3]>>, ConfigError> {
        let Some((k, v, conv)) = self.one_of(what, opts)? else { return Ok(None) };
        self.check_all(v, k, &v.get_ref().values(), Check::Finite)?;
        let m = match (*v.get_ref(), one) {
            (Rows3::Rows(m), _) => m,
            (Rows3::One(a), OneRow::Diagonal) => [[a[0], 0.0, 0.0], [0.0, a[1], 0.0], [0.0, 0.0, a[2]]],
            (Rows3::One(a), OneRow::Repeat) => [a; 3],
            (Rows3::One(_), OneRow::Reject) => {
                return Err(self.err(
                    v,
                    k,
                    "expected a 3×3 matrix [[0, m_xy, m_xz], [m_yx, 0, m_yz], [m_zx, m_zy, 0]]",
                ));
            }
        };
        Ok(Some(Given { value: m.map(|r| r.map(|x| conv.apply(x))), at: self.loc(v, k) }))
    }

    fn misalignment(&self, opts: &[Opt<'_, Rows3>]) -> Result<Option<Given<[[f64; 3]; 3]>>, ConfigError> {
        let m = self.rows("misalignment", opts, OneRow::Reject)?;
        if let Some(g) = &m {
            let d = [g.value[0][0], g.value[1][1], g.value[2][2]];
            if d != [0.0; 3] {
                return Err(g.at.error(format!(
                    "the diagonal of a misalignment matrix must be 0 (scale-factor errors have their own keys), found {d:?}"
                )));
            }
        }
        Ok(m)
    }

    fn quantization(
        &self,
        lsb: &[Opt<'_, Axes>],
        allan_q: &[Opt<'_, Axes>],
        resolution: &[Opt<'_, Axes>],
    ) -> Result<Option<Given<Quantization>>, ConfigError> {
        let all: Vec<Opt<'_, Axes>> = lsb.iter().chain(allan_q).chain(resolution).copied().collect();
        let Some((k, _, _)) = self.one_of("quantization", &all)? else { return Ok(None) };
        let pick = |set: &[Opt<'_, Axes>]| set.iter().any(|o| o.0 == k);
        let g = self.axes("quantization", &all, Check::NonNegative)?.expect("one spelling was given");
        let value = if pick(resolution) {
            Quantization::Rate(g.value)
        } else if pick(allan_q) {
            Quantization::Increment(g.value.map(|q| q * SQRT_12))
        } else {
            Quantization::Increment(g.value)
        };
        Ok(Some(Given { value: if g.value == [0.0; 3] { Quantization::Off } else { value }, at: g.at }))
    }

    fn vibration<S>(
        &self,
        list: &Option<Value<Vec<Value<S>>>>,
        amplitude: impl Fn(&S) -> Vec<Opt<'_, Axes>>,
        freq: impl Fn(&S) -> &Value<f64>,
        phase: impl Fn(&S) -> &Option<Value<Axes>>,
    ) -> Result<Option<Given<Vec<Vibration>>>, ConfigError> {
        let Some(list) = list else { return Ok(None) };
        let mut out = Vec::new();
        for (n, item) in list.get_ref().iter().enumerate() {
            let sub = Ctx { src: self.src, prefix: format!("{}vibration[{}].", self.prefix, n + 1) };
            let s = item.get_ref();
            let f = self.src.positive(freq(s), &sub.key("frequency_hz"))?;
            let a = sub.axes("vibration amplitude", &amplitude(s), Check::Finite)?.ok_or_else(|| {
                let keys: Vec<_> = amplitude(s).iter().map(|o| o.0).collect();
                self.src.error(
                    item,
                    sub.key("amplitude"),
                    format!("a vibration term needs one of {}", keys.join(", ")),
                )
            })?;
            let ph = sub.axes("phase", &[("phase_deg", phase(s), Conv::Times(DEG))], Check::Finite)?;
            out.push(Vibration {
                frequency_hz: f,
                amplitude: a.value,
                phase_rad: ph.map_or([0.0; 3], |g| g.value),
            });
        }
        Ok(Some(Given { value: out, at: self.loc(list, "vibration") }))
    }
}

#[derive(Clone, Copy)]
enum OneRow {
    /// Three numbers are the diagonal.
    Diagonal,
    /// Three numbers apply to every row.
    Repeat,
    /// Only the 3×3 form is allowed.
    Reject,
}

fn t(f: f64) -> Conv {
    Conv::Times(f)
}

pub(crate) fn partial_from_spec(
    src: &Source<'_>,
    spec: &ImuSpec,
    prefix: &str,
) -> Result<ImuPartial, ConfigError> {
    let mut p = ImuPartial::default();
    if let Some(ts) = &spec.temperature {
        p.temperature.profile = Some(temperature(src, ts, &format!("{prefix}temperature."))?);
    }
    if let Some(g) = &spec.gyro {
        let ctx = Ctx { src, prefix: format!("{prefix}gyro.") };
        (p.gyro, p.gyro_extra) = gyro(&ctx, g)?;
    }
    if let Some(a) = &spec.accel {
        let ctx = Ctx { src, prefix: format!("{prefix}accel.") };
        (p.accel, p.accel_extra) = accel(&ctx, a)?;
    }
    Ok(p)
}

fn gyro(c: &Ctx<'_>, s: &GyroSpec) -> Result<(TriadPartial, GyroExtra), ConfigError> {
    use Check::*;
    let triad = TriadPartial {
        scale_factor: c.axes(
            "scale-factor error",
            &[
                ("scale_factor_ppm", &s.scale_factor_ppm, t(PPM)),
                ("scale_factor_pct", &s.scale_factor_pct, t(PCT)),
                ("scale_factor", &s.scale_factor, Conv::MinusOne),
            ],
            Finite,
        )?,
        misalignment: c.misalignment(&[
            ("misalignment_mrad", &s.misalignment_mrad, t(MRAD)),
            ("misalignment_deg", &s.misalignment_deg, t(DEG)),
            ("misalignment_rad", &s.misalignment_rad, t(1.0)),
            ("cross_axis_pct", &s.cross_axis_pct, t(PCT)),
        ])?,
        bias: c.axes(
            "bias",
            &[
                ("bias_deg_h", &s.bias_deg_h, t(DEG_H)),
                ("bias_deg_s", &s.bias_deg_s, t(DEG_S)),
                ("bias_rad_s", &s.bias_rad_s, t(1.0)),
            ],
            Finite,
        )?,
        bias_run_to_run: c.axes(
            "run-to-run bias σ",
            &[
                ("bias_run_to_run_deg_h", &s.bias_run_to_run_deg_h, t(DEG_H)),
                ("bias_run_to_run_deg_s", &s.bias_run_to_run_deg_s, t(DEG_S)),
                ("bias_run_to_run_rad_s", &s.bias_run_to_run_rad_s, t(1.0)),
            ],
            NonNegative,
        )?,
        bias_temp_poly: c.rows(
            "bias temperature polynomial",
            &[
                ("bias_temp_poly_deg_s", &s.bias_temp_poly_deg_s, t(DEG_S)),
                ("bias_temp_poly_deg_h", &s.bias_temp_poly_deg_h, t(DEG_H)),
                ("bias_temp_poly_rad_s", &s.bias_temp_poly_rad_s, t(1.0)),
            ],
            OneRow::Repeat,
        )?,
        scale_factor_temp_poly: c.rows(
            "scale-factor temperature polynomial",
            &[
                ("scale_factor_temp_poly", &s.scale_factor_temp_poly, t(1.0)),
                ("scale_factor_temp_poly_ppm", &s.scale_factor_temp_poly_ppm, t(PPM)),
            ],
            OneRow::Repeat,
        )?,
        white_noise: c.axes(
            "white rate noise (angle random walk)",
            &[
                ("arw_deg_sqrt_h", &s.arw_deg_sqrt_h, t(DEG_SQRT_H)),
                ("noise_density_deg_s_sqrt_hz", &s.noise_density_deg_s_sqrt_hz, t(DEG_S_SQRT_HZ)),
                ("noise_density_deg_h_sqrt_hz", &s.noise_density_deg_h_sqrt_hz, t(DEG_H_SQRT_HZ)),
                ("noise_density_rad_s_sqrt_hz", &s.noise_density_rad_s_sqrt_hz, t(1.0)),
            ],
            NonNegative,
        )?,
        bias_instability: c.axes(
            "bias instability σ",
            &[
                ("bias_instability_deg_h", &s.bias_instability_deg_h, t(DEG_H)),
                ("bias_instability_deg_s", &s.bias_instability_deg_s, t(DEG_S)),
                ("bias_instability_rad_s", &s.bias_instability_rad_s, t(1.0)),
            ],
            NonNegative,
        )?,
        bias_instability_tau_s: c.axes(
            "bias instability correlation time",
            &[("bias_instability_tau_s", &s.bias_instability_tau_s, t(1.0))],
            Positive,
        )?,
        rate_random_walk: c.axes(
            "rate random walk",
            &[
                ("rrw_deg_h_sqrt_h", &s.rrw_deg_h_sqrt_h, t(DEG_H_SQRT_H)),
                ("random_walk_rad_s2_sqrt_hz", &s.random_walk_rad_s2_sqrt_hz, t(1.0)),
            ],
            NonNegative,
        )?,
        rate_ramp: c.axes(
            "rate ramp",
            &[
                ("rate_ramp_deg_h2", &s.rate_ramp_deg_h2, t(DEG_H2)),
                ("rate_ramp_rad_s2", &s.rate_ramp_rad_s2, t(1.0)),
            ],
            Finite,
        )?,
        quantization: c.quantization(
            &[
                ("quantization_lsb_rad", &s.quantization_lsb_rad, t(1.0)),
                ("quantization_lsb_urad", &s.quantization_lsb_urad, t(URAD)),
                ("quantization_lsb_arcsec", &s.quantization_lsb_arcsec, t(ARCSEC)),
            ],
            &[
                ("quantization_q_arcsec", &s.quantization_q_arcsec, t(ARCSEC)),
                ("quantization_q_rad", &s.quantization_q_rad, t(1.0)),
            ],
            &[
                ("resolution_deg_s", &s.resolution_deg_s, t(DEG_S)),
                ("resolution_rad_s", &s.resolution_rad_s, t(1.0)),
            ],
        )?,
        range: c.axes(
            "measurement range",
            &[("range_deg_s", &s.range_deg_s, t(DEG_S)), ("range_rad_s", &s.range_rad_s, t(1.0))],
            Positive,
        )?,
        vibration: c.vibration(
            &s.vibration,
            |v| {
                vec![
                    ("amplitude_deg_s", &v.amplitude_deg_s, t(DEG_S)),
                    ("amplitude_rad_s", &v.amplitude_rad_s, t(1.0)),
                ]
            },
            |v| &v.frequency_hz,
            |v| &v.phase_deg,
        )?,
    };
    let extra = GyroExtra {
        g_sensitivity: c.rows(
            "g-sensitivity",
            &[
                ("g_sensitivity_deg_h_g", &s.g_sensitivity_deg_h_g, t(DEG_H_G)),
                ("g_sensitivity_deg_s_g", &s.g_sensitivity_deg_s_g, t(DEG_S_G)),
                ("g_sensitivity_rad_s_m_s2", &s.g_sensitivity_rad_s_m_s2, t(1.0)),
            ],
            OneRow::Diagonal,
        )?,
        g2_sensitivity: c.axes(
            "g²-sensitivity",
            &[
                ("g2_sensitivity_deg_h_g2", &s.g2_sensitivity_deg_h_g2, t(DEG_H_G2)),
                ("g2_sensitivity_deg_s_g2", &s.g2_sensitivity_deg_s_g2, t(DEG_S_G2)),
            ],
            Finite,
        )?,
    };
    Ok((triad, extra))
}

fn accel(c: &Ctx<'_>, s: &AccelSpec) -> Result<(TriadPartial, AccelExtra), ConfigError> {
    use Check::*;
    let triad = TriadPartial {
        scale_factor: c.axes(
            "scale-factor error",
            &[
                ("scale_factor_ppm", &s.scale_factor_ppm, t(PPM)),
                ("scale_factor_pct", &s.scale_factor_pct, t(PCT)),
                ("scale_factor", &s.scale_factor, Conv::MinusOne),
            ],
            Finite,
        )?,
        misalignment: c.misalignment(&[
            ("misalignment_mrad", &s.misalignment_mrad, t(MRAD)),
            ("misalignment_deg", &s.misalignment_deg, t(DEG)),
            ("misalignment_rad", &s.misalignment_rad, t(1.0)),
            ("cross_axis_pct", &s.cross_axis_pct, t(PCT)),
        ])?,
        bias: c.axes(
            "bias",
            &[
                ("bias_mg", &s.bias_mg, t(MG)),
                ("bias_ug", &s.bias_ug, t(UG)),
                ("bias_m_s2", &s.bias_m_s2, t(1.0)),
            ],
            Finite,
        )?,
        bias_run_to_run: c.axes(
            "run-to-run bias σ",
            &[
                ("bias_run_to_run_mg", &s.bias_run_to_run_mg, t(MG)),
                ("bias_run_to_run_ug", &s.bias_run_to_run_ug, t(UG)),
                ("bias_run_to_run_m_s2", &s.bias_run_to_run_m_s2, t(1.0)),
            ],
            NonNegative,
        )?,
        bias_temp_poly: c.rows(
            "bias temperature polynomial",
            &[
                ("bias_temp_poly_mg", &s.bias_temp_poly_mg, t(MG)),
                ("bias_temp_poly_m_s2", &s.bias_temp_poly_m_s2, t(1.0)),
            ],
            OneRow::Repeat,
        )?,
        scale_factor_temp_poly: c.rows(
            "scale-factor temperature polynomial",
            &[
                ("scale_factor_temp_poly", &s.scale_factor_temp_poly, t(1.0)),
                ("scale_factor_temp_poly_ppm", &s.scale_factor_temp_poly_ppm, t(PPM)),
            ],
            OneRow::Repeat,
        )?,
        white_noise: c.axes(
            "white specific-force noise (velocity random walk)",
            &[
                ("vrw_m_s_sqrt_h", &s.vrw_m_s_sqrt_h, t(M_S_SQRT_H)),
                ("noise_density_ug_sqrt_hz", &s.noise_density_ug_sqrt_hz, t(UG_SQRT_HZ)),
                ("noise_density_m_s2_sqrt_hz", &s.noise_density_m_s2_sqrt_hz, t(1.0)),
            ],
            NonNegative,
        )?,
        bias_instability: c.axes(
            "bias instability σ",
            &[
                ("bias_instability_ug", &s.bias_instability_ug, t(UG)),
                ("bias_instability_mg", &s.bias_instability_mg, t(MG)),
                ("bias_instability_m_s2", &s.bias_instability_m_s2, t(1.0)),
            ],
            NonNegative,
        )?,
        bias_instability_tau_s: c.axes(
            "bias instability correlation time",
            &[("bias_instability_tau_s", &s.bias_instability_tau_s, t(1.0))],
            Positive,
        )?,
        rate_random_walk: c.axes(
            "rate random walk",
            &[
                ("rrw_m_s_h_sqrt_h", &s.rrw_m_s_h_sqrt_h, t(M_S_H_SQRT_H)),
                ("random_walk_m_s3_sqrt_hz", &s.random_walk_m_s3_sqrt_hz, t(1.0)),
            ],
            NonNegative,
        )?,
        rate_ramp: c.axes(
            "rate ramp",
            &[
                ("rate_ramp_m_s_h2", &s.rate_ramp_m_s_h2, t(M_S_H2)),
                ("rate_ramp_m_s3", &s.rate_ramp_m_s3, t(1.0)),
            ],
            Finite,
        )?,
        quantization: c.quantization(
            &[
                ("quantization_lsb_m_s", &s.quantization_lsb_m_s, t(1.0)),
                ("quantization_lsb_mm_s", &s.quantization_lsb_mm_s, t(MM_S)),
            ],
            &[("quantization_q_m_s", &s.quantization_q_m_s, t(1.0))],
            &[("resolution_mg", &s.resolution_mg, t(MG)), ("resolution_m_s2", &s.resolution_m_s2, t(1.0))],
        )?,
        range: c.axes(
            "measurement range",
            &[("range_g", &s.range_g, t(G0)), ("range_m_s2", &s.range_m_s2, t(1.0))],
            Positive,
        )?,
        vibration: c.vibration(
            &s.vibration,
            |v| {
                vec![
                    ("amplitude_m_s2", &v.amplitude_m_s2, t(1.0)),
                    ("amplitude_g", &v.amplitude_g, t(G0)),
                    ("amplitude_mg", &v.amplitude_mg, t(MG)),
                ]
            },
            |v| &v.frequency_hz,
            |v| &v.phase_deg,
        )?,
    };
    let extra = AccelExtra {
        lever_arm_m: c.rows("lever arm", &[("lever_arm_m", &s.lever_arm_m, t(1.0))], OneRow::Repeat)?,
    };
    Ok((triad, extra))
}

fn temperature(
    src: &Source<'_>,
    s: &TemperatureSpec,
    prefix: &str,
) -> Result<Given<TemperatureProfile>, ConfigError> {
    let kind = *s.kind.get_ref();
    let key = |k: &str| format!("{prefix}{k}");
    let given: [(&str, Option<usize>); 6] = [
        ("value_c", start(&s.value_c)),
        ("start_c", start(&s.start_c)),
        ("end_c", start(&s.end_c)),
        ("start_s", start(&s.start_s)),
        ("duration_s", start(&s.duration_s)),
        ("points", start(&s.points)),
    ];
    let allowed: &[&str] = match kind {
        TemperatureKind::Constant => &["value_c"],
        TemperatureKind::Ramp => &["start_c", "end_c", "start_s", "duration_s"],
        TemperatureKind::Table => &["points"],
        TemperatureKind::Input => &[],
    };
    src.only_keys(&given, allowed, key, &format!("a `{}` temperature profile", kind.as_str()))?;
    let need = |v: &Option<Value<f64>>, name: &str| -> Result<f64, ConfigError> {
        let v = v.as_ref().ok_or_else(|| {
            src.error(&s.kind, key(name), format!("a `{}` temperature profile needs `{name}`", kind.as_str()))
        })?;
        src.finite(v, &key(name))
    };
    let profile = match kind {
        TemperatureKind::Constant => TemperatureProfile::Constant { c: need(&s.value_c, "value_c")? },
        TemperatureKind::Ramp => {
            let duration_s = need(&s.duration_s, "duration_s")?;
            if duration_s <= 0.0 {
                let v = s.duration_s.as_ref().expect("checked above");
                return Err(src.error(
                    v,
                    key("duration_s"),
                    format!("expected a finite number > 0, found {duration_s}"),
                ));
            }
            TemperatureProfile::Ramp {
                start_s: s.start_s.as_ref().map_or(Ok(0.0), |v| src.finite(v, &key("start_s")))?,
                duration_s,
                start_c: need(&s.start_c, "start_c")?,
                end_c: need(&s.end_c, "end_c")?,
            }
        }
        TemperatureKind::Table => {
            let pts = s.points.as_ref().ok_or_else(|| {
                src.error(
                    &s.kind,
                    key("points"),
                    "a `table` temperature profile needs `points = [[time_s, temp_c], ...]`",
                )
            })?;
            if pts.get_ref().is_empty() {
                return Err(src.error(pts, key("points"), "expected at least one [time_s, temp_c] point"));
            }
            let mut out: Vec<(f64, f64)> = Vec::with_capacity(pts.get_ref().len());
            for (i, p) in pts.get_ref().iter().enumerate() {
                let [ts, c] = *p.get_ref();
                let k = key(&format!("points[{}]", i + 1));
                if !(ts.is_finite() && c.is_finite()) {
                    return Err(src.error(
                        p,
                        k,
                        format!("expected finite [time_s, temp_c], found [{ts}, {c}]"),
                    ));
                }
                if let Some(&(prev, _)) = out.last()
                    && ts <= prev
                {
                    return Err(src.error(
                        p,
                        k,
                        format!("time must increase strictly from point to point: {ts} s follows {prev} s"),
                    ));
                }
                out.push((ts, c));
            }
            TemperatureProfile::Table { points: out }
        }
        TemperatureKind::Input => TemperatureProfile::Input,
    };
    let (line, column) = src.line_col(s.kind.span().start);
    Ok(Given { value: profile, at: Loc { file: src.file.to_owned(), line, column, key: key("kind") } })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> ConfigError {
        ImuConfig::parse("imu.toml", text).unwrap_err()
    }

    #[test]
    fn an_empty_file_is_an_ideal_imu_at_25_c() {
        let c = ImuConfig::parse("imu.toml", "").unwrap();
        assert_eq!(c, ImuConfig::default());
        assert_eq!(c.temperature.at(100.0, 0.0), 25.0);
    }

    #[test]
    fn datasheet_units_are_converted_to_si() {
        let c = ImuConfig::parse(
            "imu.toml",
            "[gyro]\narw_deg_sqrt_h = 0.15\nbias_instability_deg_h = [1, 2, 3]\nbias_instability_tau_s = 100\n\
             scale_factor = [1.0294, 1.0137, 0.9838]\nrange_deg_s = 2000\nquantization_q_arcsec = 1\n\
             [accel]\nnoise_density_ug_sqrt_hz = 400\nbias_mg = 1.0\nrrw_m_s_h_sqrt_h = 4.5\nrange_g = 8\n",
        )
        .unwrap();
        let g = &c.gyro.triad;
        assert_eq!(g.white_noise, [0.15 * DEG_SQRT_H; 3]);
        assert_eq!(g.bias_instability, [DEG_H, 2.0 * DEG_H, 3.0 * DEG_H]);
        assert_eq!(g.bias_instability_tau_s, [100.0; 3]);
        assert_eq!(g.scale_factor, [1.0294 - 1.0, 1.0137 - 1.0, 0.9838 - 1.0]);
        assert_eq!(g.range, [2000.0 * DEG; 3]);
        assert_eq!(g.quantization, Quantization::Increment([ARCSEC * SQRT_12; 3]));
        let a = &c.accel.triad;
        assert_eq!(a.white_noise, [400.0 * UG; 3]);
        assert_eq!(a.bias, [MG; 3]);
        assert_eq!(a.rate_random_walk, [4.5 * M_S_H_SQRT_H; 3]);
        assert_eq!(a.range, [8.0 * G0; 3]);
    }

    #[test]
    fn unknown_keys_are_rejected_with_file_line_and_column() {
        let e = err("[gyro]\narw_deg_sqrt_h = 0.1\nangle_random_walk = 0.2\n");
        assert_eq!((e.file.as_str(), e.line, e.column), ("imu.toml", 3, 1), "{e}");
        assert_eq!(e.key, "gyro.angle_random_walk");
        assert!(e.message.contains("unknown field `angle_random_walk`"), "{e}");
    }

    #[test]
    fn negative_sigma_is_rejected_naming_the_key() {
        let e = err("[accel]\n\nvrw_m_s_sqrt_h = [0.1, -0.2, 0.1]\n");
        assert_eq!(e.key, "accel.vrw_m_s_sqrt_h");
        assert_eq!((e.line, e.column), (3, 18));
        assert!(e.message.contains("≥ 0"), "{e}");
    }

    #[test]
    fn nan_and_infinity_are_rejected() {
        for bad in ["nan", "inf", "-inf"] {
            let e = err(&format!("[gyro]\nbias_deg_h = {bad}\n"));
            assert_eq!(e.key, "gyro.bias_deg_h", "{e}");
            assert!(e.message.starts_with("expected finite numbers"), "{e}");
        }
    }

    #[test]
    fn tau_must_be_positive_and_present() {
        let e = err("[gyro]\nbias_instability_deg_h = 1\nbias_instability_tau_s = 0\n");
        assert_eq!(e.key, "gyro.bias_instability_tau_s");
        assert_eq!(e.line, 3);
        let e = err("[gyro]\nbias_instability_deg_h = 1\n");
        assert_eq!(e.key, "gyro.bias_instability_deg_h");
        assert!(e.message.contains("bias_instability_tau_s"), "{e}");
    }

    #[test]
    fn two_spellings_of_one_quantity_are_rejected() {
        let e = err("[gyro]\narw_deg_sqrt_h = 0.1\nnoise_density_rad_s_sqrt_hz = 1e-4\n");
        assert_eq!(e.key, "gyro.noise_density_rad_s_sqrt_hz");
        assert_eq!(e.line, 3);
        assert!(e.message.contains("`arw_deg_sqrt_h` and `noise_density_rad_s_sqrt_hz`"), "{e}");
        let e = err("[accel]\nquantization_lsb_m_s = 1e-4\nresolution_mg = 0.06\n");
        assert_eq!(e.key, "accel.resolution_mg", "{e}");
    }

    #[test]
    fn temperature_tables_must_increase_in_time() {
        let e = err("[temperature]\nkind = \"table\"\npoints = [[0, 20], [60, 30], [60, 35]]\n");
        assert_eq!(e.key, "temperature.points[3]", "{e}");
        assert_eq!((e.line, e.column), (3, 30));
        assert!(e.message.contains("time must increase"), "{e}");
        let c =
            ImuConfig::parse("t", "[temperature]\nkind = \"table\"\npoints = [[0, 20], [60, 30]]\n").unwrap();
        assert_eq!(c.temperature.at(-1.0, 0.0), 20.0);
        assert_eq!(c.temperature.at(30.0, 0.0), 25.0);
        assert_eq!(c.temperature.at(90.0, 0.0), 30.0);
    }

    #[test]
    fn temperature_keys_must_fit_the_kind() {
        let e = err("[temperature]\nkind = \"constant\"\nvalue_c = 20\nend_c = 30\n");
        assert_eq!(e.key, "temperature.end_c");
        let e = err("[temperature]\nkind = \"ramp\"\nstart_c = 20\nend_c = 30\n");
        assert!(e.message.contains("needs `duration_s`"), "{e}");
        let c = ImuConfig::parse(
            "t",
            "[temperature]\nkind = \"ramp\"\nstart_c = 20\nend_c = 30\nduration_s = 100\nstart_s = 10\n",
        )
        .unwrap();
        assert_eq!(c.temperature.at(0.0, 0.0), 20.0);
        assert_eq!(c.temperature.at(60.0, 0.0), 25.0);
        assert_eq!(c.temperature.at(1000.0, 0.0), 30.0);
        let c = ImuConfig::parse("t", "[temperature]\nkind = \"input\"\n").unwrap();
        assert_eq!(c.temperature.at(5.0, 31.5), 31.5);
    }

    #[test]
    fn misalignment_needs_a_matrix_with_zero_diagonal() {
        let e = err("[gyro]\nmisalignment_mrad = [1, 2, 3]\n");
        assert!(e.message.contains("3×3"), "{e}");
        let e = err("[gyro]\nmisalignment_mrad = [[1, 0, 0], [0, 0, 0], [0, 0, 0]]\n");
        assert!(e.message.contains("diagonal"), "{e}");
        let c =
            ImuConfig::parse("t", "[accel]\nmisalignment_deg = [[0, 1, 0], [0, 0, 0], [0, 0, 0]]\n").unwrap();
        assert_eq!(c.accel.triad.misalignment[0][1], DEG);
    }

    #[test]
    fn malformed_shapes_say_what_is_expected_and_name_the_key() {
        let e = err("[gyro]\narw_deg_sqrt_h = [1, 2]\n");
        assert_eq!((e.line, e.key.as_str()), (2, "gyro.arw_deg_sqrt_h"), "{e}");
        assert!(e.message.contains("expected a number (all axes) or [x, y, z]"), "{e}");
        let e = err("# c\n[accel] # the accelerometers\nlever_arm_m = 0.1\n");
        assert_eq!(
            e.to_string(),
            "imu.toml:3:15: accel.lever_arm_m: expected [a, b, c] or three rows [[a, b, c], [..], [..]]"
        );
        let e = err("[[gyro.vibration]]\nfrequency_hz = \"fast\"\n");
        assert_eq!(e.key, "gyro.vibration.frequency_hz", "{e}");
    }

    #[test]
    fn presets_are_overridden_one_quantity_at_a_time() {
        let base = ImuConfig::preset("adis16465").unwrap();
        // A different spelling of the preset's white noise replaces it; the rest stays.
        let c = ImuConfig::parse("t", "preset = \"adis16465\"\n[gyro]\nnoise_density_rad_s_sqrt_hz = 1e-4\n")
            .unwrap();
        assert_eq!(c.gyro.triad.white_noise, [1e-4; 3]);
        assert_eq!(c.gyro.triad.bias_instability, base.gyro.triad.bias_instability);
        assert_eq!(c.accel, base.accel);
        let e = err("preset = \"nope\"\n");
        assert_eq!(e.key, "preset");
        assert!(e.message.contains("unknown preset `nope`"), "{e}");
    }

    #[test]
    fn embedded_specs_prefix_their_keys() {
        #[derive(serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Scenario {
            imu: ImuSpec,
        }
        let text = "[imu]\npreset = \"chapter3\"\n[imu.gyro]\nrange_deg_s = -1\n";
        let src = Source::new("s.toml", text);
        let s: Scenario = src.parse().unwrap();
        let e = ImuConfig::from_spec(&src, &s.imu, "imu").unwrap_err();
        assert_eq!(
            e.to_string(),
            "s.toml:4:15: imu.gyro.range_deg_s: expected finite numbers > 0, found [-1.0, -1.0, -1.0]"
        );
    }

    #[test]
    fn every_key_of_the_units_table_is_a_config_key() {
        // docs/imu-units.md is the one conversion table: each `key` it names must be accepted in
        // [gyro], [accel], [[gyro.vibration]] or [[accel.vibration]] (the value's shape may be
        // wrong for it; the key must not be unknown).
        let doc = include_str!("../../../docs/imu-units.md");
        let mut keys = Vec::new();
        for line in doc.lines().filter(|l| l.starts_with('|')) {
            let cell = line.split('|').nth(2).unwrap_or("");
            for part in cell.split('`').skip(1).step_by(2) {
                if part.contains('_')
                    && !part.starts_with('_')
                    && part.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_')
                {
                    keys.push(part.to_owned());
                }
            }
        }
        assert!(keys.len() > 50, "found only {} keys", keys.len());
        for k in &keys {
            let known = [
                "[gyro]",
                "[accel]",
                "[[gyro.vibration]]\nfrequency_hz = 1",
                "[[accel.vibration]]\nfrequency_hz = 1",
            ]
            .iter()
            .any(|t| match ImuConfig::parse("t", &format!("{t}\n{k} = 1\n")) {
                Ok(_) => true,
                Err(e) => !e.message.contains("unknown field"),
            });
            assert!(known, "docs/imu-units.md names `{k}`, which no table accepts");
        }
    }

    #[test]
    fn vibration_terms_are_validated() {
        let c = ImuConfig::parse(
            "t",
            "[[gyro.vibration]]\nfrequency_hz = 50\namplitude_deg_s = [1, 0, 0]\nphase_deg = 90\n",
        )
        .unwrap();
        assert_eq!(c.gyro.triad.vibration.len(), 1);
        assert_eq!(c.gyro.triad.vibration[0].amplitude, [DEG, 0.0, 0.0]);
        assert_eq!(c.gyro.triad.vibration[0].phase_rad, [90.0 * DEG; 3]);
        let e = err("[[accel.vibration]]\nfrequency_hz = 50\n");
        assert_eq!(e.key, "accel.vibration[1].amplitude", "{e}");
        let e = err("[[accel.vibration]]\nfrequency_hz = 0\namplitude_g = 0.1\n");
        assert_eq!(e.key, "accel.vibration[1].frequency_hz", "{e}");
    }
}
