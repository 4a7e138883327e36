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
//! (`Σ_r even tap·even sample + odd tap·odd sample`) so that the inner loops vectorise; results
//! agree with pywt to a few ulps (the fixture tests check ≤ 1e-9, seen ≈ 1e-15). The same code
//! runs offline and in the block stream, which is why the two agree bit for bit on the interior.

use serde::Deserialize;

use crate::{DenoiseError, Wavelet};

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

/// Scratch buffers of the transforms, reused across calls (the block stream calls them often).
#[derive(Debug, Clone, Default)]
pub(crate) struct Workspace {
    u: Vec<f64>,
    v: Vec<f64>,
    even: Vec<f64>,
    odd: Vec<f64>,
    /// `approx[j]` = `a_{j+1}`, the approximation after level j + 1.
    pub(crate) approx: Vec<Vec<f64>>,
    /// `details[j]` = `d_{j+1}`.
    pub(crate) details: Vec<Vec<f64>>,
    rec: Vec<f64>,
}

/// `out[o] = Σ_r (a[r]·u[o+r] + b[r]·v[o+r])`: the polyphase form of a decimated correlation.
/// Outputs are computed in chunks that stay in L1, tap by tap, so the inner loop vectorises.
fn polyphase2(out: &mut [f64], u: &[f64], v: &[f64], a: &[f64], b: &[f64]) {
    const CHUNK: usize = 256;
    let n = out.len();
    let mut start = 0;
    while start < n {
        let end = (start + CHUNK).min(n);
        let o = &mut out[start..end];
        o.fill(0.0);
        for (r, (&ar, &br)) in a.iter().zip(b).enumerate() {
            let uu = &u[start + r..end + r];
            let vv = &v[start + r..end + r];
            for ((y, &x1), &x2) in o.iter_mut().zip(uu).zip(vv) {
                *y += ar * x1 + br * x2;
            }
        }
        start = end;
    }
}

/// `out[o] = Σ_r a[r]·u[o+r]`.
fn polyphase1(out: &mut [f64], u: &[f64], a: &[f64]) {
    const CHUNK: usize = 256;
    let n = out.len();
    let mut start = 0;
    while start < n {
        let end = (start + CHUNK).min(n);
        let o = &mut out[start..end];
        o.fill(0.0);
        for (r, &ar) in a.iter().enumerate() {
            for (y, &x) in o.iter_mut().zip(&u[start + r..end + r]) {
                *y += ar * x;
            }
        }
        start = end;
    }
}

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

/// One DWT level into `ca`, `cd`, with `u`, `v` as scratch. `x` must not be empty.
fn dwt_step(
    x: &[f64],
    w: &Wavelet,
    mode: Mode,
    u: &mut Vec<f64>,
    v: &mut Vec<f64>,
    ca: &mut Vec<f64>,
    cd: Option<&mut Vec<f64>>,
) {
    let n = x.len();
    let f = w.filter_len();
    let nout = dwt_coeff_len(n, f, mode);
    // Window of output o: ext[2o .. 2o+F), ext[p] = x_ext[p − shift]; polyphase split u = even
    // samples of ext, v = odd samples. Window element k pairs with tap rec[k] = dec[F−1−k].
    let half = nout + f / 2 - 1;
    u.clear();
    v.clear();
    u.reserve(half);
    v.reserve(half);
    match mode {
        Mode::Symmetric => {
            let shift = f as isize - 2;
            let at = |p: isize| {
                let k = p - shift;
                if k >= 0 && (k as usize) < n { x[k as usize] } else { x[sym_index(k, n)] }
            };
            for i in 0..half as isize {
                u.push(at(2 * i));
                v.push(at(2 * i + 1));
            }
        }
        Mode::Periodization => {
            let shift = f as isize / 2 - 1;
            let m = n + n % 2;
            let at = |p: isize| {
                let k = p - shift;
                if k >= 0 && (k as usize) < n { x[k as usize] } else { x[per_index(k, n, m)] }
            };
            for i in 0..half as isize {
                u.push(at(2 * i));
                v.push(at(2 * i + 1));
            }
        }
    }
    ca.clear();
    ca.resize(nout, 0.0);
    let t = w.taps();
    polyphase2(ca, u, v, &t.lo_even, &t.lo_odd);
    if let Some(cd) = cd {
        cd.clear();
        cd.resize(nout, 0.0);
        polyphase2(cd, u, v, &t.hi_even, &t.hi_odd);
    }
}

