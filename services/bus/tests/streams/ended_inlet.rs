//! A sink keeps the listener of a topic whose stream has ended in its waitset. A publisher
//! notifies after it sends, so its last wake-up can arrive after the sink has already read the
//! end of stream (it drains what is there, not what it was told about). That wake-up must be
//! consumed like any other: left pending, it would wake every later wait at once and the sink
//! would spin at 100 % CPU until its other topics end (seen with the recorder of a run that a
//! lossless bridge held at the start).

use std::cell::Cell;
use std::time::Duration;

use strapsim_bus::{
    BlockSinkEvent, Bus, BusError, Flow, SinkOptions, WaitStrategy, chain_port, run_block_sink,
};
use strapsim_protocol::{ImuSample, Sample, SampleHeader, Topic};

#[test]
fn a_wake_up_that_comes_after_the_end_of_stream_is_consumed() {
    let run = format!("test-ended-inlet-{}", std::process::id());
    let bus = Bus::new(&run, "test-ended-inlet").unwrap();
    // Notifying every 1000 samples: sending alone leaves the samples unannounced.
    let mut ended = bus.publisher::<ImuSample>(Topic::IMU_IDEAL, 1000).unwrap();
    let mut open = bus.publisher::<ImuSample>(Topic::IMU_RAW, 1).unwrap();
    let inlets = [
        bus.inlet(Topic::IMU_IDEAL, &chain_port("test"), true).unwrap(),
        bus.inlet(Topic::IMU_RAW, &chain_port("test"), true).unwrap(),
    ];
    for p in [&ended, &open] {
        p.wait_for_subscribers(1, Some(Duration::from_secs(10))).unwrap();
    }
    // The end of stream is in the buffer, its notification not yet sent.
    ended.send(ImuSample::end_of_stream(0, 0)).unwrap();
    let header = SampleHeader::new(0, 10_000_000);
    open.send(ImuSample { header, gyro_rad_s: [0.0; 3], accel_m_s2: [0.0; 3], temperature_c: 25.0 }).unwrap();
    open.flush().unwrap();

    let notified_late = Cell::new(false);
    let opts = SinkOptions { strategy: WaitStrategy::Event, check_upstream: false };
    let refs = [inlets[0].as_ref(), inlets[1].as_ref()];
    run_block_sink(&refs, &opts, |event| -> Result<Flow, BusError> {
        match event {
            // The first drain read both topics, the end of `ended` first; now its notification
            // arrives.
            BlockSinkEvent::Block { inlet: 1, .. } => {
                assert!(refs[0].has_ended());
                ended.flush()?;
                notified_late.set(true);
                Ok(Flow::Continue)
            }
            // A liveness tick comes only once the sink waits again.
            BlockSinkEvent::Tick => Ok(Flow::Stop),
            _ => Ok(Flow::Continue),
        }
    })
    .unwrap();
    assert!(notified_late.get());
    assert_eq!(refs[0].clear_wakeups(), 0, "the late wake-up of the ended topic was left pending");
}
