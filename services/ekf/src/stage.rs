//! The `ekf` stage: IMU samples on port 0 and receiver samples on port 1, merged by simulation
//! time (IMU first at equal times, so the filter propagates to t before it updates at t);
//! `nav/aided` on port 0 (the initial state, then one navigation sample per IMU sample) and
//! `ekf/state` on port 1 (one per receiver sample).
//!
//! With the receiver's [`Schedule`] (the scenario's `[gnss]` rate and latency) the stage
//! promises when the next receiver sample comes ([`Stage::horizon_ns`]), so IMU samples flow
//! between epochs without waiting for it; and the navigation sample of an IMU time at which a
//! receiver sample is due is held until that update, so that `nav/aided` at t holds everything
//! known at t. Without a schedule (a receiver of the user's), nothing is promised and every
//! navigation sample goes out before the update of its time.

use strapsim_gnss::Schedule;
use strapsim_protocol::{
    Either, EkfStateSample, GnssSample, ImuSample, NavSample, SampleHeader, Stage, StageError,
};

use crate::filter::Ekf;

/// The filter as a stage of the chain.
#[derive(Debug, Clone)]
pub struct EkfStage {
    ekf: Ekf,
    schedule: Option<Schedule>,
    held: Option<NavSample>,
}

impl EkfStage {
    pub fn new(ekf: Ekf, schedule: Option<Schedule>) -> Self {
        EkfStage { ekf, schedule, held: None }
    }

    pub fn filter(&self) -> &Ekf {
        &self.ekf
    }

    /// Whether the receiver publishes a sample at `t_ns`.
    fn update_due(&self, t_ns: i64) -> bool {
        self.schedule.is_some_and(|s| s.publishes_at(t_ns))
    }

    /// Holds `nav` if an update of its time is due, else emits it.
    fn out(&mut self, nav: NavSample, emit: &mut dyn FnMut(<Self as Stage>::Out)) {
        if self.update_due(nav.header.sim_time_ns) {
            self.held = Some(nav);
        } else {
            emit(Either::First(nav));
        }
    }
}

impl Stage for EkfStage {
    type In = Either<ImuSample, GnssSample>;
    type Out = Either<NavSample, EkfStateSample>;

    fn start(&mut self, emit: &mut dyn FnMut(Self::Out)) -> Result<(), StageError> {
        let nav = self.ekf.current();
        self.out(nav, emit);
        Ok(())
    }

    fn step(&mut self, input: &Self::In, emit: &mut dyn FnMut(Self::Out)) -> Result<(), StageError> {
        match input {
            Either::First(imu) => {
                if let Some(h) = self.held.take() {
                    emit(Either::First(h));
                }
                let mut nav = self.ekf.predict(imu)?;
                nav.header.origin_mono_ns = imu.header.origin_mono_ns;
                self.out(nav, emit);
            }
            Either::Second(g) => {
                let state = self.ekf.update(g)?;
                if let Some(h) = self.held.take() {
                    let mut nav = h;
                    if h.header.sim_time_ns == self.ekf.time_ns() {
                        nav.state = self.ekf.current().state;
                    }
                    emit(Either::First(nav));
                }
                emit(Either::Second(state));
            }
        }
        Ok(())
    }

    fn finish(&mut self, emit: &mut dyn FnMut(Self::Out)) -> Result<(), StageError> {
        if let Some(h) = self.held.take() {
            emit(Either::First(h));
        }
        Ok(())
    }

    fn horizon_ns(&self, port: usize, last: Option<&SampleHeader>) -> i64 {
        match (port, self.schedule) {
            (1, Some(s)) => last.map_or(s.publish_ns(0), |h| s.next_after(h.sim_time_ns)),
            _ => last.map_or(i64::MIN, |h| h.sim_time_ns),
        }
    }
}
