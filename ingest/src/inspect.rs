//! A human-readable summary of an export, for `peristalsis inspect`.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::IngestError;
use crate::load::{
    LoadOptions, LoadedTrial, SourceFormat, load_mcap, mean, median, read_sidecar, resolve_meta,
    trial_from_export,
};
use crate::mcap_io::{McapInfo, is_mcap_file};
use crate::winanalyze::{Dialect, Unit, WinAnalyzeExport};

/// Where the reported frame rate comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum FrameRateSource {
    /// `frame_rate_hz` in the sidecar.
    Sidecar,
    /// The export's `Frame rate:` line.
    Export,
    /// Estimated from the median step of the time column.
    TimeColumn,
}

impl fmt::Display for FrameRateSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FrameRateSource::Sidecar => "sidecar frame_rate_hz",
            FrameRateSource::Export => "export `Frame rate:` line",
            FrameRateSource::TimeColumn => "median step of the time column",
        })
    }
}

/// Per-marker summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MarkerReport {
    /// Marker name.
    pub name: String,
    /// Length unit in the export.
    pub unit: Option<Unit>,
    /// Frames where both x and y are present.
    pub valid_frames: usize,
    /// Frames where x or y is missing.
    pub gap_frames: usize,
    /// Longest run of consecutive gap frames.
    pub longest_gap_frames: usize,
    /// Samples screened out as glitches (counted in `gap_frames`).
    pub glitches: usize,
    /// Mean calibrated x, metres (`None` if no x at all or no scale yet).
    pub mean_x_m: Option<f64>,
    /// Mean x in the file's own unit (pixels for image trackers).
    pub mean_x_file: Option<f64>,
    /// Mean detection confidence over the samples that have one (None: the format has no
    /// confidence).
    pub mean_confidence: Option<f64>,
    /// Samples that became gaps because their confidence was below `min_confidence`.
    pub low_confidence: usize,
}

/// What `peristalsis inspect` prints: dialect, markers, frames, rate, units, gaps.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InspectReport {
    /// The export.
    pub source: PathBuf,
    /// The sidecar used, if any.
    pub meta_source: Option<PathBuf>,
    /// Trial id.
    pub trial: String,
    /// What the export is: a WINanalyze CSV with its dialect, or an MCAP with its layout
    /// and channels (including the skipped ones and why).
    pub format: SourceFormat,
    /// Whether time comes from a time column (else from frame numbers and the frame rate).
    pub has_time_column: bool,
    /// Whether the export has a frame column.
    pub has_frame_column: bool,
    /// Number of frames.
    pub n_frames: usize,
    /// First and last frame number.
    pub frame_range: (u32, u32),
    /// Time of the last frame, seconds from the first.
    pub duration_s: f64,
    /// Frame rate in Hz, if known or estimable.
    pub frame_rate_hz: Option<f64>,
    /// Where `frame_rate_hz` comes from.
    pub frame_rate_source: Option<FrameRateSource>,
    /// Markers head first.
    pub markers: Vec<MarkerReport>,
    /// Points of the export not used as markers (not in the sidecar's `markers`).
    pub dropped_points: Vec<String>,
    /// Markers dropped because no frame has both of their coordinates.
    pub untracked_markers: Vec<String>,
    /// Glitches screened out.
    pub screening: crate::screen::ScreenReport,
    /// Extra columns (header names without unit).
    pub extras: Vec<String>,
    /// Warnings of reading and loading.
    pub warnings: Vec<String>,
    /// What `analyze` still needs before it accepts the file (a scale for pixels, a frame
    /// rate): the loader's messages. Inspect shows the file anyway, with lengths in file
    /// units and without a rate.
    pub needs: Vec<String>,
    /// Whether the file has no scale yet (mean x is then in file units only).
    pub uncalibrated: bool,
}

/// Without a scale, inspect loads a pixel file with 1 unit = 1 mm: the glitch screen's
/// thresholds (10 mm jumps, 100 m coordinates) become 10 and 100 000 pixels, which suits
/// pixels; no length in metres is reported.
const PROVISIONAL_METRES_PER_UNIT: f64 = 1e-3;

/// Without a frame rate, inspect loads the file at 1 frame per second; no rate or duration
/// is reported.
const PROVISIONAL_FRAME_RATE_HZ: f64 = 1.0;

/// Count of gap frames and the longest run of them.
fn gaps(x: &[Option<f64>], y: &[Option<f64>]) -> (usize, usize) {
    let mut count = 0;
    let mut run = 0;
    let mut longest = 0;
    for (a, b) in x.iter().zip(y) {
        if a.is_none() || b.is_none() {
            count += 1;
            run += 1;
            longest = longest.max(run);
        } else {
            run = 0;
        }
    }
    (count, longest)
}

