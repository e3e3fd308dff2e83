//! Guards issue 13 at the binary: messy and hostile exports are read or refused with exit 2
//! and a message naming the file, the place and what was expected; nothing is written
//! outside `--out`; tracker glitches never reach a reported number.

use std::path::{Path, PathBuf};

use peristalsis_ingest::mcap_io::{McapWriteOptions, write_mcap_file};
use peristalsis_ingest::{TextEncoding, read_winanalyze_file};
use peristalsis_tests::{run, s, stderr, stdout, workspace_root};

const FIXTURE: &str = "fixtures/p2-semicolon-mm";

/// The default trial's export and sidecar, copied into `dir` as `<stem>.csv` and
/// `<stem>.toml` after `edit` changed the export's text.
fn fixture_copy(dir: &Path, stem: &str, edit: impl FnOnce(String) -> String) -> PathBuf {
    let root = workspace_root().join(FIXTURE);
    let csv = std::fs::read_to_string(root.join("trial.csv")).expect("fixture");
    let path = dir.join(format!("{stem}.csv"));
    std::fs::write(&path, edit(csv)).expect("write");
    std::fs::copy(root.join("trial.toml"), dir.join(format!("{stem}.toml"))).expect("sidecar");
    path
}

/// Replaces data cell `column` (0-based field) of data row `row` (0-based) with `value`.
fn set_cell(text: &str, row: usize, column: usize, value: &str) -> String {
    let header = text
        .lines()
        .position(|l| l.starts_with("Frame;"))
        .expect("header");
    text.lines()
        .enumerate()
        .map(|(i, line)| {
            if i == header + 1 + row {
                let mut cells: Vec<&str> = line.split(';').collect();
                cells[column] = value;
                cells.join(";")
            } else {
                line.to_owned()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

fn cell(text: &str, row: usize, column: usize) -> f64 {
    let header = text
        .lines()
        .position(|l| l.starts_with("Frame;"))
        .expect("header");
    let line = text.lines().nth(header + 1 + row).expect("row");
    line.split(';')
        .nth(column)
        .expect("cell")
        .parse()
        .expect("number")
}

/// Column of a marker's X in the fixture (`Frame;Time;P1 X;P1 Y;...`).
fn x_column(marker: usize) -> usize {
    2 * marker
}

fn analyze(export: &Path, out: &Path) -> (std::process::Output, serde_json::Value) {
    let o = run(&["analyze", s(export), "--out", s(out), "--no-rrd"]);
    let fit = std::fs::read_to_string(out.join("trial/fit.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(serde_json::Value::Null);
    (o, fit)
}

fn q(fit: &serde_json::Value, variant: &str, name: &str) -> Option<f64> {
    fit["variants"][variant][name]["value"].as_f64()
}

// Guards item 5: realistic glitches (a marker jumping 40 mm for 8 frames, on 4 % of the
// frames of four markers; two markers swapped; one coordinate of 1e308) are turned into
// gaps with a warning, and every fitted Q stays within 0.01 of the clean trial's (the
// fixture tests allow 0.03 against the truth).
#[test]
fn glitches_do_not_move_the_fit() {
    let dir = tempfile::tempdir().expect("tmp");
    let clean = fixture_copy(dir.path(), "clean", |t| t);
    let glitched = fixture_copy(dir.path(), "glitched", |mut t| {
        for marker in [3, 5, 8, 11] {
            for k in 0..10 {
                let start = 37 + marker * 13 + k * 197;
                for row in start..start + 8 {
                    let x = cell(&t, row, x_column(marker)) + 40.0;
                    t = set_cell(&t, row, x_column(marker), &format!("{x:.4}"));
                }
            }
        }
        for row in 1500..1506 {
            let (a, b) = (cell(&t, row, x_column(6)), cell(&t, row, x_column(7)));
            t = set_cell(&t, row, x_column(6), &b.to_string());
            t = set_cell(&t, row, x_column(7), &a.to_string());
        }
        set_cell(&t, 900, x_column(2), "1e308")
    });
    let (o_clean, fit_clean) = analyze(&clean, &dir.path().join("a"));
    assert!(o_clean.status.success(), "{}", stderr(&o_clean));
    let (o, fit) = analyze(&glitched, &dir.path().join("b"));
    assert!(o.status.success(), "{}", stderr(&o));
    // Warnings are printed with the results on standard output.
    let err = stdout(&o);
    assert!(
        err.contains("impossible sample(s) turned into gaps"),
        "{err}"
    );
    assert!(err.contains("worst: `P2` in row 901"), "{err}");
    assert!(err.contains("`P6` and `P7` swapped in 6 frame(s)"), "{err}");
    for variant in ["slip", "strain", "both", "both_clip"] {
        assert_eq!(
            fit["variants"][variant]["status"],
            fit_clean["variants"][variant]["status"]
        );
        for name in ["q_strain", "q_slip"] {
            if let (Some(a), Some(b)) = (q(&fit_clean, variant, name), q(&fit, variant, name)) {
                assert!(
                    (a - b).abs() < 0.01,
                    "{variant} {name}: clean {a}, glitched {b}"
                );
            }
        }
    }
    let (a, b) = (
        q(&fit_clean, "measured_strain", "q_slip").expect("clean"),
        q(&fit, "measured_strain", "q_slip").expect("glitched"),
    );
    assert!(
        (a - b).abs() < 0.01,
        "measured strain: clean {a}, glitched {b}"
    );
    let derived: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("b/trial/derived.json")).expect("derived"),
    )
    .expect("json");
    let glitches = &derived["glitches"];
    assert_eq!(glitches["worst"]["marker"], "P2", "{glitches}");
    assert_eq!(
        glitches["worst"]["jump_m"],
        serde_json::Value::Null,
        "{glitches}"
    );
    assert_eq!(
        glitches["swaps"][0]["markers"],
        serde_json::json!(["P6", "P7"])
    );
    assert!(
        glitches["samples"].as_u64().unwrap_or(0) >= 321,
        "{glitches}"
    );
    // inspect counts the glitches per marker.
    let o = run(&["inspect", s(&glitched)]);
    let text = stdout(&o);
    assert!(text.contains("glitches:   "), "{text}");
    assert!(!text.contains("glitches:   none"), "{text}");
}

// Guards item 6: a marker the tracker never found is dropped with a warning; the others
// keep their actuators (P1 is the head, so P2 stays at actuator 1).
#[test]
fn never_tracked_marker_is_dropped() {
    let dir = tempfile::tempdir().expect("tmp");
    let export = fixture_copy(dir.path(), "trial", |t| {
        let header = t.lines().position(|l| l.starts_with("Frame;")).expect("h");
        t.lines()
            .enumerate()
            .map(|(i, line)| {
                let mut cells: Vec<&str> = line.split(';').collect();
                if i > header {
                    cells[2] = "";
                    cells[3] = "";
                }
                cells.join(";") + "\n"
            })
            .collect()
    });
    let out = dir.path().join("out");
    let (o, fit) = analyze(&export, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("never tracked (no frame with both X and Y) were dropped: `P1`"),
        "{}",
        stdout(&o)
    );
    assert_eq!(fit["variants"]["both_clip"]["status"], "converged", "{fit}");
    let o = run(&["inspect", s(&export)]);
    assert!(stdout(&o).contains("untracked:  P1"), "{}", stdout(&o));
    // Actuator mapping: the fitted cam phase equals the clean trial's, which it would
    // not if P2 had moved to actuator 0.
    let clean_dir = dir.path().join("clean");
    std::fs::create_dir_all(&clean_dir).expect("mkdir");
    let clean = fixture_copy(&clean_dir, "trial", |t| t);
    let (_, fit_clean) = analyze(&clean, &dir.path().join("out-clean"));
    let phase = |f: &serde_json::Value| q(f, "both_clip", "cam_phase_rad").expect("phase");
    assert!(
        (phase(&fit) - phase(&fit_clean)).abs() < 0.05,
        "{} vs {}",
        phase(&fit),
        phase(&fit_clean)
    );
}

// Guards item 2: WINanalyze's Windows exports (Windows-1252 with German metadata, UTF-16
// with BOM) analyze like the UTF-8 original, and inspect names the encoding.
#[test]
fn windows_encodings_analyze() {
    let dir = tempfile::tempdir().expect("tmp");
    let utf8 = fixture_copy(dir.path(), "utf8", |t| {
        t.replace("Project: peristalsis synth", "Projekt: Größenversuch")
    });
    let text = std::fs::read_to_string(&utf8).expect("read");
    let (_, fit_utf8) = analyze(&utf8, &dir.path().join("out-utf8"));
    for (encoding, stem) in [
        (TextEncoding::Windows1252, "ansi"),
        (TextEncoding::Utf16Le, "unicode"),
    ] {
        let path = dir.path().join(format!("{stem}.csv"));
        std::fs::write(&path, encoding.encode(&text).expect("encodable")).expect("write");
        std::fs::copy(
            dir.path().join("utf8.toml"),
            dir.path().join(format!("{stem}.toml")),
        )
        .expect("sidecar");
        let (o, fit) = analyze(&path, &dir.path().join(format!("out-{stem}")));
        assert!(o.status.success(), "{stem}: {}", stderr(&o));
        assert!(
            stdout(&o).contains(&format!("read as {encoding}")),
            "{}",
            stdout(&o)
        );
        assert_eq!(fit["variants"], fit_utf8["variants"], "{stem}");
        let o = run(&["inspect", s(&path)]);
        let shown = stdout(&o);
        assert!(
            shown.contains(&format!("dialect:    {encoding},")),
            "{shown}"
        );
        assert!(shown.contains("Projekt: Größenversuch"), "{shown}");
    }
}

/// A walk of `root`: every path below it.
fn all_paths(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            let path = entry.path();
            if path.is_dir() {
                stack.push(path.clone());
            }
            out.push(path);
        }
    }
    out
}

// Guards item 4: a trial id from file content (an MCAP file's `peristalsis.trial` record,
// a sidecar) that would leave `--out` is refused with exit 2 naming the file and the key,
// in `analyze` and in `batch` (which goes on with the other trials), and nothing is
// written outside the output folder, also when it holds a folder named `...`.
#[test]
fn trial_ids_never_become_paths_outside_out() {
    let dir = tempfile::tempdir().expect("tmp");
    let root = dir.path().join("a/b/c");
    let archive = root.join("archive");
    std::fs::create_dir_all(&archive).expect("mkdir");
    let table =
        read_winanalyze_file(&workspace_root().join(FIXTURE).join("trial.csv")).expect("fixture");
    let evil = archive.join("evil.mcap");
    let record = [("trial_id".to_owned(), "\"../../../pwned\"".to_owned())]
        .into_iter()
        .collect();
    write_mcap_file(
        &evil,
        &table,
        Some(&record),
        None,
        &McapWriteOptions::default(),
    )
    .expect("mcap");
    fixture_copy(&archive, "good", |t| t);
    let sidecar_evil = fixture_copy(&archive, "dots", |t| t);
    std::fs::write(
        archive.join("dots.toml"),
        "trial_id = \"..\"\n[robot]\nsegment_rest_length_m = 0.0275\n",
    )
    .expect("sidecar");

    // A batch key (the path below the archive) is a file name: it can hold anything.
    std::fs::copy(
        workspace_root().join(FIXTURE).join("trial.csv"),
        archive.join("tab\there.csv"),
    )
    .expect("copy");
    let out = root.join("out");
    std::fs::create_dir_all(out.join("...")).expect("mkdir ...");
    let o = run(&["analyze", s(&evil), "--out", s(&out), "--no-rrd"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("evil.mcap#peristalsis.trial"), "{err}");
    assert!(err.contains("trial_id \"../../../pwned\""), "{err}");
    assert!(err.contains("path separator"), "{err}");
    let o = run(&["analyze", s(&sidecar_evil), "--out", s(&out), "--no-rrd"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("dots.toml"), "{}", stderr(&o));

    for _ in 0..2 {
        let o = run(&[
            "batch",
            s(&archive),
            "--out",
            s(&out),
            "--no-rrd",
            "--no-report",
            "--force",
        ]);
        let summary = std::fs::read_to_string(out.join("summary.csv")).expect("summary");
        assert!(summary.contains("good"), "{summary}\n{}", stderr(&o));
        assert!(summary.contains("evil"), "{summary}");
        assert!(
            summary.contains("tab\there.csv: the trial key")
                && summary.contains("control character U+0009"),
            "{summary}"
        );
        // The fixture's sidecar names the trial `trial`.
        assert!(
            out.join("trial").join("fit.json").is_file(),
            "{}",
            stderr(&o)
        );
    }
    let escaped: Vec<PathBuf> = all_paths(dir.path())
        .into_iter()
        .filter(|p| {
            p.to_string_lossy().contains("pwned")
                || (!p.starts_with(&archive) && !p.starts_with(&out) && p.is_file())
        })
        .collect();
    assert!(escaped.is_empty(), "written outside --out: {escaped:?}");
}

// Guards the standard output against a reader that leaves (`peristalsis inspect x | head -1`):
// the command ends with status 0 and no panic, as `head`'s other writers do.
#[test]
fn closed_pipe_ends_quietly() {
    use std::io::{BufRead, BufReader};
    use std::process::{Command, Stdio};
    let mut child = Command::new(peristalsis_tests::binary())
        .current_dir(workspace_root())
        .args(["inspect", "fixtures/trackers/deeplabcut_single.csv"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let mut first = String::new();
    BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut first)
        .expect("first line");
    assert!(first.starts_with("export:"), "{first}");
    // The read end is closed here (the reader is dropped) before the rest is written.
    let output = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(output.status.code(), Some(0), "{err}");
}
