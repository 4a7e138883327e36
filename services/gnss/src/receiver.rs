//! The receiver: its schedule ([`Schedule`]) and its error model ([`Receiver`], the `gnss`
//! stage: truth → gnss).
//!
//! # Fix model (SPEC §9)
//!
//! At epoch k (valid time `t_k = k/rate`, on the truth sample grid):
//!
//! - antenna position `r_a = r_b + C_nb l_a`, plus `δr = w + m` in NED metres, applied to the
//!   geodetic position with the radii of curvature at the vehicle (`Δφ = δN/(R_M+h)`,
//!   `Δλ = δE/((R_N+h) cos φ)`, `Δh = −δD`); `w` white (σ_h per horizontal axis, σ_v
//!   vertical), `m` a first-order Gauss–Markov process per axis, exactly discretised over the
//!   epoch period T: `m_{k+1} = e^{−T/τ} m_k + σ_m √(1 − e^{−2T/τ}) ξ`, started stationary;
//! - antenna velocity `v_a = v_n + C_nb (ω_nb_b × l_a)` plus white noise, where `ω_nb_b` is the
//!   body rate w.r.t. NED over the truth interval that ends at `t_k` (the rotation vector of
//!   `C_nb(t_{k−1})ᵀ C_nb(t_k)` over Δt; its error, O(Δt ω̇), is below 1 mm/s for a 1 m arm at
//!   100 Hz);
//! - the reported 1σ: `√(σ² + σ_m²)` per axis for the position, σ_vel for the velocity.
//!
//! Outages (valid time inside a window) and dropouts (each epoch lost with probability p) give a
//! "no fix" sample: the receiver publishes one sample per epoch whatever happens, so the
//! schedule of the topic is known in advance (see [`Schedule`]), and its error processes and
//! random streams advance every epoch, so an outage or a dropout never changes another fix.
//!
//! # Latency
//!
//! A fix valid at `t_k` is published with the first truth sample at or after `t_k + latency`
//! and stamped with that sample's time (the header's `sim_time_ns`; `valid_time_ns` = `t_k`).
//!
//! # Random streams
//!
//! One xoshiro256++ stream per (seed, term, axis) (white position, Gauss–Markov, velocity per
//! axis, and the dropout draw), keyed with SplitMix64 under a domain of their own, so the
//! receiver's variates never coincide with the IMU's or the filter's.
//!
//! Not modelled: satellite geometry (DOP changes), multipath bursts, cycle slips, receiver clock
//! and time-tag errors, RTK float/fix transitions; the satellite count is the configured one.

use std::collections::VecDeque;

use strapsim_imu::rng::{Xoshiro256pp, mix64};
use strapsim_nav::earth::EarthFrame;
use strapsim_nav::{Attitude, Body, Ned, Vec3};
use strapsim_protocol::{GnssSample, SampleHeader, Stage, StageError, TruthSample, fix, ns_to_s};

use crate::config::GnssConfig;

/// Domain separator of the receiver's random streams ("GNSSRCV1").
const DOMAIN: u64 = 0x474e_5353_5243_5631;

/// Why a receiver cannot be built or stepped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GnssError {
    #[error(
        "gnss.rate_hz: {rate_hz} Hz does not divide the truth sample rate {truth_rate_hz} Hz into whole samples \
         (fixes are taken at truth samples)"
    )]
    Rate { rate_hz: f64, truth_rate_hz: f64 },
    #[error("the truth sample rate must be a finite number > 0 Hz, found {0}")]
    TruthRate(f64),
    #[error(
        "truth sample at t = {time_s} s skips the GNSS epoch at t = {epoch_s} s (truth samples must be on the grid of the rate)"
    )]
    SkippedEpoch { time_s: f64, epoch_s: f64 },
}

