//! Smooth command profiles of the motion segments: what each segment commands as a function of
//! time since its start, and the laws that turn those commands into body rates and acceleration.

use strapsim_nav::frame::{Body, Euler, Vec3};

use strapsim_config::num;

use crate::config::{MAX_BANK_DEG, MAX_DURATION_S, MAX_SPEED_M_S, Motion, SpeedChange};

/// Quintic smootherstep s(x) = x³(10 − 15x + 6x²) on [0, 1]: s, s′ and s″ vanish at both ends
/// except s = 1 at x = 1, so a profile built from it has continuous rate and acceleration.
pub fn smootherstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
}

/// ds/dx of [`smootherstep`]: 30x²(1 − x)².
pub fn smootherstep_rate(x: f64) -> f64 {
    if !(0.0..=1.0).contains(&x) {
        return 0.0;
    }
    let u = x * (1.0 - x);
    30.0 * u * u
}

/// One piece of a channel: from `from` at `t0` to `to` at `t1` along a smootherstep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece {
    t0: f64,
    t1: f64,
    from: f64,
    to: f64,
    /// (to − from)/(t1 − t0), the factor of [`Piece::rate`], divided once: the same bits as
    /// dividing at each call, one division fewer per command.
    slope: f64,
}

impl Piece {
    pub fn new(t0: f64, t1: f64, from: f64, to: f64) -> Self {
        Piece { t0, t1, from, to, slope: (to - from) / (t1 - t0) }
    }
    fn x(&self, tau: f64) -> f64 {
        (tau - self.t0) / (self.t1 - self.t0)
    }
    pub fn value(&self, tau: f64) -> f64 {
        self.from + (self.to - self.from) * smootherstep(self.x(tau))
    }
    pub fn rate(&self, tau: f64) -> f64 {
        self.slope * smootherstep_rate(self.x(tau))
    }
}

/// A commanded quantity over a segment: contiguous pieces; constant outside them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Channel(pub Vec<Piece>);

impl Channel {
    pub fn ramp(duration: f64, from: f64, to: f64) -> Self {
        if from == to { Channel(Vec::new()) } else { Channel(vec![Piece::new(0.0, duration, from, to)]) }
    }

    fn piece(&self, tau: f64) -> Option<&Piece> {
        self.0.iter().find(|p| tau >= p.t0 && tau <= p.t1)
    }

    pub fn value(&self, tau: f64) -> f64 {
        match self.piece(tau) {
            Some(p) => p.value(tau),
            None => match self.0.first() {
                Some(first) if tau < first.t0 => first.from,
                _ => self.0.last().map_or(0.0, |p| p.to),
            },
        }
    }

    pub fn rate(&self, tau: f64) -> f64 {
        self.piece(tau).map_or(0.0, |p| p.rate(tau))
    }

    pub fn is_constant(&self) -> bool {
        self.0.iter().all(|p| p.from == p.to)
    }
}

/// How the yaw angle moves.
#[derive(Debug, Clone, PartialEq)]
pub enum Yaw {
    /// As the channel commands.
    Channel(Channel),
    /// Coordinated turn: ψ̇ = (g/V) · tan(roll(τ)), roll from the segment's roll channel.
    Coordinated { g_over_v: f64 },
}

/// The command law of one segment.
#[derive(Debug, Clone, PartialEq)]
pub enum Law {
    /// Euler-angle rates and along-body-x acceleration; velocity is carried with the body.
    Euler { roll: Channel, pitch: Channel, yaw: Yaw, speed: Channel },
    /// Body rates (w.r.t. NED) and body-axis acceleration, scaled by a smooth on/off window.
    Body { rates_rad_s: Vec3<Body>, accel_m_s2: Vec3<Body>, ramp_s: f64, duration_s: f64 },
}

/// The tangent of the last angle it was asked for.
#[derive(Debug, Clone, Copy, Default)]
pub struct TanCache {
    /// The angle's bits and its tangent.
    last: Option<(u64, f64)>,
}

impl TanCache {
    /// `x.tan()`, from the cache if `x` has the bits of the last angle.
    #[inline]
    pub fn of(&mut self, x: f64) -> f64 {
        match self.last {
            Some((bits, t)) if bits == x.to_bits() => t,
            _ => {
                let t = x.tan();
                self.last = Some((x.to_bits(), t));
                t
            }
        }
    }
}

