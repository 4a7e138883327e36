//! strapsim-ins: quaternion strapdown mechanization in NED (SPEC §6, chapter eq. 3.33–3.45).
//!
//! [`Ins::step`] consumes one IMU sample and returns the navigation state at its end. Two
//! schemes:
//!
//! - [`Scheme::Default`]: two-sample coning `φ = Δθ_k + (1/12) Δθ_{k−1} × Δθ_k`; velocity
//!   increment with rotation, sculling and the second-order rotation term
//!   `Δv + ½Δθ×Δv + (1/12)(Δθ_{k−1}×Δv_k + Δv_{k−1}×Δθ_k) + (1/6)Δθ×(Δθ×Δv)`, resolved in n
//!   with the start-of-step attitude and the `−½ζ×` correction for the nav frame's rotation ζ;
//!   separate body- and nav-frame attitude updates; Earth rate, transport rate, Coriolis and
//!   gravity at MID-interval (extrapolated position and velocity); trapezoidal position.
//! - [`Scheme::FirstOrder`]: the chapter's scheme: `q ⊗ exp(ω_nb_b Δt)` with
//!   `ω_nb_b = ω_ib_b − C_bn(ω_ie_n + ω_en_n)` at the start of the step,
//!   `v += [C_nb f_b + g_n − (2ω_ie_n + ω_en_n) × v_n] Δt`, trapezoidal position.
//!
//! Sample conventions ([`SampleConvention`]): `interval` (SPEC §1: a sample stamped t_k is the
//! average over (t_{k−1}, t_k]) and `instantaneous` (the value at t_k, held over
//! [t_k, t_k + Δt), as gnss-ins-sim and many loggers write it). Held samples are constant over
//! their interval, so coning and sculling corrections (which model variation within and across
//! intervals) are not applied to them.
//!
//! Frames are in the types ([`strapsim_nav::frame`]): the increments Δθ = ω_ib_b Δt and
//! Δv = f_b Δt of this and the previous sample and the coning/sculling terms built from them are
//! `Vec3<Body>`; the nav-frame rotation ζ = (ω_ie_n + ω_en_n) Δt, the Earth and transport rates,
//! gravity and the velocity change are `Vec3<Ned>`; the attitude is `Rotation<Body, Ned>`
//! (C_nb), so a body vector enters n only through it.
//!
//! The default scheme's step computes on plain arrays with the Earth terms from cached anchors
//! (sine and cosine of latitude rotated from an anchor latitude, the radii expanded around an
//! anchor position: no `sin_cos`, square root or division by a radius per step but at
//! re-anchoring), and with the attitude update in the reference's operations. [`reference`] keeps
//! the one-call-per-equation implementation; `tests/reference.rs` bounds the difference (1e-12
//! relative over the built-in scenarios; measured ≤ 1e-14).
//!
//! Not modelled: a vertical-channel damping loop (a free INS's height diverges: aiding is the
//! user's filter's job), gravity anomalies, and alignment (the initial state is given).

mod fast;
pub mod reference;

use nalgebra::{Quaternion, UnitQuaternion};
use serde::{Deserialize, Serialize};
use strapsim_nav::earth::{EarthFrame, PositionRates, gravity_from_sin};
use strapsim_nav::frame::Rotation;
use strapsim_nav::near::{InvRadii, LatTrig};
use strapsim_nav::{Body, Ned, State, Vec3, kahan_add};
use strapsim_protocol::{ImuSample, NavSample, NavState, SampleHeader};

/// The mechanization scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scheme {
    /// Coning, sculling, second-order velocity terms, mid-interval Earth terms.
    #[default]
    Default,
    /// The chapter's first-order scheme.
    FirstOrder,
}

/// What an IMU sample's time stamp means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SampleConvention {
    /// Average over `(t − Δt, t]` (SPEC §1).
    #[default]
    Interval,
    /// Value at `t`, held over `[t, t + Δt)`.
    Instantaneous,
}

