//! Loading a trial: export + sidecar -> calibrated canonical [`Tracks`].

use std::path::{Path, PathBuf};

use crate::error::IngestError;
use crate::mcap_io::{
    MarkerSchema, McapExport, McapInfo, McapReadOptions, is_mcap_file, read_mcap_file,
};
use crate::meta::{AxisSign, TrialMeta};
use crate::screen::{ScreenOptions, ScreenReport, screen_columns};
use crate::tracks::{PixelTracks, Tracks};
use crate::video::{VideoTracking, is_video_input, track_video_with, tracked_export};
use crate::winanalyze::{Dialect, PointTrack, Unit, WinAnalyzeExport, read_winanalyze_file};

/// What kind of export a trial was read from.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub enum SourceFormat {
    /// A WINanalyze CSV export and its dialect.
    WinAnalyze(Dialect),
    /// An MCAP recording: layout and channels.
    Mcap(Box<McapInfo>),
    /// Tracks made in memory by a model (the simulation, the controller), not read from a
    /// file; `generator` names it (e.g. `simulation`, `controller`).
    Generated {
        /// What made the tracks.
        generator: String,
    },
}

impl SourceFormat {
    /// `winanalyze`, `deeplabcut`, `mcap` or `generated`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::WinAnalyze(d) => d.format.name(),
            Self::Mcap(_) => "mcap",
            Self::Generated { .. } => "generated",
        }
    }
}

/// Told how far tracking a video has got: `(frames done, frames in the video)`; called
/// from the detection threads.
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// Settings of [`load_trial_with`].
#[derive(Clone, Copy, Default)]
pub struct LoadOptions<'a> {
    /// For a damaged MCAP file: keep the messages before the damage and mark the trial as
    /// salvaged, instead of failing.
    pub salvage: bool,
    /// For a trial video: what to tell of the tracking's progress (a progress bar).
    pub progress: Option<Progress<'a>>,
}

impl std::fmt::Debug for LoadOptions<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoadOptions")
            .field("salvage", &self.salvage)
            .field("progress", &self.progress.is_some())
            .finish()
    }
}

/// A trial ready for analysis: calibrated tracks plus where everything came from.
#[derive(Debug, Clone)]
pub struct LoadedTrial {
    /// The sidecar metadata (defaults if there is no sidecar).
    pub meta: TrialMeta,
    /// The sidecar file used, `None` if the defaults apply.
    pub meta_source: Option<PathBuf>,
    /// Calibrated tracks, markers head first.
    pub tracks: Tracks,
    /// What the export was and how it was written.
    pub format: SourceFormat,
    /// Where a damaged MCAP file broke, when `--salvage` kept what came before.
    pub salvaged: Option<String>,
    /// Markers dropped because no frame has both of their coordinates.
    pub untracked_markers: Vec<String>,
    /// Per marker, the samples that became gaps because their confidence was below
    /// `min_confidence` (markers without any are left out).
    pub low_confidence: Vec<(String, usize)>,
    /// Glitched samples turned into gaps ([`crate::screen`]).
    pub screening: ScreenReport,
    /// Everything tolerated or decided automatically (axis flip, dropped points, ...).
    pub warnings: Vec<String>,
    /// The export file.
    pub source: PathBuf,
    /// For a trial video or frames folder: what tracking found (detections per frame, a
    /// still, the preview).
    pub video: Option<Box<VideoTracking>>,
}

/// Finds and reads the sidecar of `export`: `meta_path` if given (it must exist), else
/// [`TrialMeta::sidecar_for`] (`<stem>.toml`, then `trial.toml`), else the defaults.
pub fn resolve_meta(
    export: &Path,
    meta_path: Option<&Path>,
) -> Result<(TrialMeta, Option<PathBuf>), IngestError> {
    let source = match meta_path {
        Some(path) => Some(path.to_path_buf()),
        None => TrialMeta::sidecar_for(export),
    };
    match source {
        Some(path) => Ok((TrialMeta::from_file(&path)?, Some(path))),
        None => Ok((TrialMeta::default(), None)),
    }
}

