//! The live forms of the denoisers: one [`ChannelStream`] per sensor column, and the
//! [`DenoiseStage`] that runs six of them on [`ImuSample`]s.
//!
//! # Block wavelet stream
//!
//! The multilevel DWT is linear and shift-invariant for shifts by `2^L` (decimation fixes the
//! phase), and output `m` of the offline transform depends only on inputs
//! `m − look_back ..= m + look_ahead` (the "footprint", computed exactly from the filter length,
//! level and mode by [`footprint`]). So a segment `[s, e)` of the record with `s` a multiple of
//! `2^L` transforms to exactly the offline output wherever the footprint lies inside it — the
//! same sums in the same order, hence bit for bit (tested).
//!
//! The stream cuts the record into hops of `block` outputs. Hop `k` (outputs `[kB, (k+1)B)`)
//! is computed from the segment `[align(kB − look_back), (k+1)B + look_ahead)` as soon as its
//! last input has arrived, and each output is released exactly `delay = block + look_ahead − 1`
//! inputs after its own input, so the latency is constant: [`BlockWavelet::delay_samples`].
//! At the start the first segment begins at 0 like the record, and at the end
//! [`finish`](BlockWavelet::finish) transforms a tail segment that ends with the record, so in
//! `symmetric` mode the stream equals the offline transform everywhere; in `periodization` mode
//! the offline result wraps the record's ends onto each other, which no stream can know, and the
//! two agree away from the ends.
//!
//! In `symmetric` mode the hops are computed incrementally (module `cascade`): every
//! coefficient and every reconstructed sample is computed once, when its inputs are in, instead
//! of once per overlapping segment. These are the values the segments give (the same sums of
//! the same values in the same order), so the outputs are the same to the bit, at about a third
//! of the work for blocks of 64. `periodization` keeps the segments: near the record's start
//! its values are those of the first segment's own periodic extension.
//!
//! Soft and hard thresholds need σ, which offline comes from the whole record. The stream
//! estimates the universal thresholds once, on its first segment (`n` = that segment's length),
//! and keeps them: its output equals
//! [`WaveletDenoiser::denoise_with_thresholds`] with [`BlockWavelet::thresholds`].

use std::collections::VecDeque;

use strapsim_protocol::{ImuSample, Stage, StageError};

use crate::butterworth::CausalLowpass;
use crate::cascade::{Cascade, CascadeDetails};
use crate::dwt::Workspace;
use crate::moving_average::MovingAverageStream;
use crate::{DenoiseConfig, DenoiseError, Method, Mode, Threshold, WaveletDenoiser};

/// `(look_back, look_ahead)`: output `m` of a level-`level` decomposition and reconstruction with
/// a filter of length `filter_len` depends on inputs `m − look_back ..= m + look_ahead` (maximum
/// over the `2^level` phases; away from the record's ends).
pub fn footprint(filter_len: usize, level: usize, mode: Mode) -> (usize, usize) {
    let f = filter_len as i64;
    // Analysis: coefficient o depends on samples 2o + a0 ..= 2o + a1 of the level below.
    let (a0, a1) = match mode {
        Mode::Symmetric => (2 - f, 1),
        Mode::Periodization => (1 - f / 2, f / 2),
    };
    let (mut back, mut ahead) = (0i64, 0i64);
    for m in 0..1i64 << level {
        let (mut lo, mut hi) = (m, m);
        let (mut lo_all, mut hi_all) = (m, m);
        for j in 1..=level {
            // Synthesis is the transpose: sample m below needs coefficients whose window holds m.
            lo = (lo - a1).div_euclid(2) + i64::from((lo - a1).rem_euclid(2) != 0);
            hi = (hi - a0).div_euclid(2);
            let (mut l0, mut h0) = (lo, hi);
            for _ in 0..j {
                l0 = 2 * l0 + a0;
                h0 = 2 * h0 + a1;
            }
            lo_all = lo_all.min(l0);
            hi_all = hi_all.max(h0);
        }
        back = back.max(m - lo_all);
        ahead = ahead.max(hi_all - m);
    }
    (back as usize, ahead as usize)
}

