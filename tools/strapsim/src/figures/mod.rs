//! The run report: the figures and tables of a run folder, written as `report.html` (one
//! self-contained file, SVGs inline) and `report.md` with the SVG files it links
//! (`report/<figure>.svg`).
//!
//! Figures: the ground track and altitude (truth and every navigation topic), the N/E/D
//! position, velocity and attitude errors against time, raw vs denoised gyro and accelerometer
//! traces with a zoom on a short window, and, for a static run of at least
//! [`ALLAN_MIN_S`], the Allan deviation of the raw IMU. Tables: the run (scenario, preset, seed,
//! rates, CPU per stage) and the chapter's table 3.6 (MSE/RMSE/STD of latitude, longitude,
//! altitude, and in metres) with one column group per navigation solution.
//!
//! Long series are decimated to the minimum and maximum of each of [`BUCKETS`] time buckets,
//! so peaks stay visible and a 10 min run at 100 Hz gives a report well under 3 MB.

mod data;
pub mod doc;
pub mod plot;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use strapsim_analysis::allan::input::{self, ReadOptions};
use strapsim_analysis::allan::{self, PlotUnits, Source, TauSet};
use strapsim_analysis::metrics::{Comparison, ErrorStats, QUANTITIES};
use strapsim_nav::earth::radii;
use strapsim_protocol::{ImuSample, Topic};

pub use data::{RunData, load, recorded_files};
use doc::{Figure, Table};
use plot::{PALETTE, Panel, RAW, Series, TRUTH, decimate, figure, thin};

/// Time buckets of a decimated series (two points each).
pub const BUCKETS: usize = 700;
/// The shortest static run whose raw IMU gets an Allan plot, s.
pub const ALLAN_MIN_S: f64 = 300.0;
/// The folder of the SVG files, next to `report.md`.
pub const FOLDER: &str = "report";
/// Every figure name a report can have (stale files of these names are removed).
pub const FIGURES: [&str; 7] =
    ["track", "position_error", "velocity_error", "attitude_error", "gyro", "accel", "allan"];

/// The files a report wrote.
#[derive(Debug)]
pub struct Written {
    pub html: PathBuf,
    pub markdown: PathBuf,
    pub svgs: Vec<PathBuf>,
}

/// Reads the run folder `dir` and writes its report into it.
pub fn write(dir: &Path) -> Result<Written> {
    let data = load(dir)?;
    let (title, intro, figures) = build(&data)?;
    let folder = dir.join(FOLDER);
    std::fs::create_dir_all(&folder).with_context(|| format!("cannot create {}", folder.display()))?;
    let mut svgs = Vec::new();
    for name in FIGURES {
        let path = folder.join(format!("{name}.svg"));
        match figures.iter().find(|f| f.name == name) {
            Some(f) => {
                std::fs::write(&path, &f.svg).with_context(|| format!("cannot write {}", path.display()))?;
                svgs.push(path);
            }
            None if path.exists() => {
                std::fs::remove_file(&path).with_context(|| format!("cannot remove {}", path.display()))?
            }
            None => {}
        }
    }
    let html = dir.join("report.html");
    std::fs::write(&html, doc::html(&title, &intro, &figures))
        .with_context(|| format!("cannot write {}", html.display()))?;
    let markdown = dir.join("report.md");
    std::fs::write(&markdown, doc::markdown(&title, &intro, &figures, FOLDER))
        .with_context(|| format!("cannot write {}", markdown.display()))?;
    Ok(Written { html, markdown, svgs })
}

/// The title, the tables above the figures, and the figures of `data`.
pub fn build(data: &RunData) -> Result<(String, Vec<Table>, Vec<Figure>)> {
    let name = data
        .summary
        .as_ref()
        .map(|s| s.run.clone())
        .or_else(|| data.dir.file_name().map(|f| f.to_string_lossy().into_owned()))
        .unwrap_or_default();
    let title = format!("strapsim run report: {name}");
    let mut intro = vec![run_table(data)];
    if let Some(t) = table_3_6(data) {
        intro.push(t);
    }
    let mut figures = Vec::new();
    if data.truth.is_some() || !data.navs.is_empty() {
        figures.push(track(data)?);
    }
    if data.navs.iter().any(|n| !n.errors.is_empty()) {
        figures.push(errors(data, ErrorKind::Position)?);
        figures.push(errors(data, ErrorKind::Velocity)?);
        figures.push(errors(data, ErrorKind::Attitude)?);
    }
    for kind in [Sensor::Gyro, Sensor::Accel] {
        if let Some(f) = sensors(data, kind)? {
            figures.push(f);
        }
    }
    if let Some(f) = allan_figure(data)? {
        figures.push(f);
    }
    Ok((title, intro, figures))
}

