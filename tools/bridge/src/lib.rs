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
//!
//! The frame holding a stream's end-of-stream marker is put with `CongestionControl::Block`
//! in both modes, so that a tap's receiver learns that the stream ended even when the link was
//! full: that put waits for room on the link up to Zenoh's
//! `transport/link/tx/queue/congestion_control/block/wait_before_close`, which the bridge sets
//! with [`Link::open_sender`] to [`link::block_wait`] of its stall timeout (at least 5 s); a
//! link still full then is closed by Zenoh, and the receiver sees the sender go away.
//!
//! # A receiver never waits for a sender that is gone
//!
//! Every [`Outlet`] holds a Zenoh liveliness token on [`wire::live_key`]
//! (`strapsim/v1/<run>/@live/<topic>`) for as long as its session is open. An [`Intake`]
//! follows the tokens of its keys (a liveliness subscriber with history, so a sender that was
//! there before the intake counts too). When the token of a sender it has heard from goes away
//! before that key's end of stream (the sender process died, or the link broke), the intake
//! hands out what had arrived before and then fails with [`BridgeError::SenderGone`], naming
//! the key and the last seq received. Zenoh delivers a link's data before it declares the
//! link's tokens gone, and a session that closes drains what it queues (zenoh-transport 1.10:
//! for at most a keep-alive interval per batch, so a receiver far behind can still lose the
//! tail, and then fails); an outlet's token therefore has to be dropped only after its session is closed
//! ([`close`]): an explicit undeclaration travels at Zenoh's control priority and could
//! overtake frames still queued. [`IdleLimit`] bounds how long a key may stay silent while its
//! sender is, as far as Zenoh knows, alive.
//!
//! # A lossless sender knows that its receivers got the end of stream
//!
//! A closing session may drop the tail a receiver far behind has not taken yet, while
//! `close()` still succeeds. So an [`Intake`] holds, per key, a liveliness token
//! [`wire::recv_key`] (`strapsim/v1/<run>/@recv/<topic>/<receiver>`, declared after its
//! subscriber) and declares [`wire::done_key`] (`.../@done/<topic>/<receiver>`) once
//! [`Intake::next`] has handed out the key's end of stream. A lossless [`Outlet`] follows both
//! (with history); the receivers whose `@recv` token is there when it puts the end of stream (as
//! its liveliness subscriber delivered them, and as a liveliness query made just before the put
//! finds them: the subscriber may deliver a token only after the receiver matched) are the ones
//! it is owed to, and [`Outlet::confirmation`] says whether each has confirmed
//! (`@done` seen, even if it left since), is still pending, or left without confirming. A
//! receiver without a `@recv` token (a plain Zenoh subscriber) is not waited for; a tap follows
//! no receivers.

pub mod link;
pub mod wire;

use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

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
    /// The sender of a key went away (its liveliness token is gone) before the key's end of
    /// stream.
    #[error(
        "key {key}: the sender went away before the end of the stream (its liveliness token {token} is gone); {}",
        last_received(*last_seq)
    )]
    SenderGone { key: String, token: String, last_seq: Option<u64> },
    /// Nothing arrived on a key for longer than the idle limit.
    #[error(
        "key {key}: nothing arrived for {seconds:.1} s (the idle timeout) {}; {}",
        if last_seq.is_some() { "before the end of the stream" } else { "since the receiver subscribed" },
        last_received(*last_seq)
    )]
    Idle { key: String, seconds: f64, last_seq: Option<u64> },
}

fn last_received(seq: Option<u64>) -> String {
    seq.map_or("no sample was received".into(), |s| format!("the last seq received: {s}"))
}

fn zerr<'a>(key: &'a str, what: &'static str) -> impl FnOnce(zenoh::Error) -> BridgeError + 'a {
    move |e| BridgeError::Zenoh { key: key.to_owned(), what, message: e.to_string() }
}

/// How long a lossless [`Outlet`] waits, at the end of stream, for the replies of its query of
/// the receivers' `@recv` tokens (a query that every peer answered returns before).
pub const RECEIVER_QUERY_TIMEOUT: Duration = Duration::from_secs(2);

