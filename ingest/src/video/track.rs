//! Tracking a whole trial video, the steps in the order they run:
//!
//! 1. [`super::frames::open`] the video or frames folder;
//! 2. [`super::background`]: the per-pixel median of frames sampled over the trial;
//! 3. [`super::detect`] every frame, on all cores (ffmpeg decodes in its own process);
//! 4. [`super::link`] the detections into one track per marker;
//! 5. [`tracked_export`]: the tracks as a pixel export (`m01` ... left to right in the
//!    first frame), which the loader calibrates like any tracker's file.
//!
//! Also kept for the report and the recording: detections per frame, one full frame and a
//! downsampled preview of the video (for sources the Rerun viewer cannot play).

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use super::detect::{Detection, GreyFrame, background, detect};
use super::frames::{FrameSource, open};
use super::link::{LinkedTrack, link};
use crate::error::IngestError;
use crate::meta::TrialMeta;
use crate::winanalyze::{
    Dialect, Metadata, PointTrack, Separator, TextFormat, TimeColumn, TimeUnit, Unit,
    WinAnalyzeExport,
};

/// Preview frames are at most this wide, pixels (the Rerun recording of a frames folder or
/// an AVI file).
pub const PREVIEW_MAX_WIDTH: usize = 480;

/// All preview frames together hold at most this many bytes (one byte per pixel): 48 MiB,
/// so a recording stays small enough to mail; longer trials get every k-th frame.
pub const PREVIEW_BUDGET_BYTES: usize = 48 << 20;

/// A grey 8-bit image for people to look at: a report still or a preview frame.
#[derive(Debug, Clone, PartialEq)]
pub struct StillFrame {
    /// 0-based frame index in the video.
    pub index: usize,
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Video pixels per image pixel (1 for a full frame).
    pub scale: usize,
    /// Row-major grey values.
    pub pixels: Vec<u8>,
}

/// Where the frame times of a tracked video come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum FrameTimes {
    /// The container's presentation timestamps.
    Container,
    /// The sidecar's `frame_rate_hz` (it wins over the container: high-speed cameras
    /// write the playback rate into the file).
    Sidecar,
    /// The container's stated frame rate (the file has no usable timestamps).
    ContainerRate,
    /// None: image frames, or a container without timestamps or rate, and no sidecar rate.
    Missing,
}

/// What tracking a video found, for the report and the recording.
#[derive(Debug, Clone)]
pub struct VideoTracking {
    /// The opened source (kind, size, container times and rate).
    pub source: FrameSource,
    /// Frames decoded (equal to `source.n_frames` unless the container's count was off).
    pub n_decoded: usize,
    /// Markers detected in each frame (before linking).
    pub detections_per_frame: Vec<u32>,
    /// Marker names in image order (left to right in the first complete frame).
    pub markers: Vec<String>,
    /// The linked tracks, in `markers` order, pixels.
    pub tracks: Vec<LinkedTrack>,
    /// Where the frame times come from.
    pub frame_times: FrameTimes,
    /// Frames sampled for the background.
    pub background_frames: usize,
    /// The middle frame at full size, for the report's tracked-frame picture.
    pub still: Option<StillFrame>,
    /// Every `preview_stride`-th frame, downsampled (empty for MP4, which the recording
    /// embeds as a video asset).
    pub preview: Vec<StillFrame>,
    /// What tracking decided on its own (no background subtracted, ...).
    pub warnings: Vec<String>,
}

/// The 8-bit view of a frame: 16-bit values are divided by 256.
fn to_u8(frame: &GreyFrame, deep: bool, step: usize) -> (usize, usize, Vec<u8>) {
    let step = step.max(1);
    let (w, h) = (frame.width.div_ceil(step), frame.height.div_ceil(step));
    let div = if deep { 256.0 } else { 1.0 };
    let mut out = Vec::with_capacity(w * h);
    for y in (0..frame.height).step_by(step) {
        let row = frame
            .pixels
            .get(y * frame.width..(y + 1) * frame.width)
            .unwrap_or(&[]);
        out.extend(
            row.iter()
                .step_by(step)
                .map(|&v| (v / div).round().clamp(0.0, 255.0) as u8),
        );
    }
    (w, h, out)
}

