//! The live stage processes: the same pure stages as offline, connected by strapsim-bus.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use strapsim_analysis::latency::Pacing;
use strapsim_bus::pacing::{Monotonic, Pacer};
use strapsim_bus::{Bus, BusError, StageOptions, WaitStrategy, chain_port, mono_ns, run_stage};
use strapsim_protocol::{ImuSample, Stage, Topic, TruthSample};
use strapsim_record::{Format, LiveOptions, Start, record_live};

use crate::chain::{ImuStageKind, Topology, denoise_stage, imu_stage, ins_stage};
use crate::offline::generator;
use crate::scenario::Scenario;

/// How a live process is connected.
#[derive(Debug, Clone)]
pub struct LiveConfig {
    pub run: String,
    /// Subscribers to wait for, per output topic, before the first sample.
    pub expect: Vec<(Topic, usize)>,
    pub strategy: WaitStrategy,
    /// How long to wait for the expected subscribers (None: forever).
    pub startup_timeout: Option<Duration>,
}

impl LiveConfig {
    fn expected(&self, topic: Topic, default: usize) -> usize {
        self.expect.iter().find(|(t, _)| *t == topic).map_or(default, |(_, n)| *n)
    }
}

/// Real-time pacing of the truth process.
#[derive(Debug, Clone)]
pub struct Realtime {
    pub speed: f64,
    /// Where to write the pacing statistics at the end.
    pub stats_out: Option<PathBuf>,
}

/// How long before a deadline the pacer stops sleeping and polls the clock.
const PACING_SPIN: Duration = Duration::from_micros(200);

