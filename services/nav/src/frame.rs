//! Frame-typed vectors and rotations: a thin layer over nalgebra that makes the classic INS
//! mix-ups (C_nb for C_bn, a body vector added to a NED one) compile errors.
//!
//! - [`Vec3<F>`]: a vector resolved in frame `F` ([`Body`], [`Ned`], or any other marker
//!   type). Vectors add only to vectors of the same frame; a cross product stays in its frame.
//! - [`Rotation<From, To>`]: a unit quaternion that takes coordinates in `From` to `To`; the
//!   attitude `C_nb` is `Rotation<Body, Ned>` ([`Attitude`]).
//! - [`Dcm<From, To>`]: the same map as a direction cosine matrix, for code that multiplies by
//!   the matrix (a matrix product and a quaternion rotation round differently).
//!
//! Composition only type-checks in the right order: `Rotation<B, C> * Rotation<A, B> =
//! Rotation<A, C>`, and likewise for [`Dcm`]. Plain arrays stay at the edges (wire, CSV);
//! [`Vec3::as_vector`] and [`Vec3::from_vector`] are the doors to nalgebra.

use core::marker::PhantomData;
use core::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// The body frame: x forward, y right, z down (the IMU axes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Body;
/// The local North-East-Down navigation frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ned;

/// A 3-vector resolved in frame `F`.
///
/// Vectors of the same frame add, subtract and cross:
///
/// ```
/// use strapsim_nav::{Ned, Vec3};
/// let omega_ie_n = Vec3::<Ned>::new(5.2e-5, 0.0, -5.2e-5);
/// let omega_en_n = Vec3::<Ned>::new(1.0e-5, -2.0e-5, -1.0e-5);
/// let omega_in_n = omega_ie_n + omega_en_n;
/// assert_eq!(omega_in_n.y(), -2.0e-5);
/// ```
///
/// A body vector does not add to a NED one:
///
/// ```compile_fail,E0308
/// use strapsim_nav::{Body, Ned, Vec3};
/// let omega_ie_n = Vec3::<Ned>::new(5.2e-5, 0.0, -5.2e-5);
/// let omega_nb_b = Vec3::<Body>::new(1.0e-5, -2.0e-5, -1.0e-5);
/// let wrong = omega_ie_n + omega_nb_b;
/// ```
#[derive(Debug, PartialEq)]
pub struct Vec3<F> {
    v: Vector3<f64>,
    _frame: PhantomData<F>,
}

impl<F> Clone for Vec3<F> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<F> Copy for Vec3<F> {}

impl<F> Default for Vec3<F> {
    fn default() -> Self {
        Self::zero()
    }
}

impl<F> Vec3<F> {
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Self { v: Vector3::new(x, y, z), _frame: PhantomData }
    }
    pub const fn zero() -> Self {
        Self::new(0.0, 0.0, 0.0)
    }
    pub fn from_array(a: [f64; 3]) -> Self {
        Self::new(a[0], a[1], a[2])
    }
    /// The nalgebra vector `v`, taken as resolved in `F`.
    pub fn from_vector(v: Vector3<f64>) -> Self {
        Self { v, _frame: PhantomData }
    }
    pub fn to_array(self) -> [f64; 3] {
        [self.v.x, self.v.y, self.v.z]
    }
    /// The components as a nalgebra vector (the frame is dropped).
    pub fn as_vector(&self) -> &Vector3<f64> {
        &self.v
    }
    pub fn x(&self) -> f64 {
        self.v.x
    }
    pub fn y(&self) -> f64 {
        self.v.y
    }
    pub fn z(&self) -> f64 {
        self.v.z
    }
    pub fn cross(&self, o: &Self) -> Self {
        Self::from_vector(self.v.cross(&o.v))
    }
    pub fn dot(&self, o: &Self) -> f64 {
        self.v.dot(&o.v)
    }
    pub fn norm(&self) -> f64 {
        self.v.norm()
    }
}

