//! A plain form of the transforms (the whole signal split into even and odd samples, one output
//! band and one tap at a time over all outputs): the reference the optimised code is tested
//! against bit for bit.

use super::{Mode, dwt_coeff_len};
use crate::Wavelet;
use crate::threshold::{self, Sigma, Threshold};

fn polyphase2(out: &mut [f64], u: &[f64], v: &[f64], a: &[f64], b: &[f64]) {
    out.fill(0.0);
    for (r, (&ar, &br)) in a.iter().zip(b).enumerate() {
        for ((y, &x1), &x2) in out.iter_mut().zip(&u[r..]).zip(&v[r..]) {
            *y += ar * x1 + br * x2;
        }
    }
}

fn polyphase1(out: &mut [f64], u: &[f64], a: &[f64]) {
    out.fill(0.0);
    for (r, &ar) in a.iter().enumerate() {
        for (y, &x) in out.iter_mut().zip(&u[r..]) {
            *y += ar * x;
        }
    }
}

fn sym_index(k: isize, n: usize) -> usize {
    let p = 2 * n as isize;
    let r = k.rem_euclid(p) as usize;
    if r < n { r } else { 2 * n - 1 - r }
}

fn per_index(k: isize, n: usize, m: usize) -> usize {
    let r = k.rem_euclid(m as isize) as usize;
    r.min(n - 1)
}

pub(crate) fn dwt(x: &[f64], w: &Wavelet, mode: Mode) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    let f = w.filter_len();
    let nout = dwt_coeff_len(n, f, mode);
    let half = nout + f / 2 - 1;
    let at = |p: isize| -> f64 {
        match mode {
            Mode::Symmetric => x[sym_index(p - (f as isize - 2), n)],
            Mode::Periodization => x[per_index(p - (f as isize / 2 - 1), n, n + n % 2)],
        }
    };
    let u: Vec<f64> = (0..half as isize).map(|i| at(2 * i)).collect();
    let v: Vec<f64> = (0..half as isize).map(|i| at(2 * i + 1)).collect();
    let t = w.taps();
    let mut ca = vec![0.0; nout];
    let mut cd = vec![0.0; nout];
    polyphase2(&mut ca, &u, &v, &t.lo_even, &t.lo_odd);
    polyphase2(&mut cd, &u, &v, &t.hi_even, &t.hi_odd);
    (ca, cd)
}

pub(crate) fn idwt(ca: &[f64], cd: Option<&[f64]>, w: &Wavelet, mode: Mode) -> Vec<f64> {
    let n = ca.len();
    let q = w.filter_len() / 2;
    let t = w.taps();
    let (even, odd) = match mode {
        Mode::Symmetric => {
            let len = n + 1 - q;
            let (mut even, mut odd) = (vec![0.0; len], vec![0.0; len]);
            match cd {
                Some(cd) => {
                    polyphase2(&mut even, ca, cd, &t.sym_lo[0], &t.sym_hi[0]);
                    polyphase2(&mut odd, ca, cd, &t.sym_lo[1], &t.sym_hi[1]);
                }
                None => {
                    polyphase1(&mut even, ca, &t.sym_lo[0]);
                    polyphase1(&mut odd, ca, &t.sym_lo[1]);
                }
            }
            (even, odd)
        }
        Mode::Periodization => {
            let pad = q / 2;
            let ext = |c: &[f64]| -> Vec<f64> {
                (0..n + q).map(|p| c[(p as isize - pad as isize).rem_euclid(n as isize) as usize]).collect()
            };
            let delta = usize::from(q.is_multiple_of(2));
            let u = ext(ca);
            let (mut even, mut odd) = (vec![0.0; n], vec![0.0; n]);
            match cd {
                Some(cd) => {
                    let v = ext(cd);
                    polyphase2(&mut even, &u, &v, &t.per_lo[0], &t.per_hi[0]);
                    polyphase2(&mut odd, &u[delta..], &v[delta..], &t.per_lo[1], &t.per_hi[1]);
                }
                None => {
                    polyphase1(&mut even, &u, &t.per_lo[0]);
                    polyphase1(&mut odd, &u[delta..], &t.per_lo[1]);
                }
            }
            (even, odd)
        }
    };
    even.iter().zip(&odd).flat_map(|(&a, &b)| [a, b]).collect()
}

/// `(cA_L, [cD_1, …, cD_L])`.
pub(crate) fn wavedec(x: &[f64], w: &Wavelet, mode: Mode, level: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut a = x.to_vec();
    let mut details = Vec::new();
    for _ in 0..level {
        let (ca, cd) = dwt(&a, w, mode);
        details.push(cd);
        a = ca;
    }
    (a, details)
}

/// `waverec` with pywt's trimming; `details = None`: all zero.
pub(crate) fn waverec(
    approx: &[f64],
    details: Option<&[Vec<f64>]>,
    lens: &[usize],
    w: &Wavelet,
    mode: Mode,
) -> Vec<f64> {
    let mut out = approx.to_vec();
    for j in (0..lens.len()).rev() {
        if out.len() == lens[j] + 1 {
            out.pop();
        }
        out = idwt(&out, details.map(|d| d[j].as_slice()), w, mode);
    }
    out
}

/// The denoiser's recipe; `lambdas` as in `WaveletDenoiser::run`.
pub(crate) fn denoise(
    x: &[f64],
    w: &Wavelet,
    mode: Mode,
    level: usize,
    kind: Threshold,
    sigma: Sigma,
    lambdas: Option<&[f64]>,
) -> Vec<f64> {
    let (approx, mut details) = wavedec(x, w, mode, level);
    let lens: Vec<usize> = details.iter().map(Vec::len).collect();
    let mut out = if kind == Threshold::Approx {
        waverec(&approx, None, &lens, w, mode)
    } else {
        let l = lambdas
            .map_or_else(|| threshold::universal_thresholds(&details, x.len(), sigma), <[f64]>::to_vec);
        threshold::apply(&mut details, kind, &l);
        waverec(&approx, Some(&details), &lens, w, mode)
    };
    out.truncate(x.len());
    out
}
