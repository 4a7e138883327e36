//! The `[ekf]` table ([`EkfSpec`] as written, [`EkfConfig`] validated, SI) and the filter's
//! noise model derived from the IMU config ([`SensorModel::from_imu`]).
//!
//! ```toml
//! [ekf]
//! init_sigma_h_m = 3.0           # initial position error 1σ, per horizontal axis
//! init_sigma_v_m = 5.0           #   vertical
//! init_sigma_vel_m_s = 0.3       # initial velocity error 1σ, per axis
//! init_sigma_tilt_deg = 0.1      # initial roll/pitch (ψ_N, ψ_E) error 1σ
//! init_sigma_yaw_deg = 1.0       # initial heading (ψ_D) error 1σ
//! init_errors = true             # draw the initial errors from these σ (seeded); false: start on truth
//! covariance_interval_s = 0.1    # the covariance is propagated over this interval (and before every update)
//! max_latency_s = 1.0            # how far back a fix's valid time may be (the state history kept)
//! velocity_updates = true        # use the fixes' velocity when they carry one
//! gnss_error_states = true       # model the receiver's Gauss–Markov error as 3 states (when it has one)
//! lever_arm_m = [1.0, 0.0, -0.8] # antenna from the IMU, body axes [default: the [gnss] table's]
//! bias_noise_scale = 1.0         # multiplies the bias states' process-noise densities of the mapping
//! gyro_bias_noise_scale = 3.0    # the same for the gyro triad alone [default: bias_noise_scale]
//! accel_bias_noise_scale = 10.0  # the same for the accelerometer triad alone [default: bias_noise_scale]
//! gyro_bias_sigma_deg_h = 2.0    # initial gyro bias 1σ [default: from the IMU config]
//! accel_bias_sigma_ug = 300.0    # initial accelerometer bias 1σ [default: from the IMU config]
//! ```

use serde::Deserialize;
use strapsim_config::units::{DEG, DEG_H, G0, UG};
use strapsim_config::{ConfigError, Source, Value};
use strapsim_imu::{ImuConfig, TemperatureProfile, TriadConfig};

use crate::filter::OMEGA_IE;

/// The `[ekf]` table as written (every key optional).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EkfSpec {
    pub init_sigma_h_m: Option<Value<f64>>,
    pub init_sigma_v_m: Option<Value<f64>>,
    pub init_sigma_vel_m_s: Option<Value<f64>>,
    pub init_sigma_tilt_deg: Option<Value<f64>>,
    pub init_sigma_yaw_deg: Option<Value<f64>>,
    pub init_errors: Option<Value<bool>>,
    pub covariance_interval_s: Option<Value<f64>>,
    pub max_latency_s: Option<Value<f64>>,
    pub velocity_updates: Option<Value<bool>>,
    pub gnss_error_states: Option<Value<bool>>,
    pub lever_arm_m: Option<Value<[f64; 3]>>,
    pub bias_noise_scale: Option<Value<f64>>,
    pub gyro_bias_noise_scale: Option<Value<f64>>,
    pub accel_bias_noise_scale: Option<Value<f64>>,
    pub gyro_bias_sigma_deg_h: Option<Value<f64>>,
    pub accel_bias_sigma_ug: Option<Value<f64>>,
}

/// The filter's settings, SI.
#[derive(Debug, Clone, PartialEq)]
pub struct EkfConfig {
    pub init_sigma_h_m: f64,
    pub init_sigma_v_m: f64,
    pub init_sigma_vel_m_s: f64,
    pub init_sigma_tilt_rad: f64,
    pub init_sigma_yaw_rad: f64,
    pub init_errors: bool,
    pub covariance_interval_s: f64,
    pub max_latency_s: f64,
    pub velocity_updates: bool,
    pub gnss_error_states: bool,
    /// `None`: the receiver's.
    pub lever_arm_m: Option<[f64; 3]>,
    pub bias_noise_scale: f64,
    /// Per-triad overrides of `bias_noise_scale` (`None`: that value).
    pub gyro_bias_noise_scale: Option<f64>,
    pub accel_bias_noise_scale: Option<f64>,
    /// `None`: from the IMU config.
    pub gyro_bias_sigma_rad_s: Option<f64>,
    pub accel_bias_sigma_m_s2: Option<f64>,
}

impl Default for EkfConfig {
    fn default() -> Self {
        EkfConfig {
            init_sigma_h_m: 3.0,
            init_sigma_v_m: 5.0,
            init_sigma_vel_m_s: 0.3,
            init_sigma_tilt_rad: 0.1 * DEG,
            init_sigma_yaw_rad: 1.0 * DEG,
            init_errors: true,
            covariance_interval_s: 0.1,
            max_latency_s: 1.0,
            velocity_updates: true,
            gnss_error_states: true,
            lever_arm_m: None,
            bias_noise_scale: 1.0,
            gyro_bias_noise_scale: None,
            accel_bias_noise_scale: None,
            gyro_bias_sigma_rad_s: None,
            accel_bias_sigma_m_s2: None,
        }
    }
}

