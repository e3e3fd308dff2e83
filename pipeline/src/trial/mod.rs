//! One trial through the pipeline, the stages in the order they run:
//!
//! 1. [`load`]: ingest the export, recording or video with its sidecar
//!    ([`peristalsis_ingest`]; videos are tracked here);
//! 2. [`derive`]: strain, velocity, contact, cycle, speed ([`peristalsis_models::derive`]);
//!    [`gait`]: stance and swing, cycles, body wave ([`peristalsis_models::gait`]);
//! 3. [`fit`]: the position fits of eq. 3-10 and the measured-strain fit;
//! 4. [`summary`], [`json`]: what the results say, for people and for programs;
//! 5. [`write`], [`report`], [`tracking`]: the trial folder, its `report.html`, the
//!    tracking checks of a video; the recording itself is in [`crate::record`].
//!
//! [`analysis`] holds the options and the result, [`Analysis`].

pub mod analysis;
pub mod derive;
pub mod fit;
pub mod gait;
pub mod json;
pub mod load;
pub mod report;
pub mod summary;
pub mod tracking;
pub mod write;

pub use analysis::{
    Analysis, AnalyzeOptions, FitMarkers, MeasuredOutcome, analyze, analyze_loaded,
};
