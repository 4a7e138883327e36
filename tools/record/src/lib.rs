//! strapsim-record: writes topics to files in the protocol's formats (CSV, or the raw binary
//! dump of the `#[repr(C)]` samples), checking sequence numbers as it goes.
//!
//! [`TopicRecorder`] is the pure part (a sample in, a row out), shared by the live recorder
//! ([`record_live`]) and the launcher's offline twin, which is what makes their files
//! byte-identical. A recorder started with the run ([`Start::FromFirst`]) treats any gap as an
//! error; one attached to a running chain ([`Start::Attach`]) counts what it missed and reports it.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use strapsim_bus::{Bus, BusError, Flow, Subscriber, WaitStrategy, Wake, wait_loop};
use strapsim_protocol::csv::{CsvError, CsvWriter, StateRow};
use strapsim_protocol::raw::{RawError, RawWriter};
use strapsim_protocol::{ImuSample, NavSample, PayloadKind, Sample, SeqCheck, SeqError, Topic, TruthSample};

/// File format of a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// The protocol CSV layouts (`<topic>.csv`).
    Csv,
    /// The raw binary dump (`<topic>.raw`, see `strapsim_protocol::raw`).
    Raw,
}

impl Format {
    pub fn extension(self) -> &'static str {
        match self {
            Format::Csv => "csv",
            Format::Raw => "raw",
        }
    }
}

/// Where a recording starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// From sample 0: any gap is an error (the run's own recorder).
    FromFirst,
    /// From whatever sample comes first: gaps are counted and reported.
    Attach,
}

/// What went wrong recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error(transparent)]
    Csv(#[from] CsvError),
    #[error(transparent)]
    Raw(#[from] RawError),
    #[error("topic {topic}: {source}")]
    Sequence { topic: Topic, source: SeqError },
    #[error(transparent)]
    Bus(#[from] BusError),
}

/// A sample type the recorder can write as CSV.
pub trait Recordable: Sample {
    fn write_csv(&self, w: &mut CsvWriter<BufWriter<File>>) -> Result<(), CsvError>;
    fn create_csv(path: &Path) -> Result<CsvWriter<BufWriter<File>>, CsvError>;
}

impl Recordable for ImuSample {
    fn write_csv(&self, w: &mut CsvWriter<BufWriter<File>>) -> Result<(), CsvError> {
        w.write(self)
    }
    fn create_csv(path: &Path) -> Result<CsvWriter<BufWriter<File>>, CsvError> {
        CsvWriter::create::<ImuSample>(path)
    }
}

macro_rules! state_recordable {
    ($t:ty) => {
        impl Recordable for $t {
            fn write_csv(&self, w: &mut CsvWriter<BufWriter<File>>) -> Result<(), CsvError> {
                w.write(&strapsim_nav::row_from_wire(self.header.seq, self.header.sim_time_ns, &self.state))
            }
            fn create_csv(path: &Path) -> Result<CsvWriter<BufWriter<File>>, CsvError> {
                CsvWriter::create::<StateRow>(path)
            }
        }
    };
}
state_recordable!(TruthSample);
state_recordable!(NavSample);

enum Writer<T: Sample> {
    Csv(CsvWriter<BufWriter<File>>),
    Raw(RawWriter<T>),
}

impl<T: Sample> core::fmt::Debug for Writer<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Writer::Csv(_) => "Writer::Csv",
            Writer::Raw(_) => "Writer::Raw",
        })
    }
}

/// What was recorded of one topic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicSummary {
    pub topic: Topic,
    pub path: PathBuf,
    pub rows: u64,
    /// Samples published before the recorder attached.
    pub missed_before_attach: u64,
    /// Samples lost in gaps after attaching.
    pub missed_in_gaps: u64,
    /// Whether the end-of-stream marker arrived.
    pub ended: bool,
}

