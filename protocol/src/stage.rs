//! The interface of a processing stage (`imu`, `denoise`, `ins`, the `ekf`, or a user's own): a
//! pure state machine from input samples to output samples, and of a source (`truth`, a replay)
//! that produces samples from nothing. The same implementation runs offline (a loop over a CSV,
//! or the offline twin of a chain) and live (strapsim-bus's process loops), which is what makes
//! the two bit-identical.
//!
//! A stage's inputs and outputs are [`Ports`]: one [`Sample`] type for one topic, or
//! [`Either`] of two sample types for two topics (an IMU and a GNSS input, a navigation output
//! and a filter-state output).
//!
//! Division of work with the [`Driver`] (and [`SourceDriver`]) that runs a stage:
//! - the stage sets each output's payload, `sim_time_ns` and `origin_mono_ns` (copied from the
//!   input sample the output describes: for a 1:1 stage simply the input's header);
//! - the driver sets `seq` (per output port, from 0), the end-of-stream flag (data flags such as
//!   SATURATED are the stage's), and adds the stage's [`Stage::delay_samples`] to
//!   `delay_samples`; it checks every input's sequence, merges several inputs by simulation
//!   time, and ends every output when every input has ended. The transport stamps
//!   `publish_mono_ns`.
//!
//! # Several inputs: the merge rule
//!
//! The inputs of a stage with several ports are handed to [`Stage::step`] in order of
//! `(sim_time_ns, port)`: the earliest first, and at equal times the lower port first (so an
//! `ekf` with IMU on port 0 and GNSS on port 1 propagates to t before it updates at t). A sample
//! is handed on only once every other input that has not ended has a later sample waiting, or
//! promises through [`Stage::horizon_ns`] that its next sample comes later. The order is then a
//! function of the simulation times alone, not of when samples arrive, so live and offline runs
//! agree to the bit. Waiting samples are queued in the driver, never left in the transport, so a
//! slow input cannot block the producers of the others.

use std::collections::VecDeque;

use crate::{AnySample, PayloadKind, Sample, SampleHeader};

/// Error type of stages: any error with a message a user can act on.
pub type StageError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// The inputs or outputs of a stage: one sample type per port, in port order.
pub trait Ports: Copy + core::fmt::Debug + 'static {
    /// The payload type of each port.
    const KINDS: &'static [PayloadKind];
    /// The port of this sample.
    fn port(&self) -> usize;
    fn port_header(&self) -> &SampleHeader;
    fn port_header_mut(&mut self) -> &mut SampleHeader;
    /// The end-of-stream marker of `port`.
    fn marker(port: usize, seq: u64, sim_time_ns: i64) -> Self;
    /// `s` as a sample of `port`, if `T` is that port's type.
    fn from_sample<T: Sample>(port: usize, s: &T) -> Option<Self>;
    /// This sample as a `T`, if it is one.
    fn as_sample<T: Sample>(&self) -> Option<&T>;
    /// See [`Sample::non_finite_field`].
    fn port_non_finite(&self) -> Option<(&'static str, f64)>;
    /// This sample, payload-agnostic.
    fn to_any(&self) -> AnySample;
    /// `s` as a sample of `port`, if it has that port's type.
    fn from_any_on(port: usize, s: &AnySample) -> Option<Self>;
}

fn cast<T: 'static, U: Copy + 'static>(t: &T) -> Option<&U> {
    (t as &dyn core::any::Any).downcast_ref::<U>()
}

/// One port of one sample type.
impl<S: Sample> Ports for S {
    const KINDS: &'static [PayloadKind] = &[S::KIND];
    fn port(&self) -> usize {
        0
    }
    fn port_header(&self) -> &SampleHeader {
        Sample::header(self)
    }
    fn port_header_mut(&mut self) -> &mut SampleHeader {
        Sample::header_mut(self)
    }
    fn marker(_port: usize, seq: u64, sim_time_ns: i64) -> Self {
        <S as Sample>::end_of_stream(seq, sim_time_ns)
    }
    fn from_sample<T: Sample>(port: usize, s: &T) -> Option<Self> {
        if port == 0 { cast::<T, S>(s).copied() } else { None }
    }
    fn as_sample<T: Sample>(&self) -> Option<&T> {
        cast::<S, T>(self)
    }
    fn port_non_finite(&self) -> Option<(&'static str, f64)> {
        Sample::non_finite_field(self)
    }
    fn to_any(&self) -> AnySample {
        self.into_any()
    }
    fn from_any_on(port: usize, s: &AnySample) -> Option<Self> {
        if port == 0 { S::from_any(s).copied() } else { None }
    }
}

