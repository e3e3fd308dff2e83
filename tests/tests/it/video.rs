//! Guards trial videos end to end through the binary (issue 16): `synth` renders a trial
//! with known marker centres as MP4, AVI, PNG and 16-bit TIFF frames; `analyze` tracks it
//! and recovers the model's truth; `track` writes the tracks, the QA report and a recording
//! with the video in it; damaged or missing input is exit 2 with the file named.

use std::path::Path;
use std::process::Command;

use peristalsis_tests::{binary, run, s, stderr};

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("json")
}

/// Renders a synthetic trial of `seconds` as `format` to `out` (seed 5, the default truth
/// Q_strain 0.54, Q_slip 0.30).
fn synth(out: &Path, format: &str, seconds: f64) {
    let o = run(&[
        "synth",
        "--out",
        s(out),
        "--format",
        format,
        "--duration-s",
        &seconds.to_string(),
        "--seed",
        "5",
    ]);
    assert!(o.status.success(), "synth {format}: {}", stderr(&o));
}

/// The true centres `<stem>.centres.tsv`: `(frame, marker) -> (x_px, y_px)`.
fn centres(path: &Path) -> std::collections::HashMap<(u32, String), (f64, f64)> {
    let text = std::fs::read_to_string(path).expect("centres.tsv");
    text.lines()
        .skip(1)
        .map(|line| {
            let f: Vec<&str> = line.split('\t').collect();
            (
                (f[0].parse().expect("frame"), f[1].to_string()),
                (f[2].parse().expect("x"), f[3].parse().expect("y")),
            )
        })
        .collect()
}

/// Centre RMS error (px) of the tracked pixels against the truth, and the samples whose
/// nearest true marker is another marker (identity swaps).
fn centre_errors(tracks: &peristalsis_ingest::Tracks, truth_csv: &Path) -> (f64, usize, usize) {
    let truth = centres(truth_csv);
    let pixels = tracks
        .pixels
        .as_ref()
        .expect("tracks.parquet has x_px, y_px");
    let (mut sq, mut n, mut swaps) = (0.0, 0usize, 0usize);
    for (m, name) in tracks.markers.iter().enumerate() {
        for (f, &frame) in tracks.frame.iter().enumerate() {
            let (Some(x), Some(y)) = (pixels.x_px[m][f], pixels.y_px[m][f]) else {
                continue;
            };
            let nearest = truth
                .iter()
                .filter(|((tf, _), _)| *tf == frame)
                .min_by(|a, b| {
                    let d = |(tx, ty): (f64, f64)| (tx - x).powi(2) + (ty - y).powi(2);
                    d(*a.1).total_cmp(&d(*b.1))
                })
                .map(|((_, tm), _)| tm.clone());
            if nearest.as_deref() != Some(name.as_str()) {
                swaps += 1;
                continue;
            }
            let (tx, ty) = truth[&(frame, name.clone())];
            sq += (tx - x).powi(2) + (ty - y).powi(2);
            n += 1;
        }
    }
    ((sq / n.max(1) as f64).sqrt(), n, swaps)
}

// Guards issue 16's accuracy on every input kind: MP4 (H.264), AVI (MJPEG), 8-bit PNG and
// 16-bit TIFF folders go through `analyze` to a fit within 0.03 of the truth, with centres
// within 0.3 px RMS, no identity swap and almost no gaps.
#[test]
fn videos_of_every_kind_analyze_to_the_truth() {
    let tmp = tempfile::tempdir().expect("tmp");
    for (format, name, seconds) in [
        ("mp4", "trial_mp4.mp4", 5.0),
        ("avi", "trial_avi.avi", 5.0),
        ("png", "trial_png", 5.0),
        ("tiff", "trial_tiff", 4.0),
    ] {
        let input = tmp.path().join(name);
        synth(&input, format, seconds);
        let stem = name.split('.').next().unwrap_or(name);
        let out = tmp.path().join(format!("out_{format}"));
        let o = run(&[
            "analyze",
            s(&input),
            "--out",
            s(&out),
            "--no-rrd",
            "--no-report",
        ]);
        assert!(o.status.success(), "{format}: {}", stderr(&o));
        let dir = out.join(stem);
        let fit = json(&dir.join("fit.json"));
        assert_eq!(fit["source_format"], "video", "{format}");
        let both = &fit["variants"]["both"];
        assert_eq!(both["status"], "converged", "{format}: {both}");
        let truth = json(&tmp.path().join(format!("{stem}.truth.json")));
        for (key, truth_key) in [("q_strain", "q_strain"), ("q_slip", "q_slip")] {
            let got = both[key]["value"].as_f64().expect("value");
            let want = truth["truth"][truth_key].as_f64().expect("truth");
            assert!(
                (got - want).abs() <= 0.03,
                "{format} {key}: {got} vs truth {want}"
            );
        }
        let tracks =
            peristalsis_ingest::read_tracks_parquet(&dir.join("tracks.parquet")).expect("tracks");
        assert_eq!(tracks.n_markers(), 12, "{format}");
        let (rms, n, swaps) =
            centre_errors(&tracks, &tmp.path().join(format!("{stem}.centres.tsv")));
        assert_eq!(swaps, 0, "{format}: identity swaps");
        assert!(rms <= 0.3, "{format}: centre RMS {rms} px");
        let expected = tracks.n_frames() * 12;
        assert!(
            n * 100 >= expected * 99,
            "{format}: {n} of {expected} samples tracked"
        );
        eprintln!("{format}: centre RMS {rms:.3} px over {n} samples");
    }
}

