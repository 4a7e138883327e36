//! The pure part of the bridge: Zenoh key names, the encoding string, frames of samples and
//! sequence-gap accounting. No I/O; everything here is unit tested.
//!
//! # What goes on the wire
//!
//! - Key: `strapsim/v1/<run>/<topic>` ([`key`]), e.g. `strapsim/v1/demo-1/imu/raw`. `v1` is
//!   the version of this key scheme; the payload's protocol version is in the encoding.
//! - Encoding: `application/octet-stream;<type name>;protocol=<version>` ([`encoding`]), e.g.
//!   `application/octet-stream;strapsim::ImuSample;protocol=2`.
//! - Payload: a frame of 1 to [`MAX_FRAME`] samples of the topic's payload type, back to back,
//!   each the exact bytes of its `#[repr(C)]` struct (the protocol's wire layout, little
//!   endian, as in shared memory and in `.raw` files: `strapsim protocol --describe`). No
//!   extra header: the sequence number is the first field of every sample's header, so a
//!   receiver sees every gap. A frame's length is a multiple of the sample size.

use strapsim_protocol::{AnySample, PROTOCOL_VERSION, PayloadKind, Topic, is_valid_run_name, with_payload};
use zerocopy::FromBytes;

#[cfg(target_endian = "big")]
compile_error!(
    "the bridge sends the in-memory bytes of the samples, which the protocol defines as little endian"
);

/// The first two chunks of every key: the key scheme and its version.
pub const KEY_PREFIX: &str = "strapsim/v1";

/// The MIME type part of every encoding.
pub const MIME: &str = "application/octet-stream";

/// Samples in one frame at most: as many as an iceoryx2 block as fast as possible.
pub const MAX_FRAME: usize = 32;

/// What is wrong with a key, an encoding or a frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// A run name that cannot be a key chunk (nor a run name anywhere else).
    #[error("`{0}` is not a valid run name (1-64 characters of A-Z a-z 0-9 _ . -)")]
    RunName(String),
    /// A key outside the scheme, or naming no known topic.
    #[error("key `{0}`: expected `{KEY_PREFIX}/<run>/<topic>` with a known topic")]
    Key(String),
    /// An encoding that is not the bridge's.
    #[error("encoding `{found}`: expected `{MIME};<payload type>;protocol=<version>`")]
    Encoding { found: String },
    /// An encoding naming a payload type this protocol does not have.
    #[error("encoding `{found}`: payload type `{type_name}` is not one of the protocol's")]
    UnknownType { found: String, type_name: String },
    /// Samples of another protocol version (their layout may differ).
    #[error(
        "encoding `{found}`: protocol version {version}, this strapsim speaks version {PROTOCOL_VERSION}"
    )]
    Version { found: String, version: String },
    /// A key whose samples are not of its topic's payload type.
    #[error("key {key}: carries {found}, the topic's payload type is {expected}")]
    WrongType { key: String, found: &'static str, expected: &'static str },
    /// A frame that is not a whole number of samples, or too many.
    #[error(
        "frame of {len} bytes: expected 1 to {MAX_FRAME} samples of {size} bytes ({type_name}), a multiple of {size}"
    )]
    FrameLength { len: usize, size: usize, type_name: &'static str },
}

/// The Zenoh key of `topic` in run `run`: `strapsim/v1/<run>/<topic>`.
pub fn key(run: &str, topic: Topic) -> Result<String, WireError> {
    if !is_valid_run_name(run) {
        return Err(WireError::RunName(run.to_owned()));
    }
    Ok(format!("{KEY_PREFIX}/{run}/{}", topic.as_str()))
}

/// The chunk under which a run's liveliness tokens live: `strapsim/v1/<run>/@live/<topic>`.
///
/// Zenoh never lets a wildcard match a chunk that starts with `@` (a verbatim chunk), so no
/// data key expression (`strapsim/v1/<run>/<topic>`, nor `strapsim/v1/<run>/**`) matches a
/// token key; and `@live/...` names no topic, so [`parse_key`] refuses it.
pub const LIVE_CHUNK: &str = "@live";

