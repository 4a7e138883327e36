//! Argument groups several commands share (`#[command(flatten)]`), their value parsers, and
//! their argv form for the processes the launcher starts. Commands depend on this module, never
//! on `cli`.

use std::time::Duration;

use clap::{Args, ValueEnum};
use strapsim_bus::WaitStrategy;
use strapsim_protocol::Topic;
use strapsim_record::Format;

/// The scenario's IMU rate, duration, seed and IMU preset, overridden.
#[derive(Debug, Clone, Copy, Default, PartialEq, Args)]
pub struct Overrides {
    /// Override the scenario's IMU rate, Hz.
    #[arg(long)]
    pub rate: Option<f64>,
    /// Override the scenario's duration, s.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Override the scenario's seed (every stage that draws random numbers derives its streams
    /// from it: imu, gnss, ekf).
    #[arg(long, value_name = "SEED")]
    pub seed: Option<u64>,
    /// Override the IMU preset of the scenario's [imu] table (its other keys still override the
    /// preset), or give a scenario without one an [imu] table of this preset.
    #[arg(long, value_name = "PRESET", value_parser = parse_preset)]
    pub preset: Option<&'static str>,
}

impl Overrides {
    pub fn argv(&self) -> Vec<String> {
        let mut v = Vec::new();
        if let Some(r) = self.rate {
            v.extend(["--rate".into(), r.to_string()]);
        }
        if let Some(d) = self.duration {
            v.extend(["--duration".into(), d.to_string()]);
        }
        if let Some(s) = self.seed {
            v.extend(["--seed".into(), s.to_string()]);
        }
        if let Some(p) = self.preset {
            v.extend(["--preset".into(), p.into()]);
        }
        v
    }
}

/// A built-in IMU preset's name.
pub fn parse_preset(s: &str) -> Result<&'static str, String> {
    strapsim_imu::presets::find(s).map(|p| p.name).ok_or_else(|| strapsim_imu::presets::unknown(s))
}

/// How a live consumer waits for input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum WaitArg {
    /// Sleep on an iceoryx2 event in a WaitSet (no CPU while idle).
    Event,
    /// Busy-poll (lowest latency; one core per process).
    Spin,
    /// Busy-poll for --spin-us after the last input, then sleep on the event.
    SpinThenBlock,
}

/// How live consumers wait for their input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Args)]
pub struct WaitArgs {
    /// How to wait for input.
    #[arg(long, value_enum, default_value_t = WaitArg::Event)]
    pub wait: WaitArg,
    /// Spin budget of --wait spin-then-block, µs.
    #[arg(long, default_value_t = 200, value_name = "US")]
    pub spin_us: u64,
}

impl Default for WaitArgs {
    fn default() -> Self {
        WaitArgs { wait: WaitArg::Event, spin_us: 200 }
    }
}

impl WaitArgs {
    pub fn strategy(&self) -> WaitStrategy {
        match self.wait {
            WaitArg::Event => WaitStrategy::Event,
            WaitArg::Spin => WaitStrategy::Spin,
            WaitArg::SpinThenBlock => WaitStrategy::SpinThenBlock(Duration::from_micros(self.spin_us)),
        }
    }

    pub fn name(&self) -> &'static str {
        match self.wait {
            WaitArg::Event => "event",
            WaitArg::Spin => "spin",
            WaitArg::SpinThenBlock => "spin-then-block",
        }
    }

    pub fn argv(&self) -> Vec<String> {
        vec!["--wait".into(), self.name().into(), "--spin-us".into(), self.spin_us.to_string()]
    }
}

/// Placement of the processes of a run.
#[derive(Debug, Clone, Default, PartialEq, Eq, Args)]
pub struct PinArgs {
    /// CPU per process: `truth=0,ins=1,record=1` or `all=0` (one core for everything).
    #[arg(long, value_delimiter = ',', value_parser = parse_pin)]
    pub pin: Vec<(String, usize)>,
}

impl PinArgs {
    /// The CPU `name` is pinned to, if any.
    pub fn cpu_of(&self, name: &str) -> Option<usize> {
        self.pin
            .iter()
            .find(|(n, _)| n == name)
            .or_else(|| self.pin.iter().find(|(n, _)| n == "all"))
            .map(|(_, c)| *c)
    }

