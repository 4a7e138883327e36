//! Latency of a live chain from the stamps in the sample headers: per hop, end to end, and the
//! pacing of the source.
//!
//! Every stage stamps `publish_mono_ns` when it publishes; `origin_mono_ns` (truth's publish
//! time) travels unchanged; `delay_samples` accumulates the algorithmic delay of block stages.
//! A probe that subscribes to every topic of the chain and stamps what it receives can then
//! tell, for each sample time t:
//!
//! - the hop of a stage: `publish(output, t) − publish(input, t + d·Δt)`, where `d` is the delay
//!   the stage itself adds (so a block denoiser's hop is measured from the input that
//!   completed the output: the transport and processing, not the algorithmic delay);
//! - the delivery to the probe: `receive(last topic, t) − publish(last topic, t)`;
//! - end to end: `receive(last topic, t) − origin(t)`, which includes the algorithmic delay
//!   (reported separately);
//! - end to end beyond the algorithmic delay: `receive(last topic, t) − origin(t + d·Δt)`, from
//!   the source's publish of the input that completed the output (`d` the last topic's
//!   `delay_samples`), like the hops: the chain's own time at microsecond resolution, without
//!   the source's lateness (its pacing reports that).
//!
//! Percentiles come from HdrHistogram (3 significant digits, 1 ns to 1 h).

use std::collections::HashMap;

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use strapsim_protocol::{SampleHeader, SeqCheck, Topic};

/// A latency distribution, ns.
#[derive(Debug, Clone)]
pub struct Distribution {
    hist: Histogram<u64>,
}

impl Default for Distribution {
    fn default() -> Self {
        Self::new()
    }
}

impl Distribution {
    pub fn new() -> Self {
        Self { hist: Histogram::new_with_bounds(1, 3_600_000_000_000, 3).expect("valid histogram bounds") }
    }

    /// Records one value in ns (values below 1 ns count as 1 ns, above 1 h as 1 h).
    pub fn record(&mut self, ns: i64) {
        let v = (ns.max(1) as u64).min(self.hist.high());
        self.hist.record(v).expect("value within the histogram's bounds");
    }

    /// Both distributions' values in one.
    pub fn merged(&self, other: &Distribution) -> Distribution {
        let mut hist = self.hist.clone();
        hist.add(&other.hist).expect("histograms of the same bounds");
        Distribution { hist }
    }

    /// The summary row: count, mean and the percentiles every report shows.
    pub fn summary(&self) -> Summary {
        let q = |p: f64| self.hist.value_at_quantile(p) as f64 / 1e3;
        Summary {
            count: self.hist.len(),
            mean_us: self.hist.mean() / 1e3,
            min_us: self.hist.min() as f64 / 1e3,
            p50_us: q(0.5),
            p90_us: q(0.9),
            p99_us: q(0.99),
            p999_us: q(0.999),
            max_us: self.hist.max() as f64 / 1e3,
        }
    }

    /// (latency µs, fraction at or below it) at the histogram's distinct values: the CDF.
    pub fn cdf(&self) -> Vec<(f64, f64)> {
        let n = self.hist.len().max(1) as f64;
        let mut out = Vec::new();
        let mut acc = 0u64;
        for v in self.hist.iter_recorded() {
            acc += v.count_at_value();
            out.push((self.hist.highest_equivalent(v.value_iterated_to()) as f64 / 1e3, acc as f64 / n));
        }
        out
    }
}

/// Percentiles of a distribution, µs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Summary {
    pub count: u64,
    pub mean_us: f64,
    pub min_us: f64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

/// One hop of the chain: the stage that publishes `output` from `input` (None: the probe).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Hop {
    pub name: String,
    pub input: Topic,
    /// None: the delivery of `input` to the probe.
    pub output: Option<Topic>,
}

