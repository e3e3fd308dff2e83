//! Command-line interface: the command tree, logging, exit codes and the dispatch to
//! [`crate::commands`], where every flag is documented where it is defined.

use std::io::IsTerminal as _;
use std::path::PathBuf;

use clap::{Parser, Subcommand};

use crate::commands;
use crate::commands::{
    analyze::AnalyzeArgs, batch::BatchArgs, batch::SummaryCommand, compare::CompareArgs,
    controller::ControllerCommand, convert::ConvertArgs, inspect::InspectArgs,
    reproduce::ReproduceArgs, simulate::SimulateArgs, synth::SynthArgs, track::TrackArgs,
};
use crate::error::PipelineError;

/// Motion-capture analysis of continuous-wave peristaltic worm robots (Boxerbaum 2012).
#[derive(Debug, Parser)]
#[command(name = "peristalsis", version, about, long_about = None)]
pub struct Cli {
    /// More log output on stderr (-v info, -vv debug); RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Analyze one trial: ingest, derive strain and velocity, fit the model, record.
    #[command(
        after_help = "Example:\n  peristalsis analyze fixtures/p2-semicolon-mm/trial.csv --out out\n\n\
Writes <out>/<trial>/{tracks.parquet, derived.parquet, fit.json, derived.json, summary.md, <trial>.rrd}.\n\
Exit codes: 0 ok, 1 analysis failed, 2 bad input or usage."
    )]
    Analyze(AnalyzeArgs),
    /// Track the markers of a trial video or frames folder: detection, linking, calibration.
    #[command(
        after_help = "Examples:\n  peristalsis synth --out /tmp/v/trial.mp4 --duration-s 10\n  peristalsis track /tmp/v/trial.mp4 --out out\n  peristalsis track frames/ --meta run7.toml --out out\n\n\
Writes <out>/<trial>/{tracks.parquet (metres and pixels), summary.md, report.html, <trial>.rrd}.\n\
The sidecar's [tracking] table sets the marker diameter, polarity, region of interest, minimum\n\
mass, marker count and search radius. `analyze <video>` tracks the same way and goes on to the fit.\n\
Exit codes: 0 ok, 2 bad input or usage."
    )]
    Track(TrackArgs),
    /// Show what the reader sees in an export: dialect or MCAP layout and channels (with the
    /// skipped ones), markers, frames, rate, units, gaps.
    #[command(
        after_help = "Examples:\n  peristalsis inspect fixtures/p2-comma-decimal/trial.csv\n  peristalsis inspect fixtures/mcap-python/point3_per_marker.mcap"
    )]
    Inspect(InspectArgs),
    /// Analyze every trial of an archive, in parallel and incrementally.
    #[command(
        after_help = "Example:\n  peristalsis batch archive/ --out results/ --jobs 2\n  peristalsis batch archive/ --out results/shard-3 --shard 3/8   # one Slurm array task\n  peristalsis batch fixtures/ --out results/ --baseline ci/baseline --junit junit.xml  # CI\n\n\
Writes <out>/<trial>/... for every trial, <out>/manifest.json and <out>/summary.{parquet,csv,md}.\n\
Exit codes: 0 all trials ok, 1 some trial failed (listed at the end), 2 bad usage;\n\
with --baseline the diff's: 0 nothing moved, 1 something moved, 2 bad input."
    )]
    Batch(BatchArgs),
    /// Batch summaries: `diff` compares one with an accepted baseline, `merge` joins shard
    /// outputs into one summary.
    #[command(subcommand)]
    Summary(SummaryCommand),
    /// Convert between WINanalyze CSV, MCAP and the canonical tracks Parquet.
    #[command(
        after_help = "Examples:\n  peristalsis convert fixtures/p2-semicolon-mm/trial.csv --to mcap --out /tmp/trial.mcap\n  peristalsis convert /tmp/trial.mcap --to csv --out /tmp/back.csv   # writes back.toml too\n  peristalsis convert /tmp/trial.mcap --to parquet --out /tmp/tracks.parquet\n\n\
CSV <-> MCAP keeps the raw table and the trial metadata (sidecar <-> `peristalsis.trial` record),\n\
so the calibrated tracks are unchanged. Parquet is the calibrated canonical table."
    )]
    Convert(ConvertArgs),
    /// Print where a result folder's report and recordings are, with the command to view them.
    #[command(after_help = "Example:\n  peristalsis open out/trial")]
    Open {
        /// A result folder (of `analyze`, `batch`, `compare`, `simulate` or `controller run`).
        dir: PathBuf,
    },
    /// Write a synthetic trial (export + sidecar + ground truth) from a known model.
    #[command(
        after_help = "Example:\n  peristalsis synth --out /tmp/t/trial.csv --q-strain 0.54 --q-slip 0.1 --eps-floor 0.3 \\\n      --noise-mm 0.5 --fps 100 --duration-s 20 --separator ';' --decimal-comma"
    )]
    Synth(SynthArgs),
    /// Run the 2-D dynamic simulation of ch. 7 (rapier2d), record it and analyze its feet
    /// like a trial.
    #[command(
        after_help = "Example:\n  peristalsis simulate --waves 1 --duration 9 --out out\n\n\
Writes <out>/<id>/{the analyze outputs, sim.parquet, run.json, <id>.rrd}; id default sim-<w>w-<n>s.\n\
Exit codes: 0 ok, 1 simulation or analysis failed, 2 bad parameters or usage."
    )]
    Simulate(SimulateArgs),
    /// Compare analyzed robot trials, simulations and controller runs in one table and one
    /// recording.
    #[command(
        after_help = "Example:\n  peristalsis compare out/sim-1w-12s out/sim-3w-12s out/trial --out out/comparison\n\n\
Writes <out>/{comparison.parquet, comparison.csv, comparison.md, comparison.rrd, report.html}.\n\
Exit codes: 0 ok, 1 output failed, 2 a folder is not a result folder (named in the message)."
    )]
    Compare(CompareArgs),
    /// Run the thesis comparisons: the Fig. 31 simulations, the controller presets, the
    /// committed robot fixtures, then the comparison and reproduce.md.
    #[command(
        after_help = "Example:\n  peristalsis reproduce --out repro --duration 9\n\n\
Writes <out>/{simulations,trials,comparison}/ and <out>/reproduce.md (thesis figures beside ours)."
    )]
    Reproduce(ReproduceArgs),
    /// Wilson-Cowan soft-body controller runs (ch. 8, 10, appendix): `run` and `sweep`.
    #[command(subcommand)]
    Controller(ControllerCommand),
}

