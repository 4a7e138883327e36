//! `strapsim bridge`: a run's topics to Zenoh (keys `strapsim/v1/<run>/<topic>`), or with
//! `--from-zenoh` Zenoh keys into a local run. The pure parts (keys, encoding, frames, gap
//! accounting) and the Zenoh ports are in strapsim-bridge; this is the process around them.

use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use strapsim_bridge::{Arrival, Confirmation, Delivery, GapCounter, IdleLimit, Intake, Outlet, Received};
use strapsim_bus::{
    Bus, BusError, DEFAULT_NOTIFY_BATCH, Flow, Inlet, LIVENESS_TICK, Publisher, SinkEvent, SinkOptions,
    chain_port, run_sink, stop_requested,
};
use strapsim_protocol::{AnySample, Sample, Topic, with_payload};

use crate::args::{IdleArgs, LinkArgs, WaitArgs, expect_argv, parse_expect, parse_topic, topics_argv};

#[derive(Debug, Clone, PartialEq, Args)]
pub struct BridgeArgs {
    /// The local run.
    #[arg(long)]
    pub run: String,
    /// Topics to bridge, comma separated (e.g. `nav,imu/raw`).
    #[arg(long, alias = "topic", value_delimiter = ',', value_parser = parse_topic, required = true)]
    pub topics: Vec<Topic>,
    /// The run name in the Zenoh keys `strapsim/v1/<RUN>/<topic>` [default: --run]: with
    /// --from-zenoh, a remote run fed into a local run of another name.
    #[arg(long, value_name = "RUN")]
    pub zenoh_run: Option<String>,
    #[command(flatten)]
    pub link: LinkArgs,
    /// Be a lossless member of the run's chain (port `chain/bridge`, counted by the start
    /// barrier like the recorder): waits for a Zenoh subscriber of every key before it
    /// subscribes, puts with congestion control Block, and holds the chain while the other side
    /// is slow or gone; fails when there is no Zenoh subscriber at the start within
    /// --start-timeout, or later for longer than --stall-timeout. Without it the
    /// bridge is a tap: it never holds the chain, puts with congestion control Drop, and reports
    /// the samples that went out while no subscriber was there.
    #[arg(long)]
    pub lossless: bool,
    /// The other direction: subscribe to the keys of --run on Zenoh and publish them into the
    /// local run of the same name, checking sequence numbers (gaps are reported).
    #[arg(long)]
    pub from_zenoh: bool,
    /// --from-zenoh: chain subscribers to wait for on each topic before the first sample,
    /// e.g. `imu/raw=1` [default: 1 per topic].
    #[arg(long, value_name = "TOPIC=N", value_delimiter = ',', value_parser = parse_expect)]
    pub expect: Vec<(Topic, usize)>,
    /// How long a lossless bridge waits for a Zenoh subscriber that went away, s, and at the
    /// end for its receivers to confirm the end of stream. A put with congestion control Block
    /// (every put of a lossless bridge, a tap's end of stream) waits for room on a full link
    /// the longer of this and 5 s before Zenoh closes the link (with --connect or --listen; a
    /// --zenoh-config file's own setting applies otherwise), so that a short timeout does not
    /// make a link drop on a brief stall of the receiver.
    #[arg(long, value_name = "S", default_value_t = 5.0)]
    pub stall_timeout: f64,
    /// --lossless: how long to wait at the start for a Zenoh subscriber of every key before the
    /// bridge fails (and the run with it), s [default: the longer of --stall-timeout and 10 s].
    #[arg(long, value_name = "S")]
    pub start_timeout: Option<f64>,
    /// --from-zenoh only.
    #[command(flatten)]
    pub idle: IdleArgs,
    #[command(flatten)]
    pub wait: WaitArgs,
}

