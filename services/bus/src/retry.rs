//! Creating and opening iceoryx2 nodes, services and ports when a signal interrupts the call.
//!
//! iceoryx2 0.10's `SignalHandler` installs a handler without `SA_RESTART` for every non-fatal
//! signal it can fetch (SIGCONT, SIGUSR1, ... besides SIGINT and SIGTERM; the bus gives
//! SIGTSTP, SIGTTIN, SIGTTOU and SIGQUIT their default back,
//! [`crate::DEFAULT_DISPOSITION_SIGNALS`]), so a process that is stopped and continued
//! (`kill -STOP` / `-CONT`, Ctrl-Z and `fg`, a debugger attaching) sees its blocking system call
//! of that moment fail with EINTR. Opening a service blocks on purpose: while another
//! process creates it (the stages of a chain open or create their topics at the same time), the
//! opener sleeps in ticks of 25 ms until the service is ready. An interrupted tick ends the call
//! with the `Interrupt` variant of the open or create error: a failure in name only, the same call
//! made again succeeds.
//!
//! `retry_interrupted` makes such a call again, up to [`INTERRUPTED_ATTEMPTS`] times with
//! [`INTERRUPTED_RETRY_SLEEP`] between attempts; a termination signal ([`crate::stop_requested`])
//! ends it with [`BusError::Stopped`] instead. `Interruptible` says, for each error type of
//! the calls the bus makes, which variant means "interrupted", and nothing else is retried.
//!
//! What iceoryx2 0.10.0 reports for an interrupted call (read in its sources):
//!
//! | call | error | interrupted |
//! |---|---|---|
//! | publish-subscribe `open_or_create` | `PublishSubscribeOpenOrCreateError` | `PublishSubscribeOpenError(Interrupt)`, `PublishSubscribeCreateError(Interrupt)`: a signal during the wait for a service another process creates, or during the files of the service or of the node's service tag |
//! | publish-subscribe `open` | `PublishSubscribeOpenError` | `Interrupt`, as above |
//! | event `open_or_create` | `EventOpenOrCreateError` | `EventOpenError(Interrupt)`, `EventCreateError(Interrupt)`, as above |
//! | blackboard `create` / `open` | `BlackboardCreateError` / `BlackboardOpenError` | `Interrupt`, as above |
//! | `Node::list` | `NodeListFailure` | `Interrupt`: a signal while reading the node directory |
//! | node creation | `NodeCreationFailure` | none: an interrupted write of the node's files comes back as `InternalError`, which also means real failures, so it is not retried |
//! | publisher, subscriber, notifier, listener, blackboard writer and reader creation | `PublisherCreateError`, ... | none (a notifier that is interrupted while it connects to a listener logs it and connects at its next notification) |

use core::fmt::Display;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
use iceoryx2::port::listener::ListenerCreateError;
use iceoryx2::port::notifier::NotifierCreateError;
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::reader::ReaderCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::writer::WriterCreateError;
use iceoryx2::service::builder::blackboard::{BlackboardCreateError, BlackboardOpenError};
use iceoryx2::service::builder::event::{EventCreateError, EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};

use crate::error::BusError;
use crate::stop_requested;

/// Attempts of a call that a signal interrupts every time before it fails.
pub const INTERRUPTED_ATTEMPTS: u32 = 100;
/// Pause before an interrupted call is made again.
pub const INTERRUPTED_RETRY_SLEEP: Duration = Duration::from_millis(5);

/// Interrupted calls this process made again.
static RETRIED: AtomicU64 = AtomicU64::new(0);

/// How many interrupted iceoryx2 calls this process has made again (each retry also prints a
/// line on stderr).
pub fn interrupted_retries() -> u64 {
    RETRIED.load(Ordering::Relaxed)
}

/// An iceoryx2 error that may say that a signal interrupted the call.
pub(crate) trait Interruptible {
    /// Whether the call failed only because a signal interrupted it.
    fn interrupted(&self) -> bool;
}

impl Interruptible for PublishSubscribeOpenError {
    fn interrupted(&self) -> bool {
        matches!(self, PublishSubscribeOpenError::Interrupt)
    }
}

impl Interruptible for PublishSubscribeOpenOrCreateError {
    fn interrupted(&self) -> bool {
        matches!(
            self,
            PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                PublishSubscribeOpenError::Interrupt
            ) | PublishSubscribeOpenOrCreateError::PublishSubscribeCreateError(
                PublishSubscribeCreateError::Interrupt
            )
        )
    }
}