fn still(frame: &GreyFrame, index: usize, deep: bool, scale: usize) -> StillFrame {
    let (width, height, pixels) = to_u8(frame, deep, scale);
    StillFrame {
        index,
        width,
        height,
        scale: scale.max(1),
        pixels,
    }
}

/// Which frames go into the preview, and how small: `(stride, scale)`.
fn preview_plan(source: &FrameSource) -> (usize, usize) {
    let scale = source.width.div_ceil(PREVIEW_MAX_WIDTH).max(1);
    let bytes = source.width.div_ceil(scale) * source.height.div_ceil(scale);
    let max_frames = (PREVIEW_BUDGET_BYTES / bytes.max(1)).max(1);
    (source.n_frames.div_ceil(max_frames).max(1), scale)
}

/// What every frame's pass keeps besides the detections.
struct Keep {
    deep: bool,
    still_index: usize,
    preview: Option<(usize, usize)>,
    still: Mutex<Option<StillFrame>>,
    previews: Mutex<Vec<StillFrame>>,
}

impl Keep {
    fn frame(&self, index: usize, frame: &GreyFrame) {
        if index == self.still_index
            && let Ok(mut s) = self.still.lock()
        {
            *s = Some(still(frame, index, self.deep, 1));
        }
        if let Some((stride, scale)) = self.preview
            && index % stride == 0
            && let Ok(mut p) = self.previews.lock()
        {
            p.push(still(frame, index, self.deep, scale));
        }
    }
}

/// Counts finished frames and tells the caller's progress hook.
struct Tally<'a> {
    done: AtomicUsize,
    total: usize,
    hook: Option<crate::load::Progress<'a>>,
}

impl Tally<'_> {
    fn frame_done(&self) {
        let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if let Some(hook) = self.hook {
            hook(done, self.total.max(done));
        }
    }
}

/// The step every detection thread runs on a frame: keep what the report and recording
/// need, detect, count it done.
fn detect_frame(
    index: usize,
    frame: &GreyFrame,
    bg: Option<&GreyFrame>,
    params: &super::DetectParams,
    keep: &Keep,
    tally: &Tally<'_>,
) -> Vec<Detection> {
    keep.frame(index, frame);
    let found = detect(frame, bg, params);
    tally.frame_done();
    found
}

/// Number of detection threads: the cores, at most 8.
fn workers() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get().min(8))
}

/// Detects the markers of every frame of a video file: the decoder's frames are handed to
/// one detection thread per core.
fn detect_video_file(
    source: &FrameSource,
    bg: Option<&GreyFrame>,
    params: &super::DetectParams,
    keep: &Keep,
    tally: &Tally<'_>,
) -> Result<Vec<Vec<Detection>>, IngestError> {
    let results: Mutex<Vec<(usize, Vec<Detection>)>> = Mutex::new(Vec::new());
    let (tx, rx) = std::sync::mpsc::sync_channel::<(usize, GreyFrame)>(2 * workers());
    let rx = Mutex::new(rx);
    let decoded = std::thread::scope(|scope| {
        for _ in 0..workers() {
            scope.spawn(|| {
                loop {
                    let next = match rx.lock() {
                        Ok(r) => r.recv(),
                        Err(_) => return,
                    };
                    let Ok((index, frame)) = next else { return };
                    let found = detect_frame(index, &frame, bg, params, keep, tally);
                    if let Ok(mut r) = results.lock() {
                        r.push((index, found));
                    }
                }
            });
        }
        let decoded = source.for_each_frame(|index, frame| {
            tx.send((index, frame)).map_err(|_| IngestError::Video {
                path: source.path.clone(),
                frame: Some(format!("frame {index}")),
                message: "the detection threads stopped".into(),
            })
        });
        drop(tx);
        decoded
    })?;
    let mut results = results.into_inner().unwrap_or_default();
    results.sort_by_key(|(i, _)| *i);
    debug_assert_eq!(results.len(), decoded);
    Ok(results.into_iter().map(|(_, d)| d).collect())
}

