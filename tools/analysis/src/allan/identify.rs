//! Noise-term identification from an Allan curve (SPEC §5 table, chapter §3.8.2 / 3.9,
//! IEEE Std 952 annex C): a joint non-negative weighted least-squares fit of every term, and
//! line readings of single terms that are reported only where they cannot mislead.
//!
//! | term | σ²(τ) | slope of σ | read at |
//! |---|---|---|---|
//! | Q quantization | 3Q²/τ² | −1 | σ(√3 s) = Q |
//! | N angle/velocity random walk | N²/τ | −½ | σ(1 s) = N |
//! | B bias instability | (2 ln 2/π) B² (eq. 3.24 for τ ≫ 1/f0) | 0 | σ_min = 0.664 B |
//! | K rate random walk | K²τ/3 | +½ | σ(3 s) = K |
//! | R rate ramp | R²τ²/2 | +1 | σ(√2 s) = R |
//! | sinusoid Ω0 at f | Ω0² sin⁴(πfτ)/(πfτ)² (eq. 3.25) | peaks, −1 between | (fit only) |
//!
//! **Fit ([`fit`]).** σ²(τ_i) = Σ_j c_j f_j(τ_i) with c = (Q², N², B², K², R², Ω0²) ≥ 0,
//! weighted by the variance of σ̂²: sd(σ̂²) = 2·err·σ², err from eq. 3.28, σ² from the model of
//! the previous pass (the first pass uses the measured σ̂², which would bias low; five passes of
//! reweighting remove that). B's basis is the exact bias-instability curve of eq. 3.24,
//! `(2B²/π)[ln 2 − sin³x (sin x + 4x cos x)/(2x²) + Ci(2x) − Ci(4x)]`, x = π f0 τ, whose
//! cut-off f0 is searched on a log grid (4 per decade) together with the plateau (f0 → ∞, the
//! IEEE 952 form); the sinusoid's frequency f likewise (6 per decade, 0.2/τ_max … 0.25/τ_min, so that its
//! first peak lies on the curve).
//! A finite f0 is kept only if it lowers the weighted residual sum of squares by more than 4,
//! the sinusoid only by more than 9 (its amplitude and frequency), both in units of the
//! plateau-only fit's χ²/dof where that exceeds 1. For fixed f0 and f the
//! problem is linear with six non-negative unknowns: it is solved exactly by trying every subset
//! of free terms (the best feasible subset solution, what Lawson–Hanson converges to).
//! Reported uncertainties come from the inverse of the normal matrix at the chosen f0 and f and
//! ignore the correlation of overlapping-ADEV points at neighbouring τ: they are optimistic, by
//! about a factor 2 on an octave grid (the readings' agreement test allows for that).
//!
//! **Line readings ([`identify`]).** Local log-log slopes are taken between curve points at
//! least a factor 1.9 apart in τ (the octave grid as it is; denser grids are thinned to it). A
//! segment matches slope s when `|slope − s| ≤ tol`, `tol = clamp(2·sd, 0.1, 0.25)`, `sd` the
//! segment slope's standard deviation from the eq. 3.28 errors. A term is a candidate on the
//! longest run of consecutive matching segments; within it, the reading uses the longest window
//! of points (ties: the smallest uncertainty) that passes every test below, or the term is
//! "not identifiable" with the reason of the first failing test:
//! 1. **two octaves**: the window spans τ_hi/τ_lo ≥ 3.8 (two octave segments);
//! 2. **separation**: the window's weighted regression slope ŝ (sd from eq. 3.28) satisfies
//!    `|ŝ − s| + 3 sd < 0.5`: its 3σ interval excludes the neighbouring terms' slopes s ± ½;
//! 3. **straightness**: the curvature of a weighted quadratic in ln τ is within 3σ of zero
//!    (a V-shaped minimum between a falling and a rising term is not a plateau);
//! 4. **no correlated hump**: a rising window (K, R, B) does not lie below a significant interior
//!    maximum of the curve (a Gauss–Markov or sinusoidal hump rises like K before it falls), a
//!    falling window (Q, N) does not start at or after one (it falls like N after the peak);
//! 5. **agreement with the fit**: the fit has the term, and
//!    `|reading − fit| ≤ 2·√(σ_reading² + σ_fit²)`, σ_fit the fit's σ × 2 (point correlation)
//!    × √max(1, χ²/dof);
//! 6. **dominance**: in the fit, the term makes at least half of σ² over the window (mean over
//!    its points): a line on the flank where two other terms cross is not this term;
//! 7. **Q only, dither**: the white noise per sample (fit N·√τ0) is at least half the step
//!    √12·Q. Below that nothing dithers the quantizer, its error follows the input (a sawtooth
//!    for a constant rate), and the −1 line does not give the step: for a step 20× the noise
//!    and a rate of 1/3 step per sample the line reads 15 % high with a 4 % error bar. So Q is
//!    never read off a record without white noise.
//!
//! The value is the line of slope s through the window's points (weights 1/err²) at the reading
//! τ (`extrapolated` if that lies outside the window; B: the minimum / 0.664). Its relative
//! uncertainty [`Reading::rel_err`] combines (root sum of squares) the statistical part, eq. 3.28
//! at the window point nearest the reading τ ([`Reading::rel_err_statistical`]), and the
//! region's part ([`Reading::rel_err_region`]): the largest deviation of a window point's own
//! reading from the line, plus the lever of the slope's uncertainty `(|ŝ − s| + sd)·|ln(τ_r/τ_w)|`
//! when extrapolated to τ_r from the nearest window end τ_w.
//!
//! NOT done: exponentially correlated (Gauss–Markov) terms in the fit (their humps only block
//! readings), flicker-noise shapes other than eq. 3.24, confidence intervals from equivalent
//! degrees of freedom.

use super::{AllanCurve, AllanPoint};

/// The five noise terms of IEEE Std 952, in order of rising slope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Term {
    /// Q: angle (velocity) quantization.
    Quantization,
    /// N: angle (velocity) random walk.
    RandomWalk,
    /// B: bias instability.
    BiasInstability,
    /// K: rate (acceleration) random walk.
    RateRandomWalk,
    /// R: rate ramp.
    RateRamp,
}

/// sqrt(2 ln 2 / π) ≈ 0.664: σ at the bias-instability plateau per unit B.
pub const BIAS_PLATEAU: f64 = 0.664_282_470_267_960_1;
/// Smallest slope tolerance of a line reading (precise curve).
pub const SLOPE_TOLERANCE_MIN: f64 = 0.1;
/// Largest slope tolerance: half the spacing between the terms' slopes.
pub const SLOPE_TOLERANCE_MAX: f64 = 0.25;
const MIN_SEGMENTS: usize = 2;
const THIN_RATIO: f64 = 1.9;

impl Term {
    pub const ALL: [Term; 5] =
        [Term::Quantization, Term::RandomWalk, Term::BiasInstability, Term::RateRandomWalk, Term::RateRamp];

    /// The one-letter symbol (Q, N, B, K, R).
    pub fn symbol(self) -> &'static str {
        match self {
            Term::Quantization => "Q",
            Term::RandomWalk => "N",
            Term::BiasInstability => "B",
            Term::RateRandomWalk => "K",
            Term::RateRamp => "R",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Term::Quantization => "quantization",
            Term::RandomWalk => "random walk",
            Term::BiasInstability => "bias instability",
            Term::RateRandomWalk => "rate random walk",
            Term::RateRamp => "rate ramp",
        }
    }

    /// Log-log slope of σ(τ).
    pub fn slope(self) -> f64 {
        match self {
            Term::Quantization => -1.0,
            Term::RandomWalk => -0.5,
            Term::BiasInstability => 0.0,
            Term::RateRandomWalk => 0.5,
            Term::RateRamp => 1.0,
        }
    }

    /// The τ at which IEEE Std 952 reads the coefficient off the line (B: at the minimum).
    pub fn reading_tau_s(self) -> Option<f64> {
        match self {
            Term::Quantization => Some(3f64.sqrt()),
            Term::RandomWalk => Some(1.0),
            Term::BiasInstability => None,
            Term::RateRandomWalk => Some(3.0),
            Term::RateRamp => Some(2f64.sqrt()),
        }
    }

    /// f(τ) in σ²(τ) = coefficient² · f(τ).
    pub fn basis(self, tau_s: f64) -> f64 {
        match self {
            Term::Quantization => 3.0 / (tau_s * tau_s),
            Term::RandomWalk => 1.0 / tau_s,
            Term::BiasInstability => BIAS_PLATEAU * BIAS_PLATEAU,
            Term::RateRandomWalk => tau_s / 3.0,
            Term::RateRamp => tau_s * tau_s / 2.0,
        }
    }

    /// σ(τ) of this term alone with coefficient `c`.
    pub fn sigma(self, c: f64, tau_s: f64) -> f64 {
        c * self.basis(tau_s).sqrt()
    }
}

