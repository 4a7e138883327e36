//! The truth generator: integrates the vehicle state through the segments and produces, for each
//! IMU interval, the truth state at its end and the ideal IMU sample averaged over it (SPEC §3).
//!
//! One ODE carries the attitude quaternion q_nb, the NED velocity, the geodetic position and two
//! accumulators, ∫ω_ib_b dt and ∫f_b dt. Each IMU interval is split at segment boundaries and at
//! the command laws' breakpoints, so that no step straddles a jump of a command's derivatives,
//! and each piece is integrated with whichever explicit Runge–Kutta method takes fewer
//! right-hand-side evaluations for the same accuracy: Butcher's 7-stage 6th-order method in
//! steps of at most 4 × [`TruthGenerator::DEFAULT_MAX_SUBSTEP_S`] (10 ms: one step, 7
//! evaluations, per 100 Hz interval), or classical RK4 in steps of at most
//! [`TruthGenerator::DEFAULT_MAX_SUBSTEP_S`] (2.5 ms: one step per 1 kHz interval, and the short
//! pieces next to a breakpoint). RK6 in 10 ms steps is about 50 times closer to the converged
//! solution than RK4 in 2.5 ms steps (measured against each method in 8 times shorter steps;
//! the tests hold RK6 at 100 Hz to RK4 in 1 ms steps, and RK4 at 400 Hz to RK6). The accumulators make
//! each IMU sample the exact interval average to the integrator's order (RK4 on a pure
//! quadrature is Simpson's rule), consistent with the integrated position, velocity and attitude.
//!
//! The right-hand side takes sin φ, cos φ and 1/(R + h) from anchors near the last position
//! ([`strapsim_nav::near`]), the DCM from the stage's quaternion with one division, and the
//! sines and cosines of roll and pitch from the DCM (one square root, none without a pitch
//! rate): no `sin_cos` or `atan2` per evaluation, and no transcendental call but the commanded
//! turn's `tan` of the roll.
//!
//! Inverse mechanization (SPEC §3):
//! `ω_ib_b = ω_nb_b + C_bn (ω_ie_n + ω_en_n)`, `f_b = C_bn (v̇_n + (2ω_ie_n + ω_en_n) × v_n − g_n)`.
//! The right-hand side computes on frame-typed values: body rates and accelerations are
//! `Vec3<Body>`, velocity, Earth terms and gravity `Vec3<Ned>`, and the attitude enters as the
//! matrices `C_nb: Dcm<Body, Ned>` and `C_bn: Dcm<Ned, Body>` of the state's quaternion.

use core::cell::Cell;

use nalgebra::{Matrix3, Quaternion, UnitQuaternion};
use strapsim_nav::earth::{EarthFrame, OMEGA_IE, gravity, gravity_from_sin};
use strapsim_nav::frame::{Attitude, Dcm, Euler, Rotation};
use strapsim_nav::near::{InvRadii, LatTrig};
use strapsim_nav::{Body, Ned, State, Vec3, kahan_add};
use strapsim_protocol::{ImuSample, NavState, SampleHeader, TruthSample};

use strapsim_config::num;

use crate::config::{HEIGHT_M, MAX_DURATION_S, MAX_SPEED_M_S, Trajectory};
use crate::profile::{Command, Kinematics, Law, TanCache, compile, predict_end};

/// The temperature stamped on ideal IMU samples: the reference T0 of the error models (°C).
pub const IDEAL_TEMPERATURE_C: f64 = 25.0;

/// The largest |latitude| a generated trajectory may reach, degrees.
pub const MAX_LAT_DEG: f64 = 89.9;

/// How far beyond the height range (the initial height's) a generated state may be, m: a
/// trajectory that starts on a bound (-1000 m) and turns rounds to just past it.
const DOMAIN_SLACK_M: f64 = 1e-3;

/// A trajectory that cannot be generated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{origin}: segment {index} ({kind}) starting at t = {start_s:.3} s: {message}")]
pub struct TruthError {
    /// `file:line` of the segment.
    pub origin: String,
    /// 1-based segment number.
    pub index: usize,
    pub kind: &'static str,
    pub start_s: f64,
    pub message: String,
}

/// A segment's place in time, as planned before generation.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedSegment {
    pub kind: &'static str,
    pub start_s: f64,
    pub duration_s: f64,
}

