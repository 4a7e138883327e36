//! The motion definition of a scenario: as written in TOML (`*Spec`, units in key names) and
//! validated into SI ([`Trajectory`]).
//!
//! ```toml
//! imu_rate_hz = 100.0
//!
//! [initial]
//! lat_deg = 45.0
//! lon_deg = 7.5
//! alt_m = 1000.0
//! speed_m_s = 100.0     # along body x; default 0
//! heading_deg = 0.0     # default 0; also pitch_deg, roll_deg
//!
//! [[segment]]
//! kind = "cruise"       # cruise (or hold), accelerate, turn, climb, attitude, body
//! duration_s = 60.0
//! ```
//!
//! Segment kinds and their keys (all profiles are smooth: angles and speed follow a quintic
//! smootherstep, so angular rate and acceleration are continuous, and so is their derivative):
//!
//! | kind | keys | motion |
//! |---|---|---|
//! | `cruise` / `hold` | `duration_s` | constant attitude and NED velocity |
//! | `accelerate` | `duration_s`, `speed_change_m_s` or `target_speed_m_s` | speed along body x changes |
//! | `turn` | `heading_change_deg` (+ right), `bank_deg`, `roll_time_s` (3) | coordinated turn: roll in, yaw rate g·tan(roll)/V, roll out |
//! | `climb` | `altitude_change_m` (+ up), `pitch_deg`, `pitch_time_s` (5) | pitch to ±`pitch_deg`, hold until the altitude is gained, pitch back |
//! | `attitude` | `duration_s`, `roll_change_deg`, `pitch_change_deg`, `heading_change_deg` | Euler angles change; velocity turns with the body |
//! | `body` | `duration_s`, `body_rates_deg_s`, `accel_m_s2`, `ramp_s` (min(1, duration/4)) | commanded body rates (w.r.t. NED) and body-axis acceleration, ramped in and out |
//!
//! In every segment but `body` the velocity is carried with the body (velocity in body axes is
//! constant except along x), so a vehicle that starts with its velocity along body x keeps
//! flying "nose first": no sideslip, no angle of attack.

use serde::Deserialize;
use strapsim_config::{ConfigError, Source, Value, start};
use strapsim_nav::{Euler, Geodetic};

/// The `[initial]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    pub lat_deg: Value<f64>,
    pub lon_deg: Value<f64>,
    pub alt_m: Value<f64>,
    pub speed_m_s: Option<Value<f64>>,
    pub heading_deg: Option<Value<f64>>,
    pub pitch_deg: Option<Value<f64>>,
    pub roll_deg: Option<Value<f64>>,
}

/// The kinds of motion segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SegmentKind {
    #[serde(alias = "hold")]
    Cruise,
    Accelerate,
    Turn,
    Climb,
    Attitude,
    Body,
}

impl SegmentKind {
    pub fn as_str(self) -> &'static str {
        match self {
            SegmentKind::Cruise => "cruise",
            SegmentKind::Accelerate => "accelerate",
            SegmentKind::Turn => "turn",
            SegmentKind::Climb => "climb",
            SegmentKind::Attitude => "attitude",
            SegmentKind::Body => "body",
        }
    }
}

/// One `[[segment]]` table, every key optional here; [`Trajectory::from_spec`] checks which keys
/// each kind requires and allows.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentSpec {
    pub kind: Value<SegmentKind>,
    pub duration_s: Option<Value<f64>>,
    pub speed_change_m_s: Option<Value<f64>>,
    pub target_speed_m_s: Option<Value<f64>>,
    pub heading_change_deg: Option<Value<f64>>,
    pub bank_deg: Option<Value<f64>>,
    pub roll_time_s: Option<Value<f64>>,
    pub altitude_change_m: Option<Value<f64>>,
    pub pitch_deg: Option<Value<f64>>,
    pub pitch_time_s: Option<Value<f64>>,
    pub roll_change_deg: Option<Value<f64>>,
    pub pitch_change_deg: Option<Value<f64>>,
    pub body_rates_deg_s: Option<Value<[f64; 3]>>,
    pub accel_m_s2: Option<Value<[f64; 3]>>,
    pub ramp_s: Option<Value<f64>>,
}

