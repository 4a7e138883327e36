//! A subscriber that waits for a topic's first publisher can be told to give up (a launcher
//! whose publisher process ended first), instead of waiting until a termination signal.

use strapsim_bus::{Bus, BusError, chain_port};
use strapsim_protocol::Topic;

#[test]
fn a_wait_for_a_publisher_that_never_comes_ends_with_the_reason() {
    let run = format!("test-no-publisher-{}", std::process::id());
    let bus = Bus::new(&run, "test-no-publisher").unwrap();
    let mut polls = 0;
    let mut give_up = || {
        polls += 1;
        (polls == 3).then(|| "the publisher process exited first, exit status: 1".to_owned())
    };
    let e = bus.inlet_while(Topic::IMU_IDEAL, &chain_port("test"), true, &mut give_up).unwrap_err();
    assert!(matches!(e, BusError::NoPublisher { topic: Topic::IMU_IDEAL, .. }), "{e:?}");
    assert_eq!(
        e.to_string(),
        "topic imu/ideal: no publisher came (the publisher process exited first, exit status: 1)"
    );
    assert_eq!(polls, 3, "asked once per poll until it gave up");
}