/// Records one topic to one file.
#[derive(Debug)]
pub struct TopicRecorder<T: Recordable> {
    topic: Topic,
    path: PathBuf,
    writer: Writer<T>,
    check: SeqCheck,
    start: Start,
    rows: u64,
    gaps: u64,
    ended: bool,
}

/// The file of `topic` in `dir`: `truth.csv`, `imu_raw.csv`, `nav.raw`, ...
pub fn topic_path(dir: &Path, topic: Topic, format: Format) -> PathBuf {
    dir.join(format!("{}.{}", topic.file_stem(), format.extension()))
}

impl<T: Recordable> TopicRecorder<T> {
    pub fn create(dir: &Path, topic: Topic, format: Format, start: Start) -> Result<Self, RecordError> {
        let path = topic_path(dir, topic, format);
        let writer = match format {
            Format::Csv => Writer::Csv(T::create_csv(&path)?),
            Format::Raw => Writer::Raw(RawWriter::create(&path)?),
        };
        let check = match start {
            Start::FromFirst => SeqCheck::from_start(),
            Start::Attach => SeqCheck::from_any(),
        };
        Ok(Self { topic, path, writer, check, start, rows: 0, gaps: 0, ended: false })
    }

    /// Records one sample; returns whether it was the end of the stream.
    pub fn push(&mut self, s: &T) -> Result<bool, RecordError> {
        let h = s.header();
        let seq_err = |source| RecordError::Sequence { topic: self.topic, source };
        match self.start {
            Start::FromFirst => self.check.check(h.seq).map_err(seq_err)?,
            Start::Attach => self.gaps += self.check.check_lenient(h.seq).map_err(seq_err)?,
        }
        if h.is_end_of_stream() {
            self.ended = true;
            return Ok(true);
        }
        match &mut self.writer {
            Writer::Csv(w) => s.write_csv(w)?,
            Writer::Raw(w) => w.write(s)?,
        }
        self.rows += 1;
        Ok(false)
    }

    pub fn is_ended(&self) -> bool {
        self.ended
    }

    /// Flushes the file and summarizes.
    pub fn finish(self) -> Result<TopicSummary, RecordError> {
        match self.writer {
            Writer::Csv(w) => drop(w.finish()?),
            Writer::Raw(w) => w.finish()?,
        }
        Ok(TopicSummary {
            topic: self.topic,
            path: self.path,
            rows: self.rows,
            missed_before_attach: self.check.missed_before_attach,
            missed_in_gaps: self.gaps,
            ended: self.ended,
        })
    }
}

/// A live subscription of any payload type.
enum AnySub {
    Imu(Subscriber<ImuSample>),
    Truth(Subscriber<TruthSample>),
    Nav(Subscriber<NavSample>),
}

/// A recorder of any payload type.
enum AnyRec {
    Imu(TopicRecorder<ImuSample>),
    Truth(TopicRecorder<TruthSample>),
    Nav(TopicRecorder<NavSample>),
}

impl AnySub {
    fn listener(&self) -> &strapsim_bus::Listener {
        match self {
            AnySub::Imu(s) => s.listener(),
            AnySub::Truth(s) => s.listener(),
            AnySub::Nav(s) => s.listener(),
        }
    }

    fn check_upstream(&self) -> Result<(), BusError> {
        match self {
            AnySub::Imu(s) => s.check_upstream(),
            AnySub::Truth(s) => s.check_upstream(),
            AnySub::Nav(s) => s.check_upstream(),
        }
    }
}

impl AnyRec {
    fn is_ended(&self) -> bool {
        match self {
            AnyRec::Imu(r) => r.is_ended(),
            AnyRec::Truth(r) => r.is_ended(),
            AnyRec::Nav(r) => r.is_ended(),
        }
    }

    fn finish(self) -> Result<TopicSummary, RecordError> {
        match self {
            AnyRec::Imu(r) => r.finish(),
            AnyRec::Truth(r) => r.finish(),
            AnyRec::Nav(r) => r.finish(),
        }
    }
}

