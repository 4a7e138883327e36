//! The interface of a processing stage (`imu`, `denoise`, `ins`, or a user's own): a pure state
//! machine from input samples to output samples. The same implementation runs offline (a loop
//! over a CSV) and live (strapsim-bus's process loop), which is what makes the two bit-identical.
//!
//! Division of work with the runner that drives a stage:
//! - the stage sets each output's payload, `sim_time_ns` and `origin_mono_ns` (copied from the
//!   input sample the output describes: for a 1:1 stage simply the input's header);
//! - the runner sets `seq` (per output topic, from 0), `publish_mono_ns`, the end-of-stream flag
//!   (data flags such as SATURATED are the stage's), and adds the stage's
//!   [`Stage::delay_samples`] to `delay_samples`; it also checks the input sequence.

use crate::Sample;

/// Error type of stages: any error with a message a user can act on.
pub type StageError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// A processing stage: zero or more outputs per input.
pub trait Stage {
    type In: Sample;
    type Out: Sample;

    /// Outputs to publish before the first input (e.g. the INS's initial state).
    fn start(&mut self, _emit: &mut dyn FnMut(Self::Out)) -> Result<(), StageError> {
        Ok(())
    }

    /// Processes one input sample (never an end-of-stream marker).
    fn step(&mut self, input: &Self::In, emit: &mut dyn FnMut(Self::Out)) -> Result<(), StageError>;

    /// The input has ended: emit whatever is still buffered.
    fn finish(&mut self, _emit: &mut dyn FnMut(Self::Out)) -> Result<(), StageError> {
        Ok(())
    }

    /// Algorithmic delay this stage adds, in input sample periods: an output describing time t
    /// leaves the stage when the input of time t + delay·Δt has arrived.
    fn delay_samples(&self) -> u32 {
        0
    }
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

/// Drives a [`Stage`]: checks the input sequence, forwards end of stream, and numbers the
/// outputs. Transport-agnostic: the live runner hands `emit` a publisher, the offline twin the
/// next stage; both number and stamp the samples identically.
#[derive(Debug)]
pub struct Driver<S: Stage> {
    pub stage: S,
    input: SeqCheck,
    out_seq: u64,
    started: bool,
    ended: bool,
}

/// What went wrong driving a stage.
#[derive(Debug)]
pub enum DriveError {
    Sequence(SeqError),
    Stage(StageError),
    /// Input after the end-of-stream marker.
    AfterEnd {
        seq: u64,
    },
}

impl core::fmt::Display for DriveError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DriveError::Sequence(e) => e.fmt(f),
            DriveError::Stage(e) => e.fmt(f),
            DriveError::AfterEnd { seq } => write!(f, "sample {seq} arrived after the end of the stream"),
        }
    }
}

impl std::error::Error for DriveError {}

impl<S: Stage> Driver<S> {
    pub fn new(stage: S) -> Self {
        Self { stage, input: SeqCheck::from_start(), out_seq: 0, started: false, ended: false }
    }

    /// Number of input samples consumed (not counting end of stream).
    pub fn consumed(&self) -> u64 {
        self.input.received.saturating_sub(u64::from(self.ended))
    }

    /// Number of outputs emitted so far (not counting end of stream).
    pub fn emitted(&self) -> u64 {
        self.out_seq
    }

    pub fn has_ended(&self) -> bool {
        self.ended
    }

    /// Sets the runner's header fields of an output: sequence number, delay, and clears the
    /// end-of-stream flag (data flags the stage set, such as SATURATED, stay).
    fn number(out_seq: &mut u64, out: &mut S::Out, upstream_delay: u32, delay: u32) {
        let h = out.header_mut();
        h.seq = *out_seq;
        h.flags &= !crate::flags::END_OF_STREAM;
        h.delay_samples = upstream_delay.saturating_add(delay);
        *out_seq += 1;
    }

    /// Emits the stage's start outputs (once).
    pub fn start(&mut self, emit: &mut dyn FnMut(S::Out)) -> Result<(), DriveError> {
        if self.started {
            return Ok(());
        }
        self.started = true;
        let out_seq = &mut self.out_seq;
        self.stage
            .start(&mut |mut o| {
                Self::number(out_seq, &mut o, 0, 0);
                emit(o)
            })
            .map_err(DriveError::Stage)
    }

    /// Processes one input (data or end of stream). On end of stream the stage is finished and
    /// the end-of-stream marker is emitted last; returns whether the stream has ended.
    pub fn push(&mut self, input: &S::In, emit: &mut dyn FnMut(S::Out)) -> Result<bool, DriveError> {
        let h = *input.header();
        if self.ended {
            return Err(DriveError::AfterEnd { seq: h.seq });
        }
        self.input.check(h.seq).map_err(DriveError::Sequence)?;
        self.start(emit)?;
        let delay = self.stage.delay_samples();
        let out_seq = &mut self.out_seq;
        // Outputs carry the delay of everything upstream of their input plus this stage's.
        let mut number = |mut o: S::Out| {
            Self::number(out_seq, &mut o, h.delay_samples, delay);
            emit(o)
        };
        if h.is_end_of_stream() {
            self.stage.finish(&mut number)
        } else {
            self.stage.step(input, &mut number)
        }
        .map_err(DriveError::Stage)?;
        if h.is_end_of_stream() {
            self.ended = true;
            // The marker takes the next number but is not counted as an output sample.
            let mut eos = S::Out::end_of_stream(self.out_seq, h.sim_time_ns);
            eos.header_mut().origin_mono_ns = h.origin_mono_ns;
            emit(eos);
        }
        Ok(self.ended)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ImuSample, NavSample, SampleHeader};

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
        assert!(matches!(d.push(&imu(4), &mut |_| {}), Err(DriveError::AfterEnd { seq: 4 })));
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

    #[test]
    fn late_consumers_count_what_they_missed() {
        let mut c = SeqCheck::from_any();
        c.check(40).unwrap();
        assert_eq!(c.missed_before_attach, 40);
        assert_eq!(c.check_lenient(45).unwrap(), 4);
        assert_eq!(c.check_lenient(46).unwrap(), 0);
        assert_eq!(c.received, 3);
    }
}
