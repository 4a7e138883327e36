//! `strapsim gnss`: receiver fixes from a truth CSV (offline), or the `gnss` stage of a live
//! run.

use std::path::PathBuf;

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use strapsim_gnss::{GnssConfig, PRESETS, Receiver, unknown_preset};
use strapsim_nav::State;
use strapsim_protocol::csv::{CsvReader, CsvWriter, StateRow};
use strapsim_protocol::{Driver, GnssSample, Sample, SampleHeader, TruthSample};

use crate::args::{LiveArgs, Overrides};
use crate::cmd::stage::StageArgs;
use crate::scenario::Scenario;

fn presets_help() -> String {
    let mut s = String::from(
        "The receiver model is a [gnss] table (a scenario's, --scenario), a file of the same keys\n\
         (--config) or a preset. Keys (units in their names): preset, quality, rate_hz,\n\
         satellites, sigma_h_m, sigma_v_m, markov_sigma_h_m, markov_sigma_v_m, markov_tau_s,\n\
         velocity, vel_sigma_h_m_s, vel_sigma_v_m_s, lever_arm_m, latency_s,\n\
         dropout_probability, [[outage]] start_s + duration_s. One sample per epoch, \"no fix\"\n\
         ones included; a fix valid at t is published with the truth row of t + latency.\n\nPRESETS:\n",
    );
    for p in PRESETS {
        s += &format!("    {:<14} {}\n", p.name, p.about);
    }
    s
}

#[derive(Debug, Args)]
#[command(after_long_help = presets_help())]
pub struct GnssArgs {
    /// Truth CSV (protocol layout, e.g. from `strapsim truth --truth-out`).
    #[arg(required_unless_present = "live")]
    pub truth: Option<PathBuf>,
    /// GNSS CSV to write.
    #[arg(long, required_unless_present = "live")]
    pub out: Option<PathBuf>,
    /// A built-in receiver preset.
    #[arg(long, conflicts_with_all = ["config", "scenario"])]
    pub preset: Option<String>,
    /// A receiver file (the keys of a [gnss] table).
    #[arg(long, conflicts_with = "scenario")]
    pub config: Option<PathBuf>,
    /// The scenario whose [gnss] table and seed to use (also the live stage's scenario).
    #[arg(long)]
    pub scenario: Option<String>,
    /// Seed of the receiver's random streams [default: the scenario's, else 0].
    #[arg(long)]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub live: LiveArgs,
}

pub fn run(a: &GnssArgs) -> Result<()> {
    if a.live.live {
        let Some(scenario) = &a.scenario else { bail!("--live needs --scenario") };
        return crate::cmd::stage::run(&StageArgs::from_live(
            "gnss",
            scenario,
            &a.live,
            Overrides { seed: a.seed, ..Overrides::default() },
        )?);
    }
    let (Some(truth_path), Some(out)) = (&a.truth, &a.out) else {
        bail!("offline gnss needs TRUTH.csv and --out (or --live)")
    };
    let mut inputs = vec![("the truth", truth_path.as_path())];
    if let Some(c) = &a.config {
        inputs.push(("--config", c.as_path()));
    }
    crate::args::ensure_distinct(&inputs, &[("--out", out.as_path())])?;
    let (cfg, seed) = match (&a.preset, &a.config, &a.scenario) {
        (Some(name), _, _) => (GnssConfig::preset(name).ok_or_else(|| anyhow!(unknown_preset(name)))?, 0),
        (_, Some(path), _) => {
            let text =
                std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
            (GnssConfig::parse(&path.display().to_string(), &text)?, 0)
        }
        (_, _, Some(s)) => {
            let s = Scenario::load(s)?;
            (crate::stages::gnss_config(&s)?, s.seed)
        }
        (None, None, None) => (GnssConfig::preset("single-point").expect("a preset"), 0),
    };
    let seed = a.seed.unwrap_or(seed);
    let path = truth_path.display().to_string();
    let mut rows = CsvReader::<_, StateRow>::open(truth_path)?;
    let Some(first) = rows.next_numbered().transpose()? else {
        bail!("{path}: no data rows after the header")
    };
    let Some(second) = rows.next_numbered().transpose()? else {
        bail!("{path}: one row is not enough to know the truth sample rate")
    };
    let rate = 1e9 / (second.1.sim_time_ns - first.1.sim_time_ns) as f64;
    let receiver = Receiver::new(&cfg, seed, rate).with_context(|| format!("{path} at {rate} Hz"))?;
    let mut driver = Driver::new(receiver);
    let mut w = CsvWriter::create::<GnssSample>(out)?;
    let mut outs: Vec<GnssSample> = Vec::new();
    let (mut epochs, mut fixes, mut last) = (0u64, 0u64, (0u64, 0i64));
    let mut write = |outs: &mut Vec<GnssSample>, w: &mut CsvWriter<_>| -> Result<()> {
        for s in outs.drain(..).filter(|s| !s.header.is_end_of_stream()) {
            epochs += 1;
            fixes += u64::from(s.has_position());
            w.write(&s)?;
        }
        Ok(())
    };
    let rows = [first, second].into_iter().map(Ok).chain(rows.numbered());
    for row in rows {
        let (line, row) = row?;
        let truth = TruthSample {
            header: SampleHeader::new(row.seq, row.sim_time_ns),
            state: State::from_row(&row).to_wire(),
        };
        last = (row.seq + 1, row.sim_time_ns);
        driver.push(&truth, &mut |s| outs.push(s)).map_err(|e| anyhow!("{path}:{line}: {e}"))?;
        write(&mut outs, &mut w)?;
    }
    driver.push(&TruthSample::end_of_stream(last.0, last.1), &mut |s| outs.push(s))?;
    write(&mut outs, &mut w)?;
    w.finish()?;
    note!(
        "strapsim gnss: {epochs} epochs ({fixes} fixes) at {} Hz, seed {seed} -> {}",
        cfg.rate_hz,
        out.display()
    );
    Ok(())
}