/// The initial state, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Initial {
    pub pos: Geodetic,
    /// Speed along body x, m/s.
    pub speed_m_s: f64,
    pub euler: Euler,
}

/// The speed change of an `accelerate` segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpeedChange {
    /// Change by this many m/s.
    By(f64),
    /// Change to this speed, m/s.
    To(f64),
}

/// One validated motion segment, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    Cruise { duration_s: f64 },
    Accelerate { duration_s: f64, speed: SpeedChange },
    Turn { heading_change_rad: f64, bank_rad: f64, roll_time_s: f64 },
    Climb { altitude_change_m: f64, pitch_rad: f64, pitch_time_s: f64 },
    Attitude { duration_s: f64, change: Euler },
    Body { duration_s: f64, rates_rad_s: [f64; 3], accel_m_s2: [f64; 3], ramp_s: f64 },
}

impl Motion {
    pub fn kind(&self) -> SegmentKind {
        match self {
            Motion::Cruise { .. } => SegmentKind::Cruise,
            Motion::Accelerate { .. } => SegmentKind::Accelerate,
            Motion::Turn { .. } => SegmentKind::Turn,
            Motion::Climb { .. } => SegmentKind::Climb,
            Motion::Attitude { .. } => SegmentKind::Attitude,
            Motion::Body { .. } => SegmentKind::Body,
        }
    }
}

/// A validated motion definition.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub imu_rate_hz: f64,
    pub initial: Initial,
    pub segments: Vec<Motion>,
    /// The file the trajectory was read from, for errors found while generating.
    pub file: String,
    /// The line each segment was defined on, in `file`.
    pub segment_lines: Vec<usize>,
}

impl Trajectory {
    /// Where segment `i` (0-based) was defined, `file:line`.
    pub fn segment_origin(&self, i: usize) -> String {
        match self.segment_lines.get(i) {
            Some(line) => format!("{}:{line}", self.file),
            None => self.file.clone(),
        }
    }
}

/// A document holding only a motion definition (`imu_rate_hz`, `[initial]`, `[[segment]]`):
/// the trajectory part of a scenario, for tools and tests that need nothing else.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectoryDoc {
    pub imu_rate_hz: Value<f64>,
    pub initial: InitialSpec,
    #[serde(default)]
    pub segment: Vec<Value<SegmentSpec>>,
}

impl TrajectoryDoc {
    /// Parses and validates a trajectory document.
    pub fn parse(src: &Source<'_>) -> Result<Trajectory, ConfigError> {
        let doc: TrajectoryDoc = src.parse()?;
        Trajectory::from_spec(src, &doc.imu_rate_hz, &doc.initial, &doc.segment)
    }
}

/// Largest bank angle of a coordinated turn.
pub const MAX_BANK_DEG: f64 = 80.0;
/// Largest climb pitch.
pub const MAX_CLIMB_PITCH_DEG: f64 = 60.0;