/// INS options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InsConfig {
    pub scheme: Scheme,
    pub convention: SampleConvention,
    /// The sample period, ns: needed for `instantaneous` samples, whose interval ends at the
    /// NEXT sample.
    pub sample_period_ns: i64,
}

/// An IMU sample the INS cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InsError {
    #[error(
        "IMU sample {seq} at t = {time_s} s does not come after the navigation state at t = {state_time_s} s"
    )]
    TimeNotIncreasing { seq: u64, time_s: f64, state_time_s: f64 },
    #[error(
        "instantaneous IMU sample {seq} at t = {time_s} s does not start the next interval at t = {state_time_s} s \
         (samples must be spaced by the sample period)"
    )]
    NotContiguous { seq: u64, time_s: f64, state_time_s: f64 },
    #[error("IMU sample {seq} at t = {time_s} s holds a non-finite value")]
    NonFinite { seq: u64, time_s: f64 },
}

/// The strapdown INS: the navigation state and the previous increments.
#[derive(Debug, Clone)]
pub struct Ins {
    config: InsConfig,
    state: State,
    t_ns: i64,
    seq: u64,
    /// Δθ and Δv of the previous sample.
    prev_dtheta: [f64; 3],
    prev_dv: [f64; 3],
    have_prev: bool,
    /// Velocity change of the previous step, for the mid-interval extrapolation.
    prev_dv_n: [f64; 3],
    /// Position rates at the current state, carried from the previous step's end (the
    /// mechanization uses φ̇ and λ̇).
    rates_now: PositionRates,
    /// Kahan compensation of (lat, lon, alt): per-step increments are ~1e-7 of the values, so
    /// plain addition would lose ~1e-10 m per step to rounding.
    pos_comp: [f64; 3],
    /// sin and cos of latitude, and the radii terms, near the current position.
    lat_trig: LatTrig,
    inv_radii: InvRadii,
    /// The last step in ns and in s.
    dt_cache: (i64, f64),
}

impl Ins {
    /// Starts at `initial` at time `t0_ns` (the start of the first IMU interval).
    pub fn new(initial: &NavState, t0_ns: i64, config: InsConfig) -> Self {
        let state = State::from_wire(initial);
        let earth = EarthFrame::at(state.pos.lat_rad, state.pos.alt_m);
        let rates_now = earth.position_rates(state.vel_n);
        Ins {
            config,
            state,
            t_ns: t0_ns,
            seq: 0,
            prev_dtheta: [0.0; 3],
            prev_dv: [0.0; 3],
            have_prev: false,
            prev_dv_n: [0.0; 3],
            rates_now,
            pos_comp: [0.0; 3],
            lat_trig: LatTrig::at(state.pos.lat_rad),
            inv_radii: InvRadii::at(state.pos.lat_rad, state.pos.alt_m),
            dt_cache: (0, 0.0),
        }
    }

    /// The current navigation sample (sequence number of the last output; 0 = initial state).
    pub fn current(&self) -> NavSample {
        // `State::to_wire`, written out so that it inlines into the step.
        let s = &self.state;
        let state = NavState {
            lat_rad: s.pos.lat_rad,
            lon_rad: s.pos.lon_rad,
            alt_m: s.pos.alt_m,
            vel_ned_m_s: s.vel_n.to_array(),
            q_nb: s.att.to_wxyz(),
        };
        NavSample { header: SampleHeader::new(self.seq, self.t_ns), state }
    }

    pub fn state(&self) -> &State {
        &self.state
    }

    /// Simulation time of the current state, ns.
    pub fn time_ns(&self) -> i64 {
        self.t_ns
    }

