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
//! Every number has a range (the constants below: [`RATE_HZ`], [`DURATION_S`], [`SPEED_M_S`],
//! [`ANGLE_DEG`], ...), wide enough for any vehicle and narrow enough that the generator's
//! arithmetic stays finite and every sample time fits an i64 of ns; a value outside it is an
//! error naming the range. [`plan`](crate::plan) also bounds what the segments add up to: no
//! segment lasts longer than [`MAX_DURATION_S`], nor does the scenario, and no speed exceeds
//! [`MAX_SPEED_M_S`].
//!
//! In every segment but `body` the velocity is carried with the body (velocity in body axes is
//! constant except along x), so a vehicle that starts with its velocity along body x keeps
//! flying "nose first": no sideslip, no angle of attack.

use serde::Deserialize;
use strapsim_config::{ConfigError, Range, Source, Value, start};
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

/// The IMU rates a scenario may ask for, Hz.
pub const RATE_HZ: Range = Range::closed(1.0, 1e6);
/// The durations of a scenario and of each of its segments, s (115 days: every sample time,
/// in ns, stays far inside an i64).
pub const DURATION_S: Range = Range::above(0.0, MAX_DURATION_S);
/// The longest scenario and segment, s.
pub const MAX_DURATION_S: f64 = 1e7;
/// The fastest vehicle, m/s (three times a re-entry capsule's speed in a dive).
pub const MAX_SPEED_M_S: f64 = 1e4;
/// Heights of a trajectory, m (the initial one's, and every generated or recorded one's: where
/// the gravity model holds).
pub const HEIGHT_M: core::ops::RangeInclusive<f64> = -1000.0..=100_000.0;
/// Speeds along body x, m/s.
pub const SPEED_M_S: Range = Range::closed(0.0, MAX_SPEED_M_S);
/// Speed changes of an `accelerate` segment, m/s.
pub const SPEED_CHANGE_M_S: Range = Range::symmetric(MAX_SPEED_M_S);
/// Heading, roll and pitch changes and the initial heading and roll, degrees (ten turns).
pub const ANGLE_DEG: Range = Range::symmetric(3600.0);
/// Altitude changes of a `climb`, m.
pub const ALTITUDE_CHANGE_M: Range = Range::symmetric(1e6);
/// Commanded body rates, °/s (ten turns a second).
pub const BODY_RATE_DEG_S: Range = Range::symmetric(3600.0);
/// Commanded body accelerations, m/s² (a thousand g).
pub const ACCEL_M_S2: Range = Range::symmetric(1e4);
/// Roll-in, pitch-up and ramp times, s.
pub const TRANSITION_S: Range = Range::above(0.0, 1e4);

