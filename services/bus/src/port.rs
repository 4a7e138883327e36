//! One process's node and the typed ports of a run's topics, plus [`Inlet`]: a subscriber of
//! any payload type behind one object-safe interface, for loops over topics of several types.

use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample as IoxSample;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use strapsim_protocol::{AnyBlock, AnySample, Sample, Topic, service_name, with_payload};

use crate::delivery::{self, DEFAULT_STALL_TIMEOUT, DropBoard, Receiver, Receivers, Sending};
use crate::error::{BusError, NodeError, OpenError, PortError, ReceiveError, SendError};
use crate::retry::retry_interrupted;
use crate::{
    BLOCK, CHAIN_PREFIX, LIVENESS_TICK, MAX_PUBLISHERS, MAX_SUBSCRIBERS, SUBSCRIBER_BUFFER, init, mono_ns,
    stop_requested,
};

/// The node name of `role` in run `run`: `strapsim/<run>/<role>`.
pub fn node_name(run: &str, role: &str) -> String {
    format!("strapsim/{run}/{role}")
}

/// The environment variable through which the launcher tells its children its pid.
pub const LAUNCHER_PID_ENV: &str = "STRAPSIM_LAUNCHER_PID";

fn launcher_pid() -> Option<i32> {
    std::env::var(LAUNCHER_PID_ENV).ok()?.parse().ok()
}

/// The parent of process `pid` (Linux: `/proc/<pid>/stat`).
fn parent_pid(pid: i32) -> Option<i32> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // `pid (comm) state ppid ...`: comm may hold spaces and parentheses.
    stat.rsplit_once(')')?.1.split_whitespace().nth(1)?.parse().ok()
}

/// The first sleep of [`Publisher::wait_for_subscribers`] between two looks at the subscriber
/// count (after each change of the count).
pub const SUBSCRIBER_POLL_MIN: Duration = Duration::from_millis(1);
/// The longest sleep of [`Publisher::wait_for_subscribers`]. A new subscriber is seen within
/// one sleep when it changes the count; one that replaces another (the count unchanged) is
/// seen at the next membership check, within a liveness tick (200 ms) and a sleep.
pub const SUBSCRIBER_POLL_MAX: Duration = Duration::from_millis(10);

/// The iceoryx2 listener type of this crate's subscribers.
pub type Listener = iceoryx2::port::listener::Listener<ipc::Service>;

/// One process's access to the topics of one run.
pub struct Bus {
    node: Node<ipc::Service>,
    run: String,
    stall_timeout: Duration,
}

impl core::fmt::Debug for Bus {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Bus").field("run", &self.run).finish_non_exhaustive()
    }
}

impl Bus {
    /// A node named `strapsim/<run>/<role>` for run `run` (so `iox2 node list` tells runs
    /// apart).
    pub fn new(run: &str, role: &str) -> Result<Bus, BusError> {
        if !strapsim_protocol::is_valid_run_name(run) {
            return Err(NodeError::RunName(run.to_owned()).into());
        }
        init();
        let name = node_name(run, role);
        let node_name =
            NodeName::new(&name).map_err(|source| NodeError::Name { name: name.clone(), source })?;
        let node = retry_interrupted(format_args!("creating the iceoryx2 node `{name}`"), || {
            NodeBuilder::new().name(&node_name).create::<ipc::Service>()
        })
        .map_err(|f| f.into_bus(|source| NodeError::Create { name: name.clone(), source }))?;
        Ok(Bus { node, run: run.to_owned(), stall_timeout: DEFAULT_STALL_TIMEOUT })
    }

    /// How long a lossless opt-in consumer may block this process's publishers before they
    /// fail (and a chain member before they say who they wait for).
    pub fn set_stall_timeout(&mut self, t: Duration) {
        self.stall_timeout = t;
    }

    /// The run this bus belongs to.
    pub fn run(&self) -> &str {
        &self.run
    }

    fn service_name(&self, topic: Topic) -> Result<ServiceName, OpenError> {
        let service = service_name(&self.run, topic);
        ServiceName::new(&service).map_err(|source| OpenError::Name { topic, service, source })
    }

