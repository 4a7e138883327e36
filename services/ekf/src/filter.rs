//! The error-state filter itself ([`Ekf`]): prediction on every IMU sample through the
//! strapsim-ins mechanization, covariance propagation, position/velocity updates, closed-loop
//! feedback. See the crate docs for the equations.

// Matrix code indexes rows and columns by their state numbers: index loops read as the
// equations do.
#![allow(clippy::needless_range_loop)]

use std::collections::VecDeque;

use strapsim_gnss::receiver::offset;
use strapsim_imu::rng::{Xoshiro256pp, mix64};
use strapsim_ins::{Ins, InsConfig, InsError, SampleConvention, Scheme};
use strapsim_nav::earth::EarthFrame;
use strapsim_nav::{Attitude, Body, Ned, State, Vec3};
use strapsim_protocol::{
    EkfStateSample, GnssSample, ImuSample, NavSample, NavState, SampleHeader, fix, ns_to_s,
};

use crate::config::{EkfConfig, SensorModel};

pub use strapsim_nav::earth::OMEGA_IE;

/// Largest state dimension: 15 INS and sensor states, 3 receiver-error states.
pub const N: usize = 18;
/// Index of the first state of each block.
pub const POS: usize = 0;
pub const VEL: usize = 3;
pub const ATT: usize = 6;
pub const BG: usize = 9;
pub const BA: usize = 12;
pub const GNSS: usize = 15;

/// A square matrix of the largest dimension; only the top-left `n × n` is used.
pub type Mat = [[f64; N]; N];

/// Domain separator of the filter's random streams (the initial errors), "EKFINIT1".
const DOMAIN: u64 = 0x454b_4649_4e49_5431;

/// Smallest measurement σ the filter uses (a receiver that reports 0): m and m/s.
const SIGMA_FLOOR: f64 = 1e-4;

/// Why the filter cannot go on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EkfError {
    #[error(transparent)]
    Ins(#[from] InsError),
    #[error(
        "a fix valid at t = {valid_s} s arrived at t = {now_s} s: older than the {history_s} s of state history \
         the filter keeps (ekf.max_latency_s)"
    )]
    TooLate { valid_s: f64, now_s: f64, history_s: f64 },
    #[error("the innovation covariance of the fix at t = {time_s} s is not positive definite")]
    Innovation { time_s: f64 },
    #[error("the fix at t = {time_s} s holds a non-finite value")]
    NonFinite { time_s: f64 },
}

/// The INS state at one IMU time, kept for fixes that arrive with a latency.
#[derive(Debug, Clone, Copy)]
struct Snapshot {
    t_ns: i64,
    state: State,
    /// Body rate w.r.t. NED over the interval that ended here, rad/s.
    omega_nb_b: Vec3<Body>,
}

/// A closed-loop correction, kept to correct the history lazily: the snapshots before it are
/// read through it ([`Ekf::state_at`]).
#[derive(Debug, Clone, Copy)]
struct Correction {
    t_ns: i64,
    dr: Vec3<Ned>,
    dv: Vec3<Ned>,
    psi: Vec3<Ned>,
}

/// What the IMU samples since the last covariance propagation add up to.
#[derive(Debug, Clone, Copy, Default)]
struct Accumulated {
    t_s: f64,
    /// ∫ C_nb dt.
    c_nb: [[f64; 3]; 3],
    /// ∫ f_n dt.
    f_n: [f64; 3],
}

/// The loosely coupled error-state EKF (SPEC §9) on a strapdown INS.
#[derive(Debug, Clone)]
pub struct Ekf {
    ins: Ins,
    cfg: EkfConfig,
    model: SensorModel,
    /// Active state dimension: 15, or 18 with receiver-error states.
    n: usize,
    p: Box<Mat>,
    /// Gyro and accelerometer bias estimates (subtracted from every IMU sample), rad/s, m/s².
    b_g: [f64; 3],
    b_a: [f64; 3],
    /// Estimate of the receiver's Gauss–Markov position error (N, E, D, m) and its model.
    m: [f64; 3],
    gnss_sigma: [f64; 3],
    gnss_tau_s: f64,
    lever_arm: Vec3<Body>,
    acc: Accumulated,
    history: VecDeque<Snapshot>,
    /// The corrections made since the oldest snapshot.
    corrections: VecDeque<Correction>,
    omega_nb_b: Vec3<Body>,
    /// ω_ie + ω_en at the last covariance propagation.
    w_in_n: Vec3<Ned>,
    /// Scratch matrices.
    phi: Box<Mat>,
    tmp: Box<Mat>,
    q: Box<Mat>,
    pq: Box<Mat>,
    p_new: Box<Mat>,
}

