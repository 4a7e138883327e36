//! Scalar kernels of the default scheme's step: plain `[f64; 3]` arithmetic the compiler keeps in
//! registers, reciprocals instead of repeated divisions, and the sine and cosine of latitude
//! rotated from a cached anchor ([`strapsim_nav::near`]) instead of a `sin_cos` per evaluation.
//!
//! Each kernel rounds differently from the one-call-per-equation reference
//! ([`crate::reference`]) by a few ulps at most; the bound on the whole mechanization is tested
//! in `tests/reference.rs`.

use strapsim_nav::earth::OMEGA_IE;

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
