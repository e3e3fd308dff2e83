//! Sidecar discovery and schema.

#![allow(clippy::unwrap_used)]

use std::path::Path;

use peristalsis_ingest::{AxisSign, IngestError, TrialMeta, load_trial};

use crate::common::write_file;

const CSV: &str = "Time [s];A X [mm];A Y [mm];B X [mm];B Y [mm];C X [mm];C Y [mm]\n\
                   0;30;0;20;0;10;0\n0.01;31;0;21;0;11;0\n";

#[test]
fn unknown_key_is_an_error() {
    let e = TrialMeta::from_toml_str("trial_id = \"a\"\nframe_rate = 100\n", Path::new("t.toml"))
        .unwrap_err();
    assert!(matches!(e, IngestError::Sidecar { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(
        msg.contains("t.toml") && msg.contains("frame_rate"),
        "{msg}"
    );
    // Nested tables too.
    let e = TrialMeta::from_toml_str("[calibration]\nmetres_per_pixel = 1\n", Path::new("t.toml"))
        .unwrap_err();
    assert!(e.to_string().contains("metres_per_pixel"), "{e}");
    // And through load_trial.
    let dir = tempfile::tempdir().unwrap();
    let csv = write_file(dir.path(), "run.csv", CSV);
    write_file(dir.path(), "run.toml", "colour = \"red\"\n");
    let e = load_trial(&csv, None).unwrap_err();
    assert!(e.to_string().contains("run.toml"), "{e}");
}

#[test]
fn defaults_without_sidecar() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write_file(dir.path(), "run.csv", CSV);
    let t = load_trial(&csv, None).unwrap();
    assert_eq!(t.meta_source, None);
    assert_eq!(t.meta, TrialMeta::default());
    assert_eq!(t.meta.robot.n_actuators, 12);
    assert_eq!(t.meta.calibration.x_sign, AxisSign::Auto);
    assert_eq!(t.tracks.trial, "run");
    assert_eq!(t.tracks.markers, ["A", "B", "C"]);
    assert_eq!(t.source, csv);
}

#[test]
fn own_sidecar_beats_trial_toml() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write_file(dir.path(), "run.csv", CSV);
    write_file(dir.path(), "trial.toml", "trial_id = \"shared\"\n");
    let t = load_trial(&csv, None).unwrap();
    assert_eq!(
        t.meta_source.as_deref(),
        Some(dir.path().join("trial.toml").as_path())
    );
    assert_eq!(t.tracks.trial, "shared");
    write_file(dir.path(), "run.toml", "trial_id = \"own\"\n");
    let t = load_trial(&csv, None).unwrap();
    assert_eq!(
        t.meta_source.as_deref(),
        Some(dir.path().join("run.toml").as_path())
    );
    assert_eq!(t.tracks.trial, "own");
    // An explicit path wins over both.
    let other = write_file(dir.path(), "other.toml", "trial_id = \"explicit\"\n");
    let t = load_trial(&csv, Some(&other)).unwrap();
    assert_eq!(t.tracks.trial, "explicit");
    assert_eq!(t.meta_source, Some(other));
}

#[test]
fn sidecar_values_apply() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write_file(
        dir.path(),
        "run.csv",
        "Frame;A X [px];A Y [px];B X [px];B Y [px];C X [px];C Y [px];D X [px];D Y [px]\n\
         10;100;50;200;50;300;50;400;50\n12;90;50;190;50;290;50;390;50\n",
    );
    write_file(
        dir.path(),
        "trial.toml",
        "trial_id = \"T1\"\nmarkers = [\"A\", \"B\", \"C\"]\nframe_rate_hz = 50.0\n\
         [calibration]\nmetres_per_unit = 0.001\nx_sign = \"-1\"\ny_sign = -1\norigin_x = 100\norigin_y = 50\n",
    );
    let t = load_trial(&csv, None).unwrap();
    let tr = &t.tracks;
    assert_eq!(tr.trial, "T1");
    assert_eq!(tr.markers, ["A", "B", "C"]);
    assert_eq!(tr.frame, [10, 12]);
    assert_eq!(tr.time_s, [0.0, 2.0 / 50.0]);
    assert_eq!(tr.x_m[0], [Some(-0.0), Some(10.0 * 0.001)]);
    assert_eq!(tr.x_m[1], [Some(-100.0 * 0.001), Some(-90.0 * 0.001)]);
    assert_eq!(tr.y_m[2], [Some(-0.0), Some(-0.0)]);
    assert!(
        t.warnings
            .iter()
            .any(|w| w.contains("dropped") && w.contains("`D`")),
        "{:?}",
        t.warnings
    );
}
