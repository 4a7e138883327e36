//! strapsim-bridge: strapsim topics beyond one machine, over [Zenoh](https://zenoh.io).
//!
//! - [`wire`]: the pure part: key names (`strapsim/v1/<run>/<topic>`), the encoding that names
//!   the payload type and protocol version, frames of samples (their exact `#[repr(C)]` bytes,
//!   little endian), sequence-gap accounting.
//! - [`link`]: the Zenoh session of a bridge process: a peer with explicit TCP endpoints, no
//!   multicast scouting, no gossip (or a Zenoh configuration file).
//! - [`Outlet`]: one topic put on Zenoh, in frames; [`Intake`]: the topics of a run taken from
//!   Zenoh, decoded and checked, into one bounded queue.
//!
//! # Delivery per direction
//!
//! Reliability stays Zenoh's default, reliable, both ways (this build has the TCP transport
//! only, which is reliable anyway; Zenoh 1.10 marks the publisher's reliability setting
//! unstable). What differs is the congestion control of the publisher:
//! - [`Delivery::Lossless`]: `CongestionControl::Block`. A put waits while the link's queues
//!   are full, so a slow or stalled receiver holds the bridge, and the bridge (a lossless
//!   chain member) holds the chain: nothing is lost, the chain runs at the receiver's pace.
//! - [`Delivery::Tap`]: `CongestionControl::Drop`. A put that finds the queues full is dropped;
//!   the bridge never waits for the network and the chain never waits for the bridge beyond its
//!   tap buffer; the receiver sees the losses as sequence gaps.
//!
//! Every put is `express` (sent at once, not held for Zenoh's batching): the bridge makes its
//! own frames of up to [`wire::MAX_FRAME`] samples, as many as it drained in one go.

pub mod link;
pub mod wire;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::time::Duration;

use strapsim_protocol::{AnySample, Topic};
use zenoh::Wait;
use zenoh::qos::CongestionControl;

pub use link::{Link, LinkError, close};
pub use wire::{Arrival, FrameBuilder, Gap, GapCounter, WireError};
/// The Zenoh crate this bridge is built on (its `Session` is what [`Link::open`] returns).
pub use zenoh;

/// How the bridge delivers a topic (see the crate docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// Reliable, `CongestionControl::Block`: never loses, may hold the chain.
    Lossless,
    /// Reliable, `CongestionControl::Drop`: never holds the chain, may lose.
    Tap,
}

impl Delivery {
    pub fn congestion_control(self) -> CongestionControl {
        match self {
            Delivery::Lossless => CongestionControl::Block,
            Delivery::Tap => CongestionControl::Drop,
        }
    }
}

/// What went wrong bridging.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// The session could not be configured or opened.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// A key, encoding or frame is wrong.
    #[error(transparent)]
    Wire(#[from] WireError),
    /// Zenoh refused an operation on a key.
    #[error("key {key}: {what}: {message}")]
    Zenoh { key: String, what: &'static str, message: String },
}

fn zerr<'a>(key: &'a str, what: &'static str) -> impl FnOnce(zenoh::Error) -> BridgeError + 'a {
    move |e| BridgeError::Zenoh { key: key.to_owned(), what, message: e.to_string() }
}

/// One topic put on Zenoh, in frames.
pub struct Outlet {
    topic: Topic,
    key: String,
    publisher: zenoh::pubsub::Publisher<'static>,
    frame: FrameBuilder,
    /// Whether a subscriber of the key exists (kept by a matching listener).
    matching: Arc<AtomicBool>,
    _matching_listener: zenoh::matching::MatchingListener<()>,
    /// Frames put.
    pub frames: u64,
    /// Samples put (end of stream included).
    pub samples: u64,
    /// Sequence number of the last sample put.
    pub last_seq: Option<u64>,
}

impl core::fmt::Debug for Outlet {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Outlet")
            .field("key", &self.key)
            .field("samples", &self.samples)
            .finish_non_exhaustive()
    }
}

