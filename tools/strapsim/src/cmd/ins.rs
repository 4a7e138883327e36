//! `strapsim ins`: integrates IMU samples with the strapdown INS (an IMU CSV offline, or a
//! topic of a live run).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use strapsim_ins::{Ins, InsConfig, SampleConvention, Scheme};
use strapsim_nav::State;
use strapsim_protocol::csv::{CsvWriter, StateRow, read_all};
use strapsim_protocol::{ImuSample, PayloadKind, Topic, ns_to_s};

use crate::args::{LiveArgs, Overrides, parse_topic};
use crate::cmd::stage::StageArgs;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SchemeArg {
    /// Coning, sculling, second-order velocity terms, mid-interval Earth terms.
    Default,
    /// The chapter's first-order scheme.
    FirstOrder,
}

impl From<SchemeArg> for Scheme {
    fn from(s: SchemeArg) -> Self {
        match s {
            SchemeArg::Default => Scheme::Default,
            SchemeArg::FirstOrder => Scheme::FirstOrder,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ConventionArg {
    /// A sample at t is the average over (t - dt, t].
    Interval,
    /// A sample at t is the value at t, held over [t, t + dt).
    Instantaneous,
}

impl From<ConventionArg> for SampleConvention {
    fn from(c: ConventionArg) -> Self {
        match c {
            ConventionArg::Interval => SampleConvention::Interval,
            ConventionArg::Instantaneous => SampleConvention::Instantaneous,
        }
    }
}

#[derive(Debug, Args)]
pub struct InsArgs {
    /// IMU CSV (protocol layout), offline.
    #[arg(required_unless_present = "live")]
    pub imu: Option<PathBuf>,
    /// Truth or nav CSV holding the initial state at the start of the first IMU interval.
    #[arg(long, required_unless_present = "live")]
    pub init_from: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = SchemeArg::Default)]
    pub scheme: SchemeArg,
    #[arg(long, value_enum, default_value_t = ConventionArg::Interval)]
    pub sample_convention: ConventionArg,
    /// Nav CSV to write (offline).
    #[arg(long, required_unless_present = "live")]
    pub out: Option<PathBuf>,
    /// The scenario (live: initial state, scheme).
    #[arg(long, required_if_eq("live", "true"))]
    pub scenario: Option<String>,
    /// The topic to integrate (live) [default: the chain's last IMU topic].
    #[arg(long, value_parser = parse_topic)]
    pub input: Option<Topic>,
    #[command(flatten)]
    pub overrides: Overrides,
    #[command(flatten)]
    pub live: LiveArgs,
}

pub fn run(a: &InsArgs) -> Result<()> {
    if a.live.live {
        let Some(scenario) = &a.scenario else { bail!("--live needs --scenario") };
        let mut stage = StageArgs::from_live("ins", scenario, &a.live, a.overrides)?;
        if let Some(input) = a.input {
            if input.payload() != PayloadKind::Imu {
                bail!("--input: `{input}` does not carry IMU samples (use imu/ideal, imu/raw or imu/clean)");
            }
            stage.input = vec![input];
        }
        return crate::cmd::stage::run(&stage);
    }
    let (Some(imu_path), Some(init_path), Some(out)) = (&a.imu, &a.init_from, &a.out) else {
        bail!("offline ins needs IMU.csv, --init-from and --out (or --live)")
    };
    crate::args::ensure_distinct(&[("the IMU", imu_path), ("--init-from", init_path)], &[("--out", out)])?;
    let (scheme, convention): (Scheme, SampleConvention) = (a.scheme.into(), a.sample_convention.into());
    let mut reader = crate::progress::open_csv::<ImuSample>(imu_path, "ins")?;
    let Some((first_line, first)) = reader.next_numbered().transpose()? else {
        bail!("{}: no data rows after the header", imu_path.display())
    };
    let second = reader.next_numbered().transpose()?;
    let period_ns = match second {
        Some((_, s)) => s.header.sim_time_ns - first.header.sim_time_ns,
        None if convention == SampleConvention::Interval => first.header.sim_time_ns,
        None => bail!("{}: one row is not enough to know the sample period", imu_path.display()),
    };
    let t0_ns = match convention {
        SampleConvention::Interval => first.header.sim_time_ns - period_ns,
        SampleConvention::Instantaneous => first.header.sim_time_ns,
    };
    let init_rows: Vec<StateRow> = read_all(init_path)?;
    let Some(init) = init_rows.iter().find(|r| r.sim_time_ns == t0_ns) else {
        bail!(
            "{}: no row at t = {} s, where the first IMU interval of {} starts ({} convention)",
            init_path.display(),
            ns_to_s(t0_ns),
            imu_path.display(),
            match convention {
                SampleConvention::Interval => "interval",
                SampleConvention::Instantaneous => "instantaneous",
            }
        );
    };
    let state = State::from_row(init).to_wire();
    let mut ins = Ins::new(&state, t0_ns, InsConfig { scheme, convention, sample_period_ns: period_ns });
    let mut w = CsvWriter::create::<StateRow>(out)?;
    let write = |w: &mut CsvWriter<_>, ins: &Ins| -> Result<()> {
        let s = ins.current();
        w.write(&strapsim_nav::row_from_wire(s.header.seq, s.header.sim_time_ns, &s.state))?;
        Ok(())
    };
    write(&mut w, &ins)?;
    let rows = std::iter::once((first_line, first)).chain(second).map(Ok).chain(reader.numbered());
    for row in rows {
        let (line, sample) = row?;
        ins.step(&sample).with_context(|| format!("{}:{line}", imu_path.display()))?;
        write(&mut w, &ins)?;
    }
    w.finish()?;
    Ok(())
}