/// The wavelet denoiser as a block stream (see the module docs).
#[derive(Debug, Clone)]
pub struct BlockWavelet {
    den: WaveletDenoiser,
    level: usize,
    block: usize,
    look_back: usize,
    look_ahead: usize,
    /// Inputs from absolute index `buf_start` on.
    buf: Vec<f64>,
    buf_start: usize,
    /// Outputs `[0, computed)` are due by now: the hops done.
    computed: usize,
    /// Outputs `[0, produced)` have been computed (`produced ≥ computed`).
    produced: usize,
    /// Computed outputs from index `ready_start` on (those not yet returned, and the last one
    /// returned).
    ready: Vec<f64>,
    ready_start: usize,
    /// The next hop is due when `buf` holds this many inputs.
    hop_len: usize,
    lambdas: Option<Vec<f64>>,
    ws: Workspace,
    out: Vec<f64>,
    /// `symmetric` mode: the incremental transform, which computes each value once instead of
    /// transforming overlapping segments (the same outputs, see module `cascade`).
    cascade: Option<Box<Cascade>>,
}

impl BlockWavelet {
    /// A stream of `den` (its level must be given: the maximum level depends on a length the
    /// stream does not know) producing `block ≥ 1` outputs per transform.
    pub fn new(den: &WaveletDenoiser, block: usize) -> Result<Self, DenoiseError> {
        let level = den.level.ok_or(DenoiseError::StreamNeedsLevel)?;
        if level == 0 {
            return Err(DenoiseError::LevelZero);
        }
        if block == 0 {
            return Err(DenoiseError::BadBlock);
        }
        if level > MAX_STREAM_LEVEL {
            return Err(DenoiseError::StreamLevelTooDeep { level, max: MAX_STREAM_LEVEL });
        }
        let (look_back, look_ahead) = footprint(den.wavelet.filter_len(), level, den.mode);
        Ok(Self {
            den: den.clone(),
            level,
            block,
            look_back,
            look_ahead,
            buf: Vec::new(),
            buf_start: 0,
            computed: 0,
            produced: 0,
            ready: Vec::new(),
            ready_start: 0,
            hop_len: block + look_ahead,
            lambdas: None,
            ws: Workspace::default(),
            out: Vec::new(),
            cascade: (den.mode == Mode::Symmetric).then(|| Box::new(Cascade::new(level))),
        })
    }

    /// Constant latency: output `m` is returned by the push of input `m + delay_samples()`.
    #[inline]
    pub fn delay_samples(&self) -> usize {
        self.block + self.look_ahead - 1
    }

    /// `(look_back, look_ahead)` of the transform, see [`footprint`].
    pub fn footprint(&self) -> (usize, usize) {
        (self.look_back, self.look_ahead)
    }

    /// Inputs per transform in steady state (the segment length, ≤ this).
    pub fn segment_len(&self) -> usize {
        self.look_back + self.align() - 1 + self.block + self.look_ahead
    }

    /// The thresholds in use (finest level first) once the first segment has set them; `None`
    /// before, and for approximation-only.
    pub fn thresholds(&self) -> Option<&[f64]> {
        self.lambdas.as_deref()
    }

    fn align(&self) -> usize {
        1 << self.level
    }

    fn align_down(&self, i: usize) -> usize {
        i / self.align() * self.align()
    }

    /// Transforms the segment `[s, end)` and queues outputs `[self.produced, to)`.
    fn compute(&mut self, s: usize, end: usize, to: usize) {
        debug_assert_eq!(self.ready_start + self.ready.len(), self.produced);
        let seg = &self.buf[s - self.buf_start..end - self.buf_start];
        self.den.run(&mut self.ws, seg, self.level, &mut self.lambdas, &mut self.out);
        self.ready.extend(&self.out[self.produced - s..to - s]);
        self.produced = to;
    }