/// When the receiver's samples are valid and when they are published, on the truth sample
/// grid `grid(j)` (the time of truth sample j, rounded to the ns as the truth generator does).
///
/// Epoch k is valid at `grid(k·n)`, n = truth rate / receiver rate, and published at
/// `grid(k·n + L)`, L = ⌈latency · truth rate⌉. A consumer that merges the `gnss` topic with
/// others by time can promise the next sample's time from the last one
/// ([`Schedule::next_after`]) instead of waiting for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    truth_rate_hz: f64,
    dt_ns_exact: Option<i64>,
    per_epoch: u64,
    latency_samples: u64,
}

impl Schedule {
    pub fn new(rate_hz: f64, latency_s: f64, truth_rate_hz: f64) -> Result<Self, GnssError> {
        if !(truth_rate_hz.is_finite() && truth_rate_hz > 0.0) {
            return Err(GnssError::TruthRate(truth_rate_hz));
        }
        let n = (truth_rate_hz / rate_hz).round();
        if !(n >= 1.0 && (n * rate_hz - truth_rate_hz).abs() <= 1e-9 * truth_rate_hz) {
            return Err(GnssError::Rate { rate_hz, truth_rate_hz });
        }
        let period_ns = 1e9 / truth_rate_hz;
        Ok(Schedule {
            truth_rate_hz,
            dt_ns_exact: (period_ns.fract() == 0.0).then_some(period_ns as i64),
            per_epoch: n as u64,
            latency_samples: (latency_s * truth_rate_hz - 1e-9).ceil().max(0.0) as u64,
        })
    }

    fn grid(&self, j: u64) -> i64 {
        match self.dt_ns_exact {
            Some(dt) => j as i64 * dt,
            None => (j as f64 * 1e9 / self.truth_rate_hz).round() as i64,
        }
    }

    /// Valid time of epoch k, ns.
    pub fn valid_ns(&self, k: u64) -> i64 {
        self.grid(k * self.per_epoch)
    }

    /// Publish time of epoch k, ns.
    pub fn publish_ns(&self, k: u64) -> i64 {
        self.grid(k * self.per_epoch + self.latency_samples)
    }

    /// The latency as published, s (rounded up to the truth grid).
    pub fn latency_ns(&self) -> i64 {
        self.grid(self.latency_samples)
    }

    /// Truth samples per epoch.
    pub fn samples_per_epoch(&self) -> u64 {
        self.per_epoch
    }

    /// Whether a sample is published at `t_ns`.
    pub fn publishes_at(&self, t_ns: i64) -> bool {
        let j = (t_ns as f64 * self.truth_rate_hz / 1e9).round();
        if j < 0.0 {
            return false;
        }
        let j = j as u64;
        self.grid(j) == t_ns
            && j >= self.latency_samples
            && (j - self.latency_samples).is_multiple_of(self.per_epoch)
    }

    /// The publish time of the sample after the one published at `published_ns`.
    pub fn next_after(&self, published_ns: i64) -> i64 {
        let j = (published_ns as f64 * self.truth_rate_hz / 1e9).round().max(0.0) as u64;
        let k = j.saturating_sub(self.latency_samples) / self.per_epoch;
        self.publish_ns(k + 1)
    }
}

/// A first-order Gauss–Markov process, exactly discretised over a fixed step.
#[derive(Debug, Clone)]
struct Markov {
    x: f64,
    phi: f64,
    q: f64,
}

impl Markov {
    fn new(sigma: f64, tau_s: f64, step_s: f64, first: f64) -> Self {
        if sigma == 0.0 {
            return Markov { x: 0.0, phi: 0.0, q: 0.0 };
        }
        let phi = libm::exp(-step_s / tau_s);
        Markov { x: sigma * first, phi, q: sigma * libm::sqrt(-libm::expm1(-2.0 * step_s / tau_s)) }
    }

    fn step(&mut self, w: f64) -> f64 {
        let x = self.x;
        self.x = self.phi * x + self.q * w;
        x
    }
}

