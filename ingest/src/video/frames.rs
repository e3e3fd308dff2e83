//! Reading the frames of a trial video: MP4, AVI and whatever else the `ffmpeg` build
//! decodes through the `ffmpeg` command-line tool (raw grey frames over a pipe), and
//! folders of PNG or TIFF images (8 or 16 bit) through the `image` crate.
//!
//! * [`open`] looks at the input once: frame size, frame count, the container's frame
//!   times (`ffprobe` packet timestamps, sorted into presentation order) and rate.
//! * [`FrameSource::sample`] decodes a few frames spread over the trial (the background).
//! * [`FrameSource::for_each_frame`] decodes every frame in order, none dropped or
//!   duplicated (`-fps_mode passthrough`: ffmpeg passes the decoded frames through instead of
//!   resampling them to a constant rate).
//!
//! Grey values keep their range: 0-255 for 8-bit sources, 0-65535 for 16-bit ones.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use super::detect::GreyFrame;
use crate::error::IngestError;

/// Extensions read as video files through ffmpeg (compared without case).
pub const VIDEO_EXTENSIONS: [&str; 6] = ["mp4", "m4v", "mov", "avi", "mkv", "webm"];

/// Extensions of frame images in a frames folder (compared without case).
pub const IMAGE_EXTENSIONS: [&str; 3] = ["png", "tif", "tiff"];

/// Largest frame accepted, pixels (8192 x 8192): a header claiming more is damaged.
pub const MAX_FRAME_PIXELS: usize = 8192 * 8192;

/// Whether `path` is a trial video (by extension) or a folder of frame images.
pub fn is_video_input(path: &Path) -> bool {
    if path.is_dir() {
        return true;
    }
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| VIDEO_EXTENSIONS.iter().any(|v| v.eq_ignore_ascii_case(e)))
}

/// What kind of input the frames come from.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub enum VideoKind {
    /// A video file decoded by ffmpeg: container (`mov,mp4,m4a,3gp,3g2,mj2`, `avi`) and
    /// codec (`h264`, `mjpeg`) as ffprobe names them.
    Video {
        /// ffprobe's `format_name`.
        container: String,
        /// ffprobe's `codec_name`.
        codec: String,
    },
    /// A folder of numbered PNG or TIFF images.
    Images {
        /// Bits per grey sample of the first image (8 or 16).
        bit_depth: u8,
    },
}

impl VideoKind {
    /// Whether the source is an MP4 file (the Rerun viewer plays it as a video asset).
    pub fn is_mp4(&self) -> bool {
        matches!(self, Self::Video { container, .. } if container.split(',').any(|c| c == "mp4"))
    }

    /// Short text for reports: `mp4 (h264)`, `avi (mjpeg)`, `PNG/TIFF frames, 16 bit`.
    pub fn describe(&self) -> String {
        match self {
            Self::Video { container, codec } => {
                let short = if self.is_mp4() {
                    "mp4"
                } else {
                    container.as_str()
                };
                format!("{short} ({codec})")
            }
            Self::Images { bit_depth } => format!("image frames, {bit_depth} bit"),
        }
    }
}

/// An opened video or frames folder.
#[derive(Debug, Clone)]
pub struct FrameSource {
    /// The video file or folder.
    pub path: PathBuf,
    /// Container and codec, or image frames.
    pub kind: VideoKind,
    /// Frame width, pixels.
    pub width: usize,
    /// Frame height, pixels.
    pub height: usize,
    /// Frames the container or folder holds (ffprobe's packet count for a video).
    pub n_frames: usize,
    /// Presentation time of each frame from the container, seconds from its first frame;
    /// `None` for image frames and for containers without timestamps.
    pub container_times_s: Option<Vec<f64>>,
    /// Frame rate the container states (`avg_frame_rate`), Hz.
    pub container_rate_hz: Option<f64>,
    /// Image frames: the files in frame order.
    files: Vec<PathBuf>,
    /// Video: decode 16-bit grey (the source has more than 8 bits per sample).
    deep: bool,
    /// Video: packets flagged as keyframes (decodable alone).
    n_keyframes: usize,
}

fn video_err(path: &Path, frame: Option<String>, message: impl Into<String>) -> IngestError {
    IngestError::Video {
        path: path.to_path_buf(),
        frame,
        message: message.into(),
    }
}

/// The message for a missing ffmpeg: what it is needed for and how to get it.
fn ffmpeg_missing(path: &Path, tool: &str) -> IngestError {
    video_err(
        path,
        None,
        format!(
            "`{tool}` was not found on the PATH; it decodes video files. Install it \
             (Debian/Ubuntu: `sudo apt-get install ffmpeg`; macOS: `brew install ffmpeg`; \
             conda: `conda install -c conda-forge ffmpeg`), or export the frames as PNG or \
             TIFF images into a folder and give the folder"
        ),
    )
}

