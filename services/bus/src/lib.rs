//! strapsim-bus: the only crate that talks to iceoryx2.
//!
//! - [`Bus`]: one iceoryx2 node per process, scoped to a run (`strapsim/v1/<run>/<topic>`).
//! - [`Publisher`] / [`Subscriber`]: typed ports for the protocol's samples. Every topic is a
//!   publish-subscribe service with safe overflow OFF (nothing is ever overwritten) plus an event
//!   service of the same name for wake-ups; publishers retry until delivered (lossless
//!   backpressure), batch their notifications, and flush before they wait.
//! - [`wait_loop`]: blocking on a WaitSet (default), busy spinning, or spin-then-block.
//! - [`run_stage`]: the ONE process loop every stage uses: receive, check sequence, step,
//!   publish, forward end of stream.
//! - Shutdown: SIGINT/SIGTERM end every loop, including a publisher blocked on a full buffer;
//!   dead nodes (a SIGKILLed process) are cleaned up periodically and while blocked.
//!
//! # Facts about iceoryx2 0.10 this design rests on
//! - A subscriber only counts for a publisher after a connection update, and a publisher that
//!   meets the full buffer of a subscriber that has not attached its side of the connection
//!   yet silently drops the sample. Subscribers are therefore created only once their topic has
//!   a publisher (creation attaches them, [`Bus::subscriber`]), and a stage waits until its
//!   outputs have the expected number of subscribers, then updates connections, then sends its
//!   first sample ([`Publisher::wait_for_subscribers`]).
//! - A publisher blocked on a full lossless buffer polls with growing sleeps (up to 10 ms)
//!   instead of waiting for an event; buffers are sized generously ([`SUBSCRIBER_BUFFER`]) and
//!   notifications batched ([`DEFAULT_NOTIFY_BATCH`] < buffer, so a consumer is always woken
//!   before its buffer fills).
//! - `SignalHandler::termination_requested()` resets the signal it reports, so this crate
//!   latches it once seen ([`stop_requested`]).
//!
//! Samples carry the protocol header inside the payload (not as an iceoryx2 user header), so
//! one `#[repr(C)]` struct per topic is all a consumer in any language mirrors.

pub mod pacing;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::node::NodeState;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::port::{BackpressureAction, BackpressureInfo};
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample as IoxSample;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::waitset::WaitSetRunResult;
use iceoryx2_bb_posix::signal::SignalHandler;
use strapsim_protocol::{DriveError, Driver, Sample, Stage, Topic, service_name};

/// Largest subscriber buffer of every topic (samples).
pub const SUBSCRIBER_BUFFER: usize = 1024;
/// Subscribers a topic supports: the chain's consumers plus attached tools.
pub const MAX_SUBSCRIBERS: usize = 12;
/// Publishers a topic supports (one, plus one replacing it).
pub const MAX_PUBLISHERS: usize = 2;
/// Samples between notifications when running as fast as possible.
pub const DEFAULT_NOTIFY_BATCH: u32 = 128;
/// Port-name prefix of the subscribers that belong to a run's chain (see
/// [`Publisher::wait_for_subscribers`]).
pub const CHAIN_PREFIX: &str = "chain/";

/// The port name of a chain member `name` (counted by the start barrier, see [`CHAIN_PREFIX`]).
pub fn chain_port(name: &str) -> String {
    format!("{CHAIN_PREFIX}{name}")
}
/// How often a blocked loop checks for dead nodes and a vanished upstream publisher.
pub const LIVENESS_TICK: Duration = Duration::from_millis(200);

static STOP: AtomicBool = AtomicBool::new(false);

/// Whether SIGINT/SIGTERM was received (latched: stays true once seen).
pub fn stop_requested() -> bool {
    if STOP.load(Ordering::Relaxed) {
        return true;
    }
    if SignalHandler::termination_requested() {
        STOP.store(true, Ordering::Relaxed);
        return true;
    }
    false
}

