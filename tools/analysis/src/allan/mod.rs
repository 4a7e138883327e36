//! Allan variance analysis of IMU rate samples (SPEC §5, chapter §3.8–3.11, eq. 3.17–3.28):
//! the overlapping Allan deviation, noise-term identification by IEEE Std 952 line readings and
//! by a joint non-negative least-squares fit, in SI and datasheet units, with a text table, a
//! JSON document (`strapsim.allan/1`, see `docs/allan-json.md`) and an SVG plot.
//!
//! # The estimator
//!
//! For rate samples `Ω_1 … Ω_N` at interval `τ0` the angle (or velocity) is
//! `θ_k = τ0 Σ_{j≤k} Ω_j` with `θ_0 = 0`: an IMU row holds the average over `(t_{k−1}, t_k]`
//! (SPEC §1), so `θ_0` is the angle at the start of the first interval, and the record has
//! `N + 1` angle points. The overlapping estimator of SPEC §5 eq. 3.21 is
//!
//! ```text
//! σ²(τ) = Σ_{k=0}^{N−2m} (θ_{k+2m} − 2θ_{k+m} + θ_k)² / (2 τ² n),   τ = m τ0,   n = N − 2m + 1
//! ```
//!
//! **Term count.** SPEC §5 writes the sum over `k = 1 … N−2m` of `θ_1 … θ_N`, i.e. `N − 2m`
//! terms, leaving out the one that starts at `θ_0`. strapsim keeps `θ_0 = 0` and so sums
//! `n = N − 2m + 1` terms, which is exactly allantools' `oadev(…, data_type="freq")` (it
//! prepends a zero phase) and its returned `n`: [`AllanPoint::n`] and
//! [`AllanPoint::n_allantools`] are the same number, both reported so that nobody has to take
//! that on trust. A τ needs `n ≥ 2`, so `m ≤ (N − 1)/2`.
//!
//! **Error bars.** [`AllanPoint::err`] is the chapter's relative error of σ(τ) (eq. 3.28),
//! `1/√(2(N/m − 1))`; [`AllanPoint::adev_err_allantools`] is allantools' `σ/√n` (absolute).
//! Neither is a confidence interval from equivalent degrees of freedom; for white rate noise
//! the 3.28 figure is conservative, for rate random walk it is about right.
//!
//! **Cost and precision.** The angle is a cumulative sum, so each τ costs O(N) (octave: about
//! 2·log2 N passes for the whole curve; `all` is O(N²): minutes on a day at 100 Hz). Rate samples
//! with a large mean (an accelerometer's −9.8 m/s² against µg noise) would make a naive
//! cumulative sum lose most digits: the mean (computed with compensated summation) is
//! subtracted first, which leaves every second difference unchanged in exact arithmetic, and the
//! residuals are summed with compensation (TwoSum), so each stored `θ_k` is the running sum
//! rounded once. The squares are summed in tiles of 2048 values of k (eight lanes each), and
//! the tile sums of each τ in tile order into a compensated total, so the result is the same
//! to the bit however [`analyze`] shares the tiles out to threads. σ is then right to about
//! `1e-13 · √(N/m)` relative (tested against an exact reference at 1e-12); a constant signal
//! gives σ = 0 exactly.
//!
//! # What is NOT done
//!
//! - No other deviations (modified, Hadamard, total, time deviation): gyro practice and
//!   IEEE Std 952 use the overlapping Allan deviation.
//! - No gap filling or resampling: the input must be uniformly sampled.
//! - No equivalent-degrees-of-freedom (χ²) confidence intervals; see **Error bars**.
//! - No exponentially correlated (Gauss–Markov) term in the fit; a Markov bias's hump blocks
//!   the line readings on its flanks (see [`identify`]). The fit has the sinusoid (eq. 3.25)
//!   and the exact bias-instability curve (eq. 3.24).

mod identify;
pub mod input;
mod pipeline;
mod plot;
mod report;
mod units;