/// The receiver as the filter models it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReceiverModel {
    /// Antenna position from the IMU, body axes, m.
    pub lever_arm_m: [f64; 3],
    /// σ (N, E, D) and τ of the receiver's Gauss–Markov error; zeros: none.
    pub markov_sigma_ned_m: [f64; 3],
    pub markov_tau_s: f64,
}

impl ReceiverModel {
    pub fn from_gnss(g: &strapsim_gnss::GnssConfig) -> Self {
        ReceiverModel {
            lever_arm_m: g.lever_arm_m,
            markov_sigma_ned_m: [g.markov_sigma_h_m, g.markov_sigma_h_m, g.markov_sigma_v_m],
            markov_tau_s: g.markov_tau_s,
        }
    }
}

fn skew(v: [f64; 3]) -> [[f64; 3]; 3] {
    [[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]]
}

fn block(m: &mut Mat, r: usize, c: usize, b: &[[f64; 3]; 3], scale: f64) {
    for i in 0..3 {
        for j in 0..3 {
            m[r + i][c + j] += scale * b[i][j];
        }
    }
}

/// `out = a · b · aᵀ` (`b` symmetric), skipping the zero entries of `a` in the first product;
/// `tmp` is scratch. Rows and columns past the active dimension are zero in `a` and `b` and stay
/// zero. The result is symmetric by construction.
fn sandwich(a: &Mat, b: &Mat, tmp: &mut Mat, out: &mut Mat) {
    for i in 0..N {
        tmp[i] = [0.0; N];
        for k in 0..N {
            let x = a[i][k];
            if x != 0.0 {
                for j in 0..N {
                    tmp[i][j] += x * b[k][j];
                }
            }
        }
    }
    for i in 0..N {
        for j in i..N {
            let mut s = 0.0;
            for k in 0..N {
                s += tmp[i][k] * a[j][k];
            }
            out[i][j] = s;
            out[j][i] = s;
        }
    }
}

