//! Command-line interface. Every flag is documented where it is defined.

use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use clap::{Args, Parser, Subcommand, ValueEnum};
use peristalsis_models::fit::Variant;

use crate::analyze::{self, AnalyzeOptions, FitMarkers};
use crate::error::PipelineError;
use crate::synth_cmd::SynthArgs;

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
    Track(crate::track_cmd::TrackArgs),
    /// Show what the reader sees in an export: dialect or MCAP layout and channels (with the
    /// skipped ones), markers, frames, rate, units, gaps.
    #[command(
        after_help = "Examples:\n  peristalsis inspect fixtures/p2-comma-decimal/trial.csv\n  peristalsis inspect fixtures/mcap-python/point3_per_marker.mcap"
    )]
    Inspect(InspectArgs),
    /// Analyze every trial of an archive, in parallel and incrementally.
    #[command(
        after_help = "Example:\n  peristalsis batch archive/ --out results/ --jobs 2\n  peristalsis batch archive/ --out results/shard-3 --shard 3/8   # one Slurm array task\n\n\
Writes <out>/<trial>/... for every trial, <out>/manifest.json and <out>/summary.{parquet,csv,md}.\n\
Exit codes: 0 all trials ok, 1 some trial failed (listed at the end), 2 bad usage."
    )]
    Batch(BatchArgs),
    /// Batch summaries: `merge` joins shard outputs into one summary.
    #[command(subcommand)]
    Summary(SummaryCommand),
    /// Convert between WINanalyze CSV, MCAP and the canonical tracks Parquet.
    #[command(
        after_help = "Examples:\n  peristalsis convert fixtures/p2-semicolon-mm/trial.csv --to mcap --out /tmp/trial.mcap\n  peristalsis convert /tmp/trial.mcap --to csv --out /tmp/back.csv   # writes back.toml too\n  peristalsis convert /tmp/trial.mcap --to parquet --out /tmp/tracks.parquet\n\n\
CSV <-> MCAP keeps the raw table and the trial metadata (sidecar <-> `peristalsis.trial` record),\n\
so the calibrated tracks are unchanged. Parquet is the calibrated canonical table."
    )]
    Convert(crate::convert::ConvertArgs),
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
    Simulate(crate::simulate::SimulateArgs),
    /// Compare analyzed robot trials, simulations and controller runs in one table and one
    /// recording.
    #[command(
        after_help = "Example:\n  peristalsis compare out/sim-1w-12s out/sim-3w-12s out/trial --out out/comparison\n\n\
Writes <out>/{comparison.parquet, comparison.csv, comparison.md, comparison.rrd, report.html}.\n\
Exit codes: 0 ok, 1 output failed, 2 a folder is not a result folder (named in the message)."
    )]
    Compare(crate::compare::CompareArgs),
    /// Run the thesis comparisons: the Fig. 31 simulations, the controller presets, the
    /// committed robot fixtures, then the comparison and reproduce.md.
    #[command(
        after_help = "Example:\n  peristalsis reproduce --out repro --duration 9\n\n\
Writes <out>/{simulations,trials,comparison}/ and <out>/reproduce.md (thesis figures beside ours)."
    )]
    Reproduce(crate::reproduce::ReproduceArgs),
    /// Wilson-Cowan soft-body controller runs (ch. 8, 10, appendix): `run` and `sweep`.
    #[command(subcommand)]
    Controller(crate::controller_cmd::ControllerCommand),
}

/// A fit variant on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum VariantArg {
    /// Q_slip only.
    Slip,
    /// Q_strain only.
    Strain,
    /// Both Q factors.
    Both,
    /// Both plus the strain clipping plane.
    #[value(name = "both_clip", alias = "both-clip")]
    BothClip,
}

impl From<VariantArg> for Variant {
    fn from(v: VariantArg) -> Self {
        match v {
            VariantArg::Slip => Variant::Slip,
            VariantArg::Strain => Variant::Strain,
            VariantArg::Both => Variant::Both,
            VariantArg::BothClip => Variant::BothClip,
        }
    }
}

