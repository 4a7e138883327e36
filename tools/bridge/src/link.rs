//! How a bridge process reaches the other side: the Zenoh session's configuration.
//!
//! Every session strapsim opens from `--connect`/`--listen` is a peer with explicit TCP
//! endpoints only: multicast scouting is off (by default Zenoh sends scouting datagrams to a
//! multicast group, i.e. onto the network), gossip is off (a peer learns of no other peer than
//! the ones it is linked to), and a connecting peer listens nowhere (Zenoh's default peer
//! listens on every interface). `--zenoh-config FILE` takes a Zenoh JSON5 configuration as it
//! is, for setups beyond one explicit link.

use std::path::PathBuf;
use std::time::Duration;

/// The Zenoh configuration key of how long a put with congestion control Block waits for room
/// on a full link before Zenoh closes the link, µs.
pub const BLOCK_WAIT_KEY: &str = "transport/link/tx/queue/congestion_control/block/wait_before_close";

/// The shortest Block wait a sending bridge session gets (Zenoh's default), whatever its stall
/// timeout: a lower one would make a link drop on a brief stall of the receiver (a disk flush).
pub const MIN_BLOCK_WAIT: Duration = Duration::from_secs(5);

/// The Block wait of a sending session whose stall timeout is `stall`: the longer of `stall`
/// and [`MIN_BLOCK_WAIT`].
pub fn block_wait(stall: Duration) -> Duration {
    stall.max(MIN_BLOCK_WAIT)
}

/// How to reach the other side.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Link {
    /// Connect to these endpoints (`tcp/HOST:PORT`); the session retries while they are down.
    Connect(Vec<String>),
    /// Listen on these endpoints for the other side to connect.
    Listen(Vec<String>),
    /// A Zenoh JSON5 configuration file, used as it is.
    ConfigFile(PathBuf),
}

/// What is wrong with a link.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// An endpoint that is not `tcp/HOST:PORT`.
    #[error(
        "endpoint `{0}`: expected tcp/HOST:PORT (e.g. tcp/127.0.0.1:7447; this build has the TCP transport only)"
    )]
    Endpoint(String),
    /// `--connect` or `--listen` with an empty list.
    #[error("name at least one endpoint")]
    NoEndpoint,
    /// A configuration file Zenoh cannot read or parse.
    #[error("{path}: {message}")]
    ConfigFile { path: String, message: String },
    /// A configuration key Zenoh refuses.
    #[error("Zenoh configuration key {key} = {value}: {message}")]
    ConfigKey { key: &'static str, value: String, message: String },
    /// Closing the session failed.
    #[error("closing the Zenoh session: {0}")]
    Close(String),
    /// Opening the session failed (e.g. the listening port is taken).
    #[error("opening the Zenoh session ({link}): {message}")]
    Open { link: String, message: String },
}

/// Checks that `ep` is `tcp/HOST:PORT` with a port in 1..=65535 (HOST: a name, an IPv4
/// address, or an IPv6 address in brackets).
pub fn check_endpoint(ep: &str) -> Result<(), LinkError> {
    let bad = || LinkError::Endpoint(ep.to_owned());
    let rest = ep.strip_prefix("tcp/").ok_or_else(bad)?;
    let (host, port) = rest.rsplit_once(':').ok_or_else(bad)?;
    let ok_host = !host.is_empty()
        && (host.starts_with('[') && host.ends_with(']') || !host.contains([':', '/', '[', ']', '#', '?']));
    match port.parse::<u16>() {
        Ok(p) if p > 0 && ok_host => Ok(()),
        _ => Err(bad()),
    }
}

impl Link {
    /// The configuration keys and JSON5 values this link sets (none for a file).
    pub fn entries(&self) -> Result<Vec<(&'static str, String)>, LinkError> {
        let list = |eps: &[String]| -> Result<String, LinkError> {
            if eps.is_empty() {
                return Err(LinkError::NoEndpoint);
            }
            eps.iter().try_for_each(|e| check_endpoint(e))?;
            Ok(serde_json::to_string(eps).expect("strings serialize"))
        };
        let (listen, connect) = match self {
            Link::ConfigFile(_) => return Ok(Vec::new()),
            Link::Connect(eps) => ("[]".to_owned(), list(eps)?),
            Link::Listen(eps) => (list(eps)?, "[]".to_owned()),
        };
        Ok(vec![
            ("mode", "\"peer\"".to_owned()),
            ("scouting/multicast/enabled", "false".to_owned()),
            ("scouting/gossip/enabled", "false".to_owned()),
            ("listen/endpoints", listen),
            ("connect/endpoints", connect),
        ])
    }

    /// The Zenoh configuration of this link.
    pub fn config(&self) -> Result<zenoh::Config, LinkError> {
        let mut config = match self {
            Link::ConfigFile(path) => zenoh::Config::from_file(path).map_err(|e| LinkError::ConfigFile {
                path: path.display().to_string(),
                message: without_source_location(&e.to_string()),
            })?,
            _ => zenoh::Config::default(),
        };
        for (key, value) in self.entries()? {
            config.insert_json5(key, &value).map_err(|e| LinkError::ConfigKey {
                key,
                value: value.clone(),
                message: without_source_location(&e.to_string()),
            })?;
        }
        Ok(config)
    }

    /// Opens the session.
    pub fn open(&self) -> Result<zenoh::Session, LinkError> {
        self.open_config(self.config()?)
    }

