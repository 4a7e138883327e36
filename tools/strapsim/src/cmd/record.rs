//! `strapsim record`: writes topics of a live run to files (attach at any time).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use strapsim_bus::{Bus, LOSSLESS_PREFIX, chain_port};
use strapsim_protocol::Topic;
use strapsim_record::{LiveOptions, Start, TopicSummary, record_live};

use crate::args::{FormatArg, IdleArgs, LinkArgs, WaitArgs, parse_topic, topics_argv};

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
    /// --zenoh only.
    #[command(flatten)]
    pub idle: IdleArgs,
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
        v.extend(self.idle.argv());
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
    if !a.zenoh && a.idle.is_given() {
        bail!("--idle-timeout-s is for --zenoh (a local recorder sees its publishers leave)");
    }
    // The run's own recorder (started by `strapsim run`, which holds the folder and is its
    // parent) writes into that folder; any other recorder takes the folder for itself.
    // SAFETY: getppid has no preconditions.
    let parent = unsafe { libc::getppid() }.to_string();
    let own = std::env::var(strapsim_bus::LAUNCHER_PID_ENV).is_ok_and(|pid| pid == parent);
    let _lock = if own {
        None
    } else {
        std::fs::create_dir_all(&a.out)
            .with_context(|| format!("--out: cannot create {}", a.out.display()))?;
        crate::out::FolderLock::take(&a.out).context("--out")?
    };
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
        let (summaries, received) = record_zenoh(a, &opts)?;
        // What was written is reported also when the stream broke off.
        print_summaries(&summaries);
        received?;
        summaries
    } else {
        let bus = Bus::new(&a.run, "record")?;
        let summaries = record_live(&bus, &opts).with_context(|| format!("recording run {}", a.run))?;
        print_summaries(&summaries);
        summaries
    };
    let incomplete: Vec<String> =
        summaries.iter().filter(|s| !s.ended).map(|s| s.topic.to_string()).collect();
    if !incomplete.is_empty() {
        if strapsim_bus::stop_requested() {
            bail!("stopped by a termination signal before the end of {}", incomplete.join(", "));
        }
        bail!("the stream of {} did not end", incomplete.join(", "));
    }
    Ok(())
}

/// `strapsim record: TOPIC: N rows -> PATH...` for every topic.
fn print_summaries(summaries: &[TopicSummary]) {
    for s in summaries {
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
    }
}

/// The summaries of what was written, and how the reception ended.
type ZenohRecording = (Vec<TopicSummary>, Result<()>);

#[cfg(not(feature = "zenoh"))]
fn record_zenoh(_: &RecordArgs, _: &LiveOptions) -> Result<ZenohRecording> {
    bail!("--zenoh: this strapsim was built without its `zenoh` feature")
}

/// Records the run's topics as they arrive from Zenoh, with the recorder's writers (so the
/// files are those a local recorder writes). A sender that goes away before its end of stream,
/// or a topic silent beyond the idle limit, ends the reception with an error after what arrived
/// is written: the summaries are returned with it (Err only when nothing could be set up, or a
/// file could not be finished after a clean reception).
#[cfg(feature = "zenoh")]
fn record_zenoh(a: &RecordArgs, opts: &LiveOptions) -> Result<ZenohRecording> {
    use strapsim_bridge::Intake;
    strapsim_bus::init();
    let idle = a.idle.limit()?;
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
            let Some((i, samples)) = crate::cmd::bridge::next_samples(&mut intake, idle, "record")? else {
                continue;
            };
            let rec = &mut recs[i];
            for s in &samples {
                if rec.is_ended() {
                    break;
                }
                rec.push_any(s).with_context(|| format!("key {}", intake.key(i)))?;
            }
        }
        // Every file ended: a confirmation that could not be declared is an error still.
        intake.finish()?;
        Ok(())
    })();
    drop(intake);
    let _ = strapsim_bridge::close(session);
    let mut summaries = Vec::with_capacity(recs.len());
    let mut finished = Ok(());
    for r in recs {
        match r.finish_boxed() {
            Ok(s) => summaries.push(s),
            Err(e) if finished.is_ok() => finished = Err(e),
            Err(_) => {}
        }
    }
    let result = result.with_context(|| format!("recording run {} from Zenoh", a.run));
    match (result, finished) {
        (Ok(()), Err(e)) => Err(e.into()),
        (Ok(()), Ok(())) => Ok((summaries, Ok(()))),
        (Err(e), Ok(())) => Ok((summaries, Err(e))),
        (Err(e), Err(f)) => Ok((summaries, Err(e.context(format!("finishing the files also failed: {f}"))))),
    }
}