/// Collects hop and end-to-end latencies from the samples a probe receives, in whatever order
/// it receives them across topics.
#[derive(Debug)]
pub struct Tracker {
    hops: Vec<Hop>,
    /// The source's sample rate, Hz: sample times are numbered by it (`k = t · rate`), since
    /// the source rounds each time to the ns where the period is not a whole number of ns.
    rate_hz: f64,
    first: Topic,
    last: Topic,
    /// Publish time and delay by (topic, sample number), for every topic but the last.
    published: HashMap<(Topic, i64), (u64, u32)>,
    /// Outputs whose inputs have not been received yet: (hop, sample number, publish, delay).
    waiting: Vec<(usize, i64, u64, u32)>,
    newest: i64,
    pushes: u64,
    hop_latency: Vec<Distribution>,
    end_to_end: Distribution,
    beyond_delay: Distribution,
    /// Samples of the last topic whose completing input has not been received yet: (the
    /// input's sample number, receive time).
    beyond_waiting: Vec<(i64, u64)>,
    seq: HashMap<Topic, SeqCheck>,
    /// Samples missing in the streams (gaps), per topic.
    pub lost: HashMap<Topic, u64>,
    /// Largest algorithmic delay seen on the last topic, samples.
    pub algorithmic_delay_samples: u32,
    ended: Vec<Topic>,
    /// Hop latencies whose completing source sample has not been received yet: (hop, the
    /// source's sample number, latency ns). Those of outputs that a block stage flushed at the
    /// end of the stream never are, and stay out of the hops.
    unconfirmed: Vec<(usize, i64, i64)>,
    /// The first and the newest sample number received on the first topic.
    source_first: Option<i64>,
    source_newest: i64,
    /// Outputs per hop from before the source's first sample (an initial state), which no
    /// source sample completed.
    before_source: Vec<u64>,
    /// Outputs per hop dropped from `waiting` and `unconfirmed` past the horizon.
    expired: Vec<u64>,
}

/// A hop latency whose completing source sample (`completed_by`) the source has reached, with the
/// source's first sample `first`: into the hop's distribution, or counted as from before the
/// stream (an initial state, which no source sample completed).
fn settle(first: i64, completed_by: i64, latency_ns: i64, hop: &mut Distribution, before_source: &mut u64) {
    if completed_by < first {
        *before_source += 1;
    } else {
        hop.record(latency_ns);
    }
}

/// Stamps older than this (sim time) behind the newest are dropped: far more than any block
/// stage's delay.
const KEEP_S: f64 = 10.0;

impl Tracker {
    /// `chain`: the topics from the source's output to the last one, with the stage between
    /// each pair (`[(imu/ideal, "imu"), (imu/raw, "ins"), (nav, "")]`: the last name is unused);
    /// `rate_hz` the source's sample rate.
    pub fn new(chain: &[(Topic, &str)], rate_hz: f64) -> Tracker {
        let mut hops = Vec::new();
        for w in chain.windows(2) {
            hops.push(Hop { name: w[0].1.to_owned(), input: w[0].0, output: Some(w[1].0) });
        }
        let last = chain.last().expect("a chain has a topic").0;
        hops.push(Hop { name: "probe".into(), input: last, output: None });
        let n = hops.len();
        Tracker {
            hops,
            rate_hz,
            first: chain[0].0,
            last,
            published: HashMap::new(),
            waiting: Vec::new(),
            newest: 0,
            pushes: 0,
            hop_latency: vec![Distribution::new(); n],
            end_to_end: Distribution::new(),
            beyond_delay: Distribution::new(),
            beyond_waiting: Vec::new(),
            seq: chain.iter().map(|(t, _)| (*t, SeqCheck::from_start())).collect(),
            lost: chain.iter().map(|(t, _)| (*t, 0)).collect(),
            algorithmic_delay_samples: 0,
            ended: Vec::new(),
            unconfirmed: Vec::new(),
            source_first: None,
            source_newest: i64::MIN,
            before_source: vec![0; n],
            expired: vec![0; n],
        }
    }

    pub fn hops(&self) -> &[Hop] {
        &self.hops
    }

    /// Whether every topic has delivered its end of stream.
    pub fn all_ended(&self) -> bool {
        self.ended.len() == self.seq.len()
    }

