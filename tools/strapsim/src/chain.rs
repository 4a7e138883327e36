//! The chain of a scenario: which rows of the stage table run, the topics between them, and the
//! offline twin that runs the same stages in one process.
//!
//! ```text
//! truth ─truth──────────────────────────────────────────────▶
//!   └──imu/ideal──▶ [imu] ──imu/raw──▶ [denoise] ──imu/clean──▶ ins ──nav──▶
//!         [imu] ──imu/errors──▶      truth ──▶ [gnss] ──gnss──▶ [ekf] ◀──imu/clean
//!                                                [ekf] ──nav/aided, ekf/state──▶
//! ```
//!
//! A stage whose row says [`Table::Enables`] runs when the scenario has its table; each input
//! port reads the first topic of its row's list that an earlier stage publishes. A row's named
//! instances (`[ins.raw]`) follow it: the process `<row>.<name>` on the instance's input,
//! publishing the instance topics `<output>/<name>` (`nav/raw`).

use std::collections::VecDeque;
use std::path::Path;

use anyhow::{Context, Result, bail};
use strapsim_protocol::{AnySample, Topic};
use strapsim_record::{AnyRecorder, Format, Start, TopicSummary, recorder};

use crate::scenario::Scenario;
use crate::stages::{Built, Emitted, Offline, REPLAY, STAGES, StageDef, Table};

/// One stage of a chain, wired.
#[derive(Debug, Clone)]
pub struct Member {
    pub def: &'static StageDef,
    /// The process name: the row's name, or `<row>.<instance>` (`ins.raw`).
    pub name: &'static str,
    /// The instance name of a named instance of the row.
    pub instance: Option<&'static str>,
    pub inputs: Vec<Topic>,
    pub outputs: Vec<Topic>,
}

impl Member {
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// Builds the member's pure stage from the scenario.
    pub fn build(&self, scenario: &Scenario) -> Result<Built> {
        (self.def.build)(scenario, self.instance)
    }

    pub fn is_source(&self) -> bool {
        self.inputs.is_empty()
    }
}

/// The stages of a scenario's chain and the topics between them.
#[derive(Debug, Clone)]
pub struct Chain {
    /// In table order: every stage's inputs are published by stages before it.
    pub members: Vec<Member>,
    /// Every topic the chain publishes, sorted (chain order).
    pub topics: Vec<Topic>,
    /// Stages a replay left out: their inputs come only from what it replaces.
    pub left_out: Vec<&'static str>,
}