/// Plans the segments' timing from the initial state (see [`predict_end`]) and checks that every
/// segment can be flown; the generator recomputes each profile from the actual state.
pub fn plan(traj: &Trajectory) -> Result<Vec<PlannedSegment>, TruthError> {
    let init = initial_state(traj);
    let mut k = kinematics(&init);
    let mut t = 0.0;
    let mut out = Vec::with_capacity(traj.segments.len());
    for (i, m) in traj.segments.iter().enumerate() {
        let (_, d) = compile(m, &k).map_err(|e| segment_error(traj, i, t, e.0))?;
        out.push(PlannedSegment { kind: m.kind().as_str(), start_s: t, duration_s: d });
        k = predict_end(m, &k, d);
        if k.speed_m_s > MAX_SPEED_M_S {
            let message = format!(
                "the speed would reach {} m/s by the end of the segment; speeds are at most {} m/s",
                num(k.speed_m_s),
                num(MAX_SPEED_M_S)
            );
            return Err(segment_error(traj, i, t, message));
        }
        if t + d > MAX_DURATION_S {
            let message = format!(
                "the scenario would end at t = {} s or later, after the longest scenario ({} s)",
                num(t + d),
                num(MAX_DURATION_S)
            );
            return Err(segment_error(traj, i, t, message));
        }
        t += d;
    }
    Ok(out)
}

fn segment_error(traj: &Trajectory, i: usize, start_s: f64, message: String) -> TruthError {
    TruthError {
        origin: traj.segment_origin(i),
        index: i + 1,
        kind: traj.segments[i].kind().as_str(),
        start_s,
        message,
    }
}

/// The state at t = 0: velocity along body x.
pub fn initial_state(traj: &Trajectory) -> State {
    let att = Attitude::from_euler(traj.initial.euler);
    let vel_n = att * Vec3::new(traj.initial.speed_m_s, 0.0, 0.0);
    State { pos: traj.initial.pos, vel_n, att }
}

fn kinematics(s: &State) -> Kinematics {
    let v_b = s.att.inverse() * s.vel_n;
    Kinematics {
        speed_x_m_s: v_b.x(),
        speed_m_s: s.vel_n.norm(),
        euler: s.att.euler(),
        gravity_m_s2: gravity(s.pos.lat_rad, s.pos.alt_m),
    }
}

/// Inverse mechanization (SPEC §3): the body rate w.r.t. inertial space and the specific force
/// of a motion with body rate `w_nb_b` (w.r.t. NED) and NED acceleration `vdot_n`, at velocity
/// `v_n`, attitude `c_bn` and the position of `earth`:
/// `ω_ib_b = ω_nb_b + C_bn (ω_ie_n + ω_en_n)`, `f_b = C_bn (v̇_n + (2ω_ie_n + ω_en_n) × v_n − g_n)`.
pub fn inverse_mechanization(
    earth: &EarthFrame,
    c_bn: Dcm<Ned, Body>,
    v_n: Vec3<Ned>,
    w_nb_b: Vec3<Body>,
    vdot_n: Vec3<Ned>,
) -> (Vec3<Body>, Vec3<Body>) {
    let terms = (earth.omega_ie_n(), earth.omega_en_n(v_n), earth.gravity_n());
    inverse_mechanization_with(terms, c_bn, v_n, w_nb_b, vdot_n)
}

/// [`inverse_mechanization`] with the Earth terms `(ω_ie_n, ω_en_n, g_n)` computed by the caller.
fn inverse_mechanization_with(
    (w_ie, w_en, g): (Vec3<Ned>, Vec3<Ned>, Vec3<Ned>),
    c_bn: Dcm<Ned, Body>,
    v_n: Vec3<Ned>,
    w_nb_b: Vec3<Body>,
    vdot_n: Vec3<Ned>,
) -> (Vec3<Body>, Vec3<Body>) {
    let w_ib_b = w_nb_b + c_bn * (w_ie + w_en);
    let f_b = c_bn * (vdot_n + (2.0 * w_ie + w_en).cross(&v_n) - g);
    (w_ib_b, f_b)
}

/// RK6 substeps are at most this many times the RK4 substep: RK6's error in 10 ms steps is
/// about 1/50 of RK4's in 2.5 ms steps (gyro 4e-15 against 2.5e-13 rad/s, accelerometer 1e-13
/// against 6e-12 m/s² on the tests' turn, climb and body-rate flight, each against itself in
/// 8 times shorter steps).
const RK6_SUBSTEPS: f64 = 4.0;