/// Two ports: `First` is port 0, `Second` port 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Either<A, B> {
    First(A),
    Second(B),
}

impl<A: Sample, B: Sample> Ports for Either<A, B> {
    const KINDS: &'static [PayloadKind] = &[A::KIND, B::KIND];
    fn port(&self) -> usize {
        match self {
            Either::First(_) => 0,
            Either::Second(_) => 1,
        }
    }
    fn port_header(&self) -> &SampleHeader {
        match self {
            Either::First(a) => a.header(),
            Either::Second(b) => b.header(),
        }
    }
    fn port_header_mut(&mut self) -> &mut SampleHeader {
        match self {
            Either::First(a) => a.header_mut(),
            Either::Second(b) => b.header_mut(),
        }
    }
    fn marker(port: usize, seq: u64, sim_time_ns: i64) -> Self {
        if port == 0 {
            Either::First(A::end_of_stream(seq, sim_time_ns))
        } else {
            Either::Second(B::end_of_stream(seq, sim_time_ns))
        }
    }
    fn from_sample<T: Sample>(port: usize, s: &T) -> Option<Self> {
        match port {
            0 => cast::<T, A>(s).copied().map(Either::First),
            1 => cast::<T, B>(s).copied().map(Either::Second),
            _ => None,
        }
    }
    fn as_sample<T: Sample>(&self) -> Option<&T> {
        match self {
            Either::First(a) => cast::<A, T>(a),
            Either::Second(b) => cast::<B, T>(b),
        }
    }
    fn port_non_finite(&self) -> Option<(&'static str, f64)> {
        match self {
            Either::First(a) => a.non_finite_field(),
            Either::Second(b) => b.non_finite_field(),
        }
    }
    fn to_any(&self) -> AnySample {
        match self {
            Either::First(a) => a.into_any(),
            Either::Second(b) => b.into_any(),
        }
    }
    fn from_any_on(port: usize, s: &AnySample) -> Option<Self> {
        match port {
            0 => A::from_any(s).copied().map(Either::First),
            1 => B::from_any(s).copied().map(Either::Second),
            _ => None,
        }
    }
}

/// A processing stage: zero or more outputs per input.
pub trait Stage {
    type In: Ports;
    type Out: Ports;

    /// Outputs to publish before the first input (e.g. the INS's initial state).
    fn start(&mut self, _emit: &mut dyn FnMut(Self::Out)) -> Result<(), StageError> {
        Ok(())
    }

    /// Processes one input sample (never an end-of-stream marker).
    fn step(&mut self, input: &Self::In, emit: &mut dyn FnMut(Self::Out)) -> Result<(), StageError>;

    /// Every input has ended: emit whatever is still buffered.
    fn finish(&mut self, _emit: &mut dyn FnMut(Self::Out)) -> Result<(), StageError> {
        Ok(())
    }

    /// Algorithmic delay this stage adds, in input sample periods: an output describing time t
    /// leaves the stage when the input of time t + delay·Δt has arrived.
    fn delay_samples(&self) -> u32 {
        0
    }

    /// Several inputs only: the earliest simulation time (ns) the next sample of input `port`
    /// can have, given the last one that arrived there (`None`: none yet). The default promises
    /// nothing beyond time order, so the merge waits for that input's next sample; a stage that
    /// knows an input's schedule (a GNSS receiver at a fixed rate) returns a later time and
    /// its other inputs flow on without waiting for it (see the module docs).
    fn horizon_ns(&self, _port: usize, last: Option<&SampleHeader>) -> i64 {
        last.map_or(i64::MIN, |h| h.sim_time_ns)
    }
}

/// A source of samples: a trajectory generator, a replayed log.
pub trait Source {
    type Out: Ports;

    /// Outputs before the first step (e.g. the initial truth state).
    fn start(&mut self, _emit: &mut dyn FnMut(Self::Out)) -> Result<(), StageError> {
        Ok(())
    }

    /// Emits the outputs of the next step (one sample period); returns false, emitting
    /// nothing, once the source has ended.
    fn step(&mut self, emit: &mut dyn FnMut(Self::Out)) -> Result<bool, StageError>;
}

/// Something wrong with the sequence numbers of an input stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqError {
    /// Samples `expected..got` never arrived.
    Gap { expected: u64, got: u64 },
    /// A sample arrived again, or out of order.
    Reordered { expected: u64, got: u64 },
}