/// Makes every loop of this process stop as if a termination signal had arrived.
pub fn request_stop() {
    STOP.store(true, Ordering::Relaxed);
}

/// CLOCK_MONOTONIC in ns: the clock of every stamp in the sample header (comparable across
/// processes on one machine).
pub fn mono_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid timespec to write; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// What went wrong on the bus.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("run name `{0}` is not valid: use 1-64 characters of [A-Za-z0-9_.-]")]
    RunName(String),
    #[error("cannot create the iceoryx2 node: {0}")]
    Node(String),
    #[error("topic {topic}: cannot open or create the service `{service}`: {message}")]
    Service { topic: Topic, service: String, message: String },
    #[error("topic {topic}: {message}")]
    Port { topic: Topic, message: String },
    #[error("stopped by a termination signal")]
    Stopped,
    #[error(
        "topic {topic}: timed out after {waited:?} waiting for {expected} subscriber(s), {found} present"
    )]
    SubscriberTimeout { topic: Topic, expected: usize, found: usize, waited: Duration },
    #[error(
        "topic {topic}: the publisher went away before the end of the stream (after sample {last_seq:?})"
    )]
    UpstreamGone { topic: Topic, last_seq: Option<u64> },
    #[error("topic {topic}: {source}")]
    Drive { topic: Topic, source: DriveError },
}

fn port_err(topic: Topic, what: &str, e: impl core::fmt::Debug) -> BusError {
    BusError::Port { topic, message: format!("{what}: {e:?}") }
}

/// Removes the resources of dead iceoryx2 nodes (processes that were killed), from any process.
/// Returns how many were cleaned up.
pub fn cleanup_dead_nodes() -> usize {
    let mut n = 0;
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state
            && view.try_remove_stale_resources().is_ok()
        {
            n += 1;
        }
        CallbackProgression::Continue
    });
    n
}

/// One process's access to the topics of one run.
pub struct Bus {
    node: Node<ipc::Service>,
    run: String,
}

impl core::fmt::Debug for Bus {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Bus").field("run", &self.run).finish_non_exhaustive()
    }
}

/// Quiets iceoryx2's own logging (unless `IOX2_LOG_LEVEL` says otherwise) and installs its
/// SIGINT/SIGTERM handling now rather than at the first wait.
pub fn init() {
    set_log_level_from_env_or(LogLevel::Error);
    let _ = stop_requested();
}

impl Bus {
    /// A node named `strapsim-<role>` for run `run`.
    pub fn new(run: &str, role: &str) -> Result<Bus, BusError> {
        if !strapsim_protocol::is_valid_run_name(run) {
            return Err(BusError::RunName(run.to_owned()));
        }
        init();
        let name =
            NodeName::new(&format!("strapsim-{role}")).map_err(|e| BusError::Node(format!("{e:?}")))?;
        let node = NodeBuilder::new()
            .name(&name)
            .create::<ipc::Service>()
            .map_err(|e| BusError::Node(format!("{e:?}")))?;
        Ok(Bus { node, run: run.to_owned() })
    }

    fn service_name(&self, topic: Topic) -> Result<ServiceName, BusError> {
        let s = service_name(&self.run, topic);
        ServiceName::new(&s).map_err(|e| BusError::Service { topic, service: s, message: format!("{e:?}") })
    }

    fn pubsub<T: Sample>(&self, topic: Topic) -> Result<PubSubFactory<ipc::Service, T, ()>, BusError> {
        let name = self.service_name(topic)?;
        self.node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .enable_safe_overflow(false)
            .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_publishers(MAX_PUBLISHERS)
            .history_size(0)
            .open_or_create()
            .map_err(|e| BusError::Service { topic, service: name.to_string(), message: format!("{e:?}") })
    }

