//! `peristalsis track`: a trial video (or frames folder) to marker tracks, without the
//! analysis after it; `analyze`, `batch` and `convert` run the same tracking as their
//! ingest stage.

use std::path::PathBuf;

use clap::Args;
use peristalsis_ingest::video::is_video_input;

use crate::error::PipelineError;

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
    let trial = crate::trial::load::load_with_progress(&args.video, args.meta.as_deref(), false)?;
    for w in &trial.warnings {
        tracing::warn!("{w}");
    }
    let dir = crate::trial::tracking::write_tracking_dir(
        &trial,
        &args.out,
        &crate::trial::tracking::TrackingOutputs {
            report: !args.no_report,
            recording: !args.no_rrd,
        },
    )?;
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
