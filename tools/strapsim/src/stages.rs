//! The stage table: every stage a chain can have, declared once.
//!
//! A row names the stage (its process, its `chain/<name>` subscriber port, its `--pin` name and
//! log file), the scenario table it reads, its input and output topics, and the factory that
//! builds its pure [`Stage`] or [`Source`] from the scenario. The launcher, the live stage
//! process (`strapsim stage NAME`), the offline twin, the latency probe, `--pin`, `topics` and
//! `protocol --describe` all read this table: adding a stage is a pure crate plus one row.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use strapsim_analysis::latency::Pacing as PacingStats;
use strapsim_bus::{Bus, Pacing, Wiring, run_source, run_stage};
use strapsim_denoise::DenoiseConfig;
use strapsim_ekf::{Ekf, EkfConfig, EkfSpec, EkfStage, ReceiverModel, SensorModel};
use strapsim_gnss::{GnssConfig, GnssSpec, Receiver, Schedule};
use strapsim_imu::{Calibration, Compensation, ImuConfig, ImuStage};
use strapsim_ins::{Ins, InsConfig, SampleConvention, Scheme};
use strapsim_protocol::{AnySample, Driver, NavState, Ports, Source, SourceDriver, Stage, Topic, ns_to_s};

use crate::replay::{Replay, ReplaySpec};
use crate::report::PacingReport;
use crate::scenario::Scenario;

/// How a stage relates to its scenario table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Table {
    /// Always in the chain; reads no table.
    None,
    /// Always in the chain; reads this table if the scenario has it.
    Optional(&'static str),
    /// In the chain only when the scenario has this table, which configures it.
    Enables(&'static str),
}

/// One row of the stage table.
#[derive(Debug)]
pub struct StageDef {
    /// The stage's name: process, `chain/<name>` port, `--pin` name, `logs/<name>.log`.
    pub name: &'static str,
    /// What it does, in a few words.
    pub about: &'static str,
    pub table: Table,
    /// Each input port's topic: the first topic of its list that an earlier stage of the chain
    /// publishes.
    pub inputs: &'static [&'static [Topic]],
    /// Each output port's topic.
    pub outputs: &'static [Topic],
    /// Builds the pure stage from the scenario (rate and duration overrides applied); the
    /// instance name for a named instance of the stage.
    pub build: fn(&Scenario, Option<&str>) -> Result<Built>,
    /// The named instances of the stage the scenario asks for besides the stage itself.
    pub instances: fn(&Scenario) -> Result<Vec<Instance>>,
}

/// A named instance of a stage: a second process of the same row, on its own input, that
/// publishes the instance topics `<output>/<name>` (`nav/raw`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Instance {
    pub name: String,
    /// Its one input port's topic.
    pub input: Topic,
}

fn no_instances(_: &Scenario) -> Result<Vec<Instance>> {
    Ok(Vec::new())
}