impl core::fmt::Display for SeqError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            SeqError::Gap { expected, got } => write!(
                f,
                "sequence gap: expected sample {expected}, got {got} ({} samples missing)",
                got - expected
            ),
            SeqError::Reordered { expected, got } if got + 1 == expected => {
                write!(f, "duplicate sample: got {got} again, expected {expected}")
            }
            SeqError::Reordered { expected, got } => {
                write!(f, "reordered sample: got {got} after {}, expected {expected}", expected - 1)
            }
        }
    }
}

impl std::error::Error for SeqError {}

/// Checks that an input's sequence numbers are 0, 1, 2, … (or, for a consumer that attached
/// late, consecutive from the first one it saw).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SeqCheck {
    next: Option<u64>,
    /// Samples published before this consumer attached (late attach only).
    pub missed_before_attach: u64,
    pub received: u64,
}

impl SeqCheck {
    /// Expects the stream from its first sample (seq 0): a stage of the chain.
    pub fn from_start() -> Self {
        Self { next: Some(0), ..Self::default() }
    }

    /// Accepts whatever sequence number comes first: a consumer attaching to a running stream.
    pub fn from_any() -> Self {
        Self::default()
    }

    /// Checks the next sequence number.
    pub fn check(&mut self, seq: u64) -> Result<(), SeqError> {
        let expected = match self.next {
            Some(e) => e,
            None => {
                self.missed_before_attach = seq;
                seq
            }
        };
        if seq != expected {
            return Err(if seq > expected {
                SeqError::Gap { expected, got: seq }
            } else {
                SeqError::Reordered { expected, got: seq }
            });
        }
        self.next = Some(seq + 1);
        self.received += 1;
        Ok(())
    }

    /// Checks, and on a gap continues after it (for consumers that report, not fail): returns
    /// the number of samples missed.
    pub fn check_lenient(&mut self, seq: u64) -> Result<u64, SeqError> {
        match self.check(seq) {
            Ok(()) => Ok(0),
            Err(SeqError::Gap { expected, got }) => {
                self.next = Some(got + 1);
                self.received += 1;
                Ok(got - expected)
            }
            Err(e) => Err(e),
        }
    }
}

/// What went wrong driving a stage.
#[derive(Debug)]
pub enum DriveError {
    /// The sequence numbers of input `port` are wrong.
    Sequence {
        port: usize,
        source: SeqError,
    },
    Stage(StageError),
    /// Input on `port` after its end-of-stream marker.
    AfterEnd {
        port: usize,
        seq: u64,
    },
    /// A sample of the wrong payload type for `port`.
    WrongPort {
        port: usize,
        found: PayloadKind,
    },
    /// The stage produced a NaN or infinite value on output `port` (the sample was not sent).
    NonFinite {
        port: usize,
        seq: u64,
        sim_time_ns: i64,
        field: &'static str,
        value: f64,
    },
}

impl DriveError {
    /// The input port the error is about, if it is about one.
    pub fn port(&self) -> Option<usize> {
        match *self {
            DriveError::Sequence { port, .. }
            | DriveError::AfterEnd { port, .. }
            | DriveError::WrongPort { port, .. } => Some(port),
            DriveError::Stage(_) | DriveError::NonFinite { .. } => None,
        }
    }
}

impl core::fmt::Display for DriveError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DriveError::Sequence { source, .. } => source.fmt(f),
            DriveError::Stage(e) => e.fmt(f),
            DriveError::AfterEnd { seq, .. } => write!(f, "sample {seq} arrived after the end of the stream"),
            DriveError::WrongPort { port, found } => {
                write!(f, "input {port}: a {} sample where another payload type belongs", found.type_name())
            }
            DriveError::NonFinite { port, seq, sim_time_ns, field, value } => write!(
                f,
                "output {port}, sample {seq} at t = {} s: `{field}` is {value}, not a finite number (not sent)",
                crate::ns_to_s(*sim_time_ns)
            ),
        }
    }
}

impl std::error::Error for DriveError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            DriveError::Sequence { source, .. } => Some(source),
            DriveError::Stage(e) => Some(e.as_ref()),
            _ => None,
        }
    }
}

/// Numbers the outputs of a stage or source, per output port, and holds back the first one
/// with a non-finite value.
#[derive(Debug)]
struct Numbering {
    next: Vec<u64>,
    /// The first output that was not finite.
    bad: Option<DriveError>,
}

impl Numbering {
    fn new(ports: usize) -> Self {
        Self { next: vec![0; ports], bad: None }
    }

    /// Numbers `o` and hands it to `emit`, unless it (or an earlier one) is not finite.
    fn pass<P: Ports>(&mut self, mut o: P, delay: u32, emit: &mut dyn FnMut(P)) {
        if self.bad.is_some() {
            return;
        }
        self.number(&mut o, delay);
        match o.port_non_finite() {
            None => emit(o),
            Some((field, value)) => {
                let h = o.port_header();
                let (seq, sim_time_ns) = (h.seq, h.sim_time_ns);
                self.bad = Some(DriveError::NonFinite { port: o.port(), seq, sim_time_ns, field, value });
            }
        }
    }