    /// Closed-loop correction by an aiding filter (SPEC §9): removes the estimated errors
    /// (estimate − truth) from the state. `delta_r_n` is the position error in metres along
    /// N, E, D (converted with the radii at the current position), `delta_v_n` the velocity
    /// error, `psi_n` the attitude error of `Ĉ_nb = (I + [ψ×]) C_nb`, undone as
    /// `Ĉ_nb ← exp(−[ψ×]) Ĉ_nb` (re-normalised). The mechanization's history (the previous
    /// increments) is kept: the correction is a jump of the state, not of the motion.
    pub fn correct(&mut self, delta_r_n: Vec3<Ned>, delta_v_n: Vec3<Ned>, psi_n: Vec3<Ned>) {
        let p = &mut self.state.pos;
        let e = EarthFrame::at(p.lat_rad, p.alt_m);
        let c = &mut self.pos_comp;
        kahan_add(&mut p.lat_rad, &mut c[0], -delta_r_n.x() / (e.r_m + p.alt_m));
        kahan_add(&mut p.lon_rad, &mut c[1], -delta_r_n.y() / ((e.r_n + p.alt_m) * e.cos_lat));
        kahan_add(&mut p.alt_m, &mut c[2], delta_r_n.z());
        self.state.vel_n -= delta_v_n;
        self.state.att = self.state.att.then_rotate_target(psi_n);
        self.rates_now = EarthFrame::at(p.lat_rad, p.alt_m).position_rates(self.state.vel_n);
    }

    /// Consumes one IMU sample and returns the state at the end of its interval.
    pub fn step(&mut self, imu: &ImuSample) -> Result<NavSample, InsError> {
        let t = imu.header.sim_time_ns;
        // The times of an error message, computed only for one (two divisions a step otherwise).
        let times = |ins: &Self| (imu.header.time_s(), strapsim_protocol::ns_to_s(ins.t_ns));
        let seq = imu.header.seq;
        let [gx, gy, gz] = imu.gyro_rad_s;
        let [ax, ay, az] = imu.accel_m_s2;
        if !(gx + gy + gz + ax + ay + az).is_finite()
            && !imu.gyro_rad_s.iter().chain(&imu.accel_m_s2).all(|v| v.is_finite())
        {
            return Err(InsError::NonFinite { seq, time_s: times(self).0 });
        }
        let t_end = match self.config.convention {
            SampleConvention::Interval => {
                if t <= self.t_ns {
                    let (time_s, state_time_s) = times(self);
                    return Err(InsError::TimeNotIncreasing { seq, time_s, state_time_s });
                }
                t
            }
            SampleConvention::Instantaneous => {
                let period = self.config.sample_period_ns;
                if (t - self.t_ns).abs() * 2 >= period {
                    let (time_s, state_time_s) = times(self);
                    return Err(InsError::NotContiguous { seq, time_s, state_time_s });
                }
                t + period
            }
        };
        // The step in s, divided out only when it changes (a uniform record: once).
        let dt_ns = t_end - self.t_ns;
        if dt_ns != self.dt_cache.0 {
            self.dt_cache = (dt_ns, dt_ns as f64 / 1e9);
        }
        let dt = self.dt_cache.1;
        let dtheta = Vec3::<Body>::from_array(imu.gyro_rad_s) * dt;
        let dv = Vec3::<Body>::from_array(imu.accel_m_s2) * dt;
        match self.config.scheme {
            Scheme::Default => self.step_default(dtheta, dv, dt),
            Scheme::FirstOrder => self.step_first_order(dtheta, dv, dt),
        }
        self.t_ns = t_end;
        self.seq += 1;
        Ok(self.current())
    }