pub use identify::{
    FitTerm, Identification, NoiseFit, Reading, SLOPE_TOLERANCE_MAX, SLOPE_TOLERANCE_MIN, SineFit, Term,
    bias_basis, cos_integral, fit, identify, identify_with, sine_basis,
};
pub use pipeline::{ColumnAnalysis, MeanSteps, analyze, analyze_with};
pub use plot::{PlotUnits, svg};
pub use report::{SCHEMA, Source, json, text};
pub use units::{SensorKind, Unit};

use std::fmt;
use std::str::FromStr;
use strapsim_protocol::csv::fastnum;

/// Which cluster sizes `m` (τ = m τ0) to evaluate. Every set keeps `1 ≤ m ≤ (N − 1)/2`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TauSet {
    /// m = 1, 2, 4, 8, …: the grid of allantools' `taus="octave"`.
    Octave,
    /// m = 1, 2, 4, 10, 20, 40, 100, …: allantools' (and Stable32's) `"decade"`.
    Decade,
    /// Every m: O(N²) in total.
    All,
    /// About this many log-spaced m per decade: `round(10^(j/k))`, duplicates removed.
    PerDecade(u32),
}

impl FromStr for TauSet {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "octave" => Ok(TauSet::Octave),
            "decade" => Ok(TauSet::Decade),
            "all" => Ok(TauSet::All),
            _ => match s.parse::<u32>() {
                Ok(k) if (1..=1000).contains(&k) => Ok(TauSet::PerDecade(k)),
                _ => Err(format!(
                    "expected `octave`, `decade`, `all` or a number of points per decade in 1..=1000, found `{s}`"
                )),
            },
        }
    }
}

impl fmt::Display for TauSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TauSet::Octave => f.write_str("octave"),
            TauSet::Decade => f.write_str("decade"),
            TauSet::All => f.write_str("all"),
            TauSet::PerDecade(k) => write!(f, "{k}"),
        }
    }
}

/// The largest usable cluster size for `samples` rate samples: `(N − 1)/2` (0 if none).
pub fn max_cluster(samples: usize) -> usize {
    samples.saturating_sub(1) / 2
}

/// The cluster sizes of `taus` for a record of `samples` rate samples, ascending.
pub fn cluster_sizes(samples: usize, taus: &TauSet) -> Vec<usize> {
    let max_m = max_cluster(samples);
    let mut out = Vec::new();
    match *taus {
        TauSet::Octave => {
            let mut m = 1usize;
            while m <= max_m {
                out.push(m);
                m *= 2;
            }
        }
        TauSet::Decade => {
            let mut d = 1usize;
            'outer: loop {
                for f in [1, 2, 4] {
                    let m = f * d;
                    if m > max_m {
                        break 'outer;
                    }
                    out.push(m);
                }
                d *= 10;
            }
        }
        TauSet::All => out.extend(1..=max_m),
        TauSet::PerDecade(k) => {
            let mut j = 0u32;
            loop {
                let m = 10f64.powf(f64::from(j) / f64::from(k)).round() as usize;
                if m > max_m {
                    break;
                }
                if out.last() != Some(&m) {
                    out.push(m);
                }
                j += 1;
            }
        }
    }
    out
}

/// σ(τ) at one cluster size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AllanPoint {
    /// Cluster size m (samples per cluster).
    pub m: usize,
    /// τ = m / rate, s.
    pub tau_s: f64,
    /// Overlapping Allan deviation σ(τ), in the unit of the samples.
    pub adev: f64,
    /// Number of second differences summed: N − 2m + 1 (see the module docs).
    pub n: usize,
    /// allantools' `n` for the same τ (frequency data): N − 2m + 1, equal to [`Self::n`].
    pub n_allantools: usize,
    /// Relative error of σ(τ), chapter eq. 3.28: 1/√(2(N/m − 1)).
    pub err: f64,
    /// allantools' error bar σ/√n, in the unit of the samples.
    pub adev_err_allantools: f64,
}

/// The Allan deviation curve of one record.
#[derive(Debug, Clone, PartialEq)]
pub struct AllanCurve {
    pub rate_hz: f64,
    /// Number of rate samples N.
    pub samples: usize,
    /// Mean of the samples (subtracted before integration; reported for information).
    pub mean: f64,
    pub points: Vec<AllanPoint>,
}

