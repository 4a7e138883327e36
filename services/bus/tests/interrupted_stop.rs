//! A termination signal that interrupts the opening of a topic ends it with `BusError::Stopped`
//! rather than a retry (its own test binary: a stop request is latched for the whole process).

mod support;

use strapsim_bus::{BusError, chain_port, interrupted_retries, stop_signal};
use strapsim_protocol::{ImuSample, Topic};
use support::{Signaller, chain, opening_of_a_topic_being_created, thread_id};

#[test]
fn a_sigterm_that_interrupts_opening_a_topic_stops_without_a_retry() {
    let run = format!("test-interrupted-stop-{}", std::process::id());
    let (_creator, _publisher, opener, being_created) = opening_of_a_topic_being_created(&run, libc::SIGTERM);
    let before = interrupted_retries();
    // SIGTERM whenever the opener sleeps, until it returns: one that lands in a sleep iceoryx2
    // does not report (it has a few) stops nothing by itself; the service stays "being created".
    let signaller = Signaller::start(thread_id(), libc::SIGTERM, || false, being_created);
    let subscriber = opener.subscriber::<ImuSample>(Topic::IMU_RAW, &chain_port("test"));
    let sent = signaller.stop();
    match subscriber {
        Err(BusError::Stopped) => {}
        Err(e) => panic!("after {sent} SIGTERM: {}", chain(&e)),
        Ok(_) => panic!("opened after {sent} SIGTERM"),
    }
    assert_eq!(stop_signal(), Some(libc::SIGTERM));
    assert_eq!(interrupted_retries(), before, "an interrupted call was retried after the stop");
}