/// Butcher's 7-stage, 6th-order explicit Runge–Kutta method (Butcher, Numerical Methods for
/// Ordinary Differential Equations, 2016, §324): nodes, stage coefficients, weights.
const RK6_C: [f64; 7] = [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0 / 3.0, 0.5, 0.5, 1.0];
const RK6_A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 3.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 2.0 / 3.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 12.0, 1.0 / 3.0, -1.0 / 12.0, 0.0, 0.0, 0.0],
    [-1.0 / 16.0, 9.0 / 8.0, -3.0 / 16.0, -3.0 / 8.0, 0.0, 0.0],
    [0.0, 9.0 / 8.0, -3.0 / 8.0, -3.0 / 4.0, 0.5, 0.0],
    [9.0 / 44.0, -9.0 / 11.0, 63.0 / 44.0, 18.0 / 11.0, 0.0, -16.0 / 11.0],
];
const RK6_B: [f64; 7] = [11.0 / 120.0, 0.0, 27.0 / 40.0, 27.0 / 40.0, -4.0 / 15.0, -4.0 / 15.0, 11.0 / 120.0];

/// ODE state: q (4), v_n (3), lat, lon, h, ∫ω_ib_b (3), ∫f_b (3).
type Y = [f64; 16];

/// The components of [`Y`] the right-hand side reads (q, v_n, lat, lon, h; not the
/// accumulators): a stage's input is computed for these only.
const READ: usize = 10;

/// `y + h d` on the components the right-hand side reads (the accumulators are left as in `y`).
fn axpy(y: &Y, h: f64, d: &Y) -> Y {
    let mut out = *y;
    for (o, d) in out[..READ].iter_mut().zip(d) {
        *o += h * d;
    }
    out
}

struct Active {
    index: Option<usize>,
    start_s: f64,
    end_s: f64,
    /// Absolute times inside the segment where the command's derivatives jump.
    breaks: Vec<f64>,
    law: Law,
    idle: bool,
}

/// Generates the truth trajectory and the ideal IMU, one IMU interval per [`step`](Self::step).
pub struct TruthGenerator {
    traj: Trajectory,
    y: Y,
    /// Kahan compensation of `y`: the low-order bits the RK4 updates lost. Latitude (~1 rad)
    /// grows by ~1e-8 rad per substep; without compensation the rounding of 10⁵ additions
    /// would reach 1e-7 m.
    y_comp: Y,
    /// Index of the last produced sample time (0 = initial state).
    k: u64,
    active: Active,
    next_segment: usize,
    /// End of the scenario: the end of the last segment, or the duration override.
    end_override_s: Option<f64>,
    max_substep_s: f64,
    dt_ns_exact: Option<i64>,
    done: bool,
    /// The active law's commands at the last two segment times asked for (bits of τ, the newer
    /// first): the stages of a substep at the same node (RK4's two midpoints, RK6's two at h/3
    /// and at h/2), and a substep's end and the next one's start, share them.
    last_commands: Cell<[Option<(u64, Command)>; 2]>,
    /// The tangent of a coordinated turn's last roll (see [`Law::command_with`]).
    roll_tan: Cell<TanCache>,
    /// sin φ, cos φ and the radii's reciprocals near the last position asked for.
    lat_trig: Cell<LatTrig>,
    inv_radii: Cell<InvRadii>,
    /// RK6's stage derivatives (scratch of [`Self::rk6_substep`]).
    rk6_k: [Y; 7],
}

impl core::fmt::Debug for TruthGenerator {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("TruthGenerator")
            .field("k", &self.k)
            .field("t_ns", &self.time_ns(self.k))
            .finish_non_exhaustive()
    }
}

impl TruthGenerator {
    /// Longest RK4 substep, s (RK6 steps are at most 4 times longer). Halving it (at 100 Hz:
    /// RK6 in 10 and in 5 ms steps) changes the IMU output by less than 1e-12 relative, and RK4
    /// at this substep is within that bound of RK6 (tested at 400 Hz).
    pub const DEFAULT_MAX_SUBSTEP_S: f64 = 2.5e-3;

