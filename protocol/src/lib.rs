//! The wire protocol every strapsim process and custom consumer shares: fixed-size `#[repr(C)]`
//! samples, their common header, topic and service names, and the CSV layouts.
//!
//! # Conventions (SPEC §1)
//!
//! - SI units; the unit is part of every field name (`gyro_rad_s`, `vel_ned_m_s`).
//! - Body frame forward-right-down, navigation frame North-East-Down.
//! - `q_nb` is the unit quaternion `[w, x, y, z]` (scalar first) that rotates body vectors into
//!   NED: `v_n = C_nb · v_b`. Euler angles (CSV only) are ZYX: `C_nb = Rz(yaw)·Ry(pitch)·Rx(roll)`.
//! - An [`ImuSample`] stamped `t_k` holds the AVERAGE angular rate and specific force over
//!   `(t_{k-1}, t_k]`, so `Δθ = gyro·Δt` and `Δv = accel·Δt` exactly. A [`TruthSample`] or
//!   [`NavSample`] stamped `t_k` is the state AT `t_k`.
//!
//! # Header placement
//!
//! The [`SampleHeader`] is the first field of every payload rather than an iceoryx2 user header:
//! one `#[repr(C)]` struct per topic is all a consumer in Rust, Python (ctypes) or C has to
//! mirror, and a raw dump of the payload is a complete record.
//!
//! # Layout guarantees
//!
//! All types derive zerocopy's `IntoBytes`, which refuses implicit padding, and carry an explicit
//! iceoryx2 type name (`strapsim::ImuSample`, ...), so two builds of strapsim, or a Python
//! consumer, always agree on what a topic carries. [`describe`] prints sizes and offsets.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use zerocopy::{FromBytes, Immutable, IntoBytes, KnownLayout};

#[cfg(feature = "csv")]
pub mod csv;
pub mod raw;
pub mod stage;

pub use stage::{DriveError, Driver, SeqCheck, SeqError, Stage, StageError};

/// Version of the wire layout. It is part of every service name, so processes of two
/// incompatible versions never open each other's services.
pub const PROTOCOL_VERSION: u32 = 1;

/// Bits of [`SampleHeader::flags`].
pub mod flags {
    /// The last sample of the stream; it carries no data. Every stage forwards it and exits.
    pub const END_OF_STREAM: u32 = 1 << 0;
    /// At least one value of this sample was clipped to the sensor's measurement range.
    pub const SATURATED: u32 = 1 << 1;
}

/// The header at the start of every sample.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend, FromBytes, IntoBytes, Immutable, KnownLayout,
)]
#[type_name("strapsim::SampleHeader")]
#[repr(C)]
pub struct SampleHeader {
    /// Per-topic sequence number: 0 for the first sample a publisher sends, +1 for each next one.
    pub seq: u64,
    /// Simulation time of the sample in ns since the scenario start.
    pub sim_time_ns: i64,
    /// CLOCK_MONOTONIC time in ns at which `truth` published the sample this one derives from
    /// (0 offline). Travels unchanged through the chain.
    pub origin_mono_ns: u64,
    /// CLOCK_MONOTONIC time in ns at which the stage that produced this sample published it.
    pub publish_mono_ns: u64,
    /// [`flags`] bits.
    pub flags: u32,
    /// Algorithmic delay in samples that the stages so far added (e.g. block denoising): this
    /// sample describes the instant `sim_time_ns`, but left its producer this many sample
    /// periods after it was available upstream.
    pub delay_samples: u32,
}

impl SampleHeader {
    /// A data header with the given sequence number and simulation time, no stamps or flags.
    pub fn new(seq: u64, sim_time_ns: i64) -> Self {
        Self { seq, sim_time_ns, ..Self::default() }
    }

    /// Whether this is the end-of-stream marker.
    pub fn is_end_of_stream(&self) -> bool {
        self.flags & flags::END_OF_STREAM != 0
    }

    /// Simulation time in seconds (the CSV `time_s`), correctly rounded.
    pub fn time_s(&self) -> f64 {
        ns_to_s(self.sim_time_ns)
    }
}

/// Simulation time in ns → s, correctly rounded (one IEEE division of two exact values).
pub fn ns_to_s(ns: i64) -> f64 {
    ns as f64 / 1e9
}

/// Simulation time in s → ns, rounded to the nearest ns. Exact inverse of [`ns_to_s`] for
/// |t| below ~25 days.
pub fn s_to_ns(s: f64) -> i64 {
    (s * 1e9).round() as i64
}

