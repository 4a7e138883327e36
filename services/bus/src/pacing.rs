//! Real-time pacing of a source: sample k goes out at `start + t_k / speed` on CLOCK_MONOTONIC,
//! an absolute deadline, so sleep overshoot never accumulates into drift. A sample that is late
//! goes out at once and counts as late; no sample is ever skipped.
//!
//! The wait sleeps (absolute `clock_nanosleep`) until `spin` before the deadline, then polls
//! the clock: a VM's timer wake-up is tens of µs late, the poll is not.

use std::time::Duration;

/// The longest sleep of a wait: how soon a paced source sees a stop request.
pub const MAX_SLEEP: Duration = Duration::from_millis(10);

/// Where the pacer reads the time and waits.
pub trait Clock {
    fn now_ns(&self) -> u64;
    /// Sleeps until about `deadline_ns` (may return early).
    fn sleep_until(&self, deadline_ns: u64);
}

/// CLOCK_MONOTONIC.
#[derive(Debug, Clone, Copy, Default)]
pub struct Monotonic;

impl Clock for Monotonic {
    fn now_ns(&self) -> u64 {
        crate::mono_ns()
    }

    fn sleep_until(&self, deadline_ns: u64) {
        let ts = libc::timespec {
            tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
        };
        // SAFETY: a valid absolute timespec on CLOCK_MONOTONIC; an interruption returns early,
        // which the caller's loop handles.
        unsafe {
            libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, core::ptr::null_mut())
        };
    }
}

/// The schedule of a real-time source.
#[derive(Debug, Clone)]
pub struct Pacer<C: Clock = Monotonic> {
    clock: C,
    start_ns: u64,
    speed: f64,
    spin_ns: u64,
}

impl<C: Clock> Pacer<C> {
    /// Simulation time 0 is due at `start_ns`; `speed` 1 is real time, 2 twice as fast.
    pub fn new(clock: C, start_ns: u64, speed: f64, spin: Duration) -> Self {
        Self { clock, start_ns, speed, spin_ns: spin.as_nanos() as u64 }
    }

    /// When the sample of simulation time `sim_ns` is due.
    pub fn deadline_ns(&self, sim_ns: i64) -> u64 {
        self.start_ns + (sim_ns.max(0) as f64 / self.speed).round() as u64
    }

    /// Waits for the deadline of `sim_ns` (returns at once if it has passed) and returns
    /// (deadline, now); `None` when a stop was requested while waiting. Sleeps at most
    /// [`MAX_SLEEP`] at a time, so that a stop is seen within that, whatever the rate.
    pub fn wait(&self, sim_ns: i64) -> Option<(u64, u64)> {
        let deadline = self.deadline_ns(sim_ns);
        loop {
            let now = self.clock.now_ns();
            if now >= deadline {
                return Some((deadline, now));
            }
            if crate::stop_requested() {
                return None;
            }
            if deadline - now > self.spin_ns {
                self.clock.sleep_until((deadline - self.spin_ns).min(now + MAX_SLEEP.as_nanos() as u64));
            } else {
                core::hint::spin_loop();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    /// A clock that advances only when slept on, plus scripted stalls.
    struct FakeClock {
        now: Cell<u64>,
        stall_at: u64,
        stall_ns: u64,
    }

    impl Clock for FakeClock {
        fn now_ns(&self) -> u64 {
            // Every read costs 100 ns.
            let n = self.now.get() + 100;
            self.now.set(n);
            n
        }
        fn sleep_until(&self, deadline_ns: u64) {
            let mut t = deadline_ns.max(self.now.get());
            if (deadline_ns..deadline_ns + 1_000_000).contains(&self.stall_at) {
                t += self.stall_ns;
            }
            self.now.set(t);
        }
    }

    #[test]
    fn pacing_never_skips_and_late_samples_go_out_at_once() {
        // 1 kHz; around 0.5 s the process stalls for 5.5 periods.
        let clock = FakeClock { now: Cell::new(0), stall_at: 500_000_000, stall_ns: 5_500_000 };
        let pacer = Pacer::new(clock, 1_000, 1.0, Duration::from_micros(50));
        let mut published = Vec::new();
        for k in 0..1000i64 {
            let (deadline, now) = pacer.wait(k * 1_000_000).expect("no stop requested");
            assert!(now >= deadline, "sample {k} left before its deadline");
            published.push((k, deadline, now));
        }
        // Every sample went out, in order.
        assert_eq!(published.len(), 1000);
        assert!(published.windows(2).all(|w| w[1].2 >= w[0].2));
        // Those that fell into the stall went out late, right after it, one after another.
        let late: Vec<_> = published.iter().filter(|(_, d, n)| n - d >= 1_000_000).collect();
        assert!((4..=6).contains(&late.len()), "{late:?}");
        for w in late.windows(2) {
            assert!(w[1].2 - w[0].2 < 1_000, "late samples wait for nothing: {w:?}");
        }
        // After the stall the schedule is the original one: no drift.
        let (_, d, n) = published[900];
        assert_eq!(d, 1_000 + 900_000_000);
        assert!(n - d < 1_000);
    }

    #[test]
    fn deadlines_scale_with_the_speed() {
        let p = Pacer::new(Monotonic, 1_000_000, 4.0, Duration::ZERO);
        assert_eq!(p.deadline_ns(4_000_000), 2_000_000);
        assert_eq!(p.deadline_ns(0), 1_000_000);
    }
}
