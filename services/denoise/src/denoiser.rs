//! Offline wavelet denoising of a whole record: `wavedec` → threshold the details → `waverec`,
//! trimmed to the input length.

use crate::dwt::{Details, Workspace, decompose, recompose, resolve_level};
use crate::threshold::{self, Sigma, Threshold};
use crate::{DenoiseError, Mode, Wavelet};

/// Wavelet denoising settings: wavelet, level, border mode, what is done to the details.
#[derive(Debug, Clone, PartialEq)]
pub struct WaveletDenoiser {
    pub wavelet: Wavelet,
    /// Decomposition level; `None` = pywt's `dwt_max_level` for the record's length.
    pub level: Option<usize>,
    pub mode: Mode,
    pub threshold: Threshold,
    /// The noise estimate of the universal threshold (unused by [`Threshold::Approx`]).
    pub sigma: Sigma,
}

impl WaveletDenoiser {
    /// The chapter's method: `wavelet` to `level`, details zeroed, symmetric borders.
    pub fn approx(wavelet: Wavelet, level: usize) -> Self {
        Self {
            wavelet,
            level: Some(level),
            mode: Mode::Symmetric,
            threshold: Threshold::Approx,
            sigma: Sigma::Finest,
        }
    }

    /// Denoises `x` (any length the level allows); the result has `x.len()` samples.
    ///
    /// The transform's scratch buffers are the calling thread's, kept from one call to the next
    /// (up to about 2.5 values per sample of the longest record so far).
    pub fn denoise(&self, x: &[f64]) -> Result<Vec<f64>, DenoiseError> {
        let level = resolve_level(x.len(), &self.wavelet, self.level)?;
        let mut out = Vec::new();
        Workspace::with_local(|ws| self.run(ws, x, level, &mut None, &mut out));
        Ok(out)
    }

    /// Like [`denoise`](Self::denoise) but with given per-level thresholds (finest first)
    /// instead of the universal rule's: what the block stream does after its first block.
    pub fn denoise_with_thresholds(&self, x: &[f64], lambdas: &[f64]) -> Result<Vec<f64>, DenoiseError> {
        let level = resolve_level(x.len(), &self.wavelet, self.level)?;
        if lambdas.len() != level {
            return Err(DenoiseError::ThresholdCount { given: lambdas.len(), level });
        }
        let mut out = Vec::new();
        Workspace::with_local(|ws| self.run(ws, x, level, &mut Some(lambdas.to_vec()), &mut out));
        Ok(out)
    }

    /// The per-level universal thresholds (finest first) that [`denoise`](Self::denoise) uses
    /// on `x`; empty for [`Threshold::Approx`].
    pub fn thresholds(&self, x: &[f64]) -> Result<Vec<f64>, DenoiseError> {
        let level = resolve_level(x.len(), &self.wavelet, self.level)?;
        if self.threshold == Threshold::Approx {
            return Ok(Vec::new());
        }
        Ok(Workspace::with_local(|ws| {
            decompose(ws, x, &self.wavelet, self.mode, level, true);
            threshold::universal_thresholds(&ws.details, x.len(), self.sigma)
        }))
    }

    /// The universal thresholds [`run`](Self::run) sets on `x` at `level` (no level check).
    pub(crate) fn universal_thresholds_at(&self, ws: &mut Workspace, x: &[f64], level: usize) -> Vec<f64> {
        decompose(ws, x, &self.wavelet, self.mode, level, true);
        threshold::universal_thresholds(&ws.details, x.len(), self.sigma)
    }

    /// The core, without level checks (the block stream transforms segments of any length):
    /// denoises `x` at `level` into `out` (trimmed to `x.len()`). Soft and hard thresholds use
    /// `lambdas` if set, else set it to the universal rule's; approximation-only leaves it alone.
    pub(crate) fn run(
        &self,
        ws: &mut Workspace,
        x: &[f64],
        level: usize,
        lambdas: &mut Option<Vec<f64>>,
        out: &mut Vec<f64>,
    ) {
        let with_details = self.threshold != Threshold::Approx;
        decompose(ws, x, &self.wavelet, self.mode, level, with_details);
        let details = if with_details {
            let l = lambdas
                .get_or_insert_with(|| threshold::universal_thresholds(&ws.details, x.len(), self.sigma));
            Details::Threshold(self.threshold, l)
        } else {
            Details::Zero
        };
        recompose(ws, &self.wavelet, self.mode, details, out);
        out.truncate(x.len());
    }

    /// `db4 level 3 approx symmetric`, `db8 level max soft (per-level σ) periodization`.
    pub fn describe(&self) -> String {
        let level = self.level.map_or_else(|| "max".to_owned(), |l| l.to_string());
        let sigma = match (self.threshold, self.sigma) {
            (Threshold::Approx, _) => String::new(),
            (_, s) => format!(" (universal λ, σ {})", s.as_str()),
        };
        format!("{} level {level} {}{sigma} {}", self.wavelet, self.threshold.as_str(), self.mode)
    }
}
