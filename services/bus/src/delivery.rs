//! The delivery policy of every subscriber, decided by its port name, and what a publisher does
//! when a subscriber's buffer is full.
//!
//! | port name | who | policy | when its buffer is full |
//! |---|---|---|---|
//! | `chain/<stage>` | the run's stages and recorder | lossless | the publisher waits as long as the subscriber lives; past the stall limit it says on stderr who it waits for |
//! | `lossless/<name>` | a consumer that opts in | lossless | the publisher waits up to the stall limit, then fails naming the consumer |
//! | anything else | every other consumer: a tap | lossy for itself | the sample is dropped for that subscriber alone; it sees a sequence gap; the chain never waits (but for the end-of-stream marker, up to [`TAP_END_GRACE`]) |
//!
//! iceoryx2 calls the publisher's backpressure handler for the one receiver whose buffer is
//! full ([`BackpressureInfo::receiver_port_id`]); the handler looks the receiver up in the
//! table the publisher keeps of its subscribers and answers Retry, DiscardData (that receiver
//! only) or DiscardDataAndFail.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::service::dynamic_config::publish_subscribe::SubscriberDetails;

use crate::retry::retry_interrupted;
use crate::{LIVENESS_TICK, cleanup_dead_nodes, stop_requested};

/// Port-name prefix of a consumer that opts in to lossless delivery (see the module docs).
pub const LOSSLESS_PREFIX: &str = "lossless/";

/// How long a lossless opt-in consumer may block a publisher before the publisher fails, and a
/// chain member before the publisher says who it waits for (`--stall-timeout`).
pub const DEFAULT_STALL_TIMEOUT: Duration = Duration::from_secs(5);

/// The delivery policy of one subscriber.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Policy {
    /// A member of the run's chain (`chain/`): lossless, waited for as long as it lives.
    Chain,
    /// A consumer that opted in (`lossless/`): lossless up to the stall limit.
    Lossless,
    /// Any other consumer: its samples are dropped when its buffer is full.
    Tap,
}

impl Policy {
    /// The policy a subscriber's port name asks for.
    pub fn of(port_name: &str) -> Policy {
        if port_name.starts_with(crate::CHAIN_PREFIX) {
            Policy::Chain
        } else if port_name.starts_with(LOSSLESS_PREFIX) {
            Policy::Lossless
        } else {
            Policy::Tap
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Policy::Chain => "chain (lossless)",
            Policy::Lossless => "lossless",
            Policy::Tap => "tap (may lose)",
        }
    }
}

/// A node's name and process, as `Node::list` knows them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    pub name: String,
    pub pid: i32,
}

/// The name and pid of the node with id `id`, if it is alive.
pub fn node_info(id: u128) -> Option<NodeInfo> {
    let mut found = None;
    let _ = retry_interrupted("listing the iceoryx2 nodes", || {
        found = None;
        Node::<ipc::Service>::list(Config::global_config(), |state| {
            if let NodeState::Alive(view) = &state
                && view.id().value() == id
            {
                found = view
                    .details()
                    .as_ref()
                    .map(|d| NodeInfo { name: d.name().as_str().to_owned(), pid: d.process_id().value() });
                return CallbackProgression::Stop;
            }
            CallbackProgression::Continue
        })
    });
    found
}

/// One subscriber of a publisher's topic.
#[derive(Debug, Clone)]
pub struct Receiver {
    pub port_name: String,
    pub node_id: u128,
    pub policy: Policy,
    /// Samples dropped for this subscriber (taps only).
    pub dropped: u64,
    /// The publisher's sample count at this subscriber's last drop.
    last_drop: u64,
    /// Whether the current stall has been reported.
    warned: bool,
}

/// Who blocked a publisher past the stall limit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Stall {
    pub port_name: String,
    pub node: Option<NodeInfo>,
    pub waited: Duration,
}