/// Drains `sub` into `rec` (same payload type by construction).
fn drain_any(sub: &AnySub, rec: &mut AnyRec, progress: &mut bool) -> Result<(), RecordError> {
    match (sub, rec) {
        (AnySub::Imu(s), AnyRec::Imu(r)) => drain(s, r, progress),
        (AnySub::Truth(s), AnyRec::Truth(r)) => drain(s, r, progress),
        (AnySub::Nav(s), AnyRec::Nav(r)) => drain(s, r, progress),
        _ => unreachable!("subscriber and recorder of one topic have one payload type"),
    }
}

/// Options of [`record_live`].
#[derive(Debug, Clone)]
pub struct LiveOptions {
    pub topics: Vec<Topic>,
    pub dir: PathBuf,
    pub format: Format,
    pub start: Start,
    /// Port name of the subscribers (`chain/record` for the run's recorder).
    pub port_name: String,
    pub strategy: WaitStrategy,
}

/// Records topics of a live run until every one has ended (or a termination signal: the files
/// written so far are flushed and the summary says which topics did not end).
pub fn record_live(bus: &Bus, opts: &LiveOptions) -> Result<Vec<TopicSummary>, RecordError> {
    std::fs::create_dir_all(&opts.dir)
        .map_err(|source| CsvError::Io { path: opts.dir.display().to_string(), source })?;
    let mut subs = Vec::with_capacity(opts.topics.len());
    let mut recs = Vec::with_capacity(opts.topics.len());
    for &t in &opts.topics {
        let (d, f, s, name) = (&opts.dir, opts.format, opts.start, opts.port_name.as_str());
        match t.payload() {
            PayloadKind::Imu => {
                subs.push(AnySub::Imu(bus.subscriber(t, name)?));
                recs.push(AnyRec::Imu(TopicRecorder::create(d, t, f, s)?));
            }
            PayloadKind::Truth => {
                subs.push(AnySub::Truth(bus.subscriber(t, name)?));
                recs.push(AnyRec::Truth(TopicRecorder::create(d, t, f, s)?));
            }
            PayloadKind::Nav => {
                subs.push(AnySub::Nav(bus.subscriber(t, name)?));
                recs.push(AnyRec::Nav(TopicRecorder::create(d, t, f, s)?));
            }
        }
    }
    let listeners: Vec<_> = subs.iter().map(AnySub::listener).collect();
    let mut error: Option<RecordError> = None;
    let result = wait_loop(&listeners, opts.strategy, |wake| {
        if wake == Wake::Tick {
            for (s, r) in subs.iter().zip(&recs) {
                if !r.is_ended() {
                    s.check_upstream()?;
                }
            }
            return Ok(Flow::Continue);
        }
        let mut progress = false;
        for (s, r) in subs.iter().zip(recs.iter_mut()) {
            if let Err(e) = drain_any(s, r, &mut progress) {
                error = Some(e);
                return Ok(Flow::Stop);
            }
        }
        let all_ended = recs.iter().all(AnyRec::is_ended);
        Ok(Flow::after_drain(u64::from(progress), all_ended))
    });
    let mut summaries = Vec::with_capacity(recs.len());
    for r in recs {
        summaries.push(r.finish()?);
    }
    if let Some(e) = error {
        return Err(e);
    }
    match result {
        Ok(()) | Err(BusError::Stopped) => Ok(summaries),
        Err(e) => Err(e.into()),
    }
}

fn drain<T: Recordable>(
    sub: &Subscriber<T>,
    rec: &mut TopicRecorder<T>,
    progress: &mut bool,
) -> Result<(), RecordError> {
    if rec.is_ended() {
        return Ok(());
    }
    let (n, _) = sub.drain(|s| rec.push(s))?;
    *progress |= n > 0;
    Ok(())
}
