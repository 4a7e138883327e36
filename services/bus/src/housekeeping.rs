//! The clean-up of dead iceoryx2 nodes beside the wait loops: one thread per process, and one
//! process per machine that does the work.
//!
//! [`cleanup_dead_nodes`] reads every node's files: about 1.4 ms with a demo chain's five nodes
//! on the 2-core VM, against a 1 ms sample period at 1 kHz. In the wait loop's own tick it held
//! up the samples that arrived meanwhile, five times a second in every process. Now:
//!
//! - **A thread of its own.** The first wait loop of a process starts it. It runs under the
//!   normal scheduler at nice 19 even in a process under SCHED_FIFO (`--rt-priority`), with
//!   every signal blocked, so that a signal to the process interrupts the thread that waits for
//!   input.
//! - **One cleaner per machine.** The nodes of every run live under one iceoryx2 root, and one
//!   clean-up serves every process that looks at them. The process that holds the claim (an
//!   abstract Unix socket name of the user and of the root directory's device and inode,
//!   released by the kernel when the process ends, however it ends)
//!   cleans up every [`LIVENESS_TICK`]; the others try to take the claim on each tick, and clean
//!   up themselves every [`BACKSTOP_TICKS`] ticks in case its holder is stopped (SIGSTOP).
//!   (Abstract names are per network namespace: each network namespace has its own cleaner of
//!   a root.)
//!
//! In a 20 s `strapsim latency demo --rate 1000`, the clean-up threads of the probe and the
//! three stages took 350 ms of CPU when each cleaned up on its own, 110 ms with one cleaner.

use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::os::unix::fs::MetadataExt;

use iceoryx2::config::Config;

use crate::{LIVENESS_TICK, cleanup_dead_nodes};

/// A process that does not hold the cleaner's claim cleans up itself every this many ticks.
const BACKSTOP_TICKS: u32 = 10;

/// Starts, once per process, the thread that cleans up dead nodes (see the module docs); false
/// if it could not be started (the wait loop's tick cleans up then).
pub(crate) fn start_housekeeping() -> bool {
    static STARTED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *STARTED.get_or_init(|| {
        // The thread starts with every signal blocked (it inherits this thread's mask, restored
        // after), so that a signal to the process interrupts the thread that waits for input.
        // SAFETY: sigset_t is plain data, filled by sigfillset; the masks are this thread's.
        let mut all: libc::sigset_t = unsafe { core::mem::zeroed() };
        let mut old: libc::sigset_t = unsafe { core::mem::zeroed() };
        unsafe {
            libc::sigfillset(&mut all);
            libc::pthread_sigmask(libc::SIG_BLOCK, &all, &mut old);
        }
        // The default stack size: the node listing deserializes every node's configuration,
        // which in a debug build ran past a 256 KiB stack (a SIGSEGV of the whole process).
        let started = std::thread::Builder::new()
            .name("strapsim-clean".into())
            .spawn(|| {
                let normal = libc::sched_param { sched_priority: 0 };
                // SAFETY: settings of the calling thread only (Linux: the nice value is per
                // thread); lowering them needs no privilege, and a failure only leaves them.
                unsafe {
                    libc::sched_setscheduler(0, libc::SCHED_OTHER, &normal);
                    libc::setpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t, 19);
                }
                let mut claim = Claim::new();
                let mut tick = 0u32;
                loop {
                    std::thread::sleep(LIVENESS_TICK);
                    tick = tick.wrapping_add(1);
                    if claim.as_mut().is_none_or(Claim::held) || tick.is_multiple_of(BACKSTOP_TICKS) {
                        cleanup_dead_nodes();
                    }
                }
            })
            .is_ok();
        // SAFETY: restores the mask read above.
        unsafe { libc::pthread_sigmask(libc::SIG_SETMASK, &old, core::ptr::null_mut()) };
        started
    })
}

/// The cleaner's claim: a Unix datagram socket that this process binds to an abstract name of
/// the iceoryx2 root (no file; the kernel frees the name when the socket's last holder ends).
#[derive(Debug)]
struct Claim {
    socket: OwnedFd,
    address: libc::sockaddr_un,
    address_len: libc::socklen_t,
    held: bool,
}

impl Claim {
    /// The claim's socket, not yet bound; `None` if no socket can be made (every process then
    /// cleans up on every tick, as before).
    fn new() -> Option<Claim> {
        let g = &Config::global_config().global;
        let root = g.root_path().to_string();
        // The root's identity, not its path: processes with a private /tmp (a container on
        // the host's network) have other nodes under the same path.
        let id = std::fs::metadata(&root).map_or(root, |m| format!("{:x}:{:x}", m.dev(), m.ino()));
        // SAFETY: getuid has no preconditions.
        let uid = unsafe { libc::getuid() };
        Claim::named(&claim_name(uid, &id, &g.prefix.to_string()))
    }

    /// The claim of the abstract socket name `name`, not yet bound.
    fn named(name: &str) -> Option<Claim> {
        // SAFETY: sockaddr_un is plain data.
        let mut address: libc::sockaddr_un = unsafe { core::mem::zeroed() };
        address.sun_family = libc::AF_UNIX as libc::sa_family_t;
        // The abstract namespace: a leading NUL, then the name's bytes (cut to fit).
        let room = address.sun_path.len() - 1;
        let bytes = &name.as_bytes()[..name.len().min(room)];
        for (dst, &b) in address.sun_path[1..].iter_mut().zip(bytes) {
            *dst = b as libc::c_char;
        }
        let address_len = (core::mem::size_of::<libc::sa_family_t>() + 1 + bytes.len()) as libc::socklen_t;
        // SAFETY: a plain socket call; the descriptor is owned below.
        let fd = unsafe { libc::socket(libc::AF_UNIX, libc::SOCK_DGRAM | libc::SOCK_CLOEXEC, 0) };
        if fd < 0 {
            return None;
        }
        // SAFETY: `fd` is a new descriptor that nothing else owns.
        let socket = unsafe { OwnedFd::from_raw_fd(fd) };
        Some(Claim { socket, address, address_len, held: false })
    }

    /// Whether this process holds the claim, taking it if it is free.
    fn held(&mut self) -> bool {
        if !self.held {
            // SAFETY: a valid socket and address of the given length.
            let r = unsafe {
                libc::bind(
                    self.socket.as_raw_fd(),
                    (&raw const self.address).cast::<libc::sockaddr>(),
                    self.address_len,
                )
            };
            self.held = r == 0;
        }
        self.held
    }
}

/// The abstract socket name of the cleaner's claim of user `uid` for the nodes under the root
/// `root` (its device and inode) with `prefix`. Per user: anyone may bind an abstract name, and
/// one user's cleaner may not be allowed to remove another's dead nodes.
fn claim_name(uid: libc::uid_t, root: &str, prefix: &str) -> String {
    format!("strapsim-clean:{uid}:{root}:{prefix}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_claim_per_root_at_a_time() {
        // A root of this test's own, so that no other process's cleaner holds it.
        let name = claim_name(0, &format!("test-{}", std::process::id()), "t_");
        let make = || Claim::named(&name).expect("a Unix socket");
        let mut first = make();
        let mut second = make();
        assert!(first.held());
        assert!(first.held(), "a holder keeps its claim");
        assert!(!second.held(), "the name is taken");
        drop(first);
        assert!(second.held(), "the claim is free once its holder's socket is gone");
    }
}
