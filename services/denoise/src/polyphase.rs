//! The inner loops of the transforms: decimated correlations (analysis) and their transposes
//! (synthesis) in polyphase form.
//!
//! Every output is one sum, started from `0.0` and accumulated tap by tap in the order
//! `r = 0, 1, …`; each term is `a[r]·u[o+r] + b[r]·v[o+r]` (two inputs) or `a[r]·u[o+r]` (one).
//! The loops below compute a group of outputs at a time (16, 8, 4, then one by one at the end)
//! with their partial sums held in registers, so the compiler vectorises across outputs, never
//! inside one sum: each output sees the same operations in the same order whatever the group
//! and the vector width, and Rust never contracts a multiply and an add into an FMA. The
//! results are therefore the same to the bit on every target and in the AVX2 build
//! ([`crate::dwt`] selects it at run time). Groups are wide enough to hide the latency of the
//! additions: one chain of dependent additions per register.
//!
//! Outputs are appended to `Vec`s whose capacity the callers reserve, so no buffer is zeroed
//! before it is written.

#[inline(always)]
fn window<const N: usize>(s: &[f64], at: usize) -> &[f64; N] {
    s[at..at + N].try_into().expect("N values")
}

/// Runs `$group::<N>(o)` over `o = 0 .. $n` in groups of `$widths` (the last width 1), each
/// group's outputs appended by `$push`.
macro_rules! groups {
    ($n:expr, [$($w:literal),*], |$o:ident, $wid:ident| $body:block) => {{
        let n = $n;
        let mut $o = 0;
        groups!(@each n, $o, $wid, $body, $($w),*);
    }};
    (@each $n:ident, $o:ident, $wid:ident, $body:block, $first:literal $(, $rest:literal)*) => {
        {
            const $wid: usize = $first;
            while $o + $wid <= $n {
                $body
                $o += $wid;
            }
        }
        groups!(@each $n, $o, $wid, $body $(, $rest)*);
    };
    (@each $n:ident, $o:ident, $wid:ident, $body:block) => {};
}

#[inline(always)]
fn analysis1_group<const N: usize>(o: usize, u: &[f64], v: &[f64], a: &[f64], b: &[f64]) -> [f64; N] {
    let q = a.len();
    let (u, v, b) = (&u[o..o + N + q - 1], &v[o..o + N + q - 1], &b[..q]);
    let mut s = [0.0f64; N];
    for r in 0..q {
        let (ur, vr) = (window::<N>(u, r), window::<N>(v, r));
        let (ar, br) = (a[r], b[r]);
        for k in 0..N {
            s[k] += ar * ur[k] + br * vr[k];
        }
    }
    s
}

/// Analysis of one band: appends `n` outputs `Σ_r (a[r]·u[o+r] + b[r]·v[o+r])` to `out`.
/// `u` and `v` hold at least `n + a.len() − 1` values.
#[inline(always)]
pub(crate) fn analysis1(n: usize, u: &[f64], v: &[f64], a: &[f64], b: &[f64], out: &mut Vec<f64>) {
    groups!(n, [16, 4, 1], |o, N| {
        out.extend_from_slice(&analysis1_group::<N>(o, u, v, a, b));
    });
}

#[inline(always)]
fn analysis2_group<const N: usize>(
    o: usize,
    u: &[f64],
    v: &[f64],
    (a, b): (&[f64], &[f64]),
    (c, d): (&[f64], &[f64]),
) -> ([f64; N], [f64; N]) {
    let q = a.len();
    let (u, v, b, c, d) = (&u[o..o + N + q - 1], &v[o..o + N + q - 1], &b[..q], &c[..q], &d[..q]);
    let mut sa = [0.0f64; N];
    let mut sd = [0.0f64; N];
    for r in 0..q {
        let (ur, vr) = (window::<N>(u, r), window::<N>(v, r));
        let (ar, br, cr, dr) = (a[r], b[r], c[r], d[r]);
        for k in 0..N {
            sa[k] += ar * ur[k] + br * vr[k];
            sd[k] += cr * ur[k] + dr * vr[k];
        }
    }
    (sa, sd)
}

/// Analysis of both bands from the same inputs: appends `n` outputs of taps `(a, b)` to `ca` and
/// of taps `(c, d)` to `cd`, each as [`analysis1`] computes them.
#[inline(always)]
pub(crate) fn analysis2(
    n: usize,
    u: &[f64],
    v: &[f64],
    lo: (&[f64], &[f64]),
    hi: (&[f64], &[f64]),
    ca: &mut Vec<f64>,
    cd: &mut Vec<f64>,
) {
    groups!(n, [8, 4, 1], |o, N| {
        let (sa, sd) = analysis2_group::<N>(o, u, v, lo, hi);
        ca.extend_from_slice(&sa);
        cd.extend_from_slice(&sd);
    });
}