    fn events(
        &self,
        topic: Topic,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, BusError> {
        let name = self.service_name(topic)?;
        self.node
            .service_builder(&name)
            .event()
            .max_listeners(MAX_SUBSCRIBERS)
            .max_notifiers(MAX_PUBLISHERS)
            .open_or_create()
            .map_err(|e| BusError::Service { topic, service: name.to_string(), message: format!("{e:?}") })
    }

    /// A lossless publisher on `topic`, notifying every `notify_batch` samples.
    pub fn publisher<T: Sample>(&self, topic: Topic, notify_batch: u32) -> Result<Publisher<T>, BusError> {
        let factory = self.pubsub::<T>(topic)?;
        let events = self.events(topic)?;
        let port = factory
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(backpressure)
            .create()
            .map_err(|e| port_err(topic, "cannot create the publisher", e))?;
        let notifier = events
            .notifier_builder()
            .create()
            .map_err(|e| port_err(topic, "cannot create the notifier", e))?;
        Ok(Publisher { topic, factory, port, notifier, pending: 0, batch: notify_batch.max(1), sent: 0 })
    }

    /// A subscriber on `topic` named `port_name` (shown by `iox2` and `strapsim topics`).
    ///
    /// It is created only once the topic has a publisher: iceoryx2 attaches a new subscriber to
    /// the publishers that exist at its creation, and a publisher that finds a full buffer of a
    /// subscriber that has not attached yet drops the sample (0.10 behaviour). So waiting here
    /// is what makes the first buffer-full of a lossless topic block instead of lose data.
    pub fn subscriber<T: Sample>(&self, topic: Topic, port_name: &str) -> Result<Subscriber<T>, BusError> {
        self.subscriber_with(topic, port_name, true)
    }

    /// A subscriber that is never woken for its topic (no listener: the publisher sends it no
    /// notifications); it is drained when something else wakes its process. The latency probe
    /// reads intermediate topics this way, so that watching a hop does not add wake-ups to it.
    pub fn quiet_subscriber<T: Sample>(
        &self,
        topic: Topic,
        port_name: &str,
    ) -> Result<Subscriber<T>, BusError> {
        self.subscriber_with(topic, port_name, false)
    }

    fn subscriber_with<T: Sample>(
        &self,
        topic: Topic,
        port_name: &str,
        wake: bool,
    ) -> Result<Subscriber<T>, BusError> {
        let factory = self.pubsub::<T>(topic)?;
        while factory.dynamic_config().number_of_publishers() == 0 {
            if stop_requested() {
                return Err(BusError::Stopped);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        let name = PortName::new(port_name).map_err(|e| port_err(topic, "invalid port name", e))?;
        let port = factory
            .subscriber_builder()
            .buffer_size(SUBSCRIBER_BUFFER)
            .name(&name)
            .create()
            .map_err(|e| port_err(topic, "cannot create the subscriber", e))?;
        let listener = if wake {
            let events = self.events(topic)?;
            Some(
                events
                    .listener_builder()
                    .create()
                    .map_err(|e| port_err(topic, "cannot create the listener", e))?,
            )
        } else {
            None
        };
        Ok(Subscriber { topic, factory, port, listener, last_seq: None.into() })
    }
}

/// While a lossless send is blocked on a full subscriber buffer: give up on a termination
/// signal, and now and then clean up dead nodes (a SIGKILLed subscriber would otherwise block
/// the publisher forever).
fn backpressure(info: &BackpressureInfo) -> BackpressureAction {
    if stop_requested() {
        return BackpressureAction::DiscardDataAndFail;
    }
    if info.elapsed_time >= LIVENESS_TICK && info.retries.is_multiple_of(20) {
        cleanup_dead_nodes();
    }
    BackpressureAction::Retry
}

/// A typed lossless publisher with batched notifications.
pub struct Publisher<T: Sample> {
    topic: Topic,
    factory: PubSubFactory<ipc::Service, T, ()>,
    port: iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    pending: u32,
    batch: u32,
    sent: u64,
}

impl<T: Sample> core::fmt::Debug for Publisher<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Publisher")
            .field("topic", &self.topic)
            .field("sent", &self.sent)
            .finish_non_exhaustive()
    }
}

impl<T: Sample> Publisher<T> {
    /// Subscribers that belong to the chain: their port name starts with `chain/` (stages and
    /// the run's recorder). Attached tools and custom consumers do not count.
    pub fn chain_subscribers(&self) -> usize {
        let mut n = 0;
        self.factory.dynamic_config().list_subscribers(|d| {
            if d.subscriber_name.to_string().starts_with(CHAIN_PREFIX) {
                n += 1;
            }
            CallbackProgression::Continue
        });
        n
    }

