//! `strapsim record`: writes topics of a live run to files (attach at any time).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use strapsim_bus::{Bus, LOSSLESS_PREFIX, chain_port};
use strapsim_protocol::Topic;
use strapsim_record::{LiveOptions, Start, TopicSummary, record_live};

use crate::args::{FormatArg, LinkArgs, WaitArgs, parse_topic, topics_argv};

#[derive(Debug, Clone, PartialEq, Args)]
pub struct RecordArgs {
    /// The run to record.
    #[arg(long)]
    pub run: String,
    /// Topics to record, comma separated.
    #[arg(long, alias = "topics", value_delimiter = ',', value_parser = parse_topic, required = true)]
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
    /// Record the run's topics from Zenoh (keys `strapsim/v1/<RUN>/<topic>`, put there by
    /// `strapsim bridge` on another machine or process) instead of from this machine's shared
    /// memory; needs --connect, --listen or --zenoh-config. Whether nothing is lost is the
    /// sending bridge's choice (`bridge --lossless`); --from-start makes any gap an error.
    #[arg(long, conflicts_with = "lossless")]
    pub zenoh: bool,
    #[command(flatten)]
    pub link: LinkArgs,
    /// --zenoh: fail when a topic that has not ended stays silent this long, s. Given, it also
    /// bounds the wait for a topic's first sample [default: 30 s once samples flow, the wait for
    /// the first sample unbounded]. A sender that goes away (its liveliness token is gone) ends
    /// the recording at once, whatever this is.
    #[arg(long, value_name = "S")]
    pub idle_timeout_s: Option<f64>,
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
        if self.zenoh {
            v.push("--zenoh".into());
        }
        v.extend(self.link.argv());
        if let Some(s) = self.idle_timeout_s {
            v.extend(["--idle-timeout-s".into(), s.to_string()]);
        }
        v.extend(self.wait.argv());
        v
    }
}

pub fn run(a: &RecordArgs) -> Result<()> {
    if a.topic.is_empty() {
        bail!("--topic: name at least one topic (truth, imu/ideal, imu/raw, imu/clean, nav)");
    }
    if !a.zenoh && !a.link.is_empty() {
        bail!("--connect, --listen and --zenoh-config are for --zenoh (recording from Zenoh)");
    }
    if !a.zenoh && a.idle_timeout_s.is_some() {
        bail!("--idle-timeout-s is for --zenoh (a local recorder sees its publishers leave)");
    }
    let mut opts = LiveOptions {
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
    let summaries = if a.zenoh {
        opts.port_name = String::new();
        record_zenoh(a, &opts)?
    } else {
        let bus = Bus::new(&a.run, "record")?;
        record_live(&bus, &opts).with_context(|| format!("recording run {}", a.run))?
    };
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

#[cfg(not(feature = "zenoh"))]
fn record_zenoh(_: &RecordArgs, _: &LiveOptions) -> Result<Vec<TopicSummary>> {
    bail!("--zenoh: this strapsim was built without its `zenoh` feature")
}

/// Records the run's topics as they arrive from Zenoh, with the recorder's writers (so the
/// files are those a local recorder writes). A sender that goes away before its end of stream,
/// or a topic silent beyond the idle limit, ends it with an error after what arrived is written.
#[cfg(feature = "zenoh")]
fn record_zenoh(a: &RecordArgs, opts: &LiveOptions) -> Result<Vec<TopicSummary>> {
    use strapsim_bridge::{Intake, Received};
    strapsim_bus::init();
    let idle = crate::args::idle_limit(a.idle_timeout_s)?;
    let link = a.link.link()?;
    std::fs::create_dir_all(&opts.dir).with_context(|| format!("cannot create {}", opts.dir.display()))?;
    let mut recs = Vec::with_capacity(opts.topics.len());
    for &t in &opts.topics {
        recs.push(strapsim_record::recorder(&opts.dir, t, opts.format, opts.start)?);
    }
    let session = link.open()?;
    let mut intake = Intake::declare(&session, &a.run, &opts.topics)?;
    note!(
        "strapsim record: Zenoh {} ({link})",
        (0..opts.topics.len()).map(|i| intake.key(i)).collect::<Vec<_>>().join(", ")
    );
    let result = (|| -> Result<()> {
        while !recs.iter().all(|r| r.is_ended()) {
            if strapsim_bus::stop_requested() {
                return Ok(());
            }
            let arrived = match intake.next(strapsim_bus::LIVENESS_TICK, idle)? {
                None => continue,
                Some(Received::Sender { inlet }) => {
                    note!(
                        "strapsim record: key {}: the sender is there ({})",
                        intake.key(inlet),
                        intake.live_key(inlet)
                    );
                    continue;
                }
                Some(Received::Frame(arrived)) => arrived,
            };
            let rec = &mut recs[arrived.inlet];
            let samples = arrived.samples.with_context(|| format!("key {}", intake.key(arrived.inlet)))?;
            for s in &samples {
                if rec.is_ended() {
                    break;
                }
                rec.push_any(s).with_context(|| format!("key {}", intake.key(arrived.inlet)))?;
            }
        }
        Ok(())
    })();
    drop(intake);
    let _ = strapsim_bridge::close(session);
    let mut summaries = Vec::with_capacity(recs.len());
    for r in recs {
        summaries.push(r.finish_boxed()?);
    }
    result.with_context(|| format!("recording run {} from Zenoh", a.run))?;
    Ok(summaries)
}