impl Interruptible for EventOpenOrCreateError {
    fn interrupted(&self) -> bool {
        matches!(
            self,
            EventOpenOrCreateError::EventOpenError(EventOpenError::Interrupt)
                | EventOpenOrCreateError::EventCreateError(EventCreateError::Interrupt)
        )
    }
}

impl Interruptible for BlackboardCreateError {
    fn interrupted(&self) -> bool {
        matches!(self, BlackboardCreateError::Interrupt)
    }
}

impl Interruptible for BlackboardOpenError {
    fn interrupted(&self) -> bool {
        matches!(self, BlackboardOpenError::Interrupt)
    }
}

impl Interruptible for NodeListFailure {
    fn interrupted(&self) -> bool {
        matches!(self, NodeListFailure::Interrupt)
    }
}

// The errors below have no variant for an interrupted call in iceoryx2 0.10. Their matches name
// every variant, so that a new one (an `Interrupt` in a later version) does not compile unseen.

impl Interruptible for NodeCreationFailure {
    fn interrupted(&self) -> bool {
        match self {
            NodeCreationFailure::InsufficientPermissions
            | NodeCreationFailure::InternalError
            | NodeCreationFailure::SystemCorrupted
            | NodeCreationFailure::UnableToGenerateUniqueNodeId => false,
        }
    }
}

impl Interruptible for PublisherCreateError {
    fn interrupted(&self) -> bool {
        match self {
            PublisherCreateError::ExceedsMaxSupportedPublishers
            | PublisherCreateError::UnableToCreateDataSegment
            | PublisherCreateError::FailedToDeployThreadsafetyPolicy
            | PublisherCreateError::UnableToCreatePortTag
            | PublisherCreateError::UnableToGenerateUniquePublisherId => false,
        }
    }
}

impl Interruptible for SubscriberCreateError {
    fn interrupted(&self) -> bool {
        match self {
            SubscriberCreateError::ExceedsMaxSupportedSubscribers
            | SubscriberCreateError::BufferSizeExceedsMaxSupportedBufferSizeOfService
            | SubscriberCreateError::FailedToDeployThreadsafetyPolicy
            | SubscriberCreateError::UnableToCreatePortTag
            | SubscriberCreateError::HistoryRequestExceedsHistorySizeOfService
            | SubscriberCreateError::HistoryRequestExceedsBufferSizeOfSubscriber
            | SubscriberCreateError::UnableToGenerateUniqueSubscriberId => false,
        }
    }
}

impl Interruptible for NotifierCreateError {
    fn interrupted(&self) -> bool {
        match self {
            NotifierCreateError::ExceedsMaxSupportedNotifiers
            | NotifierCreateError::FailedToDeployThreadsafetyPolicy
            | NotifierCreateError::UnableToCreatePortTag
            | NotifierCreateError::UnableToGenerateUniqueNotifierId => false,
        }
    }
}

impl Interruptible for ListenerCreateError {
    fn interrupted(&self) -> bool {
        match self {
            ListenerCreateError::ExceedsMaxSupportedListeners
            | ListenerCreateError::ResourceCreationFailed
            | ListenerCreateError::FailedToDeployThreadsafetyPolicy
            | ListenerCreateError::UnableToCreatePortTag
            | ListenerCreateError::UnableToGenerateUniqueListenerId => false,
        }
    }
}

impl Interruptible for WriterCreateError {
    fn interrupted(&self) -> bool {
        match self {
            WriterCreateError::ExceedsMaxSupportedWriters
            | WriterCreateError::InternalFailure
            | WriterCreateError::FailedToDeployThreadsafetyPolicy
            | WriterCreateError::UnableToCreatePortTag
            | WriterCreateError::UnableToGenerateUniqueWriterId => false,
        }
    }
}

impl Interruptible for ReaderCreateError {
    fn interrupted(&self) -> bool {
        match self {
            ReaderCreateError::ExceedsMaxSupportedReaders
            | ReaderCreateError::FailedToDeployThreadsafetyPolicy
            | ReaderCreateError::UnableToCreatePortTag
            | ReaderCreateError::UnableToGenerateUniqueReaderId => false,
        }
    }
}

/// Why [`retry_interrupted`] gave up.
#[derive(Debug)]
pub(crate) enum Failure<E> {
    /// A termination signal arrived ([`crate::stop_requested`]).
    Stopped,
    /// The call failed for another reason than an interruption.
    Error(E),
    /// A signal interrupted each of [`INTERRUPTED_ATTEMPTS`] attempts; the last error.
    Interrupted(E),
}

