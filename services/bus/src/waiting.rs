//! How a process waits for its next input: the one wait loop under every process loop.

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use crate::error::{BusError, WaitError};
use crate::housekeeping::start_housekeeping;
use crate::port::Listener;
use crate::{LIVENESS_TICK, cleanup_dead_nodes, request_stop, stop_requested};

/// How a consumer waits for its next input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitStrategy {
    /// Sleep on the topics' events in a WaitSet (default: no CPU while idle).
    Event,
    /// Poll in a loop: lowest latency, one busy core per process.
    Spin,
    /// Poll for up to this long after the last input, then sleep on the events.
    SpinThenBlock(Duration),
}

/// Why the wake callback of [`wait_loop`] is called.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Wake {
    /// Inputs may have data: drain them, and reset their wake-ups (an event was, or is about to
    /// be, waited on).
    Data,
    /// A poll while spinning: drain the inputs without touching their wake-up listeners, so a
    /// spinning consumer makes no system call while it polls.
    Poll,
    /// The liveness tick: check upstreams, clean dead nodes.
    Tick,
}

/// Whether a loop goes on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    /// The callback received data (for spin-then-block: reset the spin budget).
    Progress,
    Stop,
}

impl Flow {
    /// What a drain of `received` samples means to the wait loop: [`Flow::Stop`] once the
    /// end of stream arrived, else [`Flow::Progress`] if anything came, else [`Flow::Continue`].
    pub fn after_drain(received: u64, ended: bool) -> Flow {
        if ended {
            Flow::Stop
        } else if received > 0 {
            Flow::Progress
        } else {
            Flow::Continue
        }
    }
}

/// Waits on `listeners` with `strategy`, calling `on_wake` whenever inputs may have data and
/// on every liveness tick (after cleaning up dead nodes, whose ports would otherwise hold
/// publishers and subscribers forever), until it returns [`Flow::Stop`] or a termination signal
/// arrives ([`BusError::Stopped`]). The callback must drain its inputs on [`Wake::Data`].
pub(crate) fn wait_loop(
    listeners: &[&Listener],
    strategy: WaitStrategy,
    mut on_wake: impl FnMut(Wake) -> Result<Flow, BusError>,
) -> Result<(), BusError> {
    let waitset = WaitSetBuilder::new().create::<ipc::Service>().map_err(WaitError::Create)?;
    let mut guards = Vec::with_capacity(listeners.len());
    for l in listeners {
        guards.push(waitset.attach_notification(*l).map_err(WaitError::Attach)?);
    }
    let tick = waitset.attach_interval(LIVENESS_TICK).map_err(WaitError::Attach)?;
    let mut last_tick = Instant::now();
    let last_progress = core::cell::Cell::new(Instant::now());
    // Dead nodes are cleaned up beside this loop, not in its ticks (a dead upstream shows in
    // the publisher count of the next tick after that).
    let cleaning = start_housekeeping();
    // Calls back, with the bookkeeping of progress.
    let mut wake = |w: Wake| -> Result<Flow, BusError> {
        if w == Wake::Tick && !cleaning {
            cleanup_dead_nodes();
        }
        let flow = on_wake(w)?;
        if flow == Flow::Progress {
            last_progress.set(Instant::now());
        }
        Ok(flow)
    };
    // Drain first: samples may have arrived before the waitset existed.
    if wake(Wake::Data)? == Flow::Stop {
        return Ok(());
    }
    last_progress.set(Instant::now());
    loop {
        if stop_requested() {
            return Err(BusError::Stopped);
        }
        let spin_budget = match strategy {
            WaitStrategy::Event => None,
            WaitStrategy::Spin => Some(Duration::MAX),
            WaitStrategy::SpinThenBlock(b) => Some(b),
        };
        if let Some(budget) = spin_budget
            && last_progress.get().elapsed() < budget
        {
            // Spin: poll without sleeping; still tick and watch for signals.
            for _ in 0..1024 {
                match wake(Wake::Poll)? {
                    Flow::Stop => return Ok(()),
                    Flow::Progress => {}
                    Flow::Continue => core::hint::spin_loop(),
                }
            }
            if last_tick.elapsed() >= LIVENESS_TICK {
                last_tick = Instant::now();
                if wake(Wake::Tick)? == Flow::Stop {
                    return Ok(());
                }
            }
            // About to block: reset the wake-ups (a drain that finds nothing new costs nothing
            // more) so that the next notification wakes the waitset.
            if last_progress.get().elapsed() >= budget && wake(Wake::Data)? == Flow::Stop {
                return Ok(());
            }
            continue;
        }
        let mut woke_data = false;
        let mut woke_tick = false;
        let result = waitset
            .wait_and_process_once(|id| {
                if id.has_event_from(&tick) {
                    woke_tick = true;
                } else {
                    woke_data = true;
                }
                CallbackProgression::Continue
            })
            .map_err(WaitError::Run)?;
        match result {
            WaitSetRunResult::TerminationRequest => {
                request_stop();
                return Err(BusError::Stopped);
            }
            // Any other signal (SIGCONT after a SIGSTOP, say) interrupts the wait and is no stop.
            WaitSetRunResult::Interrupt if stop_requested() => return Err(BusError::Stopped),
            _ => {}
        }
        if woke_data && wake(Wake::Data)? == Flow::Stop {
            return Ok(());
        }
        if woke_tick || last_tick.elapsed() >= LIVENESS_TICK {
            last_tick = Instant::now();
            // A lost wake-up (see `Subscriber::drain`) costs at most one tick.
            if !woke_data && wake(Wake::Data)? == Flow::Stop {
                return Ok(());
            }
            if wake(Wake::Tick)? == Flow::Stop {
                return Ok(());
            }
        }
    }
}