    fn pubsub<T: Sample>(&self, topic: Topic) -> Result<PubSubFactory<ipc::Service, [T], ()>, BusError> {
        let name = self.service_name(topic)?;
        retry_interrupted(format_args!("topic {topic}: opening the publish-subscribe service"), || {
            self.node
                .service_builder(&name)
                .publish_subscribe::<[T]>()
                .enable_safe_overflow(false)
                .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
                .max_subscribers(MAX_SUBSCRIBERS)
                .max_publishers(MAX_PUBLISHERS)
                .history_size(0)
                .open_or_create()
        })
        .map_err(|f| f.into_bus(|source| OpenError::PubSub { topic, service: name.to_string(), source }))
    }

    fn events(&self, topic: Topic) -> Result<EventFactory<ipc::Service>, BusError> {
        let name = self.service_name(topic)?;
        retry_interrupted(format_args!("topic {topic}: opening the event service"), || {
            self.node
                .service_builder(&name)
                .event()
                // One event id (0, a notifier's default): a listener's reset swaps the counter
                // of every id up to this one, 256 atomic swaps at iceoryx2's default of 255,
                // which took 13 % of a real-time stage's CPU.
                .event_id_max_value(0)
                .max_listeners(MAX_SUBSCRIBERS)
                .max_notifiers(MAX_PUBLISHERS)
                .open_or_create()
        })
        .map_err(|f| f.into_bus(|source| OpenError::Event { topic, service: name.to_string(), source }))
    }

    /// A publisher on `topic`, notifying every `notify_batch` samples; it sends blocks of up to
    /// `notify_batch` (at most [`BLOCK`]) samples, so `notify_batch` 1 sends every sample at once.
    pub fn publisher<T: Sample>(&self, topic: Topic, notify_batch: u32) -> Result<Publisher<T>, BusError> {
        self.publisher_with_blocks(topic, notify_batch, notify_batch as usize)
    }

    /// A publisher as [`Bus::publisher`] that sends blocks of `block_len` samples (at most
    /// [`BLOCK`]): 1 sends one sample per loan, as a plain iceoryx2 publisher does (the
    /// benchmarks' anchor).
    pub fn publisher_with_blocks<T: Sample>(
        &self,
        topic: Topic,
        notify_batch: u32,
        block_len: usize,
    ) -> Result<Publisher<T>, BusError> {
        let factory = self.pubsub::<T>(topic)?;
        let events = self.events(topic)?;
        let receivers = Arc::new(Mutex::new(Receivers::default()));
        let sending = Arc::new(Sending::default());
        let port = retry_interrupted(format_args!("topic {topic}: creating the publisher"), || {
            let handler =
                delivery::handler(topic.as_str(), receivers.clone(), sending.clone(), self.stall_timeout);
            factory
                .publisher_builder()
                .initial_max_slice_len(BLOCK)
                .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
                .set_backpressure_handler(handler)
                .create()
        })
        .map_err(|f| f.into_bus(|source| PortError::Publisher { topic, source }))?;
        let notifier = retry_interrupted(format_args!("topic {topic}: creating the notifier"), || {
            events.notifier_builder().create()
        })
        .map_err(|f| f.into_bus(|source| PortError::Notifier { topic, source }))?;
        let drops = DropBoard::create(&self.node, &self.run, topic);
        Ok(Publisher {
            topic,
            drops,
            run: self.run.clone(),
            factory,
            port,
            notifier,
            receivers,
            sending,
            known_subscribers: (usize::MAX, 0, 0).into(),
            block: Vec::with_capacity(BLOCK),
            block_len: block_len.clamp(1, BLOCK),
            pending: 0,
            batch: notify_batch.max(1),
            sent: 0,
            drops_due_ns: 0,
        })
    }

    /// A subscriber on `topic` named `port_name` (shown by `iox2` and `strapsim topics`).
    ///
    /// It is created only once the topic has a publisher: iceoryx2 attaches a new subscriber to
    /// the publishers that exist at its creation, and a publisher that finds a full buffer of a
    /// subscriber that has not attached yet drops the sample (0.10 behaviour). So waiting here
    /// is what makes the first buffer-full of a lossless topic block instead of lose data.
    pub fn subscriber<T: Sample>(&self, topic: Topic, port_name: &str) -> Result<Subscriber<T>, BusError> {
        self.subscriber_with(topic, port_name, true, &mut || None)
    }