/// One IMU sample: average angular rate and specific force over `(t_{k-1}, t_k]` in body axes.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, FromBytes, IntoBytes, Immutable, KnownLayout,
)]
#[type_name("strapsim::ImuSample")]
#[repr(C)]
pub struct ImuSample {
    pub header: SampleHeader,
    /// Angular rate of the body w.r.t. inertial space, body axes, rad/s (ω_ib_b).
    pub gyro_rad_s: [f64; 3],
    /// Specific force, body axes, m/s² (f_b; ≈ [0, 0, −9.8] at rest, level).
    pub accel_m_s2: [f64; 3],
    /// Sensor temperature, °C.
    pub temperature_c: f64,
}

/// Position, velocity and attitude at one instant.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, FromBytes, IntoBytes, Immutable, KnownLayout,
)]
#[type_name("strapsim::NavState")]
#[repr(C)]
pub struct NavState {
    /// Geodetic latitude, rad (WGS84).
    pub lat_rad: f64,
    /// Longitude, rad.
    pub lon_rad: f64,
    /// Height above the WGS84 ellipsoid, m.
    pub alt_m: f64,
    /// Velocity w.r.t. Earth in NED, m/s.
    pub vel_ned_m_s: [f64; 3],
    /// Attitude quaternion `[w, x, y, z]`, body → NED.
    pub q_nb: [f64; 4],
}

/// The true state of the vehicle, published by `truth` on the `truth` topic.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, FromBytes, IntoBytes, Immutable, KnownLayout,
)]
#[type_name("strapsim::TruthSample")]
#[repr(C)]
pub struct TruthSample {
    pub header: SampleHeader,
    pub state: NavState,
}

/// The navigation solution of `ins`, published on the `nav` topic.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, FromBytes, IntoBytes, Immutable, KnownLayout,
)]
#[type_name("strapsim::NavSample")]
#[repr(C)]
pub struct NavSample {
    pub header: SampleHeader,
    pub state: NavState,
}

/// A payload type that travels on a strapsim topic.
pub trait Sample:
    Copy + core::fmt::Debug + ZeroCopySend + IntoBytes + FromBytes + Immutable + KnownLayout + 'static
{
    /// The iceoryx2 type name (also in the `#[type_name]` attribute).
    const TYPE_NAME: &'static str;
    fn header(&self) -> &SampleHeader;
    fn header_mut(&mut self) -> &mut SampleHeader;
    /// The end-of-stream marker: zero payload, [`flags::END_OF_STREAM`] set.
    fn end_of_stream(seq: u64, sim_time_ns: i64) -> Self;
}

macro_rules! impl_sample {
    ($ty:ty, $name:literal) => {
        impl Sample for $ty {
            const TYPE_NAME: &'static str = $name;
            fn header(&self) -> &SampleHeader {
                &self.header
            }
            fn header_mut(&mut self) -> &mut SampleHeader {
                &mut self.header
            }
            fn end_of_stream(seq: u64, sim_time_ns: i64) -> Self {
                let mut s = Self::default();
                s.header =
                    SampleHeader { flags: flags::END_OF_STREAM, ..SampleHeader::new(seq, sim_time_ns) };
                s
            }
        }
    };
}
impl_sample!(ImuSample, "strapsim::ImuSample");
impl_sample!(TruthSample, "strapsim::TruthSample");
impl_sample!(NavSample, "strapsim::NavSample");

/// The topics of a run. Each is an iceoryx2 publish-subscribe service (and an event service of
/// the same name) called `strapsim/v<PROTOCOL_VERSION>/<run>/<topic>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Topic {
    /// [`TruthSample`]s from `truth`.
    Truth,
    /// Error-free [`ImuSample`]s from `truth`.
    ImuIdeal,
    /// [`ImuSample`]s with sensor errors, from `imu`.
    ImuRaw,
    /// Denoised [`ImuSample`]s, from `denoise`.
    ImuClean,
    /// [`NavSample`]s from `ins`.
    Nav,
}

/// The payload type a topic carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PayloadKind {
    Imu,
    Truth,
    Nav,
}

impl PayloadKind {
    /// Size of one sample of this kind, bytes (on the wire and in a raw file).
    pub fn size(self) -> usize {
        match self {
            PayloadKind::Imu => size_of::<ImuSample>(),
            PayloadKind::Truth => size_of::<TruthSample>(),
            PayloadKind::Nav => size_of::<NavSample>(),
        }
    }
}