impl BridgeArgs {
    /// The arguments of `strapsim bridge` for these options (for the launcher).
    pub fn argv(&self) -> Vec<String> {
        let mut v = vec!["bridge".into(), "--run".into(), self.run.clone()];
        v.extend(["--topics".into(), topics_argv(&self.topics)]);
        if let Some(r) = &self.zenoh_run {
            v.extend(["--zenoh-run".into(), r.clone()]);
        }
        v.extend(self.link.argv());
        if self.lossless {
            v.push("--lossless".into());
        }
        if self.from_zenoh {
            v.push("--from-zenoh".into());
        }
        if !self.expect.is_empty() {
            v.extend(["--expect".into(), expect_argv(&self.expect)]);
        }
        v.extend(["--stall-timeout".into(), self.stall_timeout.to_string()]);
        if let Some(t) = self.start_timeout {
            v.extend(["--start-timeout".into(), t.to_string()]);
        }
        v.extend(self.idle.argv());
        v.extend(self.wait.argv());
        v
    }

    fn key_run(&self) -> &str {
        self.zenoh_run.as_deref().unwrap_or(&self.run)
    }
}

pub fn run(a: &BridgeArgs) -> Result<()> {
    let stall = crate::args::seconds("--stall-timeout", a.stall_timeout)?;
    let start = a.start_timeout.map(|t| crate::args::seconds("--start-timeout", t)).transpose()?;
    if start.is_some() && !a.lossless {
        bail!(
            "--start-timeout is for --lossless (a tap or --from-zenoh does not wait for a Zenoh subscriber)"
        );
    }
    let mut topics: Vec<Topic> = Vec::with_capacity(a.topics.len());
    for t in &a.topics {
        if topics.contains(t) {
            bail!("--topics: `{t}` is given twice");
        }
        topics.push(*t);
    }
    for (t, _) in &a.expect {
        if !topics.contains(t) {
            bail!("--expect {t}=...: `{t}` is not one of --topics");
        }
    }
    for run in [a.run.as_str(), a.key_run()] {
        strapsim_bridge::wire::key(run, topics[0]).with_context(|| format!("--run {run}"))?;
    }
    let link = a.link.link()?;
    if a.from_zenoh {
        if a.lossless {
            bail!(
                "--lossless is the sending side's choice (it puts with congestion control Block); --from-zenoh publishes every sample that arrives"
            );
        }
        from_zenoh(a, &topics, &link)
    } else {
        if !a.expect.is_empty() {
            bail!("--expect is for --from-zenoh (the bridge to Zenoh subscribes, it does not publish)");
        }
        if a.idle.is_given() {
            bail!("--idle-timeout-s is for --from-zenoh (the receiving side)");
        }
        to_zenoh(a, &topics, &link, stall, start_wait(start, stall))
    }
}

