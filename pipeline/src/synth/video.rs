//! `peristalsis synth --format mp4|avi|png|tiff`: a synthetic trial filmed from the side.
//! The markers of [`crate::synth`]'s trial are drawn as blurred discs on a textured,
//! unevenly lit background with sensor noise ([`peristalsis_ingest::video::Renderer`]),
//! smeared over the exposure (motion blur), and encoded with ffmpeg (MP4 H.264, AVI MJPEG)
//! or written as numbered images (8-bit PNG, 16-bit TIFF). The centre of every marker in
//! every frame, the centroid of its smeared image, goes to `<stem>.centres.tsv`.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::Context as _;
use peristalsis_ingest::video::{GreyFrame, RenderParams, Renderer, Spot};

use crate::synth::SynthTrial;

/// How a trial is filmed.
#[derive(Debug, Clone)]
pub struct Camera {
    /// What the frames look like (size, marker size and contrast, light, noise).
    pub render: RenderParams,
    /// Pixels per metre in the object plane.
    pub px_per_m: f64,
    /// World point (x, y), metres, at the left edge and the vertical centre of the frame.
    pub origin_m: (f64, f64),
    /// Exposure as a share of the frame interval (default 0.5, a 180-degree shutter):
    /// a marker moving during it is smeared.
    pub exposure_share: f64,
    /// Sub-frame positions the exposure is drawn from (default 5).
    pub blur_steps: usize,
}

/// Left and right margins of the frame, pixels: markers stay this far from the edges.
const MARGIN_PX: f64 = 30.0;

impl Camera {
    /// A camera of `render`'s frame that sees the whole trial: the scale fits the markers'
    /// full x range (start to end of the trial) between margins.
    pub fn framing(trial: &SynthTrial, render: RenderParams) -> Self {
        let finite = |v: &&f64| v.is_finite();
        let xs = trial.x_m.iter().flatten().filter(finite);
        let (lo, hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        });
        let ys: Vec<f64> = trial.y_m.iter().flatten().filter(finite).copied().collect();
        let y_mid = ys.iter().sum::<f64>() / ys.len().max(1) as f64;
        let span = (hi - lo).max(1e-3);
        let usable = (render.width as f64 - 2.0 * MARGIN_PX).max(1.0);
        Self {
            px_per_m: usable / span,
            origin_m: (lo - MARGIN_PX * span / usable, y_mid),
            render,
            exposure_share: 0.5,
            blur_steps: 5,
        }
    }

    /// The smallest distance between neighbouring markers over the trial, pixels.
    pub fn min_spacing_px(&self, trial: &SynthTrial) -> f64 {
        let mut min = f64::INFINITY;
        for pair in trial.x_m.windows(2) {
            for (a, b) in pair[0].iter().zip(&pair[1]) {
                let d = (a - b).abs() * self.px_per_m;
                if d.is_finite() {
                    min = min.min(d);
                }
            }
        }
        min
    }

    /// Image position of world point `(x, y)`, pixels (y down).
    fn to_px(&self, x: f64, y: f64) -> (f64, f64) {
        (
            (x - self.origin_m.0) * self.px_per_m,
            self.render.height as f64 / 2.0 - (y - self.origin_m.1) * self.px_per_m,
        )
    }
}

/// Position of marker `m` at fractional frame `f`, linear between frames; `None` in a
/// dropout or outside the trial.
fn position_at(trial: &SynthTrial, m: usize, f: f64) -> Option<(f64, f64)> {
    let xs = trial.x_m.get(m)?;
    let ys = trial.y_m.get(m)?;
    let last = xs.len().checked_sub(1)? as f64;
    let f = f.clamp(0.0, last);
    let (i, w) = (f.floor() as usize, f - f.floor());
    let j = (i + 1).min(xs.len() - 1);
    let (x0, y0, x1, y1) = (*xs.get(i)?, *ys.get(i)?, *xs.get(j)?, *ys.get(j)?);
    let (x, y) = (x0 + w * (x1 - x0), y0 + w * (y1 - y0));
    (x.is_finite() && y.is_finite()).then_some((x, y))
}

