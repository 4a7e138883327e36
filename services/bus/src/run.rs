//! The process loops: every live process of a chain is one of these three.
//!
//! - [`run_source`]: publish what a [`Source`] produces, as fast as possible or paced in real
//!   time (truth, a replay);
//! - [`run_stage`]: subscribe to a [`Stage`]'s inputs, drive it, publish its outputs (imu,
//!   denoise, ins, a filter with several inputs);
//! - [`run_sink`]: drain topics of any payload type into a callback (the recorder, the latency
//!   probe, benchmarks, a user's consumer).

use std::time::Duration;

use strapsim_protocol::{
    AnyBlock, AnySample, DriveError, Driver, PayloadKind, Ports, Sample, Source, SourceDriver, Stage, Topic,
    with_payload,
};

use crate::error::BusError;
use crate::pacing::{Monotonic, Pacer};
use crate::port::{Bus, Inlet, Listener, Publisher, Subscriber};
use crate::waiting::{Flow, WaitStrategy, Wake, wait_loop};
use crate::{chain_port, mono_ns, stop_requested};

/// How a process of a chain is connected to its run.
#[derive(Debug, Clone)]
pub struct Wiring {
    /// The process's name: its subscribers' port name is `chain/<name>`.
    pub name: String,
    /// The topic of each input port, in port order (none for a source).
    pub inputs: Vec<Topic>,
    /// The topic of each output port, in port order.
    pub outputs: Vec<Topic>,
    /// Chain subscribers to wait for on each output before the first sample.
    pub expect: Vec<usize>,
    /// How long to wait for them (None: until they come or a termination signal).
    pub startup_timeout: Option<Duration>,
    pub strategy: WaitStrategy,
    /// Samples between notifications of each output.
    pub notify_batch: u32,
}

impl Wiring {
    fn check(&self, inputs: &[PayloadKind], outputs: &[PayloadKind]) -> Result<(), BusError> {
        let wrong = |what: &str, topics: &[Topic], kinds: &[PayloadKind]| -> Option<String> {
            if topics.len() != kinds.len() {
                return Some(format!(
                    "{} {what} topic(s) given, the stage has {}",
                    topics.len(),
                    kinds.len()
                ));
            }
            topics.iter().zip(kinds).find(|(t, k)| t.payload() != **k).map(|(t, k)| {
                format!(
                    "{what} topic `{t}` carries {}, the stage's port takes {}",
                    t.payload().type_name(),
                    k.type_name()
                )
            })
        };
        let message = wrong("input", &self.inputs, inputs)
            .or_else(|| wrong("output", &self.outputs, outputs))
            .or_else(|| {
                (self.expect.len() != self.outputs.len()).then(|| {
                    format!("{} subscriber counts for {} outputs", self.expect.len(), self.outputs.len())
                })
            });
        match message {
            Some(message) => Err(BusError::Wiring { stage: self.name.clone(), message }),
            None => Ok(()),
        }
    }
}

/// What a stage process did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StageReport {
    /// Input samples consumed, over every input (end of stream not counted).
    pub consumed: u64,
    /// Output samples published, over every output (end of stream not counted).
    pub emitted: u64,
}

/// What a source process did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SourceReport {
    /// Steps (sample periods) published.
    pub steps: u64,
    /// Samples published on each output (end of stream not counted).
    pub published: Vec<u64>,
}

/// One output port of a stage or source, typed by its sample type.
trait OutPort<P: Ports> {
    fn send(&mut self, sample: &P) -> Result<(), BusError>;
    fn flush(&mut self) -> Result<(), BusError>;
    fn wait_for_subscribers(&self, expected: usize, timeout: Option<Duration>) -> Result<(), BusError>;
}

impl<T: Sample, P: Ports> OutPort<P> for Publisher<T> {
    fn send(&mut self, sample: &P) -> Result<(), BusError> {
        let s = sample.as_sample::<T>().expect("each output port has its payload type (checked by Wiring)");
        Publisher::send(self, *s)
    }
    fn flush(&mut self) -> Result<(), BusError> {
        Publisher::flush(self)
    }
    fn wait_for_subscribers(&self, expected: usize, timeout: Option<Duration>) -> Result<(), BusError> {
        Publisher::wait_for_subscribers(self, expected, timeout)
    }
}

/// The output ports of a stage or source.
struct Outputs<P: Ports> {
    ports: Vec<Box<dyn OutPort<P>>>,
    /// The first send error (the drivers' emit callbacks cannot return one).
    error: Option<BusError>,
}

