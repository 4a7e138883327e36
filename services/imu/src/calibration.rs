//! Calibration files and the compensation the `imu` stage applies with them.
//!
//! A calibration is the error model's own deterministic part as a laboratory procedure
//! estimates it (`strapsim calibrate` writes one), in the model's convention (SPEC §4,
//! [`crate::model`]):
//!
//! ```text
//! accel:  y_a = (I + S_a(T) + M_a)·f + b_a(T)
//! gyro:   y_g = (I + S_g(T) + M_g)·ω + G·f + b_g(T)
//! b(T) = b + c1 ΔT + c2 ΔT² + c3 ΔT³,  S(T) = diag(s + d1 ΔT + d2 ΔT² + d3 ΔT³),  ΔT = T − 25 °C
//! ```
//!
//! M is the off-diagonal misalignment / cross-coupling matrix (rows are sensors: M[i][j] is
//! sensor i's sensitivity to axis j, rad), G the gyro's g-sensitivity ((rad/s)/(m/s²)).
//! [`Compensation`] inverts it sample by sample at the sample's `temperature_c`:
//!
//! ```text
//! f̂ = (I + S_a(T) + M_a)⁻¹ (y_a − b_a(T))
//! ω̂ = (I + S_g(T) + M_g)⁻¹ (y_g − b_g(T) − G·f̂)
//! ```
//!
//! # The file
//!
//! ```toml
//! reference_temperature_c = 25.0        # T0 of the polynomials (must be 25)
//!
//! [gyro]
//! bias_rad_s = [1e-6, 2e-6, 3e-6]       # b at 25 °C, per axis
//! bias_temp_poly_rad_s = [[c1, c2, c3], [..], [..]]   # per axis, rad/s/°C^n for ΔT^n
//! scale_factor_ppm = [100, -50, 20]     # s at 25 °C (the total factor is 1 + s)
//! scale_factor_temp_poly_ppm = [[d1, d2, d3], [..], [..]]   # ppm/°C^n
//! misalignment_rad = [[0, m_xy, m_xz], [m_yx, 0, m_yz], [m_zx, m_zy, 0]]
//! g_sensitivity_rad_s_per_m_s2 = [[..], [..], [..]]   # G, rows = gyros
//!
//! [accel]
//! bias_m_s2 = [..]
//! bias_temp_poly_m_s2 = [[..], [..], [..]]
//! scale_factor_ppm = [..]
//! scale_factor_temp_poly_ppm = [[..], [..], [..]]
//! misalignment_rad = [[..], [..], [..]]
//! ```
//!
//! Every key is optional (a key not given is zero). The tables `[procedure]`, `[significance]`,
//! `[estimated]`, `[uncertainty]`, `[truth]` and `[[temperature]]` (what `strapsim calibrate`
//! ran, which estimates were not significant against their 1σ and so are 0 in `[gyro]`/`[accel]`,
//! every estimate, the 1σ of each, the model's values, the estimates at each temperature) are
//! for the reader: the compensation does not use them.

use serde::Deserialize;
use strapsim_config::{ConfigError, Source, Value, num};
use strapsim_protocol::ImuSample;

use crate::config::REFERENCE_TEMPERATURE_C;

/// A triad's estimated deterministic errors, SI (U = rad/s for the gyro, m/s² for the
/// accelerometer).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TriadCalibration {
    /// Bias at 25 °C, U.
    pub bias: [f64; 3],
    /// Per axis `[c1, c2, c3]`: the bias is `bias + c1 ΔT + c2 ΔT² + c3 ΔT³`, U/°C^n.
    pub bias_temp_poly: [[f64; 3]; 3],
    /// Scale-factor errors s at 25 °C (the total factor is 1 + s).
    pub scale_factor: [f64; 3],
    /// Per axis `[d1, d2, d3]`: s changes by `d1 ΔT + d2 ΔT² + d3 ΔT³`, 1/°C^n.
    pub scale_factor_temp_poly: [[f64; 3]; 3],
    /// Off-diagonal misalignment M, rad (the diagonal is zero).
    pub misalignment: [[f64; 3]; 3],
}