/// `peristalsis analyze`.
#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// The export to analyze: a marker export (WINanalyze, DeepLabCut, SLEAP, Tracker,
    /// Kinovea, DLTdv8; detected by content), an MCAP recording, or a trial video or frames
    /// folder (tracked first, as `peristalsis track` does).
    pub export: PathBuf,
    /// Trial metadata; default: `<export stem>.toml` beside the export, else `trial.toml`
    /// in its folder, else the thesis' Table 1 defaults.
    #[arg(long, value_name = "TOML")]
    pub meta: Option<PathBuf>,
    /// Output folder; the trial's results go to `<out>/<trial id>/`.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Fit variants to run (repeatable or comma-separated); default all four. The
    /// measured-strain fit (Fig. 34) always runs.
    #[arg(long = "variant", value_enum, value_delimiter = ',')]
    pub variants: Vec<VariantArg>,
    /// Fit the head marker alone instead of all markers jointly.
    #[arg(long)]
    pub head_only: bool,
    /// Skip the Rerun recording.
    #[arg(long)]
    pub no_rrd: bool,
    /// Skip the HTML report (`report.html`).
    #[arg(long)]
    pub no_report: bool,
    /// Print the fit results as JSON on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// For a damaged MCAP file: analyze the messages before the damage and mark the trial
    /// as salvaged (in the warnings, `fit.json` and the summary).
    #[arg(long)]
    pub salvage: bool,
}

/// `peristalsis batch`.
#[derive(Debug, Args)]
pub struct BatchArgs {
    /// Archive folder: every `*.csv`, `*.mcap`, `*.h5`, video file (`*.mp4`, `*.avi`, ...)
    /// and folder of numbered PNG/TIFF frames below it is a trial (hidden folders are
    /// skipped); an `archive.toml` at any level gives sidecar defaults for the trials below it.
    pub archive: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Trials analyzed in parallel (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Process only shard i of n (0 <= i < n): the trials whose key hashes to i modulo n.
    #[arg(long, value_name = "i/n")]
    pub shard: Option<crate::batch::Shard>,
    /// Re-analyze trials whose inputs and settings are unchanged.
    #[arg(long)]
    pub force: bool,
    /// Go on past failed trials. This is the default; the flag is accepted for scripts.
    #[arg(long)]
    pub continue_on_error: bool,
    /// Skip the Rerun recordings.
    #[arg(long)]
    pub no_rrd: bool,
    /// Skip the HTML reports (each trial's and the batch's `report.html`).
    #[arg(long)]
    pub no_report: bool,
}

/// `peristalsis summary ...`.
#[derive(Debug, Subcommand)]
pub enum SummaryCommand {
    /// Merge the outputs of `batch --shard` runs into one summary.
    #[command(
        after_help = "Example:\n  peristalsis summary merge results/shard-* --out results/all"
    )]
    Merge {
        /// Output folders of the shards.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where the merged summary goes.
        #[arg(long)]
        out: PathBuf,
    },
}

/// `peristalsis inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// The export to inspect.
    pub export: PathBuf,
    /// Trial metadata (as for `analyze`).
    #[arg(long, value_name = "TOML")]
    pub meta: Option<PathBuf>,
    /// For a damaged MCAP file: show what was read before the damage.
    #[arg(long)]
    pub salvage: bool,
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
        Command::Analyze(args) => run_analyze(&args),
        Command::Track(args) => crate::track_cmd::run(&args),
        Command::Inspect(args) => run_inspect(&args),
        Command::Synth(args) => crate::synth_cmd::run(&args),
        Command::Open { dir } => {
            out!("{}", open_text(&dir)?);
            Ok(())
        }
        Command::Simulate(args) => crate::simulate::run(&args),
        Command::Compare(args) => crate::compare::run(&args),
        Command::Reproduce(args) => crate::reproduce::run(&args),
        Command::Controller(cmd) => crate::controller_cmd::run(&cmd),
        Command::Convert(args) => {
            let written = crate::convert::run(&args)?;
            for path in written {
                outln!("wrote {}", path.display());
            }
            Ok(())
        }
        Command::Batch(args) => run_batch(&args),
        Command::Summary(SummaryCommand::Merge { dirs, out }) => {
            let rows = crate::batch::merge_summaries(&dirs, &out)?;
            outln!(
                "merged {} trials from {} folders into {}",
                rows.len(),
                dirs.len(),
                out.display()
            );
            Ok(())
        }
    }
}

