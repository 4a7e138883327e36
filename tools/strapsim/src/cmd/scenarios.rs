//! `strapsim scenarios`: the built-in scenarios.

use anyhow::Result;

use crate::scenario::{BUILTIN, Scenario};

pub fn run() -> Result<()> {
    let w = BUILTIN.iter().map(|(n, _)| n.len()).max().unwrap_or(0).max(18);
    outln!("{:<w$} {:>10} {:>8}  description", "name", "duration_s", "rate_hz");
    for (name, _) in BUILTIN {
        let s = Scenario::load(name)?;
        let g = s.generator()?;
        outln!(
            "{:<w$} {:>10.1} {:>8}  {}",
            name,
            g.planned_duration_s(),
            s.trajectory.imu_rate_hz,
            s.description
        );
    }
    Ok(())
}