/// Detects the markers of every frame of a frames folder: each thread reads and detects
/// the next unread frame.
fn detect_images(
    source: &FrameSource,
    bg: Option<&GreyFrame>,
    params: &super::DetectParams,
    keep: &Keep,
    tally: &Tally<'_>,
) -> Result<Vec<Vec<Detection>>, IngestError> {
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let first_error: Mutex<Option<(usize, IngestError)>> = Mutex::new(None);
    let results: Mutex<Vec<Option<Vec<Detection>>>> = Mutex::new(vec![None; source.n_frames]);
    std::thread::scope(|scope| {
        for _ in 0..workers() {
            scope.spawn(|| {
                while !failed.load(Ordering::Relaxed) {
                    let index = next.fetch_add(1, Ordering::Relaxed);
                    if index >= source.n_frames {
                        return;
                    }
                    match source.image_frame(index) {
                        Ok(frame) => {
                            let found = detect_frame(index, &frame, bg, params, keep, tally);
                            if let Ok(mut r) = results.lock()
                                && let Some(slot) = r.get_mut(index)
                            {
                                *slot = Some(found);
                            }
                        }
                        Err(e) => {
                            failed.store(true, Ordering::Relaxed);
                            if let Ok(mut f) = first_error.lock() {
                                // The earliest bad frame is the one to report.
                                if f.as_ref().is_none_or(|(i, _)| index < *i) {
                                    *f = Some((index, e));
                                }
                            }
                            return;
                        }
                    }
                }
            });
        }
    });
    if let Some((_, e)) = first_error.into_inner().ok().flatten() {
        return Err(e);
    }
    Ok(results
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .map(Option::unwrap_or_default)
        .collect())
}

/// Tracks the markers of the video or frames folder at `path` with the sidecar's
/// `[tracking]` settings (marker count default `robot.n_actuators`).
pub fn track_video(path: &Path, meta: &TrialMeta) -> Result<VideoTracking, IngestError> {
    track_video_with(path, meta, None)
}

/// [`track_video`], telling `progress` of every frame detected.
pub fn track_video_with(
    path: &Path,
    meta: &TrialMeta,
    progress: Option<crate::load::Progress<'_>>,
) -> Result<VideoTracking, IngestError> {
    let started = std::time::Instant::now();
    let source = open(path)?;
    tracing::info!(
        ms = started.elapsed().as_millis() as u64,
        frames = source.n_frames,
        "video opened"
    );
    let tracking = &meta.tracking;
    let detect_params = tracking.detect_params();
    let link_params = tracking.link_params(meta.robot.n_actuators);
    let (bg, background_frames) = median_background(path, &source, tracking.background_frames)?;
    let mut warnings = Vec::new();
    let use_background = background_is_static(
        &bg,
        background_frames,
        &detect_params,
        &link_params,
        &mut warnings,
    );
    tracing::info!(
        ms = started.elapsed().as_millis() as u64,
        background_frames,
        "background"
    );
    let keep = Keep {
        deep: matches!(source.kind, super::frames::VideoKind::Images { bit_depth } if bit_depth > 8),
        still_index: source.n_frames / 2,
        preview: (!source.kind.is_mp4()).then(|| preview_plan(&source)),
        still: Mutex::new(None),
        previews: Mutex::new(Vec::new()),
    };
    let bg = use_background.then_some(bg);
    let tally = Tally {
        done: AtomicUsize::new(0),
        total: source.n_frames,
        hook: progress,
    };
    let detections = if source.is_video_file() {
        detect_video_file(&source, bg.as_ref(), &detect_params, &keep, &tally)?
    } else {
        detect_images(&source, bg.as_ref(), &detect_params, &keep, &tally)?
    };
    tracing::info!(
        ms = started.elapsed().as_millis() as u64,
        frames = detections.len(),
        "detected"
    );
    if detections.is_empty() {
        return Err(IngestError::Video {
            path: path.to_path_buf(),
            frame: None,
            message: "no frame could be decoded".into(),
        });
    }
    let tracks = link(&detections, &link_params).map_err(|e| IngestError::Video {
        path: path.to_path_buf(),
        frame: None,
        message: e.to_string(),
    })?;
    tracing::info!(ms = started.elapsed().as_millis() as u64, "linked");
    let n_decoded = detections.len();
    let frame_times = frame_times_source(meta, &source, n_decoded);
    let markers = marker_names(tracks.len());
    let mut previews = keep.previews.into_inner().unwrap_or_default();
    previews.sort_by_key(|p| p.index);
    Ok(VideoTracking {
        detections_per_frame: detections.iter().map(|d| d.len() as u32).collect(),
        n_decoded,
        markers,
        tracks,
        frame_times,
        background_frames,
        still: keep.still.into_inner().ok().flatten(),
        preview: previews,
        warnings,
        source,
    })
}

