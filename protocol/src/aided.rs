//! The payloads of aided navigation (SPEC §9): the true sensor errors the `imu` stage used
//! ([`ImuErrorsSample`], topic `imu/errors`), GNSS or vision fixes ([`GnssSample`], `gnss`), and
//! the state of a navigation filter ([`EkfStateSample`], `ekf/state`). The aided navigation
//! solution itself is a [`crate::NavSample`] (`nav/aided`).
//!
//! Conventions: every error is estimate − truth; a sensor bias is measured − true (SPEC §9).
//! Position errors and sigmas are in metres along North, East, Down; the attitude error ψ is
//! defined by `Ĉ_nb = (I + [ψ×]) C_nb`, resolved in NED, rad.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use zerocopy::{FromBytes, Immutable, IntoBytes, KnownLayout};

use crate::{FieldLayout, SampleHeader};

/// What a [`GnssSample`] holds: its `fix_quality` codes and `content` bits.
pub mod fix {
    /// No fix in this epoch (an outage, a dropout): the sample only keeps the schedule.
    pub const NO_FIX: u32 = 0;
    /// Single-point (autonomous) GNSS fix (NMEA GGA quality 1).
    pub const SINGLE_POINT: u32 = 1;
    /// Differential fix with SBAS corrections (NMEA GGA quality 2).
    pub const SBAS: u32 = 2;
    /// RTK fixed-ambiguity fix (NMEA GGA quality 4).
    pub const RTK: u32 = 4;
    /// A position fix from vision navigation (no NMEA code).
    pub const VISION: u32 = 10;

    /// `content` bit: the position fields hold a measurement.
    pub const POSITION: u32 = 1 << 0;
    /// `content` bit: the velocity fields hold a measurement.
    pub const VELOCITY: u32 = 1 << 1;

    /// The name of a quality code, for messages and reports.
    pub fn quality_name(q: u32) -> &'static str {
        match q {
            NO_FIX => "no-fix",
            SINGLE_POINT => "single-point",
            SBAS => "sbas",
            RTK => "rtk",
            VISION => "vision",
            _ => "unknown",
        }
    }
}

/// One receiver epoch on the `gnss` topic: a position (and velocity) fix of the antenna with
/// its 1σ, or a "no fix" sample.
///
/// The receiver publishes one sample per epoch, fix or not, so the schedule of the topic is
/// fixed by its rate and latency; the header's `sim_time_ns` is when the sample is published
/// (the first truth sample at or after `valid_time_ns` + latency), `valid_time_ns` the instant
/// the fix describes.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, FromBytes, IntoBytes, Immutable, KnownLayout,
)]
#[type_name("strapsim::GnssSample")]
#[repr(C)]
pub struct GnssSample {
    pub header: SampleHeader,
    /// Simulation time in ns the fix is valid at (the epoch).
    pub valid_time_ns: i64,
    /// [`fix`] quality code (`NO_FIX`, `SINGLE_POINT`, `SBAS`, `RTK`, `VISION`).
    pub fix_quality: u32,
    /// Satellites used (0 without a fix, and for vision fixes).
    pub satellites: u32,
    /// [`fix`] `POSITION` | `VELOCITY` bits: which measurements the sample holds.
    pub content: u32,
    /// Always 0 (explicit padding).
    pub reserved: u32,
    /// Antenna latitude, rad (WGS84).
    pub lat_rad: f64,
    /// Antenna longitude, rad.
    pub lon_rad: f64,
    /// Antenna height above the ellipsoid, m.
    pub alt_m: f64,
    /// Antenna velocity w.r.t. Earth, NED, m/s.
    pub vel_ned_m_s: [f64; 3],
    /// 1σ of the position error along N, E, D, m (the receiver's own figure).
    pub pos_sigma_ned_m: [f64; 3],
    /// 1σ of the velocity error along N, E, D, m/s.
    pub vel_sigma_ned_m_s: [f64; 3],
}

impl GnssSample {
    pub fn has_position(&self) -> bool {
        self.content & fix::POSITION != 0
    }

    pub fn has_velocity(&self) -> bool {
        self.content & fix::VELOCITY != 0
    }
}

