//! The wire protocol every strapsim process and custom consumer shares: fixed-size `#[repr(C)]`
//! samples, their common header, topic and service names, and the CSV layouts; and the
//! interface of a stage ([`stage`]: [`Stage`], [`Source`], their [`Ports`] and drivers), which
//! the pure stage crates implement and strapsim-bus runs.
//!
//! The payloads: [`ImuSample`] (imu/ideal, imu/raw, imu/clean), [`TruthSample`] (truth),
//! [`NavSample`] (nav, nav/aided), and those of aided navigation in [`aided`]:
//! [`ImuErrorsSample`] (imu/errors), [`GnssSample`] (gnss), [`EkfStateSample`] (ekf/state).
//!
//! The payload types are declared once, in the `payloads!` list of this file: it makes
//! [`PayloadKind`], [`AnySample`] and the [`Sample`] impls, and [`with_payload!`] turns a kind
//! known at run time back into its type.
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

pub use aided::{EkfStateSample, GnssSample, ImuErrorsSample, fix};
pub use stage::{
    DriveError, Driver, Either, Ports, SeqCheck, SeqError, Source, SourceDriver, Stage, StageError,
};

/// Version of the wire layout. It is part of every service name, so processes of two
/// incompatible versions never open each other's services.
pub const PROTOCOL_VERSION: u32 = 2;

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
    /// Which of the protocol's payload types this is.
    const KIND: PayloadKind;
    fn header(&self) -> &SampleHeader;
    fn header_mut(&mut self) -> &mut SampleHeader;
    /// The end-of-stream marker: zero payload, [`flags::END_OF_STREAM`] set.
    fn end_of_stream(seq: u64, sim_time_ns: i64) -> Self;
    /// This sample as the payload-agnostic [`AnySample`].
    fn into_any(self) -> AnySample;
    /// The sample inside `any`, if it is of this type.
    fn from_any(any: &AnySample) -> Option<&Self>;
    /// `samples` as a block of any payload type.
    fn block(samples: &[Self]) -> AnyBlock<'_>;
    /// The samples of `block`, if they are of this type.
    fn from_block(block: AnyBlock<'_>) -> Option<&[Self]>;

    /// The first floating-point field that is NaN or infinite (its [`describe`] name, e.g.
    /// `state.vel_ned_m_s`), with its value.
    fn non_finite_field(&self) -> Option<(&'static str, f64)> {
        non_finite(Self::KIND, self.as_bytes())
    }
}

/// An f64 field of a payload: (name, offset, number of f64s).
type FloatField = (&'static str, usize, usize);

/// The f64 fields of each payload type.
fn float_fields(kind: PayloadKind) -> &'static [FloatField] {
    use std::sync::OnceLock;
    static FIELDS: OnceLock<Vec<(PayloadKind, Vec<FloatField>)>> = OnceLock::new();
    let all = FIELDS.get_or_init(|| {
        describe()
            .into_iter()
            .map(|t| {
                let kind = PayloadKind::ALL
                    .iter()
                    .copied()
                    .find(|k| k.type_name() == t.type_name)
                    .expect("describe() covers every payload type");
                let floats = t
                    .fields
                    .iter()
                    .filter(|f| f.kind.starts_with("f64"))
                    .map(|f| (f.name, f.offset, f.size / 8))
                    .collect();
                (kind, floats)
            })
            .collect()
    });
    all.iter().find(|(k, _)| *k == kind).map_or(&[], |(_, f)| f.as_slice())
}

fn non_finite(kind: PayloadKind, bytes: &[u8]) -> Option<(&'static str, f64)> {
    for &(name, offset, count) in float_fields(kind) {
        for i in 0..count {
            let at = offset + 8 * i;
            let v = f64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"));
            if !v.is_finite() {
                return Some((name, v));
            }
        }
    }
    None
}

