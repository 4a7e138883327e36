//! The whole analysis of a record: per column the curve, the line readings and the fit, columns
//! in parallel.

use std::sync::Mutex;

use super::input::Column;
use super::{
    AllanCurve, Identification, NoiseFit, SensorKind, TauSet, fit, identify, integrate_columns, oadev,
    oadev_integrated,
};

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
    /// Analyses one column of rate samples.
    pub fn of(name: &'static str, kind: SensorKind, data: &[f64], rate_hz: f64, taus: &TauSet) -> Self {
        Self::of_curve(name, kind, oadev(data, rate_hz, taus))
    }

    fn of_curve(name: &'static str, kind: SensorKind, curve: AllanCurve) -> Self {
        let ieee952 = identify(&curve);
        let fit = fit(&curve);
        ColumnAnalysis { name, kind, curve, ieee952, fit }
    }
}

/// Analyses `columns` on up to `threads` threads, integrating each column in its own buffer and
/// freeing it when done (a day of six columns is 415 MB). Results are in the order of `columns`.
///
/// First the columns are integrated, one group per thread (several columns per pass, see
/// `integrate_columns`), then curves, readings and fits are computed one column at a time.
pub fn analyze(mut columns: Vec<Column>, rate_hz: f64, taus: &TauSet, threads: usize) -> Vec<ColumnAnalysis> {
    let count = columns.len();
    let threads = threads.clamp(1, count.max(1));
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
    let queue = Mutex::new(columns.into_iter().zip(means).enumerate());
    let results: Mutex<Vec<Option<ColumnAnalysis>>> = Mutex::new(vec![None; count]);
    let work = || {
        loop {
            let Some((i, (col, mean))) = queue.lock().expect("no panics while locked").next() else {
                break;
            };
            let curve = oadev_integrated(&col.data, mean, rate_hz, taus);
            drop(col.data);
            let a = ColumnAnalysis::of_curve(col.name, col.kind, curve);
            results.lock().expect("no panics while locked")[i] = Some(a);
        }
    };
    std::thread::scope(|s| {
        for _ in 1..threads {
            s.spawn(work);
        }
        work();
    });
    results
        .into_inner()
        .expect("no panics while locked")
        .into_iter()
        .map(|a| a.expect("every column done"))
        .collect()
}