    /// The number of the sample at sim time `t_ns` (the source's `round(k / rate)` inverted).
    fn sample_number(&self, t_ns: i64) -> i64 {
        (t_ns as f64 * self.rate_hz / 1e9).round() as i64
    }

    /// The hop latency of an output (hop `i`, sample number `k`) if its inputs are known:
    /// measured from the input that completed it (`k` plus the delay the stage added).
    fn resolve(&mut self, i: usize, k: i64, publish: u64, delay: u32) -> bool {
        let input = self.hops[i].input;
        let Some(&(_, in_delay)) = self.published.get(&(input, k)) else { return false };
        let added = delay.saturating_sub(in_delay);
        let Some(&(in_pub, _)) = self.published.get(&(input, k + i64::from(added))) else {
            return false;
        };
        self.record_hop(i, k + i64::from(delay), publish as i64 - in_pub as i64);
        true
    }

    /// Records a latency of hop `i` for an output that source sample `completed_by` completed,
    /// once the source has reached that sample: the outputs a block stage flushed at the end of
    /// the stream, completed by no source sample, are a burst, not a hop's latency in real time
    /// (their own stage's hop leaves them out for want of a completing input, and so do the
    /// hops after it). An output from before the source's first sample (a stage's initial
    /// state, published as the stage starts) is left out too: its delivery to the probe
    /// measures how long the probe took to start draining (11–30 ms at the best placement),
    /// not the chain.
    fn record_hop(&mut self, i: usize, completed_by: i64, latency_ns: i64) {
        if self.first == self.last {
            self.hop_latency[i].record(latency_ns);
            return;
        }
        match self.source_first {
            Some(first) if completed_by <= self.source_newest => {
                settle(first, completed_by, latency_ns, &mut self.hop_latency[i], &mut self.before_source[i]);
            }
            _ => self.unconfirmed.push((i, completed_by, latency_ns)),
        }
    }

    /// Outputs of hop `i` left out so far: those a block stage flushed at the end of the stream
    /// (their completing source sample never came), a stage's initial state (no input: in its
    /// own hop and the probe's), and any whose input is still to come or was lost.
    pub fn left_out(&self, i: usize) -> u64 {
        let pending = self.unconfirmed.iter().filter(|u| u.0 == i).count()
            + self.waiting.iter().filter(|w| w.0 == i).count();
        self.expired[i] + self.before_source[i] + pending as u64
    }

    /// The time beyond the algorithmic delay of a sample of the last topic received at
    /// `recv_ns`, if the source's publish of the input that completed it (sample number
    /// `completed_by`) is known.
    fn resolve_beyond(&mut self, completed_by: i64, recv_ns: u64) -> bool {
        if self.first == self.last {
            // A chain of one topic: nothing to measure from (and nothing to wait for).
            return true;
        }
        let Some(&(published, _)) = self.published.get(&(self.first, completed_by)) else { return false };
        self.beyond_delay.record(recv_ns as i64 - published as i64);
        true
    }