/// Declares the protocol's payload types once: [`PayloadKind`], [`AnySample`] and the
/// [`Sample`] impls all come from this list.
macro_rules! payloads {
    ($($kind:ident => $ty:ident, $name:literal;)+) => {
        /// The payload types of the protocol, one per `#[repr(C)]` sample struct.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum PayloadKind {
            $($kind,)+
        }

        impl PayloadKind {
            /// Every payload type, in declaration order.
            pub const ALL: &'static [PayloadKind] = &[$(PayloadKind::$kind,)+];

            /// The iceoryx2 type name of this payload.
            pub fn type_name(self) -> &'static str {
                match self {
                    $(PayloadKind::$kind => $name,)+
                }
            }

            /// Size of one sample of this kind, bytes (on the wire and in a raw file).
            pub fn size(self) -> usize {
                match self {
                    $(PayloadKind::$kind => size_of::<$ty>(),)+
                }
            }
        }

        /// A sample of any payload type: how samples travel where the type is only known at
        /// run time (the offline twin's routing, recorders of several topics).
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub enum AnySample {
            $($kind($ty),)+
        }

        impl AnySample {
            pub fn kind(&self) -> PayloadKind {
                match self {
                    $(AnySample::$kind(_) => PayloadKind::$kind,)+
                }
            }

            pub fn header(&self) -> &SampleHeader {
                match self {
                    $(AnySample::$kind(s) => &s.header,)+
                }
            }

            pub fn header_mut(&mut self) -> &mut SampleHeader {
                match self {
                    $(AnySample::$kind(s) => &mut s.header,)+
                }
            }

            /// The end-of-stream marker of payload type `kind`.
            pub fn end_of_stream(kind: PayloadKind, seq: u64, sim_time_ns: i64) -> AnySample {
                match kind {
                    $(PayloadKind::$kind => AnySample::$kind(<$ty as Sample>::end_of_stream(seq, sim_time_ns)),)+
                }
            }

            /// The sample's bytes exactly as they are in shared memory.
            pub fn as_bytes(&self) -> &[u8] {
                match self {
                    $(AnySample::$kind(s) => s.as_bytes(),)+
                }
            }
        }

        /// Samples of one payload type, borrowed: a block of a topic as it sits in shared memory,
        /// for consumers of topics of several types that take whole blocks (no copy per sample,
        /// one dispatch per block).
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub enum AnyBlock<'a> {
            $($kind(&'a [$ty]),)+
        }

        impl AnyBlock<'_> {
            pub fn kind(&self) -> PayloadKind {
                match self {
                    $(AnyBlock::$kind(_) => PayloadKind::$kind,)+
                }
            }

            /// Number of samples.
            pub fn len(&self) -> usize {
                match self {
                    $(AnyBlock::$kind(b) => b.len(),)+
                }
            }

            pub fn is_empty(&self) -> bool {
                self.len() == 0
            }

            /// Hands every sample, copied into an [`AnySample`], to `f` until it returns true;
            /// returns whether it did.
            pub fn any_until(&self, mut f: impl FnMut(&AnySample) -> bool) -> bool {
                match self {
                    $(AnyBlock::$kind(b) => b.iter().any(|s| f(&AnySample::$kind(*s))),)+
                }
            }
        }

        $(
            impl Sample for $ty {
                const TYPE_NAME: &'static str = $name;
                const KIND: PayloadKind = PayloadKind::$kind;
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
                fn into_any(self) -> AnySample {
                    AnySample::$kind(self)
                }
                fn from_any(any: &AnySample) -> Option<&Self> {
                    match any {
                        AnySample::$kind(s) => Some(s),
                        #[allow(unreachable_patterns)]
                        _ => None,
                    }
                }
                fn block(samples: &[Self]) -> AnyBlock<'_> {
                    AnyBlock::$kind(samples)
                }
                fn from_block(block: AnyBlock<'_>) -> Option<&[Self]> {
                    match block {
                        AnyBlock::$kind(b) => Some(b),
                        #[allow(unreachable_patterns)]
                        _ => None,
                    }
                }
            }
        )+
    };
}

