//! The discrete wavelet transform with PyWavelets' exact semantics: single level (`dwt`, `idwt`),
//! multilevel (`wavedec`, `waverec`), coefficient lengths, maximum level, border modes.
//!
//! # Border modes (pywt `Modes`)
//!
//! - [`Mode::Symmetric`]: the signal is extended by half-sample reflection
//!   (`… x1 x0 | x0 x1 … xn−1 | xn−1 xn−2 …`, repeated with period 2n when the filter is longer
//!   than the signal). `cA[o] = Σ_j dec_lo[j]·x_ext[2o+1−j]` for `o < floor((n+F−1)/2)`.
//!   `idwt` is pywt's "valid" reconstruction: `2N−F+2` samples from `N` coefficients.
//! - [`Mode::Periodization`]: an odd-length signal is first padded with a copy of its last
//!   sample, then extended periodically; `cA[o] = Σ_j dec_lo[j]·x_p[F/2+2o−j]` for
//!   `o < ceil(n/2)`. It is an orthogonal transform, and `idwt` is its transpose: `2N` samples.
//!
//! As in pywt, `waverec` of an odd-length signal returns one sample more than the signal had
//! (both modes); before each level it drops the last approximation coefficient when there is one
//! more of them than of details (pywt's trimming rule). [`crate::WaveletDenoiser`] trims the
//! result to the input length.
//!
//! # Numerics
//!
//! Every output is the same sum of products as pywt's, evaluated in polyphase order
//! (`Σ_r even tap·even sample + odd tap·odd sample`); results agree with pywt to a few ulps (the
//! fixture tests check ≤ 1e-9, seen ≈ 1e-15). The inner loops (module `polyphase`) compute
//! several outputs at once and vectorise across them, never inside one sum, so every output has
//! the same bits in the portable build and in the AVX2 build that runs where the CPU has AVX2.
//! The same code runs offline and in the block stream, which is why the two agree bit for bit on
//! the interior.

use serde::Deserialize;

use crate::threshold::{self, Threshold};
use crate::{DenoiseError, Wavelet, polyphase};

#[cfg(test)]
mod reference;

/// Signal extension at the borders, with PyWavelets' meaning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// pywt `symmetric`: half-sample reflection; `floor((n+F−1)/2)` coefficients per level.
    Symmetric,
    /// pywt `periodization`: periodic, odd lengths padded with the last sample; `ceil(n/2)`.
    Periodization,
}

impl Mode {
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Symmetric => "symmetric",
            Mode::Periodization => "periodization",
        }
    }
}

impl core::fmt::Display for Mode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl core::str::FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "symmetric" | "sym" => Ok(Mode::Symmetric),
            "periodization" | "per" => Ok(Mode::Periodization),
            _ => Err(format!("unknown border mode `{s}`: expected symmetric or periodization")),
        }
    }
}

/// Number of coefficients (per band) of one DWT level of an `n`-sample signal (pywt `dwt_coeff_len`).
pub fn dwt_coeff_len(n: usize, filter_len: usize, mode: Mode) -> usize {
    match mode {
        Mode::Symmetric => (n + filter_len - 1) / 2,
        Mode::Periodization => n.div_ceil(2),
    }
}

/// pywt `dwt_max_level`: the deepest level at which the coarsest approximation still has at
/// least `filter_len − 1` samples' worth of signal, `floor(log2(n / (F−1)))`, 0 if `n < F−1`.
pub fn dwt_max_level(n: usize, filter_len: usize) -> usize {
    if filter_len < 2 || n < filter_len - 1 {
        return 0;
    }
    let q = n / (filter_len - 1);
    (usize::BITS - 1 - q.leading_zeros()) as usize
}

/// A multilevel decomposition: the coarsest approximation and the details, finest first.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Decomposition {
    /// `cA_L`.
    pub approx: Vec<f64>,
    /// `details[j − 1]` is `cD_j`: `details[0]` is the finest level (pywt's `coeffs[-1]`).
    pub details: Vec<Vec<f64>>,
}

impl Decomposition {
    /// Number of levels.
    pub fn level(&self) -> usize {
        self.details.len()
    }

    /// In pywt's order `[cA_L, cD_L, …, cD_1]`.
    pub fn to_pywt_order(&self) -> Vec<Vec<f64>> {
        std::iter::once(self.approx.clone()).chain(self.details.iter().rev().cloned()).collect()
    }
}

