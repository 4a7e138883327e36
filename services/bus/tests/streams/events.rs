//! A topic's event service supports one event id: a listener's reset swaps every id's counter
//! (iceoryx2's counting bit set), 256 atomic swaps per reset at iceoryx2's default of 255, which
//! took 13 % of a real-time stage's CPU.

use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::PortFactory;
use strapsim_bus::{Bus, chain_port};
use strapsim_protocol::{ImuSample, SampleHeader, Topic, service_name};

#[test]
fn a_topic_s_event_service_has_one_event_id_and_wakes_its_subscriber() {
    let run = format!("test-events-{}", std::process::id());
    let bus = Bus::new(&run, "test-events").unwrap();
    let mut publisher = bus.publisher::<ImuSample>(Topic::IMU_RAW, 1).unwrap();
    let sub = bus.subscriber::<ImuSample>(Topic::IMU_RAW, &chain_port("test")).unwrap();
    publisher.wait_for_subscribers(1, Some(std::time::Duration::from_secs(10))).unwrap();

    // What a consumer that opens the service with iceoryx2's defaults sees.
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let name = ServiceName::new(&service_name(&run, Topic::IMU_RAW)).unwrap();
    let events = node.service_builder(&name).event().open().unwrap();
    assert_eq!(events.static_config().event_id_max_value(), 0);

    // The publisher's notification (event id 0) wakes the subscriber's listener.
    let header = SampleHeader::new(0, 10_000_000);
    publisher
        .send(ImuSample { header, gyro_rad_s: [0.0; 3], accel_m_s2: [0.0; 3], temperature_c: 25.0 })
        .unwrap();
    publisher.flush().unwrap();
    let listener = sub.listener().expect("a chain subscriber has a listener");
    let mut ids = Vec::new();
    listener.timed_wait(|a| ids.push(a.id), std::time::Duration::from_secs(10)).unwrap();
    assert_eq!(ids, [EventId::new(0)]);
    let (n, _) = sub.drain(|_| -> Result<bool, strapsim_bus::BusError> { Ok(false) }).unwrap();
    assert_eq!(n, 1);
}
