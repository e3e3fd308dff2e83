//! `peristalsis convert`: marker exports, MCAP, videos and `tracks.parquet` into MCAP,
//! WINanalyze CSV or the canonical Parquet table.

use std::path::PathBuf;

use clap::Args;
use peristalsis_ingest::{McapCompression, McapWriteOptions};

use crate::convert::{self, Conversion, Format};

/// `peristalsis convert`.
#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// The input: a WINanalyze CSV export, an MCAP recording or a `tracks.parquet`.
    pub input: PathBuf,
    /// Output format.
    #[arg(long, value_enum)]
    pub to: Format,
    /// Output file (default: the input's path with the new extension).
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    /// Trial metadata of the input (as for `analyze`; default: the sidecar beside it).
    #[arg(long, value_name = "TOML")]
    pub meta: Option<PathBuf>,
    /// MCAP chunk compression.
    #[arg(long, value_name = "zstd|lz4|none", default_value = "zstd")]
    pub mcap_compression: McapCompression,
    /// Write MCAP messages without chunks (and without indexes).
    #[arg(long)]
    pub mcap_unchunked: bool,
    /// For a damaged MCAP input: convert the messages before the damage.
    #[arg(long)]
    pub salvage: bool,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
}

impl ConvertArgs {
    /// The conversion these flags ask for.
    pub fn conversion(&self) -> Conversion {
        Conversion {
            input: self.input.clone(),
            to: self.to,
            out: self.out.clone(),
            meta: self.meta.clone(),
            mcap: McapWriteOptions {
                compression: self.mcap_compression,
                chunked: !self.mcap_unchunked,
                ..McapWriteOptions::default()
            },
            salvage: self.salvage,
            force: self.force,
        }
    }
}

/// Runs `peristalsis convert`: prints each file written.
pub fn run(args: &ConvertArgs) -> anyhow::Result<()> {
    for path in convert::convert(&args.conversion())? {
        outln!("wrote {}", path.display());
    }
    Ok(())
}