    /// Blocks until at least `expected` chain subscribers ([`Self::chain_subscribers`]) exist,
    /// then connects to them, so that the first sample reaches them. `timeout` None waits
    /// forever (until a termination signal).
    pub fn wait_for_subscribers(&self, expected: usize, timeout: Option<Duration>) -> Result<(), BusError> {
        let start = Instant::now();
        loop {
            let found = self.chain_subscribers();
            if found >= expected {
                break;
            }
            if let Some(t) = timeout
                && start.elapsed() > t
            {
                return Err(BusError::SubscriberTimeout { topic: self.topic, expected, found, waited: t });
            }
            std::thread::sleep(Duration::from_millis(1));
            if stop_requested() {
                return Err(BusError::Stopped);
            }
        }
        self.port
            .update_connections()
            .map_err(|e| port_err(self.topic, "cannot connect to the subscribers", e))
    }

    /// Sends `sample` (stamping its publish time) into shared memory; blocks while a
    /// subscriber's buffer is full.
    pub fn send(&mut self, mut sample: T) -> Result<(), BusError> {
        sample.header_mut().publish_mono_ns = mono_ns();
        let slot = self.port.loan_uninit().map_err(|e| port_err(self.topic, "cannot loan a sample", e))?;
        let slot = slot.write_payload(sample);
        match slot.send() {
            Ok(_) => {}
            Err(_) if stop_requested() => return Err(BusError::Stopped),
            Err(e) => return Err(port_err(self.topic, "cannot send", e)),
        }
        self.sent += 1;
        self.pending += 1;
        if self.pending >= self.batch {
            self.flush()?;
        }
        Ok(())
    }

    /// Wakes the subscribers for what was sent since the last notification.
    pub fn flush(&mut self) -> Result<(), BusError> {
        if self.pending > 0 {
            self.notifier.notify().map_err(|e| port_err(self.topic, "cannot notify", e))?;
            self.pending = 0;
        }
        Ok(())
    }

    /// Sends the end-of-stream marker and flushes.
    pub fn end_of_stream(&mut self, seq: u64, sim_time_ns: i64) -> Result<(), BusError> {
        self.send(T::end_of_stream(seq, sim_time_ns))?;
        self.flush()
    }
}

/// A typed subscriber with its wake-up listener.
pub struct Subscriber<T: Sample> {
    topic: Topic,
    factory: PubSubFactory<ipc::Service, T, ()>,
    port: iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
    listener: Option<Listener>,
    last_seq: core::cell::Cell<Option<u64>>,
}

impl<T: Sample> core::fmt::Debug for Subscriber<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Subscriber").field("topic", &self.topic).finish_non_exhaustive()
    }
}

/// A received sample, still in shared memory (dereferences to the payload).
pub type Received<T> = IoxSample<ipc::Service, T, ()>;

impl<T: Sample> Subscriber<T> {
    pub fn publishers(&self) -> usize {
        self.factory.dynamic_config().number_of_publishers()
    }

    /// The next sample, if one is there. Zero copy: the sample stays in shared memory until the
    /// returned handle is dropped.
    pub fn receive(&self) -> Result<Option<Received<T>>, BusError> {
        let s = self.port.receive().map_err(|e| port_err(self.topic, "cannot receive", e))?;
        if let Some(s) = &s {
            self.last_seq.set(Some(Sample::header(&**s).seq));
        }
        Ok(s)
    }

