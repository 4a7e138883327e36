//! iceoryx2 0.10 catches SIGTSTP, SIGTTIN, SIGTTOU and SIGQUIT (and ignores them) once its
//! signal handler is in use; a process with a bus has their default disposition back, so that
//! Ctrl-Z stops it and Ctrl-\ ends it. Its own test binary: dispositions are process-wide.

use strapsim_bus::{Bus, DEFAULT_DISPOSITION_SIGNALS, chain_port};
use strapsim_protocol::{ImuSample, Topic};

/// The handler (or `SIG_DFL`, `SIG_IGN`) of `signal` in this process.
fn disposition(signal: libc::c_int) -> libc::sighandler_t {
    // SAFETY: sigaction with a null new action only reads the current one into `old`.
    let mut old: libc::sigaction = unsafe { core::mem::zeroed() };
    assert_eq!(unsafe { libc::sigaction(signal, core::ptr::null(), &mut old) }, 0);
    old.sa_sigaction
}

#[test]
fn after_bus_new_the_job_control_signals_and_sigquit_have_their_default_disposition() {
    assert_eq!(DEFAULT_DISPOSITION_SIGNALS, [libc::SIGTSTP, libc::SIGTTIN, libc::SIGTTOU, libc::SIGQUIT]);
    let run = format!("test-job-control-{}", std::process::id());
    let bus = Bus::new(&run, "job-control").unwrap();
    // Ports and their shared memory use iceoryx2's signal handler too (a new data segment is
    // zeroed under it): the dispositions must survive them.
    let publisher = bus.publisher::<ImuSample>(Topic::IMU_RAW, 1).unwrap();
    let _subscriber = bus.subscriber::<ImuSample>(Topic::IMU_RAW, &chain_port("test")).unwrap();
    for (signal, name) in [
        (libc::SIGTSTP, "SIGTSTP"),
        (libc::SIGTTIN, "SIGTTIN"),
        (libc::SIGTTOU, "SIGTTOU"),
        (libc::SIGQUIT, "SIGQUIT"),
    ] {
        assert_eq!(disposition(signal), libc::SIG_DFL, "{name} is caught or ignored");
    }
    // iceoryx2's handlers are installed (SIGCONT keeps its handler), and the termination
    // signals are still a stop request.
    for (signal, name) in [
        (libc::SIGCONT, "SIGCONT"),
        (libc::SIGINT, "SIGINT"),
        (libc::SIGTERM, "SIGTERM"),
        (libc::SIGHUP, "SIGHUP"),
    ] {
        let d = disposition(signal);
        assert!(d != libc::SIG_DFL && d != libc::SIG_IGN, "{name} has no handler");
    }
    assert!(!strapsim_bus::stop_requested());
    drop(publisher);
}