/// Every stage, in chain order: a stage's inputs come from the rows above it.
pub const STAGES: &[StageDef] = &[
    StageDef {
        name: "truth",
        about: "truth trajectory and ideal IMU (SPEC §3)",
        table: Table::None,
        inputs: &[],
        outputs: &[Topic::TRUTH, Topic::IMU_IDEAL],
        build: build_truth,
        instances: no_instances,
    },
    StageDef {
        name: "imu",
        about: "IMU error model (SPEC §4)",
        table: Table::Enables("imu"),
        inputs: &[&[Topic::IMU_IDEAL]],
        outputs: &[Topic::IMU_RAW, Topic::IMU_ERRORS],
        build: build_imu,
        instances: no_instances,
    },
    StageDef {
        name: "denoise",
        about: "wavelet / low-pass denoising (SPEC §7)",
        table: Table::Enables("denoise"),
        inputs: &[&[Topic::IMU_RAW, Topic::IMU_IDEAL]],
        outputs: &[Topic::IMU_CLEAN],
        build: build_denoise,
        instances: no_instances,
    },
    StageDef {
        name: "ins",
        about: "strapdown INS (SPEC §6); each [ins.NAME] adds an instance ins.NAME -> nav/NAME",
        table: Table::Optional("ins"),
        inputs: &[&[Topic::IMU_CLEAN, Topic::IMU_RAW, Topic::IMU_IDEAL]],
        outputs: &[Topic::NAV],
        build: build_ins,
        instances: ins_instances,
    },
    StageDef {
        name: "gnss",
        about: "GNSS / vision receiver fixes (SPEC §9)",
        table: Table::Enables("gnss"),
        inputs: &[&[Topic::TRUTH]],
        outputs: &[Topic::GNSS],
        build: build_gnss,
        instances: no_instances,
    },
    StageDef {
        name: "ekf",
        about: "loosely coupled GNSS/INS error-state EKF (SPEC §9)",
        table: Table::Enables("ekf"),
        inputs: &[&[Topic::IMU_CLEAN, Topic::IMU_RAW, Topic::IMU_IDEAL], &[Topic::GNSS]],
        outputs: &[Topic::NAV_AIDED, Topic::EKF_STATE],
        build: build_ekf,
        instances: no_instances,
    },
    StageDef {
        name: "fixture",
        about: "test fixture: a fixed gain on the ideal IMU",
        table: Table::Enables("fixture"),
        inputs: &[&[Topic::IMU_IDEAL]],
        outputs: &[strapsim_fixture::TOPIC],
        build: |s, _| {
            let spec: strapsim_fixture::FixtureSpec = s.section("fixture")?.context("no [fixture] table")?;
            Ok(Built::stage(strapsim_fixture::Gain(spec.gain)))
        },
        instances: no_instances,
    },
];

/// The replay of a recorded IMU log (`strapsim run --replay`, or a `[replay]` table): with it,
/// the chain starts at the log's topic. The truth source and the stages that publish that topic
/// or read what only they publish are left out (the chain has no truth: no gnss, no ekf). Not a
/// row of [`STAGES`]: its output topic is the table's `topic`, and the built-in scenarios never
/// have it.
pub static REPLAY: StageDef = StageDef {
    name: "replay",
    about: "a recorded IMU log (protocol CSV, raw or EuRoC) on an IMU topic",
    table: Table::Enables("replay"),
    inputs: &[],
    outputs: &[Topic::IMU_RAW],
    build: build_replay,
    instances: no_instances,
};

/// Every stage definition: the table's rows, then [`REPLAY`].
fn all() -> impl Iterator<Item = &'static StageDef> {
    STAGES.iter().chain(std::iter::once(&REPLAY))
}

/// The row of stage `name`.
pub fn find(name: &str) -> Option<&'static StageDef> {
    all().find(|d| d.name == name)
}

/// Makes the topics the table declares known to [`Topic::parse`] (the well-known ones are).
pub fn register_topics() {
    STAGES.iter().flat_map(|d| d.outputs).for_each(|&t| Topic::register(t));
}

/// The stage whose row publishes `topic`.
pub fn publisher_of(topic: Topic) -> Option<&'static StageDef> {
    STAGES.iter().find(|d| d.outputs.contains(&topic))
}

/// The table as text: one line per stage with its topics (`strapsim stage --help`).
pub fn describe() -> String {
    let mut out = String::from("STAGES (the stage table):\n");
    for d in all() {
        let inputs: Vec<String> =
            d.inputs.iter().map(|c| c.iter().map(|t| t.as_str()).collect::<Vec<_>>().join("|")).collect();
        let table = match d.table {
            Table::None => String::new(),
            Table::Optional(t) => format!(", reads [{t}]"),
            Table::Enables(t) => format!(", runs with [{t}]"),
        };
        out += &format!(
            "    {:<8} {} -> {}: {}{table}\n",
            d.name,
            if inputs.is_empty() { "(source)".to_owned() } else { inputs.join(", ") },
            d.outputs.iter().map(|t| t.as_str()).collect::<Vec<_>>().join(", "),
            d.about
        );
    }
    out
}