    /// The hop due now: outputs `[self.computed, self.computed + block)`.
    fn hop(&mut self) {
        let to = self.computed + self.block;
        let s = self.align_down(self.computed.saturating_sub(self.look_back));
        let Some(cascade) = self.cascade.as_deref_mut() else {
            self.compute(s, self.received(), to);
            self.computed = to;
            return;
        };
        let details = match self.den.threshold {
            Threshold::Approx => CascadeDetails::Zero,
            kind => {
                if self.lambdas.is_none() {
                    // Estimated on the first segment, exactly as the segment form does.
                    let seg = &self.buf[s - self.buf_start..];
                    self.lambdas = Some(self.den.universal_thresholds_at(&mut self.ws, seg, self.level));
                }
                CascadeDetails::Threshold(kind, self.lambdas.as_deref().expect("set above"))
            }
        };
        cascade.advance(&self.den.wavelet, &self.buf, self.buf_start, details, &mut self.ready);
        self.produced = self.produced.max(cascade.produced());
        if self.produced < to {
            // Outputs the incremental form cannot reach yet (not seen with any of db1 … db20 at
            // levels 1 to 7, blocks 1 to 128): the segment form computes them.
            cascade.skip_to(to);
            self.compute(s, self.received(), to);
        }
        self.computed = to;
    }

    /// Inputs so far.
    fn received(&self) -> usize {
        self.buf_start + self.buf.len()
    }

    /// Feeds one input; returns the output `delay_samples()` inputs back, once there is one.
    #[inline]
    pub fn push(&mut self, x: f64) -> Option<f64> {
        self.buf.push(x);
        if self.buf.len() == self.hop_len {
            self.hop_and_forget();
        }
        // Output m leaves with input m + delay, the (m + block + look_ahead)-th.
        let m = (self.buf_start + self.buf.len()).checked_sub(self.block + self.look_ahead)?;
        self.ready.get(m - self.ready_start).copied()
    }

    /// [`hop`](Self::hop), then drops the outputs returned and the inputs no later hop and no
    /// tail segment reads.
    #[inline(never)]
    fn hop_and_forget(&mut self) {
        let returned = self.received() - (self.block + self.look_ahead);
        self.ready.drain(..returned - self.ready_start);
        self.ready_start = returned;
        self.hop();
        // Keep what the next segment, or the tail segment of finish(), can start from.
        let mut keep = self.align_down(self.computed.saturating_sub(self.look_back + self.look_ahead + 1));
        if let Some(c) = &self.cascade {
            keep = keep.min(c.input_needed_from(&self.den.wavelet));
        }
        if keep > self.buf_start + self.block.max(DRAIN_INPUTS) {
            self.buf.drain(..keep - self.buf_start);
            self.buf_start = keep;
        }
        self.hop_len = self.computed + self.block + self.look_ahead - self.buf_start;
    }

    /// The input has ended: every output not yet returned.
    pub fn finish(&mut self) -> Vec<f64> {
        let n = self.received();
        if self.produced < n {
            // A tail segment ending with the record: its last coefficients see the record's end.
            let from = self.produced.min(n.saturating_sub(self.look_ahead + 1));
            let s = self.align_down(from.saturating_sub(self.look_back)).max(self.buf_start);
            self.compute(s, n, n);
        }
        let next = (n + 1).saturating_sub(self.block + self.look_ahead);
        self.ready.split_off(next - self.ready_start)
    }
}

/// Inputs no longer needed are dropped from the stream's buffer once there are this many (few
/// in the tests, so that short records exercise it).
const DRAIN_INPUTS: usize = if cfg!(test) { 4 } else { 256 };

/// Deepest level the block stream accepts (2^L alignment and footprints stay sane).
pub const MAX_STREAM_LEVEL: usize = 16;

/// One column's live denoiser: one output per input after a constant delay, the rest at the end.
#[derive(Debug, Clone)]
pub struct ChannelStream {
    kind: StreamKind,
}

#[derive(Debug, Clone)]
enum StreamKind {
    Identity,
    Wavelet(Box<BlockWavelet>),
    Lowpass(CausalLowpass),
    MovingAverage(MovingAverageStream),
}

