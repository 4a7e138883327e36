//! `strapsim record`: writes topics of a live run to files (attach at any time).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use strapsim_bus::{Bus, LOSSLESS_PREFIX, chain_port};
use strapsim_protocol::Topic;
use strapsim_record::{LiveOptions, Start, record_live};

use crate::args::{FormatArg, WaitArgs, parse_topic, topics_argv};

#[derive(Debug, Clone, PartialEq, Args)]
pub struct RecordArgs {
    /// The run to record.
    #[arg(long)]
    pub run: String,
    /// Topics to record, comma separated.
    #[arg(long, value_delimiter = ',', value_parser = parse_topic, required = true)]
    pub topic: Vec<Topic>,
    /// Folder to write `<topic>.csv` (or `.raw`) into.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, value_enum, default_value_t = FormatArg::Csv)]
    pub format: FormatArg,
    /// Expect every stream from its first sample and treat any gap as an error (the run's
    /// own recorder); without it, a late start and gaps are counted and reported.
    #[arg(long)]
    pub from_start: bool,
    /// Ask for lossless delivery (port `lossless/record`): the chain waits for this recorder,
    /// up to the stages' stall limit. Without it the recorder is a tap: when it falls behind,
    /// samples are dropped for it alone and it reports the gaps.
    #[arg(long, conflicts_with = "from_start")]
    pub lossless: bool,
    #[command(flatten)]
    pub wait: WaitArgs,
}

impl RecordArgs {
    /// The arguments of `strapsim record` for these options (for the launcher).
    pub fn argv(&self) -> Vec<String> {
        let mut v = vec!["record".into(), "--run".into(), self.run.clone()];
        v.extend(["--topic".into(), topics_argv(&self.topic)]);
        v.extend([
            "--out".into(),
            self.out.display().to_string(),
            "--format".into(),
            self.format.name().into(),
        ]);
        if self.from_start {
            v.push("--from-start".into());
        }
        if self.lossless {
            v.push("--lossless".into());
        }
        v.extend(self.wait.argv());
        v
    }
}

pub fn run(a: &RecordArgs) -> Result<()> {
    if a.topic.is_empty() {
        bail!("--topic: name at least one topic (truth, imu/ideal, imu/raw, imu/clean, nav)");
    }
    let bus = Bus::new(&a.run, "record")?;
    let opts = LiveOptions {
        topics: a.topic.clone(),
        dir: a.out.clone(),
        format: a.format.into(),
        start: if a.from_start { Start::FromFirst } else { Start::Attach },
        port_name: if a.from_start {
            chain_port("record")
        } else if a.lossless {
            format!("{LOSSLESS_PREFIX}record")
        } else {
            "record".into()
        },
        strategy: a.wait.strategy(),
    };
    let summaries = record_live(&bus, &opts).with_context(|| format!("recording run {}", a.run))?;
    let mut incomplete = Vec::new();
    for s in &summaries {
        note!(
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
