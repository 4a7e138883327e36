//! A recorded trajectory in: smooth interpolants through sampled states, and the ideal IMU of
//! the interpolated motion by the generator's inverse mechanization
//! ([`inverse_mechanization`]).
//!
//! - Position: a cubic Hermite spline per coordinate on geodetic latitude, longitude and height,
//!   with the knots' position rates as derivatives (from the recorded NED velocity:
//!   `φ̇ = v_N/(R_M+h)`, `λ̇ = v_E/((R_N+h) cos φ)`, `ḣ = −v_D`; without a velocity, the
//!   three-point derivative of the positions). The NED velocity of the fit is its derivative
//!   mapped back, so position and velocity are consistent, and the fit passes through every
//!   recorded position and velocity.
//! - Attitude: on the rotation group, per interval `q(t) = q_i ⊗ exp(θ(t))` with θ a cubic
//!   Hermite curve in the tangent space from 0 to `log(q_i⁻¹ q_{i+1})`; the body rate at every
//!   knot is the mean of the adjacent intervals' mean rates and is continuous across knots
//!   (`θ̇ = J_r(θ)⁻¹ ω` at the interval's end). The fit passes through every recorded attitude.
//! - IMU: the average of `ω_ib_b` and `f_b` over each IMU interval by 5-point Gauss–Legendre
//!   quadrature on every piece between knots; `ω_nb_b` and `v̇_n` by central differences of the
//!   interpolants inside one piece.
//!
//! What it cannot do: it interpolates, it does not smooth. Noise in the recorded states is
//! differentiated into the IMU (a 1 cm position noise at 10 Hz is ~1 m/s² of specific force):
//! smooth noisy records first. Between knots the motion is the interpolant's, not the vehicle's:
//! manoeuvres shorter than the record's interval are lost.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use strapsim_nav::earth::EarthFrame;
use strapsim_nav::frame::{Attitude, Dcm, Rotation, quaternion_from_rotation_vector};
use strapsim_nav::{Body, Ned, State, Vec3};
use strapsim_protocol::{ImuSample, NavState, SampleHeader, TruthSample};

use crate::generator::{IDEAL_TEMPERATURE_C, inverse_mechanization};

/// One recorded state.
#[derive(Debug, Clone, Copy)]
pub struct Knot {
    pub t_ns: i64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub alt_m: f64,
    /// NED velocity, if recorded.
    pub vel_n: Option<[f64; 3]>,
    pub att: Attitude,
}

/// Why a record cannot be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error("a trajectory needs at least two states, found {0}")]
    TooFew(usize),
    #[error("state {index}: time does not increase ({t_s} s after {prev_s} s)")]
    Time { index: usize, t_s: f64, prev_s: f64 },
}

