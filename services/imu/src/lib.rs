//! strapsim-imu: IMU error injection, the sensor model of SPEC §4 (chapter eq. 3.2–3.16) for
//! both triads, reproducible from one seed.
//!
//! [`ImuErrorModel::step`] turns an ideal interval-average sample (SPEC §1) into a measured one,
//! [`ImuErrorModel::step_with_errors`] also returns the error terms it applied (the
//! `imu/errors` sample a filter is scored against, [`strapsim_protocol::ImuErrorsSample`]);
//! [`ImuStage`] is the same model as a [`strapsim_protocol::Stage`] (imu/ideal → imu/raw and
//! imu/errors, 1:1), with the temperature taken from the configured profile. Pure: no clocks, no I/O; the same code
//! runs offline (`strapsim imu`) and live.
//!
//! ```
//! use strapsim_imu::{ImuConfig, ImuErrorModel};
//! use strapsim_protocol::{ImuSample, SampleHeader};
//!
//! let cfg = ImuConfig::parse("imu.toml", "preset = \"adis16465\"\n[gyro]\nrange_deg_s = 500\n")?;
//! let mut model = ImuErrorModel::new(&cfg, 7, 100.0)?;
//! let ideal = ImuSample { header: SampleHeader::new(0, 10_000_000), accel_m_s2: [0.0, 0.0, -9.8], ..Default::default() };
//! let raw = model.process(&ideal);
//! assert_ne!(raw.gyro_rad_s, ideal.gyro_rad_s);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Wiring it into a scenario and the live chain
//!
//! - Scenario: add `imu: Option<ImuSpec>` to the scenario's serde struct (so `[imu]`,
//!   `[imu.gyro]`, `[imu.temperature]` parse with spans) and validate it with
//!   [`ImuConfig::from_spec`]`(&src, &spec, "imu")`; errors then name `imu.gyro.arw_deg_sqrt_h`.
//!   No `[imu]` table: [`ImuConfig::default()`] (an ideal IMU). Parser errors (wrong shape)
//!   name their key too: `strapsim_config::Source::parse` takes it from the file text.
//! - Live stage: [`ImuStage::new`]`(&cfg, scenario.seed, scenario.imu_rate_hz)` is a
//!   `Stage<In = ImuSample, Out = Either<ImuSample, ImuErrorsSample>>` (imu/ideal → imu/raw
//!   and imu/errors, 1:1, no delay); it sets
//!   [`strapsim_protocol::flags::SATURATED`] on clipped samples, and
//!   [`ImuStage::saturation`] gives the counts for the run's report.
//! - Calibration: [`ImuSpec::calibration`] names a calibration file ([`Calibration::read`]);
//!   [`ImuStage::with_compensation`] makes the stage emit the compensated sensor (see
//!   [`calibration`]). `strapsim calibrate` (the `strapsim-calibrate` crate) writes such files.
//!
//! # Where each part of SPEC §4 lives
//!
//! | SPEC §4 / chapter | item |
//! |---|---|
//! | gyro model (3.4): S_g, M_g, G_g, G2(f), b_g | [`model`] (`step`), [`GyroConfig`] |
//! | accelerometer model (3.6), CG offset / lever arm (3.7, full form) | [`model`], [`AccelConfig`] |
//! | fixed, run-to-run, temperature-dependent parts (§3.3, 3.2, 3.3) | [`TriadConfig`], [`TemperatureProfile`] |
//! | white noise, random walk, Gauss–Markov (3.9–3.16), exact for the interval average | [`process`] |
//! | rate ramp, quantization, range, vibration | [`model`] |
//! | random streams per (seed, triad, axis, term), normal variates | [`rng`] |
//! | config keys, their units and ranges, one row per quantity | [`quantities`] |
//! | the TOML-level config, read by those rows | [`spec`] |
//! | the unit factors, the conversion table | [`units`] (`docs/imu-units.md`) |
//! | validation, presets + overrides | [`ImuConfig::from_spec`], [`presets`] |
//! | calibration files and their compensation (`strapsim calibrate`) | [`calibration`] |
//!
//! # Declaring a quantity, adding a preset
//!
//! The config keys are data. A quantity is one row of [`quantities::TRIAD`] (`[gyro]` and
//! `[accel]`) or [`quantities::VIBRATION_TERM`] (their `[[vibration]]` terms): what errors
//! call it, the field it fills (which fixes its shape: per axis, 3×3, one number), its range,
//! and the keys that spell it for the gyro and for the accelerometer, each with its factor to
//! SI from [`units`]. The parser and the validation read every table through those rows, so a
//! new spelling is a `(key, factor)` in its row and a line in `docs/imu-units.md` (a test holds
//! the two to each other); a new field also needs its place in [`TriadConfig`], [`GyroConfig`]
//! or [`AccelConfig`] and in `Partial::triad` / `ImuPartial::finish` (`config.rs`).
//! A preset is an IMU TOML file in `services/imu/presets/` and a row of [`PRESETS`]; it is read
//! like a user's file.
//!
//! # Reproducibility
//!
//! Every stochastic term of every axis has its own xoshiro256++ stream keyed by (seed, triad,
//! axis, term) ([`rng`]), so enabling a term or an axis never changes another's variates. All
//! arithmetic is IEEE-754 double precision without fused operations, and the transcendental
//! functions come from the `libm` crate (pure Rust), not the platform's C library: the same seed
//! gives bit-identical output on every platform.
//!
//! # Not modelled
//!
//! - Scale-factor nonlinearity and asymmetry (the output is linear in the input apart from
//!   G2 and the lever arm), and g-dependent scale factor.
//! - Higher-order Gauss–Markov or flicker (1/f) noise: the bias-instability floor is one
//!   first-order Gauss–Markov process per axis, whose Allan deviation is a hump, not a flat
//!   floor; several processes with spread τ would widen it.
//! - Sensor bandwidth and anti-aliasing filters (the white noise is white up to Nyquist), and
//!   the vibration's coupling into other errors (vibration rectification, sculling of the sensor).
//! - Temperature gradients and hysteresis (only the temperature, through polynomials in ΔT),
//!   and thermal transients of the sensor itself (the profile is the sensor's temperature).
//! - Time-varying misalignment (body flexure), magnetometers, time-stamp jitter and latency.
//! - Clipping inside an interval: the range clips the interval average.

pub mod calibration;
pub mod config;
pub mod model;
pub mod presets;
pub mod process;
pub mod quantities;
pub mod rng;
pub mod spec;
pub mod units;

pub use calibration::{Calibration, Compensation, TriadCalibration};
pub use config::{
    AccelConfig, GyroConfig, ImuConfig, Quantization, REFERENCE_TEMPERATURE_C, TemperatureProfile,
    TriadConfig, Vibration,
};
pub use model::{ImuErrorModel, ImuStage, ModelError, SaturationCounts};
pub use presets::{PRESETS, Preset};
pub use spec::ImuSpec;