/// One IEEE Std 952 line reading.
#[derive(Debug, Clone, PartialEq)]
pub struct Reading {
    pub term: Term,
    /// The coefficient, SI; `None`: not identifiable (see `note`).
    pub value: Option<f64>,
    /// τ range of the points used, s.
    pub region_tau_s: Option<(f64, f64)>,
    /// Number of curve points used.
    pub points: usize,
    /// Relative 1σ uncertainty of the reading: [`Self::rel_err_statistical`] and
    /// [`Self::rel_err_region`] combined (root sum of squares).
    pub rel_err: Option<f64>,
    /// Eq. 3.28 at the used point nearest the reading τ.
    pub rel_err_statistical: Option<f64>,
    /// The region's part: spread of the points' own readings about the line, and the slope's
    /// lever when extrapolated (see the module docs).
    pub rel_err_region: Option<f64>,
    /// The reading τ lies outside the region (the line was extended to it).
    pub extrapolated: bool,
    /// Why not identifiable, or a caveat.
    pub note: String,
}

impl Reading {
    fn none(term: Term, note: impl Into<String>) -> Self {
        Reading {
            term,
            value: None,
            region_tau_s: None,
            points: 0,
            rel_err: None,
            rel_err_statistical: None,
            rel_err_region: None,
            extrapolated: false,
            note: note.into(),
        }
    }
}

/// The five line readings of a curve, in [`Term::ALL`] order.
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    pub readings: Vec<Reading>,
}

impl Identification {
    pub fn get(&self, term: Term) -> &Reading {
        self.readings.iter().find(|r| r.term == term).expect("all five terms are present")
    }
    /// The coefficient of `term`, SI, if identifiable.
    pub fn value(&self, term: Term) -> Option<f64> {
        self.get(term).value
    }
}

/// Indices of the points with σ > 0, thinned so that consecutive ones are ≥ 1.9× apart in τ.
fn thinned(points: &[AllanPoint]) -> Vec<usize> {
    let mut out: Vec<usize> = Vec::new();
    for (i, p) in points.iter().enumerate() {
        if !(p.adev > 0.0 && p.adev.is_finite()) {
            continue;
        }
        match out.last() {
            Some(&j) if p.tau_s < THIN_RATIO * points[j].tau_s => {}
            _ => out.push(i),
        }
    }
    out
}

#[derive(Debug, Clone, Copy)]
struct Segment {
    /// Positions in the thinned index list of the end points (b = a + 1).
    a: usize,
    slope: f64,
    tol: f64,
}

fn segments(points: &[AllanPoint], idx: &[usize]) -> Vec<Segment> {
    idx.windows(2)
        .enumerate()
        .map(|(a, w)| {
            let (p, q) = (&points[w[0]], &points[w[1]]);
            let dl = (q.tau_s / p.tau_s).ln();
            let slope = (q.adev / p.adev).ln() / dl;
            let sd = (p.err * p.err + q.err * q.err).sqrt() / dl;
            Segment { a, slope, tol: (2.0 * sd).clamp(SLOPE_TOLERANCE_MIN, SLOPE_TOLERANCE_MAX) }
        })
        .collect()
}

fn matches(seg: &Segment, slope: f64) -> bool {
    (seg.slope - slope).abs() <= seg.tol
}

/// The longest run (≥ MIN_SEGMENTS) of consecutive segments matching `slope`; ties: earliest.
/// Returned as a range of segment indices.
fn best_run(segs: &[Segment], slope: f64) -> Option<(usize, usize)> {
    let mut best: Option<(usize, usize)> = None;
    let mut i = 0;
    while i < segs.len() {
        if matches(&segs[i], slope) {
            let start = i;
            while i < segs.len() && matches(&segs[i], slope) {
                i += 1;
            }
            if i - start >= MIN_SEGMENTS && best.is_none_or(|(s, e)| i - start > e - s) {
                best = Some((start, i));
            }
        } else {
            i += 1;
        }
    }
    best
}