    /// A generator for the whole trajectory; fails if a segment cannot be flown.
    pub fn new(traj: &Trajectory) -> Result<Self, TruthError> {
        plan(traj)?;
        let init = initial_state(traj);
        let q = init.att.quaternion().quaternion();
        let mut y = [0.0; 16];
        y[..4].copy_from_slice(&[q.w, q.i, q.j, q.k]);
        y[4..7].copy_from_slice(&init.vel_n.to_array());
        y[7..10].copy_from_slice(&[init.pos.lat_rad, init.pos.lon_rad, init.pos.alt_m]);
        let period_ns = 1e9 / traj.imu_rate_hz;
        let dt_ns_exact = (period_ns.fract() == 0.0).then_some(period_ns as i64);
        let mut g = TruthGenerator {
            traj: traj.clone(),
            y,
            y_comp: [0.0; 16],
            k: 0,
            active: Active {
                index: None,
                start_s: 0.0,
                end_s: 0.0,
                breaks: Vec::new(),
                law: Law::cruise(),
                idle: true,
            },
            next_segment: 0,
            end_override_s: None,
            max_substep_s: Self::DEFAULT_MAX_SUBSTEP_S,
            dt_ns_exact,
            done: false,
            last_commands: Cell::new([None; 2]),
            roll_tan: Cell::new(TanCache::default()),
            lat_trig: Cell::new(LatTrig::at(init.pos.lat_rad)),
            inv_radii: Cell::new(InvRadii::at(init.pos.lat_rad, init.pos.alt_m)),
            rk6_k: [[0.0; 16]; 7],
        };
        g.activate_next()?;
        Ok(g)
    }

    /// Ends the scenario at `duration_s` instead of the end of its last segment (cutting segments
    /// short, or cruising on after the last one).
    pub fn with_duration(mut self, duration_s: f64) -> Self {
        self.end_override_s = Some(duration_s);
        self
    }

    /// Sets the longest RK4 substep, and with it the longest RK6 step (4 times longer), for
    /// refinement studies.
    ///
    /// # Panics
    /// If `max_substep_s` is not a positive finite number of seconds.
    pub fn with_max_substep(mut self, max_substep_s: f64) -> Self {
        assert!(
            max_substep_s.is_finite() && max_substep_s > 0.0,
            "max_substep_s = {max_substep_s}: a substep is a positive finite number of seconds"
        );
        self.max_substep_s = max_substep_s;
        self
    }

    pub fn trajectory(&self) -> &Trajectory {
        &self.traj
    }

    /// Simulation time of sample index `k` (0 = initial state), ns.
    pub fn time_ns(&self, k: u64) -> i64 {
        match self.dt_ns_exact {
            Some(dt) => k as i64 * dt,
            None => (k as f64 * 1e9 / self.traj.imu_rate_hz).round() as i64,
        }
    }

    /// The sample period, ns: the length of the first interval (every interval's where the rate
    /// divides 1 s into whole ns; the others round each sample time to the ns).
    pub fn period_ns(&self) -> i64 {
        self.time_ns(1) - self.time_ns(0)
    }

    /// Planned end of the scenario, s.
    pub fn planned_duration_s(&self) -> f64 {
        self.end_override_s.unwrap_or_else(|| {
            plan(&self.traj).map_or(0.0, |p| p.last().map_or(0.0, |s| s.start_s + s.duration_s))
        })
    }

    /// Number of IMU samples the scenario yields.
    pub fn planned_samples(&self) -> u64 {
        let end = self.planned_duration_s();
        let n = (end * self.traj.imu_rate_hz - 1e-6).ceil();
        n.max(0.0) as u64
    }

    /// The current truth state.
    pub fn state(&self) -> NavState {
        let y = &self.y;
        let q = UnitQuaternion::from_quaternion(Quaternion::new(y[0], y[1], y[2], y[3]));
        let att: Attitude = Rotation::from_unit_quaternion(q);
        NavState {
            lat_rad: y[7],
            lon_rad: y[8],
            alt_m: y[9],
            vel_ned_m_s: [y[4], y[5], y[6]],
            q_nb: att.to_wxyz(),
        }
    }

    /// The truth sample at t = 0 (sequence number 0).
    pub fn initial(&self) -> TruthSample {
        TruthSample { header: SampleHeader::new(0, 0), state: self.state() }
    }

    fn activate_next(&mut self) -> Result<(), TruthError> {
        let start_s = self.active.end_s;
        let (index, law, duration) = if self.next_segment < self.traj.segments.len() {
            let i = self.next_segment;
            let m = self.traj.segments[i];
            let ns = self.state();
            let s = State::from_wire(&ns);
            let (law, d) =
                compile(&m, &kinematics(&s)).map_err(|e| segment_error(&self.traj, i, start_s, e.0))?;
            self.next_segment += 1;
            (Some(i), law, d)
        } else {
            (None, Law::cruise(), f64::INFINITY)
        };
        let idle = law.is_idle();
        let end_s = start_s + duration;
        let breaks = law
            .breakpoints()
            .into_iter()
            .map(|b| start_s + b)
            .filter(|&b| b > start_s && b < end_s)
            .collect();
        self.active = Active { index, start_s, end_s, breaks, law, idle };
        self.last_commands.set([None; 2]);
        Ok(())
    }

