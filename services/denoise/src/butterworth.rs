//! Butterworth low-pass, the conventional baseline of §3.12: design (bilinear transform with
//! pre-warping, as `scipy.signal.butter(order, cutoff_hz, fs=rate_hz, output='sos')`), zero-phase
//! forward-backward filtering offline (as `scipy.signal.sosfiltfilt`), causal filtering live.
//!
//! Second-order sections, each scaled to unit DC gain, in transposed direct form II. Offline,
//! the record is extended at both ends by odd reflection of `3·(order+1)` samples (scipy's
//! default `padtype='odd'`, `padlen`), each pass starts from the steady state of its first input
//! sample (scipy's `sosfilt_zi`), and the padding is dropped. The causal filter also starts from
//! the steady state of the first sample, so a constant input (gravity on an accelerometer) passes
//! without a start-up transient; its phase lag is that of the filter itself, it adds no buffering.

use crate::DenoiseError;

/// Highest order accepted (sections are stable far beyond; higher orders buy nothing here).
pub const MAX_ORDER: usize = 20;

/// One second-order section `b0 + b1 z⁻¹ + b2 z⁻²` over `1 + a1 z⁻¹ + a2 z⁻²`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Section {
    b: [f64; 3],
    /// `[a1, a2]` (a0 = 1).
    a: [f64; 2],
}

impl Section {
    /// State of the transposed direct form II in steady state for a constant input `x0`
    /// (unit DC gain: the output is `x0` too).
    fn steady_state(&self, x0: f64) -> [f64; 2] {
        [(1.0 - self.b[0]) * x0, (self.b[2] - self.a[1]) * x0]
    }

    #[inline]
    fn step(&self, z: &mut [f64; 2], x: f64) -> f64 {
        let y = self.b[0] * x + z[0];
        z[0] = self.b[1] * x - self.a[0] * y + z[1];
        z[1] = self.b[2] * x - self.a[1] * y;
        y
    }
}

/// A digital Butterworth low-pass filter.
#[derive(Debug, Clone, PartialEq)]
pub struct Butterworth {
    order: usize,
    cutoff_hz: f64,
    sample_rate_hz: f64,
    sections: Vec<Section>,
}

