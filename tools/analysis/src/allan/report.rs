//! Text and JSON reports of an analysis. The JSON schema `strapsim.allan/1` is documented in
//! `docs/allan-json.md`; fields are only ever added within a schema version.

use serde_json::{Value, json};

use super::plot::sig;
use super::{ColumnAnalysis, SLOPE_TOLERANCE_MAX, SLOPE_TOLERANCE_MIN, TauSet};

/// The schema name of [`json`] documents.
pub const SCHEMA: &str = "strapsim.allan/1";

/// What the report says about the input.
#[derive(Debug, Clone)]
pub struct Source<'a> {
    pub path: &'a str,
    /// `csv` or `raw`.
    pub format: &'a str,
    pub rate_hz: f64,
    pub rate_from_time: bool,
    pub samples: usize,
    pub taus: TauSet,
}

fn opt(v: Option<f64>) -> Value {
    v.filter(|x| x.is_finite()).map_or(Value::Null, Value::from)
}

fn column_json(a: &ColumnAnalysis) -> Value {
    let p = &a.curve.points;
    let readings: serde_json::Map<String, Value> = a
        .ieee952
        .readings
        .iter()
        .map(|r| {
            let (si, ds) = (a.kind.si(r.term), a.kind.datasheet(r.term));
            let v = json!({
                "identifiable": r.value.is_some(),
                "value_si": opt(r.value),
                "unit_si": si.name,
                "value_datasheet": opt(r.value.map(|x| ds.of(x))),
                "unit_datasheet": ds.name,
                "rel_err": opt(r.rel_err),
                "rel_err_statistical": opt(r.rel_err_statistical),
                "rel_err_region": opt(r.rel_err_region),
                "slope": r.term.slope(),
                "read_at_tau_s": opt(r.term.reading_tau_s()),
                "region_tau_s": r.region_tau_s.map_or(Value::Null, |(lo, hi)| json!([lo, hi])),
                "points": r.points,
                "extrapolated": r.extrapolated,
                "note": r.note,
            });
            (r.term.symbol().to_owned(), v)
        })
        .collect();
    let mut fit: serde_json::Map<String, Value> = a
        .fit
        .terms
        .iter()
        .map(|t| {
            let (si, ds) = (a.kind.si(t.term), a.kind.datasheet(t.term));
            let v = json!({
                "value_si": t.value,
                "unit_si": si.name,
                "value_datasheet": ds.of(t.value),
                "unit_datasheet": ds.name,
                "std_si": opt(t.std),
                "rel_err": opt(t.rel_err()),
            });
            (t.term.symbol().to_owned(), v)
        })
        .collect();
    fit.insert("bias_cutoff_hz".into(), opt(a.fit.bias_cutoff_hz));
    fit.insert(
        "sinusoid".into(),
        a.fit.sinusoid.map_or(Value::Null, |s| {
            json!({
                "amplitude_si": s.amplitude,
                "unit_si": a.kind.curve(false).name,
                "std_si": opt(s.std),
                "frequency_hz": s.frequency_hz,
            })
        }),
    );
    fit.insert("points".into(), json!(a.fit.points));
    fit.insert("chi2_per_dof".into(), json!(a.fit.chi2_per_dof));
    let mut ieee = readings;
    ieee.insert("slope_tolerance".into(), json!({"min": SLOPE_TOLERANCE_MIN, "max": SLOPE_TOLERANCE_MAX}));
    json!({
        "name": a.name,
        "kind": a.kind.name(),
        "unit": a.kind.curve(false).name,
        "samples": a.curve.samples,
        "mean": a.curve.mean,
        "m": p.iter().map(|x| x.m).collect::<Vec<_>>(),
        "taus_s": p.iter().map(|x| x.tau_s).collect::<Vec<_>>(),
        "adev": p.iter().map(|x| x.adev).collect::<Vec<_>>(),
        "n": p.iter().map(|x| x.n).collect::<Vec<_>>(),
        "n_allantools": p.iter().map(|x| x.n_allantools).collect::<Vec<_>>(),
        "err": p.iter().map(|x| x.err).collect::<Vec<_>>(),
        "adev_err_allantools": p.iter().map(|x| x.adev_err_allantools).collect::<Vec<_>>(),
        "ieee952": Value::Object(ieee),
        "fit": Value::Object(fit),
    })
}

