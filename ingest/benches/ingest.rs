//! Reader throughput on one core (issue 3 targets: MCAP >= 300 MB/s, CSV >= 150 MB/s).
//!
//! A synthetic export of 12 markers with mm coordinates at four decimals (like a
//! digitiser's output, 100 fps) is written once as a WINanalyze CSV and as MCAP files
//! (unchunked, uncompressed chunks, zstd, lz4). Each is then read from memory to canonical
//! tracks (parse + calibration) repeatedly; the median time gives MB/s of file bytes, and for
//! MCAP also of decoded message bytes (the JSON the reader parses). The same motion is also
//! written in each tracker's text layout (DeepLabCut, SLEAP, OSP Tracker, Kinovea, DLTdv8),
//! and the HDF5 fixtures of `fixtures/trackers/` are read 100 times per run.
//!
//! Run: `cargo bench --workspace --profile dev --bench ingest`
//! (`BENCH_ROWS` sets the frame count, default 100000; `BENCH_RUNS` the repetitions, 7;
//! `BENCH_ONLY=<text>` runs only the cases whose name contains the text).

use std::io::Cursor;
use std::path::Path;
use std::time::{Duration, Instant};

use peristalsis_ingest::mcap_io::{McapReadOptions, read_mcap, write_mcap};
use peristalsis_ingest::winanalyze::{
    Dialect, Metadata, PointTrack, Separator, TextFormat, TimeColumn, TimeUnit, Unit,
    WinAnalyzeExport, WriteOptions, read_winanalyze, write_winanalyze,
};
use peristalsis_ingest::{McapCompression, McapWriteOptions, TrialMeta, trial_from_export};

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn export(rows: usize) -> WinAnalyzeExport {
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut noise = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed % 10_000) as f64 / 10_000.0
    };
    let quantise = |v: f64| (v * 1e4).round() / 1e4;
    let points = (0..12)
        .map(|k| {
            PointTrack::new(
                format!("P{}", k + 1),
                Some(Unit::Mm),
                (0..rows)
                    .map(|i| {
                        let t = i as f64 / 100.0;
                        let phase = 2.0 * std::f64::consts::PI * (0.9 * t - k as f64 / 6.0);
                        Some(quantise(
                            1000.0 - 27.5 * k as f64 + 70.0 * t + 4.0 * phase.sin() + noise(),
                        ))
                    })
                    .collect(),
                (0..rows)
                    .map(|i| Some(quantise(10.0 + 3.0 * (i as f64 * 0.05).cos() + noise())))
                    .collect(),
            )
        })
        .collect();
    WinAnalyzeExport::in_memory(
        Dialect::in_memory(
            TextFormat::default(),
            Separator::Semicolon,
            Some(Unit::Mm),
            Metadata::default(),
        ),
        Some(TimeColumn {
            unit: TimeUnit::S,
            values: (0..rows).map(|i| i as f64 / 100.0).collect(),
        }),
        Some((0..rows as u32).collect()),
        points,
    )
}

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn time<F: FnMut() -> usize>(runs: usize, mut f: F) -> (Duration, usize) {
    let mut times = Vec::with_capacity(runs);
    let mut frames = 0;
    for _ in 0..runs {
        let start = Instant::now();
        frames = std::hint::black_box(f());
        times.push(start.elapsed());
    }
    (median(times), frames)
}

/// Whether case `name` runs: `BENCH_ONLY=<text>` keeps the cases whose name contains it
/// (for a profiler run of one reader).
fn selected(name: &str) -> bool {
    std::env::var("BENCH_ONLY").map_or(true, |only| name.contains(&only))
}

fn mb_per_s(bytes: usize, d: Duration) -> f64 {
    bytes as f64 / 1e6 / d.as_secs_f64()
}

