//! Rerun recordings, written headless to `.rrd` files: one analyzed trial ([`trial`]), a
//! tracked video ([`video`]), their default layouts ([`blueprint`]), reading one back
//! ([`read`]), and what every recording shares: names, colours, errors and the atomic
//! writer. The jobs' own recordings sit next to the jobs (`simulation::rrd`,
//! `controller::rrd`, `compare::rrd`) and write through this module.
//!
//! [`write_rrd`] logs everything through a [`re_sdk::RecordingStream`] whose only sink encodes
//! the messages, as the SDK hands them over, into a temporary file next to the destination; once
//! the stream is flushed and dropped, the end-of-stream marker and RRD footer are written, the
//! file is fsynced and renamed onto the destination. A reader never sees a half-written file,
//! and every I/O or encoding error is reported (the SDK's own `FileSink` only logs errors it
//! meets while writing the footer, and writes the footer only when the sink is dropped).
//!
//! All per-frame data is sent column-wise with [`re_sdk::RecordingStream::send_columns`]: one call
//! (one chunk) per entity, never one call per frame.
//!
//! [`read_rrd_summary`] decodes such a file back into per-entity row counts and timelines.

use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError};

use re_sdk::external::re_log_encoding::{CrateVersion, EncodeError, Encoder, EncodingOptions};
use re_sdk::log::{LogMsg, TimeColumn};
use re_sdk::sink::{CallbackSink, LogSink, SinkFlushError};
use re_sdk::{
    EntityPath, EntityPathPart, RecordingStream, RecordingStreamBuilder, RecordingStreamError,
    SerializationError, SerializedComponentColumn,
};
use re_sdk_types::archetypes::{Points2D, Transform3D};
use re_sdk_types::components::{Color, Radius};

mod blueprint;
mod read;
mod trial;
mod video;

pub use read::{EntitySummary, RrdSummary, read_rrd_summary};
pub use trial::{FittedHeadCurve, RecordingInput, write_rrd, write_rrd_with};
pub use video::{
    ENTITY_VIDEO_FRAME, ENTITY_VIDEO_MARKERS, FrameAxis, VideoLayer, write_tracking_rrd,
};

/// Application id of every recording written by this module.
pub const APPLICATION_ID: &str = "peristalsis";

/// Name of the duration timeline (seconds from the first frame, from [`RecordingInput::time_s`]).
pub const TIMELINE_TIME: &str = "time";

/// Name of the sequence timeline (frame numbers, from [`RecordingInput::frame`]).
pub const TIMELINE_FRAME: &str = "frame";

/// Entity of the per-frame marker points.
pub const ENTITY_MARKERS: &str = "markers";

/// Entity of the per-frame body polyline.
pub const ENTITY_BODY: &str = "body";

/// Entity of the segment × frame strain tensor.
pub const ENTITY_KYMOGRAPH: &str = "strain/kymograph";

/// Entity of the fit table text document.
pub const ENTITY_FIT: &str = "fit";

/// Entity of the trial metadata text document.
pub const ENTITY_METADATA: &str = "metadata";

/// Entity of the tracking facts of `peristalsis track` recordings.
pub const ENTITY_TRACKING: &str = "tracking";

/// Name of the measured (as opposed to fitted) head series.
pub const MEASURED_SERIES: &str = "measured";

