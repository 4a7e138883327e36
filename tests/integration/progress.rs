//! Progress bars: drawn on stderr when it is a terminal (a pseudo-terminal here), never when it
//! is piped or with --quiet, and stdout is the same either way.

use std::io::Read;
use std::os::fd::{FromRawFd, OwnedFd};
use std::process::{Output, Stdio};

use crate::common::{TempDir, run_name, strapsim, text};

/// Runs `strapsim args` with stderr on a new pseudo-terminal (80 × 24); returns stdout and
/// everything written to the terminal.
fn on_pty(args: &[&str]) -> (Output, String) {
    let (mut master, mut slave) = (0, 0);
    let size = libc::winsize { ws_row: 24, ws_col: 80, ws_xpixel: 0, ws_ypixel: 0 };
    // SAFETY: openpty writes two descriptors; the name buffer and termios may be null.
    let rc = unsafe { libc::openpty(&mut master, &mut slave, std::ptr::null_mut(), std::ptr::null(), &size) };
    assert_eq!(rc, 0, "openpty: {}", std::io::Error::last_os_error());
    // SAFETY: both descriptors were just opened and are owned here only.
    let (master, slave) = unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) };
    let child = strapsim()
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::from(slave))
        .spawn()
        .expect("strapsim starts");
    // The child holds the only slave descriptor: reading the master ends (EIO) when it exits.
    let reader = std::thread::spawn(move || {
        let mut file = std::fs::File::from(master);
        let mut all = Vec::new();
        let mut buf = [0u8; 4096];
        loop {
            match file.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => all.extend_from_slice(&buf[..n]),
            }
        }
        all
    });
    let out = child.wait_with_output().expect("strapsim runs");
    let tty = reader.join().expect("the pty reader");
    (out, text(&tty))
}

/// What only a bar writes: its frame, rate and ETA (and cursor control).
fn has_bar(s: &str, unit: &str) -> bool {
    s.contains(" [") && s.contains(unit) && s.contains("ETA") && s.contains('\x1b')
}

#[test]
fn a_progress_bar_is_drawn_on_a_terminal_only() {
    let dir = TempDir::new("progress");
    let mc = dir.arg("mc");
    let args = [
        "montecarlo",
        "turn180",
        "--preset",
        "chapter3",
        "--duration",
        "5",
        "--runs",
        "3",
        "--jobs",
        "1",
        "--out",
        &mc,
    ];
    let (tty_out, tty) = on_pty(&args);
    assert!(tty_out.status.success(), "{tty}");
    assert!(has_bar(&tty, "runs"), "no bar on the terminal:\n{tty:?}");
    assert!(tty.contains("montecarlo ["), "{tty:?}");
    // The summary line still comes after the bar.
    assert!(tty.contains("strapsim montecarlo: 3 runs"), "{tty:?}");

    let piped = strapsim().args(args).output().expect("strapsim runs");
    assert!(piped.status.success());
    let err = text(&piped.stderr);
    assert!(
        !has_bar(&err, "runs") && !err.contains('\x1b') && !err.contains("ETA"),
        "a bar in piped stderr:\n{err:?}"
    );
    assert_eq!(tty_out.stdout, piped.stdout, "stdout depends on the terminal");

    let mut quiet = args.to_vec();
    quiet.push("--quiet");
    let (q_out, q_tty) = on_pty(&quiet);
    assert!(q_out.status.success());
    assert!(!q_tty.contains("ETA") && !q_tty.contains('\x1b'), "a bar with --quiet:\n{q_tty:?}");
    assert!(q_tty.contains("strapsim montecarlo: 3 runs"), "{q_tty:?}");
    assert_eq!(q_out.stdout, piped.stdout);
}

#[test]
fn offline_runs_and_tools_show_their_bar_on_a_terminal() {
    let dir = TempDir::new("progress-tools");
    let run_dir = dir.arg("run");
    let (o, tty) = on_pty(&["run", "turn180", "--offline", "--duration", "20", "--out", &run_dir]);
    assert!(o.status.success(), "{tty}");
    assert!(has_bar(&tty, "samples") && tty.contains("run turn180 ["), "{tty:?}");

    let (truth, imu) = (dir.arg("truth.csv"), dir.arg("imu.csv"));
    let (o, tty) =
        on_pty(&["truth", "turn180", "--duration", "20", "--truth-out", &truth, "--imu-out", &imu]);
    assert!(o.status.success(), "{tty}");
    assert!(has_bar(&tty, "samples") && tty.contains("truth ["), "{tty:?}");

    let nav = dir.arg("nav.csv");
    let (o, tty) = on_pty(&["ins", &imu, "--init-from", &truth, "--out", &nav]);
    assert!(o.status.success(), "{tty}");
    // A bar over the input's bytes.
    assert!(has_bar(&tty, "B") && tty.contains("ins ["), "{tty:?}");

    let piped = strapsim().args(["ins", &imu, "--init-from", &truth, "--out", &nav]).output().unwrap();
    assert!(piped.status.success());
    assert!(!text(&piped.stderr).contains("ETA"), "{}", text(&piped.stderr));
}

#[test]
fn a_live_run_shows_the_simulation_time_recorded_on_a_terminal() {
    let dir = TempDir::new("progress-live");
    let out = dir.arg("run");
    let name = run_name("progress-live");
    let args = ["run", "turn180", "--duration", "5", "--name", &name, "--out", &out];
    let (o, tty) = on_pty(&args);
    assert!(o.status.success(), "{tty}");
    assert!(
        has_bar(&tty, "s simulated, x") && tty.contains("run turn180 (nav) [") && tty.contains("/5.0 s"),
        "{tty:?}"
    );
    let stdout = text(&o.stdout);
    assert!(stdout.contains("INS errors vs truth"), "{stdout}");
    assert!(!stdout.contains("ETA") && !stdout.contains('\x1b'), "{stdout}");
}