/// The key of the liveliness token a sender of `topic` in run `run` holds while it is there:
/// `strapsim/v1/<run>/@live/<topic>`.
pub fn live_key(run: &str, topic: Topic) -> Result<String, WireError> {
    if !is_valid_run_name(run) {
        return Err(WireError::RunName(run.to_owned()));
    }
    Ok(format!("{KEY_PREFIX}/{run}/{LIVE_CHUNK}/{}", topic.as_str()))
}

/// The chunk under which a receiver ([`crate::Intake`]) holds, per topic, a liveliness token
/// for as long as it is there: `strapsim/v1/<run>/@recv/<topic>/<receiver>`. A lossless sender
/// waits for the end-of-stream confirmation of every receiver that holds one (see the crate
/// docs); a receiver without it (e.g. a plain Zenoh subscriber) is not waited for.
pub const RECV_CHUNK: &str = "@recv";

/// The chunk under which a receiver declares, per topic, a liveliness token once it has handed
/// out that topic's end of stream: `strapsim/v1/<run>/@done/<topic>/<receiver>`.
pub const DONE_CHUNK: &str = "@done";

/// `strapsim/v1/<run>/<chunk>/<topic>/<receiver>`; `receiver` `*` gives the key expression of
/// every receiver of the topic.
fn receiver_token(chunk: &str, run: &str, topic: Topic, receiver: &str) -> Result<String, WireError> {
    if !is_valid_run_name(run) {
        return Err(WireError::RunName(run.to_owned()));
    }
    if receiver != "*" && (receiver.is_empty() || receiver.contains(['/', '*', '$', '#', '?', '@'])) {
        return Err(WireError::Key(receiver.to_owned()));
    }
    Ok(format!("{KEY_PREFIX}/{run}/{chunk}/{}/{receiver}", topic.as_str()))
}

/// The key of the liveliness token receiver `receiver` of `topic` in run `run` holds while it
/// is there: `strapsim/v1/<run>/@recv/<topic>/<receiver>` (`receiver` `*`: every receiver).
pub fn recv_key(run: &str, topic: Topic, receiver: &str) -> Result<String, WireError> {
    receiver_token(RECV_CHUNK, run, topic, receiver)
}

/// The key of the liveliness token receiver `receiver` of `topic` in run `run` declares once it
/// has handed out the end of stream: `strapsim/v1/<run>/@done/<topic>/<receiver>` (`receiver`
/// `*`: every receiver).
pub fn done_key(run: &str, topic: Topic, receiver: &str) -> Result<String, WireError> {
    receiver_token(DONE_CHUNK, run, topic, receiver)
}

/// The receiver named by a receiver token key (its last chunk).
pub fn receiver_of(token_key: &str) -> &str {
    token_key.rsplit('/').next().unwrap_or(token_key)
}

/// Splits a key into run and topic.
pub fn parse_key(key: &str) -> Result<(&str, Topic), WireError> {
    let bad = || WireError::Key(key.to_owned());
    let rest = key.strip_prefix(KEY_PREFIX).and_then(|r| r.strip_prefix('/')).ok_or_else(bad)?;
    // Run names have no `/`, so the topic is everything after the first.
    let (run, topic) = rest.split_once('/').ok_or_else(bad)?;
    if !is_valid_run_name(run) {
        return Err(bad());
    }
    Ok((run, Topic::parse(topic).ok_or_else(bad)?))
}

/// The encoding of samples of `kind`: `application/octet-stream;<type name>;protocol=<v>`.
pub fn encoding(kind: PayloadKind) -> String {
    format!("{MIME};{};protocol={PROTOCOL_VERSION}", kind.type_name())
}