/// Reads a WINanalyze export and its sidecar and returns calibrated tracks.
///
/// * Sidecar: `meta_path`, else `<stem>.toml` / `trial.toml` beside the export, else
///   defaults.
/// * Calibration: `x_m = x_sign * (x - origin_x) * metres_per_unit`,
///   `y_m = y_sign * (y - origin_y) * metres_per_unit`, with `metres_per_unit` from the
///   sidecar, or the unit's own factor for mm/cm/m (pixels require the sidecar value).
///   `x_sign = "auto"` flips x when the median net x displacement over the markers (last
///   valid minus first valid sample) is negative, with a warning.
/// * Time: from the time column, else `(frame - first frame) / frame_rate_hz`, else
///   `row / frame_rate_hz`; the sidecar's `frame_rate_hz` overrides the export's
///   `Frame rate:` line. `time_s` is relative to the first frame (the first sample is at
///   0 s).
/// * Frames: the frame column, else `0..n`.
/// * Markers: the sidecar's `markers` order (points not listed are dropped with a
///   warning), else every point ordered by mean calibrated x, largest (head) first.
/// * Trial id: the sidecar's `trial_id`, else the export's file stem.
///
/// An MCAP file (recognised by its magic bytes) is read with [`crate::mcap_io`]; its
/// `peristalsis.trial` record is a metadata layer below the sidecar.
pub fn load_trial(export: &Path, meta_path: Option<&Path>) -> Result<LoadedTrial, IngestError> {
    load_trial_with(export, meta_path, &LoadOptions::default())
}

/// [`load_trial`] with options.
pub fn load_trial_with(
    export: &Path,
    meta_path: Option<&Path>,
    options: &LoadOptions,
) -> Result<LoadedTrial, IngestError> {
    if is_mcap_file(export) {
        let sidecar = read_sidecar(export, meta_path)?;
        return load_mcap(export, Vec::new(), sidecar, options).map(|(trial, _)| trial);
    }
    let (meta, meta_source) = resolve_meta(export, meta_path)?;
    let (raw, video) = read_export_with(export, &meta, options.progress)?;
    let mut trial = trial_from_export(&raw, export, meta, meta_source)?;
    trial.video = video;
    Ok(trial)
}

/// The raw table of a text or HDF5 export, or of a trial video tracked with the sidecar's
/// `[tracking]` settings (then with what tracking found).
pub fn read_export(
    export: &Path,
    meta: &TrialMeta,
) -> Result<(WinAnalyzeExport, Option<Box<VideoTracking>>), IngestError> {
    read_export_with(export, meta, None)
}

/// [`read_export`], telling `progress` how far tracking a video has got.
pub fn read_export_with(
    export: &Path,
    meta: &TrialMeta,
    progress: Option<Progress<'_>>,
) -> Result<(WinAnalyzeExport, Option<Box<VideoTracking>>), IngestError> {
    if is_video_input(export) {
        let video = track_video_with(export, meta, progress)?;
        Ok((tracked_export(&video), Some(Box::new(video))))
    } else {
        Ok((read_winanalyze_file(export)?, None))
    }
}

/// The sidecar of `export` as a metadata layer (path and text): `meta_path` if given, else
/// [`TrialMeta::sidecar_for`]; `None` when there is none.
pub fn read_sidecar(
    export: &Path,
    meta_path: Option<&Path>,
) -> Result<Option<(PathBuf, String)>, IngestError> {
    let path = match meta_path {
        Some(path) => Some(path.to_path_buf()),
        None => TrialMeta::sidecar_for(export),
    };
    path.map(|path| {
        std::fs::read_to_string(&path)
            .map(|text| (path.clone(), text))
            .map_err(|source| IngestError::Io { path, source })
    })
    .transpose()
}

/// Reads an MCAP trial. Metadata layers, outermost first: `defaults` (e.g. the
/// `archive.toml`s of a batch), then the file's `peristalsis.trial` record, then the
/// trial's own `sidecar`, so a sidecar overrides the record and the record overrides
/// archive defaults. Returns the raw export too (for `inspect` and `convert`).
pub fn load_mcap(
    export: &Path,
    defaults: Vec<(PathBuf, String)>,
    sidecar: Option<(PathBuf, String)>,
    options: &LoadOptions,
) -> Result<(LoadedTrial, McapExport), IngestError> {
    let mut layers = defaults;
    let mut raw = read_mcap_file(
        export,
        &McapReadOptions {
            salvage: options.salvage,
            marker_names: None,
        },
    )?;
    if let Some(text) = raw.trial_record_toml(export)? {
        layers.push((
            PathBuf::from(format!("{}#peristalsis.trial", export.display())),
            text,
        ));
    }
    layers.extend(sidecar);
    let meta_source = layers.last().map(|(p, _)| p.clone());
    let meta = if layers.is_empty() {
        TrialMeta::default()
    } else {
        TrialMeta::from_layers(&layers)?
    };
    // PointsAnnotation points are anonymous (head to tail): the metadata's `markers` names
    // them when it has one name per point.
    if raw.info.marker_schema == Some(MarkerSchema::PointsAnnotation)
        && let Some(names) = &meta.markers
        && names.len() == raw.table.points.len()
    {
        for (point, name) in raw.table.points.iter_mut().zip(names) {
            point.name = name.clone();
        }
    }
    let mut trial = trial_from_export(&raw.table, export, meta, meta_source)?;
    trial.format = SourceFormat::Mcap(Box::new(raw.info.clone()));
    trial.salvaged = raw.info.salvaged.clone();
    Ok((trial, raw))
}