/// A compensated accumulator: Knuth's TwoSum gives the exact rounding error of every addition
/// (branch-free, unlike Neumaier's test), and the errors are summed apart.
#[derive(Debug, Clone, Copy, Default)]
struct CompensatedSum {
    sum: f64,
    comp: f64,
}

impl CompensatedSum {
    #[inline(always)]
    fn add(&mut self, x: f64) {
        let t = self.sum + x;
        let bp = t - self.sum;
        self.comp += (self.sum - (t - bp)) + (x - bp);
        self.sum = t;
    }
    #[inline(always)]
    fn value(&self) -> f64 {
        self.sum + self.comp
    }
}

/// Sum of a slice: 4-lane blocks of 1024 added into a compensated total.
fn accurate_sum(xs: &[f64]) -> f64 {
    let mut total = CompensatedSum::default();
    for block in xs.chunks(1024) {
        let mut lanes = [0.0f64; 4];
        let mut it = block.chunks_exact(4);
        for c in &mut it {
            for l in 0..4 {
                lanes[l] += c[l];
            }
        }
        let tail: f64 = it.remainder().iter().sum();
        total.add((lanes[0] + lanes[1]) + (lanes[2] + lanes[3]) + tail);
    }
    total.value()
}

/// The integrated residual `θ_k / τ0 − k·mean` (see module docs) in place, without the leading
/// `θ_0 = 0`: `x_0, …, x_{N−1}` become `θ_1, …, θ_N` (`θ_0` is implicit, so a long record needs
/// no shift by one element); returns the mean. All zeros for a constant signal.
fn integrate_in_place(data: &mut [f64]) -> f64 {
    match level(data) {
        Level::Constant(value) => value,
        Level::Mean(mean) => {
            running_sums([data], [mean]);
            mean
        }
    }
}

/// Integrates columns of the same length in place, each exactly as [`integrate_in_place`]
/// would (the same operations in the same order: the same bits), and returns their means. The
/// compensated running sum is a chain of dependent additions, so up to three columns run side
/// by side in one pass, which fills the pipeline (about 2.8× faster than one after the other).
pub(crate) fn integrate_columns(cols: &mut [&mut [f64]]) -> Vec<f64> {
    let mut means = Vec::with_capacity(cols.len());
    let mut open: Vec<(&mut [f64], f64)> = Vec::new();
    for c in cols.iter_mut() {
        match level(c) {
            Level::Constant(value) => means.push(value),
            Level::Mean(mean) => {
                means.push(mean);
                open.push((&mut **c, mean));
            }
        }
    }
    for group in open.chunks_mut(3) {
        match group {
            [(a, ma)] => running_sums([a], [*ma]),
            [(a, ma), (b, mb)] => running_sums([a, b], [*ma, *mb]),
            [(a, ma), (b, mb), (c, mc)] => running_sums([a, b, c], [*ma, *mb, *mc]),
            _ => unreachable!("chunks of at most 3"),
        }
    }
    means
}

/// A record's level: constant (then zeroed: its θ is all zeros) or its mean.
enum Level {
    Constant(f64),
    Mean(f64),
}

fn level(data: &mut [f64]) -> Level {
    let Some(&first) = data.first() else {
        return Level::Constant(0.0);
    };
    // Constant? (Stops at the first differing sample, so free on real records.)
    if data.iter().all(|&x| x == first) {
        let lo = data.iter().fold(f64::INFINITY, |lo, &x| lo.min(x));
        data.fill(0.0);
        return Level::Constant(lo);
    }
    Level::Mean(accurate_sum(data) / data.len() as f64)
}

/// The compensated running sums of `x − mean` of `L` columns of the same length, in place, in
/// one interleaved pass (each column's chain is that of [`CompensatedSum`]).
#[inline(always)]
#[allow(clippy::needless_range_loop)] // k runs over L columns at once
fn running_sums<const L: usize>(cols: [&mut [f64]; L], means: [f64; L]) {
    let n = cols[0].len();
    assert!(cols.iter().all(|c| c.len() == n), "columns of one record");
    let mut acc = [CompensatedSum::default(); L];
    for k in 0..n {
        for l in 0..L {
            let x = &mut cols[l][k];
            acc[l].add(*x - means[l]);
            *x = acc[l].value();
        }
    }
}