/// Smooth interpolants through recorded states.
#[derive(Debug, Clone)]
pub struct Fit {
    t: Vec<f64>,
    /// lat, lon, h at the knots and their time derivatives.
    p: Vec<[f64; 3]>,
    pd: Vec<[f64; 3]>,
    q: Vec<UnitQuaternion<f64>>,
    /// Per interval: log(q_i⁻¹ q_{i+1}), and the tangent derivatives at both ends (per s).
    r: Vec<Vector3<f64>>,
    th0: Vec<Vector3<f64>>,
    th1: Vec<Vector3<f64>>,
    t0_ns: i64,
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The inverse of SO(3)'s right Jacobian at θ.
fn jr_inv(th: &Vector3<f64>) -> Matrix3<f64> {
    let a = th.norm();
    let k = skew(th);
    let c = if a < 1e-4 {
        1.0 / 12.0 + a * a / 720.0
    } else {
        1.0 / (a * a) - (1.0 + a.cos()) / (2.0 * a * a.sin())
    };
    Matrix3::identity() + 0.5 * k + c * k * k
}

impl Fit {
    pub fn new(knots: &[Knot]) -> Result<Fit, FitError> {
        let n = knots.len();
        if n < 2 {
            return Err(FitError::TooFew(n));
        }
        let t0_ns = knots[0].t_ns;
        let t: Vec<f64> = knots.iter().map(|k| (k.t_ns - t0_ns) as f64 / 1e9).collect();
        for i in 1..n {
            if t[i] <= t[i - 1] {
                return Err(FitError::Time { index: i, t_s: t[i], prev_s: t[i - 1] });
            }
        }
        // Longitude unwrapped across ±180°.
        let mut p: Vec<[f64; 3]> = Vec::with_capacity(n);
        for k in knots {
            let mut lon = k.lon_rad;
            if let Some(prev) = p.last() {
                while lon - prev[1] > core::f64::consts::PI {
                    lon -= 2.0 * core::f64::consts::PI;
                }
                while lon - prev[1] < -core::f64::consts::PI {
                    lon += 2.0 * core::f64::consts::PI;
                }
            }
            p.push([k.lat_rad, lon, k.alt_m]);
        }
        let derivative = |i: usize, c: usize| -> f64 {
            let y = |j: usize| p[j][c];
            if i == 0 {
                (y(1) - y(0)) / (t[1] - t[0])
            } else if i == n - 1 {
                (y(n - 1) - y(n - 2)) / (t[n - 1] - t[n - 2])
            } else {
                // The derivative of the parabola through three points.
                let (h0, h1) = (t[i] - t[i - 1], t[i + 1] - t[i]);
                let (d0, d1) = ((y(i) - y(i - 1)) / h0, (y(i + 1) - y(i)) / h1);
                (h1 * d0 + h0 * d1) / (h0 + h1)
            }
        };
        let pd: Vec<[f64; 3]> = (0..n)
            .map(|i| match knots[i].vel_n {
                Some(v) => {
                    let e = EarthFrame::at(p[i][0], p[i][2]);
                    [v[0] / (e.r_m + p[i][2]), v[1] / ((e.r_n + p[i][2]) * e.cos_lat), -v[2]]
                }
                None => [derivative(i, 0), derivative(i, 1), derivative(i, 2)],
            })
            .collect();
        let q: Vec<UnitQuaternion<f64>> = knots.iter().map(|k| *k.att.quaternion()).collect();
        let r: Vec<Vector3<f64>> = (0..n - 1).map(|i| (q[i].inverse() * q[i + 1]).scaled_axis()).collect();
        let rate = |i: usize| r[i] / (t[i + 1] - t[i]);
        let w: Vec<Vector3<f64>> = (0..n)
            .map(|i| {
                if i == 0 {
                    rate(0)
                } else if i == n - 1 {
                    rate(n - 2)
                } else {
                    0.5 * (rate(i - 1) + rate(i))
                }
            })
            .collect();
        let th0 = (0..n - 1).map(|i| w[i]).collect();
        let th1 = (0..n - 1).map(|i| jr_inv(&r[i]) * w[i + 1]).collect();
        Ok(Fit { t, p, pd, q, r, th0, th1, t0_ns })
    }

    /// The time of the first knot, ns.
    pub fn start_ns(&self) -> i64 {
        self.t0_ns
    }

    /// The time of the last knot, ns.
    pub fn end_ns(&self) -> i64 {
        self.t0_ns + (self.t[self.t.len() - 1] * 1e9).round() as i64
    }

    /// The interval holding `u` (s since the first knot).
    fn piece(&self, u: f64) -> usize {
        match self.t.binary_search_by(|x| x.total_cmp(&u)) {
            Ok(i) => i.min(self.t.len() - 2),
            Err(i) => i.saturating_sub(1).min(self.t.len() - 2),
        }
    }

    /// Position (lat, lon, h) of piece `i` at `u`.
    fn position(&self, i: usize, u: f64) -> [f64; 3] {
        let h = self.t[i + 1] - self.t[i];
        let s = (u - self.t[i]) / h;
        let (s2, s3) = (s * s, s * s * s);
        let (h00, h10, h01, h11) =
            (2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + s, -2.0 * s3 + 3.0 * s2, s3 - s2);
        core::array::from_fn(|c| {
            h00 * self.p[i][c]
                + h10 * h * self.pd[i][c]
                + h01 * self.p[i + 1][c]
                + h11 * h * self.pd[i + 1][c]
        })
    }

    /// Position rates of piece `i` at `u`.
    fn position_rate(&self, i: usize, u: f64) -> [f64; 3] {
        let h = self.t[i + 1] - self.t[i];
        let s = (u - self.t[i]) / h;
        let s2 = s * s;
        let (d00, d10, d01, d11) =
            (6.0 * s2 - 6.0 * s, 3.0 * s2 - 4.0 * s + 1.0, -6.0 * s2 + 6.0 * s, 3.0 * s2 - 2.0 * s);
        core::array::from_fn(|c| {
            (d00 * self.p[i][c] + d01 * self.p[i + 1][c]) / h + d10 * self.pd[i][c] + d11 * self.pd[i + 1][c]
        })
    }

