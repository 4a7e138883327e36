//! Making a stage's creation path see EINTR, deterministically: a topic whose service looks as
//! if another process were still creating it (its static config file keeps the mode iceoryx2
//! gives it while writing it), so that opening it sleeps in iceoryx2's wait for the creator, and
//! a thread that sends a signal to the opening thread while, and only while, that thread is in
//! `clock_nanosleep`.

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern;
use strapsim_protocol::{Topic, service_name};

/// Mode of a static config file while its creator writes it, and once it is complete (iceoryx2
/// 0.10, `static_storage::file`).
const MODE_BEING_CREATED: u32 = 0o600;
const MODE_CREATED: u32 = 0o400;

/// The static config file of the publish-subscribe service of `topic` in `run`.
pub fn static_config_file(run: &str, topic: Topic) -> PathBuf {
    let name = service_name(run, topic);
    let mut hash = None;
    ipc::Service::list(Config::global_config(), |details| {
        if details.static_details.name().as_str() == name
            && matches!(details.static_details.messaging_pattern(), MessagingPattern::PublishSubscribe(_))
        {
            hash = Some(details.static_details.service_hash().as_str().to_owned());
        }
        CallbackProgression::Continue
    })
    .unwrap();
    let hash = hash.unwrap_or_else(|| panic!("no publish-subscribe service `{name}`"));
    let g = &Config::global_config().global;
    let file = format!("{}{hash}{}", g.prefix, g.service.static_config_storage_suffix);
    let path = Path::new(&g.root_path().to_string()).join(g.service.directory.to_string()).join(file);
    assert!(path.exists(), "{} does not exist", path.display());
    path
}

/// Marks the service of `file` as being created until dropped (or [`BeingCreated::finish`]).
pub struct BeingCreated(PathBuf);

impl BeingCreated {
    pub fn new(file: &Path) -> Self {
        set_mode(file, MODE_BEING_CREATED);
        BeingCreated(file.to_owned())
    }
}

impl Drop for BeingCreated {
    fn drop(&mut self) {
        set_mode(&self.0, MODE_CREATED);
    }
}

fn set_mode(file: &Path, mode: u32) {
    std::fs::set_permissions(file, std::fs::Permissions::from_mode(mode)).unwrap();
}

/// The calling thread's id.
pub fn thread_id() -> libc::pid_t {
    // SAFETY: gettid has no preconditions.
    unsafe { libc::gettid() }
}

/// Whether thread `tid` of this process is blocked in `clock_nanosleep` (iceoryx2's waits and
/// std's sleep both end there).
fn in_clock_nanosleep(tid: libc::pid_t) -> bool {
    std::fs::read_to_string(format!("/proc/self/task/{tid}/syscall"))
        .is_ok_and(|s| s.split_whitespace().next() == Some(&libc::SYS_clock_nanosleep.to_string()))
}

/// Fails unless `signal` has a handler installed without `SA_RESTART` (what iceoryx2's
/// `SignalHandler` does for SIGCONT; the bus for SIGTERM): the premise of these tests.
pub fn assert_interrupts(signal: libc::c_int) {
    // SAFETY: sigaction with a null new action only reads the current one into `old`.
    let mut old: libc::sigaction = unsafe { core::mem::zeroed() };
    assert_eq!(unsafe { libc::sigaction(signal, core::ptr::null(), &mut old) }, 0);
    assert!(
        old.sa_sigaction != libc::SIG_DFL && old.sa_sigaction != libc::SIG_IGN,
        "signal {signal} has no handler: it would not interrupt a system call"
    );
    assert_eq!(old.sa_flags & libc::SA_RESTART, 0, "signal {signal} restarts system calls");
}

/// A thread that sends `signal` to thread `tid` each time it finds it in `clock_nanosleep`,
/// until `enough()` or [`Signaller::stop`]; then it drops `then` (e.g. a [`BeingCreated`]).
pub struct Signaller {
    done: Arc<AtomicBool>,
    thread: Option<JoinHandle<u64>>,
}

impl Signaller {
    pub fn start<T: Send + 'static>(
        tid: libc::pid_t,
        signal: libc::c_int,
        enough: impl Fn() -> bool + Send + 'static,
        then: T,
    ) -> Self {
        let done = Arc::new(AtomicBool::new(false));
        let stop = done.clone();
        let thread = std::thread::spawn(move || {
            // A hang guard only: on a machine this slow the test fails on its counts.
            let start = Instant::now();
            let mut sent = 0;
            while !enough() && !stop.load(Ordering::Relaxed) && start.elapsed() < Duration::from_secs(120) {
                if in_clock_nanosleep(tid) {
                    // SAFETY: tgkill to a thread of this process, with a signal that has a handler.
                    unsafe { libc::syscall(libc::SYS_tgkill, libc::getpid(), tid, signal) };
                    sent += 1;
                }
                std::thread::sleep(Duration::from_micros(500));
            }
            drop(then);
            sent
        });
        Signaller { done, thread: Some(thread) }
    }

    /// Stops the thread; returns how many signals it sent.
    pub fn stop(mut self) -> u64 {
        self.done.store(true, Ordering::Relaxed);
        self.thread.take().unwrap().join().unwrap()
    }
}

impl Drop for Signaller {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// `err` with its sources, as `{err:#}` prints it.
pub fn chain(err: &dyn std::error::Error) -> String {
    let mut s = err.to_string();
    let mut e = err.source();
    while let Some(x) = e {
        s += &format!(": {x}");
        e = x.source();
    }
    s
}

/// The setup both interruption tests share: in run `run`, a creator with a publisher of
/// imu/raw, an opener, `signal` checked to interrupt system calls, and the topic's static
/// config put back to "being created" so that the opener's open waits.
pub fn opening_of_a_topic_being_created(
    run: &str,
    signal: libc::c_int,
) -> (strapsim_bus::Bus, strapsim_bus::Publisher<strapsim_protocol::ImuSample>, strapsim_bus::Bus, BeingCreated)
{
    use strapsim_protocol::{ImuSample, Topic};
    let creator = strapsim_bus::Bus::new(run, "creator").unwrap();
    let publisher = creator.publisher::<ImuSample>(Topic::IMU_RAW, 1).unwrap();
    let opener = strapsim_bus::Bus::new(run, "opener").unwrap();
    assert_interrupts(signal);
    let being_created = BeingCreated::new(&static_config_file(run, Topic::IMU_RAW));
    (creator, publisher, opener, being_created)
}