impl Chain {
    /// The chain of `scenario`; builds every stage once, so that a bad table fails here, before
    /// any process starts.
    pub fn of(scenario: &Scenario) -> Result<Chain> {
        let mut members: Vec<Member> = Vec::new();
        let mut topics: Vec<Topic> = Vec::new();
        let mut left_out = Vec::new();
        let replayed = crate::stages::replay_spec(scenario)?.map(|(_, t)| t);
        if let Some(t) = replayed {
            (REPLAY.build)(scenario, None)?;
            topics.push(t);
            members.push(Member {
                def: &REPLAY,
                name: REPLAY.name,
                instance: None,
                inputs: Vec::new(),
                outputs: vec![t],
            });
        }
        'rows: for def in STAGES {
            let present = match def.table {
                Table::None | Table::Optional(_) => true,
                Table::Enables(t) => scenario.has(t),
            };
            if !present {
                continue;
            }
            // A replay replaces the sources and the stages that publish its topic.
            if let Some(t) = replayed
                && (def.inputs.is_empty() || def.outputs.contains(&t))
            {
                continue;
            }
            let mut inputs = Vec::with_capacity(def.inputs.len());
            for choices in def.inputs {
                let Some(&t) = choices.iter().find(|t| topics.contains(t)) else {
                    if replayed.is_some() {
                        left_out.push(def.name);
                        continue 'rows;
                    }
                    bail!(
                        "stage {}: none of its input topics ({}) is published by the chain",
                        def.name,
                        choices.iter().map(|t| t.as_str()).collect::<Vec<_>>().join(", ")
                    );
                };
                inputs.push(t);
            }
            (def.build)(scenario, None)?;
            topics.extend(def.outputs);
            members.push(Member {
                def,
                name: def.name,
                instance: None,
                inputs,
                outputs: def.outputs.to_vec(),
            });
            for inst in (def.instances)(scenario)? {
                let name = leak(format!("{}.{}", def.name, inst.name));
                if !topics.contains(&inst.input) {
                    bail!(
                        "stage {name}: its input topic {} is not published by the chain (it has {})",
                        inst.input,
                        Chain::join(&topics)
                    );
                }
                let mut outputs = Vec::with_capacity(def.outputs.len());
                for t in def.outputs {
                    let topic = Topic::parse(&format!("{t}/{}", inst.name))
                        .with_context(|| format!("stage {name}: no instance topic {t}/{}", inst.name))?;
                    if topics.contains(&topic) {
                        bail!("stage {name}: its output {topic} is published by another stage of the chain");
                    }
                    outputs.push(topic);
                }
                (def.build)(scenario, Some(&inst.name))?;
                topics.extend(&outputs);
                let instance = Some(&name[def.name.len() + 1..]);
                members.push(Member { def, name, instance, inputs: vec![inst.input], outputs });
            }
        }
        topics.sort();
        Ok(Chain { members, topics, left_out })
    }

    pub fn member(&self, name: &str) -> Option<&Member> {
        self.members.iter().find(|m| m.name() == name)
    }

    /// Chain stages (not the recorder) that subscribe to `topic`.
    pub fn readers(&self, topic: Topic) -> usize {
        self.members.iter().filter(|m| m.inputs.contains(&topic)).count()
    }

    /// How many stages lie between each member and the sources, on its longest input path (0: a
    /// source), in member order.
    pub fn depths(&self) -> Vec<usize> {
        // Members are in table order: every input is published by a member before its reader.
        let mut depths: Vec<usize> = Vec::with_capacity(self.members.len());
        for m in &self.members {
            let producers =
                m.inputs.iter().filter_map(|t| self.members.iter().position(|p| p.outputs.contains(t)));
            depths.push(producers.filter_map(|p| depths.get(p).map(|d| d + 1)).max().unwrap_or(0));
        }
        depths
    }

    /// The deepest member's depth ([`Chain::depths`]).
    pub fn max_depth(&self) -> usize {
        self.depths().into_iter().max().unwrap_or(0)
    }

    /// The names of the processes, for messages.
    pub fn names(&self) -> Vec<&'static str> {
        self.members.iter().map(Member::name).collect()
    }

    /// The IMU path: every stage with one IMU input on the way from `imu/ideal` to the first
    /// navigation output, in order (`imu`, `denoise`, `ins`), as the latency probe measures it;
    /// each stage's first output is the path's next topic (`imu` also publishes `imu/errors`).
    pub fn imu_path(&self) -> Vec<&Member> {
        let mut path = Vec::new();
        let mut topic = Topic::IMU_IDEAL;
        while let Some(m) = self.members.iter().find(|m| m.inputs == [topic] && !m.outputs.is_empty()) {
            path.push(m);
            topic = m.outputs[0];
            if topic.payload() != strapsim_protocol::PayloadKind::Imu {
                break;
            }
        }
        path
    }

    pub fn join(topics: &[Topic]) -> String {
        topics.iter().map(|t| t.as_str()).collect::<Vec<_>>().join(", ")
    }
}

/// A name that lives as long as the process (a chain is built a few times per process).
fn leak(s: String) -> &'static str {
    Box::leak(s.into_boxed_str())
}

/// What the offline twin did.
#[derive(Debug)]
pub struct OfflineRun {
    /// Steps of the first source.
    pub steps: u64,
    pub recorded: Vec<TopicSummary>,
    /// Stopped by a termination signal before the end (the files hold complete rows).
    pub interrupted: bool,
}

/// Runs the chain of `scenario` in this process, recording `topics` into `dir` exactly as the
/// live recorder would (same stages, same numbering, same end of stream). A termination signal
/// stops it within a few hundred steps, with the files flushed. `progress` is told the steps of
/// the first source every few hundred steps.
pub fn run_offline(
    scenario: &Scenario,
    chain: &Chain,
    dir: &Path,
    topics: &[Topic],
    format: Format,
    progress: &mut dyn FnMut(u64),
) -> Result<OfflineRun> {
    let mut recorders: Vec<Box<dyn AnyRecorder>> = Vec::with_capacity(topics.len());
    for &t in topics {
        recorders.push(recorder(dir, t, format, Start::FromFirst)?);
    }
    let mut sink = |topic: Topic, sample: &AnySample| -> Result<()> {
        for r in recorders.iter_mut().filter(|r| r.topic() == topic) {
            r.push_any(sample)?;
        }
        Ok(())
    };
    let (steps, interrupted) = run_twin(scenario, chain, true, &mut sink, progress)?;
    let mut summaries = Vec::with_capacity(recorders.len());
    for r in recorders {
        summaries.push(r.finish_boxed()?);
    }
    summaries.sort_by_key(|s| s.topic);
    Ok(OfflineRun { steps, recorded: summaries, interrupted })
}

