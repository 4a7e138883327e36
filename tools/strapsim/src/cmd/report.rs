//! `strapsim report DIR`: (re)writes the run report of a run folder (`report.html`,
//! `report.md`, `report/*.svg`) from its recorded files, `scenario.toml` and `summary.json`.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;

#[derive(Debug, Args)]
#[command(after_long_help = "\
The report shows the ground track and altitude of the truth and of every navigation topic
(nav, nav/aided, instance topics such as nav/raw), their N/E/D position, velocity and attitude
errors against time, raw vs denoised gyro and accelerometer traces with a zoom, the Allan
deviation of imu_raw when the run is static and at least 300 s long, the chapter's table 3.6
(MSE/RMSE/STD of latitude, longitude, altitude and in metres) per navigation solution, and a
table of the run (scenario, preset, seed, rates, CPU per stage). CSV and raw recordings are read.
`strapsim run` writes the same report at the end of every complete run.")]
pub struct ReportArgs {
    /// The run folder (as written by `strapsim run`).
    pub dir: PathBuf,
}

pub fn run(a: &ReportArgs) -> Result<()> {
    if !a.dir.is_dir() {
        bail!("{}: not a run folder (no such directory)", a.dir.display());
    }
    let has = |f: &str| a.dir.join(f).exists();
    if !has("summary.json") && !has("scenario.toml") && crate::figures::recorded_files(&a.dir)?.is_empty() {
        bail!(
            "{}: not a run folder (no summary.json, scenario.toml or recorded topic file such as nav.csv)",
            a.dir.display()
        );
    }
    let w = crate::figures::write(&a.dir)?;
    note!(
        "strapsim report: wrote {} and {} ({} figures in {})",
        w.html.display(),
        w.markdown.display(),
        w.svgs.len(),
        a.dir.join(crate::figures::FOLDER).display()
    );
    Ok(())
}