/// Opens `path`: a frames folder or a video file.
pub fn open(path: &Path) -> Result<FrameSource, IngestError> {
    if path.is_dir() {
        open_images(path)
    } else {
        open_video(path)
    }
}

// ------------------------------------------------------------------------------------------
// Frames folders
// ------------------------------------------------------------------------------------------

/// The frame number in an image's file name: the last run of digits of its stem
/// (`frame_0012.png` -> 12, `run3_000045.tif` -> 45).
pub fn frame_number(stem: &str) -> Option<u64> {
    let bytes = stem.as_bytes();
    let end = bytes.iter().rposition(u8::is_ascii_digit)? + 1;
    let start = bytes[..end]
        .iter()
        .rposition(|b| !b.is_ascii_digit())
        .map_or(0, |i| i + 1);
    stem.get(start..end)?.parse().ok()
}

/// Whether `path` is named like a frame image (PNG or TIFF, by extension).
pub fn is_frame_image(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| IMAGE_EXTENSIONS.iter().any(|v| v.eq_ignore_ascii_case(e)))
}

fn open_images(dir: &Path) -> Result<FrameSource, IngestError> {
    let entries = std::fs::read_dir(dir).map_err(|e| IngestError::Io {
        path: dir.to_path_buf(),
        source: e,
    })?;
    let mut numbered: Vec<(u64, PathBuf)> = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| IngestError::Io {
            path: dir.to_path_buf(),
            source: e,
        })?;
        // The name is only ever joined to this folder, as read_dir gave it.
        let path = entry.path();
        let hidden = entry.file_name().to_string_lossy().starts_with('.');
        if hidden || !path.is_file() || !is_frame_image(&path) {
            continue;
        }
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        let Some(number) = frame_number(stem) else {
            return Err(video_err(
                dir,
                Some(entry.file_name().to_string_lossy().into_owned()),
                "a frame image without a number in its name; expected names such as \
                 `frame_000123.png` (frames are ordered by the last number in the name)",
            ));
        };
        numbered.push((number, path));
    }
    if numbered.is_empty() {
        return Err(video_err(
            dir,
            None,
            format!(
                "no frame images in the folder; expected numbered {} files",
                IMAGE_EXTENSIONS.join("/")
            ),
        ));
    }
    numbered.sort();
    if let Some(pair) = numbered.windows(2).find(|w| w[0].0 == w[1].0) {
        let name = |p: &Path| {
            p.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        };
        return Err(video_err(
            dir,
            None,
            format!(
                "`{}` and `{}` have the same frame number {}; expected one image per frame",
                name(&pair[0].1),
                name(&pair[1].1),
                pair[0].0
            ),
        ));
    }
    let files: Vec<PathBuf> = numbered.into_iter().map(|(_, p)| p).collect();
    let first = read_image(dir, &files[0])?;
    let bit_depth = first.1;
    Ok(FrameSource {
        path: dir.to_path_buf(),
        kind: VideoKind::Images { bit_depth },
        width: first.0.width,
        height: first.0.height,
        n_frames: files.len(),
        container_times_s: None,
        container_rate_hz: None,
        files,
        deep: bit_depth > 8,
        n_keyframes: 0,
    })
}