/// Which build of the transforms runs: the AVX2 one where the CPU has it, else the portable
/// one. Both give the same bits (see [`crate::polyphase`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Isa {
    #[cfg(target_arch = "x86_64")]
    avx2: bool,
}

impl Isa {
    /// The best build this CPU runs.
    pub(crate) fn detect() -> Self {
        Self {
            #[cfg(target_arch = "x86_64")]
            avx2: std::arch::is_x86_feature_detected!("avx2"),
        }
    }

    /// The build for the target's baseline, whatever the CPU has: the reference of the tests.
    #[cfg(test)]
    pub(crate) fn portable() -> Self {
        Self {
            #[cfg(target_arch = "x86_64")]
            avx2: false,
        }
    }

    /// Whether this is the AVX2 build.
    #[cfg(target_arch = "x86_64")]
    pub(crate) fn avx2(self) -> bool {
        self.avx2
    }

    /// Whether this is the AVX2 build.
    #[cfg(test)]
    pub(crate) fn is_avx2(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        return self.avx2;
        #[cfg(not(target_arch = "x86_64"))]
        false
    }
}

impl Default for Isa {
    fn default() -> Self {
        Self::detect()
    }
}

/// Scratch buffers of the transforms, reused across calls (the block stream calls them often).
#[derive(Debug, Clone, Default)]
pub(crate) struct Workspace {
    pub(crate) isa: Isa,
    /// Even and odd samples of one chunk of the extended signal (analysis), or the periodic
    /// extensions of approximation and details (periodization synthesis).
    u: Vec<f64>,
    v: Vec<f64>,
    /// `approx[j]` = `a_{j+1}`, the approximation after level j + 1.
    pub(crate) approx: Vec<Vec<f64>>,
    /// `details[j]` = `d_{j+1}`.
    pub(crate) details: Vec<Vec<f64>>,
    rec: Vec<f64>,
}

impl Workspace {
    /// Runs `f` with this thread's workspace: the offline transforms reuse their buffers from
    /// one call to the next instead of allocating (and the OS zeroing) every level's anew.
    pub(crate) fn with_local<R>(f: impl FnOnce(&mut Workspace) -> R) -> R {
        thread_local! {
            static LOCAL: std::cell::RefCell<Workspace> = std::cell::RefCell::new(Workspace::default());
        }
        LOCAL.with(|ws| match ws.try_borrow_mut() {
            Ok(mut ws) => f(&mut ws),
            Err(_) => f(&mut Workspace::default()),
        })
    }
}

/// Outputs per analysis chunk: the chunk's even and odd input samples stay in L1.
const CHUNK: usize = 512;

/// Index into the half-sample symmetric extension (period 2n) of an n-sample signal.
#[inline]
fn sym_index(k: isize, n: usize) -> usize {
    let p = 2 * n as isize;
    let r = k.rem_euclid(p) as usize;
    if r < n { r } else { 2 * n - 1 - r }
}

/// Index into the periodic extension of a signal padded to even length `m` with its last sample.
#[inline]
fn per_index(k: isize, n: usize, m: usize) -> usize {
    let r = k.rem_euclid(m as isize) as usize;
    r.min(n - 1)
}

/// `x_ext[k]`, the border extension of `x` (not empty) at `k`: one reflection or period without
/// a division, the general rule for signals shorter than the reach of the filter.
#[inline(always)]
fn extended(x: &[f64], k: isize, mode: Mode) -> f64 {
    let n = x.len() as isize;
    if (0..n).contains(&k) {
        return x[k as usize];
    }
    let i = match mode {
        Mode::Symmetric => {
            let r = if k < 0 { -1 - k } else { 2 * n - 1 - k };
            if (0..n).contains(&r) { r as usize } else { sym_index(k, x.len()) }
        }
        Mode::Periodization => {
            let m = n + n % 2;
            let r = if k < 0 { k + m } else { k - m };
            if (0..n).contains(&r) {
                r as usize
            } else if n % 2 == 1 && (r == n || k == n) {
                // The padding sample of an odd length (k = n), or its periodic image.
                x.len() - 1
            } else {
                per_index(k, x.len(), m as usize)
            }
        }
    };
    x[i]
}

