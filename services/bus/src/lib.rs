//! strapsim-bus: the only crate that talks to iceoryx2.
//!
//! - [`Bus`]: one iceoryx2 node per process, scoped to a run (`strapsim/v2/<run>/<topic>`).
//! - [`Publisher`] / [`Subscriber`]: typed ports for the protocol's samples. Every topic is a
//!   publish-subscribe service with safe overflow OFF (nothing is ever overwritten) plus an event
//!   service of the same name for wake-ups; publishers retry until delivered (lossless
//!   backpressure), batch their notifications, and flush before they wait.
//! - The process loops: [`run_source`] (truth, a replay: paced or as fast as
//!   possible), [`run_stage`] (receive, check sequence, merge several inputs, step, publish,
//!   forward end of stream) and [`run_sink`] (recorder, probe, benchmarks, user sinks), all over
//!   one wait loop: blocking on a WaitSet (default), busy spinning, or spin-then-block. No other
//!   crate has a wait or drain loop.
//! - Errors ([`error`]): one enum per operation, each keeping the iceoryx2 error as its source.
//! - Shutdown: SIGINT/SIGTERM end every loop, including a publisher blocked on a full buffer;
//!   dead nodes (a SIGKILLed process) are cleaned up periodically and while blocked.
//! - Job control: SIGTSTP (Ctrl-Z), SIGTTIN and SIGTTOU stop the process and SIGQUIT (`Ctrl-\`)
//!   ends it with a core dump, as POSIX says ([`DEFAULT_DISPOSITION_SIGNALS`]); SIGCONT (`fg`)
//!   resumes it without loss. What the process inherited ignored (SIGINT and SIGQUIT of a
//!   background job of a non-interactive shell, SIGHUP under `nohup`) stays ignored, except
//!   SIGTERM ([`INHERITED_IGNORED_SIGNALS`]).
//!
//! # Facts about iceoryx2 0.10 this design rests on
//! - A subscriber only counts for a publisher after a connection update, and a publisher that
//!   meets the full buffer of a subscriber that has not attached its side of the connection
//!   yet silently drops the sample. Subscribers are therefore created only once their topic has
//!   a publisher (creation attaches them, [`Bus::subscriber`]), and a stage waits until its
//!   outputs have the expected number of subscribers, then updates connections, then sends its
//!   first sample ([`Publisher::wait_for_subscribers`]).
//! - A publisher blocked on a full lossless buffer polls with growing sleeps (up to 10 ms)
//!   instead of waiting for an event; buffers are sized generously ([`SUBSCRIBER_BUFFER`]) and
//!   notifications batched ([`DEFAULT_NOTIFY_BATCH`] < buffer, so a consumer is always woken
//!   before its buffer fills).
//! - `SignalHandler::termination_requested()` resets the signal it reports, so this crate
//!   latches it once seen ([`stop_requested`]).
//! - iceoryx2 handles SIGCONT (and SIGUSR1, SIGUSR2, ...) without `SA_RESTART`: a
//!   process stopped and continued while it opens a service another process is creating gets
//!   an `Interrupt` error. Every creation and opening goes through one helper ([`retry`]),
//!   which makes exactly those calls again (tests/interrupted.rs, tests/interrupted_stop.rs).
//! - iceoryx2 0.10's `SignalHandler` (iceoryx2-bb-posix `signal.rs`) installs its handler on
//!   every non-fatal signal it knows (SIGCONT, SIGABRT, SIGINT, SIGQUIT, SIGTERM, SIGTSTP,
//!   SIGTTIN, SIGTTOU, SIGUSR1, SIGUSR2, SIGPROF, SIGURG, SIGVTALRM) when the singleton is first
//!   used (`termination_requested`, a WaitSet or `Node::wait`, zeroing a new shared-memory
//!   segment), not when a node is created. The handler only records the signal's number; the
//!   only readers are `termination_requested` (SIGINT, SIGTERM), `wait_for_signal` and
//!   `call_and_fetch` (any signal during the zeroing of a segment). Nothing in iceoryx2 needs
//!   SIGTSTP, SIGTTIN, SIGTTOU or SIGQUIT caught, but caught they no longer stop or end the
//!   process: [`init`] gives them their default back ([`DEFAULT_DISPOSITION_SIGNALS`]).
//!
//! Samples carry the protocol header inside the payload (not as an iceoryx2 user header), so
//! one `#[repr(C)]` struct per topic is all a consumer in any language mirrors.