/// Failure to write (or read back) a trial recording; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The input slices are inconsistent (wrong lengths, non-finite times, …).
    #[error("invalid recording input for {path}: {reason}")]
    InvalidInput {
        /// Destination file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The Rerun SDK rejected the data or could not start its pipeline.
    #[error("rerun SDK error while recording {path}: {source}")]
    Sdk {
        /// Destination file.
        path: PathBuf,
        /// SDK error.
        #[source]
        source: Box<RecordingStreamError>,
    },
    /// A component batch could not be serialized or partitioned into columns.
    #[error("failed to serialize {what} for {path}: {source}")]
    Serialization {
        /// Destination file.
        path: PathBuf,
        /// Which entity/archetype.
        what: String,
        /// Serialization error.
        #[source]
        source: SerializationError,
    },
    /// Flushing the recording pipeline failed.
    #[error("failed to flush the recording pipeline for {path}: {source}")]
    Flush {
        /// Destination file.
        path: PathBuf,
        /// Flush error.
        #[source]
        source: SinkFlushError,
    },
    /// The rerun test hook `_RERUN_TEST_FORCE_SAVE` would redirect the recording elsewhere.
    #[error("refusing to record {path}: _RERUN_TEST_FORCE_SAVE redirects recordings to {forced}")]
    SinkForced {
        /// Destination file.
        path: PathBuf,
        /// Path that the environment variable forces.
        forced: String,
    },
    /// The default blueprint could not be built.
    #[error("failed to build the blueprint for {path}: {message}")]
    Blueprint {
        /// Destination file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// Encoding the log messages to the RRD format failed.
    #[error("failed to encode {path}: {source}")]
    Encode {
        /// Destination (or source) file.
        path: PathBuf,
        /// Encoder error.
        #[source]
        source: EncodeError,
    },
    /// Reading an RRD file failed.
    #[error("failed to decode {path}: {message}")]
    Decode {
        /// File being read.
        path: PathBuf,
        /// Decoder error.
        message: String,
    },
    /// File-system error (temporary file, write, fsync, rename, open).
    #[error("I/O error on {path}: {source}")]
    Io {
        /// File concerned.
        path: PathBuf,
        /// I/O error.
        #[source]
        source: std::io::Error,
    },
}

impl RecordError {
    pub(crate) fn sdk(path: &Path, source: RecordingStreamError) -> Self {
        Self::Sdk {
            path: path.to_owned(),
            source: Box::new(source),
        }
    }

    pub(crate) fn serialization(path: &Path, what: &str, source: SerializationError) -> Self {
        Self::Serialization {
            path: path.to_owned(),
            what: what.to_owned(),
            source,
        }
    }

    fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_owned(),
            source,
        }
    }

    fn encode(path: &Path, source: EncodeError) -> Self {
        Self::Encode {
            path: path.to_owned(),
            source,
        }
    }
}

// --- Okabe–Ito colour-blind-safe palette (black left out: invisible on the dark viewer) ---

/// Okabe–Ito colours in the order series are coloured.
pub(crate) const SERIES_PALETTE_RGB: [(u8, u8, u8); 7] = [
    (0xE6, 0x9F, 0x00), // orange
    (0x56, 0xB4, 0xE9), // sky blue
    (0x00, 0x9E, 0x73), // bluish green
    (0xF0, 0xE4, 0x42), // yellow
    (0xCC, 0x79, 0xA7), // reddish purple
    (0x00, 0x72, 0xB2), // blue
    (0xD5, 0x5E, 0x00), // vermillion
];
/// Markers touching the ground: Okabe–Ito vermillion.
pub(crate) const CONTACT_RGB: (u8, u8, u8) = (0xD5, 0x5E, 0x00);
/// Markers off the ground: Okabe–Ito sky blue.
pub(crate) const FREE_RGB: (u8, u8, u8) = (0x56, 0xB4, 0xE9);
/// Body polyline and measured series: light grey, neutral next to the palette.
pub(crate) const NEUTRAL_RGB: (u8, u8, u8) = (0xDD, 0xDD, 0xDD);

pub(crate) const MARKER_RADIUS_UI_PT: f32 = 5.0;
pub(crate) const BODY_RADIUS_UI_PT: f32 = 1.5;
pub(crate) const MEASURED_LINE_WIDTH_UI_PT: f32 = 2.5;
pub(crate) const MODEL_LINE_WIDTH_UI_PT: f32 = 1.5;
pub(crate) const SERIES_LINE_WIDTH_UI_PT: f32 = 1.5;

pub(crate) fn rgb(c: (u8, u8, u8)) -> Color {
    Color::from_rgb(c.0, c.1, c.2)
}

pub(crate) fn palette(i: usize) -> Color {
    rgb(SERIES_PALETTE_RGB[i % SERIES_PALETTE_RGB.len()])
}

/// `prefix/<name>` with `name` escaped as a single path part.
pub(crate) fn child_path(prefix: &[&str], name: &str) -> EntityPath {
    let mut parts: Vec<EntityPathPart> = prefix.iter().map(|p| EntityPathPart::new(*p)).collect();
    parts.push(EntityPathPart::new(name));
    EntityPath::new(parts)
}