/// Values of k per tile of [`tile_sums`].
const TILE: usize = 2048;

/// For every cluster size in `ms`: the sum of squared second differences of the angle `θ`
/// given as `theta1 = θ_1 … θ_N` (θ_0 = 0; σ²·2n·m², unit: samples): the [`tile_sums`] of all
/// tiles, [`combined`].
fn sums_sq_second_diff(theta1: &[f64], ms: &[usize]) -> Vec<f64> {
    let tiles = tile_count(theta1.len());
    let mut sums = vec![0.0; tiles * ms.len()];
    tile_sums(theta1, ms, 0..tiles, &mut sums);
    combined(theta1.len(), ms, &sums)
}

/// Number of tiles of k for a record of `samples` rate samples (k = 0 … N).
pub(crate) fn tile_count(samples: usize) -> usize {
    (samples + 1).div_ceil(TILE)
}

/// The per-m totals from the tile sums of all tiles (`sums[t · ms.len() + j]`): each m's tile
/// sums in tile order into one compensated total, so the result does not depend on how the
/// tiles were shared out.
pub(crate) fn combined(samples: usize, ms: &[usize], sums: &[f64]) -> Vec<f64> {
    let len = samples + 1;
    ms.iter()
        .enumerate()
        .map(|(j, &m)| {
            let mut total = CompensatedSum::default();
            let n = len - 2 * m;
            for t in 0..n.div_ceil(TILE) {
                total.add(sums[t * ms.len() + j]);
            }
            total.value()
        })
        .collect()
}

/// The sums of squared second differences of `theta1` (as for [`sums_sq_second_diff`]) per
/// tile of 2048 values of k, for the tiles in `tiles` and each m in `ms`, into
/// `out[(t − tiles.start) · ms.len() + j]` (tiles past m's last term are left alone).
///
/// All m run tile by tile: within a tile every m reads `θ[k]`, `θ[k+m]`, `θ[k+2m]`, and on
/// the octave grid the `θ[k+2m]` tile of one m is the `θ[k+m]` tile of the next, still in
/// cache. That reads the record about log2(N) + 1 times from memory instead of 3 × log2(N).
/// Eight independent lanes (vectorised, no bounds checks) per tile. On x86-64 with AVX2,
/// [`tile_sums_avx2`] also shares the loads between the octave sizes of a tile (the same
/// operations in the same order per lane, so the same bits; no FMA contraction in Rust).
pub(crate) fn tile_sums(theta1: &[f64], ms: &[usize], tiles: std::ops::Range<usize>, out: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { tile_sums_avx2(theta1, ms, tiles, out) };
    }
    tile_sums_generic(theta1, ms, tiles, out)
}

/// [`tile_sums`] with AVX2: a full tile's sums at up to four consecutive octave sizes
/// (`m, 2m, 4m, 8m`) are taken in one pass over k by [`octave_tile_sums`], which loads each `θ`
/// vector once for the sizes that read it (`θ[k+2m]` of one size is `θ[k+m]` of the next)
/// instead of three loads per term; the other tiles and sizes as [`tile_sums_generic`] does.
/// The same operations in the same order per lane and per size: the same bits (tested).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn tile_sums_avx2(theta1: &[f64], ms: &[usize], tiles: std::ops::Range<usize>, out: &mut [f64]) {
    let len = theta1.len() + 1;
    let first = first_tile(theta1, &tiles);
    for (t, row) in tiles.zip(out.chunks_exact_mut(ms.len().max(1))) {
        let k0 = t * TILE;
        let mut j = 0;
        while j < ms.len() {
            // The octave run from ms[j] (at most 4 sizes) whose terms all fill this tile.
            let mut run = 1;
            while run < 4 && j + run < ms.len() && ms[j + run] == ms[j] << run {
                run += 1;
            }
            while run > 1 && !(k0 > 0 && k0 + TILE + 2 * ms[j + run - 1] <= len) {
                run -= 1;
            }
            // SAFETY: AVX2 is enabled in this function; the run's terms lie in `theta1`, as
            // the condition above ensures (and the kernel asserts).
            match run {
                4 => unsafe { octave_tile_sums::<4>(theta1, k0, ms[j], &mut row[j..j + 4]) },
                3 => unsafe { octave_tile_sums::<3>(theta1, k0, ms[j], &mut row[j..j + 3]) },
                2 => unsafe { octave_tile_sums::<2>(theta1, k0, ms[j], &mut row[j..j + 2]) },
                _ => {
                    if let Some(sum) = tile_sum(theta1, &first, len, t, ms[j]) {
                        row[j] = sum;
                    }
                }
            }
            j += run;
        }
    }
}

