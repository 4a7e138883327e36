//! The `[denoise]` section of a scenario: as written in TOML ([`DenoiseSpec`]), as plain settings
//! ([`DenoiseSettings`], what the CLI's flags override) and validated ([`DenoiseConfig`]).
//!
//! ```toml
//! [denoise]
//! method = "wavelet"        # wavelet (default) | lowpass | moving-average | none
//! wavelet = "db4"           # db1 … db20 (haar = db1)
//! level = 3                 # ≥ 1, or "max" (offline only: pywt dwt_max_level of the record)
//! threshold = "approx"      # approx (the chapter's: details zeroed) | soft | hard
//! sigma = "finest"          # soft/hard: σ from cD1 (finest) or per level (per-level)
//! mode = "symmetric"        # symmetric | periodization (PyWavelets' meaning)
//! block = 64                # live: outputs per block transform; latency = block + look-ahead − 1
//!
//! # method = "lowpass":        cutoff_hz (required, < rate/2), order = 4 (Butterworth)
//! # method = "moving-average": window = 5 (odd, samples)
//! ```
//!
//! Keys that do not apply to the chosen method are errors, as are unknown keys; every error
//! names the file, line, column and key (`denoise.cutoff_hz`).

use serde::Deserialize;
use strapsim_config::{ConfigError, Source, Value, start};

use crate::stream::{ChannelStream, DenoiseStage, MAX_STREAM_LEVEL};
use crate::{
    Butterworth, DenoiseError, Mode, MovingAverage, Sigma, Threshold, Wavelet, WaveletDenoiser, butterworth,
};

/// The denoising methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum MethodKind {
    /// Pass the samples through unchanged.
    None,
    /// Daubechies wavelet multilevel decomposition (§3.12).
    #[default]
    Wavelet,
    /// Butterworth low-pass: zero-phase offline, causal live.
    Lowpass,
    /// Centred moving average.
    MovingAverage,
}

impl MethodKind {
    pub fn as_str(self) -> &'static str {
        match self {
            MethodKind::None => "none",
            MethodKind::Wavelet => "wavelet",
            MethodKind::Lowpass => "lowpass",
            MethodKind::MovingAverage => "moving-average",
        }
    }

    /// The `[denoise]` keys (besides `method`) that apply to this method.
    pub fn keys(self) -> &'static [&'static str] {
        match self {
            MethodKind::None => &[],
            MethodKind::Wavelet => &["wavelet", "level", "threshold", "sigma", "mode", "block"],
            MethodKind::Lowpass => &["cutoff_hz", "order"],
            MethodKind::MovingAverage => &["window"],
        }
    }
}

impl core::str::FromStr for MethodKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(MethodKind::None),
            "wavelet" => Ok(MethodKind::Wavelet),
            "lowpass" => Ok(MethodKind::Lowpass),
            "moving-average" => Ok(MethodKind::MovingAverage),
            _ => Err(format!("unknown method `{s}`: expected wavelet, lowpass, moving-average or none")),
        }
    }
}

/// A decomposition level as written: a number or `"max"`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum LevelSpec {
    Number(i64),
    Word(String),
}

/// The `[denoise]` table as written. Every key is optional.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DenoiseSpec {
    pub method: Option<Value<MethodKind>>,
    pub wavelet: Option<Value<String>>,
    pub level: Option<Value<LevelSpec>>,
    pub threshold: Option<Value<Threshold>>,
    pub sigma: Option<Value<Sigma>>,
    pub mode: Option<Value<Mode>>,
    pub block: Option<Value<i64>>,
    pub cutoff_hz: Option<Value<f64>>,
    pub order: Option<Value<i64>>,
    pub window: Option<Value<i64>>,
}

/// Denoising settings without positions: the defaults, a parsed `[denoise]` table, or the CLI's
/// flags. [`DenoiseConfig::new`] validates them.
#[derive(Debug, Clone, PartialEq)]
pub struct DenoiseSettings {
    pub method: MethodKind,
    /// `db4`.
    pub wavelet: String,
    /// `None` = maximum level for the record (offline only).
    pub level: Option<usize>,
    pub threshold: Threshold,
    pub sigma: Sigma,
    pub mode: Mode,
    /// Live block: outputs per transform.
    pub block: usize,
    /// Low-pass −3 dB frequency; required for `lowpass`.
    pub cutoff_hz: Option<f64>,
    pub order: usize,
    /// Moving-average window, samples (odd).
    pub window: usize,
}

/// Default live block (outputs per transform).
pub const DEFAULT_BLOCK: usize = 64;