/// Horner: `c0 + x(c[0] + x(c[1] + x c[2]))`.
fn poly(c0: f64, c: &[f64; 3], x: f64) -> f64 {
    c0 + x * (c[0] + x * (c[1] + x * c[2]))
}

impl TriadCalibration {
    /// The bias at ΔT.
    pub fn bias_at(&self, dt_c: f64) -> [f64; 3] {
        core::array::from_fn(|i| poly(self.bias[i], &self.bias_temp_poly[i], dt_c))
    }

    /// The scale-factor errors s at ΔT.
    pub fn scale_factor_at(&self, dt_c: f64) -> [f64; 3] {
        core::array::from_fn(|i| poly(self.scale_factor[i], &self.scale_factor_temp_poly[i], dt_c))
    }

    /// I + S(ΔT) + M.
    pub fn matrix_at(&self, dt_c: f64) -> [[f64; 3]; 3] {
        let s = self.scale_factor_at(dt_c);
        let mut a = self.misalignment;
        for (i, row) in a.iter_mut().enumerate() {
            row[i] = 1.0 + s[i];
        }
        a
    }
}

/// A whole calibration: both triads and the gyro's g-sensitivity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Calibration {
    pub gyro: TriadCalibration,
    /// G, (rad/s)/(m/s²), rows = gyros.
    pub g_sensitivity: [[f64; 3]; 3],
    pub accel: TriadCalibration,
}