    /// The non-finite output, if there was one.
    fn check(&mut self) -> Result<(), DriveError> {
        self.bad.take().map_or(Ok(()), Err)
    }

    /// Sets the driver's header fields of an output: sequence number, delay, and clears the
    /// end-of-stream flag (data flags the stage set, such as SATURATED, stay).
    fn number<P: Ports>(&mut self, out: &mut P, delay: u32) {
        let port = out.port();
        let h = out.port_header_mut();
        h.seq = self.next[port];
        h.flags &= !crate::flags::END_OF_STREAM;
        h.delay_samples = delay;
        self.next[port] += 1;
    }

    /// The end-of-stream marker of every port (each takes its port's next number but does not
    /// count as an output sample).
    fn end<P: Ports>(&self, sim_time_ns: i64, origin_mono_ns: u64, emit: &mut dyn FnMut(P)) {
        for (port, &seq) in self.next.iter().enumerate() {
            let mut eos = P::marker(port, seq, sim_time_ns);
            eos.port_header_mut().origin_mono_ns = origin_mono_ns;
            emit(eos);
        }
    }
}

/// One input of a [`Driver`]: its sequence check, what waits to be merged, whether it ended.
#[derive(Debug)]
struct Input<T> {
    seq: SeqCheck,
    queue: VecDeque<T>,
    last: Option<SampleHeader>,
    /// The end-of-stream marker arrived (it may still wait in the queue).
    closed: bool,
    /// The end-of-stream marker was taken from the queue: nothing more comes.
    ended: bool,
}

/// Drives a [`Stage`]: checks every input's sequence, merges several inputs by simulation time,
/// forwards end of stream, and numbers the outputs. Transport-agnostic: the live runner hands
/// `emit` a publisher, the offline twin the next stage; both number and stamp the samples
/// identically.
#[derive(Debug)]
pub struct Driver<S: Stage> {
    pub stage: S,
    inputs: Vec<Input<S::In>>,
    numbering: Numbering,
    started: bool,
    ended: bool,
    consumed: u64,
}

impl<S: Stage> Driver<S> {
    pub fn new(stage: S) -> Self {
        let inputs = S::In::KINDS
            .iter()
            .map(|_| Input {
                seq: SeqCheck::from_start(),
                queue: VecDeque::new(),
                last: None,
                closed: false,
                ended: false,
            })
            .collect();
        Self {
            stage,
            inputs,
            numbering: Numbering::new(S::Out::KINDS.len()),
            started: false,
            ended: false,
            consumed: 0,
        }
    }

    /// Number of input samples consumed, over every input (not counting end of stream).
    pub fn consumed(&self) -> u64 {
        self.consumed
    }

    /// Number of outputs emitted so far, over every output (not counting end of stream).
    pub fn emitted(&self) -> u64 {
        self.numbering.next.iter().sum()
    }

    /// Whether every input has ended (and the end was forwarded).
    pub fn has_ended(&self) -> bool {
        self.ended
    }

    /// Emits the stage's start outputs (once).
    pub fn start(&mut self, emit: &mut dyn FnMut(S::Out)) -> Result<(), DriveError> {
        if self.started {
            return Ok(());
        }
        self.started = true;
        let numbering = &mut self.numbering;
        self.stage.start(&mut |o| numbering.pass(o, 0, emit)).map_err(DriveError::Stage)?;
        self.numbering.check()
    }

    /// Takes one input (data or end of stream) and processes every input the merge rule
    /// releases. Once every input has ended the stage is finished and the end-of-stream marker
    /// of every output is emitted last; returns whether that has happened.
    pub fn push(&mut self, input: &S::In, emit: &mut dyn FnMut(S::Out)) -> Result<bool, DriveError> {
        let port = input.port();
        let h = *input.port_header();
        let slot = &mut self.inputs[port];
        if slot.closed {
            return Err(DriveError::AfterEnd { port, seq: h.seq });
        }
        slot.seq.check(h.seq).map_err(|source| DriveError::Sequence { port, source })?;
        self.start(emit)?;
        if self.inputs.len() == 1 {
            // One input: nothing to merge.
            self.inputs[0].closed = h.is_end_of_stream();
            self.process(input, emit)?;
        } else {
            let slot = &mut self.inputs[port];
            slot.closed = h.is_end_of_stream();
            slot.last = Some(h);
            slot.queue.push_back(*input);
            while let Some(next) = self.release() {
                self.process(&next, emit)?;
            }
        }
        Ok(self.ended)
    }

