//! The incremental form of the `symmetric` multilevel transform that the block stream runs:
//! every coefficient of every level, and every sample of every reconstruction, is computed once,
//! as soon as the values it depends on are in, by the same loops as the offline transform.
//!
//! Away from the record's end an offline value is a sum over values of the level below that lie
//! inside the record (reflected at its start for the first few), so computing it here, from the
//! same values with the same taps in the same order, gives the same bits: analysis output `o`
//! of level j reads `a_{j−1}[2o−F+2 ..= 2o+1]`, reflected at 0 (pywt's `symmetric`), and
//! synthesis sample `2t+p` of `R_{j−1}` reads `R_j[t .. t+F/2)` and `cD_j[t .. t+F/2)`, where
//! `R_L = cA_L` and `R_0` is the output. Values near the record's end need its reflection there,
//! which only the end of the input tells: the stream's `finish` computes those offline.

use crate::Wavelet;
use crate::dwt::{Isa, Mode, dwt_range};
use crate::polyphase;
use crate::threshold::{self, Threshold};

/// Values `[start, start + v.len())` of one sequence; the ones before `start` are forgotten.
#[derive(Debug, Clone, Default)]
struct Lane {
    v: Vec<f64>,
    start: usize,
}

/// Forgotten values are dropped from the front of a lane once there are this many (few in the
/// tests, so that short records exercise it).
const DRAIN: usize = if cfg!(test) { 4 } else { 1024 };

impl Lane {
    fn end(&self) -> usize {
        self.start + self.v.len()
    }

    /// The values from index `i` on.
    fn from(&self, i: usize) -> &[f64] {
        &self.v[i - self.start..]
    }

    /// Forgets the values before `i`.
    fn forget_before(&mut self, i: usize) {
        if i >= self.start + DRAIN {
            self.v.drain(..i - self.start);
            self.start = i;
        }
    }
}

/// The state of the incremental transform (see the module docs).
#[derive(Debug, Clone)]
pub(crate) struct Cascade {
    isa: Isa,
    /// `approx[j]` = `cA_{j+1}`.
    approx: Vec<Lane>,
    /// `details[j]` = `cD_{j+1}`, thresholded; empty for approximation-only.
    details: Vec<Lane>,
    /// `rec[j]` = `R_j` for `1 ≤ j < L`; `rec[0]` holds the outputs until they are handed out.
    rec: Vec<Lane>,
    /// Outputs before this index are not handed out (the stream computed them otherwise).
    skip_to: usize,
    u: Vec<f64>,
    v: Vec<f64>,
}

/// What the reconstruction uses as details.
#[derive(Debug, Clone, Copy)]
pub(crate) enum CascadeDetails<'a> {
    /// All zero (approximation-only): the details are not computed.
    Zero,
    /// Thresholded with `lambdas[j]` at level j + 1.
    Threshold(Threshold, &'a [f64]),
}

impl Cascade {
    pub(crate) fn new(level: usize) -> Self {
        Self::with_isa(level, Isa::detect())
    }

    pub(crate) fn with_isa(level: usize, isa: Isa) -> Self {
        Self {
            isa,
            approx: vec![Lane::default(); level],
            details: vec![Lane::default(); level],
            rec: vec![Lane::default(); level],
            skip_to: 0,
            u: Vec::new(),
            v: Vec::new(),
        }
    }

    /// Outputs computed so far (handed out or skipped).
    pub(crate) fn produced(&self) -> usize {
        self.rec[0].end()
    }

    /// Whether outputs were ever computed elsewhere (see [`skip_to`](Self::skip_to)).
    #[cfg(test)]
    pub(crate) fn skipped(&self) -> bool {
        self.skip_to > 0
    }

    /// Outputs before `i` are computed elsewhere: do not hand them out.
    pub(crate) fn skip_to(&mut self, i: usize) {
        self.skip_to = self.skip_to.max(i);
    }

    /// The first input [`advance`](Self::advance) still reads.
    pub(crate) fn input_needed_from(&self, w: &Wavelet) -> usize {
        next_window(self.approx[0].end(), w.filter_len())
    }

