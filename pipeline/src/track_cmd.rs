//! `peristalsis track`: a trial video (or frames folder) to marker tracks, without the
//! analysis after it; `analyze`, `batch` and `convert` run the same tracking as their
//! ingest stage.

use std::path::PathBuf;

use std::io::IsTerminal as _;

use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use peristalsis_ingest::LoadedTrial;
use peristalsis_ingest::video::is_video_input;

use crate::error::PipelineError;
use crate::output;
use crate::record::{self, FrameAxis, VideoLayer};
use crate::tracking_qa::{tracking_frames, tracking_summary};

/// `peristalsis track`.
#[derive(Debug, Args)]
pub struct TrackArgs {
    /// The trial video (`.mp4`, `.avi`, or anything else ffmpeg decodes: `.mov`, `.mkv`) or
    /// a folder of numbered PNG or TIFF frames (8 or 16 bit).
    pub video: PathBuf,
    /// Trial metadata with the `[tracking]` settings and the calibration; default:
    /// `<video stem>.toml` beside the video, else `trial.toml` in its folder (for a frames
    /// folder also `trial.toml` inside it).
    #[arg(long, value_name = "TOML")]
    pub meta: Option<PathBuf>,
    /// Output folder; the tracks go to `<out>/<trial id>/`.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Skip the Rerun recording.
    #[arg(long)]
    pub no_rrd: bool,
    /// Skip the HTML report.
    #[arg(long)]
    pub no_report: bool,
}

/// Runs `peristalsis track`: writes `<out>/<trial>/{tracks.parquet, summary.md, report.html,
/// <trial>.rrd}`.
pub fn run(args: &TrackArgs) -> anyhow::Result<()> {
    if !is_video_input(&args.video) {
        return Err(PipelineError::Usage(format!(
            "{}: not a video (.mp4, .avi, .mov, .mkv, .m4v, .webm) or a folder of frames; \
             marker exports go straight to `peristalsis analyze`",
            args.video.display()
        ))
        .into());
    }
    let trial = load_with_progress(&args.video, args.meta.as_deref(), false)?;
    for w in &trial.warnings {
        tracing::warn!("{w}");
    }
    let dir = write_tracking(&trial, args)?;
    let t = &trial.tracks;
    let gaps: usize = t.x_m.iter().flatten().filter(|v| v.is_none()).count();
    outln!(
        "trial {}: {} frames, {} markers tracked, {} gap samples ({:.2} %)",
        t.trial,
        t.n_frames(),
        t.n_markers(),
        gaps,
        100.0 * gaps as f64 / (t.n_frames() * t.n_markers()).max(1) as f64
    );
    outln!("results: {}", dir.display());
    Ok(())
}

/// [`peristalsis_ingest::load_trial_with`] with the tracking progress bar: `analyze` and
/// `track` load this way (for a marker export the bar never shows).
pub fn load_with_progress(
    export: &std::path::Path,
    meta: Option<&std::path::Path>,
    salvage: bool,
) -> Result<LoadedTrial, peristalsis_ingest::IngestError> {
    let bar = frames_bar();
    let progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let trial = peristalsis_ingest::load_trial_with(
        export,
        meta,
        &peristalsis_ingest::LoadOptions {
            salvage,
            progress: Some(&progress),
        },
    );
    bar.finish_and_clear();
    trial
}

/// The progress bar of tracking a video (frames detected), on stderr; hidden when stderr is
/// not a terminal and until the first frame is done (marker exports never show it).
fn frames_bar() -> ProgressBar {
    let bar = ProgressBar::hidden();
    if std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::stderr());
    }
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} frames tracked [{elapsed_precise}, {per_sec}, ETA {eta}]",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Writes the trial folder of `track` atomically.
fn write_tracking(trial: &LoadedTrial, args: &TrackArgs) -> Result<PathBuf, PipelineError> {
    let summary = tracking_summary(trial).ok_or_else(|| {
        PipelineError::Usage(format!(
            "{}: tracking produced no video summary",
            args.video.display()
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
    output::write_trial_dir(&args.out, &tracks.trial, |dir| {
        let mut df = tracks
            .to_dataframe()
            .map_err(|e| output::polars_err(dir, e))?;
        output::write_parquet(&dir.join("tracks.parquet"), &mut df)?;
        output::write_file(&dir.join("summary.md"), markdown.as_bytes())?;
        if !args.no_report {
            let report = peristalsis_reports::TrackingReport {
                trial_id: tracks.trial.clone(),
                source: trial.source.display().to_string(),
                warnings: trial.warnings.clone(),
                metadata: metadata(trial),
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
            let path = dir.join(crate::report::REPORT_FILE);
            let html =
                peristalsis_reports::tracking_html(&report).map_err(|e| PipelineError::Output {
                    path: path.clone(),
                    message: e.to_string(),
                })?;
            output::write_file(&path, html.as_bytes())?;
        }
        if !args.no_rrd {
            write_recording(trial, &dir.join(format!("{}.rrd", tracks.trial)), &markdown)?;
        }
        Ok(())
    })
}

/// The sidecar and calibration lines of the report.
fn metadata(trial: &LoadedTrial) -> Vec<(String, String)> {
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

fn write_recording(
    trial: &LoadedTrial,
    path: &std::path::Path,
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
