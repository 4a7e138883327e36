//! The Allan plot as SVG: one log-log panel per column (gyro row, accel row), the measured
//! curve with eq. 3.28 error bars, the fitted total and each fitted term as a line of its slope,
//! labelled with its coefficient.
//!
//! A small hand-written SVG writer rather than `plotters`: a log-log line plot needs ~200 lines,
//! the SVG is plain text that any browser or report tool renders with its own fonts, and the
//! crate keeps zero plotting dependencies (plotters' text layout needs a font backend, either
//! system font libraries or a bundled font crate, for labels that we can leave to the viewer).

use std::fmt::Write;

use super::{ColumnAnalysis, SensorKind, Term};

/// Units of the plotted curve and the labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlotUnits {
    Si,
    Datasheet,
}

const PANEL_W: f64 = 420.0;
const PANEL_H: f64 = 330.0;
const MARGIN_L: f64 = 62.0;
const MARGIN_R: f64 = 14.0;
const MARGIN_T: f64 = 30.0;
const MARGIN_B: f64 = 44.0;
const HEAD: f64 = 44.0;
const COLORS: [&str; 5] = ["#9467bd", "#1f77b4", "#2ca02c", "#ff7f0e", "#d62728"];

/// Four significant digits, plain where that reads well, else scientific.
pub(crate) fn sig(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if (1e-3..1e5).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.3e}")
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// A log-log mapping of one panel.
#[derive(Debug, Clone, Copy)]
struct Axes {
    x0: f64,
    y0: f64,
    lx: (f64, f64),
    ly: (f64, f64),
}

impl Axes {
    fn w() -> f64 {
        PANEL_W - MARGIN_L - MARGIN_R
    }
    fn h() -> f64 {
        PANEL_H - MARGIN_T - MARGIN_B
    }
    fn x(&self, tau: f64) -> f64 {
        self.x0 + MARGIN_L + (tau.log10() - self.lx.0) / (self.lx.1 - self.lx.0) * Self::w()
    }
    fn y(&self, sigma: f64) -> f64 {
        self.y0 + MARGIN_T + (self.ly.1 - sigma.log10()) / (self.ly.1 - self.ly.0) * Self::h()
    }
}

fn pow10_label(k: i32) -> String {
    format!("10<tspan dy=\"-6\" font-size=\"9\">{k}</tspan>")
}