    /// Consumes pending wake-ups; returns how many notifications there were.
    pub fn clear_wakeups(&self) -> u64 {
        self.listener.as_ref().map_or(0, |l| l.try_wait(|_| {}).unwrap_or(0))
    }

    /// Receives every available sample into `f` (which returns true to stop early, e.g. at the
    /// end of the stream). Returns (samples received, stopped early).
    ///
    /// The wake-up reset is repeated until it finds no notification: in iceoryx2 0.10 a
    /// notification that races the listener's reset can be consumed while leaving the event in
    /// its "notified" state, after which no further wake-up is sent until the next reset. One
    /// more reset after every drain clears that state; the liveness tick of [`wait_loop`]
    /// drains too, as a last resort.
    pub fn drain<E: From<BusError>>(
        &self,
        mut f: impl FnMut(&T) -> Result<bool, E>,
    ) -> Result<(u64, bool), E> {
        let mut n = 0;
        loop {
            let notified = self.clear_wakeups();
            while let Some(sample) = self.receive()? {
                n += 1;
                if f(&sample)? {
                    return Ok((n, true));
                }
            }
            if notified == 0 {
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
        if self.publishers() == 0 && !self.has_samples()? {
            return Err(BusError::UpstreamGone { topic: self.topic, last_seq: self.last_seq.get() });
        }
        Ok(())
    }

    /// Whether samples wait in this subscriber's buffer.
    pub fn has_samples(&self) -> Result<bool, BusError> {
        self.port.has_samples().map_err(|e| port_err(self.topic, "cannot check for samples", e))
    }

    /// The wake-up listener (to attach to a WaitSet); a quiet subscriber has none.
    pub fn listener(&self) -> &Listener {
        self.listener.as_ref().expect("a subscriber with wake-ups (not quiet) has a listener")
    }
}

/// How a consumer waits for its next input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitStrategy {
    /// Sleep on the topics' events in a WaitSet (default: no CPU while idle).
    Event,
    /// Poll in a loop: lowest latency, one busy core per process.
    Spin,
    /// Poll for up to this long after the last input, then sleep on the events.
    SpinThenBlock(Duration),
}

/// Why the wake callback of [`wait_loop`] is called.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// Inputs may have data: drain them.
    Data,
    /// The liveness tick: check upstreams, clean dead nodes.
    Tick,
}

/// Whether [`wait_loop`] goes on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    /// The callback received data (for spin-then-block: reset the spin budget).
    Progress,
    Stop,
}

impl Flow {
    /// What a drain of `received` samples means to the wait loop: [`Flow::Stop`] once the
    /// end of stream arrived, else [`Flow::Progress`] if anything came, else [`Flow::Continue`].
    pub fn after_drain(received: u64, ended: bool) -> Flow {
        if ended {
            Flow::Stop
        } else if received > 0 {
            Flow::Progress
        } else {
            Flow::Continue
        }
    }
}

/// The iceoryx2 listener type of this crate's subscribers.
pub type Listener = iceoryx2::port::listener::Listener<ipc::Service>;