/// The names of every stage, for messages.
pub fn names() -> Vec<&'static str> {
    all().map(|d| d.name).collect()
}

/// The scenario tables the stages read.
pub fn config_tables() -> impl Iterator<Item = &'static str> {
    all().filter_map(|d| match d.table {
        Table::None => None,
        Table::Optional(t) | Table::Enables(t) => Some(t),
    })
}

fn build_truth(s: &Scenario, _: Option<&str>) -> Result<Built> {
    Ok(Built::source(s.generator()?))
}

fn build_imu(s: &Scenario, _: Option<&str>) -> Result<Built> {
    let spec = s.imu_spec()?;
    let cfg = ImuConfig::from_spec(&s.source(), &spec, "imu")?;
    let mut stage = ImuStage::new(&cfg, s.seed, s.trajectory.imu_rate_hz)
        .with_context(|| format!("[imu] of scenario {}", s.name))?;
    if let Some(path) = &spec.calibration {
        let cal = Calibration::read(std::path::Path::new(path.get_ref()))
            .map_err(|e| s.source().error(path, "imu.calibration", e))?;
        stage = stage.with_compensation(Compensation::new(cal));
    }
    Ok(Built::stage(stage))
}

fn build_denoise(s: &Scenario, _: Option<&str>) -> Result<Built> {
    let spec = s.section("denoise")?.expect("the denoise stage runs when the table exists");
    let config = DenoiseConfig::from_spec(&s.source(), &spec, s.trajectory.imu_rate_hz)
        .with_context(|| format!("[denoise] of scenario {} at {} Hz", s.name, s.trajectory.imu_rate_hz))?;
    let stage = config.stage().with_context(|| format!("[denoise] of scenario {}", s.name))?;
    let note = format!("strapsim denoise: {}", stage.describe());
    Ok(Built::stage(stage).with_note(note))
}

/// The `[ins]` table's own keys.
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct InsSpec {
    scheme: Option<Scheme>,
}

/// A table `[ins.NAME]`: a second INS on another IMU topic, publishing `nav/NAME`.
#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct InsInstanceSpec {
    /// The IMU topic it integrates [default: `imu/NAME`].
    input: Option<String>,
    /// [default: the `[ins]` scheme].
    scheme: Option<Scheme>,
}

/// `t` as `T`, or the error placed where it is: at the first key `T` refuses on its own
/// (`at_key`; a table read as a plain `toml::Table` has lost its places), or at the table
/// (`whole`) when no key alone is refused.
fn table_as<T: serde::de::DeserializeOwned, E>(
    t: toml::Table,
    at_key: impl Fn(&str, String) -> E,
    whole: impl FnOnce(String) -> E,
) -> Result<T, E> {
    let e: toml::de::Error = match toml::Value::Table(t.clone()).try_into() {
        Ok(v) => return Ok(v),
        Err(e) => e,
    };
    let refused = t.iter().find_map(|(k, v)| {
        let one = toml::Table::from_iter([(k.clone(), v.clone())]);
        toml::Value::Table(one).try_into::<T>().err().map(|e: toml::de::Error| (k, e.message().to_owned()))
    });
    Err(match refused {
        Some((k, message)) => at_key(k, message),
        None => whole(e.message().to_owned()),
    })
}