    /// A subscriber that is never woken for its topic (no listener: the publisher sends it no
    /// notifications); it is drained when something else wakes its process. The latency probe
    /// reads intermediate topics this way, so that watching a hop does not add wake-ups to it.
    pub fn quiet_subscriber<T: Sample>(
        &self,
        topic: Topic,
        port_name: &str,
    ) -> Result<Subscriber<T>, BusError> {
        self.subscriber_with(topic, port_name, false, &mut || None)
    }

    /// A subscriber of `topic`'s payload type behind [`Inlet`] (`wake`: with a listener, as
    /// [`Bus::subscriber`]; without, as [`Bus::quiet_subscriber`]).
    pub fn inlet(&self, topic: Topic, port_name: &str, wake: bool) -> Result<Box<dyn Inlet>, BusError> {
        self.inlet_while(topic, port_name, wake, &mut || None)
    }

    /// [`Bus::inlet`], whose wait for the topic's first publisher `give_up` can end: it is
    /// called every millisecond of the wait, and a reason it returns ends it with
    /// [`BusError::NoPublisher`] (a launcher that waits for the process it started, say).
    pub fn inlet_while(
        &self,
        topic: Topic,
        port_name: &str,
        wake: bool,
        give_up: &mut dyn FnMut() -> Option<String>,
    ) -> Result<Box<dyn Inlet>, BusError> {
        with_payload!(topic.payload(), T => {
            let s = self.subscriber_with::<T>(topic, port_name, wake, give_up)?;
            Ok(Box::new(s) as Box<dyn Inlet>)
        })
    }

    fn subscriber_with<T: Sample>(
        &self,
        topic: Topic,
        port_name: &str,
        wake: bool,
        give_up: &mut dyn FnMut() -> Option<String>,
    ) -> Result<Subscriber<T>, BusError> {
        let factory = self.pubsub::<T>(topic)?;
        while factory.dynamic_config().number_of_publishers() == 0 {
            if stop_requested() {
                return Err(BusError::Stopped);
            }
            if let Some(why) = give_up() {
                return Err(BusError::NoPublisher { topic, why });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        let name = PortName::new(port_name).map_err(|source| PortError::Name {
            topic,
            name: port_name.to_owned(),
            source,
        })?;
        let port = retry_interrupted(format_args!("topic {topic}: creating the subscriber"), || {
            factory.subscriber_builder().buffer_size(SUBSCRIBER_BUFFER).name(&name).create()
        })
        .map_err(|f| f.into_bus(|source| PortError::Subscriber { topic, source }))?;
        let listener = if wake {
            let events = self.events(topic)?;
            let listener = retry_interrupted(format_args!("topic {topic}: creating the listener"), || {
                events.listener_builder().create()
            })
            .map_err(|f| f.into_bus(|source| PortError::Listener { topic, source }))?;
            Some(listener)
        } else {
            None
        };
        Ok(Subscriber { topic, factory, port, listener, last_seq: None.into(), ended: false.into() })
    }
}

/// A typed publisher that sends blocks of samples with batched notifications, lossless or lossy
/// per subscriber as [`crate::delivery`] says.
pub struct Publisher<T: Sample> {
    topic: Topic,
    run: String,
    factory: PubSubFactory<ipc::Service, [T], ()>,
    port: iceoryx2::port::publisher::Publisher<ipc::Service, [T], ()>,
    /// Samples waiting for the next block.
    block: Vec<T>,
    /// Samples per block.
    block_len: usize,
    notifier: Notifier<ipc::Service>,
    receivers: Arc<Mutex<Receivers>>,
    sending: Arc<Sending>,
    /// What `strapsim topics` reads of the drops (None if it could not be made).
    drops: Option<DropBoard>,
    /// The fingerprint of the subscriber set the table was last updated for (count, and two
    /// combinations of the ids; see [`Self::update_receivers`]).
    known_subscribers: core::cell::Cell<(usize, u128, u128)>,
    pending: u32,
    batch: u32,
    sent: u64,
    /// Monotonic time from which the drop board may be written again, ns.
    drops_due_ns: u64,
}

/// How often a publisher writes its drop board while taps lose samples, ns.
const DROPS_EVERY_NS: u64 = 100_000_000;

impl<T: Sample> core::fmt::Debug for Publisher<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Publisher")
            .field("topic", &self.topic)
            .field("sent", &self.sent)
            .finish_non_exhaustive()
    }
}

