//! `level = auto`: the chapter's level-of-decomposition criterion (§3.12.2) as a statistical test.
//!
//! The chapter: "Since noise is assumed to be zero mean, the wavelet decomposition level at
//! which the mean becomes non-zero should be used for decomposition, since further
//! decomposition would mean that actual trends in the data are being interpreted as noise."
//!
//! **The test.** The record is decomposed to pywt's `dwt_max_level`. The noise σ is estimated
//! from the finest details (median |cD1| / 0.6745, as for the universal threshold); an
//! orthonormal transform gives white noise that σ at every level. For each level j, finest
//! from level 2 on (level 1 is the noise reference), its detail coefficients without the
//! `⌈(F−1)/2⌉` at each end that the border extension makes (F the filter length) are cut into
//! blocks of [`BLOCK`] = 2, and each block's mean is tested for zero: `z_i = Σ_block d / (σ √2)`
//! is standard normal under "noise only", and the level's mean is **non-zero** when
//! `Σ z_i² > χ²_{B; 0.999}` (B blocks, Wilson–Hilferty quantile).
//! The mean is tested per block, not over the whole level, because the whole-level mean of an
//! orthogonal wavelet's details is zero for ANY signal (the integer translates of a wavelet sum
//! to zero), apart from border effects: the literal test would measure the record's ends, not
//! its trends. The chosen level is the one above the first non-zero level, j − 1 (at least 1):
//! zeroing details whose mean is non-zero would throw away the "actual trends in the data"
//! the chapter wants kept. If no level's mean is non-zero (noise all the way down) the
//! maximum level is used; a level with fewer than 4 blocks ends the search at the level before.
//!
//! **Where it fails.** (1) Signal content weaker than the noise in a level's band is not seen
//! (at the chapter's SNR of 4–5 dB, a component has to carry a fair share of the signal within
//! one octave): the search then goes deeper and removes it. (2) Coloured noise (rate random
//! walk, a Gauss–Markov bias, a vibration) has correlated details, which the test takes for a
//! trend: it stops early, leaving that noise in (the chapter keeps low-frequency errors for the
//! stochastic model anyway). (3) A signal without a level-by-level band edge (a step, a
//! manoeuvre that starts abruptly) spreads over every level and stops the search at 1 or 2.
//! (4) A record of pure noise goes to the maximum level, whose approximation is nearly the mean:
//! right for noise, not what a user who wanted a filter expects. (5) σ from the finest details
//! is wrong if the signal reaches level 1 (then everything is "noise-like" and the level is 1).

use crate::dwt::{dwt_max_level, wavedec};
use crate::{DenoiseError, Mode, Wavelet};

/// Coefficients per block of the local-mean test: pairs. Chosen on chapter-style test signals
/// (tones to 2–9 Hz at 100 Hz, SNR 4.5 dB, db4): blocks of 1 (a test of every coefficient's
/// mean, i.e. of the details' energy) stop a level early on the leakage of db4's wide
/// transition band, blocks of 8 average the oscillating details of a tone to zero and go too deep;
/// pairs picked the best fixed level on 5 of 6 such signals.
pub const BLOCK: usize = 2;
/// Significance of each level's test.
pub const ALPHA: f64 = 1e-3;
/// Fewest blocks a level needs to be tested.
pub const MIN_BLOCKS: usize = 4;

/// One level's test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelTest {
    pub level: usize,
    /// Blocks of [`BLOCK`] coefficients tested (borders excluded).
    pub blocks: usize,
    /// Mean of the level's interior coefficients (reported; it is not the test).
    pub mean: f64,
    /// The statistic Σ z_i² over the blocks, and the χ² quantile it is compared with.
    pub chi2: f64,
    pub critical: f64,
}

impl LevelTest {
    /// The level's details have a non-zero (local) mean.
    pub fn non_zero(&self) -> bool {
        self.chi2 > self.critical
    }
}

/// The chosen level and the tests that chose it.
#[derive(Debug, Clone, PartialEq)]
pub struct AutoLevel {
    pub level: usize,
    pub tests: Vec<LevelTest>,
    /// Why the search stopped.
    pub reason: String,
}

