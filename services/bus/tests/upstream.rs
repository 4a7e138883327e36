//! A publisher that ends normally exits right after its end-of-stream marker, often before a
//! slow consumer has read its buffer: the subscriber must still drain it all, and the liveness
//! check must not report the publisher gone while its samples remain.

use strapsim_bus::{Bus, BusError, chain_port};
use strapsim_protocol::{ImuSample, SampleHeader, Topic};

#[test]
fn samples_left_by_a_departed_publisher_are_drained_before_it_counts_as_gone() {
    let run = format!("test-upstream-{}", std::process::id());
    let bus = Bus::new(&run, "test-upstream").unwrap();
    let mut publisher = bus.publisher::<ImuSample>(Topic::ImuIdeal, 4).unwrap();
    let sub = bus.subscriber::<ImuSample>(Topic::ImuIdeal, &chain_port("test")).unwrap();
    publisher.wait_for_subscribers(1, Some(std::time::Duration::from_secs(10))).unwrap();
    for k in 0..100u64 {
        let header = SampleHeader::new(k, (k as i64 + 1) * 10_000_000);
        publisher
            .send(ImuSample { header, gyro_rad_s: [0.0; 3], accel_m_s2: [0.0; 3], temperature_c: 25.0 })
            .unwrap();
    }
    publisher.end_of_stream(100, 1_000_000_000).unwrap();
    drop(publisher);

    assert_eq!(sub.publishers(), 0);
    assert!(sub.check_upstream().is_ok(), "reported gone with 101 samples in the buffer");
    let mut seqs = Vec::new();
    let (n, ended) = sub
        .drain(|s| -> Result<bool, BusError> {
            seqs.push(s.header.seq);
            Ok(s.header.is_end_of_stream())
        })
        .unwrap();
    assert_eq!((n, ended), (101, true));
    assert_eq!(seqs, (0..=100).collect::<Vec<_>>());
    // Nothing left: now a departed publisher is gone.
    assert!(matches!(sub.check_upstream(), Err(BusError::UpstreamGone { last_seq: Some(100), .. })));
}