impl<T: Sample> Publisher<T> {
    pub fn topic(&self) -> Topic {
        self.topic
    }

    /// Subscribers that belong to the chain: their port name starts with `chain/`, their node
    /// belongs to this run (`strapsim/<run>/...`) and, in a launched run, their process is one
    /// the launcher started (its pid is in `STRAPSIM_LAUNCHER_PID`). A consumer that names its
    /// port `chain/...` cannot hold up the start.
    pub fn chain_subscribers(&self) -> usize {
        let mut ids = Vec::new();
        self.factory.dynamic_config().list_subscribers(|d| {
            if d.subscriber_name.to_string().starts_with(CHAIN_PREFIX) {
                ids.push(d.node_id.value());
            }
            CallbackProgression::Continue
        });
        let launcher = launcher_pid();
        let prefix = node_name(&self.run, "");
        ids.into_iter()
            .filter(|&id| {
                delivery::node_info(id).is_some_and(|n| {
                    n.name.starts_with(&prefix)
                        && launcher.is_none_or(|l| n.pid == l || parent_pid(n.pid) == Some(l))
                })
            })
            .count()
    }

    /// Every subscriber this publisher has seen, with its policy and what was dropped for it.
    pub fn receivers(&self) -> Vec<Receiver> {
        self.receivers.lock().unwrap_or_else(|e| e.into_inner()).all()
    }

    /// Brings the table of subscribers up to date when the set of them changed. Not only their
    /// number: a consumer that leaves and another that joins between two sends (easily, on a
    /// 1 Hz topic) leave the number as it was, and a subscriber missing from the table is one the
    /// handler cannot hold the publisher for, whatever its policy. The set is told by a
    /// fingerprint of the subscriber ids (a walk over the service's few subscriber slots in shared
    /// memory, without a lock); the table, under its lock, is updated only when it changes.
    fn update_receivers(&self) {
        let d = self.factory.dynamic_config();
        let mut fingerprint = (0usize, 0u128, 0u128);
        d.list_subscribers(|s| {
            let id = s.subscriber_id.value();
            fingerprint =
                (fingerprint.0 + 1, fingerprint.1 ^ id, fingerprint.2.wrapping_add(id.rotate_left(17)));
            CallbackProgression::Continue
        });
        if fingerprint != self.known_subscribers.get() {
            self.known_subscribers.set(fingerprint);
            let mut r = self.receivers.lock().unwrap_or_else(|e| e.into_inner());
            d.list_subscribers(|s| {
                r.update(s);
                CallbackProgression::Continue
            });
        }
    }

    /// Blocks until at least `expected` chain subscribers ([`Self::chain_subscribers`]) exist,
    /// then connects to them, so that the first sample reaches them. `timeout` None waits
    /// forever (until a termination signal).
    ///
    /// While it waits it sleeps: the count of the topic's subscribers (a read of shared memory)
    /// is polled with sleeps growing from [`SUBSCRIBER_POLL_MIN`] to [`SUBSCRIBER_POLL_MAX`], and
    /// the subscribers are only checked for chain membership (which lists every iceoryx2 node of
    /// the machine, a few hundred microseconds of CPU) when that count changed, or once per
    /// [`LIVENESS_TICK`].
    pub fn wait_for_subscribers(&self, expected: usize, timeout: Option<Duration>) -> Result<(), BusError> {
        let start = Instant::now();
        let mut counted: Option<(usize, Instant)> = None;
        let mut found = 0;
        let mut nap = SUBSCRIBER_POLL_MIN;
        loop {
            let n = self.factory.dynamic_config().number_of_subscribers();
            let recheck = match counted {
                None => true,
                Some((m, at)) => m != n || at.elapsed() >= LIVENESS_TICK,
            };
            if recheck {
                if counted.is_some_and(|(m, _)| m != n) {
                    nap = SUBSCRIBER_POLL_MIN;
                }
                counted = Some((n, Instant::now()));
                found = self.chain_subscribers();
                if found >= expected {
                    break;
                }
            }
            if let Some(t) = timeout
                && start.elapsed() > t
            {
                return Err(BusError::SubscriberTimeout { topic: self.topic, expected, found, waited: t });
            }
            std::thread::sleep(nap);
            nap = (nap * 2).min(SUBSCRIBER_POLL_MAX);
            if stop_requested() {
                return Err(BusError::Stopped);
            }
        }
        self.port.update_connections().map_err(|source| PortError::Connect { topic: self.topic, source })?;
        self.update_receivers();
        Ok(())
    }

