//! `strapsim denoise RAW --reference IDEAL --delay-table`: what each live denoiser costs in delay
//! and gives in noise reduction, for choosing one for hardware in the loop.
//!
//! Every configuration runs as the live stage does ([`DenoiseConfig::stage`], sample by sample,
//! its tail flushed). Its output sample k is stamped as input sample k, `delay` samples after
//! the input arrived (the stage's algorithmic delay, what `delay_samples` of the protocol
//! header accumulates). A causal filter adds no algorithmic delay but a phase lag: its output
//! follows the signal late. The table gives that lag as the filter's delay of a ramp (the group
//! delay at zero frequency: a ramp comes out `lag` samples late once the start has died out), and
//! the noise reduction with the output moved back by the lag rounded to whole samples.

use anyhow::{Result, anyhow};
use strapsim_denoise::{ChannelStream, DenoiseConfig, DenoiseSettings, MethodKind};
use strapsim_protocol::csv::IMU_SENSOR_COLUMNS;

use crate::cmd::denoise::columns;
use strapsim_protocol::{ImuSample, Stage};

/// Samples of the ramp that measures a filter's lag.
const RAMP: usize = 4096;

/// How late a ramp leaves `config`'s live filter, in samples (0 for the wavelet and the centred
/// moving average, whose outputs are stamped with the input they describe).
fn ramp_lag(config: &DenoiseConfig) -> Result<f64> {
    let mut stream = ChannelStream::new(config)?;
    let mut out = Vec::with_capacity(RAMP);
    for k in 0..RAMP {
        out.extend(stream.push(k as f64));
    }
    out.extend(stream.finish());
    // Far from both ends: the output that describes input RAMP / 2.
    let k = RAMP / 2;
    Ok(k as f64 - out[k])
}

/// The configurations of the table: the chapter's wavelet at decreasing blocks, causal
/// Butterworth low-passes at the wavelet's band edge, centred moving averages.
fn candidates(rate_hz: f64) -> Vec<(String, DenoiseSettings)> {
    let wavelet = DenoiseSettings::default();
    let level = wavelet.level.unwrap_or(3);
    let edge_hz = rate_hz / f64::from(1u32 << (level + 1));
    let mut out = vec![("none".to_owned(), DenoiseSettings { method: MethodKind::None, ..wavelet.clone() })];
    for block in [256, 64, 16, 4, 1] {
        out.push((
            format!("wavelet db4 L{level} approx, block {block}"),
            DenoiseSettings { block, ..wavelet.clone() },
        ));
    }
    for (order, cutoff_hz) in [(2, edge_hz), (4, edge_hz), (2, 2.0 * edge_hz), (4, 2.0 * edge_hz)] {
        out.push((
            format!("causal Butterworth order {order}, {cutoff_hz} Hz"),
            DenoiseSettings {
                method: MethodKind::Lowpass,
                order,
                cutoff_hz: Some(cutoff_hz),
                ..wavelet.clone()
            },
        ));
    }
    for window in [3, 5, 9] {
        out.push((
            format!("moving average, {window} samples"),
            DenoiseSettings { method: MethodKind::MovingAverage, window, ..wavelet.clone() },
        ));
    }
    out
}

/// Noise reduction in dB of `y` (shifted by `lag`: `y[k + lag]` against `s[k]`) over `x`.
fn reduction_db(s: &[f64], x: &[f64], y: &[f64], lag: usize) -> f64 {
    let n = s.len() - lag;
    let before: f64 = (0..n).map(|k| (x[k] - s[k]).powi(2)).sum();
    let after: f64 = (0..n).map(|k| (y[k + lag] - s[k]).powi(2)).sum();
    10.0 * (before / after).log10()
}

/// Mean of the finite values.
fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = v.filter(|x| x.is_finite()).fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { sum / n as f64 }
}

/// Prints the table for `raw` against `reference` (the same rows, checked by the caller).
pub fn delay_table(rate_hz: f64, raw: &[ImuSample], reference: &[ImuSample]) -> Result<()> {
    let refs = columns(reference);
    let raws = columns(raw);
    outln!(
        "Live denoisers at {rate_hz} Hz on {} samples: delay (samples held, stamped in the header), lag \
         (how late a ramp comes out, samples), and noise reduction \
         10 log10(Σ(raw − ideal)² / Σ(out − ideal)²) in dB, mean of the three axes",
        raw.len()
    );
    outln!(
        "{:<44} {:>7} {:>9} {:>5} {:>9} {:>9} {:>11} {:>11}",
        "denoiser",
        "delay",
        "delay_ms",
        "lag",
        "gyro_db",
        "accel_db",
        "gyro_db@lag",
        "accel_db@lag"
    );
    for (name, settings) in candidates(rate_hz) {
        let config = DenoiseConfig::new(&settings, rate_hz)?;
        let mut stage = config.stage()?;
        let delay = stage.latency_samples();
        let mut out = Vec::with_capacity(raw.len());
        for s in raw {
            stage.step(s, &mut |o| out.push(o)).map_err(|e| anyhow!("{e}"))?;
        }
        stage.finish(&mut |o| out.push(o)).map_err(|e| anyhow!("{e}"))?;
        if out.len() != raw.len() {
            return Err(anyhow!("{name}: {} outputs for {} inputs", out.len(), raw.len()));
        }
        let outs = columns(&out);
        let lag_samples = ramp_lag(&config)?;
        let lag = (lag_samples.round().max(0.0) as usize).min(raw.len().saturating_sub(1));
        let at = |lag: usize, range: std::ops::Range<usize>| {
            mean(range.map(|c| reduction_db(&refs[c], &raws[c], &outs[c], lag)))
        };
        outln!(
            "{:<44} {:>7} {:>9.1} {:>5.1} {:>9.2} {:>9.2} {:>11.2} {:>11.2}",
            name,
            delay,
            delay as f64 / rate_hz * 1e3,
            (lag_samples * 10.0).round() / 10.0 + 0.0,
            at(0, 0..3),
            at(0, 3..6),
            at(lag, 0..3),
            at(lag, 3..6)
        );
    }
    outln!("columns: {}", IMU_SENSOR_COLUMNS.join(", "));
    Ok(())
}
