//! The estimates: per temperature, per triad, by least squares on the position means; then the
//! temperature polynomials by weighted least squares over the temperatures.

use strapsim_imu::{Calibration, ImuConfig, REFERENCE_TEMPERATURE_C, TriadCalibration, TriadConfig};

use crate::CalibrateError;
use crate::lsq;
use crate::procedure::{TemperatureRecord, TrueTerms};

/// A value and its 1σ uncertainty.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    pub value: f64,
    pub sigma: f64,
}

/// A triad's estimates at one temperature.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TriadEstimate {
    pub bias: [Estimate; 3],
    /// s (the total factor is 1 + s).
    pub scale_factor: [Estimate; 3],
    /// M, off-diagonal (the diagonal is left zero).
    pub misalignment: [[Estimate; 3]; 3],
}

/// The estimates at one temperature, and the model's values there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TemperatureEstimate {
    pub temperature_c: f64,
    pub gyro: TriadEstimate,
    /// G, rows = gyros, (rad/s)/(m/s²).
    pub g_sensitivity: [[Estimate; 3]; 3],
    pub accel: TriadEstimate,
    pub truth: TrueTerms,
    /// Residual degrees of freedom of each gyro and accelerometer fit.
    pub dof: (usize, usize),
}

/// The covariance of the position means of one sensor from its in-run noise terms: white
/// noise N (N²/T on the diagonal), the first-order Gauss–Markov bias σ_B, τ (stationary; block
/// means of length T whose starts are D apart: `σ²(τ/T)² e^{−(D−T)/τ}(1 − e^{−T/τ})²`, and
/// `2σ²(τ/T)²(T/τ − 1 + e^{−T/τ})` for D = 0), and the rate random walk K from 0 at the
/// record's start (`K²(a + T/2)` for an earlier block from a, `K²(a + T/3)` on the diagonal).
/// The positions are consecutive blocks of `hold_s` from t = 0.
pub fn position_noise_covariance(
    t: &TriadConfig,
    axis: usize,
    positions: usize,
    hold_s: f64,
) -> Vec<Vec<f64>> {
    let big_t = hold_s;
    let n2 = t.white_noise[axis] * t.white_noise[axis];
    let (sb, tau) = (t.bias_instability[axis], t.bias_instability_tau_s[axis]);
    let k2 = t.rate_random_walk[axis] * t.rate_random_walk[axis];
    let gm = |d: usize| {
        if sb == 0.0 {
            return 0.0;
        }
        let x = big_t / tau;
        let r2 = (tau / big_t) * (tau / big_t);
        if d == 0 {
            2.0 * sb * sb * r2 * (x + (-x).exp_m1())
        } else {
            sb * sb * r2 * (-(d as f64 - 1.0) * x).exp() * (-x).exp_m1().powi(2)
        }
    };
    (0..positions)
        .map(|p| {
            (0..positions)
                .map(|q| {
                    let a = p.min(q) as f64 * big_t;
                    let rw = if p == q { k2 * (a + big_t / 3.0) } else { k2 * (a + big_t / 2.0) };
                    let white = if p == q { n2 / big_t } else { 0.0 };
                    white + gm(p.abs_diff(q)) + rw
                })
                .collect()
        })
        .collect()
}