/// Whether every outlet `needs` has a Zenoh subscriber; waits up to `timeout` (None: until a
/// termination signal) for them. Returns the first outlet still without one.
fn wait_for_matching(
    outlets: &[Outlet],
    needs: impl Fn(&Outlet) -> bool,
    timeout: Option<Duration>,
) -> Result<Option<usize>, BusError> {
    let start = Instant::now();
    loop {
        match outlets.iter().position(|o| needs(o) && !o.matching()) {
            None => return Ok(None),
            Some(i) if timeout.is_some_and(|t| start.elapsed() >= t) => return Ok(Some(i)),
            Some(_) => {}
        }
        if stop_requested() {
            return Err(BusError::Stopped);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// The least a lossless bridge waits by default for a Zenoh subscriber of every key before the
/// run starts: a receiver started just before the run may need a few of Zenoh's connection
/// retries (1 s apart at first) before it matches.
pub const START_WAIT_MIN: Duration = Duration::from_secs(10);

/// How long a lossless bridge waits at the start for a Zenoh subscriber of every key:
/// `--start-timeout` if given, else the longer of its stall timeout and [`START_WAIT_MIN`].
pub fn start_wait(start_timeout: Option<Duration>, stall: Duration) -> Duration {
    start_timeout.unwrap_or(stall.max(START_WAIT_MIN))
}

/// iceoryx2 → Zenoh.
fn to_zenoh(
    a: &BridgeArgs,
    topics: &[Topic],
    link: &strapsim_bridge::Link,
    stall: Duration,
    limit: Duration,
) -> Result<()> {
    strapsim_bus::init();
    let delivery = if a.lossless { Delivery::Lossless } else { Delivery::Tap };
    let block = strapsim_bridge::link::block_wait(stall);
    let session = link.open_sender(block)?;
    let mut outlets = topics
        .iter()
        .map(|&t| Outlet::declare(&session, a.key_run(), t, delivery, strapsim_bridge::wire::MAX_FRAME))
        .collect::<Result<Vec<_>, _>>()?;
    if a.lossless {
        // Subscribed only once the other side listens: the chain does not start before, so
        // the remote side gets every sample from the first.
        if outlets.iter().any(|o| !o.matching()) {
            note!(
                "strapsim bridge: waiting for a Zenoh subscriber of {} ({link})",
                outlets.iter().map(|o| o.key()).collect::<Vec<_>>().join(", ")
            );
        }
        if wait_for_matching(&outlets, |_| true, Some(limit))?.is_some() {
            let missing: Vec<&str> = outlets.iter().filter(|o| !o.matching()).map(|o| o.key()).collect();
            bail!(
                "bridge: no Zenoh subscriber of key {} appeared within {:.1} s ({link}; {} of {} key(s) had one); \
                 a lossless bridge holds the run until every key has a receiver: start the receiver first \
                 (e.g. `strapsim record --zenoh --run {} --topics {} {}`), or wait longer with \
                 --start-timeout (by default the bridge waits the longer of --stall-timeout and {:.0} s)",
                missing.join(", "),
                limit.as_secs_f64(),
                outlets.len() - missing.len(),
                outlets.len(),
                a.key_run(),
                outlets.iter().map(|o| o.topic().as_str()).collect::<Vec<_>>().join(","),
                receiver_link(&a.link),
                START_WAIT_MIN.as_secs_f64()
            );
        }
    }
    let bus = Bus::new(&a.run, "bridge")?;
    let port = if a.lossless { chain_port("bridge") } else { "bridge".to_owned() };
    let inlets = topics.iter().map(|&t| bus.inlet(t, &port, true)).collect::<Result<Vec<_>, _>>()?;
    note!(
        "strapsim bridge: {} -> Zenoh {} ({link}, {})",
        topics.iter().map(|t| t.as_str()).collect::<Vec<_>>().join(", "),
        outlets.iter().map(|o| o.key()).collect::<Vec<_>>().join(", "),
        if a.lossless { "lossless: congestion control Block" } else { "tap: congestion control Drop" },
    );
    let refs: Vec<&dyn Inlet> = inlets.iter().map(|i| i.as_ref()).collect();
    // Tap: where each key's subscriber went away (the seq of the next sample, and since when).
    // A tap joins at whatever seq the run is at: the first sample's seq starts the record.
    let mut absent: Vec<Option<u64>> = vec![None; outlets.len()];
    let opts = SinkOptions { strategy: a.wait.strategy(), check_upstream: true };
    let result = run_sink(&refs, &opts, |event| -> Result<Flow> {
        match event {
            SinkEvent::Sample { inlet, sample } => {
                let out = &mut outlets[inlet];
                // Lossless: the frame being filled is held (not put to nobody) until a
                // subscriber is back.
                if a.lossless && !out.matching() {
                    note!(
                        "strapsim bridge: key {}: the Zenoh subscriber went away; holding the chain at seq {} for up to {:.1} s",
                        out.key(),
                        sample.header().seq,
                        stall.as_secs_f64()
                    );
                    if wait_for_matching(std::slice::from_ref(out), |_| true, Some(stall))?.is_some() {
                        bail!(
                            "bridge: key {}: no Zenoh subscriber for {:.1} s (--stall-timeout); a lossless bridge cannot deliver seq {} of {} (the last sample put: {})",
                            out.key(),
                            stall.as_secs_f64(),
                            sample.header().seq,
                            out.topic(),
                            out.last_seq.map_or("none".into(), |s| format!("seq {s}"))
                        );
                    }
                    note!(
                        "strapsim bridge: key {}: a Zenoh subscriber is back; going on at seq {}",
                        out.key(),
                        sample.header().seq
                    );
                }
                if !a.lossless {
                    note_presence(out, &mut absent[inlet], sample.header().seq);
                    if sample.header().is_end_of_stream() {
                        note!(
                            "strapsim bridge: key {}: putting the end of stream (seq {}) with congestion control Block, for up to {:.1} s",
                            out.key(),
                            sample.header().seq,
                            block.as_secs_f64()
                        );
                    }
                }
                // The frame holding the end of stream goes out at once, never dropped.
                out.push(sample)?;
            }
            SinkEvent::Drained { .. } => {
                // Lossless: an outlet without a subscriber keeps its frame; the next sample
                // (or the end) waits for the subscriber before anything is put.
                for o in outlets.iter_mut().filter(|o| !a.lossless || o.matching()) {
                    o.flush()?;
                }
            }
            SinkEvent::Tick => {}
        }
        Ok(Flow::Continue)
    });
    // Lossless: what is still held goes out only to a subscriber (within --stall-timeout). A
    // key whose frames all went out, its end of stream included, needs none: its subscriber
    // may well have left already, having received everything.
    let held = if a.lossless && result.is_ok() {
        match wait_for_matching(&outlets, Outlet::holds_samples, Some(stall))? {
            Some(i) => Err(anyhow::anyhow!(
                "bridge: key {}: no Zenoh subscriber for {:.1} s (--stall-timeout) at the end of the run; a lossless bridge cannot deliver the last frame of {} (up to seq {})",
                outlets[i].key(),
                stall.as_secs_f64(),
                outlets[i].topic(),
                outlets[i].last_seq.map_or("none".into(), |s| s.to_string())
            )),
            None => Ok(()),
        }
    } else {
        Ok(())
    };
    let flushed = held.and_then(|()| outlets.iter_mut().try_for_each(|o| o.flush()).map_err(Into::into));
    // Lossless: the end of stream is delivered only once its receivers say so (a closing
    // session may drop what it still queues).
    let flushed = match flushed {
        // As long as a Block put may wait: a receiver still draining its queues is no failure.
        Ok(()) if a.lossless && result.is_ok() => {
            wait_for_confirmations(&outlets, strapsim_bridge::link::block_wait(stall))
        }
        other => other,
    };
    for (o, gone) in outlets.iter().zip(&absent) {
        let missed = match (gone, o.last_seq) {
            (Some(from), Some(last)) if !o.matching() => {
                format!(", no Zenoh subscriber from seq {from} to the end (seq {last})")
            }
            _ => String::new(),
        };
        note!(
            "strapsim bridge: {}: {} samples in {} frames -> {}{missed}",
            o.topic(),
            o.samples,
            o.frames,
            o.key()
        );
    }
    // Closing drains what the session still queues onto the link.
    strapsim_bridge::close(session)?;
    result.with_context(|| format!("bridging run {}", a.run))?;
    flushed?;
    Ok(())
}

/// Lossless, at the end: waits up to `timeout` until, for every key, each receiver that was
/// there when its end of stream was put (a `@recv` token) has confirmed it (a `@done` token).
/// Fails at once when such a receiver goes away without confirming, naming the key(s).
fn wait_for_confirmations(outlets: &[Outlet], timeout: Duration) -> Result<()> {
    let start = Instant::now();
    let mut announced = false;
    loop {
        let states: Vec<Confirmation> = outlets.iter().map(Outlet::confirmation).collect();
        let unconfirmed = |left_only: bool| -> Vec<String> {
            outlets
                .iter()
                .zip(&states)
                .filter_map(|(o, c)| match c {
                    Confirmation::Left { receivers, owed } => Some((o, receivers, owed)),
                    Confirmation::Pending { receivers, owed } if !left_only => Some((o, receivers, owed)),
                    _ => None,
                })
                .map(|(o, r, owed)| {
                    format!("{} ({} of {owed} receiver(s): {})", o.key(), r.len(), r.join(", "))
                })
                .collect()
        };
        let left = unconfirmed(true);
        if !left.is_empty() {
            bail!(
                "bridge: key {}: went away without confirming the end of the stream; a lossless bridge cannot tell that they received it",
                left.join("; key ")
            );
        }
        let pending = unconfirmed(false);
        if pending.is_empty() {
            return Ok(());
        }
        if start.elapsed() >= timeout {
            bail!(
                "bridge: key {}: did not confirm the end of the stream within {:.1} s (--stall-timeout, at least 5 s); a lossless bridge cannot tell that they received it",
                pending.join("; key "),
                timeout.as_secs_f64()
            );
        }
        if !announced {
            announced = true;
            note!(
                "strapsim bridge: waiting for the receivers to confirm the end of stream: {}",
                pending.join("; ")
            );
        }
        if stop_requested() {
            return Err(BusError::Stopped.into());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Tap: reports a key's Zenoh subscriber going away and coming back (what was put meanwhile
/// reached nobody: the other side sees it as a gap or a late start).
fn note_presence(out: &Outlet, absent: &mut Option<u64>, seq: u64) {
    match (out.matching(), *absent) {
        (false, None) => {
            *absent = Some(seq);
            note!("strapsim bridge: key {}: no Zenoh subscriber from seq {seq} (tap: going on)", out.key());
        }
        (true, Some(from)) => {
            *absent = None;
            note!(
                "strapsim bridge: key {}: a Zenoh subscriber is back at seq {seq}; {} samples (seq {from}..{seq}) reached nobody",
                out.key(),
                seq.saturating_sub(from)
            );
        }
        _ => {}
    }
}

/// A publisher of any payload type (the topic's, checked by the caller).
trait AnyPublisher {
    fn send_any(&mut self, s: &AnySample) -> Result<(), BusError>;
    fn flush(&mut self) -> Result<(), BusError>;
    fn wait_for_subscribers(&self, expected: usize) -> Result<(), BusError>;
    fn chain_subscribers(&self) -> usize;
}

impl<T: Sample> AnyPublisher for Publisher<T> {
    fn send_any(&mut self, s: &AnySample) -> Result<(), BusError> {
        let s = T::from_any(s).expect("the intake checked the payload type of the key");
        self.send(*s)
    }
    fn flush(&mut self) -> Result<(), BusError> {
        Publisher::flush(self)
    }
    fn wait_for_subscribers(&self, expected: usize) -> Result<(), BusError> {
        Publisher::wait_for_subscribers(self, expected, None)
    }
    fn chain_subscribers(&self) -> usize {
        Publisher::chain_subscribers(self)
    }
}

/// The next frame's inlet and samples from `intake` (None: nothing came within a liveness tick,
/// or a sender was announced, which is noted as `strapsim WHO: key K: the sender is there`).
pub(crate) fn next_samples(
    intake: &mut Intake,
    idle: IdleLimit,
    who: &str,
) -> Result<Option<(usize, Vec<AnySample>)>> {
    match intake.next(LIVENESS_TICK, idle)? {
        None => Ok(None),
        Some(Received::Sender { inlet }) => {
            note!(
                "strapsim {who}: key {}: the sender is there ({})",
                intake.key(inlet),
                intake.live_key(inlet)
            );
            Ok(None)
        }
        Some(Received::Frame(arrived)) => {
            let i = arrived.inlet;
            Ok(Some((i, arrived.samples.with_context(|| format!("key {}", intake.key(i)))?)))
        }
    }
}

/// Zenoh → iceoryx2.
fn from_zenoh(a: &BridgeArgs, topics: &[Topic], link: &strapsim_bridge::Link) -> Result<()> {
    let idle = a.idle.limit()?;
    let bus = Bus::new(&a.run, "bridge")?;
    strapsim_bus::check_shm(topics)?;
    let mut pubs: Vec<Box<dyn AnyPublisher>> = Vec::with_capacity(topics.len());
    for &t in topics {
        pubs.push(with_payload!(t.payload(), T => {
            Box::new(bus.publisher::<T>(t, DEFAULT_NOTIFY_BATCH)?) as Box<dyn AnyPublisher>
        }));
    }
    for (p, &t) in pubs.iter().zip(topics) {
        let n = a.expect.iter().find(|(e, _)| *e == t).map_or(1, |(_, n)| *n);
        let found = p.chain_subscribers();
        if found < n {
            // A tap (a recorder without --from-start, a consumer) is no chain subscriber.
            note!(
                "strapsim bridge: waiting for {n} chain subscriber(s) of {t} in run {} (--expect; {found} there)",
                a.run
            );
        }
        p.wait_for_subscribers(n)?;
    }
    // Subscribed on Zenoh only once the local readers are there: a lossless sender waits for
    // this subscriber, so nothing queues up before.
    let session = link.open()?;
    let mut intake = Intake::declare(&session, a.key_run(), topics)?;
    note!(
        "strapsim bridge: Zenoh {} ({link}) -> {}",
        (0..topics.len()).map(|i| intake.key(i)).collect::<Vec<_>>().join(", "),
        topics.iter().map(|t| t.as_str()).collect::<Vec<_>>().join(", ")
    );
    let mut gaps: Vec<GapCounter> = topics.iter().map(|_| GapCounter::from_start()).collect();
    let mut ended = vec![false; topics.len()];
    let result = (|| -> Result<()> {
        while !ended.iter().all(|&e| e) {
            if stop_requested() {
                return Err(BusError::Stopped.into());
            }
            let Some((i, samples)) = next_samples(&mut intake, idle, "bridge")? else { continue };
            for s in &samples {
                let seq = s.header().seq;
                match gaps[i].observe(seq) {
                    Arrival::InOrder => {}
                    Arrival::After(gap) => note!("strapsim bridge: key {}: {gap}", intake.key(i)),
                    Arrival::Stale { expected } => {
                        note!(
                            "strapsim bridge: key {}: seq {seq} when {expected} was due (a repeated sample or a restarted sender): dropped",
                            intake.key(i)
                        );
                        continue;
                    }
                }
                if ended[i] {
                    continue;
                }
                pubs[i].send_any(s)?;
                if s.header().is_end_of_stream() {
                    ended[i] = true;
                }
            }
            pubs[i].flush()?;
        }
        // Every key ended: a confirmation that could not be declared is an error still.
        intake.finish()?;
        Ok(())
    })();
    for (i, g) in gaps.iter().enumerate() {
        note!(
            "strapsim bridge: {}: {} samples from {}{}{}",
            topics[i],
            g.received,
            intake.key(i),
            if g.lost > 0 { format!(", LOST {} samples in {} gaps", g.lost, g.gaps) } else { String::new() },
            if ended[i] { "" } else { ", stream did not end" }
        );
    }
    drop(intake);
    let _ = strapsim_bridge::close(session);
    result.with_context(|| format!("bridging into run {}", a.run))
}

/// The link a receiver of this bridge gives: `--connect` to what the bridge listens on,
/// `--listen` where the bridge connects to.
fn receiver_link(link: &LinkArgs) -> String {
    if !link.listen.is_empty() {
        format!("--connect {}", link.listen.join(","))
    } else if !link.connect.is_empty() {
        format!("--listen {}", link.connect.join(","))
    } else {
        "--zenoh-config FILE".to_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_start_wait_is_the_start_timeout_or_the_longer_of_the_stall_timeout_and_10_s() {
        let s = Duration::from_secs_f64;
        assert_eq!(start_wait(None, s(1.0)), s(10.0));
        assert_eq!(start_wait(None, s(30.0)), s(30.0));
        assert_eq!(start_wait(Some(s(2.5)), s(30.0)), s(2.5));
        assert_eq!(start_wait(Some(s(60.0)), s(1.0)), s(60.0));
    }
}
