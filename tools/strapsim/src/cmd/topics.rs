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
        for s in &t.subscriber_details {
            let node =
                s.node.as_ref().map_or("(node gone)".to_owned(), |n| format!("{} pid {}", n.name, n.pid));
            let name = if s.port_name.is_empty() { "(unnamed)" } else { s.port_name.as_str() };
            let dropped = s.dropped.map_or(String::new(), |d| format!(", dropped {d}"));
            outln!("    {name:<24} {node:<48} {}{dropped}", s.policy.as_str());
        }
    }
    Ok(())
}
