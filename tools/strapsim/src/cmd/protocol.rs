//! `strapsim protocol --describe`: the wire layout of every payload type.

use anyhow::{Result, bail};
use clap::Args;
use serde::Serialize;

#[derive(Debug, Args)]
pub struct ProtocolArgs {
    /// Print type names, sizes and field offsets of every payload.
    #[arg(long)]
    pub describe: bool,
    /// As JSON.
    #[arg(long)]
    pub json: bool,
}

/// `protocol --describe --json`: what a consumer in any language mirrors.
#[derive(Debug, Serialize)]
struct Description {
    protocol_version: u32,
    /// `strapsim/v2/{run}/{topic}`: the iceoryx2 service of a topic (publish-subscribe, and an
    /// event service of the same name for wake-ups).
    service_name_pattern: String,
    /// Every topic a chain can have, with its payload type and the stage that publishes it.
    topics: Vec<TopicDescription>,
    /// The bits of `header.flags`.
    flags: Vec<FlagDescription>,
    /// The iceoryx2 user header of every service: none (`()`); the header is in the payload.
    user_header: &'static str,
    types: Vec<TypeDescription>,
}

#[derive(Debug, Serialize)]
struct TopicDescription {
    topic: &'static str,
    type_name: &'static str,
    from: &'static str,
}

#[derive(Debug, Serialize)]
struct FlagDescription {
    bit: u32,
    name: &'static str,
    meaning: &'static str,
}

const FLAGS: [FlagDescription; 2] = [
    FlagDescription {
        bit: 0,
        name: "END_OF_STREAM",
        meaning: "the last sample of the stream: seq = last data seq + 1, sim_time_ns of the last data sample, zero payload",
    },
    FlagDescription {
        bit: 1,
        name: "SATURATED",
        meaning: "a value of this sample was clipped to the sensor's measurement range",
    },
];

fn topics() -> Vec<TopicDescription> {
    crate::stages::STAGES
        .iter()
        .flat_map(|d| {
            d.outputs.iter().map(|t| TopicDescription {
                topic: t.as_str(),
                type_name: t.payload().type_name(),
                from: d.name,
            })
        })
        .collect()
}

#[derive(Debug, Serialize)]
struct TypeDescription {
    align: usize,
    fields: Vec<FieldDescription>,
    size: usize,
    type_name: &'static str,
}

#[derive(Debug, Serialize)]
struct FieldDescription {
    kind: &'static str,
    name: &'static str,
    offset: usize,
    size: usize,
}

pub fn run(a: &ProtocolArgs) -> Result<()> {
    if !a.describe {
        bail!("nothing to do: pass --describe");
    }
    let layouts = strapsim_protocol::describe();
    if a.json {
        let d = Description {
            protocol_version: strapsim_protocol::PROTOCOL_VERSION,
            service_name_pattern: format!(
                "strapsim/v{}/{{run}}/{{topic}}",
                strapsim_protocol::PROTOCOL_VERSION
            ),
            topics: topics(),
            flags: FLAGS.into(),
            user_header: "none (the header is the payload's first field)",
            types: layouts
                .iter()
                .map(|t| TypeDescription {
                    align: t.align,
                    fields: t
                        .fields
                        .iter()
                        .map(|f| FieldDescription {
                            kind: f.kind,
                            name: f.name,
                            offset: f.offset,
                            size: f.size,
                        })
                        .collect(),
                    size: t.size,
                    type_name: t.type_name,
                })
                .collect(),
        };
        outln!("{}", serde_json::to_string_pretty(&d)?);
    } else {
        outln!("protocol version {}", strapsim_protocol::PROTOCOL_VERSION);
        outln!(
            "services: strapsim/v{}/<run>/<topic> (publish-subscribe + event), no user header",
            strapsim_protocol::PROTOCOL_VERSION
        );
        for t in topics() {
            outln!("topic {:<12} {:<22} from {}", t.topic, t.type_name, t.from);
        }
        for f in &FLAGS {
            outln!("flag bit {} {}: {}", f.bit, f.name, f.meaning);
        }
        for t in layouts {
            outln!("{} size={} align={}", t.type_name, t.size, t.align);
            for f in t.fields {
                outln!("  {:<24} offset={:<4} size={:<3} {}", f.name, f.offset, f.size, f.kind);
            }
        }
    }
    Ok(())
}