/// A number with 4 significant digits, scientific when very small or large.
pub fn num(v: f64) -> String {
    if !v.is_finite() {
        return v.to_string();
    }
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e6).contains(&a) {
        format!("{v:.3e}")
    } else {
        let digits = (3 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    }
}

fn color(i: usize) -> plotters::style::RGBColor {
    PALETTE[i % PALETTE.len()]
}

fn nav_label(n: &data::NavRun) -> String {
    if n.label.is_empty() { n.topic.as_str().to_owned() } else { format!("{} ({})", n.topic, n.label) }
}

fn value(t: &toml::Table, table: &str) -> Option<String> {
    let v = t.get(table)?.as_table()?;
    let parts: Vec<String> = v
        .iter()
        .filter(|(_, x)| !x.is_table())
        .map(|(k, x)| match x {
            toml::Value::String(s) => format!("{k} = {s}"),
            other => format!("{k} = {other}"),
        })
        .collect();
    let subs: Vec<String> =
        v.iter().filter(|(_, x)| x.is_table()).map(|(k, _)| format!("[{table}.{k}]")).collect();
    let all: Vec<String> = parts.into_iter().chain(subs).collect();
    Some(if all.is_empty() { "(defaults)".into() } else { all.join(", ") })
}

/// The run: scenario, preset, seed, rates, durations, CPU per stage.
fn run_table(data: &RunData) -> Table {
    let mut rows: Vec<Vec<String>> = Vec::new();
    let mut row = |k: &str, v: String| rows.push(vec![k.to_owned(), v]);
    if let Some(s) = &data.scenario {
        row("scenario", s.name.clone());
        if !s.description.is_empty() {
            row("description", s.description.clone());
        }
        row("seed", s.seed.to_string());
        row("IMU rate, Hz", num(s.trajectory.imu_rate_hz));
    }
    if let Some(t) = &data.scenario_toml {
        let preset = t.get("imu").and_then(|i| i.get("preset")).and_then(|p| p.as_str());
        row(
            "IMU errors",
            match (t.get("imu"), preset) {
                (Some(_), Some(p)) => format!("preset {p}"),
                (Some(_), None) => value(t, "imu").unwrap_or_default(),
                (None, _) => "none (ideal IMU)".into(),
            },
        );
        for table in ["denoise", "ins", "gnss", "ekf"] {
            if let Some(v) = value(t, table) {
                row(&format!("[{table}]"), v);
            }
        }
    }
    row("recorded duration, s", num(data.duration_s()));
    if let Some(s) = &data.summary {
        row("run", s.run.clone());
        row("mode", s.mode.clone());
        row(
            "complete",
            if s.complete { "yes".into() } else { format!("no: {}", s.reason.clone().unwrap_or_default()) },
        );
        row("IMU samples", s.samples.to_string());
        row("wall time, s", num(s.wall_s));
        row("throughput, samples/s", num(s.throughput_samples_per_s));
        for st in &s.stages {
            row(
                &format!("CPU {}, s", st.name),
                format!("{} (user {}, sys {})", num(st.cpu_s), num(st.user_s), num(st.sys_s)),
            );
        }
    }
    if data.stride > 1 {
        row(
            "rows read",
            format!(
                "one row in {} of up to {} rows per file: the plots and tables of this report use those rows (summary.json has the metrics over every row)",
                data.stride, data.max_rows
            ),
        );
    }
    let files: Vec<String> = data
        .files
        .iter()
        .filter_map(|r| r.path.file_name().map(|f| f.to_string_lossy().into_owned()))
        .collect();
    row("recorded files", files.join(", "));
    Table { caption: "Run".into(), head: vec![vec!["".into(), "value".into()]], rows }
}

