//! `peristalsis batch` and `peristalsis summary merge`: every trial of an archive, and the
//! shards of a Slurm array joined into one summary; `batch --baseline` ends with the
//! `summary diff` of [`super::diff`].

use std::path::PathBuf;

use clap::{Args, Subcommand};

use crate::error::PipelineError;
use crate::trial::AnalyzeOptions;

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
    /// At the end, compare the summary with this accepted baseline (a batch output folder
    /// or its `summary.parquet`), as `summary diff` does: the exit code is then the diff's
    /// (0 nothing moved, 1 something moved, a trial failing that did not fail in the
    /// baseline included, 2 bad input). Read before the batch starts; not with --shard.
    #[arg(long, value_name = "DIR")]
    pub baseline: Option<PathBuf>,
    #[command(flatten)]
    pub check: super::diff::CheckArgs,
}

/// `peristalsis summary ...`.
#[derive(Debug, Subcommand)]
pub enum SummaryCommand {
    /// Compare a batch summary with an accepted baseline: added, missing and changed trials
    /// and every field that moved beyond its tolerance.
    #[command(after_help = DIFF_HELP)]
    Diff(super::diff::DiffArgs),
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

const DIFF_HELP: &str = "Examples:\n  peristalsis summary diff ci/baseline results --junit results/junit.xml\n  \
peristalsis summary diff ci/baseline results --tolerance '*_q_slip=0.02' --tolerance speed_mps=5%\n\n\
Prints the table of what moved (trial, field, baseline, now, difference, tolerance) and a verdict; \
under GitHub Actions (GITHUB_ACTIONS=true) also ::error annotations and the job summary.\n\
Exit codes: 0 nothing moved, 1 something moved, 2 bad input (not a batch output, an unknown field).";

/// Runs `peristalsis batch`.
pub fn run(args: &BatchArgs) -> anyhow::Result<()> {
    // The baseline is read first, so that a bad one stops the job before the analyses.
    let baseline = match &args.baseline {
        Some(_) if args.shard.is_some() => {
            return Err(PipelineError::Usage(
                "--baseline compares a whole batch: run `summary merge` on the shards, then \
                 `summary diff`"
                    .into(),
            )
            .into());
        }
        Some(dir) => {
            let table = crate::batch::diff::SummaryTable::read(dir)?;
            crate::batch::diff::check_tolerances(&table, &args.check.tolerances)?;
            Some(table)
        }
        None => None,
    };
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
    for (id, error) in &report.failed {
        outln!("FAILED {id}: {error}");
    }
    if let Some(base) = baseline {
        let now = crate::batch::diff::SummaryTable::read(&args.out)?;
        let diff = crate::batch::diff::diff_tables(&base, &now, &args.check.tolerances)?;
        return super::diff::report(&diff, &args.check);
    }
    if !report.failed.is_empty() {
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

/// Runs `peristalsis summary merge`.
pub fn merge(dirs: &[PathBuf], out: &std::path::Path) -> anyhow::Result<()> {
    let rows = crate::batch::merge_summaries(dirs, out)?;
    outln!(
        "merged {} trials from {} folders into {}",
        rows.len(),
        dirs.len(),
        out.display()
    );
    Ok(())
}