/// Weighted (1/err²) least squares of ln σ on ln τ: slope and its standard deviation.
fn regression_slope(pts: &[&AllanPoint]) -> (f64, f64) {
    let (mut sw, mut sx, mut sxx, mut sy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for p in pts {
        let (w, x, y) = (1.0 / (p.err * p.err), p.tau_s.ln(), p.adev.ln());
        sw += w;
        sx += w * x;
        sxx += w * x * x;
        sy += w * y;
        sxy += w * x * y;
    }
    let det = sw * sxx - sx * sx;
    ((sw * sxy - sx * sy) / det, (sw / det).sqrt())
}

/// Weighted quadratic in ln τ (centred): the curvature coefficient and its standard deviation.
fn curvature(pts: &[&AllanPoint]) -> (f64, f64) {
    let xm = pts.iter().map(|p| p.tau_s.ln()).sum::<f64>() / pts.len() as f64;
    let mut g = [[0.0f64; 3]; 3];
    let mut h = [0.0f64; 3];
    for p in pts {
        let (w, x, y) = (1.0 / (p.err * p.err), p.tau_s.ln() - xm, p.adev.ln());
        let f = [1.0, x, x * x];
        for i in 0..3 {
            h[i] += w * f[i] * y;
            for j in 0..3 {
                g[i][j] += w * f[i] * f[j];
            }
        }
    }
    let Some(inv) = invert3(&g) else { return (0.0, f64::INFINITY) };
    let c = (0..3).map(|j| inv[2][j] * h[j]).sum::<f64>();
    (c, inv[2][2].max(0.0).sqrt())
}

fn invert3(g: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let others = |k: usize| match k {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let cofactor = |r: usize, c: usize| {
        let ((r0, r1), (c0, c1)) = (others(r), others(c));
        let minor = g[r0][c0] * g[r1][c1] - g[r0][c1] * g[r1][c0];
        if (r + c).is_multiple_of(2) { minor } else { -minor }
    };
    let det: f64 = (0..3).map(|c| g[0][c] * cofactor(0, c)).sum();
    let scale = (g[0][0] * g[1][1] * g[2][2]).abs();
    if det.abs() <= 1e-14 * scale || det.is_nan() {
        return None;
    }
    Some(std::array::from_fn(|i| std::array::from_fn(|j| cofactor(j, i) / det)))
}

/// τ of the significant interior maxima of the curve: a local maximum of the thinned curve
/// that stands above some point on each side by more than 3 combined eq. 3.28 errors.
fn humps(points: &[AllanPoint], idx: &[usize]) -> Vec<f64> {
    let z = |i: usize, j: usize| {
        let (p, q) = (&points[i], &points[j]);
        (p.adev / q.adev).ln() / (p.err * p.err + q.err * q.err).sqrt()
    };
    (1..idx.len().saturating_sub(1))
        .filter(|&k| {
            let (i, prev, next) = (idx[k], idx[k - 1], idx[k + 1]);
            points[i].adev >= points[prev].adev
                && points[i].adev >= points[next].adev
                && idx[..k].iter().any(|&j| z(i, j) > 3.0)
                && idx[k + 1..].iter().any(|&j| z(i, j) > 3.0)
        })
        .map(|k| points[idx[k]].tau_s)
        .collect()
}

/// A candidate window of a reading and what its tests found.
struct Window {
    /// Positions in the thinned index list, inclusive.
    lo: usize,
    hi: usize,
    value: f64,
    rel_stat: f64,
    rel_region: f64,
    extrapolated: bool,
}

impl Window {
    fn rel(&self) -> f64 {
        self.rel_stat.hypot(self.rel_region)
    }
}

/// The fit's σ of `term` as the agreement test uses it (see the module docs), or `None` if the
/// fit does not have the term.
fn fit_sigma(f: &NoiseFit, term: Term) -> Option<(f64, f64)> {
    let t = f.get(term);
    let std = t.std.filter(|_| t.value > 0.0)?;
    Some((t.value, 2.0 * std * f.chi2_per_dof.max(1.0).sqrt()))
}

/// Evaluates the window `lo..=hi` (thinned positions) for `term`; `Err` carries the reason.
fn window(
    points: &[AllanPoint],
    idx: &[usize],
    term: Term,
    (lo, hi): (usize, usize),
    hump_taus: &[f64],
    imin: Option<usize>,
) -> Result<Window, String> {
    let s = term.slope();
    let pts: Vec<&AllanPoint> = idx[lo..=hi].iter().map(|&i| &points[i]).collect();
    let (t_lo, t_hi) = (pts[0].tau_s, pts[pts.len() - 1].tau_s);
    if t_hi / t_lo < 3.8 {
        return Err(format!("the slope {s:+} holds over less than two octaves"));
    }
    let (b, sd) = regression_slope(&pts);
    if (b - s).abs() + 3.0 * sd >= 0.5 {
        return Err(format!(
            "the region's slope {b:+.2} ± {sd:.2} (eq. 3.28) cannot be told apart from the neighbouring terms' {:+} / {:+} at 3σ",
            s - 0.5,
            s + 0.5
        ));
    }
    let (c, sd_c) = curvature(&pts);
    if pts.len() >= 4 && c.abs() > 3.0 * sd_c {
        return Err(format!(
            "the curve bends over the region (curvature {c:+.3} ± {sd_c:.3}): no single line"
        ));
    }
    if let Some(&h) = hump_taus.iter().find(|&&h| if s >= 0.0 { t_hi <= h } else { t_lo >= h }) {
        return Err(if s >= 0.0 {
            format!(
                "the curve rises into a maximum at τ = {h:.4} s: a correlated (Gauss–Markov) or sinusoidal term, not this one"
            )
        } else {
            format!(
                "the curve falls from a maximum at τ = {h:.4} s: the tail of a correlated (Gauss–Markov) or sinusoidal term, not this one"
            )
        });
    }
    let (value, rel_stat, rel_region, extrapolated) = match (term.reading_tau_s(), imin) {
        (None, Some(imin)) => {
            let pmin = &points[imin];
            let spread = pts.iter().map(|p| (p.adev / pmin.adev).ln().abs()).fold(0.0, f64::max);
            (pmin.adev / BIAS_PLATEAU, pmin.err, spread, false)
        }
        (Some(tau_r), _) => {
            let (mut sw, mut swy) = (0.0, 0.0);
            for p in &pts {
                let w = 1.0 / (p.err * p.err);
                sw += w;
                swy += w * (p.adev.ln() - s * p.tau_s.ln());
            }
            let log_c = swy / sw;
            let spread =
                pts.iter().map(|p| (p.adev.ln() - s * p.tau_s.ln() - log_c).abs()).fold(0.0, f64::max);
            let extrapolated = !(t_lo <= tau_r && tau_r <= t_hi);
            let lever = if extrapolated {
                let end = if tau_r < t_lo { t_lo } else { t_hi };
                ((b - s).abs() + sd) * (tau_r / end).ln().abs()
            } else {
                0.0
            };
            let nearest = pts
                .iter()
                .min_by(|p, q| (p.tau_s / tau_r).ln().abs().total_cmp(&(q.tau_s / tau_r).ln().abs()))
                .expect("a window has points");
            ((log_c + s * tau_r.ln()).exp(), nearest.err, spread.hypot(lever), extrapolated)
        }
        (None, None) => unreachable!("a bias window has its minimum"),
    };
    Ok(Window { lo, hi, value, rel_stat, rel_region, extrapolated })
}

/// The best window of `term` inside the thinned positions `run_lo..=run_hi`: the longest that
/// passes the tests (ties: the smallest uncertainty), windows containing `must` only.
fn best_window(
    points: &[AllanPoint],
    idx: &[usize],
    term: Term,
    (run_lo, run_hi): (usize, usize),
    hump_taus: &[f64],
    imin: Option<(usize, usize)>,
) -> Result<Window, String> {
    let mut best: Option<Window> = None;
    let mut first_reason: Option<String> = None;
    for len in (2..=run_hi - run_lo).rev() {
        for lo in run_lo..=run_hi - len {
            let hi = lo + len;
            if let Some((pos, _)) = imin
                && !(lo <= pos && pos <= hi)
            {
                continue;
            }
            match window(points, idx, term, (lo, hi), hump_taus, imin.map(|m| m.1)) {
                Ok(w) => {
                    if best.as_ref().is_none_or(|b| w.rel() < b.rel()) {
                        best = Some(w);
                    }
                }
                Err(e) => {
                    first_reason.get_or_insert(e);
                }
            }
        }
        if best.is_some() {
            break;
        }
    }
    best.ok_or_else(|| first_reason.unwrap_or_else(|| "no window of two octaves".to_owned()))
}

fn reading(points: &[AllanPoint], idx: &[usize], segs: &[Segment], term: Term, f: &NoiseFit) -> Reading {
    let s = term.slope();
    let hump_taus = humps(points, idx);
    let (run, imin) = if term == Term::BiasInstability {
        let Some(kmin) = (0..idx.len()).min_by(|&a, &b| points[idx[a]].adev.total_cmp(&points[idx[b]].adev))
        else {
            return Reading::none(term, "the curve is zero");
        };
        if kmin + 1 == idx.len() {
            return Reading::none(term, "σ still falls at the longest τ: no minimum in the record");
        }
        if kmin == 0 {
            return Reading::none(term, "the minimum is at the shortest τ");
        }
        let flat = |k: usize| matches(&segs[k], 0.0);
        // Segments k join thinned positions k and k + 1.
        let (mut lo, mut hi) = (kmin, kmin);
        while lo > 0 && flat(lo - 1) {
            lo -= 1;
        }
        while hi < segs.len() && flat(hi) {
            hi += 1;
        }
        if hi - lo < MIN_SEGMENTS {
            return Reading::none(
                term,
                "no flat region (slope 0 within tolerance) of two octaves at the minimum",
            );
        }
        ((lo, hi), Some((kmin, idx[kmin])))
    } else {
        let Some((start, end)) = best_run(segs, s) else {
            return Reading::none(
                term,
                format!("no run of {MIN_SEGMENTS}+ octave segments with slope {s:+} (within tolerance)"),
            );
        };
        ((segs[start].a, segs[end - 1].a + 1), None)
    };
    let w = match best_window(points, idx, term, run, &hump_taus, imin) {
        Ok(w) => w,
        Err(reason) => return Reading::none(term, reason),
    };
    let Some((fv, fs)) = fit_sigma(f, term) else {
        return Reading::none(
            term,
            format!(
                "a line of slope {s:+} shows, but the joint fit does not need the term: another term's flank"
            ),
        );
    };
    // The term dominates the fitted model over the window (on average over its points).
    let wpts: Vec<&AllanPoint> = idx[w.lo..=w.hi].iter().map(|&i| &points[i]).collect();
    let share = wpts.iter().map(|p| (f.term_sigma(term, p.tau_s) / f.sigma(p.tau_s)).powi(2)).sum::<f64>()
        / wpts.len() as f64;
    if share < 0.5 {
        return Reading::none(
            term,
            format!(
                "a line of slope {s:+} shows, but in the joint fit the term makes only {:.0}% of σ² there: other terms' flanks",
                100.0 * share
            ),
        );
    }
    // Quantization: the error of a quantizer is white (what Q describes) only if noise dithers
    // it, i.e. the white noise per sample is at least half a step (step = √12 Q).
    if term == Term::Quantization {
        let tau0 = 1.0 / curve_rate(points);
        let dither = f.value(Term::RandomWalk) * tau0.sqrt();
        let step = 12f64.sqrt() * w.value;
        if dither < 0.5 * step {
            return Reading::none(
                term,
                format!(
                    "the white noise per sample ({dither:.3e}) is below half the quantization step √12·Q = {step:.3e}: \
                     undithered, the quantization error follows the input and is not white, so the −1 line does not give the step"
                ),
            );
        }
    }
    let sigma_r = w.value * w.rel();
    if (w.value - fv).abs() > 2.0 * sigma_r.hypot(fs) {
        return Reading::none(
            term,
            format!(
                "the line reading {:.4e} ± {:.1}% disagrees with the joint fit {fv:.4e} ± {:.1}% (SI): terms overlap in the region",
                w.value,
                100.0 * w.rel(),
                100.0 * fs / fv
            ),
        );
    }
    let (lo, hi) = (points[idx[w.lo]].tau_s, points[idx[w.hi]].tau_s);
    let note = match (term.reading_tau_s(), imin) {
        (Some(tau_r), _) if w.extrapolated => {
            format!("line of slope {s:+} extended from {lo:.4} .. {hi:.4} s to τ = {tau_r:.4} s")
        }
        (None, Some((_, i))) => format!("σ_min = {:.4e} at τ = {:.4} s", points[i].adev, points[i].tau_s),
        _ => String::new(),
    };
    Reading {
        term,
        value: Some(w.value),
        region_tau_s: Some((lo, hi)),
        points: w.hi - w.lo + 1,
        rel_err: Some(w.rel()),
        rel_err_statistical: Some(w.rel_stat),
        rel_err_region: Some(w.rel_region),
        extrapolated: w.extrapolated,
        note,
    }
}

/// The sample rate of a curve, from its first point (τ = m / rate).
fn curve_rate(points: &[AllanPoint]) -> f64 {
    points.first().map_or(f64::NAN, |p| p.m as f64 / p.tau_s)
}

/// IEEE Std 952 line readings of the five terms against the joint fit of the same curve (see
/// the module docs for the tests a reading must pass).
pub fn identify(curve: &AllanCurve) -> Identification {
    identify_with(curve, &fit(curve))
}

/// [`identify`] with the curve's fit already computed.
pub fn identify_with(curve: &AllanCurve, f: &NoiseFit) -> Identification {
    let idx = thinned(&curve.points);
    let segs = segments(&curve.points, &idx);
    let readings = Term::ALL.iter().map(|&t| reading(&curve.points, &idx, &segs, t, f)).collect();
    Identification { readings }
}

/// One fitted coefficient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitTerm {
    pub term: Term,
    /// The coefficient, SI, ≥ 0 (0: the term is not needed by the data).
    pub value: f64,
    /// Its standard deviation, SI (`None` for a term at the bound 0).
    pub std: Option<f64>,
}

impl FitTerm {
    /// std / value.
    pub fn rel_err(&self) -> Option<f64> {
        self.std.filter(|_| self.value > 0.0).map(|s| s / self.value)
    }
}

/// The fitted sinusoidal term (eq. 3.25).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SineFit {
    /// Amplitude Ω0, SI (the unit of the samples).
    pub amplitude: f64,
    /// Its standard deviation at the chosen frequency, SI.
    pub std: Option<f64>,
    pub frequency_hz: f64,
}

