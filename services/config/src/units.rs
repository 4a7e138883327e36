//! The unit factors of the whole workspace, one definition each: a datasheet unit as the factor
//! that turns a value in it into SI (`value_si = value · FACTOR`), for config keys
//! (`strapsim_imu`) and for reports that show SI values in datasheet units (`strapsim_analysis`,
//! which builds its display factors from these, [`DEG_PER_RAD`] among them). Which IMU config key
//! uses which factor, and the conventions (g = 9.80665 m/s², √h = 60 √s), is the table of
//! `docs/imu-units.md`, shown in `strapsim_imu::units`.

use core::f64::consts::PI;

/// Standard gravity, m/s² (the "g" of every datasheet unit).
pub const G0: f64 = 9.806_65;
/// 1° in rad.
pub const DEG: f64 = PI / 180.0;
/// 1 rad in °: the factor of an SI angle shown in degrees.
pub const DEG_PER_RAD: f64 = 180.0 / PI;
/// Arcseconds in a degree.
pub const ARCSEC_PER_DEG: f64 = 3600.0;
/// 1″ in rad.
pub const ARCSEC: f64 = DEG / ARCSEC_PER_DEG;
/// 1 h in s.
pub const HOUR: f64 = 3600.0;
/// √(1 h) in √s.
pub const SQRT_HOUR: f64 = 60.0;
/// √12: the LSB of a quantizer whose Allan coefficient is Q is √12·Q (IEEE Std 952, Q = LSB/√12).
pub const SQRT_12: f64 = 3.464_101_615_137_754_6;

/// °/h → rad/s.
pub const DEG_H: f64 = DEG / HOUR;
/// °/s → rad/s.
pub const DEG_S: f64 = DEG;
/// ARW °/√h → rad/√s.
pub const DEG_SQRT_H: f64 = DEG / SQRT_HOUR;
/// (°/s)/√Hz → rad/√s.
pub const DEG_S_SQRT_HZ: f64 = DEG;
/// (°/h)/√Hz → rad/√s.
pub const DEG_H_SQRT_HZ: f64 = DEG / HOUR;
/// RRW (°/h)/√h → rad/s/√s.
pub const DEG_H_SQRT_H: f64 = DEG / HOUR / SQRT_HOUR;
/// Rate ramp °/h² → rad/s².
pub const DEG_H2: f64 = DEG / (HOUR * HOUR);
/// (°/h)/g → (rad/s)/(m/s²).
pub const DEG_H_G: f64 = DEG_H / G0;
/// (°/s)/g → (rad/s)/(m/s²).
pub const DEG_S_G: f64 = DEG_S / G0;
/// (°/h)/g² → (rad/s)/(m/s²)².
pub const DEG_H_G2: f64 = DEG_H / (G0 * G0);
/// (°/s)/g² → (rad/s)/(m/s²)².
pub const DEG_S_G2: f64 = DEG_S / (G0 * G0);

/// mg → m/s².
pub const MG: f64 = 1e-3 * G0;
/// µg → m/s².
pub const UG: f64 = 1e-6 * G0;
/// VRW (m/s)/√h → (m/s²)/√Hz.
pub const M_S_SQRT_H: f64 = 1.0 / SQRT_HOUR;
/// µg/√Hz → (m/s²)/√Hz.
pub const UG_SQRT_HZ: f64 = UG;
/// Accelerometer RRW (m/s/h)/√h → (m/s²)/√s.
pub const M_S_H_SQRT_H: f64 = 1.0 / (HOUR * SQRT_HOUR);
/// Accelerometer rate ramp (m/s)/h² → m/s³.
pub const M_S_H2: f64 = 1.0 / (HOUR * HOUR);