impl Topic {
    pub const ALL: [Topic; 5] = [Topic::Truth, Topic::ImuIdeal, Topic::ImuRaw, Topic::ImuClean, Topic::Nav];

    /// The topic's name inside a run: `truth`, `imu/ideal`, `imu/raw`, `imu/clean`, `nav`.
    pub fn as_str(self) -> &'static str {
        match self {
            Topic::Truth => "truth",
            Topic::ImuIdeal => "imu/ideal",
            Topic::ImuRaw => "imu/raw",
            Topic::ImuClean => "imu/clean",
            Topic::Nav => "nav",
        }
    }

    /// A file-name friendly form: `truth`, `imu_ideal`, ...
    pub fn file_stem(self) -> &'static str {
        match self {
            Topic::Truth => "truth",
            Topic::ImuIdeal => "imu_ideal",
            Topic::ImuRaw => "imu_raw",
            Topic::ImuClean => "imu_clean",
            Topic::Nav => "nav",
        }
    }

    pub fn payload(self) -> PayloadKind {
        match self {
            Topic::Truth => PayloadKind::Truth,
            Topic::ImuIdeal | Topic::ImuRaw | Topic::ImuClean => PayloadKind::Imu,
            Topic::Nav => PayloadKind::Nav,
        }
    }

    /// Parses `truth`, `imu/ideal` (or `imu_ideal`), ...
    pub fn parse(s: &str) -> Option<Topic> {
        Topic::ALL.into_iter().find(|t| t.as_str() == s || t.file_stem() == s)
    }
}

impl core::fmt::Display for Topic {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Prefix of every strapsim service name.
pub fn service_prefix() -> String {
    format!("strapsim/v{PROTOCOL_VERSION}/")
}

/// The iceoryx2 service name of `topic` in run `run`: `strapsim/v1/<run>/<topic>`.
pub fn service_name(run: &str, topic: Topic) -> String {
    format!("strapsim/v{PROTOCOL_VERSION}/{run}/{}", topic.as_str())
}

/// Splits a strapsim service name into run and topic.
pub fn parse_service_name(name: &str) -> Option<(&str, Topic)> {
    let rest = name.strip_prefix("strapsim/")?;
    let rest = rest.strip_prefix(&format!("v{PROTOCOL_VERSION}/"))?;
    Topic::ALL.into_iter().find_map(|t| {
        let run = rest.strip_suffix(t.as_str())?.strip_suffix('/')?;
        (!run.is_empty()).then_some((run, t))
    })
}

/// Whether `run` is a valid run name: 1–64 characters of `[A-Za-z0-9_.-]`.
pub fn is_valid_run_name(run: &str) -> bool {
    !run.is_empty()
        && run.len() <= 64
        && run.bytes().all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'))
}

/// One field of a payload layout, for [`describe`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldLayout {
    pub name: &'static str,
    pub offset: usize,
    pub size: usize,
    /// `u64`, `i64`, `u32`, `f64`, `f64[3]`, `f64[4]`.
    pub kind: &'static str,
}

/// The layout of one payload type, for [`describe`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TypeLayout {
    pub type_name: &'static str,
    pub size: usize,
    pub align: usize,
    pub fields: Vec<FieldLayout>,
}

macro_rules! field {
    ($ty:ty, $name:ident, $label:literal, $kind:literal) => {
        FieldLayout {
            name: $label,
            offset: core::mem::offset_of!($ty, $name),
            size: size_of_field(|v: &$ty| &v.$name),
            kind: $kind,
        }
    };
}

const fn size_of_field<T, F>(_: fn(&T) -> &F) -> usize {
    size_of::<F>()
}

fn with_base(base: usize, mut fields: Vec<FieldLayout>) -> Vec<FieldLayout> {
    for f in &mut fields {
        f.offset += base;
    }
    fields
}

fn header_fields() -> Vec<FieldLayout> {
    vec![
        field!(SampleHeader, seq, "header.seq", "u64"),
        field!(SampleHeader, sim_time_ns, "header.sim_time_ns", "i64"),
        field!(SampleHeader, origin_mono_ns, "header.origin_mono_ns", "u64"),
        field!(SampleHeader, publish_mono_ns, "header.publish_mono_ns", "u64"),
        field!(SampleHeader, flags, "header.flags", "u32"),
        field!(SampleHeader, delay_samples, "header.delay_samples", "u32"),
    ]
}