/// One DWT level into `ca` and, if given, `cd`, with `u`, `v` as scratch. `x` must not be empty.
#[inline(always)]
fn dwt_step(
    x: &[f64],
    w: &Wavelet,
    mode: Mode,
    u: &mut Vec<f64>,
    v: &mut Vec<f64>,
    ca: &mut Vec<f64>,
    mut cd: Option<&mut Vec<f64>>,
) {
    let nout = dwt_coeff_len(x.len(), w.filter_len(), mode);
    ca.clear();
    ca.reserve(nout);
    if let Some(cd) = cd.as_deref_mut() {
        cd.clear();
        cd.reserve(nout);
    }
    dwt_range(x, 0, 0..nout, w, mode, u, v, ca, cd);
}

/// Appends outputs `outputs` of one DWT level of a signal to `ca` (and `cd`): `x` holds the
/// signal from index `start` on, as far as these outputs reach; with `start = 0` and the whole
/// signal, the border extension is `x`'s, else no output may reach outside `x`.
///
/// Output o is `Σ_r (rec[2r]·ext[2o+2r] + rec[2r+1]·ext[2o+2r+1])` over the window
/// `ext[2o .. 2o+F)`, `ext[p] = x_ext[p − shift]` (window element k pairs with tap
/// `rec[k] = dec[F−1−k]`). The window's even and odd samples are gathered one chunk of outputs
/// at a time: straight from `x` where the window lies inside it, through the border extension
/// only for the few samples beyond each end.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn dwt_range(
    x: &[f64],
    start: usize,
    outputs: std::ops::Range<usize>,
    w: &Wavelet,
    mode: Mode,
    u: &mut Vec<f64>,
    v: &mut Vec<f64>,
    ca: &mut Vec<f64>,
    mut cd: Option<&mut Vec<f64>>,
) {
    let n = x.len();
    let q = w.filter_len() / 2;
    let shift = match mode {
        Mode::Symmetric => 2 * q - 2,
        Mode::Periodization => q - 1,
    } as isize
        + start as isize;
    for buf in [&mut *u, &mut *v] {
        if buf.len() < CHUNK + q - 1 {
            buf.resize(CHUNK + q - 1, 0.0);
        }
    }
    let t = w.taps();
    let lo_taps = (t.lo_even.as_slice(), t.lo_odd.as_slice());
    let hi_taps = (t.hi_even.as_slice(), t.hi_odd.as_slice());
    let mut o0 = outputs.start;
    while o0 < outputs.end {
        let o1 = (o0 + CHUNK).min(outputs.end);
        let len = o1 - o0 + q - 1;
        let (uc, vc) = (&mut u[..len], &mut v[..len]);
        // uc[i] = x_ext[base + 2i], vc[i] = x_ext[base + 2i + 1]; both inside x for i in [a, b).
        let base = 2 * o0 as isize - shift;
        let a = ((-base).max(0) as usize).div_ceil(2).min(len);
        let b = if n as isize >= base + 2 { ((n as isize - base) / 2) as usize } else { 0 }.clamp(a, len);
        polyphase::deinterleave(x, (base + 2 * a as isize) as usize, &mut uc[a..b], &mut vc[a..b]);
        debug_assert!(start == 0 || (a, b) == (0, len), "outputs reach outside x");
        for i in (0..a).chain(b..len) {
            let k = base + 2 * i as isize;
            uc[i] = extended(x, k, mode);
            vc[i] = extended(x, k + 1, mode);
        }
        match cd.as_deref_mut() {
            Some(cd) => polyphase::analysis2(o1 - o0, uc, vc, lo_taps, hi_taps, ca, cd),
            None => polyphase::analysis1(o1 - o0, uc, vc, lo_taps.0, lo_taps.1, ca),
        }
        o0 = o1;
    }
}