impl Trajectory {
    /// Validates the TOML-level description. `src` is the text it was parsed from.
    pub fn from_spec(
        src: &Source<'_>,
        imu_rate_hz: &Value<f64>,
        initial: &InitialSpec,
        segments: &[Value<SegmentSpec>],
    ) -> Result<Trajectory, ConfigError> {
        let rate = src.positive(imu_rate_hz, "imu_rate_hz")?;
        if rate > 1e6 {
            return Err(src.error(
                imu_rate_hz,
                "imu_rate_hz",
                format!("expected at most 1e6 Hz, found {rate}"),
            ));
        }
        let deg = |v: &Option<Value<f64>>, key: &str| -> Result<f64, ConfigError> {
            v.as_ref().map_or(Ok(0.0), |v| src.finite(v, key).map(f64::to_radians))
        };
        let lat = src.check(&initial.lat_deg, "initial.lat_deg", "a latitude in [-89, 89] degrees", |x| {
            x.abs() <= 89.0
        })?;
        let lon =
            src.check(&initial.lon_deg, "initial.lon_deg", "a longitude in [-180, 180] degrees", |x| {
                x.abs() <= 180.0
            })?;
        let alt = src.check(&initial.alt_m, "initial.alt_m", "a height in [-1000, 100000] m", |x| {
            (-1000.0..=100_000.0).contains(&x)
        })?;
        let speed =
            initial.speed_m_s.as_ref().map_or(Ok(0.0), |v| src.non_negative(v, "initial.speed_m_s"))?;
        let pitch = deg(&initial.pitch_deg, "initial.pitch_deg")?;
        if pitch.abs() > 89f64.to_radians() {
            let v = initial.pitch_deg.as_ref().expect("non-zero pitch was given");
            return Err(src.error(v, "initial.pitch_deg", "expected a pitch within ±89 degrees"));
        }
        let init = Initial {
            pos: Geodetic { lat_rad: lat.to_radians(), lon_rad: lon.to_radians(), alt_m: alt },
            speed_m_s: speed,
            euler: Euler::new(
                deg(&initial.roll_deg, "initial.roll_deg")?,
                pitch,
                deg(&initial.heading_deg, "initial.heading_deg")?,
            ),
        };
        let mut out = Vec::with_capacity(segments.len());
        let mut lines = Vec::with_capacity(segments.len());
        for (i, seg) in segments.iter().enumerate() {
            out.push(validate_segment(src, i, seg)?);
            lines.push(src.line_col(seg.span().start).0);
        }
        Ok(Trajectory {
            imu_rate_hz: rate,
            initial: init,
            segments: out,
            file: src.file.to_owned(),
            segment_lines: lines,
        })
    }
}

