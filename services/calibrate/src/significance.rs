//! Which numbers of a calibration are significant against their 1σ, and the compensation
//! without the others (see the crate docs, "Significance").

use strapsim_imu::{Calibration, TriadCalibration};

/// The default k of [`crate::Procedure::min_significance`]: a number is compensated where
/// |value| ≥ 3σ.
pub const DEFAULT_MIN_SIGNIFICANCE: f64 = 3.0;

/// The significance below which `strapsim calibrate` warns, whatever k.
pub const WARN_SIGMA: f64 = 3.0;

/// One number of a calibration that is not significant.
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    /// As in the file: `gyro.bias_rad_s[0]`, `accel.misalignment_rad[1][2]`,
    /// `gyro.scale_factor_temp_poly_ppm[2][0]` (the coefficient of ΔT for axis z).
    pub name: String,
    /// The estimate and its 1σ, in the key's unit.
    pub value: f64,
    pub sigma: f64,
    /// Written as 0 in the compensation (|value| < k·σ).
    pub dropped: bool,
}

impl Term {
    /// |value|/σ.
    pub fn significance(&self) -> f64 {
        self.value.abs() / self.sigma
    }
}

/// Calls `f(name, factor to the key's unit, number)` for every number of `c`, in file order.
fn visit(c: &mut Calibration, f: &mut dyn FnMut(String, f64, &mut f64)) {
    fn triad(name: &str, unit: &str, t: &mut TriadCalibration, f: &mut dyn FnMut(String, f64, &mut f64)) {
        for i in 0..3 {
            f(format!("{name}.bias_{unit}[{i}]"), 1.0, &mut t.bias[i]);
        }
        for i in 0..3 {
            for k in 0..3 {
                f(format!("{name}.bias_temp_poly_{unit}[{i}][{k}]"), 1.0, &mut t.bias_temp_poly[i][k]);
            }
        }
        for i in 0..3 {
            f(format!("{name}.scale_factor_ppm[{i}]"), 1e6, &mut t.scale_factor[i]);
        }
        for i in 0..3 {
            for k in 0..3 {
                f(
                    format!("{name}.scale_factor_temp_poly_ppm[{i}][{k}]"),
                    1e6,
                    &mut t.scale_factor_temp_poly[i][k],
                );
            }
        }
        for i in 0..3 {
            for j in (0..3).filter(|&j| j != i) {
                f(format!("{name}.misalignment_rad[{i}][{j}]"), 1.0, &mut t.misalignment[i][j]);
            }
        }
    }
    triad("gyro", "rad_s", &mut c.gyro, f);
    for i in 0..3 {
        for j in 0..3 {
            f(format!("gyro.g_sensitivity_rad_s_per_m_s2[{i}][{j}]"), 1.0, &mut c.g_sensitivity[i][j]);
        }
    }
    triad("accel", "m_s2", &mut c.accel, f);
}

/// The compensation of `estimated` (1σ `sigma`) with every number below `k`σ set to 0, and the
/// numbers below max(k, [`WARN_SIGMA`])σ. A number with σ = 0 (a noise-free record) is kept;
/// a number that is exactly 0 (a polynomial coefficient above the fitted order) is not listed.
pub fn apply(estimated: &Calibration, sigma: &Calibration, k: f64) -> (Calibration, Vec<Term>) {
    let mut sigmas = Vec::new();
    visit(&mut { *sigma }, &mut |_, f, s| sigmas.push(*s * f));
    let mut out = *estimated;
    let mut terms = Vec::new();
    let mut n = 0;
    visit(&mut out, &mut |name, f, v| {
        let (value, sigma) = (*v * f, sigmas[n]);
        n += 1;
        if value == 0.0 || sigma == 0.0 {
            return;
        }
        let dropped = value.abs() < k * sigma;
        if dropped || value.abs() < WARN_SIGMA * sigma {
            terms.push(Term { name, value, sigma, dropped });
        }
        if dropped {
            *v = 0.0;
        }
    });
    (out, terms)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_below_k_sigma_are_dropped_and_named_as_in_the_file() {
        let mut e = Calibration::default();
        let mut s = Calibration::default();
        e.gyro.bias = [1e-6, 5e-6, -2.5e-6];
        s.gyro.bias = [1e-6; 3];
        e.accel.scale_factor = [2e-6, 0.0, 0.0];
        s.accel.scale_factor = [1e-6; 3];
        e.accel.misalignment[1][2] = 3e-4;
        s.accel.misalignment[1][2] = 1e-6;
        e.g_sensitivity[0][0] = 1e-7;
        let (c, t) = apply(&e, &s, 3.0);
        assert_eq!(c.gyro.bias, [0.0, 5e-6, 0.0]);
        assert_eq!(c.accel.scale_factor, [0.0; 3]);
        assert_eq!(c.accel.misalignment[1][2], 3e-4);
        assert_eq!(c.g_sensitivity[0][0], 1e-7, "σ = 0: kept");
        let names: Vec<_> = t.iter().map(|t| (t.name.as_str(), t.dropped)).collect();
        assert_eq!(
            names,
            [("gyro.bias_rad_s[0]", true), ("gyro.bias_rad_s[2]", true), ("accel.scale_factor_ppm[0]", true)]
        );
        assert!((t[2].value - 2.0).abs() < 1e-12 && (t[2].sigma - 1.0).abs() < 1e-12, "ppm: {:?}", t[2]);
        // k = 0 keeps everything and still lists what is below 3σ; k = 6 drops the 5σ bias too.
        let (c, t) = apply(&e, &s, 0.0);
        assert_eq!((c, t.len(), t.iter().any(|t| t.dropped)), (e, 3, false));
        let (c, _) = apply(&e, &s, 6.0);
        assert_eq!(c.gyro.bias, [0.0; 3]);
    }
}