impl<F> Add for Vec3<F> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::from_vector(self.v + o.v)
    }
}
impl<F> Sub for Vec3<F> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::from_vector(self.v - o.v)
    }
}
impl<F> Neg for Vec3<F> {
    type Output = Self;
    fn neg(self) -> Self {
        Self::from_vector(-self.v)
    }
}
impl<F> Mul<f64> for Vec3<F> {
    type Output = Self;
    fn mul(self, k: f64) -> Self {
        Self::from_vector(self.v * k)
    }
}
impl<F> Mul<Vec3<F>> for f64 {
    type Output = Vec3<F>;
    fn mul(self, v: Vec3<F>) -> Vec3<F> {
        Vec3::from_vector(self * v.v)
    }
}
/// Divides each component by `k` (a division, not a product with 1/k).
impl<F> Div<f64> for Vec3<F> {
    type Output = Self;
    fn div(self, k: f64) -> Self {
        Self::from_vector(self.v / k)
    }
}
impl<F> AddAssign for Vec3<F> {
    fn add_assign(&mut self, o: Self) {
        self.v += o.v;
    }
}
impl<F> SubAssign for Vec3<F> {
    fn sub_assign(&mut self, o: Self) {
        self.v -= o.v;
    }
}

/// A rotation that takes coordinates in frame `From` to frame `To`, stored as a unit quaternion.
///
/// It applies to vectors of its source frame:
///
/// ```
/// use strapsim_nav::{Attitude, Body, Euler, Ned, Vec3};
/// let c_nb = Attitude::from_euler(Euler::from_degrees(0.0, 0.0, 90.0));
/// let f_b = Vec3::<Body>::new(1.0, 0.0, 0.0);
/// let f_n: Vec3<Ned> = c_nb * f_b;
/// assert!((f_n.y() - 1.0).abs() < 1e-15);
/// ```
///
/// `C_nb` does not apply to a NED vector (that needs `C_bn = C_nb.inverse()`):
///
/// ```compile_fail,E0277
/// use strapsim_nav::{Attitude, Body, Euler, Ned, Vec3};
/// let c_nb = Attitude::from_euler(Euler::from_degrees(0.0, 0.0, 90.0));
/// let v_n = Vec3::<Ned>::new(1.0, 0.0, 0.0);
/// let v_b: Vec3<Body> = c_nb * v_n;
/// ```
///
/// Rotations compose when the frames chain, `C_nb · C_bs = C_ns` (here with a sensor frame
/// `s` misaligned from the body):
///
/// ```
/// use strapsim_nav::{Attitude, Body, Euler, Ned, Rotation};
/// struct Sensor;
/// let c_nb = Attitude::from_euler(Euler::from_degrees(10.0, 0.0, 90.0));
/// let c_bs = Rotation::<Sensor, Body>::from_wxyz([1.0, 1e-3, 0.0, 0.0]);
/// let c_ns: Rotation<Sensor, Ned> = c_nb * c_bs;
/// ```
///
/// and not in the wrong order:
///
/// ```compile_fail,E0277
/// use strapsim_nav::{Attitude, Body, Euler, Ned, Rotation};
/// struct Sensor;
/// let c_nb = Attitude::from_euler(Euler::from_degrees(10.0, 0.0, 90.0));
/// let c_bs = Rotation::<Sensor, Body>::from_wxyz([1.0, 1e-3, 0.0, 0.0]);
/// let c_ns = c_bs * c_nb;
/// ```
#[derive(Debug, PartialEq)]
pub struct Rotation<From, To> {
    q: UnitQuaternion<f64>,
    _frames: PhantomData<(From, To)>,
}

impl<A, B> Clone for Rotation<A, B> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<A, B> Copy for Rotation<A, B> {}