impl Default for DenoiseSettings {
    /// The chapter's method: db4, level 3, approximation only, symmetric borders.
    fn default() -> Self {
        Self {
            method: MethodKind::Wavelet,
            wavelet: "db4".into(),
            level: Some(3),
            threshold: Threshold::Approx,
            sigma: Sigma::Finest,
            mode: Mode::Symmetric,
            block: DEFAULT_BLOCK,
            cutoff_hz: None,
            order: 4,
            window: 5,
        }
    }
}

impl DenoiseSettings {
    /// Reads a `[denoise]` table, checking each key where it is written (key names are prefixed
    /// `denoise.`). `spec` carries the table's span for errors about missing keys.
    pub fn from_spec(src: &Source<'_>, spec: &Value<DenoiseSpec>) -> Result<Self, ConfigError> {
        let s = spec.get_ref();
        let mut out = DenoiseSettings::default();
        if let Some(m) = &s.method {
            out.method = *m.get_ref();
        }
        let given: [(&str, Option<usize>); 9] = [
            ("wavelet", start(&s.wavelet)),
            ("level", start(&s.level)),
            ("threshold", start(&s.threshold)),
            ("sigma", start(&s.sigma)),
            ("mode", start(&s.mode)),
            ("block", start(&s.block)),
            ("cutoff_hz", start(&s.cutoff_hz)),
            ("order", start(&s.order)),
            ("window", start(&s.window)),
        ];
        src.only_keys(
            &given,
            out.method.keys(),
            |name| format!("denoise.{name}"),
            &format!("method `{}`", out.method.as_str()),
        )?;
        if let Some(v) = &s.wavelet {
            Wavelet::from_name(v.get_ref()).map_err(|e| src.error(v, "denoise.wavelet", e.to_string()))?;
            out.wavelet = v.get_ref().trim().to_ascii_lowercase();
        }
        if let Some(v) = &s.level {
            out.level = match v.get_ref() {
                LevelSpec::Number(l) if (1..=MAX_STREAM_LEVEL as i64).contains(l) => Some(*l as usize),
                LevelSpec::Word(w) if w == "max" => None,
                other => {
                    let found = match other {
                        LevelSpec::Number(l) => l.to_string(),
                        LevelSpec::Word(w) => format!("\"{w}\""),
                    };
                    return Err(src.error(
                        v,
                        "denoise.level",
                        format!("expected a level in 1 ..= {MAX_STREAM_LEVEL} or \"max\", found {found}"),
                    ));
                }
            };
        }
        if let Some(v) = &s.threshold {
            out.threshold = *v.get_ref();
        }
        if let Some(v) = &s.sigma {
            if out.threshold == Threshold::Approx {
                return Err(src.error(
                    v,
                    "denoise.sigma",
                    "applies only to threshold = \"soft\" or \"hard\"",
                ));
            }
            out.sigma = *v.get_ref();
        }
        if let Some(v) = &s.mode {
            out.mode = *v.get_ref();
        }
        let int = |v: &Value<i64>, key: &str, lo: i64, hi: i64, what: &str| -> Result<usize, ConfigError> {
            let x = *v.get_ref();
            if (lo..=hi).contains(&x) {
                Ok(x as usize)
            } else {
                Err(src.error(v, key, format!("expected {what}, found {x}")))
            }
        };
        if let Some(v) = &s.block {
            out.block = int(v, "denoise.block", 1, 1 << 20, "a block of 1 ..= 1048576 samples")?;
        }
        if let Some(v) = &s.order {
            let max = butterworth::MAX_ORDER as i64;
            out.order = int(v, "denoise.order", 1, max, &format!("a filter order in 1 ..= {max}"))?;
        }
        if let Some(v) = &s.window {
            let w = int(v, "denoise.window", 1, 1 << 20, "an odd window of 1 ..= 1048575 samples")?;
            if w.is_multiple_of(2) {
                return Err(src.error(
                    v,
                    "denoise.window",
                    format!("expected an odd window (centred), found {w}"),
                ));
            }
            out.window = w;
        }
        if let Some(v) = &s.cutoff_hz {
            out.cutoff_hz = Some(src.positive(v, "denoise.cutoff_hz")?);
        }
        if out.method == MethodKind::Lowpass && out.cutoff_hz.is_none() {
            return Err(src.error(spec, "denoise.cutoff_hz", "method `lowpass` needs `cutoff_hz`"));
        }
        Ok(out)
    }
}

/// A validated denoising method.
#[derive(Debug, Clone, PartialEq)]
#[allow(
    clippy::large_enum_variant,
    reason = "built once per stage; boxing would only add noise at the call sites"
)]
pub enum Method {
    None,
    Wavelet(WaveletDenoiser),
    Lowpass(Butterworth),
    MovingAverage(MovingAverage),
}