/// One inverse level: from `ca` and (optionally, `None` = zeros) `cd` of equal length into `out`.
#[inline(always)]
fn idwt_step(
    ca: &[f64],
    cd: Option<&[f64]>,
    w: &Wavelet,
    mode: Mode,
    u: &mut Vec<f64>,
    v: &mut Vec<f64>,
    out: &mut Vec<f64>,
) {
    let n = ca.len();
    let q = w.filter_len() / 2;
    let t = w.taps();
    out.clear();
    match mode {
        Mode::Symmetric => {
            // out[2t + p] = Σ_r g[F−2+p−2r]·c[t+r], t < N − F/2 + 1 (pywt's valid reconstruction).
            let len = n + 1 - q;
            out.reserve(2 * len);
            let lo = (t.sym_lo[0].as_slice(), t.sym_lo[1].as_slice());
            match cd {
                Some(cd) => {
                    let hi = (t.sym_hi[0].as_slice(), t.sym_hi[1].as_slice());
                    polyphase::synthesis2(len, (ca, ca), (cd, cd), lo, hi, out);
                }
                None => polyphase::synthesis1(len, (ca, ca), lo, out),
            }
        }
        Mode::Periodization => {
            // Transpose of the forward transform: x_p[2t] = Σ_r c[t+r−⌊q/2⌋]·h[q%2+2r],
            // x_p[2t+1] = Σ_r c[t+r+δ−⌊q/2⌋]·h[(q−1)%2+2r], δ = 1 for even q, indices mod N.
            let pad = q / 2;
            let ext = |c: &[f64], buf: &mut Vec<f64>| {
                buf.clear();
                if pad <= n && q - pad <= n {
                    buf.extend_from_slice(&c[n - pad..]);
                    buf.extend_from_slice(c);
                    buf.extend_from_slice(&c[..q - pad]);
                } else {
                    buf.extend(
                        (0..n + q).map(|p| c[(p as isize - pad as isize).rem_euclid(n as isize) as usize]),
                    );
                }
            };
            let delta = usize::from(q.is_multiple_of(2));
            ext(ca, u);
            out.reserve(2 * n);
            let lo = (t.per_lo[0].as_slice(), t.per_lo[1].as_slice());
            match cd {
                Some(cd) => {
                    ext(cd, v);
                    let hi = (t.per_hi[0].as_slice(), t.per_hi[1].as_slice());
                    polyphase::synthesis2(n, (u, &u[delta..]), (v, &v[delta..]), lo, hi, out);
                }
                None => polyphase::synthesis1(n, (u, &u[delta..]), lo, out),
            }
        }
    }
}