    /// The default scheme on plain arrays (see [`fast`]): the equations of
    /// [`reference::Ins`]'s default step, rounded differently by a few ulps per step. Inlined
    /// into [`Ins::step`]: called, the step measured about 10 % slower.
    #[inline(always)]
    fn step_default(&mut self, dtheta: Vec3<Body>, dv: Vec3<Body>, dt: f64) {
        let held = self.config.convention == SampleConvention::Instantaneous;
        let (dth, dvb) = (dtheta.to_array(), dv.to_array());
        let (p_th, p_dv) =
            if self.have_prev && !held { (self.prev_dtheta, self.prev_dv) } else { (dth, dvb) };
        let p = self.state.pos;
        let v = self.state.vel_n.to_array();
        let qw = self.state.att.quaternion().quaternion();
        let q: fast::Q = [qw.w, qw.i, qw.j, qw.k];
        let half_dt = 0.5 * dt;

        // Mid-interval position and velocity, extrapolated from the previous step.
        let v_mid = fast::add(v, fast::scale(0.5, self.prev_dv_n));
        let h_mid = p.alt_m - half_dt * v_mid[2];
        let lat_mid = p.lat_rad + half_dt * self.rates_now.lat_rad_s;
        let (s_mid, c_mid) = self.lat_trig.sin_cos(lat_mid);
        let (inv_rm_h, inv_rn_h) = self.inv_radii.get(lat_mid, h_mid);
        let mid = fast::Earth { sin_lat: s_mid, cos_lat: c_mid, inv_rm_h, inv_rn_h, inv_cos: 1.0 / c_mid };
        let w_ie = mid.omega_ie_n();
        let w_en = mid.omega_en_n(v_mid);
        let g = gravity_from_sin(s_mid, h_mid);
        let zeta = fast::scale(dt, fast::add(w_ie, w_en));

        // Velocity: specific-force increment in the start-of-step body frame, then in n.
        let dv_sf_b = fast::add(
            fast::add(
                fast::add(dvb, fast::scale(0.5, fast::cross(dth, dvb))),
                fast::scale(1.0 / 12.0, fast::add(fast::cross(p_th, dvb), fast::cross(p_dv, dth))),
            ),
            fast::scale(1.0 / 6.0, fast::cross(dth, fast::cross(dth, dvb))),
        );
        let dv_sf_n0 = fast::rotate(q, dv_sf_b);
        let dv_sf_n = fast::sub(dv_sf_n0, fast::scale(0.5, fast::cross(zeta, dv_sf_n0)));
        let coriolis = fast::cross(fast::add(fast::scale(2.0, w_ie), w_en), v_mid);
        let dv_n = fast::add(dv_sf_n, fast::scale(dt, fast::sub([0.0, 0.0, g], coriolis)));
        let v_new = fast::add(v, dv_n);

        // Attitude: body-frame update with coning, then the nav frame's rotation.
        let phi = fast::add(dth, fast::scale(1.0 / 12.0, fast::cross(p_th, dth)));
        let q_b = fast::exp_rotation(phi);
        let minus_zeta = fast::scale(-1.0, zeta);
        let q_n = fast::exp_tiny_rotation(minus_zeta).unwrap_or_else(|| fast::exp_rotation(minus_zeta));
        // Both products and renormalisations are the reference's operations (nalgebra's), so
        // the attitude keeps its bits: an ulp of attitude per step (one renormalisation instead
        // of two, say) grows to 1e-12 of the velocity within 600 s.
        let [bw, bx, by, bz] = q_b;
        let [nw, nx, ny, nz] = q_n;
        let q_body = UnitQuaternion::new_normalize(*qw * Quaternion::new(bw, bx, by, bz));
        let q_new = UnitQuaternion::new_normalize(Quaternion::new(nw, nx, ny, nz) * q_body.into_inner());

        // Trapezoidal position, the end rates at the end height and a predicted end latitude.
        // The prediction takes the mid-interval 1/(R_M + h). The reference takes it at the end
        // height, half a step of vertical travel away (centimetres in a 100 Hz climb): the
        // predicted latitude moves by ≲ 1e-15 rad, which moves the end rates by ~tan φ · 1e-15
        // relative. A second radius evaluation here cost 10 % of the step's time (it is on the
        // critical path: the end height needs the new velocity). Without it, a height-triggered
        // re-anchoring of the radii happens at the predicted latitude instead, so later Earth
        // terms can differ by an ulp (both anchors are within 4 ulps of the exact radii).
        let now = self.rates_now;
        let dh = -half_dt * (v[2] + v_new[2]);
        let h_new = p.alt_m + dh;
        let lat_pred = p.lat_rad + half_dt * (now.lat_rad_s + v_new[0] * inv_rm_h);
        let (_, c_end) = self.lat_trig.sin_cos(lat_pred);
        let (f_m, f_n) = self.inv_radii.get(lat_pred, h_new);
        let (lat_rate, lon_rate) = (v_new[0] * f_m, v_new[1] * f_n / c_end);
        let pos = &mut self.state.pos;
        let c = &mut self.pos_comp;
        kahan_add(&mut pos.lat_rad, &mut c[0], half_dt * (now.lat_rad_s + lat_rate));
        kahan_add(&mut pos.lon_rad, &mut c[1], half_dt * (now.lon_rad_s + lon_rate));
        kahan_add(&mut pos.alt_m, &mut c[2], dh);
        self.rates_now = PositionRates { lat_rad_s: lat_rate, lon_rad_s: lon_rate, alt_m_s: -v_new[2] };

        self.state.vel_n = Vec3::from_array(v_new);
        self.state.att = Rotation::from_unit_quaternion(q_new);
        self.prev_dtheta = dth;
        self.prev_dv = dvb;
        self.have_prev = true;
        self.prev_dv_n = dv_n;
    }

