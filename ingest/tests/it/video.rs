//! Guards frame reading (issue 16) against independent implementations: frames written by
//! the `image` crate's PNG and TIFF encoders and by ffmpeg's lossless FFV1 encoder read back
//! exactly, with the container's times; damaged frame folders never panic.

use std::path::Path;
use std::process::Command;

use peristalsis_ingest::video::{GreyFrame, RenderParams, frames, render_frame};

/// `n` rendered 8-bit frames of 64 x 48 pixels (markers moving right).
fn rendered(n: usize) -> Vec<Vec<u8>> {
    let p = RenderParams {
        width: 64,
        height: 48,
        ..RenderParams::default()
    };
    (0..n)
        .map(|k| {
            let f = render_frame(
                &p,
                &[(10.0 + k as f64, 20.0), (40.0, 30.0 - k as f64)],
                k as u64,
            );
            f.pixels
                .iter()
                .map(|v| v.round().clamp(0.0, 255.0) as u8)
                .collect()
        })
        .collect()
}

fn write_pngs(dir: &Path, frames: &[Vec<u8>]) {
    std::fs::create_dir_all(dir).expect("mkdir");
    for (k, f) in frames.iter().enumerate() {
        image::GrayImage::from_raw(64, 48, f.clone())
            .expect("buffer")
            .save(dir.join(format!("img_{k:04}.png")))
            .expect("png");
    }
}

fn as_u8(f: &GreyFrame) -> Vec<u8> {
    f.pixels.iter().map(|&v| v as u8).collect()
}

// Guards the frames-folder reader: PNGs as the image crate wrote them come back value for
// value, in the order of the number in their names (not the listing order: 10 after 9).
#[test]
fn png_folder_reads_every_value_in_frame_order() {
    let tmp = tempfile::tempdir().expect("tmp");
    let want = rendered(12);
    write_pngs(tmp.path(), &want);
    std::fs::write(tmp.path().join("notes.txt"), "ignored").expect("notes");
    let src = frames::open(tmp.path()).expect("open");
    assert_eq!((src.width, src.height, src.n_frames), (64, 48, 12));
    for (k, w) in want.iter().enumerate() {
        assert_eq!(&as_u8(&src.image_frame(k).expect("frame")), w, "frame {k}");
    }
}

// Guards 16-bit frames: a 16-bit TIFF keeps its full range (values above 255 read as they
// were written, not scaled down to 8 bits).
#[test]
fn tiff_16_bit_keeps_its_range() {
    let tmp = tempfile::tempdir().expect("tmp");
    let values: Vec<u16> = (0..64 * 48).map(|i| (i * 21) as u16).collect();
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(64, 48, values.clone())
        .expect("buffer")
        .save(tmp.path().join("f_1.tif"))
        .expect("tiff");
    let src = frames::open(tmp.path()).expect("open");
    let f = src.image_frame(0).expect("frame");
    let back: Vec<u16> = f.pixels.iter().map(|&v| v as u16).collect();
    assert_eq!(back, values);
}

// Guards the ffmpeg path against ffmpeg's own lossless encoder: an FFV1 video of the PNG
// frames decodes to the same values, one frame per frame (none dropped or duplicated), with
// the container's times at 1/25 s.
#[test]
fn ffmpeg_decodes_a_lossless_video_exactly() {
    let tmp = tempfile::tempdir().expect("tmp");
    let want = rendered(20);
    let pngs = tmp.path().join("pngs");
    write_pngs(&pngs, &want);
    let video = tmp.path().join("lossless.mkv");
    let status = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-framerate", "25", "-i"])
        .arg(pngs.join("img_%04d.png"))
        .args(["-c:v", "ffv1", "-pix_fmt", "gray"])
        .arg(&video)
        .status()
        .expect("ffmpeg is needed for this test (apt-get install ffmpeg)");
    assert!(status.success());
    let src = frames::open(&video).expect("open");
    assert_eq!((src.width, src.height, src.n_frames), (64, 48, 20));
    let times = src.container_times_s.clone().expect("timestamps");
    for (k, t) in times.iter().enumerate() {
        assert!((t - k as f64 / 25.0).abs() < 1e-6, "frame {k} at {t} s");
    }
    let mut got = Vec::new();
    let n = src
        .for_each_frame(|k, f| {
            got.push((k, as_u8(&f)));
            Ok(())
        })
        .expect("decode");
    assert_eq!(n, 20);
    for (k, f) in got {
        assert_eq!(f, want[k], "frame {k}");
    }
    // The background sample spreads over the video and has frames of its size.
    let sample = src.sample(5).expect("sample");
    assert_eq!(sample.len(), 5);
    assert!(sample.iter().all(|f| f.pixels.len() == 64 * 48));
}

// Guards damaged frame folders: truncated and byte-flipped PNGs are errors naming the file,
// never a panic or an abort.
#[test]
fn damaged_frames_never_panic() {
    let tmp = tempfile::tempdir().expect("tmp");
    let want = rendered(2);
    write_pngs(tmp.path(), &want);
    let file = tmp.path().join("img_0001.png");
    let good = std::fs::read(&file).expect("read");
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    let mut refused = 0;
    for case in 0..200 {
        let mut bytes = good.clone();
        if case % 2 == 0 {
            bytes.truncate((next() as usize) % good.len());
        } else {
            for _ in 0..4 {
                let i = (next() as usize) % bytes.len();
                bytes[i] = next() as u8;
            }
        }
        std::fs::write(&file, &bytes).expect("write");
        let read = frames::open(tmp.path()).and_then(|src| src.image_frame(1));
        if let Err(e) = read {
            refused += 1;
            let text = e.to_string();
            assert!(text.contains("img_0001.png"), "case {case}: {text}");
        }
    }
    assert!(refused > 100, "{refused} of 200 damaged frames refused");
}