impl core::fmt::Display for Stall {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "subscriber `{}`", self.port_name)?;
        match &self.node {
            Some(n) if n.name.is_empty() => write!(f, " of an unnamed node (pid {})", n.pid),
            Some(n) => write!(f, " of node `{}` (pid {})", n.name, n.pid),
            None => write!(f, " (its node is gone)"),
        }
    }
}

/// Retries of a send blocked on a full chain or lossless buffer that iceoryx2 spends yielding
/// before each further retry sleeps [`BLOCKED_RETRY_SLEEP`].
pub const BLOCKED_SPIN_RETRIES: u64 = 16;
/// How long a blocked send sleeps between retries after [`BLOCKED_SPIN_RETRIES`]: iceoryx2
/// itself yields ~10 000 times first, and on a machine with fewer cores than the chain has
/// processes those yields take CPU time from the very consumer being waited for (profiled:
/// ~40 % of the upstream stages' CPU in an as-fast-as-possible run that records CSV). A full
/// buffer holds thousands of samples, so the consumer never runs dry meanwhile.
pub const BLOCKED_RETRY_SLEEP: Duration = Duration::from_micros(50);

/// The signals a send blocked on a full chain or lossless buffer defers until it returns.
///
/// iceoryx2 0.10 waits for room in a full buffer with an `AdaptiveWait`
/// (iceoryx2-cal `zero_copy_connection/common.rs`, `Sender::blocking_send`), whose
/// `clock_nanosleep` (iceoryx2-bb-posix `adaptive_wait.rs`, `AdaptiveWait::wait_impl`) fails with
/// EINTR when a signal handler runs; `blocking_send` then gives up with
/// `ZeroCopySendError::InternalError`, which the publisher reports as a bare
/// `SendError::InternalError` after the sample reached only some of its subscribers. iceoryx2's
/// `SignalHandler` installs its handler without `SA_RESTART` on SIGCONT, SIGUSR1, SIGUSR2,
/// SIGPROF, SIGURG, SIGVTALRM and SIGABRT, so any of them ends a wait that should go on
/// (SIGCONT: after the process was stopped and continued). They are blocked in the sending
/// thread while it waits, and delivered once the send returns; a stopped process is continued
/// by SIGCONT all the same. SIGINT, SIGTERM and SIGHUP stay deliverable: they end the wait as a
/// stop ([`crate::stop_requested`]).
pub const DEFERRED_SIGNALS: [libc::c_int; 7] = [
    libc::SIGCONT,
    libc::SIGUSR1,
    libc::SIGUSR2,
    libc::SIGPROF,
    libc::SIGURG,
    libc::SIGVTALRM,
    libc::SIGABRT,
];

/// How long a tap's full buffer holds up the end-of-stream marker: a tap that reads at all gets
/// the end of its stream; one that stopped reading does not hold the publisher longer.
pub const TAP_END_GRACE: Duration = Duration::from_secs(1);

/// A publisher's table of its subscribers, shared with its backpressure handler.
#[derive(Debug, Default)]
pub(crate) struct Receivers {
    by_id: HashMap<u128, Receiver>,
    /// Subscriber ids in the order they were seen (their drop-board slots).
    order: Vec<u128>,
    /// A drop count changed since the board was last written.
    pub(crate) dropped_changed: bool,
    /// The subscriber that made the last send fail.
    pub(crate) stalled: Option<Stall>,
    /// The chain or lossless subscriber whose full buffer the current send waited for last
    /// (its id), and how long it had waited then.
    pub(crate) waiting: Option<(u128, Duration)>,
}