    /// `truth=0,ins=1`, or "not pinned".
    pub fn describe(&self) -> String {
        if self.pin.is_empty() {
            "not pinned".into()
        } else {
            self.pin.iter().map(|(n, c)| format!("{n}={c}")).collect::<Vec<_>>().join(",")
        }
    }
}

/// Real-time scheduling of a run's processes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Args)]
pub struct RtArgs {
    /// Run the real-time chain under SCHED_FIFO: the sources at PRIO, every stage one above the
    /// stages it reads (so a woken consumer preempts its producer at once); the recorder and
    /// the bridge stay under the normal scheduler. `strapsim latency`: the baseline's publisher
    /// at PRIO, its subscriber one above, the probe above the deepest stage. Needs root,
    /// CAP_SYS_NICE or `ulimit -r` ≥ the highest priority; `run` needs --realtime; only with
    /// --wait event.
    #[arg(long, value_name = "PRIO", value_parser = clap::value_parser!(u8).range(1..=98))]
    pub rt_priority: Option<u8>,
}

impl RtArgs {
    /// The base priority if set, after checking that the chain's priorities (`levels` above the
    /// base) fit under SCHED_FIFO's maximum and that nobody busy-polls under it.
    pub fn check(&self, wait: &WaitArgs, levels: usize) -> anyhow::Result<Option<i32>> {
        let Some(base) = self.rt_priority else { return Ok(None) };
        if wait.wait != WaitArg::Event {
            anyhow::bail!(
                "--rt-priority with --wait {}: a polling process under SCHED_FIFO holds its core from \
                 the processes below it, its producer included, for as long as it polls (use --wait \
                 event)",
                wait.name()
            );
        }
        let top = i32::from(base) + levels as i32;
        // SAFETY: a plain query.
        let max = unsafe { libc::sched_get_priority_max(libc::SCHED_FIFO) };
        if top > max {
            anyhow::bail!(
                "--rt-priority {base}: the chain needs {levels} priorities above it, up to {top}, and \
                 SCHED_FIFO ends at {max} (use --rt-priority {} or lower)",
                max - levels as i32
            );
        }
        crate::procs::check_fifo(top)?;
        Ok(Some(i32::from(base)))
    }
}

/// Processes that are not stages but can be pinned.
pub const TOOL_PROCESSES: [&str; 4] = ["all", "record", "probe", "bridge"];

pub fn parse_pin(s: &str) -> Result<(String, usize), String> {
    let (name, cpu) = s.split_once('=').ok_or_else(|| format!("expected PROCESS=CPU, found `{s}`"))?;
    if !crate::stages::names().contains(&name) && !TOOL_PROCESSES.contains(&name) {
        let mut all = vec!["all"];
        all.extend(crate::stages::names());
        all.extend(&TOOL_PROCESSES[1..]);
        return Err(format!("unknown process `{name}` (one of {})", all.join(", ")));
    }
    let cpu: usize =
        cpu.parse().map_err(|_| format!("expected a CPU number after `{name}=`, found `{cpu}`"))?;
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    if cpu >= cpus {
        return Err(format!("CPU {cpu} does not exist on this machine ({cpus} CPUs: 0..{})", cpus - 1));
    }
    Ok((name.to_owned(), cpu))
}

/// Real-time pacing of a run's source.
#[derive(Debug, Clone, Copy, PartialEq, Args)]
pub struct PaceArgs {
    /// Pace the source at the IMU rate against absolute CLOCK_MONOTONIC deadlines
    /// (hardware-in-the-loop); default: as fast as possible.
    #[arg(long)]
    pub realtime: bool,
    /// Real-time speed (with --realtime): 1 real time, 2 twice as fast.
    #[arg(long, default_value_t = 1.0, requires = "realtime")]
    pub speed: f64,
}

impl PaceArgs {
    /// The speed, if paced; an error for a speed that is not a finite number > 0.
    pub fn speed(&self) -> anyhow::Result<Option<f64>> {
        if !(self.speed.is_finite() && (1e-3..=1e3).contains(&self.speed)) {
            anyhow::bail!(
                "--speed: expected a speed in [0.001, 1000] × real time, found {}",
                num(self.speed)
            );
        }
        Ok(self.realtime.then_some(self.speed))
    }
}

/// File format of recordings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FormatArg {
    /// The protocol CSV layouts.
    Csv,
    /// Raw binary dump of the `#[repr(C)]` samples (see README).
    Raw,
}