/// One topic put on Zenoh, in frames.
pub struct Outlet {
    topic: Topic,
    key: String,
    delivery: Delivery,
    session: zenoh::Session,
    publisher: zenoh::pubsub::Publisher<'static>,
    /// Held while the outlet exists: receivers see the sender go away when it does.
    _token: zenoh::liveliness::LivelinessToken,
    /// Lossless: the receivers of the key and their end-of-stream confirmations.
    receivers: Option<Arc<Mutex<Receivers>>>,
    /// `strapsim/v1/<run>/@recv/<topic>/*`: the receivers' tokens.
    recv_expr: String,
    _receiver_subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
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
    /// up to `frame_max` samples, and its liveliness token on `strapsim/v1/<run>/@live/<topic>`
    /// (drop the outlet only after closing the session, see the crate docs).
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
        let receivers = Arc::new(Mutex::new(Receivers::default()));
        let mut receiver_subscribers = Vec::new();
        if delivery == Delivery::Lossless {
            for (expr, done) in
                [(wire::recv_key(run, topic, "*")?, false), (wire::done_key(run, topic, "*")?, true)]
            {
                let r = receivers.clone();
                let sub = session
                    .liveliness()
                    .declare_subscriber(expr.clone())
                    .history(true)
                    .callback(move |sample: zenoh::sample::Sample| {
                        let id = wire::receiver_of(sample.key_expr().as_str()).to_owned();
                        let put = sample.kind() == zenoh::sample::SampleKind::Put;
                        let mut r = r.lock().unwrap_or_else(|p| p.into_inner());
                        match (done, put) {
                            (false, true) => {
                                r.alive.insert(id);
                            }
                            (false, false) => {
                                r.alive.remove(&id);
                                r.left.insert(id);
                            }
                            (true, true) => {
                                r.done.insert(id);
                            }
                            (true, false) => {}
                        }
                    })
                    .wait()
                    .map_err(zerr(&expr, "declaring the liveliness subscriber"))?;
                receiver_subscribers.push(sub);
            }
        }
        let live = wire::live_key(run, topic)?;
        let token = session
            .liveliness()
            .declare_token(live.clone())
            .wait()
            .map_err(zerr(&live, "declaring the liveliness token"))?;
        Ok(Outlet {
            topic,
            key,
            delivery,
            session: session.clone(),
            publisher,
            _token: token,
            receivers: (delivery == Delivery::Lossless).then_some(receivers),
            recv_expr: wire::recv_key(run, topic, "*")?,
            _receiver_subscribers: receiver_subscribers,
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

    /// Adds a sample to the frame, and puts the frame once it is full or holds the end of
    /// stream (that frame with `CongestionControl::Block` whatever the delivery, see the crate
    /// docs).
    pub fn push(&mut self, sample: &AnySample) -> Result<(), BridgeError> {
        self.last_seq = Some(sample.header().seq);
        self.samples += 1;
        let full = self.frame.push(sample);
        if sample.header().is_end_of_stream() {
            // The receivers there when the end of stream goes out are the ones it is owed to:
            // those whose `@recv` token the liveliness subscriber delivered, and those a query
            // of the tokens finds (a receiver's token may reach the subscriber only after the
            // receiver's data subscriber matched, and so after its end of stream).
            // A failed query leaves the subscriber's set: the end of stream goes out whatever
            // happens, and the failure is reported after it.
            let mut query_failure = None;
            if let Some(r) = &self.receivers {
                let queried = self.query_receivers().unwrap_or_else(|e| {
                    query_failure = Some(e);
                    Vec::new()
                });
                let mut r = r.lock().unwrap_or_else(|p| p.into_inner());
                for id in queried {
                    if !r.left.contains(&id) {
                        r.alive.insert(id);
                    }
                }
                r.owed = Some(r.alive.clone());
            }
            self.flush_end()?;
            if let Some(e) = query_failure {
                return Err(e);
            }
        } else if full {
            self.flush()?;
        }
        Ok(())
    }

    /// The receivers whose `@recv` token of this key is there now, by a liveliness query of
    /// `strapsim/v1/<run>/@recv/<topic>/*` ([`RECEIVER_QUERY_TIMEOUT`] at most).
    fn query_receivers(&self) -> Result<Vec<String>, BridgeError> {
        let replies = self
            .session
            .liveliness()
            .get(self.recv_expr.clone())
            .timeout(RECEIVER_QUERY_TIMEOUT)
            .wait()
            .map_err(zerr(&self.recv_expr, "querying the liveliness tokens"))?;
        let mut ids = Vec::new();
        // Ends when every reply arrived or the query timed out.
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result() {
                ids.push(wire::receiver_of(sample.key_expr().as_str()).to_owned());
            }
        }
        Ok(ids)
    }

    /// Puts the frame that holds the end of stream so that it is not dropped.
    fn flush_end(&mut self) -> Result<(), BridgeError> {
        if self.delivery == Delivery::Lossless {
            return self.flush();
        }
        if let Some(bytes) = self.frame.take() {
            self.session
                .put(self.key.clone(), bytes)
                .encoding(self.publisher.encoding().clone())
                .congestion_control(CongestionControl::Block)
                .express(true)
                .wait()
                .map_err(zerr(&self.key, "putting the end of stream"))?;
            self.frames += 1;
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

    /// Lossless: whether the receivers owed this key's end of stream confirmed it (see the crate
    /// docs). A tap, and a key whose end of stream was not put, owe nothing.
    pub fn confirmation(&self) -> Confirmation {
        let Some(r) = &self.receivers else { return Confirmation::Confirmed };
        let r = r.lock().unwrap_or_else(|p| p.into_inner());
        let Some(owed) = &r.owed else { return Confirmation::Confirmed };
        let pending: Vec<String> = owed.difference(&r.done).cloned().collect();
        let left: Vec<String> = pending.iter().filter(|id| !r.alive.contains(*id)).cloned().collect();
        if pending.is_empty() {
            Confirmation::Confirmed
        } else if !left.is_empty() {
            Confirmation::Left { receivers: left, owed: owed.len() }
        } else {
            Confirmation::Pending { receivers: pending, owed: owed.len() }
        }
    }

    /// Lossless: how many receivers of this key the outlet knows of now (their `@recv` tokens;
    /// Zenoh delivers the tokens of receivers that were there before the outlet asynchronously).
    pub fn receivers(&self) -> usize {
        self.receivers.as_ref().map_or(0, |r| r.lock().unwrap_or_else(|p| p.into_inner()).alive.len())
    }

    /// Whether samples were pushed that have not been put yet (the frame being filled).
    pub fn holds_samples(&self) -> bool {
        !self.frame.is_empty()
    }
}

/// What a lossless [`Outlet`] knows of the receivers of its key (ids from their tokens).
#[derive(Debug, Default)]
struct Receivers {
    /// Receivers whose `@recv` token is there.
    alive: BTreeSet<String>,
    /// Receivers that declared their `@done` token (ever: one that then left has confirmed).
    done: BTreeSet<String>,
    /// Receivers whose `@recv` token went away (an id is never declared again).
    left: BTreeSet<String>,
    /// The receivers there when the end of stream was put (None: not put yet).
    owed: Option<BTreeSet<String>>,
}

/// Whether the receivers owed a key's end of stream confirmed it ([`Outlet::confirmation`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Confirmation {
    /// Every receiver owed the end of stream confirmed it (or none is owed it).
    Confirmed,
    /// These receivers (of `owed`) are there and have not confirmed yet.
    Pending { receivers: Vec<String>, owed: usize },
    /// These receivers (of `owed`) went away without confirming.
    Left { receivers: Vec<String>, owed: usize },
}

/// A frame that arrived for topic `inlet` of an [`Intake`]: its samples, or why they could not
/// be decoded.
#[derive(Debug)]
pub struct Arrived {
    pub inlet: usize,
    pub samples: Result<Vec<AnySample>, WireError>,
}

/// What an [`Intake`] hands out.
#[derive(Debug)]
pub enum Received {
    /// A frame.
    Frame(Arrived),
    /// The sender of topic `inlet` is there (its liveliness token appeared; once per key).
    Sender { inlet: usize },
}

/// What the intake's Zenoh callbacks queue, in the order Zenoh delivers it.
enum Event {
    Frame(Arrived),
    Live { inlet: usize, alive: bool },
}

/// How long a key of an [`Intake`] may stay silent before its end of stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdleLimit {
    /// Longest time without a frame once the key's first frame has arrived.
    pub limit: Duration,
    /// Whether the limit also bounds the wait for the first frame (from the intake's
    /// declaration); otherwise that wait is unbounded.
    pub before_first: bool,
}

/// The idle limit of a receiver that is not given one: 30 s after the first frame, longer than
/// any pause of a live run (a lossless bridge holds a chain for at most its stall timeout,
/// 5 s by default), unbounded before it.
pub const DEFAULT_IDLE_LIMIT: IdleLimit = IdleLimit { limit: Duration::from_secs(30), before_first: false };

/// What an intake knows of one key.
#[derive(Debug, Clone, Default)]
struct Stream {
    /// The sender's liveliness token was seen.
    heard: bool,
    /// The sender's liveliness token went away.
    gone: bool,
    ended: bool,
    last_seq: Option<u64>,
}

/// The topics of a run taken from Zenoh: one subscriber per key, every frame decoded (encoding
/// and length checked) into one bounded queue in arrival order, together with the senders'
/// liveliness (see the crate docs). A full queue blocks Zenoh's receiving side, which is the
/// backpressure a lossless sender's `Block` waits on.
pub struct Intake {
    topics: Vec<Topic>,
    keys: Vec<String>,
    live_keys: Vec<String>,
    rx: Receiver<Event>,
    streams: Vec<Stream>,
    /// Per key, when its last frame reached the Zenoh callback: ns since `since` plus 1 (0:
    /// none yet). Stamped before the frame queues, so a frame still in the queue counts.
    stamps: Arc<Vec<AtomicU64>>,
    since: Instant,
    /// When [`Intake::next`] last returned.
    last_call: Instant,
    /// Silence is counted from here at the earliest: the last time this process came back
    /// after being away for long (silence while it did not ask is not the sender's).
    quiet_from: Instant,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    _live_subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    session: zenoh::Session,
    /// Per key: the `@done` token's key, and the token once the end of stream was handed out.
    done_keys: Vec<String>,
    done_tokens: Vec<Option<zenoh::liveliness::LivelinessToken>>,
    /// Per key: the `@recv` token, held while the intake exists.
    _recv_tokens: Vec<zenoh::liveliness::LivelinessToken>,
    /// A `@done` token that could not be declared, returned by the next [`Intake::next`] or
    /// [`Intake::finish`].
    failure: Option<BridgeError>,
}

/// Tells the receivers of one process apart (with the session's Zenoh id).
static INTAKES: AtomicU64 = AtomicU64::new(0);

impl core::fmt::Debug for Intake {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Intake").field("keys", &self.keys).finish_non_exhaustive()
    }
}