/// What the publisher tells its handler about the sample being sent, without a lock.
#[derive(Debug, Default)]
pub(crate) struct Sending {
    /// Samples sent, those of the block being sent included.
    pub(crate) count: AtomicU64,
    /// Samples in the block being sent.
    pub(crate) len: AtomicU64,
    /// The sample being sent is the end-of-stream marker.
    pub(crate) end: AtomicBool,
    /// The sending thread's signal mask before the handler blocked [`DEFERRED_SIGNALS`] for a
    /// blocked send; the publisher restores it once the send returns.
    pub(crate) saved_mask: Mutex<Option<libc::sigset_t>>,
    /// `saved_mask` holds a mask (read without the lock on every send).
    pub(crate) masked: AtomicBool,
    /// The handler dropped samples for a tap since the drop board was last written.
    pub(crate) dropped: AtomicBool,
}

impl Sending {
    /// Blocks [`DEFERRED_SIGNALS`] in the calling thread (the sending one: iceoryx2 calls the
    /// backpressure handler from `send`), once per send.
    fn defer_signals(&self) {
        if self.masked.load(Ordering::Relaxed) {
            return;
        }
        let mut saved = self.saved_mask.lock().unwrap_or_else(|e| e.into_inner());
        // SAFETY: sigset_t is plain data, filled by sigemptyset/sigaddset; pthread_sigmask
        // writes the old mask into `old`.
        unsafe {
            let mut set: libc::sigset_t = core::mem::zeroed();
            libc::sigemptyset(&mut set);
            for sig in DEFERRED_SIGNALS {
                libc::sigaddset(&mut set, sig);
            }
            let mut old: libc::sigset_t = core::mem::zeroed();
            if libc::pthread_sigmask(libc::SIG_BLOCK, &set, &mut old) == 0 {
                *saved = Some(old);
                self.masked.store(true, Ordering::Relaxed);
            }
        }
    }

    /// A guard that calls [`Sending::restore_signals`] when dropped: around a send, so that
    /// the mask comes back however the send ends.
    pub(crate) fn restore_on_drop(&self) -> impl Drop + '_ {
        struct Restore<'a>(&'a Sending);
        impl Drop for Restore<'_> {
            fn drop(&mut self) {
                self.0.restore_signals();
            }
        }
        Restore(self)
    }

    /// Gives the sending thread its signal mask back after a send whose wait
    /// [`Sending::defer_signals`] changed it; a deferred signal is delivered now.
    pub(crate) fn restore_signals(&self) {
        if !self.masked.swap(false, Ordering::Relaxed) {
            return;
        }
        if let Some(old) = self.saved_mask.lock().unwrap_or_else(|e| e.into_inner()).take() {
            // SAFETY: a mask pthread_sigmask returned for this thread.
            unsafe { libc::pthread_sigmask(libc::SIG_SETMASK, &old, core::ptr::null_mut()) };
        }
    }
}

impl Receivers {
    /// Adds the subscribers it does not know yet.
    pub(crate) fn update(&mut self, details: &SubscriberDetails) {
        let id = details.subscriber_id.value();
        if !self.by_id.contains_key(&id) {
            self.order.push(id);
        }
        self.by_id.entry(id).or_insert_with(|| {
            let port_name = details.subscriber_name.to_string();
            Receiver {
                policy: Policy::of(&port_name),
                port_name,
                node_id: details.node_id.value(),
                dropped: 0,
                last_drop: 0,
                warned: false,
            }
        });
    }

    /// (id, dropped) of every subscriber, in the order they were seen.
    pub(crate) fn counts(&self) -> Vec<(u128, u64)> {
        self.order.iter().map(|id| (*id, self.by_id[id].dropped)).collect()
    }

    /// The wait `waiting` noted (a subscriber's id, how long) as a [`Stall`], its node looked
    /// up now.
    pub(crate) fn stall(&self, (id, waited): (u128, Duration)) -> Option<Stall> {
        let rx = self.by_id.get(&id)?;
        Some(Stall { port_name: rx.port_name.clone(), node: node_info(rx.node_id), waited })
    }

    /// Every subscriber seen so far, with what was dropped for it.
    pub(crate) fn all(&self) -> Vec<Receiver> {
        let mut v: Vec<Receiver> = self.by_id.values().cloned().collect();
        v.sort_by(|a, b| a.port_name.cmp(&b.port_name));
        v
    }
}