impl From<FormatArg> for Format {
    fn from(f: FormatArg) -> Format {
        match f {
            FormatArg::Csv => Format::Csv,
            FormatArg::Raw => Format::Raw,
        }
    }
}

impl FormatArg {
    pub fn name(self) -> &'static str {
        match self {
            FormatArg::Csv => "csv",
            FormatArg::Raw => "raw",
        }
    }
}

fn topic_names() -> String {
    Topic::WELL_KNOWN.iter().map(|t| t.as_str()).collect::<Vec<_>>().join(", ")
}

pub fn parse_topic(s: &str) -> Result<Topic, String> {
    Topic::parse(s).ok_or_else(|| format!("unknown topic `{s}` ({})", topic_names()))
}

pub fn parse_expect(s: &str) -> Result<(Topic, usize), String> {
    let (t, n) = s.split_once('=').ok_or_else(|| format!("expected TOPIC=N, found `{s}`"))?;
    let topic = parse_topic(t)?;
    let n = n.parse().map_err(|_| format!("expected a count after `{t}=`, found `{n}`"))?;
    Ok((topic, n))
}

/// `truth=1,imu/ideal=2`.
pub fn expect_argv(expect: &[(Topic, usize)]) -> String {
    expect.iter().map(|(t, n)| format!("{t}={n}")).collect::<Vec<_>>().join(",")
}

/// `nav,truth`.
pub fn topics_argv(topics: &[Topic]) -> String {
    topics.iter().map(|t| t.as_str()).collect::<Vec<_>>().join(",")
}

/// How a stage command joins a live run instead of working on files (`--live`).
#[derive(Debug, Clone, Args)]
pub struct LiveArgs {
    /// Run as a live process over shared memory instead of offline over files.
    #[arg(long)]
    pub live: bool,
    /// The run to join (with --live): topics are `strapsim/v2/<RUN>/<topic>`.
    #[arg(long, value_name = "RUN")]
    pub run: Option<String>,
    /// Chain subscribers to wait for before the first sample, e.g. `nav=1` or
    /// `truth=1,imu/ideal=2` [default: the stages of the chain that read each output].
    #[arg(long, value_name = "TOPIC=N", value_delimiter = ',', value_parser = parse_expect)]
    pub expect: Vec<(Topic, usize)>,
    #[command(flatten)]
    pub wait: WaitArgs,
}

/// Refuses to write an output over one of the inputs (`strapsim imu x.csv --out x.csv` would
/// truncate its input before reading it), before anything is written: the same file by device
/// and inode when the output exists, else by canonical path.
pub fn ensure_distinct(
    inputs: &[(&str, &std::path::Path)],
    outputs: &[(&str, &std::path::Path)],
) -> anyhow::Result<()> {
    use std::os::unix::fs::FileTypeExt;
    use std::os::unix::fs::MetadataExt;
    let device = |p: &std::path::Path| std::fs::metadata(p).is_ok_and(|m| m.file_type().is_char_device());
    let id = |p: &std::path::Path| std::fs::metadata(p).ok().map(|m| (m.dev(), m.ino()));
    let canonical = |p: &std::path::Path| -> Option<std::path::PathBuf> {
        let parent = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(std::path::Path::new("."));
        Some(parent.canonicalize().ok()?.join(p.file_name()?))
    };
    for (i, (oname, out)) in outputs.iter().enumerate() {
        let others = inputs.iter().chain(&outputs[..i]);
        for (iname, input) in others {
            // `/dev/null` (or a terminal) twice is not one file overwriting another.
            if device(out) {
                continue;
            }
            let same = match (id(out), id(input)) {
                (Some(a), Some(b)) => a == b,
                _ => canonical(out).is_some_and(|o| canonical(input).is_some_and(|i| i == o)),
            };
            if same {
                anyhow::bail!(
                    "{oname} {} is the same file as {iname} {}: refusing to overwrite it (nothing was written)",
                    out.display(),
                    input.display()
                );
            }
        }
    }
    Ok(())
}