impl<E> Failure<E> {
    /// The [`BusError`] of this failure, `context` turning the iceoryx2 error into the error of
    /// the operation.
    pub(crate) fn into_bus<F: Into<BusError>>(self, context: impl FnOnce(E) -> F) -> BusError {
        match self {
            Failure::Stopped => BusError::Stopped,
            Failure::Error(e) => context(e).into(),
            Failure::Interrupted(e) => {
                BusError::Interrupted { attempts: INTERRUPTED_ATTEMPTS, source: Box::new(context(e).into()) }
            }
        }
    }
}

/// Makes `call` (the creation or opening of `what`) until it returns anything but an
/// interruption ([`Interruptible`]), at most [`INTERRUPTED_ATTEMPTS`] times; a termination
/// signal ends it with [`Failure::Stopped`]. Every place the bus creates or opens a node, a
/// service or a port goes through here.
pub(crate) fn retry_interrupted<T, E: Interruptible>(
    what: impl Display,
    mut call: impl FnMut() -> Result<T, E>,
) -> Result<T, Failure<E>> {
    let mut attempt = 1;
    loop {
        let e = match call() {
            Ok(v) => return Ok(v),
            Err(e) => e,
        };
        if !e.interrupted() {
            return Err(Failure::Error(e));
        }
        if stop_requested() {
            return Err(Failure::Stopped);
        }
        if attempt >= INTERRUPTED_ATTEMPTS {
            return Err(Failure::Interrupted(e));
        }
        RETRIED.fetch_add(1, Ordering::Relaxed);
        let _ = std::io::Write::write_fmt(
            &mut std::io::stderr(),
            format_args!(
                "strapsim: {what}: interrupted by a signal (attempt {attempt} of {INTERRUPTED_ATTEMPTS}), trying again\n"
            ),
        );
        // std's sleep resumes after a signal: a stop request is seen once it ends.
        std::thread::sleep(INTERRUPTED_RETRY_SLEEP);
        if stop_requested() {
            return Err(Failure::Stopped);
        }
        attempt += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Calls `retry_interrupted` on a call that fails with `errors` in turn, then succeeds;
    /// returns its result and how many calls it made.
    fn run(errors: &[PublishSubscribeOpenError]) -> (Result<(), Failure<PublishSubscribeOpenError>>, usize) {
        let mut calls = 0;
        let result = retry_interrupted("a test call", || {
            calls += 1;
            errors.get(calls - 1).map_or(Ok(()), |&e| Err(e))
        });
        (result, calls)
    }

    #[test]
    fn an_interrupted_call_is_made_again_until_it_succeeds() {
        let (result, calls) = run(&[PublishSubscribeOpenError::Interrupt; 3]);
        assert!(result.is_ok());
        assert_eq!(calls, 4);
    }

    #[test]
    fn other_errors_are_not_retried_even_after_interruptions() {
        use PublishSubscribeOpenError::{DoesNotExist, HangsInCreation, Interrupt};
        for last in [HangsInCreation, DoesNotExist] {
            let (result, calls) = run(&[Interrupt, last]);
            assert!(matches!(result, Err(Failure::Error(e)) if e == last), "{result:?}");
            assert_eq!(calls, 2);
        }
    }

    #[test]
    fn a_call_interrupted_on_every_attempt_fails_after_the_last_attempt() {
        let errors = [PublishSubscribeOpenError::Interrupt; INTERRUPTED_ATTEMPTS as usize + 5];
        let (result, calls) = run(&errors);
        assert!(matches!(result, Err(Failure::Interrupted(PublishSubscribeOpenError::Interrupt))));
        assert_eq!(calls, INTERRUPTED_ATTEMPTS as usize);
        let err = result.unwrap_err().into_bus(|e| crate::error::OpenError::PubSub {
            topic: strapsim_protocol::Topic::IMU_RAW,
            service: "strapsim/v2/r/imu/raw".into(),
            source: e.into(),
        });
        assert!(err.to_string().starts_with("interrupted by a signal on each of 100 attempts"), "{err}");
        let source = std::error::Error::source(&err).map(|s| s.to_string()).unwrap_or_default();
        assert!(source.starts_with("topic imu/raw: cannot open or create"), "{source}");
    }
}