impl<P: Ports> Outputs<P> {
    fn create(bus: &Bus, w: &Wiring) -> Result<Self, BusError> {
        let mut ports = Vec::with_capacity(w.outputs.len());
        for (i, &topic) in w.outputs.iter().enumerate() {
            ports.push(with_payload!(P::KINDS[i], T => {
                Box::new(bus.publisher::<T>(topic, w.notify_batch)?) as Box<dyn OutPort<P>>
            }));
        }
        Ok(Self { ports, error: None })
    }

    fn wait_for_subscribers(&self, w: &Wiring) -> Result<(), BusError> {
        for (p, &n) in self.ports.iter().zip(&w.expect) {
            p.wait_for_subscribers(n, w.startup_timeout)?;
        }
        Ok(())
    }

    /// Sends, keeping the first error for [`Outputs::result`].
    fn send(&mut self, sample: &P) {
        if let Err(e) = self.ports[sample.port()].send(sample)
            && self.error.is_none()
        {
            self.error = Some(e);
        }
    }

    fn result(&mut self) -> Result<(), BusError> {
        self.error.take().map_or(Ok(()), Err)
    }

    fn flush(&mut self) -> Result<(), BusError> {
        self.ports.iter_mut().try_for_each(|p| p.flush())
    }
}

/// One input port of a stage, typed by its sample type.
trait InPort<P: Ports> {
    /// Drains into `f` as port `port`'s samples; `f` returns true to stop early.
    fn drain_into(
        &self,
        port: usize,
        reset: bool,
        f: &mut dyn FnMut(&P) -> Result<bool, BusError>,
    ) -> Result<(u64, bool), BusError>;
    fn listener(&self) -> Option<&Listener>;
    fn check_upstream(&self) -> Result<(), BusError>;
    fn has_ended(&self) -> bool;
}

impl<T: Sample, P: Ports> InPort<P> for Subscriber<T> {
    fn drain_into(
        &self,
        port: usize,
        reset: bool,
        f: &mut dyn FnMut(&P) -> Result<bool, BusError>,
    ) -> Result<(u64, bool), BusError> {
        self.drain_with(reset, |s| {
            let p =
                P::from_sample(port, s).expect("each input port has its payload type (checked by Wiring)");
            f(&p)
        })
    }
    fn listener(&self) -> Option<&Listener> {
        Subscriber::listener(self)
    }
    fn check_upstream(&self) -> Result<(), BusError> {
        Subscriber::check_upstream(self)
    }
    fn has_ended(&self) -> bool {
        Inlet::has_ended(self)
    }
}

fn drive_error(w: &Wiring, source: DriveError) -> BusError {
    let topic = match &source {
        DriveError::NonFinite { port, .. } => w.outputs.get(*port).copied(),
        e => e.port().and_then(|p| w.inputs.get(p).copied()).or(w.inputs.first().copied()),
    };
    match topic {
        Some(topic) => BusError::Drive { topic, source },
        None => BusError::Wiring { stage: w.name.clone(), message: source.to_string() },
    }
}

/// The stage process loop: subscribe to the inputs, publish to the outputs, and drive `stage`
/// until every input's end of stream has arrived (and been forwarded on every output).
pub fn run_stage<S: Stage>(bus: &Bus, stage: S, w: &Wiring) -> Result<StageReport, BusError> {
    w.check(S::In::KINDS, S::Out::KINDS)?;
    crate::check_shm(&w.outputs)?;
    // Publishers first (downstream may wait for them), then subscribe once upstream publishes.
    let mut outputs = Outputs::<S::Out>::create(bus, w)?;
    let port_name = chain_port(&w.name);
    let mut inputs: Vec<Box<dyn InPort<S::In>>> = Vec::with_capacity(w.inputs.len());
    for (i, &topic) in w.inputs.iter().enumerate() {
        inputs.push(with_payload!(S::In::KINDS[i], T => {
            Box::new(bus.subscriber::<T>(topic, &port_name)?) as Box<dyn InPort<S::In>>
        }));
    }
    outputs.wait_for_subscribers(w)?;
    let mut driver = Driver::new(stage);
    driver.start(&mut |o| outputs.send(&o)).map_err(|e| drive_error(w, e))?;
    outputs.result()?;
    outputs.flush()?;
    let listeners: Vec<&Listener> = inputs.iter().filter_map(|i| i.listener()).collect();
    wait_loop(&listeners, w.strategy, |wake| {
        if wake == Wake::Tick {
            for i in inputs.iter().filter(|i| !i.has_ended()) {
                i.check_upstream()?;
            }
            return Ok(Flow::Continue);
        }
        // What is there first, and its outputs sent; then the wake-up reset and what arrived
        // meanwhile: the reset's system calls come after the outputs' publish, not before.
        let mut received = 0;
        let passes: &[bool] = if wake == Wake::Data { &[false, true] } else { &[false] };
        for &reset in passes {
            for (port, input) in inputs.iter().enumerate() {
                let (n, _) = input.drain_into(port, reset, &mut |sample| {
                    let done =
                        driver.push(sample, &mut |o| outputs.send(&o)).map_err(|e| drive_error(w, e))?;
                    outputs.result()?;
                    Ok(done)
                })?;
                received += n;
            }
            outputs.flush()?;
        }
        Ok(Flow::after_drain(received, driver.has_ended()))
    })?;
    debug_assert!(driver.has_ended());
    Ok(StageReport { consumed: driver.consumed(), emitted: driver.emitted() })
}

