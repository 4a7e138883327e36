//! strapsim-record: writes topics to files in the protocol's formats (CSV, or the raw binary
//! dump of the `#[repr(C)]` samples), checking sequence numbers as it goes.
//!
//! [`TopicRecorder`] is the pure part (a sample in, a row out), shared by the live recorder
//! ([`record_live`], a sink loop of strapsim-bus) and the launcher's offline twin, which is what
//! makes their files byte-identical; [`recorder`] makes one for any topic ([`AnyRecorder`]). A recorder started with the run ([`Start::FromFirst`]) treats any gap as an
//! error; one attached to a running chain ([`Start::Attach`]) counts what it missed and reports it.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use strapsim_bus::{BlockSinkEvent, Bus, BusError, Flow, Inlet, SinkOptions, WaitStrategy, run_block_sink};
use strapsim_protocol::csv::{CsvError, CsvWriter, StateRow};
use strapsim_protocol::raw::{RawError, RawWriter};
use strapsim_protocol::{
    AnyBlock, AnySample, EkfStateSample, GnssSample, ImuErrorsSample, ImuSample, NavSample, PayloadKind,
    Sample, SeqCheck, SeqError, Topic, TruthSample, with_payload,
};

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
    #[error("topic {topic}: a {} sample, not the topic's payload type", found.type_name())]
    PayloadType { topic: Topic, found: PayloadKind },
}

/// A sample type the recorder can write as CSV.
pub trait Recordable: Sample {
    fn write_csv(&self, w: &mut CsvWriter<BufWriter<File>>) -> Result<(), CsvError>;
    fn create_csv(path: &Path) -> Result<CsvWriter<BufWriter<File>>, CsvError>;
}

/// Payloads whose CSV row is the sample itself (it implements the layout).
macro_rules! csv_recordable {
    ($($t:ty),+) => {$(
        impl Recordable for $t {
            fn write_csv(&self, w: &mut CsvWriter<BufWriter<File>>) -> Result<(), CsvError> {
                w.write(self)
            }
            fn create_csv(path: &Path) -> Result<CsvWriter<BufWriter<File>>, CsvError> {
                CsvWriter::create::<$t>(path)
            }
        }
    )+};
}
csv_recordable!(ImuSample, ImuErrorsSample, GnssSample, EkfStateSample);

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

/// A recorder of any payload type: what the live recorder and the offline twin keep per topic.
pub trait AnyRecorder: core::fmt::Debug {
    fn topic(&self) -> Topic;
    /// Records one sample (of this recorder's payload type); returns whether it was the end
    /// of the stream.
    fn push_any(&mut self, s: &AnySample) -> Result<bool, RecordError>;
    /// Records a block of samples (of this recorder's payload type) up to the end of the stream;
    /// returns whether it came.
    fn push_block(&mut self, b: AnyBlock<'_>) -> Result<bool, RecordError>;
    fn is_ended(&self) -> bool;
    /// Flushes the file and summarizes.
    fn finish_boxed(self: Box<Self>) -> Result<TopicSummary, RecordError>;
}

impl<T: Recordable> AnyRecorder for TopicRecorder<T> {
    fn topic(&self) -> Topic {
        self.topic
    }
    fn push_any(&mut self, s: &AnySample) -> Result<bool, RecordError> {
        let s =
            T::from_any(s).ok_or_else(|| RecordError::PayloadType { topic: self.topic, found: s.kind() })?;
        self.push(s)
    }
    fn push_block(&mut self, b: AnyBlock<'_>) -> Result<bool, RecordError> {
        let samples = T::from_block(b)
            .ok_or_else(|| RecordError::PayloadType { topic: self.topic, found: b.kind() })?;
        for s in samples {
            if self.push(s)? {
                return Ok(true);
            }
        }
        Ok(false)
    }
    fn is_ended(&self) -> bool {
        self.ended
    }
    fn finish_boxed(self: Box<Self>) -> Result<TopicSummary, RecordError> {
        (*self).finish()
    }
}

/// A recorder of `topic` into `dir` (its payload type chosen from the topic).
pub fn recorder(
    dir: &Path,
    topic: Topic,
    format: Format,
    start: Start,
) -> Result<Box<dyn AnyRecorder>, RecordError> {
    with_payload!(topic.payload(), T => {
        Ok(Box::new(TopicRecorder::<T>::create(dir, topic, format, start)?) as Box<dyn AnyRecorder>)
    })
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
    let mut inlets = Vec::with_capacity(opts.topics.len());
    let mut recs = Vec::with_capacity(opts.topics.len());
    for &t in &opts.topics {
        inlets.push(bus.inlet(t, &opts.port_name, true)?);
        recs.push(recorder(&opts.dir, t, opts.format, opts.start)?);
    }
    let inlet_refs: Vec<&dyn Inlet> = inlets.iter().map(|i| i.as_ref()).collect();
    let sink = SinkOptions { strategy: opts.strategy, check_upstream: true };
    let result = run_block_sink(&inlet_refs, &sink, |event| -> Result<Flow, RecordError> {
        if let BlockSinkEvent::Block { inlet, samples } = event {
            recs[inlet].push_block(samples)?;
        }
        Ok(Flow::Continue)
    });
    let mut summaries = Vec::with_capacity(recs.len());
    for r in recs {
        summaries.push(r.finish_boxed()?);
    }
    match result {
        Ok(()) | Err(RecordError::Bus(BusError::Stopped)) => Ok(summaries),
        Err(e) => Err(e),
    }
}