impl Ekf {
    /// A filter starting at `truth` (the true state at `t0_ns`, the start of the first IMU
    /// interval), with initial errors drawn from the configured σ under `seed` (or none with
    /// `init_errors = false`); IMU samples every `sample_period_ns`.
    pub fn new(
        truth: &NavState,
        t0_ns: i64,
        sample_period_ns: i64,
        cfg: &EkfConfig,
        model: SensorModel,
        receiver: &ReceiverModel,
        seed: u64,
    ) -> Ekf {
        let gnss_states = cfg.gnss_error_states && receiver.markov_sigma_ned_m.iter().any(|s| *s > 0.0);
        let n = if gnss_states { 18 } else { 15 };
        let sig_r = [cfg.init_sigma_h_m, cfg.init_sigma_h_m, cfg.init_sigma_v_m];
        let sig_v = [cfg.init_sigma_vel_m_s; 3];
        let sig_a = [cfg.init_sigma_tilt_rad, cfg.init_sigma_tilt_rad, cfg.init_sigma_yaw_rad];
        let mut rng = Xoshiro256pp::from_key(mix64(mix64(seed ^ DOMAIN)));
        let mut draw = |s: [f64; 3]| -> [f64; 3] {
            let w = [rng.normal(), rng.normal(), rng.normal()];
            if cfg.init_errors { core::array::from_fn(|i| s[i] * w[i]) } else { [0.0; 3] }
        };
        let (dr, dv, psi) = (draw(sig_r), draw(sig_v), draw(sig_a));
        let s = State::from_wire(truth);
        let e = EarthFrame::at(s.pos.lat_rad, s.pos.alt_m);
        let (lat, lon, alt) = offset(s.pos.lat_rad, s.pos.lon_rad, s.pos.alt_m, &e, Vec3::from_array(dr));
        let start = NavState {
            lat_rad: lat,
            lon_rad: lon,
            alt_m: alt,
            vel_ned_m_s: core::array::from_fn(|i| truth.vel_ned_m_s[i] + dv[i]),
            // Ĉ = (I + [ψ×]) C: the target frame rotated by −ψ.
            q_nb: s.att.then_rotate_target(-Vec3::<Ned>::from_array(psi)).to_wxyz(),
        };
        let ins_cfg =
            InsConfig { scheme: Scheme::Default, convention: SampleConvention::Interval, sample_period_ns };
        let ins = Ins::new(&start, t0_ns, ins_cfg);
        let mut p: Box<Mat> = Box::new([[0.0; N]; N]);
        for i in 0..3 {
            p[POS + i][POS + i] = sig_r[i].max(SIGMA_FLOOR).powi(2);
            p[VEL + i][VEL + i] = sig_v[i].max(SIGMA_FLOOR).powi(2);
            p[ATT + i][ATT + i] = sig_a[i].max(1e-9).powi(2);
            p[BG + i][BG + i] = model.gyro.bias_sigma0[i].powi(2);
            p[BA + i][BA + i] = model.accel.bias_sigma0[i].powi(2);
            if gnss_states {
                p[GNSS + i][GNSS + i] = receiver.markov_sigma_ned_m[i].max(SIGMA_FLOOR).powi(2);
            }
        }
        let lever = cfg.lever_arm_m.unwrap_or(receiver.lever_arm_m);
        let e0 = EarthFrame::at(start.lat_rad, start.alt_m);
        let w_in_n = e0.omega_ie_n() + e0.omega_en_n(Vec3::from_array(start.vel_ned_m_s));
        let snap = Snapshot { t_ns: t0_ns, state: *ins.state(), omega_nb_b: Vec3::zero() };
        Ekf {
            ins,
            cfg: cfg.clone(),
            model,
            n,
            p,
            b_g: [0.0; 3],
            b_a: [0.0; 3],
            m: [0.0; 3],
            gnss_sigma: receiver.markov_sigma_ned_m,
            gnss_tau_s: receiver.markov_tau_s,
            lever_arm: Vec3::from_array(lever),
            acc: Accumulated::default(),
            history: VecDeque::from([snap]),
            corrections: VecDeque::new(),
            omega_nb_b: Vec3::zero(),
            w_in_n,
            phi: Box::new([[0.0; N]; N]),
            tmp: Box::new([[0.0; N]; N]),
            q: Box::new([[0.0; N]; N]),
            pq: Box::new([[0.0; N]; N]),
            p_new: Box::new([[0.0; N]; N]),
        }
    }

    /// The state dimension (15, or 18 with the receiver's error states).
    pub fn dim(&self) -> usize {
        self.n
    }

    /// The covariance (top-left `dim × dim`).
    pub fn covariance(&self) -> &Mat {
        &self.p
    }

    /// The navigation solution now (sequence number of the INS's last output).
    pub fn current(&self) -> NavSample {
        self.ins.current()
    }

    pub fn time_ns(&self) -> i64 {
        self.ins.time_ns()
    }

    /// Gyro and accelerometer bias estimates, rad/s and m/s².
    pub fn biases(&self) -> ([f64; 3], [f64; 3]) {
        (self.b_g, self.b_a)
    }

