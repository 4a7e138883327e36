//! The chain of a scenario: which stages run, which topics connect them, and the offline twin
//! that runs the same stages in one process.
//!
//!     truth ─truth──────────────────────────────────────────────▶
//!       └──imu/ideal──▶ [imu] ──imu/raw──▶ [denoise] ──imu/clean──▶ ins ──nav──▶
//!
//! `imu` runs when the scenario has an `[imu]` table, `denoise` when it has `[denoise]`.

use std::path::Path;

use anyhow::{Context, Result};
use strapsim_denoise::DenoiseStage;
use strapsim_imu::ImuStage;
use strapsim_ins::{Ins, InsConfig, SampleConvention};
use strapsim_protocol::{DriveError, Driver, ImuSample, NavSample, Sample, Stage, Topic, TruthSample};
use strapsim_record::{Format, Start, TopicRecorder, TopicSummary};
use strapsim_truth::TruthGenerator;

use crate::scenario::Scenario;

/// A stage between `truth` and `ins`: IMU samples in, IMU samples out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImuStageKind {
    /// The error model (imu/ideal → imu/raw).
    Imu,
    /// Denoising (→ imu/clean).
    Denoise,
}

impl ImuStageKind {
    pub fn name(self) -> &'static str {
        match self {
            ImuStageKind::Imu => "imu",
            ImuStageKind::Denoise => "denoise",
        }
    }

    pub fn output(self) -> Topic {
        match self {
            ImuStageKind::Imu => Topic::ImuRaw,
            ImuStageKind::Denoise => Topic::ImuClean,
        }
    }
}

/// The processes of a run and the topics between them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topology {
    /// The IMU stages in chain order, each with the topic it reads.
    pub imu_stages: Vec<(ImuStageKind, Topic)>,
    /// The topic the INS reads.
    pub ins_input: Topic,
    /// Every topic the chain produces, in chain order.
    pub topics: Vec<Topic>,
}

impl Topology {
    pub fn of(scenario: &Scenario) -> Topology {
        let mut imu_stages = Vec::new();
        let mut last = Topic::ImuIdeal;
        let mut topics = vec![Topic::Truth, Topic::ImuIdeal];
        for (present, kind) in
            [(scenario.imu.is_some(), ImuStageKind::Imu), (scenario.denoise.is_some(), ImuStageKind::Denoise)]
        {
            if present {
                imu_stages.push((kind, last));
                last = kind.output();
                topics.push(last);
            }
        }
        topics.push(Topic::Nav);
        Topology { imu_stages, ins_input: last, topics }
    }

    /// The input topic of an IMU stage.
    pub fn input_of(&self, kind: ImuStageKind) -> Option<Topic> {
        self.imu_stages.iter().find(|(k, _)| *k == kind).map(|(_, t)| *t)
    }

    /// Chain stages (not the recorder) that subscribe to `topic`: every IMU topic feeds the
    /// next stage.
    pub fn chain_subscribers(&self, topic: Topic) -> usize {
        usize::from(topic == self.ins_input || self.imu_stages.iter().any(|(_, t)| *t == topic))
    }

    /// Subscribers `topic` has in a run that records `recorded`.
    pub fn expected_subscribers(&self, topic: Topic, recorded: &[Topic]) -> usize {
        self.chain_subscribers(topic) + usize::from(recorded.contains(&topic))
    }
}

/// The INS of a scenario, starting at the trajectory's initial state.
pub fn ins_stage(scenario: &Scenario, generator: &TruthGenerator) -> Ins {
    let init = generator.initial();
    let period = generator.period_ns();
    Ins::new(
        &init.state,
        init.header.sim_time_ns,
        InsConfig {
            scheme: scenario.ins_scheme,
            convention: SampleConvention::Interval,
            sample_period_ns: period,
        },
    )
}

/// The IMU error model stage of a scenario.
pub fn imu_stage(scenario: &Scenario) -> Result<Option<ImuStage>> {
    scenario
        .imu
        .as_ref()
        .map(|c| ImuStage::new(c, scenario.seed, scenario.trajectory.imu_rate_hz))
        .transpose()
        .with_context(|| format!("[imu] of scenario {}", scenario.name))
}

/// The denoise stage of a scenario, and the line describing it (method and latency).
pub fn denoise_stage(scenario: &Scenario) -> Result<Option<(DenoiseStage, String)>> {
    let Some(cfg) = scenario.denoise_config()? else { return Ok(None) };
    let stage = cfg.stage().with_context(|| format!("[denoise] of scenario {}", scenario.name))?;
    let line = stage.describe();
    Ok(Some((stage, line)))
}

/// An IMU → IMU stage behind its driver, for the offline twin.
trait ImuLink {
    fn push(&mut self, input: &ImuSample, out: &mut Vec<ImuSample>) -> Result<(), DriveError>;
}

impl<S: Stage<In = ImuSample, Out = ImuSample>> ImuLink for Driver<S> {
    fn push(&mut self, input: &ImuSample, out: &mut Vec<ImuSample>) -> Result<(), DriveError> {
        Driver::push(self, input, &mut |o| out.push(o)).map(drop)
    }
}

