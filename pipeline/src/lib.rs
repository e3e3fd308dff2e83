//! The `peristalsis` command and the jobs behind it.
//!
//! - [`cli`] is the clap tree and dispatch; [`commands`] holds one thin front end per
//!   command family (flags to job settings, job, printed result).
//! - [`trial`] takes one trial through the stages in the order they run: load (ingest) ->
//!   derive -> fit -> summary -> outputs.
//! - Jobs built on it: [`batch`] (archives), [`simulation`] (ch. 7), [`controller`] (ch. 8),
//!   [`compare`] (results side by side), [`reproduce`] (the thesis comparisons), [`synth`]
//!   (synthetic trials and videos), [`convert`] (between formats).
//! - Writers: [`output`] (atomic folders and files), [`record`] (Rerun recordings); the
//!   HTML and Markdown are rendered by `peristalsis_reports`.

#[macro_use]
pub mod stdout;
pub mod batch;
pub mod cli;
pub mod commands;
pub mod compare;
pub mod controller;
pub mod convert;
pub mod error;
pub mod output;
pub mod record;
pub mod reproduce;
pub mod simulation;
pub mod synth;
pub mod trial;

pub use error::PipelineError;
pub use trial::{Analysis, AnalyzeOptions, analyze};