/// What the commands of one instant are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Euler angle rates and along-x acceleration (velocity carried with the body).
    Euler { rates: Euler, along_accel_m_s2: f64 },
    /// Body rates ω_nb_b and kinematic acceleration resolved in body axes.
    Body { rates_rad_s: Vec3<Body>, accel_m_s2: Vec3<Body> },
}

impl Law {
    pub fn cruise() -> Law {
        Law::Euler {
            roll: Channel::default(),
            pitch: Channel::default(),
            yaw: Yaw::Channel(Channel::default()),
            speed: Channel::default(),
        }
    }

    pub fn command(&self, tau: f64) -> Command {
        self.command_with(tau, &mut TanCache::default())
    }

    /// [`Law::command`], taking the tangent of a coordinated turn's roll from `tan` when the
    /// roll is the one it was last taken of (the whole steady part of a turn): the same value.
    /// Inlined into the generator's command cache: called, it returned its command through
    /// memory, and the loads of it after the call were among the generator's hottest
    /// instructions (`perf annotate`); inlined, the 100 Hz generator is 6 % faster.
    #[inline]
    pub fn command_with(&self, tau: f64, tan: &mut TanCache) -> Command {
        match self {
            Law::Euler { roll, pitch, yaw, speed } => {
                let yaw_rate = match yaw {
                    Yaw::Channel(c) => c.rate(tau),
                    Yaw::Coordinated { g_over_v } => g_over_v * tan.of(roll.value(tau)),
                };
                Command::Euler {
                    rates: Euler::new(roll.rate(tau), pitch.rate(tau), yaw_rate),
                    along_accel_m_s2: speed.rate(tau),
                }
            }
            Law::Body { rates_rad_s, accel_m_s2, ramp_s, duration_s } => {
                let w = window(tau, *ramp_s, *duration_s);
                Command::Body { rates_rad_s: *rates_rad_s * w, accel_m_s2: *accel_m_s2 * w }
            }
        }
    }

    /// Times (since the segment start) where the command's derivatives jump: the ends of its
    /// pieces. The integrator never steps across one, so that RK4 and RK6 keep their order.
    pub fn breakpoints(&self) -> Vec<f64> {
        match self {
            Law::Euler { roll, pitch, yaw, speed } => {
                let mut b: Vec<f64> = [roll, pitch, speed]
                    .into_iter()
                    .chain(match yaw {
                        Yaw::Channel(c) => Some(c),
                        Yaw::Coordinated { .. } => None,
                    })
                    .flat_map(|c| c.0.iter().flat_map(|p| [p.t0, p.t1]))
                    .collect();
                b.sort_by(f64::total_cmp);
                b.dedup();
                b
            }
            Law::Body { ramp_s, duration_s, .. } => vec![*ramp_s, duration_s - ramp_s],
        }
    }

    /// Whether the law commands nothing at all (a cruise): lets the integrator skip work.
    pub fn is_idle(&self) -> bool {
        match self {
            Law::Euler { roll, pitch, yaw: Yaw::Channel(y), speed } => {
                roll.is_constant() && pitch.is_constant() && y.is_constant() && speed.is_constant()
            }
            Law::Euler { .. } => false,
            Law::Body { rates_rad_s, accel_m_s2, .. } => {
                rates_rad_s.norm() == 0.0 && accel_m_s2.norm() == 0.0
            }
        }
    }
}

/// Smooth on/off window: 0 → 1 over `ramp`, 1, 1 → 0 over the last `ramp` of `duration`.
fn window(tau: f64, ramp: f64, duration: f64) -> f64 {
    if tau < ramp {
        smootherstep(tau / ramp)
    } else if tau > duration - ramp {
        smootherstep((duration - tau) / ramp)
    } else {
        1.0
    }
}