impl EkfConfig {
    /// Validates `spec` parsed from `src`; `table` is its key path (`"ekf"` in a scenario).
    pub fn from_spec(src: &Source<'_>, spec: &EkfSpec, table: &str) -> Result<EkfConfig, ConfigError> {
        let prefix = if table.is_empty() { String::new() } else { format!("{table}.") };
        let key = |k: &str| format!("{prefix}{k}");
        let mut c = EkfConfig::default();
        let nonneg =
            |v: &Option<Value<f64>>, k: &str, out: &mut f64, factor: f64| -> Result<(), ConfigError> {
                if let Some(v) = v {
                    *out = src.non_negative(v, key(k))? * factor;
                }
                Ok(())
            };
        nonneg(&spec.init_sigma_h_m, "init_sigma_h_m", &mut c.init_sigma_h_m, 1.0)?;
        nonneg(&spec.init_sigma_v_m, "init_sigma_v_m", &mut c.init_sigma_v_m, 1.0)?;
        nonneg(&spec.init_sigma_vel_m_s, "init_sigma_vel_m_s", &mut c.init_sigma_vel_m_s, 1.0)?;
        nonneg(&spec.init_sigma_tilt_deg, "init_sigma_tilt_deg", &mut c.init_sigma_tilt_rad, DEG)?;
        nonneg(&spec.init_sigma_yaw_deg, "init_sigma_yaw_deg", &mut c.init_sigma_yaw_rad, DEG)?;
        for (v, k) in [
            (&spec.init_sigma_tilt_deg, "init_sigma_tilt_deg"),
            (&spec.init_sigma_yaw_deg, "init_sigma_yaw_deg"),
        ] {
            if let Some(v) = v {
                src.check(v, key(k), "an angle in [0, 30] deg (the filter is linearised)", |x| x <= 30.0)?;
            }
        }
        if let Some(v) = &spec.init_errors {
            c.init_errors = *v.get_ref();
        }
        if let Some(v) = &spec.covariance_interval_s {
            c.covariance_interval_s =
                src.check(v, key("covariance_interval_s"), "an interval in (0, 1] s", |x| {
                    x > 0.0 && x <= 1.0
                })?;
        }
        if let Some(v) = &spec.max_latency_s {
            c.max_latency_s =
                src.check(v, key("max_latency_s"), "a time in [0, 10] s", |x| (0.0..=10.0).contains(&x))?;
        }
        if let Some(v) = &spec.velocity_updates {
            c.velocity_updates = *v.get_ref();
        }
        if let Some(v) = &spec.gnss_error_states {
            c.gnss_error_states = *v.get_ref();
        }
        if let Some(l) = &spec.lever_arm_m {
            c.lever_arm_m = Some(src.finite3(l, key("lever_arm_m"))?);
        }
        if let Some(v) = &spec.bias_noise_scale {
            c.bias_noise_scale = src.positive(v, key("bias_noise_scale"))?;
        }
        if let Some(v) = &spec.gyro_bias_noise_scale {
            c.gyro_bias_noise_scale = Some(src.positive(v, key("gyro_bias_noise_scale"))?);
        }
        if let Some(v) = &spec.accel_bias_noise_scale {
            c.accel_bias_noise_scale = Some(src.positive(v, key("accel_bias_noise_scale"))?);
        }
        if let Some(v) = &spec.gyro_bias_sigma_deg_h {
            c.gyro_bias_sigma_rad_s = Some(src.non_negative(v, key("gyro_bias_sigma_deg_h"))? * DEG_H);
        }
        if let Some(v) = &spec.accel_bias_sigma_ug {
            c.accel_bias_sigma_m_s2 = Some(src.non_negative(v, key("accel_bias_sigma_ug"))? * UG);
        }
        Ok(c)
    }

    /// Parses and validates an `[ekf]`-style file of its own.
    pub fn parse(file: &str, text: &str) -> Result<EkfConfig, ConfigError> {
        let src = Source::new(file, text);
        let spec: EkfSpec = src.parse()?;
        Self::from_spec(&src, &spec, "")
    }
}