    /// Queues `sample` for the next block, and sends the block once it is full: into shared
    /// memory, stamping every sample's publish time; blocks while a chain subscriber's buffer is
    /// full.
    pub fn send(&mut self, sample: T) -> Result<(), BusError> {
        self.block.push(sample);
        if self.block.len() >= self.block_len || Sample::header(&sample).is_end_of_stream() {
            self.send_block()?;
        }
        Ok(())
    }

    /// Sends the queued samples as one block.
    fn send_block(&mut self) -> Result<(), BusError> {
        let n = self.block.len();
        if n == 0 {
            return Ok(());
        }
        let topic = self.topic;
        self.update_receivers();
        // What the handler needs to know of this block: taps get the end of their stream too,
        // unless they fell behind.
        let last = self.block[n - 1];
        self.sending.count.store(self.sent + n as u64, Ordering::Relaxed);
        self.sending.len.store(n as u64, Ordering::Relaxed);
        self.sending.end.store(Sample::header(&last).is_end_of_stream(), Ordering::Relaxed);
        let now = mono_ns();
        for s in &mut self.block {
            s.header_mut().publish_mono_ns = now;
        }
        let slot = self.port.loan_slice_uninit(n).map_err(|source| SendError::Loan { topic, source })?;
        let slot = slot.write_from_slice(&self.block);
        self.block.clear();
        // A send that waited for a full buffer deferred some signals (see
        // `delivery::DEFERRED_SIGNALS`): they are delivered once it returns (or unwinds).
        let (sent, waited) = {
            let _restore = self.sending.restore_on_drop();
            let sent = slot.send();
            (sent, self.sending.masked.load(Ordering::Relaxed))
        };
        // What the handler noted of this send (whom it waited for, who stalled it) is this
        // send's alone: cleared whatever the outcome.
        let (stalled, waiting) = if waited || sent.is_err() {
            let mut r = self.receivers.lock().unwrap_or_else(|e| e.into_inner());
            (r.stalled.take(), r.waiting.take())
        } else {
            (None, None)
        };
        match sent {
            Ok(_) => {}
            Err(_) if stop_requested() => return Err(BusError::Stopped),
            Err(source) => {
                let waiting =
                    waiting.and_then(|w| self.receivers.lock().unwrap_or_else(|e| e.into_inner()).stall(w));
                return Err(match (stalled, waiting) {
                    (Some(stall), _) => BusError::Stalled { topic, stall },
                    (None, Some(stall)) => BusError::SendWhileWaiting { topic, stall, source },
                    (None, None) => SendError::Send { topic, source }.into(),
                });
            }
        }
        self.sent += n as u64;
        self.pending += n as u32;
        if self.pending >= self.batch {
            self.notify()?;
        }
        // `strapsim topics` sees a tap's drops while the run goes on, also on a source's topics
        // (which flush only at the end): the board is written at most every DROPS_EVERY_NS.
        if self.sending.dropped.load(Ordering::Relaxed) && now >= self.drops_due_ns {
            self.sending.dropped.store(false, Ordering::Relaxed);
            self.publish_drops();
            self.drops_due_ns = now + DROPS_EVERY_NS;
        }
        Ok(())
    }

    fn notify(&mut self) -> Result<(), BusError> {
        self.notifier.notify().map_err(|source| SendError::Notify { topic: self.topic, source })?;
        self.pending = 0;
        Ok(())
    }

    /// Brings the drop board up to date if a count changed.
    fn publish_drops(&self) {
        if let Some(board) = &self.drops {
            let mut r = self.receivers.lock().unwrap_or_else(|e| e.into_inner());
            if r.dropped_changed {
                r.dropped_changed = false;
                board.write(&r.counts());
            }
        }
    }