/// A validated `[denoise]` configuration for samples at `sample_rate_hz`.
#[derive(Debug, Clone, PartialEq)]
pub struct DenoiseConfig {
    pub method: Method,
    /// Live block (outputs per wavelet transform).
    pub block: usize,
    pub sample_rate_hz: f64,
}

impl DenoiseConfig {
    /// Validates `settings` for samples at `sample_rate_hz` (the scenario's `imu_rate_hz`).
    pub fn new(settings: &DenoiseSettings, sample_rate_hz: f64) -> Result<Self, DenoiseError> {
        if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
            return Err(DenoiseError::BadSampleRate { rate_hz: sample_rate_hz });
        }
        if settings.block == 0 {
            return Err(DenoiseError::BadBlock);
        }
        let method = match settings.method {
            MethodKind::None => Method::None,
            MethodKind::Wavelet => {
                if settings.level == Some(0) {
                    return Err(DenoiseError::LevelZero);
                }
                Method::Wavelet(WaveletDenoiser {
                    wavelet: Wavelet::from_name(&settings.wavelet)?,
                    level: settings.level,
                    mode: settings.mode,
                    threshold: settings.threshold,
                    sigma: settings.sigma,
                })
            }
            MethodKind::Lowpass => {
                let cutoff = settings.cutoff_hz.ok_or(DenoiseError::LowpassNeedsCutoff)?;
                Method::Lowpass(Butterworth::new(settings.order, cutoff, sample_rate_hz)?)
            }
            MethodKind::MovingAverage => Method::MovingAverage(MovingAverage::new(settings.window)?),
        };
        Ok(Self { method, block: settings.block, sample_rate_hz })
    }

    /// Reads and validates a `[denoise]` table for samples at `sample_rate_hz`; errors point at
    /// the offending key (a cutoff at or above Nyquist at `cutoff_hz`).
    pub fn from_spec(
        src: &Source<'_>,
        spec: &Value<DenoiseSpec>,
        sample_rate_hz: f64,
    ) -> Result<Self, ConfigError> {
        let settings = DenoiseSettings::from_spec(src, spec)?;
        let config = DenoiseConfig::new(&settings, sample_rate_hz).map_err(|e| {
            let s = spec.get_ref();
            let at = |key: &str, v: Option<usize>| {
                src.error_at(v.unwrap_or(spec.span().start), format!("denoise.{key}"), e.to_string())
            };
            match e {
                DenoiseError::CutoffAboveNyquist { .. } | DenoiseError::BadCutoff { .. } => {
                    at("cutoff_hz", start(&s.cutoff_hz))
                }
                _ => src.error(spec, "denoise", e.to_string()),
            }
        })?;
        // The live stage must be constructible too (e.g. level = "max" is offline only).
        if settings.method == MethodKind::Wavelet {
            ChannelStream::new(&config).map_err(|e| {
                let pos = s_level_pos(spec).unwrap_or(spec.span().start);
                src.error_at(pos, "denoise.level", e.to_string())
            })?;
        }
        Ok(config)
    }

    /// Denoises one column of a whole record (offline): the zero-phase low-pass, the wavelet
    /// transform of the whole record.
    pub fn denoise(&self, x: &[f64]) -> Result<Vec<f64>, DenoiseError> {
        if x.is_empty() {
            return Err(DenoiseError::EmptySignal);
        }
        match &self.method {
            Method::None => Ok(x.to_vec()),
            Method::Wavelet(w) => w.denoise(x),
            Method::Lowpass(b) => b.filtfilt(x),
            Method::MovingAverage(m) => Ok(m.apply(x)),
        }
    }

    /// The live stage.
    pub fn stage(&self) -> Result<DenoiseStage, DenoiseError> {
        DenoiseStage::new(self)
    }

    /// The live stage's latency in samples.
    pub fn latency_samples(&self) -> Result<usize, DenoiseError> {
        Ok(ChannelStream::new(self)?.delay_samples())
    }

    /// The live stage's latency in seconds.
    pub fn latency_s(&self) -> Result<f64, DenoiseError> {
        Ok(self.latency_samples()? as f64 / self.sample_rate_hz)
    }

    /// `wavelet db4 level 3 approx symmetric, block 64`, `lowpass Butterworth order 4, 2 Hz`.
    pub fn describe(&self) -> String {
        match &self.method {
            Method::None => "none".into(),
            Method::Wavelet(w) => format!("wavelet {}, block {}", w.describe(), self.block),
            Method::Lowpass(b) => format!(
                "lowpass Butterworth order {}, cutoff {} Hz at {} Hz (zero-phase offline, causal live)",
                b.order(),
                b.cutoff_hz(),
                self.sample_rate_hz
            ),
            Method::MovingAverage(m) => format!("moving-average window {}", m.window()),
        }
    }
}

