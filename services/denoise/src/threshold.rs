//! Thresholding of wavelet details: pywt's `threshold` (soft, hard) and the universal threshold
//! λ = σ√(2 ln n) with the MAD noise estimate σ = median(|cD|)/0.6745 (SPEC §7).
//!
//! Conventions, chosen to match the usual PyWavelets recipe and MATLAB's `wden`:
//! - `n` is the length of the signal being denoised (not of a coefficient band);
//! - [`Sigma::Finest`]: one σ from the finest details `cD1` for every level (`wden` `'sln'`);
//!   [`Sigma::PerLevel`]: σ_j from `cD_j` for level j, λ_j = σ_j√(2 ln n) (`wden` `'mln'`);
//! - the median of an even count is the mean of the two middle values (numpy's);
//! - 0.6745 is the constant SPEC §7 and MATLAB's `wnoisest` use; scikit-image uses
//!   Φ⁻¹(0.75) = 0.6744897…, which gives a σ larger by 1.5e-6 relative.

use serde::Deserialize;

/// The MAD-to-σ constant of SPEC §7: the median of |N(0, 1)| is ≈ 0.6745.
pub const MAD_TO_SIGMA: f64 = 0.6745;

/// What to do with the details before reconstruction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Threshold {
    /// The chapter's method (§3.12): every detail zeroed; the result is the level-L approximation.
    Approx,
    /// pywt `threshold(mode='soft')`: `x·max(0, 1 − λ/|x|)`.
    Soft,
    /// pywt `threshold(mode='hard')`: `x` where `|x| ≥ λ`, else 0.
    Hard,
}

impl Threshold {
    pub fn as_str(self) -> &'static str {
        match self {
            Threshold::Approx => "approx",
            Threshold::Soft => "soft",
            Threshold::Hard => "hard",
        }
    }
}

impl core::str::FromStr for Threshold {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "approx" => Ok(Threshold::Approx),
            "soft" => Ok(Threshold::Soft),
            "hard" => Ok(Threshold::Hard),
            _ => Err(format!("unknown threshold `{s}`: expected approx, soft or hard")),
        }
    }
}

/// Which details the noise level σ of the universal threshold is estimated from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Sigma {
    /// σ = median(|cD1|)/0.6745, one threshold for all levels.
    #[default]
    Finest,
    /// σ_j = median(|cD_j|)/0.6745 per level (level-dependent thresholds, for coloured noise).
    PerLevel,
}

impl Sigma {
    pub fn as_str(self) -> &'static str {
        match self {
            Sigma::Finest => "finest",
            Sigma::PerLevel => "per-level",
        }
    }
}

impl core::str::FromStr for Sigma {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "finest" => Ok(Sigma::Finest),
            "per-level" => Ok(Sigma::PerLevel),
            _ => Err(format!("unknown sigma estimate `{s}`: expected finest or per-level")),
        }
    }
}

/// The median (numpy's: mean of the two middle values for an even count); NaN if empty.
pub fn median(values: &[f64]) -> f64 {
    median_in_place(&mut values.to_vec())
}

/// [`median`] of `values`, reordering them instead of copying.
pub fn median_in_place(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let n = v.len();
    let (_, hi, _) = v.select_nth_unstable_by(n / 2, f64::total_cmp);
    let hi = *hi;
    if !n.is_multiple_of(2) {
        return hi;
    }
    let lo = v[..n / 2].iter().copied().fold(f64::NEG_INFINITY, f64::max);
    // numpy computes mean([lo, hi]) as (lo + hi) / 2.
    (lo + hi) / 2.0
}

/// σ = median(|d|)/0.6745.
pub fn mad_sigma(details: &[f64]) -> f64 {
    let mut abs: Vec<f64> = details.iter().map(|d| d.abs()).collect();
    median_in_place(&mut abs) / MAD_TO_SIGMA
}

/// λ = σ√(2 ln n) for an `n`-sample signal.
pub fn universal_threshold(sigma: f64, n: usize) -> f64 {
    sigma * (2.0 * (n as f64).ln()).sqrt()
}

/// The per-level thresholds (`[λ_1, …, λ_L]`, finest first) of the universal rule for the
/// details `details` (finest first) of an `n`-sample signal.
pub fn universal_thresholds(details: &[Vec<f64>], n: usize, sigma: Sigma) -> Vec<f64> {
    match sigma {
        Sigma::Finest => {
            let l = universal_threshold(mad_sigma(&details[0]), n);
            vec![l; details.len()]
        }
        Sigma::PerLevel => details.iter().map(|d| universal_threshold(mad_sigma(d), n)).collect(),
    }
}

/// Soft thresholding in pywt's arithmetic: `x·max(0, 1 − λ/|x|)` (0 for x = 0).
#[inline]
pub fn soft(x: f64, lambda: f64) -> f64 {
    let keep = 1.0 - lambda / x.abs();
    x * keep.max(0.0)
}

/// Hard thresholding as pywt: `x` where `|x| ≥ λ`, else 0.
#[inline]
pub fn hard(x: f64, lambda: f64) -> f64 {
    if x.abs() < lambda { 0.0 } else { x }
}

/// Applies `kind` with `lambdas[j]` to `details[j]` in place (nothing for [`Threshold::Approx`]).
pub fn apply(details: &mut [Vec<f64>], kind: Threshold, lambdas: &[f64]) {
    for (d, &l) in details.iter_mut().zip(lambdas) {
        match kind {
            Threshold::Approx => {}
            Threshold::Soft => d.iter_mut().for_each(|x| *x = soft(*x, l)),
            Threshold::Hard => d.iter_mut().for_each(|x| *x = hard(*x, l)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_an_even_count_is_the_mean_of_the_two_middle_values() {
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&[5.0, 1.0, 3.0]), 3.0);
        assert_eq!(median(&[7.0]), 7.0);
        assert!(median(&[]).is_nan());
    }

    #[test]
    fn soft_and_hard_thresholds_match_pywavelets_definitions() {
        assert_eq!(soft(3.0, 1.0), 2.0);
        assert_eq!(soft(-3.0, 1.0), -2.0);
        assert_eq!(soft(0.5, 1.0), 0.0);
        assert_eq!(soft(0.0, 1.0), 0.0);
        assert_eq!(hard(1.0, 1.0), 1.0);
        assert_eq!(hard(-0.999, 1.0), 0.0);
        assert_eq!(hard(-2.0, 1.0), -2.0);
    }

    #[test]
    fn universal_threshold_of_unit_noise_over_a_thousand_samples_is_about_3_7() {
        assert!((universal_threshold(1.0, 1000) - 3.7169).abs() < 1e-4);
        let d = vec![vec![1.0, -1.0, 2.0, -2.0], vec![10.0, 10.0]];
        let l = universal_thresholds(&d, 8, Sigma::Finest);
        assert_eq!(l[0], l[1]);
        assert_eq!(l[0], 1.5 / MAD_TO_SIGMA * (2.0 * 8f64.ln()).sqrt());
        let l = universal_thresholds(&d, 8, Sigma::PerLevel);
        assert_eq!(l[1], 10.0 / MAD_TO_SIGMA * (2.0 * 8f64.ln()).sqrt());
    }
}