    /// The active law's command at segment time `tau` (cached for the last two `tau`).
    fn command(&self, tau: f64) -> Command {
        let key = tau.to_bits();
        let [newer, older] = self.last_commands.get();
        for (k, c) in [newer, older].into_iter().flatten() {
            if k == key {
                return c;
            }
        }
        let mut tan = self.roll_tan.get();
        let c = self.active.law.command_with(tau, &mut tan);
        self.roll_tan.set(tan);
        self.last_commands.set([Some((key, c)), newer]);
        c
    }

    fn end_s(&self) -> f64 {
        match self.end_override_s {
            Some(d) => d,
            None if self.active.index.is_none() => self.active.start_s,
            None => f64::INFINITY,
        }
    }

    /// Advances one IMU interval. Returns the ideal IMU sample for `(t_{k-1}, t_k]` and the truth
    /// state at `t_k`, or `None` after the last interval.
    pub fn step(&mut self) -> Result<Option<(ImuSample, TruthSample)>, TruthError> {
        if self.done {
            return Ok(None);
        }
        // The scenario ends with the first sample at or after its end.
        let t0_ns = self.time_ns(self.k);
        if t0_ns as f64 / 1e9 >= self.end_s() - 1e-6 / self.traj.imu_rate_hz {
            self.done = true;
            return Ok(None);
        }
        let t1_ns = self.time_ns(self.k + 1);
        let t1 = t1_ns as f64 / 1e9;
        let dt = (t1_ns - t0_ns) as f64 / 1e9;
        self.y[10..].fill(0.0);
        self.y_comp[10..].fill(0.0);
        // Integrate in offsets u from the interval start, so that the substeps add up to the
        // exact interval length dt (absolute times in f64 s would lose 1e-13 s at t = 600 s).
        let t0 = t0_ns as f64 / 1e9;
        let mut u = 0.0;
        const EPS: f64 = 1e-9;
        loop {
            // Step to each breakpoint inside the interval; they change nothing but the integrator's grid.
            while let Some(&b) = self.active.breaks.iter().find(|&&b| b > t0 + u + EPS && b < t1 - EPS) {
                self.integrate(t0, u, b - t0);
                u = b - t0;
            }
            let seg_end = self.active.end_s;
            if seg_end < t1 - EPS {
                // The segment ends inside this interval: integrate to its end, switch, go on.
                self.integrate(t0, u, seg_end - t0);
                u = seg_end - t0;
                self.activate_next()?;
                continue;
            }
            self.integrate(t0, u, dt);
            if seg_end <= t1 + EPS && self.active.index.is_some() {
                self.activate_next()?;
            }
            break;
        }
        // Keep the quaternion on the unit sphere between intervals.
        let n = (self.y[..4].iter().map(|v| v * v).sum::<f64>()).sqrt();
        self.y[..4].iter_mut().for_each(|v| *v /= n);
        self.y_comp[..4].fill(0.0);
        self.check_domain(t1)?;
        self.k += 1;
        let imu = ImuSample {
            header: SampleHeader::new(self.k - 1, t1_ns),
            gyro_rad_s: [self.y[10] / dt, self.y[11] / dt, self.y[12] / dt],
            accel_m_s2: [self.y[13] / dt, self.y[14] / dt, self.y[15] / dt],
            temperature_c: IDEAL_TEMPERATURE_C,
        };
        let truth = TruthSample { header: SampleHeader::new(self.k, t1_ns), state: self.state() };
        Ok(Some((imu, truth)))
    }

