//! `strapsim ekf`: the loosely coupled filter over an IMU CSV and a GNSS CSV (offline), or the
//! `ekf` stage of a live run.

use std::path::PathBuf;

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use strapsim_ekf::EkfStage;
use strapsim_gnss::Schedule;
use strapsim_nav::State;
use strapsim_protocol::csv::{CsvWriter, StateRow, read_all};
use strapsim_protocol::{Driver, Either, EkfStateSample, GnssSample, ImuSample, NavSample, Ports, ns_to_s};

use crate::args::{LiveArgs, Overrides};
use crate::cmd::stage::StageArgs;
use crate::scenario::Scenario;

#[derive(Debug, Args)]
#[command(after_long_help = "\
The filter's settings come from a scenario (default `aided`): its [ekf] table, its [imu]
table (the process noise, see strapsim-ekf's mapping), its [gnss] table (lever arm, the
receiver's correlated error and schedule) and its seed (the initial errors). The inputs are
merged by time, IMU first at equal times; the initial state is the row of --init-from at the
start of the first IMU interval, plus the initial errors of [ekf].")]
pub struct EkfArgs {
    /// IMU CSV (protocol layout).
    #[arg(required_unless_present = "live")]
    pub imu: Option<PathBuf>,
    /// GNSS CSV (the `gnss` layout, e.g. from `strapsim gnss`).
    #[arg(long, required_unless_present = "live")]
    pub gnss: Option<PathBuf>,
    /// Truth or nav CSV holding the initial state at the start of the first IMU interval.
    #[arg(long, required_unless_present = "live")]
    pub init_from: Option<PathBuf>,
    /// Nav CSV of the aided solution to write.
    #[arg(long, required_unless_present = "live")]
    pub out: Option<PathBuf>,
    /// Filter-state CSV (the `ekf/state` layout) to write.
    #[arg(long)]
    pub state_out: Option<PathBuf>,
    /// The scenario the settings come from (and the live stage's scenario).
    #[arg(long, default_value = "aided")]
    pub scenario: String,
    /// Seed of the initial errors [default: the scenario's].
    #[arg(long)]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub live: LiveArgs,
}

pub fn run(a: &EkfArgs) -> Result<()> {
    if a.live.live {
        return crate::cmd::stage::run(&StageArgs::from_live(
            "ekf",
            &a.scenario,
            &a.live,
            Overrides { seed: a.seed, ..Overrides::default() },
        )?);
    }
    let (Some(imu_path), Some(gnss_path), Some(init_path), Some(out)) =
        (&a.imu, &a.gnss, &a.init_from, &a.out)
    else {
        bail!("offline ekf needs IMU.csv, --gnss, --init-from and --out (or --live)")
    };
    let mut outputs = vec![("--out", out.as_path())];
    if let Some(s) = &a.state_out {
        outputs.push(("--state-out", s.as_path()));
    }
    crate::args::ensure_distinct(
        &[
            ("the IMU", imu_path.as_path()),
            ("--gnss", gnss_path.as_path()),
            ("--init-from", init_path.as_path()),
        ],
        &outputs,
    )?;
    let mut scenario = Scenario::load(&a.scenario)?;
    if let Some(seed) = a.seed {
        scenario.seed = seed;
    }
    let imu: Vec<ImuSample> = read_all(imu_path)?;
    let fixes: Vec<GnssSample> = read_all(gnss_path)?;
    let period_ns = match imu.get(1) {
        Some(s) => s.header.sim_time_ns - imu[0].header.sim_time_ns,
        None => imu[0].header.sim_time_ns,
    };
    let t0_ns = imu[0].header.sim_time_ns - period_ns;
    let init_rows: Vec<StateRow> = read_all(init_path)?;
    let Some(init) = init_rows.iter().find(|r| r.sim_time_ns == t0_ns) else {
        bail!(
            "{}: no row at t = {} s, where the first IMU interval of {} starts",
            init_path.display(),
            ns_to_s(t0_ns),
            imu_path.display()
        );
    };
    let ekf = crate::stages::ekf_filter(&scenario, &State::from_row(init).to_wire(), t0_ns, period_ns)?;
    let gnss = crate::stages::gnss_config(&scenario)?;
    let schedule = Schedule::new(gnss.rate_hz, gnss.latency_s, 1e9 / period_ns as f64).ok();
    let mut driver = Driver::new(EkfStage::new(ekf, schedule));
    let mut nav_w = CsvWriter::create::<StateRow>(out)?;
    let mut state_w = a.state_out.as_deref().map(CsvWriter::create::<EkfStateSample>).transpose()?;
    let mut outs: Vec<Either<NavSample, EkfStateSample>> = Vec::new();
    let mut write = |outs: &mut Vec<Either<NavSample, EkfStateSample>>| -> Result<()> {
        for o in outs.drain(..).filter(|o| !o.port_header().is_end_of_stream()) {
            match (o, &mut state_w) {
                (Either::First(n), _) => {
                    nav_w.write(&strapsim_nav::row_from_wire(n.header.seq, n.header.sim_time_ns, &n.state))?
                }
                (Either::Second(s), Some(w)) => w.write(&s)?,
                (Either::Second(_), None) => {}
            }
        }
        Ok(())
    };
    // Both files in time order, IMU first at equal times (the stage's merge rule).
    let (mut i, mut j) = (0, 0);
    while i < imu.len() || j < fixes.len() {
        let take_imu =
            j == fixes.len() || (i < imu.len() && imu[i].header.sim_time_ns <= fixes[j].header.sim_time_ns);
        let (input, what) = if take_imu {
            i += 1;
            (Either::First(imu[i - 1]), format!("{}:{}", imu_path.display(), i + 1))
        } else {
            j += 1;
            (Either::Second(fixes[j - 1]), format!("{}:{}", gnss_path.display(), j + 1))
        };
        driver.push(&input, &mut |o| outs.push(o)).map_err(|e| anyhow!("{what}: {e}"))?;
        write(&mut outs)?;
    }
    let ends = [
        <Either<ImuSample, GnssSample> as Ports>::marker(0, imu.len() as u64, 0),
        <Either<ImuSample, GnssSample> as Ports>::marker(1, fixes.len() as u64, 0),
    ];
    for e in ends {
        driver.push(&e, &mut |o| outs.push(o)).context("the end of the inputs")?;
    }
    write(&mut outs)?;
    nav_w.finish()?;
    if let Some(w) = state_w {
        w.finish()?;
    }
    note!(
        "strapsim ekf: {} IMU samples, {} receiver samples ({} dim, scenario {}) -> {}",
        imu.len(),
        fixes.len(),
        driver.stage.filter().dim(),
        scenario.name,
        out.display()
    );
    Ok(())
}
