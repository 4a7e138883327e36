//! What is live on this machine: `strapsim topics`.

use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern;
use strapsim_protocol::{Sample, Topic, parse_service_name, with_payload};

use crate::delivery::{NodeInfo, Policy, node_info, read_drop_board};
use crate::error::{BusError, NodeError};
use crate::init;
use crate::retry::retry_interrupted;

/// A live topic, as `strapsim topics` shows it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    pub run: String,
    pub topic: Topic,
    pub publishers: usize,
    pub subscribers: usize,
    /// Every subscriber, with its policy and what its publisher dropped for it.
    pub subscriber_details: Vec<SubscriberInfo>,
}

/// One subscriber of a live topic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SubscriberInfo {
    pub port_name: String,
    /// Its node (name, pid), if alive.
    pub node: Option<NodeInfo>,
    pub policy: Policy,
    /// Samples its publisher dropped for it (taps), where the publisher keeps a drop board.
    pub dropped: Option<u64>,
}

/// Every strapsim topic that exists on this machine now, sorted by run and topic.
pub fn list_topics() -> Result<Vec<TopicInfo>, BusError> {
    init();
    let mut names = Vec::new();
    ipc::Service::list(Config::global_config(), |details| {
        if matches!(details.static_details.messaging_pattern(), MessagingPattern::PublishSubscribe(_)) {
            names.push(details.static_details.name().to_string());
        }
        CallbackProgression::Continue
    })
    .map_err(BusError::List)?;
    let node = retry_interrupted("creating an anonymous iceoryx2 node", || {
        NodeBuilder::new().create::<ipc::Service>()
    })
    .map_err(|f| f.into_bus(|source| NodeError::Create { name: "(anonymous)".into(), source }))?;
    let mut out = Vec::new();
    for name in names {
        let Some((run, topic)) = parse_service_name(&name) else { continue };
        let Ok(service_name) = ServiceName::new(&name) else { continue };
        let counts = with_payload!(topic.payload(), T => counts::<T>(&node, &service_name));
        if let Some((publishers, subscribers, subs)) = counts {
            let drops = read_drop_board(&node, run, topic);
            let subscriber_details = subs
                .into_iter()
                .map(|(id, port_name, node_id)| SubscriberInfo {
                    policy: Policy::of(&port_name),
                    node: node_info(node_id),
                    dropped: drops.get(&id).copied(),
                    port_name,
                })
                .collect();
            out.push(TopicInfo { run: run.to_owned(), topic, publishers, subscribers, subscriber_details });
        }
    }
    out.sort_by(|a, b| (&a.run, a.topic).cmp(&(&b.run, b.topic)));
    Ok(out)
}

/// (id, port name, node id) of a subscriber.
type Sub = (u128, String, u128);

fn counts<T: Sample>(node: &Node<ipc::Service>, name: &ServiceName) -> Option<(usize, usize, Vec<Sub>)> {
    let s = retry_interrupted(format_args!("opening the publish-subscribe service `{name}`"), || {
        node.service_builder(name).publish_subscribe::<[T]>().open()
    })
    .ok()?;
    let d = s.dynamic_config();
    let mut subs = Vec::new();
    d.list_subscribers(|x| {
        subs.push((x.subscriber_id.value(), x.subscriber_name.to_string(), x.node_id.value()));
        CallbackProgression::Continue
    });
    subs.sort_by(|a, b| a.1.cmp(&b.1));
    Some((d.number_of_publishers(), d.number_of_subscribers(), subs))
}