/// Per sensor i of a triad: `y_i = Σ_j A_ij x_j [+ Σ_j G_ij f_j] + b_i` over the positions
/// (the gyro form with `gyro`: x = ω, and the f columns for G). The 1σ is the larger of the
/// residuals' (`s²(XᵀX)⁻¹`) and the one the sensor's noise terms give the estimate
/// ([`position_noise_covariance`] through [`lsq::Fit::sandwich`]): the residuals alone
/// understate it when the errors of neighbouring positions are correlated (a Gauss–Markov bias
/// with τ near the hold, a random walk), the noise terms alone miss what they do not model.
fn fit_triad(
    rec: &TemperatureRecord,
    gyro: bool,
    noise: &TriadConfig,
    hold_s: f64,
) -> Result<(TriadEstimate, [[Estimate; 3]; 3], usize), CalibrateError> {
    let mut est = TriadEstimate::default();
    let mut g = [[Estimate::default(); 3]; 3];
    let mut dof = 0;
    for i in 0..3 {
        let mut rows = Vec::with_capacity(rec.positions.len());
        let mut y = Vec::with_capacity(rec.positions.len());
        for p in &rec.positions {
            let mut row = Vec::with_capacity(7);
            if gyro {
                row.extend(p.ideal_gyro_rad_s);
                row.extend(p.ideal_accel_m_s2);
                y.push(p.gyro_rad_s[i]);
            } else {
                row.extend(p.ideal_accel_m_s2);
                y.push(p.accel_m_s2[i]);
            }
            row.push(1.0);
            rows.push(row);
        }
        let fit = lsq::solve(&rows, &y, None, true).ok_or_else(|| {
            CalibrateError::Procedure(format!(
                "the {} positions do not determine the {} errors (dependent columns)",
                rec.positions.len(),
                if gyro { "gyro" } else { "accelerometer" }
            ))
        })?;
        let model = fit.sandwich(&rows, &position_noise_covariance(noise, i, rows.len(), hold_s));
        let sigma = |j: usize| fit.sigma(j).max(model[j][j].max(0.0).sqrt());
        let e = |j: usize| Estimate { value: fit.beta[j], sigma: sigma(j) };
        for j in 0..3 {
            if j == i {
                est.scale_factor[i] = Estimate { value: fit.beta[j] - 1.0, sigma: sigma(j) };
            } else {
                est.misalignment[i][j] = e(j);
            }
        }
        if gyro {
            for j in 0..3 {
                g[i][j] = e(3 + j);
            }
        }
        est.bias[i] = e(fit.beta.len() - 1);
        dof = fit.dof;
    }
    Ok((est, g, dof))
}

/// The estimates of one temperature's record of the IMU `cfg`, each position held `hold_s`.
pub fn estimate_at(
    rec: &TemperatureRecord,
    cfg: &ImuConfig,
    hold_s: f64,
) -> Result<TemperatureEstimate, CalibrateError> {
    let (gyro, g_sensitivity, gdof) = fit_triad(rec, true, &cfg.gyro.triad, hold_s)?;
    let (accel, _, adof) = fit_triad(rec, false, &cfg.accel.triad, hold_s)?;
    Ok(TemperatureEstimate {
        temperature_c: rec.temperature_c,
        gyro,
        g_sensitivity,
        accel,
        truth: rec.truth,
        dof: (gdof, adof),
    })
}

/// A polynomial `c0 + c1 ΔT + c2 ΔT² + c3 ΔT³` (ΔT = T − 25 °C) fitted to per-temperature
/// estimates: weighted by 1/σ² (unweighted where a σ is 0: a noise-free record), the
/// covariance `(XᵀWX)⁻¹` scaled by the reduced χ² where that exceeds 1 (scatter beyond the
/// stated σ widens the uncertainty; a fit through every point keeps the propagated one).
/// Where the powers of ΔT are too close to collinear for `order` (temperatures close together
/// far from 25 °C), the highest order that can be solved is fitted instead: its higher
/// coefficients are 0, never a made-up bias.
pub fn fit_poly(temps: &[f64], values: &[Estimate], order: usize) -> [Estimate; 4] {
    let rows: Vec<Vec<f64>> = temps
        .iter()
        .map(|t| {
            let d = t - REFERENCE_TEMPERATURE_C;
            (0..=order).map(|k| d.powi(k as i32)).collect()
        })
        .collect();
    let y: Vec<f64> = values.iter().map(|v| v.value).collect();
    let weighted = values.iter().all(|v| v.sigma > 0.0 && v.sigma.is_finite());
    let w: Vec<f64> = values.iter().map(|v| 1.0 / (v.sigma * v.sigma)).collect();
    let mut out = [Estimate::default(); 4];
    let fit =
        if weighted { lsq::solve(&rows, &y, Some(&w), false) } else { lsq::solve(&rows, &y, None, false) };
    let Some(fit) = fit else {
        return if order > 0 { fit_poly(temps, values, order - 1) } else { out };
    };
    let scale = if weighted && fit.dof > 0 {
        let chi2: f64 = fit.residuals.iter().zip(&w).map(|(r, w)| r * r * w).sum();
        (chi2 / fit.dof as f64).max(1.0)
    } else if weighted {
        1.0
    } else {
        0.0
    };
    for k in 0..=order {
        out[k] = Estimate { value: fit.beta[k], sigma: (fit.cov[k][k] * scale).max(0.0).sqrt() };
    }
    out
}