#[inline(always)]
fn synthesis1_group<const N: usize>(
    t: usize,
    (ce, co): (&[f64], &[f64]),
    (ge, go): (&[f64], &[f64]),
) -> ([f64; N], [f64; N]) {
    let q = ge.len();
    let (ce, co, go) = (&ce[t..t + N + q - 1], &co[t..t + N + q - 1], &go[..q]);
    let mut se = [0.0f64; N];
    let mut so = [0.0f64; N];
    for r in 0..q {
        let (er, or) = (window::<N>(ce, r), window::<N>(co, r));
        let (gr, hr) = (ge[r], go[r]);
        for k in 0..N {
            se[k] += gr * er[k];
            so[k] += hr * or[k];
        }
    }
    (se, so)
}

/// Synthesis from the approximation alone: appends `2n` samples to `out`, sample `2t` being
/// `Σ_r ge[r]·ce[t+r]` and sample `2t+1` being `Σ_r go[r]·co[t+r]`.
#[inline(always)]
pub(crate) fn synthesis1(n: usize, c: (&[f64], &[f64]), g: (&[f64], &[f64]), out: &mut Vec<f64>) {
    groups!(n, [16, 4, 1], |t, N| {
        let (se, so) = synthesis1_group::<N>(t, c, g);
        push_interleaved(out, &se, &so);
    });
}

#[inline(always)]
fn synthesis2_group<const N: usize>(
    t: usize,
    (ce, co): (&[f64], &[f64]),
    (de, d_o): (&[f64], &[f64]),
    (ge, go): (&[f64], &[f64]),
    (he, ho): (&[f64], &[f64]),
) -> ([f64; N], [f64; N]) {
    let q = ge.len();
    let m = N + q - 1;
    let (ce, co, de, d_o) = (&ce[t..t + m], &co[t..t + m], &de[t..t + m], &d_o[t..t + m]);
    let (go, he, ho) = (&go[..q], &he[..q], &ho[..q]);
    let mut se = [0.0f64; N];
    let mut so = [0.0f64; N];
    for r in 0..q {
        let (cer, cor) = (window::<N>(ce, r), window::<N>(co, r));
        let (der, dor) = (window::<N>(de, r), window::<N>(d_o, r));
        let (ger, gor, her, hor) = (ge[r], go[r], he[r], ho[r]);
        for k in 0..N {
            se[k] += ger * cer[k] + her * der[k];
            so[k] += gor * cor[k] + hor * dor[k];
        }
    }
    (se, so)
}

/// Synthesis from approximation and details: appends `2n` samples to `out`, sample `2t` being
/// `Σ_r (ge[r]·ce[t+r] + he[r]·de[t+r])` and sample `2t+1` being
/// `Σ_r (go[r]·co[t+r] + ho[r]·do[t+r])`.
#[inline(always)]
pub(crate) fn synthesis2(
    n: usize,
    c: (&[f64], &[f64]),
    d: (&[f64], &[f64]),
    g: (&[f64], &[f64]),
    h: (&[f64], &[f64]),
    out: &mut Vec<f64>,
) {
    groups!(n, [8, 4, 1], |t, N| {
        let (se, so) = synthesis2_group::<N>(t, c, d, g, h);
        push_interleaved(out, &se, &so);
    });
}

#[inline(always)]
fn push_interleaved<const N: usize>(out: &mut Vec<f64>, e: &[f64; N], o: &[f64; N]) {
    let mut y = [[0.0; 2]; N];
    for k in 0..N {
        y[k] = [e[k], o[k]];
    }
    out.extend_from_slice(y.as_flattened());
}

/// Splits `x[base ..]` into its even and odd samples: `u[i] = x[base + 2i]`,
/// `v[i] = x[base + 2i + 1]` for `i < u.len()` (`v` as long as `u`).
#[inline(always)]
pub(crate) fn deinterleave(x: &[f64], base: usize, u: &mut [f64], v: &mut [f64]) {
    let x = &x[base..base + 2 * u.len()];
    let v = &mut v[..u.len()];
    for ((p, e), o) in x.chunks_exact(2).zip(u.iter_mut()).zip(v.iter_mut()) {
        *e = p[0];
        *o = p[1];
    }
}
