//! The video layer of a trial recording (issue 16): the trial video under `/video/frame`
//! with the tracked markers in pixels under `/video/markers`, on the trial's `time` and
//! `frame` timelines, so scrubbing the trial shows where tracking held and where it failed.
//!
//! * An MP4 source is embedded whole as an `AssetVideo`, with one `VideoFrameReference` per
//!   frame: the viewer decodes the frame it shows (the recording grows by the file's size).
//! * Other sources (AVI, frames folders) have no asset the viewer can play: their frames are
//!   logged as grey images, at most [`PREVIEW_MAX_WIDTH`] pixels wide and
//!   [`PREVIEW_BUDGET_BYTES`] in all (every k-th frame for long trials), scaled back to video
//!   pixels by a transform so the points land on them.

use crate::record::blueprint::Layout;
use crate::record::blueprint::blueprint_messages;

use crate::record::ENTITY_TRACKING;
use crate::record::write_atomic_recording;

use std::path::Path;

use peristalsis_ingest::video::StillFrame;
#[allow(unused_imports)] // named in the module documentation
use peristalsis_ingest::video::track::{PREVIEW_BUDGET_BYTES, PREVIEW_MAX_WIDTH};
use re_sdk_types::archetypes::{AssetVideo, Image, TextDocument, VideoFrameReference};
use re_sdk_types::components::VideoTimestamp;

use super::{
    Points2D, Radius, RecordError, RecordingStream, SerializedComponentColumn, TimeColumn,
    Transform3D, palette, send_columns,
};

/// Entity of the video frames (asset and frame references, or images).
pub const ENTITY_VIDEO_FRAME: &str = "video/frame";

/// Entity of the tracked marker points, video pixels.
pub const ENTITY_VIDEO_MARKERS: &str = "video/markers";

/// The frames of a trial: times, numbers and the marker names (head first).
#[derive(Debug, Clone, Copy)]
pub struct FrameAxis<'a> {
    /// Time of each frame, seconds from the first.
    pub time_s: &'a [f64],
    /// Frame number of each frame.
    pub frame: &'a [u32],
    /// Marker names, head first.
    pub markers: &'a [String],
}

impl FrameAxis<'_> {
    fn num_frames(&self) -> usize {
        self.time_s.len()
    }
}

/// The `time` and `frame` index columns restricted to `rows`.
pub(crate) fn index_columns(input: &FrameAxis<'_>, rows: &[usize]) -> [TimeColumn; 2] {
    [
        TimeColumn::new_duration_secs(super::TIMELINE_TIME, rows.iter().map(|&i| input.time_s[i])),
        TimeColumn::new_sequence(
            super::TIMELINE_FRAME,
            rows.iter().map(|&i| i64::from(input.frame[i])),
        ),
    ]
}

/// What the video layer shows.
#[derive(Debug, Clone, Copy)]
pub struct VideoLayer<'a> {
    /// The MP4 file to embed, when the source is one.
    pub mp4: Option<&'a Path>,
    /// Downsampled frames, for sources that are not MP4.
    pub previews: &'a [StillFrame],
    /// `x_px[marker][frame]`, image x of each tracked marker (markers as the trial's),
    /// `None` in gaps.
    pub x_px: &'a [Vec<Option<f64>>],
    /// `y_px[marker][frame]`, image y, down.
    pub y_px: &'a [Vec<Option<f64>>],
}

impl<'a> VideoLayer<'a> {
    /// The layer of a trial tracked from video (`None` for other trials): the MP4 itself,
    /// or the previews tracking kept, and the tracked pixel positions.
    pub fn of_trial(trial: &'a peristalsis_ingest::LoadedTrial) -> Option<Self> {
        let video = trial.video.as_deref()?;
        let pixels = trial.tracks.pixels.as_ref()?;
        Some(Self {
            mp4: video
                .source
                .kind
                .is_mp4()
                .then_some(video.source.path.as_path()),
            previews: &video.preview,
            x_px: &pixels.x_px,
            y_px: &pixels.y_px,
        })
    }

    /// Checks the pixel tables against the trial's markers and frames.
    pub fn validate(&self, markers: usize, frames: usize) -> Result<(), String> {
        for (what, table) in [("x_px", self.x_px), ("y_px", self.y_px)] {
            if table.len() != markers || table.iter().any(|c| c.len() != frames) {
                return Err(format!(
                    "video {what} is not {markers} markers x {frames} frames"
                ));
            }
        }
        if let Some(p) = self.previews.iter().find(|p| p.index >= frames) {
            return Err(format!("preview frame {} is past the last frame", p.index));
        }
        Ok(())
    }
}

/// Logs the video layer of `input`.
pub fn log_video(
    path: &Path,
    rec: &RecordingStream,
    input: &FrameAxis<'_>,
    layer: &VideoLayer<'_>,
) -> Result<(), RecordError> {
    match layer.mp4 {
        Some(mp4) => log_video_asset(path, rec, input, mp4)?,
        None => log_preview_images(path, rec, input, layer.previews)?,
    }
    log_pixel_markers(path, rec, input, layer)
}