/// Unit quaternion of the rotation vector `phi` (axis × angle), i.e. exp(φ/2), with the series
/// of sin(x)/x near zero so that tiny rotations keep full precision.
pub fn quaternion_from_rotation_vector(phi: &Vector3<f64>) -> UnitQuaternion<f64> {
    let a2 = phi.norm_squared();
    let (c, s_over_a) = if a2 < 1e-6 {
        // cos(a/2) and sin(a/2)/a to O(a^8): truncation error below 1e-25 for a < 1e-3.
        let a4 = a2 * a2;
        (
            1.0 - a2 / 8.0 + a4 / 384.0 - a4 * a2 / 46_080.0,
            0.5 - a2 / 48.0 + a4 / 3840.0 - a4 * a2 / 645_120.0,
        )
    } else {
        let a = a2.sqrt();
        let (s, c) = (0.5 * a).sin_cos();
        (c, s / a)
    };
    UnitQuaternion::new_unchecked(Quaternion::new(c, phi.x * s_over_a, phi.y * s_over_a, phi.z * s_over_a))
}

impl<A, B> Rotation<A, B> {
    pub fn identity() -> Self {
        Self::from_unit_quaternion(UnitQuaternion::identity())
    }

    pub fn from_unit_quaternion(q: UnitQuaternion<f64>) -> Self {
        Self { q, _frames: PhantomData }
    }

    /// From `[w, x, y, z]`, normalized.
    pub fn from_wxyz(q: [f64; 4]) -> Self {
        Self::from_unit_quaternion(UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])))
    }

    /// `[w, x, y, z]`, with w ≥ 0 (the quaternion and its negative are the same rotation).
    pub fn to_wxyz(&self) -> [f64; 4] {
        let q = self.q.quaternion();
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        [s * q.w, s * q.i, s * q.j, s * q.k]
    }

    pub fn quaternion(&self) -> &UnitQuaternion<f64> {
        &self.q
    }

    /// The direction cosine matrix of this rotation.
    pub fn dcm(&self) -> Dcm<A, B> {
        Dcm::from_matrix(self.q.to_rotation_matrix().into_inner())
    }

    pub fn inverse(&self) -> Rotation<B, A> {
        Rotation::from_unit_quaternion(self.q.inverse())
    }

    /// Rotates `v` from `A` into `B`.
    pub fn apply(&self, v: Vec3<A>) -> Vec3<B> {
        Vec3::from_vector(self.q.transform_vector(&v.v))
    }

    /// Follows this rotation by a rotation of the SOURCE frame by rotation vector `phi` (resolved
    /// in the source frame): `q ⊗ exp(φ)`. For C_nb this is the body-frame attitude update.
    pub fn then_rotate_source(&self, phi: Vec3<A>) -> Self {
        Self::from_unit_quaternion(renormalized(self.q * quaternion_from_rotation_vector(&phi.v)))
    }

    /// Rotates the TARGET frame by rotation vector `zeta` (resolved in the target frame):
    /// `exp(−ζ) ⊗ q`. For C_nb this is the nav-frame update for the frame's rotation ζ.
    pub fn then_rotate_target(&self, zeta: Vec3<B>) -> Self {
        Self::from_unit_quaternion(renormalized(quaternion_from_rotation_vector(&-zeta.v) * self.q))
    }

    /// Rotation angle between two rotations, rad.
    pub fn angle_to(&self, other: &Self) -> f64 {
        self.q.angle_to(&other.q)
    }
}

fn renormalized(q: UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(q.into_inner())
}

impl<A, B, C> Mul<Rotation<A, B>> for Rotation<B, C> {
    type Output = Rotation<A, C>;
    fn mul(self, rhs: Rotation<A, B>) -> Rotation<A, C> {
        Rotation::from_unit_quaternion(self.q * rhs.q)
    }
}

impl<A, B> Mul<Vec3<A>> for Rotation<A, B> {
    type Output = Vec3<B>;
    fn mul(self, v: Vec3<A>) -> Vec3<B> {
        self.apply(v)
    }
}