impl Butterworth {
    /// Designs an `order`-pole low-pass with −3 dB at `cutoff_hz` for samples at `sample_rate_hz`.
    pub fn new(order: usize, cutoff_hz: f64, sample_rate_hz: f64) -> Result<Self, DenoiseError> {
        if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
            return Err(DenoiseError::BadSampleRate { rate_hz: sample_rate_hz });
        }
        if order == 0 || order > MAX_ORDER {
            return Err(DenoiseError::BadOrder { order, max: MAX_ORDER });
        }
        let nyquist_hz = sample_rate_hz / 2.0;
        if !(cutoff_hz.is_finite() && cutoff_hz > 0.0) {
            return Err(DenoiseError::BadCutoff { cutoff_hz });
        }
        if cutoff_hz >= nyquist_hz {
            return Err(DenoiseError::CutoffAboveNyquist { cutoff_hz, nyquist_hz, rate_hz: sample_rate_hz });
        }
        // Pre-warped analog cutoff for the bilinear map s = (z − 1)/(z + 1).
        let omega = (core::f64::consts::PI * cutoff_hz / sample_rate_hz).tan();
        let mut sections = Vec::with_capacity(order.div_ceil(2));
        for k in 0..order / 2 {
            // Analog pole pair at Ω·e^{±iθ}, θ in the left half plane.
            let theta = core::f64::consts::PI * (2 * k + 1 + order) as f64 / (2 * order) as f64;
            let (sr, si) = (omega * theta.cos(), omega * theta.sin());
            // z = (1 + s)/(1 − s).
            let den = (1.0 - sr) * (1.0 - sr) + si * si;
            let zr = ((1.0 + sr) * (1.0 - sr) - si * si) / den;
            let zi = (2.0 * si) / den;
            let a1 = -2.0 * zr;
            let a2 = zr * zr + zi * zi;
            let g = (1.0 + a1 + a2) / 4.0;
            sections.push(Section { b: [g, 2.0 * g, g], a: [a1, a2] });
        }
        if !order.is_multiple_of(2) {
            let p = (1.0 - omega) / (1.0 + omega);
            let g = (1.0 - p) / 2.0;
            sections.push(Section { b: [g, g, 0.0], a: [-p, 0.0] });
        }
        Ok(Self { order, cutoff_hz, sample_rate_hz, sections })
    }

    pub fn order(&self) -> usize {
        self.order
    }
    pub fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }

    /// Odd-reflection padding of [`filtfilt`](Self::filtfilt) at each end: `3·(order+1)`.
    pub fn padlen(&self) -> usize {
        3 * (self.order + 1)
    }

    /// |H(e^{iω})| at `f_hz`.
    pub fn gain(&self, f_hz: f64) -> f64 {
        let w = 2.0 * core::f64::consts::PI * f_hz / self.sample_rate_hz;
        self.sections
            .iter()
            .map(|s| {
                let z1 = (w.cos(), -w.sin());
                let z2 = ((2.0 * w).cos(), -(2.0 * w).sin());
                let num = (s.b[0] + s.b[1] * z1.0 + s.b[2] * z2.0, s.b[1] * z1.1 + s.b[2] * z2.1);
                let den = (1.0 + s.a[0] * z1.0 + s.a[1] * z2.0, s.a[0] * z1.1 + s.a[1] * z2.1);
                num.0.hypot(num.1) / den.0.hypot(den.1)
            })
            .product()
    }

    /// Causal filtering of `x`, starting from the steady state of `x[0]`.
    pub fn filter(&self, x: &[f64]) -> Vec<f64> {
        let mut c = self.causal();
        x.iter().map(|&v| c.step(v)).collect()
    }

    /// The causal filter as a stream (one output per input, no delay).
    pub fn causal(&self) -> CausalLowpass {
        CausalLowpass { sections: self.sections.clone(), state: Vec::new() }
    }

    /// Zero-phase forward-backward filtering (scipy `sosfiltfilt` with its defaults): the
    /// magnitude response squared, no phase lag. Needs more than [`padlen`](Self::padlen) samples.
    pub fn filtfilt(&self, x: &[f64]) -> Result<Vec<f64>, DenoiseError> {
        let n = x.len();
        let pad = self.padlen();
        if n <= pad {
            return Err(DenoiseError::TooShortForLowpass { len: n, padlen: pad, order: self.order });
        }
        let mut ext = Vec::with_capacity(n + 2 * pad);
        ext.extend((0..pad).map(|k| 2.0 * x[0] - x[pad - k]));
        ext.extend_from_slice(x);
        ext.extend((0..pad).map(|k| 2.0 * x[n - 1] - x[n - 2 - k]));
        let pass = |v: &mut [f64]| {
            let mut c = self.causal();
            v.iter_mut().for_each(|y| *y = c.step(*y));
        };
        pass(&mut ext);
        ext.reverse();
        pass(&mut ext);
        ext.reverse();
        Ok(ext[pad..pad + n].to_vec())
    }
}

/// The causal Butterworth filter of the live chain.
#[derive(Debug, Clone)]
pub struct CausalLowpass {
    sections: Vec<Section>,
    state: Vec<[f64; 2]>,
}

impl CausalLowpass {
    /// Filters one sample; the first one sets the steady state.
    pub fn step(&mut self, x: f64) -> f64 {
        if self.state.is_empty() {
            self.state = self.sections.iter().map(|s| s.steady_state(x)).collect();
        }
        let mut u = x;
        for (s, z) in self.sections.iter().zip(self.state.iter_mut()) {
            u = s.step(z, u);
        }
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn butterworth_gain_is_one_at_dc_and_minus_3_db_at_the_cutoff() {
        for order in 1..=8 {
            let b = Butterworth::new(order, 5.0, 100.0).unwrap();
            assert!((b.gain(0.0) - 1.0).abs() < 1e-12, "order {order}");
            assert!((b.gain(5.0) - core::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12, "order {order}");
            assert!(b.gain(49.999) < 1e-3, "order {order}");
        }
    }

    #[test]
    fn a_constant_passes_both_filters_unchanged() {
        let b = Butterworth::new(4, 2.0, 100.0).unwrap();
        let x = vec![-9.80665; 200];
        for y in b.filter(&x).iter().chain(&b.filtfilt(&x).unwrap()) {
            assert!((y - x[0]).abs() < 1e-12);
        }
    }

    #[test]
    fn bad_lowpass_parameters_are_errors_with_clear_messages() {
        let e = Butterworth::new(4, 50.0, 100.0).unwrap_err().to_string();
        assert_eq!(e, "cutoff 50 Hz is not below the Nyquist frequency 50 Hz of 100 Hz samples");
        assert!(Butterworth::new(0, 1.0, 100.0).unwrap_err().to_string().contains("order 0"));
        assert!(Butterworth::new(4, -1.0, 100.0).is_err());
        assert!(Butterworth::new(4, 1.0, f64::NAN).is_err());
        let b = Butterworth::new(4, 1.0, 100.0).unwrap();
        assert!(b.filtfilt(&[0.0; 15]).unwrap_err().to_string().contains("more than 15"));
    }
}