pub mod delivery;
pub mod error;
mod housekeeping;
pub mod pacing;
mod port;
pub mod retry;
mod run;
mod topics;
mod waiting;

use std::sync::atomic::{AtomicBool, AtomicI32, AtomicUsize, Ordering};
use std::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::node::NodeState;
use iceoryx2::prelude::*;
use iceoryx2_bb_posix::signal::SignalHandler;

pub use delivery::{DEFAULT_STALL_TIMEOUT, LOSSLESS_PREFIX, NodeInfo, Policy, Receiver, Stall};
pub use error::{BusError, NodeError, OpenError, PortError, ReceiveError, SendError, WaitError};
pub use port::{
    Bus, Inlet, LAUNCHER_PID_ENV, Listener, Publisher, Received, SUBSCRIBER_POLL_MAX, SUBSCRIBER_POLL_MIN,
    Subscriber, node_name,
};
pub use retry::interrupted_retries;
pub use run::{
    BlockSinkEvent, Pacing, SinkEvent, SinkOptions, SourceReport, StageReport, Wiring, run_block_sink,
    run_sink, run_source, run_stage,
};
pub use topics::{SubscriberInfo, TopicInfo, list_topics};
pub use waiting::{Flow, WaitStrategy};

/// Samples per block at most: as fast as possible, a publisher sends its samples in blocks of up
/// to this many (one iceoryx2 sample, a slice of protocol samples, with one loan, one delivery
/// and one notification per block or batch of blocks); in real time, in blocks of one.
pub const BLOCK: usize = 32;
/// Subscriber buffer of every topic, in blocks (4096 samples as fast as possible, 128 in real
/// time).
pub const SUBSCRIBER_BUFFER: usize = 128;
/// Subscribers a topic supports: the chain's consumers plus attached tools.
pub const MAX_SUBSCRIBERS: usize = 12;
/// Publishers a topic supports (one, plus one replacing it).
pub const MAX_PUBLISHERS: usize = 2;
/// Samples between notifications when running as fast as possible.
pub const DEFAULT_NOTIFY_BATCH: u32 = 128;
/// Port-name prefix of the subscribers that belong to a run's chain (see
/// [`Publisher::wait_for_subscribers`]).
pub const CHAIN_PREFIX: &str = "chain/";

/// The port name of a chain member `name` (counted by the start barrier, see [`CHAIN_PREFIX`]).
pub fn chain_port(name: &str) -> String {
    format!("{CHAIN_PREFIX}{name}")
}
/// How often a blocked loop checks for dead nodes and a vanished upstream publisher.
pub const LIVENESS_TICK: Duration = Duration::from_millis(200);

static STOP: AtomicBool = AtomicBool::new(false);
/// The first termination signal received (0: none).
static SIGNAL: AtomicI32 = AtomicI32::new(0);
/// The handlers iceoryx2 had installed for SIGINT, SIGTERM, SIGHUP, which ours call on.
static PREVIOUS: [AtomicUsize; 3] = [AtomicUsize::new(0), AtomicUsize::new(0), AtomicUsize::new(0)];
const SIGNALS: [libc::c_int; 3] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP];

/// The signals whose default disposition (`SIG_DFL`) this crate restores after iceoryx2 has
/// installed its handlers: SIGTSTP, SIGTTIN and SIGTTOU stop the process (Ctrl-Z in a terminal
/// stops the launcher and its stages, all in the terminal's foreground process group, and `fg`
/// continues them; the chain is lossless, so nothing is lost), SIGQUIT ends it with a core dump.
///
/// SIGQUIT gets its default back too: it is the user's "quit now and leave a core" key
/// (`Ctrl-\`) for a process that does not end on Ctrl-C, iceoryx2 uses it for nothing, and
/// while iceoryx2 caught it every process of a run ignored the key. What a killed process leaves behind (its
/// node and port files) is removed like after a SIGKILL: by the next launch or by a publisher
/// that waits on it ([`cleanup_dead_nodes`]). SIGINT, SIGTERM and SIGHUP stay a stop request
/// ([`stop_requested`]); SIGCONT keeps iceoryx2's handler, which makes a blocking call return
/// early, and the calls that can fail from it are made again ([`retry`]).
///
/// A signal of this set that the process inherited ignored (`SIG_IGN`: a non-interactive shell
/// starts a background job with SIGQUIT ignored) stays ignored ([`INHERITED_IGNORED_SIGNALS`]).
pub const DEFAULT_DISPOSITION_SIGNALS: [libc::c_int; 4] =
    [libc::SIGTSTP, libc::SIGTTIN, libc::SIGTTOU, libc::SIGQUIT];