impl Trajectory {
    /// Validates the TOML-level description. `src` is the text it was parsed from.
    pub fn from_spec(
        src: &Source<'_>,
        imu_rate_hz: &Value<f64>,
        initial: &InitialSpec,
        segments: &[Value<SegmentSpec>],
    ) -> Result<Trajectory, ConfigError> {
        src.positive(imu_rate_hz, "imu_rate_hz")?;
        let rate = src.in_range(imu_rate_hz, "imu_rate_hz", "a rate", RATE_HZ, "Hz")?;
        let angle = |v: &Option<Value<f64>>, key: &str| -> Result<f64, ConfigError> {
            let Some(v) = v else { return Ok(0.0) };
            src.finite(v, key)?;
            src.in_range(v, key, "an angle", ANGLE_DEG, "degrees").map(f64::to_radians)
        };
        let lat = src.check(&initial.lat_deg, "initial.lat_deg", "a latitude in [-89, 89] degrees", |x| {
            x.abs() <= 89.0
        })?;
        let lon =
            src.check(&initial.lon_deg, "initial.lon_deg", "a longitude in [-180, 180] degrees", |x| {
                x.abs() <= 180.0
            })?;
        let alt = src.check(&initial.alt_m, "initial.alt_m", "a height in [-1000, 100000] m", |x| {
            HEIGHT_M.contains(&x)
        })?;
        let speed = match &initial.speed_m_s {
            Some(v) => {
                src.non_negative(v, "initial.speed_m_s")?;
                src.in_range(v, "initial.speed_m_s", "a speed", SPEED_M_S, "m/s")?
            }
            None => 0.0,
        };
        let pitch = match &initial.pitch_deg {
            Some(v) => {
                src.check(v, "initial.pitch_deg", "a pitch within ±89 degrees", |x| x.abs() <= 89.0)?
            }
            None => 0.0,
        };
        let init = Initial {
            pos: Geodetic { lat_rad: lat.to_radians(), lon_rad: lon.to_radians(), alt_m: alt },
            speed_m_s: speed,
            euler: Euler::new(
                angle(&initial.roll_deg, "initial.roll_deg")?,
                pitch.to_radians(),
                angle(&initial.heading_deg, "initial.heading_deg")?,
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

/// The key path of a segment's key, `segment[3].bank_deg` (formatted only for an error).
#[derive(Debug, Clone, Copy)]
struct Key {
    /// 0-based.
    segment: usize,
    name: &'static str,
}

impl core::fmt::Display for Key {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "segment[{}].{}", self.segment + 1, self.name)
    }
}

fn validate_segment(src: &Source<'_>, i: usize, seg: &Value<SegmentSpec>) -> Result<Motion, ConfigError> {
    let s = seg.get_ref();
    let kind = *s.kind.get_ref();
    let key = |name: &'static str| Key { segment: i, name };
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
    src.only_keys(
        &given,
        allowed,
        |k| format!("segment[{}].{k}", i + 1),
        &format!("a `{}` segment", kind.as_str()),
    )?;
    let need = |v: &Option<Value<f64>>, name: &'static str| -> Result<Value<f64>, ConfigError> {
        v.clone().ok_or_else(|| {
            src.error(seg, key(name).to_string(), format!("a `{}` segment needs `{name}`", kind.as_str()))
        })
    };
    // A positive time in `range`: the sign and finiteness first, as for every number > 0.
    let time = |v: &Value<f64>, name: &'static str, what: &str, range: Range| -> Result<f64, ConfigError> {
        src.positive(v, key(name))?;
        src.in_range(v, key(name), what, range, "s")
    };
    let duration = || -> Result<f64, ConfigError> {
        time(&need(&s.duration_s, "duration_s")?, "duration_s", "a duration", DURATION_S)
    };
    let opt_deg = |v: &Option<Value<f64>>, name: &'static str| -> Result<f64, ConfigError> {
        let Some(v) = v else { return Ok(0.0) };
        src.finite(v, key(name))?;
        src.in_range(v, key(name), "an angle", ANGLE_DEG, "degrees").map(f64::to_radians)
    };
    Ok(match kind {
        SegmentKind::Cruise => Motion::Cruise { duration_s: duration()? },
        SegmentKind::Accelerate => {
            let duration_s = duration()?;
            match (&s.speed_change_m_s, &s.target_speed_m_s) {
                (Some(dv), None) => {
                    src.finite(dv, key("speed_change_m_s"))?;
                    let dv =
                        src.in_range(dv, key("speed_change_m_s"), "a speed change", SPEED_CHANGE_M_S, "m/s")?;
                    Motion::Accelerate { duration_s, speed: SpeedChange::By(dv) }
                }
                (None, Some(v)) => {
                    src.non_negative(v, key("target_speed_m_s"))?;
                    let v = src.in_range(v, key("target_speed_m_s"), "a speed", SPEED_M_S, "m/s")?;
                    Motion::Accelerate { duration_s, speed: SpeedChange::To(v) }
                }
                _ => {
                    return Err(src.error(
                        seg,
                        key("speed_change_m_s").to_string(),
                        "an `accelerate` segment needs exactly one of `speed_change_m_s` and `target_speed_m_s`",
                    ));
                }
            }
        }
        SegmentKind::Turn => {
            let dh = need(&s.heading_change_deg, "heading_change_deg")?;
            src.check(&dh, key("heading_change_deg"), "a non-zero heading change", |x| x != 0.0)?;
            let dh =
                src.in_range(&dh, key("heading_change_deg"), "a heading change", ANGLE_DEG, "degrees")?;
            let bank = need(&s.bank_deg, "bank_deg")?;
            let bank = src.check(
                &bank,
                key("bank_deg"),
                &format!("a bank angle in (0, {MAX_BANK_DEG}] degrees"),
                |x| x > 0.0 && x <= MAX_BANK_DEG,
            )?;
            let roll_time_s = match &s.roll_time_s {
                Some(v) => time(v, "roll_time_s", "a roll time", TRANSITION_S)?,
                None => 3.0,
            };
            Motion::Turn { heading_change_rad: dh.to_radians(), bank_rad: bank.to_radians(), roll_time_s }
        }
        SegmentKind::Climb => {
            let dh = need(&s.altitude_change_m, "altitude_change_m")?;
            src.check(&dh, key("altitude_change_m"), "a non-zero altitude change", |x| x != 0.0)?;
            let dh =
                src.in_range(&dh, key("altitude_change_m"), "an altitude change", ALTITUDE_CHANGE_M, "m")?;
            let p = need(&s.pitch_deg, "pitch_deg")?;
            let p = src.check(
                &p,
                key("pitch_deg"),
                &format!("a pitch in (0, {MAX_CLIMB_PITCH_DEG}] degrees"),
                |x| x > 0.0 && x <= MAX_CLIMB_PITCH_DEG,
            )?;
            let pitch_time_s = match &s.pitch_time_s {
                Some(v) => time(v, "pitch_time_s", "a pitch time", TRANSITION_S)?,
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
                Some(v) => {
                    src.finite3(v, key("body_rates_deg_s"))?;
                    src.in_range3(v, key("body_rates_deg_s"), "body rates", BODY_RATE_DEG_S, "°/s")?
                        .map(f64::to_radians)
                }
                None => [0.0; 3],
            };
            let accel = match &s.accel_m_s2 {
                Some(v) => {
                    src.finite3(v, key("accel_m_s2"))?;
                    src.in_range3(v, key("accel_m_s2"), "accelerations", ACCEL_M_S2, "m/s²")?
                }
                None => [0.0; 3],
            };
            let ramp_s = match &s.ramp_s {
                Some(v) => {
                    let r = time(v, "ramp_s", "a ramp time", TRANSITION_S)?;
                    if 2.0 * r > duration_s {
                        return Err(src.error(
                            v,
                            key("ramp_s").to_string(),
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

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str =
        "imu_rate_hz = 100\n[initial]\nlat_deg = 45\nlon_deg = 7\nalt_m = 100\nspeed_m_s = 50\n";

    fn err(text: &str) -> String {
        TrajectoryDoc::parse(&Source::new("t.toml", text)).unwrap_err().to_string()
    }

    #[test]
    fn values_outside_their_range_are_rejected_naming_the_range() {
        let seg = |body: &str| format!("{HEAD}[[segment]]\n{body}\n");
        let cases = [
            (
                HEAD.replace("100\n", "1e-9\n"),
                "t.toml:1:15: imu_rate_hz: expected a rate in [1, 1e6] Hz, found 1e-9",
            ),
            (
                HEAD.replace("100\n", "2e6\n"),
                "t.toml:1:15: imu_rate_hz: expected a rate in [1, 1e6] Hz, found 2e6",
            ),
            (
                HEAD.replace("= 50", "= 1e308"),
                "t.toml:6:13: initial.speed_m_s: expected a speed in [0, 10000] m/s, found 1e308",
            ),
            (
                format!("{HEAD}heading_deg = 1e300\n"),
                "t.toml:7:15: initial.heading_deg: expected an angle in [-3600, 3600] degrees, found 1e300",
            ),
            (
                format!("{HEAD}roll_deg = -3601\n"),
                "t.toml:7:12: initial.roll_deg: expected an angle in [-3600, 3600] degrees, found -3601",
            ),
            (
                seg("kind = \"cruise\"\nduration_s = 1e300"),
                "t.toml:9:14: segment[1].duration_s: expected a duration in (0, 1e7] s, found 1e300",
            ),
            (
                seg("kind = \"accelerate\"\nduration_s = 10\nspeed_change_m_s = 1e308"),
                "t.toml:10:20: segment[1].speed_change_m_s: expected a speed change in [-10000, 10000] m/s, found 1e308",
            ),
            (
                seg("kind = \"accelerate\"\nduration_s = 10\ntarget_speed_m_s = 2e4"),
                "t.toml:10:20: segment[1].target_speed_m_s: expected a speed in [0, 10000] m/s, found 20000",
            ),
            (
                seg("kind = \"turn\"\nheading_change_deg = -1e6\nbank_deg = 30"),
                "t.toml:9:22: segment[1].heading_change_deg: expected a heading change in [-3600, 3600] degrees, \
                 found -1e6",
            ),
            (
                seg("kind = \"turn\"\nheading_change_deg = 90\nbank_deg = 30\nroll_time_s = 1e5"),
                "t.toml:11:15: segment[1].roll_time_s: expected a roll time in (0, 10000] s, found 100000",
            ),
            (
                seg("kind = \"climb\"\naltitude_change_m = 1e7\npitch_deg = 5"),
                "t.toml:9:21: segment[1].altitude_change_m: expected an altitude change in [-1e6, 1e6] m, found 1e7",
            ),
            (
                seg("kind = \"climb\"\naltitude_change_m = 100\npitch_deg = 5\npitch_time_s = 1e300"),
                "t.toml:11:16: segment[1].pitch_time_s: expected a pitch time in (0, 10000] s, found 1e300",
            ),
            (
                seg("kind = \"attitude\"\nduration_s = 10\npitch_change_deg = 4000"),
                "t.toml:10:20: segment[1].pitch_change_deg: expected an angle in [-3600, 3600] degrees, found 4000",
            ),
            (
                seg("kind = \"attitude\"\nduration_s = 10\nroll_change_deg = inf"),
                "t.toml:10:19: segment[1].roll_change_deg: expected a finite number, found inf",
            ),
            (
                seg("kind = \"body\"\nduration_s = 10\nbody_rates_deg_s = [0, 0, 1e5]"),
                "t.toml:10:20: segment[1].body_rates_deg_s: expected body rates in [-3600, 3600] °/s each, found \
                 [0, 0, 100000]",
            ),
            (
                seg("kind = \"body\"\nduration_s = 10\naccel_m_s2 = [1e300, 0, -0.5]"),
                "t.toml:10:14: segment[1].accel_m_s2: expected accelerations in [-10000, 10000] m/s² each, found \
                 [1e300, 0, -0.5]",
            ),
            (
                seg("kind = \"body\"\nduration_s = 1e5\nramp_s = 2e4"),
                "t.toml:10:10: segment[1].ramp_s: expected a ramp time in (0, 10000] s, found 20000",
            ),
            // The sign and finiteness keep the messages they had.
            (
                seg("kind = \"cruise\"\nduration_s = -1"),
                "t.toml:9:14: segment[1].duration_s: expected a finite number > 0, found -1",
            ),
        ];
        for (text, want) in cases {
            assert_eq!(err(&text), want, "{text}");
        }
    }

    #[test]
    fn the_ends_of_every_range_are_accepted() {
        let text = "imu_rate_hz = 1e6\n[initial]\nlat_deg = 45\nlon_deg = 7\nalt_m = 100\nspeed_m_s = 1e4\n\
                    heading_deg = -3600\nroll_deg = 3600\n\
                    [[segment]]\nkind = \"attitude\"\nduration_s = 1e7\nheading_change_deg = 3600\n\
                    [[segment]]\nkind = \"body\"\nduration_s = 2e4\nbody_rates_deg_s = [3600, -3600, 0]\n\
                    accel_m_s2 = [1e4, -1e4, 0]\nramp_s = 1e4\n\
                    [[segment]]\nkind = \"turn\"\nheading_change_deg = -3600\nbank_deg = 80\nroll_time_s = 1e4\n";
        let t = TrajectoryDoc::parse(&Source::new("t.toml", text)).unwrap();
        assert_eq!(t.segments.len(), 3);
        let rate = "imu_rate_hz = 1\n[initial]\nlat_deg = 0\nlon_deg = 0\nalt_m = 0\n";
        assert_eq!(TrajectoryDoc::parse(&Source::new("t.toml", rate)).unwrap().imu_rate_hz, 1.0);
    }
}
