//! What a person checks after tracking a video: the facts of the source and the settings,
//! detections per frame, gaps per marker, and one frame with the tracked markers drawn. Fed
//! to the trial report, the `track` report and `summary.md`.

use std::path::{Path, PathBuf};

use peristalsis_ingest::LoadedTrial;
use peristalsis_ingest::video::{FrameTimes, StillFrame, VideoTracking};
use peristalsis_reports::{MarkerTracking, TrackedStill, TrackingFrames, TrackingSummary};

use crate::error::PipelineError;
use crate::output;
use crate::record::{self, FrameAxis, VideoLayer};

/// The tracking summary of a trial tracked from video; `None` for other trials.
pub fn tracking_summary(trial: &LoadedTrial) -> Option<TrackingSummary> {
    let video = trial.video.as_deref()?;
    let tracks = &trial.tracks;
    let expected = video.tracks.len();
    let mut counts = [0usize; 3];
    for &d in &video.detections_per_frame {
        let i = match (d as usize).cmp(&expected) {
            std::cmp::Ordering::Equal => 0,
            std::cmp::Ordering::Less => 1,
            std::cmp::Ordering::Greater => 2,
        };
        counts[i] += 1;
    }
    let markers = tracks
        .markers
        .iter()
        .enumerate()
        .map(|(m, name)| {
            let column = tracks.x_m.get(m).map_or(&[][..], Vec::as_slice);
            let tracked = column.iter().filter(|v| v.is_some()).count();
            let scores: Vec<f64> = tracks
                .confidence
                .as_ref()
                .and_then(|c| c.get(m))
                .map(|c| {
                    c.iter()
                        .zip(column)
                        .filter_map(|(s, x)| x.and(*s))
                        .collect()
                })
                .unwrap_or_default();
            MarkerTracking {
                marker: name.clone(),
                tracked,
                gaps: column.len() - tracked,
                longest_gap_frames: longest_gap(column),
                mean_confidence: (!scores.is_empty())
                    .then(|| scores.iter().sum::<f64>() / scores.len() as f64),
            }
        })
        .collect();
    Some(TrackingSummary {
        facts: facts(trial, video),
        expected_markers: expected,
        frames_exact_fewer_more: counts,
        markers,
    })
}

/// The longest run of `None`.
fn longest_gap(column: &[Option<f64>]) -> usize {
    let (mut best, mut run) = (0, 0);
    for v in column {
        run = if v.is_none() { run + 1 } else { 0 };
        best = best.max(run);
    }
    best
}

fn facts(trial: &LoadedTrial, video: &VideoTracking) -> Vec<(String, String)> {
    let s = &video.source;
    let t = &trial.meta.tracking;
    let rate = |r: Option<f64>| r.map_or("none".to_string(), |r| format!("{r:.6} Hz"));
    let times = match video.frame_times {
        FrameTimes::Container => "the container's timestamps".to_string(),
        FrameTimes::Sidecar => format!(
            "the sidecar's frame_rate_hz = {} (the container states {})",
            trial.meta.frame_rate_hz.unwrap_or(f64::NAN),
            rate(s.container_rate_hz)
        ),
        FrameTimes::ContainerRate => format!(
            "the container's frame rate {} (no usable timestamps)",
            rate(s.container_rate_hz)
        ),
        FrameTimes::Missing => "none".into(),
    };
    vec![
        ("video".into(), s.path.display().to_string()),
        (
            "source".into(),
            format!("{}, {} x {} px", s.kind.describe(), s.width, s.height),
        ),
        (
            "frames".into(),
            format!(
                "{} decoded ({} in the container or folder)",
                video.n_decoded, s.n_frames
            ),
        ),
        ("frame times from".into(), times),
        (
            "detection".into(),
            format!(
                "marker diameter {} px, {} markers, min mass {}, max eccentricity {}, ROI {}",
                t.marker_diameter_px,
                match t.polarity {
                    peristalsis_ingest::video::Polarity::Bright => "bright",
                    peristalsis_ingest::video::Polarity::Dark => "dark",
                },
                t.min_mass,
                t.max_eccentricity,
                t.roi_px
                    .map_or("whole frame".into(), |[a, b, c, d]| format!(
                        "[{a}, {b}, {c}, {d}]"
                    ))
            ),
        ),
        (
            "linking".into(),
            format!(
                "{} markers, search radius {} px, background from {} frames",
                video.tracks.len(),
                t.search_radius_px.unwrap_or(2.0 * t.marker_diameter_px),
                video.background_frames
            ),
        ),
    ]
}

/// Detections per frame and the still with the markers tracked in it.
pub fn tracking_frames(trial: &LoadedTrial) -> Option<TrackingFrames> {
    let video = trial.video.as_deref()?;
    Some(TrackingFrames {
        detections_per_frame: video
            .detections_per_frame
            .iter()
            .map(|&d| f64::from(d))
            .collect(),
        still: video.still.as_ref().and_then(|s| tracked_still(trial, s)),
    })
}