/// `table` as DeepLabCut writes pose estimates: `scorer` / `bodyparts` / `coords` rows,
/// a 0-based frame index, pixel coordinates (1 px = 0.5 mm) and a likelihood per point.
fn deeplabcut_csv(table: &WinAnalyzeExport) -> Vec<u8> {
    use std::fmt::Write as _;
    let mut out = String::from("scorer");
    for _ in &table.points {
        out.push_str(",DLC_resnet50_benchJan1shuffle1_100000".repeat(3).as_str());
    }
    out.push_str("\nbodyparts");
    for p in &table.points {
        for _ in 0..3 {
            let _ = write!(out, ",{}", p.name);
        }
    }
    out.push_str("\ncoords");
    for _ in &table.points {
        out.push_str(",x,y,likelihood");
    }
    out.push('\n');
    let rows = table.points.first().map_or(0, |p| p.x.len());
    for r in 0..rows {
        let _ = write!(out, "{r}");
        for (k, p) in table.points.iter().enumerate() {
            let px = |v: Option<f64>| v.map_or(String::new(), |v| format!("{:.3}", v * 2.0));
            let likelihood = 0.9 + 0.1 * (((r * 31 + k * 17) % 997) as f64 / 997.0);
            let _ = write!(out, ",{},{},{likelihood:.17}", px(p.x[r]), px(p.y[r]));
        }
        out.push('\n');
    }
    out.into_bytes()
}

/// Times a text export read from memory to calibrated tracks and prints its throughput.
fn text_to_tracks(name: &str, file: &[u8], meta: &TrialMeta, runs: usize, rows: usize) {
    if !selected(name) {
        return;
    }
    let path = Path::new("bench");
    let (d, n) = time(runs, || {
        let raw = read_winanalyze(file, path).expect("read");
        let trial = trial_from_export(&raw, path, meta.clone(), None).expect("tracks");
        trial.tracks.n_frames()
    });
    assert_eq!(n, rows);
    println!(
        "{name:<22} {:>7.1} MB file   {:>8.1} ms   {:>6.0} MB/s (target >= 150)",
        file.len() as f64 / 1e6,
        d.as_secs_f64() * 1e3,
        mb_per_s(file.len(), d)
    );
}

/// `table` as SLEAP's analysis CSV: one row per frame of one track, `<node>.x`, `.y`,
/// `.score` per node.
fn sleap_csv(table: &WinAnalyzeExport) -> Vec<u8> {
    use std::fmt::Write as _;
    let mut out = String::from("track,frame_idx,instance.score");
    for p in &table.points {
        let _ = write!(out, ",{0}.x,{0}.y,{0}.score", p.name);
    }
    out.push('\n');
    let rows = table.points.first().map_or(0, |p| p.x.len());
    for r in 0..rows {
        let _ = write!(out, "track_0,{r},13.98608106374740");
        for (k, p) in table.points.iter().enumerate() {
            let px = |v: Option<f64>| v.map_or(String::new(), |v| format!("{:.3}", v * 2.0));
            let score = 0.9 + 0.1 * (((r * 31 + k * 17) % 997) as f64 / 997.0);
            let _ = write!(out, ",{},{},{score:.16}", px(p.x[r]), px(p.y[r]));
        }
        out.push('\n');
    }
    out.into_bytes()
}

/// `table` as an Open Source Physics Tracker data export: `#multi:`, the track-name row,
/// `t` and `x`, `y` per track (metres, Tracker's 4 significant figures), tab-separated.
fn tracker_txt(table: &WinAnalyzeExport) -> Vec<u8> {
    use std::fmt::Write as _;
    let mut out = String::from("#multi:\n");
    for p in &table.points {
        let _ = write!(out, "\t{}\t", p.name);
    }
    out.push_str("\t\nt");
    for _ in &table.points {
        out.push_str("\tx\ty");
    }
    out.push_str("\t\n");
    let rows = table.points.first().map_or(0, |p| p.x.len());
    for r in 0..rows {
        let _ = write!(out, "{:.3}", r as f64 / 100.0);
        for p in &table.points {
            let m = |v: Option<f64>| v.map_or(String::new(), |v| format!("{:.4}", v / 1000.0));
            let _ = write!(out, "\t{}\t{}", m(p.x[r]), m(p.y[r]));
        }
        out.push('\n');
    }
    out.into_bytes()
}

/// `table` as a Kinovea trajectory CSV: every cell quoted, `Time` in seconds, one
/// `<object>/0/X`, `/Y` pair per marker in pixels.
fn kinovea_csv(table: &WinAnalyzeExport) -> Vec<u8> {
    use std::fmt::Write as _;
    let mut out = String::from("\"Time\"");
    for p in &table.points {
        let _ = write!(out, ",\"{0}/0/X\",\"{0}/0/Y\"", p.name);
    }
    out.push_str("\r\n");
    let rows = table.points.first().map_or(0, |p| p.x.len());
    for r in 0..rows {
        let _ = write!(out, "\"{}\"", r as f64 / 100.0);
        for p in &table.points {
            let px = |v: Option<f64>| v.map_or(String::new(), |v| format!("\"{:.3}\"", v * 2.0));
            let _ = write!(out, ",{},{}", px(p.x[r]), px(p.y[r]));
        }
        out.push_str("\r\n");
    }
    out.into_bytes()
}

