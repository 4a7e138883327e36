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
    fn every_factor_has_the_value_of_its_definition() {
        let cases = [
            ("1 rad in °", DEG_PER_RAD * DEG, 1.0),
            ("1 rad in °", DEG_PER_RAD, 57.295_779_513_082_32),
            ("°/√h", DEG_SQRT_H, PI / 180.0 / 60.0),
            // 1 °/√h: after 1 h the angle σ is 1°, i.e. N·√3600 s = 1° → N = 1°/60 per √s.
            ("°/√h over an hour", DEG_SQRT_H * 3600f64.sqrt(), DEG),
            // MPU-6050: 0.005 (°/s)/√Hz = 0.3 °/√h.
            ("(°/s)/√Hz as ARW", 0.005 * DEG_S_SQRT_HZ, 0.3 * DEG_SQRT_H),
            ("(°/s)/√Hz", DEG_S_SQRT_HZ, 60.0 * DEG_SQRT_H),
            ("(°/h)/√Hz", DEG_H_SQRT_HZ, DEG_S_SQRT_HZ / 3600.0),
            // 400 µg/√Hz = 3.92266e-3 (m/s²)/√Hz: standard gravity.
            ("µg/√Hz", 400.0 * UG_SQRT_HZ, 3.92266e-3),
            ("mg", MG, 9.80665e-3),
            ("µg", UG, 9.80665e-6),
            // 0.06 (m/s)/√h = 1e-3 (m/s²)/√Hz.
            ("(m/s)/√h", 0.06 * M_S_SQRT_H, 1e-3),
            // 1 (°/h)/√h = (π/180)/3600 rad/s per 60 √s. Kalibr's rad/s²/√Hz and MATLAB's
            // (rad/s)·√Hz are both rad·s^−1.5: factor 1 (rad/s² · √s = rad/s · 1/√s).
            ("(°/h)/√h", DEG_H_SQRT_H, PI / 180.0 / 3600.0 / 60.0),
            // The chapter's accelerometer RRW 4.5 (m/s/h)/√h.
            ("(m/s/h)/√h", 4.5 * M_S_H_SQRT_H, 4.5 / 216_000.0),
            ("°/h", DEG_H, PI / 180.0 / 3600.0),
            ("°/h over an hour", DEG_H * 3600.0, DEG),
            ("°/s", DEG_S, PI / 180.0),
            ("the chapter's accelerometer bias, mg", 1.0294 * MG, 1.0294e-3 * 9.80665),
            ("°/h²", DEG_H2, PI / 180.0 / 3600.0 / 3600.0),
            ("(m/s)/h²", 1.5 * M_S_H2, 1.5 / 12_960_000.0),
            // MPU-6050: 0.1 (°/s)/g.
            ("(°/s)/g", 0.1 * DEG_S_G * G0, 0.1 * DEG),
            ("(°/h)/g", DEG_H_G * G0, DEG_H),
            ("(°/h)/g²", DEG_H_G2 * G0 * G0, DEG_H),
            ("(°/s)/g²", DEG_S_G2 * G0 * G0, DEG_S),
            // IEEE Std 952: Q = LSB/√12.
            ("√12", SQRT_12, 12f64.sqrt()),
            ("″", ARCSEC, PI / 180.0 / 3600.0),
        ];
        for (unit, got, want) in cases {
            assert!(close(got, want), "{unit}: {got:e}, not {want:e}");
        }
    }

    #[test]
    fn standard_gravity_and_decimal_factors_are_exact() {
        let cases = [
            (G0, 9.80665),
            (PPM, 1e-6),
            (PCT, 1e-2),
            (MRAD, 1e-3),
            (URAD, 1e-6),
            (MM_S, 1e-3),
            (HOUR, 3600.0),
            (SQRT_HOUR, 60.0),
            (ARCSEC_PER_DEG, 3600.0),
        ];
        for (got, want) in cases {
            assert_eq!(got, want);
        }
    }

    #[test]
    fn the_chapters_quantization_q_in_arcsec_is_its_figure_in_degrees() {
        // Q = 5.4e-4″ is 1.5e-7° (its section 3.11); as an LSB that is 1.87e-3″.
        assert!((5.4e-4 * ARCSEC / (1.5e-7 * DEG) - 1.0).abs() < 1e-14);
    }
}