    /// Takes the inputs `x` (the record from index `x_start` on, up to its latest sample): computes
    /// every value they allow and appends the new outputs to `out`.
    pub(crate) fn advance(
        &mut self,
        w: &Wavelet,
        x: &[f64],
        x_start: usize,
        details: CascadeDetails<'_>,
        out: &mut Vec<f64>,
    ) {
        #[cfg(target_arch = "x86_64")]
        if self.isa.avx2() {
            // SAFETY: the AVX2 build is selected only where the CPU has AVX2 (`Isa::detect`).
            return unsafe { self.advance_avx2(w, x, x_start, details, out) };
        }
        self.advance_impl(w, x, x_start, details, out);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn advance_avx2(
        &mut self,
        w: &Wavelet,
        x: &[f64],
        x_start: usize,
        details: CascadeDetails<'_>,
        out: &mut Vec<f64>,
    ) {
        self.advance_impl(w, x, x_start, details, out);
    }

    #[inline(always)]
    fn advance_impl(
        &mut self,
        w: &Wavelet,
        x: &[f64],
        x_start: usize,
        details: CascadeDetails<'_>,
        out: &mut Vec<f64>,
    ) {
        let level = self.approx.len();
        let f = w.filter_len();
        let q = f / 2;
        let with_details = matches!(details, CascadeDetails::Threshold(..));
        let Self { approx, details: d, rec, u, v, .. } = self;

        // Analysis, finest level first.
        for j in 0..level {
            let (below, here) = approx.split_at_mut(j);
            let (src, src_start): (&[f64], usize) = match below.last() {
                None => (x, x_start),
                Some(a) => (&a.v, a.start),
            };
            let known = src_start + src.len();
            let next = here[0].end();
            // Output o needs max(2o + 2, F − 2 − 2o) values of the level below (see the module docs).
            let until = known / 2;
            if until <= next || f - 2 > known + 2 * next {
                continue;
            }
            let cd = with_details.then_some(&mut d[j]);
            let d_len = cd.as_ref().map_or(0, |l| l.v.len());
            dwt_range(
                src,
                src_start,
                next..until,
                w,
                Mode::Symmetric,
                u,
                v,
                &mut here[0].v,
                cd.map(|l| &mut l.v),
            );
            if let CascadeDetails::Threshold(kind, lambdas) = details {
                let l = lambdas[j];
                let new = &mut d[j].v[d_len..];
                match kind {
                    Threshold::Approx => {}
                    Threshold::Soft => new.iter_mut().for_each(|x| *x = threshold::soft(*x, l)),
                    Threshold::Hard => new.iter_mut().for_each(|x| *x = threshold::hard(*x, l)),
                }
            }
        }

        // Synthesis, coarsest level first: R_{j} from R_{j+1} (R_L = cA_L) and cD_{j+1}.
        let t = w.taps();
        let lo = (t.sym_lo[0].as_slice(), t.sym_lo[1].as_slice());
        let hi = (t.sym_hi[0].as_slice(), t.sym_hi[1].as_slice());
        for j in (0..level).rev() {
            let (dst, above) = rec.split_at_mut(j + 1);
            let dst = &mut dst[j];
            let src = if j + 1 == level { &approx[j] } else { &above[0] };
            let done = dst.end() / 2;
            let known = if with_details { src.end().min(d[j].end()) } else { src.end() };
            if known < q || known + 1 - q <= done {
                continue;
            }
            let pairs = known + 1 - q - done;
            let c = src.from(done);
            match details {
                CascadeDetails::Zero => polyphase::synthesis1(pairs, (c, c), lo, &mut dst.v),
                CascadeDetails::Threshold(..) => {
                    let cd = d[j].from(done);
                    polyphase::synthesis2(pairs, (c, c), (cd, cd), lo, hi, &mut dst.v);
                }
            }
        }

        // Hand out the outputs, then forget what no later value reads.
        let r0 = &mut rec[0];
        let skip = self.skip_to.clamp(r0.start, r0.end());
        out.extend_from_slice(r0.from(skip));
        let end = r0.end();
        r0.v.clear();
        r0.start = end;
        for j in 0..level {
            let reader = if j + 1 < level { next_window(approx[j + 1].end(), f) } else { rec[j].end() / 2 };
            approx[j].forget_before(reader);
            if with_details {
                d[j].forget_before(rec[j].end() / 2);
            }
            if j > 0 {
                let reader = rec[j - 1].end() / 2;
                rec[j].forget_before(reader);
            }
        }
    }
}

/// The first value of the level below that analysis output `next` reads: all from 0 while the
/// outputs still reflect at the start.
fn next_window(next: usize, f: usize) -> usize {
    (2 * next + 2).saturating_sub(f)
}
