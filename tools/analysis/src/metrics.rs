//! Navigation accuracy metrics (SPEC §8): per quantity of `estimate − truth` over a run, MSE,
//! RMSE, STD, max |error| and the final error; position also in metres north/east/down and
//! horizontal; Euler angle errors wrapped to ±180°, plus the total attitude error angle.
//!
//! Rows are matched by exact simulation time (ns); rows without a partner are counted.

use serde::Serialize;
use strapsim_nav::earth::{Radii, radii};
use strapsim_nav::{State, wrap_deg};
use strapsim_protocol::csv::StateRow;

/// Statistics of one error quantity.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ErrorStats {
    pub mse: f64,
    pub rmse: f64,
    /// Standard deviation about the mean error (population form, 1/n).
    pub std: f64,
    pub mean: f64,
    pub max_abs: f64,
    /// Time of the largest |error|, s.
    pub max_abs_time_s: f64,
    /// Error at the last matched row.
    pub final_error: f64,
}

/// Running statistics of one error quantity, row by row: what [`ErrorStats`] reports.
#[derive(Debug, Clone, Copy, Default)]
pub struct Accumulator {
    n: u64,
    sum: f64,
    sum_sq: f64,
    max_abs: f64,
    max_t: f64,
    last: f64,
}

impl Accumulator {
    /// Adds the error `e` at time `t` (s).
    pub fn push(&mut self, e: f64, t: f64) {
        self.n += 1;
        self.sum += e;
        self.sum_sq += e * e;
        if e.abs() > self.max_abs || self.n == 1 {
            self.max_abs = e.abs();
            self.max_t = t;
        }
        self.last = e;
    }

    /// The statistics of the errors added so far.
    pub fn finish(&self) -> ErrorStats {
        if self.n == 0 {
            return ErrorStats::default();
        }
        let n = self.n as f64;
        let mse = self.sum_sq / n;
        let mean = self.sum / n;
        ErrorStats {
            mse,
            rmse: mse.sqrt(),
            std: (mse - mean * mean).max(0.0).sqrt(),
            mean,
            max_abs: self.max_abs,
            max_abs_time_s: self.max_t,
            final_error: self.last,
        }
    }
}

/// The quantities compared, in report order, with their units in the names.
pub const QUANTITIES: [&str; 14] = [
    "lat_deg",
    "lon_deg",
    "alt_m",
    "north_m",
    "east_m",
    "down_m",
    "horizontal_m",
    "vel_n_m_s",
    "vel_e_m_s",
    "vel_d_m_s",
    "roll_deg",
    "pitch_deg",
    "yaw_deg",
    "attitude_deg",
];

/// The result of comparing an estimate with the truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    pub rows_matched: u64,
    pub rows_estimate: u64,
    pub rows_truth: u64,
    pub first_time_s: f64,
    pub last_time_s: f64,
    /// One entry per name of [`QUANTITIES`], same order.
    pub metrics: Vec<(String, ErrorStats)>,
}

impl Comparison {
    pub fn get(&self, quantity: &str) -> Option<&ErrorStats> {
        self.metrics.iter().find(|(q, _)| q == quantity).map(|(_, s)| s)
    }
}

/// The errors of one estimate row against its truth row, in [`QUANTITIES`] order.
pub fn row_errors(est: &StateRow, truth: &StateRow) -> [f64; 14] {
    let Radii { meridian_m: r_m, prime_vertical_m: r_n } = radii(truth.lat_deg.to_radians());
    let h = truth.alt_m;
    let north = (est.lat_deg - truth.lat_deg).to_radians() * (r_m + h);
    let east =
        wrap_deg(est.lon_deg - truth.lon_deg).to_radians() * (r_n + h) * truth.lat_deg.to_radians().cos();
    let down = -(est.alt_m - truth.alt_m);
    let att = State::from_row(est).att.angle_to(&State::from_row(truth).att).to_degrees();
    [
        est.lat_deg - truth.lat_deg,
        wrap_deg(est.lon_deg - truth.lon_deg),
        est.alt_m - truth.alt_m,
        north,
        east,
        down,
        north.hypot(east),
        est.vel_ned_m_s[0] - truth.vel_ned_m_s[0],
        est.vel_ned_m_s[1] - truth.vel_ned_m_s[1],
        est.vel_ned_m_s[2] - truth.vel_ned_m_s[2],
        wrap_deg(est.roll_deg - truth.roll_deg),
        wrap_deg(est.pitch_deg - truth.pitch_deg),
        wrap_deg(est.yaw_deg - truth.yaw_deg),
        att,
    ]
}