/// The spots of frame `k` (each marker at `blur_steps` positions over the exposure, centred
/// on the frame time) and each marker's true centre, the mean of its spots.
fn frame_spots(
    trial: &SynthTrial,
    camera: &Camera,
    k: usize,
) -> (Vec<Spot>, Vec<Option<(f64, f64)>>) {
    let steps = camera.blur_steps.max(1);
    let weight = 1.0 / steps as f64;
    let mut spots = Vec::with_capacity(trial.markers.len() * steps);
    let mut centres = Vec::with_capacity(trial.markers.len());
    for m in 0..trial.markers.len() {
        let mut sum = (0.0, 0.0);
        let mut seen = 0usize;
        for s in 0..steps {
            let offset = if steps == 1 {
                0.0
            } else {
                camera.exposure_share * (s as f64 / (steps - 1) as f64 - 0.5)
            };
            // A dropout in the trial is an occluded marker: not drawn at all.
            let Some((x, y)) = position_at(trial, m, k as f64 + offset)
                .filter(|_| trial.x_m[m].get(k).is_some_and(|v| v.is_finite()))
            else {
                continue;
            };
            let (x_px, y_px) = camera.to_px(x, y);
            spots.push(Spot { x_px, y_px, weight });
            sum = (sum.0 + x_px, sum.1 + y_px);
            seen += 1;
        }
        centres.push((seen == steps).then(|| (sum.0 / steps as f64, sum.1 / steps as f64)));
    }
    (spots, centres)
}

/// What to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VideoFormat {
    /// H.264 in MP4 (ffmpeg's libx264, near-lossless).
    Mp4,
    /// Motion JPEG in AVI (ffmpeg).
    Avi,
    /// A folder of 8-bit PNG frames.
    Png,
    /// A folder of 16-bit TIFF frames.
    Tiff,
}

fn to_u8(frame: &GreyFrame) -> Vec<u8> {
    frame
        .pixels
        .iter()
        .map(|v| v.round().clamp(0.0, 255.0) as u8)
        .collect()
}

/// One rendered frame and the true marker centres in it, pixels.
type RenderedFrame = (GreyFrame, Vec<Option<(f64, f64)>>);

/// Renders every frame of `trial` and writes it to `out` as `format` (atomically: a
/// temporary file or folder renamed into place). Returns the true centres,
/// `[frame][marker]`, pixels.
pub fn write_video(
    trial: &SynthTrial,
    camera: &Camera,
    format: VideoFormat,
    out: &Path,
    seed: u64,
) -> anyhow::Result<Vec<Vec<Option<(f64, f64)>>>> {
    let renderer = Renderer::new(&camera.render);
    let n = trial.time_s.len();
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
    let render = |k: usize| {
        let (spots, c) = frame_spots(trial, camera, k);
        (
            renderer.render(&spots, seed.wrapping_mul(1_000_003).wrapping_add(k as u64)),
            c,
        )
    };
    match format {
        VideoFormat::Png | VideoFormat::Tiff => write_image_folder(render, n, format, parent, out),
        VideoFormat::Mp4 | VideoFormat::Avi => {
            let size = format!("{}x{}", camera.render.width, camera.render.height);
            let rate = format!("{}", trial.truth.frame_rate_hz());
            write_encoded_video(render, n, format, (&size, &rate), parent, out)
        }
    }
}

/// Writes the frames as numbered images into a temporary folder renamed to `out`.
fn write_image_folder(
    render: impl Fn(usize) -> RenderedFrame,
    n: usize,
    format: VideoFormat,
    parent: &Path,
    out: &Path,
) -> anyhow::Result<Vec<Vec<Option<(f64, f64)>>>> {
    let mut centres = Vec::with_capacity(n);
    let tmp = tempfile::Builder::new()
        .prefix(".synth-frames")
        .tempdir_in(parent)
        .context("temporary frames folder")?;
    let digits = n.to_string().len().max(6);
    for k in 0..n {
        let (frame, c) = render(k);
        centres.push(c);
        let path = save_frame(&frame, format, tmp.path(), k, digits)?;
        tracing::trace!(frame = k, path = %path.display(), "frame written");
    }
    if out.exists() {
        std::fs::remove_dir_all(out).with_context(|| format!("replacing {}", out.display()))?;
    }
    let kept = tmp.keep();
    std::fs::rename(&kept, out).with_context(|| format!("writing {}", out.display()))?;
    crate::output::set_public(out, 0o755)
        .with_context(|| format!("permissions of {}", out.display()))?;
    Ok(centres)
}

/// Saves frame `k` in `dir` as `frame_<k>.png` (8-bit) or `frame_<k>.tif` (16-bit).
fn save_frame(
    frame: &GreyFrame,
    format: VideoFormat,
    dir: &Path,
    k: usize,
    digits: usize,
) -> anyhow::Result<PathBuf> {
    let (w, h) = (frame.width as u32, frame.height as u32);
    if format == VideoFormat::Png {
        let p = dir.join(format!("frame_{k:0digits$}.png"));
        image::GrayImage::from_raw(w, h, to_u8(frame))
            .context("frame buffer")?
            .save(&p)
            .with_context(|| format!("writing {}", p.display()))?;
        Ok(p)
    } else {
        // The 8-bit scene scaled to the 16-bit range, as a 16-bit camera records it.
        let deep: Vec<u16> = frame
            .pixels
            .iter()
            .map(|v| (v * 256.0).round().clamp(0.0, 65535.0) as u16)
            .collect();
        let p = dir.join(format!("frame_{k:0digits$}.tif"));
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(w, h, deep)
            .context("frame buffer")?
            .save(&p)
            .with_context(|| format!("writing {}", p.display()))?;
        Ok(p)
    }
}

