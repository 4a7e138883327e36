//! The built-in presets: each reads and validates, and carries the figures of its source.

use strapsim_imu::ImuConfig;
use strapsim_imu::presets::{PRESETS, find};
use strapsim_imu::units::*;

#[test]
fn every_preset_parses_and_validates() {
    for p in PRESETS {
        let c = ImuConfig::preset(p.name).unwrap_or_else(|| panic!("{}", p.name));
        assert_ne!(c, ImuConfig::default(), "{} models nothing", p.name);
    }
    assert!(find("nope").is_none());
}

#[test]
fn chapter3_carries_the_tables_with_their_caveats() {
    let c = ImuConfig::preset("chapter3").unwrap();
    let g = &c.gyro.triad;
    assert_eq!(g.bias, [0.15 * DEG_H, 0.09 * DEG_H, 0.12 * DEG_H]);
    assert!((g.scale_factor[0] - 0.0294).abs() < 1e-15);
    assert_eq!(g.misalignment[1], [0.0157 * DEG, 0.0, 0.0157 * DEG]);
    assert_eq!(c.gyro.g_sensitivity[2][2], 0.125 * DEG_H_G);
    assert_eq!(c.gyro.g2_sensitivity, [0.42 * DEG_H_G2; 3]);
    assert_eq!(c.accel.triad.bias, [1.0294 * MG, 1.0137 * MG, 0.9838 * MG]);
    assert_eq!(c.accel.triad.rate_random_walk, [4.5 * M_S_H_SQRT_H, 4.0 * M_S_H_SQRT_H, 1.5 * M_S_H_SQRT_H]);
    assert_eq!(c.temperature, strapsim_imu::TemperatureProfile::Constant { c: 25.0 });
}

#[test]
fn chapter3_temperature_drifts_match_the_chapter_over_minus_25_to_70_c() {
    // Largest |drift| over the chapter's range, on a 0.1 °C grid: the x axis reaches the
    // reported figure at 70 °C (to the 6 significant digits of the coefficients).
    let c = ImuConfig::preset("chapter3").unwrap();
    let peak = |poly: &[[f64; 3]; 3]| {
        (0..=950)
            .map(|k| -50.0 + 0.1 * k as f64)
            .map(|dt| {
                poly.iter()
                    .map(|p| (p[0] * dt + p[1] * dt * dt + p[2] * dt * dt * dt).abs())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max)
    };
    let close = |a: f64, b: f64| (a / b - 1.0).abs() < 1e-5;
    assert!(
        close(peak(&c.gyro.triad.bias_temp_poly), 2.5 * DEG),
        "{}",
        peak(&c.gyro.triad.bias_temp_poly) / DEG
    );
    assert!(close(peak(&c.accel.triad.bias_temp_poly), 0.5));
    assert!(close(peak(&c.gyro.triad.scale_factor_temp_poly), 0.12));
    assert!(close(peak(&c.accel.triad.scale_factor_temp_poly), 0.04));
}

#[test]
fn datasheet_presets_carry_their_headline_figures() {
    let m = ImuConfig::preset("mpu6050").unwrap();
    assert_eq!(m.gyro.triad.white_noise, [0.005 * DEG; 3]);
    assert_eq!(m.accel.triad.white_noise, [400.0 * UG; 3]);
    assert_eq!(m.gyro.triad.range, [250.0 * DEG; 3]);
    let a = ImuConfig::preset("adis16465").unwrap();
    assert_eq!(a.gyro.triad.white_noise, [0.15 * DEG_SQRT_H; 3]);
    assert_eq!(a.gyro.triad.bias_instability, [2.0 * DEG_H; 3]);
    assert_eq!(a.accel.triad.bias_instability, [3.6 * UG; 3]);
    let e = ImuConfig::preset("adis16448-euroc").unwrap();
    assert_eq!(e.gyro.triad.white_noise, [1.6968e-4; 3]);
    assert_eq!(e.accel.triad.rate_random_walk, [3.0e-3; 3]);
    let n = ImuConfig::preset("hg9900").unwrap();
    assert_eq!(n.gyro.triad.white_noise, [0.002 * DEG_SQRT_H; 3]);
}