/// Compares `estimate` with `truth`, matching rows by time. Both must be in increasing time
/// order (as the protocol readers guarantee).
pub fn compare(estimate: &[StateRow], truth: &[StateRow]) -> Comparison {
    let mut acc = [Accumulator::default(); 14];
    let (mut i, mut j, mut matched) = (0, 0, 0u64);
    let (mut first, mut last) = (f64::NAN, f64::NAN);
    while i < estimate.len() && j < truth.len() {
        let (a, b) = (&estimate[i], &truth[j]);
        match a.sim_time_ns.cmp(&b.sim_time_ns) {
            core::cmp::Ordering::Less => i += 1,
            core::cmp::Ordering::Greater => j += 1,
            core::cmp::Ordering::Equal => {
                let t = a.time_s();
                for (acc, e) in acc.iter_mut().zip(row_errors(a, b)) {
                    acc.push(e, t);
                }
                if matched == 0 {
                    first = t;
                }
                last = t;
                matched += 1;
                i += 1;
                j += 1;
            }
        }
    }
    Comparison {
        rows_matched: matched,
        rows_estimate: estimate.len() as u64,
        rows_truth: truth.len() as u64,
        first_time_s: first,
        last_time_s: last,
        metrics: QUANTITIES.iter().zip(acc).map(|(q, a)| (q.to_string(), a.finish())).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t_ns: i64, lat: f64, yaw: f64) -> StateRow {
        StateRow {
            seq: 0,
            sim_time_ns: t_ns,
            lat_deg: lat,
            lon_deg: 10.0,
            alt_m: 100.0,
            yaw_deg: yaw,
            ..Default::default()
        }
    }

    #[test]
    fn statistics_of_known_errors() {
        let truth: Vec<_> = (0..4).map(|k| row(k, 45.0, 0.0)).collect();
        // Yaw errors 1, -1, 1, 3 degrees; one estimate row without a partner.
        let mut est: Vec<_> =
            [1.0, -1.0, 1.0, 3.0].iter().enumerate().map(|(k, &e)| row(k as i64, 45.0, e)).collect();
        est.push(row(10, 45.0, 0.0));
        let c = compare(&est, &truth);
        assert_eq!(c.rows_matched, 4);
        assert_eq!(c.rows_estimate, 5);
        let y = c.get("yaw_deg").unwrap();
        assert_eq!(y.mse, 3.0);
        assert_eq!(y.mean, 1.0);
        assert!((y.std - 2f64.sqrt()).abs() < 1e-15);
        assert_eq!(y.max_abs, 3.0);
        assert_eq!(y.final_error, 3.0);
        assert!((c.get("attitude_deg").unwrap().max_abs - 3.0).abs() < 1e-9);
    }

    #[test]
    fn yaw_errors_wrap_across_180_degrees() {
        let c = compare(&[row(0, 45.0, -179.5)], &[row(0, 45.0, 179.5)]);
        assert!((c.get("yaw_deg").unwrap().final_error - 1.0).abs() < 1e-12);
    }

    #[test]
    fn position_errors_in_metres_use_the_radii_of_curvature() {
        let d = 1e-5; // degrees of latitude
        let c = compare(&[row(0, 45.0 + d, 0.0)], &[row(0, 45.0, 0.0)]);
        let r_m = radii(45f64.to_radians()).meridian_m;
        let n = c.get("north_m").unwrap().final_error;
        assert!((n - d.to_radians() * (r_m + 100.0)).abs() < 1e-9, "{n}");
        assert!((c.get("horizontal_m").unwrap().final_error - n).abs() < 1e-12);
    }
}