/// The calibration and selection steps of [`load_trial`] on an export already in memory;
/// `source` names the export in errors and becomes the trial id fallback, `meta_source`
/// names the sidecar. The steps, in order: the camera and the individual, the markers
/// ([`select_markers`], [`require_markers`]), each point's scale ([`point_scales`]), the
/// calibrated columns with the confidence cut-off ([`calibrate_columns`]), the glitch
/// screen, the axis sign ([`travel_sign`]), the head-to-tail order ([`head_to_tail`],
/// [`assign_actuators`]), the frames and times ([`frame_numbers`], [`frame_times`]).
pub fn trial_from_export(
    raw: &WinAnalyzeExport,
    source: &Path,
    mut meta: TrialMeta,
    meta_source: Option<PathBuf>,
) -> Result<LoadedTrial, IngestError> {
    let mut warnings = raw.warnings.clone();
    let n = raw.n_rows();
    if n == 0 {
        return Err(IngestError::NoDataRows {
            path: source.to_path_buf(),
            header_line: raw.dialect.header_line,
        });
    }
    let sidecar = meta_source.as_deref();

    // Several cameras (DLTdv8): one view is the trial. Several animals (DeepLabCut
    // `individuals`, SLEAP tracks): one is the robot.
    let viewed = choose_camera(raw, &meta, source, sidecar, &mut warnings)?;
    let candidates = choose_individual(viewed, &meta, source, sidecar, &mut warnings)?;
    let selected = select_markers(candidates, &meta, source, sidecar, &mut warnings)?;
    // Column order of every selected point, untracked ones included: without a `markers`
    // list it is the only record of where an untracked marker sat on the body.
    let column_order: Vec<String> = selected.iter().map(|p| p.name.clone()).collect();
    let (selected, untracked) = drop_untracked(selected, &mut meta);
    require_markers(&selected, &untracked, source, &mut warnings)?;
    let scales = point_scales(&selected, &meta, source, sidecar, &mut warnings)?;
    let mut columns = calibrate_columns(&selected, &scales, raw, &meta, n, &mut warnings);
    // Before the axis sign and the head-to-tail order: both use single samples (first,
    // last, mean) that one garbage number would decide.
    let names: Vec<String> = selected.iter().map(|p| p.name.clone()).collect();
    let screening = screen_columns(
        &names,
        &mut columns.x_m,
        &mut columns.y_m,
        &ScreenOptions::default(),
    );
    if travel_sign(meta.calibration.x_sign, &columns.x_m, &mut warnings) < 0.0 {
        for xs in &mut columns.x_m {
            for v in xs.iter_mut().flatten() {
                *v = -*v;
            }
        }
    }
    let order = head_to_tail(&selected, &columns.x_m, &meta, &mut warnings);
    let markers: Vec<String> = order
        .iter()
        .filter_map(|&i| selected.get(i).map(|p| p.name.clone()))
        .collect();
    if meta.markers.is_none() && !untracked.is_empty() {
        assign_actuators(
            &mut meta,
            &markers,
            &column_order,
            &untracked,
            &mut warnings,
        );
    }
    let (x_sorted, y_sorted, confidence_sorted) = columns.reordered(&order);
    let pixels = pixel_columns(&selected, &order, &x_sorted, &y_sorted);
    let frame = frame_numbers(raw, n);
    let time_s = frame_times(raw, &meta, &frame, source, &meta_source, &mut warnings)?;
    if let Some(warning) = screening.warning(|row| time_s.get(row).copied()) {
        warnings.push(warning);
    }
    let trial = meta.trial_id.clone().unwrap_or_else(|| {
        source
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "trial".to_owned())
    });
    Ok(LoadedTrial {
        meta,
        meta_source,
        tracks: Tracks {
            trial,
            markers,
            frame,
            time_s,
            x_m: x_sorted,
            y_m: y_sorted,
            confidence: columns.has_confidence.then_some(confidence_sorted),
            pixels,
        },
        format: SourceFormat::WinAnalyze(raw.dialect.clone()),
        salvaged: None,
        low_confidence: columns.low_confidence,
        untracked_markers: untracked,
        screening,
        warnings,
        source: source.to_path_buf(),
        video: None,
    })
}