/// Entity of the strain series of segment `segment` (`strain/segment_<i>`).
pub fn strain_segment_entity(segment: usize) -> EntityPath {
    child_path(&["strain"], &format!("segment_{segment}"))
}

/// Entity of the velocity series of a marker (`velocity/<marker>`).
pub fn marker_velocity_entity(marker: &str) -> EntityPath {
    child_path(&["velocity"], marker)
}

/// Entity of a head position series (`head/position/<series>`, `measured` or a fit variant).
pub fn head_position_entity(series: &str) -> EntityPath {
    child_path(&["head", "position"], series)
}

/// Entity of a head velocity series (`head/velocity/<series>`, `measured` or a fit variant).
pub fn head_velocity_entity(series: &str) -> EntityPath {
    child_path(&["head", "velocity"], series)
}

/// Writes a recording named `recording_name` to `path` atomically (temporary file, fsync,
/// rename), `blueprint` messages first, then whatever `log` sends; used by [`write_rrd`] and by
/// other recordings of the pipeline (e.g. the controller's).
pub(crate) fn write_atomic_recording(
    path: &Path,
    recording_name: &str,
    blueprint: Vec<LogMsg>,
    log: impl FnOnce(&RecordingStream) -> Result<(), RecordError>,
) -> Result<(), RecordError> {
    if let Some(forced) = re_sdk::forced_sink_path() {
        return Err(RecordError::SinkForced {
            path: path.to_owned(),
            forced,
        });
    }
    let target = AtomicFile::create(path)?;
    let file = target
        .file
        .as_file()
        .try_clone()
        .map_err(|err| RecordError::io(target.file.path(), err))?;
    encode_with(path, recording_name, blueprint, file, log)?;
    target.commit(path)
}

/// Writes a recording named `recording_name` whose content `log` logs, atomically and with
/// the same guarantees as [`write_rrd`], but without a default blueprint (the viewer lays it
/// out itself). Used by `compare` for `comparison.rrd`.
pub fn write_rrd_custom(
    path: &Path,
    recording_name: &str,
    log: impl FnOnce(&RecordingStream) -> Result<(), RecordError>,
) -> Result<(), RecordError> {
    write_atomic_recording(path, recording_name, Vec::new(), log)
}

/// Runs `log` on a fresh stream and encodes what it logs, blueprint first, footer last, into
/// `file` (flushed).
pub(crate) fn encode_with(
    path: &Path,
    recording_name: &str,
    blueprint: Vec<LogMsg>,
    file: std::fs::File,
    log: impl FnOnce(&RecordingStream) -> Result<(), RecordError>,
) -> Result<(), RecordError> {
    let encoder = Encoder::new_eager(
        CrateVersion::LOCAL,
        EncodingOptions::PROTOBUF_COMPRESSED,
        BufWriter::new(file),
    )
    .map_err(|err| RecordError::encode(path, err))?;
    let state = Arc::new(Mutex::new(StreamingEncoder {
        encoder: Some(encoder),
        blueprint,
        wrote_store_info: false,
        error: None,
    }));
    let sink_state = Arc::clone(&state);
    let sink = CallbackSink::new(move |msgs: &[LogMsg]| {
        let mut state = sink_state.lock().unwrap_or_else(PoisonError::into_inner);
        for msg in msgs {
            state.append(msg);
        }
    });

    let rec = stream_into(
        path,
        RecordingStreamBuilder::new(APPLICATION_ID).recording_name(recording_name),
        sink,
    )?;
    log(&rec)?;
    finish_stream(path, rec)?;

    let mut state = state.lock().unwrap_or_else(PoisonError::into_inner);
    if let Some(err) = state.error.take() {
        return Err(RecordError::encode(path, err));
    }
    let Some(mut encoder) = state.encoder.take() else {
        return Err(RecordError::encode(path, EncodeError::AlreadyUnwrapped));
    };
    drop(state);
    // Writes the end-of-stream marker and the footer (RRD manifest).
    encoder
        .finish()
        .map_err(|err| RecordError::encode(path, err))?;
    let writer = encoder
        .into_inner()
        .map_err(|err| RecordError::encode(path, err))?;
    writer
        .into_inner()
        .map_err(|err| RecordError::io(path, err.into_error()))?;
    Ok(())
}