/// Sets up `tracing` on stderr.
pub fn init_tracing(verbose: u8) {
    let default = match verbose {
        0 => "warn",
        1 => "info",
        _ => "debug",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .try_init();
}

/// Exit code of an error: 2 for bad input (an ingest error anywhere in the chain) or usage,
/// the pipeline's own mapping otherwise, else 1.
pub fn exit_code(err: &anyhow::Error) -> u8 {
    if err.chain().any(|e| {
        e.downcast_ref::<peristalsis_ingest::IngestError>()
            .is_some()
    }) {
        return 2;
    }
    err.chain()
        .find_map(|e| e.downcast_ref::<PipelineError>())
        .map_or(1, PipelineError::exit_code)
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Analyze(args) => commands::analyze::run(&args),
        Command::Track(args) => commands::track::run(&args),
        Command::Inspect(args) => commands::inspect::run(&args),
        Command::Batch(args) => commands::batch::run(&args),
        Command::Summary(SummaryCommand::Diff(args)) => commands::diff::run(&args),
        Command::Summary(SummaryCommand::Merge { dirs, out }) => {
            commands::batch::merge(&dirs, &out)
        }
        Command::Convert(args) => commands::convert::run(&args),
        Command::Open { dir } => commands::open::run(&dir),
        Command::Synth(args) => commands::synth::run(&args),
        Command::Simulate(args) => commands::simulate::run(&args),
        Command::Compare(args) => commands::compare::run(&args),
        Command::Reproduce(args) => commands::reproduce::run(&args),
        Command::Controller(cmd) => commands::controller::run(&cmd),
    }
}