    /// Sends the queued samples and wakes the subscribers for what was sent since the last
    /// notification (and brings the drop board up to date).
    pub fn flush(&mut self) -> Result<(), BusError> {
        self.send_block()?;
        self.publish_drops();
        if self.pending > 0 {
            self.notify()?;
        }
        Ok(())
    }

    /// Sends the end-of-stream marker and flushes.
    pub fn end_of_stream(&mut self, seq: u64, sim_time_ns: i64) -> Result<(), BusError> {
        self.send(T::end_of_stream(seq, sim_time_ns))?;
        self.flush()
    }
}

/// A typed subscriber (of blocks of samples) with its wake-up listener.
pub struct Subscriber<T: Sample> {
    topic: Topic,
    factory: PubSubFactory<ipc::Service, [T], ()>,
    port: iceoryx2::port::subscriber::Subscriber<ipc::Service, [T], ()>,
    listener: Option<Listener>,
    last_seq: core::cell::Cell<Option<u64>>,
    ended: core::cell::Cell<bool>,
}

impl<T: Sample> core::fmt::Debug for Subscriber<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Subscriber").field("topic", &self.topic).finish_non_exhaustive()
    }
}

/// A received block of samples, still in shared memory (its payload is a `[T]`).
pub type Received<T> = IoxSample<ipc::Service, [T], ()>;

impl<T: Sample> Subscriber<T> {
    pub fn topic(&self) -> Topic {
        self.topic
    }

    pub fn publishers(&self) -> usize {
        self.factory.dynamic_config().number_of_publishers()
    }

    /// The next block of samples, if one is there. Zero copy: the block stays in shared memory
    /// until the returned handle is dropped.
    pub fn receive(&self) -> Result<Option<Received<T>>, BusError> {
        let s = self.port.receive().map_err(|source| ReceiveError::Receive { topic: self.topic, source })?;
        if let Some(last) = s.as_ref().and_then(|b| b.payload().last()) {
            let h = Sample::header(last);
            self.last_seq.set(Some(h.seq));
            if h.is_end_of_stream() {
                self.ended.set(true);
            }
        }
        Ok(s)
    }

    /// Consumes pending wake-ups; returns how many notifications there were.
    pub fn clear_wakeups(&self) -> u64 {
        self.listener.as_ref().map_or(0, |l| l.try_wait(|_| {}).unwrap_or(0))
    }

    /// Receives every available sample into `f` (which returns true to stop early, e.g. at the
    /// end of the stream: the rest of that block is not looked at). Returns (samples received,
    /// stopped early).
    ///
    /// The wake-up reset is repeated until it finds no notification: in iceoryx2 0.10 a
    /// notification that races the listener's reset can be consumed while leaving the event in
    /// its "notified" state, after which no further wake-up is sent until the next reset. One
    /// more reset after every drain clears that state; the liveness tick of the wait loop
    /// drains too, as a last resort.
    pub fn drain<E: From<BusError>>(&self, f: impl FnMut(&T) -> Result<bool, E>) -> Result<(u64, bool), E> {
        self.drain_with(true, f)
    }

    /// [`Subscriber::drain`] without the wake-up reset when `reset` is false: what a spinning
    /// consumer does between blocking waits (no system call).
    pub fn drain_with<E: From<BusError>>(
        &self,
        reset: bool,
        mut f: impl FnMut(&T) -> Result<bool, E>,
    ) -> Result<(u64, bool), E> {
        let mut n = 0;
        let (_, stopped) = self.drain_blocks_with(reset, |block| -> Result<bool, E> {
            for sample in block {
                n += 1;
                if f(sample)? {
                    return Ok(true);
                }
            }
            Ok(false)
        })?;
        Ok((n, stopped))
    }

    /// [`Subscriber::drain_with`] a block at a time: `f` gets each received block's samples
    /// in place in shared memory and returns true to stop after it. Returns (samples in the
    /// blocks handed to `f`, stopped early).
    pub fn drain_blocks_with<E: From<BusError>>(
        &self,
        reset: bool,
        mut f: impl FnMut(&[T]) -> Result<bool, E>,
    ) -> Result<(u64, bool), E> {
        // The samples first, the wake-up reset after them: the reset's reads of the listener
        // (two system calls for one notification) are not on the way from a notification to
        // the sample's processing. A sample sent after a receive found the buffer empty is
        // announced after it was sent: the reset consumes that notification (and the loop
        // receives again) or it stays pending and wakes the next wait.
        let mut n = 0;
        loop {
            while let Some(block) = self.receive()? {
                n += block.payload().len() as u64;
                if f(block.payload())? {
                    if reset {
                        self.clear_wakeups();
                    }
                    return Ok((n, true));
                }
            }
            if !reset || self.clear_wakeups() == 0 {
                return Ok((n, false));
            }
        }
    }