/// The points of the sidecar's `markers` list in its order (an unknown name is an error
/// listing the points present; the others are dropped with a warning), else every
/// candidate.
fn select_markers<'a>(
    candidates: Vec<&'a PointTrack>,
    meta: &TrialMeta,
    source: &Path,
    sidecar: Option<&Path>,
    warnings: &mut Vec<String>,
) -> Result<Vec<&'a PointTrack>, IngestError> {
    let Some(list) = &meta.markers else {
        return Ok(candidates);
    };
    let mut chosen = Vec::with_capacity(list.len());
    for name in list {
        let point = candidates
            .iter()
            .copied()
            .find(|p| &p.name == name)
            .ok_or_else(|| IngestError::UnknownMarker {
                path: source.to_path_buf(),
                sidecar: sidecar
                    .map(Path::to_path_buf)
                    .unwrap_or_else(|| PathBuf::from("trial metadata")),
                marker: name.clone(),
                present: join_names(candidates.iter().map(|p| p.name.as_str())),
            })?;
        chosen.push(point);
    }
    let dropped: Vec<&str> = candidates
        .iter()
        .filter(|p| !list.contains(&p.name))
        .map(|p| p.name.as_str())
        .collect();
    if !dropped.is_empty() {
        warnings.push(format!(
            "points not in the sidecar's `markers` list were dropped: {}",
            join_names(dropped.iter().copied())
        ));
    }
    Ok(chosen)
}

/// At least 3 tracked markers (two segments); the never-tracked ones are named.
fn require_markers(
    selected: &[&PointTrack],
    untracked: &[String],
    source: &Path,
    warnings: &mut Vec<String>,
) -> Result<(), IngestError> {
    if selected.len() < 3 {
        let mut names = join_names(selected.iter().map(|p| p.name.as_str()));
        if !untracked.is_empty() {
            names.push_str(&format!(
                "; never tracked, so dropped: {}",
                join_names(untracked.iter().map(String::as_str))
            ));
        }
        return Err(IngestError::TooFewMarkers {
            path: source.to_path_buf(),
            found: selected.len(),
            names,
        });
    }
    if !untracked.is_empty() {
        warnings.push(format!(
            "marker(s) never tracked (no frame with both X and Y) were dropped: {}; the \
             other markers keep their actuators",
            join_names(untracked.iter().map(String::as_str))
        ));
    }
    Ok(())
}

/// Metres per file unit of each point: the calibration's scale when every point has the
/// same unit (or none), else each unit's own factor (the scale then applies to pixel and
/// unit-less points only, with a warning). Pixels or unit-less points without a scale are
/// an error that shows both ways to give one.
fn point_scales(
    selected: &[&PointTrack],
    meta: &TrialMeta,
    source: &Path,
    sidecar: Option<&Path>,
    warnings: &mut Vec<String>,
) -> Result<Vec<f64>, IngestError> {
    let cal = &meta.calibration;
    let pixels: Vec<&str> = selected
        .iter()
        .filter(|p| p.unit == Some(Unit::Px) && cal.scale().is_none())
        .map(|p| p.name.as_str())
        .collect();
    if !pixels.is_empty() {
        return Err(IngestError::PixelsWithoutCalibration {
            path: source.to_path_buf(),
            sidecar: sidecar.map(Path::to_path_buf),
            points: join_names(pixels.iter().copied()),
        });
    }
    let unitless: Vec<&str> = selected
        .iter()
        .filter(|p| p.unit.is_none() && cal.scale().is_none())
        .map(|p| p.name.as_str())
        .collect();
    if let Some(first) = unitless.first() {
        return Err(IngestError::MissingUnit {
            path: source.to_path_buf(),
            sidecar: sidecar.map(Path::to_path_buf),
            example: (*first).to_owned(),
            points: join_names(unitless.iter().copied()),
        });
    }
    let uniform = selected.windows(2).all(|w| match w {
        [a, b] => a.unit == b.unit,
        _ => true,
    });
    if let Some(scale) = cal.scale()
        && !uniform
        && selected
            .iter()
            .any(|p| p.unit.is_some_and(|u| u != Unit::Px))
    {
        warnings.push(format!(
            "the points have different units, so `calibration.metres_per_unit = {scale}` \
                 applies only to pixel and unit-less points; mm/cm/m points use their own factor"
        ));
    }
    Ok(selected
        .iter()
        .map(|p| {
            let own = p.unit.and_then(Unit::metres_per_unit);
            match (own, cal.scale()) {
                (Some(own), Some(given)) => {
                    if uniform {
                        given
                    } else {
                        own
                    }
                }
                (Some(own), None) => own,
                (None, Some(given)) => given,
                // Excluded above (pixel/unit-less without calibration is an error).
                (None, None) => f64::NAN,
            }
        })
        .collect())
}

/// The calibrated columns of the selected points, in their file order.
struct Calibrated {
    x_m: Vec<Vec<Option<f64>>>,
    y_m: Vec<Vec<Option<f64>>>,
    /// Scores as read, per point; empty unless the format has scores.
    confidence: Vec<Vec<Option<f64>>>,
    has_confidence: bool,
    /// Samples the cut-off turned into gaps, per point that lost any.
    low_confidence: Vec<(String, usize)>,
}