/// The payload type an encoding string names, if it is of this protocol version.
pub fn parse_encoding(s: &str) -> Result<PayloadKind, WireError> {
    let bad = || WireError::Encoding { found: s.to_owned() };
    let rest = s.strip_prefix(MIME).and_then(|r| r.strip_prefix(';')).ok_or_else(bad)?;
    let (type_name, version) = rest.split_once(";protocol=").ok_or_else(bad)?;
    let kind = PayloadKind::ALL
        .iter()
        .copied()
        .find(|k| k.type_name() == type_name)
        .ok_or_else(|| WireError::UnknownType { found: s.to_owned(), type_name: type_name.to_owned() })?;
    if version != PROTOCOL_VERSION.to_string() {
        return Err(WireError::Version { found: s.to_owned(), version: version.to_owned() });
    }
    Ok(kind)
}

/// Collects samples of one payload type into a frame.
#[derive(Debug, Clone)]
pub struct FrameBuilder {
    kind: PayloadKind,
    buf: Vec<u8>,
    len: usize,
    max: usize,
}

impl FrameBuilder {
    /// A builder of frames of up to `max` samples (1 to [`MAX_FRAME`]) of `kind`.
    pub fn new(kind: PayloadKind, max: usize) -> Self {
        let max = max.clamp(1, MAX_FRAME);
        Self { kind, buf: Vec::with_capacity(max * kind.size()), len: 0, max }
    }

    pub fn kind(&self) -> PayloadKind {
        self.kind
    }

    /// Appends a sample; returns whether the frame is full. A sample of another payload type
    /// is a programming error of the caller (the bridge routes by topic).
    pub fn push(&mut self, sample: &AnySample) -> bool {
        debug_assert_eq!(sample.kind(), self.kind, "a frame holds samples of one payload type");
        self.buf.extend_from_slice(sample.as_bytes());
        self.len += 1;
        self.len >= self.max
    }

    /// Samples in the frame.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The frame's bytes, leaving the builder empty; None if it holds no sample.
    pub fn take(&mut self) -> Option<Vec<u8>> {
        if self.len == 0 {
            return None;
        }
        self.len = 0;
        let cap = self.buf.capacity();
        Some(std::mem::replace(&mut self.buf, Vec::with_capacity(cap)))
    }
}

/// The samples of a frame of `kind`.
pub fn decode_frame(kind: PayloadKind, bytes: &[u8]) -> Result<Vec<AnySample>, WireError> {
    let size = kind.size();
    if bytes.is_empty() || !bytes.len().is_multiple_of(size) || bytes.len() / size > MAX_FRAME {
        return Err(WireError::FrameLength { len: bytes.len(), size, type_name: kind.type_name() });
    }
    with_payload!(kind, T => {
        Ok(bytes
            .chunks_exact(size)
            .map(|c| {
                let s = T::read_from_bytes(c).expect("a chunk of exactly the sample size");
                strapsim_protocol::Sample::into_any(s)
            })
            .collect())
    })
}

/// Samples that did not arrive: `count` samples from seq `first`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Gap {
    pub first: u64,
    pub count: u64,
}

impl core::fmt::Display for Gap {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "lost {} samples at seq {}..{}", self.count, self.first, self.first + self.count)
    }
}

/// What one arriving sequence number means.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrival {
    /// The next one expected (or the first seen).
    InOrder,
    /// Samples were lost before this one.
    After(Gap),
    /// Not newer than the last one: a repeated sample or a restarted stream (`expected` was due).
    Stale { expected: u64 },
}

/// Sequence-gap accounting of one stream: what arrived, what was lost on the way, and where.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GapCounter {
    next: Option<u64>,
    /// Sequence number of the first sample seen.
    pub first: Option<u64>,
    /// Samples that arrived in order or after a gap.
    pub received: u64,
    /// Samples lost in gaps (after the first one seen).
    pub lost: u64,
    /// Number of gaps.
    pub gaps: u64,
    /// Samples that were not newer than the last one.
    pub stale: u64,
}

impl GapCounter {
    /// Expects the stream from seq 0: samples before the first one seen count as a gap.
    pub fn from_start() -> Self {
        Self { next: Some(0), ..Self::default() }
    }