    /// Propagates the INS with one IMU sample (its bias estimates removed) and accumulates what
    /// the covariance propagation needs; propagates the covariance when the interval is full.
    pub fn predict(&mut self, imu: &ImuSample) -> Result<NavSample, EkfError> {
        let t0 = self.ins.time_ns();
        let mut s = *imu;
        for i in 0..3 {
            s.gyro_rad_s[i] -= self.b_g[i];
            s.accel_m_s2[i] -= self.b_a[i];
        }
        let nav = self.ins.step(&s)?;
        let dt = ns_to_s(self.ins.time_ns() - t0);
        let st = *self.ins.state();
        let c_nb = st.att.dcm();
        let c = c_nb.matrix();
        let f_n = (c_nb * Vec3::<Body>::from_array(s.accel_m_s2)).to_array();
        let a = &mut self.acc;
        a.t_s += dt;
        for i in 0..3 {
            a.f_n[i] += f_n[i] * dt;
            for j in 0..3 {
                a.c_nb[i][j] += c[(i, j)] * dt;
            }
        }
        // ω_in changes slowly: the value of the last covariance propagation serves.
        self.omega_nb_b = Vec3::<Body>::from_array(s.gyro_rad_s) - c_nb.transpose() * self.w_in_n;
        let t = self.ins.time_ns();
        self.history.push_back(Snapshot { t_ns: t, state: st, omega_nb_b: self.omega_nb_b });
        let keep_ns = (self.cfg.max_latency_s * 1e9) as i64;
        while self.history.len() > 2 && self.history.front().is_some_and(|h| h.t_ns < t - keep_ns) {
            self.history.pop_front();
        }
        let oldest = self.history.front().map_or(t, |h| h.t_ns);
        while self.corrections.front().is_some_and(|c| c.t_ns <= oldest) {
            self.corrections.pop_front();
        }
        if self.acc.t_s >= self.cfg.covariance_interval_s * (1.0 - 1e-9) {
            self.propagate();
        }
        Ok(nav)
    }