impl Calibrated {
    /// The columns in `order` (head first).
    #[allow(clippy::type_complexity)]
    fn reordered(
        &mut self,
        order: &[usize],
    ) -> (
        Vec<Vec<Option<f64>>>,
        Vec<Vec<Option<f64>>>,
        Vec<Vec<Option<f64>>>,
    ) {
        let mut x_sorted = Vec::with_capacity(order.len());
        let mut y_sorted = Vec::with_capacity(order.len());
        let mut confidence_sorted = Vec::with_capacity(self.confidence.len());
        for &i in order {
            x_sorted.push(self.x_m.get_mut(i).map(std::mem::take).unwrap_or_default());
            y_sorted.push(self.y_m.get_mut(i).map(std::mem::take).unwrap_or_default());
            if let Some(c) = self.confidence.get_mut(i) {
                confidence_sorted.push(std::mem::take(c));
            }
        }
        (x_sorted, y_sorted, confidence_sorted)
    }
}

/// Calibrates every point with x_sign = +1 (the sign is applied after detection): origin,
/// scale, and y flipped for image formats (y down) so that the canonical y points up.
/// Samples whose confidence is below the cut-off become gaps here, before screening and
/// derive see them (counted per point, with a warning).
fn calibrate_columns(
    selected: &[&PointTrack],
    scales: &[f64],
    raw: &WinAnalyzeExport,
    meta: &TrialMeta,
    n: usize,
    warnings: &mut Vec<String>,
) -> Calibrated {
    let cal = &meta.calibration;
    let y_sign = if raw.dialect.format.y_down() {
        -cal.y_sign
    } else {
        cal.y_sign
    };
    let cut = meta.min_confidence();
    // Only formats with scores carry a confidence table (a WINanalyze trial would build
    // one column of nulls per marker for nothing).
    let has_confidence = selected.iter().any(|p| p.confidence.is_some());
    let mut x_m: Vec<Vec<Option<f64>>> = Vec::with_capacity(selected.len());
    let mut y_m: Vec<Vec<Option<f64>>> = Vec::with_capacity(selected.len());
    let mut confidence: Vec<Vec<Option<f64>>> = Vec::with_capacity(selected.len());
    let mut low_confidence: Vec<(String, usize)> = Vec::new();
    for (p, &scale) in selected.iter().zip(scales) {
        let score = |f: usize| {
            p.confidence
                .as_ref()
                .and_then(|c| c.get(f).copied().flatten())
        };
        let keep = |f: usize| score(f).is_none_or(|c| c >= cut);
        let column = |values: &[Option<f64>], origin: f64, sign: f64| -> Vec<Option<f64>> {
            (0..n)
                .map(|f| {
                    values
                        .get(f)
                        .copied()
                        .flatten()
                        .filter(|_| keep(f))
                        .map(|v| sign * (v - origin) * scale)
                })
                .collect()
        };
        let dropped = (0..n)
            .filter(|&f| !keep(f) && p.x.get(f).copied().flatten().is_some())
            .count();
        if dropped > 0 {
            low_confidence.push((p.name.clone(), dropped));
        }
        x_m.push(column(&p.x, cal.origin_x, 1.0));
        y_m.push(column(&p.y, cal.origin_y, y_sign));
        if has_confidence {
            confidence.push((0..n).map(score).collect());
        }
    }
    if !low_confidence.is_empty() {
        let total: usize = low_confidence.iter().map(|(_, k)| k).sum();
        warnings.push(format!(
            "{total} samples with a confidence below min_confidence = {cut} became gaps: {}",
            low_confidence
                .iter()
                .map(|(m, k)| format!("{m} {k}"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    Calibrated {
        x_m,
        y_m,
        confidence,
        has_confidence,
        low_confidence,
    }
}

/// The sign that makes +x the direction of travel: the sidecar's `x_sign`, or for `auto`
/// the sign of the markers' median net displacement (a flip is a warning).
fn travel_sign(x_sign: AxisSign, x_m: &[Vec<Option<f64>>], warnings: &mut Vec<String>) -> f64 {
    match x_sign {
        AxisSign::Plus => 1.0,
        AxisSign::Minus => -1.0,
        AxisSign::Auto => {
            let mut net: Vec<f64> = x_m
                .iter()
                .filter_map(|xs| {
                    let first = xs.iter().flatten().next()?;
                    let last = xs.iter().rev().flatten().next()?;
                    Some(last - first)
                })
                .collect();
            match median(&mut net) {
                Some(m) if m < 0.0 => {
                    warnings.push(format!(
                        "x axis flipped: the median net x displacement of the markers is {m:.6} m, \
                         so export +x points against the direction of travel; set \
                         `calibration.x_sign = \"+1\"` in the sidecar to keep the export's axis"
                    ));
                    -1.0
                }
                _ => 1.0,
            }
        }
    }
}

/// The markers' head-to-tail order (indices into `selected`): the sidecar's list as given,
/// else mean x descending (head = largest x), markers without any x at the tail.
fn head_to_tail(
    selected: &[&PointTrack],
    x_m: &[Vec<Option<f64>>],
    meta: &TrialMeta,
    warnings: &mut Vec<String>,
) -> Vec<usize> {
    let mut order: Vec<usize> = (0..selected.len()).collect();
    if meta.markers.is_some() {
        return order;
    }
    let means: Vec<Option<f64>> = x_m
        .iter()
        .map(|xs| mean(xs.iter().flatten().copied()))
        .collect();
    // Ties (no x value at all, or the same mean) go by name: the source order is not a
    // property of the trial (MCAP lists markers in order of first appearance), and the
    // same data must load to the same table whatever file it came from.
    let name = |i: usize| selected.get(i).map(|p| p.name.as_str());
    order.sort_by(|&a, &b| {
        let ma = means.get(a).copied().flatten();
        let mb = means.get(b).copied().flatten();
        match (ma, mb) {
            (Some(ma), Some(mb)) => mb.total_cmp(&ma),
            (Some(_), None) => std::cmp::Ordering::Less,
            (None, Some(_)) => std::cmp::Ordering::Greater,
            (None, None) => std::cmp::Ordering::Equal,
        }
        .then_with(|| name(a).cmp(&name(b)))
    });
    let empty: Vec<&str> = order
        .iter()
        .filter(|&&i| means.get(i).copied().flatten().is_none())
        .filter_map(|&i| selected.get(i).map(|p| p.name.as_str()))
        .collect();
    if !empty.is_empty() {
        warnings.push(format!(
            "markers without any x value were placed at the tail: {}",
            join_names(empty.iter().copied())
        ));
    }
    order
}

/// With untracked markers dropped and no `markers` list, the actuator under each remaining
/// marker from its place in the export's column order (a warning when the order does not
/// follow the columns).
fn assign_actuators(
    meta: &mut TrialMeta,
    markers: &[String],
    column_order: &[String],
    untracked: &[String],
    warnings: &mut Vec<String>,
) {
    match body_slots(markers, column_order) {
        Some(slots) => {
            meta.marker_actuators = Some(match &meta.marker_actuators {
                Some(list) => slots.iter().filter_map(|&s| list.get(s).copied()).collect(),
                None => slots,
            });
        }
        None => warnings.push(format!(
            "the markers' head-to-tail order does not follow the export's column order, \
             so the actuators of the markers after the untracked {} are not known; list \
             `markers` (and `marker_actuators`) in the sidecar",
            join_names(untracked.iter().map(String::as_str))
        )),
    }
}

/// The frame number of each row: the export's frame column, else the 0-based row.
fn frame_numbers(raw: &WinAnalyzeExport, n: usize) -> Vec<u32> {
    match &raw.frame {
        Some(frames) => (0..n)
            .map(|i| {
                frames
                    .get(i)
                    .copied()
                    .unwrap_or_else(|| u32::try_from(i).unwrap_or(u32::MAX))
            })
            .collect(),
        None => (0..n)
            .map(|i| u32::try_from(i).unwrap_or(u32::MAX))
            .collect(),
    }
}

/// Frame times from 0 s: the export's time column (a warning when its step disagrees with
/// the frame rate), else frames over the sidecar's or the file's frame rate (an error when
/// there is none); strictly increasing, or an error naming both lines.
fn frame_times(
    raw: &WinAnalyzeExport,
    meta: &TrialMeta,
    frame: &[u32],
    source: &Path,
    meta_source: &Option<PathBuf>,
    warnings: &mut Vec<String>,
) -> Result<Vec<f64>, IngestError> {
    let n = frame.len();
    let file_rate = raw.dialect.metadata.frame_rate_hz();
    let rate = meta.frame_rate_hz.or(file_rate);
    if let (Some(given), Some(file)) = (meta.frame_rate_hz, file_rate)
        && given != file
    {
        warnings.push(format!(
            "the sidecar's frame_rate_hz = {given} overrides the export's frame rate {file} Hz"
        ));
    }
    let time_s: Vec<f64> = match &raw.time {
        Some(time) => {
            let seconds = time.seconds();
            let t0 = seconds.first().copied().unwrap_or(0.0);
            let time_s: Vec<f64> = (0..n)
                .map(|i| seconds.get(i).map_or(f64::NAN, |t| t - t0))
                .collect();
            if let Some(rate) = rate {
                let mut dts: Vec<f64> = time_s
                    .iter()
                    .zip(time_s.iter().skip(1))
                    .map(|(a, b)| b - a)
                    .collect();
                let mut frame_steps: Vec<f64> = frame
                    .iter()
                    .zip(frame.iter().skip(1))
                    .map(|(a, b)| f64::from(b.saturating_sub(*a)))
                    .collect();
                let frames_per_step = median(&mut frame_steps).unwrap_or(1.0);
                if let Some(dt) = median(&mut dts)
                    && (dt * rate / frames_per_step - 1.0).abs() > 0.01
                {
                    warnings.push(format!(
                        "the time column's median step {dt} s does not match the frame rate \
                         {rate} Hz; the time column is used"
                    ));
                }
            }
            time_s
        }
        None => {
            let Some(rate) = rate else {
                return Err(IngestError::MissingTime {
                    path: source.to_path_buf(),
                    header_line: raw.dialect.header_line,
                    sidecar: meta_source.clone(),
                });
            };
            let f0 = frame.first().copied().unwrap_or(0);
            frame
                .iter()
                .map(|&f| f64::from(f.saturating_sub(f0)) / rate)
                .collect()
        }
    };
    for (i, w) in time_s.windows(2).enumerate() {
        if let [a, b] = w
            && (b.is_nan() || a.is_nan() || b <= a)
        {
            let line = |r: usize| raw.row_lines.get(r).copied().unwrap_or(r + 1);
            return Err(IngestError::NotIncreasing {
                path: source.to_path_buf(),
                line: line(i + 1),
                column: 1,
                previous_line: line(i),
                what: "time",
                previous: format!("{a} s"),
                found: format!("{b} s"),
            });
        }
    }
    Ok(time_s)
}

/// The image coordinates of a pixel export (every selected point in pixels), in the
/// markers' final order, with the gaps of the calibrated columns (cut-off, screening); `None`
/// for exports in other units.
fn pixel_columns(
    selected: &[&PointTrack],
    order: &[usize],
    x_m: &[Vec<Option<f64>>],
    y_m: &[Vec<Option<f64>>],
) -> Option<PixelTracks> {
    if selected.is_empty() || selected.iter().any(|p| p.unit != Some(Unit::Px)) {
        return None;
    }
    let column = |raw: &[Option<f64>], calibrated: &[Option<f64>]| -> Vec<Option<f64>> {
        calibrated
            .iter()
            .enumerate()
            .map(|(f, c)| c.and(raw.get(f).copied().flatten()))
            .collect()
    };
    let mut pixels = PixelTracks::default();
    for (k, &i) in order.iter().enumerate() {
        let (p, xs, ys) = (selected.get(i)?, x_m.get(k)?, y_m.get(k)?);
        pixels.x_px.push(column(&p.x, xs));
        pixels.y_px.push(column(&p.y, ys));
    }
    Some(pixels)
}

/// The points seen by one camera: for a DLTdv8 file (points digitised in several cameras),
/// those of the sidecar's `camera` (default 1, with a note naming the others); all points
/// otherwise.
fn choose_camera<'a>(
    raw: &'a WinAnalyzeExport,
    meta: &TrialMeta,
    source: &Path,
    meta_source: Option<&Path>,
    warnings: &mut Vec<String>,
) -> Result<Vec<&'a PointTrack>, IngestError> {
    let mut cameras: Vec<u32> = raw.points.iter().filter_map(|p| p.camera).collect();
    cameras.sort_unstable();
    cameras.dedup();
    if cameras.is_empty() {
        if let Some(wanted) = meta.camera
            && wanted != 1
        {
            warnings.push(format!(
                "the sidecar names camera {wanted}, but the file has one view only"
            ));
        }
        return Ok(raw.points.iter().collect());
    }
    let wanted = meta.camera.unwrap_or(1);
    let listed = || {
        cameras
            .iter()
            .map(u32::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    };
    if !cameras.contains(&wanted) {
        return Err(IngestError::UnknownCamera {
            path: source.to_path_buf(),
            sidecar: meta_source.map(Path::to_path_buf),
            camera: wanted,
            present: listed(),
        });
    }
    if meta.camera.is_none() && cameras.len() > 1 {
        warnings.push(format!(
            "the file has points of {} cameras ({}); analysing camera {wanted}: set `camera` \
             in the sidecar to choose another",
            cameras.len(),
            listed()
        ));
    }
    Ok(raw
        .points
        .iter()
        .filter(|p| p.camera.is_none_or(|c| c == wanted))
        .collect())
}

/// The points of the robot: for a file with several individuals, those of the sidecar's
/// `individual` (default the first, with a warning naming the others) plus DeepLabCut's
/// `single` body parts (scene objects, e.g. a ruler); all points otherwise.
fn choose_individual<'a>(
    points: Vec<&'a PointTrack>,
    meta: &TrialMeta,
    source: &Path,
    meta_source: Option<&Path>,
    warnings: &mut Vec<String>,
) -> Result<Vec<&'a PointTrack>, IngestError> {
    const SHARED: &str = "single";
    let mut animals: Vec<&str> = Vec::new();
    for p in &points {
        if let Some(i) = p.individual.as_deref()
            && i != SHARED
            && !animals.contains(&i)
        {
            animals.push(i);
        }
    }
    let Some(&first) = animals.first() else {
        if let Some(wanted) = &meta.individual
            && points.iter().all(|p| p.individual.is_none())
        {
            warnings.push(format!(
                "the sidecar names individual `{wanted}`, but the file has no individuals"
            ));
        }
        return Ok(points);
    };
    let chosen = match &meta.individual {
        Some(wanted) => animals
            .iter()
            .copied()
            .find(|a| a == wanted)
            .ok_or_else(|| IngestError::UnknownIndividual {
                path: source.to_path_buf(),
                sidecar: meta_source.map(Path::to_path_buf),
                individual: wanted.clone(),
                present: join_names(animals.iter().copied()),
            })?,
        None => {
            if animals.len() > 1 {
                warnings.push(format!(
                    "the file has {} individuals ({}); analysing the first, `{first}`: set \
                     `individual` in the sidecar to choose another",
                    animals.len(),
                    join_names(animals.iter().copied())
                ));
            }
            first
        }
    };
    Ok(points
        .into_iter()
        .filter(|p| matches!(p.individual.as_deref(), Some(i) if i == chosen || i == SHARED))
        .collect())
}

/// Splits off the markers that have no frame with both coordinates (a marker the tracker
/// never found): they carry no information, and one of them must not stop the trial.
/// The actuator mapping of the others is kept: a `markers` list loses the names, and
/// `marker_actuators` (explicit, or the default "marker k at actuator k" of the list)
/// loses their entries. Without a `markers` list, [`body_slots`] places the others after
/// ordering.
fn drop_untracked<'a>(
    selected: Vec<&'a PointTrack>,
    meta: &mut TrialMeta,
) -> (Vec<&'a PointTrack>, Vec<String>) {
    let tracked = |p: &PointTrack| {
        p.x.iter()
            .zip(&p.y)
            .any(|(x, y)| x.is_some_and(f64::is_finite) && y.is_some_and(f64::is_finite))
    };
    if selected.iter().all(|p| tracked(p)) {
        return (selected, Vec::new());
    }
    let keep: Vec<bool> = selected.iter().map(|p| tracked(p)).collect();
    let untracked: Vec<String> = selected
        .iter()
        .zip(&keep)
        .filter(|(_, k)| !**k)
        .map(|(p, _)| p.name.clone())
        .collect();
    if let Some(list) = &meta.markers {
        let actuators: Vec<usize> = match &meta.marker_actuators {
            Some(a) => a.clone(),
            None => (0..list.len()).collect(),
        };
        let (names, actuators): (Vec<String>, Vec<usize>) = list
            .iter()
            .zip(actuators)
            .filter(|(name, _)| !untracked.contains(name))
            .map(|(name, a)| (name.clone(), a))
            .unzip();
        meta.markers = Some(names);
        meta.marker_actuators = Some(actuators);
    }
    let kept = selected
        .into_iter()
        .zip(keep)
        .filter_map(|(p, k)| k.then_some(p))
        .collect();
    (kept, untracked)
}

/// Without a `markers` list: the slot on the body (0 = head) of each marker of the
/// head-to-tail order `markers`, counting the untracked ones too, read off the export's
/// column order when the tracked markers follow it (either way round). `None` when they
/// do not, so no slot can be inferred.
fn body_slots(markers: &[String], column_order: &[String]) -> Option<Vec<usize>> {
    let ranks: Vec<usize> = markers
        .iter()
        .map(|m| column_order.iter().position(|c| c == m))
        .collect::<Option<_>>()?;
    if ranks.windows(2).all(|w| w[0] < w[1]) {
        Some(ranks)
    } else if ranks.windows(2).all(|w| w[0] > w[1]) {
        Some(ranks.iter().map(|r| column_order.len() - 1 - r).collect())
    } else {
        None
    }
}

/// Median (mean of the two middle values for an even count), reordering `values`; `None`
/// if empty.
pub(crate) fn median(values: &mut [f64]) -> Option<f64> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    // Selection, not a sort: linear, which glitch screening needs on every column.
    let (below, &mut hi, _) = values.select_nth_unstable_by(n / 2, f64::total_cmp);
    if n % 2 == 1 {
        return Some(hi);
    }
    let lo = below.iter().copied().max_by(f64::total_cmp)?;
    Some(lo + (hi - lo) / 2.0)
}

/// Mean as the sum of `v / n`, which cannot overflow for finite values; `None` if empty.
pub(crate) fn mean(values: impl Iterator<Item = f64> + Clone) -> Option<f64> {
    let n = values.clone().count();
    (n > 0).then(|| values.map(|v| v / n as f64).sum())
}

fn join_names<'a>(names: impl Iterator<Item = &'a str>) -> String {
    let list: Vec<String> = names.map(|n| format!("`{n}`")).collect();
    if list.is_empty() {
        "(none)".to_owned()
    } else {
        list.join(", ")
    }
}