impl InspectReport {
    /// Builds the report from a loaded trial and the raw export it came from.
    pub fn new(trial: &LoadedTrial, raw: &WinAnalyzeExport) -> Self {
        let tracks = &trial.tracks;
        let markers = tracks
            .markers
            .iter()
            .enumerate()
            .zip(tracks.x_m.iter().zip(&tracks.y_m))
            .map(|((k, name), (x, y))| {
                let scores = tracks.confidence.as_ref().and_then(|c| c.get(k));
                let (gap_frames, longest_gap_frames) = gaps(x, y);
                let point = raw.point(name);
                MarkerReport {
                    name: name.clone(),
                    unit: point.and_then(|p| p.unit),
                    valid_frames: tracks.n_frames() - gap_frames,
                    gap_frames,
                    longest_gap_frames,
                    glitches: trial
                        .screening
                        .per_marker
                        .iter()
                        .find(|(m, _)| m == name)
                        .map_or(0, |(_, n)| *n),
                    mean_x_m: mean(x.iter().flatten().copied()),
                    mean_x_file: point.and_then(|p| mean(p.x.iter().flatten().copied())),
                    mean_confidence: scores.and_then(|c| mean(c.iter().flatten().copied())),
                    low_confidence: trial
                        .low_confidence
                        .iter()
                        .find(|(m, _)| m == name)
                        .map_or(0, |(_, n)| *n),
                }
            })
            .collect();
        let (frame_rate_hz, frame_rate_source) = if let Some(r) = trial.meta.frame_rate_hz {
            (Some(r), Some(FrameRateSource::Sidecar))
        } else if let Some(r) = raw.dialect.metadata.frame_rate_hz() {
            (Some(r), Some(FrameRateSource::Export))
        } else {
            let mut dts: Vec<f64> = tracks
                .time_s
                .iter()
                .zip(tracks.time_s.iter().skip(1))
                .map(|(a, b)| b - a)
                .collect();
            match median(&mut dts) {
                Some(dt) if dt > 0.0 => (Some(1.0 / dt), Some(FrameRateSource::TimeColumn)),
                _ => (None, None),
            }
        };
        Self {
            source: trial.source.clone(),
            meta_source: trial.meta_source.clone(),
            trial: tracks.trial.clone(),
            format: trial.format.clone(),
            has_time_column: raw.time.is_some(),
            has_frame_column: raw.frame.is_some(),
            n_frames: tracks.n_frames(),
            frame_range: (
                tracks.frame.first().copied().unwrap_or(0),
                tracks.frame.last().copied().unwrap_or(0),
            ),
            duration_s: tracks.time_s.last().copied().unwrap_or(0.0),
            frame_rate_hz,
            frame_rate_source,
            markers,
            dropped_points: raw
                .points
                .iter()
                .filter(|p| {
                    !tracks.markers.contains(&p.name) && !trial.untracked_markers.contains(&p.name)
                })
                .map(|p| p.name.clone())
                .collect(),
            untracked_markers: trial.untracked_markers.clone(),
            screening: trial.screening.clone(),
            extras: raw.extras.iter().map(|e| e.name.clone()).collect(),
            warnings: trial.warnings.clone(),
            needs: Vec::new(),
            uncalibrated: false,
        }
    }
}

/// Reads an export like [`crate::load_trial`] and summarizes it. Fails with the same
/// errors as loading.
pub fn inspect(export: &Path, meta_path: Option<&Path>) -> Result<InspectReport, IngestError> {
    inspect_with(export, meta_path, &LoadOptions::default())
}