/// The sums of squared second differences over the full tile from `k0 > 0` at the `G` sizes
/// `m0, 2 m0, …, 2^(G−1) m0`, into `out[..G]`: per size, the eight lanes and the operations of
/// [`tile_sum`] (`d = (z − 2y) + x`, `lane += d·d`, the lanes summed in order), so the same
/// bits, with `x = θ[k]` loaded once for all sizes and each `θ[k + 2^i m0]` once for the two
/// sizes that read it.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn octave_tile_sums<const G: usize>(theta1: &[f64], k0: usize, m0: usize, out: &mut [f64]) {
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_set1_pd, _mm256_setzero_pd,
        _mm256_storeu_pd, _mm256_sub_pd,
    };
    // θ[k] is theta1[k − 1]; the largest size's θ[k + 2m] of the tile's last k is the last read.
    let base = k0 - 1;
    assert!(k0 > 0 && base + (m0 << G) + TILE <= theta1.len() && out.len() == G);
    let p = theta1.as_ptr();
    let mut lo: [__m256d; G] = [_mm256_setzero_pd(); G];
    let mut hi: [__m256d; G] = [_mm256_setzero_pd(); G];
    // 2y as a product, as in tile_sum's `2.0 * y` (exact either way): the compiler would make
    // it y + y, and the adds are the kernel's limit (two multiply pipes idle beside them).
    let two = _mm256_set1_pd(std::hint::black_box(2.0));
    for i in (0..TILE).step_by(8) {
        // SAFETY: every read is at most at base + TILE − 1 + (m0 << G) < theta1.len()
        // (asserted above); unaligned loads.
        unsafe {
            let o = p.add(base + i);
            let (x0, x1) = (_mm256_loadu_pd(o), _mm256_loadu_pd(o.add(4)));
            let (mut y0, mut y1) = (_mm256_loadu_pd(o.add(m0)), _mm256_loadu_pd(o.add(m0 + 4)));
            for g in 0..G {
                let q = o.add(m0 << (g + 1));
                let (z0, z1) = (_mm256_loadu_pd(q), _mm256_loadu_pd(q.add(4)));
                let d0 = _mm256_add_pd(_mm256_sub_pd(z0, _mm256_mul_pd(two, y0)), x0);
                let d1 = _mm256_add_pd(_mm256_sub_pd(z1, _mm256_mul_pd(two, y1)), x1);
                lo[g] = _mm256_add_pd(lo[g], _mm256_mul_pd(d0, d0));
                hi[g] = _mm256_add_pd(hi[g], _mm256_mul_pd(d1, d1));
                (y0, y1) = (z0, z1);
            }
        }
    }
    for g in 0..G {
        let mut lanes = [0.0f64; 8];
        // SAFETY: `lanes` holds 8 values, 4 per store.
        unsafe {
            _mm256_storeu_pd(lanes.as_mut_ptr(), lo[g]);
            _mm256_storeu_pd(lanes.as_mut_ptr().add(4), hi[g]);
        }
        // As tile_sum: the lanes in order, then the (empty) remainder's 0.
        let tile: f64 = lanes.iter().sum();
        out[g] = tile + 0.0;
    }
}