/// Recorders of the topics a run records, by payload type.
#[derive(Debug, Default)]
pub struct Recorders {
    pub truth: Option<TopicRecorder<TruthSample>>,
    pub imu: Vec<(Topic, TopicRecorder<ImuSample>)>,
    pub nav: Option<TopicRecorder<NavSample>>,
}

impl Recorders {
    pub fn create(dir: &Path, topics: &[Topic], format: Format) -> Result<Recorders> {
        let mut r = Recorders::default();
        for &t in topics {
            match t {
                Topic::Truth => r.truth = Some(TopicRecorder::create(dir, t, format, Start::FromFirst)?),
                Topic::Nav => r.nav = Some(TopicRecorder::create(dir, t, format, Start::FromFirst)?),
                _ => r.imu.push((t, TopicRecorder::create(dir, t, format, Start::FromFirst)?)),
            }
        }
        Ok(r)
    }

    fn imu(&mut self, topic: Topic, s: &ImuSample) -> Result<()> {
        if let Some((_, r)) = self.imu.iter_mut().find(|(t, _)| *t == topic) {
            r.push(s)?;
        }
        Ok(())
    }

    fn truth(&mut self, s: &TruthSample) -> Result<()> {
        if let Some(r) = &mut self.truth {
            r.push(s)?;
        }
        Ok(())
    }

    fn nav(&mut self, out: &mut Vec<NavSample>) -> Result<()> {
        for s in out.drain(..) {
            if let Some(r) = &mut self.nav {
                r.push(&s)?;
            }
        }
        Ok(())
    }

    pub fn finish(self) -> Result<Vec<TopicSummary>> {
        let mut out = Vec::new();
        if let Some(r) = self.truth {
            out.push(r.finish()?);
        }
        for (_, r) in self.imu {
            out.push(r.finish()?);
        }
        if let Some(r) = self.nav {
            out.push(r.finish()?);
        }
        out.sort_by_key(|s| s.topic);
        Ok(out)
    }
}

/// Runs the chain of `scenario` in this process, recording `topics` into `dir` exactly as the
/// live recorder would (same stages, same numbering, same end of stream). Returns the number of
/// IMU samples and the recording summaries.
pub fn run_offline(
    scenario: &Scenario,
    mut generator: TruthGenerator,
    dir: &Path,
    topics: &[Topic],
    format: Format,
) -> Result<(u64, Vec<TopicSummary>)> {
    let topo = Topology::of(scenario);
    let mut rec = Recorders::create(dir, topics, format)?;
    let mut links: Vec<(ImuStageKind, Box<dyn ImuLink>)> = Vec::new();
    for (kind, _) in &topo.imu_stages {
        let link: Box<dyn ImuLink> = match kind {
            ImuStageKind::Imu => {
                Box::new(Driver::new(imu_stage(scenario)?.expect("the topology has an imu stage")))
            }
            ImuStageKind::Denoise => {
                let (stage, line) = denoise_stage(scenario)?.expect("the topology has a denoise stage");
                eprintln!("strapsim denoise: {line}");
                Box::new(Driver::new(stage))
            }
        };
        links.push((*kind, link));
    }
    let mut ins = Driver::new(ins_stage(scenario, &generator));
    let mut nav_out: Vec<NavSample> = Vec::new();
    ins.start(&mut |o| nav_out.push(o)).context("ins")?;
    rec.nav(&mut nav_out)?;
    rec.truth(&generator.initial())?;

    // One IMU sample (or the end-of-stream marker) through every stage to the INS.
    let mut cur: Vec<ImuSample> = Vec::new();
    let mut next: Vec<ImuSample> = Vec::new();
    let mut flow = |rec: &mut Recorders, imu: ImuSample, nav_out: &mut Vec<NavSample>| -> Result<()> {
        rec.imu(Topic::ImuIdeal, &imu)?;
        cur.clear();
        cur.push(imu);
        for (kind, link) in links.iter_mut() {
            next.clear();
            for s in &cur {
                link.push(s, &mut next).with_context(|| kind.name())?;
            }
            for s in &next {
                rec.imu(kind.output(), s)?;
            }
            std::mem::swap(&mut cur, &mut next);
        }
        for s in &cur {
            ins.push(s, &mut |o| nav_out.push(o)).context("ins")?;
        }
        rec.nav(nav_out)
    };
    let mut n = 0u64;
    let mut last_t = 0;
    while let Some((imu, truth)) = generator.step()? {
        rec.truth(&truth)?;
        last_t = imu.header.sim_time_ns;
        flow(&mut rec, imu, &mut nav_out)?;
        n += 1;
    }
    // End of stream on every topic, as the live chain sends it.
    rec.truth(&TruthSample::end_of_stream(n + 1, last_t))?;
    flow(&mut rec, ImuSample::end_of_stream(n, last_t), &mut nav_out)?;
    Ok((n, rec.finish()?))
}