    /// Propagates the covariance over the IMU samples accumulated since the last time, with
    /// `Φ = I + FT + (FT)²/2` and `Q_d = ½(Φ Q Φᵀ + Q) T` (SPEC §9).
    pub fn propagate(&mut self) {
        let t = self.acc.t_s;
        if t <= 0.0 {
            return;
        }
        let n = self.n;
        let a = core::mem::take(&mut self.acc);
        let c: [[f64; 3]; 3] = core::array::from_fn(|i| core::array::from_fn(|j| a.c_nb[i][j] / t));
        let f_n: [f64; 3] = core::array::from_fn(|i| a.f_n[i] / t);
        let st = *self.ins.state();
        let e = EarthFrame::at(st.pos.lat_rad, st.pos.alt_m);
        let v = st.vel_n;
        let w_ie = e.omega_ie_n().to_array();
        let w_en = e.omega_en_n(v).to_array();
        let w_in: [f64; 3] = core::array::from_fn(|i| w_ie[i] + w_en[i]);
        self.w_in_n = Vec3::from_array(w_in);
        let w_cor: [f64; 3] = core::array::from_fn(|i| 2.0 * w_ie[i] + w_en[i]);
        let (rm_h, rn_h) = (e.r_m + st.pos.alt_m, e.r_n + st.pos.alt_m);
        let g = e.gravity_n().z();
        let tan = e.sin_lat / e.cos_lat;

        // F, T·F into phi's storage first.
        let f = &mut *self.phi;
        for row in f.iter_mut().take(n) {
            row[..n].fill(0.0);
        }
        for i in 0..3 {
            f[POS + i][VEL + i] = 1.0;
        }
        block(f, VEL, ATT, &skew(f_n), -1.0);
        block(f, VEL, BA, &c, 1.0);
        block(f, VEL, VEL, &skew(w_cor), -1.0);
        f[VEL + 2][POS + 2] = 2.0 * g / (rm_h * rn_h).sqrt();
        block(f, ATT, ATT, &skew(w_in), -1.0);
        // ψ̇ ∋ −δω_en: ω_en = [v_E/(R_N+h), −v_N/(R_M+h), −v_E tan φ/(R_N+h)].
        f[ATT][VEL + 1] = -1.0 / rn_h;
        f[ATT + 1][VEL] = 1.0 / rm_h;
        f[ATT + 2][VEL + 1] = tan / rn_h;
        block(f, ATT, BG, &c, 1.0);
        for i in 0..3 {
            let tg = self.model.gyro.bias_tau_s[i];
            let ta = self.model.accel.bias_tau_s[i];
            f[BG + i][BG + i] = if tg.is_finite() { -1.0 / tg } else { 0.0 };
            f[BA + i][BA + i] = if ta.is_finite() { -1.0 / ta } else { 0.0 };
            if n > GNSS {
                f[GNSS + i][GNSS + i] = -1.0 / self.gnss_tau_s;
            }
        }
        for row in f.iter_mut().take(n) {
            for x in &mut row[..n] {
                *x *= t;
            }
        }
        // Φ = I + FT + (FT)²/2 (the square into tmp).
        let ft = &*self.phi;
        let sq = &mut *self.tmp;
        for i in 0..n {
            sq[i][..n].fill(0.0);
            for k in 0..n {
                let x = ft[i][k];
                if x != 0.0 {
                    for j in 0..n {
                        sq[i][j] += x * ft[k][j];
                    }
                }
            }
        }
        let phi = &mut *self.phi;
        for i in 0..n {
            for j in 0..n {
                phi[i][j] += 0.5 * sq[i][j];
            }
            phi[i][i] += 1.0;
        }
        // Q (continuous densities) in n.
        let q = &mut *self.q;
        *q = [[0.0; N]; N];
        let rot = |psd: [f64; 3]| -> [[f64; 3]; 3] {
            core::array::from_fn(|i| {
                core::array::from_fn(|j| (0..3).map(|k| c[i][k] * psd[k] * c[j][k]).sum())
            })
        };
        block(q, VEL, VEL, &rot(self.model.accel.white_psd), 1.0);
        block(q, ATT, ATT, &rot(self.model.gyro.white_psd), 1.0);
        for i in 0..3 {
            q[BG + i][BG + i] = self.model.gyro.bias_psd[i];
            q[BA + i][BA + i] = self.model.accel.bias_psd[i];
            if n > GNSS {
                q[GNSS + i][GNSS + i] = 2.0 * self.gnss_sigma[i].powi(2) / self.gnss_tau_s;
            }
        }
        // P ← Φ P Φᵀ + ½(Φ Q Φᵀ + Q) T.
        sandwich(&self.phi, &self.q, &mut self.tmp, &mut self.pq);
        sandwich(&self.phi, &self.p, &mut self.tmp, &mut self.p_new);
        for i in 0..n {
            for j in 0..n {
                self.p_new[i][j] += 0.5 * (self.pq[i][j] + self.q[i][j]) * t;
            }
        }
        core::mem::swap(&mut self.p, &mut self.p_new);
        // The estimates of Gauss–Markov states decay with their model.
        for i in 0..3 {
            let tg = self.model.gyro.bias_tau_s[i];
            let ta = self.model.accel.bias_tau_s[i];
            if tg.is_finite() {
                self.b_g[i] *= libm::exp(-t / tg);
            }
            if ta.is_finite() {
                self.b_a[i] *= libm::exp(-t / ta);
            }
            if n > GNSS {
                self.m[i] *= libm::exp(-t / self.gnss_tau_s);
            }
        }
    }

    /// The INS state at `t_ns` from the history (the nearest earlier snapshot, its position
    /// carried along its velocity to `t_ns`), or the current one.
    fn state_at(&self, t_ns: i64) -> Result<Snapshot, EkfError> {
        let now = self.ins.time_ns();
        let current = Snapshot { t_ns: now, state: *self.ins.state(), omega_nb_b: self.omega_nb_b };
        let base = if t_ns >= now {
            current
        } else {
            let i = self.history.partition_point(|h| h.t_ns <= t_ns);
            if i == 0 {
                return Err(EkfError::TooLate {
                    valid_s: ns_to_s(t_ns),
                    now_s: ns_to_s(now),
                    history_s: self.cfg.max_latency_s,
                });
            }
            let mut h = self.history[i - 1];
            // The corrections made after this snapshot apply to it (to first order, the error
            // states are the same over the window: δr(t_h) = δr − δv (t_c − t_h)).
            for c in self.corrections.iter().filter(|c| c.t_ns > h.t_ns) {
                let e = EarthFrame::at(h.state.pos.lat_rad, h.state.pos.alt_m);
                let d = c.dr - c.dv * ns_to_s(c.t_ns - h.t_ns);
                let p = &mut h.state.pos;
                (p.lat_rad, p.lon_rad, p.alt_m) = offset(p.lat_rad, p.lon_rad, p.alt_m, &e, -d);
                h.state.vel_n -= c.dv;
                h.state.att = h.state.att.then_rotate_target(c.psi);
            }
            h
        };
        if base.t_ns == t_ns {
            return Ok(base);
        }
        let dt = ns_to_s(t_ns - base.t_ns);
        let mut s = base;
        let e = EarthFrame::at(s.state.pos.lat_rad, s.state.pos.alt_m);
        let d: Vec3<Ned> = s.state.vel_n * dt;
        (s.state.pos.lat_rad, s.state.pos.lon_rad, s.state.pos.alt_m) =
            offset(s.state.pos.lat_rad, s.state.pos.lon_rad, s.state.pos.alt_m, &e, d);
        s.t_ns = t_ns;
        Ok(s)
    }