/// A direction cosine matrix that takes coordinates in frame `From` to frame `To`:
/// `v_to = C · v_from`. Its transpose is the inverse map.
///
/// `C_bn = C_nbᵀ` takes NED vectors into the body frame:
///
/// ```
/// use strapsim_nav::{Attitude, Body, Dcm, Euler, Ned, Vec3};
/// let c_nb: Dcm<Body, Ned> = Attitude::from_euler(Euler::from_degrees(0.0, 0.0, 90.0)).dcm();
/// let c_bn: Dcm<Ned, Body> = c_nb.transpose();
/// let v_b = c_bn * Vec3::<Ned>::new(0.0, 1.0, 0.0);
/// assert!((v_b.x() - 1.0).abs() < 1e-15);
/// ```
///
/// `C_nb` is no `C_bn`: where a `Dcm<Ned, Body>` is needed, a `Dcm<Body, Ned>` is rejected:
///
/// ```compile_fail,E0308
/// use strapsim_nav::{Attitude, Body, Dcm, Euler, Ned, Vec3};
/// let c_nb: Dcm<Body, Ned> = Attitude::from_euler(Euler::from_degrees(0.0, 0.0, 90.0)).dcm();
/// let c_bn: Dcm<Ned, Body> = c_nb;
/// ```
///
/// and so is its product with a NED vector:
///
/// ```compile_fail,E0277
/// use strapsim_nav::{Attitude, Body, Dcm, Euler, Ned, Vec3};
/// let c_nb: Dcm<Body, Ned> = Attitude::from_euler(Euler::from_degrees(0.0, 0.0, 90.0)).dcm();
/// let v_b = c_nb * Vec3::<Ned>::new(0.0, 1.0, 0.0);
/// ```
#[derive(Debug, PartialEq)]
pub struct Dcm<From, To> {
    m: Matrix3<f64>,
    _frames: PhantomData<(From, To)>,
}

impl<A, B> Clone for Dcm<A, B> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<A, B> Copy for Dcm<A, B> {}

impl<A, B> Dcm<A, B> {
    pub fn identity() -> Self {
        Self::from_matrix(Matrix3::identity())
    }

    /// The matrix `m`, taken as the map from `A` to `B` (it should be orthonormal).
    pub fn from_matrix(m: Matrix3<f64>) -> Self {
        Self { m, _frames: PhantomData }
    }

    pub fn matrix(&self) -> &Matrix3<f64> {
        &self.m
    }

    /// The inverse map, `Cᵀ`.
    pub fn transpose(&self) -> Dcm<B, A> {
        Dcm::from_matrix(self.m.transpose())
    }
}

impl<A, B> Mul<Vec3<A>> for Dcm<A, B> {
    type Output = Vec3<B>;
    fn mul(self, v: Vec3<A>) -> Vec3<B> {
        Vec3::from_vector(self.m * v.v)
    }
}

impl<A, B, C> Mul<Dcm<A, B>> for Dcm<B, C> {
    type Output = Dcm<A, C>;
    fn mul(self, rhs: Dcm<A, B>) -> Dcm<A, C> {
        Dcm::from_matrix(self.m * rhs.m)
    }
}

/// ZYX Euler angles, rad: `C_nb = Rz(yaw)·Ry(pitch)·Rx(roll)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Euler {
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
}

impl Euler {
    pub fn new(roll: f64, pitch: f64, yaw: f64) -> Self {
        Self { roll, pitch, yaw }
    }

    pub fn from_degrees(roll: f64, pitch: f64, yaw: f64) -> Self {
        Self::new(roll.to_radians(), pitch.to_radians(), yaw.to_radians())
    }

