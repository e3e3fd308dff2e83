//! `peristalsis compare`: analyzed trials, simulations and controller runs in one table,
//! one report and one recording.

use std::path::PathBuf;

use clap::Args;

use crate::compare;

/// `peristalsis compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Result folders (of `analyze`, `simulate`, `controller run`) or folders holding them
    /// (e.g. a batch output).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder for comparison.{parquet,csv,md,rrd} and report.html; it must not be
    /// one of the inputs or hold one.
    #[arg(long)]
    pub out: PathBuf,
    /// Title of the report (default "Comparison").
    #[arg(long)]
    pub title: Option<String>,
    /// Skip the Rerun recording.
    #[arg(long)]
    pub no_rrd: bool,
}

/// `peristalsis compare`.
pub fn run(args: &CompareArgs) -> anyhow::Result<()> {
    let options = compare::CompareOptions {
        title: args.title.clone().unwrap_or_else(|| "Comparison".into()),
        write_rrd: !args.no_rrd,
    };
    let runs = compare::compare(&args.dirs, &args.out, &options)?;
    out!(
        "{}",
        compare::comparison_markdown(&options.title, &runs)
            .split("\n## ")
            .next()
            .unwrap_or("")
    );
    outln!("\nresults: {}", args.out.display());
    Ok(())
}