/// Real-time pacing of a source (see [`crate::pacing`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pacing {
    /// 1 real time, 2 twice as fast.
    pub speed: f64,
    /// The source's sample period, ns: the schedule starts five periods after the start.
    pub period_ns: i64,
    /// How long before a deadline the pacer stops sleeping and polls the clock.
    pub spin: Duration,
}

/// The source process loop: publish what `source` produces on the outputs of `w` until it ends,
/// then the end of stream on every output. Paced: every step waits for its deadline, and
/// `observe(deadline_ns, now_ns)` is told how late it went out; otherwise as fast as possible.
/// Every sample of a step carries the same `origin_mono_ns`, the time the step went out.
pub fn run_source<S: Source>(
    bus: &Bus,
    source: S,
    w: &Wiring,
    pacing: Option<&Pacing>,
    observe: &mut dyn FnMut(u64, u64),
) -> Result<SourceReport, BusError> {
    w.check(&[], S::Out::KINDS)?;
    crate::check_shm(&w.outputs)?;
    let mut outputs = Outputs::<S::Out>::create(bus, w)?;
    outputs.wait_for_subscribers(w)?;
    let pacer = pacing.map(|p| {
        let period = p.period_ns as f64 / p.speed;
        Pacer::new(Monotonic, mono_ns() + 5 * period as u64, p.speed, p.spin)
    });
    let mut driver = SourceDriver::new(source);
    let mut buf: Vec<S::Out> = Vec::with_capacity(4);
    // Sends one step's outputs at its deadline; end-of-stream markers go out at once.
    let mut publish = |buf: &mut Vec<S::Out>, outputs: &mut Outputs<S::Out>, observed: bool| {
        let Some(first) = buf.first() else { return Ok(()) };
        let data = !first.port_header().is_end_of_stream();
        if let Some(p) = &pacer
            && data
        {
            let Some((deadline, now)) = p.wait(first.port_header().sim_time_ns) else {
                return Err(BusError::Stopped);
            };
            if observed {
                observe(deadline, now);
            }
        }
        let now = mono_ns();
        for o in buf.iter_mut() {
            if !o.port_header().is_end_of_stream() {
                o.port_header_mut().origin_mono_ns = now;
            }
            outputs.send(o);
        }
        buf.clear();
        outputs.result()
    };
    driver.start(&mut |o| buf.push(o)).map_err(|e| drive_error(w, e))?;
    publish(&mut buf, &mut outputs, false)?;
    let mut steps = 0u64;
    loop {
        let more = driver.step(&mut |o| buf.push(o)).map_err(|e| drive_error(w, e))?;
        publish(&mut buf, &mut outputs, more)?;
        if !more {
            break;
        }
        steps += 1;
        // A paced step checks at once (it waited anyway); as fast as possible, every 256 steps
        // (well under a millisecond).
        if (pacer.is_some() || steps.is_multiple_of(256)) && stop_requested() {
            return Err(BusError::Stopped);
        }
    }
    outputs.flush()?;
    let published = (0..w.outputs.len()).map(|p| driver.emitted(p)).collect();
    Ok(SourceReport { steps, published })
}

/// Options of [`run_sink`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SinkOptions {
    pub strategy: WaitStrategy,
    /// Fail with [`BusError::UpstreamGone`] when a topic's publisher leaves before its end of
    /// stream (checked on liveness ticks).
    pub check_upstream: bool,
}