/// One frame image as grey values in its own range, with its bit depth.
fn read_image(dir: &Path, file: &Path) -> Result<(GreyFrame, u8), IngestError> {
    let name = || {
        file.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let reader = image::ImageReader::open(file)
        .map_err(|e| video_err(dir, Some(name()), format!("cannot open: {e}")))?
        .with_guessed_format()
        .map_err(|e| video_err(dir, Some(name()), format!("cannot read: {e}")))?;
    let img = reader.decode().map_err(|e| {
        video_err(
            dir,
            Some(name()),
            format!("not a readable PNG or TIFF image: {e}"),
        )
    })?;
    let (width, height) = (img.width() as usize, img.height() as usize);
    if width == 0 || height == 0 || width.saturating_mul(height) > MAX_FRAME_PIXELS {
        return Err(video_err(
            dir,
            Some(name()),
            format!("{width} x {height} pixels; expected 1 to {MAX_FRAME_PIXELS} pixels"),
        ));
    }
    let deep = img.color().bits_per_pixel() / u16::from(img.color().channel_count()) > 8;
    let pixels: Vec<f32> = if deep {
        img.into_luma16()
            .into_raw()
            .into_iter()
            .map(f32::from)
            .collect()
    } else {
        img.into_luma8()
            .into_raw()
            .into_iter()
            .map(f32::from)
            .collect()
    };
    Ok((
        GreyFrame {
            width,
            height,
            pixels,
        },
        if deep { 16 } else { 8 },
    ))
}

// ------------------------------------------------------------------------------------------
// Video files (ffmpeg)
// ------------------------------------------------------------------------------------------

/// Runs a tool to completion and returns its stdout; a failure names the tool and quotes
/// the end of its stderr.
fn run_tool(path: &Path, tool: &str, args: &[&std::ffi::OsStr]) -> Result<Vec<u8>, IngestError> {
    let output = Command::new(tool)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => ffmpeg_missing(path, tool),
            _ => video_err(path, None, format!("cannot run `{tool}`: {e}")),
        })?;
    if !output.status.success() {
        return Err(video_err(
            path,
            None,
            format!(
                "not a readable video: `{tool}` says: {}",
                stderr_tail(&output.stderr)
            ),
        ));
    }
    Ok(output.stdout)
}

/// The last lines of a tool's stderr, for an error message (at most 400 characters).
fn stderr_tail(stderr: &[u8]) -> String {
    let text = String::from_utf8_lossy(stderr);
    let text = text.trim();
    if text.is_empty() {
        return "(nothing on stderr)".into();
    }
    let start = text.char_indices().rev().nth(399).map_or(0, |(i, _)| i);
    text[start..].replace('\n', " | ")
}

/// `num/den` as ffprobe writes rates; `None` for `0/0` and nonsense.
fn parse_rate(text: &str) -> Option<f64> {
    let (n, d) = text.split_once('/')?;
    let (n, d): (f64, f64) = (n.trim().parse().ok()?, d.trim().parse().ok()?);
    let rate = n / d;
    (rate.is_finite() && rate > 0.0).then_some(rate)
}

/// `ffprobe` on the first video stream of `path`: the `entries` asked for, in `format`.
fn ffprobe(path: &Path, entries: &str, format: &str) -> Result<Vec<u8>, IngestError> {
    let os = std::ffi::OsStr::new;
    run_tool(
        path,
        "ffprobe",
        &[
            os("-v"),
            os("error"),
            os("-select_streams"),
            os("v:0"),
            os("-show_entries"),
            os(entries),
            os("-of"),
            os(format),
            path.as_os_str(),
        ],
    )
}

fn open_video(path: &Path) -> Result<FrameSource, IngestError> {
    if !path.is_file() {
        return Err(IngestError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        });
    }
    let stream = ffprobe(
        path,
        "stream=width,height,codec_name,pix_fmt,avg_frame_rate:format=format_name",
        "json",
    )?;
    let info: serde_json::Value = serde_json::from_slice(&stream)
        .map_err(|e| video_err(path, None, format!("ffprobe's answer is not JSON: {e}")))?;
    let Some(s) = info.get("streams").and_then(|s| s.get(0)) else {
        return Err(video_err(
            path,
            None,
            "no video stream; expected a video file with at least one video track",
        ));
    };
    let dim = |key: &str| s.get(key).and_then(serde_json::Value::as_u64).unwrap_or(0) as usize;
    let (width, height) = (dim("width"), dim("height"));
    if width == 0 || height == 0 || width.saturating_mul(height) > MAX_FRAME_PIXELS {
        return Err(video_err(
            path,
            None,
            format!("video frames of {width} x {height} pixels; expected 1 to {MAX_FRAME_PIXELS}"),
        ));
    }
    let text = |v: Option<&serde_json::Value>| {
        v.and_then(serde_json::Value::as_str)
            .unwrap_or("unknown")
            .to_string()
    };
    let codec = text(s.get("codec_name"));
    let pix_fmt = text(s.get("pix_fmt"));
    let container = text(info.get("format").and_then(|f| f.get("format_name")));
    let container_rate_hz = s
        .get("avg_frame_rate")
        .and_then(serde_json::Value::as_str)
        .and_then(parse_rate);
    // Packet timestamps without decoding: one packet per frame for video streams, in
    // decode order, so sorted they are the presentation times.
    let packets = ffprobe(path, "packet=pts_time,flags", "csv=p=0")?;
    let packets = String::from_utf8_lossy(&packets);
    let mut times: Vec<f64> = Vec::new();
    let mut all_timed = true;
    let (mut n_frames, mut n_keyframes) = (0usize, 0usize);
    for line in packets.lines().map(str::trim).filter(|l| !l.is_empty()) {
        n_frames += 1;
        let mut fields = line.split(',');
        match fields.next().map(str::parse::<f64>) {
            Some(Ok(t)) if t.is_finite() => times.push(t),
            _ => all_timed = false,
        }
        if fields.next().is_some_and(|f| f.starts_with('K')) {
            n_keyframes += 1;
        }
    }
    if n_frames == 0 {
        return Err(video_err(path, None, "the video has no frames"));
    }
    times.sort_by(f64::total_cmp);
    let container_times_s = (all_timed && times.windows(2).all(|w| w[1] > w[0])).then(|| {
        let t0 = times.first().copied().unwrap_or(0.0);
        times.iter().map(|t| t - t0).collect()
    });
    // More than 8 bits per sample (`gray16le`, `yuv420p10le`, ...): decode 16-bit grey.
    let deep = ["10", "12", "14", "16"]
        .iter()
        .any(|b| pix_fmt.contains(&format!("{b}le")) || pix_fmt.contains(&format!("{b}be")));
    Ok(FrameSource {
        path: path.to_path_buf(),
        kind: VideoKind::Video { container, codec },
        width,
        height,
        n_frames,
        container_times_s,
        container_rate_hz,
        files: Vec::new(),
        deep,
        n_keyframes,
    })
}