    /// The next input in merge order, if the rule lets it go (see the module docs).
    fn release(&mut self) -> Option<S::In> {
        // An end-of-stream marker at the head of a queue goes at once: it carries no data, and
        // everything of its input before it has gone already.
        if let Some(i) = self
            .inputs
            .iter_mut()
            .find(|i| i.queue.front().is_some_and(|s| s.port_header().is_end_of_stream()))
        {
            return i.queue.pop_front();
        }
        let (port, t) = self
            .inputs
            .iter()
            .enumerate()
            .filter_map(|(p, i)| i.queue.front().map(|s| (p, s.port_header().sim_time_ns)))
            .min_by_key(|&(p, t)| (t, p))?;
        let blocked = self.inputs.iter().enumerate().any(|(q, i)| {
            q != port && !i.ended && i.queue.is_empty() && {
                let h = self.stage.horizon_ns(q, i.last.as_ref());
                h < t || (h == t && q < port)
            }
        });
        if blocked {
            return None;
        }
        self.inputs[port].queue.pop_front()
    }

    /// Steps the stage with one released input, or finishes it when that input's end makes
    /// every input ended.
    fn process(&mut self, input: &S::In, emit: &mut dyn FnMut(S::Out)) -> Result<(), DriveError> {
        let h = *input.port_header();
        if h.is_end_of_stream() {
            self.inputs[input.port()].ended = true;
        }
        let all_ended = self.inputs.iter().all(|i| i.ended);
        let delay = self.stage.delay_samples();
        let numbering = &mut self.numbering;
        // Outputs carry the delay of everything upstream of their input plus this stage's.
        let upstream = h.delay_samples.saturating_add(delay);
        let mut number = |o: S::Out| numbering.pass(o, upstream, emit);
        if h.is_end_of_stream() {
            if all_ended {
                self.stage.finish(&mut number).map_err(DriveError::Stage)?;
                self.numbering.check()?;
                self.ended = true;
                self.numbering.end(h.sim_time_ns, h.origin_mono_ns, emit);
            }
        } else {
            self.consumed += 1;
            self.stage.step(input, &mut number).map_err(DriveError::Stage)?;
            self.numbering.check()?;
        }
        Ok(())
    }
}

/// Drives a [`Source`]: numbers its outputs per port and ends every output after its last step.
#[derive(Debug)]
pub struct SourceDriver<S: Source> {
    pub source: S,
    numbering: Numbering,
    last_time_ns: i64,
    started: bool,
    ended: bool,
}

impl<S: Source> SourceDriver<S> {
    pub fn new(source: S) -> Self {
        Self {
            source,
            numbering: Numbering::new(S::Out::KINDS.len()),
            last_time_ns: 0,
            started: false,
            ended: false,
        }
    }

    /// Outputs emitted so far on `port` (not counting end of stream).
    pub fn emitted(&self, port: usize) -> u64 {
        self.numbering.next[port]
    }

    pub fn has_ended(&self) -> bool {
        self.ended
    }

    /// Emits the source's start outputs (once).
    pub fn start(&mut self, emit: &mut dyn FnMut(S::Out)) -> Result<(), DriveError> {
        if self.started {
            return Ok(());
        }
        self.started = true;
        let (numbering, last) = (&mut self.numbering, &mut self.last_time_ns);
        self.source
            .start(&mut |o| {
                *last = (*last).max(o.port_header().sim_time_ns);
                numbering.pass(o, 0, emit)
            })
            .map_err(DriveError::Stage)?;
        self.numbering.check()
    }

    /// Emits the next step's outputs; after the last step, the end-of-stream marker of every
    /// output (at the time of the last sample). Returns false once ended.
    pub fn step(&mut self, emit: &mut dyn FnMut(S::Out)) -> Result<bool, DriveError> {
        if self.ended {
            return Ok(false);
        }
        self.start(emit)?;
        let (numbering, last) = (&mut self.numbering, &mut self.last_time_ns);
        let more = self
            .source
            .step(&mut |o| {
                *last = (*last).max(o.port_header().sim_time_ns);
                numbering.pass(o, 0, emit)
            })
            .map_err(DriveError::Stage)?;
        self.numbering.check()?;
        if !more {
            self.ended = true;
            self.numbering.end(self.last_time_ns, 0, emit);
        }
        Ok(more)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ImuSample, NavSample, PayloadKind, SampleHeader, TruthSample};

    /// Emits two outputs per input, delayed by one input.
    struct Doubler {
        held: Option<ImuSample>,
    }