/// The realized error state of the IMU error model for one IMU sample (`imu/errors`, published
/// by the `imu` stage next to each `imu/raw` sample, same `seq` and time): what a filter's
/// sensor-error estimates are scored against.
///
/// Per triad (gyro in rad/s, accelerometer in m/s²), the bias in use over the sample's interval
/// and its parts (SPEC §4): `bias = bias_constant + bias_temperature + bias_gauss_markov +
/// bias_random_walk + bias_ramp` (to rounding: the parts are reported as the model holds them);
/// the scale-factor error in use (the factor is `1 + scale_factor`, temperature included); and
/// the sample's systematic error `error`: measured − true without the white noise, vibration,
/// clipping and quantization, i.e. `(S + S_T + M)·x + G·f + G2(f) + lever arm + bias`. A
/// filter that models the sensor errors as biases only estimates `error`; with neither scale
/// factor, misalignment nor g-sensitivity configured, `error` equals `bias`.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, FromBytes, IntoBytes, Immutable, KnownLayout,
)]
#[type_name("strapsim::ImuErrorsSample")]
#[repr(C)]
pub struct ImuErrorsSample {
    pub header: SampleHeader,
    pub gyro_bias_rad_s: [f64; 3],
    /// Fixed bias plus the run-to-run constant.
    pub gyro_bias_constant_rad_s: [f64; 3],
    pub gyro_bias_temperature_rad_s: [f64; 3],
    pub gyro_bias_gauss_markov_rad_s: [f64; 3],
    pub gyro_bias_random_walk_rad_s: [f64; 3],
    pub gyro_bias_ramp_rad_s: [f64; 3],
    pub gyro_scale_factor: [f64; 3],
    pub gyro_error_rad_s: [f64; 3],
    pub accel_bias_m_s2: [f64; 3],
    pub accel_bias_constant_m_s2: [f64; 3],
    pub accel_bias_temperature_m_s2: [f64; 3],
    pub accel_bias_gauss_markov_m_s2: [f64; 3],
    pub accel_bias_random_walk_m_s2: [f64; 3],
    pub accel_bias_ramp_m_s2: [f64; 3],
    pub accel_scale_factor: [f64; 3],
    pub accel_error_m_s2: [f64; 3],
    /// Sensor temperature, °C.
    pub temperature_c: f64,
}

/// The state of the loosely coupled filter after processing one `gnss` sample (`ekf/state`):
/// its sensor-error estimates, the innovation of the fix, and the 1σ of every state (with the
/// correlations inside the position, velocity and attitude blocks, for NEES).
///
/// The navigation errors themselves are fed back into the INS (closed loop), so the
/// navigation estimate is the `nav/aided` sample of the same time; the sigmas here are those of
/// its errors.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, FromBytes, IntoBytes, Immutable, KnownLayout,
)]
#[type_name("strapsim::EkfStateSample")]
#[repr(C)]
pub struct EkfStateSample {
    pub header: SampleHeader,
    /// The valid time of the fix processed, ns.
    pub valid_time_ns: i64,
    /// Its [`fix`] quality code.
    pub fix_quality: u32,
    /// [`fix`] `POSITION` | `VELOCITY` bits: the measurements this update used (0: none, the
    /// state was only propagated).
    pub updated: u32,
    /// Gyro bias estimate (measured − true), rad/s.
    pub gyro_bias_rad_s: [f64; 3],
    /// Accelerometer bias estimate, m/s².
    pub accel_bias_m_s2: [f64; 3],
    /// Estimate of the receiver's correlated position error (0 when not modelled), N/E/D, m.
    pub gnss_error_ned_m: [f64; 3],
    /// Position innovation (INS antenna position − fix) before the update, N/E/D, m.
    pub pos_innovation_ned_m: [f64; 3],
    /// Velocity innovation before the update, m/s.
    pub vel_innovation_ned_m_s: [f64; 3],
    /// Normalized innovation squared `νᵀ S⁻¹ ν` of the update (0 without one).
    pub nis: f64,
    /// 1σ of the position error, N/E/D, m.
    pub pos_sigma_ned_m: [f64; 3],
    /// 1σ of the velocity error, m/s.
    pub vel_sigma_ned_m_s: [f64; 3],
    /// 1σ of the attitude error ψ, N/E/D, rad.
    pub att_sigma_rad: [f64; 3],
    pub gyro_bias_sigma_rad_s: [f64; 3],
    pub accel_bias_sigma_m_s2: [f64; 3],
    /// 1σ of the receiver's correlated error (0 when not modelled), m.
    pub gnss_error_sigma_m: [f64; 3],
    /// Correlation coefficients of the position block: ρ_NE, ρ_ND, ρ_ED.
    pub pos_corr: [f64; 3],
    pub vel_corr: [f64; 3],
    pub att_corr: [f64; 3],
}

/// The fields of [`GnssSample`] after the header, for [`crate::describe`].
pub(crate) fn gnss_fields() -> Vec<FieldLayout> {
    vec![
        field!(GnssSample, valid_time_ns, "valid_time_ns", "i64"),
        field!(GnssSample, fix_quality, "fix_quality", "u32"),
        field!(GnssSample, satellites, "satellites", "u32"),
        field!(GnssSample, content, "content", "u32"),
        field!(GnssSample, reserved, "reserved", "u32"),
        field!(GnssSample, lat_rad, "lat_rad", "f64"),
        field!(GnssSample, lon_rad, "lon_rad", "f64"),
        field!(GnssSample, alt_m, "alt_m", "f64"),
        field!(GnssSample, vel_ned_m_s, "vel_ned_m_s", "f64[3]"),
        field!(GnssSample, pos_sigma_ned_m, "pos_sigma_ned_m", "f64[3]"),
        field!(GnssSample, vel_sigma_ned_m_s, "vel_sigma_ned_m_s", "f64[3]"),
    ]
}