/// The joint weighted NNLS fit.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseFit {
    /// The five IEEE Std 952 terms, in [`Term::ALL`] order.
    pub terms: Vec<FitTerm>,
    /// Cut-off f0 of the bias-instability curve (eq. 3.24); `None`: the plateau (f0 → ∞).
    pub bias_cutoff_hz: Option<f64>,
    /// The sinusoidal term, if the data need it.
    pub sinusoid: Option<SineFit>,
    /// Curve points used (those with σ > 0).
    pub points: usize,
    /// Weighted residual sum of squares per degree of freedom (NaN-free: 0 without dof).
    pub chi2_per_dof: f64,
}

impl NoiseFit {
    pub fn get(&self, term: Term) -> &FitTerm {
        self.terms.iter().find(|t| t.term == term).expect("all five terms are present")
    }
    pub fn value(&self, term: Term) -> f64 {
        self.get(term).value
    }
    /// σ(τ) of one fitted term (B with its cut-off).
    pub fn term_sigma(&self, term: Term, tau_s: f64) -> f64 {
        let c = self.value(term);
        match term {
            Term::BiasInstability => c * bias_basis(self.bias_cutoff_hz, tau_s).sqrt(),
            _ => term.sigma(c, tau_s),
        }
    }
    /// σ(τ) of the fitted sinusoid (0 without one).
    pub fn sine_sigma(&self, tau_s: f64) -> f64 {
        self.sinusoid.map_or(0.0, |s| s.amplitude * sine_basis(s.frequency_hz, tau_s).sqrt())
    }
    /// σ(τ) of the fitted model.
    pub fn sigma(&self, tau_s: f64) -> f64 {
        let terms: f64 = Term::ALL.iter().map(|&t| self.term_sigma(t, tau_s).powi(2)).sum();
        (terms + self.sine_sigma(tau_s).powi(2)).sqrt()
    }
}

const EULER_GAMMA: f64 = 0.577_215_664_901_532_9;

/// Σ_{k≥1} (−1)^k z^{2k} / (2k (2k)!) (so that Ci(z) = γ + ln z + this), for `z ≤ 2`.
fn ci_series(z: f64) -> f64 {
    let (mut t, mut sum) = (1.0f64, 0.0f64);
    for k in 1..60 {
        let kk = 2.0 * k as f64;
        t *= -z * z / ((kk - 1.0) * kk);
        sum += t / kk;
        if t.abs() < 1e-18 * sum.abs().max(1e-300) {
            break;
        }
    }
    sum
}

/// The cosine integral Ci(z), z > 0: the series for z ≤ 2, else the continued fraction of
/// E1(iz) (modified Lentz), both to about machine precision.
pub fn cos_integral(z: f64) -> f64 {
    if z <= 2.0 {
        return EULER_GAMMA + z.ln() + ci_series(z);
    }
    // Complex arithmetic on (re, im).
    let mul = |a: (f64, f64), b: (f64, f64)| (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0);
    let inv = |a: (f64, f64)| {
        let d = a.0 * a.0 + a.1 * a.1;
        (a.0 / d, -a.1 / d)
    };
    let mut b = (1.0, z);
    let mut c = (1e300, 0.0);
    let mut d = inv(b);
    let mut h = d;
    for i in 1..200 {
        let a = -((i * i) as f64);
        b.0 += 2.0;
        d = inv((a * d.0 + b.0, a * d.1 + b.1));
        let ac = mul((a, 0.0), inv(c));
        c = (b.0 + ac.0, b.1 + ac.1);
        let del = mul(c, d);
        h = mul(h, del);
        if (del.0 - 1.0).abs() + del.1.abs() < 1e-16 {
            break;
        }
    }
    h = mul((z.cos(), -z.sin()), h);
    -h.0
}

/// σ²/B² of bias instability with cut-off `f0` (eq. 3.24); `None`: the plateau 2 ln 2/π.
pub fn bias_basis(f0: Option<f64>, tau_s: f64) -> f64 {
    let Some(f0) = f0 else { return BIAS_PLATEAU * BIAS_PLATEAU };
    let x = std::f64::consts::PI * f0 * tau_s;
    // ln 2 + Ci(2x) − Ci(4x), by the difference of the series where both arguments are small
    // (the logarithms cancel exactly).
    let ln2_ci = if 4.0 * x <= 2.0 {
        ci_series(2.0 * x) - ci_series(4.0 * x)
    } else {
        std::f64::consts::LN_2 + cos_integral(2.0 * x) - cos_integral(4.0 * x)
    };
    let s = x.sin();
    let v = 2.0 / std::f64::consts::PI * (ln2_ci - s * s * s * (s + 4.0 * x * x.cos()) / (2.0 * x * x));
    v.max(0.0)
}

/// σ²/Ω0² of a sinusoid of frequency `f` (eq. 3.25).
pub fn sine_basis(f: f64, tau_s: f64) -> f64 {
    let x = std::f64::consts::PI * f * tau_s;
    let s = x.sin();
    (s * s / x).powi(2)
}

const COLS: usize = 6;
/// Penalty (in weighted squared residuals) for a finite cut-off and for the sinusoid.
const CUTOFF_PENALTY: f64 = 4.0;
const SINE_PENALTY: f64 = 9.0;

