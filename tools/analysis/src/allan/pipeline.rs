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

/// How much a column's 1 s means move: known once the column is integrated, before its curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeanSteps {
    pub name: &'static str,
    pub kind: SensorKind,
    /// The largest change between the means of consecutive blocks of `round(rate)` samples
    /// (1 s), in the column's unit (rad/s, m/s²): a static record's slow drifts change a 1 s
    /// mean far less than a turn or an acceleration does. 0 for a record shorter than 2 blocks.
    pub one_second_mean_step: f64,
}

/// The largest change between the means of consecutive whole blocks of `block` samples, read
/// off the integrated residual `theta1` (`θ_1 … θ_N`, see [`integrate_columns`]): a block's mean
/// is `mean + (θ_end − θ_start) / block`, so the change between two is
/// `|(θ_{b+2} − θ_{b+1}) − (θ_{b+1} − θ_b)| / block` with θ at block ends: N / block reads. The
/// same value as from the samples to rounding: θ's differences
/// carry the rounding of θ itself (its compensated sums: about an ulp of |θ|).
pub(crate) fn largest_block_mean_step(theta1: &[f64], block: usize) -> f64 {
    let block = block.max(1);
    let at = |b: usize| if b == 0 { 0.0 } else { theta1[b * block - 1] };
    let blocks = theta1.len() / block;
    let mut step: f64 = 0.0;
    for b in 0..blocks.saturating_sub(1) {
        let (d0, d1) = (at(b + 1) - at(b), at(b + 2) - at(b + 1));
        step = step.max(((d1 - d0) / block as f64).abs());
    }
    step
}

/// Analyses `columns` on up to `threads` threads, integrating each column in its own buffer.
/// Results are in the order of `columns`.
pub fn analyze(columns: Vec<Column>, rate_hz: f64, taus: &TauSet, threads: usize) -> Vec<ColumnAnalysis> {
    analyze_with(columns, rate_hz, taus, threads, |_| {})
}

/// [`analyze`], handing `integrated` each column's [`MeanSteps`] (in the order of `columns`) as
/// soon as the columns are integrated, before the second-difference sums (most of the time of a
/// long record, hours with `TauSet::All`).
///
/// First the columns are integrated, one group per thread (several columns per pass, see
/// `integrate_columns`); then the sums of squared second differences are computed in tasks of
/// 256 tiles of one column, shared out to the threads as they come free, and
/// combined per column in tile order (so the result does not depend on the sharing); then the
/// curves, and the readings and fits of the columns shared out to the threads.
pub fn analyze_with(
    mut columns: Vec<Column>,
    rate_hz: f64,
    taus: &TauSet,
    threads: usize,
    integrated: impl FnOnce(&[MeanSteps]),
) -> Vec<ColumnAnalysis> {
    let count = columns.len();
    let threads = threads.max(1);
    let mut means = vec![0.0; count];
    let per = count.div_ceil(threads).max(1);
    let mut steps = vec![0.0; count];
    let block = (rate_hz.round() as usize).max(1);
    let integrate = |cols: &mut [Column], means: &mut [f64], steps: &mut [f64]| {
        let mut data: Vec<&mut [f64]> = cols.iter_mut().map(|c| c.data.as_mut_slice()).collect();
        means.copy_from_slice(&integrate_columns(&mut data));
        for (step, c) in steps.iter_mut().zip(cols.iter()) {
            *step = largest_block_mean_step(&c.data, block);
        }
    };
    std::thread::scope(|s| {
        let mut groups = columns.chunks_mut(per).zip(means.chunks_mut(per)).zip(steps.chunks_mut(per));
        let first = groups.next();
        for ((cols, ms), st) in groups {
            s.spawn(move || integrate(cols, ms, st));
        }
        if let Some(((cols, ms), st)) = first {
            integrate(cols, ms, st);
        }
    });
    let mean_steps: Vec<MeanSteps> = columns
        .iter()
        .zip(&steps)
        .map(|(c, &one_second_mean_step)| MeanSteps { name: c.name, kind: c.kind, one_second_mean_step })
        .collect();
    integrated(&mean_steps);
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
    let mut spent = Vec::with_capacity(count);
    let curves: Vec<_> = columns
        .into_iter()
        .zip(means)
        .zip(ms.iter().zip(&sums))
        .map(|((col, mean), (ms, sums))| {
            let samples = col.data.len();
            spent.push(col.data);
            (col.name, col.kind, curve_of_sums(samples, mean, rate_hz, ms, combined(samples, ms, sums)))
        })
        .collect();
    // The fits (a few thousand candidate solves per column, independent of the record's length)
    // run one column per task, shared out like the sums; each result goes to its column's slot.
    // The first thread here frees the integrated columns while the others fit: unmapping them
    // (415 MB for a day at 100 Hz) took ~40 ms on one thread while the others waited.
    let spent = Mutex::new(Some(spent));
    let queue = Mutex::new(curves.into_iter().enumerate());
    let done = Mutex::new(Vec::with_capacity(count));
    let fit_work = || {
        // Taken under the lock, freed after it (a guard in the same statement would hold the
        // lock until the columns are freed, and the other threads would wait for it).
        let columns = spent.lock().expect("no panics while locked").take();
        drop(columns);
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

#[cfg(test)]
mod tests {
    use super::largest_block_mean_step;
    use crate::allan::integrate_columns;

    /// The change between consecutive block means, from the samples less the first one (which
    /// changes no difference of means, and keeps the block sums small enough to be exact to
    /// about 1e-16 of the step: sums of samples near −9.8 m/s² would round at 1e-12 of it).
    fn from_samples(data: &[f64], block: usize) -> f64 {
        let x0 = data[0];
        let means: Vec<f64> =
            data.chunks_exact(block).map(|b| b.iter().map(|x| x - x0).sum::<f64>() / block as f64).collect();
        means.windows(2).map(|w| (w[1] - w[0]).abs()).fold(0.0, f64::max)
    }

    #[test]
    fn block_mean_steps_from_the_integrated_record_are_those_of_the_samples() {
        let mut state = 3u64;
        let mut noise = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        // An accelerometer at rest (offset −9.8 m/s², noise 5 mm/s²), a gyro that turns for a
        // while, and a constant record.
        let accel: Vec<f64> = (0..360_017).map(|_| -9.80665 + 0.005 * noise()).collect();
        let gyro: Vec<f64> = (0..360_017)
            .map(|k| 1e-4 * noise() + if (120_000..130_000).contains(&k) { 0.3 } else { 0.0 })
            .collect();
        let constant = vec![0.25; 1000];
        for data in [accel, gyro, constant] {
            for block in [1, 7, 100, 1000, 400_000] {
                let want = from_samples(&data, block);
                let mut theta1 = data.clone();
                integrate_columns(&mut [theta1.as_mut_slice()]);
                let got = largest_block_mean_step(&theta1, block);
                let tol = 1e-12 * want + 1e-15;
                assert!((got - want).abs() <= tol, "block {block}: {got:e} vs {want:e}");
            }
        }
    }
}