    /// Accepts whatever sequence number comes first (a receiver that joins a running stream).
    pub fn from_any() -> Self {
        Self::default()
    }

    /// Accounts for one arriving sequence number.
    pub fn observe(&mut self, seq: u64) -> Arrival {
        if self.first.is_none() {
            self.first = Some(seq);
        }
        let expected = self.next.unwrap_or(seq);
        if seq < expected {
            self.stale += 1;
            return Arrival::Stale { expected };
        }
        self.next = Some(seq + 1);
        self.received += 1;
        if seq == expected {
            return Arrival::InOrder;
        }
        let gap = Gap { first: expected, count: seq - expected };
        self.lost += gap.count;
        self.gaps += 1;
        Arrival::After(gap)
    }

    /// The sequence number expected next.
    pub fn next(&self) -> Option<u64> {
        self.next
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use strapsim_protocol::{ImuSample, NavSample, Sample};

    #[test]
    fn keys_name_run_and_topic_and_parse_back() {
        assert_eq!(key("demo-1", Topic::IMU_RAW).unwrap(), "strapsim/v1/demo-1/imu/raw");
        assert_eq!(key("r", Topic::NAV).unwrap(), "strapsim/v1/r/nav");
        assert_eq!(parse_key("strapsim/v1/demo-1/imu/raw").unwrap(), ("demo-1", Topic::IMU_RAW));
        assert_eq!(parse_key("strapsim/v1/r/nav/aided").unwrap(), ("r", Topic::NAV_AIDED));
        for bad in ["strapsim/v2/r/nav", "strapsim/v1/r", "strapsim/v1/r/gyro", "strapsim/v1//nav", "x"] {
            assert_eq!(parse_key(bad), Err(WireError::Key(bad.into())), "{bad}");
        }
        assert_eq!(key("a/b", Topic::NAV), Err(WireError::RunName("a/b".into())));
        assert_eq!(key("..", Topic::NAV), Err(WireError::RunName("..".into())));
    }

    #[test]
    fn a_liveliness_key_is_no_data_key() {
        let live = live_key("demo-1", Topic::IMU_RAW).unwrap();
        assert_eq!(live, "strapsim/v1/demo-1/@live/imu/raw");
        assert_eq!(parse_key(&live), Err(WireError::Key(live.clone())));
        assert_eq!(live_key("a/b", Topic::NAV), Err(WireError::RunName("a/b".into())));
    }

    #[test]
    fn receiver_tokens_name_topic_and_receiver_and_are_no_data_keys() {
        let recv = recv_key("demo-1", Topic::IMU_RAW, "abc-0").unwrap();
        assert_eq!(recv, "strapsim/v1/demo-1/@recv/imu/raw/abc-0");
        let done = done_key("demo-1", Topic::NAV, "abc-0").unwrap();
        assert_eq!(done, "strapsim/v1/demo-1/@done/nav/abc-0");
        assert_eq!(done_key("r", Topic::NAV, "*").unwrap(), "strapsim/v1/r/@done/nav/*");
        assert_eq!(receiver_of(&recv), "abc-0");
        for k in [&recv, &done] {
            assert_eq!(parse_key(k), Err(WireError::Key(k.clone())));
        }
        for bad in ["", "a/b", "a*", "@x"] {
            assert_eq!(recv_key("r", Topic::NAV, bad), Err(WireError::Key(bad.into())), "{bad}");
        }
        assert_eq!(done_key("a/b", Topic::NAV, "x"), Err(WireError::RunName("a/b".into())));
    }

    #[test]
    fn encoding_names_type_and_protocol_version() {
        assert_eq!(encoding(PayloadKind::Imu), "application/octet-stream;strapsim::ImuSample;protocol=2");
        for &k in PayloadKind::ALL {
            assert_eq!(parse_encoding(&encoding(k)), Ok(k));
        }
        assert!(matches!(parse_encoding("text/plain;x"), Err(WireError::Encoding { .. })));
        assert!(matches!(
            parse_encoding("application/octet-stream;strapsim::Gyro;protocol=2"),
            Err(WireError::UnknownType { type_name, .. }) if type_name == "strapsim::Gyro"
        ));
        assert!(matches!(
            parse_encoding("application/octet-stream;strapsim::NavSample;protocol=1"),
            Err(WireError::Version { version, .. }) if version == "1"
        ));
        assert!(matches!(
            parse_encoding("application/octet-stream;strapsim::NavSample"),
            Err(WireError::Encoding { .. })
        ));
    }

    fn nav(seq: u64) -> AnySample {
        let mut s = NavSample::default();
        s.header.seq = seq;
        s.header.sim_time_ns = seq as i64 * 10_000_000;
        s.header.publish_mono_ns = 0x0102_0304_0506_0708;
        s.state.lat_rad = 0.5 + seq as f64;
        s.into_any()
    }

    #[test]
    fn a_frame_is_the_samples_bytes_back_to_back() {
        let mut f = FrameBuilder::new(PayloadKind::Nav, 3);
        assert!(f.take().is_none());
        assert!(!f.push(&nav(7)));
        assert!(!f.push(&nav(8)));
        assert!(f.push(&nav(9)), "full at 3");
        let bytes = f.take().unwrap();
        assert!(f.is_empty());
        let size = PayloadKind::Nav.size();
        assert_eq!(bytes.len(), 3 * size);
        // Little endian, the header first: seq at offset 0, publish_mono_ns at 24.
        assert_eq!(&bytes[..8], &7u64.to_le_bytes());
        assert_eq!(&bytes[size..size + 8], &8u64.to_le_bytes());
        assert_eq!(&bytes[24..32], &0x0102_0304_0506_0708u64.to_le_bytes());
        assert_eq!(&bytes[2 * size..], nav(9).as_bytes());
        assert_eq!(decode_frame(PayloadKind::Nav, &bytes).unwrap(), vec![nav(7), nav(8), nav(9)]);
    }

    #[test]
    fn a_frame_of_the_wrong_length_is_refused() {
        let size = PayloadKind::Imu.size();
        for len in [0, 1, size - 1, size + 1, (MAX_FRAME + 1) * size] {
            let err = decode_frame(PayloadKind::Imu, &vec![0u8; len]).unwrap_err();
            assert_eq!(err, WireError::FrameLength { len, size, type_name: "strapsim::ImuSample" });
        }
        let one = ImuSample::end_of_stream(5, 1).into_any();
        let got = decode_frame(PayloadKind::Imu, one.as_bytes()).unwrap();
        assert!(got[0].header().is_end_of_stream());
        assert_eq!(got[0].header().seq, 5);
        // A frame's size caps at MAX_FRAME.
        assert_eq!(FrameBuilder::new(PayloadKind::Imu, 1000).max, MAX_FRAME);
    }

    #[test]
    fn gaps_are_counted_where_they_are() {
        let mut g = GapCounter::from_start();
        assert_eq!(g.observe(0), Arrival::InOrder);
        assert_eq!(g.observe(1), Arrival::InOrder);
        let gap = Gap { first: 2, count: 3 };
        assert_eq!(g.observe(5), Arrival::After(gap));
        assert_eq!(gap.to_string(), "lost 3 samples at seq 2..5");
        assert_eq!(g.observe(5), Arrival::Stale { expected: 6 });
        assert_eq!(g.observe(6), Arrival::InOrder);
        assert_eq!((g.received, g.lost, g.gaps, g.stale, g.next()), (4, 3, 1, 1, Some(7)));

        let mut late = GapCounter::from_start();
        assert_eq!(late.observe(10), Arrival::After(Gap { first: 0, count: 10 }));

        let mut any = GapCounter::from_any();
        assert_eq!(any.observe(10), Arrival::InOrder);
        assert_eq!(any.first, Some(10));
        assert_eq!(any.observe(12), Arrival::After(Gap { first: 11, count: 1 }));
        assert_eq!((any.received, any.lost), (2, 1));
    }
}