/// The backpressure handler of a publisher of `topic`.
pub(crate) fn handler(
    topic: &'static str,
    receivers: Arc<Mutex<Receivers>>,
    sending: Arc<Sending>,
    stall_timeout: Duration,
) -> impl Fn(&BackpressureInfo) -> BackpressureAction + Send + 'static {
    move |info: &BackpressureInfo| {
        if stop_requested() {
            return BackpressureAction::DiscardDataAndFail;
        }
        let ending = sending.end.load(Ordering::Relaxed);
        let sends = sending.count.load(Ordering::Relaxed);
        let len = sending.len.load(Ordering::Relaxed);
        let mut r = receivers.lock().unwrap_or_else(|e| e.into_inner());
        let Some(rx) = r.by_id.get_mut(&info.receiver_port_id) else {
            // Not in the table yet: a consumer that attached after the last update, so not a
            // member of the chain (they all exist before the first sample).
            return BackpressureAction::DiscardData;
        };
        let stalled = info.elapsed_time >= stall_timeout;
        if !stalled {
            rx.warned = false;
        }
        match rx.policy {
            // A tap that kept up until the end gets the marker; one that was dropping samples
            // anyway (stopped, or too slow) does not hold the publisher up for it.
            Policy::Tap if ending && rx.last_drop + len < sends && info.elapsed_time < TAP_END_GRACE => {
                // Waiting for the marker's room is a wait like any other (see `DEFERRED_SIGNALS`).
                sending.defer_signals();
                BackpressureAction::Retry
            }
            Policy::Tap => {
                rx.dropped += len;
                rx.last_drop = sends;
                r.dropped_changed = true;
                sending.dropped.store(true, Ordering::Relaxed);
                BackpressureAction::DiscardData
            }
            Policy::Lossless if stalled => {
                let stall = Stall {
                    port_name: rx.port_name.clone(),
                    node: node_info(rx.node_id),
                    waited: info.elapsed_time,
                };
                r.stalled = Some(stall);
                BackpressureAction::DiscardDataAndFail
            }
            policy => {
                sending.defer_signals();
                let id = info.receiver_port_id;
                if stalled && policy == Policy::Chain && !rx.warned {
                    rx.warned = true;
                    let stall = Stall {
                        port_name: rx.port_name.clone(),
                        node: node_info(rx.node_id),
                        waited: info.elapsed_time,
                    };
                    r.waiting = Some((id, info.elapsed_time));
                    drop(r);
                    let _ = std::io::Write::write_fmt(
                        &mut std::io::stderr(),
                        format_args!(
                            "strapsim: topic {topic}: waiting for chain member {stall} for {:.1} s (stopped, too slow, or held up itself: a chain member that waits for the next one logs so too, and the one holding the run is named by the earliest such message and logs none)\n",
                            info.elapsed_time.as_secs_f64()
                        ),
                    );
                } else {
                    r.waiting = Some((id, info.elapsed_time));
                    drop(r);
                }
                // A SIGKILLed subscriber would block the publisher forever: clean up dead nodes.
                if info.elapsed_time >= LIVENESS_TICK && info.retries.is_multiple_of(20) {
                    cleanup_dead_nodes();
                }
                if info.retries >= BLOCKED_SPIN_RETRIES {
                    std::thread::sleep(BLOCKED_RETRY_SLEEP);
                }
                BackpressureAction::Retry
            }
        }
    }
}

/// One slot of a topic's drop board: a subscriber and the samples dropped for it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("strapsim::DropSlot")]
#[repr(C)]
pub struct DropSlot {
    /// `UniqueSubscriberId` value (low, high 64 bits); 0, 0: a free slot.
    pub subscriber_lo: u64,
    pub subscriber_hi: u64,
    pub dropped: u64,
}