/// The first tile's `θ[k]` values, `θ_0 = 0` then `θ_1 …`, when `tiles` starts at the first
/// tile (`theta1` starts at θ_1); zeros otherwise (unused).
#[inline(always)]
fn first_tile(theta1: &[f64], tiles: &std::ops::Range<usize>) -> [f64; TILE] {
    let len = theta1.len() + 1; // θ_0 … θ_N
    let mut first = [0.0f64; TILE];
    if tiles.start == 0 {
        let head = TILE.min(len) - 1;
        first[1..=head].copy_from_slice(&theta1[..head]);
    }
    first
}

#[inline(always)]
fn tile_sums_generic(theta1: &[f64], ms: &[usize], tiles: std::ops::Range<usize>, out: &mut [f64]) {
    let len = theta1.len() + 1; // θ_0 … θ_N
    let first = first_tile(theta1, &tiles);
    for (t, row) in tiles.zip(out.chunks_exact_mut(ms.len().max(1))) {
        for (sum, &m) in row.iter_mut().zip(ms) {
            if let Some(s) = tile_sum(theta1, &first, len, t, m) {
                *sum = s;
            }
        }
    }
}

/// The sum of squared second differences at size `m` over tile `t` (of a record with
/// `len = N + 1` values θ_0 … θ_N, the first tile's `θ[k]` in `first`), or `None` past m's last
/// term. Eight independent lanes (vectorised, no bounds checks), then the remainder.
#[inline(always)]
fn tile_sum(theta1: &[f64], first: &[f64; TILE], len: usize, t: usize, m: usize) -> Option<f64> {
    const LANES: usize = 8;
    let k0 = t * TILE;
    let n = len - 2 * m;
    if k0 >= n {
        return None;
    }
    let end = (k0 + TILE).min(n);
    // θ[i] is theta1[i − 1]; the first tile's θ[k] slice starts with θ_0 = 0.
    let a = if k0 == 0 { &first[..end] } else { &theta1[k0 - 1..end - 1] };
    let (b, c) = (&theta1[k0 + m - 1..end + m - 1], &theta1[k0 + 2 * m - 1..end + 2 * m - 1]);
    let mut lanes = [0.0f64; LANES];
    let (ac, bc, cc) = (a.chunks_exact(LANES), b.chunks_exact(LANES), c.chunks_exact(LANES));
    let mut tail = 0.0;
    for ((x, y), z) in ac.remainder().iter().zip(bc.remainder()).zip(cc.remainder()) {
        let d = z - 2.0 * y + x;
        tail += d * d;
    }
    for ((x, y), z) in ac.zip(bc).zip(cc) {
        for l in 0..LANES {
            let d = z[l] - 2.0 * y[l] + x[l];
            lanes[l] += d * d;
        }
    }
    let tile: f64 = lanes.iter().sum();
    Some(tile + tail)
}

/// One point of the curve from the sum of squared second differences `s` at cluster size `m`
/// of a record of `samples` rate samples.
fn point(samples: usize, m: usize, s: f64, rate_hz: f64) -> AllanPoint {
    let n = samples + 1 - 2 * m;
    // θ here is in units of samples (θ/τ0), so σ = √(s τ0² / (2n)) / (m τ0) = √(s / (2n)) / m.
    let adev = (s / (2.0 * n as f64)).sqrt() / m as f64;
    AllanPoint {
        m,
        tau_s: m as f64 / rate_hz,
        adev,
        n,
        n_allantools: n,
        err: 1.0 / (2.0 * (samples as f64 / m as f64 - 1.0)).sqrt(),
        adev_err_allantools: adev / (n as f64).sqrt(),
    }
}

/// Overlapping Allan deviation (SPEC §5 eq. 3.21) of `data`, rate samples at `rate_hz`, at the
/// cluster sizes of `taus`. An empty curve if the record is too short for m = 1 (N < 3).
pub fn oadev(data: &[f64], rate_hz: f64, taus: &TauSet) -> AllanCurve {
    oadev_at(data, rate_hz, &cluster_sizes(data.len(), taus))
}

/// [`oadev`] at given cluster sizes; sizes outside `1 ..= (N − 1)/2` are skipped.
pub fn oadev_at(data: &[f64], rate_hz: f64, clusters: &[usize]) -> AllanCurve {
    let mut theta1 = data.to_vec();
    let mean = integrate_in_place(&mut theta1);
    curve(&theta1, mean, rate_hz, clusters)
}