/// Encodes log messages as the SDK's forwarding thread hands them over (overlapping encoding
/// with logging), in file order: the recording's `SetStoreInfo`, then the blueprint and its
/// activation command, then the recording's data. The blueprint goes first, as
/// `RecordingStream::save` does it: the viewer only applies a default blueprint that it has
/// received before it starts building views for the data.
pub(crate) struct StreamingEncoder {
    encoder: Option<Encoder<BufWriter<std::fs::File>>>,
    /// Blueprint messages, written right after the recording's `SetStoreInfo`.
    blueprint: Vec<LogMsg>,
    wrote_store_info: bool,
    /// First encoding error; everything after it is dropped.
    error: Option<EncodeError>,
}

impl StreamingEncoder {
    fn append(&mut self, msg: &LogMsg) {
        if self.error.is_some() {
            return;
        }
        let Some(encoder) = self.encoder.as_mut() else {
            return;
        };
        let is_store_info = matches!(msg, LogMsg::SetStoreInfo(_));
        if is_store_info && self.wrote_store_info {
            return; // Re-sent when a sink is swapped: once is enough.
        }
        let mut result = encoder.append(msg).map(drop);
        if is_store_info {
            self.wrote_store_info = true;
            for blueprint_msg in std::mem::take(&mut self.blueprint) {
                result = result.and_then(|()| encoder.append(&blueprint_msg).map(drop));
            }
        }
        if let Err(err) = result {
            self.error = Some(err);
        }
    }
}

/// A temporary file next to the destination, renamed onto it by [`AtomicFile::commit`] and
/// removed if dropped before.
pub(crate) struct AtomicFile {
    file: tempfile::NamedTempFile,
    dir: PathBuf,
}

impl AtomicFile {
    fn create(path: &Path) -> Result<Self, RecordError> {
        let dir = match path.parent() {
            Some(dir) if !dir.as_os_str().is_empty() => dir,
            _ => Path::new("."),
        };
        let file_name = path
            .file_name()
            .map(|name| name.to_string_lossy().into_owned())
            .unwrap_or_else(|| "recording.rrd".to_owned());
        let prefix = format!(".{file_name}.");
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(".tmp");
        // Temporary files default to 0o600; the recording gets the mode `File::create` gives.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            builder.permissions(std::fs::Permissions::from_mode(0o666));
        }
        let file = builder
            .tempfile_in(dir)
            .map_err(|err| RecordError::io(dir, err))?;
        Ok(Self {
            file,
            dir: dir.to_owned(),
        })
    }

    /// Fsyncs the temporary file and renames it onto `path`.
    fn commit(self, path: &Path) -> Result<(), RecordError> {
        self.file
            .as_file()
            .sync_all()
            .map_err(|err| RecordError::io(self.file.path(), err))?;
        self.file
            .persist(path)
            .map_err(|err| RecordError::io(path, err.error))?;
        // Make the rename durable (best effort: not every platform can fsync a directory).
        if let Ok(dir) = std::fs::File::open(&self.dir) {
            dir.sync_all().ok();
        }
        Ok(())
    }
}

/// A sink that appends every message to a shared buffer, and that buffer.
pub(crate) fn collecting_sink() -> (CallbackSink, Arc<Mutex<Vec<LogMsg>>>) {
    let collected: Arc<Mutex<Vec<LogMsg>>> = Arc::default();
    let buffer = Arc::clone(&collected);
    let sink = CallbackSink::new(move |msgs: &[LogMsg]| {
        buffer
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .extend_from_slice(msgs);
    });
    (sink, collected)
}

/// A recording stream (logging forced on, whatever `RERUN` says) whose only sink is `sink`.
pub(crate) fn stream_into(
    path: &Path,
    builder: RecordingStreamBuilder,
    sink: CallbackSink,
) -> Result<RecordingStream, RecordError> {
    let sinks: Vec<Box<dyn LogSink>> = vec![Box::new(sink)];
    builder
        .enabled(true)
        .set_sinks(sinks)
        .map_err(|err| RecordError::sdk(path, err))
}