/// 20-point Gauss–Legendre quadrature of `f` over [a, b].
pub fn gauss_legendre(a: f64, b: f64, f: impl Fn(f64) -> f64) -> f64 {
    const X: [f64; 10] = [
        0.076_526_521_133_497_33,
        0.227_785_851_141_645_08,
        0.373_706_088_715_419_56,
        0.510_867_001_950_827_1,
        0.636_053_680_726_515,
        0.746_331_906_460_150_8,
        0.839_116_971_822_218_8,
        0.912_234_428_251_326,
        0.963_971_927_277_913_8,
        0.993_128_599_185_094_9,
    ];
    const W: [f64; 10] = [
        0.152_753_387_130_725_85,
        0.149_172_986_472_603_75,
        0.142_096_109_318_382_05,
        0.131_688_638_449_176_63,
        0.118_194_531_961_518_42,
        0.101_930_119_817_240_44,
        0.083_276_741_576_704_75,
        0.062_672_048_334_109_06,
        0.040_601_429_800_386_94,
        0.017_614_007_139_152_12,
    ];
    let (m, h) = (0.5 * (a + b), 0.5 * (b - a));
    h * X.iter().zip(W).map(|(x, w)| w * (f(m - h * x) + f(m + h * x))).sum::<f64>()
}

/// The kinematic quantities a segment's profile depends on, at its start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Speed along body x, m/s.
    pub speed_x_m_s: f64,
    /// |v_n|, m/s.
    pub speed_m_s: f64,
    pub euler: Euler,
    /// Local gravity, m/s².
    pub gravity_m_s2: f64,
}

/// Why a segment cannot be flown from the state it starts in.
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileError(pub String);

/// Minimum speed for turns and climbs.
pub const MIN_SPEED_M_S: f64 = 0.5;