/// [`oadev`] that takes the samples by value and integrates them in place, so a long record
/// needs no second buffer of its size.
pub fn oadev_owned(mut data: Vec<f64>, rate_hz: f64, taus: &TauSet) -> AllanCurve {
    let clusters = cluster_sizes(data.len(), taus);
    let mean = integrate_in_place(&mut data);
    curve(&data, mean, rate_hz, &clusters)
}

/// The usable cluster sizes of `clusters` for a record of `samples` rate samples.
pub(crate) fn usable_clusters(samples: usize, clusters: &[usize]) -> Vec<usize> {
    let max_m = max_cluster(samples);
    clusters.iter().copied().filter(|&m| m >= 1 && m <= max_m).collect()
}

/// The curve from `theta1 = θ_1 … θ_N` (see [`sums_sq_second_diff`]).
fn curve(theta1: &[f64], mean: f64, rate_hz: f64, clusters: &[usize]) -> AllanCurve {
    let ms = usable_clusters(theta1.len(), clusters);
    let sums = sums_sq_second_diff(theta1, &ms);
    curve_of_sums(theta1.len(), mean, rate_hz, &ms, sums)
}

/// The curve of a record of `samples` rate samples from its sums of squared second
/// differences at the (usable) cluster sizes `ms`.
pub(crate) fn curve_of_sums(
    samples: usize,
    mean: f64,
    rate_hz: f64,
    ms: &[usize],
    sums: Vec<f64>,
) -> AllanCurve {
    let points = ms.iter().zip(sums).map(|(&m, s)| point(samples, m, s, rate_hz)).collect();
    AllanCurve { rate_hz, samples, mean, points }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A random walk of `n` values (fixed seed, the crate's test generator), as an integrated
    /// record looks.
    fn walk(n: usize, seed: u64) -> Vec<f64> {
        use rand_chacha::ChaCha8Rng;
        use rand_chacha::rand_core::{Rng, SeedableRng};
        let mut g = ChaCha8Rng::seed_from_u64(seed);
        let mut acc = 0.0;
        (0..n)
            .map(|_| {
                acc += (g.next_u64() >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                acc
            })
            .collect()
    }

    /// AVX2's tile sums (with the octave kernel) are those of the portable code, bit for bit:
    /// octave grids (runs of 4 and shorter, sizes whose last tiles are partial), a grid of every
    /// size, non-octave grids, and task ranges from the first tile and from later ones. (On a
    /// CPU without AVX2 there is nothing to compare: `tile_sums` is the portable code.)
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn tile_sums_have_the_bits_of_the_portable_code_on_every_grid() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("skipped: this CPU has no AVX2");
            return;
        }
        for (n, seed) in [(3usize, 1u64), (2047, 2), (2048, 3), (20_000, 4), (300_001, 5)] {
            let theta1 = walk(n, seed);
            let max = max_cluster(n);
            let octave: Vec<usize> = (0..40).map(|j| 1usize << j).filter(|&m| m <= max).collect();
            let grids = [
                octave.clone(),
                octave.iter().skip(1).copied().collect(),
                octave.iter().copied().filter(|&m| m != 8).collect(),
                (1..=max.min(600)).collect(),
                [3, 6, 12, 24, 48, 1000, 2000, 4000, 8000, 16000].into_iter().filter(|&m| m <= max).collect(),
                vec![max],
            ];
            let tiles = tile_count(n);
            for ms in &grids {
                let w = ms.len().max(1);
                for range in [0..tiles, tiles / 2..tiles, 1.min(tiles)..tiles] {
                    let mut got = vec![f64::NAN; range.len() * w];
                    let mut want = got.clone();
                    // SAFETY: the CPU has AVX2 (checked above).
                    unsafe { tile_sums_avx2(&theta1, ms, range.clone(), &mut got) };
                    tile_sums_generic(&theta1, ms, range.clone(), &mut want);
                    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&got), bits(&want), "n = {n}, ms = {ms:?}, tiles {range:?}");
                }
            }
        }
    }
}