// Guards `track`: the tracks in metres and pixels, summary.md and report.html with the
// tracking QA (the still as an embedded PNG), and a recording with the video: the MP4 as
// a video asset with a frame reference per frame, a frames folder as images, the tracked
// markers as points on the same timelines.
#[test]
fn track_writes_tracks_report_and_a_recording_with_the_video() {
    let tmp = tempfile::tempdir().expect("tmp");
    for (format, name, frame_component) in [
        ("mp4", "clip.mp4", "AssetVideo:blob"),
        ("png", "frames", "Image:buffer"),
    ] {
        let input = tmp.path().join(name);
        synth(&input, format, 2.0);
        let out = tmp.path().join(format!("tracked_{format}"));
        let o = run(&["track", s(&input), "--out", s(&out)]);
        assert!(o.status.success(), "{format}: {}", stderr(&o));
        let stem = name.split('.').next().unwrap_or(name);
        let dir = out.join(stem);
        let tracks =
            peristalsis_ingest::read_tracks_parquet(&dir.join("tracks.parquet")).expect("tracks");
        assert_eq!(tracks.n_frames(), 201);
        assert!(tracks.pixels.is_some() && tracks.confidence.is_some());
        let summary = std::fs::read_to_string(dir.join("summary.md")).expect("summary.md");
        assert!(
            summary.contains("## Tracking") && summary.contains("201 with 12"),
            "{summary}"
        );
        let html = std::fs::read_to_string(dir.join("report.html")).expect("report.html");
        assert!(html.contains("id=\"tracking\"") && html.contains("data:image/png;base64,"));
        let rrd = peristalsis_pipeline::record::read_rrd_summary(&dir.join(format!("{stem}.rrd")))
            .expect("rrd");
        let frames = &rrd.entities["/video/frame"];
        assert!(
            frames.components.contains(frame_component),
            "{format}: {:?}",
            frames.components
        );
        if format == "mp4" {
            assert!(frames.components.contains("VideoFrameReference:timestamp"));
            assert_eq!(frames.rows, 201, "one frame reference per frame");
        }
        let markers = &rrd.entities["/video/markers"];
        assert_eq!(markers.rows, 201);
        assert!(markers.timelines.contains("time") && markers.timelines.contains("frame"));
    }
}