/// Builds the law and duration of `m` for a start in state `k`.
pub fn compile(m: &Motion, k: &Kinematics) -> Result<(Law, f64), ProfileError> {
    Ok(match *m {
        Motion::Cruise { duration_s } => (Law::cruise(), duration_s),
        Motion::Accelerate { duration_s, speed } => {
            let v1 = match speed {
                SpeedChange::By(dv) => k.speed_x_m_s + dv,
                SpeedChange::To(v) => v,
            };
            if v1 < 0.0 {
                return Err(ProfileError(format!(
                    "the speed would end at {v1:.3} m/s (it starts at {:.3} m/s); speeds are ≥ 0",
                    k.speed_x_m_s
                )));
            }
            if v1 > MAX_SPEED_M_S {
                return Err(ProfileError(format!(
                    "the speed would end at {v1:.3} m/s (it starts at {:.3} m/s); speeds are at most {} m/s",
                    k.speed_x_m_s,
                    num(MAX_SPEED_M_S)
                )));
            }
            let law = Law::Euler {
                roll: Channel::default(),
                pitch: Channel::default(),
                yaw: Yaw::Channel(Channel::default()),
                speed: Channel::ramp(duration_s, k.speed_x_m_s, v1),
            };
            (law, duration_s)
        }
        Motion::Turn { heading_change_rad, bank_rad, roll_time_s } => {
            if k.euler.roll.abs() > 1e-6 {
                return Err(ProfileError(format!(
                    "a coordinated turn starts wings level, but roll is {:.4}°",
                    k.euler.roll.to_degrees()
                )));
            }
            if k.speed_m_s < MIN_SPEED_M_S {
                return Err(ProfileError(format!(
                    "a coordinated turn needs a speed of at least {MIN_SPEED_M_S} m/s, the vehicle has {:.3} m/s",
                    k.speed_m_s
                )));
            }
            debug_assert!(bank_rad.to_degrees() <= MAX_BANK_DEG);
            let bank = bank_rad.copysign(heading_change_rad);
            let g_over_v = k.gravity_m_s2 / k.speed_m_s;
            let ramp_heading =
                gauss_legendre(0.0, roll_time_s, |t| g_over_v * (bank * smootherstep(t / roll_time_s)).tan());
            let rate = g_over_v * bank.tan();
            let hold = (heading_change_rad - 2.0 * ramp_heading) / rate;
            if hold < 0.0 {
                return Err(ProfileError(format!(
                    "rolling in and out over {roll_time_s} s at {:.1}° bank already turns {:.2}°, more than the {:.2}° asked; \
                     lower bank_deg or roll_time_s",
                    bank_rad.to_degrees(),
                    (2.0 * ramp_heading).to_degrees().abs(),
                    heading_change_rad.to_degrees().abs()
                )));
            }
            let (t1, t2, t3) = (roll_time_s, roll_time_s + hold, 2.0 * roll_time_s + hold);
            if !(0.0..=MAX_DURATION_S).contains(&t3) {
                return Err(ProfileError(format!(
                    "turning {:.2}° at {:.1}° bank and {:.3} m/s would take {} s, longer than the longest segment \
                     ({} s); raise bank_deg",
                    heading_change_rad.to_degrees().abs(),
                    bank_rad.to_degrees(),
                    k.speed_m_s,
                    num(t3),
                    num(MAX_DURATION_S)
                )));
            }
            let roll = Channel(vec![
                Piece::new(0.0, t1, 0.0, bank),
                Piece::new(t1, t2, bank, bank),
                Piece::new(t2, t3, bank, 0.0),
            ]);
            (
                Law::Euler {
                    roll,
                    pitch: Channel::default(),
                    yaw: Yaw::Coordinated { g_over_v },
                    speed: Channel::default(),
                },
                t3,
            )
        }
        Motion::Climb { altitude_change_m, pitch_rad, pitch_time_s } => {
            if k.speed_m_s < MIN_SPEED_M_S {
                return Err(ProfileError(format!(
                    "a climb needs a speed of at least {MIN_SPEED_M_S} m/s, the vehicle has {:.3} m/s",
                    k.speed_m_s
                )));
            }
            let (v, p0) = (k.speed_m_s, k.euler.pitch);
            let pc = pitch_rad.copysign(altitude_change_m);
            let ramp_alt = gauss_legendre(0.0, pitch_time_s, |t| {
                v * (p0 + (pc - p0) * smootherstep(t / pitch_time_s)).sin()
            });
            let hold = (altitude_change_m - 2.0 * ramp_alt) / (v * pc.sin());
            if hold < 0.0 {
                return Err(ProfileError(format!(
                    "pitching to {:.1}° and back over 2 × {pitch_time_s} s already changes the altitude by {:.1} m, \
                     more than the {altitude_change_m} m asked; lower pitch_deg or pitch_time_s",
                    pc.to_degrees(),
                    2.0 * ramp_alt
                )));
            }
            let (t1, t2, t3) = (pitch_time_s, pitch_time_s + hold, 2.0 * pitch_time_s + hold);
            if !(0.0..=MAX_DURATION_S).contains(&t3) {
                return Err(ProfileError(format!(
                    "climbing {altitude_change_m} m at {:.1}° pitch and {v:.3} m/s would take {} s, longer than the \
                     longest segment ({} s); raise pitch_deg",
                    pc.to_degrees().abs(),
                    num(t3),
                    num(MAX_DURATION_S)
                )));
            }
            let pitch = Channel(vec![
                Piece::new(0.0, t1, p0, pc),
                Piece::new(t1, t2, pc, pc),
                Piece::new(t2, t3, pc, p0),
            ]);
            (
                Law::Euler {
                    roll: Channel::default(),
                    pitch,
                    yaw: Yaw::Channel(Channel::default()),
                    speed: Channel::default(),
                },
                t3,
            )
        }
        Motion::Attitude { duration_s, change } => {
            let e = k.euler;
            let law = Law::Euler {
                roll: Channel::ramp(duration_s, e.roll, e.roll + change.roll),
                pitch: Channel::ramp(duration_s, e.pitch, e.pitch + change.pitch),
                yaw: Yaw::Channel(Channel::ramp(duration_s, e.yaw, e.yaw + change.yaw)),
                speed: Channel::default(),
            };
            (law, duration_s)
        }
        Motion::Body { duration_s, rates_rad_s, accel_m_s2, ramp_s } => (
            Law::Body {
                rates_rad_s: Vec3::from_array(rates_rad_s),
                accel_m_s2: Vec3::from_array(accel_m_s2),
                ramp_s,
                duration_s,
            },
            duration_s,
        ),
    })
}