fn run_analyze(args: &AnalyzeArgs) -> anyhow::Result<()> {
    let mut options = AnalyzeOptions::default();
    if !args.variants.is_empty() {
        let mut variants: Vec<Variant> = args.variants.iter().map(|&v| v.into()).collect();
        variants.sort();
        variants.dedup();
        options.variants = variants;
    }
    if args.head_only {
        options.fit_markers = FitMarkers::Head;
    }
    options.write_rrd = !args.no_rrd;
    options.write_report = !args.no_report;
    let started = std::time::Instant::now();
    let trial =
        crate::track_cmd::load_with_progress(&args.export, args.meta.as_deref(), args.salvage)?;
    let analysis = analyze::analyze_loaded(trial, &options)?;
    let dir = analysis.write(&args.out, &options)?;
    tracing::info!(elapsed_ms = started.elapsed().as_millis() as u64, dir = %dir.display(), "analyzed");
    if args.json {
        let json = serde_json::to_string_pretty(&analysis.fit_json())
            .context("serialising fit results")?;
        outln!("{json}");
    } else {
        out!("{}", short_table(&analysis, &dir));
    }
    let failed: Vec<&str> = analysis
        .fits
        .iter()
        .filter(|f| !f.converged())
        .map(|f| f.variant.name())
        .collect();
    if !failed.is_empty() && failed.len() == analysis.fits.len() {
        return Err(PipelineError::Analysis {
            path: args.export.clone(),
            message: format!("no fit variant converged ({})", failed.join(", ")),
        }
        .into());
    }
    Ok(())
}

/// The short table `analyze` prints.
pub fn short_table(a: &analyze::Analysis, dir: &Path) -> String {
    let d = &a.derived;
    let mut out = format!(
        "trial {}: {} frames, {} markers, {:.3} m/min ({:.2} body lengths/min), cycle {:.3} Hz\n",
        a.trial_id(),
        d.n_frames(),
        d.markers.len(),
        d.speed.mean_speed_m_per_min,
        d.speed.body_lengths_per_min,
        d.cycle.frequency_hz
    );
    // Q values: value, then the robust 95 % interval (the independent-residual standard
    // error is in fit.json and summary.md; it is too small under autocorrelated noise).
    out.push_str(&format!(
        "{:<16} {:>10} {:>26} {:>26} {:>26} {:>12} {:>14}\n",
        "variant",
        "status",
        "Q_strain [95 %]",
        "Q_slip [95 %]",
        "eps_floor [95 %]",
        "RMSE x mm",
        "RMSE v mm/s"
    ));
    for row in a.fit_rows() {
        let est = |e: Option<peristalsis_reports::Estimate>| match e {
            Some(e) => match e.ci95 {
                Some([low, high]) => format!("{:.4} [{:.4},{:.4}]", e.value, low, high),
                None => format!("{:.4}", e.value),
            },
            None => "-".into(),
        };
        if let Some(reason) = &row.failure {
            out.push_str(&format!("{:<16} {:>10}  {reason}\n", row.variant, "FAILED"));
            continue;
        }
        out.push_str(&format!(
            "{:<16} {:>10} {:>26} {:>26} {:>26} {:>12} {:>14.2}\n",
            row.variant,
            "ok",
            est(row.q_strain),
            est(row.q_slip),
            est(row.eps_floor),
            row.rmse_position_m
                .map_or("-".into(), |r| format!("{:.3}", r * 1e3)),
            row.rmse_velocity_mps * 1e3
        ));
    }
    for w in a.warnings() {
        out.push_str(&format!("warning: {w}\n"));
    }
    out.push_str(&format!("results: {}\n", dir.display()));
    out
}