    /// Body rates ω_nb_b from Euler angle rates (SPEC §3):
    /// p = φ̇ − ψ̇ sin θ, q = θ̇ cos φ + ψ̇ sin φ cos θ, r = −θ̇ sin φ + ψ̇ cos φ cos θ.
    pub fn body_rates(&self, rates: &Euler) -> Vec3<Body> {
        let (sr, cr) = self.roll.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        Vec3::new(
            rates.roll - rates.yaw * sp,
            rates.pitch * cr + rates.yaw * sr * cp,
            -rates.pitch * sr + rates.yaw * cr * cp,
        )
    }
}

/// The vehicle attitude C_nb (body → NED).
pub type Attitude = Rotation<Body, Ned>;

impl Rotation<Body, Ned> {
    pub fn from_euler(e: Euler) -> Self {
        // Rz(yaw)·Ry(pitch)·Rx(roll) as a quaternion product.
        let (sr, cr) = (0.5 * e.roll).sin_cos();
        let (sp, cp) = (0.5 * e.pitch).sin_cos();
        let (sy, cy) = (0.5 * e.yaw).sin_cos();
        let q = Quaternion::new(
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        );
        Self::from_unit_quaternion(UnitQuaternion::new_unchecked(q))
    }

    /// ZYX Euler angles: roll, yaw in (−π, π], pitch in [−π/2, π/2].
    pub fn euler(&self) -> Euler {
        let (roll, pitch) = self.roll_pitch();
        let q = self.q.quaternion();
        let (w, x, y, z) = (q.w, q.i, q.j, q.k);
        let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        Euler { roll, pitch, yaw }
    }