/// The still as a PNG (at most 960 pixels wide) with the markers tracked in its frame.
fn tracked_still(trial: &LoadedTrial, still: &StillFrame) -> Option<TrackedStill> {
    let step = still.width.div_ceil(960).max(1);
    let (w, h) = (still.width.div_ceil(step), still.height.div_ceil(step));
    let mut pixels = Vec::with_capacity(w * h);
    for y in (0..still.height).step_by(step) {
        let row = still.pixels.get(y * still.width..(y + 1) * still.width)?;
        pixels.extend(row.iter().step_by(step));
    }
    let image = image::GrayImage::from_raw(w as u32, h as u32, pixels)?;
    let mut png = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .ok()?;
    let tracks = &trial.tracks;
    let f = still.index;
    let markers = match &tracks.pixels {
        Some(p) => tracks
            .markers
            .iter()
            .enumerate()
            .filter_map(|(m, name)| {
                let x = p.x_px.get(m)?.get(f).copied().flatten()?;
                let y = p.y_px.get(m)?.get(f).copied().flatten()?;
                Some((name.clone(), x, y))
            })
            .collect(),
        None => Vec::new(),
    };
    Some(TrackedStill {
        frame: f,
        time_s: tracks.time_s.get(f).copied().unwrap_or(f64::NAN),
        png,
        size_px: (w, h),
        scale: (still.scale * step) as f64,
        markers,
    })
}

/// What `track` writes beside `tracks.parquet` and `summary.md`.
#[derive(Debug, Clone, Copy)]
pub struct TrackingOutputs {
    /// `report.html`.
    pub report: bool,
    /// `<trial>.rrd`.
    pub recording: bool,
}

/// Writes the trial folder of `track` atomically: `<out>/<trial>/{tracks.parquet,
/// summary.md, report.html, <trial>.rrd}`.
pub fn write_tracking_dir(
    trial: &LoadedTrial,
    out: &Path,
    outputs: &TrackingOutputs,
) -> Result<PathBuf, PipelineError> {
    let summary = tracking_summary(trial).ok_or_else(|| {
        PipelineError::Usage(format!(
            "{}: tracking produced no video summary",
            trial.source.display()
        ))
    })?;
    let frames = tracking_frames(trial);
    let tracks = &trial.tracks;
    let markdown = format!(
        "# Tracking `{}`\n\nSource: `{}`\n\n{}",
        tracks.trial,
        trial.source.display(),
        peristalsis_reports::tracking_markdown(&summary)
    );
    output::write_trial_dir(out, &tracks.trial, |dir| {
        let mut df = tracks
            .to_dataframe()
            .map_err(|e| output::polars_err(dir, e))?;
        output::write_parquet(&dir.join("tracks.parquet"), &mut df)?;
        output::write_file(&dir.join("summary.md"), markdown.as_bytes())?;
        if outputs.report {
            let report = peristalsis_reports::TrackingReport {
                trial_id: tracks.trial.clone(),
                source: trial.source.display().to_string(),
                warnings: trial.warnings.clone(),
                metadata: report_metadata(trial),
                summary: summary.clone(),
                frames: frames
                    .clone()
                    .unwrap_or(peristalsis_reports::TrackingFrames {
                        detections_per_frame: Vec::new(),
                        still: None,
                    }),
                time_s: tracks.time_s.clone(),
                markers: tracks.markers.clone(),
                x_m: tracks
                    .x_m
                    .iter()
                    .map(|c| c.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
                    .collect(),
            };
            let path = dir.join(output::REPORT_FILE);
            let html =
                peristalsis_reports::tracking_html(&report).map_err(|e| PipelineError::Output {
                    path: path.clone(),
                    message: e.to_string(),
                })?;
            output::write_file(&path, html.as_bytes())?;
        }
        if outputs.recording {
            write_tracking_recording(trial, &dir.join(format!("{}.rrd", tracks.trial)), &markdown)?;
        }
        Ok(())
    })
}

/// The sidecar and calibration lines of the report.
fn report_metadata(trial: &LoadedTrial) -> Vec<(String, String)> {
    let cal = &trial.meta.calibration;
    vec![
        (
            "sidecar".into(),
            trial
                .meta_source
                .as_ref()
                .map_or("none (defaults)".into(), |p| p.display().to_string()),
        ),
        (
            "scale".into(),
            cal.scale()
                .map_or("none".into(), |s| format!("{s} m per pixel")),
        ),
        ("trial id".into(), trial.tracks.trial.clone()),
    ]
}

fn write_tracking_recording(
    trial: &LoadedTrial,
    path: &Path,
    markdown: &str,
) -> Result<(), PipelineError> {
    let Some(layer) = VideoLayer::of_trial(trial) else {
        return Ok(());
    };
    let t = &trial.tracks;
    let axis = FrameAxis {
        time_s: &t.time_s,
        frame: &t.frame,
        markers: &t.markers,
    };
    record::write_tracking_rrd(path, &t.trial, &axis, &layer, markdown).map_err(|e| {
        PipelineError::Output {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    })
}
