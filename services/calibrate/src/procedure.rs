//! The laboratory procedure: the positions, their ideal IMU in closed form, and the records the
//! real error model ([`strapsim_imu::ImuErrorModel`], the code of `strapsim imu`) makes of them.

use strapsim_imu::{ImuConfig, ImuErrorModel};
use strapsim_nav::earth::EarthFrame;
use strapsim_protocol::{ImuSample, SampleHeader};

use crate::CalibrateError;

/// What the procedure does (SI inside: rad, rad/s, s, Hz, °C).
#[derive(Debug, Clone, PartialEq)]
pub struct Procedure {
    /// Geodetic latitude of the laboratory, rad.
    pub lat_rad: f64,
    /// Height above the ellipsoid, m.
    pub alt_m: f64,
    /// The chamber temperatures, °C, in the order they are run.
    pub temperatures_c: Vec<f64>,
    /// How long each position is held, s.
    pub hold_s: f64,
    /// The rate-table rates (each turned + and −), rad/s, > 0.
    pub rates_rad_s: Vec<f64>,
    /// The IMU sample rate, Hz.
    pub sample_rate_hz: f64,
    /// The order of the temperature polynomials (0..=3, below the number of temperatures).
    pub poly_order: usize,
    /// k: a number of the calibration is compensated only where |value| ≥ k·1σ, else written
    /// as 0 (0 keeps every estimate). See [`crate::significance`].
    pub min_significance: f64,
}

impl Procedure {
    /// The procedure with the given temperatures, rates, hold, and the defaults for the rest:
    /// 45° N at sea level, 100 Hz, polynomials of order min(3, temperatures − 1).
    pub fn new(temperatures_c: Vec<f64>, rates_rad_s: Vec<f64>, hold_s: f64) -> Self {
        let poly_order = temperatures_c.len().saturating_sub(1).min(3);
        Procedure {
            lat_rad: 45f64.to_radians(),
            alt_m: 0.0,
            temperatures_c,
            hold_s,
            rates_rad_s,
            sample_rate_hz: 100.0,
            poly_order,
            min_significance: crate::DEFAULT_MIN_SIGNIFICANCE,
        }
    }

    /// Samples per position.
    pub fn samples_per_position(&self) -> usize {
        (self.hold_s * self.sample_rate_hz).round() as usize
    }

    /// Checks every setting against `cfg` (a rate beyond the gyro range would clip).
    pub fn check(&self, cfg: &ImuConfig) -> Result<(), CalibrateError> {
        let bad = |m: String| Err(CalibrateError::Procedure(m));
        if !(self.lat_rad.is_finite() && self.lat_rad.abs() <= core::f64::consts::FRAC_PI_2) {
            return bad(format!(
                "latitude: expected a latitude in [-90, 90] deg, found {}",
                self.lat_rad.to_degrees()
            ));
        }
        if !(self.alt_m.is_finite() && (-1e4..=1e5).contains(&self.alt_m)) {
            return bad(format!("altitude: expected a height in [-10000, 100000] m, found {}", self.alt_m));
        }
        if !(self.sample_rate_hz.is_finite() && (1.0..=1e5).contains(&self.sample_rate_hz)) {
            return bad(format!(
                "sample rate: expected a rate in [1, 100000] Hz, found {}",
                self.sample_rate_hz
            ));
        }
        if !(self.hold_s.is_finite() && self.hold_s > 0.0 && self.hold_s <= 1e5) {
            return bad(format!("hold: expected a duration in (0, 100000] s, found {}", self.hold_s));
        }
        if self.samples_per_position() < 2 {
            return bad(format!(
                "hold: {} s at {} Hz is less than two samples per position",
                self.hold_s, self.sample_rate_hz
            ));
        }
        if self.temperatures_c.is_empty() {
            return bad("temperatures: give at least one".into());
        }
        for (i, t) in self.temperatures_c.iter().enumerate() {
            if !(t.is_finite() && (-273.15..=1000.0).contains(t)) {
                return bad(format!("temperatures: expected temperatures in [-273.15, 1000] °C, found {t}"));
            }
            if self.temperatures_c[..i].contains(t) {
                return bad(format!("temperatures: {t} °C is given twice"));
            }
        }
        if self.poly_order > 3 || self.poly_order >= self.temperatures_c.len() {
            return bad(format!(
                "polynomial order: expected 0..={} ({} temperatures, and the model's polynomials are at most cubic), \
                 found {}",
                (self.temperatures_c.len() - 1).min(3),
                self.temperatures_c.len(),
                self.poly_order
            ));
        }
        if !(self.min_significance.is_finite() && (0.0..=100.0).contains(&self.min_significance)) {
            return bad(format!(
                "minimum significance: expected a number of sigma in [0, 100], found {}",
                self.min_significance
            ));
        }
        let range = cfg.gyro.triad.range.iter().fold(f64::INFINITY, |m, r| m.min(*r));
        for r in &self.rates_rad_s {
            if !(r.is_finite() && *r > 0.0) {
                return bad(format!("rates: expected rates > 0 deg/s, found {}", r.to_degrees()));
            }
            // Scale factor and misalignment may add some percent; stay below 90 % of the range.
            if *r > 0.9 * range {
                return bad(format!(
                    "rates: {} deg/s would clip: the gyro range is ±{} deg/s (use rates below 90 % of it)",
                    deg(*r),
                    deg(range)
                ));
            }
        }
        if self.rates_rad_s.is_empty() {
            return bad("rates: give at least one rate-table rate (the gyro scale factors need it)".into());
        }
        Ok(())
    }

