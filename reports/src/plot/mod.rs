//! Plots as inline SVG strings, drawn with plotters' SVG backend.
//!
//! Axes, ticks and labels are plotters' `<text>` and `<polyline>` elements (so text stays
//! selectable). Heatmap cells are the one exception: plotters writes one `<rect>` of about
//! 100 bytes per cell, so a 12 x 800 kymograph would cost 1 MB; here cells are quantised to
//! [`COLOUR_LEVELS`] colours, merged into runs along each row and written as one `<path>`
//! per colour (about 15 bytes per run) underneath plotters' axes.
//!
//! Data that cannot be drawn (no finite value, mismatched lengths) gives a [`Figure`] with a
//! note instead of an SVG, never an error: errors are reserved for a failing backend.
//!
//! Line plots are in `lines`, heatmaps in `heatmap`, strip plots and histograms in
//! `distribution`, the gait diagram in `gait`; this module holds the figure, the sizes and
//! the range helpers.

use serde::Serialize;

use crate::ReportError;

mod distribution;
mod gait;
mod heatmap;
mod lines;

pub use distribution::{histogram, median, strip_plot};
pub use gait::{GaitBars, gait_diagram};
pub use heatmap::{HeatY, Heatmap, Scale, downsample, heatmap};
pub use lines::{Axes, Line, decimate, line_panels, line_plot};

/// Width of every plot, px.
pub const WIDTH: u32 = 860;
/// Height of a line plot, px.
pub const HEIGHT: u32 = 340;
/// A line keeps at most this many points (min/max per bucket, so peaks survive).
pub const MAX_LINE_POINTS: usize = 1600;
/// A heatmap keeps at most this many columns (block means along time).
pub const MAX_HEATMAP_COLUMNS: usize = 800;
/// A heatmap keeps at most this many rows.
pub const MAX_HEATMAP_ROWS: usize = 150;
/// A heatmap keeps at most this many cells (columns are reduced further to fit).
pub const MAX_HEATMAP_CELLS: usize = 40_000;
/// Colours of a continuous heatmap scale.
pub const COLOUR_LEVELS: usize = 32;
/// Font family of every label.
const FONT: &str = "sans-serif";

/// One entry of a plot's HTML legend.
#[derive(Debug, Clone, Serialize)]
pub struct LegendEntry {
    /// Series name (escaped by the template).
    pub label: String,
    /// `#rrggbb`.
    pub colour: String,
    /// Drawn dashed.
    pub dashed: bool,
}

/// A plot ready for the page: an inline SVG, or a note saying why there is none.
#[derive(Debug, Clone, Serialize)]
pub struct Figure {
    /// `data-plot` name, stable for tests.
    pub name: String,
    /// Caption (escaped by the template).
    pub caption: String,
    /// The drawing.
    pub svg: Option<String>,
    /// Why nothing was drawn, or what was left out.
    pub note: Option<String>,
    /// Series names and colours.
    pub legend: Vec<LegendEntry>,
}

impl Figure {
    /// A drawn figure, without note or legend.
    pub fn drawn(name: &str, caption: &str, svg: String) -> Self {
        Self {
            name: name.into(),
            caption: caption.into(),
            svg: Some(svg),
            note: None,
            legend: Vec::new(),
        }
    }

    /// A figure with nothing drawn.
    pub fn note(name: &str, caption: &str, note: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            caption: caption.into(),
            svg: None,
            note: Some(note.into()),
            legend: Vec::new(),
        }
    }
}

/// Turns a backend error into [`ReportError::Plot`] naming plot `name`.
fn plot_err<E: std::fmt::Display>(name: &str) -> impl Fn(E) -> ReportError + '_ {
    move |e| ReportError::Plot {
        plot: name.to_string(),
        message: e.to_string(),
    }
}

/// Range of the finite values, or `None`.
pub fn finite_range(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// Widens an empty range so plotters can draw it; adds `margin` (share of the span) on
/// both sides.
fn padded((lo, hi): (f64, f64), margin: f64) -> (f64, f64) {
    let span = hi - lo;
    if span.abs() <= f64::EPSILON * lo.abs().max(1.0) * 16.0 {
        let d = if lo.abs() > 0.0 { lo.abs() * 0.05 } else { 1.0 };
        return (lo - d, hi + d);
    }
    (lo - span * margin, hi + span * margin)
}