/// Spawns ffmpeg decoding the first video stream of `path` to raw grey frames on stdout,
/// every decoded frame passed through (`-fps_mode passthrough`), after the video filter
/// `filter` if given.
fn spawn_decoder(
    path: &Path,
    deep: bool,
    filter: Option<&str>,
    keyframes_only: bool,
) -> Result<std::process::Child, IngestError> {
    let mut cmd = Command::new("ffmpeg");
    cmd.args(["-v", "error", "-nostdin"]);
    if keyframes_only {
        cmd.args(["-skip_frame", "nokey"]);
    }
    cmd.arg("-i").arg(path).args(["-map", "0:v:0"]);
    if let Some(f) = filter {
        cmd.args(["-vf", f]);
    }
    cmd.args([
        "-fps_mode",
        "passthrough",
        "-f",
        "rawvideo",
        "-pix_fmt",
        if deep { "gray16le" } else { "gray" },
        "-",
    ])
    .stdin(Stdio::null())
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    cmd.spawn().map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => ffmpeg_missing(path, "ffmpeg"),
        _ => video_err(path, None, format!("cannot run `ffmpeg`: {e}")),
    })
}

/// Reads raw frames from a decoder until it ends, calling `f(index, frame)`; checks the
/// decoder's exit status and returns the number of frames.
fn drain_decoder(
    path: &Path,
    mut child: std::process::Child,
    width: usize,
    height: usize,
    deep: bool,
    mut f: impl FnMut(usize, GreyFrame) -> Result<(), IngestError>,
) -> Result<usize, IngestError> {
    let bytes_per_sample = if deep { 2 } else { 1 };
    let frame_bytes = width * height * bytes_per_sample;
    let mut stdout = child
        .stdout
        .take()
        .ok_or_else(|| video_err(path, None, "ffmpeg has no output pipe"))?;
    // stderr is read on its own thread so that a chatty decoder never blocks on a full pipe.
    let stderr = child.stderr.take();
    let errors = std::thread::spawn(move || {
        let mut buf = Vec::new();
        if let Some(mut s) = stderr {
            let _ = s.by_ref().take(64 * 1024).read_to_end(&mut buf);
            let _ = std::io::copy(&mut s, &mut std::io::sink());
        }
        buf
    });
    let mut raw = vec![0u8; frame_bytes];
    let mut index = 0usize;
    let mut outcome = Ok(());
    loop {
        match read_full(&mut stdout, &mut raw) {
            Ok(0) => break,
            Ok(n) if n < frame_bytes => {
                outcome = Err(video_err(
                    path,
                    Some(format!("frame {index}")),
                    format!("the decoder stopped inside the frame ({n} of {frame_bytes} bytes)"),
                ));
                break;
            }
            Ok(_) => {}
            Err(e) => {
                outcome = Err(video_err(
                    path,
                    Some(format!("frame {index}")),
                    e.to_string(),
                ));
                break;
            }
        }
        let pixels: Vec<f32> = if deep {
            raw.chunks_exact(2)
                .map(|b| f32::from(u16::from_le_bytes([b[0], b[1]])))
                .collect()
        } else {
            raw.iter().map(|&b| f32::from(b)).collect()
        };
        if let Err(e) = f(
            index,
            GreyFrame {
                width,
                height,
                pixels,
            },
        ) {
            outcome = Err(e);
            break;
        }
        index += 1;
    }
    drop(stdout);
    if outcome.is_err() {
        let _ = child.kill();
    }
    let status = child.wait();
    let stderr = errors.join().unwrap_or_default();
    outcome?;
    match status {
        Ok(s) if s.success() => Ok(index),
        Ok(_) => Err(video_err(
            path,
            Some(format!("frame {index}")),
            format!(
                "ffmpeg could not decode the video: {}",
                stderr_tail(&stderr)
            ),
        )),
        Err(e) => Err(video_err(path, None, format!("ffmpeg: {e}"))),
    }
}