/// The kinematics at the end of a segment, predicted from its commands (exact for every kind
/// but `body`, whose rates and accelerations are applied as if the Euler angles and speed moved
/// by their integrals).
pub fn predict_end(m: &Motion, k: &Kinematics, duration_s: f64) -> Kinematics {
    let mut out = *k;
    match *m {
        Motion::Cruise { .. } | Motion::Climb { .. } => {}
        Motion::Accelerate { speed, .. } => {
            let v1 = match speed {
                SpeedChange::By(dv) => k.speed_x_m_s + dv,
                SpeedChange::To(v) => v,
            };
            out.speed_m_s = (k.speed_m_s + (v1 - k.speed_x_m_s)).max(0.0);
            out.speed_x_m_s = v1;
        }
        Motion::Turn { heading_change_rad, .. } => out.euler.yaw += heading_change_rad,
        Motion::Attitude { change, .. } => {
            out.euler.roll += change.roll;
            out.euler.pitch += change.pitch;
            out.euler.yaw += change.yaw;
        }
        Motion::Body { rates_rad_s, accel_m_s2, ramp_s, .. } => {
            let t = duration_s - ramp_s;
            out.euler.roll += rates_rad_s[0] * t;
            out.euler.pitch += rates_rad_s[1] * t;
            out.euler.yaw += rates_rad_s[2] * t;
            out.speed_x_m_s = (k.speed_x_m_s + accel_m_s2[0] * t).max(0.0);
            out.speed_m_s = (k.speed_m_s + accel_m_s2[0] * t).max(0.0);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smootherstep_has_continuous_rate_and_acceleration_at_its_ends() {
        assert_eq!(smootherstep(0.0), 0.0);
        assert_eq!(smootherstep(1.0), 1.0);
        assert_eq!(smootherstep_rate(0.0), 0.0);
        assert_eq!(smootherstep_rate(1.0), 0.0);
        let h = 1e-6;
        let acc = |x: f64| (smootherstep_rate(x + h) - smootherstep_rate(x - h)) / (2.0 * h);
        assert!(acc(h).abs() < 1e-4 && acc(1.0 - h).abs() < 1e-4);
        // The rate integrates to the step.
        assert!((gauss_legendre(0.0, 1.0, smootherstep_rate) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn gauss_legendre_integrates_polynomials_of_degree_39_exactly() {
        let got = gauss_legendre(0.0, 2.0, |x| x.powi(39));
        let want = 2f64.powi(40) / 40.0;
        assert!(((got - want) / want).abs() < 1e-13);
        assert!((gauss_legendre(0.0, std::f64::consts::PI, f64::sin) - 2.0).abs() < 1e-14);
    }

    /// The cached tangent gives the commands of the uncached law, bit for bit, through a turn's
    /// roll-in, steady bank and roll-out, with times repeated and revisited as the RK stages do.
    #[test]
    fn commands_with_the_tangent_cache_are_those_without() {
        let k =
            Kinematics { speed_x_m_s: 100.0, speed_m_s: 100.0, euler: Euler::default(), gravity_m_s2: 9.8 };
        let m = Motion::Turn {
            heading_change_rad: 90f64.to_radians(),
            bank_rad: 30f64.to_radians(),
            roll_time_s: 2.0,
        };
        let (law, d) = compile(&m, &k).unwrap();
        let mut cache = TanCache::default();
        let (mut hits, mut steps) = (0, 0);
        let mut tau = 0.0;
        while tau < d {
            for node in [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0 / 3.0, 0.5, 0.5, 1.0] {
                let t = tau + node * 0.01;
                let before = cache;
                let (got, want) = (law.command_with(t, &mut cache), law.command(t));
                // Debug shows each value's shortest round-trip digits (and a zero's sign).
                assert_eq!(format!("{got:?}"), format!("{want:?}"), "τ = {t}");
                hits += usize::from(before.last == cache.last);
                steps += 1;
            }
            tau += 0.01;
        }
        // The steady bank (most of the turn) reuses the tangent.
        assert!(hits > steps / 2, "{hits} of {steps}");
    }

    #[test]
    fn turn_profile_changes_heading_by_exactly_the_requested_amount() {
        let k =
            Kinematics { speed_x_m_s: 100.0, speed_m_s: 100.0, euler: Euler::default(), gravity_m_s2: 9.8 };
        let m = Motion::Turn {
            heading_change_rad: 180f64.to_radians(),
            bank_rad: 25f64.to_radians(),
            roll_time_s: 3.0,
        };
        let (law, d) = compile(&m, &k).unwrap();
        let Law::Euler { roll, yaw: Yaw::Coordinated { g_over_v }, .. } = &law else { panic!("not a turn") };
        let mut total = 0.0;
        for p in &roll.0 {
            total += gauss_legendre(p.t0, p.t1, |t| g_over_v * roll.value(t).tan());
        }
        assert!((total - std::f64::consts::PI).abs() < 1e-12, "{total}");
        assert!(d > 6.0);
        let too_small = Motion::Turn {
            heading_change_rad: 1f64.to_radians(),
            bank_rad: 25f64.to_radians(),
            roll_time_s: 3.0,
        };
        assert!(compile(&too_small, &k).is_err());
    }
}
