//! strapsim-denoise: de-noising of raw IMU samples (SPEC §7, the chapter's §3.12), offline over a
//! whole record and live as the `denoise` stage (`imu/raw` → `imu/clean`). Pure f64, no I/O.
//!
//! # What is modelled
//!
//! - The discrete wavelet transform with the Daubechies wavelets db1 … db20 ([`Wavelet`], filters
//!   as PyWavelets has them), single level ([`dwt`], [`idwt`]) and multilevel ([`wavedec`],
//!   [`waverec`]) to a level L or pywt's [`dwt_max_level`], border modes `symmetric` and
//!   `periodization` ([`Mode`]) with PyWavelets' exact semantics: coefficient lengths, odd lengths,
//!   `waverec`'s trimming. Results agree with PyWavelets 1.8 to ≤ 1e-9 (a committed fixture, see
//!   `tests/pywt_agreement.rs`).
//! - Wavelet denoising ([`WaveletDenoiser`]): approximation-only reconstruction (the chapter's
//!   method: every detail zeroed), or soft / hard thresholding of every detail level with the
//!   universal threshold λ = σ√(2 ln n), σ = median(|cD1|)/0.6745, or σ per level
//!   ([`threshold`] has the conventions).
//! - Baselines: Butterworth low-pass ([`Butterworth`]: zero-phase forward-backward offline as
//!   scipy's `sosfiltfilt`, causal live) and a centred moving average ([`MovingAverage`]).
//! - The figure of merit [`snr_db`]: `10 log10(Σ s² / Σ (x − s)²)` against the clean signal `s`.
//! - The live form ([`DenoiseStage`], a [`strapsim_protocol::Stage`]): block-wise wavelet
//!   transforms whose output equals the offline transform (exactly in `symmetric` mode, away from
//!   the record's ends in `periodization` mode), with a constant latency that is a property of
//!   the configuration ([`DenoiseConfig::latency_samples`], [`stream`] explains it).
//! - The `[denoise]` section of a scenario ([`DenoiseSpec`] → [`DenoiseConfig`]).
//!
//! # What to expect (white noise)
//!
//! An orthogonal level-L approximation keeps exactly 2^−L of white noise's power, so
//! approximation-only denoising improves the SNR of a slowly varying signal in white noise by at
//! most 10·log10(2^L) dB: 9.03 dB at the chapter's L = 3, 15.05 dB at L = 5, 18.06 dB at L = 6.
//! The chapter's 13.3–14.7 dB at L = 3 (table 3.5) therefore cannot come from white noise; on a
//! scenario's ideal IMU plus white noise strapsim needs L ≥ 6 (db4, 100 Hz) for ≥ 14 dB on every
//! column, and a Butterworth low-pass at the same band edge does about as well.
//!
//! # What is not
//!
//! - Other wavelet families (symlets, coiflets, biorthogonal), other pywt border modes, the
//!   stationary (undecimated) transform, SURE / minimax thresholds.
//! - Choosing the level automatically (the chapter picks L "where the mean of the details stops
//!   being zero"; the level is a parameter here).
//! - Noise whose σ changes during a record: the live soft/hard thresholds are estimated once,
//!   on the first block, and then kept.
//! - The causal low-pass is not the zero-phase one: live and offline low-pass outputs differ
//!   (the live filter has the phase lag of a Butterworth filter).

pub mod auto_level;
mod butterworth;
mod cascade;
mod config;
mod denoiser;
pub mod dwt;
mod filters;
mod moving_average;
mod polyphase;
pub mod stream;
pub mod threshold;
mod wavelet;

pub use auto_level::{AutoLevel, LevelTest, auto_level, chi2_quantile};
pub use butterworth::{Butterworth, CausalLowpass};
pub use config::{DEFAULT_BLOCK, DenoiseConfig, DenoiseSettings, DenoiseSpec, LevelSpec, Method, MethodKind};
pub use denoiser::WaveletDenoiser;
pub use dwt::{Decomposition, Mode, dwt, dwt_coeff_len, dwt_max_level, idwt, wavedec, waverec};
pub use moving_average::{MovingAverage, MovingAverageStream};
pub use stream::{BlockWavelet, ChannelStream, DenoiseStage, footprint};
pub use threshold::{Sigma, Threshold};
pub use wavelet::Wavelet;