/// A number as a user wrote it: `1e300`, `1e-9`, `0.5`, `250` (Rust's `{}` would print every
/// digit of 1e300).
pub fn num(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e9).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// How a Zenoh bridge process reaches the other side: exactly one of `--connect`, `--listen`,
/// `--zenoh-config`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Args)]
pub struct LinkArgs {
    /// Zenoh: connect to this endpoint, `tcp/HOST:PORT` (repeat or comma-separate for several);
    /// the session reconnects while it is down.
    #[arg(long, value_name = "ENDPOINT", value_delimiter = ',')]
    pub connect: Vec<String>,
    /// Zenoh: listen on this endpoint, `tcp/HOST:PORT`, for the other side to connect.
    #[arg(long, value_name = "ENDPOINT", value_delimiter = ',')]
    pub listen: Vec<String>,
    /// Zenoh: a JSON5 configuration file, used as it is (instead of --connect/--listen, which
    /// make a peer without multicast scouting or gossip).
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<std::path::PathBuf>,
}

impl LinkArgs {
    pub fn is_empty(&self) -> bool {
        self.connect.is_empty() && self.listen.is_empty() && self.zenoh_config.is_none()
    }

    pub fn argv(&self) -> Vec<String> {
        let mut v = Vec::new();
        if !self.connect.is_empty() {
            v.extend(["--connect".into(), self.connect.join(",")]);
        }
        if !self.listen.is_empty() {
            v.extend(["--listen".into(), self.listen.join(",")]);
        }
        if let Some(f) = &self.zenoh_config {
            v.extend(["--zenoh-config".into(), f.display().to_string()]);
        }
        v
    }

    /// The link these arguments name.
    #[cfg(feature = "zenoh")]
    pub fn link(&self) -> anyhow::Result<strapsim_bridge::Link> {
        use strapsim_bridge::Link;
        let given = [!self.connect.is_empty(), !self.listen.is_empty(), self.zenoh_config.is_some()];
        match given.iter().filter(|&&g| g).count() {
            0 => anyhow::bail!(
                "name the other side: --connect tcp/HOST:PORT, --listen tcp/HOST:PORT or --zenoh-config FILE"
            ),
            1 => {}
            _ => anyhow::bail!("give one of --connect, --listen and --zenoh-config, not several"),
        }
        let link = if let Some(f) = &self.zenoh_config {
            Link::ConfigFile(f.clone())
        } else if !self.connect.is_empty() {
            Link::Connect(self.connect.clone())
        } else {
            Link::Listen(self.listen.clone())
        };
        // Endpoints are checked here, before anything is opened.
        let flag = if self.connect.is_empty() { "--listen" } else { "--connect" };
        link.entries().map_err(|e| anyhow::anyhow!("{flag}: {e}"))?;
        Ok(link)
    }
}

/// A time option in seconds: finite and in [0.001, 86400] s.
pub fn seconds(flag: &str, s: f64) -> anyhow::Result<std::time::Duration> {
    if !(s.is_finite() && (0.001..=86_400.0).contains(&s)) {
        anyhow::bail!("{flag}: expected a time in [0.001, 86400] s, found {s}");
    }
    Ok(std::time::Duration::from_secs_f64(s))
}

/// `--idle-timeout-s` of a Zenoh receiver (`record --zenoh`, `bridge --from-zenoh`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Args)]
pub struct IdleArgs {
    /// Receiving from Zenoh: fail when a topic that has not ended stays silent this long, s.
    /// Given, it also bounds the wait for a topic's first sample [default: 30 s once samples
    /// flow, the wait for the first sample unbounded]. A sender that goes away (its liveliness
    /// token is gone) ends the receiver at once, whatever this is.
    #[arg(long, value_name = "S")]
    pub idle_timeout_s: Option<f64>,
}

impl IdleArgs {
    pub fn is_given(&self) -> bool {
        self.idle_timeout_s.is_some()
    }

    pub fn argv(&self) -> Vec<String> {
        self.idle_timeout_s.map_or_else(Vec::new, |s| vec!["--idle-timeout-s".into(), s.to_string()])
    }

    /// How long a key may stay silent before its end of stream. Given, it bounds the wait for
    /// the first sample too; not given, the wait for the first sample is unbounded and 30 s
    /// apply once samples flow (`strapsim_bridge::DEFAULT_IDLE_LIMIT`).
    #[cfg(feature = "zenoh")]
    pub fn limit(&self) -> anyhow::Result<strapsim_bridge::IdleLimit> {
        match self.idle_timeout_s {
            None => Ok(strapsim_bridge::DEFAULT_IDLE_LIMIT),
            Some(s) => {
                Ok(strapsim_bridge::IdleLimit { limit: seconds("--idle-timeout-s", s)?, before_first: true })
            }
        }
    }
}