payloads! {
    Imu => ImuSample, "strapsim::ImuSample";
    Truth => TruthSample, "strapsim::TruthSample";
    Nav => NavSample, "strapsim::NavSample";
    ImuErrors => ImuErrorsSample, "strapsim::ImuErrorsSample";
    Gnss => GnssSample, "strapsim::GnssSample";
    EkfState => EkfStateSample, "strapsim::EkfStateSample";
}

/// Runs `$body` with the type alias `$t` set to the payload type of `$kind` (a [`PayloadKind`]):
/// how code that only knows a topic at run time calls generic code for its payload type.
///
/// ```
/// use strapsim_protocol::{PayloadKind, Sample, with_payload};
/// let size = with_payload!(PayloadKind::Imu, T => size_of::<T>());
/// assert_eq!(size, 96);
/// ```
#[macro_export]
macro_rules! with_payload {
    ($kind:expr, $t:ident => $body:expr) => {
        match $kind {
            $crate::PayloadKind::Imu => {
                type $t = $crate::ImuSample;
                $body
            }
            $crate::PayloadKind::Truth => {
                type $t = $crate::TruthSample;
                $body
            }
            $crate::PayloadKind::Nav => {
                type $t = $crate::NavSample;
                $body
            }
            $crate::PayloadKind::ImuErrors => {
                type $t = $crate::ImuErrorsSample;
                $body
            }
            $crate::PayloadKind::Gnss => {
                type $t = $crate::GnssSample;
                $body
            }
            $crate::PayloadKind::EkfState => {
                type $t = $crate::EkfStateSample;
                $body
            }
        }
    };
}

/// A topic of a run: a name inside the run (`imu/raw`) and the payload type it carries. Each is
/// an iceoryx2 publish-subscribe service (and an event service of the same name) called
/// `strapsim/v<PROTOCOL_VERSION>/<run>/<topic>`.
///
/// The well-known topics are the constants below. A second instance of a stage publishes on an
/// instance topic `<well-known>/<instance>` (e.g. `nav/raw`), of the well-known topic's type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Topic {
    name: &'static str,
    stem: &'static str,
    payload: PayloadKind,
}

impl Topic {
    /// [`TruthSample`]s from `truth`.
    pub const TRUTH: Topic = Topic { name: "truth", stem: "truth", payload: PayloadKind::Truth };
    /// Error-free [`ImuSample`]s from `truth`.
    pub const IMU_IDEAL: Topic = Topic { name: "imu/ideal", stem: "imu_ideal", payload: PayloadKind::Imu };
    /// [`ImuSample`]s with sensor errors, from `imu`.
    pub const IMU_RAW: Topic = Topic { name: "imu/raw", stem: "imu_raw", payload: PayloadKind::Imu };
    /// Denoised [`ImuSample`]s, from `denoise`.
    pub const IMU_CLEAN: Topic = Topic { name: "imu/clean", stem: "imu_clean", payload: PayloadKind::Imu };
    /// [`NavSample`]s from `ins`.
    pub const NAV: Topic = Topic { name: "nav", stem: "nav", payload: PayloadKind::Nav };
    /// [`ImuErrorsSample`]s from `imu`: the true sensor errors of each `imu/raw` sample.
    pub const IMU_ERRORS: Topic =
        Topic { name: "imu/errors", stem: "imu_errors", payload: PayloadKind::ImuErrors };
    /// [`GnssSample`]s from `gnss`: one per receiver epoch.
    pub const GNSS: Topic = Topic { name: "gnss", stem: "gnss", payload: PayloadKind::Gnss };
    /// [`NavSample`]s from `ekf`: the aided navigation solution.
    pub const NAV_AIDED: Topic = Topic { name: "nav/aided", stem: "nav_aided", payload: PayloadKind::Nav };
    /// [`EkfStateSample`]s from `ekf`: one per `gnss` sample processed.
    pub const EKF_STATE: Topic =
        Topic { name: "ekf/state", stem: "ekf_state", payload: PayloadKind::EkfState };