/// The `[ins]` table: its keys, and its sub-tables `[ins.NAME]` in file order.
fn ins_table(s: &Scenario) -> Result<(InsSpec, Vec<(String, InsInstanceSpec)>)> {
    // Each key with where it is written (a sub-table's span starts at its first key).
    let Some(places) = s.section::<std::collections::BTreeMap<String, toml::Spanned<toml::Value>>>("ins")?
    else {
        return Ok((InsSpec::default(), Vec::new()));
    };
    let place = |k: &str| places.get(k).map(|v| v.span().start);
    let header = |name: &str| s.text.find(&format!("[ins.{name}]"));
    let at = |name: &str, msg: String| {
        let pos = header(name).or_else(|| place(name)).unwrap_or(0);
        let key = if name.is_empty() { "ins".to_owned() } else { format!("ins.{name}") };
        s.source().error_at(pos, key, msg)
    };
    // An error about a key of `[ins.NAME]` (`name`) or of `[ins]` itself (""), at that key.
    let at_key = |name: &str, key: &str, msg: String| {
        let pos = if name.is_empty() {
            place(key)
        } else {
            let from = header(name).or_else(|| place(name)).unwrap_or(0);
            s.text[from..].find(&format!("\n{key}")).map(|i| from + i + 1)
        };
        let path = if name.is_empty() { format!("ins.{key}") } else { format!("ins.{name}.{key}") };
        s.source().error_at(pos.unwrap_or(0), path, msg)
    };
    let mut own = toml::Table::new();
    let mut instances = Vec::new();
    // In the order of the file, as a `toml::Table` keeps it.
    let mut entries: Vec<_> = places.iter().collect();
    entries.sort_by_key(|(_, v)| v.span().start);
    for (k, v) in entries {
        let toml::Value::Table(t) = v.get_ref() else {
            own.insert(k.clone(), v.get_ref().clone());
            continue;
        };
        let valid = Topic::parse(&format!("nav/{k}")).is_some_and(|t| !Topic::WELL_KNOWN.contains(&t));
        if !valid {
            Err(at(
                k,
                format!(
                    "`{k}` is not an instance name: expected 1-32 characters of [a-z0-9-] that do not \
                     name a well-known topic (nav/{k})"
                ),
            ))?;
        }
        let spec: InsInstanceSpec = table_as(t.clone(), |key, msg| at_key(k, key, msg), |msg| at(k, msg))?;
        instances.push((k.clone(), spec));
    }
    // The order of the file, not of the map.
    instances.sort_by_key(|(k, _)| s.text.find(&format!("[ins.{k}]")).unwrap_or(usize::MAX));
    let spec: InsSpec = table_as(own, |key, msg| at_key("", key, msg), |msg| at("", msg))?;
    Ok((spec, instances))
}

fn ins_instances(s: &Scenario) -> Result<Vec<Instance>> {
    let (_, instances) = ins_table(s)?;
    let src = s.source();
    instances
        .into_iter()
        .map(|(name, spec)| {
            let input = spec.input.clone().unwrap_or_else(|| format!("imu/{name}"));
            let topic = Topic::parse(&input).filter(|t| t.payload() == strapsim_protocol::PayloadKind::Imu);
            let Some(topic) = topic else {
                let pos = s.text.find(&format!("[ins.{name}]")).unwrap_or(0);
                Err(src.error_at(
                    pos,
                    format!("ins.{name}.input"),
                    format!("`{input}` is not an IMU topic (expected e.g. imu/raw, imu/clean, imu/ideal)"),
                ))?
            };
            Ok(Instance { name, input: topic })
        })
        .collect()
}

fn build_ins(s: &Scenario, instance: Option<&str>) -> Result<Built> {
    let (spec, instances) = ins_table(s)?;
    let scheme = match instance {
        None => spec.scheme,
        Some(name) => {
            let (_, i) = instances
                .iter()
                .find(|(n, _)| n == name)
                .with_context(|| format!("scenario {} has no [ins.{name}] table", s.name))?;
            i.scheme.or(spec.scheme)
        }
    };
    let (state, t0_ns, period_ns) = initial(s)?;
    let config = InsConfig {
        scheme: scheme.unwrap_or_default(),
        convention: SampleConvention::Interval,
        sample_period_ns: period_ns,
    };
    Ok(Built::stage(Ins::new(&state, t0_ns, config)))
}