/// Which term a stream drives (part of the stream keys: never renumber).
#[derive(Debug, Clone, Copy)]
#[repr(u64)]
enum Term {
    White = 1,
    Markov = 2,
    Velocity = 3,
    Dropout = 4,
}

fn stream(seed: u64, term: Term, axis: u64) -> Xoshiro256pp {
    Xoshiro256pp::from_key(mix64(mix64(seed ^ DOMAIN) ^ ((term as u64) << 16 | axis)))
}

/// The GNSS receiver: truth samples in, one [`GnssSample`] per epoch out (published after the
/// latency). Pure and reproducible from its seed.
#[derive(Debug, Clone)]
pub struct Receiver {
    cfg: GnssConfig,
    schedule: Schedule,
    white: [Xoshiro256pp; 3],
    markov_rng: [Xoshiro256pp; 3],
    velocity: [Xoshiro256pp; 3],
    dropout: Xoshiro256pp,
    markov: [Markov; 3],
    next_epoch: u64,
    pending: VecDeque<GnssSample>,
    prev: Option<(i64, Attitude)>,
}

impl Receiver {
    /// A receiver of `cfg` fed with truth samples at `truth_rate_hz`, its streams from `seed`.
    pub fn new(cfg: &GnssConfig, seed: u64, truth_rate_hz: f64) -> Result<Self, GnssError> {
        let schedule = Schedule::new(cfg.rate_hz, cfg.latency_s, truth_rate_hz)?;
        let mut markov_rng: [Xoshiro256pp; 3] =
            core::array::from_fn(|i| stream(seed, Term::Markov, i as u64));
        let step_s = 1.0 / cfg.rate_hz;
        let sigma = [cfg.markov_sigma_h_m, cfg.markov_sigma_h_m, cfg.markov_sigma_v_m];
        let markov = core::array::from_fn(|i| {
            let first = markov_rng[i].normal();
            Markov::new(sigma[i], cfg.markov_tau_s, step_s, first)
        });
        Ok(Receiver {
            cfg: cfg.clone(),
            schedule,
            white: core::array::from_fn(|i| stream(seed, Term::White, i as u64)),
            markov_rng,
            velocity: core::array::from_fn(|i| stream(seed, Term::Velocity, i as u64)),
            dropout: stream(seed, Term::Dropout, 0),
            markov,
            next_epoch: 0,
            pending: VecDeque::new(),
            prev: None,
        })
    }

    pub fn schedule(&self) -> &Schedule {
        &self.schedule
    }

    pub fn config(&self) -> &GnssConfig {
        &self.cfg
    }

    /// The sample of the epoch valid at `truth`'s time, with body rate `omega_nb_b`.
    fn epoch(&mut self, truth: &TruthSample, omega_nb_b: Vec3<Body>, k: u64) -> GnssSample {
        let c = &self.cfg;
        // Every stream advances every epoch, fix or not.
        let w = [self.white[0].normal(), self.white[1].normal(), self.white[2].normal()];
        let m_w = [self.markov_rng[0].normal(), self.markov_rng[1].normal(), self.markov_rng[2].normal()];
        let m: [f64; 3] = core::array::from_fn(|i| self.markov[i].step(m_w[i]));
        let v_w = [self.velocity[0].normal(), self.velocity[1].normal(), self.velocity[2].normal()];
        let lost = self.dropout.uniform() < c.dropout_probability;
        let valid_ns = self.schedule.valid_ns(k);
        let header = SampleHeader::new(k, self.schedule.publish_ns(k));
        if lost || c.in_outage(ns_to_s(valid_ns)) {
            return GnssSample { header, valid_time_ns: valid_ns, ..Default::default() };
        }
        let s = &truth.state;
        let att = Attitude::from_wxyz(s.q_nb);
        let l_b = Vec3::<Body>::from_array(c.lever_arm_m);
        let sig = [c.sigma_h_m, c.sigma_h_m, c.sigma_v_m];
        let err = Vec3::<Ned>::new(sig[0] * w[0] + m[0], sig[1] * w[1] + m[1], sig[2] * w[2] + m[2]);
        let d_n: Vec3<Ned> = att * l_b + err;
        let e = EarthFrame::at(s.lat_rad, s.alt_m);
        let (lat_rad, lon_rad, alt_m) = offset(s.lat_rad, s.lon_rad, s.alt_m, &e, d_n);
        let (vel_ned_m_s, vel_sigma, content) = if c.velocity {
            let vs = c.velocity_sigma_ned_m_s();
            let v_a: Vec3<Ned> = Vec3::from_array(s.vel_ned_m_s) + att * omega_nb_b.cross(&l_b);
            let v = [v_a.x() + vs[0] * v_w[0], v_a.y() + vs[1] * v_w[1], v_a.z() + vs[2] * v_w[2]];
            (v, vs, fix::POSITION | fix::VELOCITY)
        } else {
            ([0.0; 3], [0.0; 3], fix::POSITION)
        };
        GnssSample {
            header,
            valid_time_ns: valid_ns,
            fix_quality: c.quality.code(),
            satellites: c.satellites,
            content,
            reserved: 0,
            lat_rad,
            lon_rad,
            alt_m,
            vel_ned_m_s,
            pos_sigma_ned_m: c.position_sigma_ned_m(),
            vel_sigma_ned_m_s: vel_sigma,
        }
    }
}