    /// The configuration of a sending session: this link's, and a put with congestion control
    /// Block waits for room on the link at most `block_timeout` (Zenoh's
    /// `transport/link/tx/queue/congestion_control/block/wait_before_close`; Zenoh closes a link
    /// that stays full longer). A configuration file is used as it is.
    pub fn sender_config(&self, block_timeout: Duration) -> Result<zenoh::Config, LinkError> {
        let mut config = self.config()?;
        if !matches!(self, Link::ConfigFile(_)) {
            let micros = block_timeout.as_micros().clamp(1, i64::MAX as u128).to_string();
            config.insert_json5(BLOCK_WAIT_KEY, &micros).map_err(|e| LinkError::ConfigKey {
                key: BLOCK_WAIT_KEY,
                value: micros.clone(),
                message: e.to_string(),
            })?;
        }
        Ok(config)
    }

    /// Opens a sending session (see [`Link::sender_config`]).
    pub fn open_sender(&self, block_timeout: Duration) -> Result<zenoh::Session, LinkError> {
        self.open_config(self.sender_config(block_timeout)?)
    }

    fn open_config(&self, config: zenoh::Config) -> Result<zenoh::Session, LinkError> {
        use zenoh::Wait;
        zenoh::open(config)
            .wait()
            .map_err(|e| LinkError::Open { link: self.to_string(), message: e.to_string() })
    }
}

/// Closes a session: what it still queues goes onto the link first.
pub fn close(session: zenoh::Session) -> Result<(), LinkError> {
    use zenoh::Wait;
    session.close().wait().map_err(|e| LinkError::Close(e.to_string()))
}

impl core::fmt::Display for Link {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Link::Connect(eps) => write!(f, "connect to {}", eps.join(", ")),
            Link::Listen(eps) => write!(f, "listen on {}", eps.join(", ")),
            Link::ConfigFile(p) => write!(f, "configuration {}", p.display()),
        }
    }
}

/// A Zenoh error's text without the place in Zenoh's source it was made at (its errors end in
/// ` at /…/zenoh-config-1.10.2/src/lib.rs:1507.`), which says nothing to a user.
fn without_source_location(message: &str) -> String {
    match message.rfind(" at /") {
        Some(i) if message[i..].contains(".rs:") => message[..i].trim_end().to_owned(),
        _ => message.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_tcp_host_port() {
        for ok in ["tcp/127.0.0.1:7447", "tcp/localhost:1", "tcp/[::1]:65535", "tcp/rig-logger:9000"] {
            check_endpoint(ok).unwrap_or_else(|e| panic!("{ok}: {e}"));
        }
        for bad in [
            "127.0.0.1:7447",
            "udp/127.0.0.1:7447",
            "tcp/127.0.0.1",
            "tcp/127.0.0.1:0",
            "tcp/127.0.0.1:70000",
            "tcp/:7447",
            "tcp/::1:7447",
            "tcp/127.0.0.1:7447#iface=eth0",
        ] {
            assert!(matches!(check_endpoint(bad), Err(LinkError::Endpoint(e)) if e == bad), "{bad}");
        }
    }

    #[test]
    fn a_link_is_a_peer_without_scouting_that_listens_only_where_told() {
        let c = Link::Connect(vec!["tcp/127.0.0.1:7000".into()]).entries().unwrap();
        assert_eq!(
            c,
            vec![
                ("mode", "\"peer\"".to_owned()),
                ("scouting/multicast/enabled", "false".to_owned()),
                ("scouting/gossip/enabled", "false".to_owned()),
                ("listen/endpoints", "[]".to_owned()),
                ("connect/endpoints", "[\"tcp/127.0.0.1:7000\"]".to_owned()),
            ]
        );
        let l = Link::Listen(vec!["tcp/127.0.0.1:7001".into()]).entries().unwrap();
        assert_eq!(l[3], ("listen/endpoints", "[\"tcp/127.0.0.1:7001\"]".to_owned()));
        assert_eq!(l[4], ("connect/endpoints", "[]".to_owned()));
        assert!(matches!(Link::Listen(vec![]).entries(), Err(LinkError::NoEndpoint)));
        assert!(matches!(Link::Connect(vec!["x".into()]).entries(), Err(LinkError::Endpoint(_))));
        // Zenoh takes every key (a misspelt key would fail here).
        Link::Connect(vec!["tcp/127.0.0.1:7000".into()]).config().unwrap();
    }

    #[test]
    fn a_sending_session_blocks_at_most_the_given_time() {
        let link = Link::Listen(vec!["tcp/127.0.0.1:7002".into()]);
        let config = link.sender_config(Duration::from_millis(2500)).unwrap();
        assert_eq!(config.get_json(BLOCK_WAIT_KEY).unwrap(), "2500000");
        assert_eq!(link.config().unwrap().get_json(BLOCK_WAIT_KEY).unwrap(), "5000000", "Zenoh's default");
    }

    #[test]
    fn a_short_stall_timeout_does_not_shorten_the_block_wait() {
        assert_eq!(block_wait(Duration::from_millis(1)), MIN_BLOCK_WAIT);
        assert_eq!(block_wait(Duration::from_secs(1)), Duration::from_secs(5));
        assert_eq!(block_wait(Duration::from_secs(30)), Duration::from_secs(30));
    }

    #[test]
    fn a_missing_config_file_names_the_file() {
        let e = Link::ConfigFile("no/such/zenoh.json5".into()).config().unwrap_err();
        assert!(e.to_string().starts_with("no/such/zenoh.json5: "), "{e}");
        assert!(!e.to_string().contains(".rs:"), "no place in Zenoh's source: {e}");
    }
}
