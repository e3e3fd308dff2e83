//! The canonical marker-track table every reader produces.

use polars::prelude::*;

/// Marker tracks of one trial in canonical units, stored wide (marker x frame) for the
/// numeric stages and exported long (one row per frame and marker) as a polars table.
///
/// Canonical frame: `x_m` along the direction of travel (+x forward), `y_m` height above
/// the ground, both metres; `time_s` seconds from the first frame of the export.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracks {
    /// Trial identifier.
    pub trial: String,
    /// Marker names, head first.
    pub markers: Vec<String>,
    /// Frame number of each sample.
    pub frame: Vec<u32>,
    /// Time of each frame, seconds, strictly increasing.
    pub time_s: Vec<f64>,
    /// `x_m[marker][frame]`, metres; `None` is a gap.
    pub x_m: Vec<Vec<Option<f64>>>,
    /// `y_m[marker][frame]`, metres; `None` is a gap.
    pub y_m: Vec<Vec<Option<f64>>>,
}

impl Tracks {
    /// Number of frames.
    pub fn n_frames(&self) -> usize {
        self.time_s.len()
    }

    /// Number of markers.
    pub fn n_markers(&self) -> usize {
        self.markers.len()
    }

    /// The long table: `trial`, `frame` (u32), `time_s` (f64), `marker` (string, head to
    /// tail within each frame), `x_m`, `y_m` (f64, null in gaps). Rows are ordered by frame,
    /// then marker.
    pub fn to_dataframe(&self) -> PolarsResult<DataFrame> {
        let n = self.n_frames() * self.n_markers();
        let mut frame = Vec::with_capacity(n);
        let mut time = Vec::with_capacity(n);
        let mut marker = Vec::with_capacity(n);
        let mut x = Vec::with_capacity(n);
        let mut y = Vec::with_capacity(n);
        for f in 0..self.n_frames() {
            for m in 0..self.n_markers() {
                frame.push(self.frame[f]);
                time.push(self.time_s[f]);
                marker.push(self.markers[m].as_str());
                x.push(self.x_m[m][f]);
                y.push(self.y_m[m][f]);
            }
        }
        let trial = vec![self.trial.as_str(); n];
        DataFrame::new(
            n,
            vec![
                Column::new("trial".into(), trial),
                Column::new("frame".into(), frame),
                Column::new("time_s".into(), time),
                Column::new("marker".into(), marker),
                Column::new("x_m".into(), x),
                Column::new("y_m".into(), y),
            ],
        )
    }
}
