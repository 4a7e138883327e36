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
    if let Some(why) = not_static(&record, threads) {
        note!(
            "strapsim allan: warning: {path} does not look static ({why}); Allan variance identifies sensor \
             noise only on a static record (e.g. `strapsim run static --offline --record imu/raw`)"
        );
    }
    let analyses = allan::analyze(record.columns, record.rate_hz, &args.taus, threads);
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

/// The means of the consecutive whole blocks of `block` values of `data`, each summed in order
/// from its first value (`[x₀, x₁, …]` → `x₀ + x₁ + …`, the order of `Iterator::sum`).
/// Four blocks are summed side by side: a block's sum is a chain of dependent additions, and four
/// chains keep the adder busy where one waits for each addition.
fn block_means(data: &[f64], block: usize) -> Vec<f64> {
    let mut means = Vec::with_capacity(data.len() / block.max(1));
    if block == 0 {
        return means;
    }
    let mut quads = data.chunks_exact(4 * block);
    for q in &mut quads {
        let mut acc = [q[0], q[block], q[2 * block], q[3 * block]];
        for j in 1..block {
            for (l, a) in acc.iter_mut().enumerate() {
                *a += q[l * block + j];
            }
        }
        means.extend(acc.map(|a| a / block as f64));
    }
    means.extend(quads.remainder().chunks_exact(block).map(|b| b.iter().sum::<f64>() / block as f64));
    means
}

/// Why `record` is not a static record (a column whose 1 s means jump), if it is not: the first
/// such column in file order. The columns are checked on up to `threads` threads.
fn not_static(record: &input::Record, threads: usize) -> Option<String> {
    let block = (record.rate_hz.round() as usize).max(1);
    let check = |c: &input::Column| {
        let means = block_means(&c.data, block);
        let step = means.windows(2).map(|w| (w[1] - w[0]).abs()).fold(0.0, f64::max);
        let (limit, unit) = match c.kind {
            allan::SensorKind::Gyro => (STATIC_STEP_RAD_S, "rad/s"),
            allan::SensorKind::Accel => (STATIC_STEP_M_S2, "m/s²"),
        };
        (step > limit).then(|| format!("its {} changes by {step:.3} {unit} between 1 s means", c.name))
    };
    let per = record.columns.len().div_ceil(threads.max(1)).max(1);
    let found: Vec<Option<String>> = std::thread::scope(|s| {
        let mut groups = record.columns.chunks(per);
        let first = groups.next().unwrap_or(&[]);
        let handles: Vec<_> = groups.map(|g| s.spawn(move || g.iter().find_map(check))).collect();
        let mut found = vec![first.iter().find_map(check)];
        // A check cannot panic (sums and comparisons), so every thread returns.
        found.extend(handles.into_iter().map(|h| h.join().unwrap_or(None)));
        found
    });
    found.into_iter().flatten().next()
}

#[cfg(test)]
mod tests {
    use super::block_means;

    #[test]
    fn block_means_are_the_in_order_sums_of_each_block() {
        // Values of mixed magnitude, so that the order of the additions shows in the bits.
        let mut state = 7u64;
        let data: Vec<f64> = (0..10_007)
            .map(|_| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let u = (state >> 11) as f64 / (1u64 << 53) as f64;
                (u - 0.5) * 10f64.powi((state % 9) as i32 - 4)
            })
            .collect();
        for block in [1, 2, 3, 100, 101, 2500, 10_007, 20_000] {
            let want: Vec<u64> =
                data.chunks_exact(block).map(|b| (b.iter().sum::<f64>() / block as f64).to_bits()).collect();
            let got: Vec<u64> = block_means(&data, block).into_iter().map(f64::to_bits).collect();
            assert_eq!(got, want, "block {block}");
        }
        assert!(block_means(&data, 0).is_empty());
    }
}
