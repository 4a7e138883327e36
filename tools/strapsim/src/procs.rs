//! The processes of a live run: starting the chain (one process per stage plus the recorder),
//! watching them, stopping them, and what each one cost.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use strapsim_bus::cleanup_dead_nodes;
use strapsim_protocol::Topic;

use crate::args::{FormatArg, Overrides, PaceArgs, PinArgs, WaitArgs};
use crate::chain::Chain;
use crate::cmd::record::RecordArgs;
use crate::cmd::stage::StageArgs;
use crate::report::StageRow;

/// One child process of a live run.
#[derive(Debug)]
pub struct Process {
    pub name: &'static str,
    pub child: Child,
    pub log: PathBuf,
    exit: Option<Exit>,
}

/// How a child ended, and what it cost.
#[derive(Debug, Clone, Copy)]
struct Exit {
    code: Option<i32>,
    signal: Option<i32>,
    user_s: f64,
    sys_s: f64,
}

impl Exit {
    fn ok(&self) -> bool {
        self.code == Some(0)
    }

    fn describe(&self) -> String {
        match (self.code, self.signal) {
            (Some(c), _) => format!("exited with status {c}"),
            (None, Some(s)) => format!("was killed by signal {s} ({})", signal_name(s)),
            _ => "ended".into(),
        }
    }
}

/// The name of signal `s`, for messages.
pub fn signal_name(s: i32) -> &'static str {
    match s {
        libc::SIGHUP => "SIGHUP",
        libc::SIGKILL => "SIGKILL",
        libc::SIGTERM => "SIGTERM",
        libc::SIGINT => "SIGINT",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        _ => "signal",
    }
}

/// Reaps `pid` if it has ended (or waits for it when `block`), with its CPU usage.
fn reap(pid: u32, block: bool) -> Option<Exit> {
    let mut status = 0;
    // SAFETY: rusage is plain data; wait4 writes it and `status` for our own child.
    let mut usage: libc::rusage = unsafe { core::mem::zeroed() };
    let flags = if block { 0 } else { libc::WNOHANG };
    // SAFETY: pid is a child of this process that has not been reaped yet.
    let r = unsafe { libc::wait4(pid as libc::pid_t, &mut status, flags, &mut usage) };
    if r <= 0 {
        return None;
    }
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    Some(Exit {
        code: libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status)),
        signal: libc::WIFSIGNALED(status).then(|| libc::WTERMSIG(status)),
        user_s: secs(usage.ru_utime),
        sys_s: secs(usage.ru_stime),
    })
}

/// The CPU this process has used so far, as a row of the run summary.
pub fn own_usage(name: &str) -> StageRow {
    // SAFETY: rusage is plain data written by getrusage.
    let mut u: libc::rusage = unsafe { core::mem::zeroed() };
    // SAFETY: RUSAGE_SELF of this process.
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    let (user_s, sys_s) = (secs(u.ru_utime), secs(u.ru_stime));
    StageRow {
        name: name.into(),
        pid: std::process::id(),
        exit: Some(0),
        signal: None,
        user_s,
        sys_s,
        cpu_s: user_s + sys_s,
        log: None,
    }
}