    /// Fails once the state leaves the domain the models hold in: a latitude within ±89.9° (the
    /// nav frame's longitude rate has 1/cos φ), a height in [-1000, 100000] m (the initial
    /// height's range, the gravity model's), a speed of at most [`MAX_SPEED_M_S`]. The plan
    /// checks each segment's speed from its start; a segment that runs the speed through zero
    /// (a deceleration for longer than the speed lasts), a climb far below the ground or a
    /// cruise over the pole is caught here, naming the segment and the time.
    fn check_domain(&self, t_s: f64) -> Result<(), TruthError> {
        let (lat, alt) = (self.y[7], self.y[9]);
        let speed = (self.y[4] * self.y[4] + self.y[5] * self.y[5] + self.y[6] * self.y[6]).sqrt();
        let lat_max = MAX_LAT_DEG.to_radians();
        let message = if !(-lat_max..=lat_max).contains(&lat) {
            format!(
                "latitude {:.6}°, beyond ±{MAX_LAT_DEG}° (the navigation frame is singular at the poles)",
                lat.to_degrees()
            )
        } else if !(HEIGHT_M.start() - DOMAIN_SLACK_M..=HEIGHT_M.end() + DOMAIN_SLACK_M).contains(&alt) {
            format!("height {} m, outside [-1000, 100000] m", num(alt))
        } else if !(0.0..=MAX_SPEED_M_S * (1.0 + 1e-9)).contains(&speed) {
            format!("speed {} m/s, above {} m/s", num(speed), num(MAX_SPEED_M_S))
        } else {
            return Ok(());
        };
        let mut at = format!("at t = {} s the trajectory reaches {message}", num(t_s));
        let i = match self.active.index {
            Some(i) => i,
            None => {
                // A --duration past the last segment: the trajectory cruises on after it.
                at.push_str(" (cruising on after the last segment)");
                self.traj.segments.len().saturating_sub(1)
            }
        };
        if self.traj.segments.is_empty() {
            let origin = self.traj.file.clone();
            return Err(TruthError { origin, index: 0, kind: "cruise", start_s: 0.0, message: at });
        }
        Err(segment_error(&self.traj, i, self.active.start_s, at))
    }

    /// Integrates over offsets `ua..ub` of the interval starting at absolute time `t0`, within
    /// the active segment, with whichever of RK4 (substeps of at most `max_substep_s`) and RK6
    /// (substeps of at most [`RK6_SUBSTEPS`] times that) takes fewer evaluations.
    fn integrate(&mut self, t0: f64, ua: f64, ub: f64) {
        if ub <= ua {
            return;
        }
        // ⌈x⌉ of a non-negative x as ⌊x⌋ + (⌊x⌋ < x): the same count without a libm call
        // (`ceil` is one on baseline x86-64), at least 1 (and saturated, as `ceil(x) as usize`).
        let substeps = |h_max: f64| {
            let x = (ub - ua) / h_max - 1e-9;
            let n = x as usize;
            n.saturating_add(usize::from((n as f64) < x)).max(1)
        };
        let n4 = substeps(self.max_substep_s);
        let n6 = substeps(self.max_substep_s * RK6_SUBSTEPS);
        if 7 * n6 < 4 * n4 {
            let h = (ub - ua) / n6 as f64;
            for i in 0..n6 {
                self.rk6_substep(t0 + ua + h * i as f64, t0 + ua + h * (i + 1) as f64, h);
            }
        } else {
            let h = (ub - ua) / n4 as f64;
            for i in 0..n4 {
                self.rk4_substep(t0 + ua + h * i as f64, t0 + ua + h * (i + 1) as f64, h);
            }
        }
    }