/// The signals that keep an inherited `SIG_IGN`, read before iceoryx2 installs its handlers and
/// set again after: [`DEFAULT_DISPOSITION_SIGNALS`] plus SIGINT and SIGHUP. A POSIX shell starts
/// a background job of a non-interactive shell with SIGINT and SIGQUIT ignored (Ctrl-C in the
/// terminal is not meant for it), and `nohup` starts its command with SIGHUP ignored; the stages
/// a launcher spawns inherit the same (`exec` keeps `SIG_IGN`), so a whole run ignores what its
/// launcher ignores. SIGTERM is always a stop request, even if it was inherited ignored: it is
/// how a launcher stops its stages (and what a stage gets when its launcher dies), so a run
/// stays stoppable. A signal inherited with its default disposition or a handler gets the
/// disposition described at [`DEFAULT_DISPOSITION_SIGNALS`] and [`stop_requested`].
pub const INHERITED_IGNORED_SIGNALS: [libc::c_int; 6] =
    [libc::SIGTSTP, libc::SIGTTIN, libc::SIGTTOU, libc::SIGQUIT, libc::SIGINT, libc::SIGHUP];

/// Which of [`INHERITED_IGNORED_SIGNALS`] were `SIG_IGN` before iceoryx2 installed its handlers.
static INHERITED_IGNORED: [AtomicBool; 6] = [const { AtomicBool::new(false) }; 6];

/// Whether `sig` (one of [`INHERITED_IGNORED_SIGNALS`]) was inherited ignored.
fn inherited_ignored(sig: libc::c_int) -> bool {
    INHERITED_IGNORED_SIGNALS
        .iter()
        .position(|&s| s == sig)
        .is_some_and(|i| INHERITED_IGNORED[i].load(Ordering::Relaxed))
}

/// Whether `sig` is ignored (`SIG_IGN`) in this process now.
fn is_ignored(sig: libc::c_int) -> bool {
    // SAFETY: sigaction with a null new action only reads the current one into `old`.
    unsafe {
        let mut old: libc::sigaction = core::mem::zeroed();
        libc::sigaction(sig, core::ptr::null(), &mut old) == 0 && old.sa_sigaction == libc::SIG_IGN
    }
}

/// Sets the disposition of `sig` to `SIG_DFL` or `SIG_IGN`.
fn set_disposition(sig: libc::c_int, disposition: libc::sighandler_t) {
    // SAFETY: sigaction is plain data; SIG_DFL and SIG_IGN need no handler.
    unsafe {
        let mut action: libc::sigaction = core::mem::zeroed();
        action.sa_sigaction = disposition;
        libc::sigemptyset(&mut action.sa_mask);
        libc::sigaction(sig, &action, core::ptr::null_mut());
    }
}

/// Makes iceoryx2's `SignalHandler` install its handlers now (it does at its first use) and then
/// gives [`DEFAULT_DISPOSITION_SIGNALS`] their default disposition back, or `SIG_IGN` where the
/// process inherited it ([`INHERITED_IGNORED_SIGNALS`]), once per process. The singleton
/// installs its handlers only when it is created, so they stay as set here after.
fn take_over_iceoryx2_signals() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        with_signals_held(|| {
            // Before iceoryx2 replaces them: what the process inherited. (If something used
            // iceoryx2's signal handler before, its handlers are read here, which counts as not
            // ignored.)
            for (i, &sig) in INHERITED_IGNORED_SIGNALS.iter().enumerate() {
                INHERITED_IGNORED[i].store(is_ignored(sig), Ordering::Relaxed);
            }
            // The first use creates the singleton, which installs the handlers. It also reads (and
            // resets) the signal recorded so far, if the singleton was in use already.
            if SignalHandler::termination_requested() {
                STOP.store(true, Ordering::Relaxed);
            }
            for sig in DEFAULT_DISPOSITION_SIGNALS {
                set_disposition(sig, if inherited_ignored(sig) { libc::SIG_IGN } else { libc::SIG_DFL });
            }
        })
    });
}

