//! `strapsim topics`: the live runs and topics on this machine.

use anyhow::Result;

pub fn run() -> Result<()> {
    let topics = strapsim_bus::list_topics()?;
    if topics.is_empty() {
        outln!("no live strapsim runs");
        return Ok(());
    }
    outln!("{:<40} {:<10} {:<8} {:>10} {:>11}", "run", "topic", "from", "publishers", "subscribers");
    for t in topics {
        let from = crate::stages::publisher_of(t.topic).map_or("-", |d| d.name);
        outln!("{:<40} {:<10} {from:<8} {:>10} {:>11}", t.run, t.topic.as_str(), t.publishers, t.subscribers);
    }
    Ok(())
}