/// `table` as a DLTdv8 xypts file: `<point>_cam1_X`, `_Y` per marker, `%.6f` pixels, `NaN`
/// gaps, no frame column.
fn dltdv_csv(table: &WinAnalyzeExport) -> Vec<u8> {
    use std::fmt::Write as _;
    let header: Vec<String> = table
        .points
        .iter()
        .map(|p| format!("{0}_cam1_X,{0}_cam1_Y", p.name))
        .collect();
    let mut out = header.join(",");
    out.push('\n');
    let rows = table.points.first().map_or(0, |p| p.x.len());
    for r in 0..rows {
        for (k, p) in table.points.iter().enumerate() {
            let px =
                |v: Option<f64>| v.map_or("NaN".to_owned(), |v| format!("{:.6}", v * 2.0 + 1.0));
            let _ = write!(
                out,
                "{}{},{}",
                if k == 0 { "" } else { "," },
                px(p.x[r]),
                px(p.y[r])
            );
        }
        out.push('\n');
    }
    out.into_bytes()
}

/// Times the HDF5 fixtures (`fixtures/trackers/*.h5`, written by PyTables and h5py) read
/// from memory to calibrated tracks; each is small, so one run reads it 100 times.
fn hdf5_fixtures(runs: usize) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/trackers");
    for (name, rate) in [
        ("deeplabcut_single.h5", 60.0),
        ("sleap.analysis.h5", 60.0),
        ("sleap_newer.analysis.h5", 60.0),
    ] {
        if !selected(name) {
            continue;
        }
        let file = std::fs::read(dir.join(name)).expect("fixture");
        let mut meta = TrialMeta {
            frame_rate_hz: Some(rate),
            ..TrialMeta::default()
        };
        meta.calibration.metres_per_unit = Some(0.0005);
        let path = Path::new(name);
        let (d, _) = time(runs, || {
            (0..100)
                .map(|_| {
                    let raw = read_winanalyze(&file, path).expect("read");
                    trial_from_export(&raw, path, meta.clone(), None)
                        .expect("tracks")
                        .tracks
                        .n_frames()
                })
                .sum()
        });
        let per_read = d / 100;
        println!(
            "{name:<24} {:>5.0} kB file   {:>8.3} ms   {:>6.0} MB/s (target >= 150)",
            file.len() as f64 / 1e3,
            per_read.as_secs_f64() * 1e3,
            mb_per_s(file.len(), per_read)
        );
    }
}

/// Times marker detection and linking on rendered 960 x 360 frames (issue 16's speed
/// frame; 12 markers moving along the body), one core, no decoding: frames per second.
fn video_tracking(runs: usize) {
    use peristalsis_ingest::video::{
        DetectParams, GreyFrame, LinkParams, RenderParams, background, detect, link, render_frame,
    };
    if !selected("video") {
        return;
    }
    let params = RenderParams::default();
    let frames: Vec<GreyFrame> = (0..40)
        .map(|f| {
            let centres: Vec<(f64, f64)> = (0..12)
                .map(|k| (120.0 + 60.0 * k as f64 + 1.5 * f as f64, 180.0))
                .collect();
            render_frame(&params, &centres, f)
        })
        .collect();
    let refs: Vec<&GreyFrame> = frames.iter().collect();
    let bg = background(&refs).expect("background");
    let detect_params = DetectParams::new(params.marker_diameter_px);
    let (d, n) = time(runs, || {
        let detections: Vec<_> = frames
            .iter()
            .map(|f| detect(f, Some(&bg), &detect_params))
            .collect();
        link(&detections, &LinkParams::new(12, params.marker_diameter_px))
            .expect("link")
            .len()
    });
    assert_eq!(n, 12);
    let per_frame = d / frames.len() as u32;
    println!(
        "{:<22} {:>7} frames     {:>8.2} ms/frame {:>6.0} frames/s (target >= 200 on 2 cores, decoding included)",
        "video detect + link",
        frames.len(),
        per_frame.as_secs_f64() * 1e3,
        1.0 / per_frame.as_secs_f64()
    );
}