    /// One classical RK4 step of length `h` from `t` to `t_end` (the next step's start time, so
    /// that the two evaluate the command at the same τ).
    fn rk4_substep(&mut self, t: f64, t_end: f64, h: f64) {
        let y = &self.y;
        let k1 = self.deriv(t, y);
        let k2 = self.deriv(t + 0.5 * h, &axpy(y, 0.5 * h, &k1));
        let k3 = self.deriv(t + 0.5 * h, &axpy(y, 0.5 * h, &k2));
        let k4 = self.deriv(t_end, &axpy(y, h, &k3));
        let mut next = *y;
        for j in 0..16 {
            kahan_add(
                &mut next[j],
                &mut self.y_comp[j],
                h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]),
            );
        }
        self.y = next;
    }

    /// One step of Butcher's 7-stage, 6th-order method ([`RK6_A`], [`RK6_B`], [`RK6_C`]) from `t`
    /// to `t_end`, as [`rk4_substep`](Self::rk4_substep).
    fn rk6_substep(&mut self, t: f64, t_end: f64, h: f64) {
        // The stages' derivatives, kept in the generator: each is written before it is read, and
        // a fresh zeroed array per step cost a 896-byte memset.
        for i in 0..7 {
            let mut yi = self.y;
            for (s, a) in RK6_A[i][..i].iter().enumerate() {
                if *a != 0.0 {
                    let ha = h * a;
                    for (y, k) in yi[..READ].iter_mut().zip(&self.rk6_k[s]) {
                        *y += ha * k;
                    }
                }
            }
            let ti = if i == 6 { t_end } else { t + RK6_C[i] * h };
            let d = self.deriv_inlined(ti, &yi);
            self.rk6_k[i] = d;
        }
        let k = &self.rk6_k;
        let mut next = self.y;
        for j in 0..16 {
            let incr = RK6_B[0] * (k[0][j] + k[6][j])
                + RK6_B[2] * (k[2][j] + k[3][j])
                + RK6_B[4] * (k[4][j] + k[5][j]);
            kahan_add(&mut next[j], &mut self.y_comp[j], h * incr);
        }
        self.y = next;
    }

    /// The ODE right-hand side at time `t` (s since start), as a call: RK4 evaluates it in four
    /// places, and with all four inlined the 1 kHz generator measured 10 % slower.
    #[inline(never)]
    fn deriv(&self, t: f64, y: &Y) -> Y {
        self.deriv_inlined(t, y)
    }

    /// [`Self::deriv`], inlined into its caller: RK6's stage loop, which measured 5–10 % faster
    /// at 100 Hz with it.
    #[inline(always)]
    fn deriv_inlined(&self, t: f64, y: &Y) -> Y {
        let q = Quaternion::new(y[0], y[1], y[2], y[3]);
        let c_nb = dcm_of(&q);
        let c_bn: Dcm<Ned, Body> = c_nb.transpose();
        let v_n = Vec3::<Ned>::new(y[4], y[5], y[6]);
        let (lat, h) = (y[7], y[9]);
        // The Earth terms from sin φ, cos φ and 1/(R + h) near the last position (SPEC §2).
        let mut trig = self.lat_trig.get();
        let (sin_lat, cos_lat) = trig.sin_cos(lat);
        self.lat_trig.set(trig);
        let mut radii = self.inv_radii.get();
        let (inv_rm_h, inv_rn_h) = radii.get(lat, h);
        self.inv_radii.set(radii);
        let w_ie = Vec3::<Ned>::new(OMEGA_IE * cos_lat, 0.0, -OMEGA_IE * sin_lat);
        let east_rate = v_n.y() * inv_rn_h;
        let w_en = Vec3::<Ned>::new(east_rate, -v_n.x() * inv_rm_h, -east_rate * (sin_lat / cos_lat));
        let g = Vec3::<Ned>::new(0.0, 0.0, gravity_from_sin(sin_lat, h));

        let (w_nb_b, vdot_n): (Vec3<Body>, Vec3<Ned>) = if self.active.idle {
            (Vec3::zero(), Vec3::zero())
        } else {
            match self.command(t - self.active.start_s) {
                Command::Euler { rates, along_accel_m_s2 } => {
                    let w = body_rates(&q, &c_nb, &rates);
                    let v_b = c_bn * v_n;
                    let vdot_b = Vec3::new(along_accel_m_s2, 0.0, 0.0) + w.cross(&v_b);
                    (w, c_nb * vdot_b)
                }
                Command::Body { rates_rad_s, accel_m_s2 } => (rates_rad_s, c_nb * accel_m_s2),
            }
        };

        let (w_ib_b, f_b) = inverse_mechanization_with((w_ie, w_en, g), c_bn, v_n, w_nb_b, vdot_n);
        // q̇ = ½ q ⊗ [0, ω_nb_b]
        let qd = q * Quaternion::new(0.0, w_nb_b.x(), w_nb_b.y(), w_nb_b.z()) * 0.5;
        let (lat_rad_s, lon_rad_s, alt_m_s) = (v_n.x() * inv_rm_h, east_rate / cos_lat, -v_n.z());
        let [vdot_n, w_ib_b, f_b] = [vdot_n.to_array(), w_ib_b.to_array(), f_b.to_array()];
        [
            qd.w, qd.i, qd.j, qd.k, vdot_n[0], vdot_n[1], vdot_n[2], lat_rad_s, lon_rad_s, alt_m_s,
            w_ib_b[0], w_ib_b[1], w_ib_b[2], f_b[0], f_b[1], f_b[2],
        ]
    }
}

/// C_nb of the RK stage's quaternion `q` as of `q/|q|` (a stage's predicted quaternion is off the
/// unit sphere by up to ~1e-8 in 10 ms steps, so the division by |q|² is needed):
/// `C = I + s (w [u×] + [u×]²)` with `u` the vector part and `s = 2/|q|²`, one division
/// instead of a square root and four.
fn dcm_of(q: &Quaternion<f64>) -> Dcm<Body, Ned> {
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    let s = 2.0 / (w * w + x * x + y * y + z * z);
    let (xx, yy, zz) = (s * x * x, s * y * y, s * z * z);
    let (xy, xz, yz) = (s * x * y, s * x * z, s * y * z);
    let (wx, wy, wz) = (s * w * x, s * w * y, s * w * z);
    Dcm::from_matrix(Matrix3::new(
        1.0 - (yy + zz),
        xy - wz,
        xz + wy,
        xy + wz,
        1.0 - (xx + zz),
        yz - wx,
        xz - wy,
        yz + wx,
        1.0 - (xx + yy),
    ))
}