impl ChannelStream {
    pub fn new(config: &DenoiseConfig) -> Result<Self, DenoiseError> {
        let kind = match &config.method {
            Method::None => StreamKind::Identity,
            Method::Wavelet(w) => StreamKind::Wavelet(Box::new(BlockWavelet::new(w, config.block)?)),
            Method::Lowpass(b) => StreamKind::Lowpass(b.causal()),
            Method::MovingAverage(m) => StreamKind::MovingAverage(m.stream()),
        };
        Ok(Self { kind })
    }

    /// Feeds one input; returns the output of the input `delay_samples()` before, if any.
    #[inline]
    pub fn push(&mut self, x: f64) -> Option<f64> {
        match &mut self.kind {
            StreamKind::Identity => Some(x),
            StreamKind::Wavelet(w) => w.push(x),
            StreamKind::Lowpass(l) => Some(l.step(x)),
            StreamKind::MovingAverage(m) => m.push(x),
        }
    }

    /// The outputs still owed at the end of the input.
    pub fn finish(&mut self) -> Vec<f64> {
        match &mut self.kind {
            StreamKind::Identity | StreamKind::Lowpass(_) => Vec::new(),
            StreamKind::Wavelet(w) => w.finish(),
            StreamKind::MovingAverage(m) => m.finish(),
        }
    }

    pub fn delay_samples(&self) -> usize {
        match &self.kind {
            StreamKind::Identity | StreamKind::Lowpass(_) => 0,
            StreamKind::Wavelet(w) => w.delay_samples(),
            StreamKind::MovingAverage(m) => m.half(),
        }
    }
}

/// The `denoise` stage of the live chain (`imu/raw` → `imu/clean`): the six sensor columns
/// denoised independently by [`ChannelStream`]s; `temperature_c` and the header of the input
/// sample an output describes are passed through. Outputs leave exactly
/// [`delay_samples`](Stage::delay_samples) inputs after the sample they describe;
/// [`finish`](Stage::finish) flushes the tail.
#[derive(Debug, Clone)]
pub struct DenoiseStage {
    channels: Vec<ChannelStream>,
    pending: VecDeque<ImuSample>,
    delay: usize,
    sample_rate_hz: f64,
    description: String,
}

impl DenoiseStage {
    pub fn new(config: &DenoiseConfig) -> Result<Self, DenoiseError> {
        let channels = (0..6).map(|_| ChannelStream::new(config)).collect::<Result<Vec<_>, _>>()?;
        let delay = channels[0].delay_samples();
        let description = config.describe();
        Ok(Self {
            channels,
            pending: VecDeque::new(),
            delay,
            sample_rate_hz: config.sample_rate_hz,
            description,
        })
    }

    /// The added latency in samples (also [`Stage::delay_samples`]).
    pub fn latency_samples(&self) -> usize {
        self.delay
    }

    /// The added latency in seconds at the configured sample rate.
    pub fn latency_s(&self) -> f64 {
        self.delay as f64 / self.sample_rate_hz
    }

    /// One line for the log at start: method, parameters and latency.
    pub fn describe(&self) -> String {
        format!("{}; latency {} samples ({} s)", self.description, self.delay, self.latency_s())
    }

    fn emit_with(&mut self, values: [f64; 6], emit: &mut dyn FnMut(ImuSample)) {
        let mut s = self.pending.pop_front().expect("an output always has its input pending");
        s.gyro_rad_s.copy_from_slice(&values[..3]);
        s.accel_m_s2.copy_from_slice(&values[3..]);
        emit(s);
    }
}

impl Stage for DenoiseStage {
    type In = ImuSample;
    type Out = ImuSample;

    fn step(&mut self, input: &ImuSample, emit: &mut dyn FnMut(ImuSample)) -> Result<(), StageError> {
        self.pending.push_back(*input);
        let x = input.gyro_rad_s.iter().chain(&input.accel_m_s2);
        let mut values = [0.0; 6];
        let mut got = 0;
        for ((c, &v), out) in self.channels.iter_mut().zip(x).zip(values.iter_mut()) {
            if let Some(y) = c.push(v) {
                *out = y;
                got += 1;
            }
        }
        debug_assert!(got == 0 || got == 6, "channels run in lockstep");
        if got == 6 {
            self.emit_with(values, emit);
        }
        Ok(())
    }

