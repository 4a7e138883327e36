//! Linear least squares with the covariance of the estimate.

use nalgebra::{DMatrix, DVector};

/// The solution of `y ≈ X β`: β, its covariance, the residuals.
#[derive(Debug, Clone)]
pub struct Fit {
    pub beta: Vec<f64>,
    /// Covariance of β (row-major, p × p).
    pub cov: Vec<Vec<f64>>,
    pub residuals: Vec<f64>,
    /// n − p.
    pub dof: usize,
    /// (XᵀWX)⁻¹, for the covariance under another noise model (see [`Fit::sandwich`]).
    pub xtx_inv: Vec<Vec<f64>>,
}

impl Fit {
    pub fn sigma(&self, j: usize) -> f64 {
        self.cov[j][j].max(0.0).sqrt()
    }

    /// The covariance of the (unweighted) estimate when the observation errors have covariance
    /// `sigma` (n × n): `(XᵀX)⁻¹ Xᵀ Σ X (XᵀX)⁻¹`, for errors correlated from one observation
    /// to the next.
    pub fn sandwich(&self, x: &[Vec<f64>], sigma: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let (n, p) = (x.len(), self.beta.len());
        // H = (XᵀX)⁻¹ Xᵀ, p × n.
        let h: Vec<Vec<f64>> = (0..p)
            .map(|a| (0..n).map(|i| (0..p).map(|b| self.xtx_inv[a][b] * x[i][b]).sum()).collect())
            .collect();
        let hs: Vec<Vec<f64>> =
            (0..p).map(|a| (0..n).map(|j| (0..n).map(|i| h[a][i] * sigma[i][j]).sum()).collect()).collect();
        (0..p).map(|a| (0..p).map(|b| (0..n).map(|j| hs[a][j] * h[b][j]).sum()).collect()).collect()
    }
}

/// Least squares of `y` on the rows of `x`, each observation with weight `w` (1/σ²; `None`:
/// all 1). The columns are scaled to unit norm before the normal equations are solved
/// (Cholesky), so columns of very different magnitudes (rad/s beside m/s²) do not lose
/// precision. The covariance is `s²·(XᵀWX)⁻¹` with `s² = rᵀWr/(n − p)` (`scale_by_residuals`;
/// the residual variance, or the reduced χ² with weights), else `(XᵀWX)⁻¹`. `None` if the
/// columns are linearly dependent.
pub fn solve(x: &[Vec<f64>], y: &[f64], w: Option<&[f64]>, scale_by_residuals: bool) -> Option<Fit> {
    let n = y.len();
    let p = x.first()?.len();
    if n < p {
        return None;
    }
    let wt = |i: usize| w.map_or(1.0, |w| w[i]);
    let xm = DMatrix::from_fn(n, p, |i, j| x[i][j] * wt(i).sqrt());
    let ym = DVector::from_fn(n, |i, _| y[i] * wt(i).sqrt());
    let norms: Vec<f64> = (0..p).map(|j| xm.column(j).norm()).collect();
    if norms.iter().any(|&c| c == 0.0 || !c.is_finite()) {
        return None;
    }
    let z = DMatrix::from_fn(n, p, |i, j| xm[(i, j)] / norms[j]);
    let ztz = z.transpose() * &z;
    let chol = ztz.clone().cholesky()?;
    let inv = chol.inverse();
    // Reject near-dependence: the scaled normal matrix's condition.
    let eig = ztz.symmetric_eigenvalues();
    let (lo, hi) = eig.iter().fold((f64::INFINITY, 0.0f64), |(l, h), &e| (l.min(e), h.max(e)));
    if lo.is_nan() || lo <= 1e-12 * hi {
        return None;
    }
    let gamma = &inv * (z.transpose() * &ym);
    let beta: Vec<f64> = (0..p).map(|j| gamma[j] / norms[j]).collect();
    let residuals: Vec<f64> = (0..n).map(|i| y[i] - (0..p).map(|j| x[i][j] * beta[j]).sum::<f64>()).collect();
    let dof = n - p;
    let s2 = if scale_by_residuals {
        if dof == 0 {
            0.0
        } else {
            residuals.iter().enumerate().map(|(i, r)| wt(i) * r * r).sum::<f64>() / dof as f64
        }
    } else {
        1.0
    };
    let xtx_inv: Vec<Vec<f64>> =
        (0..p).map(|a| (0..p).map(|b| inv[(a, b)] / (norms[a] * norms[b])).collect()).collect();
    let cov = xtx_inv.iter().map(|r| r.iter().map(|v| s2 * v).collect()).collect();
    Some(Fit { beta, cov, residuals, dof, xtx_inv })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_and_its_textbook_uncertainty() {
        // y = 1 + 2x + r with r = ±0.1 alternating: s² = Σr²/(n−2).
        let xs = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
        let r = [0.1, -0.1, 0.1, -0.1, 0.1, -0.1];
        let rows: Vec<Vec<f64>> = xs.iter().map(|&x| vec![1.0, x]).collect();
        let y: Vec<f64> = xs.iter().zip(r).map(|(x, r)| 1.0 + 2.0 * x + r).collect();
        let f = solve(&rows, &y, None, true).unwrap();
        // Closed forms: Sxx = 17.5, x̄ = 2.5.
        let (n, sxx, xbar) = (6.0, 17.5, 2.5);
        let slope = xs.iter().zip(&y).map(|(x, y)| (x - xbar) * y).sum::<f64>() / sxx;
        let s2 = f.residuals.iter().map(|r| r * r).sum::<f64>() / (n - 2.0);
        assert!((f.beta[1] - slope).abs() < 1e-14);
        assert!((f.sigma(1) - (s2 / sxx).sqrt()).abs() < 1e-15);
        assert!((f.sigma(0) - (s2 * (1.0 / n + xbar * xbar / sxx)).sqrt()).abs() < 1e-15);
        assert_eq!(f.dof, 4);
        // With independent errors of variance s², the sandwich is the same covariance.
        let sigma: Vec<Vec<f64>> =
            (0..6).map(|i| (0..6).map(|j| if i == j { s2 } else { 0.0 }).collect()).collect();
        let c = f.sandwich(&rows, &sigma);
        for a in 0..2 {
            for b in 0..2 {
                assert!((c[a][b] - f.cov[a][b]).abs() < 1e-15, "{a}{b}");
            }
        }
        // Dependent columns are refused.
        let dep: Vec<Vec<f64>> = xs.iter().map(|&x| vec![x, 2.0 * x]).collect();
        assert!(solve(&dep, &y, None, true).is_none());
    }
}
