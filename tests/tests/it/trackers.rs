//! Guards tracker files end to end through the binary (issue 15): `analyze`, `inspect` and
//! `convert` on the DeepLabCut fixtures written by pandas (`fixtures/trackers/`), which
//! carry the motion of `fixtures/p2-pixels` (truth Q_strain 0.45, Q_slip 0.25).

use std::path::Path;

use peristalsis_tests::{run, s, stderr, stdout};
use polars::prelude::*;

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("json")
}

/// `(Q_strain, Q_slip)` of the `both` fit in a result folder.
fn both_fit(dir: &Path) -> (f64, f64) {
    let fit = json(&dir.join("fit.json"));
    let both = &fit["variants"]["both"];
    assert_eq!(both["status"], "converged", "{both}");
    let get = |k: &str| both[k]["value"].as_f64().unwrap_or(f64::NAN);
    (get("q_strain"), get("q_slip"))
}

// Guards the whole path of a DeepLabCut or SLEAP file, CSV or HDF5: the fit recovers the
// truth of the motion (pixels scaled by the ruler points, y flipped), likelihoods below 0.6
// become counted gaps, the scores reach tracks.parquet, and a multi-animal file analyses
// its robot.
#[test]
fn deeplabcut_files_analyze_to_the_truth() {
    let out = tempfile::tempdir().expect("tmp");
    // fixtures/trackers/README.md: seg04 frames 40..47 and 210..215, seg09 120..129 and
    // 260..264 score below 0.6; SLEAP's point scores are derived from those likelihoods and
    // two of them (seg04 frame 42, seg09 frame 263) come out at 0.6 or more.
    for (file, format, low_counts) in [
        ("deeplabcut_single.csv", "deeplabcut", (14, 15)),
        ("deeplabcut_multi.csv", "deeplabcut", (14, 15)),
        ("sleap.analysis.csv", "sleap", (13, 14)),
        ("deeplabcut_single.h5", "deeplabcut-h5", (14, 15)),
        ("sleap.analysis.h5", "sleap-h5", (13, 14)),
    ] {
        let out = out.path().join(format);
        let name = file.rsplit_once('.').map_or(file, |(stem, _)| stem);
        let input = format!("fixtures/trackers/{file}");
        let o = run(&[
            "analyze",
            &input,
            "--out",
            s(&out),
            "--no-rrd",
            "--no-report",
        ]);
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        let dir = out.join(name);
        let (q_strain, q_slip) = both_fit(&dir);
        assert!(
            (q_strain - 0.45).abs() < 0.03 && (q_slip - 0.25).abs() < 0.03,
            "{name}: {q_strain} {q_slip}"
        );
        let fit = json(&dir.join("fit.json"));
        assert_eq!(fit["source_format"], format);
        let derived = json(&dir.join("derived.json"));
        let low = &derived["low_confidence"]["per_marker"];
        let count = |m: &str| {
            low.as_array()
                .and_then(|a| a.iter().find(|e| e["marker"] == m))
                .and_then(|e| e["samples"].as_u64())
                .unwrap_or(0)
        };
        assert_eq!(
            (count("seg04"), count("seg09")),
            low_counts,
            "{name}: {low}"
        );
        let file = std::fs::File::open(dir.join("tracks.parquet")).expect("tracks");
        let tracks = ParquetReader::new(file).finish().expect("parquet");
        let scores = tracks.column("confidence").expect("confidence");
        assert!(
            scores.null_count() < tracks.height() / 10,
            "likelihoods kept"
        );
    }
}