/// The navigation stages' initial state, its time and the IMU period: the scenario's, or with a
/// `[replay]` table the state at the start of the log's first interval (`init_from`'s row
/// there, else the scenario's initial state, which must be at that time).
fn initial(s: &Scenario) -> Result<(NavState, i64, i64)> {
    let g = s.generator()?;
    let init = g.initial();
    let Some((spec, _)) = replay_spec(s)? else {
        return Ok((init.state, init.header.sim_time_ns, g.period_ns()));
    };
    let log = Replay::open(&spec.file, spec.allow_gaps)?;
    let (t0, period) = (log.start_time_ns(), log.period_ns());
    let file = spec.file.display();
    match &spec.init_from {
        Some(path) => {
            let rows: Vec<strapsim_protocol::csv::StateRow> = strapsim_protocol::csv::read_all(path)?;
            let Some(row) = rows.iter().find(|r| (r.sim_time_ns - t0).abs() * 2 < period) else {
                bail!(
                    "[replay] init_from {}: no row at t = {} s, where the first interval of {file} starts",
                    path.display(),
                    ns_to_s(t0)
                );
            };
            Ok((strapsim_nav::State::from_row(row).to_wire(), t0, period))
        }
        None if (init.header.sim_time_ns - t0).abs() * 2 < period => Ok((init.state, t0, period)),
        None => bail!(
            "[replay] {file}: its first interval starts at {} s, the scenario's initial state is at {} s: \
             give the state there with init_from (a truth or nav CSV; `strapsim run --init-from`)",
            ns_to_s(t0),
            ns_to_s(init.header.sim_time_ns)
        ),
    }
}

/// The scenario's `[replay]` table and its topic, if it has one.
pub fn replay_spec(s: &Scenario) -> Result<Option<(ReplaySpec, Topic)>> {
    let Some(spec) = s.section::<ReplaySpec>("replay")? else { return Ok(None) };
    let name = spec.topic.as_deref().unwrap_or("imu/raw");
    let topic = match Topic::parse(name) {
        Some(t) if t.payload() == strapsim_protocol::PayloadKind::Imu => t,
        _ => bail!(
            "[replay] topic of scenario {}: `{name}` is not an IMU topic (imu/ideal, imu/raw or imu/clean)",
            s.name
        ),
    };
    Ok(Some((spec, topic)))
}

fn build_replay(s: &Scenario, _: Option<&str>) -> Result<Built> {
    let (spec, topic) = replay_spec(s)?.context("no [replay] table")?;
    let log = Replay::open(&spec.file, spec.allow_gaps)?;
    let want = s.generator()?.period_ns();
    if (log.period_ns() - want).abs() * 1000 > want {
        bail!(
            "[replay] {}: its median period is {} s ({} Hz), the scenario's {} Hz: pass --rate {}",
            spec.file.display(),
            ns_to_s(log.period_ns()),
            crate::args::num(1e9 / log.period_ns() as f64),
            s.trajectory.imu_rate_hz,
            crate::args::num(1e9 / log.period_ns() as f64)
        );
    }
    let note = format!(
        "strapsim replay: {} ({}) on {topic}, period {} s",
        spec.file.display(),
        log.layout().name(),
        ns_to_s(log.period_ns())
    );
    Ok(Built::source(log).with_note(note))
}

/// The scenario's `[gnss]` receiver model.
pub fn gnss_config(s: &Scenario) -> Result<GnssConfig> {
    let spec: GnssSpec = s.section("gnss")?.unwrap_or_default();
    Ok(GnssConfig::from_spec(&s.source(), &spec, "gnss")?)
}

fn build_gnss(s: &Scenario, _: Option<&str>) -> Result<Built> {
    let cfg = gnss_config(s)?;
    let receiver = Receiver::new(&cfg, s.seed, s.trajectory.imu_rate_hz)
        .with_context(|| format!("[gnss] of scenario {}", s.name))?;
    Ok(Built::stage(receiver))
}

