//! iceoryx2 0.10 handles SIGCONT without `SA_RESTART`, so a stage that is stopped and continued
//! while it opens a topic another process is still creating sees the open fail with `Interrupt`.
//! The bus makes such a call again: the topic opens once its creator is done.

mod support;

use strapsim_bus::{chain_port, interrupted_retries};
use strapsim_protocol::{ImuSample, Topic};
use support::{Signaller, chain, opening_of_a_topic_being_created, thread_id};

#[test]
fn a_subscriber_whose_topic_opening_is_interrupted_by_sigcont_is_created_once_the_topic_is_ready() {
    let run = format!("test-interrupted-{}", std::process::id());
    let (_creator, _publisher, opener, being_created) = opening_of_a_topic_being_created(&run, libc::SIGCONT);
    // Three interrupted opens, then the creator is done.
    const INTERRUPTS: u64 = 3;
    let before = interrupted_retries();
    let signaller = Signaller::start(
        thread_id(),
        libc::SIGCONT,
        move || interrupted_retries() >= before + INTERRUPTS,
        being_created,
    );
    let subscriber = opener.subscriber::<ImuSample>(Topic::IMU_RAW, &chain_port("test"));
    let sent = signaller.stop();
    let retried = interrupted_retries() - before;
    if let Err(e) = &subscriber {
        panic!("after {sent} SIGCONT: {}", chain(e));
    }
    assert!(retried >= INTERRUPTS, "{retried} interrupted call(s) retried, {sent} SIGCONT sent");
}