    fn finish(&mut self, emit: &mut dyn FnMut(ImuSample)) -> Result<(), StageError> {
        let tails: Vec<Vec<f64>> = self.channels.iter_mut().map(ChannelStream::finish).collect();
        let count = tails.iter().map(Vec::len).min().unwrap_or(0);
        let rows: Vec<[f64; 6]> = (0..count).map(|k| std::array::from_fn(|c| tails[c][k])).collect();
        for values in rows {
            self.emit_with(values, emit);
        }
        Ok(())
    }

    fn delay_samples(&self) -> u32 {
        u32::try_from(self.delay).unwrap_or(u32::MAX)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dwt::Isa;
    use crate::{Sigma, Wavelet};

    fn signal(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..n)
            .map(|k| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (k as f64 * 0.031).sin() + ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
            })
            .collect()
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// Pushes `x` one sample at a time; returns what `push` returned (with the input count at
    /// which it came) and what `finish` returned.
    fn run(s: &mut BlockWavelet, x: &[f64]) -> (Vec<(usize, u64)>, Vec<u64>) {
        let pushed = x.iter().enumerate().filter_map(|(k, &v)| s.push(v).map(|y| (k, y.to_bits()))).collect();
        (pushed, bits(&s.finish()))
    }

    #[test]
    fn the_incremental_symmetric_stream_equals_the_segment_stream_and_the_offline_transform_to_the_bit() {
        let mut checked = 0;
        for order in [1usize, 2, 4, 8, 20] {
            for level in [1usize, 2, 3, 5] {
                for (kind, sigma) in [
                    (Threshold::Approx, Sigma::Finest),
                    (Threshold::Soft, Sigma::Finest),
                    (Threshold::Hard, Sigma::PerLevel),
                ] {
                    let den = WaveletDenoiser {
                        wavelet: Wavelet::daubechies(order).unwrap(),
                        level: Some(level),
                        mode: Mode::Symmetric,
                        threshold: kind,
                        sigma,
                    };
                    for block in [1usize, 7, 64] {
                        let probe = BlockWavelet::new(&den, block).unwrap();
                        let first = block + probe.footprint().1;
                        let seg = probe.segment_len();
                        let min_len = (2 * order - 1) << level;
                        // Block 1 transforms a whole segment per input in the segment form.
                        let long = if block == 1 { first + 40 } else { 3 * seg + 17 };
                        let lengths = [1, min_len, first - 1, first, first + 1, long];
                        for n in lengths {
                            let x = signal(n, (order * 1000 + level * 100 + block + n) as u64);
                            let mut segments = BlockWavelet::new(&den, block).unwrap();
                            segments.cascade = None;
                            let want = run(&mut segments, &x);
                            for isa in [Isa::portable(), Isa::detect()] {
                                let mut s = BlockWavelet::new(&den, block).unwrap();
                                s.cascade = Some(Box::new(Cascade::with_isa(level, isa)));
                                let got = run(&mut s, &x);
                                let what = format!("db{order} L{level} {kind:?} block {block} n={n} {isa:?}");
                                assert_eq!(got, want, "{what}");
                                assert!(
                                    !s.cascade.as_ref().unwrap().skipped(),
                                    "{what}: fell back to segments"
                                );
                                assert_eq!(s.thresholds(), segments.thresholds(), "{what}");
                            }
                            if kind == Threshold::Approx && n >= min_len {
                                let offline = den.denoise(&x).unwrap();
                                let mut streamed: Vec<u64> = want.0.iter().map(|p| p.1).collect();
                                streamed.extend(&want.1);
                                assert_eq!(
                                    streamed,
                                    bits(&offline),
                                    "db{order} L{level} block {block} n={n}"
                                );
                            }
                            checked += 1;
                        }
                    }
                }
            }
        }
        assert!(checked > 1000, "{checked}");
    }
}