fn validate_segment(src: &Source<'_>, i: usize, seg: &Value<SegmentSpec>) -> Result<Motion, ConfigError> {
    let s = seg.get_ref();
    let kind = *s.kind.get_ref();
    let key = |k: &str| format!("segment[{}].{k}", i + 1);
    // Every key the spec has, with whether it is set: used to reject keys that do not apply.
    let given: [(&str, Option<usize>); 14] = [
        ("duration_s", start(&s.duration_s)),
        ("speed_change_m_s", start(&s.speed_change_m_s)),
        ("target_speed_m_s", start(&s.target_speed_m_s)),
        ("heading_change_deg", start(&s.heading_change_deg)),
        ("bank_deg", start(&s.bank_deg)),
        ("roll_time_s", start(&s.roll_time_s)),
        ("altitude_change_m", start(&s.altitude_change_m)),
        ("pitch_deg", start(&s.pitch_deg)),
        ("pitch_time_s", start(&s.pitch_time_s)),
        ("roll_change_deg", start(&s.roll_change_deg)),
        ("pitch_change_deg", start(&s.pitch_change_deg)),
        ("body_rates_deg_s", start(&s.body_rates_deg_s)),
        ("accel_m_s2", start(&s.accel_m_s2)),
        ("ramp_s", start(&s.ramp_s)),
    ];
    let allowed: &[&str] = match kind {
        SegmentKind::Cruise => &["duration_s"],
        SegmentKind::Accelerate => &["duration_s", "speed_change_m_s", "target_speed_m_s"],
        SegmentKind::Turn => &["heading_change_deg", "bank_deg", "roll_time_s"],
        SegmentKind::Climb => &["altitude_change_m", "pitch_deg", "pitch_time_s"],
        SegmentKind::Attitude => &["duration_s", "roll_change_deg", "pitch_change_deg", "heading_change_deg"],
        SegmentKind::Body => &["duration_s", "body_rates_deg_s", "accel_m_s2", "ramp_s"],
    };
    // Every kind has keys, so the message never says "its keys: none".
    src.only_keys(&given, allowed, key, &format!("a `{}` segment", kind.as_str()))?;
    let need = |v: &Option<Value<f64>>, name: &str| -> Result<Value<f64>, ConfigError> {
        v.clone()
            .ok_or_else(|| src.error(seg, key(name), format!("a `{}` segment needs `{name}`", kind.as_str())))
    };
    let duration = || -> Result<f64, ConfigError> {
        let d = need(&s.duration_s, "duration_s")?;
        src.positive(&d, &key("duration_s"))
    };
    let opt_deg = |v: &Option<Value<f64>>, name: &str| -> Result<f64, ConfigError> {
        v.as_ref().map_or(Ok(0.0), |v| src.finite(v, &key(name)).map(f64::to_radians))
    };
    Ok(match kind {
        SegmentKind::Cruise => Motion::Cruise { duration_s: duration()? },
        SegmentKind::Accelerate => {
            let duration_s = duration()?;
            match (&s.speed_change_m_s, &s.target_speed_m_s) {
                (Some(dv), None) => Motion::Accelerate {
                    duration_s,
                    speed: SpeedChange::By(src.finite(dv, &key("speed_change_m_s"))?),
                },
                (None, Some(v)) => Motion::Accelerate {
                    duration_s,
                    speed: SpeedChange::To(src.non_negative(v, &key("target_speed_m_s"))?),
                },
                _ => {
                    return Err(src.error(
                        seg,
                        key("speed_change_m_s"),
                        "an `accelerate` segment needs exactly one of `speed_change_m_s` and `target_speed_m_s`",
                    ));
                }
            }
        }
        SegmentKind::Turn => {
            let dh = need(&s.heading_change_deg, "heading_change_deg")?;
            let dh = src.check(&dh, &key("heading_change_deg"), "a non-zero heading change", |x| x != 0.0)?;
            let bank = need(&s.bank_deg, "bank_deg")?;
            let bank = src.check(
                &bank,
                &key("bank_deg"),
                &format!("a bank angle in (0, {MAX_BANK_DEG}] degrees"),
                |x| x > 0.0 && x <= MAX_BANK_DEG,
            )?;
            let roll_time_s = match &s.roll_time_s {
                Some(v) => src.positive(v, &key("roll_time_s"))?,
                None => 3.0,
            };
            Motion::Turn { heading_change_rad: dh.to_radians(), bank_rad: bank.to_radians(), roll_time_s }
        }
        SegmentKind::Climb => {
            let dh = need(&s.altitude_change_m, "altitude_change_m")?;
            let dh = src.check(&dh, &key("altitude_change_m"), "a non-zero altitude change", |x| x != 0.0)?;
            let p = need(&s.pitch_deg, "pitch_deg")?;
            let p = src.check(
                &p,
                &key("pitch_deg"),
                &format!("a pitch in (0, {MAX_CLIMB_PITCH_DEG}] degrees"),
                |x| x > 0.0 && x <= MAX_CLIMB_PITCH_DEG,
            )?;
            let pitch_time_s = match &s.pitch_time_s {
                Some(v) => src.positive(v, &key("pitch_time_s"))?,
                None => 5.0,
            };
            Motion::Climb { altitude_change_m: dh, pitch_rad: p.to_radians(), pitch_time_s }
        }
        SegmentKind::Attitude => Motion::Attitude {
            duration_s: duration()?,
            change: Euler::new(
                opt_deg(&s.roll_change_deg, "roll_change_deg")?,
                opt_deg(&s.pitch_change_deg, "pitch_change_deg")?,
                opt_deg(&s.heading_change_deg, "heading_change_deg")?,
            ),
        },
        SegmentKind::Body => {
            let duration_s = duration()?;
            let rates = match &s.body_rates_deg_s {
                Some(v) => src.finite3(v, &key("body_rates_deg_s"))?.map(f64::to_radians),
                None => [0.0; 3],
            };
            let accel = match &s.accel_m_s2 {
                Some(v) => src.finite3(v, &key("accel_m_s2"))?,
                None => [0.0; 3],
            };
            let ramp_s = match &s.ramp_s {
                Some(v) => {
                    let r = src.positive(v, &key("ramp_s"))?;
                    if 2.0 * r > duration_s {
                        return Err(src.error(
                            v,
                            key("ramp_s"),
                            format!("expected at most half of duration_s ({duration_s} s), found {r}"),
                        ));
                    }
                    r
                }
                None => (duration_s / 4.0).min(1.0),
            };
            Motion::Body { duration_s, rates_rad_s: rates, accel_m_s2: accel, ramp_s }
        }
    })
}