/// The MP4 as an asset and one frame reference per trial frame (the container's own
/// presentation times, which the tracking decoded in the same order).
pub(crate) fn log_video_asset(
    path: &Path,
    rec: &RecordingStream,
    input: &FrameAxis<'_>,
    mp4: &Path,
) -> Result<(), RecordError> {
    let asset = AssetVideo::from_file_path(mp4).map_err(|err| RecordError::io(mp4, err))?;
    rec.log_static(ENTITY_VIDEO_FRAME, &asset)
        .map_err(|err| RecordError::sdk(path, err))?;
    let timestamps = asset
        .read_frame_timestamps_nanos()
        .map_err(|err| RecordError::Blueprint {
            path: path.to_owned(),
            message: format!("{}: cannot index the video's frames: {err}", mp4.display()),
        })?;
    if timestamps.len() != input.num_frames() {
        tracing::warn!(
            video = %mp4.display(),
            video_frames = timestamps.len(),
            trial_frames = input.num_frames(),
            "the video's frame index and the trial differ in length; the shorter is shown"
        );
    }
    let rows: Vec<usize> = (0..input.num_frames().min(timestamps.len())).collect();
    let columns: Vec<SerializedComponentColumn> = VideoFrameReference::update_fields()
        .with_many_timestamp(
            rows.iter()
                .map(|&i| VideoTimestamp::from_nanos(timestamps[i])),
        )
        .columns_of_unit_batches()
        .map_err(|err| RecordError::serialization(path, "video frame references", err))?
        .collect();
    send_columns(
        path,
        rec,
        ENTITY_VIDEO_FRAME,
        index_columns(input, &rows),
        columns,
    )
}

/// Downsampled grey frames, each at its frame's time; a static transform scales them back
/// to video pixels.
pub(crate) fn log_preview_images(
    path: &Path,
    rec: &RecordingStream,
    input: &FrameAxis<'_>,
    previews: &[StillFrame],
) -> Result<(), RecordError> {
    let Some(first) = previews.first() else {
        return Ok(());
    };
    let scale = first.scale as f32;
    rec.log_static(
        ENTITY_VIDEO_FRAME,
        &Transform3D::from_scale((scale, scale, 1.0)),
    )
    .map_err(|err| RecordError::sdk(path, err))?;
    for p in previews {
        let (Some(&t), Some(&f)) = (input.time_s.get(p.index), input.frame.get(p.index)) else {
            continue;
        };
        rec.set_duration_secs(super::TIMELINE_TIME, t);
        rec.set_time_sequence(super::TIMELINE_FRAME, i64::from(f));
        rec.log(
            ENTITY_VIDEO_FRAME,
            &Image::from_l8(p.pixels.clone(), [p.width as u32, p.height as u32]),
        )
        .map_err(|err| RecordError::sdk(path, err))?;
    }
    rec.reset_time();
    Ok(())
}

/// The tracked markers as points on the video, one colour per marker, gaps omitted.
pub(crate) fn log_pixel_markers(
    path: &Path,
    rec: &RecordingStream,
    input: &FrameAxis<'_>,
    layer: &VideoLayer<'_>,
) -> Result<(), RecordError> {
    let rows: Vec<usize> = (0..input.num_frames()).collect();
    let mut positions: Vec<(f32, f32)> = Vec::new();
    let mut colors = Vec::new();
    let mut labels: Vec<&str> = Vec::new();
    let mut lengths = Vec::with_capacity(rows.len());
    for &f in &rows {
        let before = positions.len();
        for (k, name) in input.markers.iter().enumerate() {
            let x = layer.x_px.get(k).and_then(|c| c.get(f).copied().flatten());
            let y = layer.y_px.get(k).and_then(|c| c.get(f).copied().flatten());
            if let (Some(x), Some(y)) = (x, y) {
                // Detections put 0 at the centre of the first pixel; the image's first pixel
                // spans [0, 1) in the view.
                positions.push(((x + 0.5) as f32, (y + 0.5) as f32));
                colors.push(palette(k));
                labels.push(name.as_str());
            }
        }
        lengths.push(positions.len() - before);
    }
    let what = "video markers (Points2D)";
    let points = Points2D::new(positions)
        .with_colors(colors)
        .with_labels(labels);
    let mut columns: Vec<SerializedComponentColumn> = points
        .columns(lengths.iter().copied())
        .map_err(|err| RecordError::serialization(path, what, err))?
        .collect();
    columns.extend(
        Points2D::update_fields()
            .with_radii(std::iter::repeat_n(Radius::new_ui_points(3.0), rows.len()))
            .columns_of_unit_batches()
            .map_err(|err| RecordError::serialization(path, what, err))?,
    );
    send_columns(
        path,
        rec,
        ENTITY_VIDEO_MARKERS,
        index_columns(input, &rows),
        columns,
    )
}

/// Writes the recording of `peristalsis track`: the video with the tracked markers and the
/// tracking facts as Markdown, atomically, with its own default layout.
pub fn write_tracking_rrd(
    path: &Path,
    trial_id: &str,
    axis: &FrameAxis<'_>,
    layer: &VideoLayer<'_>,
    facts_markdown: &str,
) -> Result<(), RecordError> {
    layer
        .validate(axis.markers.len(), axis.time_s.len())
        .map_err(|reason| RecordError::InvalidInput {
            path: path.to_owned(),
            reason,
        })?;
    let blueprint = blueprint_messages(path, Layout::VideoOnly)?;
    write_atomic_recording(path, trial_id, blueprint, |rec| {
        log_video(path, rec, axis, layer)?;
        rec.log_static(
            ENTITY_TRACKING,
            &TextDocument::from_markdown(facts_markdown),
        )
        .map_err(|err| RecordError::sdk(path, err))
    })
}
