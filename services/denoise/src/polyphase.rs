//! The inner loops of the transforms: decimated correlations (analysis) and their transposes
//! (synthesis) in polyphase form.
//!
//! Every output is one sum, started from `0.0` and accumulated tap by tap in the order
//! `r = 0, 1, …`; each term is `a[r]·u[o+r] + b[r]·v[o+r]` (two-band sums) or `a[r]·u[o+r]`
//! (one band). The loops below compute [`W`] outputs at a time with their partial sums held in
//! registers, so the compiler vectorises across outputs, never inside one sum: each output sees
//! the same operations in the same order whatever the vector width, and Rust never contracts a
//! multiply and an add into an FMA. The results are therefore the same to the bit on every
//! target and in the AVX2 build ([`crate::dwt`] selects it at run time).
//!
//! Outputs are appended to `Vec`s whose capacity the callers reserve, so no buffer is zeroed
//! before it is written.

/// Outputs computed together: two AVX2 registers, four SSE2 ones.
pub(crate) const W: usize = 8;

#[inline(always)]
fn window(s: &[f64], at: usize) -> &[f64; W] {
    s[at..at + W].try_into().expect("W values")
}

/// Analysis of one band: appends `n` outputs `Σ_r (a[r]·u[o+r] + b[r]·v[o+r])` to `out`.
/// `u` and `v` hold at least `n + a.len() − 1` values.
#[inline(always)]
pub(crate) fn analysis1(n: usize, u: &[f64], v: &[f64], a: &[f64], b: &[f64], out: &mut Vec<f64>) {
    let q = a.len();
    let (u, v, b) = (&u[..n + q - 1], &v[..n + q - 1], &b[..q]);
    let mut o = 0;
    while o + W <= n {
        let mut s = [0.0f64; W];
        for r in 0..q {
            let (ur, vr) = (window(u, o + r), window(v, o + r));
            let (ar, br) = (a[r], b[r]);
            for k in 0..W {
                s[k] += ar * ur[k] + br * vr[k];
            }
        }
        out.extend_from_slice(&s);
        o += W;
    }
    for o in o..n {
        let mut s = 0.0f64;
        for r in 0..q {
            s += a[r] * u[o + r] + b[r] * v[o + r];
        }
        out.push(s);
    }
}

/// Analysis of both bands from the same inputs: appends `n` outputs of taps `(a, b)` to `ca` and
/// of taps `(c, d)` to `cd`, each as [`analysis1`] computes them.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn analysis2(
    n: usize,
    u: &[f64],
    v: &[f64],
    (a, b): (&[f64], &[f64]),
    (c, d): (&[f64], &[f64]),
    ca: &mut Vec<f64>,
    cd: &mut Vec<f64>,
) {
    let q = a.len();
    let (u, v, b, c, d) = (&u[..n + q - 1], &v[..n + q - 1], &b[..q], &c[..q], &d[..q]);
    let mut o = 0;
    while o + W <= n {
        let mut sa = [0.0f64; W];
        let mut sd = [0.0f64; W];
        for r in 0..q {
            let (ur, vr) = (window(u, o + r), window(v, o + r));
            let (ar, br, cr, dr) = (a[r], b[r], c[r], d[r]);
            for k in 0..W {
                sa[k] += ar * ur[k] + br * vr[k];
                sd[k] += cr * ur[k] + dr * vr[k];
            }
        }
        ca.extend_from_slice(&sa);
        cd.extend_from_slice(&sd);
        o += W;
    }
    for o in o..n {
        let (mut sa, mut sd) = (0.0f64, 0.0f64);
        for r in 0..q {
            sa += a[r] * u[o + r] + b[r] * v[o + r];
            sd += c[r] * u[o + r] + d[r] * v[o + r];
        }
        ca.push(sa);
        cd.push(sd);
    }
}

/// Synthesis from the approximation alone: appends `2n` samples to `out`, sample `2t` being
/// `Σ_r ge[r]·ce[t+r]` and sample `2t+1` being `Σ_r go[r]·co[t+r]`.
#[inline(always)]
pub(crate) fn synthesis1(
    n: usize,
    (ce, co): (&[f64], &[f64]),
    (ge, go): (&[f64], &[f64]),
    out: &mut Vec<f64>,
) {
    let q = ge.len();
    let (ce, co, go) = (&ce[..n + q - 1], &co[..n + q - 1], &go[..q]);
    let mut t = 0;
    while t + W <= n {
        let mut se = [0.0f64; W];
        let mut so = [0.0f64; W];
        for r in 0..q {
            let (er, or) = (window(ce, t + r), window(co, t + r));
            let (gr, hr) = (ge[r], go[r]);
            for k in 0..W {
                se[k] += gr * er[k];
                so[k] += hr * or[k];
            }
        }
        out.extend_from_slice(&interleave(&se, &so));
        t += W;
    }
    for t in t..n {
        let (mut se, mut so) = (0.0f64, 0.0f64);
        for r in 0..q {
            se += ge[r] * ce[t + r];
            so += go[r] * co[t + r];
        }
        out.push(se);
        out.push(so);
    }
}

/// Synthesis from approximation and details: appends `2n` samples to `out`, sample `2t` being
/// `Σ_r (ge[r]·ce[t+r] + he[r]·de[t+r])` and sample `2t+1` being
/// `Σ_r (go[r]·co[t+r] + ho[r]·do[t+r])`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn synthesis2(
    n: usize,
    (ce, co): (&[f64], &[f64]),
    (de, d_o): (&[f64], &[f64]),
    (ge, go): (&[f64], &[f64]),
    (he, ho): (&[f64], &[f64]),
    out: &mut Vec<f64>,
) {
    let q = ge.len();
    let m = n + q - 1;
    let (ce, co, de, d_o) = (&ce[..m], &co[..m], &de[..m], &d_o[..m]);
    let (go, he, ho) = (&go[..q], &he[..q], &ho[..q]);
    let mut t = 0;
    while t + W <= n {
        let mut se = [0.0f64; W];
        let mut so = [0.0f64; W];
        for r in 0..q {
            let (cer, cor) = (window(ce, t + r), window(co, t + r));
            let (der, dor) = (window(de, t + r), window(d_o, t + r));
            let (ger, gor, her, hor) = (ge[r], go[r], he[r], ho[r]);
            for k in 0..W {
                se[k] += ger * cer[k] + her * der[k];
                so[k] += gor * cor[k] + hor * dor[k];
            }
        }
        out.extend_from_slice(&interleave(&se, &so));
        t += W;
    }
    for t in t..n {
        let (mut se, mut so) = (0.0f64, 0.0f64);
        for r in 0..q {
            se += ge[r] * ce[t + r] + he[r] * de[t + r];
            so += go[r] * co[t + r] + ho[r] * d_o[t + r];
        }
        out.push(se);
        out.push(so);
    }
}

#[inline(always)]
fn interleave(e: &[f64; W], o: &[f64; W]) -> [f64; 2 * W] {
    let mut y = [0.0; 2 * W];
    for k in 0..W {
        y[2 * k] = e[k];
        y[2 * k + 1] = o[k];
    }
    y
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
