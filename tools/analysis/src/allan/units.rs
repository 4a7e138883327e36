//! The one table of units for Allan noise coefficients: SI (what strapsim computes in) and the
//! datasheet units users compare with (IEEE Std 952 annex C; chapter §3.8.2).
//!
//! | term | gyro SI | gyro datasheet | factor | accel SI | accel datasheet | factor |
//! |---|---|---|---|---|---|---|
//! | Q quantization | rad | arcsec | 180/π · 3600 | m/s | m/s | 1 |
//! | N angle / velocity random walk | rad/√s (= rad/s/√Hz) | deg/√h | 180/π · 60 | m/s/√s (= m/s²/√Hz) | m/s/√h | 60 |
//! | B bias instability | rad/s | deg/h | 180/π · 3600 | m/s² | µg | 1e6 / g0 |
//! | K rate / acceleration random walk | rad/s/√s | deg/h/√h | 180/π · 3600 · 60 | m/s²/√s | m/s/h/√h | 3600 · 60 |
//! | R rate ramp | rad/s² | deg/h² | 180/π · 3600² | m/s³ | µg/h | 1e6 / g0 · 3600 |
//! | σ(τ) curve | rad/s | deg/h | 180/π · 3600 | m/s² | µg | 1e6 / g0 |
//!
//! `value_datasheet = value_si · factor`; g0 = 9.80665 m/s² (standard gravity, the µg of
//! datasheets). Since √s = √h / 60, a value in x/√s is 60 times larger in x/√h:
//! 1 rad/√s = 60 rad/√h (≈ 3437.7 deg/√h); 1 rad/s/√s = 3600 · 60 rad/h/√h.
//! The factors are built from [`strapsim_config::units`], the units module the IMU config
//! converts with (`DEG_PER_RAD` = 180/π, `ARCSEC_PER_DEG`, `HOUR` = 3600 s, `SQRT_HOUR` = 60 √s,
//! `G0`).

use strapsim_config::units::{ARCSEC_PER_DEG, DEG_PER_RAD, G0, HOUR, SQRT_HOUR};

use super::Term;

/// What a column measures, from its protocol name (`gyro_*`, `accel_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorKind {
    Gyro,
    Accel,
}

impl SensorKind {
    /// The kind of a protocol column name, if it is a sensor column.
    pub fn of_column(name: &str) -> Option<SensorKind> {
        if name.starts_with("gyro_") {
            Some(SensorKind::Gyro)
        } else if name.starts_with("accel_") {
            Some(SensorKind::Accel)
        } else {
            None
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            SensorKind::Gyro => "gyro",
            SensorKind::Accel => "accel",
        }
    }

    /// Unit of a coefficient of `term`, SI.
    pub fn si(self, term: Term) -> Unit {
        let (gyro, accel) = match term {
            Term::Quantization => ("rad", "m/s"),
            Term::RandomWalk => ("rad/√s", "m/s/√s"),
            Term::BiasInstability => ("rad/s", "m/s²"),
            Term::RateRandomWalk => ("rad/s/√s", "m/s²/√s"),
            Term::RateRamp => ("rad/s²", "m/s³"),
        };
        Unit { name: self.pick(gyro, accel), factor: 1.0 }
    }

    /// Unit of a coefficient of `term` in datasheet form, with the factor from SI.
    pub fn datasheet(self, term: Term) -> Unit {
        let (gyro, accel) = match term {
            Term::Quantization => (
                Unit { name: "arcsec", factor: DEG_PER_RAD * ARCSEC_PER_DEG },
                Unit { name: "m/s", factor: 1.0 },
            ),
            Term::RandomWalk => (
                Unit { name: "deg/√h", factor: DEG_PER_RAD * SQRT_HOUR },
                Unit { name: "m/s/√h", factor: SQRT_HOUR },
            ),
            Term::BiasInstability => {
                (Unit { name: "deg/h", factor: DEG_PER_RAD * HOUR }, Unit { name: "µg", factor: 1e6 / G0 })
            }
            Term::RateRandomWalk => (
                Unit { name: "deg/h/√h", factor: DEG_PER_RAD * HOUR * SQRT_HOUR },
                Unit { name: "m/s/h/√h", factor: HOUR * SQRT_HOUR },
            ),
            Term::RateRamp => (
                Unit { name: "deg/h²", factor: DEG_PER_RAD * HOUR * HOUR },
                Unit { name: "µg/h", factor: 1e6 / G0 * HOUR },
            ),
        };
        self.pick(gyro, accel)
    }

    /// Unit of a coefficient of `term`, [`datasheet`](Self::datasheet) or [`si`](Self::si).
    pub fn unit(self, term: Term, datasheet: bool) -> Unit {
        if datasheet { self.datasheet(term) } else { self.si(term) }
    }

    /// Unit of the σ(τ) curve (the samples' unit), SI or datasheet: that of the bias instability.
    pub fn curve(self, datasheet: bool) -> Unit {
        self.unit(Term::BiasInstability, datasheet)
    }

    fn pick<T>(self, gyro: T, accel: T) -> T {
        match self {
            SensorKind::Gyro => gyro,
            SensorKind::Accel => accel,
        }
    }
}

/// A unit and the factor that converts an SI value into it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unit {
    pub name: &'static str,
    pub factor: f64,
}

impl Unit {
    pub fn of(&self, si_value: f64) -> f64 {
        si_value * self.factor
    }
}