/// The level the chapter's criterion picks for `x` (see the module docs).
pub fn auto_level(x: &[f64], w: &Wavelet, mode: Mode) -> Result<AutoLevel, DenoiseError> {
    let max = dwt_max_level(x.len(), w.filter_len());
    if max == 0 {
        return Err(DenoiseError::LevelTooDeep { level: 1, max, len: x.len(), wavelet: w.name() });
    }
    let dec = wavedec(x, w, mode, Some(max))?;
    let border = (w.filter_len() - 1).div_ceil(2);
    let interior = |d: &[f64]| -> Vec<f64> {
        if d.len() > 2 * border { d[border..d.len() - border].to_vec() } else { Vec::new() }
    };
    // The noise σ: the median absolute finest detail / 0.6745 (as for the universal threshold);
    // an orthonormal transform gives white noise the same σ at every level.
    let mut abs1: Vec<f64> = interior(&dec.details[0]).iter().map(|v| v.abs()).collect();
    abs1.sort_by(f64::total_cmp);
    let sigma = if abs1.is_empty() { 0.0 } else { abs1[abs1.len() / 2] / 0.6745 };
    if sigma <= 0.0 || sigma.is_nan() {
        return Ok(AutoLevel {
            level: 1,
            tests: Vec::new(),
            reason: "no noise in the finest details: level 1".into(),
        });
    }
    let block = BLOCK;
    let mut tests = Vec::new();
    for (j, d) in dec.details.iter().enumerate().skip(1) {
        let level = j + 1;
        let inner = interior(d);
        let blocks = inner.len() / block;
        if blocks < MIN_BLOCKS {
            return Ok(AutoLevel {
                level: (level - 1).max(1),
                tests,
                reason: format!(
                    "level {level} has too few coefficients to test ({blocks} blocks of {BLOCK} < {MIN_BLOCKS}): level {}",
                    (level - 1).max(1)
                ),
            });
        }
        let chi2: f64 = inner
            .chunks_exact(block)
            .map(|c| {
                let z = c.iter().sum::<f64>() / (sigma * (block as f64).sqrt());
                z * z
            })
            .sum();
        let mean = inner.iter().sum::<f64>() / inner.len() as f64;
        let t = LevelTest { level, blocks, mean, chi2, critical: chi2_quantile(blocks as f64, 1.0 - ALPHA) };
        tests.push(t);
        if t.non_zero() {
            let chosen = (level - 1).max(1);
            return Ok(AutoLevel {
                level: chosen,
                tests,
                reason: format!(
                    "the level-{level} details have a non-zero mean (χ² {chi2:.1} > {:.1} over {blocks} blocks): level {chosen}",
                    t.critical
                ),
            });
        }
    }
    Ok(AutoLevel {
        level: max,
        tests,
        reason: format!("no level's details have a non-zero mean: the maximum level {max}"),
    })
}

/// The `p` quantile of χ² with `k` degrees of freedom (Wilson–Hilferty; within 1.5 % for k ≥ 4, 0.3 % for k ≥ 30).
pub fn chi2_quantile(k: f64, p: f64) -> f64 {
    let z = normal_quantile(p);
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

/// The standard normal quantile (Acklam's rational approximation, relative error < 1.2e-9).
#[allow(clippy::excessive_precision)] // Acklam's published coefficients, as printed
fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383577518672690e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise(n: usize, seed: u64) -> Vec<f64> {
        // A small xorshift with Box–Muller: deterministic, no dependency.
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut u = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        (0..n).map(|_| (-2.0 * u().ln()).sqrt() * (2.0 * std::f64::consts::PI * u()).cos()).collect()
    }

    #[test]
    fn pure_noise_decomposes_to_the_maximum_level() {
        let w = Wavelet::from_name("db4").unwrap();
        let mut deepest = 0;
        for seed in 1..=10 {
            let a = auto_level(&noise(4096, seed), &w, Mode::Symmetric).unwrap();
            deepest += usize::from(a.tests.iter().all(|t| !t.non_zero()));
        }
        assert!(deepest >= 9, "{deepest} of 10 noise records went to the bottom");
    }

    #[test]
    fn the_chi2_quantile_matches_tables() {
        // χ²_{k; 0.999}: 18.47 (k = 4), 29.59 (10), 59.70 (30), 149.45 (100).
        for (k, q) in [(4.0, 18.467), (10.0, 29.588), (30.0, 59.703), (100.0, 149.449)] {
            assert!(
                (chi2_quantile(k, 0.999) / q - 1.0).abs() < if k < 30.0 { 0.015 } else { 0.003 },
                "{k}: {}",
                chi2_quantile(k, 0.999)
            );
        }
        assert!((normal_quantile(0.975) - 1.959_963_985).abs() < 1e-8);
    }

    #[test]
    fn a_trend_stops_the_decomposition_where_it_shows() {
        // A slow sine (period ~1900 samples) of amplitude 3 under unit noise: invisible in the
        // fine details, its local mean shows at a coarse level.
        let w = Wavelet::from_name("db1").unwrap();
        let x: Vec<f64> =
            noise(4096, 3).iter().enumerate().map(|(i, v)| v + (i as f64 / 300.0).sin() * 3.0).collect();
        let a = auto_level(&x, &w, Mode::Symmetric).unwrap();
        assert!(a.level >= 2 && a.level <= 7, "{a:?}");
        assert!(a.reason.contains("non-zero"), "{a:?}");
        let last = a.tests.last().unwrap();
        assert!(last.non_zero() && last.level == a.level + 1);
        assert!(a.tests[..a.tests.len() - 1].iter().all(|t| !t.non_zero()));
    }
}