    impl Stage for Doubler {
        type In = ImuSample;
        type Out = NavSample;
        fn start(&mut self, emit: &mut dyn FnMut(NavSample)) -> Result<(), StageError> {
            emit(NavSample::default());
            Ok(())
        }
        fn step(&mut self, input: &ImuSample, emit: &mut dyn FnMut(NavSample)) -> Result<(), StageError> {
            if let Some(h) = self.held.replace(*input) {
                let out = NavSample { header: h.header, ..Default::default() };
                emit(out);
                emit(out);
            }
            Ok(())
        }
        fn finish(&mut self, emit: &mut dyn FnMut(NavSample)) -> Result<(), StageError> {
            if let Some(h) = self.held.take() {
                emit(NavSample { header: h.header, ..Default::default() });
            }
            Ok(())
        }
        fn delay_samples(&self) -> u32 {
            1
        }
    }

    fn imu(seq: u64) -> ImuSample {
        ImuSample { header: SampleHeader::new(seq, seq as i64 * 10), ..Default::default() }
    }

    #[test]
    fn driver_numbers_outputs_and_forwards_end_of_stream() {
        let mut d = Driver::new(Doubler { held: None });
        let mut out = Vec::new();
        for k in 0..3 {
            assert!(!d.push(&imu(k), &mut |o| out.push(o)).unwrap());
        }
        assert!(d.push(&ImuSample::end_of_stream(3, 30), &mut |o| out.push(o)).unwrap());
        let seqs: Vec<u64> = out.iter().map(|o| o.header.seq).collect();
        assert_eq!(seqs, [0, 1, 2, 3, 4, 5, 6]);
        assert!(out.last().unwrap().header.is_end_of_stream());
        assert_eq!(out[1].header.delay_samples, 1);
        assert_eq!(out[1].header.sim_time_ns, 0);
        assert_eq!(d.emitted(), 6);
        assert_eq!(d.consumed(), 3);
        assert!(matches!(d.push(&imu(4), &mut |_| {}), Err(DriveError::AfterEnd { port: 0, seq: 4 })));
    }

    #[test]
    fn driver_rejects_gaps_reorders_and_duplicates() {
        let mut d = Driver::new(Doubler { held: None });
        d.push(&imu(0), &mut |_| {}).unwrap();
        let e = d.push(&imu(2), &mut |_| {}).unwrap_err().to_string();
        assert_eq!(e, "sequence gap: expected sample 1, got 2 (1 samples missing)");
        let mut d = Driver::new(Doubler { held: None });
        d.push(&imu(0), &mut |_| {}).unwrap();
        d.push(&imu(1), &mut |_| {}).unwrap();
        let e = d.push(&imu(1), &mut |_| {}).unwrap_err().to_string();
        assert_eq!(e, "duplicate sample: got 1 again, expected 2");
        let e = d.push(&imu(0), &mut |_| {}).unwrap_err().to_string();
        assert_eq!(e, "reordered sample: got 0 after 1, expected 2");
    }

    /// Emits its input's gyro x as a nav velocity: NaN in, NaN out.
    struct Leaky;

    impl Stage for Leaky {
        type In = ImuSample;
        type Out = NavSample;
        fn step(&mut self, input: &ImuSample, emit: &mut dyn FnMut(NavSample)) -> Result<(), StageError> {
            let mut n = NavSample { header: input.header, ..Default::default() };
            n.state.vel_ned_m_s[0] = input.gyro_rad_s[0];
            emit(n);
            Ok(())
        }
    }

    #[test]
    fn a_non_finite_output_is_held_back_and_fails_the_stage_naming_it() {
        let mut d = Driver::new(Leaky);
        let mut out = Vec::new();
        d.push(&imu(0), &mut |o| out.push(o)).unwrap();
        let mut bad = imu(1);
        bad.gyro_rad_s[0] = f64::NAN;
        let e = d.push(&bad, &mut |o| out.push(o)).unwrap_err();
        assert_eq!(out.len(), 1, "the non-finite sample was not emitted");
        assert_eq!(
            e.to_string(),
            "output 0, sample 1 at t = 0.00000001 s: `state.vel_ned_m_s` is NaN, not a finite number (not sent)"
        );
    }

    #[test]
    fn late_consumers_count_what_they_missed() {
        let mut c = SeqCheck::from_any();
        c.check(40).unwrap();
        assert_eq!(c.missed_before_attach, 40);
        assert_eq!(c.check_lenient(45).unwrap(), 4);
        assert_eq!(c.check_lenient(46).unwrap(), 0);
        assert_eq!(c.received, 3);
    }