/// How often the offline twin checks for a stop request and reports progress, steps.
const CHECK_EVERY: u64 = 256;

/// The offline twin's loop: runs every stage of `chain` in this process and hands every sample
/// any stage emits, with its topic, to `sink` (end-of-stream markers included), in the order the
/// live recorder of that topic would see them. Prints the stages' start notes if `notes`.
/// Returns the steps of the first source and whether a termination signal stopped it.
pub fn run_twin(
    scenario: &Scenario,
    chain: &Chain,
    notes: bool,
    sink: &mut dyn FnMut(Topic, &AnySample) -> Result<()>,
    progress: &mut dyn FnMut(u64),
) -> Result<(u64, bool)> {
    let mut nodes = Vec::with_capacity(chain.members.len());
    for m in &chain.members {
        let built = m.build(scenario)?;
        if let (true, Some(note)) = (notes, &built.note) {
            note!("{note}");
        }
        nodes.push(built.offline());
    }
    // Where each topic goes: (member, input port).
    let readers = |topic: Topic| -> Vec<(usize, usize)> {
        chain
            .members
            .iter()
            .enumerate()
            .flat_map(|(i, m)| {
                m.inputs.iter().enumerate().filter(move |(_, t)| **t == topic).map(move |(p, _)| (i, p))
            })
            .collect()
    };
    let routes: Vec<Vec<Vec<(usize, usize)>>> =
        chain.members.iter().map(|m| m.outputs.iter().map(|&t| readers(t)).collect()).collect();
    let mut queue: VecDeque<(usize, usize, AnySample)> = VecDeque::new();
    let mut out: Emitted = Vec::new();
    // Delivers what member `from` emitted, and everything that causes, before the next step.
    let mut deliver = |from: usize,
                       out: &mut Emitted,
                       nodes: &mut Vec<Offline>,
                       sink: &mut dyn FnMut(Topic, &AnySample) -> Result<()>|
     -> Result<()> {
        queue.extend(out.drain(..).map(|(port, s)| (from, port, s)));
        while let Some((from, port, sample)) = queue.pop_front() {
            let topic = chain.members[from].outputs[port];
            sink(topic, &sample)?;
            for &(to, input) in &routes[from][port] {
                let Offline::Stage(stage) = &mut nodes[to] else { unreachable!("sources have no inputs") };
                let name = chain.members[to].name();
                stage.push(input, &sample, out).with_context(|| format!("{name}: {topic}"))?;
                queue.extend(out.drain(..).map(|(port, s)| (to, port, s)));
            }
        }
        Ok(())
    };
    // Stage start outputs (the INS's initial state) first, as the live stages send them first.
    for i in 0..nodes.len() {
        let mut start: Emitted = Vec::new();
        if let Offline::Stage(stage) = &mut nodes[i] {
            stage.start(&mut start).with_context(|| chain.members[i].name())?;
        }
        deliver(i, &mut start, &mut nodes, sink)?;
    }
    let sources: Vec<usize> = (0..nodes.len()).filter(|&i| matches!(nodes[i], Offline::Source(_))).collect();
    let mut steps = 0u64;
    for &i in &sources {
        if let Offline::Source(s) = &mut nodes[i] {
            s.start(&mut out).with_context(|| chain.members[i].name())?;
        }
        deliver(i, &mut out, &mut nodes, sink)?;
    }
    // The sources step in turn until every one has ended.
    let mut running = sources.clone();
    let mut interrupted = false;
    while !running.is_empty() {
        if steps.is_multiple_of(CHECK_EVERY) {
            progress(steps);
            if strapsim_bus::stop_requested() {
                interrupted = true;
                break;
            }
        }
        let mut still = Vec::with_capacity(running.len());
        for &i in &running {
            let Offline::Source(s) = &mut nodes[i] else { unreachable!() };
            let more = s.step(&mut out).with_context(|| chain.members[i].name())?;
            deliver(i, &mut out, &mut nodes, sink)?;
            if more {
                still.push(i);
                if i == sources[0] {
                    steps += 1;
                }
            }
        }
        running = still;
    }
    progress(steps);
    Ok((steps, interrupted))
}