/// Fills `buf` from `r`; returns the bytes read (less than `buf.len()` only at the end).
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match r.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

impl FrameSource {
    /// Up to `count` frames spread evenly over the trial (all frames if there are fewer).
    pub fn sample(&self, count: usize) -> Result<Vec<GreyFrame>, IngestError> {
        let count = count.clamp(1, self.n_frames.max(1));
        let step = (self.n_frames / count).max(1);
        if self.files.is_empty() {
            // Keyframes decode alone, so when there are enough of them (long videos) only
            // they are decoded; otherwise ffmpeg decodes every frame and passes on every
            // step-th. Either way the samples spread over the whole trial.
            let keyframes_only = self.n_keyframes >= count && self.n_keyframes < self.n_frames;
            let every = if keyframes_only {
                (self.n_keyframes / count).max(1)
            } else {
                step
            };
            let filter = format!("select='not(mod(n\\,{every}))'");
            let child = spawn_decoder(&self.path, self.deep, Some(&filter), keyframes_only)?;
            let mut out = Vec::with_capacity(count);
            drain_decoder(
                &self.path,
                child,
                self.width,
                self.height,
                self.deep,
                |_, frame| {
                    if out.len() < count {
                        out.push(frame);
                    }
                    Ok(())
                },
            )?;
            if out.is_empty() {
                return Err(video_err(
                    &self.path,
                    None,
                    "the video has no decodable frame",
                ));
            }
            Ok(out)
        } else {
            (0..count)
                .map(|k| k * step)
                .filter(|&i| i < self.n_frames)
                .map(|i| self.image_frame(i))
                .collect()
        }
    }

    /// Frame `index` of a frames folder, checked against the first frame's size.
    pub fn image_frame(&self, index: usize) -> Result<GreyFrame, IngestError> {
        let file = self.files.get(index).ok_or_else(|| {
            video_err(&self.path, Some(format!("frame {index}")), "no such frame")
        })?;
        let (frame, _) = read_image(&self.path, file)?;
        if (frame.width, frame.height) != (self.width, self.height) {
            return Err(video_err(
                &self.path,
                file.file_name().map(|n| n.to_string_lossy().into_owned()),
                format!(
                    "{} x {} pixels; expected {} x {} like the first frame",
                    frame.width, frame.height, self.width, self.height
                ),
            ));
        }
        Ok(frame)
    }

    /// Whether frames are decoded by ffmpeg (else read as images, any order).
    pub fn is_video_file(&self) -> bool {
        self.files.is_empty()
    }

    /// Decodes every frame of a video file in order, calling `f(index, frame)`; returns the
    /// number of frames. (Frames folders are read with [`FrameSource::image_frame`].)
    pub fn for_each_frame(
        &self,
        f: impl FnMut(usize, GreyFrame) -> Result<(), IngestError>,
    ) -> Result<usize, IngestError> {
        let child = spawn_decoder(&self.path, self.deep, None, false)?;
        drain_decoder(&self.path, child, self.width, self.height, self.deep, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Guards the frame order of folders: the last number of the stem, whatever comes before.
    #[test]
    fn frame_numbers_from_names() {
        assert_eq!(frame_number("frame_0012"), Some(12));
        assert_eq!(frame_number("run3_000045"), Some(45));
        assert_eq!(frame_number("7"), Some(7));
        assert_eq!(frame_number("img12b"), Some(12));
        assert_eq!(frame_number("frame"), None);
        assert_eq!(frame_number(""), None);
        assert_eq!(frame_number("99999999999999999999999"), None);
    }

    // Guards the rate text ffprobe writes.
    #[test]
    fn rates() {
        assert_eq!(parse_rate("100/1"), Some(100.0));
        assert_eq!(
            parse_rate("30000/1001").map(|r| (r * 1000.0).round()),
            Some(29970.0)
        );
        assert_eq!(parse_rate("0/0"), None);
        assert_eq!(parse_rate("x"), None);
    }
}
