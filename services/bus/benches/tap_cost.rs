//! What a tap that never reads costs a publisher: ns per `send` (blocks of [`BLOCK`] samples) to
//! one lossless subscriber that keeps up, with and without a second subscriber (a tap) whose buffer stays full, every sample
//! of it dropped by the backpressure handler. One process, one thread: the lossless subscriber
//! is drained after every send. Prints medians of 5 rounds.

use std::time::Instant;

use strapsim_bus::{BLOCK, Bus, BusError, SUBSCRIBER_BUFFER, chain_port};
use strapsim_protocol::{ImuSample, SampleHeader, Topic};

fn round(with_tap: bool, n: u64, k: usize) -> f64 {
    let run = format!("bench-tap-cost-{}-{k}-{with_tap}", std::process::id());
    let bus = Bus::new(&run, "bench").unwrap();
    let mut p = bus.publisher::<ImuSample>(Topic::IMU_IDEAL, 128).unwrap();
    let sub = bus.subscriber::<ImuSample>(Topic::IMU_IDEAL, &chain_port("bench")).unwrap();
    let _tap = with_tap.then(|| bus.quiet_subscriber::<ImuSample>(Topic::IMU_IDEAL, "tap").unwrap());
    p.wait_for_subscribers(1, None).unwrap();
    let start = Instant::now();
    for s in 0..n {
        p.send(ImuSample { header: SampleHeader::new(s, s as i64), ..Default::default() }).unwrap();
        if s % 64 == 63 {
            sub.drain(|_| Ok::<_, BusError>(false)).unwrap();
        }
    }
    let ns = start.elapsed().as_nanos() as f64 / n as f64;
    let dropped: u64 = p.receivers().iter().map(|r| r.dropped).sum();
    // The tap's buffer holds its first SUBSCRIBER_BUFFER blocks; every later block is dropped.
    assert_eq!(dropped, if with_tap { n - (SUBSCRIBER_BUFFER * BLOCK) as u64 } else { 0 });
    ns
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let n = 1_000_000;
    let (mut plain, mut tapped) = (Vec::new(), Vec::new());
    for k in 0..5 {
        plain.push(round(false, n, k));
        tapped.push(round(true, n, k));
    }
    let (p, t) = (median(plain), median(tapped));
    println!(
        "send + drain, {n} ImuSamples: {p:.0} ns/sample without a tap, {t:.0} ns/sample with a full tap ({:+.0} ns per dropped sample, {:+.0} ns per dropped block of {BLOCK})",
        t - p,
        (t - p) * BLOCK as f64
    );
}