/// The median of `count` frames sampled over the trial, and how many were sampled.
fn median_background(
    path: &Path,
    source: &FrameSource,
    count: usize,
) -> Result<(GreyFrame, usize), IngestError> {
    let samples = source.sample(count)?;
    let sample_refs: Vec<&GreyFrame> = samples.iter().collect();
    let bg = background(&sample_refs).ok_or_else(|| IngestError::Video {
        path: path.to_path_buf(),
        frame: None,
        message: "the sampled frames differ in size; expected one frame size".into(),
    })?;
    Ok((bg, samples.len()))
}

/// Whether the background is the static scene and can be subtracted (a warning says why
/// not).
fn background_is_static(
    bg: &GreyFrame,
    background_frames: usize,
    detect_params: &super::DetectParams,
    link_params: &super::LinkParams,
    warnings: &mut Vec<String>,
) -> bool {
    // The median is the static scene only if the markers moved more than their size over the
    // sampled frames. When it still holds markers (a short clip, a slow robot), subtracting
    // it would cut holes into them: the band-pass alone removes light and texture then.
    let ghosts = detect(bg, None, detect_params).len();
    let use_background = ghosts < (link_params.n_markers / 2).max(1);
    if !use_background {
        warnings.push(format!(
            "the background (median of {background_frames} frames over the trial) still shows \
             {ghosts} markers: they moved less than their size, so no background is subtracted"
        ));
    }
    use_background
}

/// Where the frame times come from: the sidecar's rate, the container's time stamps (one
/// per decoded frame), the container's rate, or nowhere.
fn frame_times_source(meta: &TrialMeta, source: &FrameSource, n_decoded: usize) -> FrameTimes {
    if meta.frame_rate_hz.is_some() {
        FrameTimes::Sidecar
    } else if source
        .container_times_s
        .as_ref()
        .is_some_and(|t| t.len() == n_decoded)
    {
        FrameTimes::Container
    } else if source.container_rate_hz.is_some() {
        FrameTimes::ContainerRate
    } else {
        // The loader says what is missing (`frame_rate_hz`), as for any export without time.
        FrameTimes::Missing
    }
}

/// The tracked markers' names: `m01`, `m02`, ... (more digits beyond 99).
fn marker_names(count: usize) -> Vec<String> {
    let digits = count.to_string().len().max(2);
    (1..=count).map(|k| format!("m{k:0digits$}")).collect()
}

/// The tracks of `video` as a pixel export for the loader: points `m01` ... with the
/// detection confidence, frames `0..n`, time from the container unless the sidecar's
/// `frame_rate_hz` is given, the container's rate as the `Frame rate` line.
pub fn tracked_export(video: &VideoTracking) -> WinAnalyzeExport {
    let n = video.n_decoded;
    let points = video
        .markers
        .iter()
        .zip(&video.tracks)
        .map(|(name, t)| PointTrack {
            confidence: Some(t.confidence.clone()),
            ..PointTrack::new(name.clone(), Some(Unit::Px), t.x_px.clone(), t.y_px.clone())
        })
        .collect();
    let time = match (video.frame_times, &video.source.container_times_s) {
        (FrameTimes::Container, Some(times)) => Some(TimeColumn {
            unit: TimeUnit::S,
            values: times.clone(),
        }),
        _ => None,
    };
    let mut pairs = Vec::new();
    if let Some(rate) = video.source.container_rate_hz {
        pairs.push(("Frame rate".to_string(), format!("{rate}")));
    }
    WinAnalyzeExport {
        warnings: video.warnings.clone(),
        ..WinAnalyzeExport::in_memory(
            Dialect::in_memory(
                TextFormat::Video,
                Separator::Comma,
                Some(Unit::Px),
                Metadata {
                    title: vec![video.source.kind.describe()],
                    pairs,
                },
            ),
            time,
            Some((0..n as u32).collect()),
            points,
        )
    }
}