// Guards that `analyze` of a video adds the tracking section to the trial's report and the
// video layer to its recording, beside the fit.
#[test]
fn analyze_of_a_video_reports_and_records_the_tracking() {
    let tmp = tempfile::tempdir().expect("tmp");
    let input = tmp.path().join("run.avi");
    synth(&input, "avi", 3.0);
    let out = tmp.path().join("out");
    let o = run(&["analyze", s(&input), "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(out.join("run/report.html")).expect("report");
    assert!(html.contains("id=\"tracking\"") && html.contains("id=\"fits\""));
    let rrd =
        peristalsis_pipeline::record::read_rrd_summary(&out.join("run/run.rrd")).expect("rrd");
    assert!(rrd.entities.contains_key("/video/frame") && rrd.entities.contains_key("/markers"));
    // A 3 s AVI fits the preview budget: every frame is in the recording.
    assert_eq!(rrd.entities["/video/frame"].rows, 301);
}

/// Runs the binary with `args` and `PATH` set to `path`.
fn run_with_path(args: &[&str], path: &str) -> std::process::Output {
    Command::new(binary())
        .args(args)
        .env("PATH", path)
        .env("NO_COLOR", "1")
        .output()
        .expect("run")
}

// Guards bad video input: every case is exit 2 with a message naming the file (and the
// frame where there is one) and what was expected, never a panic.
#[test]
fn bad_videos_are_exit_2_naming_the_file() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("out");
    let check = |input: &Path, want: &[&str]| {
        let o = run(&["analyze", s(input), "--out", s(&out)]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{}: {err}", input.display());
        for w in want {
            assert!(
                err.contains(w),
                "{}: expected {w:?} in {err}",
                input.display()
            );
        }
    };
    let empty = tmp.path().join("empty.mp4");
    std::fs::write(&empty, b"").expect("write");
    check(&empty, &["empty.mp4", "not a readable video"]);
    let garbage = tmp.path().join("garbage.avi");
    std::fs::write(&garbage, b"RIFF\x10\x00\x00\x00AVI LIST not really a video").expect("write");
    check(&garbage, &["garbage.avi"]);
    let folder = tmp.path().join("no_frames");
    std::fs::create_dir(&folder).expect("mkdir");
    std::fs::write(folder.join("notes.txt"), "not a frame").expect("write");
    check(&folder, &["no_frames", "no frame images"]);

    // A frames folder with a damaged image and one of another size.
    let frames = tmp.path().join("frames");
    synth(&frames, "png", 1.0);
    let damaged = frames.join("frame_000050.png");
    let bytes = std::fs::read(&damaged).expect("read");
    std::fs::write(&damaged, &bytes[..bytes.len() / 3]).expect("truncate");
    check(&frames, &["frames", "frame_000050.png", "PNG or TIFF"]);
    let small = image::GrayImage::new(10, 10);
    small.save(&damaged).expect("save");
    check(
        &frames,
        &["frame_000050.png", "10 x 10 pixels; expected 960 x 360"],
    );

    // A truncated MP4 is read up to the damage or refused; never a crash.
    let clip = tmp.path().join("clip.mp4");
    synth(&clip, "mp4", 2.0);
    let bytes = std::fs::read(&clip).expect("read");
    let cut = tmp.path().join("cut.mp4");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    let o = run(&["analyze", s(&cut), "--out", s(&out)]);
    assert!(matches!(o.status.code(), Some(0..=2)), "{}", stderr(&o));
    if o.status.code() == Some(2) {
        assert!(stderr(&o).contains("cut.mp4"), "{}", stderr(&o));
    }

    // Without ffmpeg on the PATH the message says how to install it.
    let o = run_with_path(&["analyze", s(&clip), "--out", s(&out)], "/nonexistent");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("apt-get install ffmpeg") && stderr(&o).contains("clip.mp4"),
        "{}",
        stderr(&o)
    );
}

// Guards the `[tracking]` sidecar: a wrong marker count is a clear error naming the key,
// and an unknown key is refused.
#[test]
fn tracking_settings_are_checked() {
    let tmp = tempfile::tempdir().expect("tmp");
    let clip = tmp.path().join("clip.mp4");
    synth(&clip, "mp4", 1.0);
    let sidecar = tmp.path().join("clip.toml");
    let text = std::fs::read_to_string(&sidecar).expect("sidecar");
    let out = tmp.path().join("out");
    std::fs::write(
        &sidecar,
        text.replace("[tracking]", "[tracking]\nn_markers = 14"),
    )
    .expect("w");
    let o = run(&["track", s(&clip), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("exactly 14 markers") && stderr(&o).contains("tracking.n_markers"));
    std::fs::write(
        &sidecar,
        text.replace("[tracking]", "[tracking]\nmarker_size = 9"),
    )
    .expect("w");
    let o = run(&["track", s(&clip), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("marker_size"), "{}", stderr(&o));
}

// Guards `batch` over an archive with a video, a frames folder and a broken video: the
// good ones are analyzed, the broken one fails alone.
#[test]
fn batch_takes_videos_and_frames_folders() {
    let tmp = tempfile::tempdir().expect("tmp");
    let archive = tmp.path().join("archive");
    std::fs::create_dir(&archive).expect("mkdir");
    synth(&archive.join("a.mp4"), "mp4", 3.0);
    synth(&archive.join("b"), "png", 3.0);
    std::fs::write(archive.join("c.mp4"), b"not a video").expect("write");
    let out = tmp.path().join("out");
    let o = run(&[
        "batch",
        s(&archive),
        "--out",
        s(&out),
        "--no-rrd",
        "--no-report",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(out.join("a/fit.json").is_file() && out.join("b/fit.json").is_file());
    let summary = std::fs::read_to_string(out.join("summary.csv")).expect("summary");
    assert!(
        summary
            .lines()
            .any(|l| l.starts_with("c,") && l.contains("failed")),
        "{summary}"
    );
}