fn state_fields() -> Vec<FieldLayout> {
    vec![
        field!(NavState, lat_rad, "state.lat_rad", "f64"),
        field!(NavState, lon_rad, "state.lon_rad", "f64"),
        field!(NavState, alt_m, "state.alt_m", "f64"),
        field!(NavState, vel_ned_m_s, "state.vel_ned_m_s", "f64[3]"),
        field!(NavState, q_nb, "state.q_nb", "f64[4]"),
    ]
}

fn layout<T: Sample>(fields: Vec<FieldLayout>) -> TypeLayout {
    TypeLayout { type_name: T::TYPE_NAME, size: size_of::<T>(), align: align_of::<T>(), fields }
}

/// Sizes, alignments and field offsets of every payload type, flattened (nested fields as
/// `state.lat_rad`). Consumers in other languages check their mirrors against this.
pub fn describe() -> Vec<TypeLayout> {
    let mut imu = with_base(core::mem::offset_of!(ImuSample, header), header_fields());
    imu.extend([
        field!(ImuSample, gyro_rad_s, "gyro_rad_s", "f64[3]"),
        field!(ImuSample, accel_m_s2, "accel_m_s2", "f64[3]"),
        field!(ImuSample, temperature_c, "temperature_c", "f64"),
    ]);
    let mut truth = with_base(core::mem::offset_of!(TruthSample, header), header_fields());
    truth.extend(with_base(core::mem::offset_of!(TruthSample, state), state_fields()));
    let mut nav = with_base(core::mem::offset_of!(NavSample, header), header_fields());
    nav.extend(with_base(core::mem::offset_of!(NavSample, state), state_fields()));
    vec![layout::<ImuSample>(imu), layout::<TruthSample>(truth), layout::<NavSample>(nav)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names_match_the_iceoryx2_attribute() {
        // SAFETY: `type_name` is only unsafe to implement, calling it is harmless.
        unsafe {
            assert_eq!(<ImuSample as ZeroCopySend>::type_name(), ImuSample::TYPE_NAME);
            assert_eq!(<TruthSample as ZeroCopySend>::type_name(), TruthSample::TYPE_NAME);
            assert_eq!(<NavSample as ZeroCopySend>::type_name(), NavSample::TYPE_NAME);
        }
    }

    #[test]
    fn layouts_have_the_documented_sizes_and_no_padding() {
        assert_eq!(size_of::<SampleHeader>(), 40);
        assert_eq!(size_of::<ImuSample>(), 40 + 7 * 8);
        assert_eq!(size_of::<NavState>(), 10 * 8);
        assert_eq!(size_of::<TruthSample>(), 40 + 80);
        for t in describe() {
            let covered: usize = t.fields.iter().map(|f| f.size).sum();
            assert_eq!(covered, t.size, "{} has bytes not covered by fields", t.type_name);
            for w in t.fields.windows(2) {
                assert_eq!(w[0].offset + w[0].size, w[1].offset, "{}: gap after {}", t.type_name, w[0].name);
            }
        }
    }

    #[test]
    fn service_names_round_trip_and_carry_the_version() {
        for t in Topic::ALL {
            let name = service_name("run-1", t);
            assert!(name.starts_with("strapsim/v1/run-1/"));
            assert_eq!(parse_service_name(&name), Some(("run-1", t)));
            assert_eq!(Topic::parse(t.as_str()), Some(t));
            assert_eq!(Topic::parse(t.file_stem()), Some(t));
        }
        assert_eq!(parse_service_name("strapsim/v0/run/nav"), None);
        assert_eq!(parse_service_name("strapsim/v1//nav"), None);
    }

    #[test]
    fn run_names_are_restricted_to_safe_characters() {
        assert!(is_valid_run_name("demo-2026_12.1"));
        assert!(!is_valid_run_name(""));
        assert!(!is_valid_run_name("a/b"));
        assert!(!is_valid_run_name(&"x".repeat(65)));
    }

    #[test]
    fn seconds_and_nanoseconds_round_trip() {
        for ns in [0i64, 1, 10_000_000, 599_990_000_000, 86_400_000_000_000, 3_333_333] {
            assert_eq!(s_to_ns(ns_to_s(ns)), ns);
        }
        assert_eq!(ns_to_s(10_000_000), 0.01);
    }

    #[test]
    fn end_of_stream_marker_is_flagged() {
        let eos = ImuSample::end_of_stream(7, 70);
        assert!(eos.header.is_end_of_stream());
        assert_eq!(eos.header.seq, 7);
        assert!(!ImuSample::default().header.is_end_of_stream());
    }
}