fn run_batch(args: &BatchArgs) -> anyhow::Result<()> {
    let options = crate::batch::BatchOptions {
        analyze: AnalyzeOptions {
            write_rrd: !args.no_rrd,
            write_report: !args.no_report,
            ..AnalyzeOptions::default()
        },
        jobs: args.jobs,
        shard: args.shard,
        force: args.force,
    };
    let started = std::time::Instant::now();
    let report = crate::batch::run_batch(&args.archive, &args.out, &options)?;
    outln!(
        "{} trials: {} analyzed, {} unchanged, {} failed in {:.1} s; summary: {}",
        report.rows.len(),
        report.analyzed,
        report.skipped,
        report.failed.len(),
        started.elapsed().as_secs_f64(),
        args.out.join("summary.md").display()
    );
    if !report.failed.is_empty() {
        for (id, error) in &report.failed {
            outln!("FAILED {id}: {error}");
        }
        return Err(PipelineError::Analysis {
            path: args.archive.clone(),
            message: format!(
                "{} of {} trials failed",
                report.failed.len(),
                report.rows.len()
            ),
        }
        .into());
    }
    Ok(())
}

fn run_inspect(args: &InspectArgs) -> anyhow::Result<()> {
    let report = peristalsis_ingest::inspect::inspect_with(
        &args.export,
        args.meta.as_deref(),
        &peristalsis_ingest::LoadOptions {
            salvage: args.salvage,
            ..Default::default()
        },
    )?;
    out!("{report}");
    Ok(())
}

/// What `peristalsis open` prints: the report, the recordings and how to view them.
pub fn open_text(dir: &Path) -> Result<String, PipelineError> {
    if !dir.is_dir() {
        return Err(PipelineError::Usage(format!(
            "{}: not a folder; expected a result folder of analyze, batch, compare, simulate or controller run",
            dir.display()
        )));
    }
    let report = dir.join(crate::report::REPORT_FILE);
    let mut recordings: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| PipelineError::Usage(format!("{}: {e}", dir.display())))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "rrd"))
        .collect();
    recordings.sort();
    let nested = if recordings.is_empty() {
        // A batch folder: the recordings are one level down.
        std::fs::read_dir(dir)
            .map(|entries| {
                entries
                    .flatten()
                    .filter(|e| e.path().is_dir())
                    .filter(|e| {
                        std::fs::read_dir(e.path()).is_ok_and(|mut files| {
                            files.any(|f| {
                                f.is_ok_and(|f| f.path().extension().is_some_and(|x| x == "rrd"))
                            })
                        })
                    })
                    .count()
            })
            .unwrap_or(0)
    } else {
        0
    };
    if !report.is_file() && recordings.is_empty() && nested == 0 {
        return Err(PipelineError::Usage(format!(
            "{}: no report.html and no .rrd recording here; expected a result folder",
            dir.display()
        )));
    }
    let mut out = String::new();
    if report.is_file() {
        let abs = report.canonicalize().unwrap_or(report);
        out.push_str(&format!("report:    {}\n", abs.display()));
        out.push_str(&format!(
            "  open in a browser: xdg-open {}\n",
            abs.display()
        ));
    } else {
        out.push_str("report:    (none; written unless --no-report)\n");
    }
    for rrd in &recordings {
        let abs = rrd.canonicalize().unwrap_or_else(|_| rrd.clone());
        out.push_str(&format!("recording: {}\n", abs.display()));
        out.push_str(&format!("  view: rerun {}\n", abs.display()));
    }
    if nested > 0 {
        out.push_str(&format!(
            "recordings: {nested} trial folder(s) below with a .rrd each\n  view one: rerun {}/<trial>/<trial>.rrd\n",
            dir.display()
        ));
    }
    Ok(out)
}