fn s_level_pos(spec: &Value<DenoiseSpec>) -> Option<usize> {
    start(&spec.get_ref().level)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize)]
    struct File {
        denoise: Value<DenoiseSpec>,
    }

    fn load(text: &str, rate: f64) -> Result<DenoiseConfig, ConfigError> {
        let src = Source::new("s.toml", text);
        let f: File = src.parse()?;
        DenoiseConfig::from_spec(&src, &f.denoise, rate)
    }

    #[test]
    fn an_empty_denoise_table_is_the_chapters_method() {
        let c = load("[denoise]\n", 100.0).unwrap();
        assert_eq!(c.describe(), "wavelet db4 level 3 approx symmetric, block 64");
        assert_eq!(c.latency_samples().unwrap(), 64 + crate::footprint(8, 3, Mode::Symmetric).1 - 1);
    }

    #[test]
    fn denoise_tables_parse_every_method() {
        let c = load("[denoise]\nmethod = \"lowpass\"\ncutoff_hz = 2.5\norder = 3\n", 100.0).unwrap();
        assert!(matches!(&c.method, Method::Lowpass(b) if b.order() == 3 && b.cutoff_hz() == 2.5));
        let c = load("[denoise]\nmethod = \"moving-average\"\nwindow = 9\n", 100.0).unwrap();
        assert_eq!(c.latency_samples().unwrap(), 4);
        let c = load("[denoise]\nwavelet = \"db8\"\nlevel = 4\nthreshold = \"soft\"\nsigma = \"per-level\"\nmode = \"periodization\"\nblock = 16\n", 200.0).unwrap();
        assert_eq!(
            c.describe(),
            "wavelet db8 level 4 soft (universal λ, σ per-level) periodization, block 16"
        );
        assert!(matches!(load("[denoise]\nmethod = \"none\"\n", 100.0).unwrap().method, Method::None));
    }

    #[test]
    fn denoise_errors_name_line_column_and_key() {
        let cases = [
            ("[denoise]\nwavelet = \"db42\"\n", "s.toml:2:11: denoise.wavelet: unknown wavelet `db42`"),
            (
                "[denoise]\nlevel = 0\n",
                "s.toml:2:9: denoise.level: expected a level in 1 ..= 16 or \"max\", found 0",
            ),
            ("[denoise]\nlevel = \"deep\"\n", "s.toml:2:9: denoise.level: expected a level"),
            (
                "[denoise]\nlevel = \"max\"\n",
                "s.toml:2:9: denoise.level: the live stream needs an explicit level",
            ),
            (
                "[denoise]\nmethod = \"lowpass\"\ncutoff_hz = 50\n",
                "s.toml:3:13: denoise.cutoff_hz: cutoff 50 Hz is not below the Nyquist",
            ),
            (
                "[denoise]\nmethod = \"lowpass\"\n",
                "s.toml:1:1: denoise.cutoff_hz: method `lowpass` needs `cutoff_hz`",
            ),
            (
                "[denoise]\nmethod = \"lowpass\"\ncutoff_hz = 5\norder = 0\n",
                "s.toml:4:9: denoise.order: expected a filter order in 1 ..= 20, found 0",
            ),
            (
                "[denoise]\nmethod = \"moving-average\"\nwindow = 4\n",
                "s.toml:3:10: denoise.window: expected an odd window",
            ),
            (
                "[denoise]\ncutoff_hz = 5\n",
                "s.toml:2:13: denoise.cutoff_hz: does not apply to method `wavelet`",
            ),
            ("[denoise]\nsigma = \"per-level\"\n", "s.toml:2:9: denoise.sigma: applies only to"),
            ("[denoise]\nblock = 0\n", "s.toml:2:9: denoise.block: expected a block of 1"),
            ("[denoise]\nmethod = \"wavelets\"\n", "s.toml:2:10: denoise.method: unknown variant `wavelets`"),
            ("[denoise]\nlevels = 3\n", "s.toml:2:1: denoise.levels: unknown field `levels`"),
        ];
        for (text, want) in cases {
            let err = load(text, 100.0).unwrap_err().to_string();
            assert!(err.starts_with(want), "{text:?}\n got: {err}\nwant: {want}");
        }
    }
}