/// What [`run_sink`] hands its callback.
#[derive(Debug, Clone, Copy)]
pub enum SinkEvent<'a> {
    /// A sample (end-of-stream markers included) of `inlets[inlet]`.
    Sample { inlet: usize, sample: &'a AnySample },
    /// The liveness tick (every [`crate::LIVENESS_TICK`]), before the upstream checks.
    Tick,
    /// Every inlet was drained once after a wake-up and `received` samples came (a consumer
    /// that batches its output sends the batch here).
    Drained { received: u64 },
}

/// What [`run_block_sink`] hands its callback: [`SinkEvent`] with whole blocks.
#[derive(Debug, Clone, Copy)]
pub enum BlockSinkEvent<'a> {
    /// A block of `inlets[inlet]` as it was published (end-of-stream markers included), its
    /// samples in place in shared memory.
    Block { inlet: usize, samples: AnyBlock<'a> },
    /// The liveness tick (every [`crate::LIVENESS_TICK`]), before the upstream checks.
    Tick,
    /// Every inlet was drained once after a wake-up and `received` samples came.
    Drained { received: u64 },
}

/// The sink process loop: drains `inlets` in their order whenever one may have data, handing
/// every sample to `on`, until every inlet's end of stream has arrived or `on` returns
/// [`Flow::Stop`]. A termination signal ends it with [`BusError::Stopped`].
pub fn run_sink<E: From<BusError>>(
    inlets: &[&dyn Inlet],
    opts: &SinkOptions,
    mut on: impl FnMut(SinkEvent<'_>) -> Result<Flow, E>,
) -> Result<(), E> {
    run_block_sink(inlets, opts, |event| match event {
        BlockSinkEvent::Block { inlet, samples } => {
            let mut flow = Ok(Flow::Continue);
            samples.any_until(|sample| {
                flow = on(SinkEvent::Sample { inlet, sample });
                !matches!(flow, Ok(Flow::Continue | Flow::Progress))
            });
            flow
        }
        BlockSinkEvent::Tick => on(SinkEvent::Tick),
        BlockSinkEvent::Drained { received } => on(SinkEvent::Drained { received }),
    })
}

/// [`run_sink`] a block at a time: `on` gets each block of samples in place (one call per
/// block rather than per sample, and no copy), and [`Flow::Stop`] ends the loop after that
/// block.
pub fn run_block_sink<E: From<BusError>>(
    inlets: &[&dyn Inlet],
    opts: &SinkOptions,
    mut on: impl FnMut(BlockSinkEvent<'_>) -> Result<Flow, E>,
) -> Result<(), E> {
    let listeners: Vec<&Listener> = inlets.iter().filter_map(|i| i.listener()).collect();
    let mut error: Option<E> = None;
    let mut stop = false;
    let result = wait_loop(&listeners, opts.strategy, |wake| {
        if wake == Wake::Tick {
            match on(BlockSinkEvent::Tick) {
                Ok(Flow::Stop) => return Ok(Flow::Stop),
                Ok(_) => {}
                Err(e) => {
                    error = Some(e);
                    return Ok(Flow::Stop);
                }
            }
            if opts.check_upstream {
                for i in inlets.iter().filter(|i| !i.has_ended()) {
                    i.check_upstream()?;
                }
            }
            return Ok(Flow::Continue);
        }
        let mut received = 0;
        let reset = wake == Wake::Data;
        for (k, inlet) in inlets.iter().enumerate() {
            if inlet.has_ended() {
                // Its listener stays in the waitset: a wake-up that came after its end of
                // stream was read would stay pending and wake every wait at once, forever.
                if reset {
                    inlet.clear_wakeups();
                }
                continue;
            }
            let (n, _) = inlet.drain_blocks(reset, &mut |samples| match on(BlockSinkEvent::Block {
                inlet: k,
                samples,
            }) {
                Ok(Flow::Stop) => {
                    stop = true;
                    true
                }
                Ok(_) => false,
                Err(e) => {
                    error = Some(e);
                    true
                }
            })?;
            received += n;
            if stop || error.is_some() {
                return Ok(Flow::Stop);
            }
        }
        if received > 0 {
            match on(BlockSinkEvent::Drained { received }) {
                Ok(Flow::Stop) => return Ok(Flow::Stop),
                Ok(_) => {}
                Err(e) => {
                    error = Some(e);
                    return Ok(Flow::Stop);
                }
            }
        }
        Ok(Flow::after_drain(received, inlets.iter().all(|i| i.has_ended())))
    });
    if let Some(e) = error {
        return Err(e);
    }
    result.map_err(E::from)
}