/// cos²θ above which 1/cos θ is finite with room to spare (cos θ > 1e-150).
const MIN_CP2: f64 = 1e-300;

/// Body rates ω_nb_b from Euler angle rates at attitude `q` (its DCM `c_nb`; see
/// [`Euler::body_rates`], SPEC §3), with the sines and cosines of roll and pitch read off the DCM's last row,
/// `[−sin θ, sin φ cos θ, cos φ cos θ]`, instead of from the angles: one square root and one
/// division instead of two inverse and two direct trigonometric calls.
fn body_rates(q: &Quaternion<f64>, c_nb: &Dcm<Body, Ned>, rates: &Euler) -> Vec3<Body> {
    let m = c_nb.matrix();
    let (sr_cp, cr_cp, sp) = (m[(2, 1)], m[(2, 2)], -m[(2, 0)]);
    let cp2 = sr_cp * sr_cp + cr_cp * cr_cp;
    if rates.pitch == 0.0 && cp2 > MIN_CP2 {
        // No pitch rate (a turn, a held climb): the terms of sin φ and cos φ are zeros, whose
        // signs are those of sin φ cos θ and cos φ cos θ (1/cos θ is positive and finite here),
        // so the square root and the division on the stage's critical path are left out with
        // the same bits.
        return Vec3::new(
            rates.roll - rates.yaw * sp,
            rates.pitch * cr_cp + rates.yaw * sr_cp,
            -rates.pitch * sr_cp + rates.yaw * cr_cp,
        );
    }
    let cp = cp2.sqrt();
    if cp == 0.0 {
        // Pitched up or down vertically: the roll is undefined; the angles' convention decides.
        let att: Attitude = Rotation::from_unit_quaternion(UnitQuaternion::from_quaternion(*q));
        let (roll, pitch) = att.roll_pitch();
        return Euler::new(roll, pitch, 0.0).body_rates(rates);
    }
    let inv_cp = 1.0 / cp;
    let (sr, cr) = (sr_cp * inv_cp, cr_cp * inv_cp);
    Vec3::new(
        rates.roll - rates.yaw * sp,
        rates.pitch * cr + rates.yaw * sr_cp,
        -rates.pitch * sr + rates.yaw * cr_cp,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rates of [`body_rates`]'s general path: the square root and the division.
    fn with_cos_pitch(c_nb: &Dcm<Body, Ned>, rates: &Euler) -> [u64; 3] {
        let m = c_nb.matrix();
        let (sr_cp, cr_cp, sp) = (m[(2, 1)], m[(2, 2)], -m[(2, 0)]);
        let inv_cp = 1.0 / (sr_cp * sr_cp + cr_cp * cr_cp).sqrt();
        let (sr, cr) = (sr_cp * inv_cp, cr_cp * inv_cp);
        [
            rates.roll - rates.yaw * sp,
            rates.pitch * cr + rates.yaw * sr_cp,
            -rates.pitch * sr + rates.yaw * cr_cp,
        ]
        .map(f64::to_bits)
    }

    #[test]
    fn body_rates_without_a_pitch_rate_have_the_bits_of_the_general_path() {
        let mut checked = 0;
        for i in 0..24 {
            for j in 0..12 {
                // Rolls all round (cos φ of both signs), pitches short of vertical.
                let (roll, pitch, yaw) = (-3.1 + 0.27 * i as f64, -1.5 + 0.27 * j as f64, 0.3 * j as f64);
                let q = *Attitude::from_euler(Euler::new(roll, pitch, yaw)).quaternion().quaternion();
                let c_nb = dcm_of(&q);
                for (p, r, y) in [
                    (0.0, 0.1, 0.05),
                    (-0.0, 0.1, 0.05),
                    (0.0, 0.0, 0.0),
                    (-0.0, -0.0, -0.0),
                    (0.0, -0.2, 0.0),
                ] {
                    let rates = Euler::new(r, p, y);
                    let got = body_rates(&q, &c_nb, &rates).to_array().map(f64::to_bits);
                    assert_eq!(
                        got,
                        with_cos_pitch(&c_nb, &rates),
                        "roll {roll}, pitch {pitch}, rates {r} {p} {y}"
                    );
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 24 * 12 * 5);
    }
}
