//! Guards the MCAP side of issue 3 through the real binary: `synth --format mcap`,
//! `analyze` and `inspect` of MCAP files (ours and Python-written), `convert` between CSV,
//! MCAP and Parquet, damaged files with and without `--salvage`, and a mixed batch.

use std::path::Path;

use peristalsis_tests::{run, run_in, s, stderr, stdout, workspace_root};

fn fit_json(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("fit.json")).expect("fit.json");
    serde_json::from_str(&text).expect("json")
}

// Guards `synth --format mcap` + `analyze`: a synthetic MCAP trial is analyzed like a CSV
// and both_clip recovers the truth.
#[test]
fn synthetic_mcap_trial_recovers_truth() {
    let dir = tempfile::tempdir().expect("tmp");
    let mcap = dir.path().join("t.mcap");
    let o = run(&[
        "synth",
        "--out",
        s(&mcap),
        "--format",
        "mcap",
        "--q-strain",
        "0.5",
        "--q-slip",
        "0.1",
        "--eps-floor",
        "0.3",
        "--dropouts",
        "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        !dir.path().join("t.toml").exists(),
        "MCAP carries its metadata"
    );
    let out = dir.path().join("out");
    let o = run(&[
        "analyze",
        s(&mcap),
        "--out",
        s(&out),
        "--no-rrd",
        "--variant",
        "both_clip",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let json = fit_json(&out.join("t"));
    assert_eq!(json["source_format"], "mcap");
    assert!(json["salvaged"].is_null());
    let v = &json["variants"]["both_clip"];
    let q = |k: &str| v[k]["value"].as_f64().expect(k);
    assert!((q("q_strain") - 0.5).abs() < 0.02, "{v}");
    assert!((q("q_slip") - 0.1).abs() < 0.02, "{v}");
    assert!((q("eps_floor") - 0.3).abs() < 0.03, "{v}");
}

// Guards lossless conversion: CSV -> MCAP -> CSV gives the same data rows and header block,
// and CSV -> Parquet equals CSV -> MCAP -> Parquet byte for byte (same tracks).
#[test]
fn convert_round_trips() {
    let dir = tempfile::tempdir().expect("tmp");
    let csv = workspace_root().join("fixtures/p2-comma-decimal/trial.csv");
    let mcap = dir.path().join("c.mcap");
    let back = dir.path().join("back.csv");
    for args in [
        vec![
            "convert",
            s(&csv),
            "--to",
            "mcap",
            "--out",
            s(&mcap),
            "--mcap-compression",
            "lz4",
        ],
        vec!["convert", s(&mcap), "--to", "csv", "--out", s(&back)],
    ] {
        let o = run(&args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    }
    assert!(
        dir.path().join("back.toml").is_file(),
        "sidecar from the trial record"
    );
    let direct = dir.path().join("direct.parquet");
    let via = dir.path().join("via.parquet");
    let via_csv = dir.path().join("via-csv.parquet");
    for (input, out) in [(&csv, &direct), (&mcap, &via), (&back, &via_csv)] {
        let o = run(&["convert", s(input), "--to", "parquet", "--out", s(out)]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let bytes = |p: &Path| std::fs::read(p).expect("read");
    assert_eq!(bytes(&direct), bytes(&via), "CSV vs CSV->MCAP tracks");
    assert_eq!(
        bytes(&direct),
        bytes(&via_csv),
        "CSV vs CSV->MCAP->CSV tracks"
    );
    // Parquet -> MCAP -> Parquet is the identity too.
    let again = dir.path().join("again.mcap");
    let again_parquet = dir.path().join("again.parquet");
    for args in [
        vec!["convert", s(&direct), "--to", "mcap", "--out", s(&again)],
        vec![
            "convert",
            s(&again),
            "--to",
            "parquet",
            "--out",
            s(&again_parquet),
        ],
    ] {
        let o = run(&args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    }
    assert_eq!(
        bytes(&direct),
        bytes(&again_parquet),
        "Parquet -> MCAP -> Parquet"
    );
    // An existing output is not overwritten without --force.
    let o = run(&["convert", s(&csv), "--to", "mcap", "--out", s(&mcap)]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
}

// Guards `inspect` on a Python-written multi-topic file: the used schema, and the foreign
// channel listed as skipped with the reason.
#[test]
fn inspect_lists_skipped_channels() {
    let o = run(&["inspect", "fixtures/mcap-python/point3_per_marker.mcap"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("foxglove.Point3InFrame"), "{text}");
    let camera = text
        .lines()
        .find(|l| l.contains("/camera/info"))
        .unwrap_or_else(|| panic!("{text}"));
    assert!(camera.contains("skipped"), "{camera}");
    assert!(text.contains("mid"), "{text}");
}

// Guards the error for a file without marker channels: exit 2, supported schemas listed.
#[test]
fn no_marker_channels_is_bad_input() {
    let out = tempfile::tempdir().expect("tmp");
    let o = run(&[
        "analyze",
        "fixtures/mcap-python/no_markers.mcap",
        "--out",
        s(out.path()),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("no_markers.mcap"), "{err}");
    assert!(err.contains("peristalsis.MarkerFrame"), "{err}");
    assert!(err.contains("foxglove.PointsAnnotation"), "{err}");
}

// Guards damage handling end to end: a truncated MCAP fails with the byte offset and no
// output; `--salvage` analyzes what came before and marks the trial.
#[test]
fn truncated_mcap_fails_cleanly_and_salvages() {
    let dir = tempfile::tempdir().expect("tmp");
    let full = dir.path().join("full.mcap");
    let o = run(&["synth", "--out", s(&full), "--duration-s", "30"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(&full).expect("read");
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 4]).expect("write");
    let out = dir.path().join("out");
    let o = run(&["analyze", s(&cut), "--out", s(&out), "--no-rrd"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("cut.mcap") && err.contains("byte offset"),
        "{err}"
    );
    assert!(!out.join("full").exists() && !out.join("cut").exists());
    let o = run(&[
        "analyze",
        s(&cut),
        "--out",
        s(&out),
        "--no-rrd",
        "--salvage",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("salvaged"), "{}", stdout(&o));
    let json = fit_json(&out.join("full"));
    assert!(
        json["salvaged"]
            .as_str()
            .is_some_and(|t| t.contains("byte offset")),
        "{json}"
    );
    let o = run(&["inspect", s(&cut), "--salvage"]);
    assert!(stdout(&o).contains("SALVAGED"), "{}", stdout(&o));
}

// Guards batch discovery of MCAP trials next to CSV ones (and the key clash of `t.csv`
// with `t.mcap`), with the Python PointsAnnotation trial calibrated by its sidecar.
#[test]
fn batch_mixes_csv_and_mcap() {
    let dir = tempfile::tempdir().expect("tmp");
    let archive = dir.path().join("archive");
    std::fs::create_dir_all(archive.join("day1")).expect("mkdir");
    for (name, extra) in [
        ("day1/a.csv", vec![]),
        ("day1/a.mcap", vec![]),
        ("b.mcap", vec!["--q-slip", "0.2"]),
    ] {
        let mut args = vec!["synth", "--out"];
        let path = archive.join(name);
        let path_s = s(&path).to_owned();
        args.push(&path_s);
        args.extend(extra);
        let o = run(&args);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    // Without explicit ids the two `a` trials get keys with their extensions.
    let sidecar = archive.join("day1/a.toml");
    let text = std::fs::read_to_string(&sidecar).expect("sidecar");
    let text: String = text
        .lines()
        .filter(|l| !l.starts_with("trial_id"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&sidecar, text).expect("write");
    let out = dir.path().join("out");
    let o = run_in(
        dir.path(),
        &[
            "batch",
            s(&archive),
            "--out",
            s(&out),
            "--no-rrd",
            "--jobs",
            "2",
        ],
    );
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));
    assert!(
        stdout(&o).contains("3 trials: 3 analyzed"),
        "{}",
        stdout(&o)
    );
    let summary = std::fs::read_to_string(out.join("summary.csv")).expect("summary");
    // The CSV trial has no id, so its key keeps the extension; the MCAP files name
    // themselves in their `peristalsis.trial` record (synth writes `trial_id`).
    let rows: Vec<(&str, &str)> = summary
        .lines()
        .skip(1)
        .filter_map(|l| {
            let mut cells = l.split(',');
            Some((cells.next()?, cells.next()?))
        })
        .collect();
    let mut ids: Vec<&str> = rows.iter().map(|r| r.0).collect();
    ids.sort_unstable();
    assert_eq!(ids, ["a", "b", "day1__a.csv"], "{summary}");
    assert!(
        rows.iter()
            .any(|r| r.0 == "a" && r.1.ends_with("day1/a.mcap")),
        "{summary}"
    );
}