    /// The positions of one temperature, in the order they are run: the six static ones (± each
    /// axis up), then per axis (up) each rate turned + and − about it.
    pub fn positions(&self) -> Vec<Position> {
        let mut p = Vec::new();
        for axis in 0..3 {
            for up in [1.0, -1.0] {
                p.push(Position { axis, up, rate_rad_s: 0.0 });
            }
        }
        for axis in 0..3 {
            for r in &self.rates_rad_s {
                for sign in [1.0, -1.0] {
                    p.push(Position { axis, up: 1.0, rate_rad_s: sign * r });
                }
            }
        }
        p
    }
}

/// One position: body axis `axis` pointing `up` (+1) or down (−1), turning about it at
/// `rate_rad_s` (0: static; a rate table's axis is vertical).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Position {
    pub axis: usize,
    pub up: f64,
    pub rate_rad_s: f64,
}

impl Position {
    /// The body-to-NED rotation at the start of the position (columns: the body axes in NED):
    /// axis `i` along `up`·Up, axis i+1 north, axis i+2 their cross product (right-handed).
    pub fn c_bn(&self) -> [[f64; 3]; 3] {
        let up = [0.0, 0.0, -self.up];
        let north = [1.0, 0.0, 0.0];
        let third = cross(&up, &north);
        let mut cols = [[0.0; 3]; 3];
        cols[self.axis] = up;
        cols[(self.axis + 1) % 3] = north;
        cols[(self.axis + 2) % 3] = third;
        // Row r, column c = component r of body axis c.
        core::array::from_fn(|r| core::array::from_fn(|c| cols[c][r]))
    }

    pub fn describe(&self) -> String {
        let axis = ["x", "y", "z"][self.axis];
        let dir = if self.up > 0.0 { "up" } else { "down" };
        if self.rate_rad_s == 0.0 {
            format!("{axis} {dir}, static")
        } else {
            format!("{axis} {dir}, turning {:+} deg/s", self.rate_rad_s.to_degrees())
        }
    }
}

/// rad/s as deg/s for messages, to a micro-degree.
fn deg(x: f64) -> f64 {
    (x.to_degrees() * 1e6).round() / 1e6
}

fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// The ideal IMU of one position in closed form, as interval averages (SPEC §1).
///
/// At rest: f_b = C_bnᵀ(−g_n) = g·up·e_axis (normal gravity, which includes the centrifugal
/// term), ω_b = C_bnᵀ ω_ie_n. Turning about the vertical body axis i at r (through the IMU's
/// reference point, so no centripetal term): C_bn(t) = C_bn(0)·R_i(r t), f_b is unchanged, and
/// ω_b = r e_i + R_i(rt)ᵀ u with u = C_bn(0)ᵀ ω_ie_n: u_i stays, (u_j, u_k) turn by −rt, whose
/// average over (t_{k−1}, t_k] is exact: with θ_m the mid angle and h = rΔt/2,
/// avg(cos θ) = cos θ_m · sin h / h, avg(sin θ) = sin θ_m · sin h / h.
#[derive(Debug, Clone)]
pub struct IdealPosition {
    f_b: [f64; 3],
    u: [f64; 3],
    axis: usize,
    rate: f64,
    dt: f64,
    sinc: f64,
}

impl IdealPosition {
    pub fn new(p: &Position, earth: &EarthFrame, dt: f64) -> Self {
        let g = earth.gravity_n().z();
        let c = p.c_bn();
        let w_n = earth.omega_ie_n().to_array();
        let u = core::array::from_fn(|i| c[0][i] * w_n[0] + c[1][i] * w_n[1] + c[2][i] * w_n[2]);
        let mut f_b = [0.0; 3];
        f_b[p.axis] = g * p.up;
        let h = 0.5 * p.rate_rad_s * dt;
        let sinc = if h == 0.0 { 1.0 } else { h.sin() / h };
        IdealPosition { f_b, u, axis: p.axis, rate: p.rate_rad_s, dt, sinc }
    }