    /// Processes one receiver sample: propagates the covariance to now and, with a fix, updates
    /// with its position (and velocity), Joseph form, and feeds the estimates back. Returns the
    /// filter state to publish.
    pub fn update(&mut self, g: &GnssSample) -> Result<EkfStateSample, EkfError> {
        self.propagate();
        let now = self.ins.time_ns();
        let mut out = EkfStateSample {
            header: SampleHeader { origin_mono_ns: g.header.origin_mono_ns, ..SampleHeader::new(0, now) },
            valid_time_ns: g.valid_time_ns,
            fix_quality: g.fix_quality,
            ..Default::default()
        };
        let use_pos = g.has_position() && g.fix_quality != fix::NO_FIX;
        let use_vel = g.has_velocity() && self.cfg.velocity_updates && g.fix_quality != fix::NO_FIX;
        if use_pos || use_vel {
            let finite = [g.lat_rad, g.lon_rad, g.alt_m]
                .iter()
                .chain(&g.vel_ned_m_s)
                .chain(&g.pos_sigma_ned_m)
                .chain(&g.vel_sigma_ned_m_s)
                .all(|x| x.is_finite());
            if !finite {
                return Err(EkfError::NonFinite { time_s: g.header.time_s() });
            }
            self.measure(g, use_pos, use_vel, &mut out)?;
        }
        self.fill_state(&mut out);
        Ok(out)
    }