/// The `strapsim.allan/1` document.
pub fn json(source: &Source, analyses: &[ColumnAnalysis]) -> Value {
    json!({
        "schema": SCHEMA,
        "file": source.path,
        "format": source.format,
        "rate_hz": source.rate_hz,
        "rate_source": if source.rate_from_time { "time_s" } else { "--rate" },
        "samples": source.samples,
        "duration_s": source.samples as f64 / source.rate_hz,
        "taus": source.taus.to_string(),
        "columns": analyses.iter().map(column_json).collect::<Vec<_>>(),
    })
}

/// The report as text: per column the curve table, the IEEE Std 952 readings and the fit, in
/// SI or datasheet units.
pub fn text(source: &Source, analyses: &[ColumnAnalysis], datasheet: bool) -> String {
    let mut out = format!(
        "{}: {} {} samples at {} Hz ({} s, rate from {}), taus {}\n",
        source.path,
        source.samples,
        source.format,
        source.rate_hz,
        source.samples as f64 / source.rate_hz,
        if source.rate_from_time { "time_s" } else { "--rate" },
        source.taus
    );
    for a in analyses {
        let cu = a.kind.curve(datasheet);
        out += &format!(
            "\n{} (mean {:.6e} {}): overlapping Allan deviation (SPEC §5 eq. 3.21)\n{:>12} {:>14} {:>10} {:>8} {:>14}\n",
            a.name,
            a.curve.mean,
            a.kind.curve(false).name,
            "tau_s",
            format!("adev {}", cu.name),
            "n",
            "err_%",
            "adev/sqrt(n)"
        );
        for p in &a.curve.points {
            out += &format!(
                "{:>12.6} {:>14.6e} {:>10} {:>8.3} {:>14.4e}\n",
                p.tau_s,
                cu.of(p.adev),
                p.n,
                100.0 * p.err,
                cu.of(p.adev_err_allantools)
            );
        }
        out += &format!(
            "IEEE Std 952 line readings (slope tolerance {SLOPE_TOLERANCE_MIN}..{SLOPE_TOLERANCE_MAX}):\n"
        );
        for r in &a.ieee952.readings {
            let u = a.kind.unit(r.term, datasheet);
            let head = format!("  {} {:<17}", r.term.symbol(), r.term.name());
            out += &match r.value {
                Some(v) => {
                    let (lo, hi) = r.region_tau_s.unwrap_or((f64::NAN, f64::NAN));
                    format!(
                        "{head} {:>12} {:<9} ±{:.1}% (eq. 3.28 {:.1}%, region {:.1}%)  from tau {:.4}..{:.4} s ({} points){}\n",
                        sig(u.of(v)),
                        u.name,
                        100.0 * r.rel_err.unwrap_or(f64::NAN),
                        100.0 * r.rel_err_statistical.unwrap_or(f64::NAN),
                        100.0 * r.rel_err_region.unwrap_or(f64::NAN),
                        lo,
                        hi,
                        r.points,
                        if r.note.is_empty() { String::new() } else { format!("; {}", r.note) }
                    )
                }
                None => format!("{head} not identifiable: {}\n", r.note),
            };
        }
        out += &format!(
            "joint NNLS fit of sigma²(tau) ({} points, chi²/dof {:.3}):\n",
            a.fit.points, a.fit.chi2_per_dof
        );
        for t in &a.fit.terms {
            let u = a.kind.unit(t.term, datasheet);
            let err = t.rel_err().map_or("at bound 0".to_owned(), |e| format!("±{:.1}%", 100.0 * e));
            out += &format!(
                "  {} {:<17} {:>12} {:<9} {err}\n",
                t.term.symbol(),
                t.term.name(),
                sig(u.of(t.value)),
                u.name
            );
        }
        if let Some(f0) = a.fit.bias_cutoff_hz {
            out += &format!("  B curve: eq. 3.24 with cut-off f0 = {} Hz\n", sig(f0));
        }
        if let Some(sn) = a.fit.sinusoid {
            let cu = a.kind.curve(datasheet);
            let err = sn.std.map_or(String::new(), |e| format!(" ±{:.1}%", 100.0 * e / sn.amplitude));
            out += &format!(
                "  S sinusoid          {:>12} {:<9}{err} at {} Hz (eq. 3.25)\n",
                sig(cu.of(sn.amplitude)),
                cu.name,
                sig(sn.frequency_hz)
            );
        }
    }
    out
}
