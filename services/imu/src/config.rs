//! The validated IMU error configuration in SI ([`ImuConfig`]), and its construction from the
//! TOML-level [`ImuSpec`] (preset, then overrides, one quantity at a time).
//!
//! One reader serves every quantity table (`[gyro]`, `[accel]`, their `[[vibration]]` terms): it
//! walks the rows of [`quantities`](crate::quantities) and, for each, takes the one spelling
//! given (two are an error), checks its numbers as written against the row's range and
//! converts them with the spelling's factor. Presets are read the same way, from their files.
//!
//! Every error names `file:line:column: key` (the key path includes the table prefix, e.g.
//! `imu.gyro.arw_deg_sqrt_h` in a scenario) and says what was expected.

use std::collections::BTreeMap;

use strapsim_config::{ConfigError, Range, Source, Value, num, start};

use crate::presets;
use crate::quantities::{Check, Conv, Field, Form, Matrix, PerAxis, Quantity};
use crate::spec::{Axes, Entry, ImuSpec, Rows3, Table, TemperatureKind, TemperatureSpec};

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
        let user = ImuPartial::read(src, spec, &prefix)?;
        let base = match &spec.preset {
            None => ImuPartial::default(),
            Some(name) => preset_partial(name.get_ref()).ok_or_else(|| {
                src.error(name, format!("{prefix}preset"), presets::unknown(name.get_ref()))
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
        preset_partial(name).map(|p| p.finish().expect("presets are valid (tested)"))
    }
}

/// The validated quantities of preset `name`: its file read like a user's.
fn preset_partial(name: &str) -> Option<ImuPartial> {
    let p = presets::find(name)?;
    let origin = format!("preset:{}", p.name);
    let src = Source::new(&origin, p.toml);
    let parsed = src.parse::<ImuSpec>().and_then(|spec| {
        if let Some(v) = &spec.preset {
            return Err(src.error(v, "preset", "a preset cannot start from another preset"));
        }
        ImuPartial::read(&src, &spec, "")
    });
    Some(parsed.unwrap_or_else(|e| panic!("built-in preset is invalid (a test checks this): {e}")))
}

/// Where a value came from, for errors found after presets and overrides are merged.
#[derive(Debug, Clone, PartialEq)]
struct Loc {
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
struct Given<T> {
    value: T,
    at: Loc,
}

/// The quantities one table gave, in SI, by field.
#[derive(Debug, Clone, Default, PartialEq)]
struct Partial {
    axes: BTreeMap<PerAxis, Given<[f64; 3]>>,
    matrices: BTreeMap<Matrix, Given<[[f64; 3]; 3]>>,
    quantization: Option<Given<Quantization>>,
    frequency_hz: Option<f64>,
    vibration: Option<Given<Vec<Vibration>>>,
}

impl Partial {
    /// `top`'s quantities replace `self`'s, one quantity at a time.
    fn overlay(mut self, top: Partial) -> Partial {
        self.axes.extend(top.axes);
        self.matrices.extend(top.matrices);
        Partial {
            axes: self.axes,
            matrices: self.matrices,
            quantization: top.quantization.or(self.quantization),
            frequency_hz: top.frequency_hz.or(self.frequency_hz),
            vibration: top.vibration.or(self.vibration),
        }
    }

    fn axes(&self, f: PerAxis, default: [f64; 3]) -> [f64; 3] {
        self.axes.get(&f).map_or(default, |g| g.value)
    }

    fn matrix(&self, m: Matrix) -> [[f64; 3]; 3] {
        self.matrices.get(&m).map_or([[0.0; 3]; 3], |g| g.value)
    }

    /// The triad's terms; a Gauss–Markov σ_B needs its τ.
    fn triad(&self) -> Result<TriadConfig, ConfigError> {
        let tau = self.axes.get(&PerAxis::BiasInstabilityTau).map(|g| g.value);
        if let Some(sigma) = self.axes.get(&PerAxis::BiasInstability) {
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
        let d = TriadConfig::default();
        Ok(TriadConfig {
            scale_factor: self.axes(PerAxis::ScaleFactor, d.scale_factor),
            misalignment: self.matrix(Matrix::Misalignment),
            bias: self.axes(PerAxis::Bias, d.bias),
            bias_run_to_run: self.axes(PerAxis::BiasRunToRun, d.bias_run_to_run),
            bias_temp_poly: self.matrix(Matrix::BiasTempPoly),
            scale_factor_temp_poly: self.matrix(Matrix::ScaleFactorTempPoly),
            white_noise: self.axes(PerAxis::WhiteNoise, d.white_noise),
            bias_instability: self.axes(PerAxis::BiasInstability, d.bias_instability),
            bias_instability_tau_s: self.axes(PerAxis::BiasInstabilityTau, d.bias_instability_tau_s),
            rate_random_walk: self.axes(PerAxis::RateRandomWalk, d.rate_random_walk),
            rate_ramp: self.axes(PerAxis::RateRamp, d.rate_ramp),
            quantization: self.quantization.as_ref().map_or(d.quantization, |g| g.value),
            range: self.axes(PerAxis::Range, d.range),
            vibration: self.vibration.as_ref().map_or(d.vibration, |g| g.value.clone()),
        })
    }
}

/// An IMU configuration with only the quantities one source gave.
#[derive(Debug, Clone, Default, PartialEq)]
struct ImuPartial {
    temperature: Option<Given<TemperatureProfile>>,
    gyro: Partial,
    accel: Partial,
}

impl ImuPartial {
    fn read(src: &Source<'_>, spec: &ImuSpec, prefix: &str) -> Result<ImuPartial, ConfigError> {
        let mut p = ImuPartial::default();
        if let Some(ts) = &spec.temperature {
            p.temperature = Some(temperature(src, ts, &format!("{prefix}temperature."))?);
        }
        if let Some(g) = &spec.gyro {
            p.gyro = Ctx { src, prefix: format!("{prefix}gyro.") }.read(g)?;
        }
        if let Some(a) = &spec.accel {
            p.accel = Ctx { src, prefix: format!("{prefix}accel.") }.read(a)?;
        }
        Ok(p)
    }

    fn overlay(self, top: ImuPartial) -> ImuPartial {
        ImuPartial {
            temperature: top.temperature.or(self.temperature),
            gyro: self.gyro.overlay(top.gyro),
            accel: self.accel.overlay(top.accel),
        }
    }

    fn finish(self) -> Result<ImuConfig, ConfigError> {
        Ok(ImuConfig {
            temperature: self.temperature.map_or_else(TemperatureProfile::default, |g| g.value),
            gyro: GyroConfig {
                triad: self.gyro.triad()?,
                g_sensitivity: self.gyro.matrix(Matrix::GSensitivity),
                g2_sensitivity: self.gyro.axes(PerAxis::G2Sensitivity, [0.0; 3]),
            },
            accel: AccelConfig {
                triad: self.accel.triad()?,
                lever_arm_m: self.accel.matrix(Matrix::LeverArm),
            },
        })
    }
}

/// The one reader of quantity tables: the source and the key prefix (`"imu.gyro."`).
struct Ctx<'a, 's> {
    src: &'a Source<'s>,
    prefix: String,
}

impl Ctx<'_, '_> {
    fn key(&self, k: &str) -> String {
        format!("{}{k}", self.prefix)
    }

    fn loc(&self, pos: usize, k: &str) -> Loc {
        let (line, column) = self.src.line_col(pos);
        Loc { file: self.src.file.to_owned(), line, column, key: self.key(k) }
    }

    fn err(&self, pos: usize, k: &str, message: impl Into<String>) -> ConfigError {
        self.src.error_at(pos, self.key(k), message)
    }

    /// Walks the rows of `K`: for each quantity, the one spelling given, checked and in SI.
    fn read(&self, t: &Table) -> Result<Partial, ConfigError> {
        let mut p = Partial::default();
        for q in t.quantities {
            let Some((k, conv, entry)) = self.one_of(q, t)? else { continue };
            let at = self.loc(entry.start(), k);
            match entry {
                Entry::PerAxis(f, v) => {
                    p.axes.insert(*f, Given { value: self.axes(k, conv, v, q, t)?, at });
                }
                Entry::Quantization(v) => {
                    let lsb = self.axes(k, conv, v, q, t)?;
                    let value = if lsb == [0.0; 3] {
                        Quantization::Off
                    } else if let Conv::RateLsb(_) = conv {
                        Quantization::Rate(lsb)
                    } else {
                        Quantization::Increment(lsb)
                    };
                    p.quantization = Some(Given { value, at });
                }
                Entry::Matrix(m, form, v) => {
                    let range = q.range(t.triad, conv);
                    p.matrices.insert(*m, Given { value: self.matrix(k, conv, v, *form, range, &at)?, at });
                }
                Entry::Frequency(v) => {
                    let x = *v.get_ref();
                    if !q.check.ok(x) {
                        let expected = q.check.expected(true);
                        return Err(self.err(
                            at_start(v),
                            k,
                            format!("expected {expected}, found {}", num(x)),
                        ));
                    }
                    let range = q.range(t.triad, conv);
                    if !range.contains(x) {
                        return Err(self.err(
                            at_start(v),
                            k,
                            format!("expected a number in {range}, found {}", num(x)),
                        ));
                    }
                    p.frequency_hz = Some(conv.apply(x));
                }
                Entry::Vibration(list) => {
                    p.vibration = Some(Given { value: self.vibration(list)?, at });
                }
            }
        }
        Ok(p)
    }

    /// The one spelling of `q` that was given, if any: key, unit, value.
    fn one_of<'t>(
        &self,
        q: &Quantity,
        t: &'t Table,
    ) -> Result<Option<(&'static str, Conv, &'t Entry)>, ConfigError> {
        let mut found: Option<(&'static str, Conv, &'t Entry)> = None;
        for &(k, conv) in q.keys(t.triad) {
            if let Some(v) = t.get(k) {
                if let Some((k0, _, _)) = found {
                    return Err(self.err(
                        v.start(),
                        k,
                        format!("`{k0}` and `{k}` are two spellings of the {}: give only one", q.what),
                    ));
                }
                found = Some((k, conv, v));
            }
        }
        Ok(found)
    }

    /// Every number as written satisfies `check`, then lies in `range` (the key's range in its
    /// unit, [`Quantity::range`]).
    fn check_all(
        &self,
        pos: usize,
        k: &str,
        xs: &[f64],
        check: Check,
        range: Range,
    ) -> Result<(), ConfigError> {
        if !xs.iter().all(|&x| check.ok(x)) {
            return Err(self.err(pos, k, format!("expected {}, found {xs:?}", check.expected(false))));
        }
        if !xs.iter().all(|&x| range.contains(x)) {
            return Err(self.err(pos, k, format!("expected numbers in {range}, found {xs:?}")));
        }
        Ok(())
    }

    fn axes(
        &self,
        k: &str,
        conv: Conv,
        v: &Value<Axes>,
        q: &Quantity,
        t: &Table,
    ) -> Result<[f64; 3], ConfigError> {
        let raw = v.get_ref().0;
        self.check_all(at_start(v), k, &raw, q.check, q.range(t.triad, conv))?;
        Ok(raw.map(|x| conv.apply(x)))
    }

    fn matrix(
        &self,
        k: &str,
        conv: Conv,
        v: &Value<Rows3>,
        form: Form,
        range: Range,
        at: &Loc,
    ) -> Result<[[f64; 3]; 3], ConfigError> {
        self.check_all(at_start(v), k, &v.get_ref().values(), Check::Finite, range)?;
        let m = match (*v.get_ref(), form) {
            (Rows3::Rows(m), _) => m,
            (Rows3::One(a), Form::Diagonal) => [[a[0], 0.0, 0.0], [0.0, a[1], 0.0], [0.0, 0.0, a[2]]],
            (Rows3::One(a), Form::EveryRow) => [a; 3],
            (Rows3::One(_), Form::OffDiagonal) => {
                return Err(self.err(
                    at_start(v),
                    k,
                    "expected a 3×3 matrix [[0, m_xy, m_xz], [m_yx, 0, m_yz], [m_zx, m_zy, 0]]",
                ));
            }
        };
        let m = m.map(|r| r.map(|x| conv.apply(x)));
        let d = [m[0][0], m[1][1], m[2][2]];
        if form == Form::OffDiagonal && d != [0.0; 3] {
            return Err(at.error(format!(
                "the diagonal of a misalignment matrix must be 0 (scale-factor errors have their own keys), found {d:?}"
            )));
        }
        Ok(m)
    }

    /// `[[vibration]]` terms, each a table of its own rows.
    fn vibration(&self, list: &Value<Vec<Value<Table>>>) -> Result<Vec<Vibration>, ConfigError> {
        let mut out = Vec::new();
        for (n, item) in list.get_ref().iter().enumerate() {
            let sub = Ctx { src: self.src, prefix: format!("{}vibration[{}].", self.prefix, n + 1) };
            let p = sub.read(item.get_ref())?;
            let amplitude = p.axes.get(&PerAxis::Amplitude).ok_or_else(|| {
                let t = item.get_ref();
                let rows = t.quantities.iter().filter(|q| q.field == Field::PerAxis(PerAxis::Amplitude));
                let keys: Vec<_> = rows.flat_map(|q| q.keys(t.triad).iter().map(|k| k.0)).collect();
                self.src.error(
                    item,
                    sub.key("amplitude"),
                    format!("a vibration term needs one of {}", keys.join(", ")),
                )
            })?;
            out.push(Vibration {
                frequency_hz: p.frequency_hz.expect("the parser requires frequency_hz"),
                amplitude: amplitude.value,
                phase_rad: p.axes(PerAxis::Phase, [0.0; 3]),
            });
        }
        Ok(out)
    }
}

fn at_start<T>(v: &Value<T>) -> usize {
    v.span().start
}

/// Sensor temperatures, °C: from absolute zero to well past any sensor's survival.
pub const TEMPERATURE_C: Range = Range::closed(-273.15, 1000.0);
/// Times of a temperature profile, s (as long as the longest scenario, either side of t = 0).
pub const TIME_S: Range = Range::symmetric(1e7);
/// Ramp durations, s.
pub const DURATION_S: Range = Range::above(0.0, 1e7);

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
    let need = |v: &Option<Value<f64>>, name: &str| -> Result<Value<f64>, ConfigError> {
        let v = v.as_ref().ok_or_else(|| {
            src.error(&s.kind, key(name), format!("a `{}` temperature profile needs `{name}`", kind.as_str()))
        })?;
        src.finite(v, key(name))?;
        Ok(v.clone())
    };
    let celsius = |v: &Option<Value<f64>>, name: &str| -> Result<f64, ConfigError> {
        src.in_range(&need(v, name)?, key(name), "a temperature", TEMPERATURE_C, "°C")
    };
    let profile = match kind {
        TemperatureKind::Constant => TemperatureProfile::Constant { c: celsius(&s.value_c, "value_c")? },
        TemperatureKind::Ramp => {
            let d = need(&s.duration_s, "duration_s")?;
            src.positive(&d, key("duration_s"))?;
            let duration_s = src.in_range(&d, key("duration_s"), "a duration", DURATION_S, "s")?;
            let start_s = match &s.start_s {
                Some(v) => {
                    src.finite(v, key("start_s"))?;
                    src.in_range(v, key("start_s"), "a time", TIME_S, "s")?
                }
                None => 0.0,
            };
            TemperatureProfile::Ramp {
                start_s,
                duration_s,
                start_c: celsius(&s.start_c, "start_c")?,
                end_c: celsius(&s.end_c, "end_c")?,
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
                if !(TIME_S.contains(ts) && TEMPERATURE_C.contains(c)) {
                    return Err(src.error(
                        p,
                        k,
                        format!(
                            "expected [time_s, temp_c] with a time in {TIME_S} s and a temperature in {TEMPERATURE_C} °C, \
                             found [{}, {}]",
                            num(ts),
                            num(c)
                        ),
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
    use crate::units::*;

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
    fn errors_name_file_line_column_and_key_and_say_what_was_expected() {
        let cases = [
            // Unknown keys, at the key, listing the keys of the table.
            (
                "[gyro]\narw_deg_sqrt_h = 0.1\nangle_random_walk = 0.2\n",
                "imu.toml:3:1: gyro.angle_random_walk: unknown field `angle_random_walk`, expected one of \
                 `scale_factor_ppm`, `scale_factor_pct`, `scale_factor`, `misalignment_mrad`,",
            ),
            (
                "[[gyro.vibration]]\nfrequency_hz = 1\namplitude_deg_s = 1\nwobble = 2\n",
                "imu.toml:4:1: gyro.vibration.wobble: unknown field `wobble`, expected one of `frequency_hz`, \
                 `amplitude_deg_s`, `amplitude_rad_s`, `phase_deg`",
            ),
            // Ranges, at the value, with the numbers as written.
            (
                "[accel]\n\nvrw_m_s_sqrt_h = [0.1, -0.2, 0.1]\n",
                "imu.toml:3:18: accel.vrw_m_s_sqrt_h: expected finite numbers ≥ 0, found [0.1, -0.2, 0.1]",
            ),
            (
                "[gyro]\nbias_deg_h = nan\n",
                "imu.toml:2:14: gyro.bias_deg_h: expected finite numbers, found [NaN, NaN, NaN]",
            ),
            (
                "[gyro]\nbias_deg_h = inf\n",
                "imu.toml:2:14: gyro.bias_deg_h: expected finite numbers, found [inf, inf, inf]",
            ),
            (
                "[gyro]\nbias_deg_h = -inf\n",
                "imu.toml:2:14: gyro.bias_deg_h: expected finite numbers, found [-inf, -inf, -inf]",
            ),
            // A Gauss–Markov σ needs a τ > 0 on every axis where it is > 0.
            (
                "[gyro]\nbias_instability_deg_h = 1\nbias_instability_tau_s = 0\n",
                "imu.toml:3:26: gyro.bias_instability_tau_s: expected finite numbers > 0, found [0.0, 0.0, 0.0]",
            ),
            (
                "[gyro]\nbias_instability_deg_h = 1\n",
                "imu.toml:2:26: gyro.bias_instability_deg_h: a Gauss–Markov bias instability needs its correlation \
                 time: give `bias_instability_tau_s` (> 0) beside it",
            ),
            // Two spellings of one quantity, at the second.
            (
                "[gyro]\narw_deg_sqrt_h = 0.1\nnoise_density_rad_s_sqrt_hz = 1e-4\n",
                "imu.toml:3:31: gyro.noise_density_rad_s_sqrt_hz: `arw_deg_sqrt_h` and `noise_density_rad_s_sqrt_hz` \
                 are two spellings of the white rate noise (angle random walk): give only one",
            ),
            (
                "[accel]\nquantization_lsb_m_s = 1e-4\nresolution_mg = 0.06\n",
                "imu.toml:3:17: accel.resolution_mg: `quantization_lsb_m_s` and `resolution_mg` are two spellings of \
                 the quantization: give only one",
            ),
            // Shapes.
            (
                "[gyro]\narw_deg_sqrt_h = [1, 2]\n",
                "imu.toml:2:18: gyro.arw_deg_sqrt_h: expected a number (all axes) or [x, y, z]",
            ),
            (
                "# c\n[accel] # the accelerometers\nlever_arm_m = 0.1\n",
                "imu.toml:3:15: accel.lever_arm_m: expected [a, b, c] or three rows [[a, b, c], [..], [..]]",
            ),
            (
                "[gyro]\nmisalignment_mrad = [1, 2, 3]\n",
                "imu.toml:2:21: gyro.misalignment_mrad: expected a 3×3 matrix [[0, m_xy, m_xz], [m_yx, 0, m_yz], \
                 [m_zx, m_zy, 0]]",
            ),
            (
                "[gyro]\nmisalignment_mrad = [[1, 0, 0], [0, 0, 0], [0, 0, 0]]\n",
                "imu.toml:2:21: gyro.misalignment_mrad: the diagonal of a misalignment matrix must be 0 (scale-factor \
                 errors have their own keys), found [0.001, 0.0, 0.0]",
            ),
            ("gyro = 1\n", "imu.toml:1:8: gyro: invalid type: integer `1`, expected struct GyroSpec"),
            // Vibration terms.
            (
                "[[gyro.vibration]]\nfrequency_hz = \"fast\"\n",
                "imu.toml:2:16: gyro.vibration.frequency_hz: invalid type: string \"fast\", expected f64",
            ),
            ("[[gyro.vibration]]\namplitude_deg_s = 1\n", "imu.toml:1:1: missing field `frequency_hz`"),
            (
                "[[accel.vibration]]\nfrequency_hz = 50\n",
                "imu.toml:1:1: accel.vibration[1].amplitude: a vibration term needs one of amplitude_m_s2, \
                 amplitude_g, amplitude_mg",
            ),
            (
                "[[accel.vibration]]\nfrequency_hz = 0\namplitude_g = 0.1\n",
                "imu.toml:2:16: accel.vibration[1].frequency_hz: expected a finite number > 0, found 0",
            ),
            // Temperature profiles.
            (
                "[temperature]\nkind = \"table\"\npoints = [[0, 20], [60, 30], [60, 35]]\n",
                "imu.toml:3:30: temperature.points[3]: time must increase strictly from point to point: 60 s \
                 follows 60 s",
            ),
            (
                "[temperature]\nkind = \"constant\"\nvalue_c = 20\nend_c = 30\n",
                "imu.toml:4:9: temperature.end_c: does not apply to a `constant` temperature profile (its keys: \
                 value_c)",
            ),
            (
                "[temperature]\nkind = \"ramp\"\nstart_c = 20\nend_c = 30\n",
                "imu.toml:2:8: temperature.duration_s: a `ramp` temperature profile needs `duration_s`",
            ),
            // Magnitudes, in the unit of the key.
            (
                "[gyro]\nbias_deg_h = 1e300\n",
                "imu.toml:2:14: gyro.bias_deg_h: expected numbers in [-3.6e6, 3.6e6], found [1e300, 1e300, 1e300]",
            ),
            (
                "[accel]\nrange_g = [8, 8, 1e5]\n",
                "imu.toml:2:11: accel.range_g: expected numbers in (0, 10000], found [8.0, 8.0, 100000.0]",
            ),
            (
                "[gyro]\nscale_factor = 3\n",
                "imu.toml:2:16: gyro.scale_factor: expected numbers in [0, 2], found [3.0, 3.0, 3.0]",
            ),
            (
                "[gyro]\nmisalignment_mrad = [[0, 1e300, 0], [0, 0, 0], [0, 0, 0]]\n",
                "imu.toml:2:21: gyro.misalignment_mrad: expected numbers in [-1000, 1000], found [0.0, 1e300, 0.0,",
            ),
            (
                "[[gyro.vibration]]\nfrequency_hz = 1e300\namplitude_deg_s = 1\n",
                "imu.toml:2:16: gyro.vibration[1].frequency_hz: expected a number in (0, 1e6], found 1e300",
            ),
            (
                "[temperature]\nkind = \"constant\"\nvalue_c = 1e300\n",
                "imu.toml:3:11: temperature.value_c: expected a temperature in [-273.15, 1000] °C, found 1e300",
            ),
            (
                "[temperature]\nkind = \"ramp\"\nstart_c = 20\nend_c = 30\nduration_s = 1e300\n",
                "imu.toml:5:14: temperature.duration_s: expected a duration in (0, 1e7] s, found 1e300",
            ),
            (
                "[temperature]\nkind = \"ramp\"\nstart_c = 20\nend_c = 30\nduration_s = -1\n",
                "imu.toml:5:14: temperature.duration_s: expected a finite number > 0, found -1",
            ),
            (
                "[temperature]\nkind = \"table\"\npoints = [[0, 20], [1e300, 30]]\n",
                "imu.toml:3:20: temperature.points[2]: expected [time_s, temp_c] with a time in [-1e7, 1e7] s and a \
                 temperature in [-273.15, 1000] °C, found [1e300, 30]",
            ),
            // Presets.
            (
                "preset = \"nope\"\n",
                "imu.toml:1:10: preset: unknown preset `nope` (presets: chapter3, mpu6050, adis16465,",
            ),
        ];
        for (text, want) in cases {
            let e = err(text).to_string();
            assert!(e.starts_with(want), "{text:?}\n gave {e}\nwanted {want}");
        }
    }

    /// A table holding `key = x` in the shape of `q`'s field, with what the key needs beside it.
    fn table_with(q: &Quantity, triad: &str, key: &str, x: f64) -> String {
        let x = if x.is_nan() { "nan".to_owned() } else { format!("{x:e}") };
        let value = match q.field {
            Field::Matrix(_, Form::OffDiagonal) => format!("[[0, {x}, 0], [0, 0, 0], [0, 0, 0]]"),
            Field::Matrix(..) => format!("[{x}, 0, 0]"),
            _ => x,
        };
        match q.field {
            Field::Frequency | Field::PerAxis(PerAxis::Amplitude | PerAxis::Phase) => {
                let mut t = format!("[[{triad}.vibration]]\n");
                if key != "frequency_hz" {
                    t.push_str("frequency_hz = 1\n");
                }
                if !key.starts_with("amplitude") {
                    t.push_str(if triad == "gyro" {
                        "amplitude_rad_s = 1\n"
                    } else {
                        "amplitude_m_s2 = 1\n"
                    });
                }
                t + &format!("{key} = {value}\n")
            }
            Field::PerAxis(PerAxis::BiasInstability) => {
                format!("[{triad}]\n{key} = {value}\nbias_instability_tau_s = 1\n")
            }
            _ => format!("[{triad}]\n{key} = {value}\n"),
        }
    }

    #[test]
    fn every_key_accepts_the_ends_of_its_range_and_rejects_what_lies_beyond() {
        use crate::quantities::{TRIAD, Triad, VIBRATION_TERM};
        let mut keys = 0;
        for q in TRIAD.iter().chain(VIBRATION_TERM).filter(|q| q.field != Field::Vibration) {
            for (triad, name) in [(Triad::Gyro, "gyro"), (Triad::Accel, "accel")] {
                for &(key, conv) in q.keys(triad) {
                    keys += 1;
                    let r = q.range(triad, conv);
                    let parse = |x: f64| ImuConfig::parse("t", &table_with(q, name, key, x));
                    assert!(r.hi.is_finite() && r.hi > r.lo, "{key}: {r}");
                    parse(r.hi).unwrap_or_else(|e| panic!("{key} = {} (the end of {r}): {e}", r.hi));
                    if !r.lo_open {
                        parse(r.lo).unwrap_or_else(|e| panic!("{key} = {} (the end of {r}): {e}", r.lo));
                    }
                    for bad in [1e300, -1e300, r.hi * 1.01 + 1e-300, f64::INFINITY, f64::NAN] {
                        let e = parse(bad).expect_err(&format!("{key} = {bad} is outside {r}"));
                        assert!(e.message.starts_with("expected"), "{key} = {bad}: {e}");
                    }
                }
            }
        }
        assert!(keys > 80, "only {keys} keys");
    }

    #[test]
    fn ranges_read_as_datasheet_figures_in_each_unit() {
        use crate::quantities::{TRIAD, Triad};
        let range = |triad: Triad, key: &str| {
            let (q, conv) = TRIAD
                .iter()
                .find_map(|q| q.keys(triad).iter().find(|k| k.0 == key).map(|k| (q, k.1)))
                .unwrap();
            q.range(triad, conv).to_string()
        };
        let cases = [
            (Triad::Gyro, "bias_deg_h", "[-3.6e6, 3.6e6]"),
            (Triad::Gyro, "bias_deg_s", "[-1000, 1000]"),
            (Triad::Gyro, "bias_rad_s", "[-17.4, 17.4]"),
            (Triad::Accel, "bias_mg", "[-100000, 100000]"),
            (Triad::Gyro, "scale_factor", "[0, 2]"),
            (Triad::Gyro, "scale_factor_ppm", "[-1e6, 1e6]"),
            (Triad::Gyro, "arw_deg_sqrt_h", "[0, 600]"),
            (Triad::Accel, "vrw_m_s_sqrt_h", "[0, 588]"),
            (Triad::Gyro, "bias_instability_tau_s", "(0, 1e9]"),
            (Triad::Gyro, "range_deg_s", "(0, 100000]"),
            (Triad::Accel, "range_m_s2", "(0, 98000]"),
        ];
        for (triad, key, want) in cases {
            assert_eq!(range(triad, key), want, "{key}");
        }
    }

    #[test]
    fn temperature_tables_interpolate_and_hold_their_ends() {
        let c =
            ImuConfig::parse("t", "[temperature]\nkind = \"table\"\npoints = [[0, 20], [60, 30]]\n").unwrap();
        assert_eq!(c.temperature.at(-1.0, 0.0), 20.0);
        assert_eq!(c.temperature.at(30.0, 0.0), 25.0);
        assert_eq!(c.temperature.at(90.0, 0.0), 30.0);
    }

    #[test]
    fn temperature_ramps_start_late_and_inputs_pass_through() {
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
    fn misalignment_matrices_are_converted_entry_by_entry() {
        let c =
            ImuConfig::parse("t", "[accel]\nmisalignment_deg = [[0, 1, 0], [0, 0, 0], [0, 0, 0]]\n").unwrap();
        assert_eq!(c.accel.triad.misalignment[0][1], DEG);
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
    fn every_key_of_the_quantity_tables_is_in_the_units_table() {
        // The other way round: each key the reader accepts is named in docs/imu-units.md, as
        // itself or as a shorthand `…_unit` / `_unit` beside a key of the same stem in the rows
        // of its quantity (a row and the rows below it with an empty first cell).
        let doc = include_str!("../../../docs/imu-units.md");
        let mut groups: Vec<Vec<&str>> = Vec::new();
        for line in doc.lines().filter(|l| l.starts_with('|')) {
            if line.split('|').nth(1).is_some_and(|c| !c.trim().is_empty()) {
                groups.push(Vec::new());
            }
            if let Some(g) = groups.last_mut() {
                g.extend(line.split('`').skip(1).step_by(2));
            }
        }
        let in_group = |k: &str, g: &[&str]| {
            g.contains(&k)
                || g.iter().map(|n| n.trim_start_matches('…')).any(|suffix| {
                    suffix.starts_with('_')
                        && k.strip_suffix(suffix).is_some_and(|stem| {
                            g.iter().any(|n| n.strip_prefix(stem).is_some_and(|r| r.starts_with('_')))
                        })
                })
        };
        let rows = crate::quantities::TRIAD.iter().chain(crate::quantities::VIBRATION_TERM);
        for q in rows.filter(|q| q.field != Field::Vibration) {
            for (k, _) in q.gyro.iter().chain(q.accel) {
                assert!(
                    groups.iter().any(|g| in_group(k, g)),
                    "`{k}` ({}) is not in docs/imu-units.md",
                    q.what
                );
            }
        }
    }

    #[test]
    fn vibration_terms_are_converted_to_si() {
        let c = ImuConfig::parse(
            "t",
            "[[gyro.vibration]]\nfrequency_hz = 50\namplitude_deg_s = [1, 0, 0]\nphase_deg = 90\n",
        )
        .unwrap();
        assert_eq!(c.gyro.triad.vibration.len(), 1);
        assert_eq!(c.gyro.triad.vibration[0].amplitude, [DEG, 0.0, 0.0]);
        assert_eq!(c.gyro.triad.vibration[0].phase_rad, [90.0 * DEG; 3]);
    }
}
