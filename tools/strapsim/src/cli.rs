//! The command line: the commands and their dispatch. Each command's arguments and work live in
//! its module of `cmd`; shared argument groups in `args`.

use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};

use crate::cmd;

#[derive(Debug, Parser)]
#[command(name = "strapsim", version, about = "MEMS strapdown inertial navigation chain simulator", long_about = None)]
pub struct Cli {
    /// No progress bars (they are drawn on stderr only when it is a terminal).
    #[arg(long, short = 'q', global = true)]
    pub quiet: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Launch the chain of a scenario, one process per stage, and record it into a run folder.
    Run(cmd::run::RunArgs),
    /// Run a scenario's offline twin for N seeds in parallel: per-run error metrics and the
    /// envelope (mean, ±1σ, ±3σ) of the position, velocity and attitude errors vs time.
    Montecarlo(cmd::montecarlo::MonteCarloArgs),
    /// Run the chain in real time with a latency probe: per-hop and end-to-end latency
    /// percentiles, pacing jitter, deadline misses, next to the bare iceoryx2 hop.
    Latency(cmd::latency::LatencyArgs),
    /// List the built-in scenarios.
    Scenarios,
    /// Run one stage of a scenario's chain as a live process of a run (how `run` starts them).
    Stage(cmd::stage::StageArgs),
    /// Generate the truth trajectory and the ideal IMU of a scenario (offline, or --live).
    Truth(cmd::truth::TruthArgs),
    /// Integrate IMU samples with the strapdown INS (an IMU CSV offline, or a topic --live).
    Ins(cmd::ins::InsArgs),
    /// GNSS / vision receiver fixes from a truth CSV (SPEC §9), or the gnss stage --live.
    Gnss(cmd::gnss::GnssArgs),
    /// The loosely coupled GNSS/INS filter over an IMU CSV and a GNSS CSV, or the ekf stage --live.
    Ekf(cmd::ekf::EkfArgs),
    /// Write the run report of a run folder (report.html, report.md, report/*.svg).
    Report(cmd::report::ReportArgs),
    /// Record topics of a live run to files (attach at any time).
    Record(cmd::record::RecordArgs),
    /// Bridge a run's topics to Zenoh (keys strapsim/v1/<run>/<topic>), or with --from-zenoh
    /// Zenoh keys into a local run: beyond one machine.
    #[cfg(feature = "zenoh")]
    Bridge(cmd::bridge::BridgeArgs),
    /// Publish a recorded or real IMU log (protocol CSV, raw, EuRoC) as a live source of a run.
    Replay(cmd::replay::ReplayArgs),
    /// List the live runs and topics on this machine.
    Topics,
    /// Benchmarks that print what they measured.
    #[command(subcommand)]
    Bench(cmd::bench::BenchCommand),
    /// Denoise an IMU CSV (wavelet, low-pass, moving average); SNR against a reference.
    Denoise(cmd::denoise::DenoiseArgs),
    /// Compare a nav CSV with a truth CSV (rows matched by time_s).
    Compare(cmd::compare::CompareArgs),
    /// Allan deviation of an IMU record: noise terms (IEEE Std 952 and a joint fit), plot.
    Allan(cmd::allan::AllanArgs),
    /// Apply an IMU error model (a config file or a preset) to an ideal IMU CSV.
    Imu(cmd::imu::ImuArgs),
    /// Simulate the laboratory calibration of an IMU (six positions, rate table, temperatures):
    /// bias, scale factor, misalignment by least squares, thermal fits, a calibration file.
    Calibrate(cmd::calibrate::CalibrateArgs),
    /// List the built-in IMU presets with their key figures, or print one as a file.
    Presets(cmd::imu::PresetsArgs),
    /// The wire protocol.
    Protocol(cmd::protocol::ProtocolArgs),
}

