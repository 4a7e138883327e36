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

/// `protocol --describe --json`. Fields in alphabetical order, the order of the documented
/// layout.
#[derive(Debug, Serialize)]
struct Description {
    protocol_version: u32,
    types: Vec<TypeDescription>,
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
        for t in layouts {
            outln!("{} size={} align={}", t.type_name, t.size, t.align);
            for f in t.fields {
                outln!("  {:<24} offset={:<4} size={:<3} {}", f.name, f.offset, f.size, f.kind);
            }
        }
    }
    Ok(())
}