    /// Two inputs (IMU on port 0, truth on port 1); records the order it is handed them, and
    /// emits a nav sample per input on port 0 and the input's port number on port 1... as a
    /// truth sample with that seq, so both output ports are used.
    struct Merger {
        seen: Vec<(usize, i64)>,
        /// Horizon promise of port 1: its samples come every `period` ns from `first`.
        schedule: Option<(i64, i64)>,
    }

    impl Stage for Merger {
        type In = Either<ImuSample, TruthSample>;
        type Out = Either<NavSample, TruthSample>;
        fn step(&mut self, input: &Self::In, emit: &mut dyn FnMut(Self::Out)) -> Result<(), StageError> {
            let h = *Ports::port_header(input);
            self.seen.push((input.port(), h.sim_time_ns));
            match input {
                Either::First(_) => emit(Either::First(NavSample { header: h, ..Default::default() })),
                Either::Second(_) => emit(Either::Second(TruthSample { header: h, ..Default::default() })),
            }
            Ok(())
        }
        fn horizon_ns(&self, port: usize, last: Option<&SampleHeader>) -> i64 {
            match (port, self.schedule) {
                (1, Some((first, period))) => last.map_or(first, |h| h.sim_time_ns + period),
                _ => last.map_or(i64::MIN, |h| h.sim_time_ns),
            }
        }
    }

    fn at(seq: u64, t: i64) -> SampleHeader {
        SampleHeader::new(seq, t)
    }

    fn a(seq: u64, t: i64) -> Either<ImuSample, TruthSample> {
        Either::First(ImuSample { header: at(seq, t), ..Default::default() })
    }

    fn b(seq: u64, t: i64) -> Either<ImuSample, TruthSample> {
        Either::Second(TruthSample { header: at(seq, t), ..Default::default() })
    }

    fn eos(port: usize, seq: u64, t: i64) -> Either<ImuSample, TruthSample> {
        <Either<ImuSample, TruthSample> as Ports>::marker(port, seq, t)
    }

    /// What the stage saw (port, time) and what it emitted.
    type Merged = (Vec<(usize, i64)>, Vec<Either<NavSample, TruthSample>>);

    /// Feeds `inputs` in the given arrival order; returns the order the stage saw and the outputs.
    fn merge(inputs: &[Either<ImuSample, TruthSample>], schedule: Option<(i64, i64)>) -> Merged {
        let mut d = Driver::new(Merger { seen: Vec::new(), schedule });
        let mut out = Vec::new();
        let mut ended = false;
        for i in inputs {
            ended = d.push(i, &mut |o| out.push(o)).unwrap();
        }
        assert!(ended, "every input ended");
        (d.stage.seen, out)
    }

    #[test]
    fn several_inputs_are_merged_by_time_then_port_whatever_the_arrival_order() {
        let want = vec![(0, 10), (1, 10), (0, 20), (0, 30), (1, 30), (0, 40)];
        let orders: [Vec<Either<ImuSample, TruthSample>>; 3] = [
            // Every IMU sample first, then the other input.
            vec![a(0, 10), a(1, 20), a(2, 30), a(3, 40), eos(0, 4, 40), b(0, 10), b(1, 30), eos(1, 2, 30)],
            // The other input first.
            vec![b(0, 10), b(1, 30), eos(1, 2, 30), a(0, 10), a(1, 20), a(2, 30), a(3, 40), eos(0, 4, 40)],
            // Interleaved.
            vec![a(0, 10), b(0, 10), a(1, 20), a(2, 30), b(1, 30), eos(1, 2, 30), a(3, 40), eos(0, 4, 40)],
        ];
        for order in &orders {
            let (seen, out) = merge(order, None);
            assert_eq!(seen, want, "arrival order {order:?}");
            // Outputs are numbered per port and each port ends with its own marker.
            let first: Vec<u64> =
                out.iter().filter(|o| o.port() == 0).map(|o| Ports::port_header(o).seq).collect();
            let second: Vec<u64> =
                out.iter().filter(|o| o.port() == 1).map(|o| Ports::port_header(o).seq).collect();
            assert_eq!(first, [0, 1, 2, 3, 4]);
            assert_eq!(second, [0, 1, 2]);
            let ends: Vec<_> = out.iter().filter(|o| Ports::port_header(*o).is_end_of_stream()).collect();
            assert_eq!(ends.len(), 2);
            assert!(out.iter().rev().take(2).all(|o| Ports::port_header(o).is_end_of_stream()));
            assert_eq!(Ports::port_header(ends[0]).sim_time_ns, 40);
        }
    }