/// `strapsim truth SCENARIO --live`: publishes the truth states and the ideal IMU, as fast as
/// possible or paced in real time.
pub fn truth(
    scenario: &str,
    rate: Option<f64>,
    duration: Option<f64>,
    cfg: &LiveConfig,
    realtime: Option<&Realtime>,
) -> Result<()> {
    let (_, mut truth_gen) = scenario_with(scenario, rate, duration)?;
    let bus = Bus::new(&cfg.run, "truth")?;
    // Real time: every sample is announced at once (latency); else in batches (throughput).
    let batch = if realtime.is_some() { 1 } else { strapsim_bus::DEFAULT_NOTIFY_BATCH };
    let mut imu_pub = bus.publisher::<ImuSample>(Topic::ImuIdeal, batch)?;
    let mut truth_pub = bus.publisher::<TruthSample>(Topic::Truth, batch)?;
    imu_pub.wait_for_subscribers(cfg.expected(Topic::ImuIdeal, 1), cfg.startup_timeout)?;
    truth_pub.wait_for_subscribers(cfg.expected(Topic::Truth, 0), cfg.startup_timeout)?;
    let start = Instant::now();
    let period_ns = truth_gen.period_ns();
    // The wall-clock period, ns.
    let paced_period = |r: &Realtime| period_ns as f64 / r.speed;
    // The schedule starts a few periods from now, so that the first deadline is not already late.
    let mut paced = realtime.map(|r| {
        let start_ns = mono_ns() + 5 * paced_period(r) as u64;
        (Pacer::new(Monotonic, start_ns, r.speed, PACING_SPIN), Pacing::new(paced_period(r).round() as i64))
    });
    let mut init = truth_gen.initial();
    if let Some((p, _)) = &paced {
        p.wait(0);
    }
    init.header.origin_mono_ns = mono_ns();
    truth_pub.send(init)?;
    let mut n = 0u64;
    let mut last_t = 0;
    while let Some((mut imu, mut truth)) = truth_gen.step()? {
        if let Some((p, stats)) = &mut paced {
            let (deadline, now) = p.wait(imu.header.sim_time_ns);
            stats.record(deadline, now);
        }
        let now = mono_ns();
        imu.header.origin_mono_ns = now;
        truth.header.origin_mono_ns = now;
        imu_pub.send(imu)?;
        truth_pub.send(truth)?;
        last_t = imu.header.sim_time_ns;
        n += 1;
        if n.is_multiple_of(4096) && strapsim_bus::stop_requested() {
            return Err(BusError::Stopped.into());
        }
    }
    imu_pub.end_of_stream(n, last_t)?;
    truth_pub.end_of_stream(n + 1, last_t)?;
    let secs = start.elapsed().as_secs_f64();
    eprintln!("strapsim truth: {n} samples in {secs:.3} s ({:.0} samples/s)", n as f64 / secs);
    if let (Some((_, p)), Some(r)) = (&paced, realtime) {
        let lateness = p.lateness().summary();
        eprintln!(
            "strapsim truth: real time x{}: mean period error {:.4} µs, lateness p50 {:.1} p99 {:.1} max {:.1} µs, {} deadline misses",
            r.speed,
            p.mean_period_error_ns() / 1e3,
            lateness.p50_us,
            lateness.p99_us,
            lateness.max_us,
            p.misses
        );
        if let Some(path) = &r.stats_out {
            let json = serde_json::json!({
                "schema": "strapsim.pacing/1",
                "samples": p.published(),
                "speed": r.speed,
                "period_ns": paced_period(r).round(),
                "mean_period_error_ns": p.mean_period_error_ns(),
                "deadline_misses": p.misses,
                "worst_lateness_ns": p.worst_ns,
                "lateness": lateness,
            });
            std::fs::write(path, serde_json::to_string_pretty(&json)? + "\n")
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
    }
    Ok(())
}

/// One stage as a live process between two topics, with a line on what it did.
fn stage_process<S: Stage>(
    name: &str,
    stage: S,
    input: Topic,
    output: Topic,
    cfg: &LiveConfig,
) -> Result<()> {
    let bus = Bus::new(&cfg.run, name)?;
    let start = Instant::now();
    let report = run_stage(
        &bus,
        stage,
        &StageOptions {
            name: name.into(),
            input,
            output,
            expect_subscribers: cfg.expected(output, 0),
            startup_timeout: cfg.startup_timeout,
            strategy: cfg.strategy,
            notify_batch: strapsim_bus::DEFAULT_NOTIFY_BATCH,
        },
    )?;
    let secs = start.elapsed().as_secs_f64();
    eprintln!(
        "strapsim {name}: {} samples in ({input}), {} out ({output}) in {secs:.3} s",
        report.consumed, report.emitted
    );
    Ok(())
}

/// Loads a scenario for a live stage, with the launcher's overrides.
fn scenario_with(
    scenario: &str,
    rate: Option<f64>,
    duration: Option<f64>,
) -> Result<(Scenario, strapsim_truth::TruthGenerator)> {
    let mut s = Scenario::load(scenario)?;
    let g = generator(&mut s, rate, duration)?;
    Ok((s, g))
}

/// `strapsim ins --live`: the INS between its input topic and `nav`.
pub fn ins(
    scenario: &str,
    input: Topic,
    rate: Option<f64>,
    duration: Option<f64>,
    cfg: &LiveConfig,
) -> Result<()> {
    if input.payload() != strapsim_protocol::PayloadKind::Imu {
        bail!("--input: `{input}` does not carry IMU samples (use imu/ideal, imu/raw or imu/clean)");
    }
    let (s, truth_gen) = scenario_with(scenario, rate, duration)?;
    stage_process("ins", ins_stage(&s, &truth_gen), input, Topic::Nav, cfg)
}

/// `strapsim imu --live`: the scenario's `[imu]` error model, imu/ideal → imu/raw.
pub fn imu(scenario: &str, rate: Option<f64>, duration: Option<f64>, cfg: &LiveConfig) -> Result<()> {
    let (s, _) = scenario_with(scenario, rate, duration)?;
    let Some(stage) = imu_stage(&s)? else { bail!("scenario {} has no [imu] table", s.name) };
    let input = Topology::of(&s).input_of(ImuStageKind::Imu).expect("an [imu] table makes an imu stage");
    stage_process("imu", stage, input, Topic::ImuRaw, cfg)
}

/// `strapsim denoise --live`: the scenario's `[denoise]` stage, its input topic → imu/clean.
pub fn denoise(scenario: &str, rate: Option<f64>, duration: Option<f64>, cfg: &LiveConfig) -> Result<()> {
    let (s, _) = scenario_with(scenario, rate, duration)?;
    let Some((stage, line)) = denoise_stage(&s)? else { bail!("scenario {} has no [denoise] table", s.name) };
    eprintln!("strapsim denoise: {line}");
    let input =
        Topology::of(&s).input_of(ImuStageKind::Denoise).expect("a [denoise] table makes a denoise stage");
    stage_process("denoise", stage, input, Topic::ImuClean, cfg)
}

/// `strapsim record`: writes topics of a live run to files.
pub fn record(
    run: &str,
    topics: &[Topic],
    dir: PathBuf,
    format: Format,
    from_start: bool,
    strategy: WaitStrategy,
) -> Result<()> {
    if topics.is_empty() {
        bail!("--topic: name at least one topic (truth, imu/ideal, imu/raw, imu/clean, nav)");
    }
    let bus = Bus::new(run, "record")?;
    let opts = LiveOptions {
        topics: topics.to_vec(),
        dir: dir.clone(),
        format,
        start: if from_start { Start::FromFirst } else { Start::Attach },
        port_name: if from_start { chain_port("record") } else { "record".into() },
        strategy,
    };
    let summaries = record_live(&bus, &opts).with_context(|| format!("recording run {run}"))?;
    let mut incomplete = Vec::new();
    for s in &summaries {
        eprintln!(
            "strapsim record: {}: {} rows -> {}{}{}{}",
            s.topic,
            s.rows,
            s.path.display(),
            if s.missed_before_attach > 0 {
                format!(", attached after {} samples", s.missed_before_attach)
            } else {
                String::new()
            },
            if s.missed_in_gaps > 0 {
                format!(", MISSED {} samples in gaps", s.missed_in_gaps)
            } else {
                String::new()
            },
            if s.ended { "" } else { ", stream did not end" }
        );
        if !s.ended {
            incomplete.push(s.topic.to_string());
        }
    }
    if !incomplete.is_empty() {
        if strapsim_bus::stop_requested() {
            bail!("stopped by a termination signal before the end of {}", incomplete.join(", "));
        }
        bail!("the stream of {} did not end", incomplete.join(", "));
    }
    Ok(())
}