/// Frames the [`Intake`] queue holds.
pub const INTAKE_QUEUE: usize = 256;

impl Intake {
    /// Subscribes to `strapsim/v1/<run>/<topic>` for every topic, and to the liveliness of
    /// their senders (`strapsim/v1/<run>/@live/<topic>`, with history). Declares, per topic, the
    /// receiver's token `strapsim/v1/<run>/@recv/<topic>/<receiver>` after the subscriber (a
    /// sender that knows the token can reach the subscriber), and
    /// `strapsim/v1/<run>/@done/<topic>/<receiver>` once [`Intake::next`] has handed out the
    /// topic's end of stream; `<receiver>` is the session's Zenoh id and a number.
    pub fn declare(session: &zenoh::Session, run: &str, topics: &[Topic]) -> Result<Intake, BridgeError> {
        let (tx, rx) = sync_channel::<Event>(INTAKE_QUEUE);
        let since = Instant::now();
        let stamps: Arc<Vec<AtomicU64>> = Arc::new(topics.iter().map(|_| AtomicU64::new(0)).collect());
        let mut subscribers = Vec::with_capacity(2 * topics.len());
        let mut keys = Vec::with_capacity(topics.len());
        let mut live_keys = Vec::with_capacity(topics.len());
        let mut live_subscribers = Vec::with_capacity(topics.len());
        let mut done_keys = Vec::with_capacity(topics.len());
        let mut recv_tokens = Vec::with_capacity(topics.len());
        let receiver = format!("{}-{}", session.zid(), INTAKES.fetch_add(1, Ordering::Relaxed));
        for (inlet, &topic) in topics.iter().enumerate() {
            let key = wire::key(run, topic)?;
            let live = wire::live_key(run, topic)?;
            let recv = wire::recv_key(run, topic, &receiver)?;
            done_keys.push(wire::done_key(run, topic, &receiver)?);
            let data_tx: SyncSender<Event> = tx.clone();
            let k = key.clone();
            let stamp = stamps.clone();
            let sub = session
                .declare_subscriber(key.clone())
                .callback(move |sample: zenoh::sample::Sample| {
                    stamp[inlet].store(since.elapsed().as_nanos() as u64 + 1, Ordering::Relaxed);
                    let samples = decode(&k, topic, &sample);
                    // The receiving process has gone away when this fails: nothing to tell.
                    let _ = data_tx.send(Event::Frame(Arrived { inlet, samples }));
                })
                .wait()
                .map_err(zerr(&key, "declaring the subscriber"))?;
            subscribers.push(sub);
            // After the subscriber, on the same session: a sender that sees the token (its
            // liveliness subscriber, or its query at the end of stream) has the subscriber's
            // declaration too, so the end of stream it then puts reaches this receiver.
            recv_tokens.push(
                session
                    .liveliness()
                    .declare_token(recv.clone())
                    .wait()
                    .map_err(zerr(&recv, "declaring the liveliness token"))?,
            );
            let live_tx: SyncSender<Event> = tx.clone();
            let sub = session
                .liveliness()
                .declare_subscriber(live.clone())
                .history(true)
                .callback(move |sample: zenoh::sample::Sample| {
                    let alive = sample.kind() == zenoh::sample::SampleKind::Put;
                    let _ = live_tx.send(Event::Live { inlet, alive });
                })
                .wait()
                .map_err(zerr(&live, "declaring the liveliness subscriber"))?;
            live_subscribers.push(sub);
            keys.push(key);
            live_keys.push(live);
        }
        Ok(Intake {
            topics: topics.to_vec(),
            keys,
            live_keys,
            rx,
            streams: vec![Stream::default(); topics.len()],
            stamps,
            since,
            last_call: since,
            quiet_from: since,
            _subscribers: subscribers,
            _live_subscribers: live_subscribers,
            session: session.clone(),
            done_tokens: topics.iter().map(|_| None).collect(),
            done_keys,
            _recv_tokens: recv_tokens,
            failure: None,
        })
    }

