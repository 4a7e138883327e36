//! The Monte Carlo envelope plots (as the chapter's figures 3.4 and 3.5): per error, the first
//! runs' sample paths, the mean over the runs, mean ± 1σ and mean ± 3σ vs time; beside it the
//! same minus the mean, the spread the seeds make (small next to a deterministic error). SVG
//! only (plotters' SVG backend; text is SVG `<text>`).

use std::path::Path;

use anyhow::{Result, anyhow};
use plotters::prelude::*;
use strapsim_protocol::Topic;

/// What a plot needs of an envelope, per envelope time and error.
#[derive(Debug)]
pub struct EnvelopeView<'a> {
    pub runs: u64,
    /// The errors, `north_m`, ... (their units in the names).
    pub names: Vec<&'a str>,
    pub time_s: Vec<f64>,
    pub mean: Vec<Vec<f64>>,
    pub std: Vec<Vec<f64>>,
    /// The first runs' errors: per run, per time, per error.
    pub paths: Vec<Vec<Vec<f64>>>,
}

/// The figures of one topic: (file suffix, title, errors by name).
const FIGURES: [(&str, &str, [&str; 3]); 3] = [
    ("position", "position error", ["north_m", "east_m", "down_m"]),
    ("velocity", "velocity error", ["vel_n_m_s", "vel_e_m_s", "vel_d_m_s"]),
    ("attitude", "attitude error", ["roll_deg", "pitch_deg", "yaw_deg"]),
];

/// At most this many points per line (the envelope is thinned evenly for drawing).
const MAX_POINTS: usize = 1500;

/// `envelope_<topic>_<figure>.svg` in `dir`, the topic's `/` as `_`.
pub fn file_name(topic: Topic, figure: &str) -> String {
    format!("envelope_{}_{figure}.svg", topic.as_str().replace('/', "_"))
}

/// Writes the three figures of `topic` into `dir`.
pub fn envelope_plots(dir: &Path, topic: Topic, scenario: &str, v: EnvelopeView<'_>) -> Result<()> {
    for (suffix, title, errors) in FIGURES {
        let path = dir.join(file_name(topic, suffix));
        let cols: Vec<usize> = errors
            .iter()
            .map(|e| v.names.iter().position(|n| n == e).ok_or_else(|| anyhow!("no envelope of {e}")))
            .collect::<Result<_>>()?;
        draw(&path, &format!("{scenario}, {topic}: {title}, {} runs", v.runs), &v, &cols)
            .map_err(|e| anyhow!("cannot draw {}: {e}", path.display()))?;
    }
    Ok(())
}

fn draw(
    path: &Path,
    title: &str,
    v: &EnvelopeView<'_>,
    cols: &[usize],
) -> Result<(), Box<dyn std::error::Error>> {
    let n = v.time_s.len();
    let stride = n.div_ceil(MAX_POINTS).max(1);
    let idx: Vec<usize> =
        (0..n).step_by(stride).chain((n > 0 && !(n - 1).is_multiple_of(stride)).then(|| n - 1)).collect();
    let root = SVGBackend::new(path, (1400, 300 * cols.len() as u32 + 40)).into_drawing_area();
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(40);
    head.titled(title, ("sans-serif", 20))?;
    let panels = body.split_evenly((cols.len(), 2));
    for (row, &q) in cols.iter().enumerate() {
        panel(&panels[2 * row], v, q, &idx, false)?;
        panel(&panels[2 * row + 1], v, q, &idx, true)?;
    }
    root.present()?;
    Ok(())
}

/// One error's panel: the errors (`spread` false) or the errors minus their mean over the runs.
fn panel(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    v: &EnvelopeView<'_>,
    q: usize,
    idx: &[usize],
    spread: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    let (t0, t1) = match (v.time_s.first(), v.time_s.last()) {
        (Some(&a), Some(&b)) if b > a => (a, b),
        (Some(&a), _) => (a, a + 1.0),
        _ => (0.0, 1.0),
    };
    let light = RGBColor(170, 170, 170);
    let sigma1 = RGBColor(230, 140, 0);
    let sigma3 = RGBColor(200, 30, 30);
    // The centre of the bands: the mean, or 0 for the spread.
    let centre = |k: usize| if spread { 0.0 } else { v.mean[k][q] };
    let path = |p: &Vec<Vec<f64>>, k: usize| p[k][q] - if spread { v.mean[k][q] } else { 0.0 };
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &k in idx {
        let (c, s) = (centre(k), v.std[k][q]);
        lo = lo.min(c - 3.0 * s);
        hi = hi.max(c + 3.0 * s);
        for p in &v.paths {
            lo = lo.min(path(p, k));
            hi = hi.max(path(p, k));
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = (-1.0, 1.0);
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { lo.abs().max(1e-9) };
    let name = v.names[q];
    let caption = if spread { format!("{name} minus the mean") } else { name.to_owned() };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 14))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(80)
        .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))?;
    let span = hi - lo + 2.0 * pad;
    let tick = |y: &f64| tick_label(*y, span);
    chart
        .configure_mesh()
        .x_desc("time, s")
        .y_desc(name)
        .y_label_formatter(&tick)
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    let line =
        |f: &dyn Fn(usize) -> f64| -> Vec<(f64, f64)> { idx.iter().map(|&k| (v.time_s[k], f(k))).collect() };
    for (i, p) in v.paths.iter().enumerate() {
        let s = chart.draw_series(LineSeries::new(line(&|k| path(p, k)), light.stroke_width(1)))?;
        if i == 0 {
            s.label(format!("runs 1..{}", v.paths.len()))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], light));
        }
    }
    for (width, colour, label) in [(3.0, sigma3, "± 3σ"), (1.0, sigma1, "± 1σ")] {
        for sign in [1.0, -1.0] {
            let s = chart.draw_series(LineSeries::new(
                line(&|k| centre(k) + sign * width * v.std[k][q]),
                colour.stroke_width(2),
            ))?;
            if sign > 0.0 {
                let label = if spread { label.to_owned() } else { format!("mean {label}") };
                s.label(label).legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], colour));
            }
        }
    }
    if !spread {
        chart
            .draw_series(LineSeries::new(line(&|k| v.mean[k][q]), BLUE.stroke_width(2)))?
            .label("mean")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], BLUE));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// A y tick label with enough digits for an axis spanning `span`: exponent form for very small
/// or large spans (a spread of 1e-5° would read 0.0, 0.0, 0.0 otherwise).
fn tick_label(y: f64, span: f64) -> String {
    if y == 0.0 {
        "0".to_owned()
    } else if !(1e-2..1e6).contains(&span) {
        format!("{y:.2e}")
    } else {
        let digits = (2.0 - span.log10().floor()).clamp(0.0, 4.0) as usize;
        format!("{y:.digits$}")
    }
}