/// [`inspect`] with load options (`--salvage`).
pub fn inspect_with(
    export: &Path,
    meta_path: Option<&Path>,
    options: &LoadOptions,
) -> Result<InspectReport, IngestError> {
    if is_mcap_file(export) {
        let sidecar = read_sidecar(export, meta_path)?;
        let (trial, raw) = load_mcap(export, Vec::new(), sidecar, options)?;
        return Ok(InspectReport::new(&trial, &raw.table));
    }
    let (mut meta, meta_source) = resolve_meta(export, meta_path)?;
    let (raw, _) = crate::load::read_export(export, &meta)?;
    // A new tracker file has no sidecar yet, and inspect is how a user learns its body
    // parts to write one: load it with provisional values and say what analyze needs.
    let mut needs = Vec::new();
    let (mut uncalibrated, mut no_rate) = (false, false);
    let trial = loop {
        match trial_from_export(&raw, export, meta.clone(), meta_source.clone()) {
            Ok(trial) => break trial,
            Err(
                e
                @ (IngestError::PixelsWithoutCalibration { .. } | IngestError::MissingUnit { .. }),
            ) if !uncalibrated => {
                needs.push(e.to_string());
                uncalibrated = true;
                meta.calibration.metres_per_unit = Some(PROVISIONAL_METRES_PER_UNIT);
            }
            Err(e @ IngestError::MissingTime { .. }) if !no_rate => {
                needs.push(e.to_string());
                no_rate = true;
                meta.frame_rate_hz = Some(PROVISIONAL_FRAME_RATE_HZ);
            }
            Err(e) => return Err(e),
        }
    };
    let mut report = InspectReport::new(&trial, &raw);
    if uncalibrated {
        report.uncalibrated = true;
        for m in &mut report.markers {
            m.mean_x_m = None;
        }
        // Its size is in provisional metres.
        report.screening.worst = None;
    }
    if no_rate {
        report.frame_rate_hz = None;
        report.frame_rate_source = None;
        report.duration_s = f64::NAN;
    }
    report.needs = needs;
    Ok(report)
}

impl fmt::Display for InspectReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.write_sources(f)?;
        match &self.format {
            SourceFormat::WinAnalyze(d) => write_table_format(f, d)?,
            SourceFormat::Mcap(info) => write_mcap_layout(f, info)?,
            SourceFormat::Generated { generator } => {
                writeln!(f, "generated:  by {generator}")?;
            }
        }
        self.write_frames(f)?;
        self.write_markers(f)?;
        self.write_dropped(f)?;
        self.write_glitches(f)?;
        if !self.extras.is_empty() {
            writeln!(f, "extras:     {}", self.extras.join(", "))?;
        }
        for w in &self.warnings {
            writeln!(f, "warning:    {w}")?;
        }
        Ok(())
    }
}

impl InspectReport {
    /// The `export:`, `sidecar:`, `trial:` and `not ready:` lines.
    fn write_sources(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "export:     {}", self.source.display())?;
        match &self.meta_source {
            Some(p) => writeln!(f, "sidecar:    {}", p.display())?,
            None => writeln!(f, "sidecar:    (none, defaults)")?,
        }
        writeln!(f, "trial:      {}", self.trial)?;
        for need in &self.needs {
            writeln!(f, "not ready:  {need}")?;
        }
        Ok(())
    }

    /// The `frames:`, `time:` and `rate:` lines.
    fn write_frames(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "frames:     {} (frame {}..{}, {}), duration {}",
            self.n_frames,
            self.frame_range.0,
            self.frame_range.1,
            if self.has_frame_column {
                "frame column"
            } else {
                "numbered from 0"
            },
            if self.duration_s.is_finite() {
                format!("{:.6} s", self.duration_s)
            } else {
                "unknown (no frame rate)".to_owned()
            }
        )?;
        writeln!(
            f,
            "time:       {}",
            if self.has_time_column {
                "time column (relative to the first frame)"
            } else {
                "frame numbers / frame rate"
            }
        )?;
        match (self.frame_rate_hz, self.frame_rate_source) {
            (Some(r), Some(src)) => writeln!(f, "rate:       {r} Hz ({src})")?,
            _ => writeln!(f, "rate:       unknown")?,
        }
        Ok(())
    }

    /// The `markers:` line and the table of markers (confidence columns only for formats
    /// that have one).
    fn write_markers(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "markers:    {} (head first)", self.markers.len())?;
        let width = self
            .markers
            .iter()
            .map(|m| m.name.chars().count())
            .max()
            .unwrap_or(4)
            .max(4);
        // Confidence columns only for formats that have one.
        let scored = self.markers.iter().any(|m| m.mean_confidence.is_some());
        writeln!(
            f,
            "  {:<width$}  unit  valid  gaps  longest gap  glitches  {:>10}{}",
            "name",
            if self.uncalibrated {
                format!(
                    "mean x [{}]",
                    self.markers
                        .first()
                        .and_then(|m| m.unit)
                        .map_or("file unit", Unit::as_str)
                )
            } else {
                "mean x [m]".to_owned()
            },
            if scored { "  mean conf  low conf" } else { "" }
        )?;
        for m in &self.markers {
            let confidence = if scored {
                format!(
                    "  {:>9}  {:>8}",
                    m.mean_confidence
                        .map_or_else(|| "-".to_owned(), |c| format!("{c:.3}")),
                    m.low_confidence
                )
            } else {
                String::new()
            };
            writeln!(
                f,
                "  {:<width$}  {:<4}  {:>5}  {:>4}  {:>11}  {:>8}  {:>10}{confidence}",
                m.name,
                m.unit.map_or("-", Unit::as_str),
                m.valid_frames,
                m.gap_frames,
                m.longest_gap_frames,
                m.glitches,
                if self.uncalibrated {
                    m.mean_x_file
                        .map_or_else(|| "-".to_owned(), |x| format!("{x:.1}"))
                } else {
                    m.mean_x_m
                        .map_or_else(|| "-".to_owned(), |x| format!("{x:.4}"))
                },
            )?;
        }
        Ok(())
    }

    /// The `dropped:` and `untracked:` lines, when there are such points.
    fn write_dropped(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.dropped_points.is_empty() {
            writeln!(
                f,
                "dropped:    {} (not in the sidecar's `markers`)",
                self.dropped_points.join(", ")
            )?;
        }
        if !self.untracked_markers.is_empty() {
            writeln!(
                f,
                "untracked:  {} (no frame with both X and Y; dropped)",
                self.untracked_markers.join(", ")
            )?;
        }
        Ok(())
    }

    /// The `glitches:` line: none (with the jump threshold), or the samples turned into
    /// gaps and the marker swaps.
    fn write_glitches(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "glitches:   {}",
            match self.screening.samples {
                0 => format!(
                    "none (no marker jumped {} {} or more away and back)",
                    crate::screen::ScreenOptions::default().min_jump_m * 1e3,
                    if self.uncalibrated { "units" } else { "mm" }
                ),
                n => format!(
                    "{n} sample(s) turned into gaps{}",
                    self.screening
                        .swaps
                        .iter()
                        .map(|s| format!(
                            "; `{}` and `{}` swapped in {} frame(s)",
                            s.markers.0, s.markers.1, s.frames
                        ))
                        .collect::<String>()
                ),
            }
        )
    }
}