    /// A topic declared in code: a stage's output that is not a well-known topic (`stem` is the
    /// file-name form, `name` with `/` as `_`). [`Topic::register`] makes [`Topic::parse`] find it.
    pub const fn declare(name: &'static str, stem: &'static str, payload: PayloadKind) -> Topic {
        Topic { name, stem, payload }
    }

    /// Makes [`Topic::parse`] (and [`parse_service_name`]) know a declared topic in this process.
    pub fn register(topic: Topic) {
        let mut d = declared().lock().unwrap_or_else(|e| e.into_inner());
        if !d.contains(&topic) {
            d.push(topic);
        }
    }

    /// The well-known topics, in chain order.
    pub const WELL_KNOWN: [Topic; 9] = [
        Topic::TRUTH,
        Topic::IMU_IDEAL,
        Topic::IMU_RAW,
        Topic::IMU_ERRORS,
        Topic::IMU_CLEAN,
        Topic::NAV,
        Topic::GNSS,
        Topic::NAV_AIDED,
        Topic::EKF_STATE,
    ];

    /// The topic's name inside a run: `truth`, `imu/ideal`, `imu/raw`, `imu/clean`, `nav`, ...
    pub fn as_str(self) -> &'static str {
        self.name
    }

    /// A file-name friendly form: `truth`, `imu_ideal`, `nav_raw`, ...
    pub fn file_stem(self) -> &'static str {
        self.stem
    }

    pub fn payload(self) -> PayloadKind {
        self.payload
    }

    /// Parses a well-known topic (`imu/ideal`, or its file stem `imu_ideal`), or an instance
    /// topic `<well-known>/<instance>` (`nav/raw`, stem `nav_raw`) with an instance name of
    /// 1–32 characters of `[a-z0-9-]`.
    pub fn parse(s: &str) -> Option<Topic> {
        if let Some(t) = Topic::WELL_KNOWN.into_iter().find(|t| t.name == s || t.stem == s) {
            return Some(t);
        }
        let found = declared()
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .iter()
            .copied()
            .find(|t| t.name == s || t.stem == s);
        if found.is_some() {
            return found;
        }
        // The longest well-known prefix, then `/instance` (or `_instance` in a file stem).
        let (base, instance) = Topic::WELL_KNOWN
            .into_iter()
            .filter_map(|t| {
                let rest = s
                    .strip_prefix(t.name)
                    .and_then(|r| r.strip_prefix('/'))
                    .or_else(|| s.strip_prefix(t.stem).and_then(|r| r.strip_prefix('_')))?;
                Some((t, rest))
            })
            .max_by_key(|(t, _)| t.name.len())?;
        let valid = !instance.is_empty()
            && instance.len() <= 32
            && instance.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-');
        valid.then(|| Topic::instance(base, instance))
    }

    /// The instance topic `<base>/<instance>` (same payload type as `base`).
    fn instance(base: Topic, instance: &str) -> Topic {
        Topic {
            name: intern(format!("{}/{instance}", base.name)),
            stem: intern(format!("{}_{instance}", base.stem)),
            payload: base.payload,
        }
    }

    /// Position in [`Topic::WELL_KNOWN`] (instance topics after their base).
    fn rank(self) -> (usize, &'static str) {
        let base = Topic::WELL_KNOWN
            .iter()
            .enumerate()
            .filter(|(_, t)| self.name == t.name || self.name.starts_with(&format!("{}/", t.name)))
            .max_by_key(|(_, t)| t.name.len())
            .map_or(usize::MAX, |(i, _)| i);
        (base, self.name)
    }
}