/// The filter's model of one sensor triad, per axis, SI (rad/s for the gyro, m/s² for the
/// accelerometer; see the crate docs for the mapping from the IMU config).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriadModel {
    /// White-noise density N², (unit)²·s: the process noise of ψ (gyro) or δv (accel).
    pub white_psd: [f64; 3],
    /// Process-noise density of the bias state, (unit)²/s.
    pub bias_psd: [f64; 3],
    /// Correlation time of the bias state, s (infinite: a random walk).
    pub bias_tau_s: [f64; 3],
    /// Initial 1σ of the bias state.
    pub bias_sigma0: [f64; 3],
}

/// The filter's sensor model: both triads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorModel {
    pub gyro: TriadModel,
    pub accel: TriadModel,
}

/// Smallest initial bias σ the filter keeps (so that P stays positive definite for an ideal
/// IMU): rad/s and m/s².
const GYRO_BIAS_FLOOR: f64 = 1e-10;
const ACCEL_BIAS_FLOOR: f64 = 1e-8;

/// A constant part below this fraction of the in-run σ_B leaves the bias a Gauss–Markov state.
const CONSTANT_FRACTION: f64 = 0.1;

impl SensorModel {
    /// The mapping of the crate docs: white noise from N, the bias state from B (σ_B, τ), K and
    /// the constant part (fixed, run-to-run, temperature, and scale factor, misalignment and
    /// g-sensitivity at the steady input: 1 g, the Earth rate).
    pub fn from_imu(imu: &ImuConfig, cfg: &EkfConfig) -> SensorModel {
        let dt_max = max_delta_t(&imu.temperature);
        let g_row =
            |m: &[[f64; 3]; 3], i: usize| (m[i][0].powi(2) + m[i][1].powi(2) + m[i][2].powi(2)).sqrt();
        let gyro_const = |i: usize| {
            let t = &imu.gyro.triad;
            let steady = (t.scale_factor[i].abs() + g_row(&t.misalignment, i)) * OMEGA_IE
                + g_row(&imu.gyro.g_sensitivity, i) * G0;
            [t.bias[i], t.bias_run_to_run[i], temperature_bias(t, i, dt_max), steady]
        };
        let accel_const = |i: usize| {
            let t = &imu.accel.triad;
            let steady = (t.scale_factor[i].abs() + g_row(&t.misalignment, i)) * G0;
            [t.bias[i], t.bias_run_to_run[i], temperature_bias(t, i, dt_max), steady]
        };
        let gyro = triad(
            &imu.gyro.triad,
            gyro_const,
            cfg.gyro_bias_sigma_rad_s,
            GYRO_BIAS_FLOOR,
            cfg.gyro_bias_noise_scale.unwrap_or(cfg.bias_noise_scale),
        );
        let accel = triad(
            &imu.accel.triad,
            accel_const,
            cfg.accel_bias_sigma_m_s2,
            ACCEL_BIAS_FLOOR,
            cfg.accel_bias_noise_scale.unwrap_or(cfg.bias_noise_scale),
        );
        SensorModel { gyro, accel }
    }
}

fn triad(
    t: &TriadConfig,
    constant: impl Fn(usize) -> [f64; 4],
    sigma0_override: Option<f64>,
    floor: f64,
    scale: f64,
) -> TriadModel {
    let mut m = TriadModel {
        white_psd: [0.0; 3],
        bias_psd: [0.0; 3],
        bias_tau_s: [f64::INFINITY; 3],
        bias_sigma0: [0.0; 3],
    };
    for i in 0..3 {
        let sb = t.bias_instability[i];
        let tau = t.bias_instability_tau_s[i];
        let k = t.rate_random_walk[i];
        let c = constant(i);
        let sc = (c.iter().map(|x| x * x).sum::<f64>()).sqrt();
        m.white_psd[i] = t.white_noise[i].powi(2);
        let gm_q = if sb > 0.0 { 2.0 * sb * sb / tau } else { 0.0 };
        m.bias_psd[i] = scale * (gm_q + k * k);
        let gauss_markov = sb > 0.0 && k == 0.0 && sc <= CONSTANT_FRACTION * sb;
        m.bias_tau_s[i] = if gauss_markov { tau } else { f64::INFINITY };
        let s0 = sigma0_override.unwrap_or_else(|| (sc * sc + sb * sb).sqrt());
        m.bias_sigma0[i] = s0.max(floor);
    }
    m
}

/// The largest |ΔT| from 25 °C the temperature profile reaches (the `input` profile: 20 °C).
fn max_delta_t(p: &TemperatureProfile) -> f64 {
    let d = |c: f64| (c - strapsim_imu::REFERENCE_TEMPERATURE_C).abs();
    match p {
        TemperatureProfile::Constant { c } => d(*c),
        TemperatureProfile::Ramp { start_c, end_c, .. } => d(*start_c).max(d(*end_c)),
        TemperatureProfile::Table { points } => points.iter().map(|p| d(p.1)).fold(0.0, f64::max),
        TemperatureProfile::Input => 20.0,
    }
}