/// The best feasible subset solution of the normal equations `g x = h` (columns scaled to unit
/// diagonal), `bb` = bᵀb: (x, residual sum of squares, mask). Every subset of the usable
/// columns is solved (by [`SubsetSolver`], the same arithmetic as [`solve_subset`] per mask) and
/// the subsets are compared in mask order; the first with the smallest residual wins.
#[cfg(test)]
fn nnls_normal(g: &[[f64; COLS]; COLS], h: &[f64; COLS], bb: f64, usable: u32) -> ([f64; COLS], f64, u32) {
    let mut solver = SubsetSolver::new(g, h, usable);
    solver.extend(0, 0, 0);
    best_subset(&solver.solutions, h, bb, usable)
}

/// The first subset in mask order with positive coefficients and the smallest residual sum of
/// squares, among the solved ones (`None`: singular); (x, rss, mask), mask 0 if none is better
/// than x = 0.
#[cfg(test)]
fn best_subset(
    solutions: &[Option<[f64; COLS]>; 1 << COLS],
    h: &[f64; COLS],
    bb: f64,
    usable: u32,
) -> ([f64; COLS], f64, u32) {
    best_subset_of(|mask| solutions[mask as usize], h, bb, usable)
}

/// [`best_subset`] with the solution of each mask from `solution`.
#[inline]
fn best_subset_of(
    solution: impl Fn(u32) -> Option<[f64; COLS]>,
    h: &[f64; COLS],
    bb: f64,
    usable: u32,
) -> ([f64; COLS], f64, u32) {
    let mut best = ([0.0; COLS], bb, 0u32);
    for mask in 1u32..(1 << COLS) {
        if mask & !usable != 0 {
            continue;
        }
        if let Some(x) = solution(mask)
            && (0..COLS).all(|j| mask & (1 << j) == 0 || x[j] > 0.0)
        {
            let rss = bb - (0..COLS).map(|j| x[j] * h[j]).sum::<f64>();
            if rss < best.1 {
                best = (x, rss, mask);
            }
        }
    }
    best
}

/// The Cholesky rows and forward substitution of the leading columns of a subset (columns in
/// increasing order): row `i` of both depends only on the first `i + 1` columns.
#[derive(Debug, Clone, Copy)]
struct Factor {
    l: [[f64; COLS]; COLS],
    y: [f64; COLS],
    cols: [usize; COLS],
}

impl Factor {
    const EMPTY: Factor = Factor { l: [[0.0; COLS]; COLS], y: [0.0; COLS], cols: [0; COLS] };

    /// Row `i` (column `cols[i]`) of the factor and of the forward substitution; false if the
    /// block is singular. The operations of [`solve_subset`] for that row, in its order.
    fn add_row(&mut self, g: &[[f64; COLS]; COLS], h: &[f64; COLS], i: usize) -> bool {
        match self.row(g, h, &self.cols, i) {
            Some((row, y)) => {
                (self.l[i], self.y[i]) = (row, y);
                true
            }
            None => false,
        }
    }

    /// Row `i` of the factor and of the forward substitution for the columns `cols` (whose
    /// first `i` are this factor's), computed apart; `None` if the block is singular.
    #[inline(always)]
    fn row(
        &self,
        g: &[[f64; COLS]; COLS],
        h: &[f64; COLS],
        cols: &[usize; COLS],
        i: usize,
    ) -> Option<([f64; COLS], f64)> {
        let mut row = [0.0f64; COLS];
        for j in 0..=i {
            let s: f64 = g[cols[i]][cols[j]]
                - (0..j).map(|t| row[t] * if j == i { row[t] } else { self.l[j][t] }).sum::<f64>();
            if i == j {
                if s <= 1e-12 * g[cols[i]][cols[i]].max(f64::MIN_POSITIVE) {
                    return None;
                }
                row[i] = s.sqrt();
            } else {
                row[j] = s / self.l[j][j];
            }
        }
        let y = (h[cols[i]] - (0..i).map(|t| row[t] * self.y[t]).sum::<f64>()) / row[i];
        Some((row, y))
    }

    /// What [`Factor::add_row`] of row `i` with column `col` and then
    /// [`Factor::back_substitute`] of `i + 1` columns give on a copy of the factor, without the
    /// copy: the new row is kept apart. The same operations in the same order (the same bits);
    /// `None` if the block is singular.
    #[inline]
    fn solve_extended(
        &self,
        g: &[[f64; COLS]; COLS],
        h: &[f64; COLS],
        i: usize,
        col: usize,
    ) -> Option<[f64; COLS]> {
        let mut cols = self.cols;
        cols[i] = col;
        let (row, yi) = self.row(g, h, &cols, i)?;
        Some(back_substitute_with(
            &cols,
            i + 1,
            |r, c| if r == i { row[c] } else { self.l[r][c] },
            |r| if r == i { yi } else { self.y[r] },
        ))
    }

    /// The solution of the first `k` columns, scattered to their places.
    fn back_substitute(&self, k: usize) -> [f64; COLS] {
        back_substitute_with(&self.cols, k, |r, c| self.l[r][c], |r| self.y[r])
    }
}

/// The solution of the first `k` columns `cols` of a factor with entries `l(row, column)` and
/// forward substitution `y(row)`, scattered to the columns' places.
#[inline(always)]
fn back_substitute_with(
    cols: &[usize; COLS],
    k: usize,
    l: impl Fn(usize, usize) -> f64,
    y: impl Fn(usize) -> f64,
) -> [f64; COLS] {
    let mut xs = [0.0; COLS];
    for r in (0..k).rev() {
        xs[r] = (y(r) - (r + 1..k).map(|t| l(t, r) * xs[t]).sum::<f64>()) / l(r, r);
    }
    let mut x = [0.0; COLS];
    for (p, &c) in cols[..k].iter().enumerate() {
        x[c] = xs[p];
    }
    x
}

/// Solves the sub-systems of every subset of the usable columns, walking the subsets as a tree
/// of their sorted column lists: a subset reuses its parent's [`Factor`] rows and adds one; only
/// the back substitution is its own. Each value is computed by the same operations in the same
/// order as [`solve_subset`] computes it for that mask, so the solutions are the same bits; a
/// singular leading block makes that subset and every extension of it singular, as there.
struct SubsetSolver<'a> {
    g: &'a [[f64; COLS]; COLS],
    h: &'a [f64; COLS],
    usable: u32,
    factor: Factor,
    /// The solution of each mask; `None`: singular or not visited (unusable columns).
    solutions: [Option<[f64; COLS]>; 1 << COLS],
    /// The factor of each visited subset without the last column (the sinusoid's), which
    /// [`PassSolver`] extends by that column per candidate frequency.
    factors: [Option<Factor>; 1 << (COLS - 1)],
}

impl<'a> SubsetSolver<'a> {
    fn new(g: &'a [[f64; COLS]; COLS], h: &'a [f64; COLS], usable: u32) -> Self {
        let mut factors = [None; 1 << (COLS - 1)];
        factors[0] = Some(Factor::EMPTY);
        SubsetSolver { g, h, usable, factor: Factor::EMPTY, solutions: [None; 1 << COLS], factors }
    }

    /// Visits every subset `mask ∪ {c, …}` with `c ≥ from`, `mask` holding `k` columns whose
    /// rows are in place.
    fn extend(&mut self, k: usize, mask: u32, from: usize) {
        for c in from..COLS {
            if self.usable & (1 << c) == 0 {
                continue;
            }
            self.factor.cols[k] = c;
            if !self.factor.add_row(self.g, self.h, k) {
                continue;
            }
            let m = mask | (1 << c);
            self.solutions[m as usize] = Some(self.factor.back_substitute(k + 1));
            if let Some(f) = self.factors.get_mut(m as usize) {
                *f = Some(self.factor);
            }
            self.extend(k + 1, m, c + 1);
        }
    }
}