    fn step_first_order(&mut self, dtheta: Vec3<Body>, dv: Vec3<Body>, dt: f64) {
        let s = &self.state;
        let v = s.vel_n;
        let e = EarthFrame::at(s.pos.lat_rad, s.pos.alt_m);
        let w_ie = e.omega_ie_n();
        let w_en = e.omega_en_n(v);
        let g = e.gravity_n();
        let w_in_b: Vec3<Body> = s.att.inverse() * (w_ie + w_en);
        let att = s.att.then_rotate_source(dtheta - w_in_b * dt);
        let f_n: Vec3<Ned> = s.att * dv;
        let v_new = v + f_n + (g - (2.0 * w_ie + w_en).cross(&v)) * dt;
        self.advance_position(v, v_new, dt, &e);
        self.state.vel_n = v_new;
        self.state.att = att;
    }

    /// Trapezoidal position (SPEC §6 step 3): height first, then latitude and longitude with the
    /// position rates at both ends of the step. The end latitude the end rates need is predicted
    /// with the meridian radius of `near` (R_M varies by 1e-11 over a step's latitude change).
    fn advance_position(&mut self, v: Vec3<Ned>, v_new: Vec3<Ned>, dt: f64, near: &EarthFrame) {
        let p = &mut self.state.pos;
        let now = self.rates_now;
        let dh = -0.5 * dt * (v.z() + v_new.z());
        let h_new = p.alt_m + dh;
        let lat_pred = p.lat_rad + 0.5 * dt * (now.lat_rad_s + v_new.x() / (near.r_m + h_new));
        let end = EarthFrame::at(lat_pred, h_new).position_rates(v_new);
        let c = &mut self.pos_comp;
        kahan_add(&mut p.lat_rad, &mut c[0], 0.5 * dt * (now.lat_rad_s + end.lat_rad_s));
        kahan_add(&mut p.lon_rad, &mut c[1], 0.5 * dt * (now.lon_rad_s + end.lon_rad_s));
        kahan_add(&mut p.alt_m, &mut c[2], dh);
        self.rates_now = end;
    }
}

/// The live and offline `ins` stage: the initial state first, then one navigation sample per
/// IMU sample, carrying the IMU sample's origin stamp.
impl strapsim_protocol::Stage for Ins {
    type In = ImuSample;
    type Out = NavSample;

    fn start(&mut self, emit: &mut dyn FnMut(NavSample)) -> Result<(), strapsim_protocol::StageError> {
        emit(self.current());
        Ok(())
    }

    fn step(
        &mut self,
        input: &ImuSample,
        emit: &mut dyn FnMut(NavSample),
    ) -> Result<(), strapsim_protocol::StageError> {
        let mut out = Ins::step(self, input)?;
        out.header.origin_mono_ns = input.header.origin_mono_ns;
        emit(out);
        Ok(())
    }
}