/// Multilevel decomposition into `ws.approx` and, if `with_details`, `ws.details` (else they are
/// left empty: approximation-only never needs them). No level check: callers do it.
pub(crate) fn decompose(
    ws: &mut Workspace,
    x: &[f64],
    w: &Wavelet,
    mode: Mode,
    level: usize,
    with_details: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if ws.isa.avx2 {
        // SAFETY: `avx2` is set only where the CPU has AVX2 (`Isa::detect`).
        return unsafe { decompose_avx2(ws, x, w, mode, level, with_details) };
    }
    decompose_impl(ws, x, w, mode, level, with_details);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn decompose_avx2(ws: &mut Workspace, x: &[f64], w: &Wavelet, mode: Mode, level: usize, with_details: bool) {
    decompose_impl(ws, x, w, mode, level, with_details);
}

#[inline(always)]
fn decompose_impl(ws: &mut Workspace, x: &[f64], w: &Wavelet, mode: Mode, level: usize, with_details: bool) {
    ws.approx.resize_with(level, Vec::new);
    ws.details.resize_with(level, Vec::new);
    let Workspace { u, v, approx, details, .. } = ws;
    for j in 0..level {
        let (done, rest) = approx.split_at_mut(j);
        let input: &[f64] = if j == 0 { x } else { &done[j - 1] };
        if !with_details {
            details[j].clear();
        }
        dwt_step(input, w, mode, u, v, &mut rest[0], with_details.then_some(&mut details[j]));
    }
}

/// What the reconstruction does with `ws.details`.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Details<'a> {
    /// All zero: reconstruction from the approximation alone (the details are not read).
    Zero,
    /// Used as they are.
    Keep,
    /// Thresholded in place with `lambdas[j]` for level j + 1, then used.
    Threshold(Threshold, &'a [f64]),
}

/// Multilevel reconstruction from `ws.approx[level−1]` and `ws.details` into `out`, with pywt's
/// `waverec` trimming.
pub(crate) fn recompose(
    ws: &mut Workspace,
    w: &Wavelet,
    mode: Mode,
    details: Details<'_>,
    out: &mut Vec<f64>,
) {
    #[cfg(target_arch = "x86_64")]
    if ws.isa.avx2 {
        // SAFETY: `avx2` is set only where the CPU has AVX2 (`Isa::detect`).
        return unsafe { recompose_avx2(ws, w, mode, details, out) };
    }
    recompose_impl(ws, w, mode, details, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn recompose_avx2(ws: &mut Workspace, w: &Wavelet, mode: Mode, details: Details<'_>, out: &mut Vec<f64>) {
    recompose_impl(ws, w, mode, details, out);
}

#[inline(always)]
fn recompose_impl(ws: &mut Workspace, w: &Wavelet, mode: Mode, details: Details<'_>, out: &mut Vec<f64>) {
    let level = ws.details.len();
    let Workspace { u, v, approx, details: d, rec, .. } = ws;
    if let Details::Threshold(kind, lambdas) = details {
        for (d, &l) in d.iter_mut().zip(lambdas) {
            match kind {
                Threshold::Approx => {}
                Threshold::Soft => d.iter_mut().for_each(|x| *x = threshold::soft(*x, l)),
                Threshold::Hard => d.iter_mut().for_each(|x| *x = threshold::hard(*x, l)),
            }
        }
    }
    let with_details = !matches!(details, Details::Zero);
    // Level j + 1 is reconstructed into `out` for even j, `rec` for odd j: the last into `out`.
    for j in (0..level).rev() {
        let (dst, src) = if j % 2 == 0 { (&mut *out, &*rec) } else { (&mut *rec, &*out) };
        let input: &[f64] = if j + 1 == level { &approx[j] } else { src };
        // cD_j has as many coefficients as cA_j; without details, cA_j tells the length. One
        // coefficient more than that (pywt's trimming rule) is dropped.
        let len = if with_details { d[j].len() } else { approx[j].len() };
        debug_assert!(input.len() == len || input.len() == len + 1);
        let cd = with_details.then_some(d[j].as_slice());
        idwt_step(&input[..len], cd, w, mode, u, v, dst);
    }
}

/// Single-level inverse into `out`, in the build `isa` selects.
fn inverse(isa: Isa, ca: &[f64], cd: Option<&[f64]>, w: &Wavelet, mode: Mode, out: &mut Vec<f64>) {
    let (mut u, mut v) = (Vec::new(), Vec::new());
    #[cfg(target_arch = "x86_64")]
    if isa.avx2 {
        // SAFETY: `avx2` is set only where the CPU has AVX2 (`Isa::detect`).
        return unsafe { inverse_avx2(ca, cd, w, mode, &mut u, &mut v, out) };
    }
    let _ = isa;
    idwt_step(ca, cd, w, mode, &mut u, &mut v, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn inverse_avx2(
    ca: &[f64],
    cd: Option<&[f64]>,
    w: &Wavelet,
    mode: Mode,
    u: &mut Vec<f64>,
    v: &mut Vec<f64>,
    out: &mut Vec<f64>,
) {
    idwt_step(ca, cd, w, mode, u, v, out);
}

fn check_idwt_lengths(na: usize, nd: Option<usize>, w: &Wavelet, mode: Mode) -> Result<(), DenoiseError> {
    if let Some(nd) = nd
        && nd != na
    {
        return Err(DenoiseError::CoefficientLengths { approx: na, detail: nd });
    }
    let min = match mode {
        Mode::Symmetric => w.filter_len() / 2,
        Mode::Periodization => 1,
    };
    if na < min {
        return Err(DenoiseError::CoefficientsTooShort { len: na, min, wavelet: w.name(), mode });
    }
    Ok(())
}

/// Single-level DWT (pywt `dwt`): `(cA, cD)`, each [`dwt_coeff_len`] long. Any length ≥ 1.
pub fn dwt(x: &[f64], w: &Wavelet, mode: Mode) -> Result<(Vec<f64>, Vec<f64>), DenoiseError> {
    if x.is_empty() {
        return Err(DenoiseError::EmptySignal);
    }
    let mut ws = Workspace::default();
    decompose(&mut ws, x, w, mode, 1, true);
    Ok((ws.approx.pop().expect("one level"), ws.details.pop().expect("one level")))
}

/// Single-level inverse DWT (pywt `idwt`); `cd = None` means all-zero details.
/// Returns `2N − F + 2` samples (symmetric) or `2N` (periodization).
pub fn idwt(ca: &[f64], cd: Option<&[f64]>, w: &Wavelet, mode: Mode) -> Result<Vec<f64>, DenoiseError> {
    check_idwt_lengths(ca.len(), cd.map(<[f64]>::len), w, mode)?;
    let mut out = Vec::new();
    inverse(Isa::detect(), ca, cd, w, mode, &mut out);
    Ok(out)
}

/// Checks `level` against the signal length: `None` = [`dwt_max_level`]. Unlike pywt, which
/// only warns, a level beyond the maximum is an error (every coefficient would be a border effect).
pub fn resolve_level(n: usize, w: &Wavelet, level: Option<usize>) -> Result<usize, DenoiseError> {
    if n == 0 {
        return Err(DenoiseError::EmptySignal);
    }
    let max = dwt_max_level(n, w.filter_len());
    match level {
        Some(0) => Err(DenoiseError::LevelZero),
        Some(l) if l > max => Err(DenoiseError::LevelTooDeep { level: l, max, len: n, wavelet: w.name() }),
        Some(l) => Ok(l),
        None if max == 0 => Err(DenoiseError::LevelTooDeep { level: 1, max, len: n, wavelet: w.name() }),
        None => Ok(max),
    }
}

/// Multilevel DWT (pywt `wavedec`) to `level` (`None`: [`dwt_max_level`]).
pub fn wavedec(
    x: &[f64],
    w: &Wavelet,
    mode: Mode,
    level: Option<usize>,
) -> Result<Decomposition, DenoiseError> {
    let level = resolve_level(x.len(), w, level)?;
    let mut ws = Workspace::default();
    decompose(&mut ws, x, w, mode, level, true);
    Ok(Decomposition { approx: ws.approx.pop().expect("level ≥ 1"), details: ws.details })
}

/// Multilevel inverse DWT (pywt `waverec`). For an odd-length signal the result has one sample
/// more than the signal, exactly as pywt's.
pub fn waverec(c: &Decomposition, w: &Wavelet, mode: Mode) -> Result<Vec<f64>, DenoiseError> {
    if c.details.is_empty() {
        return Ok(c.approx.clone());
    }
    // Check the shapes level by level, as pywt does, before any arithmetic.
    let mut len = c.approx.len();
    for d in c.details.iter().rev() {
        if len == d.len() + 1 {
            len -= 1;
        }
        check_idwt_lengths(len, Some(d.len()), w, mode)?;
        len = match mode {
            Mode::Symmetric => 2 * len + 2 - w.filter_len(),
            Mode::Periodization => 2 * len,
        };
    }
    let mut ws = Workspace {
        approx: vec![Vec::new(); c.level() - 1].into_iter().chain([c.approx.clone()]).collect(),
        details: c.details.clone(),
        ..Workspace::default()
    };
    let mut out = Vec::new();
    recompose(&mut ws, w, mode, Details::Keep, &mut out);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn signal(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|k| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (k as f64 * 0.05).sin() + ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
            })
            .collect()
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// Both builds: the portable one, and the one this CPU selects (AVX2 where it has it).
    fn builds() -> [Isa; 2] {
        [Isa::portable(), Isa::detect()]
    }

    /// Signals that exercise every path: noisy sines, and ones with exact and signed zeros,
    /// subnormals and large magnitudes (finite: NaN payloads are not part of the contract).
    fn signals(n: usize, seed: u64) -> [Vec<f64>; 2] {
        let mut odd = signal(n, seed);
        for (k, x) in odd.iter_mut().enumerate() {
            *x = match k % 7 {
                0 => 0.0,
                1 => -0.0,
                2 => *x * 1e-310,
                3 => *x * 1e200,
                _ => *x,
            };
        }
        [signal(n, seed), odd]
    }

    /// Every length up to where the border extension no longer wraps, then lengths around the
    /// chunks of the analysis.
    fn lengths(f: usize) -> Vec<usize> {
        let mut n: Vec<usize> = (1..=2 * f + 2).collect();
        n.extend([97, 1024, 1025, 2 * CHUNK + 2 * f + 1, 4 * CHUNK + 3]);
        n
    }

    #[test]
    fn single_levels_equal_the_reference_transform_to_the_bit_in_both_builds() {
        // One workspace per build for every case, as the block stream reuses its own.
        let mut wss = builds().map(|isa| Workspace { isa, ..Workspace::default() });
        for order in 1..=crate::wavelet::MAX_ORDER {
            let w = Wavelet::daubechies(order).unwrap();
            for n in lengths(w.filter_len()) {
                for x in signals(n, (order * 131 + n) as u64) {
                    for mode in [Mode::Symmetric, Mode::Periodization] {
                        let what = format!("{w} {mode} n={n}");
                        let (ra, rd) = reference::dwt(&x, &w, mode);
                        for ws in &mut wss {
                            let isa = ws.isa;
                            decompose(ws, &x, &w, mode, 1, true);
                            assert_eq!(bits(&ws.approx[0]), bits(&ra), "{what} cA {isa:?}");
                            assert_eq!(bits(&ws.details[0]), bits(&rd), "{what} cD {isa:?}");
                            decompose(ws, &x, &w, mode, 1, false);
                            assert_eq!(bits(&ws.approx[0]), bits(&ra), "{what} cA only {isa:?}");
                            if ra.len() < check_min(&w, mode) {
                                continue;
                            }
                            for cd in [Some(rd.as_slice()), None] {
                                let want = reference::idwt(&ra, cd, &w, mode);
                                let mut out = vec![1.0; 3];
                                inverse(isa, &ra, cd, &w, mode, &mut out);
                                assert_eq!(bits(&out), bits(&want), "{what} idwt {} {isa:?}", cd.is_some());
                            }
                        }
                    }
                }
            }
        }
    }

    fn check_min(w: &Wavelet, mode: Mode) -> usize {
        match mode {
            Mode::Symmetric => w.filter_len() / 2,
            Mode::Periodization => 1,
        }
    }

    #[test]
    fn denoising_equals_the_reference_recipe_to_the_bit_in_both_builds() {
        use crate::WaveletDenoiser;
        use crate::threshold::Sigma;
        let mut checked = 0;
        let mut wss = builds().map(|isa| Workspace { isa, ..Workspace::default() });
        for order in [1usize, 2, 3, 4, 8, 20] {
            let w = Wavelet::daubechies(order).unwrap();
            for n in lengths(w.filter_len()) {
                let max = dwt_max_level(n, w.filter_len());
                for x in signals(n, (order * 17 + n) as u64) {
                    for mode in [Mode::Symmetric, Mode::Periodization] {
                        for level in (1..=max).filter(|l| *l <= 3 || *l == max) {
                            for (kind, sigma) in [
                                (Threshold::Approx, Sigma::Finest),
                                (Threshold::Soft, Sigma::Finest),
                                (Threshold::Hard, Sigma::Finest),
                                (Threshold::Soft, Sigma::PerLevel),
                            ] {
                                let what = format!("{w} {mode} n={n} level {level} {kind:?} {sigma:?}");
                                let d = WaveletDenoiser {
                                    wavelet: w.clone(),
                                    level: Some(level),
                                    mode,
                                    threshold: kind,
                                    sigma,
                                };
                                let want = reference::denoise(&x, &w, mode, level, kind, sigma, None);
                                for ws in &mut wss {
                                    let isa = ws.isa;
                                    let (mut lambdas, mut out) = (None, Vec::new());
                                    d.run(ws, &x, level, &mut lambdas, &mut out);
                                    assert_eq!(bits(&out), bits(&want), "{what} {isa:?}");
                                    if let Some(l) = lambdas {
                                        let half: Vec<f64> = l.iter().map(|v| v * 0.5).collect();
                                        let want =
                                            reference::denoise(&x, &w, mode, level, kind, sigma, Some(&half));
                                        d.run(ws, &x, level, &mut Some(half), &mut out);
                                        assert_eq!(bits(&out), bits(&want), "{what} λ/2 {isa:?}");
                                    }
                                }
                                checked += 1;
                            }
                        }
                        // wavedec and waverec, at the deepest level.
                        if max > 0 {
                            let (ra, rd) = reference::wavedec(&x, &w, mode, max);
                            let c = wavedec(&x, &w, mode, Some(max)).unwrap();
                            assert_eq!(bits(&c.approx), bits(&ra), "{w} {mode} n={n} wavedec");
                            for (a, b) in c.details.iter().zip(&rd) {
                                assert_eq!(bits(a), bits(b), "{w} {mode} n={n} wavedec");
                            }
                            let lens: Vec<usize> = rd.iter().map(Vec::len).collect();
                            let want = reference::waverec(&ra, Some(&rd), &lens, &w, mode);
                            assert_eq!(
                                bits(&waverec(&c, &w, mode).unwrap()),
                                bits(&want),
                                "{w} {mode} n={n} waverec"
                            );
                        }
                    }
                }
            }
        }
        assert!(checked > 1000, "{checked}");
        if !Isa::detect().is_avx2() {
            eprintln!("this CPU has no AVX2: only the portable build was tested");
        }
    }

    #[test]
    fn coefficient_lengths_follow_pywt_in_both_modes() {
        let w = Wavelet::daubechies(4).unwrap();
        for n in [1usize, 2, 7, 8, 9, 100, 101] {
            for mode in [Mode::Symmetric, Mode::Periodization] {
                let (ca, cd) = dwt(&signal(n, 1), &w, mode).unwrap();
                assert_eq!(ca.len(), dwt_coeff_len(n, 8, mode));
                assert_eq!(cd.len(), ca.len());
            }
            assert_eq!(dwt_coeff_len(n, 8, Mode::Symmetric), (n + 7) / 2);
            assert_eq!(dwt_coeff_len(n, 8, Mode::Periodization), n.div_ceil(2));
        }
    }

    #[test]
    fn max_level_is_floor_log2_of_length_over_filter_length_minus_one() {
        assert_eq!(dwt_max_level(1000, 8), 7);
        assert_eq!(dwt_max_level(7, 8), 0);
        assert_eq!(dwt_max_level(6, 8), 0);
        assert_eq!(dwt_max_level(14, 8), 1);
        assert_eq!(dwt_max_level(13, 8), 0);
        assert_eq!(dwt_max_level(1 << 20, 2), 20);
    }

    #[test]
    fn every_daubechies_wavelet_reconstructs_odd_and_even_signals_perfectly_in_both_modes() {
        for order in 1..=crate::wavelet::MAX_ORDER {
            let w = Wavelet::daubechies(order).unwrap();
            for n in [997usize, 1000, 1023, 1024, 1025] {
                let x = signal(n, order as u64);
                for mode in [Mode::Symmetric, Mode::Periodization] {
                    let c = wavedec(&x, &w, mode, None).unwrap();
                    let y = waverec(&c, &w, mode).unwrap();
                    assert_eq!(y.len(), n + n % 2, "{w} {mode} n={n}");
                    let err = x.iter().zip(&y).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                    assert!(err < 1e-12, "{w} {mode} n={n} level {}: max |x − y| = {err:e}", c.level());
                }
            }
        }
    }

    #[test]
    fn single_levels_reconstruct_signals_shorter_than_the_filter() {
        for order in [1usize, 2, 4, 8, 20] {
            let w = Wavelet::daubechies(order).unwrap();
            for n in 1..=2 * w.filter_len() + 1 {
                let x = signal(n, n as u64);
                for mode in [Mode::Symmetric, Mode::Periodization] {
                    let (ca, cd) = dwt(&x, &w, mode).unwrap();
                    let y = idwt(&ca, Some(&cd), &w, mode).unwrap();
                    let err = x.iter().zip(&y).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                    assert!(err < 1e-12, "{w} {mode} n={n}: {err:e}");
                }
            }
        }
    }

    #[test]
    fn periodization_preserves_energy_because_it_is_orthogonal() {
        let w = Wavelet::daubechies(6).unwrap();
        let x = signal(512, 3);
        let (ca, cd) = dwt(&x, &w, Mode::Periodization).unwrap();
        let e = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>();
        assert!((e(&x) - e(&ca) - e(&cd)).abs() < 1e-10 * e(&x));
    }

    #[test]
    fn bad_levels_and_mismatched_coefficients_are_errors() {
        let w = Wavelet::daubechies(4).unwrap();
        let x = signal(100, 1);
        let err = wavedec(&x, &w, Mode::Symmetric, Some(4)).unwrap_err().to_string();
        assert_eq!(err, "level 4 is too deep for 100 samples with db4: at most 3 (pywt dwt_max_level)");
        assert!(wavedec(&x, &w, Mode::Symmetric, Some(0)).is_err());
        assert!(wavedec(&x[..6], &w, Mode::Symmetric, None).is_err());
        assert!(wavedec(&[], &w, Mode::Symmetric, Some(1)).is_err());
        assert!(idwt(&[1.0; 5], Some(&[1.0; 4]), &w, Mode::Symmetric).is_err());
        assert!(idwt(&[1.0; 3], None, &w, Mode::Symmetric).is_err());
        let mut c = wavedec(&x, &w, Mode::Symmetric, Some(2)).unwrap();
        c.details[0].pop();
        assert!(waverec(&c, &w, Mode::Symmetric).is_err());
    }
}