/// Cholesky solve of the sub-system of `mask`; `None` if singular.
fn solve_subset(g: &[[f64; COLS]; COLS], h: &[f64; COLS], mask: u32) -> Option<[f64; COLS]> {
    let mut cols = [0usize; COLS];
    let mut k = 0;
    for j in 0..COLS {
        if mask & (1 << j) != 0 {
            cols[k] = j;
            k += 1;
        }
    }
    let mut l = [[0.0f64; COLS]; COLS];
    for i in 0..k {
        for j in 0..=i {
            let s: f64 = g[cols[i]][cols[j]] - (0..j).map(|t| l[i][t] * l[j][t]).sum::<f64>();
            if i == j {
                if s <= 1e-12 * g[cols[i]][cols[i]].max(f64::MIN_POSITIVE) {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut y = [0.0; COLS];
    for i in 0..k {
        y[i] = (h[cols[i]] - (0..i).map(|t| l[i][t] * y[t]).sum::<f64>()) / l[i][i];
    }
    let mut xs = [0.0; COLS];
    for i in (0..k).rev() {
        xs[i] = (y[i] - (i + 1..k).map(|t| l[t][i] * xs[t]).sum::<f64>()) / l[i][i];
    }
    let mut x = [0.0; COLS];
    for (p, &c) in cols[..k].iter().enumerate() {
        x[c] = xs[p];
    }
    Some(x)
}

/// The inverse of the sub-matrix of `mask` (zero elsewhere).
fn inverse_subset(g: &[[f64; COLS]; COLS], mask: u32) -> [[f64; COLS]; COLS] {
    let mut inv = [[0.0; COLS]; COLS];
    for p in 0..COLS {
        if mask & (1 << p) == 0 {
            continue;
        }
        let mut e = [0.0; COLS];
        e[p] = 1.0;
        if let Some(col) = solve_subset(g, &e, mask) {
            for q in 0..COLS {
                inv[q][p] = col[q];
            }
        }
    }
    inv
}

/// Log grid `10^(k/per_decade)` within `[lo, hi]`.
fn log_grid(lo: f64, hi: f64, per_decade: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo) {
        return Vec::new();
    }
    let (k0, k1) = ((lo.log10() * per_decade).ceil() as i64, (hi.log10() * per_decade).floor() as i64);
    (k0..=k1).map(|k| 10f64.powf(k as f64 / per_decade)).collect()
}

/// One solved candidate of the fit.
struct Solved {
    f0: Option<f64>,
    fs: Option<f64>,
    /// Scaled solution, residual sum of squares, mask, column scales, scaled normal matrix.
    x: [f64; COLS],
    rss: f64,
    mask: u32,
    scale: [f64; COLS],
    g: [[f64; COLS]; COLS],
}

impl Solved {
    /// The residual sum of squares plus the penalties, in units of `chi2` (the plateau-only
    /// fit's χ²/dof, at least 1), so that a poor fit does not buy extra terms cheaply.
    fn penalized(&self, chi2: f64) -> f64 {
        self.rss
            + chi2
                * (if self.f0.is_some() { CUTOFF_PENALTY } else { 0.0 }
                    + if self.fs.is_some() { SINE_PENALTY } else { 0.0 })
    }
    fn coefficients(&self) -> [f64; COLS] {
        std::array::from_fn(|j| if self.scale[j] > 0.0 { self.x[j] / self.scale[j] } else { 0.0 })
    }
}

fn basis_row(tau: f64, f0: Option<f64>, fs: Option<f64>) -> [f64; COLS] {
    [
        Term::Quantization.basis(tau),
        Term::RandomWalk.basis(tau),
        bias_basis(f0, tau),
        Term::RateRandomWalk.basis(tau),
        Term::RateRamp.basis(tau),
        fs.map_or(0.0, |f| sine_basis(f, tau)),
    ]
}

/// The basis values of every point of a fit for each candidate cut-off and sinusoid frequency:
/// they do not change between the passes and candidates of [`fit`], which would otherwise
/// evaluate the cosine integrals of the bias term afresh for every combination.
struct BasisTable {
    f0s: Vec<Option<f64>>,
    fss: Vec<Option<f64>>,
    /// Per point: the quantization, random-walk, rate-random-walk and rate-ramp bases.
    fixed: Vec<[f64; 4]>,
    /// `bias[i][p]`: the bias basis of cut-off `f0s[i]` at point `p`.
    bias: Vec<Vec<f64>>,
    /// `sine[i][p]`: the sinusoid basis of frequency `fss[i]` at point `p` (0 for `None`).
    sine: Vec<Vec<f64>>,
}

impl BasisTable {
    fn new(pts: &[&AllanPoint], f0s: Vec<Option<f64>>, fss: Vec<Option<f64>>) -> Self {
        let fixed = pts
            .iter()
            .map(|p| {
                let r = basis_row(p.tau_s, None, None);
                [r[0], r[1], r[3], r[4]]
            })
            .collect();
        let bias = f0s.iter().map(|&f0| pts.iter().map(|p| bias_basis(f0, p.tau_s)).collect()).collect();
        let sine = fss
            .iter()
            .map(|&fs| pts.iter().map(|p| fs.map_or(0.0, |f| sine_basis(f, p.tau_s))).collect())
            .collect();
        BasisTable { f0s, fss, fixed, bias, sine }
    }

    /// [`basis_row`] of point `p` with cut-off `f0s[i0]` and frequency `fss[is]`.
    fn row(&self, p: usize, i0: usize, is: usize) -> [f64; COLS] {
        let f = &self.fixed[p];
        [f[0], f[1], self.bias[i0][p], f[2], f[3], self.sine[is][p]]
    }
}

/// Column of the bias-instability basis (the cut-off's) and of the sinusoid's.
const BIAS: usize = 2;
const SINE: usize = 5;
/// The columns no candidate changes: quantization, random walk, rate random walk, rate ramp.
const FIXED: [usize; 4] = [0, 1, 3, 4];

/// Scales the columns of the normal equations to unit diagonal: (scaled g, scaled h, scales,
/// usable columns). Unusable columns (zero or non-finite diagonal) get zeros.
fn scaled(
    mut g: [[f64; COLS]; COLS],
    mut h: [f64; COLS],
) -> ([[f64; COLS]; COLS], [f64; COLS], [f64; COLS], u32) {
    let scale: [f64; COLS] = std::array::from_fn(|j| g[j][j].sqrt());
    let usable = scale
        .iter()
        .enumerate()
        .filter(|(_, v)| **v > 0.0 && v.is_finite())
        .fold(0u32, |m, (i, _)| m | (1 << i));
    for i in 0..COLS {
        for j in 0..COLS {
            g[i][j] = if usable & (1 << i) != 0 && usable & (1 << j) != 0 {
                g[i][j] / (scale[i] * scale[j])
            } else {
                0.0
            };
        }
        h[i] = if usable & (1 << i) != 0 { h[i] / scale[i] } else { 0.0 };
    }
    (g, h, scale, usable)
}

/// The candidate `(f0s[i0], fss[is])` solved from scratch: the normal equations summed over the
/// points, scaled, and every subset solved. [`PassSolver::solve`] gives the same bits.
#[cfg(test)]
fn solve_candidate(table: &BasisTable, y: &[f64], sd: &[f64], i0: usize, is: usize) -> Solved {
    let (f0, fs) = (table.f0s[i0], table.fss[is]);
    let mut g = [[0.0f64; COLS]; COLS];
    let mut h = [0.0f64; COLS];
    let mut bb = 0.0;
    for (p, (&yi, &si)) in y.iter().zip(sd).enumerate() {
        let row = table.row(p, i0, is).map(|v| v / si);
        let b = yi / si;
        bb += b * b;
        for i in 0..COLS {
            h[i] += row[i] * b;
            for j in 0..COLS {
                g[i][j] += row[i] * row[j];
            }
        }
    }
    let (g, h, scale, usable) = scaled(g, h);
    let (x, rss, mask) = nnls_normal(&g, &h, bb, usable);
    Solved { f0, fs, x, rss, mask, scale, g }
}

/// The candidates of one pass of [`fit`] (one set of weights), solved with what they share:
/// the sums of the normal equations over the points are kept per column pair, so a candidate
/// only adds the pair of its cut-off and frequency (the fixed columns' pairs once per pass, the
/// cut-off's once per cut-off, the frequency's once per frequency); and every subset without the
/// sinusoid column depends on the cut-off alone, so its solution and factor are computed once
/// per cut-off and a candidate only extends the factors by the sinusoid's row. Each sum and
/// solution is the one [`solve_candidate`] computes for that candidate, to the bit: each sum
/// accumulates the same products over the points in the same order, and the subsets' factors
/// are built row by row as there.
struct PassSolver<'a> {
    table: &'a BasisTable,
    /// The weight of each point.
    sd: &'a [f64],
    /// Per point: the fixed columns' basis over the weight (other columns 0), and `y / sd`.
    rows: Vec<([f64; COLS], f64)>,
    bb: f64,
    /// The sums of the fixed columns' pairs, and their h.
    g: [[f64; COLS]; COLS],
    h: [f64; COLS],
    /// The cut-off in place: its column over the weight per point, its sums with the fixed
    /// columns and itself (index [`BIAS`]), and its h.
    i0: Option<usize>,
    bias_rows: Vec<f64>,
    bias_g: [f64; COLS],
    bias_h: f64,
    /// The subsets of the columns before the sinusoid's, for that cut-off.
    solutions: [Option<[f64; COLS]>; 1 << COLS],
    factors: [Option<Factor>; 1 << (COLS - 1)],
    /// Per frequency, filled on first use.
    sine: Vec<Option<SineSums>>,
}

/// A frequency's column over the weight per point, its sums with the fixed columns and itself
/// (index [`SINE`]), and its h.
type SineSums = (Vec<f64>, [f64; COLS], f64);

impl<'a> PassSolver<'a> {
    fn new(table: &'a BasisTable, y: &[f64], sd: &'a [f64]) -> Self {
        let mut rows = Vec::with_capacity(y.len());
        let mut bb = 0.0;
        let mut g = [[0.0f64; COLS]; COLS];
        let mut h = [0.0f64; COLS];
        for (p, (&yi, &si)) in y.iter().zip(sd).enumerate() {
            let full = table.row(p, 0, 0).map(|v| v / si);
            let mut row = [0.0; COLS];
            for j in FIXED {
                row[j] = full[j];
            }
            let b = yi / si;
            bb += b * b;
            for i in FIXED {
                h[i] += row[i] * b;
                for j in FIXED {
                    g[i][j] += row[i] * row[j];
                }
            }
            rows.push((row, b));
        }
        PassSolver {
            table,
            sd,
            rows,
            bb,
            g,
            h,
            i0: None,
            bias_rows: Vec::new(),
            bias_g: [0.0; COLS],
            bias_h: 0.0,
            solutions: [None; 1 << COLS],
            factors: [None; 1 << (COLS - 1)],
            sine: vec![None; table.fss.len()],
        }
    }

    /// Puts cut-off `i0` in place: its sums, and the subsets without the sinusoid.
    fn set_cutoff(&mut self, i0: usize) {
        if self.i0 == Some(i0) {
            return;
        }
        self.i0 = Some(i0);
        self.bias_rows.clear();
        let mut bias_g = [0.0f64; COLS];
        let mut bias_h = 0.0;
        for (p, (row, b)) in self.rows.iter().enumerate() {
            let r2 = self.table.bias[i0][p] / self.sd[p];
            bias_h += r2 * b;
            for j in FIXED {
                bias_g[j] += r2 * row[j];
            }
            bias_g[BIAS] += r2 * r2;
            self.bias_rows.push(r2);
        }
        self.bias_g = bias_g;
        self.bias_h = bias_h;
        let (g, h) = self.sums(None, 0.0);
        let (g, h, _, usable) = scaled(g, h);
        let mut tree = SubsetSolver::new(&g, &h, usable & ((1 << SINE) - 1));
        tree.extend(0, 0, 0);
        self.solutions = tree.solutions;
        self.factors = tree.factors;
    }

    /// Fills in frequency `is`'s sums if not yet done.
    fn set_frequency(&mut self, is: usize) {
        if self.sine[is].is_some() {
            return;
        }
        let mut r5s = Vec::with_capacity(self.rows.len());
        let mut sine_g = [0.0f64; COLS];
        let mut sine_h = 0.0;
        for (p, (row, b)) in self.rows.iter().enumerate() {
            let r5 = self.table.sine[is][p] / self.sd[p];
            sine_h += r5 * b;
            for j in FIXED {
                sine_g[j] += r5 * row[j];
            }
            sine_g[SINE] += r5 * r5;
            r5s.push(r5);
        }
        self.sine[is] = Some((r5s, sine_g, sine_h));
    }

    /// The unscaled normal equations of the cut-off in place and, if given, a frequency (its
    /// sums and the sum of its products with the cut-off's column).
    fn sums(
        &self,
        sine: Option<&(Vec<f64>, [f64; COLS], f64)>,
        cross: f64,
    ) -> ([[f64; COLS]; COLS], [f64; COLS]) {
        let (mut g, mut h) = (self.g, self.h);
        for j in FIXED {
            g[BIAS][j] = self.bias_g[j];
            g[j][BIAS] = self.bias_g[j];
        }
        g[BIAS][BIAS] = self.bias_g[BIAS];
        h[BIAS] = self.bias_h;
        if let Some((_, sine_g, sine_h)) = sine {
            for j in FIXED {
                g[SINE][j] = sine_g[j];
                g[j][SINE] = sine_g[j];
            }
            g[SINE][SINE] = sine_g[SINE];
            g[SINE][BIAS] = cross;
            g[BIAS][SINE] = cross;
            h[SINE] = *sine_h;
        }
        (g, h)
    }

    /// The candidate `(f0s[i0], fss[is])`.
    fn solve(&mut self, i0: usize, is: usize) -> Solved {
        self.set_cutoff(i0);
        self.set_frequency(is);
        let sine = self.sine[is].as_ref().expect("set above");
        let cross = self.bias_rows.iter().zip(&sine.0).fold(0.0, |acc, (r2, r5)| acc + r2 * r5);
        let (g, h) = self.sums(Some(sine), cross);
        let (g, h, scale, usable) = scaled(g, h);
        // The subsets with the sinusoid, each its parent's factor extended by that column (the
        // others are the cut-off's, solved once in `set_cutoff`).
        let mut with_sine = [None; 1 << (COLS - 1)];
        if usable & (1 << SINE) != 0 {
            for (t, factor) in self.factors.iter().enumerate() {
                if let Some(factor) = factor {
                    with_sine[t] = factor.solve_extended(&g, &h, t.count_ones() as usize, SINE);
                }
            }
        }
        let solutions = |mask: u32| {
            if mask & (1 << SINE) != 0 {
                with_sine[(mask & !(1 << SINE)) as usize]
            } else {
                self.solutions[mask as usize]
            }
        };
        let (x, rss, mask) = best_subset_of(solutions, &h, self.bb, usable);
        Solved { f0: self.table.f0s[i0], fs: self.table.fss[is], x, rss, mask, scale, g }
    }
}

/// Joint weighted NNLS fit of σ²(τ) = 3Q²/τ² + N²/τ + B²·b(f0, τ) + K²τ/3 + R²τ²/2 + Ω0²·s(f, τ)
/// (see the module docs).
pub fn fit(curve: &AllanCurve) -> NoiseFit {
    let pts: Vec<&AllanPoint> = curve.points.iter().filter(|p| p.adev > 0.0 && p.adev.is_finite()).collect();
    let zero = |points| NoiseFit {
        terms: Term::ALL.iter().map(|&term| FitTerm { term, value: 0.0, std: None }).collect(),
        bias_cutoff_hz: None,
        sinusoid: None,
        points,
        chi2_per_dof: 0.0,
    };
    if pts.is_empty() {
        return zero(0);
    }
    let (tau_min, tau_max) = (pts[0].tau_s, pts[pts.len() - 1].tau_s);
    let mut f0s: Vec<Option<f64>> = vec![None];
    f0s.extend(log_grid(0.1 / tau_max, 10.0 / tau_min, 4.0).into_iter().map(Some));
    let mut fss: Vec<Option<f64>> = vec![None];
    if pts.len() >= 8 {
        fss.extend(log_grid(0.2 / tau_max, 0.25 / tau_min, 6.0).into_iter().map(Some));
    }
    let table = BasisTable::new(&pts, f0s, fss);
    let y: Vec<f64> = pts.iter().map(|p| p.adev * p.adev).collect();
    let mut model = y.clone();
    let mut best: Option<Solved> = None;
    for _pass in 0..5 {
        let sd: Vec<f64> = pts
            .iter()
            .zip(&y)
            .zip(&model)
            .map(|((p, &yi), &mi)| 2.0 * p.err * if mi > 0.0 { mi } else { yi })
            .collect();
        // Index 0 of both grids is `None`: the plateau-only, sinusoid-free candidate.
        let mut pass = PassSolver::new(&table, &y, &sd);
        let plain = pass.solve(0, 0);
        let dof = pts.len().saturating_sub(plain.mask.count_ones() as usize).max(1);
        let chi2 = (plain.rss / dof as f64).max(1.0);
        let mut pass_best = plain;
        for i0 in 0..table.f0s.len() {
            for is in 0..table.fss.len() {
                if i0 == 0 && is == 0 {
                    continue;
                }
                let s = pass.solve(i0, is);
                if s.penalized(chi2) < pass_best.penalized(chi2) {
                    pass_best = s;
                }
            }
        }
        let s = pass_best;
        let c = s.coefficients();
        for (mi, p) in model.iter_mut().zip(&pts) {
            *mi = basis_row(p.tau_s, s.f0, s.fs).iter().zip(&c).map(|(b, c)| b * c).sum();
        }
        best = Some(s);
    }
    let s = best.expect("five passes ran");
    let c = s.coefficients();
    let inv = inverse_subset(&s.g, s.mask);
    let var: [f64; COLS] =
        std::array::from_fn(|j| if s.scale[j] > 0.0 { inv[j][j] / (s.scale[j] * s.scale[j]) } else { 0.0 });
    let free = s.mask.count_ones() as usize + usize::from(s.f0.is_some()) + usize::from(s.fs.is_some());
    let present = |j: usize| s.mask & (1 << j) != 0 && c[j] > 0.0;
    let terms = Term::ALL
        .iter()
        .enumerate()
        .map(|(j, &term)| {
            if present(j) {
                let value = c[j].sqrt();
                FitTerm { term, value, std: Some(var[j].max(0.0).sqrt() / (2.0 * value)) }
            } else {
                FitTerm { term, value: 0.0, std: None }
            }
        })
        .collect();
    let sinusoid = match s.fs {
        Some(f) if present(5) => {
            let a = c[5].sqrt();
            Some(SineFit { amplitude: a, std: Some(var[5].max(0.0).sqrt() / (2.0 * a)), frequency_hz: f })
        }
        _ => None,
    };
    let dof = pts.len().saturating_sub(free);
    NoiseFit {
        terms,
        bias_cutoff_hz: if present(2) { s.f0 } else { None },
        sinusoid,
        points: pts.len(),
        chi2_per_dof: if dof > 0 { s.rss / dof as f64 } else { 0.0 },
    }
}

#[cfg(test)]
mod tests {
    use super::{BasisTable, COLS, PassSolver, nnls_normal, solve_candidate, solve_subset};

    /// The subset search as one Cholesky solve per mask: what [`nnls_normal`] must equal.
    fn nnls_reference(
        g: &[[f64; COLS]; COLS],
        h: &[f64; COLS],
        bb: f64,
        usable: u32,
    ) -> ([f64; COLS], f64, u32) {
        let mut best = ([0.0; COLS], bb, 0u32);
        for mask in 1u32..(1 << COLS) {
            if mask & !usable != 0 {
                continue;
            }
            if let Some(x) = solve_subset(g, h, mask)
                && (0..COLS).all(|j| mask & (1 << j) == 0 || x[j] > 0.0)
            {
                let rss = bb - (0..COLS).map(|j| x[j] * h[j]).sum::<f64>();
                if rss < best.1 {
                    best = (x, rss, mask);
                }
            }
        }
        best
    }

    #[test]
    fn subset_tree_gives_the_bits_of_one_solve_per_subset() {
        let mut state = 99u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let mut singular_seen = 0;
        for case in 0..3000_usize {
            // Normal equations of a random design of 8–30 rows, scaled to unit diagonal; some
            // with a column repeated (singular subsets), some with unusable columns.
            let rows = 8 + case % 23;
            let mut a: Vec<[f64; COLS]> = (0..rows).map(|_| std::array::from_fn(|_| next())).collect();
            if case.is_multiple_of(5) {
                for r in &mut a {
                    r[4] = r[1];
                }
            }
            let b: Vec<f64> = (0..rows).map(|_| next()).collect();
            let mut g = [[0.0; COLS]; COLS];
            let mut h = [0.0; COLS];
            for (r, &bi) in a.iter().zip(&b) {
                for i in 0..COLS {
                    h[i] += r[i] * bi;
                    for j in 0..COLS {
                        g[i][j] += r[i] * r[j];
                    }
                }
            }
            let scale: [f64; COLS] = std::array::from_fn(|j| g[j][j].sqrt());
            for i in 0..COLS {
                for j in 0..COLS {
                    g[i][j] /= scale[i] * scale[j];
                }
                h[i] /= scale[i];
            }
            let bb: f64 = b.iter().map(|x| x * x).sum();
            let usable = if case.is_multiple_of(7) { 0b101101 } else { (1 << COLS) - 1 };
            if solve_subset(&g, &h, usable).is_none() {
                singular_seen += 1;
            }
            let (x, rss, mask) = nnls_normal(&g, &h, bb, usable);
            let (xr, rssr, maskr) = nnls_reference(&g, &h, bb, usable);
            assert_eq!(mask, maskr, "case {case}");
            assert_eq!(rss.to_bits(), rssr.to_bits(), "case {case}");
            assert_eq!(x.map(f64::to_bits), xr.map(f64::to_bits), "case {case}");
        }
        assert!(singular_seen > 100, "{singular_seen}");
    }

    #[test]
    fn pass_solver_gives_the_bits_of_each_candidate_solved_alone() {
        let mut state = 7u64;
        let mut unit = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut compared = 0;
        for case in 0..40_usize {
            let points = 6 + case % 20;
            let (n0, ns) = (1 + case % 9, 1 + (case * 7) % 11);
            // Basis values spanning decades like the real ones (positive), the first cut-off
            // a plateau (constant), the first frequency absent (zeros); some cases with a
            // column that repeats another (singular subsets).
            let fixed: Vec<[f64; 4]> =
                (0..points).map(|_| std::array::from_fn(|_| 10f64.powf(unit() * 8.0 - 4.0))).collect();
            let mut bias: Vec<Vec<f64>> =
                (0..n0).map(|_| (0..points).map(|_| 10f64.powf(unit() * 4.0 - 3.0)).collect()).collect();
            bias[0] = vec![0.21; points];
            let mut sine: Vec<Vec<f64>> =
                (0..ns).map(|_| (0..points).map(|_| unit() * unit()).collect()).collect();
            sine[0] = vec![0.0; points];
            if case.is_multiple_of(4) && ns > 1 {
                sine[1] = fixed.iter().map(|f| f[1]).collect();
            }
            let table = BasisTable {
                f0s: (0..n0).map(|i| (i > 0).then_some(i as f64)).collect(),
                fss: (0..ns).map(|i| (i > 0).then_some(i as f64)).collect(),
                fixed,
                bias,
                sine,
            };
            let y: Vec<f64> = (0..points).map(|_| 10f64.powf(unit() * 6.0 - 3.0)).collect();
            let sd: Vec<f64> = y.iter().map(|v| v * (0.05 + unit())).collect();
            let mut pass = PassSolver::new(&table, &y, &sd);
            for i0 in 0..n0 {
                for is in 0..ns {
                    let a = pass.solve(i0, is);
                    let b = solve_candidate(&table, &y, &sd, i0, is);
                    assert_eq!(a.mask, b.mask, "case {case} ({i0}, {is})");
                    assert_eq!(a.rss.to_bits(), b.rss.to_bits(), "case {case} ({i0}, {is})");
                    assert_eq!(a.x.map(f64::to_bits), b.x.map(f64::to_bits), "case {case} ({i0}, {is})");
                    assert_eq!(a.scale.map(f64::to_bits), b.scale.map(f64::to_bits));
                    assert_eq!(a.g.map(|r| r.map(f64::to_bits)), b.g.map(|r| r.map(f64::to_bits)));
                    assert_eq!((a.f0, a.fs), (b.f0, b.fs));
                    compared += 1;
                }
            }
        }
        assert!(compared > 500, "{compared}");
    }
}