/// Flushes `rec` and drops it: once this returns, every message has reached the sink.
pub(crate) fn finish_stream(path: &Path, rec: RecordingStream) -> Result<(), RecordError> {
    rec.flush_blocking().map_err(|source| RecordError::Flush {
        path: path.to_owned(),
        source,
    })?;
    // Dropping the last handle joins the batcher and forwarding threads.
    drop(rec);
    Ok(())
}

pub(crate) fn send_columns(
    path: &Path,
    rec: &RecordingStream,
    entity: impl Into<EntityPath>,
    indexes: [TimeColumn; 2],
    columns: Vec<SerializedComponentColumn>,
) -> Result<(), RecordError> {
    rec.send_columns(entity, indexes, columns)
        .map_err(|err| RecordError::sdk(path, err))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use std::collections::BTreeSet;

    use super::trial::*;
    use super::*;

    const NUM_FRAMES: usize = 50;
    const GAP_MARKER: usize = 1;
    const GAP_FRAME: usize = 10;
    const SLIP_UNDEFINED_FRAMES: usize = 2;

    /// Owned backing store of a synthetic [`RecordingInput`].
    struct Synthetic {
        time_s: Vec<f64>,
        frame: Vec<u32>,
        markers: Vec<String>,
        x_m: Vec<Vec<f64>>,
        y_m: Vec<Vec<f64>>,
        segment_strain: Vec<Vec<f64>>,
        marker_velocity_mps: Vec<Vec<f64>>,
        contact: Vec<Vec<bool>>,
        gait_phase: Vec<Vec<peristalsis_models::gait::Phase>>,
        head_x_m: Vec<f64>,
        head_velocity_mps: Vec<f64>,
        fitted: Vec<FittedHeadCurve>,
    }

    impl Synthetic {
        /// `num_markers` markers 50 mm apart crawling along x at 10 mm/s; one gap (marker
        /// [`GAP_MARKER`] at frame [`GAP_FRAME`]) when `with_gap`.
        fn new(num_markers: usize, num_frames: usize, fps: f64, with_gap: bool) -> Self {
            let time_s: Vec<f64> = (0..num_frames).map(|i| i as f64 / fps).collect();
            let frame: Vec<u32> = (0..num_frames as u32).map(|i| i + 100).collect();
            let markers: Vec<String> = (0..num_markers).map(|k| format!("m{k}")).collect();
            let wave =
                |k: usize, t: f64| (2.0 * std::f64::consts::PI * (0.5 * t - 0.2 * k as f64)).sin();
            let mut x_m: Vec<Vec<f64>> = (0..num_markers)
                .map(|k| {
                    time_s
                        .iter()
                        .map(|&t| 0.01 * t - 0.05 * k as f64 + 0.002 * wave(k, t))
                        .collect()
                })
                .collect();
            let mut y_m: Vec<Vec<f64>> = (0..num_markers)
                .map(|k| {
                    time_s
                        .iter()
                        .map(|&t| 0.003 * wave(k, t).max(0.0))
                        .collect()
                })
                .collect();
            let contact: Vec<Vec<bool>> = y_m
                .iter()
                .map(|ys| ys.iter().map(|&y| y < 0.001).collect())
                .collect();
            let mut marker_velocity_mps: Vec<Vec<f64>> = (0..num_markers)
                .map(|k| time_s.iter().map(|&t| 0.01 + 0.002 * wave(k, t)).collect())
                .collect();
            if with_gap {
                x_m[GAP_MARKER][GAP_FRAME] = f64::NAN;
                y_m[GAP_MARKER][GAP_FRAME] = f64::NAN;
                marker_velocity_mps[GAP_MARKER][GAP_FRAME] = f64::NAN;
            }
            let segment_strain: Vec<Vec<f64>> = (0..num_markers.saturating_sub(1))
                .map(|s| {
                    (0..num_frames)
                        .map(|f| {
                            let length_m = x_m[s][f] - x_m[s + 1][f];
                            length_m / 0.05 - 1.0
                        })
                        .collect()
                })
                .collect();
            // The gait stage's phases, here simply the contact.
            let gait_phase = contact
                .iter()
                .map(|c| {
                    c.iter()
                        .map(|&on| {
                            if on {
                                peristalsis_models::gait::Phase::Stance
                            } else {
                                peristalsis_models::gait::Phase::Swing
                            }
                        })
                        .collect()
                })
                .collect();
            let head_x_m = x_m[0].clone();
            let head_velocity_mps = marker_velocity_mps[0].clone();
            let mut slip_x_m: Vec<f64> = time_s.iter().map(|&t| 0.0095 * t).collect();
            for x in slip_x_m.iter_mut().take(SLIP_UNDEFINED_FRAMES) {
                *x = f64::NAN;
            }
            let fitted = vec![
                FittedHeadCurve {
                    variant: "slip".to_owned(),
                    head_x_m: slip_x_m,
                    head_velocity_mps: vec![0.0095; num_frames],
                },
                FittedHeadCurve {
                    variant: "both".to_owned(),
                    head_x_m: time_s.iter().map(|&t| 0.0099 * t).collect(),
                    head_velocity_mps: vec![0.0099; num_frames],
                },
            ];
            Self {
                time_s,
                frame,
                markers,
                x_m,
                y_m,
                segment_strain,
                marker_velocity_mps,
                contact,
                gait_phase,
                head_x_m,
                head_velocity_mps,
                fitted,
            }
        }

        fn input(&self) -> RecordingInput<'_> {
            RecordingInput {
                trial_id: "trial_007",
                time_s: &self.time_s,
                frame: &self.frame,
                markers: &self.markers,
                x_m: &self.x_m,
                y_m: &self.y_m,
                segment_strain: &self.segment_strain,
                marker_velocity_mps: &self.marker_velocity_mps,
                contact: &self.contact,
                gait_phase: &self.gait_phase,
                head_x_m: &self.head_x_m,
                head_velocity_mps: &self.head_velocity_mps,
                fitted: &self.fitted,
                fit_table_markdown: "| variant | rmse_m |\n|---|---|\n| slip | 0.001 |\n| both | 0.0005 |\n",
                metadata_markdown: "# trial_007\n\n- fps: 100\n- warnings: none\n",
                video: None,
            }
        }
    }

    fn dir_entries(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|entry| entry.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    fn finite_count(values: &[f64]) -> usize {
        values.iter().filter(|v| v.is_finite()).count()
    }

    #[test]
    fn writes_expected_entities_and_rows() {
        let data = Synthetic::new(3, NUM_FRAMES, 100.0, true);
        let input = data.input();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trial_007.rrd");

        write_rrd(&path, &input).unwrap();

        assert_eq!(dir_entries(dir.path()), vec!["trial_007.rrd".to_owned()]);
        let summary = read_rrd_summary(&path).unwrap();
        assert!(summary.has_footer, "footer missing: stream not finished");
        assert_eq!(
            summary.application_ids,
            BTreeSet::from([APPLICATION_ID.to_owned()])
        );
        assert!(summary.recording_names.contains("trial_007"));
        assert!(summary.blueprint_chunks > 0, "no blueprint in the file");
        assert_eq!(summary.blueprint_activations, 1);
        assert!(summary.blueprint_precedes_data);
        for property in ["/TensorViewFit", "/TensorScalarMapping"] {
            assert!(
                summary
                    .blueprint_entities
                    .iter()
                    .any(|e| e.starts_with("/view/") && e.ends_with(property)),
                "{property} missing from {:?}",
                summary.blueprint_entities
            );
        }

        let expected: BTreeSet<String> = [
            "/markers",
            "/body",
            "/strain/segment_0",
            "/strain/segment_1",
            "/strain/kymograph",
            "/velocity/m0",
            "/velocity/m1",
            "/velocity/m2",
            "/head/position/measured",
            "/head/position/slip",
            "/head/position/both",
            "/head/velocity/measured",
            "/head/velocity/slip",
            "/head/velocity/both",
            "/gait/stance/m0",
            "/gait/stance/m1",
            "/gait/stance/m2",
            "/fit",
            "/metadata",
        ]
        .into_iter()
        .map(str::to_owned)
        .collect();
        let actual: BTreeSet<String> = summary.entities.keys().cloned().collect();
        assert_eq!(actual, expected);

        let both_timelines = BTreeSet::from([TIMELINE_TIME.to_owned(), TIMELINE_FRAME.to_owned()]);
        let markers = summary.entity("markers").unwrap();
        assert_eq!(markers.rows, NUM_FRAMES);
        assert_eq!(markers.static_rows, 1, "y-flip transform");
        assert_eq!(markers.timelines, both_timelines);
        for component in [
            "Points2D:positions",
            "Points2D:labels",
            "Points2D:colors",
            "Points2D:radii",
        ] {
            assert!(markers.components.contains(component), "{component}");
        }
        assert!(markers.components.contains("Transform3D:scale"));
        let body = summary.entity("/body").unwrap();
        assert_eq!((body.rows, body.static_rows), (NUM_FRAMES, 1));
        assert_eq!(body.timelines, both_timelines);
        assert!(body.components.contains("LineStrips2D:strips"));

        // Series: one row per finite value, plus the static SeriesLines row.
        let expect_series = |entity: &str, values: &[f64]| {
            let s = summary
                .entity(entity)
                .unwrap_or_else(|| panic!("{entity} missing"));
            assert_eq!(s.rows, finite_count(values), "{entity}");
            assert_eq!(s.static_rows, 1, "{entity}");
            assert_eq!(s.timelines, both_timelines, "{entity}");
            assert!(s.components.contains("Scalars:scalars"), "{entity}");
            assert!(s.components.contains("SeriesLines:names"), "{entity}");
        };
        expect_series("strain/segment_0", &data.segment_strain[0]);
        expect_series("strain/segment_1", &data.segment_strain[1]);
        assert_eq!(
            summary.entity("strain/segment_0").unwrap().rows,
            NUM_FRAMES - 1
        );
        expect_series("velocity/m0", &data.marker_velocity_mps[0]);
        expect_series("velocity/m1", &data.marker_velocity_mps[1]);
        assert_eq!(summary.entity("velocity/m1").unwrap().rows, NUM_FRAMES - 1);
        // The gait timeline: one point per anchored frame, styled as points.
        let stance_frames = data.gait_phase[0]
            .iter()
            .filter(|p| **p == peristalsis_models::gait::Phase::Stance)
            .count();
        let gait = summary.entity("gait/stance/m0").unwrap();
        assert_eq!((gait.rows, gait.static_rows), (stance_frames, 1));
        assert!(
            gait.components.contains("SeriesPoints:markers"),
            "{:?}",
            gait.components
        );
        expect_series("head/position/measured", &data.head_x_m);
        expect_series("head/velocity/measured", &data.head_velocity_mps);
        expect_series("head/position/slip", &data.fitted[0].head_x_m);
        assert_eq!(
            summary.entity("head/position/slip").unwrap().rows,
            NUM_FRAMES - SLIP_UNDEFINED_FRAMES
        );
        expect_series("head/velocity/slip", &data.fitted[0].head_velocity_mps);
        expect_series("head/position/both", &data.fitted[1].head_x_m);
        expect_series("head/velocity/both", &data.fitted[1].head_velocity_mps);

        let kymograph = summary.entity(ENTITY_KYMOGRAPH).unwrap();
        assert_eq!((kymograph.rows, kymograph.static_rows), (0, 1));
        assert!(kymograph.timelines.is_empty());
        assert!(kymograph.components.contains("Tensor:data"));
        for entity in [ENTITY_FIT, ENTITY_METADATA] {
            let doc = summary.entity(entity).unwrap();
            assert_eq!((doc.rows, doc.static_rows), (0, 1), "{entity}");
            assert!(doc.components.contains("TextDocument:text"), "{entity}");
            assert!(
                doc.components.contains("TextDocument:media_type"),
                "{entity}"
            );
        }
    }

    #[test]
    fn overwrites_existing_file_atomically() {
        let data = Synthetic::new(3, NUM_FRAMES, 100.0, true);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trial.rrd");
        std::fs::write(&path, b"stale").unwrap();

        write_rrd(&path, &data.input()).unwrap();
        write_rrd(&path, &data.input()).unwrap();

        assert_eq!(dir_entries(dir.path()), vec!["trial.rrd".to_owned()]);
        let summary = read_rrd_summary(&path).unwrap();
        assert!(summary.has_footer);
        assert_eq!(summary.entity("markers").unwrap().rows, NUM_FRAMES);
    }

    #[cfg(unix)]
    #[test]
    fn file_mode_matches_file_create() {
        use std::os::unix::fs::PermissionsExt as _;
        let data = Synthetic::new(3, NUM_FRAMES, 100.0, false);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("trial.rrd");
        let reference = dir.path().join("reference");
        std::fs::File::create(&reference).unwrap();

        write_rrd(&path, &data.input()).unwrap();

        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&path), mode(&reference));
    }

    #[test]
    fn invalid_input_is_rejected_without_touching_the_directory() {
        let mut data = Synthetic::new(3, NUM_FRAMES, 100.0, false);
        data.y_m[2].pop();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.rrd");

        let err = write_rrd(&path, &data.input()).unwrap_err();

        assert!(matches!(err, RecordError::InvalidInput { .. }), "{err}");
        assert!(err.to_string().contains("bad.rrd"), "{err}");
        assert!(err.to_string().contains("y_m[2]"), "{err}");
        assert!(dir_entries(dir.path()).is_empty());
    }

    #[test]
    fn missing_directory_is_an_io_error_naming_the_path() {
        let data = Synthetic::new(3, NUM_FRAMES, 100.0, false);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no_such_dir").join("trial.rrd");

        let err = write_rrd(&path, &data.input()).unwrap_err();

        assert!(matches!(err, RecordError::Io { .. }), "{err}");
        assert!(err.to_string().contains("no_such_dir"), "{err}");
    }

    #[test]
    fn reading_garbage_is_a_decode_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("garbage.rrd");
        std::fs::write(&path, b"this is not an rrd file at all").unwrap();

        let err = read_rrd_summary(&path).unwrap_err();

        assert!(matches!(err, RecordError::Decode { .. }), "{err}");
        assert!(err.to_string().contains("garbage.rrd"), "{err}");
    }

    #[test]
    fn empty_trial_still_writes_a_valid_file() {
        let data = Synthetic::new(3, 0, 100.0, false);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.rrd");

        write_rrd(&path, &data.input()).unwrap();

        let summary = read_rrd_summary(&path).unwrap();
        assert!(summary.has_footer);
        assert!(summary.entity("markers").is_none());
        assert!(summary.entity("fit").is_some());
    }

    #[test]
    fn kymograph_maps_nan_to_zero_and_ignores_it_in_the_range() {
        let strain = vec![vec![0.1, f64::NAN, -0.3], vec![f64::INFINITY, 0.2, 0.0]];
        let (values, max_abs) = kymograph_values(&strain);
        assert_eq!(values, vec![0.1_f32, 0.0, -0.3, 0.0, 0.2, 0.0]);
        assert!((max_abs - 0.3).abs() < 1e-12);
    }

    #[test]
    fn marker_names_are_escaped_into_one_path_part() {
        let entity = marker_velocity_entity("tail tip/left");
        assert_eq!(entity.len(), 2);
        assert_eq!(
            head_position_entity("both_clip").to_string(),
            "/head/position/both_clip"
        );
    }

    /// 60 s at 100 fps with 12 markers: prints the write time (run with `--nocapture`).
    #[test]
    fn full_size_trial_is_fast() {
        let data = Synthetic::new(12, 6000, 100.0, true);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("full.rrd");
        write_rrd(&path, &data.input()).unwrap(); // warm-up
        let started = std::time::Instant::now();
        write_rrd(&path, &data.input()).unwrap();
        let elapsed = started.elapsed();
        let size_bytes = std::fs::metadata(&path).unwrap().len();
        println!("full-size trial: wrote {size_bytes} bytes in {elapsed:?}");
        let summary = read_rrd_summary(&path).unwrap();
        assert_eq!(summary.entity("markers").unwrap().rows, 6000);
        // Generous bound: this also runs unoptimized and in parallel with other tests.
        assert!(elapsed < std::time::Duration::from_secs(5), "{elapsed:?}");
    }

    /// Writes a sample recording for manual inspection (`rerun rrd verify`, the viewer):
    /// `cargo test -p peristalsis-pipeline --lib record::tests::write_sample -- --ignored`.
    #[test]
    #[ignore = "writes $TMPDIR/peristalsis_sample.rrd"]
    fn write_sample() {
        let data = Synthetic::new(12, 6000, 100.0, true);
        let path = std::env::temp_dir().join("peristalsis_sample.rrd");
        write_rrd(&path, &data.input()).unwrap();
        println!("wrote {}", path.display());
    }
}
