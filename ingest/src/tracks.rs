//! The canonical marker-track table every reader produces.

use std::path::Path;

use polars::prelude::*;

use crate::error::IngestError;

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
    /// `confidence[marker][frame]`: the tracker's detection score (DeepLabCut likelihood,
    /// SLEAP score) of the sample as read, also where the cut-off made it a gap; `None` for
    /// formats without scores.
    pub confidence: Option<Vec<Vec<Option<f64>>>>,
    /// The image coordinates the metres came from, for pixel sources (trackers' pixel
    /// files, tracked video); `None` otherwise.
    pub pixels: Option<PixelTracks>,
}

/// Image coordinates of every marker, pixels: origin at the top-left pixel's centre, y down,
/// as the video or tracker file has them; gaps where the calibrated track has gaps.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PixelTracks {
    /// `x_px[marker][frame]`.
    pub x_px: Vec<Vec<Option<f64>>>,
    /// `y_px[marker][frame]`, down.
    pub y_px: Vec<Vec<Option<f64>>>,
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
    /// tail within each frame), `x_m`, `y_m` (f64, null in gaps), `confidence` (f64, null
    /// where the format has none), and for pixel sources `x_px`, `y_px` (image
    /// coordinates, y down). Rows are ordered by frame, then marker.
    pub fn to_dataframe(&self) -> PolarsResult<DataFrame> {
        let n = self.n_frames() * self.n_markers();
        let mut frame = Vec::with_capacity(n);
        let mut time = Vec::with_capacity(n);
        let mut marker = Vec::with_capacity(n);
        let mut x = Vec::with_capacity(n);
        let mut y = Vec::with_capacity(n);
        let mut confidence: Vec<Option<f64>> = Vec::with_capacity(n);
        for f in 0..self.n_frames() {
            for m in 0..self.n_markers() {
                frame.push(self.frame[f]);
                time.push(self.time_s[f]);
                marker.push(self.markers[m].as_str());
                x.push(self.x_m[m][f]);
                y.push(self.y_m[m][f]);
                confidence.push(
                    self.confidence
                        .as_ref()
                        .and_then(|c| c.get(m)?.get(f).copied().flatten()),
                );
            }
        }
        let trial = vec![self.trial.as_str(); n];
        let mut columns = vec![
            Column::new("trial".into(), trial),
            Column::new("frame".into(), frame),
            Column::new("time_s".into(), time),
            Column::new("marker".into(), marker),
            Column::new("x_m".into(), x),
            Column::new("y_m".into(), y),
            Column::new("confidence".into(), confidence),
        ];
        if let Some(p) = &self.pixels {
            // Same row order as above: frame-major, markers head to tail.
            let long = |wide: &[Vec<Option<f64>>]| -> Vec<Option<f64>> {
                (0..self.n_frames())
                    .flat_map(|f| {
                        (0..self.n_markers())
                            .map(move |m| wide.get(m).and_then(|c| c.get(f).copied().flatten()))
                    })
                    .collect()
            };
            columns.push(Column::new("x_px".into(), long(&p.x_px)));
            columns.push(Column::new("y_px".into(), long(&p.y_px)));
        }
        DataFrame::new(n, columns)
    }

    /// Rebuilds tracks from the long table of [`Tracks::to_dataframe`] (e.g. a
    /// `tracks.parquet`); `path` names the table in errors. Markers keep the order of the
    /// first frame's rows (head first); a marker absent from a frame is a gap there.
    pub fn from_dataframe(df: &DataFrame, path: &Path) -> Result<Self, IngestError> {
        let bad = |message: String| invalid_table(path, message);
        let column = |name: &str, dtype: &DataType| -> Result<Series, IngestError> {
            let c = df.column(name).map_err(|_| {
                bad(format!(
                    "no column `{name}`; expected the columns trial, frame, time_s, marker, x_m, y_m"
                ))
            })?;
            c.as_materialized_series()
                .cast(dtype)
                .map_err(|e| bad(format!("column `{name}`: {e}")))
        };
        let trial_col = column("trial", &DataType::String)?;
        let frame_col = column("frame", &DataType::UInt32)?;
        let time_col = column("time_s", &DataType::Float64)?;
        let marker_col = column("marker", &DataType::String)?;
        let x_col = column("x_m", &DataType::Float64)?;
        let y_col = column("y_m", &DataType::Float64)?;
        let s = |e: PolarsError| bad(e.to_string());
        let trials = trial_col.str().map_err(s)?;
        let frames = frame_col.u32().map_err(s)?;
        let times = time_col.f64().map_err(s)?;
        let names = marker_col.str().map_err(s)?;
        let xs = x_col.f64().map_err(s)?;
        let ys = y_col.f64().map_err(s)?;
        // Optional: tables written before the column existed have none.
        let confidence_col = match df.column("confidence") {
            Ok(_) => Some(column("confidence", &DataType::Float64)?),
            Err(_) => None,
        };
        let scores = confidence_col
            .as_ref()
            .map(|c| c.f64())
            .transpose()
            .map_err(s)?;
        // Optional too: only pixel sources have image coordinates.
        let px_cols = match (df.column("x_px"), df.column("y_px")) {
            (Ok(_), Ok(_)) => Some((
                column("x_px", &DataType::Float64)?,
                column("y_px", &DataType::Float64)?,
            )),
            _ => None,
        };
        let px = px_cols
            .as_ref()
            .map(|(x, y)| Ok::<_, PolarsError>((x.f64()?, y.f64()?)))
            .transpose()
            .map_err(s)?;
        let trial = trials.get(0).unwrap_or("trial").to_owned();
        let columns = LongColumns {
            frames,
            times,
            names,
            xs,
            ys,
            scores,
            px,
        };
        let rows = LongRows::read(&columns, df.height(), path)?;
        Ok(rows.into_tracks(trial, px.is_some()))
    }
}