    /// Fails if the publisher went away without an end of stream (checked on liveness ticks; a
    /// subscriber exists only once its topic has had a publisher, see [`Bus::subscriber`]).
    /// What it sent before it left is still in this subscriber's buffer and may hold the end
    /// of the stream: while samples remain, the publisher is not declared gone (the next drain
    /// takes them; a publisher that ends normally exits right after its end-of-stream marker,
    /// usually before a slow consumer has read the last buffer-full).
    pub fn check_upstream(&self) -> Result<(), BusError> {
        if !self.ended.get() && self.publishers() == 0 && !self.has_samples()? {
            return Err(BusError::UpstreamGone { topic: self.topic, last_seq: self.last_seq.get() });
        }
        Ok(())
    }

    /// Whether samples wait in this subscriber's buffer.
    pub fn has_samples(&self) -> Result<bool, BusError> {
        Ok(self
            .port
            .has_samples()
            .map_err(|e| ReceiveError::Receive { topic: self.topic, source: e.into() })?)
    }

    /// The wake-up listener (to attach to a WaitSet); a quiet subscriber has none.
    pub fn listener(&self) -> Option<&Listener> {
        self.listener.as_ref()
    }
}

/// A subscriber of any payload type: what loops over topics of several types drain.
pub trait Inlet {
    fn topic(&self) -> Topic;
    /// The wake-up listener; `None` for a quiet subscriber.
    fn listener(&self) -> Option<&Listener>;
    /// Receives every available sample into `f` as an [`AnySample`] (a copy out of shared
    /// memory); `f` returns true to stop early. Returns (samples received, stopped early).
    /// `reset`: see [`Subscriber::drain_with`].
    fn drain_any(&self, reset: bool, f: &mut dyn FnMut(&AnySample) -> bool) -> Result<(u64, bool), BusError>;
    /// Receives every available block into `f`, its samples in place in shared memory; `f`
    /// returns true to stop after that block. Returns (samples in the blocks handed to `f`,
    /// stopped early). `reset`: see [`Subscriber::drain_with`].
    fn drain_blocks(
        &self,
        reset: bool,
        f: &mut dyn FnMut(AnyBlock<'_>) -> bool,
    ) -> Result<(u64, bool), BusError>;
    /// See [`Subscriber::check_upstream`].
    fn check_upstream(&self) -> Result<(), BusError>;
    /// Whether the end-of-stream marker has been received.
    fn has_ended(&self) -> bool;
    /// See [`Subscriber::clear_wakeups`].
    fn clear_wakeups(&self) -> u64;
}

impl<T: Sample> Inlet for Subscriber<T> {
    fn topic(&self) -> Topic {
        self.topic
    }

    fn listener(&self) -> Option<&Listener> {
        Subscriber::listener(self)
    }

    fn drain_any(&self, reset: bool, f: &mut dyn FnMut(&AnySample) -> bool) -> Result<(u64, bool), BusError> {
        self.drain_with(reset, |s| Ok::<_, BusError>(f(&s.into_any())))
    }

    fn drain_blocks(
        &self,
        reset: bool,
        f: &mut dyn FnMut(AnyBlock<'_>) -> bool,
    ) -> Result<(u64, bool), BusError> {
        self.drain_blocks_with(reset, |b| Ok::<_, BusError>(f(T::block(b))))
    }

    fn check_upstream(&self) -> Result<(), BusError> {
        Subscriber::check_upstream(self)
    }

    fn has_ended(&self) -> bool {
        self.ended.get()
    }

    fn clear_wakeups(&self) -> u64 {
        Subscriber::clear_wakeups(self)
    }
}

impl core::fmt::Debug for dyn Inlet + '_ {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Inlet").field("topic", &self.topic()).finish_non_exhaustive()
    }
}