/// Starts `strapsim ARGS` as the process `name`, its output into `logs/<name>.log`.
///
/// The child dies with this process: Linux's `PR_SET_PDEATHSIG` sends it SIGTERM when the
/// launcher ends for any reason (SIGKILL included), which every stage handles like a Ctrl-C,
/// within a second. A process group with a watchdog would need the launcher alive to act; the
/// kernel's parent-death signal does not. `STRAPSIM_LAUNCHER_PID` tells the child's start
/// barrier which processes belong to the run.
///
/// With `cpu`, the process runs on that CPU from its first instruction (its affinity is set
/// between fork and exec, so every thread it starts inherits it and nothing of it ever runs
/// elsewhere). With `fifo`, it runs under SCHED_FIFO at that priority from its start too.
pub fn spawn(
    name: &'static str,
    args: &[String],
    logs: &Path,
    cpu: Option<usize>,
    fifo: Option<i32>,
) -> Result<Process> {
    use std::os::unix::process::CommandExt;
    let exe = std::env::current_exe().context("cannot find the strapsim executable")?;
    let log = logs.join(format!("{name}.log"));
    let out = File::create(&log).with_context(|| format!("cannot create {}", log.display()))?;
    let err = out.try_clone()?;
    let launcher = std::process::id();
    let mut cmd = Command::new(exe);
    cmd.args(args)
        .env(strapsim_bus::LAUNCHER_PID_ENV, launcher.to_string())
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err);
    if let Some(cpu) = cpu {
        pin_at_start(&mut cmd, cpu);
    }
    if let Some(prio) = fifo {
        fifo_at_start(&mut cmd, prio);
    }
    // SAFETY: between fork and exec only async-signal-safe calls (prctl, getppid, raise).
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong, 0, 0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The launcher may have died before the prctl: then nobody would signal us.
            if libc::getppid() as u32 != launcher {
                libc::raise(libc::SIGTERM);
            }
            Ok(())
        });
    }
    let child = cmd.spawn().with_context(|| {
        let on = cpu.map(|c| format!(" on CPU {c}")).unwrap_or_default();
        let fifo = fifo.map(|p| format!(" under SCHED_FIFO priority {p}")).unwrap_or_default();
        format!("cannot start the {name} process{on}{fifo}")
    })?;
    Ok(Process { name, child, log, exit: None })
}