pub fn run(cli: Cli) -> Result<ExitCode> {
    crate::progress::set_quiet(cli.quiet);
    match cli.command {
        Command::Montecarlo(a) => cmd::montecarlo::run(&a),
        Command::Run(a) => return cmd::run::run(&a),
        Command::Latency(a) => return cmd::latency::run(&a),
        Command::Scenarios => cmd::scenarios::run(),
        Command::Stage(a) => cmd::stage::run(&a),
        Command::Truth(a) => cmd::truth::run(&a),
        Command::Ins(a) => cmd::ins::run(&a),
        Command::Gnss(a) => cmd::gnss::run(&a),
        Command::Ekf(a) => cmd::ekf::run(&a),
        Command::Report(a) => cmd::report::run(&a),
        Command::Record(a) => cmd::record::run(&a),
        Command::Replay(a) => cmd::replay::run(&a),
        #[cfg(feature = "zenoh")]
        Command::Bridge(a) => cmd::bridge::run(&a),
        Command::Topics => cmd::topics::run(),
        Command::Bench(c) => cmd::bench::run(&c),
        Command::Denoise(a) => cmd::denoise::run(&a),
        Command::Compare(a) => cmd::compare::run(&a),
        Command::Allan(a) => cmd::allan::run(&a),
        Command::Imu(a) => cmd::imu::run(&a),
        Command::Calibrate(a) => cmd::calibrate::run(&a),
        Command::Presets(a) => cmd::imu::run_presets(&a),
        Command::Protocol(a) => cmd::protocol::run(&a),
    }?;
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::args::{FormatArg, Overrides, PaceArgs, WaitArg, WaitArgs};
    use crate::cmd::record::RecordArgs;
    use crate::cmd::stage::StageArgs;
    use strapsim_protocol::Topic;

    fn parse(argv: &[String]) -> Command {
        let mut full = vec!["strapsim".to_owned()];
        full.extend(argv.iter().cloned());
        Cli::try_parse_from(full).unwrap_or_else(|e| panic!("{argv:?}: {e}")).command
    }

    #[test]
    fn the_command_line_is_consistent() {
        // Duplicate flags (a command's own --seed next to a flattened one, say) fail here.
        <Cli as clap::CommandFactory>::command().debug_assert();
    }

    #[test]
    fn montecarlo_takes_the_overrides_and_the_global_quiet_flag() {
        let cli = Cli::try_parse_from([
            "strapsim",
            "montecarlo",
            "turn180",
            "--runs",
            "3",
            "--seed",
            "9",
            "--preset",
            "chapter3",
            "-q",
        ])
        .unwrap();
        assert!(cli.quiet);
        match cli.command {
            Command::Montecarlo(a) => {
                assert_eq!((a.runs, a.overrides.seed, a.overrides.preset), (3, Some(9), Some("chapter3")));
            }
            other => panic!("{other:?}"),
        }
        let err = Cli::try_parse_from(["strapsim", "run", "--preset", "nope"]).unwrap_err().to_string();
        assert!(err.contains("unknown preset `nope`"), "{err}");
    }

    #[test]
    fn the_launchers_child_argv_parses_back_to_the_same_arguments() {
        let stage = StageArgs {
            name: "truth".into(),
            scenario: "runs/x/scenario.toml".into(),
            run: "x".into(),
            expect: vec![(Topic::TRUTH, 1), (Topic::IMU_IDEAL, 2)],
            input: vec![Topic::IMU_RAW],
            overrides: Overrides {
                rate: Some(1000.0),
                duration: Some(2.5),
                seed: Some(7),
                preset: Some("chapter3"),
            },
            wait: WaitArgs { wait: WaitArg::SpinThenBlock, spin_us: 50 },
            pace: PaceArgs { realtime: true, speed: 2.0 },
            pacing_out: Some("runs/x/pacing.json".into()),
            stall_timeout: 2.5,
        };
        match parse(&stage.argv()) {
            Command::Stage(back) => assert_eq!(back, stage),
            other => panic!("{other:?}"),
        }
        let rec = RecordArgs {
            run: "x".into(),
            topic: vec![Topic::NAV, Topic::TRUTH],
            out: "runs/x".into(),
            format: FormatArg::Raw,
            from_start: true,
            lossless: false,
            zenoh: true,
            link: crate::args::LinkArgs { connect: vec!["tcp/127.0.0.1:7447".into()], ..Default::default() },
            idle: crate::args::IdleArgs { idle_timeout_s: Some(2.5) },
            wait: WaitArgs::default(),
        };
        match parse(&rec.argv()) {
            Command::Record(back) => assert_eq!(back, rec),
            other => panic!("{other:?}"),
        }
    }
}