/// The scenario's `[ekf]` filter, started at its initial truth state, with its receiver's
/// schedule (the `[gnss]` table) when `scheduled`.
pub fn ekf_filter(s: &Scenario, init: &NavState, t0_ns: i64, period_ns: i64) -> Result<Ekf> {
    let spec: EkfSpec = s.section("ekf")?.unwrap_or_default();
    let cfg = EkfConfig::from_spec(&s.source(), &spec, "ekf")?;
    let imu_spec = s.imu_spec()?;
    let imu = ImuConfig::from_spec(&s.source(), &imu_spec, "imu")?;
    let gnss = gnss_config(s)?;
    let model = SensorModel::from_imu(&imu, &cfg);
    Ok(Ekf::new(init, t0_ns, period_ns, &cfg, model, &ReceiverModel::from_gnss(&gnss), s.seed))
}

fn build_ekf(s: &Scenario, _: Option<&str>) -> Result<Built> {
    let (state, t0_ns, period_ns) = initial(s)?;
    let ekf = ekf_filter(s, &state, t0_ns, period_ns)?;
    let gnss = gnss_config(s)?;
    let schedule = Schedule::new(gnss.rate_hz, gnss.latency_s, s.trajectory.imu_rate_hz)
        .with_context(|| format!("[gnss] of scenario {}", s.name))?;
    Ok(Built::stage(EkfStage::new(ekf, Some(schedule))))
}

/// A stage built from a scenario, ready to run live or in the offline twin.
pub struct Built {
    kind: Kind,
    /// A line for the stage's log at start (a denoiser's method and latency).
    pub note: Option<String>,
}

impl core::fmt::Debug for Built {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Built").field("note", &self.note).finish_non_exhaustive()
    }
}

enum Kind {
    Source(Box<dyn LiveSource>),
    Stage(Box<dyn LiveStage>),
}

impl Built {
    pub fn source<S: Source + 'static>(s: S) -> Self {
        Built { kind: Kind::Source(Box::new(Some(s))), note: None }
    }

    pub fn stage<S: Stage + 'static>(s: S) -> Self {
        Built { kind: Kind::Stage(Box::new(Some(s))), note: None }
    }

    pub fn with_note(mut self, note: String) -> Self {
        self.note = Some(note);
        self
    }

    /// Runs as the live process `w.name` of the run `bus` joins; returns the line its log ends
    /// with. A source is paced in real time with `paced`.
    pub fn run_live(self, bus: &Bus, w: &Wiring, paced: Option<&Paced<'_>>) -> Result<String> {
        match self.kind {
            Kind::Source(mut s) => s.run(bus, w, paced),
            Kind::Stage(mut s) => s.run(bus, w),
        }
    }

    /// The same stage for the offline twin.
    pub fn offline(self) -> Offline {
        match self.kind {
            Kind::Source(mut s) => Offline::Source(s.offline()),
            Kind::Stage(mut s) => Offline::Stage(s.offline()),
        }
    }
}

/// A stage in the offline twin: samples travel between stages as [`AnySample`]s, each with the
/// output port it left on.
pub enum Offline {
    Source(Box<dyn OfflineSource>),
    Stage(Box<dyn OfflineStage>),
}

/// The outputs of one call, by output port.
pub type Emitted = Vec<(usize, AnySample)>;

pub trait OfflineSource {
    fn start(&mut self, out: &mut Emitted) -> Result<()>;
    /// The next step's outputs; false once ended (after emitting the end-of-stream markers).
    fn step(&mut self, out: &mut Emitted) -> Result<bool>;
}

pub trait OfflineStage {
    fn start(&mut self, out: &mut Emitted) -> Result<()>;
    fn push(&mut self, port: usize, sample: &AnySample, out: &mut Emitted) -> Result<()>;
}