    /// A sample of `topic` with header `h`, received by the probe at `recv_ns`.
    pub fn push(&mut self, topic: Topic, h: &SampleHeader, recv_ns: u64) {
        if let Some(c) = self.seq.get_mut(&topic) {
            let lost = self.lost.get_mut(&topic).expect("every checked topic has a count");
            match c.check_lenient(h.seq) {
                Ok(missed) => *lost += missed,
                Err(_) => *lost += 1,
            }
        }
        if h.is_end_of_stream() {
            self.ended.push(topic);
            return;
        }
        let k = self.sample_number(h.sim_time_ns);
        if let Some(i) = self.hops.iter().position(|hop| hop.output == Some(topic))
            && !self.resolve(i, k, h.publish_mono_ns, h.delay_samples)
        {
            self.waiting.push((i, k, h.publish_mono_ns, h.delay_samples));
        }
        if topic == self.last {
            let probe = self.hops.len() - 1;
            let completed_by = k + i64::from(h.delay_samples);
            self.record_hop(probe, completed_by, recv_ns as i64 - h.publish_mono_ns as i64);
            if h.origin_mono_ns > 0 {
                self.end_to_end.record(recv_ns as i64 - h.origin_mono_ns as i64);
            }
            if !self.resolve_beyond(completed_by, recv_ns) {
                self.beyond_waiting.push((completed_by, recv_ns));
            }
            self.algorithmic_delay_samples = self.algorithmic_delay_samples.max(h.delay_samples);
        } else {
            self.published.insert((topic, k), (h.publish_mono_ns, h.delay_samples));
            if topic == self.first {
                self.source_newest = self.source_newest.max(k);
                // The source's first sample number, from any of its samples (its sequence
                // numbers start at 0): a lost first sample does not move it.
                let first = *self.source_first.get_or_insert(k - h.seq as i64);
                let newest = self.source_newest;
                let (hist, before) = (&mut self.hop_latency, &mut self.before_source);
                self.unconfirmed.retain(|&(i, completed_by, ns)| {
                    let keep = completed_by > newest;
                    if !keep {
                        settle(first, completed_by, ns, &mut hist[i], &mut before[i]);
                    }
                    keep
                });
                if !self.beyond_waiting.is_empty() {
                    let waiting = std::mem::take(&mut self.beyond_waiting);
                    for w in waiting {
                        if !self.resolve_beyond(w.0, w.1) {
                            self.beyond_waiting.push(w);
                        }
                    }
                }
            }
            // Outputs that were waiting for this input.
            if self.waiting.iter().any(|w| self.hops[w.0].input == topic) {
                let waiting = std::mem::take(&mut self.waiting);
                for w in waiting {
                    if !self.resolve(w.0, w.1, w.2, w.3) {
                        self.waiting.push(w);
                    }
                }
            }
        }
        self.newest = self.newest.max(k);
        self.pushes += 1;
        if self.pushes.is_multiple_of(4096) {
            let horizon = self.newest - (KEEP_S * self.rate_hz).ceil() as i64;
            self.published.retain(|&(_, k), _| k >= horizon);
            let expired = &mut self.expired;
            self.waiting.retain(|w| {
                let keep = w.1 >= horizon;
                expired[w.0] += u64::from(!keep);
                keep
            });
            self.unconfirmed.retain(|u| {
                let keep = u.1 >= horizon;
                expired[u.0] += u64::from(!keep);
                keep
            });
            self.beyond_waiting.retain(|w| w.0 >= horizon);
        }
    }

    pub fn hop_latency(&self, i: usize) -> &Distribution {
        &self.hop_latency[i]
    }

    pub fn end_to_end(&self) -> &Distribution {
        &self.end_to_end
    }

    /// End to end from the source's publish of the input that completed each output.
    pub fn beyond_delay(&self) -> &Distribution {
        &self.beyond_delay
    }
}

/// Pacing of a real-time source: when each sample went out against its deadline.
#[derive(Debug, Clone)]
pub struct Pacing {
    period_ns: i64,
    lateness: Distribution,
    first_pub: Option<u64>,
    last_pub: u64,
    published: u64,
    /// Samples published one period or more after their deadline.
    pub misses: u64,
    /// The largest lateness, ns.
    pub worst_ns: i64,
}

impl Pacing {
    /// A source that publishes one sample every `period_ns` (of wall time).
    pub fn new(period_ns: i64) -> Pacing {
        Pacing {
            period_ns,
            lateness: Distribution::new(),
            first_pub: None,
            last_pub: 0,
            published: 0,
            misses: 0,
            worst_ns: 0,
        }
    }

    /// A sample due at `deadline_ns` went out at `published_ns`.
    pub fn record(&mut self, deadline_ns: u64, published_ns: u64) {
        let late = published_ns as i64 - deadline_ns as i64;
        self.lateness.record(late);
        self.worst_ns = self.worst_ns.max(late);
        if late >= self.period_ns {
            self.misses += 1;
        }
        self.first_pub.get_or_insert(published_ns);
        self.last_pub = published_ns;
        self.published += 1;
    }