/// Waits on `listeners` with `strategy`, calling `on_wake` whenever inputs may have data and
/// on every liveness tick (after cleaning up dead nodes, whose ports would otherwise hold
/// publishers and subscribers forever), until it returns [`Flow::Stop`] or a termination signal
/// arrives ([`BusError::Stopped`]). The callback must drain its inputs on [`Wake::Data`].
pub fn wait_loop(
    listeners: &[&Listener],
    strategy: WaitStrategy,
    mut on_wake: impl FnMut(Wake) -> Result<Flow, BusError>,
) -> Result<(), BusError> {
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| BusError::Node(format!("waitset: {e:?}")))?;
    let mut guards = Vec::with_capacity(listeners.len());
    for l in listeners {
        guards.push(
            waitset.attach_notification(*l).map_err(|e| BusError::Node(format!("waitset attach: {e:?}")))?,
        );
    }
    let tick = waitset
        .attach_interval(LIVENESS_TICK)
        .map_err(|e| BusError::Node(format!("waitset interval: {e:?}")))?;
    let mut last_tick = Instant::now();
    let last_progress = core::cell::Cell::new(Instant::now());
    // Calls back, with the housekeeping of a tick and the bookkeeping of progress.
    let mut wake = |w: Wake| -> Result<Flow, BusError> {
        if w == Wake::Tick {
            cleanup_dead_nodes();
        }
        let flow = on_wake(w)?;
        if flow == Flow::Progress {
            last_progress.set(Instant::now());
        }
        Ok(flow)
    };
    // Drain first: samples may have arrived before the waitset existed.
    if wake(Wake::Data)? == Flow::Stop {
        return Ok(());
    }
    last_progress.set(Instant::now());
    loop {
        if stop_requested() {
            return Err(BusError::Stopped);
        }
        let spin_budget = match strategy {
            WaitStrategy::Event => None,
            WaitStrategy::Spin => Some(Duration::MAX),
            WaitStrategy::SpinThenBlock(b) => Some(b),
        };
        if let Some(budget) = spin_budget
            && last_progress.get().elapsed() < budget
        {
            // Spin: poll without sleeping; still tick and watch for signals.
            for _ in 0..1024 {
                match wake(Wake::Data)? {
                    Flow::Stop => return Ok(()),
                    Flow::Progress => {}
                    Flow::Continue => core::hint::spin_loop(),
                }
            }
            if last_tick.elapsed() >= LIVENESS_TICK {
                last_tick = Instant::now();
                if wake(Wake::Tick)? == Flow::Stop {
                    return Ok(());
                }
            }
            continue;
        }
        let mut woke_data = false;
        let mut woke_tick = false;
        let result = waitset
            .wait_and_process_once(|id| {
                if id.has_event_from(&tick) {
                    woke_tick = true;
                } else {
                    woke_data = true;
                }
                CallbackProgression::Continue
            })
            .map_err(|e| BusError::Node(format!("waitset wait: {e:?}")))?;
        match result {
            WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt => {
                request_stop();
                return Err(BusError::Stopped);
            }
            _ => {}
        }
        if woke_data && wake(Wake::Data)? == Flow::Stop {
            return Ok(());
        }
        if woke_tick || last_tick.elapsed() >= LIVENESS_TICK {
            last_tick = Instant::now();
            // A lost wake-up (see `Subscriber::drain`) costs at most one tick.
            if !woke_data && wake(Wake::Data)? == Flow::Stop {
                return Ok(());
            }
            if wake(Wake::Tick)? == Flow::Stop {
                return Ok(());
            }
        }
    }
}

/// Options of [`run_stage`].
#[derive(Debug, Clone)]
pub struct StageOptions {
    /// The stage's name (its subscriber's port name is `chain/<name>`).
    pub name: String,
    pub input: Topic,
    pub output: Topic,
    /// Subscribers to wait for on the output before the first sample.
    pub expect_subscribers: usize,
    /// None: wait for them forever.
    pub startup_timeout: Option<Duration>,
    pub strategy: WaitStrategy,
    pub notify_batch: u32,
}

/// What a stage process did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StageReport {
    pub consumed: u64,
    pub emitted: u64,
}