    /// The ideal gyro (rad/s) and accelerometer (m/s²) averages of the k-th interval (k ≥ 1)
    /// since the start of the position.
    pub fn sample(&self, k: usize) -> ([f64; 3], [f64; 3]) {
        let (i, j, l) = (self.axis, (self.axis + 1) % 3, (self.axis + 2) % 3);
        let mut w = [0.0; 3];
        w[i] = self.u[i] + self.rate;
        if self.rate == 0.0 {
            w[j] = self.u[j];
            w[l] = self.u[l];
        } else {
            let theta_m = self.rate * self.dt * (k as f64 - 0.5);
            let (s, c) = theta_m.sin_cos();
            let (cb, sb) = (c * self.sinc, s * self.sinc);
            w[j] = self.u[j] * cb + self.u[l] * sb;
            w[l] = -self.u[j] * sb + self.u[l] * cb;
        }
        (w, self.f_b)
    }
}

/// The mean ideal and measured samples of one position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionRecord {
    pub position: Position,
    pub ideal_gyro_rad_s: [f64; 3],
    pub ideal_accel_m_s2: [f64; 3],
    pub gyro_rad_s: [f64; 3],
    pub accel_m_s2: [f64; 3],
}

/// What the model's own error terms are at one temperature (the values a calibration should
/// find).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueTerms {
    /// Constant bias (fixed + the run-to-run draw) plus the temperature term, per triad.
    pub gyro_bias_rad_s: [f64; 3],
    pub accel_bias_m_s2: [f64; 3],
    /// Scale-factor errors s at the temperature.
    pub gyro_scale_factor: [f64; 3],
    pub accel_scale_factor: [f64; 3],
}

/// The records of one temperature.
#[derive(Debug, Clone)]
pub struct TemperatureRecord {
    pub temperature_c: f64,
    pub positions: Vec<PositionRecord>,
    pub truth: TrueTerms,
}