    /// Mean time between publications minus the period, ns: drift of the schedule.
    pub fn mean_period_error_ns(&self) -> f64 {
        match self.first_pub {
            Some(first) if self.published > 1 => {
                (self.last_pub - first) as f64 / (self.published - 1) as f64 - self.period_ns as f64
            }
            _ => 0.0,
        }
    }

    pub fn published(&self) -> u64 {
        self.published
    }

    /// Lateness against the deadline (the pacing jitter), µs.
    pub fn lateness(&self) -> &Distribution {
        &self.lateness
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn h(seq: u64, t: i64, origin: u64, publish: u64, delay: u32) -> SampleHeader {
        SampleHeader {
            seq,
            sim_time_ns: t,
            origin_mono_ns: origin,
            publish_mono_ns: publish,
            flags: 0,
            delay_samples: delay,
        }
    }

    #[test]
    fn hops_and_end_to_end_come_from_the_stamps() {
        // truth publishes imu/ideal at 1000 + k·1e6 ns; imu adds 10 µs, ins 20 µs; the probe
        // receives nav 5 µs after ins published it.
        let mut t =
            Tracker::new(&[(Topic::IMU_IDEAL, "imu"), (Topic::IMU_RAW, "ins"), (Topic::NAV, "")], 1000.0);
        for k in 0..100u64 {
            let (time, p0) = (k as i64 * 1_000_000, 1000 + k * 1_000_000);
            t.push(Topic::IMU_IDEAL, &h(k, time, p0, p0, 0), p0 + 3_000);
            t.push(Topic::IMU_RAW, &h(k, time, p0, p0 + 10_000, 0), p0 + 12_000);
            t.push(Topic::NAV, &h(k, time, p0, p0 + 30_000, 0), p0 + 35_000);
        }
        let s: Vec<_> = (0..3).map(|i| t.hop_latency(i).summary()).collect();
        assert_eq!(t.hops()[0].name, "imu");
        assert!((s[0].p50_us - 10.0).abs() < 0.01 && (s[0].max_us - 10.0).abs() < 0.01, "{:?}", s[0]);
        assert!((s[1].p50_us - 20.0).abs() < 0.02, "{:?}", s[1]);
        assert!((s[2].p99_us - 5.0).abs() < 0.01, "{:?}", s[2]);
        assert!((t.end_to_end().summary().p50_us - 35.0).abs() < 0.05);
        assert_eq!(s[0].count, 100);
        assert!(t.lost.values().all(|&n| n == 0));
    }

    #[test]
    fn a_block_stage_is_measured_from_the_input_that_completed_its_output() {
        // denoise emits the output for time t when input t + 3 periods has arrived, 7 µs later.
        let period = 1_000_000;
        let mut t =
            Tracker::new(&[(Topic::IMU_RAW, "denoise"), (Topic::IMU_CLEAN, "ins"), (Topic::NAV, "")], 1000.0);
        let pub_in = |k: i64| 500 + k as u64 * 1_000_000;
        for k in 0..50i64 {
            t.push(Topic::IMU_RAW, &h(k as u64, k * period, pub_in(k), pub_in(k), 0), pub_in(k));
            if k >= 3 {
                let out_t = (k - 3) * period;
                t.push(Topic::IMU_CLEAN, &h((k - 3) as u64, out_t, pub_in(k - 3), pub_in(k) + 7_000, 3), 0);
            }
        }
        let s = t.hop_latency(0).summary();
        assert_eq!(s.count, 47);
        assert!((s.p50_us - 7.0).abs() < 0.01 && (s.max_us - 7.0).abs() < 0.01, "{s:?}");
    }

    #[test]
    fn end_to_end_beyond_the_delay_starts_at_the_completing_input() {
        // denoise emits the output for t when raw t + 3 periods arrives, 7 µs after truth
        // published it; ins takes 5 µs, the probe gets nav 2 µs later: 14 µs beyond the delay.
        // Truth publishes sample 20 (and with it the origin of 17's output) 400 µs late, and the
        // probe reads each input only after the nav sample it completed.
        let period = 1_000_000;
        let chain = [(Topic::IMU_RAW, "denoise"), (Topic::IMU_CLEAN, "ins"), (Topic::NAV, "")];
        let mut t = Tracker::new(&chain, 1000.0);
        let origin = |k: i64| 500 + k as u64 * 1_000_000 + if k == 20 { 400_000 } else { 0 };
        for k in 0..50i64 {
            if k >= 3 {
                let (out_t, done) = ((k - 3) * period, origin(k));
                let nav = h((k - 3) as u64, out_t, origin(k - 3), done + 12_000, 3);
                t.push(Topic::NAV, &nav, done + 14_000);
            }
            t.push(Topic::IMU_RAW, &h(k as u64, k * period, origin(k), origin(k), 0), origin(k) + 1_000);
        }
        let b = t.beyond_delay().summary();
        assert_eq!(b.count, 47);
        assert!((b.min_us - 14.0).abs() < 0.01 && (b.max_us - 14.0).abs() < 0.01, "{b:?}");
        let e = t.end_to_end().summary();
        assert!((e.max_us - 3414.0).abs() < 3.0, "the late input is in end to end: {e:?}");
    }

    #[test]
    fn outputs_flushed_at_the_end_of_the_stream_are_left_out_of_every_hop() {
        // denoise emits the output for t when raw t + 3 periods arrives; at the end of the
        // stream (50 samples) it flushes the last 3 at once, and ins takes 800 µs for them.
        let period = 1_000_000;
        let chain = [(Topic::IMU_RAW, "denoise"), (Topic::IMU_CLEAN, "ins"), (Topic::NAV, "")];
        let mut t = Tracker::new(&chain, 1000.0);
        let pub_in = |k: i64| 500 + k as u64 * 1_000_000;
        let outputs = |t: &mut Tracker, k: i64, done: u64, ins_ns: u64| {
            t.push(
                Topic::NAV,
                &h(k as u64, k * period, pub_in(k), done + 7_000 + ins_ns, 3),
                done + 9_000 + ins_ns,
            );
            t.push(Topic::IMU_CLEAN, &h(k as u64, k * period, pub_in(k), done + 7_000, 3), done + 10_000);
        };
        for k in 0..50i64 {
            if k >= 3 {
                outputs(&mut t, k - 3, pub_in(k), 5_000);
            }
            t.push(Topic::IMU_RAW, &h(k as u64, k * period, pub_in(k), pub_in(k), 0), pub_in(k) + 11_000);
        }
        for k in 47..50 {
            outputs(&mut t, k, pub_in(50), 800_000);
        }
        let s: Vec<_> = (0..3).map(|i| t.hop_latency(i).summary()).collect();
        assert_eq!(s.iter().map(|s| s.count).collect::<Vec<_>>(), [47, 47, 47]);
        assert!((s[1].max_us - 5.0).abs() < 0.01, "the flushed burst is not in the ins hop: {:?}", s[1]);
        assert!((s[2].max_us - 2.0).abs() < 0.01, "nor in the probe's: {:?}", s[2]);
        assert_eq!((0..3).map(|i| t.left_out(i)).collect::<Vec<_>>(), [3, 3, 3]);
        assert_eq!(t.end_to_end().summary().count, 50, "end to end counts every output");
    }

    /// ins over ten source samples from sample `first` (seq 0), of which the probe misses
    /// sample `lost`; the nav outputs come after every source sample.
    fn ins_missing_a_source_sample(first: u64, lost: u64) -> Tracker {
        let mut t = Tracker::new(&[(Topic::IMU_IDEAL, "ins"), (Topic::NAV, "")], 1000.0);
        let p0 = |k: u64| 1000 + k * 1_000_000;
        for k in (first..first + 10).filter(|&k| k != lost) {
            t.push(Topic::IMU_IDEAL, &h(k - first, k as i64 * 1_000_000, p0(k), p0(k), 0), p0(k) + 1_000);
        }
        for k in first..first + 10 {
            t.push(Topic::NAV, &h(k, k as i64 * 1_000_000, p0(k), p0(k) + 4_000, 0), p0(k) + 6_000);
        }
        t
    }

    #[test]
    fn an_output_of_a_lost_source_sample_is_still_delivered_to_the_probe() {
        let t = ins_missing_a_source_sample(0, 5);
        assert_eq!(t.lost[&Topic::IMU_IDEAL], 1);
        // ins's hop of sample 5 has no input to be measured from; its delivery to the probe does.
        assert_eq!([t.hop_latency(0).summary().count, t.hop_latency(1).summary().count], [9, 10]);
        assert_eq!([t.left_out(0), t.left_out(1)], [1, 0]);
    }

    #[test]
    fn an_output_no_input_completed_stays_left_out_past_the_horizon() {
        // ins's initial state (sample 0, which no IMU sample completed), then 15 s at 1 kHz: the
        // stamps older than 10 s are dropped on the way, the count of what was left out is not.
        let mut t = Tracker::new(&[(Topic::IMU_IDEAL, "ins"), (Topic::NAV, "")], 1000.0);
        t.push(Topic::NAV, &h(0, 0, 0, 1000, 0), 2000);
        for k in 1..=15_000u64 {
            let (time, p0) = (k as i64 * 1_000_000, 1000 + k * 1_000_000);
            t.push(Topic::IMU_IDEAL, &h(k - 1, time, p0, p0, 0), p0 + 1_000);
            t.push(Topic::NAV, &h(k, time, p0, p0 + 4_000, 0), p0 + 6_000);
        }
        // (Nor is its delivery to the probe: it came before the source's first sample.)
        assert_eq!([t.hop_latency(0).summary().count, t.hop_latency(1).summary().count], [15_000, 15_000]);
        assert_eq!([t.left_out(0), t.left_out(1)], [1, 1]);
        assert!(t.waiting.is_empty(), "dropped past the horizon");
    }

    #[test]
    fn outputs_of_a_lost_first_source_sample_are_still_delivered_to_the_probe() {
        // The probe misses the source's first sample (seq 0 at sample 1); ins's output for it
        // was completed by it, not before the stream.
        let t = ins_missing_a_source_sample(1, 1);
        assert_eq!(t.lost[&Topic::IMU_IDEAL], 1);
        assert_eq!([t.hop_latency(0).summary().count, t.hop_latency(1).summary().count], [9, 10]);
        assert_eq!([t.left_out(0), t.left_out(1)], [1, 0]);
    }

    #[test]
    fn an_initial_state_the_probe_drains_late_is_left_out_of_its_delivery() {
        // ins publishes its initial state as it starts; the probe starts draining 30 ms later,
        // after the source's first samples: that wait is the probe's start, not a delivery.
        let mut t = Tracker::new(&[(Topic::IMU_IDEAL, "ins"), (Topic::NAV, "")], 1000.0);
        for k in 1..=20u64 {
            let (time, p0) = (k as i64 * 1_000_000, 30_000_000 + k * 1_000_000);
            t.push(Topic::IMU_IDEAL, &h(k - 1, time, p0, p0, 0), p0 + 1_000);
            if k == 2 {
                t.push(Topic::NAV, &h(0, 0, 0, 1000, 0), p0 + 2_000);
            }
            t.push(Topic::NAV, &h(k, time, p0, p0 + 4_000, 0), p0 + 6_000);
        }
        let probe = t.hop_latency(1).summary();
        assert_eq!((probe.count, t.left_out(1)), (20, 1));
        assert!((probe.max_us - 2.0).abs() < 0.01, "the 32 ms wait is not a delivery: {probe:?}");
    }

    #[test]
    fn a_period_of_no_whole_ns_is_followed_by_sample_number() {
        // 150 Hz: the source rounds each time to the ns, so t + 3 · period misses t + 3 samples.
        let time = |k: i64| (k as f64 * 1e9 / 150.0).round() as i64;
        let origin = |k: i64| 500 + time(k) as u64;
        let chain = [(Topic::IMU_RAW, "denoise"), (Topic::IMU_CLEAN, "ins"), (Topic::NAV, "")];
        let mut t = Tracker::new(&chain, 150.0);
        for k in 0..50i64 {
            t.push(Topic::IMU_RAW, &h(k as u64, time(k), origin(k), origin(k), 0), origin(k) + 1_000);
            if k >= 3 {
                let clean = h((k - 3) as u64, time(k - 3), origin(k - 3), origin(k) + 7_000, 3);
                t.push(Topic::IMU_CLEAN, &clean, origin(k) + 8_000);
                let nav = h((k - 3) as u64, time(k - 3), origin(k - 3), origin(k) + 12_000, 3);
                t.push(Topic::NAV, &nav, origin(k) + 14_000);
            }
        }
        let denoise = t.hop_latency(0).summary();
        assert_eq!(denoise.count, 47);
        assert!((denoise.max_us - 7.0).abs() < 0.01, "{denoise:?}");
        let b = t.beyond_delay().summary();
        assert_eq!(b.count, 47);
        assert!((b.max_us - 14.0).abs() < 0.01, "{b:?}");
    }

    #[test]
    fn outputs_received_before_their_inputs_are_measured_too() {
        let mut t = Tracker::new(&[(Topic::IMU_IDEAL, "ins"), (Topic::NAV, "")], 1000.0);
        for k in 0..10u64 {
            let (time, p0) = (k as i64 * 1_000_000, 1000 + k * 1_000_000);
            t.push(Topic::NAV, &h(k, time, p0, p0 + 4_000, 0), p0 + 6_000);
            t.push(Topic::IMU_IDEAL, &h(k, time, p0, p0, 0), p0 + 1_000);
        }
        let s = t.hop_latency(0).summary();
        assert_eq!(s.count, 10);
        assert!((s.p50_us - 4.0).abs() < 0.01, "{s:?}");
    }

    #[test]
    fn a_merged_distribution_has_the_values_of_both() {
        let (mut a, mut b) = (Distribution::new(), Distribution::new());
        (1..=100).for_each(|k| a.record(k * 1_000));
        (101..=300).for_each(|k| b.record(k * 1_000));
        let m = a.merged(&b).summary();
        assert_eq!(m.count, 300);
        // (3 significant digits: 300 µs is kept as 300.031 µs.)
        assert_eq!(m.min_us, 1.0);
        assert!((m.max_us - 300.0).abs() <= 0.1, "{m:?}");
        assert!((m.p50_us - 150.0).abs() <= 0.1, "{m:?}");
        assert!((m.mean_us - 150.5).abs() <= 0.1, "{m:?}");
        assert_eq!(a.summary().count, 100, "the parts are unchanged");
    }

    #[test]
    fn gaps_in_a_stream_are_counted_as_lost() {
        let mut t = Tracker::new(&[(Topic::IMU_IDEAL, "ins"), (Topic::NAV, "")], 1000.0);
        for k in [0u64, 1, 2, 5, 6] {
            t.push(Topic::IMU_IDEAL, &h(k, k as i64, 1, 1, 0), 2);
        }
        assert_eq!(t.lost[&Topic::IMU_IDEAL], 2);
    }

    #[test]
    fn pacing_counts_late_samples_and_measures_the_period() {
        let mut p = Pacing::new(1_000_000);
        for k in 0..1000u64 {
            let deadline = 10_000_000 + k * 1_000_000;
            // 2 µs late, except sample 500: 1.5 periods late.
            let late = if k == 500 { 1_500_000 } else { 2_000 };
            p.record(deadline, deadline + late);
        }
        assert_eq!(p.misses, 1);
        assert_eq!(p.published(), 1000);
        assert!(p.mean_period_error_ns().abs() < 1e-6, "{}", p.mean_period_error_ns());
        assert!((p.lateness().summary().p50_us - 2.0).abs() < 0.01);
        assert_eq!(p.worst_ns, 1_500_000);
    }
}