/// Stops the children that still run: SIGTERM, then SIGKILL after `grace`.
pub fn stop_all(procs: &mut [Process], grace: Duration) {
    for p in procs.iter().filter(|p| p.exit.is_none()) {
        // SAFETY: signalling our own, not yet reaped, child.
        unsafe { libc::kill(p.child.id() as libc::pid_t, libc::SIGTERM) };
    }
    let start = Instant::now();
    while procs.iter().any(|p| p.exit.is_none()) && start.elapsed() < grace {
        for p in procs.iter_mut().filter(|p| p.exit.is_none()) {
            p.exit = reap(p.child.id(), false);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    for p in procs.iter_mut().filter(|p| p.exit.is_none()) {
        let _ = p.child.kill();
        p.exit = reap(p.child.id(), true);
    }
    cleanup_dead_nodes();
}

fn log_tail(path: &Path, lines: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let all: Vec<&str> = text.lines().collect();
    all[all.len().saturating_sub(lines)..].iter().map(|l| format!("    {l}\n")).collect()
}

/// The CPUs the calling thread may run on.
pub fn affinity() -> Result<libc::cpu_set_t> {
    // SAFETY: cpu_set_t is plain data, written by sched_getaffinity within its size.
    let mut set: libc::cpu_set_t = unsafe { core::mem::zeroed() };
    let r = unsafe { libc::sched_getaffinity(0, size_of::<libc::cpu_set_t>(), &mut set) };
    if r != 0 {
        bail!("cannot read this process's CPU affinity: {}", std::io::Error::last_os_error());
    }
    Ok(set)
}

/// The set of one CPU.
pub fn one_cpu(cpu: usize) -> libc::cpu_set_t {
    // SAFETY: cpu_set_t is plain data; CPU_ZERO/CPU_SET write within it.
    let mut set: libc::cpu_set_t = unsafe { core::mem::zeroed() };
    unsafe {
        libc::CPU_ZERO(&mut set);
        libc::CPU_SET(cpu, &mut set);
    }
    set
}

/// Sets the CPUs every thread of this process may run on (the threads a library started, such
/// as Zenoh's runtime, included; threads started later inherit it from their creator).
pub fn set_process_affinity(set: &libc::cpu_set_t) -> Result<()> {
    let tasks = std::fs::read_dir("/proc/self/task").context("cannot list this process's threads")?;
    for task in tasks {
        let Some(tid) = task?.file_name().to_str().and_then(|t| t.parse::<libc::pid_t>().ok()) else {
            continue;
        };
        // SAFETY: a valid cpu set; a thread that ended meanwhile only makes the call fail.
        let r = unsafe { libc::sched_setaffinity(tid, size_of::<libc::cpu_set_t>(), set) };
        if r != 0 {
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() != Some(libc::ESRCH) {
                bail!("cannot set the CPU affinity of thread {tid}: {e}");
            }
        }
    }
    Ok(())
}

/// Runs the child of `cmd` on `cpu` from its start: set between fork and exec, so every thread
/// it creates inherits it (a process pinned after its spawn has threads that may not be).
pub fn pin_at_start(cmd: &mut Command, cpu: usize) -> &mut Command {
    use std::os::unix::process::CommandExt;
    let set = one_cpu(cpu);
    // SAFETY: between fork and exec only sched_setaffinity (async-signal-safe), on a cpu set
    // made before the fork.
    unsafe {
        cmd.pre_exec(move || {
            if libc::sched_setaffinity(0, size_of::<libc::cpu_set_t>(), &set) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        })
    }
}

/// The scheduling parameters of SCHED_FIFO at `prio`, or of the normal scheduler (None).
fn sched_params(prio: Option<i32>) -> (libc::c_int, libc::sched_param) {
    match prio {
        Some(p) => (libc::SCHED_FIFO, libc::sched_param { sched_priority: p }),
        None => (libc::SCHED_OTHER, libc::sched_param { sched_priority: 0 }),
    }
}

/// Runs the child of `cmd` under SCHED_FIFO at `prio` from its start (set between fork and
/// exec, like [`pin_at_start`]).
pub fn fifo_at_start(cmd: &mut Command, prio: i32) -> &mut Command {
    use std::os::unix::process::CommandExt;
    let (policy, param) = sched_params(Some(prio));
    // SAFETY: between fork and exec only sched_setscheduler (async-signal-safe), on parameters
    // made before the fork.
    unsafe {
        cmd.pre_exec(move || {
            if libc::sched_setscheduler(0, policy, &param) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        })
    }
}

/// Puts the calling thread under SCHED_FIFO at `prio`, or back under the normal scheduler
/// (None); the bus's clean-up thread stays where it is.
pub fn set_scheduler(prio: Option<i32>) -> Result<()> {
    let (policy, param) = sched_params(prio);
    // SAFETY: valid parameters for the calling thread.
    if unsafe { libc::sched_setscheduler(0, policy, &param) } != 0 {
        return Err(fifo_error(prio, std::io::Error::last_os_error()));
    }
    Ok(())
}

fn fifo_error(prio: Option<i32>, e: std::io::Error) -> anyhow::Error {
    match prio {
        Some(p) => anyhow::anyhow!(
            "cannot run under SCHED_FIFO priority {p}: {e} (needs root, CAP_SYS_NICE or `ulimit -r` ≥ {p})"
        ),
        None => anyhow::anyhow!("cannot return to the normal scheduler: {e}"),
    }
}

/// Whether this process may use SCHED_FIFO up to `prio`: tried on the calling thread, which is
/// put back under its policy after.
pub fn check_fifo(prio: i32) -> Result<()> {
    let mut old = libc::sched_param { sched_priority: 0 };
    // SAFETY: plain queries of the calling thread into a valid sched_param.
    let policy = unsafe { libc::sched_getscheduler(0) };
    if policy < 0 || unsafe { libc::sched_getparam(0, &mut old) } != 0 {
        bail!("cannot read this process's scheduling policy: {}", std::io::Error::last_os_error());
    }
    set_scheduler(Some(prio)).context("--rt-priority")?;
    // SAFETY: the calling thread's own policy and parameters, as read above.
    if unsafe { libc::sched_setscheduler(0, policy, &old) } != 0 {
        bail!("cannot restore this process's scheduling policy: {}", std::io::Error::last_os_error());
    }
    Ok(())
}

/// Starts `cmd`, on `cpu` from its start if given ([`pin_at_start`]); `what` names the
/// process in the error.
pub fn spawn_on(cmd: &mut Command, cpu: Option<usize>, what: &str) -> Result<Child> {
    if let Some(cpu) = cpu {
        pin_at_start(cmd, cpu);
    }
    cmd.spawn().with_context(|| match cpu {
        Some(cpu) => format!("cannot start {what} on CPU {cpu}"),
        None => format!("cannot start {what}"),
    })
}

/// `result`, after stopping and reaping `child` if it is an error (a helper process that
/// would otherwise run on alone).
pub fn stop_on_error<T>(child: &mut Child, result: Result<T>) -> Result<T> {
    if result.is_err() {
        let _ = child.kill();
        let _ = child.wait();
    }
    result
}

/// Pins process `pid` (0: this one) to `cpu`.
pub fn pin(pid: u32, cpu: usize) -> Result<()> {
    let set = one_cpu(cpu);
    // SAFETY: a valid cpu set for an existing process.
    let r = unsafe { libc::sched_setaffinity(pid as libc::pid_t, size_of::<libc::cpu_set_t>(), &set) };
    if r != 0 {
        bail!("cannot pin pid {pid} to CPU {cpu}: {}", std::io::Error::last_os_error());
    }
    Ok(())
}

/// What a live chain consists of and how its processes run.
#[derive(Debug, Clone)]
pub struct ChainSpec<'a> {
    pub run: &'a str,
    pub scenario_path: &'a Path,
    pub logs: &'a Path,
    pub chain: &'a Chain,
    /// Topics the run's recorder records into `record_dir` (none: no recorder).
    pub recorded: &'a [Topic],
    pub record_dir: &'a Path,
    pub format: FormatArg,
    /// Topics another chain member (the latency probe) subscribes to.
    pub probed: &'a [Topic],
    pub overrides: Overrides,
    pub wait: WaitArgs,
    pub pins: &'a PinArgs,
    /// Real-time pacing of the sources.
    pub pace: PaceArgs,
    /// Where the source writes its pacing statistics (real time only).
    pub pacing_out: Option<PathBuf>,
    /// The stages' stall limit, s.
    pub stall_timeout_s: f64,
    /// SCHED_FIFO priority of the sources (`--rt-priority`); every stage runs at it plus its
    /// depth in the chain ([`Chain::depths`]). None: the normal scheduler.
    pub fifo: Option<i32>,
    /// Further chain members the launcher starts (the Zenoh bridge): counted by the start
    /// barrier of the topics they read, watched like the stages.
    pub extra: &'a [Extra],
}

/// A chain member besides the stages, the recorder and the probe.
#[derive(Debug, Clone, PartialEq)]
pub struct Extra {
    pub name: &'static str,
    /// Its `strapsim` arguments.
    pub argv: Vec<String>,
    /// The topics it subscribes to as a chain member.
    pub reads: Vec<Topic>,
}

impl ChainSpec<'_> {
    /// Chain subscribers of `topic`: its stages, the recorder, the probe.
    fn expected(&self, topic: Topic) -> usize {
        self.chain.readers(topic)
            + usize::from(self.recorded.contains(&topic))
            + usize::from(self.probed.contains(&topic))
            + self.extra.iter().filter(|e| e.reads.contains(&topic)).count()
    }
}

