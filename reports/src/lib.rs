//! Human-facing outputs of peristalsis. This crate renders plain data (no polars, no rerun
//! types) into Markdown (`summary.md`) and self-contained HTML reports with inline SVG plots
//! (`report.html`); the pipeline fills the structs.
//!
//! HTML reports: [`trial_html`], [`batch_html`], [`comparison_html`], [`controller_html`],
//! [`simulation_html`]. Every plot sits in `<figure class="plot" data-plot="NAME">` holding
//! exactly one inline `<svg>`; a plot that cannot be drawn (no finite data) is a
//! `<figure class="plot-empty" data-plot="NAME">` with a note. See docs/html-reports.md.

mod batch;
pub mod colour;
mod comparison;
mod controller;
mod format;
pub mod gait;
pub mod markdown;
mod page;
pub mod plot;
mod simulation;
mod trial;

pub use batch::{BatchReport, BatchRow, SummaryRow, batch_html};
pub use comparison::{ComparisonReport, ComparisonRun, SourceKind, comparison_html};
pub use controller::{
    ControllerReport, ControllerRun, ControllerSweep, WaveMeasures, controller_html,
};
pub use format::estimate as format_estimate;
pub use gait::{GaitSummary, gait_markdown};
pub use markdown::{
    ConfidenceSummary, Estimate, FitRow, MarkerConfidence, MarkerTracking, Stance, ThesisReference,
    TrackingSummary, TrialSummary, fit_table_markdown, stance_notes, tracking_markdown,
    trial_markdown,
};
pub use plot::GaitBars;
pub use simulation::{SimulationReport, simulation_html};
pub use trial::{
    FittedCurve, TrackedStill, TrackingFrames, TrackingReport, TrialReport, tracking_html,
    trial_html,
};

/// Why a report could not be rendered. Bad or degenerate data is never an error (the page
/// shows a note); these are failures of the drawing backend or the templates.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A plot failed to draw.
    #[error("plot `{plot}`: {message}")]
    Plot {
        /// `data-plot` name.
        plot: String,
        /// Backend message.
        message: String,
    },
    /// A template failed to render.
    #[error("template `{template}`: {message}")]
    Template {
        /// Template name.
        template: String,
        /// Engine message with the failing line.
        message: String,
    },
}