/// The largest |s| and |M_ij| a file may give: beyond them I + S + M may not be invertible.
const MAX_SCALE_FACTOR_PPM: f64 = 500_000.0;
const MAX_MISALIGNMENT_RAD: f64 = 0.1;

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct GyroFile {
    bias_rad_s: Option<Value<[f64; 3]>>,
    bias_temp_poly_rad_s: Option<Value<[[f64; 3]; 3]>>,
    scale_factor_ppm: Option<Value<[f64; 3]>>,
    scale_factor_temp_poly_ppm: Option<Value<[[f64; 3]; 3]>>,
    misalignment_rad: Option<Value<[[f64; 3]; 3]>>,
    g_sensitivity_rad_s_per_m_s2: Option<Value<[[f64; 3]; 3]>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct AccelFile {
    bias_m_s2: Option<Value<[f64; 3]>>,
    bias_temp_poly_m_s2: Option<Value<[[f64; 3]; 3]>>,
    scale_factor_ppm: Option<Value<[f64; 3]>>,
    scale_factor_temp_poly_ppm: Option<Value<[[f64; 3]; 3]>>,
    misalignment_rad: Option<Value<[[f64; 3]; 3]>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CalibrationFile {
    reference_temperature_c: Option<Value<f64>>,
    #[serde(default)]
    gyro: GyroFile,
    #[serde(default)]
    accel: AccelFile,
    /// For the reader (see the module docs).
    #[allow(dead_code)]
    procedure: Option<toml::Value>,
    #[allow(dead_code)]
    uncertainty: Option<toml::Value>,
    #[allow(dead_code)]
    truth: Option<toml::Value>,
    #[allow(dead_code)]
    temperature: Option<toml::Value>,
    #[allow(dead_code)]
    significance: Option<toml::Value>,
    #[allow(dead_code)]
    estimated: Option<toml::Value>,
}

/// Reads the keys of one triad table.
struct Reader<'a, 's> {
    src: &'a Source<'s>,
    table: &'static str,
}

impl Reader<'_, '_> {
    fn axes(
        &self,
        v: &Option<Value<[f64; 3]>>,
        key: &str,
        scale: f64,
        max: f64,
    ) -> Result<[f64; 3], ConfigError> {
        let Some(v) = v else { return Ok([0.0; 3]) };
        let a = *v.get_ref();
        if a.iter().any(|x| !(x.is_finite() && x.abs() <= max)) {
            let found: Vec<String> = a.iter().map(|&x| num(x)).collect();
            return Err(self.src.error(
                v,
                format!("{}.{key}", self.table),
                format!(
                    "expected finite numbers in [-{}, {}], found [{}]",
                    num(max),
                    num(max),
                    found.join(", ")
                ),
            ));
        }
        Ok(a.map(|x| x * scale))
    }

    fn matrix(
        &self,
        v: &Option<Value<[[f64; 3]; 3]>>,
        key: &str,
        scale: f64,
        max: f64,
        off_diagonal: bool,
    ) -> Result<[[f64; 3]; 3], ConfigError> {
        let Some(v) = v else { return Ok([[0.0; 3]; 3]) };
        let m = *v.get_ref();
        let key = format!("{}.{key}", self.table);
        if m.iter().flatten().any(|x| !(x.is_finite() && x.abs() <= max)) {
            return Err(self.src.error(
                v,
                key,
                format!(
                    "expected three rows of three finite numbers in [-{}, {}], found {m:?}",
                    num(max),
                    num(max)
                ),
            ));
        }
        if off_diagonal && (0..3).any(|i| m[i][i] != 0.0) {
            return Err(self.src.error(
                v,
                key,
                format!(
                    "the diagonal of a misalignment matrix must be 0 (scale-factor errors have their own key), \
                     found [{}, {}, {}]",
                    num(m[0][0]),
                    num(m[1][1]),
                    num(m[2][2])
                ),
            ));
        }
        Ok(m.map(|r| r.map(|x| x * scale)))
    }

    #[allow(clippy::too_many_arguments)]
    fn triad(
        &self,
        bias: &Option<Value<[f64; 3]>>,
        bias_key: &str,
        bias_poly: &Option<Value<[[f64; 3]; 3]>>,
        bias_poly_key: &str,
        sf: &Option<Value<[f64; 3]>>,
        sf_poly: &Option<Value<[[f64; 3]; 3]>>,
        mis: &Option<Value<[[f64; 3]; 3]>>,
    ) -> Result<TriadCalibration, ConfigError> {
        let big = 1e6;
        Ok(TriadCalibration {
            bias: self.axes(bias, bias_key, 1.0, big)?,
            bias_temp_poly: self.matrix(bias_poly, bias_poly_key, 1.0, big, false)?,
            scale_factor: self.axes(sf, "scale_factor_ppm", 1e-6, MAX_SCALE_FACTOR_PPM)?,
            scale_factor_temp_poly: self.matrix(sf_poly, "scale_factor_temp_poly_ppm", 1e-6, big, false)?,
            misalignment: self.matrix(mis, "misalignment_rad", 1.0, MAX_MISALIGNMENT_RAD, true)?,
        })
    }
}

impl Calibration {
    /// Parses a calibration file (`file` names it in errors).
    pub fn parse(file: &str, text: &str) -> Result<Calibration, ConfigError> {
        let src = Source::new(file, text);
        let f: CalibrationFile = src.parse()?;
        if let Some(t) = &f.reference_temperature_c
            && *t.get_ref() != REFERENCE_TEMPERATURE_C
        {
            return Err(src.error(
                t,
                "reference_temperature_c",
                format!(
                    "the polynomials are in ΔT = T − {} °C (the IMU model's), found {}",
                    num(REFERENCE_TEMPERATURE_C),
                    num(*t.get_ref())
                ),
            ));
        }
        let (g, a) = (&f.gyro, &f.accel);
        let gr = Reader { src: &src, table: "gyro" };
        let ar = Reader { src: &src, table: "accel" };
        Ok(Calibration {
            gyro: gr.triad(
                &g.bias_rad_s,
                "bias_rad_s",
                &g.bias_temp_poly_rad_s,
                "bias_temp_poly_rad_s",
                &g.scale_factor_ppm,
                &g.scale_factor_temp_poly_ppm,
                &g.misalignment_rad,
            )?,
            g_sensitivity: gr.matrix(
                &g.g_sensitivity_rad_s_per_m_s2,
                "g_sensitivity_rad_s_per_m_s2",
                1.0,
                1.0,
                false,
            )?,
            accel: ar.triad(
                &a.bias_m_s2,
                "bias_m_s2",
                &a.bias_temp_poly_m_s2,
                "bias_temp_poly_m_s2",
                &a.scale_factor_ppm,
                &a.scale_factor_temp_poly_ppm,
                &a.misalignment_rad,
            )?,
        })
    }

    /// Reads and parses the calibration file at `path`.
    pub fn read(path: &std::path::Path) -> Result<Calibration, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read calibration file {}: {e}", path.display()))?;
        Calibration::parse(&path.display().to_string(), &text).map_err(|e| e.to_string())
    }

    /// The `[gyro]` and `[accel]` tables of the file, as `[{prefix}gyro]`, `[{prefix}accel]`
    /// (`prefix` `"uncertainty."` writes the 1σ tables in the same layout). Numbers are written
    /// in their shortest form that reads back to the same bits (scale factors to within an ulp:
    /// they go through ppm).
    pub fn to_toml_tables(&self, prefix: &str) -> String {
        let mut s = String::new();
        let g = &self.gyro;
        s += &format!("[{prefix}gyro]\n");
        s += &line("bias_rad_s", &fmt3(&g.bias));
        s += &line("bias_temp_poly_rad_s", &fmt33(&g.bias_temp_poly));
        s += &line("scale_factor_ppm", &fmt3(&g.scale_factor.map(|x| x * 1e6)));
        s += &line(
            "scale_factor_temp_poly_ppm",
            &fmt33(&g.scale_factor_temp_poly.map(|r| r.map(|x| x * 1e6))),
        );
        s += &line("misalignment_rad", &fmt33(&g.misalignment));
        s += &line("g_sensitivity_rad_s_per_m_s2", &fmt33(&self.g_sensitivity));
        let a = &self.accel;
        s += &format!("\n[{prefix}accel]\n");
        s += &line("bias_m_s2", &fmt3(&a.bias));
        s += &line("bias_temp_poly_m_s2", &fmt33(&a.bias_temp_poly));
        s += &line("scale_factor_ppm", &fmt3(&a.scale_factor.map(|x| x * 1e6)));
        s += &line(
            "scale_factor_temp_poly_ppm",
            &fmt33(&a.scale_factor_temp_poly.map(|r| r.map(|x| x * 1e6))),
        );
        s += &line("misalignment_rad", &fmt33(&a.misalignment));
        s
    }
}

fn line(key: &str, value: &str) -> String {
    format!("{key} = {value}\n")
}

/// A number as TOML: the shortest text that reads back to the same double (`{:?}` keeps a
/// `.0` or an exponent, which TOML needs for a float).
pub fn toml_number(x: f64) -> String {
    format!("{x:?}")
}

/// `[a, b, c]` in TOML.
pub fn fmt3(v: &[f64; 3]) -> String {
    format!("[{}, {}, {}]", toml_number(v[0]), toml_number(v[1]), toml_number(v[2]))
}

/// `[[..], [..], [..]]` in TOML.
pub fn fmt33(m: &[[f64; 3]; 3]) -> String {
    format!("[{}, {}, {}]", fmt3(&m[0]), fmt3(&m[1]), fmt3(&m[2]))
}

/// The inverse of a 3×3 matrix by its adjugate, or `None` if it is (nearly) singular.
pub fn inverse3(a: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let c = |r0: usize, r1: usize, c0: usize, c1: usize| a[r0][c0] * a[r1][c1] - a[r0][c1] * a[r1][c0];
    let adj = [
        [c(1, 2, 1, 2), -c(0, 2, 1, 2), c(0, 1, 1, 2)],
        [-c(1, 2, 0, 2), c(0, 2, 0, 2), -c(0, 1, 0, 2)],
        [c(1, 2, 0, 1), -c(0, 2, 0, 1), c(0, 1, 0, 1)],
    ];
    let det = a[0][0] * adj[0][0] + a[0][1] * adj[1][0] + a[0][2] * adj[2][0];
    let scale = a.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    if !(det.is_finite() && det.abs() > 1e-9 * scale * scale * scale) {
        return None;
    }
    Some(adj.map(|r| r.map(|x| x / det)))
}

fn mul(a: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    core::array::from_fn(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}

/// The compensation of one temperature: the inverses and biases there.
#[derive(Debug, Clone, Copy)]
struct AtTemperature {
    temperature_bits: u64,
    gyro_inv: [[f64; 3]; 3],
    gyro_bias: [f64; 3],
    accel_inv: [[f64; 3]; 3],
    accel_bias: [f64; 3],
}

/// Applies a [`Calibration`] to measured samples (see the module docs), at each sample's
/// `temperature_c`. The inverses are computed once per temperature.
#[derive(Debug, Clone)]
pub struct Compensation {
    cal: Calibration,
    at: Option<AtTemperature>,
}

impl Compensation {
    pub fn new(cal: Calibration) -> Self {
        Compensation { cal, at: None }
    }

    pub fn calibration(&self) -> &Calibration {
        &self.cal
    }

    fn at(&mut self, t_c: f64) -> Result<AtTemperature, String> {
        if let Some(at) = self.at
            && at.temperature_bits == t_c.to_bits()
        {
            return Ok(at);
        }
        let dt = t_c - REFERENCE_TEMPERATURE_C;
        let inv = |t: &TriadCalibration, name: &str| {
            inverse3(&t.matrix_at(dt)).ok_or_else(|| {
                format!(
                    "calibration: the {name} matrix I + S(T) + M is singular at {} °C (its scale-factor polynomial \
                     reaches -1 there)",
                    num(t_c)
                )
            })
        };
        let at = AtTemperature {
            temperature_bits: t_c.to_bits(),
            gyro_inv: inv(&self.cal.gyro, "gyro")?,
            gyro_bias: self.cal.gyro.bias_at(dt),
            accel_inv: inv(&self.cal.accel, "accelerometer")?,
            accel_bias: self.cal.accel.bias_at(dt),
        };
        self.at = Some(at);
        Ok(at)
    }

    /// The compensated sample: `f̂`, `ω̂` at the sample's `temperature_c`; the header and
    /// temperature are kept.
    pub fn apply(&mut self, s: &ImuSample) -> Result<ImuSample, String> {
        let k = self.at(s.temperature_c)?;
        let y = s.accel_m_s2;
        let b = k.accel_bias;
        let f = mul(&k.accel_inv, &[y[0] - b[0], y[1] - b[1], y[2] - b[2]]);
        let gf = mul(&self.cal.g_sensitivity, &f);
        let y = s.gyro_rad_s;
        let b = k.gyro_bias;
        let w = mul(&k.gyro_inv, &[y[0] - b[0] - gf[0], y[1] - b[1] - gf[1], y[2] - b[2] - gf[2]]);
        Ok(ImuSample { gyro_rad_s: w, accel_m_s2: f, ..*s })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ImuConfig, ImuErrorModel};
    use strapsim_protocol::SampleHeader;

    fn example() -> Calibration {
        let t = |b: f64| TriadCalibration {
            bias: [b, -2.0 * b, 3.0 * b],
            bias_temp_poly: [[b * 1e-2, b * 1e-4, 0.0], [0.0, -b * 1e-3, 0.0], [b * 1e-2, 0.0, b * 1e-6]],
            scale_factor: [3e-3, -2e-3, 1e-3],
            scale_factor_temp_poly: [[1e-5, 1e-7, 1e-9], [0.0; 3], [-1e-5, 0.0, 0.0]],
            misalignment: [[0.0, 1e-3, -2e-3], [3e-4, 0.0, 5e-4], [-1e-4, 2e-3, 0.0]],
        };
        Calibration {
            gyro: t(1e-4),
            g_sensitivity: [[1e-5, 0.0, 2e-6], [0.0, -1e-5, 0.0], [3e-6, 0.0, 1e-5]],
            accel: t(1e-2),
        }
    }

    #[test]
    fn files_read_back_to_the_same_values() {
        let cal = example();
        let text = format!("reference_temperature_c = 25.0\n\n{}", cal.to_toml_tables(""));
        let back = Calibration::parse("cal.toml", &text).unwrap();
        // Biases and matrices in SI read back to the bit; scale factors go through ppm.
        assert_eq!(
            (back.gyro.bias, back.gyro.misalignment, back.g_sensitivity),
            (cal.gyro.bias, cal.gyro.misalignment, cal.g_sensitivity)
        );
        assert_eq!(
            (back.accel.bias_temp_poly, back.accel.misalignment),
            (cal.accel.bias_temp_poly, cal.accel.misalignment)
        );
        let flat = |c: &Calibration| -> Vec<f64> {
            [c.gyro, c.accel]
                .iter()
                .flat_map(|t| {
                    t.scale_factor.into_iter().chain(t.scale_factor_temp_poly.into_iter().flatten())
                })
                .collect()
        };
        for (b, c) in flat(&back).iter().zip(flat(&cal)) {
            assert!((b - c).abs() <= 2.0 * f64::EPSILON * c.abs(), "{b} vs {c}");
        }
        // Every key is optional.
        assert_eq!(Calibration::parse("cal.toml", "").unwrap(), Calibration::default());
    }

    #[test]
    fn bad_files_name_file_line_and_key() {
        let cases = [
            ("[gyro]\nbias_deg_h = [1, 2, 3]\n", "cal.toml:2:1: gyro.bias_deg_h: unknown field `bias_deg_h`"),
            ("[gyro]\nbias_rad_s = [1, 2]\n", "cal.toml:2:14: "),
            (
                "[accel]\nmisalignment_rad = [[1e-3, 0, 0], [0, 0, 0], [0, 0, 0]]\n",
                "cal.toml:2:20: accel.misalignment_rad: the diagonal of a misalignment matrix must be 0",
            ),
            (
                "[accel]\nscale_factor_ppm = [0, 0, 9e5]\n",
                "cal.toml:2:20: accel.scale_factor_ppm: expected finite numbers in [-500000, 500000], found",
            ),
            (
                "reference_temperature_c = 20\n",
                "cal.toml:1:27: reference_temperature_c: the polynomials are in",
            ),
        ];
        for (text, want) in cases {
            let e = Calibration::parse("cal.toml", text).unwrap_err().to_string();
            assert!(e.starts_with(want), "{text:?}\n gave {e}\nwanted {want}");
        }
    }

    #[test]
    fn compensation_inverts_the_error_model_exactly_at_any_temperature() {
        // The deterministic terms of the example, as an IMU config: model then compensation is
        // the identity (to rounding).
        let cal = example();
        let mut cfg = ImuConfig::default();
        for (t, c) in [(&mut cfg.gyro.triad, &cal.gyro), (&mut cfg.accel.triad, &cal.accel)] {
            t.bias = c.bias;
            t.bias_temp_poly = c.bias_temp_poly;
            t.scale_factor = c.scale_factor;
            t.scale_factor_temp_poly = c.scale_factor_temp_poly;
            t.misalignment = c.misalignment;
        }
        cfg.gyro.g_sensitivity = cal.g_sensitivity;
        let mut model = ImuErrorModel::new(&cfg, 1, 100.0).unwrap();
        let mut comp = Compensation::new(cal);
        for (k, t_c) in [-30.0, 0.0, 25.0, 61.5].into_iter().enumerate() {
            let ideal = ImuSample {
                header: SampleHeader::new(k as u64, (k as i64 + 1) * 10_000_000),
                gyro_rad_s: [0.3, -1.2, 0.05],
                accel_m_s2: [1.0, -2.0, -9.7],
                temperature_c: t_c,
            };
            let raw = model.step(&ideal, t_c);
            assert_ne!(raw.gyro_rad_s, ideal.gyro_rad_s);
            let back = comp.apply(&raw).unwrap();
            for i in 0..3 {
                assert!((back.gyro_rad_s[i] - ideal.gyro_rad_s[i]).abs() < 1e-14, "{t_c} °C gyro {i}");
                assert!((back.accel_m_s2[i] - ideal.accel_m_s2[i]).abs() < 1e-13, "{t_c} °C accel {i}");
            }
            assert_eq!(back.header, raw.header);
        }
    }

    #[test]
    fn a_singular_matrix_is_an_error_not_a_panic() {
        let mut cal = Calibration::default();
        cal.accel.scale_factor_temp_poly[0][0] = -1.0 / 50.0; // 1 + s = 0 at 75 °C
        let mut comp = Compensation::new(cal);
        let s = ImuSample { temperature_c: 75.0, ..Default::default() };
        let e = comp.apply(&s).unwrap_err();
        assert!(e.contains("singular at 75 °C"), "{e}");
        assert!(comp.apply(&ImuSample { temperature_c: 25.0, ..s }).is_ok());
    }
}