/// The chapter's table 3.6: MSE, RMSE and STD of the latitude, longitude and altitude errors
/// (and the position errors in metres), one column group per navigation solution.
fn table_3_6(data: &RunData) -> Option<Table> {
    let navs: Vec<(&data::NavRun, &Comparison)> = data
        .navs
        .iter()
        .filter_map(|n| n.comparison.as_ref().filter(|c| c.rows_matched > 0).map(|c| (n, c)))
        .collect();
    if navs.is_empty() {
        return None;
    }
    let mut top = vec![String::new()];
    let mut second = vec!["Parameter".to_owned()];
    for (n, _) in &navs {
        top.push(format!("{}|3", nav_label(n)));
        second.extend(["MSE", "RMSE", "STD"].map(String::from));
    }
    let names = [
        ("lat_deg", "Latitude (deg)"),
        ("lon_deg", "Longitude (deg)"),
        ("alt_m", "Altitude (m)"),
        ("north_m", "North (m)"),
        ("east_m", "East (m)"),
        ("down_m", "Down (m)"),
        ("horizontal_m", "Horizontal (m)"),
    ];
    let rows = names
        .iter()
        .map(|(q, label)| {
            let mut r = vec![(*label).to_owned()];
            for (_, c) in &navs {
                let s = c.get(q).copied().unwrap_or_default();
                r.extend([format!("{:.3e}", s.mse), format!("{:.3e}", s.rmse), format!("{:.3e}", s.std)]);
            }
            r
        })
        .collect();
    let (first, last) = (navs[0].1.first_time_s, navs[0].1.last_time_s);
    Some(Table {
        caption: format!(
            "Position error vs truth (table 3.6 layout), t = {} .. {} s, {} rows matched",
            num(first),
            num(last),
            navs[0].1.rows_matched
        ),
        head: vec![top, second],
        rows,
    })
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ErrorKind {
    Position,
    Velocity,
    Attitude,
}

/// RMSE, max |error| (at) and final error of `quantities`, per solution.
fn stats_table(caption: &str, data: &RunData, quantities: &[(&str, &str)]) -> Table {
    let head = vec![["error", "solution", "RMSE", "max |e|", "at, s", "final"].map(String::from).to_vec()];
    let mut rows = Vec::new();
    for (q, label) in quantities {
        for n in &data.navs {
            let Some(c) = &n.comparison else { continue };
            let s: ErrorStats = c.get(q).copied().unwrap_or_default();
            rows.push(vec![
                (*label).to_owned(),
                n.topic.as_str().to_owned(),
                num(s.rmse),
                num(s.max_abs),
                num(s.max_abs_time_s),
                num(s.final_error),
            ]);
        }
    }
    Table { caption: caption.into(), head, rows }
}

fn errors(data: &RunData, kind: ErrorKind) -> Result<Figure> {
    let (name, title, unit, idx, labels, extra): (_, _, _, [usize; 3], [&str; 3], &str) = match kind {
        ErrorKind::Position => (
            "position_error",
            "Position error (estimate − truth), N/E/D",
            "m",
            [3, 4, 5],
            ["north_m", "east_m", "down_m"],
            "horizontal_m",
        ),
        ErrorKind::Velocity => (
            "velocity_error",
            "Velocity error (estimate − truth), N/E/D",
            "m/s",
            [7, 8, 9],
            ["vel_n_m_s", "vel_e_m_s", "vel_d_m_s"],
            "",
        ),
        ErrorKind::Attitude => (
            "attitude_error",
            "Attitude error (estimate − truth): roll, pitch, yaw",
            "deg",
            [10, 11, 12],
            ["roll_deg", "pitch_deg", "yaw_deg"],
            "attitude_deg",
        ),
    };
    let axis = match kind {
        ErrorKind::Attitude => ["roll", "pitch", "yaw"],
        _ => ["north", "east", "down"],
    };
    let mut panels = Vec::new();
    for (k, &i) in idx.iter().enumerate() {
        let mut p = Panel::new(format!("{} error", axis[k]), "time, s", format!("{} error, {unit}", axis[k]));
        for (j, n) in data.navs.iter().enumerate() {
            let pts: Vec<(f64, f64)> = n.errors.iter().map(|(t, e)| (*t, e[i])).collect();
            p = p.with(Series::new(nav_label(n), color(j), decimate(&pts, BUCKETS)));
        }
        panels.push(p);
    }
    let svg = figure(title, &panels, 1, 1000, 250)?;
    let mut qs: Vec<(&str, &str)> = labels.iter().map(|q| (*q, *q)).collect();
    if !extra.is_empty() {
        qs.push((extra, extra));
    }
    debug_assert!(qs.iter().all(|(q, _)| QUANTITIES.contains(q)));
    let caption = match kind {
        ErrorKind::Position => {
            "Position error of every navigation solution in metres north, east and down, against time (min/max per time bucket)."
        }
        ErrorKind::Velocity => {
            "Velocity error of every navigation solution, north, east and down, against time."
        }
        ErrorKind::Attitude => {
            "Euler angle errors (wrapped to ±180°) of every navigation solution; attitude_deg in the table is the total rotation angle between estimate and truth."
        }
    };
    Ok(Figure {
        name,
        title: title.into(),
        svg,
        caption: caption.into(),
        tables: vec![stats_table(&format!("{title}: statistics"), data, &qs)],
        text: None,
    })
}

/// The ground track (east and north from the first truth point, km, equal scales) and the
/// altitude against time.
fn track(data: &RunData) -> Result<Figure> {
    let origin = data
        .truth
        .as_ref()
        .and_then(|t| t.first())
        .or_else(|| data.navs.first().and_then(|n| n.rows.first()))
        .copied()
        .unwrap_or_default();
    let r = radii(origin.lat_deg.to_radians());
    let (rm, rn) = (
        r.meridian_m + origin.alt_m,
        (r.prime_vertical_m + origin.alt_m) * origin.lat_deg.to_radians().cos(),
    );
    let en = |row: &strapsim_protocol::csv::StateRow| {
        let n = (row.lat_deg - origin.lat_deg).to_radians() * rm / 1e3;
        let e = strapsim_nav::wrap_deg(row.lon_deg - origin.lon_deg).to_radians() * rn / 1e3;
        (e, n)
    };
    let mut ground = Panel::new("ground track", "east, km", "north, km");
    ground.equal_axes = true;
    let mut alt = Panel::new("altitude", "time, s", "altitude, m");
    if let Some(t) = &data.truth {
        let g: Vec<_> = t.iter().map(en).collect();
        ground = ground.with(Series::new("truth", TRUTH, thin(&g, 2 * BUCKETS)).width(2));
        let a: Vec<_> = t.iter().map(|r| (r.time_s(), r.alt_m)).collect();
        alt = alt.with(Series::new("truth", TRUTH, decimate(&a, BUCKETS)).width(2));
    }
    for (j, n) in data.navs.iter().enumerate() {
        let g: Vec<_> = n.rows.iter().map(en).collect();
        ground = ground.with(Series::new(nav_label(n), color(j), thin(&g, 2 * BUCKETS)));
        let a: Vec<_> = n.rows.iter().map(|r| (r.time_s(), r.alt_m)).collect();
        alt = alt.with(Series::new(nav_label(n), color(j), decimate(&a, BUCKETS)));
    }
    let svg = figure(
        "Ground track and altitude: truth and every navigation solution",
        &[ground, alt],
        2,
        560,
        480,
    )?;
    let mut tables = Vec::new();
    let finals: Vec<Vec<String>> = data
        .navs
        .iter()
        .filter_map(|n| {
            let c = n.comparison.as_ref()?;
            let g = |q| c.get(q).map_or(f64::NAN, |s: &ErrorStats| s.final_error);
            let m = |q| c.get(q).map_or(f64::NAN, |s: &ErrorStats| s.max_abs);
            Some(vec![
                n.topic.as_str().to_owned(),
                num(g("horizontal_m")),
                num(m("horizontal_m")),
                num(g("alt_m")),
                num(m("alt_m")),
            ])
        })
        .collect();
    if !finals.is_empty() {
        tables.push(Table {
            caption: "Drift from truth".into(),
            head: vec![
                [
                    "solution",
                    "final horizontal, m",
                    "max horizontal, m",
                    "final altitude, m",
                    "max |altitude|, m",
                ]
                .map(String::from)
                .to_vec(),
            ],
            rows: finals,
        });
    }
    let origin_note = format!(
        "Ground track in km east and north of the first truth point ({:.5}°, {:.5}°), equal scales; altitude against time.",
        origin.lat_deg, origin.lon_deg
    );
    Ok(Figure {
        name: "track",
        title: "Ground track and altitude".into(),
        svg,
        caption: origin_note,
        tables,
        text: None,
    })
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Sensor {
    Gyro,
    Accel,
}

impl Sensor {
    fn value(self, s: &ImuSample, axis: usize) -> f64 {
        match self {
            Sensor::Gyro => s.gyro_rad_s[axis].to_degrees(),
            Sensor::Accel => s.accel_m_s2[axis],
        }
    }
}

/// The zoom window: 2 s (at most a tenth of the run) around the first moment the reference
/// signal moves by a tenth of its largest excursion (a manoeuvre's start), else mid-run.
fn zoom_window(reference: &[ImuSample], kind: Sensor) -> (f64, f64) {
    let (t0, t1) = (reference[0].header.time_s(), reference[reference.len() - 1].header.time_s());
    let w = (2.0f64).min((t1 - t0) / 10.0).max(1e-9);
    let dev = |s: &ImuSample| {
        (0..3).map(|a| (kind.value(s, a) - kind.value(&reference[0], a)).abs()).fold(0.0, f64::max)
    };
    let max = reference.iter().map(dev).fold(0.0, f64::max);
    let centre = reference
        .iter()
        .find(|s| max > 0.0 && dev(s) > 0.1 * max)
        .map_or((t0 + t1) / 2.0, |s| s.header.time_s());
    let start = (centre - w / 2.0).clamp(t0, (t1 - w).max(t0));
    (start, start + w)
}

/// Raw vs denoised (and ideal) sensor traces, all three axes, the whole run and a zoom.
fn sensors(data: &RunData, kind: Sensor) -> Result<Option<Figure>> {
    let topics: Vec<(Topic, &[ImuSample])> = [Topic::IMU_RAW, Topic::IMU_CLEAN, Topic::IMU_IDEAL]
        .iter()
        .filter_map(|&t| data.imu(t).filter(|v| v.len() > 1).map(|v| (t, v)))
        .collect();
    if topics.is_empty() || (data.imu(Topic::IMU_RAW).is_none() && data.imu(Topic::IMU_CLEAN).is_none()) {
        return Ok(None);
    }
    let reference = topics.iter().rev().map(|(_, v)| *v).next().unwrap_or_default();
    let (z0, z1) = zoom_window(reference, kind);
    let (name, what, unit) = match kind {
        Sensor::Gyro => ("gyro", "gyro", "deg/s"),
        Sensor::Accel => ("accel", "accelerometer", "m/s²"),
    };
    let style = |t: Topic, i: usize| match t {
        Topic::IMU_RAW => (RAW, 1),
        Topic::IMU_IDEAL => (TRUTH, 1),
        Topic::IMU_CLEAN => (PALETTE[0], 1),
        _ => (color(i + 1), 1),
    };
    let mut panels = Vec::new();
    for axis in 0..3 {
        let ax = ["x", "y", "z"][axis];
        let mut full = Panel::new(format!("{what} {ax}"), "time, s", format!("{name} {ax}, {unit}"));
        let mut zoom = Panel::new(
            format!("{what} {ax}, zoom {} .. {} s", num(z0), num(z1)),
            "time, s",
            format!("{name} {ax}, {unit}"),
        );
        for (i, (t, v)) in topics.iter().enumerate() {
            let (c, w) = style(*t, i);
            let pts: Vec<(f64, f64)> = v.iter().map(|s| (s.header.time_s(), kind.value(s, axis))).collect();
            full = full.with(Series::new(t.as_str(), c, decimate(&pts, BUCKETS)).width(w));
            let z: Vec<(f64, f64)> = pts.iter().copied().filter(|p| p.0 >= z0 && p.0 <= z1).collect();
            zoom = zoom.with(Series::new(t.as_str(), c, decimate(&z, BUCKETS)).width(w));
        }
        panels.push(full);
        panels.push(zoom);
    }
    let title = format!(
        "{} output: {}",
        if kind == Sensor::Gyro { "Gyro" } else { "Accelerometer" },
        topics.iter().map(|(t, _)| t.as_str()).collect::<Vec<_>>().join(", ")
    );
    let svg = figure(&title, &panels, 2, 620, 250)?;
    let mut tables = Vec::new();
    if let Some(ideal) = data.imu(Topic::IMU_IDEAL) {
        let mut rows = Vec::new();
        for (t, v) in topics.iter().filter(|(t, _)| *t != Topic::IMU_IDEAL) {
            let mut r = vec![t.as_str().to_owned()];
            for axis in 0..3 {
                r.push(num(rms_against(v, ideal, kind, axis)));
            }
            rows.push(r);
        }
        tables.push(Table {
            caption: format!("RMS of the {what} error against imu/ideal, {unit}"),
            head: vec![["topic", "x", "y", "z"].map(String::from).to_vec()],
            rows,
        });
    }
    Ok(Some(Figure {
        name,
        title: title.clone(),
        svg,
        caption: format!(
            "The {what} samples of every IMU topic recorded (imu/raw light red, imu/clean in colour, imu/ideal black), the whole run on the left (min/max per time bucket), a {} s window on the right.",
            num(z1 - z0)
        ),
        tables,
        text: None,
    }))
}

/// RMS of `v − ideal` on one axis, matched by time.
fn rms_against(v: &[ImuSample], ideal: &[ImuSample], kind: Sensor, axis: usize) -> f64 {
    let (mut i, mut j, mut n, mut sum) = (0, 0, 0u64, 0.0);
    while i < v.len() && j < ideal.len() {
        match v[i].header.sim_time_ns.cmp(&ideal[j].header.sim_time_ns) {
            core::cmp::Ordering::Less => i += 1,
            core::cmp::Ordering::Greater => j += 1,
            core::cmp::Ordering::Equal => {
                let e = kind.value(&v[i], axis) - kind.value(&ideal[j], axis);
                sum += e * e;
                n += 1;
                i += 1;
                j += 1;
            }
        }
    }
    if n == 0 { f64::NAN } else { (sum / n as f64).sqrt() }
}

/// The Allan deviation of the recorded raw IMU, when the run is static and long enough. It
/// uses `strapsim allan`'s own SVG writer: a log-log plot with the identified noise terms'
/// slopes and readings drawn on it, in the same form as `strapsim allan --plot`.
fn allan_figure(data: &RunData) -> Result<Option<Figure>> {
    let Some(path) = data.file(Topic::IMU_RAW) else { return Ok(None) };
    if !data.is_static() || data.duration_s() < ALLAN_MIN_S {
        return Ok(None);
    }
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let opts = ReadOptions { columns: Vec::new(), rate_hz: None, threads, chunk_bytes: 0 };
    let record = input::read(path, &opts).with_context(|| format!("Allan analysis of {}", path.display()))?;
    let name = path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    let source = Source {
        path: &name,
        format: record.format.name(),
        rate_hz: record.rate_hz,
        rate_from_time: record.rate_from_time,
        samples: record.samples(),
        taus: TauSet::Octave,
    };
    let analyses = allan::analyze(record.columns.clone(), record.rate_hz, &TauSet::Octave, threads);
    let svg = allan::svg(&analyses, PlotUnits::Datasheet, &format!("{name}: overlapping Allan deviation"));
    Ok(Some(Figure {
        name: "allan",
        title: "Allan deviation of the raw IMU (static run)".into(),
        svg,
        caption: "Overlapping Allan deviation of every raw sensor axis (octave τ grid), with the noise terms identified by IEEE Std 952 readings and a joint fit, in datasheet units.".into(),
        tables: Vec::new(),
        text: Some(allan::text(&source, &analyses, true)),
    }))
}