fn panel(out: &mut String, a: &ColumnAnalysis, x0: f64, y0: f64, units: PlotUnits, id: usize) {
    let cu = a.kind.curve(units == PlotUnits::Datasheet);
    let pts: Vec<_> = a.curve.points.iter().filter(|p| p.adev > 0.0).collect();
    let _ = write!(
        out,
        "<g font-family=\"sans-serif\" font-size=\"11\"><text x=\"{:.1}\" y=\"{:.1}\" font-size=\"13\" font-weight=\"bold\">{}</text>",
        x0 + MARGIN_L,
        y0 + 18.0,
        esc(a.name)
    );
    if pts.is_empty() {
        let _ = write!(
            out,
            "<text x=\"{:.1}\" y=\"{:.1}\">σ = 0 at every τ</text></g>",
            x0 + MARGIN_L,
            y0 + 60.0
        );
        return;
    }
    let (tmin, tmax) = (pts[0].tau_s, pts[pts.len() - 1].tau_s);
    let lo = pts.iter().map(|p| cu.of(p.adev * (1.0 - p.err))).fold(f64::INFINITY, f64::min);
    let hi = pts.iter().map(|p| cu.of(p.adev * (1.0 + p.err))).fold(0.0, f64::max);
    let ax = Axes {
        x0,
        y0,
        lx: (tmin.log10().floor(), tmax.log10().ceil().max(tmin.log10().floor() + 1.0)),
        ly: (lo.log10().floor(), hi.log10().ceil().max(lo.log10().floor() + 1.0)),
    };
    let (l, r, t, b) = (x0 + MARGIN_L, x0 + MARGIN_L + Axes::w(), y0 + MARGIN_T, y0 + MARGIN_T + Axes::h());
    let _ = write!(
        out,
        "<clipPath id=\"c{id}\"><rect x=\"{l:.1}\" y=\"{t:.1}\" width=\"{:.1}\" height=\"{:.1}\"/></clipPath>\
         <rect x=\"{l:.1}\" y=\"{t:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"white\" stroke=\"#333\"/>",
        Axes::w(),
        Axes::h(),
        Axes::w(),
        Axes::h()
    );
    for k in ax.lx.0 as i32..=ax.lx.1 as i32 {
        let x = ax.x(10f64.powi(k));
        let _ = write!(
            out,
            "<line x1=\"{x:.1}\" y1=\"{t:.1}\" x2=\"{x:.1}\" y2=\"{b:.1}\" stroke=\"#ddd\"/>\
             <text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
            b + 16.0,
            pow10_label(k)
        );
    }
    for k in ax.ly.0 as i32..=ax.ly.1 as i32 {
        let y = ax.y(10f64.powi(k));
        let _ = write!(
            out,
            "<line x1=\"{l:.1}\" y1=\"{y:.1}\" x2=\"{r:.1}\" y2=\"{y:.1}\" stroke=\"#ddd\"/>\
             <text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
            l - 4.0,
            y + 4.0,
            pow10_label(k)
        );
    }
    let _ = write!(
        out,
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">τ (s)</text>\
         <text transform=\"translate({:.1},{:.1}) rotate(-90)\" text-anchor=\"middle\">σ(τ) ({})</text>",
        (l + r) / 2.0,
        b + 34.0,
        x0 + 14.0,
        (t + b) / 2.0,
        esc(cu.name)
    );
    let _ = write!(out, "<g clip-path=\"url(#c{id})\">");
    // Fitted terms, then the total.
    let taus: Vec<f64> =
        (0..=60).map(|i| 10f64.powf(ax.lx.0 + (ax.lx.1 - ax.lx.0) * i as f64 / 60.0)).collect();
    let mut labels = Vec::new();
    for (j, ft) in a.fit.terms.iter().enumerate() {
        if ft.value <= 0.0 {
            continue;
        }
        let path: Vec<String> = taus
            .iter()
            .map(|&tau| format!("{:.1},{:.1}", ax.x(tau), ax.y(cu.of(a.fit.term_sigma(ft.term, tau)))))
            .collect();
        let _ = write!(
            out,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.2\" stroke-dasharray=\"5,3\"/>",
            path.join(" "),
            COLORS[j]
        );
        labels.push((j, ft.term, ft.value));
    }
    let total: Vec<String> =
        taus.iter().map(|&tau| format!("{:.1},{:.1}", ax.x(tau), ax.y(cu.of(a.fit.sigma(tau))))).collect();
    let _ = write!(
        out,
        "<polyline points=\"{}\" fill=\"none\" stroke=\"#777\" stroke-width=\"1\"/>",
        total.join(" ")
    );
    // Measured curve with error bars.
    for p in &pts {
        let x = ax.x(p.tau_s);
        let _ = write!(
            out,
            "<line x1=\"{x:.1}\" y1=\"{:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"black\" stroke-width=\"0.8\"/>",
            ax.y(cu.of(p.adev * (1.0 + p.err))),
            ax.y(cu.of(p.adev * (1.0 - p.err)))
        );
    }
    let line: Vec<String> =
        pts.iter().map(|p| format!("{:.1},{:.1}", ax.x(p.tau_s), ax.y(cu.of(p.adev)))).collect();
    let _ = write!(
        out,
        "<polyline points=\"{}\" fill=\"none\" stroke=\"black\" stroke-width=\"1.4\"/>",
        line.join(" ")
    );
    for p in &pts {
        let _ =
            write!(out, "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"2.2\"/>", ax.x(p.tau_s), ax.y(cu.of(p.adev)));
    }
    out.push_str("</g>");
    // Coefficient labels, top right.
    for (row, (j, term, value)) in labels.iter().enumerate() {
        let u = a.kind.unit(*term, units == PlotUnits::Datasheet);
        let _ = write!(
            out,
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\" fill=\"{}\">{} = {} {}</text>",
            r - 4.0,
            t + 14.0 + 13.0 * row as f64,
            COLORS[*j],
            term.symbol(),
            sig(u.of(*value)),
            esc(u.name)
        );
    }
    out.push_str("</g>\n");
}

/// The SVG document for `analyses`: gyro columns in the first row, accel in the second.
pub fn svg(analyses: &[ColumnAnalysis], units: PlotUnits, title: &str) -> String {
    let rows: Vec<Vec<&ColumnAnalysis>> = [SensorKind::Gyro, SensorKind::Accel]
        .iter()
        .map(|k| analyses.iter().filter(|a| a.kind == *k).collect::<Vec<_>>())
        .filter(|r| !r.is_empty())
        .collect();
    let cols = rows.iter().map(Vec::len).max().unwrap_or(1).max(1);
    let (w, h) = (PANEL_W * cols as f64, HEAD + PANEL_H * rows.len().max(1) as f64);
    let mut out = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w:.0}\" height=\"{h:.0}\" viewBox=\"0 0 {w:.0} {h:.0}\">\n\
         <rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n\
         <text x=\"10\" y=\"19\" font-family=\"sans-serif\" font-size=\"14\">{}</text>\n",
        esc(title)
    );
    let mut id = 0;
    for (ri, row) in rows.iter().enumerate() {
        for (ci, a) in row.iter().enumerate() {
            panel(&mut out, a, PANEL_W * ci as f64, HEAD + PANEL_H * ri as f64, units, id);
            id += 1;
        }
    }
    let legend = Term::ALL
        .iter()
        .enumerate()
        .map(|(j, t)| {
            format!(
                "<tspan fill=\"{}\">{} {} (slope {:+})</tspan>",
                COLORS[j],
                t.symbol(),
                t.name(),
                t.slope()
            )
        })
        .collect::<Vec<_>>()
        .join("  ");
    let _ = write!(
        out,
        "<text x=\"10\" y=\"36\" font-family=\"sans-serif\" font-size=\"10\">{legend}  \
         <tspan fill=\"#777\">fit total</tspan>  measured ± eq. 3.28 error</text>\n</svg>\n"
    );
    out
}
