//! Sines, cosines and radii of curvature at latitudes and heights near the last ones asked for,
//! without a `sin_cos`, square root or division at every call: the INS step and the truth
//! generator's ODE evaluate them at positions metres apart, thousands of times between two
//! re-anchorings. Each value is within a few ulps of the exact one (tested below).

use crate::earth::{A, E2};

/// Largest |Δφ| for which [`rotate_angle`]'s series is exact to the last bit: its first omitted
/// terms, d⁷/5040 and d⁸/40320, are below 1e-24 in absolute terms, far under an ulp of the result.
const NEAR_RAD: f64 = 1.0 / 1024.0;

/// sin(a + d), cos(a + d) from sin a, cos a and a small d (|d| ≤ [`NEAR_RAD`]), as
/// `sin a + (cos a · sin d + sin a · (cos d − 1))` so that the large term is added last.
#[inline(always)]
fn rotate_angle(s: f64, c: f64, d: f64) -> (f64, f64) {
    let d2 = d * d;
    let sin_d = d * (1.0 - d2 * (1.0 / 6.0) * (1.0 - d2 * (1.0 / 20.0)));
    let cm1_d = -0.5 * d2 * (1.0 - d2 * (1.0 / 12.0) * (1.0 - d2 * (1.0 / 30.0)));
    (s + (c * sin_d + s * cm1_d), c + (c * cm1_d - s * sin_d))
}

/// sin and cos of latitudes near the last ones asked for: an anchor latitude with its exact
/// `sin_cos`, re-anchored when a latitude is more than [`NEAR_RAD`] away (about 6 km; a sin_cos
/// every few thousand steps at aircraft speeds).
#[derive(Debug, Clone, Copy)]
pub struct LatTrig {
    lat: f64,
    sin: f64,
    cos: f64,
}

impl LatTrig {
    pub fn at(lat: f64) -> Self {
        let (sin, cos) = lat.sin_cos();
        LatTrig { lat, sin, cos }
    }

    #[inline(always)]
    pub fn sin_cos(&mut self, lat: f64) -> (f64, f64) {
        let d = lat - self.lat;
        if d.abs() > NEAR_RAD || d.is_nan() {
            *self = LatTrig::at(lat);
            return (self.sin, self.cos);
        }
        rotate_angle(self.sin, self.cos, d)
    }
}

/// a(1 − e²), m.
const B_M: f64 = A * (1.0 - E2);

/// Largest latitude and relative height distance from the anchor of [`InvRadii`]: there the
/// omitted terms of its expansion (e² dφ³ and ε⁴, relative) stay below 1e-17.
const RADII_NEAR_RAD: f64 = 1e-5;
const RADII_NEAR_EPS: f64 = 1e-5;

/// 1/(R_M + h) and 1/(R_N + h) near an anchor (φ₀, h₀) where they are computed exactly
/// (`R_N = a/w`, `R_M = a(1−e²)/w³`, `w = √(1 − e² sin²φ)`), by the expansion
/// `1/(R + h) = 1/(R₀ + h₀) · (1 − ε + ε² − ε³)`, `ε = (ΔR + Δh)/(R₀ + h₀)`, with ΔR to second order
/// in Δφ: `d ln R_N/dφ = u = e² sin φ cos φ/w²`, `R_N″/R_N = u² + u′`,
/// `u′ = e² (cos²φ − sin²φ)/w² + 2u²`, and for R_M `m = 3u`, `R_M″/R_M = m² + 3u′`. The step's
/// latitudes and heights move by ~1e-8 rad and centimetres, so a square root and two divisions
/// happen at a re-anchoring (64 m away) instead of at every evaluation.
#[derive(Debug, Clone, Copy)]
pub struct InvRadii {
    lat0: f64,
    h0: f64,
    /// 1/(R_M + h) and 1/(R_N + h) at the anchor, 1/m.
    f_m0: f64,
    f_n0: f64,
    /// ε's coefficients of Δφ and Δφ², for R_M and R_N.
    m1: f64,
    m2: f64,
    n1: f64,
    n2: f64,
}

