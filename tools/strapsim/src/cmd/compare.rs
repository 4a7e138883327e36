//! `strapsim compare`: error metrics of a nav CSV against a truth CSV (SPEC §8).

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use strapsim_analysis::metrics::compare;
use strapsim_protocol::csv::{StateRow, read_all};

use crate::report::{CompareReport, comparison_text};

#[derive(Debug, Args)]
pub struct CompareArgs {
    pub nav: PathBuf,
    pub truth: PathBuf,
    /// Print JSON (schema `strapsim.compare/1`, see README).
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: &CompareArgs) -> Result<()> {
    let est: Vec<StateRow> = read_all(&a.nav)?;
    let tru: Vec<StateRow> = read_all(&a.truth)?;
    let c = compare(&est, &tru);
    if c.rows_matched == 0 {
        bail!("{} and {} have no row with the same time_s", a.nav.display(), a.truth.display());
    }
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&CompareReport::new(&c, &a.nav, &a.truth))?);
    } else {
        out!("{}", comparison_text(&c, &a.nav.display().to_string(), &a.truth.display().to_string()));
    }
    Ok(())
}
