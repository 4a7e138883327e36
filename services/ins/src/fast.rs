//! Scalar kernels of the default scheme's step: plain `[f64; 3]` arithmetic the compiler keeps in
//! registers, reciprocals instead of repeated divisions, and the sine and cosine of latitude
//! rotated from a cached anchor instead of a `sin_cos` per evaluation.
//!
//! Each kernel rounds differently from the one-call-per-equation reference
//! ([`crate::reference`]) by a few ulps at most; the bound on the whole mechanization is tested
//! in `tests/reference.rs`.

use strapsim_nav::earth::{A, E2, GRAVITY_A, OMEGA_IE};

pub(crate) type V3 = [f64; 3];

#[inline(always)]
pub(crate) fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline(always)]
pub(crate) fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
pub(crate) fn scale(k: f64, a: V3) -> V3 {
    [k * a[0], k * a[1], k * a[2]]
}

#[inline(always)]
pub(crate) fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// A quaternion `[w, x, y, z]`.
pub(crate) type Q = [f64; 4];

/// Rotates `v` by the unit quaternion `q`: `v + 2w (u × v) + 2 u × (u × v)` with `u` its
/// vector part (the formula nalgebra's `transform_vector` uses).
#[inline(always)]
pub(crate) fn rotate(q: Q, v: V3) -> V3 {
    let u = [q[1], q[2], q[3]];
    let t = scale(2.0, cross(u, v));
    add(add(scale(q[0], t), cross(u, t)), v)
}

/// exp(φ/2) of the rotation vector φ: below |φ| = 1e-3 the series of
/// [`strapsim_nav::frame::quaternion_from_rotation_vector`] (with products by the reciprocals of
/// its constants, which changes terms below 1e-6 by an ulp), `sin_cos` above.
#[inline(always)]
pub(crate) fn exp_rotation(phi: V3) -> Q {
    let a2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2];
    let (c, s_over_a) = if a2 < 1e-6 {
        let a4 = a2 * a2;
        (
            1.0 - a2 * (1.0 / 8.0) + a4 * (1.0 / 384.0) - a4 * a2 * (1.0 / 46_080.0),
            0.5 - a2 * (1.0 / 48.0) + a4 * (1.0 / 3840.0) - a4 * a2 * (1.0 / 645_120.0),
        )
    } else {
        let a = a2.sqrt();
        let (s, c) = (0.5 * a).sin_cos();
        (c, s / a)
    };
    [c, phi[0] * s_over_a, phi[1] * s_over_a, phi[2] * s_over_a]
}

/// exp(φ/2) for |φ| < 1e-5 (the nav frame's rotation over a step): `[1 − a²/8, (1/2 − a²/48) φ]`,
/// whose omitted terms (a⁴/384 and a⁴/3840 relative) are below 1e-22, under an ulp of the kept ones.
#[inline(always)]
pub(crate) fn exp_tiny_rotation(phi: V3) -> Option<Q> {
    let a2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2];
    if a2 >= 1e-10 {
        return None;
    }
    let s_over_a = 0.5 - a2 * (1.0 / 48.0);
    Some([1.0 - a2 * (1.0 / 8.0), phi[0] * s_over_a, phi[1] * s_over_a, phi[2] * s_over_a])
}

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
pub(crate) struct LatTrig {
    lat: f64,
    sin: f64,
    cos: f64,
}

impl LatTrig {
    pub(crate) fn at(lat: f64) -> Self {
        let (sin, cos) = lat.sin_cos();
        LatTrig { lat, sin, cos }
    }

    #[inline(always)]
    pub(crate) fn sin_cos(&mut self, lat: f64) -> (f64, f64) {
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
pub(crate) struct InvRadii {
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
    pub(crate) fn at(lat: f64, h: f64) -> Self {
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
    pub(crate) fn get(&mut self, lat: f64, h: f64) -> (f64, f64) {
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

/// The Earth terms the step needs at one latitude and height.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Earth {
    pub sin_lat: f64,
    pub cos_lat: f64,
    /// 1/(R_M + h), 1/m.
    pub inv_rm_h: f64,
    /// 1/(R_N + h), 1/m.
    pub inv_rn_h: f64,
    /// 1/cos φ.
    pub inv_cos: f64,
}

impl Earth {
    /// Earth rate in n, ω_ie_n = [ω cos φ, 0, −ω sin φ].
    #[inline(always)]
    pub(crate) fn omega_ie_n(&self) -> V3 {
        [OMEGA_IE * self.cos_lat, 0.0, -OMEGA_IE * self.sin_lat]
    }

    /// Transport rate ω_en_n = [v_E/(R_N+h), −v_N/(R_M+h), −v_E tan φ/(R_N+h)].
    #[inline(always)]
    pub(crate) fn omega_en_n(&self, v: V3) -> V3 {
        let x = v[1] * self.inv_rn_h;
        [x, -v[0] * self.inv_rm_h, -x * (self.sin_lat * self.inv_cos)]
    }
}

/// Normal gravity g(φ, h) from sin φ (SPEC §2, the same operations as `strapsim_nav`'s).
#[inline(always)]
pub(crate) fn gravity(sin_lat: f64, h: f64) -> f64 {
    let [a1, a2, a3, a4, a5, a6] = GRAVITY_A;
    let s2 = sin_lat * sin_lat;
    a1 * (1.0 + a2 * s2 + a3 * s2 * s2) + (a4 + a5 * s2) * h + a6 * h * h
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
                let radii = strapsim_nav::earth::radii(lat);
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