/// Runs `f` with the signals whose disposition it changes blocked in this thread (the caller's
/// mask is restored after): one that arrives meanwhile stays pending until its disposition is
/// final, and is then discarded if that is `SIG_IGN` (POSIX) or delivered to the final handler,
/// instead of being recorded by iceoryx2's handler in between (a SIGINT that the process
/// inherited ignored would otherwise still stop it).
fn with_signals_held(f: impl FnOnce()) {
    // SAFETY: sigset_t is plain data initialised by sigemptyset; pthread_sigmask only changes
    // this thread's mask, and the old mask is put back.
    unsafe {
        let mut held: libc::sigset_t = core::mem::zeroed();
        libc::sigemptyset(&mut held);
        for sig in INHERITED_IGNORED_SIGNALS.iter().chain(&DEFAULT_DISPOSITION_SIGNALS).chain(&SIGNALS) {
            libc::sigaddset(&mut held, *sig);
        }
        let mut old: libc::sigset_t = core::mem::zeroed();
        if libc::pthread_sigmask(libc::SIG_BLOCK, &held, &mut old) != 0 {
            f();
            return;
        }
        // The old mask comes back however `f` ends (an unwinding panic included).
        struct Restore(libc::sigset_t);
        impl Drop for Restore {
            fn drop(&mut self) {
                // SAFETY: a mask pthread_sigmask returned for this thread.
                unsafe { libc::pthread_sigmask(libc::SIG_SETMASK, &self.0, std::ptr::null_mut()) };
            }
        }
        let _restore = Restore(old);
        f();
    }
}

extern "C" fn on_signal(sig: libc::c_int) {
    let _ = SIGNAL.compare_exchange(0, sig, Ordering::Relaxed, Ordering::Relaxed);
    STOP.store(true, Ordering::Relaxed);
    if let Some(i) = SIGNALS.iter().position(|&s| s == sig) {
        let prev = PREVIOUS[i].load(Ordering::Relaxed);
        if prev != libc::SIG_DFL && prev != libc::SIG_IGN && prev != 0 {
            // SAFETY: a handler address that sigaction returned for this signal.
            let f: extern "C" fn(libc::c_int) = unsafe { core::mem::transmute(prev) };
            f(sig);
        }
    }
}

/// Installs the termination handling of this process: SIGINT, SIGTERM and SIGHUP make every
/// loop stop ([`stop_requested`]) and are remembered ([`stop_signal`]); iceoryx2's own handler
/// (which wakes its waitsets) still runs. Called by [`init`].
fn install_signal_handlers() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        with_signals_held(|| {
            // iceoryx2 installs its handlers when its signal handler is first used: do that first,
            // so that ours, installed after, are the ones that stay.
            take_over_iceoryx2_signals();
            for (i, &sig) in SIGNALS.iter().enumerate() {
                if inherited_ignored(sig) {
                    // SIGINT or SIGHUP inherited ignored stays ignored (never SIGTERM, see
                    // INHERITED_IGNORED_SIGNALS).
                    set_disposition(sig, libc::SIG_IGN);
                    continue;
                }
                // SAFETY: sigaction is plain data; the handler only touches atomics and calls on.
                unsafe {
                    let mut action: libc::sigaction = core::mem::zeroed();
                    action.sa_sigaction = on_signal as *const () as libc::sighandler_t;
                    libc::sigemptyset(&mut action.sa_mask);
                    let mut old: libc::sigaction = core::mem::zeroed();
                    if libc::sigaction(sig, &action, &mut old) == 0 {
                        PREVIOUS[i].store(old.sa_sigaction, Ordering::Relaxed);
                    }
                }
            }
        })
    });
}

/// Whether SIGINT, SIGTERM or SIGHUP was received (latched: stays true once seen), or
/// [`request_stop`] was called. SIGINT and SIGHUP inherited ignored stay ignored and so never
/// request a stop ([`INHERITED_IGNORED_SIGNALS`]).
pub fn stop_requested() -> bool {
    if STOP.load(Ordering::Relaxed) {
        return true;
    }
    // A process that asks before [`init`] makes iceoryx2 install its handlers here.
    take_over_iceoryx2_signals();
    if SignalHandler::termination_requested() {
        STOP.store(true, Ordering::Relaxed);
        return true;
    }
    false
}

/// The termination signal that stopped this process, if one did.
pub fn stop_signal() -> Option<i32> {
    match SIGNAL.load(Ordering::Relaxed) {
        0 => None,
        s => Some(s),
    }
}