    pub fn topics(&self) -> &[Topic] {
        &self.topics
    }

    /// The key of topic `inlet`.
    pub fn key(&self, inlet: usize) -> &str {
        &self.keys[inlet]
    }

    /// The liveliness token key of topic `inlet`'s sender.
    pub fn live_key(&self, inlet: usize) -> &str {
        &self.live_keys[inlet]
    }

    /// Whether the end of stream of topic `inlet` has arrived.
    pub fn has_ended(&self, inlet: usize) -> bool {
        self.streams[inlet].ended
    }

    /// The next frame or sender, waiting up to `wait` (None: nothing came meanwhile).
    ///
    /// Fails with [`BridgeError::SenderGone`] once the sender of a key that has not ended went
    /// away and every frame that had arrived before was handed out, and with
    /// [`BridgeError::Idle`] when a key that has not ended stays silent beyond `idle`.
    ///
    /// A key's end of stream is handed out even when declaring its `@done` token fails, and
    /// the other keys go on; [`Intake::finish`] returns that failure once the consumer is done.
    pub fn next(&mut self, wait: Duration, idle: IdleLimit) -> Result<Option<Received>, BridgeError> {
        let called = Instant::now();
        // The caller was away for long (busy, or blocked downstream): silence until now may be
        // this process's own, so it is counted from now.
        if called.duration_since(self.last_call) > idle.limit / 2 {
            self.quiet_from = called;
        }
        self.last_call = called;
        self.check_idle(called, idle)?;
        let draining = self.streams.iter().any(|s| s.gone && !s.ended);
        let event = if draining { self.rx.try_recv().ok() } else { self.rx.recv_timeout(wait).ok() };
        let now = Instant::now();
        // Stopped inside the wait (SIGSTOP, a debugger, a paused machine): the receive thread
        // may not have stamped what waits on the socket yet, so silence is counted from now too.
        if now.duration_since(called) > wait.saturating_add(idle.limit / 2) {
            self.quiet_from = now;
        }
        self.last_call = now;
        match event {
            Some(Event::Frame(arrived)) => {
                let s = &mut self.streams[arrived.inlet];
                if let Ok(samples) = &arrived.samples {
                    if let Some(last) = samples.last() {
                        s.last_seq = Some(last.header().seq);
                    }
                    s.ended |= samples.iter().any(|x| x.header().is_end_of_stream());
                }
                if s.ended && self.done_tokens[arrived.inlet].is_none() {
                    let done = &self.done_keys[arrived.inlet];
                    // The end of stream is handed out even if the confirmation cannot be
                    // declared (the consumer still finishes its files); the failure comes from
                    // [`Intake::finish`].
                    match self.session.liveliness().declare_token(done.clone()).wait() {
                        Ok(token) => self.done_tokens[arrived.inlet] = Some(token),
                        Err(e) => {
                            if self.failure.is_none() {
                                self.failure = Some(zerr(done, "declaring the liveliness token")(e));
                            }
                        }
                    }
                }
                Ok(Some(Received::Frame(arrived)))
            }
            Some(Event::Live { inlet, alive: true }) => {
                let s = &mut self.streams[inlet];
                s.gone = false;
                Ok((!std::mem::replace(&mut s.heard, true)).then_some(Received::Sender { inlet }))
            }
            Some(Event::Live { inlet, alive: false }) => {
                let heard_data = self.stamps[inlet].load(Ordering::Relaxed) > 0;
                let s = &mut self.streams[inlet];
                s.gone = s.heard || heard_data;
                Ok(None)
            }
            None if draining => {
                let i = self.streams.iter().position(|s| s.gone && !s.ended).expect("draining");
                Err(BridgeError::SenderGone {
                    key: self.keys[i].clone(),
                    token: self.live_keys[i].clone(),
                    last_seq: self.streams[i].last_seq,
                })
            }
            None => Ok(None),
        }
    }

