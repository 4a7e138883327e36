//! A publisher that ends normally exits right after its end-of-stream marker, often before a
//! slow consumer has read its buffer: the subscriber must still drain it all, and the liveness
//! check must not report the publisher gone while its samples remain, nor once its stream ended.

use strapsim_bus::{Bus, BusError, chain_port};
use strapsim_protocol::{ImuSample, SampleHeader, Topic};

fn publish(bus: &Bus, n: u64, end: bool) -> strapsim_bus::Subscriber<ImuSample> {
    let mut publisher = bus.publisher::<ImuSample>(Topic::IMU_IDEAL, 4).unwrap();
    let sub = bus.subscriber::<ImuSample>(Topic::IMU_IDEAL, &chain_port("test")).unwrap();
    publisher.wait_for_subscribers(1, Some(std::time::Duration::from_secs(10))).unwrap();
    for k in 0..n {
        let header = SampleHeader::new(k, (k as i64 + 1) * 10_000_000);
        publisher
            .send(ImuSample { header, gyro_rad_s: [0.0; 3], accel_m_s2: [0.0; 3], temperature_c: 25.0 })
            .unwrap();
    }
    if end {
        publisher.end_of_stream(n, n as i64 * 10_000_000).unwrap();
    }
    publisher.flush().unwrap();
    drop(publisher);
    assert_eq!(sub.publishers(), 0);
    sub
}

fn drain(sub: &strapsim_bus::Subscriber<ImuSample>) -> (u64, bool, Vec<u64>) {
    let mut seqs = Vec::new();
    let (n, ended) = sub
        .drain(|s| -> Result<bool, BusError> {
            seqs.push(s.header.seq);
            Ok(s.header.is_end_of_stream())
        })
        .unwrap();
    (n, ended, seqs)
}

#[test]
fn samples_left_by_a_departed_publisher_are_drained_before_it_counts_as_gone() {
    let run = format!("test-upstream-{}", std::process::id());
    let bus = Bus::new(&run, "test-upstream").unwrap();
    let sub = publish(&bus, 100, true);
    assert!(sub.check_upstream().is_ok(), "reported gone with 101 samples in the buffer");
    let (n, ended, seqs) = drain(&sub);
    assert_eq!((n, ended), (101, true));
    assert_eq!(seqs, (0..=100).collect::<Vec<_>>());
    // The stream ended: a publisher that has left is not an error.
    assert!(sub.check_upstream().is_ok());
}

#[test]
fn a_publisher_that_left_without_an_end_of_stream_is_gone_once_its_samples_are_read() {
    let run = format!("test-upstream-gone-{}", std::process::id());
    let bus = Bus::new(&run, "test-upstream").unwrap();
    let sub = publish(&bus, 50, false);
    assert!(sub.check_upstream().is_ok(), "reported gone with 50 samples in the buffer");
    let (n, ended, _) = drain(&sub);
    assert_eq!((n, ended), (50, false));
    assert!(matches!(sub.check_upstream(), Err(BusError::UpstreamGone { last_seq: Some(49), .. })));
}
