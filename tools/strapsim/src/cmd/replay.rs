//! `strapsim replay`: a recorded or real IMU log as a live source of a run (or `--check`ed).

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use strapsim_bus::{Bus, DEFAULT_NOTIFY_BATCH, Pacing, WaitStrategy, Wiring};
use strapsim_protocol::{PayloadKind, Topic, ns_to_s};

use crate::args::{PaceArgs, parse_topic};
use crate::replay::{GAP_FACTOR, MEDIAN_WINDOW, Replay};
use crate::stages::{Built, Paced};

/// What `strapsim replay --help` adds.
pub const REPLAY_HELP: &str = "\
LAYOUTS (told apart by the first line):
    protocol IMU CSV   `seq,time_s,gyro_x_rad_s,...` (a run's imu_raw.csv): published with its times
    raw                a run's imu_raw.raw (STRAPRAW header): the same, flags included
    EuRoC              imu0/data.csv: `#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],
                       w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]`

EuRoC rows are instantaneous values at their stamps; the protocol's IMU sample at t is the average
over (t - dt, t]. Row k >= 1 becomes the trapezoid average of rows k-1 and k, stamped t_k - t_0 (the
first interval starts at 0; N rows give N-1 samples); temperature_c is 25 (EuRoC has none).

TIME BASE: stamps must increase strictly (a duplicate or a step back is an error naming file and
line); an interval longer than 1.5 x the median interval (of the first 1000) is a gap: an error, or
with --allow-gaps reported and replayed as one long interval.

JOINING A RUN: the replay publishes TOPIC of run RUN once --expect chain subscribers (ports
`chain/<stage>`, e.g. `strapsim stage denoise --scenario S --run RUN`, `strapsim ins --live
--scenario S --run RUN --input imu/raw`, `strapsim record --run RUN --topic nav`) are connected.
`strapsim run SCENARIO --replay LOG` does all of it in one command: the scenario's chain with the
log in place of truth and imu, recorded into a run folder.";

#[derive(Debug, Args)]
#[command(after_long_help = REPLAY_HELP)]
pub struct ReplayArgs {
    /// The IMU log: protocol IMU CSV, raw dump, or EuRoC imu0/data.csv.
    pub file: PathBuf,
    /// The IMU topic to publish on.
    #[arg(long, default_value = "imu/raw", value_parser = parse_topic)]
    pub topic: Topic,
    /// The run to join: topics are `strapsim/v2/<RUN>/<topic>`.
    #[arg(long, value_name = "RUN", required_unless_present = "check")]
    pub run: Option<String>,
    /// Chain subscribers (`chain/<name>` ports of the run's nodes) to wait for before the first
    /// sample.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub expect: usize,
    #[command(flatten)]
    pub pace: PaceArgs,
    /// Replay a log whose time base has gaps (each reported) instead of refusing it.
    #[arg(long)]
    pub allow_gaps: bool,
    /// Only read the log through the checks and print its layout, samples, period and gaps.
    #[arg(long)]
    pub check: bool,
}

pub fn run(a: &ReplayArgs) -> Result<()> {
    if a.topic.payload() != PayloadKind::Imu {
        bail!("--topic: `{}` does not carry IMU samples (use imu/ideal, imu/raw or imu/clean)", a.topic);
    }
    let speed = a.pace.speed()?;
    let log = Replay::open(&a.file, a.allow_gaps)?;
    if a.check {
        let layout = log.layout();
        let first = log.first_time_ns();
        let (samples, base) = log.check_all()?;
        out!(
            "{}: {}, {samples} samples from t = {} s, median period {} s ({} Hz), {} gaps \
             (intervals over {GAP_FACTOR} x the median of the first {MEDIAN_WINDOW})\n",
            a.file.display(),
            layout.name(),
            ns_to_s(first),
            ns_to_s(base.period_ns),
            crate::args::num(1e9 / base.period_ns as f64),
            base.gaps
        );
        return Ok(());
    }
    let Some(run) = &a.run else { bail!("strapsim replay needs --run RUN (or --check)") };
    let wiring = Wiring {
        name: "replay".into(),
        inputs: Vec::new(),
        outputs: vec![a.topic],
        expect: vec![a.expect],
        startup_timeout: None,
        strategy: WaitStrategy::Event,
        notify_batch: if speed.is_some() { 1 } else { DEFAULT_NOTIFY_BATCH },
    };
    let paced = speed.map(|speed| Paced {
        pacing: Pacing { speed, period_ns: log.period_ns(), spin: crate::cmd::stage::PACING_SPIN },
        stats_out: None,
    });
    note!("strapsim replay: {} ({}) on {} of run {run}", a.file.display(), log.layout().name(), a.topic);
    let bus = Bus::new(run, "replay")?;
    let line = Built::source(log).run_live(&bus, &wiring, paced.as_ref())?;
    note!("{line}");
    Ok(())
}
