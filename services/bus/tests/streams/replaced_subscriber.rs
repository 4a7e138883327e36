//! A consumer that leaves and another that joins between two sends leave the number of a
//! topic's subscribers as it was (easily, on a 1 Hz topic). The publisher must still learn the
//! newcomer's policy: a lossless one that stops reading holds the publisher up and, past the
//! stall limit, fails it naming the port, instead of losing samples unseen as for a consumer it
//! never heard of.

use std::time::Duration;

use strapsim_bus::{Bus, BusError, SUBSCRIBER_BUFFER};
use strapsim_protocol::{ImuSample, SampleHeader, Topic};

fn sample(k: u64) -> ImuSample {
    let header = SampleHeader::new(k, (k as i64 + 1) * 10_000_000);
    ImuSample { header, gyro_rad_s: [0.0; 3], accel_m_s2: [0.0; 3], temperature_c: 25.0 }
}

#[test]
fn a_lossless_consumer_that_replaces_a_tap_between_two_sends_is_waited_for() {
    let run = format!("test-replaced-subscriber-{}", std::process::id());
    let mut bus = Bus::new(&run, "test-replaced").unwrap();
    bus.set_stall_timeout(Duration::from_millis(300));
    let mut publisher = bus.publisher::<ImuSample>(Topic::IMU_RAW, 1).unwrap();
    let tap = bus.subscriber::<ImuSample>(Topic::IMU_RAW, "tap-before").unwrap();
    publisher.send(sample(0)).unwrap();
    drop(tap);
    let _lossless = bus.subscriber::<ImuSample>(Topic::IMU_RAW, "lossless/after").unwrap();
    // It never reads: the send after its buffer is full waits for it, then fails.
    let failed = (1..=SUBSCRIBER_BUFFER as u64 + 1).find_map(|k| publisher.send(sample(k)).err());
    match failed {
        Some(BusError::Stalled { stall, .. }) => assert_eq!(stall.port_name, "lossless/after"),
        other => panic!("expected the lossless consumer to stall the publisher, got {other:?}"),
    }
    let seen: Vec<String> = publisher.receivers().iter().map(|r| r.port_name.clone()).collect();
    assert_eq!(seen, ["lossless/after", "tap-before"]);
}
