//! Reader throughput on a large synthetic export. Ignored by default; run in release:
//! `cargo test -p peristalsis-ingest --release --test it -- --ignored --nocapture throughput`.

#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::time::Instant;

use peristalsis_ingest::{
    PointTrack, Separator, TimeColumn, TimeUnit, Unit, WinAnalyzeExport, WriteOptions,
    read_winanalyze, write_winanalyze,
};

use crate::common::blank_dialect;

fn big_export(rows: usize, points: usize) -> WinAnalyzeExport {
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        // Three decimals, like a typical mm export.
        ((seed % 2_000_000) as f64) / 1000.0 - 1000.0
    };
    WinAnalyzeExport {
        dialect: blank_dialect(Default::default()),
        time: Some(TimeColumn {
            unit: TimeUnit::S,
            values: (0..rows).map(|i| i as f64 / 100.0).collect(),
        }),
        frame: Some((0..rows as u32).collect()),
        points: (0..points)
            .map(|p| PointTrack {
                name: format!("P{p}"),
                unit: Some(Unit::Mm),
                x: (0..rows).map(|_| Some(next())).collect(),
                y: (0..rows).map(|_| Some(next())).collect(),
                confidence: None,
                individual: None,
                camera: None,
            })
            .collect(),
        extras: Vec::new(),
        row_lines: Vec::new(),
        warnings: Vec::new(),
    }
}

#[test]
#[ignore = "benchmark; run in release"]
fn throughput() {
    let export = big_export(200_000, 12);
    for (sep, comma) in [
        (Separator::Semicolon, false),
        (Separator::Semicolon, true),
        (Separator::Comma, false),
    ] {
        let bytes = write_winanalyze(
            &export,
            &WriteOptions {
                separator: sep,
                decimal_comma: comma,
                ..WriteOptions::default()
            },
        );
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let start = Instant::now();
            let read = read_winanalyze(&bytes, Path::new("big.csv")).unwrap();
            best = best.min(start.elapsed().as_secs_f64());
            assert_eq!(read.n_rows(), 200_000);
        }
        let mb = bytes.len() as f64 / 1e6;
        println!(
            "{sep} decimal_comma={comma}: {mb:.1} MB in {best:.3} s = {:.0} MB/s",
            mb / best
        );
    }
}