// Guards the per-marker confidence in what a person reads: the HTML report and summary.md
// of a DeepLabCut trial have a confidence table whose seg04 row counts the 14 samples the
// cut-off removed; a WINanalyze trial (no scores) has none.
#[test]
fn reports_count_low_confidence_per_marker() {
    let out = tempfile::tempdir().expect("tmp");
    let o = run(&[
        "analyze",
        "fixtures/trackers/deeplabcut_single.csv",
        "--out",
        s(out.path()),
        "--no-rrd",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let dir = out.path().join("deeplabcut_single");
    let html = std::fs::read_to_string(dir.join("report.html")).expect("report");
    let table = html
        .split("<table id=\"confidence\">")
        .nth(1)
        .and_then(|t| t.split("</table>").next())
        .unwrap_or_else(|| panic!("no confidence table"));
    assert!(table.contains("below 0.6 (gaps)"), "{table}");
    let seg04 = table
        .split("<tr>")
        .find(|row| row.contains("<td>seg04</td>"))
        .expect("seg04 row");
    assert!(
        seg04.contains(">301<") && seg04.contains(">14 (4.7 %)<"),
        "{seg04}"
    );
    let md = std::fs::read_to_string(dir.join("summary.md")).expect("summary");
    assert!(
        md.contains("## Tracker confidence") && md.contains("| seg04 | 301 |"),
        "{md}"
    );
    let plain = out.path().join("plain");
    let o = run(&[
        "analyze",
        "fixtures/p2-comma-decimal/trial.csv",
        "--out",
        s(&plain),
        "--no-rrd",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(plain.join("trial/report.html")).expect("report");
    assert!(!html.contains("id=\"confidence\""), "no scores, no table");
}

// Guards the manual trackers end to end: an OSP Tracker export (metres, y up, time from `t`),
// a Kinovea trajectory CSV (pixels about the image centre, y up, ruler scale) and a DLTdv8
// xypts file (two cameras, camera 1 chosen, y down) each fit the truth of the motion, and
// their tracks carry no confidence.
#[test]
fn manual_tracker_files_analyze_to_the_truth() {
    let out = tempfile::tempdir().expect("tmp");
    for (file, dir, format) in [
        ("tracker_osp.txt", "tracker_osp", "tracker"),
        ("kinovea.csv", "kinovea", "kinovea"),
        ("dltdv8_xypts.csv", "dltdv8_xypts", "dltdv8"),
    ] {
        let input = format!("fixtures/trackers/{file}");
        let o = run(&[
            "analyze",
            &input,
            "--out",
            s(out.path()),
            "--no-rrd",
            "--no-report",
        ]);
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        let dir = out.path().join(dir);
        let (q_strain, q_slip) = both_fit(&dir);
        assert!(
            (q_strain - 0.45).abs() < 0.03 && (q_slip - 0.25).abs() < 0.03,
            "{file}: {q_strain} {q_slip}"
        );
        assert_eq!(json(&dir.join("fit.json"))["source_format"], format);
        let file_handle = std::fs::File::open(dir.join("tracks.parquet")).expect("tracks");
        let tracks = ParquetReader::new(file_handle).finish().expect("parquet");
        let scores = tracks.column("confidence").expect("confidence");
        assert_eq!(scores.null_count(), tracks.height(), "{file}: no scores");
        let o = run(&["inspect", &input]);
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        assert!(
            stdout(&o).contains(&format!("format:     {format}")),
            "{}",
            stdout(&o)
        );
    }
}

// Guards `inspect` on a tracker file (format, confidence columns) and `convert` to MCAP:
// the converted file is calibrated (metres, y up) and analyses to the same fit.
#[test]
fn deeplabcut_inspect_and_convert() {
    let o = run(&["inspect", "fixtures/trackers/deeplabcut_single.csv"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("format:     deeplabcut"), "{text}");
    assert!(
        text.contains("mean conf") && text.contains("Scorer: DLC_resnet50"),
        "{text}"
    );
    // An HDF5 file: its container instead of a text dialect, SLEAP's metadata.
    let o = run(&["inspect", "fixtures/trackers/sleap_newer.analysis.h5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("format:     sleap-h5") && text.contains("container:  HDF5"),
        "{text}"
    );
    assert!(
        text.contains("mean conf") && text.contains("seg12"),
        "{text}"
    );
    let work = tempfile::tempdir().expect("tmp");
    let mcap = work.path().join("dlc.mcap");
    let o = run(&[
        "convert",
        "fixtures/trackers/deeplabcut_single.csv",
        "--to",
        "mcap",
        "--out",
        s(&mcap),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = work.path().join("out");
    let o = run(&[
        "analyze",
        s(&mcap),
        "--out",
        s(&out),
        "--no-rrd",
        "--no-report",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let direct = work.path().join("direct");
    let o = run(&[
        "analyze",
        "fixtures/trackers/deeplabcut_single.csv",
        "--out",
        s(&direct),
        "--no-rrd",
        "--no-report",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (
        both_fit(&out.join("deeplabcut_single")),
        both_fit(&direct.join("deeplabcut_single")),
    );
    assert!(
        (a.0 - b.0).abs() < 1e-6 && (a.1 - b.1).abs() < 1e-6,
        "{a:?} vs {b:?}"
    );
}

// Guards `convert` on every tracker layout: the MCAP it writes is calibrated (metres, y up,
// the sidecar's markers and camera applied) and analyses to the fit of the file itself; the
// Parquet table holds the 12 markers in metres.
#[test]
fn every_tracker_converts_to_mcap_with_the_same_fit() {
    let work = tempfile::tempdir().expect("tmp");
    for file in [
        "tracker_osp.txt",
        "kinovea.csv",
        "dltdv8_xypts.csv",
        "sleap.analysis.h5",
    ] {
        let input = format!("fixtures/trackers/{file}");
        let stem = file.split('.').next().unwrap_or(file);
        let mcap = work.path().join(format!("{stem}.mcap"));
        let o = run(&["convert", &input, "--to", "mcap", "--out", s(&mcap)]);
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        let parquet = work.path().join(format!("{stem}.parquet"));
        let o = run(&["convert", &input, "--to", "parquet", "--out", s(&parquet)]);
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        let table = ParquetReader::new(std::fs::File::open(&parquet).expect("parquet"))
            .finish()
            .expect("read parquet");
        let markers = table
            .column("marker")
            .expect("marker")
            .as_materialized_series()
            .n_unique()
            .expect("unique");
        assert_eq!(markers, 12, "{file}: the sidecar's markers");
        let x = table
            .column("x_m")
            .expect("x_m")
            .f64()
            .expect("f64")
            .clone();
        let (lo, hi) = (x.min().unwrap_or(f64::NAN), x.max().unwrap_or(f64::NAN));
        assert!(
            lo > -2.0 && hi < 2.0 && hi - lo > 0.3,
            "{file}: metres {lo}..{hi}"
        );
        let via_mcap = work.path().join(format!("{stem}-mcap"));
        let o = run(&[
            "analyze",
            s(&mcap),
            "--out",
            s(&via_mcap),
            "--no-rrd",
            "--no-report",
        ]);
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        let direct = work.path().join(format!("{stem}-direct"));
        let o = run(&[
            "analyze",
            &input,
            "--out",
            s(&direct),
            "--no-rrd",
            "--no-report",
        ]);
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        let trial = file.rsplit_once('.').map_or(file, |(t, _)| t);
        let only = |dir: &Path| -> (f64, f64) {
            let entry = std::fs::read_dir(dir)
                .expect("out")
                .flatten()
                .find(|e| e.path().join("fit.json").is_file())
                .unwrap_or_else(|| panic!("{file}: no result in {}", dir.display()));
            both_fit(&entry.path())
        };
        let (a, b) = (only(&via_mcap), both_fit(&direct.join(trial)));
        assert!(
            (a.0 - b.0).abs() < 1e-6 && (a.1 - b.1).abs() < 1e-6,
            "{file}: {a:?} vs {b:?}"
        );
    }
}

// Guards the pixel-calibration error: a DeepLabCut file without a sidecar is exit 2 with a
// message that shows both ways to give a scale.
#[test]
fn deeplabcut_without_a_scale_is_a_usage_error() {
    let work = tempfile::tempdir().expect("tmp");
    let csv = work.path().join("pose.csv");
    std::fs::copy(
        peristalsis_tests::workspace_root().join("fixtures/trackers/deeplabcut_labeled.csv"),
        &csv,
    )
    .expect("copy");
    let o = run(&["analyze", s(&csv), "--out", s(&work.path().join("o"))]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("scale_points_px") && err.contains("metres_per_unit"),
        "{err}"
    );
    // `inspect` still shows the file (that is how a user finds the body-part names for the
    // sidecar), in pixels, and says what analyze needs.
    let o = run(&["inspect", s(&csv)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("not ready:") && text.contains("scale_points_px"),
        "{text}"
    );
    assert!(
        text.contains("frame_rate_hz") && text.contains("duration unknown"),
        "{text}"
    );
    assert!(
        text.contains("mean x [px]") && text.contains("seg01") && text.contains("ruler_b"),
        "{text}"
    );
}
