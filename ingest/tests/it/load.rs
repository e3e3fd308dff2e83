//! `load_trial` and `inspect` on hand-written exports.

#![allow(clippy::unwrap_used)]

use peristalsis_ingest::{FrameRateSource, Unit, inspect, load_trial};

use crate::common::write_file;

/// Robot crawling towards export -x: head has the smallest x.
const BACKWARDS: &str = "Frame rate: 100\n\
    Frame;Tail X [mm];Tail Y [mm];Mid X [mm];Mid Y [mm];Head X [mm];Head Y [mm]\n\
    3;300;5;200;5;100;5\n\
    4;299;-;199;5;99;5\n\
    5;;;198;5;98;5\n\
    6;;;197;5;97;5\n\
    7;297;5;196;5;96;5\n";

#[test]
fn auto_flip_orders_head_first_and_uses_file_rate() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write_file(dir.path(), "back.csv", BACKWARDS);
    let t = load_trial(&csv, None).unwrap();
    assert!(
        t.warnings.iter().any(|w| w.contains("x axis flipped")),
        "{:?}",
        t.warnings
    );
    let tr = &t.tracks;
    // After flipping, the head (export x = 100) has the largest x.
    assert_eq!(tr.markers, ["Head", "Mid", "Tail"]);
    assert_eq!(tr.x_m[0][0], Some(-(100.0 * 0.001)));
    assert_eq!(tr.frame, [3, 4, 5, 6, 7]);
    assert_eq!(tr.time_s, [0.0, 0.01, 0.02, 0.03, 0.04]);
    let y = Some(5.0 * 0.001);
    assert_eq!(tr.y_m[2], [y, None, None, None, y]);
    match &t.format {
        peristalsis_ingest::SourceFormat::WinAnalyze(d) => assert_eq!(d.unit, Some(Unit::Mm)),
        other => panic!("not a CSV: {other:?}"),
    }
}

#[test]
fn sidecar_rate_overrides_file_rate() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write_file(dir.path(), "back.csv", BACKWARDS);
    write_file(
        dir.path(),
        "back.toml",
        "frame_rate_hz = 50.0\n[calibration]\nx_sign = \"+1\"\n",
    );
    let t = load_trial(&csv, None).unwrap();
    assert_eq!(t.tracks.time_s, [0.0, 0.02, 0.04, 0.06, 0.08]);
    assert!(
        t.warnings.iter().any(|w| w.contains("overrides")),
        "{:?}",
        t.warnings
    );
    assert!(!t.warnings.iter().any(|w| w.contains("flipped")));
    assert_eq!(t.tracks.markers, ["Tail", "Mid", "Head"]);
}

#[test]
fn time_column_is_relative_to_first_frame() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write_file(
        dir.path(),
        "t.csv",
        "Time [ms];A X [m];A Y [m];B X [m];B Y [m];C X [m];C Y [m]\n\
         1000;3;0;2;0;1;0\n1020;3.1;0;2.1;0;1.1;0\n1040;3.2;0;2.2;0;1.2;0\n",
    );
    let t = load_trial(&csv, None).unwrap();
    let want: Vec<f64> = [1000.0, 1020.0, 1040.0]
        .iter()
        .map(|ms| ms * 1e-3 - 1000.0 * 1e-3)
        .collect();
    assert_eq!(t.tracks.time_s, want);
    assert_eq!(t.tracks.frame, [0, 1, 2]);
    assert_eq!(t.tracks.markers, ["A", "B", "C"]);
}

#[test]
fn inspect_reports_gaps_and_rate() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write_file(dir.path(), "back.csv", BACKWARDS);
    let report = inspect(&csv, None).unwrap();
    assert_eq!(report.n_frames, 5);
    assert_eq!(report.frame_range, (3, 7));
    assert_eq!(report.frame_rate_hz, Some(100.0));
    assert_eq!(report.frame_rate_source, Some(FrameRateSource::Export));
    let tail = report.markers.iter().find(|m| m.name == "Tail").unwrap();
    assert_eq!(
        (tail.gap_frames, tail.longest_gap_frames, tail.valid_frames),
        (3, 3, 2)
    );
    let text = report.to_string();
    for part in [
        "back.csv",
        "separator `;`",
        "decimal point",
        "Head",
        "Tail",
        "rate:       100 Hz",
        "warning:    x axis flipped",
        "longest gap",
    ] {
        assert!(text.contains(part), "{part:?} missing in\n{text}");
    }
}

#[test]
fn inspect_estimates_rate_from_time_column() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write_file(
        dir.path(),
        "t.csv",
        "Time [s],A X [mm],A Y [mm],B X [mm],B Y [mm],C X [mm],C Y [mm],A vX [m/s]\n\
         0,3,0,2,0,1,0,0.1\n0.25,3,0,2,0,1,0,0.1\n0.5,3,0,2,0,1,0,0.1\n",
    );
    let report = inspect(&csv, None).unwrap();
    assert_eq!(report.frame_rate_hz, Some(4.0));
    assert_eq!(report.frame_rate_source, Some(FrameRateSource::TimeColumn));
    assert_eq!(report.extras, ["A vX"]);
}

#[test]
fn time_column_checked_against_frame_rate() {
    let dir = tempfile::tempdir().unwrap();
    let header =
        "Frame rate: 100\nFrame;Time [s];A X [m];A Y [m];B X [m];B Y [m];C X [m];C Y [m]\n";
    // Every second frame at 100 Hz: consistent.
    let ok = write_file(
        dir.path(),
        "ok.csv",
        format!("{header}0;0;3;0;2;0;1;0\n2;0.02;3;0;2;0;1;0\n4;0.04;3;0;2;0;1;0\n"),
    );
    let t = load_trial(&ok, None).unwrap();
    assert!(
        !t.warnings.iter().any(|w| w.contains("does not match")),
        "{:?}",
        t.warnings
    );
    // Consecutive frames 20 ms apart at 100 Hz: inconsistent, the time column wins.
    let bad = write_file(
        dir.path(),
        "bad.csv",
        format!("{header}0;0;3;0;2;0;1;0\n1;0.02;3;0;2;0;1;0\n2;0.04;3;0;2;0;1;0\n"),
    );
    let t = load_trial(&bad, None).unwrap();
    assert!(
        t.warnings.iter().any(|w| w.contains("does not match")),
        "{:?}",
        t.warnings
    );
    assert_eq!(t.tracks.time_s, [0.0, 0.02, 0.04]);
}