/// One inverse level: from `ca` and (optionally, `None` = zeros) `cd` of equal length into `out`.
#[allow(clippy::too_many_arguments)]
fn idwt_step(
    ca: &[f64],
    cd: Option<&[f64]>,
    w: &Wavelet,
    mode: Mode,
    u: &mut Vec<f64>,
    v: &mut Vec<f64>,
    even: &mut Vec<f64>,
    odd: &mut Vec<f64>,
    out: &mut Vec<f64>,
) {
    let n = ca.len();
    let f = w.filter_len();
    let q = f / 2;
    let t = w.taps();
    match mode {
        Mode::Symmetric => {
            // out[2t + p] = Σ_r g[F−1−p−2r]·c[t+r], t < N − F/2 + 1 (pywt's valid reconstruction).
            let len = n + 1 - q;
            even.clear();
            even.resize(len, 0.0);
            odd.clear();
            odd.resize(len, 0.0);
            match cd {
                Some(cd) => {
                    polyphase2(even, ca, cd, &t.sym_lo[0], &t.sym_hi[0]);
                    polyphase2(odd, ca, cd, &t.sym_lo[1], &t.sym_hi[1]);
                }
                None => {
                    polyphase1(even, ca, &t.sym_lo[0]);
                    polyphase1(odd, ca, &t.sym_lo[1]);
                }
            }
        }
        Mode::Periodization => {
            // Transpose of the forward transform: x_p[2t] = Σ_r c[t+r−⌊q/2⌋]·h[q%2+2r],
            // x_p[2t+1] = Σ_r c[t+r+δ−⌊q/2⌋]·h[(q−1)%2+2r], δ = 1 for even q, indices mod N.
            let pad = q / 2;
            let ext = |c: &[f64], buf: &mut Vec<f64>| {
                buf.clear();
                buf.extend(
                    (0..n + q).map(|p| c[(p as isize - pad as isize).rem_euclid(n as isize) as usize]),
                );
            };
            let delta = usize::from(q.is_multiple_of(2));
            ext(ca, u);
            even.clear();
            even.resize(n, 0.0);
            odd.clear();
            odd.resize(n, 0.0);
            match cd {
                Some(cd) => {
                    ext(cd, v);
                    polyphase2(even, u, v, &t.per_lo[0], &t.per_hi[0]);
                    polyphase2(odd, &u[delta..], &v[delta..], &t.per_lo[1], &t.per_hi[1]);
                }
                None => {
                    polyphase1(even, u, &t.per_lo[0]);
                    polyphase1(odd, &u[delta..], &t.per_lo[1]);
                }
            }
        }
    }
    out.clear();
    out.reserve(2 * even.len());
    for (a, b) in even.iter().zip(odd.iter()) {
        out.push(*a);
        out.push(*b);
    }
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
    let (mut u, mut v, mut ca, mut cd) = Default::default();
    dwt_step(x, w, mode, &mut u, &mut v, &mut ca, Some(&mut cd));
    Ok((ca, cd))
}

/// Single-level inverse DWT (pywt `idwt`); `cd = None` means all-zero details.
/// Returns `2N − F + 2` samples (symmetric) or `2N` (periodization).
pub fn idwt(ca: &[f64], cd: Option<&[f64]>, w: &Wavelet, mode: Mode) -> Result<Vec<f64>, DenoiseError> {
    check_idwt_lengths(ca.len(), cd.map(<[f64]>::len), w, mode)?;
    let mut ws = Workspace::default();
    let mut out = Vec::new();
    idwt_step(ca, cd, w, mode, &mut ws.u, &mut ws.v, &mut ws.even, &mut ws.odd, &mut out);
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

/// Multilevel reconstruction from `ws.approx[level−1]` and `ws.details` (used only when
/// `with_details`), into `out`, with pywt's `waverec` trimming.
pub(crate) fn recompose(ws: &mut Workspace, w: &Wavelet, mode: Mode, with_details: bool, out: &mut Vec<f64>) {
    let level = ws.details.len();
    let Workspace { u, v, even, odd, approx, details, rec, .. } = ws;
    out.clear();
    out.extend_from_slice(&approx[level - 1]);
    for j in (0..level).rev() {
        // cD_j has as many coefficients as cA_j; without details, cA_j tells the length.
        let len = if with_details { details[j].len() } else { approx[j].len() };
        if out.len() == len + 1 {
            out.pop();
        }
        debug_assert_eq!(out.len(), len);
        idwt_step(out, with_details.then_some(details[j].as_slice()), w, mode, u, v, even, odd, rec);
        std::mem::swap(out, rec);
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
    recompose(&mut ws, w, mode, true, &mut out);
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