    fn measure(
        &mut self,
        g: &GnssSample,
        use_pos: bool,
        use_vel: bool,
        out: &mut EkfStateSample,
    ) -> Result<(), EkfError> {
        let n = self.n;
        let now = self.ins.time_ns();
        let snap = self.state_at(g.valid_time_ns)?;
        let latency_s = ns_to_s(now - g.valid_time_ns);
        let st = &snap.state;
        let c = *st.att.dcm().matrix();
        let cm: [[f64; 3]; 3] = core::array::from_fn(|i| core::array::from_fn(|j| c[(i, j)]));
        let l_n: Vec3<Ned> = st.att * self.lever_arm;
        let e = EarthFrame::at(st.pos.lat_rad, st.pos.alt_m);
        let (lat_a, lon_a, alt_a) = offset(st.pos.lat_rad, st.pos.lon_rad, st.pos.alt_m, &e, l_n);
        let (rm_h, rn_h) = (e.r_m + st.pos.alt_m, e.r_n + st.pos.alt_m);
        // Rows of z, H and R; at most 6 measurements.
        let mut z = [0.0; 6];
        let mut r = [0.0; 6];
        let mut h = [[0.0; N]; 6];
        let mut rows = 0;
        if use_pos {
            let dz = [(lat_a - g.lat_rad) * rm_h, (lon_a - g.lon_rad) * rn_h * e.cos_lat, -(alt_a - g.alt_m)];
            let s_l = skew(l_n.to_array());
            for i in 0..3 {
                z[rows] = dz[i];
                h[rows][POS + i] = 1.0;
                h[rows][VEL + i] = -latency_s;
                for j in 0..3 {
                    h[rows][ATT + j] = -s_l[i][j];
                }
                let mut var = g.pos_sigma_ned_m[i].powi(2);
                if n > GNSS {
                    h[rows][GNSS + i] = -1.0;
                    var -= self.gnss_sigma[i].powi(2);
                }
                r[rows] = var.max(SIGMA_FLOOR * SIGMA_FLOOR);
                out.pos_innovation_ned_m[i] = dz[i];
                rows += 1;
            }
            out.updated |= fix::POSITION;
        }
        if use_vel {
            let u_b = snap.omega_nb_b.cross(&self.lever_arm);
            let v_a: Vec3<Ned> = st.vel_n + st.att * u_b;
            let s_u = skew((st.att * u_b).to_array());
            let s_lb = skew(self.lever_arm.to_array());
            // −C[l×]
            let c_l: [[f64; 3]; 3] = core::array::from_fn(|i| {
                core::array::from_fn(|j| -(0..3).map(|k| cm[i][k] * s_lb[k][j]).sum::<f64>())
            });
            let dz = (v_a - Vec3::from_array(g.vel_ned_m_s)).to_array();
            for i in 0..3 {
                z[rows] = dz[i];
                h[rows][VEL + i] = 1.0;
                for j in 0..3 {
                    h[rows][ATT + j] = -s_u[i][j];
                    h[rows][BG + j] = c_l[i][j];
                }
                r[rows] = g.vel_sigma_ned_m_s[i].max(SIGMA_FLOOR).powi(2);
                out.vel_innovation_ned_m_s[i] = dz[i];
                rows += 1;
            }
            out.updated |= fix::VELOCITY;
        }
        // ν = z − H x⁻ (only the receiver-error states are non-zero before an update).
        let mut nu = [0.0; 6];
        for k in 0..rows {
            nu[k] = z[k];
            if n > GNSS {
                for i in 0..3 {
                    nu[k] -= h[k][GNSS + i] * self.m[i];
                }
            }
        }
        // PHᵀ (n × rows), S = HPHᵀ + R.
        let p = &*self.p;
        let mut pht = [[0.0; 6]; N];
        for i in 0..n {
            for k in 0..rows {
                let mut s = 0.0;
                for j in 0..n {
                    if h[k][j] != 0.0 {
                        s += p[i][j] * h[k][j];
                    }
                }
                pht[i][k] = s;
            }
        }
        let mut s = [[0.0; 6]; 6];
        for a in 0..rows {
            for b in 0..rows {
                let mut x = 0.0;
                for j in 0..n {
                    if h[a][j] != 0.0 {
                        x += h[a][j] * pht[j][b];
                    }
                }
                s[a][b] = x;
            }
        }
        for a in 0..rows {
            for b in 0..a {
                let m = 0.5 * (s[a][b] + s[b][a]);
                s[a][b] = m;
                s[b][a] = m;
            }
            s[a][a] += r[a];
        }
        let l = cholesky(&s, rows).ok_or(EkfError::Innovation { time_s: g.header.time_s() })?;
        // K = PHᵀ S⁻¹: solve S Kᵀ = H P for each state row.
        let mut k = [[0.0; 6]; N];
        for i in 0..n {
            let x = chol_solve(&l, rows, &pht[i]);
            k[i][..rows].copy_from_slice(&x[..rows]);
        }
        let sinv_nu = chol_solve(&l, rows, &nu);
        out.nis = (0..rows).map(|a| nu[a] * sinv_nu[a]).sum();
        let dx: [f64; N] =
            core::array::from_fn(|i| if i < n { (0..rows).map(|a| k[i][a] * nu[a]).sum() } else { 0.0 });
        // Joseph form: P ← (I − KH) P (I − KH)ᵀ + K R Kᵀ.
        let mut a_m: Box<Mat> = Box::new([[0.0; N]; N]);
        for i in 0..n {
            for j in 0..n {
                let kh: f64 = (0..rows).map(|q| k[i][q] * h[q][j]).sum();
                a_m[i][j] = if i == j { 1.0 } else { 0.0 } - kh;
            }
        }
        sandwich(&a_m, &self.p, &mut self.tmp, &mut self.p_new);
        for i in 0..n {
            for j in i..n {
                let krk: f64 = (0..rows).map(|q| k[i][q] * r[q] * k[j][q]).sum();
                let v = self.p_new[i][j] + krk;
                self.p_new[i][j] = v;
                self.p_new[j][i] = v;
            }
        }
        core::mem::swap(&mut self.p, &mut self.p_new);
        self.feed_back(&dx);
        Ok(())
    }

