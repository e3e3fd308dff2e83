//! Reader throughput on one core (issue 3 targets: MCAP >= 300 MB/s, CSV >= 150 MB/s).
//!
//! A synthetic export of 12 markers with mm coordinates at four decimals (like a
//! digitiser's output, 100 fps) is written once as a WINanalyze CSV and as MCAP files
//! (unchunked, uncompressed chunks, zstd, lz4). Each is then read from memory to canonical
//! tracks (parse + calibration) repeatedly; the median time gives MB/s of file bytes, and for
//! MCAP also of decoded message bytes (the JSON the reader parses).
//!
//! Run: `cargo bench --workspace --profile dev --bench ingest`
//! (`BENCH_ROWS` sets the frame count, default 100000; `BENCH_RUNS` the repetitions, 7).

use std::io::Cursor;
use std::path::Path;
use std::time::{Duration, Instant};

use peristalsis_ingest::mcap_io::{McapReadOptions, read_mcap, write_mcap};
use peristalsis_ingest::winanalyze::{
    Dialect, LineEnding, Metadata, PointTrack, Separator, TimeColumn, TimeUnit, Unit,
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
        .map(|k| PointTrack {
            name: format!("P{}", k + 1),
            unit: Some(Unit::Mm),
            x: (0..rows)
                .map(|i| {
                    let t = i as f64 / 100.0;
                    let phase = 2.0 * std::f64::consts::PI * (0.9 * t - k as f64 / 6.0);
                    Some(quantise(
                        1000.0 - 27.5 * k as f64 + 70.0 * t + 4.0 * phase.sin() + noise(),
                    ))
                })
                .collect(),
            y: (0..rows)
                .map(|i| Some(quantise(10.0 + 3.0 * (i as f64 * 0.05).cos() + noise())))
                .collect(),
        })
        .collect();
    WinAnalyzeExport {
        dialect: Dialect {
            separator: Separator::Semicolon,
            decimal_comma: false,
            encoding: peristalsis_ingest::TextEncoding::Utf8,
            bom: false,
            line_ending: LineEnding::Lf,
            unit: Some(Unit::Mm),
            unit_row: false,
            header_line: 0,
            header: Vec::new(),
            metadata: Metadata::default(),
        },
        time: Some(TimeColumn {
            unit: TimeUnit::S,
            values: (0..rows).map(|i| i as f64 / 100.0).collect(),
        }),
        frame: Some((0..rows as u32).collect()),
        points,
        extras: Vec::new(),
        row_lines: Vec::new(),
        warnings: Vec::new(),
    }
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

fn mb_per_s(bytes: usize, d: Duration) -> f64 {
    bytes as f64 / 1e6 / d.as_secs_f64()
}

fn main() {
    let rows = env_usize("BENCH_ROWS", 100_000);
    let runs = env_usize("BENCH_RUNS", 7);
    let table = export(rows);
    let path = Path::new("bench");
    println!("ingest throughput, {rows} frames x 12 markers, median of {runs} runs, one core");

    let csv = write_winanalyze(&table, &WriteOptions::default());
    let (d, n) = time(runs, || {
        let raw = read_winanalyze(&csv, path).expect("csv");
        let trial = trial_from_export(&raw, path, TrialMeta::default(), None).expect("tracks");
        trial.tracks.n_frames()
    });
    assert_eq!(n, rows);
    println!(
        "CSV                    {:>7.1} MB file   {:>8.1} ms   {:>6.0} MB/s (target >= 150)",
        csv.len() as f64 / 1e6,
        d.as_secs_f64() * 1e3,
        mb_per_s(csv.len(), d)
    );

    let message_bytes = {
        // The JSON payload, as the reader sees it: the unchunked file minus framing.
        let unchunked = write_mcap(
            Cursor::new(Vec::new()),
            path,
            &table,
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
        let bytes = write_mcap(Cursor::new(Vec::new()), path, &table, None, None, &options)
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