/// What went wrong: a parameter that cannot work, or data that does not fit it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DenoiseError {
    /// Not one of db1 … db20 (or haar).
    #[error("unknown wavelet `{name}`: expected db1 … db20 (or haar = db1)")]
    UnknownWavelet { name: String },
    /// Level 0 decomposes nothing.
    #[error("level 0 decomposes nothing: expected a level ≥ 1")]
    LevelZero,
    /// The signal is too short for the requested level.
    #[error("level {level} is too deep for {len} samples with {wavelet}: at most {max} (pywt dwt_max_level)")]
    LevelTooDeep { level: usize, max: usize, len: usize, wavelet: String },
    /// An empty signal.
    #[error("the signal is empty")]
    EmptySignal,
    /// `idwt`: approximation and detail coefficients of different lengths.
    #[error("coefficient lengths differ: {approx} approximation, {detail} detail")]
    CoefficientLengths { approx: usize, detail: usize },
    /// `idwt`: fewer coefficients than a reconstruction needs.
    #[error("{len} coefficients are too few for an inverse {wavelet} {mode} transform (at least {min})")]
    CoefficientsTooShort { len: usize, min: usize, wavelet: String, mode: Mode },
    /// Thresholds given for a different number of levels.
    #[error("{given} thresholds given for {level} levels")]
    ThresholdCount { given: usize, level: usize },
    /// Sample rate not finite and positive.
    #[error("sample rate must be a finite number > 0 Hz, found {rate_hz}")]
    BadSampleRate { rate_hz: f64 },
    /// Cutoff not finite and positive.
    #[error("cutoff must be a finite frequency > 0 Hz, found {cutoff_hz}")]
    BadCutoff { cutoff_hz: f64 },
    /// Cutoff at or above the Nyquist frequency.
    #[error(
        "cutoff {cutoff_hz} Hz is not below the Nyquist frequency {nyquist_hz} Hz of {rate_hz} Hz samples"
    )]
    CutoffAboveNyquist { cutoff_hz: f64, nyquist_hz: f64, rate_hz: f64 },
    /// Butterworth order 0 or too high.
    #[error("Butterworth order {order} is not in 1 ..= {max}")]
    BadOrder { order: usize, max: usize },
    /// The `lowpass` method without a cutoff.
    #[error("the lowpass method needs a cutoff frequency (cutoff_hz)")]
    LowpassNeedsCutoff,
    /// The record is too short for the zero-phase filter's padding.
    #[error("{len} samples are too few for zero-phase filtering with order {order}: need more than {padlen}")]
    TooShortForLowpass { len: usize, padlen: usize, order: usize },
    /// Moving-average window 0 or even.
    #[error("moving-average window must be odd (centred) and ≥ 1, found {window}")]
    BadWindow { window: usize },
    /// Live block of 0 samples.
    #[error("block must be at least 1 sample")]
    BadBlock,
    /// `level = "max"` in the live form.
    #[error("the live stream needs an explicit level: the maximum level depends on the record length")]
    StreamNeedsLevel,
    /// A level the live form does not take.
    #[error("level {level} is too deep for the live stream: at most {max}")]
    StreamLevelTooDeep { level: usize, max: usize },
    /// `snr_db` of signals of different lengths.
    #[error("signal has {signal} samples but the reference {reference}")]
    LengthMismatch { signal: usize, reference: usize },
}

/// SNR in dB of `x` against the clean signal `clean` (SPEC §7): `10 log10(Σ s² / Σ (x − s)²)`.
/// +∞ when `x` equals `clean`; −∞ when `clean` is all zero and `x` is not.
pub fn snr_db(clean: &[f64], x: &[f64]) -> Result<f64, DenoiseError> {
    if clean.len() != x.len() {
        return Err(DenoiseError::LengthMismatch { signal: x.len(), reference: clean.len() });
    }
    if clean.is_empty() {
        return Err(DenoiseError::EmptySignal);
    }
    let signal: f64 = clean.iter().map(|s| s * s).sum();
    let noise: f64 = clean.iter().zip(x).map(|(s, v)| (v - s) * (v - s)).sum();
    if noise == 0.0 {
        return Ok(f64::INFINITY);
    }
    Ok(10.0 * (signal / noise).log10())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snr_is_ten_log_ten_of_signal_over_error_energy() {
        let s = [1.0, -1.0, 1.0, -1.0];
        let x = [1.1, -0.9, 0.9, -1.1];
        assert!((snr_db(&s, &x).unwrap() - 20.0).abs() < 1e-12);
        assert_eq!(snr_db(&s, &s).unwrap(), f64::INFINITY);
        assert_eq!(snr_db(&[0.0; 2], &[1.0; 2]).unwrap(), f64::NEG_INFINITY);
        assert!(snr_db(&s, &x[..3]).is_err());
    }
}
