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

mod calibrate;
mod frames;
mod select;

use calibrate::*;
use frames::*;
use select::*;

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
    /// For an MCAP recording: the actuator commands and the power drawn, from the topics
    /// the sidecar names (`gait.command_topic`, `gait.power_topic`).
    pub signals: Option<Box<TrialSignals>>,
}

/// The signal topics of a trial, on its clock.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrialSignals {
    /// `gait.command_topic`: one component per actuator.
    pub command: Option<crate::mcap_io::SignalTrack>,
    /// `gait.power_topic`: power, W (the first component).
    pub power: Option<crate::mcap_io::SignalTrack>,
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
    // Topics the layers outside the file name; the file's own record adds its own.
    let outside: Vec<String> = layers
        .iter()
        .chain(&sidecar)
        .flat_map(|(_, text)| crate::gait_meta::topics_in_layer(text))
        .collect();
    let read = |topics: Vec<String>| {
        read_mcap_file(
            export,
            &McapReadOptions {
                salvage: options.salvage,
                marker_names: None,
                signal_topics: topics,
            },
        )
    };
    let mut raw = read(outside)?;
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
    // A topic named only in the file's record, which came after its messages: read again.
    let wanted = meta.gait.topics();
    if wanted.iter().any(|t| missed_signal(&raw, t)) {
        raw = read(wanted)?;
    }
    let signals = trial_signals(&raw, &meta, export);
    let mut trial = trial_from_export(&raw.table, export, meta, meta_source)?;
    trial.format = SourceFormat::Mcap(Box::new(raw.info.clone()));
    trial.salvaged = raw.info.salvaged.clone();
    trial.warnings.extend(signals.1);
    trial.signals = signals.0;
    Ok((trial, raw))
}

/// Whether `topic` has messages in the file that were not read as signals.
fn missed_signal(raw: &McapExport, topic: &str) -> bool {
    let in_file: u64 = raw
        .info
        .channels
        .iter()
        .filter(|c| c.topic == topic)
        .map(|c| c.messages)
        .sum();
    let read = raw.signals.get(topic).map_or(0, |s| s.time_s.len() as u64);
    in_file > read
}

/// The command and power topics the sidecar names, with a warning for each that the file
/// does not have.
fn trial_signals(
    raw: &McapExport,
    meta: &TrialMeta,
    export: &Path,
) -> (Option<Box<TrialSignals>>, Vec<String>) {
    let mut warnings = Vec::new();
    let mut pick = |key: &str, topic: &Option<String>| {
        let topic = topic.as_ref()?;
        let track = raw.signals.get(topic).filter(|t| !t.time_s.is_empty());
        if track.is_none() {
            let topics: Vec<&str> = raw.info.channels.iter().map(|c| c.topic.as_str()).collect();
            warnings.push(format!(
                "{}: `gait.{key}` names topic `{topic}`, which has no messages in the file \
                 (topics: {})",
                export.display(),
                topics.join(", ")
            ));
        }
        track.cloned()
    };
    let command = pick("command_topic", &meta.gait.command_topic);
    let power = pick("power_topic", &meta.gait.power_topic);
    let signals =
        (command.is_some() || power.is_some()).then(|| Box::new(TrialSignals { command, power }));
    (signals, warnings)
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
        signals: None,
    })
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
