//! `strapsim stage NAME`: one row of the stage table as a live process of a run. The launcher
//! starts every stage this way; `truth --live`, `imu --live`, `denoise --live` and `ins --live`
//! are the same with their command's flags.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Result, bail};
use clap::Args;
use strapsim_bus::{Bus, DEFAULT_NOTIFY_BATCH, DEFAULT_STALL_TIMEOUT, Pacing, Wiring};
use strapsim_protocol::Topic;

use crate::args::{
    LiveArgs, Overrides, PaceArgs, WaitArgs, expect_argv, parse_expect, parse_topic, topics_argv,
};
use crate::chain::Chain;
use crate::scenario::Scenario;
use crate::stages::Paced;

/// How long before a deadline the pacer stops sleeping and polls the clock.
pub const PACING_SPIN: Duration = Duration::from_micros(200);

#[derive(Debug, Clone, PartialEq, Args)]
#[command(after_long_help = crate::stages::describe())]
pub struct StageArgs {
    /// The stage: a row of the stage table (`truth`, `imu`, `denoise`, `ins`).
    pub name: String,
    /// The scenario whose chain the stage belongs to (built-in name or TOML file).
    #[arg(long)]
    pub scenario: String,
    /// The run to join: topics are `strapsim/v2/<RUN>/<topic>`.
    #[arg(long, value_name = "RUN")]
    pub run: String,
    /// Chain subscribers to wait for before the first sample, e.g. `nav=1` or
    /// `truth=1,imu/ideal=2` [default: the stages of the chain that read each output].
    #[arg(long, value_name = "TOPIC=N", value_delimiter = ',', value_parser = parse_expect)]
    pub expect: Vec<(Topic, usize)>,
    /// The topic of each input port instead of the chain's (e.g. `imu/raw` for an ins).
    #[arg(long, value_delimiter = ',', value_parser = parse_topic)]
    pub input: Vec<Topic>,
    #[command(flatten)]
    pub overrides: Overrides,
    #[command(flatten)]
    pub wait: WaitArgs,
    #[command(flatten)]
    pub pace: PaceArgs,
    /// Write pacing statistics (JSON, `strapsim.pacing/1`) here at the end (a paced source).
    #[arg(long)]
    pub pacing_out: Option<PathBuf>,
    /// How long a lossless opt-in consumer (port `lossless/...`) may block this stage's outputs
    /// before the stage fails naming it, s; a stalled chain member is reported after it too.
    #[arg(long, value_name = "S", default_value_t = 5.0)]
    pub stall_timeout: f64,
}

impl StageArgs {
    /// The arguments of `strapsim stage` that start this stage (for the launcher).
    pub fn argv(&self) -> Vec<String> {
        let mut v = vec!["stage".into(), self.name.clone(), "--scenario".into(), self.scenario.clone()];
        v.extend(["--run".into(), self.run.clone()]);
        if !self.expect.is_empty() {
            v.extend(["--expect".into(), expect_argv(&self.expect)]);
        }
        if !self.input.is_empty() {
            v.extend(["--input".into(), topics_argv(&self.input)]);
        }
        v.extend(self.overrides.argv());
        v.extend(self.wait.argv());
        if self.pace.realtime {
            v.extend(["--realtime".into(), "--speed".into(), self.pace.speed.to_string()]);
        }
        if let Some(p) = &self.pacing_out {
            v.extend(["--pacing-out".into(), p.display().to_string()]);
        }
        v.extend(["--stall-timeout".into(), self.stall_timeout.to_string()]);
        v
    }

    /// The `--live` form of a stage command.
    pub fn from_live(name: &str, scenario: &str, live: &LiveArgs, overrides: Overrides) -> Result<Self> {
        let Some(run) = live.run.clone() else { bail!("--live needs --run RUN") };
        Ok(StageArgs {
            name: name.into(),
            scenario: scenario.into(),
            run,
            expect: live.expect.clone(),
            input: Vec::new(),
            overrides,
            wait: live.wait,
            pace: PaceArgs { realtime: false, speed: 1.0 },
            pacing_out: None,
            stall_timeout: DEFAULT_STALL_TIMEOUT.as_secs_f64(),
        })
    }
}

pub fn run(a: &StageArgs) -> Result<()> {
    let speed = a.pace.speed()?;
    let scenario = Scenario::load_with(&a.scenario, &a.overrides)?;
    let chain = Chain::of(&scenario)?;
    let Some(member) = chain.member(&a.name) else {
        match crate::stages::find(a.name.split('.').next().unwrap_or_default()) {
            None => bail!("no stage `{}` (the stages: {})", a.name, crate::stages::names().join(", ")),
            Some(def) => bail!(
                "scenario {} has no `{}` stage{} (its chain: {})",
                scenario.name,
                def.name,
                match def.table {
                    crate::stages::Table::Enables(t) =>
                        format!(": it runs when the scenario has a [{t}] table"),
                    _ => String::new(),
                },
                chain.names().join(", ")
            ),
        }
    };
    let inputs = if a.input.is_empty() { member.inputs.clone() } else { a.input.clone() };
    let expect = member
        .outputs
        .iter()
        .map(|&t| a.expect.iter().find(|(e, _)| *e == t).map_or_else(|| chain.readers(t), |(_, n)| *n))
        .collect();
    let wiring = Wiring {
        name: member.name().to_owned(),
        inputs,
        outputs: member.outputs.clone(),
        expect,
        startup_timeout: None,
        strategy: a.wait.strategy(),
        // Real time: every sample is announced at once (latency); else in batches (throughput).
        notify_batch: if speed.is_some() { 1 } else { DEFAULT_NOTIFY_BATCH },
    };
    let paced = match speed {
        Some(speed) if member.is_source() => Some(Paced {
            pacing: Pacing { speed, period_ns: scenario.generator()?.period_ns(), spin: PACING_SPIN },
            stats_out: a.pacing_out.as_deref(),
        }),
        Some(_) => bail!("--realtime paces a source; `{}` is a stage with inputs", member.name()),
        None => None,
    };
    let built = member.build(&scenario)?;
    if let Some(note) = &built.note {
        note!("{note}");
    }
    if !(a.stall_timeout.is_finite() && (0.001..=86_400.0).contains(&a.stall_timeout)) {
        bail!("--stall-timeout: expected a time in [0.001, 86400] s, found {}", a.stall_timeout);
    }
    let mut bus = Bus::new(&a.run, member.name())?;
    bus.set_stall_timeout(Duration::from_secs_f64(a.stall_timeout));
    let line = built.run_live(&bus, &wiring, paced.as_ref())?;
    note!("{line}");
    Ok(())
}