/// ppm → fraction.
pub const PPM: f64 = 1e-6;
/// % → fraction.
pub const PCT: f64 = 1e-2;
/// mrad → rad.
pub const MRAD: f64 = 1e-3;
/// µrad → rad.
pub const URAD: f64 = 1e-6;
/// mm/s → m/s.
pub const MM_S: f64 = 1e-3;

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative comparison to 4 ulp: every factor is a product of a few correctly rounded terms.
    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 4.0 * f64::EPSILON * a.abs().max(b.abs())
    }

    #[test]
    fn one_rad_is_180_over_pi_deg() {
        assert!(close(DEG_PER_RAD * DEG, 1.0));
        assert!(close(DEG_PER_RAD, 57.295_779_513_082_32));
    }

    #[test]
    fn one_deg_per_root_hour_is_pi_over_180_over_60_rad_per_root_second() {
        assert!(close(DEG_SQRT_H, PI / 180.0 / 60.0));
        // 1 °/√h: after 1 h the angle σ is 1°, i.e. N·√3600 s = 1° → N = 1°/60 per √s.
        assert!(close(DEG_SQRT_H * 3600f64.sqrt(), DEG));
    }

    #[test]
    fn noise_density_in_deg_s_per_root_hz_is_arw_in_deg_per_root_hour_over_60() {
        // MPU-6050: 0.005 (°/s)/√Hz = 0.3 °/√h.
        assert!(close(0.005 * DEG_S_SQRT_HZ, 0.3 * DEG_SQRT_H));
        assert!(close(DEG_S_SQRT_HZ, 60.0 * DEG_SQRT_H));
        assert!(close(DEG_H_SQRT_HZ, DEG_S_SQRT_HZ / 3600.0));
    }

    #[test]
    fn micro_g_per_root_hz_uses_standard_gravity() {
        assert_eq!(G0, 9.80665);
        // 400 µg/√Hz = 3.92266e-3 (m/s²)/√Hz.
        assert!(close(400.0 * UG_SQRT_HZ, 3.92266e-3));
        assert!(close(MG, 9.80665e-3));
        assert!(close(UG, 9.80665e-6));
    }

    #[test]
    fn vrw_in_m_s_per_root_hour_is_noise_density_times_60() {
        // 0.06 (m/s)/√h = 1e-3 (m/s²)/√Hz.
        assert!(close(0.06 * M_S_SQRT_H, 1e-3));
    }

    #[test]
    fn rate_random_walk_units_convert_to_rad_per_s_per_root_s() {
        // 1 (°/h)/√h = (π/180)/3600 rad/s per 60 √s.
        assert!(close(DEG_H_SQRT_H, PI / 180.0 / 3600.0 / 60.0));
        // The chapter's accelerometer RRW 4.5 (m/s/h)/√h.
        assert!(close(4.5 * M_S_H_SQRT_H, 4.5 / 216_000.0));
        // Kalibr's rad/s²/√Hz and MATLAB's (rad/s)·√Hz are both rad·s^−1.5: factor 1, nothing to
        // convert (the dimension check: rad/s² · √s = rad/s · 1/√s).
    }

    #[test]
    fn bias_units_convert_to_si() {
        assert!(close(DEG_H, PI / 180.0 / 3600.0));
        assert!(close(1.0 * DEG_H * 3600.0, DEG));
        assert!(close(DEG_S, PI / 180.0));
        assert!(close(1.0294 * MG, 1.0294e-3 * 9.80665));
    }

    #[test]
    fn rate_ramps_convert_to_si() {
        assert!(close(DEG_H2, PI / 180.0 / 3600.0 / 3600.0));
        assert!(close(1.5 * M_S_H2, 1.5 / 12_960_000.0));
    }

    #[test]
    fn g_sensitivities_divide_by_standard_gravity() {
        // MPU-6050: 0.1 (°/s)/g.
        assert!(close(0.1 * DEG_S_G * G0, 0.1 * DEG));
        assert!(close(DEG_H_G * G0, DEG_H));
        assert!(close(DEG_H_G2 * G0 * G0, DEG_H));
        assert!(close(DEG_S_G2 * G0 * G0, DEG_S));
    }

    #[test]
    fn dimensionless_factors() {
        assert_eq!(PPM, 1e-6);
        assert_eq!(PCT, 1e-2);
        assert_eq!(MRAD, 1e-3);
        assert_eq!(URAD, 1e-6);
        assert_eq!(MM_S, 1e-3);
    }

    #[test]
    fn allan_quantization_coefficient_is_lsb_over_root_12() {
        assert!(close(SQRT_12, 12f64.sqrt()));
        assert!(close(ARCSEC, PI / 180.0 / 3600.0));
        // The chapter's Q = 5.4e-4″ is 1.5e-7° (its section 3.11); as an LSB that is 1.87e-3″.
        assert!((5.4e-4 * ARCSEC / (1.5e-7 * DEG) - 1.0).abs() < 1e-14);
    }
}