/// The stage process loop: subscribe to `input`, publish to `output`, and drive `stage` until
/// the end of the stream arrives (and is forwarded).
pub fn run_stage<S: Stage>(bus: &Bus, stage: S, opts: &StageOptions) -> Result<StageReport, BusError> {
    // Publisher first (downstream may wait for it), then subscribe once upstream publishes.
    let mut output = bus.publisher::<S::Out>(opts.output, opts.notify_batch)?;
    let input = bus.subscriber::<S::In>(opts.input, &chain_port(&opts.name))?;
    output.wait_for_subscribers(opts.expect_subscribers, opts.startup_timeout)?;
    let mut driver = Driver::new(stage);
    let topic = opts.input;
    let mut send_err: Option<BusError> = None;
    driver
        .start(&mut send_into(&mut output, &mut send_err))
        .map_err(|source| BusError::Drive { topic, source })?;
    if let Some(e) = send_err.take() {
        return Err(e);
    }
    output.flush()?;
    wait_loop(&[input.listener()], opts.strategy, |wake| {
        if wake == Wake::Tick {
            input.check_upstream()?;
            return Ok(Flow::Continue);
        }
        let (received, done) = input.drain(|sample| {
            let done = driver
                .push(sample, &mut send_into(&mut output, &mut send_err))
                .map_err(|source| BusError::Drive { topic, source })?;
            send_err.take().map_or(Ok(done), Err)
        })?;
        output.flush()?;
        Ok(Flow::after_drain(received, done))
    })?;
    debug_assert!(driver.has_ended());
    Ok(StageReport { consumed: driver.consumed(), emitted: driver.emitted() })
}

/// An emit callback that sends to `output`, keeping the first send error in `err` (the
/// driver's callback cannot return one; the caller checks `err` once the driver returns).
fn send_into<'a, T: Sample>(
    output: &'a mut Publisher<T>,
    err: &'a mut Option<BusError>,
) -> impl FnMut(T) + 'a {
    move |o| {
        if let Err(e) = output.send(o)
            && err.is_none()
        {
            *err = Some(e);
        }
    }
}

/// A live topic, as `strapsim topics` shows it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    pub run: String,
    pub topic: Topic,
    pub publishers: usize,
    pub subscribers: usize,
}

/// Every strapsim topic that exists on this machine now, sorted by run and topic.
pub fn list_topics() -> Result<Vec<TopicInfo>, BusError> {
    init();
    let mut names = Vec::new();
    ipc::Service::list(Config::global_config(), |details| {
        if matches!(
            details.static_details.messaging_pattern(),
            iceoryx2::service::static_config::messaging_pattern::MessagingPattern::PublishSubscribe(_)
        ) {
            names.push(details.static_details.name().to_string());
        }
        CallbackProgression::Continue
    })
    .map_err(|e| BusError::Node(format!("cannot list services: {e:?}")))?;
    let node = NodeBuilder::new().create::<ipc::Service>().map_err(|e| BusError::Node(format!("{e:?}")))?;
    let mut out = Vec::new();
    for name in names {
        let Some((run, topic)) = strapsim_protocol::parse_service_name(&name) else { continue };
        let Ok(service_name) = ServiceName::new(&name) else { continue };
        let counts = match topic.payload() {
            strapsim_protocol::PayloadKind::Imu => {
                counts::<strapsim_protocol::ImuSample>(&node, &service_name)
            }
            strapsim_protocol::PayloadKind::Truth => {
                counts::<strapsim_protocol::TruthSample>(&node, &service_name)
            }
            strapsim_protocol::PayloadKind::Nav => {
                counts::<strapsim_protocol::NavSample>(&node, &service_name)
            }
        };
        if let Some((publishers, subscribers)) = counts {
            out.push(TopicInfo { run: run.to_owned(), topic, publishers, subscribers });
        }
    }
    out.sort_by(|a, b| (&a.run, a.topic).cmp(&(&b.run, b.topic)));
    Ok(out)
}

fn counts<T: Sample>(node: &Node<ipc::Service>, name: &ServiceName) -> Option<(usize, usize)> {
    let s = node.service_builder(name).publish_subscribe::<T>().open().ok()?;
    let d = s.dynamic_config();
    Some((d.number_of_publishers(), d.number_of_subscribers()))
}
