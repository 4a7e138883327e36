//! Built-in IMU presets: the chapter's sensor and real units, each named after its source.
//!
//! Presets are data: [`PRESETS`] lists each with its grade and source, and its numbers are an
//! IMU TOML file `services/imu/presets/NAME.toml` (embedded in the binary), which
//! [`ImuConfig::preset`](crate::ImuConfig::preset) reads like a user's file. `preset = "NAME"` in
//! a config starts from it and every key given beside it overrides one quantity.
//! `strapsim presets NAME` prints the file. A new preset is a file there and a row here.
//!
//! Reading datasheets, the same way for every preset:
//! - an "in-run bias stability" / "bias instability" is taken as σ_B of the Gauss–Markov bias
//!   (SPEC §4). Note that such a process's Allan deviation peaks at ≈ 0.62 σ_B (near T ≈ 1.9 τ),
//!   while IEEE 952 reads a flat floor of 0.664 B: the simulated floor is ≈ 7 % below the
//!   datasheet figure. τ is never on a datasheet: every τ is ASSUMED (100 s for MEMS,
//!   300 s tactical);
//! - a ±limit is read as 3σ: a run-to-run bias gets σ = limit/3, a fixed error (scale factor,
//!   misalignment, temperature coefficient) the value limit/3 with the signs (+, −, +) per axis
//!   (or the matching pattern of a matrix), so that the preset is one plausible unit;
//! - a "1σ" figure is used as σ as it stands;
//! - a value the source does not give is left out, or, where the preset would be unrealistic
//!   without it, set and marked ASSUMED in the file.
//!
//! Every preset runs at a constant 25 °C unless the config sets a `[temperature]` profile, so
//! temperature coefficients only act when asked for.
//!
//! # The presets and their sources
//!
//! - `chapter3`: the chapter's MEMS IMU, SPEC §4 (§3.5–3.11, tables 3.1–3.4, eq. 3.4–3.8 of the
//!   source chapter), every term of its list "Angle (Velocity) Random Walk, Bias Stability, Rate
//!   Random Walk, Drift Rate Ramp, Exponentially Correlated (Markov) Noise" (§3.7). The TOML file
//!   gives each value's source line by line; in short:
//!   Gyro (table 3.1): bias 0.15 / 0.09 / 0.12 °/h; scale factor 1.0294 / 1.0137 / 0.9838 (total
//!   factors); misalignment 0.0024 / 0.0157 / 0.0100° (one per gyro: both off-diagonal entries of
//!   its row); g-sensitivity 0.129 / 0.192 / 0.125 (°/h)/g (diagonal; the unit is not printed);
//!   g²-sensitivity 0.42 (°/h)/g². Table 3.3: quantization Q 5.4e-4 / 4.32e-4 / 3.6e-5″ (Allan
//!   Q, so the LSB is √12 Q); ARW 5e-4 / 6e-5 / 2.7e-5 °/√h. ASSUMED (named by the chapter, no
//!   figure): bias stability = exponentially correlated bias (eq. 3.15/3.16, one Gauss–Markov
//!   process) σ_B 0.005 °/h, τ 100 s; rate random walk 0.01 (°/h)/√h. No gyro ramp (the chapter
//!   reads the ramp on the Z accelerometer only).
//!   Accelerometer (table 3.2): bias 1.0294 / 1.0137 / 0.9838 — printed as "g", a repeat of the
//!   gyro scale factors, taken as mg (SPEC §4); scale factor 1.0021 / 1.0008 / 0.9998;
//!   misalignment 0.0188 / −0.0146 / 0.0160°. Table 3.4: VRW 1.5e-5 / 1.5e-3 / 1.5e-3 (m/s)/√h;
//!   RRW 4.5 / 4 / 1.5 (m/s/h)/√h; quantization 5.4e-5 / 1.26e-3 / 9e-5 "m/h", read as Allan Q
//!   in m/h. §3.11 c: drift rate ramp 1.5 m/s/h² on Z (x, y: none given). ASSUMED: σ_B 10 µg,
//!   τ 100 s (below the table 3.4 RRW on every axis).
//!   Temperature-based drift (eq. 3.2 with the fits 3.5, 3.8; T in °C): the fits lost their
//!   signs in print; ASSUMED signs: the leading term as printed, the others minimising the drift
//!   over −25…70 °C (`Tb_z = 0.0005T² − 0.0425T + 1.0268` reaches 2.40 °/s, the chapter's
//!   "2.5 deg/s"); gyro fits in °/s, accelerometer fits in mg (in m/s² they would drift
//!   5.7–22 m/s², against the chapter's 0.5 m/s²). Each fit's value at 25 °C is b(t0) (removed,
//!   figure 3.3); the rest is stored re-expanded in ΔT = T − 25 °C. Scale factor over
//!   temperature (eq. 3.3): no fit printed; ASSUMED ΔT shape reaching figure 3.2's 0.12 (gyro) /
//!   0.04 (accelerometer) on x at 70 °C, y and z ×(−0.8) and ×0.6. Like the chapter's fits they
//!   hold for −25…70 °C; outside that range they extrapolate.
//! - `mpu6050`: InvenSense MPU-6050 (consumer MEMS), Product Specification PS-MPU-6000A-00
//!   rev. 3.4, at ±250 °/s and ±2 g. Gyro: rate noise spectral density 0.005 (°/s)/√Hz
//!   (= 0.3 °/√h); 131 LSB/(°/s); sensitivity tolerance ±3 %; cross-axis ±2 %; initial ZRO
//!   tolerance ±20 °/s; ZRO variation over −40…85 °C ±20 °/s; scale-factor variation over
//!   temperature ±2 %; linear acceleration sensitivity 0.1 (°/s)/g. Accelerometer: 400 µg/√Hz;
//!   16384 LSB/g; initial calibration tolerance ±3 %; cross-axis ±2 %; zero-g tolerance ±50 mg
//!   (x, y), ±80 mg (z); zero-g change over 0…70 °C ±35 / ±60 mg; sensitivity change
//!   ±0.02 %/°C. ASSUMED (the datasheet has none): bias instability 20 °/h and 60 µg, τ = 100 s.
//! - `adis16465`: Analog Devices ADIS16465-1 (industrial MEMS), data sheet features: 2 °/h
//!   in-run bias stability, 0.15 °/√h ARW, ±0.05° axis-to-axis misalignment, ±125 °/s;
//!   accelerometers ±8 g, 3.6 µg in-run bias stability. ASSUMED: VRW 0.012 (m/s)/√h (recalled
//!   from the datasheet's table, not verified), τ = 100 s.
//! - `adis16448-euroc`: Analog Devices ADIS16448 (industrial MEMS) as published with the EuRoC
//!   MAV dataset (Kalibr parameters): gyro 1.6968e-4 rad/s/√Hz, bias random walk
//!   1.9393e-5 rad/s²/√Hz; accelerometer 2.0e-3 m/s²/√Hz, 3.0e-3 m/s³/√Hz. Ranges ±1000 °/s and
//!   ±18 g from the ADIS16448 data sheet (recalled). The EuRoC figures are inflated against the
//!   datasheet on purpose (for filter tuning).
//! - `stim300`: Safran Sensonor STIM300 (tactical-grade MEMS), data sheet as cited by
//!   NavToolkit: gyro bias instability 0.5 °/h, ARW 0.15 °/√h, scale-factor accuracy ±500 ppm,
//!   misalignment 1 mrad, g-sensitivity 1 (°/h)/g, ±400 °/s; accelerometer (10 g) bias
//!   instability 0.05 mg, VRW 0.06 (m/s)/√h, scale factor ±300 ppm, bias on/off ±0.75 mg,
//!   misalignment 1 mrad. ASSUMED: τ = 300 s.
//! - `hg1700`: Honeywell HG1700 (tactical-grade RLG), brochure, 1σ: gyro bias 1 °/h, ARW
//!   0.125 °/√h; accelerometer bias 1 mg, VRW 0.065 ft/s/√h. Biases are taken as run-to-run
//!   constants.
//! - `hg9900`: Honeywell HG9900 (navigation-grade RLG), brochure, 1σ: gyro bias 0.0035 °/h, ARW
//!   0.002 °/√h, scale factor 5 ppm; accelerometer bias 25 µg, scale factor 100 ppm. ASSUMED:
//!   accelerometer white noise 10 µg/√Hz (the brochure lists none).