fn main() {
    let rows = env_usize("BENCH_ROWS", 100_000);
    let runs = env_usize("BENCH_RUNS", 7);
    let table = export(rows);
    println!("ingest throughput, {rows} frames x 12 markers, median of {runs} runs, one core");
    text_readers(&table, runs, rows);
    hdf5_fixtures(runs);
    video_tracking(runs);
    mcap_readers(&table, runs, rows);
}

/// The same motion in every text layout (WINanalyze, DeepLabCut, SLEAP, Tracker, Kinovea,
/// DLTdv8), each read to calibrated tracks.
fn text_readers(table: &WinAnalyzeExport, runs: usize, rows: usize) {
    let csv = write_winanalyze(table, &WriteOptions::default());
    text_to_tracks("WINanalyze CSV", &csv, &TrialMeta::default(), runs, rows);
    // The same motion as a DeepLabCut CSV (coords x, y, likelihood; pixels at 3 decimals,
    // likelihoods at pandas' 17 digits), read to calibrated tracks.
    let mut dlc_meta = TrialMeta {
        frame_rate_hz: Some(100.0),
        ..TrialMeta::default()
    };
    dlc_meta.calibration.metres_per_unit = Some(0.0005);
    text_to_tracks(
        "DeepLabCut CSV",
        &deeplabcut_csv(table),
        &dlc_meta,
        runs,
        rows,
    );
    text_to_tracks(
        "SLEAP analysis CSV",
        &sleap_csv(table),
        &dlc_meta,
        runs,
        rows,
    );
    text_to_tracks(
        "OSP Tracker data",
        &tracker_txt(table),
        &TrialMeta::default(),
        runs,
        rows,
    );
    text_to_tracks("Kinovea CSV", &kinovea_csv(table), &dlc_meta, runs, rows);
    text_to_tracks("DLTdv8 xypts CSV", &dltdv_csv(table), &dlc_meta, runs, rows);
}

/// The same motion as MCAP files (unchunked, chunked without compression, zstd, lz4), each
/// read to calibrated tracks; throughput of the file and of its JSON messages.
fn mcap_readers(table: &WinAnalyzeExport, runs: usize, rows: usize) {
    let path = Path::new("bench");
    let message_bytes = {
        // The JSON payload, as the reader sees it: the unchunked file minus framing.
        let unchunked = write_mcap(
            Cursor::new(Vec::new()),
            path,
            table,
            None,
            None,
            &McapWriteOptions {
                chunked: false,
                ..McapWriteOptions::default()
            },
        )
        .expect("mcap")
        .into_inner();
        unchunked.len()
    };
    for (name, options) in [
        (
            "MCAP unchunked",
            McapWriteOptions {
                chunked: false,
                ..McapWriteOptions::default()
            },
        ),
        (
            "MCAP chunks, none",
            McapWriteOptions {
                compression: McapCompression::None,
                ..McapWriteOptions::default()
            },
        ),
        ("MCAP chunks, zstd", McapWriteOptions::default()),
        (
            "MCAP chunks, lz4",
            McapWriteOptions {
                compression: McapCompression::Lz4,
                ..McapWriteOptions::default()
            },
        ),
    ] {
        if !selected(name) {
            continue;
        }
        let bytes = write_mcap(Cursor::new(Vec::new()), path, table, None, None, &options)
            .expect("mcap")
            .into_inner();
        let (d, n) = time(runs, || {
            let raw = read_mcap(
                bytes.as_slice(),
                bytes.len() as u64,
                path,
                &McapReadOptions::default(),
            )
            .expect("mcap");
            let trial =
                trial_from_export(&raw.table, path, TrialMeta::default(), None).expect("tracks");
            trial.tracks.n_frames()
        });
        assert_eq!(n, rows);
        println!(
            "{name:<22} {:>7.1} MB file   {:>8.1} ms   {:>6.0} MB/s file, {:>6.0} MB/s messages (target >= 300)",
            bytes.len() as f64 / 1e6,
            d.as_secs_f64() * 1e3,
            mb_per_s(bytes.len(), d),
            mb_per_s(message_bytes, d)
        );
    }
}