impl InvRadii {
    pub fn at(lat: f64, h: f64) -> Self {
        let (s, c) = lat.sin_cos();
        let w2 = 1.0 - E2 * s * s;
        let w = w2.sqrt();
        let w3 = w2 * w;
        let f_n0 = w / (A + h * w);
        let f_m0 = w3 / (B_M + h * w3);
        let u = E2 * s * c / w2;
        let u_rate = E2 * (c * c - s * s) / w2 + 2.0 * u * u;
        let (m, m_rate) = (3.0 * u, 3.0 * u_rate);
        let (rm, rn) = (1.0 - h * f_m0, 1.0 - h * f_n0);
        InvRadii {
            lat0: lat,
            h0: h,
            f_m0,
            f_n0,
            m1: rm * m,
            m2: rm * 0.5 * (m * m + m_rate),
            n1: rn * u,
            n2: rn * 0.5 * (u * u + u_rate),
        }
    }

    /// (1/(R_M + h), 1/(R_N + h)) at (`lat`, `h`); re-anchors there when it is too far.
    #[inline(always)]
    pub fn get(&mut self, lat: f64, h: f64) -> (f64, f64) {
        let (dl, dh) = (lat - self.lat0, h - self.h0);
        let eps_m = dl * (self.m1 + self.m2 * dl) + self.f_m0 * dh;
        let eps_n = dl * (self.n1 + self.n2 * dl) + self.f_n0 * dh;
        // Also true for NaN: a non-finite input re-anchors (and stays non-finite).
        if !(dl.abs() <= RADII_NEAR_RAD && eps_m.abs() <= RADII_NEAR_EPS && eps_n.abs() <= RADII_NEAR_EPS) {
            *self = InvRadii::at(lat, h);
            return (self.f_m0, self.f_n0);
        }
        (
            self.f_m0 * (1.0 - eps_m * (1.0 - eps_m * (1.0 - eps_m))),
            self.f_n0 * (1.0 - eps_n * (1.0 - eps_n * (1.0 - eps_n))),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotated_sines_are_within_two_ulps_of_sin_cos() {
        let mut worst: f64 = 0.0;
        for i in 0..2000 {
            let a = -1.55 + 3.1 * i as f64 / 2000.0;
            let mut t = LatTrig::at(a);
            for j in -50..=50 {
                let lat = a + NEAR_RAD * j as f64 / 50.0;
                let (s, c) = t.sin_cos(lat);
                let (s0, c0) = lat.sin_cos();
                worst = worst.max((s - s0).abs()).max((c - c0).abs());
            }
        }
        assert!(worst <= 2.0 * f64::EPSILON, "worst {worst:e}");
    }

    #[test]
    fn expanded_radii_are_within_four_ulps_of_the_exact_ones() {
        let mut worst: f64 = 0.0;
        for i in 0..400 {
            let (lat0, h0) = (-1.5 + 3.0 * i as f64 / 400.0, -400.0 + 25.0 * i as f64);
            for j in -19..=19 {
                let mut r = InvRadii::at(lat0, h0);
                let (lat, h) = (lat0 + RADII_NEAR_RAD * j as f64 / 20.0, h0 + 3.0 * j as f64);
                let (f_m, f_n) = r.get(lat, h);
                assert_eq!(r.lat0, lat0, "stays anchored");
                let e = InvRadii::at(lat, h);
                worst = worst.max((f_m / e.f_m0 - 1.0).abs()).max((f_n / e.f_n0 - 1.0).abs());
                // And against the SPEC's formulas.
                let radii = crate::earth::radii(lat);
                let want_m = 1.0 / (radii.meridian_m + h);
                assert!((f_m / want_m - 1.0).abs() <= 4.0 * f64::EPSILON, "{lat} {h}");
            }
        }
        assert!(worst <= 4.0 * f64::EPSILON, "worst relative {worst:e}");
    }

    #[test]
    fn radii_far_from_the_anchor_re_anchor() {
        let mut r = InvRadii::at(0.5, 100.0);
        let got = r.get(0.5, 200.0);
        assert_eq!(r.h0, 200.0);
        assert_eq!(got, (r.f_m0, r.f_n0));
    }

    #[test]
    fn a_latitude_far_from_the_anchor_re_anchors() {
        let mut t = LatTrig::at(0.1);
        let (s, c) = t.sin_cos(0.2);
        assert_eq!((s, c), 0.2f64.sin_cos());
        assert_eq!(t.lat, 0.2);
    }
}