/// A built-in preset.
#[derive(Debug, Clone, Copy)]
pub struct Preset {
    pub name: &'static str,
    /// consumer MEMS, industrial MEMS, tactical, navigation, or the chapter's.
    pub grade: &'static str,
    /// Where the numbers come from.
    pub source: &'static str,
    /// The preset as an IMU TOML file.
    pub toml: &'static str,
}

/// A row of [`PRESETS`]: its numbers are the file `presets/NAME.toml`.
macro_rules! preset {
    ($name:literal, $grade:literal, $source:literal) => {
        Preset {
            name: $name,
            grade: $grade,
            source: $source,
            toml: include_str!(concat!("../presets/", $name, ".toml")),
        }
    };
}

/// Every preset (see the module docs for what each takes from its source).
pub const PRESETS: &[Preset] = &[
    preset!(
        "chapter3",
        "the chapter's low-grade MEMS",
        "source chapter tables 3.1-3.4, eq. 3.5/3.8 (SPEC §4 caveats)"
    ),
    preset!("mpu6050", "consumer MEMS", "InvenSense PS-MPU-6000A-00 rev 3.4"),
    preset!("adis16465", "industrial MEMS", "Analog Devices ADIS16465 data sheet (-1 model)"),
    preset!("adis16448-euroc", "industrial MEMS", "EuRoC MAV dataset imu0 (Kalibr), ADIS16448"),
    preset!("stim300", "tactical MEMS", "Safran Sensonor STIM300 data sheet"),
    preset!("hg1700", "tactical RLG", "Honeywell HG1700 brochure (1 sigma)"),
    preset!("hg9900", "navigation RLG", "Honeywell HG9900 brochure (1 sigma)"),
];

/// The preset called `name`.
pub fn find(name: &str) -> Option<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name)
}

/// Every preset's name.
pub fn names() -> Vec<&'static str> {
    PRESETS.iter().map(|p| p.name).collect()
}

/// The message for a preset `name` that does not exist (it lists the presets there are).
pub fn unknown(name: &str) -> String {
    format!("unknown preset `{name}` (presets: {})", names().join(", "))
}
