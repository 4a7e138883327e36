//! What can go wrong on the bus, one error enum per operation. Each keeps the iceoryx2 error it
//! comes from as its [`source`](std::error::Error::source), so `{err:#}` prints the whole chain.

use std::time::Duration;

use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::listener::ListenerCreateError;
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::port::{LoanError, ReceiveError as IoxReceiveError, SendError as IoxSendError};
use iceoryx2::prelude::SemanticStringError;
use iceoryx2::service::ServiceListError;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::service_name::ServiceNameError;
use iceoryx2::waitset::{WaitSetAttachmentError, WaitSetCreateError, WaitSetRunError};
use strapsim_protocol::{DriveError, Topic};

/// Creating a process's node ([`crate::Bus::new`]).
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error("run name `{0}` is not valid: use 1-64 characters of [A-Za-z0-9_.-]")]
    RunName(String),
    #[error("`{name}` is not a valid iceoryx2 node name")]
    Name { name: String, source: SemanticStringError },
    #[error("cannot create the iceoryx2 node `{name}`")]
    Create { name: String, source: NodeCreationFailure },
}

/// Opening (or creating) the services of a topic.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    #[error("topic {topic}: `{service}` is not a valid iceoryx2 service name")]
    Name { topic: Topic, service: String, source: ServiceNameError },
    #[error(
        "topic {topic}: cannot open or create the publish-subscribe service `{service}` (if it exists with \
         other settings, a consumer created it with open_or_create: consumers must open() a run's services)"
    )]
    PubSub { topic: Topic, service: String, source: PublishSubscribeOpenOrCreateError },
    #[error("topic {topic}: cannot open or create the event service `{service}`")]
    Event { topic: Topic, service: String, source: EventOpenOrCreateError },
}

/// Creating or connecting a port.
#[derive(Debug, thiserror::Error)]
pub enum PortError {
    #[error("topic {topic}: cannot create the publisher")]
    Publisher { topic: Topic, source: PublisherCreateError },
    #[error("topic {topic}: cannot create the notifier")]
    Notifier { topic: Topic, source: NotifierCreateError },
    #[error("topic {topic}: `{name}` is not a valid port name")]
    Name { topic: Topic, name: String, source: SemanticStringError },
    #[error("topic {topic}: cannot create the subscriber")]
    Subscriber { topic: Topic, source: SubscriberCreateError },
    #[error("topic {topic}: cannot create the listener")]
    Listener { topic: Topic, source: ListenerCreateError },
    #[error("topic {topic}: cannot connect to the subscribers")]
    Connect { topic: Topic, source: ConnectionFailure },
}

/// Publishing a sample.
#[derive(Debug, thiserror::Error)]
pub enum SendError {
    #[error("topic {topic}: cannot loan a sample")]
    Loan { topic: Topic, source: LoanError },
    #[error("topic {topic}: cannot send")]
    Send { topic: Topic, source: IoxSendError },
    #[error("topic {topic}: cannot notify the subscribers")]
    Notify { topic: Topic, source: NotifierNotifyError },
}

/// Receiving samples.
#[derive(Debug, thiserror::Error)]
pub enum ReceiveError {
    #[error("topic {topic}: cannot receive")]
    Receive { topic: Topic, source: IoxReceiveError },
}

/// Waiting for input.
#[derive(Debug, thiserror::Error)]
pub enum WaitError {
    #[error("cannot create the waitset")]
    Create(#[source] WaitSetCreateError),
    #[error("cannot attach to the waitset")]
    Attach(#[source] WaitSetAttachmentError),
    #[error("waiting on the waitset failed")]
    Run(#[source] WaitSetRunError),
}

/// The words of [`BusError::UpstreamGone`]'s message after its topic: a process that failed only
/// because its upstream ended early (the launcher looks for them in a stage's log to name the
/// cause of a failed run, not this consequence).
pub const UPSTREAM_GONE_MESSAGE: &str = "the publisher went away before the end of the stream";

/// What ended a process loop of the bus other than the end of its streams.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error(transparent)]
    Node(#[from] NodeError),
    #[error(transparent)]
    Open(#[from] OpenError),
    #[error(transparent)]
    Port(#[from] PortError),
    #[error(transparent)]
    Send(#[from] SendError),
    #[error(transparent)]
    Receive(#[from] ReceiveError),
    #[error(transparent)]
    Wait(#[from] WaitError),
    #[error("cannot list the iceoryx2 services")]
    List(#[source] ServiceListError),
    #[error("stopped by a termination signal")]
    Stopped,
    /// A creation or opening that a signal interrupted on every attempt (see [`crate::retry`]).
    #[error(
        "interrupted by a signal on each of {attempts} attempts (is something stopping and continuing \
         this process, or signalling it, in a loop?)"
    )]
    Interrupted { attempts: u32, source: Box<BusError> },
    #[error(
        "topic {topic}: timed out after {waited:?} waiting for {expected} subscriber(s), {found} present"
    )]
    SubscriberTimeout { topic: Topic, expected: usize, found: usize, waited: Duration },
    /// A subscriber's wait for the topic's first publisher was given up
    /// ([`crate::Bus::inlet_while`]): the process that was to publish has ended, say.
    #[error("topic {topic}: no publisher came ({why})")]
    NoPublisher { topic: Topic, why: String },
    #[error(
        "topic {topic}: {} ({})",
        UPSTREAM_GONE_MESSAGE,
        match last_seq { Some(s) => format!("after sample {s}"), None => "before any sample".to_owned() }
    )]
    UpstreamGone { topic: Topic, last_seq: Option<u64> },
    #[error("topic {topic}: {source}")]
    Drive { topic: Topic, source: DriveError },
    /// A lossless opt-in consumer blocked a publisher past the stall limit.
    #[error(
        "topic {topic}: {stall} blocked the publisher for {:.1} s, longer than the stall limit \
         (--stall-timeout): a lossless consumer must keep up (or attach as a tap, which may lose samples)",
        stall.waited.as_secs_f64()
    )]
    Stalled { topic: Topic, stall: crate::delivery::Stall },
    /// A send failed in iceoryx2 while it waited for the full buffer of a chain or lossless
    /// subscriber.
    #[error(
        "topic {topic}: the send failed after waiting {:.1} s for the full buffer of chain member {stall} \
         (is it stopped, or waiting itself for something that never comes? see its log)",
        stall.waited.as_secs_f64()
    )]
    SendWhileWaiting { topic: Topic, stall: crate::delivery::Stall, source: IoxSendError },
    /// Not enough shared memory for the topics.
    #[error(
        "{dir} has {:.1} MB free, the samples of {topics} topic(s) need about {:.1} MB of shared memory: \
         free space there or make it larger (as root: `mount -o remount,size=256M {dir}`; \
         in a container: `--shm-size=256m`)",
        *free as f64 / 1e6,
        *needed as f64 / 1e6
    )]
    SharedMemory { dir: &'static str, free: u64, needed: u64, topics: usize },
    /// A loop was given topics that do not fit the stage's ports.
    #[error("{stage}: {message}")]
    Wiring { stage: String, message: String },
}