/// The topics declared with [`Topic::register`].
fn declared() -> &'static std::sync::Mutex<Vec<Topic>> {
    static DECLARED: std::sync::OnceLock<std::sync::Mutex<Vec<Topic>>> = std::sync::OnceLock::new();
    DECLARED.get_or_init(Default::default)
}

/// Instance topic names live for the whole process: they are few and made once each.
fn intern(s: String) -> &'static str {
    use std::collections::HashSet;
    use std::sync::{Mutex, OnceLock};
    static NAMES: OnceLock<Mutex<HashSet<&'static str>>> = OnceLock::new();
    let mut names = NAMES.get_or_init(Default::default).lock().unwrap_or_else(|e| e.into_inner());
    if let Some(&n) = names.get(s.as_str()) {
        return n;
    }
    let leaked: &'static str = Box::leak(s.into_boxed_str());
    names.insert(leaked);
    leaked
}

/// Topics order as the chain runs: well-known topics in [`Topic::WELL_KNOWN`] order, each
/// instance topic right after its base.
impl Ord for Topic {
    fn cmp(&self, other: &Self) -> core::cmp::Ordering {
        self.rank().cmp(&other.rank())
    }
}

impl PartialOrd for Topic {
    fn partial_cmp(&self, other: &Self) -> Option<core::cmp::Ordering> {
        Some(self.cmp(other))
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

/// The iceoryx2 service name of `topic` in run `run`: `strapsim/v2/<run>/<topic>`.
pub fn service_name(run: &str, topic: Topic) -> String {
    format!("strapsim/v{PROTOCOL_VERSION}/{run}/{}", topic.as_str())
}

/// Splits a strapsim service name into run and topic.
pub fn parse_service_name(name: &str) -> Option<(&str, Topic)> {
    let rest = name.strip_prefix("strapsim/")?;
    let rest = rest.strip_prefix(&format!("v{PROTOCOL_VERSION}/"))?;
    // Run names have no `/` (is_valid_run_name), so the topic is everything after the first.
    let (run, topic) = rest.split_once('/')?;
    (!run.is_empty()).then_some(())?;
    Some((run, Topic::parse(topic)?))
}

/// Whether `run` is a valid run name: 1–64 characters of `[A-Za-z0-9_.-]`, not only dots (a
/// run name is also a folder name: `.` and `..` are not).
pub fn is_valid_run_name(run: &str) -> bool {
    !run.is_empty()
        && run.len() <= 64
        && run.bytes().all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'))
        && !run.bytes().all(|b| b == b'.')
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
            size: $crate::size_of_field(|v: &$ty| &v.$name),
            kind: $kind,
        }
    };
}

pub(crate) const fn size_of_field<T, F>(_: fn(&T) -> &F) -> usize {
    size_of::<F>()
}