/// The weighted mean of estimates (the plain mean where a σ is 0), with its 1σ.
pub fn weighted_mean(values: &[Estimate]) -> Estimate {
    if values.iter().all(|v| v.sigma > 0.0 && v.sigma.is_finite()) {
        let w: f64 = values.iter().map(|v| 1.0 / (v.sigma * v.sigma)).sum();
        let m = values.iter().map(|v| v.value / (v.sigma * v.sigma)).sum::<f64>() / w;
        Estimate { value: m, sigma: (1.0 / w).sqrt() }
    } else {
        let m = values.iter().map(|v| v.value).sum::<f64>() / values.len() as f64;
        Estimate { value: m, sigma: 0.0 }
    }
}

/// The calibration from the per-temperature estimates, with the 1σ of each number in the same
/// layout: biases and scale factors as polynomials of `order` in ΔT, misalignment and
/// g-sensitivity as weighted means over the temperatures (the model has no temperature term
/// for them).
pub fn combine(per_t: &[TemperatureEstimate], order: usize) -> (Calibration, Calibration) {
    let temps: Vec<f64> = per_t.iter().map(|e| e.temperature_c).collect();
    let triad = |pick: &dyn Fn(&TemperatureEstimate) -> TriadEstimate| {
        let (mut v, mut s) = (TriadCalibration::default(), TriadCalibration::default());
        for i in 0..3 {
            let b: Vec<Estimate> = per_t.iter().map(|e| pick(e).bias[i]).collect();
            let c = fit_poly(&temps, &b, order);
            v.bias[i] = c[0].value;
            s.bias[i] = c[0].sigma;
            let sf: Vec<Estimate> = per_t.iter().map(|e| pick(e).scale_factor[i]).collect();
            let d = fit_poly(&temps, &sf, order);
            v.scale_factor[i] = d[0].value;
            s.scale_factor[i] = d[0].sigma;
            for k in 0..3 {
                v.bias_temp_poly[i][k] = c[k + 1].value;
                s.bias_temp_poly[i][k] = c[k + 1].sigma;
                v.scale_factor_temp_poly[i][k] = d[k + 1].value;
                s.scale_factor_temp_poly[i][k] = d[k + 1].sigma;
            }
            for j in (0..3).filter(|&j| j != i) {
                let m: Vec<Estimate> = per_t.iter().map(|e| pick(e).misalignment[i][j]).collect();
                let m = weighted_mean(&m);
                v.misalignment[i][j] = m.value;
                s.misalignment[i][j] = m.sigma;
            }
        }
        (v, s)
    };
    let (gv, gs) = triad(&|e| e.gyro);
    let (av, as_) = triad(&|e| e.accel);
    let mut g = ([[0.0; 3]; 3], [[0.0; 3]; 3]);
    for i in 0..3 {
        for j in 0..3 {
            let m: Vec<Estimate> = per_t.iter().map(|e| e.g_sensitivity[i][j]).collect();
            let m = weighted_mean(&m);
            g.0[i][j] = m.value;
            g.1[i][j] = m.sigma;
        }
    }
    (
        Calibration { gyro: gv, g_sensitivity: g.0, accel: av },
        Calibration { gyro: gs, g_sensitivity: g.1, accel: as_ },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomials_through_exact_points_are_recovered() {
        let temps = [-20.0, 0.0, 20.0, 40.0];
        let f = |t: f64| {
            let d = t - 25.0;
            1e-3 + 2e-5 * d - 3e-7 * d * d + 4e-9 * d * d * d
        };
        let v: Vec<Estimate> = temps.iter().map(|&t| Estimate { value: f(t), sigma: 0.0 }).collect();
        let c = fit_poly(&temps, &v, 3);
        for (k, want) in [1e-3, 2e-5, -3e-7, 4e-9].into_iter().enumerate() {
            assert!((c[k].value - want).abs() < 1e-12 * want.abs().max(1e-3), "c{k} = {}", c[k].value);
        }
        // A straight line through two points with σ: the propagated uncertainty of its value at
        // 25 °C, which lies between them, is below either point's.
        let v = [Estimate { value: 1.0, sigma: 0.1 }, Estimate { value: 2.0, sigma: 0.1 }];
        let c = fit_poly(&[20.0, 30.0], &v, 1);
        assert!((c[0].value - 1.5).abs() < 1e-12 && (c[0].sigma - 0.1 / 2f64.sqrt()).abs() < 1e-12, "{c:?}");
    }
}