    /// For a consumer done with the intake: fails if the `@done` token of a key whose end of
    /// stream was handed out could not be declared (its sender then does not learn that this
    /// receiver got everything).
    pub fn finish(&mut self) -> Result<(), BridgeError> {
        self.failure.take().map_or(Ok(()), Err)
    }

    /// Fails if a key that has not ended has been silent beyond `idle` at `now`.
    fn check_idle(&self, now: Instant, idle: IdleLimit) -> Result<(), BridgeError> {
        for (i, s) in self.streams.iter().enumerate().filter(|(_, s)| !s.ended) {
            let stamp = self.stamps[i].load(Ordering::Relaxed);
            let from = if stamp > 0 {
                self.since + Duration::from_nanos(stamp - 1)
            } else if idle.before_first {
                self.since
            } else {
                continue;
            };
            if now.saturating_duration_since(from.max(self.quiet_from)) > idle.limit {
                return Err(BridgeError::Idle {
                    key: self.keys[i].clone(),
                    seconds: idle.limit.as_secs_f64(),
                    last_seq: s.last_seq,
                });
            }
        }
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;
    use zenoh::key_expr::KeyExpr;

    #[test]
    fn no_data_key_expression_matches_a_liveliness_token() {
        let token = KeyExpr::try_from(wire::live_key("r", Topic::IMU_RAW).unwrap()).unwrap();
        let recv = KeyExpr::try_from(wire::recv_key("r", Topic::IMU_RAW, "z-0").unwrap()).unwrap();
        let done = KeyExpr::try_from(wire::done_key("r", Topic::NAV, "z-0").unwrap()).unwrap();
        for data in ["strapsim/v1/r/imu/raw", "strapsim/v1/r/**", "strapsim/v1/*/**", "strapsim/**", "**"] {
            let data = KeyExpr::try_from(data).unwrap();
            for t in [&token, &recv, &done] {
                assert!(!data.intersects(t), "{data} matches {t}");
            }
        }
        // A sender follows every receiver of its topic, and only of its topic.
        let all = KeyExpr::try_from(wire::done_key("r", Topic::NAV, "*").unwrap()).unwrap();
        assert!(all.intersects(&done));
        assert!(
            !KeyExpr::try_from(wire::done_key("r", Topic::IMU_RAW, "*").unwrap()).unwrap().intersects(&done)
        );
        assert!(!all.intersects(&recv));
        // The receiver's liveliness subscription is the exact token key.
        assert!(KeyExpr::try_from("strapsim/v1/r/@live/imu/raw").unwrap().intersects(&token));
    }

    /// A sending and a receiving session linked over loopback (a free port, no scouting).
    fn linked() -> (zenoh::Session, zenoh::Session) {
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let ep = format!("tcp/127.0.0.1:{port}");
        let rx = Link::Listen(vec![ep.clone()]).open().unwrap();
        let tx = Link::Connect(vec![ep]).open_sender(Duration::from_secs(5)).unwrap();
        (tx, rx)
    }

    fn nav(seq: u64) -> AnySample {
        use strapsim_protocol::Sample;
        let mut s = strapsim_protocol::NavSample::default();
        s.header.seq = seq;
        s.into_any()
    }

    /// Hands out what the intake gives until it fails (a 60 s guard against hanging): the seqs
    /// of the frames, whether the sender was announced, and the error.
    fn follow(intake: &mut Intake, idle: IdleLimit) -> (Vec<u64>, bool, BridgeError) {
        let (mut seqs, mut announced) = (Vec::new(), false);
        let start = Instant::now();
        loop {
            assert!(start.elapsed() < Duration::from_secs(60), "the intake never failed");
            match intake.next(Duration::from_millis(50), idle) {
                Ok(Some(Received::Frame(a))) => {
                    seqs.extend(a.samples.unwrap().iter().map(|s| s.header().seq))
                }
                Ok(Some(Received::Sender { inlet })) => {
                    assert_eq!(inlet, 0);
                    announced = true;
                }
                Ok(None) => {}
                Err(e) => return (seqs, announced, e),
            }
        }
    }

    #[test]
    fn an_intake_hands_out_what_arrived_then_fails_when_the_sender_is_gone() {
        let (tx, rx) = linked();
        let run = format!("t-gone-{}", std::process::id());
        let mut intake = Intake::declare(&rx, &run, &[Topic::NAV]).unwrap();
        let mut out = Outlet::declare(&tx, &run, Topic::NAV, Delivery::Lossless, 1).unwrap();
        wait_for_receivers(&out, 0);
        for seq in 0..5 {
            out.push(&nav(seq)).unwrap();
        }
        // The sender goes away without an end of stream.
        close(tx).unwrap();
        drop(out);
        // An idle limit far beyond the guard: only the liveliness can end it.
        let idle = IdleLimit { limit: Duration::from_secs(3600), before_first: true };
        let (seqs, announced, err) = follow(&mut intake, idle);
        assert!(announced, "the sender's token was seen");
        assert_eq!(seqs, [0, 1, 2, 3, 4], "everything that was sent is handed out first");
        let live = wire::live_key(&run, Topic::NAV).unwrap();
        assert!(
            matches!(&err, BridgeError::SenderGone { key, token, last_seq: Some(4) } if *key == wire::key(&run, Topic::NAV).unwrap() && *token == live),
            "{err}"
        );
        assert!(!intake.has_ended(0));
        drop(intake);
        close(rx).unwrap();
    }

    /// Waits until `out`'s confirmation is not pending (a 60 s guard against hanging).
    fn settled(out: &Outlet) -> Confirmation {
        let start = Instant::now();
        loop {
            match out.confirmation() {
                Confirmation::Pending { .. } if start.elapsed() < Duration::from_secs(60) => {
                    std::thread::sleep(Duration::from_millis(1))
                }
                c => return c,
            }
        }
    }

    /// Waits until `out` has a matching subscriber and knows `receivers` receivers (a 60 s
    /// guard against hanging).
    fn wait_for_receivers(out: &Outlet, receivers: usize) {
        let start = Instant::now();
        while !out.matching() || out.receivers() < receivers {
            assert!(start.elapsed() < Duration::from_secs(60), "no subscriber");
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Puts nav samples 0, 1, 2 and the end of stream (seq 3): one frame when the outlet's
    /// frames hold four samples.
    fn put_three_and_end(out: &mut Outlet) {
        use strapsim_protocol::Sample;
        for seq in 0..3 {
            out.push(&nav(seq)).unwrap();
        }
        out.push(&strapsim_protocol::NavSample::end_of_stream(3, 0).into_any()).unwrap();
    }

    /// Reads `intake` until its end of stream (a 60 s guard against hanging).
    fn read_to_end(intake: &mut Intake) {
        let idle = IdleLimit { limit: Duration::from_secs(3600), before_first: true };
        let start = Instant::now();
        while !intake.has_ended(0) {
            assert!(start.elapsed() < Duration::from_secs(60), "no end of stream");
            intake.next(Duration::from_millis(50), idle).unwrap();
        }
    }

    #[test]
    fn a_lossless_outlet_learns_which_receivers_confirmed_the_end_of_stream() {
        let (tx, rx) = linked();
        let run = format!("t-done-{}", std::process::id());
        // Two receivers: one takes the end of stream, the other leaves without it.
        let mut taker = Intake::declare(&rx, &run, &[Topic::NAV]).unwrap();
        let quitter = Intake::declare(&rx, &run, &[Topic::NAV]).unwrap();
        let mut out = Outlet::declare(&tx, &run, Topic::NAV, Delivery::Lossless, 4).unwrap();
        // Matching comes before the receivers' tokens: both must be known when the end goes out.
        wait_for_receivers(&out, 2);
        assert_eq!(out.confirmation(), Confirmation::Confirmed, "nothing is owed before the end");
        put_three_and_end(&mut out);
        assert!(
            matches!(out.confirmation(), Confirmation::Pending { owed: 2, .. }),
            "{:?}",
            out.confirmation()
        );
        read_to_end(&mut taker);
        let start = Instant::now();
        // The taker's confirmation arrives; the quitter, still there, has not confirmed.
        loop {
            match out.confirmation() {
                Confirmation::Pending { receivers, owed: 2 } if receivers.len() == 1 => break,
                c => assert!(start.elapsed() < Duration::from_secs(60), "{c:?}"),
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        drop(quitter);
        let c = settled(&out);
        assert!(matches!(&c, Confirmation::Left { receivers, owed: 2 } if receivers.len() == 1), "{c:?}");
        drop(taker);
        close(rx).unwrap();
        drop(out);
        close(tx).unwrap();
    }

    #[test]
    fn a_lossless_outlet_owes_the_end_of_stream_to_a_receiver_its_query_finds() {
        let (tx, rx) = linked();
        let run = format!("t-query-{}", std::process::id());
        let mut taker = Intake::declare(&rx, &run, &[Topic::NAV]).unwrap();
        let mut out = Outlet::declare(&tx, &run, Topic::NAV, Delivery::Lossless, 4).unwrap();
        wait_for_receivers(&out, 1);
        // As if the receiver's `@recv` token had not reached the liveliness subscriber yet
        // (it may arrive after the receiver matched): only the query at the end finds it.
        out.receivers.as_ref().unwrap().lock().unwrap().alive.clear();
        assert_eq!(out.receivers(), 0);
        put_three_and_end(&mut out);
        assert!(
            matches!(out.confirmation(), Confirmation::Pending { owed: 1, .. }),
            "{:?}",
            out.confirmation()
        );
        read_to_end(&mut taker);
        assert_eq!(settled(&out), Confirmation::Confirmed);
        drop(taker);
        close(rx).unwrap();
        drop(out);
        close(tx).unwrap();
    }

    #[test]
    fn an_intake_hands_out_the_end_of_stream_even_if_it_cannot_confirm_it() {
        let (tx, rx) = linked();
        let run = format!("t-confirm-fails-{}", std::process::id());
        let mut intake = Intake::declare(&rx, &run, &[Topic::NAV]).unwrap();
        let mut out = Outlet::declare(&tx, &run, Topic::NAV, Delivery::Lossless, 4).unwrap();
        wait_for_receivers(&out, 0);
        // One frame: three samples and the end of stream.
        put_three_and_end(&mut out);
        let start = Instant::now();
        while intake.stamps[0].load(Ordering::Relaxed) == 0 {
            assert!(start.elapsed() < Duration::from_secs(60), "no frame");
            std::thread::sleep(Duration::from_millis(1));
        }
        // The frame reached the intake's callback; with the session closed, the `@done` token
        // cannot be declared any more.
        rx.close().wait().unwrap();
        let idle = IdleLimit { limit: Duration::from_secs(3600), before_first: true };
        let mut seqs = Vec::new();
        while !intake.has_ended(0) {
            assert!(start.elapsed() < Duration::from_secs(60), "no end of stream");
            match intake.next(Duration::from_millis(50), idle) {
                Ok(Some(Received::Frame(a))) => {
                    seqs.extend(a.samples.unwrap().iter().map(|s| s.header().seq))
                }
                Ok(_) => {}
                Err(e) => panic!("the end of stream was not handed out: {e}"),
            }
        }
        assert_eq!(seqs, [0, 1, 2, 3]);
        // The other keys would go on: the next call does not fail; `finish` does, once.
        if let Err(e) = intake.next(Duration::from_millis(1), idle) {
            panic!("the failure cut the intake short: {e}");
        }
        let err = intake.finish().unwrap_err();
        assert!(
            matches!(&err, BridgeError::Zenoh { key, what: "declaring the liveliness token", .. } if *key == intake.done_keys[0]),
            "{err}"
        );
        assert!(intake.finish().is_ok(), "reported twice");
        drop(intake);
        drop(out);
        close(tx).unwrap();
    }

    #[test]
    fn an_intake_with_an_idle_limit_fails_when_nothing_comes() {
        let (tx, rx) = linked();
        let run = format!("t-idle-{}", std::process::id());
        let mut intake = Intake::declare(&rx, &run, &[Topic::NAV]).unwrap();
        let idle = IdleLimit { limit: Duration::from_millis(300), before_first: true };
        let (seqs, _, err) = follow(&mut intake, idle);
        assert!(seqs.is_empty());
        assert!(matches!(err, BridgeError::Idle { last_seq: None, .. }), "{err}");
        drop(intake);
        close(rx).unwrap();
        close(tx).unwrap();
    }

    #[test]
    fn receiver_errors_name_the_key_and_the_last_seq() {
        let gone = BridgeError::SenderGone {
            key: "strapsim/v1/r/nav".into(),
            token: "strapsim/v1/r/@live/nav".into(),
            last_seq: Some(41),
        };
        assert_eq!(
            gone.to_string(),
            "key strapsim/v1/r/nav: the sender went away before the end of the stream (its liveliness token strapsim/v1/r/@live/nav is gone); the last seq received: 41"
        );
        let idle = BridgeError::Idle { key: "strapsim/v1/r/nav".into(), seconds: 2.0, last_seq: None };
        assert_eq!(
            idle.to_string(),
            "key strapsim/v1/r/nav: nothing arrived for 2.0 s (the idle timeout) since the receiver subscribed; no sample was received"
        );
    }
}