pub mod aided;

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
    let mut errors = with_base(core::mem::offset_of!(ImuErrorsSample, header), header_fields());
    errors.extend(aided::imu_errors_fields());
    let mut gnss = with_base(core::mem::offset_of!(GnssSample, header), header_fields());
    gnss.extend(aided::gnss_fields());
    let mut ekf = with_base(core::mem::offset_of!(EkfStateSample, header), header_fields());
    ekf.extend(aided::ekf_state_fields());
    vec![
        layout::<ImuSample>(imu),
        layout::<TruthSample>(truth),
        layout::<NavSample>(nav),
        layout::<ImuErrorsSample>(errors),
        layout::<GnssSample>(gnss),
        layout::<EkfStateSample>(ekf),
    ]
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
            assert_eq!(<ImuErrorsSample as ZeroCopySend>::type_name(), ImuErrorsSample::TYPE_NAME);
            assert_eq!(<GnssSample as ZeroCopySend>::type_name(), GnssSample::TYPE_NAME);
            assert_eq!(<EkfStateSample as ZeroCopySend>::type_name(), EkfStateSample::TYPE_NAME);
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
        for t in Topic::WELL_KNOWN {
            let name = service_name("run-1", t);
            assert!(name.starts_with("strapsim/v2/run-1/"));
            assert_eq!(parse_service_name(&name), Some(("run-1", t)));
            assert_eq!(Topic::parse(t.as_str()), Some(t));
            assert_eq!(Topic::parse(t.file_stem()), Some(t));
        }
        assert_eq!(parse_service_name("strapsim/v1/run/nav"), None);
        assert_eq!(parse_service_name("strapsim/v2//nav"), None);
        let raw = Topic::parse("nav/raw").expect("an instance topic of nav");
        assert_eq!((raw.as_str(), raw.file_stem(), raw.payload()), ("nav/raw", "nav_raw", PayloadKind::Nav));
        assert_eq!(Topic::parse("nav_raw"), Some(raw));
        assert_eq!(parse_service_name("strapsim/v2/r/nav/raw"), Some(("r", raw)));
        assert_eq!(Topic::parse("imu/raw/b").map(Topic::payload), Some(PayloadKind::Imu));
        assert_eq!(Topic::parse("nav/"), None);
        assert_eq!(Topic::parse("nav/Raw"), None);
        assert_eq!(Topic::parse("gyro"), None);
    }

    #[test]
    fn topics_sort_in_chain_order_with_instances_after_their_base() {
        let mut t = [
            Topic::EKF_STATE,
            Topic::NAV_AIDED,
            Topic::NAV,
            Topic::parse("nav/raw").unwrap(),
            Topic::IMU_CLEAN,
            Topic::IMU_ERRORS,
            Topic::TRUTH,
        ];
        t.sort();
        let names: Vec<&str> = t.iter().map(|t| t.as_str()).collect();
        assert_eq!(names, ["truth", "imu/errors", "imu/clean", "nav", "nav/raw", "nav/aided", "ekf/state"]);
    }

    #[test]
    fn any_sample_round_trips_every_payload_type() {
        let imu = ImuSample { header: SampleHeader::new(3, 30), ..Default::default() };
        let any = imu.into_any();
        assert_eq!(any.kind(), PayloadKind::Imu);
        assert_eq!(ImuSample::from_any(&any), Some(&imu));
        assert_eq!(NavSample::from_any(&any), None);
        for &k in PayloadKind::ALL {
            let eos = AnySample::end_of_stream(k, 9, 90);
            assert!(eos.header().is_end_of_stream());
            assert_eq!(eos.as_bytes().len(), k.size());
            assert_eq!(with_payload!(k, T => <T as Sample>::KIND), k);
        }
    }

    #[test]
    fn run_names_are_restricted_to_safe_characters() {
        assert!(is_valid_run_name("demo-2026_12.1"));
        assert!(!is_valid_run_name(""));
        assert!(!is_valid_run_name("a/b"));
        assert!(!is_valid_run_name("."));
        assert!(!is_valid_run_name(".."));
        assert!(is_valid_run_name("a..b"));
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
    fn a_non_finite_value_is_named_by_its_field() {
        let mut s = NavSample::default();
        assert_eq!(s.non_finite_field(), None);
        s.state.vel_ned_m_s[1] = f64::NAN;
        let (name, v) = s.non_finite_field().unwrap();
        assert_eq!(name, "state.vel_ned_m_s");
        assert!(v.is_nan());
        let i = ImuSample { temperature_c: f64::INFINITY, ..Default::default() };
        assert_eq!(i.non_finite_field(), Some(("temperature_c", f64::INFINITY)));
    }

    #[test]
    fn end_of_stream_marker_is_flagged() {
        let eos = ImuSample::end_of_stream(7, 70);
        assert!(eos.header.is_end_of_stream());
        assert_eq!(eos.header.seq, 7);
        assert!(!ImuSample::default().header.is_end_of_stream());
    }
}