/// Pipes the frames through ffmpeg into a temporary file persisted as `out`;
/// `(size, rate)` are ffmpeg's `-s WxH` and `-framerate`.
fn write_encoded_video(
    render: impl Fn(usize) -> RenderedFrame,
    n: usize,
    format: VideoFormat,
    (size, rate): (&str, &str),
    parent: &Path,
    out: &Path,
) -> anyhow::Result<Vec<Vec<Option<(f64, f64)>>>> {
    let mut centres = Vec::with_capacity(n);
    let tmp = tempfile::Builder::new()
        .prefix(".synth-video")
        .tempfile_in(parent)
        .context("temporary video file")?;
    let tmp_path: PathBuf = tmp.path().to_path_buf();
    let mut child = spawn_ffmpeg(ffmpeg_command(format, size, rate, &tmp_path))?;
    let mut stdin = child.stdin.take().context("ffmpeg's input pipe")?;
    let mut write_error = None;
    for k in 0..n {
        let (frame, c) = render(k);
        centres.push(c);
        if let Err(e) = stdin.write_all(&to_u8(&frame)) {
            write_error = Some(e);
            break;
        }
    }
    drop(stdin);
    let output = child.wait_with_output().context("waiting for ffmpeg")?;
    if !output.status.success() || write_error.is_some() {
        anyhow::bail!(
            "ffmpeg could not encode {}: {}",
            out.display(),
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    tmp.persist(out)
        .with_context(|| format!("writing {}", out.display()))?;
    crate::output::set_public(out, 0o644)
        .with_context(|| format!("permissions of {}", out.display()))?;
    Ok(centres)
}

/// The ffmpeg command reading raw grey frames on stdin and encoding `format` to `to`.
fn ffmpeg_command(format: VideoFormat, size: &str, rate: &str, to: &Path) -> Command {
    let mut cmd = Command::new("ffmpeg");
    cmd.args([
        "-y", "-v", "error", "-nostdin", "-f", "rawvideo", "-pix_fmt", "gray",
    ])
    .args(["-s", size, "-framerate", rate, "-i", "-"]);
    match format {
        // H.264 at crf 18 (visually lossless: the sensor noise is what it smooths), in
        // yuv420p, the layout every player decodes.
        VideoFormat::Mp4 => cmd.args([
            "-c:v",
            "libx264",
            "-preset",
            "fast",
            "-crf",
            "18",
            "-pix_fmt",
            "yuv420p",
            "-movflags",
            "+faststart",
            "-f",
            "mp4",
        ]),
        _ => cmd.args([
            "-c:v", "mjpeg", "-q:v", "2", "-pix_fmt", "yuvj420p", "-f", "avi",
        ]),
    };
    cmd.arg(to)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    cmd
}

/// Starts ffmpeg; a missing ffmpeg gets an error saying how to install it.
fn spawn_ffmpeg(mut cmd: Command) -> anyhow::Result<std::process::Child> {
    cmd.spawn().map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            anyhow::anyhow!(
                "`ffmpeg` was not found on the PATH; it encodes --format mp4 and avi. \
                 Install it (Debian/Ubuntu: `sudo apt-get install ffmpeg`; macOS: `brew \
                 install ffmpeg`), or write --format png"
            )
        } else {
            anyhow::anyhow!("cannot run ffmpeg: {e}")
        }
    })
}

/// `<stem>.centres.tsv`: `frame\tmarker\tx_px\ty_px` (tab-separated, so that an archive
/// scan for `.csv` trials passes it by) for every marker seen in every frame
/// (the centroid of its smeared image), markers named as tracking names them (`m01`...,
/// left to right in the image).
pub fn centres_tsv(centres: &[Vec<Option<(f64, f64)>>]) -> String {
    let n_markers = centres.iter().map(Vec::len).max().unwrap_or(0);
    let digits = n_markers.to_string().len().max(2);
    let mut out = String::from("frame\tmarker\tx_px\ty_px\n");
    for (k, row) in centres.iter().enumerate() {
        // Tracking names markers left to right; the trial lists them head (right) first.
        for (rank, c) in row.iter().rev().enumerate() {
            if let Some((x, y)) = c {
                out.push_str(&format!("{k}\tm{:0digits$}\t{x:.4}\t{y:.4}\n", rank + 1));
            }
        }
    }
    out
}
