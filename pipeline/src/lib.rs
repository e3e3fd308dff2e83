//! The stages of the peristalsis pipeline and the `peristalsis` command.
//!
//! `analyze` = ingest ([`peristalsis_ingest`]) -> [`derive`] -> fit
//! ([`peristalsis_models::fit`]) -> outputs (Parquet, JSON, Markdown, Rerun `.rrd`).

#[macro_use]
pub mod stdout;
pub mod analyze;
pub mod batch;
pub mod cli;
pub mod compare;
pub mod controller_cmd;
pub mod controller_record;
pub mod convert;
pub mod derive;
pub mod error;
pub mod output;
pub mod record;
pub mod report;
pub mod reproduce;
pub mod simulate;
pub mod synth;
pub mod synth_cmd;
pub mod synth_video;
pub mod track_cmd;
pub mod tracking_qa;

pub use analyze::{Analysis, AnalyzeOptions, analyze};
pub use error::PipelineError;