/// Starts the processes of a chain (recorder first, sources last), pinned as asked.
pub fn spawn_chain(c: &ChainSpec<'_>) -> Result<Vec<Process>> {
    // (name, arguments, SCHED_FIFO priority)
    let mut specs: Vec<(&'static str, Vec<String>, Option<i32>)> = Vec::new();
    if !c.recorded.is_empty() {
        let rec = RecordArgs {
            run: c.run.to_owned(),
            topic: c.recorded.to_vec(),
            out: c.record_dir.to_owned(),
            format: c.format,
            from_start: true,
            lossless: false,
            zenoh: false,
            link: Default::default(),
            idle: crate::args::IdleArgs::default(),
            wait: c.wait,
        };
        specs.push(("record", rec.argv(), None));
    }
    for e in c.extra {
        specs.push((e.name, e.argv.clone(), None));
    }
    let depths = c.chain.depths();
    let (sources, stages): (Vec<_>, Vec<_>) =
        c.chain.members.iter().zip(depths).partition(|(m, _)| m.is_source());
    for (m, depth) in stages.into_iter().chain(sources) {
        let stage = StageArgs {
            name: m.name().to_owned(),
            scenario: c.scenario_path.display().to_string(),
            run: c.run.to_owned(),
            expect: m.outputs.iter().map(|&t| (t, c.expected(t))).collect(),
            input: Vec::new(),
            overrides: c.overrides,
            wait: c.wait,
            pace: if m.is_source() { c.pace } else { PaceArgs { realtime: false, speed: 1.0 } },
            pacing_out: if m.is_source() && c.pace.realtime { c.pacing_out.clone() } else { None },
            stall_timeout: c.stall_timeout_s,
        };
        let fifo = c.fifo.map(|base| base + depth as i32);
        specs.push((m.name(), stage.argv(), fifo));
    }
    let mut procs = Vec::new();
    for (name, args, fifo) in specs {
        let started = spawn(name, &args, c.logs, c.pins.cpu_of(name), fifo);
        match started {
            Ok(p) => procs.push(p),
            Err(e) => {
                stop_all(&mut procs, Duration::from_millis(500));
                return Err(e);
            }
        }
    }
    note!(
        "strapsim run {}: started {} (pids {})",
        c.run,
        procs.iter().map(|p| p.name).collect::<Vec<_>>().join(", "),
        procs.iter().map(|p| p.child.id().to_string()).collect::<Vec<_>>().join(", ")
    );
    Ok(procs)
}

/// How long the launcher waits, after a stage failed only because its upstream went away, for
/// the failure that caused it: a stage that fails drops its publishers at once, and its
/// subscribers may exit before it does.
const CAUSE_GRACE: Duration = Duration::from_millis(250);

/// Reaps the children that have ended; returns the index of the first that failed, preferring a
/// cause to a consequence: a stage that failed because its upstream went away is named only if
/// no other failure shows up within [`CAUSE_GRACE`].
pub fn poll(procs: &mut [Process]) -> Option<usize> {
    // Each failure's log is read once, when it is reaped.
    let consequence = |p: &Process| log_tail(&p.log, 8).contains(strapsim_bus::error::UPSTREAM_GONE_MESSAGE);
    let mut failed = reap_ended(procs);
    let first = *failed.first()?;
    let start = Instant::now();
    loop {
        if let Some(&i) = failed.iter().find(|&&i| !consequence(&procs[i])) {
            return Some(i);
        }
        if start.elapsed() >= CAUSE_GRACE || all_ended(procs) {
            return Some(first);
        }
        std::thread::sleep(Duration::from_millis(2));
        failed = reap_ended(procs);
    }
}

/// Reaps the children that have ended; the indices of those that failed.
fn reap_ended(procs: &mut [Process]) -> Vec<usize> {
    let mut failed = Vec::new();
    for (i, p) in procs.iter_mut().enumerate().filter(|(_, p)| p.exit.is_none()) {
        p.exit = reap(p.child.id(), false);
        if matches!(p.exit, Some(e) if !e.ok()) {
            failed.push(i);
        }
    }
    failed
}

/// Whether every child has ended.
pub fn all_ended(procs: &[Process]) -> bool {
    procs.iter().all(|p| p.exit.is_some())
}

/// Waits up to `limit` for every child to end (the stages exit after the end of the stream).
/// A child that fails, the limit passing or a termination signal stops the rest of run `run`
/// and is the error ([`fail_run`]).
pub fn wait_all_ended(run: &str, procs: &mut [Process], limit: Duration) -> Result<()> {
    let start = Instant::now();
    while !all_ended(procs) {
        if let Some(i) = poll(procs) {
            return Err(fail_run(run, procs, StopReason::Failed(i)));
        }
        if strapsim_bus::stop_requested() {
            return Err(fail_run(run, procs, StopReason::Interrupted));
        }
        if start.elapsed() > limit {
            return Err(fail_run(run, procs, StopReason::NotEnded { waited: start.elapsed() }));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(())
}

/// Why the launcher stops the processes of a run ([`fail_run`]).
#[derive(Debug, Clone, Copy)]
pub enum StopReason {
    /// Process `procs[i]` failed or died.
    Failed(usize),
    /// A termination signal (or a stop request) reached the launcher.
    Interrupted,
    /// Stages still ran `waited` after the end of the stream.
    NotEnded { waited: Duration },
    /// The launcher's own work failed; the error it returns says how.
    LauncherFailed,
}

/// Stops the chain after a failure or an interruption and says why.
pub fn fail_run(run: &str, procs: &mut [Process], why: StopReason) -> anyhow::Error {
    let running: Vec<String> = procs
        .iter()
        .filter(|p| p.exit.is_none())
        .map(|p| format!("stage `{}` (pid {}, log {})", p.name, p.child.id(), p.log.display()))
        .collect();
    let running = if running.is_empty() { "stages".to_owned() } else { running.join(", ") };
    // Within the second the lifecycle promises: the stages check for a stop every 10 ms.
    stop_all(procs, Duration::from_millis(900));
    match why {
        StopReason::Failed(i) => {
            let p = &procs[i];
            let e = p.exit.expect("reaped");
            let tail = log_tail(&p.log, 8);
            let log = match tail.trim() {
                "" => format!("Its log {} is empty", p.log.display()),
                _ => format!("Last lines of {}:\n{tail}", p.log.display()),
            };
            anyhow::anyhow!(
                "stage `{}` (pid {}) {}; the run was stopped. {log}",
                p.name,
                p.child.id(),
                e.describe()
            )
        }
        StopReason::Interrupted => anyhow::anyhow!(
            "interrupted by {}: every stage of run {run} was stopped",
            strapsim_bus::stop_signal().map_or("a stop request", signal_name)
        ),
        StopReason::NotEnded { waited } => anyhow::anyhow!(
            "{} still ran {:.1} s after the end of the stream (stopped, or stuck? see the log): every \
             stage of run {run} was stopped",
            running,
            waited.as_secs_f64()
        ),
        StopReason::LauncherFailed => {
            anyhow::anyhow!("every stage of run {run} was stopped after the launcher failed")
        }
    }
}

/// The `stages` rows of summary.json.
pub fn rows(procs: &[Process]) -> Vec<StageRow> {
    procs
        .iter()
        .map(|p| {
            let e = p.exit.unwrap_or(Exit { code: None, signal: None, user_s: 0.0, sys_s: 0.0 });
            StageRow {
                name: p.name.into(),
                pid: p.child.id(),
                exit: e.code,
                signal: e.signal,
                user_s: e.user_s,
                sys_s: e.sys_s,
                cpu_s: e.user_s + e.sys_s,
                log: Some(p.log.clone()),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_whose_stages_do_not_end_is_stopped_naming_them() {
        let child = Command::new("sleep").arg("60").spawn().unwrap();
        let pid = child.id();
        let log = PathBuf::from("runs/r/logs/ins.log");
        let mut procs = [Process { name: "ins", child, log, exit: None }];
        let e = fail_run("r", &mut procs, StopReason::NotEnded { waited: Duration::from_secs(10) });
        assert_eq!(
            e.to_string(),
            format!(
                "stage `ins` (pid {pid}, log runs/r/logs/ins.log) still ran 10.0 s after the end of the \
                 stream (stopped, or stuck? see the log): every stage of run r was stopped"
            )
        );
        assert_eq!(procs[0].exit.and_then(|e| e.signal), Some(libc::SIGTERM));
    }
}