/// The temperature bias of axis `i` at ±`dt`, the larger in magnitude.
fn temperature_bias(t: &TriadConfig, i: usize, dt: f64) -> f64 {
    let [c1, c2, c3] = t.bias_temp_poly[i];
    let at = |x: f64| c1 * x + c2 * x * x + c3 * x * x * x;
    at(dt).abs().max(at(-dt).abs())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_adis16465_maps_to_a_gauss_markov_gyro_bias_and_a_constant_accelerometer_bias() {
        let imu = ImuConfig::preset("adis16465").unwrap();
        let m = SensorModel::from_imu(&imu, &EkfConfig::default());
        let g = &imu.gyro.triad;
        assert_eq!(m.gyro.white_psd[0], g.white_noise[0].powi(2));
        assert_eq!(m.gyro.bias_tau_s, [100.0; 3]);
        assert!((m.gyro.bias_psd[0] - 2.0 * g.bias_instability[0].powi(2) / 100.0).abs() < 1e-30);
        assert!((m.gyro.bias_sigma0[0] / g.bias_instability[0] - 1.0).abs() < 1e-4);
        // The accelerometer misalignment (0.0167° per off-diagonal entry) at 1 g: ~0.4 mg, far
        // above the 3.6 µg instability: a random walk started with that σ.
        assert_eq!(m.accel.bias_tau_s, [f64::INFINITY; 3]);
        let want = 2f64.sqrt() * 0.0167 * DEG * G0;
        assert!((m.accel.bias_sigma0[0] / want - 1.0).abs() < 1e-3, "{:?}", m.accel.bias_sigma0);
    }

    #[test]
    fn an_ideal_imu_keeps_a_floor_and_overrides_win() {
        let m = SensorModel::from_imu(&ImuConfig::default(), &EkfConfig::default());
        assert_eq!(m.gyro.bias_sigma0, [GYRO_BIAS_FLOOR; 3]);
        assert_eq!(m.accel.white_psd, [0.0; 3]);
        let cfg = EkfConfig { gyro_bias_sigma_rad_s: Some(1e-5), ..EkfConfig::default() };
        assert_eq!(SensorModel::from_imu(&ImuConfig::default(), &cfg).gyro.bias_sigma0, [1e-5; 3]);
    }

    #[test]
    fn a_triad_noise_scale_overrides_the_common_one_for_that_triad_only() {
        let imu = ImuConfig::preset("adis16465").unwrap();
        let base = SensorModel::from_imu(&imu, &EkfConfig::default());
        let c = EkfConfig::parse("e.toml", "bias_noise_scale = 10\ngyro_bias_noise_scale = 3\n").unwrap();
        assert_eq!(c.gyro_bias_noise_scale, Some(3.0));
        let m = SensorModel::from_imu(&imu, &c);
        for i in 0..3 {
            assert!((m.gyro.bias_psd[i] / base.gyro.bias_psd[i] - 3.0).abs() < 1e-12);
            assert!((m.accel.bias_psd[i] / base.accel.bias_psd[i] - 10.0).abs() < 1e-12);
        }
        let e = EkfConfig::parse("e.toml", "accel_bias_noise_scale = 0\n").unwrap_err().to_string();
        assert!(e.starts_with("e.toml:1:26: accel_bias_noise_scale: expected"), "{e}");
    }

    #[test]
    fn ekf_keys_are_validated_with_their_position() {
        let c = EkfConfig::parse("e.toml", "init_sigma_yaw_deg = 2\ngyro_bias_sigma_deg_h = 10\n").unwrap();
        assert!((c.init_sigma_yaw_rad - 2.0 * DEG).abs() < 1e-18);
        assert!((c.gyro_bias_sigma_rad_s.unwrap() - 10.0 * DEG_H).abs() < 1e-20);
        let cases = [
            ("init_sigma_h_m = -1\n", "e.toml:1:18: init_sigma_h_m: expected a finite number ≥ 0, found -1"),
            (
                "covariance_interval_s = 2\n",
                "e.toml:1:25: covariance_interval_s: expected an interval in (0, 1] s, found 2",
            ),
            (
                "init_sigma_yaw_deg = 45\n",
                "e.toml:1:22: init_sigma_yaw_deg: expected an angle in [0, 30] deg",
            ),
            ("q = 1\n", "e.toml:1:1: q: unknown field `q`"),
        ];
        for (text, want) in cases {
            let e = EkfConfig::parse("e.toml", text).unwrap_err().to_string();
            assert!(e.starts_with(want), "{text:?}:\n  got  {e}\n  want {want}");
        }
    }
}
