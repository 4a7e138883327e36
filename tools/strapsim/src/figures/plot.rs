//! Figures of panels of line series, drawn with plotters' SVG backend into a string.
//!
//! Text is SVG `<text>` (no font is rasterised): the layout uses plotters' size estimate.

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

/// The colours of series in order: truth first (black), then one per estimate.
pub const TRUTH: RGBColor = RGBColor(0, 0, 0);
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];
/// Raw sensor samples: light, behind the denoised trace.
pub const RAW: RGBColor = RGBColor(240, 150, 150);

/// One line of a panel.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub color: RGBColor,
    pub width: u32,
    pub points: Vec<(f64, f64)>,
}

impl Series {
    pub fn new(label: impl Into<String>, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Series { label: label.into(), color, width: 1, points }
    }

    pub fn width(mut self, w: u32) -> Self {
        self.width = w;
        self
    }
}

/// One chart of a figure.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    pub series: Vec<Series>,
    /// Same scale on both axes (a ground track).
    pub equal_axes: bool,
}

impl Panel {
    pub fn new(title: impl Into<String>, x_desc: impl Into<String>, y_desc: impl Into<String>) -> Self {
        Panel { title: title.into(), x_desc: x_desc.into(), y_desc: y_desc.into(), ..Default::default() }
    }

    pub fn with(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }
}

/// The range of `values` with a margin; a flat or empty range gets a width.
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(hi.abs()) || span == 0.0 {
        let w = if lo == 0.0 { 1.0 } else { lo.abs() * 1e-3 };
        return (lo - w, hi + w);
    }
    (lo - 0.04 * span, hi + 0.04 * span)
}

/// A tick label: few digits, scientific notation for very small or large values.
pub fn tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || a < 1e-12 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.2e}");
        // 1.50e-4 -> 1.5e-4
        match s.split_once('e') {
            Some((m, e)) if m.contains('.') => {
                format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
            }
            _ => s,
        }
    } else {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    }
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("drawing a plot: {e}")
}

/// Draws `panels` in a grid of `cols` columns, `w`×`h` pixels each, under `title`; returns the
/// SVG document.
pub fn figure(title: &str, panels: &[Panel], cols: usize, w: u32, h: u32) -> Result<String> {
    let cols = cols.max(1);
    let rows = panels.len().div_ceil(cols).max(1);
    let head = 52;
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (w * cols as u32, head + h * rows as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        root.draw(&Text::new(title.to_owned(), (10, 8), ("sans-serif", 16).into_font())).map_err(err)?;
        // One legend for the whole figure, under the title: every label once, in order.
        let mut seen: Vec<&str> = Vec::new();
        let mut x = 14;
        for s in panels.iter().flat_map(|p| &p.series) {
            if s.label.is_empty() || seen.contains(&s.label.as_str()) {
                continue;
            }
            seen.push(&s.label);
            root.draw(&PathElement::new(vec![(x, 36), (x + 22, 36)], s.color.stroke_width(3)))
                .map_err(err)?;
            root.draw(&Text::new(s.label.clone(), (x + 28, 30), ("sans-serif", 14).into_font()))
                .map_err(err)?;
            x += 28 + (7.0 * s.label.chars().count() as f64) as i32 + 24;
        }
        let (_, body) = root.split_vertically(head);
        let areas = body.split_evenly((rows, cols));
        for (p, area) in panels.iter().zip(areas.iter()) {
            draw_panel(p, area)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

fn draw_panel(p: &Panel, area: &DrawingArea<SVGBackend<'_>, Shift>) -> Result<()> {
    let (mut x0, mut x1) = range(p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0)));
    let (mut y0, mut y1) = range(p.series.iter().flat_map(|s| s.points.iter().map(|q| q.1)));
    let (label_x, label_y) = (40, 78);
    if p.equal_axes {
        let (pw, ph) = area.dim_in_pixel();
        let (pw, ph) =
            ((pw as f64 - label_y as f64 - 20.0).max(1.0), (ph as f64 - label_x as f64 - 30.0).max(1.0));
        let scale = ((x1 - x0) / pw).max((y1 - y0) / ph);
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        (x0, x1) = (cx - scale * pw / 2.0, cx + scale * pw / 2.0);
        (y0, y1) = (cy - scale * ph / 2.0, cy + scale * ph / 2.0);
    }
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 14))
        .margin(8)
        .margin_right(16)
        .x_label_area_size(label_x)
        .y_label_area_size(label_y)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(p.x_desc.as_str())
        .y_desc(p.y_desc.as_str())
        .x_labels(8)
        .y_labels(6)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 13))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()
        .map_err(err)?;
    for s in &p.series {
        let style = s.color.stroke_width(s.width);
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied().filter(|q| q.0.is_finite() && q.1.is_finite()),
                style,
            ))
            .map_err(err)?;
    }
    Ok(())
}

/// At most about `2 * buckets` points of `(t, y)` that keep every bucket's minimum and maximum
/// (so no peak is hidden), in time order.
pub fn decimate(points: &[(f64, f64)], buckets: usize) -> Vec<(f64, f64)> {
    let n = points.len();
    if buckets == 0 || n <= 2 * buckets {
        return points.to_vec();
    }
    let mut out = Vec::with_capacity(2 * buckets + 2);
    for b in 0..buckets {
        let (lo, hi) = (b * n / buckets, (b + 1) * n / buckets);
        let chunk = &points[lo..hi];
        let (mut imin, mut imax) = (0, 0);
        for (i, q) in chunk.iter().enumerate() {
            if q.1 < chunk[imin].1 {
                imin = i;
            }
            if q.1 > chunk[imax].1 {
                imax = i;
            }
        }
        let (a, b) = (imin.min(imax), imin.max(imax));
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    out
}

/// Every `k`-th point (and the last): for curves that are smooth in both coordinates.
pub fn thin(points: &[(f64, f64)], max_points: usize) -> Vec<(f64, f64)> {
    let n = points.len();
    if n <= max_points || max_points < 2 {
        return points.to_vec();
    }
    let k = n.div_ceil(max_points - 1);
    let mut out: Vec<_> = points.iter().step_by(k).copied().collect();
    if !(n - 1).is_multiple_of(k) {
        out.push(points[n - 1]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_every_peak() {
        let mut pts: Vec<(f64, f64)> = (0..100_000).map(|i| (i as f64, (i as f64 * 0.01).sin())).collect();
        pts[54_321].1 = 40.0;
        pts[77_777].1 = -30.0;
        let d = decimate(&pts, 500);
        assert!(d.len() <= 1000, "{}", d.len());
        assert!(d.contains(&pts[54_321]) && d.contains(&pts[77_777]));
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0), "time order");
        assert_eq!(decimate(&pts[..10], 500), pts[..10].to_vec());
    }

    #[test]
    fn thinning_keeps_both_ends() {
        let pts: Vec<(f64, f64)> = (0..1001).map(|i| (i as f64, 0.0)).collect();
        let t = thin(&pts, 100);
        assert!(t.len() <= 101);
        assert_eq!((t[0], *t.last().unwrap()), (pts[0], pts[1000]));
    }

    #[test]
    fn ticks_are_short() {
        assert_eq!(tick(0.0), "0");
        assert_eq!(tick(2.5), "2.5");
        assert_eq!(tick(0.00015), "1.5e-4");
        assert_eq!(tick(-120.0), "-120");
        assert_eq!(tick(0.0123456), "0.0123");
    }
}
