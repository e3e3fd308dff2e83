//! `peristalsis inspect`: what the reader sees in an export, without analysing it.

use std::path::PathBuf;

use clap::Args;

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

/// Runs `peristalsis inspect`.
pub fn run(args: &InspectArgs) -> anyhow::Result<()> {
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