    /// Closed loop: the INS errors and the bias errors go into the INS and the bias estimates,
    /// and those error states return to zero; the receiver-error estimate is kept.
    fn feed_back(&mut self, dx: &[f64; N]) {
        let dr = Vec3::<Ned>::new(dx[POS], dx[POS + 1], dx[POS + 2]);
        let dv = Vec3::<Ned>::new(dx[VEL], dx[VEL + 1], dx[VEL + 2]);
        let psi = Vec3::<Ned>::new(dx[ATT], dx[ATT + 1], dx[ATT + 2]);
        self.ins.correct(dr, dv, psi);
        self.corrections.push_back(Correction { t_ns: self.ins.time_ns(), dr, dv, psi });
        for i in 0..3 {
            self.b_g[i] += dx[BG + i];
            self.b_a[i] += dx[BA + i];
            if self.n > GNSS {
                self.m[i] += dx[GNSS + i];
            }
        }
    }

    fn fill_state(&self, out: &mut EkfStateSample) {
        let p = &*self.p;
        let sd = |i: usize| p[i][i].max(0.0).sqrt();
        let s3 = |b: usize| [sd(b), sd(b + 1), sd(b + 2)];
        let corr = |b: usize| {
            let r = |i: usize, j: usize| {
                let d = sd(b + i) * sd(b + j);
                if d > 0.0 { p[b + i][b + j] / d } else { 0.0 }
            };
            [r(0, 1), r(0, 2), r(1, 2)]
        };
        out.gyro_bias_rad_s = self.b_g;
        out.accel_bias_m_s2 = self.b_a;
        out.pos_sigma_ned_m = s3(POS);
        out.vel_sigma_ned_m_s = s3(VEL);
        out.att_sigma_rad = s3(ATT);
        out.gyro_bias_sigma_rad_s = s3(BG);
        out.accel_bias_sigma_m_s2 = s3(BA);
        out.pos_corr = corr(POS);
        out.vel_corr = corr(VEL);
        out.att_corr = corr(ATT);
        if self.n > GNSS {
            out.gnss_error_ned_m = self.m;
            out.gnss_error_sigma_m = s3(GNSS);
        }
    }

    /// The attitude of the navigation solution (for tests).
    pub fn attitude(&self) -> Attitude {
        self.ins.state().att
    }
}

/// Cholesky factor L (lower) of the top-left `n × n` of `s`, or None if not positive definite.
fn cholesky(s: &[[f64; 6]; 6], n: usize) -> Option<[[f64; 6]; 6]> {
    let mut l = [[0.0; 6]; 6];
    for i in 0..n {
        for j in 0..=i {
            let mut x = s[i][j];
            for k in 0..j {
                x -= l[i][k] * l[j][k];
            }
            if i == j {
                if x.is_nan() || x <= 0.0 {
                    return None;
                }
                l[i][i] = x.sqrt();
            } else {
                l[i][j] = x / l[j][j];
            }
        }
    }
    Some(l)
}

/// Solves `L Lᵀ x = b` (first `n` components).
fn chol_solve(l: &[[f64; 6]; 6], n: usize, b: &[f64; 6]) -> [f64; 6] {
    let mut y = [0.0; 6];
    for i in 0..n {
        let mut x = b[i];
        for k in 0..i {
            x -= l[i][k] * y[k];
        }
        y[i] = x / l[i][i];
    }
    let mut x = [0.0; 6];
    for i in (0..n).rev() {
        let mut v = y[i];
        for k in i + 1..n {
            v -= l[k][i] * x[k];
        }
        x[i] = v / l[i][i];
    }
    x
}