/// The fields of [`ImuErrorsSample`] after the header.
pub(crate) fn imu_errors_fields() -> Vec<FieldLayout> {
    vec![
        field!(ImuErrorsSample, gyro_bias_rad_s, "gyro_bias_rad_s", "f64[3]"),
        field!(ImuErrorsSample, gyro_bias_constant_rad_s, "gyro_bias_constant_rad_s", "f64[3]"),
        field!(ImuErrorsSample, gyro_bias_temperature_rad_s, "gyro_bias_temperature_rad_s", "f64[3]"),
        field!(ImuErrorsSample, gyro_bias_gauss_markov_rad_s, "gyro_bias_gauss_markov_rad_s", "f64[3]"),
        field!(ImuErrorsSample, gyro_bias_random_walk_rad_s, "gyro_bias_random_walk_rad_s", "f64[3]"),
        field!(ImuErrorsSample, gyro_bias_ramp_rad_s, "gyro_bias_ramp_rad_s", "f64[3]"),
        field!(ImuErrorsSample, gyro_scale_factor, "gyro_scale_factor", "f64[3]"),
        field!(ImuErrorsSample, gyro_error_rad_s, "gyro_error_rad_s", "f64[3]"),
        field!(ImuErrorsSample, accel_bias_m_s2, "accel_bias_m_s2", "f64[3]"),
        field!(ImuErrorsSample, accel_bias_constant_m_s2, "accel_bias_constant_m_s2", "f64[3]"),
        field!(ImuErrorsSample, accel_bias_temperature_m_s2, "accel_bias_temperature_m_s2", "f64[3]"),
        field!(ImuErrorsSample, accel_bias_gauss_markov_m_s2, "accel_bias_gauss_markov_m_s2", "f64[3]"),
        field!(ImuErrorsSample, accel_bias_random_walk_m_s2, "accel_bias_random_walk_m_s2", "f64[3]"),
        field!(ImuErrorsSample, accel_bias_ramp_m_s2, "accel_bias_ramp_m_s2", "f64[3]"),
        field!(ImuErrorsSample, accel_scale_factor, "accel_scale_factor", "f64[3]"),
        field!(ImuErrorsSample, accel_error_m_s2, "accel_error_m_s2", "f64[3]"),
        field!(ImuErrorsSample, temperature_c, "temperature_c", "f64"),
    ]
}

/// The fields of [`EkfStateSample`] after the header.
pub(crate) fn ekf_state_fields() -> Vec<FieldLayout> {
    vec![
        field!(EkfStateSample, valid_time_ns, "valid_time_ns", "i64"),
        field!(EkfStateSample, fix_quality, "fix_quality", "u32"),
        field!(EkfStateSample, updated, "updated", "u32"),
        field!(EkfStateSample, gyro_bias_rad_s, "gyro_bias_rad_s", "f64[3]"),
        field!(EkfStateSample, accel_bias_m_s2, "accel_bias_m_s2", "f64[3]"),
        field!(EkfStateSample, gnss_error_ned_m, "gnss_error_ned_m", "f64[3]"),
        field!(EkfStateSample, pos_innovation_ned_m, "pos_innovation_ned_m", "f64[3]"),
        field!(EkfStateSample, vel_innovation_ned_m_s, "vel_innovation_ned_m_s", "f64[3]"),
        field!(EkfStateSample, nis, "nis", "f64"),
        field!(EkfStateSample, pos_sigma_ned_m, "pos_sigma_ned_m", "f64[3]"),
        field!(EkfStateSample, vel_sigma_ned_m_s, "vel_sigma_ned_m_s", "f64[3]"),
        field!(EkfStateSample, att_sigma_rad, "att_sigma_rad", "f64[3]"),
        field!(EkfStateSample, gyro_bias_sigma_rad_s, "gyro_bias_sigma_rad_s", "f64[3]"),
        field!(EkfStateSample, accel_bias_sigma_m_s2, "accel_bias_sigma_m_s2", "f64[3]"),
        field!(EkfStateSample, gnss_error_sigma_m, "gnss_error_sigma_m", "f64[3]"),
        field!(EkfStateSample, pos_corr, "pos_corr", "f64[3]"),
        field!(EkfStateSample, vel_corr, "vel_corr", "f64[3]"),
        field!(EkfStateSample, att_corr, "att_corr", "f64[3]"),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aided_payloads_have_their_documented_sizes() {
        assert_eq!(size_of::<GnssSample>(), 40 + 8 + 16 + 12 * 8);
        assert_eq!(size_of::<ImuErrorsSample>(), 40 + 49 * 8);
        assert_eq!(size_of::<EkfStateSample>(), 40 + 8 + 8 + 43 * 8);
    }
}