    /// NED velocity of piece `i` at `u`.
    fn velocity(&self, i: usize, u: f64) -> Vec3<Ned> {
        let p = self.position(i, u);
        let pd = self.position_rate(i, u);
        let e = EarthFrame::at(p[0], p[2]);
        Vec3::new(pd[0] * (e.r_m + p[2]), pd[1] * (e.r_n + p[2]) * e.cos_lat, -pd[2])
    }

    /// Attitude of piece `i` at `u`.
    fn attitude(&self, i: usize, u: f64) -> UnitQuaternion<f64> {
        let h = self.t[i + 1] - self.t[i];
        let s = (u - self.t[i]) / h;
        let (s2, s3) = (s * s, s * s * s);
        let (h10, h01, h11) = (s3 - 2.0 * s2 + s, -2.0 * s3 + 3.0 * s2, s3 - s2);
        let th = h10 * h * self.th0[i] + h01 * self.r[i] + h11 * h * self.th1[i];
        self.q[i] * quaternion_from_rotation_vector(&th)
    }

    /// The state at `u` s after the first knot.
    pub fn state(&self, u: f64) -> State {
        let i = self.piece(u);
        let p = self.position(i, u);
        let att: Attitude = Rotation::from_unit_quaternion(self.attitude(i, u));
        State {
            pos: strapsim_nav::Geodetic { lat_rad: p[0], lon_rad: p[1], alt_m: p[2] },
            vel_n: self.velocity(i, u),
            att,
        }
    }

    /// `ω_ib_b` and `f_b` at `u`, inside piece `i`.
    fn imu_at(&self, i: usize, u: f64) -> (Vec3<Body>, Vec3<Body>) {
        let h = self.t[i + 1] - self.t[i];
        let d = 1e-4 * h;
        let q = self.attitude(i, u);
        let w_nb_b: Vec3<Body> = Vec3::from_vector(
            (self.attitude(i, u - d).inverse() * self.attitude(i, u + d)).scaled_axis() / (2.0 * d),
        );
        let vdot_n = (self.velocity(i, u + d) - self.velocity(i, u - d)) / (2.0 * d);
        let p = self.position(i, u);
        let earth = EarthFrame::at(p[0], p[2]);
        let att: Attitude = Rotation::from_unit_quaternion(q);
        let c_bn: Dcm<Ned, Body> = att.dcm().transpose();
        inverse_mechanization(&earth, c_bn, self.velocity(i, u), w_nb_b, vdot_n)
    }

    /// The averages of `ω_ib_b` and `f_b` over `(ua, ub]` (s after the first knot).
    pub fn imu_average(&self, ua: f64, ub: f64) -> ([f64; 3], [f64; 3]) {
        // 5-point Gauss–Legendre nodes and weights on [-1, 1] (exact for degree 9).
        const X: [f64; 5] = [
            -0.906_179_845_938_664,
            -0.538_469_310_105_683_1,
            0.0,
            0.538_469_310_105_683_1,
            0.906_179_845_938_664,
        ];
        const W: [f64; 5] = [
            0.236_926_885_056_189_1,
            0.478_628_670_499_366_5,
            0.568_888_888_888_888_9,
            0.478_628_670_499_366_5,
            0.236_926_885_056_189_1,
        ];
        let (mut w_sum, mut f_sum) = (Vec3::<Body>::zero(), Vec3::<Body>::zero());
        let mut a = ua;
        while a < ub {
            let i = self.piece(a + 1e-12 * (ub - ua).max(1e-9));
            let b = ub.min(self.t[i + 1]).max(a);
            let b = if b <= a { ub } else { b };
            let (mid, half) = (0.5 * (a + b), 0.5 * (b - a));
            for (x, wt) in X.iter().zip(W) {
                let (w, f) = self.imu_at(i, mid + half * x);
                w_sum += w * (wt * half);
                f_sum += f * (wt * half);
            }
            a = b;
        }
        let dt = ub - ua;
        ((w_sum / dt).to_array(), (f_sum / dt).to_array())
    }
}

/// Truth and ideal IMU of a fitted trajectory at a given IMU rate: the same outputs as the
/// segment generator's ([`crate::TruthGenerator::step`]); times from the first knot's.
#[derive(Debug, Clone)]
pub struct FittedGenerator {
    fit: Fit,
    rate_hz: f64,
    k: u64,
    n: u64,
}

impl FittedGenerator {
    pub fn new(fit: Fit, rate_hz: f64) -> FittedGenerator {
        let span_s = (fit.end_ns() - fit.start_ns()) as f64 / 1e9;
        let n = (span_s * rate_hz + 1e-6).floor() as u64;
        FittedGenerator { fit, rate_hz, k: 0, n }
    }