/// The exit status by convention for a process stopped by `signal`: 128 + its number (130 for
/// SIGINT, 143 for SIGTERM, 129 for SIGHUP).
pub fn signal_exit_code(signal: i32) -> u8 {
    (128 + signal).clamp(0, 255) as u8
}

/// Makes every loop of this process stop as if a termination signal had arrived.
pub fn request_stop() {
    STOP.store(true, Ordering::Relaxed);
}

/// CLOCK_MONOTONIC in ns: the clock of every stamp in the sample header (comparable across
/// processes on one machine).
pub fn mono_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid timespec to write; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Removes the resources of dead iceoryx2 nodes (processes that were killed), from any process.
/// Returns how many were cleaned up.
pub fn cleanup_dead_nodes() -> usize {
    let mut n = 0;
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state
            && view.try_remove_stale_resources().is_ok()
        {
            n += 1;
        }
        CallbackProgression::Continue
    });
    n
}

/// Where iceoryx2 keeps its shared memory (`shm_open` on Linux).
pub const SHM_DIR: &str = "/dev/shm";

/// Shared memory the publisher of `topic` needs, bytes: its data segment holds a chunk (a block of
/// [`BLOCK`] samples) for every block its subscribers may buffer ([`MAX_SUBSCRIBERS`] ×
/// [`SUBSCRIBER_BUFFER`], plus loans); this bound is 25 % above that.
pub fn shm_needed(topic: strapsim_protocol::Topic) -> u64 {
    let chunks = (MAX_SUBSCRIBERS * SUBSCRIBER_BUFFER + 256) as u64;
    chunks * (BLOCK as u64 * topic.payload().size() as u64 + 64) * 5 / 4
}

/// Free space of [`SHM_DIR`], bytes.
pub fn shm_free() -> Option<u64> {
    let path = std::ffi::CString::new(SHM_DIR).ok()?;
    // SAFETY: statvfs is plain data; the path is a valid C string.
    let mut st: libc::statvfs = unsafe { core::mem::zeroed() };
    // SAFETY: as above.
    (unsafe { libc::statvfs(path.as_ptr(), &mut st) } == 0).then(|| st.f_bavail as u64 * st.f_frsize as u64)
}

/// Checks before the first sample that [`SHM_DIR`] can hold the data segments of `topics`: a
/// tmpfs that runs out while samples flow kills the process with SIGBUS, mid-run.
pub fn check_shm(topics: &[strapsim_protocol::Topic]) -> Result<(), BusError> {
    let needed: u64 = topics.iter().map(|&t| shm_needed(t)).sum();
    match shm_free() {
        Some(free) if free < needed => {
            Err(BusError::SharedMemory { dir: SHM_DIR, free, needed, topics: topics.len() })
        }
        _ => Ok(()),
    }
}

/// Starts `cmd`'s process with every signal of [`INHERITED_IGNORED_SIGNALS`] at its default
/// disposition, as a foreground command of an interactive shell gets them, whatever this
/// process inherited: for a child that is meant to be stopped or ended by those signals (a
/// benchmark's run, a test's), since a strapsim process keeps what it inherited ignored.
pub fn with_default_signals(cmd: &mut std::process::Command) -> &mut std::process::Command {
    use std::os::unix::process::CommandExt;
    // SAFETY: between fork and exec only signal(), which is async-signal-safe.
    unsafe {
        cmd.pre_exec(|| {
            for sig in INHERITED_IGNORED_SIGNALS {
                libc::signal(sig, libc::SIG_DFL);
            }
            Ok(())
        })
    }
}

/// Quiets iceoryx2's own logging (unless `IOX2_LOG_LEVEL` says otherwise), installs the
/// termination handling (SIGINT, SIGTERM, SIGHUP) now rather than at the first wait, and gives
/// the job-control signals and SIGQUIT their default disposition back
/// ([`DEFAULT_DISPOSITION_SIGNALS`]); what the process inherited ignored stays ignored
/// ([`INHERITED_IGNORED_SIGNALS`]). Every process that uses iceoryx2 calls it: [`Bus::new`]
/// does, before it creates the node (iceoryx2 installs its handlers at the first use of its
/// signal handler, not with the node), and so do the launcher and the tools that make no node.
///
/// While it changes the dispositions it holds those signals in the calling thread only: call it
/// before starting other threads (strapsim's processes call it first), or a process-directed
/// signal arriving meanwhile may be taken by another thread under the disposition being replaced.
pub fn init() {
    set_log_level_from_env_or(LogLevel::Error);
    install_signal_handlers();
}