impl DropSlot {
    pub fn subscriber(&self) -> u128 {
        u128::from(self.subscriber_lo) | (u128::from(self.subscriber_hi) << 64)
    }
}

/// The iceoryx2 service name of `topic`'s drop board in `run`: a blackboard the topic's
/// publisher writes (one slot per subscriber) and `strapsim topics` reads. Outside the
/// `strapsim/` prefix, so no consumer mistakes it for a topic.
pub fn drop_board_name(run: &str, topic: strapsim_protocol::Topic) -> String {
    format!("strapsim-drops/v{}/{run}/{topic}", strapsim_protocol::PROTOCOL_VERSION)
}

/// Slots of a drop board: one per subscriber a topic can have.
pub const DROP_SLOTS: u32 = crate::MAX_SUBSCRIBERS as u32;

/// The publisher's side of a drop board.
pub(crate) struct DropBoard {
    _service: iceoryx2::service::port_factory::blackboard::PortFactory<ipc::Service, u32>,
    _writer: iceoryx2::port::writer::Writer<ipc::Service, u32>,
    slots: Vec<iceoryx2::port::writer::EntryHandleMut<ipc::Service, u32, DropSlot>>,
}

impl core::fmt::Debug for DropBoard {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("DropBoard").field("slots", &self.slots.len()).finish_non_exhaustive()
    }
}

impl DropBoard {
    /// Creates the board, or None if it cannot (it only serves `strapsim topics`).
    pub(crate) fn create(
        node: &Node<ipc::Service>,
        run: &str,
        topic: strapsim_protocol::Topic,
    ) -> Option<Self> {
        let name = ServiceName::new(&drop_board_name(run, topic)).ok()?;
        let service = retry_interrupted(format_args!("topic {topic}: creating the drop board"), || {
            let mut creator = node.service_builder(&name).blackboard_creator::<u32>();
            for k in 0..DROP_SLOTS {
                creator = creator.add::<DropSlot>(k, DropSlot::default());
            }
            creator.create()
        })
        .ok()?;
        let writer =
            retry_interrupted(format_args!("topic {topic}: creating the drop board's writer"), || {
                service.writer_builder().create()
            })
            .ok()?;
        let slots = (0..DROP_SLOTS).map(|k| writer.entry::<DropSlot>(&k).ok()).collect::<Option<Vec<_>>>()?;
        Some(DropBoard { _service: service, _writer: writer, slots })
    }

    /// Writes every subscriber's count (in the order of `receivers`, one slot each).
    pub(crate) fn write(&self, receivers: &[(u128, u64)]) {
        for (slot, &(id, dropped)) in self.slots.iter().zip(receivers) {
            slot.update_with_copy(DropSlot {
                subscriber_lo: id as u64,
                subscriber_hi: (id >> 64) as u64,
                dropped,
            });
        }
    }
}

/// The drop counts of `topic` in `run` by subscriber id, if its publisher keeps a board.
pub fn read_drop_board(
    node: &Node<ipc::Service>,
    run: &str,
    topic: strapsim_protocol::Topic,
) -> HashMap<u128, u64> {
    let mut out = HashMap::new();
    let Ok(name) = ServiceName::new(&drop_board_name(run, topic)) else { return out };
    let Ok(service) = retry_interrupted(format_args!("topic {topic}: opening the drop board"), || {
        node.service_builder(&name).blackboard_opener::<u32>().open()
    }) else {
        return out;
    };
    let Ok(reader) =
        retry_interrupted(format_args!("topic {topic}: creating the drop board's reader"), || {
            service.reader_builder().create()
        })
    else {
        return out;
    };
    for k in 0..DROP_SLOTS {
        if let Ok(e) = reader.entry::<DropSlot>(&k) {
            let s = *e.get();
            if s.subscriber() != 0 {
                out.insert(s.subscriber(), s.dropped);
            }
        }
    }
    out
}
