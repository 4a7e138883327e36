//! `strapsim truth`: the truth trajectory and the ideal IMU of a scenario, to files (or live).

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use strapsim_protocol::csv::{CsvWriter, StateRow};
use strapsim_protocol::{ImuSample, ns_to_s};

use crate::args::{LiveArgs, Overrides, PaceArgs};
use crate::cmd::stage::StageArgs;
use crate::progress::{Progress, Unit};
use crate::scenario::Scenario;

/// Segment reference, shown by `strapsim truth --help`.
pub const SEGMENT_HELP: &str = "\
SCENARIO FILES (TOML, units in key names, unknown keys rejected):

    name = \"my-flight\"            # optional
    imu_rate_hz = 100.0
    duration_s = 600.0            # optional: cut short, or cruise on after the last segment
    [initial]
    lat_deg = 45.0                # also lon_deg, alt_m (required)
    speed_m_s = 100.0             # along body x (default 0); heading_deg, pitch_deg, roll_deg (0)
    [[segment]]
    kind = \"turn\"
    heading_change_deg = 90.0

SEGMENT KINDS (profiles are smooth: continuous angular rate and acceleration):
    cruise | hold   duration_s
    accelerate      duration_s, speed_change_m_s | target_speed_m_s
    turn            heading_change_deg (+ = right), bank_deg, roll_time_s (default 3)
                    coordinated: roll in, yaw rate g·tan(roll)/V, roll out
    climb           altitude_change_m (+ = up), pitch_deg, pitch_time_s (default 5)
    attitude        duration_s, roll_change_deg, pitch_change_deg, heading_change_deg
    body            duration_s, body_rates_deg_s = [p, q, r] (w.r.t. NED), accel_m_s2 = [x, y, z]
                    (body axes), ramp_s (default min(1, duration/4))

RANGES (a value outside its range is an error that names it, its line and the range):
    imu_rate_hz [1, 1e6] Hz; duration_s and every segment's (0, 1e7] s, the whole scenario at most
    1e7 s; speeds [0, 10000] m/s, speed_change_m_s [-10000, 10000]; heading, roll and their
    changes [-3600, 3600] deg; bank_deg (0, 80], climb pitch_deg (0, 60], initial pitch [-89, 89];
    lat_deg [-89, 89], lon_deg [-180, 180], alt_m [-1000, 100000], altitude_change_m [-1e6, 1e6];
    body_rates_deg_s [-3600, 3600], accel_m_s2 [-10000, 10000]; roll/pitch/ramp times (0, 10000] s.

STAGE TABLES: [imu] (an error model: preset = \"NAME\" and overrides; calibration = \"FILE\"
compensates its output with a file of `strapsim calibrate`), [denoise], [ins] (scheme), [gnss],
[ekf]; see the README. [ins.NAME] runs a second INS, the process ins.NAME,
next to the one the chain has: it integrates `input` (default imu/NAME) and publishes nav/NAME
(nav_NAME.csv), e.g. navigation without denoising next to it:
    [ins.raw]
    input = \"imu/raw\"           # optional here; scheme = \"...\" (default: the [ins] scheme)

OUTPUT: truth rows are the state AT time_s (row 0 = initial state); IMU rows hold the average
rate and specific force over (time_s - dt, time_s], body axes forward-right-down.";

#[derive(Debug, Args)]
#[command(after_long_help = truth_help())]
pub struct TruthArgs {
    /// A built-in scenario name (see `strapsim scenarios`) or a TOML file.
    #[arg(required_unless_present = "from_csv")]
    pub scenario: Option<String>,
    /// A recorded trajectory instead of a scenario (protocol truth CSV, or a plain
    /// `time_s,lat_deg,lon_deg,alt_m,roll_deg,pitch_deg,yaw_deg` table; see below), interpolated;
    /// the ideal IMU at --rate (default 100 Hz).
    #[arg(long, value_name = "CSV", conflicts_with_all = ["scenario", "live"])]
    pub from_csv: Option<PathBuf>,
    /// Truth CSV to write (offline).
    #[arg(long, required_unless_present = "live")]
    pub truth_out: Option<PathBuf>,
    /// Ideal IMU CSV to write (offline).
    #[arg(long, required_unless_present = "live")]
    pub imu_out: Option<PathBuf>,
    #[command(flatten)]
    pub overrides: Overrides,
    #[command(flatten)]
    pub live: LiveArgs,
    /// Publish at the IMU rate against absolute CLOCK_MONOTONIC deadlines (live).
    #[command(flatten)]
    pub pace: PaceArgs,
    /// Write pacing statistics (JSON) here at the end (with --realtime).
    #[arg(long)]
    pub pacing_out: Option<PathBuf>,
}

fn truth_help() -> String {
    format!("{SEGMENT_HELP}\n\n{}", crate::fitted::FROM_CSV_HELP)
}

pub fn run(a: &TruthArgs) -> Result<()> {
    if let Some(csv) = &a.from_csv {
        return crate::fitted::run(csv, a);
    }
    let Some(scenario) = a.scenario.as_deref() else {
        bail!("strapsim truth needs a SCENARIO or --from-csv")
    };
    if a.live.live {
        let mut stage = StageArgs::from_live("truth", scenario, &a.live, a.overrides)?;
        stage.pace = a.pace;
        stage.pacing_out = a.pacing_out.clone();
        return crate::cmd::stage::run(&stage);
    }
    let (Some(truth_out), Some(imu_out)) = (&a.truth_out, &a.imu_out) else {
        bail!("offline truth needs --truth-out and --imu-out (or --live)")
    };
    let scenario_file = std::path::Path::new(scenario);
    crate::args::ensure_distinct(
        &[("the scenario", scenario_file)],
        &[("--truth-out", truth_out), ("--imu-out", imu_out)],
    )?;
    let s = Scenario::load_with(scenario, &a.overrides)?;
    let mut g = s.generator()?;
    let mut tw = CsvWriter::create::<StateRow>(truth_out)?;
    let mut iw = CsvWriter::create::<ImuSample>(imu_out)?;
    let init = g.initial();
    tw.write(&strapsim_nav::row_from_wire(init.header.seq, init.header.sim_time_ns, &init.state))?;
    let mut n = 0u64;
    let bar = Progress::new("truth", g.planned_samples(), Unit::Samples);
    while let Some((imu, truth)) = g.step()? {
        iw.write(&imu)?;
        tw.write(&strapsim_nav::row_from_wire(truth.header.seq, truth.header.sim_time_ns, &truth.state))?;
        n += 1;
        if n.is_multiple_of(256) {
            bar.set(n);
        }
    }
    drop(bar);
    tw.finish()?;
    iw.finish()?;
    note!(
        "strapsim truth: {}: {n} IMU samples at {} Hz ({} s) -> {}, {}",
        s.name,
        s.trajectory.imu_rate_hz,
        ns_to_s(g.time_ns(n)),
        truth_out.display(),
        imu_out.display()
    );
    Ok(())
}
