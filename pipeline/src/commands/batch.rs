//! `peristalsis batch` and `peristalsis summary merge`: every trial of an archive, and the
//! shards of a Slurm array joined into one summary.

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

/// Runs `peristalsis batch`.
pub fn run(args: &BatchArgs) -> anyhow::Result<()> {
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