impl Outlet {
    /// A publisher of `topic` of run `run` on key `strapsim/v1/<run>/<topic>`, putting frames of
    /// up to `frame_max` samples.
    pub fn declare(
        session: &zenoh::Session,
        run: &str,
        topic: Topic,
        delivery: Delivery,
        frame_max: usize,
    ) -> Result<Outlet, BridgeError> {
        let key = wire::key(run, topic)?;
        let publisher = session
            .declare_publisher(key.clone())
            .encoding(zenoh::bytes::Encoding::from(wire::encoding(topic.payload()).as_str()))
            .congestion_control(delivery.congestion_control())
            .express(true)
            .wait()
            .map_err(zerr(&key, "declaring the publisher"))?;
        let matching = Arc::new(AtomicBool::new(false));
        let flag = matching.clone();
        let listener = publisher
            .matching_listener()
            .callback(move |status| flag.store(status.matching(), Ordering::Relaxed))
            .wait()
            .map_err(zerr(&key, "declaring the matching listener"))?;
        let now = publisher.matching_status().wait().map_err(zerr(&key, "matching status"))?.matching();
        matching.fetch_or(now, Ordering::Relaxed);
        Ok(Outlet {
            topic,
            key,
            publisher,
            matching,
            _matching_listener: listener,
            frame: FrameBuilder::new(topic.payload(), frame_max),
            frames: 0,
            samples: 0,
            last_seq: None,
        })
    }

    pub fn topic(&self) -> Topic {
        self.topic
    }

    pub fn key(&self) -> &str {
        &self.key
    }

    /// Adds a sample to the frame, and puts the frame once it is full.
    pub fn push(&mut self, sample: &AnySample) -> Result<(), BridgeError> {
        self.last_seq = Some(sample.header().seq);
        self.samples += 1;
        if self.frame.push(sample) {
            self.flush()?;
        }
        Ok(())
    }

    /// Puts what the frame holds.
    pub fn flush(&mut self) -> Result<(), BridgeError> {
        if let Some(bytes) = self.frame.take() {
            self.publisher.put(bytes).wait().map_err(zerr(&self.key, "putting a frame"))?;
            self.frames += 1;
        }
        Ok(())
    }

    /// Whether a subscriber of this key exists on the other side (no system call: a matching
    /// listener keeps it).
    pub fn matching(&self) -> bool {
        self.matching.load(Ordering::Relaxed)
    }
}

/// A frame that arrived for topic `inlet` of an [`Intake`]: its samples, or why they could not
/// be decoded.
#[derive(Debug)]
pub struct Arrived {
    pub inlet: usize,
    pub samples: Result<Vec<AnySample>, WireError>,
}

/// The topics of a run taken from Zenoh: one subscriber per key, every frame decoded (encoding
/// and length checked) into one bounded queue in arrival order. A full queue blocks Zenoh's
/// receiving side, which is the backpressure a lossless sender's `Block` waits on.
pub struct Intake {
    topics: Vec<Topic>,
    keys: Vec<String>,
    rx: Receiver<Arrived>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
}

impl core::fmt::Debug for Intake {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Intake").field("keys", &self.keys).finish_non_exhaustive()
    }
}

/// Frames the [`Intake`] queue holds.
pub const INTAKE_QUEUE: usize = 256;

impl Intake {
    /// Subscribes to `strapsim/v1/<run>/<topic>` for every topic.
    pub fn declare(session: &zenoh::Session, run: &str, topics: &[Topic]) -> Result<Intake, BridgeError> {
        let (tx, rx) = sync_channel::<Arrived>(INTAKE_QUEUE);
        let mut subscribers = Vec::with_capacity(topics.len());
        let mut keys = Vec::with_capacity(topics.len());
        for (inlet, &topic) in topics.iter().enumerate() {
            let key = wire::key(run, topic)?;
            let tx: SyncSender<Arrived> = tx.clone();
            let k = key.clone();
            let sub = session
                .declare_subscriber(key.clone())
                .callback(move |sample: zenoh::sample::Sample| {
                    let samples = decode(&k, topic, &sample);
                    // The receiving process has gone away when this fails: nothing to tell.
                    let _ = tx.send(Arrived { inlet, samples });
                })
                .wait()
                .map_err(zerr(&key, "declaring the subscriber"))?;
            subscribers.push(sub);
            keys.push(key);
        }
        Ok(Intake { topics: topics.to_vec(), keys, rx, _subscribers: subscribers })
    }

    pub fn topics(&self) -> &[Topic] {
        &self.topics
    }

    /// The key of topic `inlet`.
    pub fn key(&self, inlet: usize) -> &str {
        &self.keys[inlet]
    }

    /// The next frame, waiting up to `timeout`.
    pub fn recv_timeout(&self, timeout: Duration) -> Option<Arrived> {
        self.rx.recv_timeout(timeout).ok()
    }
}

fn decode(key: &str, topic: Topic, sample: &zenoh::sample::Sample) -> Result<Vec<AnySample>, WireError> {
    let kind = wire::parse_encoding(&sample.encoding().to_string())?;
    if kind != topic.payload() {
        return Err(WireError::WrongType {
            key: key.to_owned(),
            found: kind.type_name(),
            expected: topic.payload().type_name(),
        });
    }
    wire::decode_frame(kind, &sample.payload().to_bytes())
}