    /// Roll and pitch of [`euler`](Self::euler) (the same values) without the yaw.
    pub fn roll_pitch(&self) -> (f64, f64) {
        let q = self.q.quaternion();
        let (w, x, y, z) = (q.w, q.i, q.j, q.k);
        let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
        let sp = 2.0 * (w * y - z * x);
        // atan2 keeps full precision near ±90° where asin does not.
        let pitch = sp.atan2((1.0 - sp * sp).max(0.0).sqrt());
        (roll, pitch)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rx(a: f64) -> Matrix3<f64> {
        Matrix3::new(1.0, 0.0, 0.0, 0.0, a.cos(), -a.sin(), 0.0, a.sin(), a.cos())
    }
    fn ry(a: f64) -> Matrix3<f64> {
        Matrix3::new(a.cos(), 0.0, a.sin(), 0.0, 1.0, 0.0, -a.sin(), 0.0, a.cos())
    }
    fn rz(a: f64) -> Matrix3<f64> {
        Matrix3::new(a.cos(), -a.sin(), 0.0, a.sin(), a.cos(), 0.0, 0.0, 0.0, 1.0)
    }

    #[test]
    fn euler_to_quaternion_matches_the_zyx_matrix_product() {
        for &(r, p, y) in &[(0.1, 0.2, 0.3), (-2.0, 1.2, -3.0), (3.1, -1.5, 0.0), (0.0, 0.0, 3.0)] {
            let c = *Attitude::from_euler(Euler::new(r, p, y)).dcm().matrix();
            let want = rz(y) * ry(p) * rx(r);
            assert!((c - want).abs().max() < 1e-15, "{r} {p} {y}");
        }
    }

    #[test]
    fn euler_round_trips_away_from_gimbal_lock() {
        let mut n = 0;
        for i in -17..=17 {
            for j in -8..=8 {
                for k in -17..=17 {
                    let e = Euler::new(i as f64 * 0.18, j as f64 * 0.19, k as f64 * 0.18);
                    let back = Attitude::from_euler(e).euler();
                    assert!((back.roll - e.roll).abs() < 1e-14, "{e:?} -> {back:?}");
                    assert!((back.pitch - e.pitch).abs() < 1e-14, "{e:?} -> {back:?}");
                    assert!((back.yaw - e.yaw).abs() < 1e-14, "{e:?} -> {back:?}");
                    n += 1;
                }
            }
        }
        assert_eq!(n, 35 * 17 * 35);
    }

    #[test]
    fn attitude_rotates_body_vectors_into_ned() {
        // Yaw 90° (facing east): body forward is NED east.
        let c = Attitude::from_euler(Euler::from_degrees(0.0, 0.0, 90.0));
        let v = c * Vec3::<Body>::new(1.0, 0.0, 0.0);
        assert!((v - Vec3::new(0.0, 1.0, 0.0)).norm() < 1e-15);
        // Pitch up 90°: body forward points up (NED −z).
        let c = Attitude::from_euler(Euler::from_degrees(0.0, 90.0, 0.0));
        let v = c * Vec3::<Body>::new(1.0, 0.0, 0.0);
        assert!((v - Vec3::new(0.0, 0.0, -1.0)).norm() < 1e-15);
        let back: Vec3<Body> = c.inverse() * v;
        assert!((back - Vec3::new(1.0, 0.0, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn small_rotation_vectors_keep_full_precision() {
        for a in [0.0, 1e-12, 1e-8, 1e-5, 9.99e-4, 1.01e-3, 0.1, 2.0] {
            let phi = Vector3::new(a * 0.6, -a * 0.8, 0.0);
            let q = quaternion_from_rotation_vector(&phi);
            let want =
                if a == 0.0 { UnitQuaternion::identity() } else { UnitQuaternion::from_scaled_axis(phi) };
            assert!((q.quaternion() - want.quaternion()).norm() < 2e-16, "{a}");
            assert!((q.quaternion().norm() - 1.0).abs() < 2e-16);
        }
    }

    #[test]
    fn body_rates_of_a_pure_yaw_rate_at_bank_are_the_coordinated_turn_rates() {
        let e = Euler::from_degrees(25.0, 0.0, 10.0);
        let w = e.body_rates(&Euler::new(0.0, 0.0, 0.1));
        let r = 25f64.to_radians();
        assert!((w.x()).abs() < 1e-18);
        assert!((w.y() - 0.1 * r.sin()).abs() < 1e-17);
        assert!((w.z() - 0.1 * r.cos()).abs() < 1e-17);
    }

    #[test]
    fn source_and_target_updates_compose_as_quaternion_products() {
        let c = Attitude::from_euler(Euler::new(0.3, -0.2, 1.0));
        let phi = Vector3::new(0.01, 0.02, -0.03);
        let a = c.then_rotate_source(Vec3::<Body>::from_vector(phi)).dcm();
        let want = c.dcm().matrix() * UnitQuaternion::from_scaled_axis(phi).to_rotation_matrix().into_inner();
        assert!((a.matrix() - want).abs().max() < 1e-15);
        let b = c.then_rotate_target(Vec3::<Ned>::from_vector(phi)).dcm();
        let want =
            UnitQuaternion::from_scaled_axis(-phi).to_rotation_matrix().into_inner() * c.dcm().matrix();
        assert!((b.matrix() - want).abs().max() < 1e-15);
    }

    #[test]
    fn the_dcm_maps_like_its_rotation_and_its_transpose_is_the_inverse() {
        let c_nb = Attitude::from_euler(Euler::new(0.3, -0.2, 1.0));
        let v_b = Vec3::<Body>::new(1.0, -2.0, 0.5);
        let dcm_nb = c_nb.dcm();
        assert!((dcm_nb * v_b - c_nb * v_b).norm() < 1e-15);
        let back: Vec3<Body> = dcm_nb.transpose() * (dcm_nb * v_b);
        assert!((back - v_b).norm() < 1e-15);
        let c_nn = dcm_nb * c_nb.inverse().dcm();
        assert!((c_nn.matrix() - Dcm::<Ned, Ned>::identity().matrix()).abs().max() < 1e-15);
        let c_bn = c_nb.inverse();
        assert!(((c_bn * c_nb).dcm().matrix() - (c_bn.dcm() * dcm_nb).matrix()).abs().max() < 1e-15);
    }
}
