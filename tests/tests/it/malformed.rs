//! Guards bad-input handling: every export in `tests/corpus/` fails with its own specific
//! error (file, position, expectation), exit code 2, and no output directory left behind.

use peristalsis_tests::{run, stderr, workspace_root};

/// (export, substrings the error must contain). Sidecars `<name>.toml` sit beside them.
const CORPUS: &[(&str, &[&str])] = &[
    ("empty.csv", &["empty.csv", "empty", "expected"]),
    (
        "no_header.csv",
        &["no_header.csv", "no header row", "expected"],
    ),
    (
        "duplicate_column.csv",
        &["duplicate_column.csv:1:", "duplicates", "P1"],
    ),
    (
        "unpaired_column.csv",
        &["unpaired_column.csv:1:", "`P2`", "no Y column"],
    ),
    (
        "non_numeric.csv",
        &["non_numeric.csv:3:19", "P2 Y [mm]", "found `abc`"],
    ),
    (
        "wrong_length.csv",
        &["wrong_length.csv:3", "4 fields", "expected 7"],
    ),
    (
        "time_not_increasing.csv",
        &["time_not_increasing.csv:4", "strictly increasing"],
    ),
    (
        "unknown_unit.csv",
        &["unknown_unit.csv:1:", "inch", "mm, cm, m"],
    ),
    (
        "pixels_without_calibration.csv",
        &["pixels_without_calibration.csv", "metres_per_unit"],
    ),
    ("missing_marker.csv", &["missing_marker.toml", "`P9`", "P1"]),
    (
        "too_few_markers.csv",
        &["too_few_markers.csv", "at least 3"],
    ),
    (
        "unknown_sidecar_key.csv",
        &["unknown_sidecar_key.toml", "motor_rmp"],
    ),
    (
        "bom_not_utf8.csv",
        &["bom_not_utf8.csv:2:12", "invalid UTF-8", "byte-order mark"],
    ),
    (
        "binary.csv",
        &["binary.csv:2:13", "U+0000", "expected a text export"],
    ),
    ("no_data_rows.csv", &["no_data_rows.csv", "no data rows"]),
];

#[test]
fn each_malformed_export_gives_its_error_and_exit_code_2() {
    let corpus = workspace_root().join("tests/corpus");
    let files = std::fs::read_dir(&corpus)
        .expect("corpus")
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "csv"));
    assert_eq!(
        files.count(),
        CORPUS.len(),
        "every corpus file has an expectation"
    );
    for (name, expected) in CORPUS {
        let out = tempfile::tempdir().expect("tmp");
        let out_dir = out.path().join("results");
        let export = corpus.join(name);
        let o = run(&[
            "analyze",
            export.to_str().expect("utf8"),
            "--out",
            out_dir.to_str().expect("utf8"),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        for needle in *expected {
            assert!(err.contains(needle), "{name}: `{needle}` not in: {err}");
        }
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert!(!out_dir.exists(), "{name}: output directory left behind");
    }
}

#[test]
fn inspect_reports_the_same_errors() {
    let corpus = workspace_root().join("tests/corpus");
    let o = run(&[
        "inspect",
        corpus.join("non_numeric.csv").to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("non_numeric.csv:3:19"));
}
