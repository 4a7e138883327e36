//! The whole analysis of a record: per column the curve, the line readings and the fit, columns
//! in parallel (integration, sums and fits alike).

use std::sync::Mutex;

use super::input::Column;
use super::{
    AllanCurve, Identification, NoiseFit, SensorKind, TauSet, cluster_sizes, combined, curve_of_sums, fit,
    identify_with, integrate_columns, tile_count, tile_sums, usable_clusters,
};

/// Tiles (of 2048 values of k) per task of the second-difference sums: 17 tasks per column
/// of a day at 100 Hz, so that two threads share the work evenly even if one core is slower.
const TASK_TILES: usize = 256;

/// Everything computed for one column.
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnAnalysis {
    pub name: &'static str,
    pub kind: SensorKind,
    pub curve: AllanCurve,
    pub ieee952: Identification,
    pub fit: NoiseFit,
}

impl ColumnAnalysis {
    fn of_curve(name: &'static str, kind: SensorKind, curve: AllanCurve) -> Self {
        let fit = fit(&curve);
        let ieee952 = identify_with(&curve, &fit);
        ColumnAnalysis { name, kind, curve, ieee952, fit }
    }
}

/// Analyses `columns` on up to `threads` threads, integrating each column in its own buffer.
/// Results are in the order of `columns`.
///
/// First the columns are integrated, one group per thread (several columns per pass, see
/// `integrate_columns`); then the sums of squared second differences are computed in tasks of
/// 256 tiles of one column, shared out to the threads as they come free, and
/// combined per column in tile order (so the result does not depend on the sharing); then the
/// curves, and the readings and fits of the columns shared out to the threads.
pub fn analyze(mut columns: Vec<Column>, rate_hz: f64, taus: &TauSet, threads: usize) -> Vec<ColumnAnalysis> {
    let count = columns.len();
    let threads = threads.max(1);
    let mut means = vec![0.0; count];
    let per = count.div_ceil(threads).max(1);
    let integrate = |cols: &mut [Column], means: &mut [f64]| {
        let mut data: Vec<&mut [f64]> = cols.iter_mut().map(|c| c.data.as_mut_slice()).collect();
        means.copy_from_slice(&integrate_columns(&mut data));
    };
    std::thread::scope(|s| {
        let mut groups = columns.chunks_mut(per).zip(means.chunks_mut(per));
        let first = groups.next();
        for (cols, ms) in groups {
            s.spawn(move || integrate(cols, ms));
        }
        if let Some((cols, ms)) = first {
            integrate(cols, ms);
        }
    });
    let ms: Vec<Vec<usize>> =
        columns.iter().map(|c| usable_clusters(c.data.len(), &cluster_sizes(c.data.len(), taus))).collect();
    let mut sums: Vec<Vec<f64>> =
        columns.iter().zip(&ms).map(|(c, ms)| vec![0.0; tile_count(c.data.len()) * ms.len()]).collect();
    let mut tasks = Vec::new();
    for (i, buf) in sums.iter_mut().enumerate() {
        let width = ms[i].len().max(1);
        for (k, chunk) in buf.chunks_mut(TASK_TILES * width).enumerate() {
            let tiles = k * TASK_TILES..k * TASK_TILES + chunk.len() / width;
            tasks.push((i, tiles, chunk));
        }
    }
    let queue = Mutex::new(tasks.into_iter());
    let work = || {
        loop {
            let Some((i, tiles, out)) = queue.lock().expect("no panics while locked").next() else {
                break;
            };
            tile_sums(&columns[i].data, &ms[i], tiles, out);
        }
    };
    std::thread::scope(|s| {
        for _ in 1..threads {
            s.spawn(work);
        }
        work();
    });
    let curves: Vec<_> = columns
        .into_iter()
        .zip(means)
        .zip(ms.iter().zip(&sums))
        .map(|((col, mean), (ms, sums))| {
            let samples = col.data.len();
            drop(col.data);
            (col.name, col.kind, curve_of_sums(samples, mean, rate_hz, ms, combined(samples, ms, sums)))
        })
        .collect();
    // The fits (a few thousand candidate solves per column, independent of the record's length)
    // run one column per task, shared out like the sums; each result goes to its column's slot.
    let queue = Mutex::new(curves.into_iter().enumerate());
    let done = Mutex::new(Vec::with_capacity(count));
    let fit_work = || {
        loop {
            let Some((i, (name, kind, curve))) = queue.lock().expect("no panics while locked").next() else {
                break;
            };
            let analysis = ColumnAnalysis::of_curve(name, kind, curve);
            done.lock().expect("no panics while locked").push((i, analysis));
        }
    };
    std::thread::scope(|s| {
        for _ in 1..threads.min(count) {
            s.spawn(fit_work);
        }
        fit_work();
    });
    let mut done = done.into_inner().expect("no panics while locked");
    done.sort_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, a)| a).collect()
}