/// The seed of the noise streams of the record at temperature index `t`: the procedure's seed
/// for the first, then distinct streams per temperature.
pub fn noise_seed(seed: u64, t: usize) -> u64 {
    seed.wrapping_add((t as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// The constant biases (fixed + run-to-run) the model draws for `seed`: what the calibrated
/// unit has.
pub fn realized_constant_bias(
    cfg: &ImuConfig,
    seed: u64,
    rate_hz: f64,
) -> Result<([f64; 3], [f64; 3]), CalibrateError> {
    let mut m = ImuErrorModel::new(cfg, seed, rate_hz)?;
    let s = ImuSample { header: SampleHeader::new(0, (1e9 / rate_hz).round() as i64), ..Default::default() };
    let (_, e) = m.step_with_errors(&s, strapsim_imu::REFERENCE_TEMPERATURE_C);
    Ok((e.gyro_bias_constant_rad_s, e.accel_bias_constant_m_s2))
}

/// Runs the procedure on the IMU of `cfg` with `seed`.
///
/// One unit is calibrated: its constant biases are the model's draw for `seed` (fixed bias plus
/// the run-to-run draw). Each temperature's record is a separate power-on after the chamber
/// has settled: the in-run terms (rate random walk, ramp, Gauss–Markov state, quantization
/// residual) start anew, from noise streams of their own ([`noise_seed`]), while the
/// run-to-run draw is held at the unit's (the config's run-to-run σ replaced by the drawn
/// constant). The positions follow each other without transitions; every sample goes through
/// [`ImuErrorModel::step_with_errors`] at the chamber temperature.
pub fn simulate(cfg: &ImuConfig, seed: u64, p: &Procedure) -> Result<Vec<TemperatureRecord>, CalibrateError> {
    p.check(cfg)?;
    let (gb, ab) = realized_constant_bias(cfg, seed, p.sample_rate_hz)?;
    let mut unit = cfg.clone();
    unit.gyro.triad.bias = gb;
    unit.gyro.triad.bias_run_to_run = [0.0; 3];
    unit.accel.triad.bias = ab;
    unit.accel.triad.bias_run_to_run = [0.0; 3];
    let earth = EarthFrame::at(p.lat_rad, p.alt_m);
    let dt = 1.0 / p.sample_rate_hz;
    let period_ns = (1e9 * dt).round() as i64;
    let n = p.samples_per_position();
    let positions = p.positions();
    let mut out = Vec::with_capacity(p.temperatures_c.len());
    for (ti, &temp) in p.temperatures_c.iter().enumerate() {
        let mut model = ImuErrorModel::new(&unit, noise_seed(seed, ti), p.sample_rate_hz)?;
        let mut seq = 0u64;
        let mut truth = None;
        let mut records = Vec::with_capacity(positions.len());
        for pos in &positions {
            let ideal = IdealPosition::new(pos, &earth, dt);
            let mut sums = [[0.0f64; 3]; 4];
            for k in 1..=n {
                let (w, f) = ideal.sample(k);
                seq += 1;
                let s = ImuSample {
                    header: SampleHeader::new(seq - 1, seq as i64 * period_ns),
                    gyro_rad_s: w,
                    accel_m_s2: f,
                    temperature_c: temp,
                };
                let (raw, e) = model.step_with_errors(&s, temp);
                truth.get_or_insert(TrueTerms {
                    gyro_bias_rad_s: core::array::from_fn(|i| {
                        e.gyro_bias_constant_rad_s[i] + e.gyro_bias_temperature_rad_s[i]
                    }),
                    accel_bias_m_s2: core::array::from_fn(|i| {
                        e.accel_bias_constant_m_s2[i] + e.accel_bias_temperature_m_s2[i]
                    }),
                    gyro_scale_factor: e.gyro_scale_factor,
                    accel_scale_factor: e.accel_scale_factor,
                });
                for i in 0..3 {
                    sums[0][i] += w[i];
                    sums[1][i] += f[i];
                    sums[2][i] += raw.gyro_rad_s[i];
                    sums[3][i] += raw.accel_m_s2[i];
                }
            }
            let sat = model.saturation();
            if sat.saturated_samples > 0 {
                return Err(CalibrateError::Procedure(format!(
                    "the IMU clipped at {temp} °C in position \"{}\" ({sat}): lower the rates",
                    pos.describe()
                )));
            }
            let mean = |v: [f64; 3]| v.map(|x| x / n as f64);
            records.push(PositionRecord {
                position: *pos,
                ideal_gyro_rad_s: mean(sums[0]),
                ideal_accel_m_s2: mean(sums[1]),
                gyro_rad_s: mean(sums[2]),
                accel_m_s2: mean(sums[3]),
            });
        }
        out.push(TemperatureRecord {
            temperature_c: temp,
            positions: records,
            truth: truth.expect("a position has at least two samples"),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_point_the_axis_up_or_down_in_a_right_handed_frame() {
        for axis in 0..3 {
            for up in [1.0, -1.0] {
                let c = Position { axis, up, rate_rad_s: 0.0 }.c_bn();
                // Orthonormal with determinant +1.
                let det = c[0][0] * (c[1][1] * c[2][2] - c[1][2] * c[2][1])
                    - c[0][1] * (c[1][0] * c[2][2] - c[1][2] * c[2][0])
                    + c[0][2] * (c[1][0] * c[2][1] - c[1][1] * c[2][0]);
                assert_eq!(det, 1.0, "axis {axis} up {up}");
                // Body axis `axis` in NED is up·(0, 0, −1).
                assert_eq!([c[0][axis], c[1][axis], c[2][axis]], [0.0, 0.0, -up]);
            }
        }
        let earth = EarthFrame::at(0.7, 100.0);
        let ideal = IdealPosition::new(&Position { axis: 1, up: -1.0, rate_rad_s: 0.0 }, &earth, 0.01);
        let (w, f) = ideal.sample(1);
        assert_eq!(f, [0.0, -earth.gravity_n().z(), 0.0]);
        let norm = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        assert!((norm - strapsim_nav::earth::OMEGA_IE).abs() < 1e-18);
    }

    #[test]
    fn turning_samples_are_the_interval_averages_of_the_turning_earth_rate() {
        let earth = EarthFrame::at(0.9, 0.0);
        let (dt, r) = (0.01, 50f64.to_radians());
        let pos = Position { axis: 2, up: 1.0, rate_rad_s: r };
        let ideal = IdealPosition::new(&pos, &earth, dt);
        let c0 = pos.c_bn();
        let w_n = earth.omega_ie_n().to_array();
        for k in [1usize, 7, 300] {
            // Midpoint rule with 2000 sub-steps of ω_b(t) = r e_z + R_z(rt)ᵀ C0ᵀ ω_n.
            let m = 2000;
            let mut avg = [0.0; 3];
            for q in 0..m {
                let t = dt * ((k - 1) as f64 + (q as f64 + 0.5) / m as f64);
                let (s, c) = (r * t).sin_cos();
                // C(t) = C0 R_z(rt); v_b = C(t)ᵀ w_n.
                let rz = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
                let ct: [[f64; 3]; 3] = core::array::from_fn(|i| {
                    core::array::from_fn(|j| (0..3).map(|l| c0[i][l] * rz[l][j]).sum())
                });
                for i in 0..3 {
                    avg[i] += (ct[0][i] * w_n[0] + ct[1][i] * w_n[1] + ct[2][i] * w_n[2]) / m as f64;
                }
            }
            avg[2] += r;
            let (w, _) = ideal.sample(k);
            for i in 0..3 {
                assert!((w[i] - avg[i]).abs() < 1e-15, "k {k} axis {i}: {} vs {}", w[i], avg[i]);
            }
        }
    }
}