/// The geodetic position `d_n` (NED metres) away from (lat, lon, alt), with the radii at the
/// start point (SPEC §9).
pub fn offset(lat_rad: f64, lon_rad: f64, alt_m: f64, e: &EarthFrame, d_n: Vec3<Ned>) -> (f64, f64, f64) {
    (lat_rad + d_n.x() / (e.r_m + alt_m), lon_rad + d_n.y() / ((e.r_n + alt_m) * e.cos_lat), alt_m - d_n.z())
}

/// The body rate w.r.t. NED over the interval from `prev` to `now`, rad/s.
fn body_rate(prev: &Attitude, now: &Attitude, dt_s: f64) -> Vec3<Body> {
    let delta = prev.inverse() * *now;
    Vec3::from_vector(delta.quaternion().scaled_axis() / dt_s)
}

/// The `gnss` stage: one sample per receiver epoch, published after the latency.
impl Stage for Receiver {
    type In = TruthSample;
    type Out = GnssSample;

    fn step(&mut self, truth: &TruthSample, emit: &mut dyn FnMut(GnssSample)) -> Result<(), StageError> {
        let t = truth.header.sim_time_ns;
        let att = Attitude::from_wxyz(truth.state.q_nb);
        let omega = match &self.prev {
            Some((t0, a0)) if t > *t0 => body_rate(a0, &att, ns_to_s(t - t0)),
            _ => Vec3::zero(),
        };
        self.prev = Some((t, att));
        loop {
            let valid = self.schedule.valid_ns(self.next_epoch);
            if valid > t {
                break;
            }
            if valid < t {
                return Err(GnssError::SkippedEpoch { time_s: ns_to_s(t), epoch_s: ns_to_s(valid) }.into());
            }
            let k = self.next_epoch;
            let sample = self.epoch(truth, omega, k);
            self.pending.push_back(sample);
            self.next_epoch += 1;
        }
        while self.pending.front().is_some_and(|p| p.header.sim_time_ns <= t) {
            let mut s = self.pending.pop_front().expect("checked");
            s.header.origin_mono_ns = truth.header.origin_mono_ns;
            emit(s);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use strapsim_nav::Euler;
    use strapsim_protocol::{Driver, NavState, Sample};

    fn truth(k: u64, dt_ns: i64, yaw_rate: f64) -> TruthSample {
        let t = k as i64 * dt_ns;
        let yaw = yaw_rate * ns_to_s(t);
        TruthSample {
            header: SampleHeader::new(k, t),
            state: NavState {
                lat_rad: 0.5,
                lon_rad: 1.0,
                alt_m: 100.0,
                vel_ned_m_s: [10.0, 0.0, 0.0],
                q_nb: Attitude::from_euler(Euler::new(0.0, 0.0, yaw)).to_wxyz(),
            },
        }
    }

    fn run(cfg: &GnssConfig, seed: u64, n: u64, yaw_rate: f64) -> Vec<GnssSample> {
        let mut d = Driver::new(Receiver::new(cfg, seed, 100.0).unwrap());
        let mut out = Vec::new();
        for k in 0..n {
            d.push(&truth(k, 10_000_000, yaw_rate), &mut |o| out.push(o)).unwrap();
        }
        d.push(&TruthSample::end_of_stream(n, (n as i64 - 1) * 10_000_000), &mut |o| out.push(o)).unwrap();
        assert!(out.pop().unwrap().header.is_end_of_stream());
        out
    }

    #[test]
    fn the_schedule_rounds_the_latency_up_to_the_truth_grid_and_promises_the_next_sample() {
        let s = Schedule::new(1.0, 0.105, 100.0).unwrap();
        assert_eq!((s.valid_ns(3), s.publish_ns(3)), (3_000_000_000, 3_110_000_000));
        assert_eq!(s.next_after(3_110_000_000), 4_110_000_000);
        assert_eq!(s.next_after(s.publish_ns(0)), s.publish_ns(1));
        assert!(s.publishes_at(3_110_000_000) && !s.publishes_at(3_100_000_000) && !s.publishes_at(0));
        assert!(Schedule::new(3.0, 0.0, 100.0).is_err());
        assert!(Schedule::new(3.0, 0.0, 300.0).is_ok());
        let e = Schedule::new(7.0, 0.0, 100.0).unwrap_err().to_string();
        assert!(e.starts_with("gnss.rate_hz: 7 Hz does not divide"), "{e}");
    }

    #[test]
    fn a_perfect_receiver_reports_the_antenna_position_and_velocity() {
        let cfg = GnssConfig { lever_arm_m: [1.0, 0.0, -1.0], rate_hz: 10.0, ..GnssConfig::default() };
        let out = run(&cfg, 0, 200, 0.1);
        assert_eq!(out.len(), 20);
        for (k, s) in out.iter().enumerate() {
            assert_eq!(s.header.seq, k as u64);
            assert_eq!(
                (s.valid_time_ns, s.header.sim_time_ns),
                (k as i64 * 100_000_000, k as i64 * 100_000_000)
            );
            let t = truth(10 * k as u64, 10_000_000, 0.1);
            let yaw = 0.1 * ns_to_s(t.header.sim_time_ns);
            let e = EarthFrame::at(0.5, 100.0);
            // 1 m forward at yaw ψ: north cos ψ, east sin ψ; 1 m up.
            let dn = (s.lat_rad - 0.5) * (e.r_m + 100.0);
            let de = (s.lon_rad - 1.0) * (e.r_n + 100.0) * e.cos_lat;
            assert!((dn - yaw.cos()).abs() < 1e-6 && (de - yaw.sin()).abs() < 1e-6, "{dn} {de}");
            assert!((s.alt_m - 101.0).abs() < 1e-9);
            // ω × l = 0.1 z × 1 x = 0.1 y (body), rotated by yaw; none at the first sample.
            if k > 0 {
                assert!((s.vel_ned_m_s[0] - (10.0 - 0.1 * yaw.sin())).abs() < 1e-6, "{:?}", s.vel_ned_m_s);
                assert!((s.vel_ned_m_s[1] - 0.1 * yaw.cos()).abs() < 1e-6, "{:?}", s.vel_ned_m_s);
            }
            assert_eq!(s.content, fix::POSITION | fix::VELOCITY);
        }
    }

    #[test]
    fn errors_have_their_configured_statistics() {
        let cfg = GnssConfig {
            sigma_h_m: 1.0,
            sigma_v_m: 2.0,
            markov_sigma_h_m: 0.5,
            markov_sigma_v_m: 0.5,
            markov_tau_s: 5.0,
            vel_sigma_h_m_s: 0.1,
            vel_sigma_v_m_s: 0.1,
            rate_hz: 10.0,
            ..GnssConfig::default()
        };
        let out = run(&cfg, 5, 2_000_000, 0.0);
        let e = EarthFrame::at(0.5, 100.0);
        let n = out.len() as f64;
        let (mut sn, mut sd, mut sv, mut lag) = (0.0, 0.0, 0.0, 0.0);
        let dn: Vec<f64> = out.iter().map(|s| (s.lat_rad - 0.5) * (e.r_m + 100.0)).collect();
        for (i, s) in out.iter().enumerate() {
            sn += dn[i] * dn[i];
            sd += (s.alt_m - 100.0).powi(2);
            sv += (s.vel_ned_m_s[0] - 10.0).powi(2);
            if i > 0 {
                lag += dn[i] * dn[i - 1];
            }
        }
        // 200 000 fixes (4 000 correlation times): the variances to ~0.5 %, the lag to ~0.008.
        assert!((sn / n / 1.25 - 1.0).abs() < 0.05, "{}", sn / n);
        assert!((sd / n / 4.25 - 1.0).abs() < 0.05, "{}", sd / n);
        assert!((sv / n / 0.01 - 1.0).abs() < 0.05, "{}", sv / n);
        // Lag-1 covariance: only the Gauss–Markov part, σ_m² e^{−T/τ}.
        let want = 0.25 * (-0.1f64 / 5.0).exp();
        assert!((lag / n - want).abs() < 0.05, "{} vs {want}", lag / n);
    }

    #[test]
    fn outages_and_dropouts_publish_no_fix_samples_and_change_no_other_fix() {
        let base = GnssConfig { sigma_h_m: 1.0, rate_hz: 10.0, ..GnssConfig::default() };
        let mut gappy = base.clone();
        gappy.outages = vec![crate::config::Outage { start_s: 2.0, duration_s: 1.0 }];
        gappy.dropout_probability = 0.3;
        let (a, b) = (run(&base, 9, 1000, 0.0), run(&gappy, 9, 1000, 0.0));
        assert_eq!(a.len(), b.len());
        let mut lost = 0;
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.header, y.header);
            if y.fix_quality == fix::NO_FIX {
                assert_eq!((y.content, y.satellites), (0, 0));
                lost += 1;
            } else {
                assert_eq!(x, y);
                assert!(!gappy.in_outage(ns_to_s(y.valid_time_ns)));
            }
        }
        // 10 epochs of outage plus ~30 % of the other 90.
        assert!((25..=50).contains(&lost), "{lost}");
    }

    #[test]
    fn a_fix_is_published_after_its_latency_with_its_valid_time() {
        let cfg = GnssConfig { latency_s: 0.25, ..GnssConfig::default() };
        // Truth until 3.2 s: the fix valid at 3 s would go out at 3.25 s, after the end.
        let out = run(&cfg, 0, 321, 0.0);
        let times: Vec<(i64, i64)> = out.iter().map(|s| (s.valid_time_ns, s.header.sim_time_ns)).collect();
        assert_eq!(times, [(0, 250_000_000), (1_000_000_000, 1_250_000_000), (2_000_000_000, 2_250_000_000)]);
    }

    #[test]
    fn a_truth_stream_off_the_grid_is_an_error() {
        let mut r = Receiver::new(&GnssConfig::default(), 0, 100.0).unwrap();
        r.step(&truth(0, 10_000_000, 0.0), &mut |_| {}).unwrap();
        let e = r.step(&truth(1, 1_500_000_000, 0.0), &mut |_| {}).unwrap_err().to_string();
        assert!(e.contains("skips the GNSS epoch at t = 1 s"), "{e}");
    }
}