/// The format lines of a text or HDF5 export: format, container, tracking or dialect,
/// title and metadata lines, unit.
fn write_table_format(f: &mut fmt::Formatter<'_>, d: &Dialect) -> fmt::Result {
    writeln!(f, "format:     {}", d.format.name())?;
    if d.format.is_hdf5() {
        writeln!(f, "container:  HDF5")?;
    } else if d.format == crate::TextFormat::Video {
        writeln!(
            f,
            "tracking:   markers detected and linked in every frame (sidecar \
             [tracking]); x, y in pixels, y down"
        )?;
    } else {
        writeln!(
            f,
            "dialect:    {}, separator {}, decimal {}, {}{}, header at line {}{}",
            d.encoding,
            d.separator,
            if d.decimal_comma { "comma" } else { "point" },
            d.line_ending,
            if d.bom { ", UTF-8 BOM" } else { "" },
            d.header_line,
            if d.unit_row { ", unit row" } else { "" },
        )?;
    }
    for title in &d.metadata.title {
        writeln!(f, "title:      {title}")?;
    }
    for (k, v) in &d.metadata.pairs {
        writeln!(f, "metadata:   {k}: {v}")?;
    }
    writeln!(
        f,
        "unit:       {}",
        d.unit.map_or("mixed or none (see markers)", Unit::as_str)
    )
}

/// The lines of an MCAP file: size and writer, layout, marker schema, every channel,
/// metadata records, salvage state.
fn write_mcap_layout(f: &mut fmt::Formatter<'_>, info: &McapInfo) -> fmt::Result {
    writeln!(
        f,
        "mcap:       {} bytes, profile `{}`, written by `{}`",
        info.file_bytes, info.profile, info.library
    )?;
    writeln!(
        f,
        "layout:     {} chunk(s){}, {}, {}, {} message(s)",
        info.chunks,
        if info.compressions.is_empty() {
            String::new()
        } else {
            format!(" ({})", info.compressions.join(", "))
        },
        if info.has_summary {
            "summary section"
        } else {
            "no summary section"
        },
        if info.indexed {
            "indexed"
        } else {
            "not indexed"
        },
        info.messages
    )?;
    writeln!(
        f,
        "schema:     {}",
        info.marker_schema.map_or("(none)", |s| s.name())
    )?;
    for c in &info.channels {
        writeln!(
            f,
            "channel:    {} `{}` schema `{}` ({}), {} message(s): {}",
            c.id,
            c.topic,
            c.schema,
            c.message_encoding,
            c.messages,
            c.skipped
                .as_ref()
                .map_or_else(|| "used".to_owned(), |why| format!("skipped: {why}"))
        )?;
    }
    if !info.metadata_records.is_empty() {
        writeln!(f, "records:    {}", info.metadata_records.join(", "))?;
    }
    if let Some(s) = &info.salvaged {
        writeln!(f, "SALVAGED:   {s}")?;
    }
    Ok(())
}