    #[test]
    fn an_input_waits_for_the_others_unless_they_promise_a_later_sample() {
        // Without a promise, IMU samples wait until the other input shows a later sample.
        let mut d = Driver::new(Merger { seen: Vec::new(), schedule: None });
        for k in 0..3 {
            d.push(&a(k, 10 * (k as i64 + 1)), &mut |_| {}).unwrap();
        }
        assert!(d.stage.seen.is_empty());
        d.push(&b(0, 25), &mut |_| {}).unwrap();
        assert_eq!(d.stage.seen, [(0, 10), (0, 20), (1, 25)]);
        // With a schedule (first at 25, every 100 ns), IMU samples before the next one flow.
        let mut d = Driver::new(Merger { seen: Vec::new(), schedule: Some((25, 100)) });
        for k in 0..3 {
            d.push(&a(k, 10 * (k as i64 + 1)), &mut |_| {}).unwrap();
        }
        assert_eq!(d.stage.seen, [(0, 10), (0, 20)]);
        d.push(&b(0, 25), &mut |_| {}).unwrap();
        for k in 3..13 {
            d.push(&a(k, 10 * (k as i64 + 1)), &mut |_| {}).unwrap();
        }
        // Up to the promised next time 125 (the IMU sample at 130 waits).
        assert_eq!(d.stage.seen.last(), Some(&(0, 120)));
        let (seen, _) =
            merge(&[a(0, 10), a(1, 20), b(0, 25), a(2, 30), eos(0, 3, 30), eos(1, 1, 25)], Some((25, 100)));
        assert_eq!(seen, [(0, 10), (0, 20), (1, 25), (0, 30)]);
    }

    #[test]
    fn a_sequence_error_names_its_input_port() {
        let mut d = Driver::new(Merger { seen: Vec::new(), schedule: None });
        d.push(&b(0, 10), &mut |_| {}).unwrap();
        let e = d.push(&b(2, 20), &mut |_| {}).unwrap_err();
        assert_eq!(e.port(), Some(1));
        assert!(std::error::Error::source(&e).is_some());
    }

    /// Three steps of two outputs each (the second port also at start), as truth does.
    struct Counter(i64);

    impl Source for Counter {
        type Out = Either<ImuSample, TruthSample>;
        fn start(&mut self, emit: &mut dyn FnMut(Self::Out)) -> Result<(), StageError> {
            emit(Either::Second(TruthSample::default()));
            Ok(())
        }
        fn step(&mut self, emit: &mut dyn FnMut(Self::Out)) -> Result<bool, StageError> {
            if self.0 == 3 {
                return Ok(false);
            }
            self.0 += 1;
            let h = SampleHeader::new(99, self.0 * 10);
            emit(Either::First(ImuSample { header: h, ..Default::default() }));
            emit(Either::Second(TruthSample { header: h, ..Default::default() }));
            Ok(true)
        }
    }

    #[test]
    fn a_source_driver_numbers_each_output_and_ends_them_at_the_last_time() {
        let mut d = SourceDriver::new(Counter(0));
        let mut out = Vec::new();
        while d.step(&mut |o| out.push(o)).unwrap() {}
        let seqs = |p: usize| -> Vec<(u64, i64, bool)> {
            out.iter()
                .filter(|o| o.port() == p)
                .map(|o| {
                    let h = Ports::port_header(o);
                    (h.seq, h.sim_time_ns, h.is_end_of_stream())
                })
                .collect()
        };
        assert_eq!(seqs(0), [(0, 10, false), (1, 20, false), (2, 30, false), (3, 30, true)]);
        assert_eq!(seqs(1), [(0, 0, false), (1, 10, false), (2, 20, false), (3, 30, false), (4, 30, true)]);
        assert_eq!((d.emitted(0), d.emitted(1)), (3, 4));
        assert!(!d.step(&mut |_| panic!("nothing after the end")).unwrap());
    }

    #[test]
    fn ports_convert_between_typed_and_any_samples() {
        let s = b(5, 50);
        assert_eq!(Either::<ImuSample, TruthSample>::from_any_on(1, &s.to_any()), Some(s));
        assert_eq!(Either::<ImuSample, TruthSample>::from_any_on(0, &s.to_any()), None);
        let t = TruthSample { header: at(5, 50), ..Default::default() };
        assert_eq!(Either::<ImuSample, TruthSample>::from_sample(1, &t), Some(s));
        assert_eq!(s.as_sample::<TruthSample>(), Some(&t));
        assert_eq!(s.as_sample::<ImuSample>(), None);
        assert_eq!(<Either<ImuSample, TruthSample> as Ports>::KINDS, [PayloadKind::Imu, PayloadKind::Truth]);
    }
}
