//! `strapsim allan`: Allan deviation, noise identification and plot of an IMU record
//! (SPEC §5; the analysis lives in `strapsim_analysis::allan`).

use std::path::PathBuf;

use anyhow::{Context, Result};
use strapsim_analysis::allan::input::{self, ReadOptions};
use strapsim_analysis::allan::{self, PlotUnits, Source, TauSet};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum UnitsArg {
    /// rad, rad/√s, rad/s, m/s², …
    Si,
    /// deg/√h, deg/h, deg/h/√h, arcsec; m/s/√h, µg, m/s/h/√h.
    Datasheet,
}

#[derive(Debug, clap::Args)]
pub struct AllanArgs {
    /// IMU record: protocol CSV, or the recorder's raw binary dump (detected by its magic).
    pub file: PathBuf,
    /// Sensor columns to analyse, comma separated (default: all six present in the protocol).
    #[arg(long, value_delimiter = ',')]
    pub columns: Vec<String>,
    /// Sample rate, Hz. Default: from time_s, which must then be uniform within 1 %; with
    /// --rate, time_s is not read.
    #[arg(long)]
    pub rate: Option<f64>,
    /// τ grid: octave (m = 1, 2, 4, …), decade (1, 2, 4, 10, 20, 40, …), all (O(N²)), or a
    /// number of points per decade.
    #[arg(long, default_value = "octave")]
    pub taus: TauSet,
    /// Print the JSON document (schema strapsim.allan/1, docs/allan-json.md) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write an SVG log-log plot (one panel per column) to this file.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Units of the text report and the plot (JSON always carries both).
    #[arg(long, value_enum, default_value_t = UnitsArg::Si)]
    pub units: UnitsArg,
}

pub fn run(args: &AllanArgs) -> Result<()> {
    if let Some(plot) = &args.plot {
        crate::args::ensure_distinct(&[("the record", args.file.as_path())], &[("--plot", plot)])?;
    }
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let opts = ReadOptions { columns: args.columns.clone(), rate_hz: args.rate, threads, chunk_bytes: 0 };
    let record = input::read(&args.file, &opts)?;
    let path = record.path.clone();
    let samples = record.samples();
    if args.taus == TauSet::All && samples > 200_000 {
        note!("strapsim allan: --taus all on {samples} samples costs O(N²): this will take long");
    }
    let source = Source {
        path: &path,
        format: record.format.name(),
        rate_hz: record.rate_hz,
        rate_from_time: record.rate_from_time,
        samples,
        taus: args.taus,
    };
    let analyses = allan::analyze_with(record.columns, record.rate_hz, &args.taus, threads, |steps| {
        if let Some(why) = not_static(steps) {
            note!(
                "strapsim allan: warning: {path} does not look static ({why}); Allan variance identifies \
                 sensor noise only on a static record (e.g. `strapsim run static --offline --record imu/raw`)"
            );
        }
    });
    let datasheet = args.units == UnitsArg::Datasheet;
    if let Some(plot) = &args.plot {
        let units = if datasheet { PlotUnits::Datasheet } else { PlotUnits::Si };
        let svg = allan::svg(&analyses, units, &format!("{path}: overlapping Allan deviation"));
        let tmp = plot.with_extension("svg.tmp");
        std::fs::write(&tmp, svg)
            .and_then(|()| std::fs::rename(&tmp, plot))
            .with_context(|| format!("writing the plot {}", plot.display()))?;
        note!("strapsim allan: plot -> {}", plot.display());
    }
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&allan::json(&source, &analyses))?);
    } else {
        out!("{}", allan::text(&source, &analyses, datasheet));
    }
    Ok(())
}

/// Largest change between consecutive 1 s means that a static record shows: slow drifts
/// (temperature, bias instability) change a 1 s mean far less; a turn or an acceleration more.
const STATIC_STEP_RAD_S: f64 = 0.01;
const STATIC_STEP_M_S2: f64 = 0.1;

/// Why the record is not a static record (a column whose 1 s means jump), if it is not: the
/// first such column in file order.
fn not_static(steps: &[allan::MeanSteps]) -> Option<String> {
    steps.iter().find_map(|c| {
        let step = c.one_second_mean_step;
        let (limit, unit) = match c.kind {
            allan::SensorKind::Gyro => (STATIC_STEP_RAD_S, "rad/s"),
            allan::SensorKind::Accel => (STATIC_STEP_M_S2, "m/s²"),
        };
        (step > limit).then(|| format!("its {} changes by {step:.3} {unit} between 1 s means", c.name))
    })
}
