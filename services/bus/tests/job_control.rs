//! iceoryx2 0.10 catches SIGTSTP, SIGTTIN, SIGTTOU and SIGQUIT (and ignores them) once its
//! signal handler is in use; a process with a bus has their default disposition back, so that
//! Ctrl-Z stops it and Ctrl-\ ends it; what a process inherited ignored stays ignored (but
//! SIGTERM). Its own test binary: dispositions are process-wide.

use strapsim_bus::{Bus, DEFAULT_DISPOSITION_SIGNALS, chain_port};
use strapsim_protocol::{ImuSample, Topic};

/// The signals [`strapsim_bus::INHERITED_IGNORED_SIGNALS`] keeps ignored where inherited so.
const INHERITED_AT_DEFAULT: [(libc::c_int, &str); 6] = [
    (libc::SIGTSTP, "SIGTSTP"),
    (libc::SIGTTIN, "SIGTTIN"),
    (libc::SIGTTOU, "SIGTTOU"),
    (libc::SIGQUIT, "SIGQUIT"),
    (libc::SIGINT, "SIGINT"),
    (libc::SIGHUP, "SIGHUP"),
];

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
    // This process as a shell starts a foreground command: nothing ignored (what a process
    // inherits ignored stays ignored, see the next test).
    for (signal, _) in INHERITED_AT_DEFAULT {
        // SAFETY: setting a disposition to SIG_DFL installs no handler.
        unsafe { libc::signal(signal, libc::SIG_DFL) };
    }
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

/// Set in the child process of [`a_process_keeps_the_signals_it_inherited_ignored`].
const CHILD_ENV: &str = "STRAPSIM_TEST_JOB_CONTROL_CHILD";
const CHILD_TEST: &str = "a_process_keeps_the_signals_it_inherited_ignored";

/// The signals whose inherited disposition the child is started with.
const INHERITED: [libc::c_int; 7] =
    [libc::SIGTSTP, libc::SIGTTIN, libc::SIGTTOU, libc::SIGQUIT, libc::SIGINT, libc::SIGHUP, libc::SIGTERM];

/// The child: makes a bus and a port as a stage does, says `child-ready`, and exits with the number of
/// the signal that stopped it (a minute at most: a guard against hanging).
fn child() -> ! {
    strapsim_bus::init();
    let run = format!("test-job-control-child-{}", std::process::id());
    let bus = Bus::new(&run, "job-control-child").unwrap();
    let publisher = bus.publisher::<ImuSample>(Topic::IMU_RAW, 1).unwrap();
    println!("child-ready");
    let start = std::time::Instant::now();
    while !strapsim_bus::stop_requested() && start.elapsed() < std::time::Duration::from_secs(60) {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    drop(publisher);
    drop(bus);
    std::process::exit(strapsim_bus::stop_signal().unwrap_or(0));
}

/// The `SigIgn` and `SigCgt` masks of process `pid` (bit `n - 1` for signal `n`).
fn ignored_and_caught(pid: u32) -> (u64, u64) {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let mask = |key: &str| {
        let line = status.lines().find(|l| l.starts_with(key)).unwrap_or_else(|| panic!("no {key}"));
        u64::from_str_radix(line[key.len()..].trim(), 16).unwrap()
    };
    (mask("SigIgn:"), mask("SigCgt:"))
}

fn bit(signal: libc::c_int) -> u64 {
    1 << (signal - 1)
}

/// Starts this test in a child with [`INHERITED`] set to `disposition`, waits until it has its
/// bus, and returns it with its `SigIgn` and `SigCgt` masks.
fn start_child(disposition: libc::sighandler_t) -> (std::process::Child, u64, u64) {
    use std::io::BufRead;
    use std::os::unix::process::CommandExt;
    let mut cmd = std::process::Command::new(std::env::current_exe().unwrap());
    cmd.args([CHILD_TEST, "--exact", "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, "1")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped());
    // SAFETY: signal() is async-signal-safe; the closure touches nothing else.
    unsafe {
        cmd.pre_exec(move || {
            for sig in INHERITED {
                libc::signal(sig, disposition);
            }
            Ok(())
        });
    }
    let mut child = cmd.spawn().unwrap();
    let stdout = child.stdout.take().unwrap();
    let ready =
        std::io::BufReader::new(stdout).lines().map_while(Result::ok).any(|l| l.ends_with("child-ready"));
    assert!(ready, "the child ended before it had its bus: {:?}", child.wait());
    let (ignored, caught) = ignored_and_caught(child.id());
    (child, ignored, caught)
}

fn send(child: &std::process::Child, signal: libc::c_int) {
    // SAFETY: kill with a pid of our own child.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, signal) }, 0);
}

#[test]
fn a_process_keeps_the_signals_it_inherited_ignored() {
    if std::env::var_os(CHILD_ENV).is_some() {
        child();
    }
    let names = INHERITED_AT_DEFAULT;
    assert_eq!(strapsim_bus::INHERITED_IGNORED_SIGNALS, names.map(|(s, _)| s));
    // Inherited ignored (a background job of a script, nohup): they stay ignored, SIGTERM is
    // still a stop request.
    let (mut child, ignored, caught) = start_child(libc::SIG_IGN);
    for (signal, name) in names {
        assert_ne!(ignored & bit(signal), 0, "{name} inherited ignored is no longer ignored");
    }
    assert_eq!(ignored & bit(libc::SIGTERM), 0, "SIGTERM is ignored");
    assert_ne!(caught & bit(libc::SIGTERM), 0, "SIGTERM is not caught");
    assert_ne!(caught & bit(libc::SIGCONT), 0, "SIGCONT is not caught");
    // SIGINT and SIGHUP do not stop it: SIGTERM, sent after them, does.
    send(&child, libc::SIGINT);
    send(&child, libc::SIGHUP);
    send(&child, libc::SIGTERM);
    assert_eq!(child.wait().unwrap().code(), Some(libc::SIGTERM));

    // Inherited at their default: the job-control signals and SIGQUIT keep it, SIGINT, SIGHUP
    // and SIGTERM are a stop request.
    let (mut child, ignored, caught) = start_child(libc::SIG_DFL);
    for (signal, name) in &names[..4] {
        assert_eq!((ignored | caught) & bit(*signal), 0, "{name} is caught or ignored");
    }
    for signal in [libc::SIGINT, libc::SIGHUP, libc::SIGTERM] {
        assert_eq!(ignored & bit(signal), 0, "signal {signal} is ignored");
        assert_ne!(caught & bit(signal), 0, "signal {signal} is not caught");
    }
    send(&child, libc::SIGINT);
    assert_eq!(child.wait().unwrap().code(), Some(libc::SIGINT));
}