    /// Offset of sample index `k` from the first knot, ns.
    fn offset_ns(&self, k: u64) -> i64 {
        (k as f64 * 1e9 / self.rate_hz).round() as i64
    }

    /// Time of sample index `k` (0 = the first knot), ns.
    pub fn time_ns(&self, k: u64) -> i64 {
        self.fit.start_ns() + self.offset_ns(k)
    }

    /// Number of IMU samples it yields.
    pub fn samples(&self) -> u64 {
        self.n
    }

    fn truth(&self, k: u64) -> TruthSample {
        let off = self.offset_ns(k);
        let state: NavState = self.fit.state(off as f64 / 1e9).to_wire();
        TruthSample { header: SampleHeader::new(k, self.fit.start_ns() + off), state }
    }

    /// The state at the first knot (sequence number 0).
    pub fn initial(&self) -> TruthSample {
        self.truth(0)
    }

    /// The ideal IMU sample of the next interval and the state at its end.
    pub fn step(&mut self) -> Option<(ImuSample, TruthSample)> {
        if self.k >= self.n {
            return None;
        }
        let (a, b) = (self.offset_ns(self.k), self.offset_ns(self.k + 1));
        let (gyro, accel) = self.fit.imu_average(a as f64 / 1e9, b as f64 / 1e9);
        self.k += 1;
        let imu = ImuSample {
            header: SampleHeader::new(self.k - 1, self.fit.start_ns() + b),
            gyro_rad_s: gyro,
            accel_m_s2: accel,
            temperature_c: IDEAL_TEMPERATURE_C,
        };
        Some((imu, self.truth(self.k)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use strapsim_nav::frame::Euler;

    /// A vehicle standing still and turning at a constant yaw rate, recorded at 10 Hz.
    fn turning_in_place(rate_rad_s: f64, lat_rad: f64) -> Vec<Knot> {
        (0..=50)
            .map(|i| {
                let t_s = 0.1 * i as f64;
                Knot {
                    t_ns: 100_000_000 * i,
                    lat_rad,
                    lon_rad: 0.2,
                    alt_m: 300.0,
                    vel_n: Some([0.0; 3]),
                    att: Attitude::from_euler(Euler::new(0.0, 0.0, rate_rad_s * t_s)),
                }
            })
            .collect()
    }

    #[test]
    fn a_constant_rate_turn_in_place_gives_the_exact_rate_and_gravity() {
        let (r, lat) = (0.2, 0.8);
        let fit = Fit::new(&turning_in_place(r, lat)).unwrap();
        let mut g = FittedGenerator::new(fit.clone(), 100.0);
        assert_eq!(g.samples(), 500);
        let earth = EarthFrame::at(lat, 300.0);
        let gravity = earth.gravity_n().z();
        let omega_ie = earth.omega_ie_n();
        let mut k = 0;
        while let Some((imu, truth)) = g.step() {
            // Body z is down: the yaw rate plus the Earth rate's down component.
            assert!(
                (imu.gyro_rad_s[2] - (r + omega_ie.z())).abs() < 1e-9,
                "sample {k}: {:?}",
                imu.gyro_rad_s
            );
            assert!((imu.accel_m_s2[2] + gravity).abs() < 1e-7, "sample {k}: {:?}", imu.accel_m_s2);
            assert!(imu.accel_m_s2[0].abs() < 1e-7 && imu.accel_m_s2[1].abs() < 1e-7, "{:?}", imu.accel_m_s2);
            assert!(truth.state.vel_ned_m_s.iter().all(|v| v.abs() < 1e-9));
            k += 1;
        }
        // The fit passes through every knot.
        for (i, knot) in turning_in_place(r, lat).iter().enumerate() {
            let s = fit.state(0.1 * i as f64);
            let yaw = s.att.euler().yaw;
            let want = knot.att.euler().yaw;
            assert!((yaw - want).abs() < 1e-12, "knot {i}: yaw {yaw} vs {want}");
            assert_eq!(s.pos.lat_rad, lat);
        }
    }

    #[test]
    fn too_few_or_unordered_states_are_errors() {
        let knots = turning_in_place(0.1, 0.5);
        assert_eq!(Fit::new(&knots[..1]).unwrap_err(), FitError::TooFew(1));
        let mut bad = knots.clone();
        bad[3].t_ns = bad[2].t_ns;
        assert!(matches!(Fit::new(&bad), Err(FitError::Time { index: 3, .. })));
    }
}