/// The typed columns of the long table (confidence and image coordinates optional).
struct LongColumns<'a> {
    frames: &'a UInt32Chunked,
    times: &'a Float64Chunked,
    names: &'a StringChunked,
    xs: &'a Float64Chunked,
    ys: &'a Float64Chunked,
    scores: Option<&'a Float64Chunked>,
    px: Option<(&'a Float64Chunked, &'a Float64Chunked)>,
}

/// One sample of the long table: (marker, frame, x_m, y_m, confidence, x_px, y_px).
type Cell = (
    usize,
    usize,
    Option<f64>,
    Option<f64>,
    Option<f64>,
    Option<f64>,
    Option<f64>,
);

/// The long table read row by row: frames and times, markers in order of first
/// appearance, and every sample.
#[derive(Default)]
struct LongRows {
    markers: Vec<String>,
    index: std::collections::HashMap<String, usize>,
    frame: Vec<u32>,
    time_s: Vec<f64>,
    cells: Vec<Cell>,
}

impl LongRows {
    /// Reads the `height` rows of `columns`; a null frame, time or marker is an error.
    fn read(columns: &LongColumns<'_>, height: usize, path: &Path) -> Result<Self, IngestError> {
        let bad = |message: String| invalid_table(path, message);
        let mut rows = Self::default();
        for row in 0..height {
            let line = row + 1;
            let f = columns
                .frames
                .get(row)
                .ok_or_else(|| bad(format!("row {line}: `frame` is null")))?;
            let t = columns
                .times
                .get(row)
                .ok_or_else(|| bad(format!("row {line}: `time_s` is null")))?;
            let name = columns
                .names
                .get(row)
                .ok_or_else(|| bad(format!("row {line}: `marker` is null")))?;
            rows.frame_of_row(line, f, t, path)?;
            let m = rows.marker_number(name);
            rows.cells.push((
                m,
                rows.frame.len() - 1,
                columns.xs.get(row),
                columns.ys.get(row),
                columns.scores.and_then(|c| c.get(row)),
                columns.px.and_then(|(x, _)| x.get(row)),
                columns.px.and_then(|(_, y)| y.get(row)),
            ));
        }
        Ok(rows)
    }

    /// Starts a new frame for a row of frame `f` at time `t` unless the row continues the
    /// last frame; frames must not go back and the time of a new frame must increase.
    #[inline]
    fn frame_of_row(
        &mut self,
        line: usize,
        f: u32,
        t: f64,
        path: &Path,
    ) -> Result<(), IngestError> {
        match self.frame.last() {
            Some(&last) if last == f => {}
            Some(&last) if f < last => {
                return Err(invalid_table(
                    path,
                    format!(
                        "row {line}: frame {f} after frame {last}; expected rows ordered by frame"
                    ),
                ));
            }
            _ => {
                if let Some(&last_t) = self.time_s.last()
                    && t <= last_t
                {
                    return Err(invalid_table(
                        path,
                        format!("row {line}: time_s {t} does not increase over {last_t}"),
                    ));
                }
                self.frame.push(f);
                self.time_s.push(t);
            }
        }
        Ok(())
    }

    /// The number of marker `name`, a new marker numbered after the known ones.
    #[inline]
    fn marker_number(&mut self, name: &str) -> usize {
        match self.index.get(name) {
            Some(&m) => m,
            None => {
                self.markers.push(name.to_owned());
                self.index.insert(name.to_owned(), self.markers.len() - 1);
                self.markers.len() - 1
            }
        }
    }

    /// The wide tracks: every sample at its marker and frame (non-finite values as
    /// gaps), confidence only when some sample has one, pixels when the table has them.
    fn into_tracks(self, trial: String, has_pixels: bool) -> Tracks {
        let Self {
            markers,
            frame,
            time_s,
            cells,
            ..
        } = self;
        let n = frame.len();
        let mut x_m = vec![vec![None; n]; markers.len()];
        let mut y_m = vec![vec![None; n]; markers.len()];
        let mut confidence = vec![vec![None; n]; markers.len()];
        let mut pixels = has_pixels.then(|| PixelTracks {
            x_px: vec![vec![None; n]; markers.len()],
            y_px: vec![vec![None; n]; markers.len()],
        });
        let mut any_score = false;
        for (m, f, x, y, c, xp, yp) in cells {
            x_m[m][f] = x.filter(|v| v.is_finite());
            y_m[m][f] = y.filter(|v| v.is_finite());
            confidence[m][f] = c.filter(|v| v.is_finite());
            any_score |= confidence[m][f].is_some();
            if let Some(p) = &mut pixels {
                p.x_px[m][f] = xp.filter(|v| v.is_finite());
                p.y_px[m][f] = yp.filter(|v| v.is_finite());
            }
        }
        Tracks {
            trial,
            markers,
            frame,
            time_s,
            x_m,
            y_m,
            confidence: any_score.then_some(confidence),
            pixels,
        }
    }
}

/// The error of a bad long table at `path`.
fn invalid_table(path: &Path, message: String) -> IngestError {
    IngestError::InvalidTable {
        path: path.to_path_buf(),
        message,
    }
}

/// Reads a `tracks.parquet` (see [`Tracks::from_dataframe`]).
pub fn read_tracks_parquet(path: &Path) -> Result<Tracks, IngestError> {
    let file = std::fs::File::open(path).map_err(|source| IngestError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let df = ParquetReader::new(file)
        .finish()
        .map_err(|e| IngestError::InvalidTable {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    Tracks::from_dataframe(&df, path)
}
