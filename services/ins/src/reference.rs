//! The default and first-order schemes written directly on the frame types of
//! [`strapsim_nav::frame`], one library call per equation: the reference the fast
//! [`crate::Ins`] is tested and benchmarked against (`tests/reference.rs`, `benches/ins_steps.rs`).
//! Its outputs and [`crate::Ins`]'s differ by rounding only; the bound is in the crate's test.

use strapsim_nav::earth::{EarthFrame, PositionRates};
use strapsim_nav::{Body, Ned, State, Vec3, kahan_add};
use strapsim_protocol::{ImuSample, NavSample, NavState, SampleHeader};

use crate::{InsConfig, InsError, SampleConvention, Scheme};

/// The strapdown INS: the navigation state and the previous increments.
#[derive(Debug, Clone)]
pub struct Ins {
    config: InsConfig,
    state: State,
    t_ns: i64,
    seq: u64,
    /// Δθ and Δv of the previous sample.
    prev_dtheta: Vec3<Body>,
    prev_dv: Vec3<Body>,
    have_prev: bool,
    /// Velocity change of the previous step, for the mid-interval extrapolation.
    prev_dv_n: Vec3<Ned>,
    /// Position rates at the current state, carried from the previous step's end (the
    /// mechanization uses φ̇ and λ̇).
    rates_now: PositionRates,
    /// Kahan compensation of (lat, lon, alt): per-step increments are ~1e-7 of the values, so
    /// plain addition would lose ~1e-10 m per step to rounding.
    pos_comp: [f64; 3],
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
            prev_dtheta: Vec3::zero(),
            prev_dv: Vec3::zero(),
            have_prev: false,
            prev_dv_n: Vec3::zero(),
            rates_now,
            pos_comp: [0.0; 3],
        }
    }

    /// The current navigation sample (sequence number of the last output; 0 = initial state).
    pub fn current(&self) -> NavSample {
        NavSample { header: SampleHeader::new(self.seq, self.t_ns), state: self.state.to_wire() }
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
        let time_s = imu.header.time_s();
        let state_time_s = strapsim_protocol::ns_to_s(self.t_ns);
        let seq = imu.header.seq;
        if !imu.gyro_rad_s.iter().chain(&imu.accel_m_s2).all(|v| v.is_finite()) {
            return Err(InsError::NonFinite { seq, time_s });
        }
        let t_end = match self.config.convention {
            SampleConvention::Interval => {
                if t <= self.t_ns {
                    return Err(InsError::TimeNotIncreasing { seq, time_s, state_time_s });
                }
                t
            }
            SampleConvention::Instantaneous => {
                let period = self.config.sample_period_ns;
                if (t - self.t_ns).abs() * 2 >= period {
                    return Err(InsError::NotContiguous { seq, time_s, state_time_s });
                }
                t + period
            }
        };
        let dt = (t_end - self.t_ns) as f64 / 1e9;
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

    fn step_default(&mut self, dtheta: Vec3<Body>, dv: Vec3<Body>, dt: f64) {
        let held = self.config.convention == SampleConvention::Instantaneous;
        let (p_theta, p_dv) =
            if self.have_prev && !held { (self.prev_dtheta, self.prev_dv) } else { (dtheta, dv) };
        let s = &self.state;
        let v = s.vel_n;

        // Mid-interval position and velocity, extrapolated from the previous step.
        let v_mid = v + 0.5 * self.prev_dv_n;
        let h_mid = s.pos.alt_m - 0.5 * dt * v_mid.z();
        let lat_mid = s.pos.lat_rad + 0.5 * dt * self.rates_now.lat_rad_s;
        let mid = EarthFrame::at(lat_mid, h_mid);
        let w_ie = mid.omega_ie_n();
        let w_en = mid.omega_en_n(v_mid);
        let g = mid.gravity_n();
        let zeta: Vec3<Ned> = (w_ie + w_en) * dt;

        // Velocity: specific-force increment in the start-of-step body frame, then in n.
        let dv_sf_b: Vec3<Body> = dv
            + 0.5 * dtheta.cross(&dv)
            + (p_theta.cross(&dv) + p_dv.cross(&dtheta)) / 12.0
            + dtheta.cross(&dtheta.cross(&dv)) / 6.0;
        let dv_sf_n0: Vec3<Ned> = s.att * dv_sf_b;
        let dv_sf_n = dv_sf_n0 - 0.5 * zeta.cross(&dv_sf_n0);
        let dv_n = dv_sf_n + (g - (2.0 * w_ie + w_en).cross(&v_mid)) * dt;
        let v_new = v + dv_n;

        // Attitude: body-frame update with coning, then the nav frame's rotation.
        let phi: Vec3<Body> = dtheta + p_theta.cross(&dtheta) / 12.0;
        let att = s.att.then_rotate_source(phi).then_rotate_target(zeta);

        self.advance_position(v, v_new, dt, &mid);
        self.state.vel_n = v_new;
        self.state.att = att;
        self.prev_dtheta = dtheta;
        self.prev_dv = dv;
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