impl<S: Source> OfflineSource for SourceDriver<S> {
    fn start(&mut self, out: &mut Emitted) -> Result<()> {
        SourceDriver::start(self, &mut |o| out.push((o.port(), o.to_any())))?;
        Ok(())
    }
    fn step(&mut self, out: &mut Emitted) -> Result<bool> {
        Ok(SourceDriver::step(self, &mut |o| out.push((o.port(), o.to_any())))?)
    }
}

impl<S: Stage> OfflineStage for Driver<S> {
    fn start(&mut self, out: &mut Emitted) -> Result<()> {
        Driver::start(self, &mut |o| out.push((o.port(), o.to_any())))?;
        Ok(())
    }
    fn push(&mut self, port: usize, sample: &AnySample, out: &mut Emitted) -> Result<()> {
        let input = S::In::from_any_on(port, sample).context("a sample of the wrong payload type")?;
        Driver::push(self, &input, &mut |o| out.push((o.port(), o.to_any())))?;
        Ok(())
    }
}

/// Real-time pacing of a live source, and where its statistics go.
#[derive(Debug, Clone, Copy)]
pub struct Paced<'a> {
    pub pacing: Pacing,
    /// `pacing.json` (`strapsim.pacing/1`).
    pub stats_out: Option<&'a Path>,
}

/// A source behind the table's interface (taken by value once: `Option` lets a boxed trait
/// object hand it on).
trait LiveSource {
    fn run(&mut self, bus: &Bus, w: &Wiring, paced: Option<&Paced<'_>>) -> Result<String>;
    fn offline(&mut self) -> Box<dyn OfflineSource>;
}

trait LiveStage {
    fn run(&mut self, bus: &Bus, w: &Wiring) -> Result<String>;
    fn offline(&mut self) -> Box<dyn OfflineStage>;
}

impl<S: Source + 'static> LiveSource for Option<S> {
    fn run(&mut self, bus: &Bus, w: &Wiring, paced: Option<&Paced<'_>>) -> Result<String> {
        let source = self.take().expect("a built stage runs once");
        let pacing = paced.map(|p| &p.pacing);
        let start = Instant::now();
        let mut stats = pacing.map(|p| PacingStats::new((p.period_ns as f64 / p.speed).round() as i64));
        let report = run_source(bus, source, w, pacing, &mut |deadline, now| {
            if let Some(s) = &mut stats {
                s.record(deadline, now);
            }
        })?;
        let secs = start.elapsed().as_secs_f64();
        let n = report.steps;
        let mut line =
            format!("strapsim {}: {n} samples in {secs:.3} s ({:.0} samples/s)", w.name, n as f64 / secs);
        if let (Some(p), Some(stats)) = (pacing, &stats) {
            let r = PacingReport::new(stats, p);
            line += &format!("\n{}", r.line(&w.name));
            if let Some(path) = paced.and_then(|p| p.stats_out) {
                r.write(path)?;
            }
        }
        Ok(line)
    }

    fn offline(&mut self) -> Box<dyn OfflineSource> {
        Box::new(SourceDriver::new(self.take().expect("a built stage runs once")))
    }
}

impl<S: Stage + 'static> LiveStage for Option<S> {
    fn run(&mut self, bus: &Bus, w: &Wiring) -> Result<String> {
        let stage = self.take().expect("a built stage runs once");
        let start = Instant::now();
        let report = run_stage(bus, stage, w)?;
        let secs = start.elapsed().as_secs_f64();
        let join = |t: &[Topic]| t.iter().map(|t| t.as_str()).collect::<Vec<_>>().join(", ");
        Ok(format!(
            "strapsim {}: {} samples in ({}), {} out ({}) in {secs:.3} s",
            w.name,
            report.consumed,
            join(&w.inputs),
            report.emitted,
            join(&w.outputs)
        ))
    }

    fn offline(&mut self) -> Box<dyn OfflineStage> {
        Box::new(Driver::new(self.take().expect("a built stage runs once")))
    }
}
