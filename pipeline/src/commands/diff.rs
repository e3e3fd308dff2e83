//! `peristalsis summary diff`, and the flags `batch --baseline` shares with it: a batch
//! summary against an accepted baseline, with tolerances, a JUnit file and GitHub Actions
//! annotations.

use std::io::Write as _;
use std::path::PathBuf;

use clap::Args;

use crate::batch::diff::{self, SummaryDiff, ToleranceSpec, junit, print};
use crate::error::PipelineError;
use crate::output::write_atomic;

/// `peristalsis summary diff`.
#[derive(Debug, Args)]
pub struct DiffArgs {
    /// The accepted results: a batch output folder (or any folder holding its
    /// `summary.parquet`), or the `summary.parquet` file.
    pub baseline: PathBuf,
    /// The results to check: a batch output folder or its `summary.parquet`.
    pub results: PathBuf,
    #[command(flatten)]
    pub check: CheckArgs,
}

/// How a diff is judged and reported; shared by `summary diff` and `batch --baseline`.
#[derive(Debug, Clone, Default, Args)]
pub struct CheckArgs {
    /// Tolerance of a summary column, replacing its default: an absolute difference
    /// (`both_clip_q_slip=0.01`), a percentage of the baseline value (`speed_mps=2%`), or
    /// `inf` (not checked). `*` matches any characters (`*_rmse_position_m=10%`); a later
    /// flag wins. Repeat for more fields. A name that matches no number column of the
    /// baseline is an error (exit 2). Defaults: the baseline's 95 % interval where it has
    /// one, else 1 % of the baseline value (at least 1e-6); integers and text exact.
    #[arg(
        long = "tolerance",
        value_name = "FIELD=ABS|REL%",
        requires = "baseline"
    )]
    pub tolerances: Vec<ToleranceSpec>,
    /// Write a JUnit XML file: one test case per trial, one failure per moved field.
    #[arg(long, value_name = "FILE", requires = "baseline")]
    pub junit: Option<PathBuf>,
}

/// Runs `peristalsis summary diff`.
pub fn run(args: &DiffArgs) -> anyhow::Result<()> {
    let diff = diff::diff_paths(&args.baseline, &args.results, &args.check.tolerances)?;
    report(&diff, &args.check)
}

/// Writes the JUnit file, prints the table of what moved, the verdict and (under GitHub
/// Actions) the annotations and job summary; an error (exit 1) when something moved.
pub fn report(diff: &SummaryDiff, check: &CheckArgs) -> anyhow::Result<()> {
    let rows = print::rows(diff);
    if let Some(path) = &check.junit {
        write_atomic(path, junit::junit_xml(diff).as_bytes())?;
    }
    if !rows.is_empty() {
        out!("{}", print::table(&rows));
    }
    if let Some(note) = print::not_compared(diff) {
        outln!("{note}");
    }
    outln!("{}", print::escape_controls(&print::verdict(diff)));
    if std::env::var("GITHUB_ACTIONS").as_deref() == Ok("true") {
        out!("{}", print::github_annotations(&rows));
        append_job_summary(&print::markdown(diff, &rows));
    }
    if diff.moved() {
        let moved = diff.trials.iter().filter(|t| !t.changes.is_empty()).count();
        return Err(PipelineError::Moved(print::escape_controls(&format!(
            "{moved} of {} trials moved against the baseline {}",
            diff.trials.len(),
            diff.baseline.display()
        )))
        .into());
    }
    Ok(())
}

/// Appends to the job summary GitHub Actions shows on the run's page
/// (`$GITHUB_STEP_SUMMARY`); a failure is only logged.
fn append_job_summary(markdown: &str) {
    let Some(path) = std::env::var_os("GITHUB_STEP_SUMMARY") else {
        return;
    };
    let written = std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(&path)
        .and_then(|mut f| f.write_all(markdown.as_bytes()));
    if let Err(e) = written {
        tracing::warn!(
            "cannot append to $GITHUB_STEP_SUMMARY ({}): {e}",
            PathBuf::from(path).display()
        );
    }
}
