//! Guards `peristalsis summary diff` and `batch --baseline`: an unchanged re-run passes; a
//! changed, a removed and an added trial fail by name in the table and in the JUnit file
//! (read by Python's xml.etree, an independent parser); tolerances flip the verdict; bad
//! input exits 2; summaries pyarrow wrote are read; hostile summaries never panic and never
//! forge markup or annotations.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use polars::prelude::*;

use peristalsis_pipeline::batch::diff::{SummaryTable, diff_tables, junit, print};
use peristalsis_tests::{binary, run_in, s, stderr, stdout};

/// A synthetic trial `<dir>/<name>.csv` (with its sidecar, `trial_id = name`).
fn synth(dir: &Path, name: &str, seed: u64, q_slip: f64) {
    let csv = dir.join(format!("{name}.csv"));
    let o = run_in(
        dir,
        &[
            "synth",
            "--out",
            s(&csv),
            "--duration-s",
            "6",
            "--fps",
            "50",
            "--seed",
            &seed.to_string(),
            "--q-slip",
            &q_slip.to_string(),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

/// `peristalsis batch <archive> --out <out>` without recordings and reports, plus `extra`.
fn batch(work: &Path, archive: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "batch",
        s(archive),
        "--out",
        s(out),
        "--no-rrd",
        "--no-report",
    ];
    args.extend(extra);
    run_in(work, &args)
}

/// `peristalsis summary diff <baseline> <results> <extra...>`.
fn diff(work: &Path, baseline: &Path, results: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["summary", "diff", s(baseline), s(results)];
    args.extend(extra);
    run_in(work, &args)
}

/// (trial, field) of every row of the printed table of what moved.
fn table_rows(out: &str) -> Vec<(String, String)> {
    out.lines()
        .skip_while(|l| !l.starts_with("trial "))
        .skip(2)
        .take_while(|l| !l.starts_with("summary diff:") && !l.starts_with("not compared:"))
        .map(|l| {
            let mut cells = l.split_whitespace();
            let trial = cells.next().unwrap_or_default().to_string();
            (trial, cells.next().unwrap_or_default().to_string())
        })
        .collect()
}

/// One test case of a JUnit file: its name and its failures (type, message).
#[derive(Debug)]
struct Case {
    name: String,
    failures: Vec<(String, String)>,
}

/// The Python of the venv `tests/run.sh` makes, else the system's.
fn python() -> PathBuf {
    let venv = std::env::var_os("PERISTALSIS_VENV").map_or_else(
        || {
            PathBuf::from(std::env::var_os("HOME").unwrap_or_default())
                .join(".cache/peristalsis-venv")
        },
        PathBuf::from,
    );
    let py = venv.join("bin/python");
    if py.is_file() {
        py
    } else {
        PathBuf::from("python3")
    }
}

/// Reads a JUnit file with Python's xml.etree (expat): the suite's counts and the cases.
fn read_junit(path: &Path) -> (serde_json::Value, Vec<Case>) {
    const SCRIPT: &str = r#"
import json, sys, xml.etree.ElementTree as ET
root = ET.parse(sys.argv[1]).getroot()
assert root.tag == "testsuites", root.tag
suites = root.findall("testsuite")
cases = [{"name": c.get("name"), "classname": c.get("classname"),
          "failures": [[f.get("type"), f.get("message"), f.text] for f in c.findall("failure")]}
         for s in suites for c in s.findall("testcase")]
print(json.dumps({"tests": root.get("tests"), "failures": root.get("failures"),
                  "suites": len(suites), "cases": cases}))
"#;
    let o = Command::new(python())
        .args(["-c", SCRIPT, s(path)])
        .output()
        .expect("python3 (xml.etree) is needed to read the JUnit file");
    assert!(
        o.status.success(),
        "xml.etree refused {}: {}",
        path.display(),
        stderr(&o)
    );
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let cases = json["cases"]
        .as_array()
        .expect("cases")
        .iter()
        .map(|c| Case {
            name: c["name"].as_str().expect("name").to_string(),
            failures: c["failures"]
                .as_array()
                .expect("failures")
                .iter()
                .map(|f| {
                    (
                        f[0].as_str().expect("type").to_string(),
                        f[1].as_str().expect("message").to_string(),
                    )
                })
                .collect(),
        })
        .collect();
    (json, cases)
}

fn read_summary(path: &Path) -> DataFrame {
    let file = std::fs::File::open(path).expect("summary.parquet");
    ParquetReader::new(file).finish().expect("parquet")
}

fn write_summary(dir: &Path, df: &mut DataFrame) -> PathBuf {
    std::fs::create_dir_all(dir).expect("mkdir");
    let path = dir.join("summary.parquet");
    let file = std::fs::File::create(&path).expect("create");
    ParquetWriter::new(file).finish(df).expect("write parquet");
    path
}

/// `df` with column `name` of row `row` changed by `f` (a float column).
fn with_cell(
    df: &DataFrame,
    name: &str,
    row: usize,
    f: impl Fn(Option<f64>) -> Option<f64>,
) -> DataFrame {
    let mut values: Vec<Option<f64>> = df
        .column(name)
        .and_then(|c| c.f64().map(|c| c.iter().collect()))
        .expect(name);
    values[row] = f(values[row]);
    let mut out = df.clone();
    out.with_column(Column::new(name.into(), values))
        .expect("replace");
    out
}

fn f64_cell(df: &DataFrame, name: &str, row: usize) -> f64 {
    df.column(name)
        .and_then(|c| c.f64().map(|c| c.get(row)))
        .expect(name)
        .expect("a value")
}

/// A baseline batch of three synthetic trials, in `work/base`.
fn baseline(work: &Path) -> (PathBuf, PathBuf) {
    let archive = work.join("fixtures");
    std::fs::create_dir_all(&archive).expect("mkdir");
    for (name, seed) in [("run1", 1), ("run2", 2), ("run3", 3)] {
        synth(&archive, name, seed, 0.3);
    }
    let base = work.join("base");
    let o = batch(work, &archive, &base, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    (archive, base)
}

#[test]
fn unchanged_rerun_passes_and_moved_removed_added_trials_fail_by_name() {
    let work = tempfile::tempdir().expect("tmp");
    let work = work.path();
    let (archive, base) = baseline(work);

    // An unchanged re-run (every trial analyzed again) moves nothing.
    let rerun = work.join("rerun");
    let junit0 = work.join("junit0.xml");
    let o = batch(
        work,
        &archive,
        &rerun,
        &["--baseline", s(&base), "--junit", s(&junit0)],
    );
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("summary diff: OK"), "{}", stdout(&o));
    assert!(table_rows(&stdout(&o)).is_empty());
    let (suite, cases) = read_junit(&junit0);
    assert_eq!(
        (suite["tests"].as_str(), suite["failures"].as_str()),
        (Some("3"), Some("0"))
    );
    assert!(cases.iter().all(|c| c.failures.is_empty()), "{cases:?}");

    // run2's slip changes, run3 is removed, run4 is added.
    synth(&archive, "run2", 2, 0.15);
    for ext in ["csv", "toml", "truth.json"] {
        let _ = std::fs::remove_file(archive.join(format!("run3.{ext}")));
    }
    synth(&archive, "run4", 4, 0.3);
    let results = work.join("results");
    let junit = work.join("junit.xml");
    let o = batch(
        work,
        &archive,
        &results,
        &["--baseline", s(&base), "--junit", s(&junit)],
    );
    let text = stdout(&o);
    assert_eq!(o.status.code(), Some(1), "{text}{}", stderr(&o));
    let rows = table_rows(&text);
    let trials: std::collections::BTreeSet<&str> = rows.iter().map(|(t, _)| t.as_str()).collect();
    assert_eq!(
        trials.into_iter().collect::<Vec<_>>(),
        ["run2", "run3", "run4"],
        "{text}"
    );
    assert!(
        rows.contains(&("run2".into(), "both_clip_q_slip".into())),
        "{text}"
    );
    assert!(rows.contains(&("run3".into(), "trial".into())), "{text}");
    assert!(rows.contains(&("run4".into(), "trial".into())), "{text}");
    assert!(
        text.contains("FAILED, 3 of 4 trials moved: 1 added, 1 missing, 1 with"),
        "{text}"
    );
    assert!(stderr(&o).contains("3 of 4 trials moved"), "{}", stderr(&o));

    // The JUnit file says the same, case by case, to an independent parser.
    let (suite, cases) = read_junit(&junit);
    assert_eq!(
        (suite["tests"].as_str(), suite["failures"].as_str()),
        (Some("4"), Some("3"))
    );
    let by_name: BTreeMap<&str, &Case> = cases.iter().map(|c| (c.name.as_str(), c)).collect();
    assert_eq!(
        by_name.keys().copied().collect::<Vec<_>>(),
        ["run1", "run2", "run3", "run4"]
    );
    assert!(by_name["run1"].failures.is_empty());
    let run2 = &by_name["run2"].failures;
    assert_eq!(run2.len(), rows.iter().filter(|(t, _)| t == "run2").count());
    assert!(run2.iter().all(|(kind, _)| kind == "moved"), "{run2:?}");
    assert!(
        run2.iter()
            .any(|(_, m)| m.starts_with("both_clip_q_slip: 0.29")
                && m.contains("inside 95 % interval")),
        "{run2:?}"
    );
    assert_eq!(by_name["run3"].failures.len(), 1);
    assert_eq!(by_name["run3"].failures[0].0, "missing");
    assert_eq!(by_name["run4"].failures.len(), 1);
    assert_eq!(by_name["run4"].failures[0].0, "added");

    // `summary diff` on the two folders gives the same table as `batch --baseline`.
    let o = diff(work, &base, &results, &[]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(table_rows(&stdout(&o)), rows);
}

#[test]
fn tolerances_flip_the_verdict() {
    let work = tempfile::tempdir().expect("tmp");
    let work = work.path();
    let (_, base) = baseline(work);
    let summary = read_summary(&base.join("summary.parquet"));
    let row = 0; // run1

    // A speed 2 % up: beyond the default 1 %, within 3 %.
    let moved = work.join("speed");
    write_summary(
        &moved,
        &mut with_cell(&summary, "speed_mps", row, |v| v.map(|v| v * 1.02)),
    );
    let o = diff(work, &base, &moved, &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert_eq!(
        table_rows(&stdout(&o)),
        [("run1".to_string(), "speed_mps".to_string())]
    );
    assert!(stdout(&o).contains("±1 % (±"), "{}", stdout(&o));
    let o = diff(work, &base, &moved, &["--tolerance", "speed_mps=3%"]);
    assert_eq!(o.status.code(), Some(0), "{}", stdout(&o));
    let o = diff(
        work,
        &base,
        &moved,
        &[
            "--tolerance",
            "speed_*=inf",
            "--tolerance",
            "speed_mps=0.0001",
        ],
    );
    assert_eq!(
        o.status.code(),
        Some(1),
        "a later flag wins: {}",
        stdout(&o)
    );

    // Q_slip moved to just inside its baseline interval: passes by default, fails under a
    // tighter absolute tolerance; just outside the interval it fails.
    let (low, high) = (
        f64_cell(&summary, "both_clip_q_slip_ci95_low", row),
        f64_cell(&summary, "both_clip_q_slip_ci95_high", row),
    );
    let inside = work.join("inside");
    write_summary(
        &inside,
        &mut with_cell(&summary, "both_clip_q_slip", row, |_| {
            Some(high - 1e-4 * (high - low))
        }),
    );
    let o = diff(work, &base, &inside, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stdout(&o));
    let o = diff(
        work,
        &base,
        &inside,
        &["--tolerance", "both_clip_q_slip=1e-5"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert_eq!(
        table_rows(&stdout(&o)),
        [("run1".to_string(), "both_clip_q_slip".to_string())]
    );
    let outside = work.join("outside");
    write_summary(
        &outside,
        &mut with_cell(&summary, "both_clip_q_slip", row, |_| {
            Some(high + 1e-4 * (high - low))
        }),
    );
    let o = diff(work, &base, &outside, &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(
        stdout(&o).contains("inside 95 % interval ["),
        "{}",
        stdout(&o)
    );
    let o = diff(work, &base, &outside, &["--tolerance", "*_q_slip=5%"]);
    assert_eq!(o.status.code(), Some(0), "{}", stdout(&o));

    // The interval now apart from the baseline's (value unchanged), or gone.
    let apart = with_cell(&summary, "both_clip_q_slip_ci95_low", row, |_| {
        Some(high + 1.0)
    });
    let apart = with_cell(&apart, "both_clip_q_slip_ci95_high", row, |_| {
        Some(high + 2.0)
    });
    let dir = work.join("apart");
    write_summary(&dir, &mut apart.clone());
    let o = diff(work, &base, &dir, &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(
        stdout(&o).contains("95 % interval overlapping"),
        "{}",
        stdout(&o)
    );
    let gone = with_cell(&summary, "both_clip_q_slip_ci95_low", row, |_| None);
    let dir = work.join("gone");
    write_summary(&dir, &mut gone.clone());
    let o = diff(work, &base, &dir, &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(stdout(&o).contains("no interval now"), "{}", stdout(&o));
    // The parts of an interval are judged through it, unless a flag names them.
    let o = diff(
        work,
        &base,
        &dir,
        &[
            "--tolerance",
            "both_clip_q_slip_ci95_low=inf",
            "--tolerance",
            "both_clip_q_slip=inf",
        ],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stdout(&o));
}

/// Columns added later (issue 26's `preferred_variant` and `<variant>_verdict`, issue 27's
/// `gait_*`) are compared without a code change; a column only in the results is listed as
/// not compared.
#[test]
fn new_columns_are_compared_generically() {
    let work = tempfile::tempdir().expect("tmp");
    let work = work.path();
    let (_, base) = baseline(work);
    let summary = read_summary(&base.join("summary.parquet"));
    let n = summary.height();
    let with_new = |variant: &str, duty: f64| {
        let mut df = summary.clone();
        df.with_column(Column::new(
            "preferred_variant".into(),
            vec![Some(variant); n],
        ))
        .expect("col");
        df.with_column(Column::new(
            "both_clip_verdict".into(),
            vec![Some("preferred"); n],
        ))
        .expect("col");
        df.with_column(Column::new("gait_duty_factor".into(), vec![Some(duty); n]))
            .expect("col");
        df
    };
    let base2 = work.join("base2");
    write_summary(&base2, &mut with_new("both_clip", 0.6));
    let o = diff(work, &base2, &base2, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stdout(&o));
    let moved = work.join("moved");
    write_summary(&moved, &mut with_new("both", 0.62));
    let o = diff(work, &base2, &moved, &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    let fields: std::collections::BTreeSet<String> = table_rows(&stdout(&o))
        .into_iter()
        .map(|(_, f)| f)
        .collect();
    assert_eq!(
        fields.into_iter().collect::<Vec<_>>(),
        ["gait_duty_factor", "preferred_variant"]
    );
    // Only in the results: not compared, said so, and no failure.
    let o = diff(work, &base, &moved, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stdout(&o));
    assert!(
        stdout(&o).contains("not compared: preferred_variant (not in the baseline)"),
        "{}",
        stdout(&o)
    );
    // A text field takes no numeric tolerance.
    let o = diff(
        work,
        &base2,
        &moved,
        &["--tolerance", "preferred_variant=1"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is a text field"), "{}", stderr(&o));
}

#[test]
fn bad_input_exits_2_with_a_clear_error() {
    let work = tempfile::tempdir().expect("tmp");
    let work = work.path();
    let (archive, base) = baseline(work);
    let expect_2 = |o: &Output, needle: &str| {
        assert_eq!(o.status.code(), Some(2), "{}{}", stdout(o), stderr(o));
        assert!(
            stderr(o).contains(needle),
            "`{needle}` not in: {}",
            stderr(o)
        );
        assert!(!stderr(o).contains("panicked"), "{}", stderr(o));
    };
    // Not a batch output.
    let empty = work.join("empty");
    std::fs::create_dir_all(&empty).expect("mkdir");
    expect_2(
        &diff(work, &base, &empty, &[]),
        "not a batch output: no summary.parquet",
    );
    expect_2(
        &diff(work, &work.join("nothing"), &base, &[]),
        "no such folder or file",
    );
    // A file that is not Parquet, a Parquet table that is not a summary.
    let text = work.join("text.parquet");
    std::fs::write(&text, "id,status\nrun1,ok\n").expect("write");
    expect_2(&diff(work, &base, &text, &[]), "not a Parquet file");
    let tracks = run_in(
        work,
        &[
            "analyze",
            s(&archive.join("run1.csv")),
            "--out",
            s(&work.join("one")),
            "--no-rrd",
            "--no-report",
        ],
    );
    assert!(tracks.status.success(), "{}", stderr(&tracks));
    expect_2(
        &diff(work, &base, &work.join("one/run1/tracks.parquet"), &[]),
        "not a batch summary: no `id` column",
    );
    // Duplicate and null ids.
    let summary = read_summary(&base.join("summary.parquet"));
    let mut twice = summary.vstack(&summary.slice(0, 1)).expect("vstack");
    let dir = work.join("twice");
    write_summary(&dir, &mut twice);
    expect_2(
        &diff(work, &base, &dir, &[]),
        "rows 1 and 4: trial id \"run1\" appears twice",
    );
    let mut nulls = summary.clone();
    nulls
        .with_column(Column::new(
            "id".into(),
            vec![Some("run1"), None, Some("run3")],
        ))
        .expect("col");
    let dir = work.join("nulls");
    write_summary(&dir, &mut nulls);
    expect_2(&diff(work, &base, &dir, &[]), "row 2: `id` is null");
    // A column that changed type.
    let mut typed = summary.clone();
    typed
        .with_column(Column::new("speed_mps".into(), vec![Some("fast"); 3]))
        .expect("col");
    let dir = work.join("typed");
    write_summary(&dir, &mut typed);
    expect_2(
        &diff(work, &base, &dir, &[]),
        "column `speed_mps` holds numbers in the baseline",
    );
    // Tolerances: unknown field, not a compared field, malformed.
    for (flag, needle) in [
        ("q_slipp=1%", "`q_slipp` names no column of the baseline"),
        ("source=1", "`source` is not a compared field"),
        ("speed_mps", "expected FIELD=ABS or FIELD=REL%"),
        ("speed_mps=-1%", "a tolerance is a number >= 0"),
    ] {
        expect_2(&diff(work, &base, &base, &["--tolerance", flag]), needle);
    }
    // `batch --baseline`: a bad baseline or tolerance stops the job before any analysis.
    let out = work.join("never");
    expect_2(
        &batch(work, &archive, &out, &["--baseline", s(&empty)]),
        "not a batch output",
    );
    expect_2(
        &batch(
            work,
            &archive,
            &out,
            &["--baseline", s(&base), "--tolerance", "nope=1"],
        ),
        "`nope` names no column",
    );
    assert!(!out.exists(), "no batch ran");
    expect_2(
        &batch(
            work,
            &archive,
            &out,
            &["--baseline", s(&base), "--shard", "0/2"],
        ),
        "--baseline compares a whole batch",
    );
    let o = batch(work, &archive, &out, &["--junit", "j.xml"]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "--junit needs --baseline: {}",
        stderr(&o)
    );
}

/// Trial ids that try markup, quotes, control characters and a forged workflow command:
/// the JUnit file still parses and names them, the terminal gets no raw control character,
/// and every GitHub annotation stays one line.
#[test]
fn hostile_ids_are_escaped_everywhere() {
    let work = tempfile::tempdir().expect("tmp");
    let work = work.path();
    let (_, base) = baseline(work);
    let summary = read_summary(&base.join("summary.parquet"));
    let hostile = "run<1>&\"'\u{1b}[31m\n::warning::forged\u{1}";
    let mut df = summary.clone();
    df.with_column(Column::new(
        "id".into(),
        vec![Some(hostile), Some("run2"), Some("run3")],
    ))
    .expect("col");
    let dir = work.join("hostile");
    write_summary(&dir, &mut df);
    let junit = work.join("junit.xml");
    let o = Command::new(binary())
        .args(["summary", "diff", s(&base), s(&dir), "--junit", s(&junit)])
        .env("GITHUB_ACTIONS", "true")
        .env("GITHUB_STEP_SUMMARY", work.join("step.md"))
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        !text.contains('\u{1b}') && !text.contains('\u{1}'),
        "{text:?}"
    );
    let commands: Vec<&str> = text.lines().filter(|l| l.starts_with("::")).collect();
    assert_eq!(commands.len(), 2, "one annotation per change: {text}");
    assert!(
        commands.iter().all(|l| l.starts_with("::error title=")),
        "{commands:?}"
    );
    let (_, cases) = read_junit(&junit);
    let names: Vec<&str> = cases.iter().map(|c| c.name.as_str()).collect();
    assert!(
        names.contains(&"run<1>&\"'\\u{1b}[31m\n::warning::forged\\u{1}"),
        "{names:?}"
    );
    let step = std::fs::read_to_string(work.join("step.md")).expect("job summary");
    assert!(
        step.contains("| run1 | trial | ok | - | missing |"),
        "{step}"
    );
}

/// Summaries written by another Parquet implementation (pyarrow, as a lab editing its
/// baseline in Python would) in the layouts it can write (data pages V1 and V2, dictionary
/// or plain, one row group per trial, pages of one value, five codecs) pass the page check
/// and read as the same summary; a moved value in them is found.
#[test]
fn summaries_written_by_pyarrow_are_read() {
    const SCRIPT: &str = r#"
import sys, pyarrow as pa, pyarrow.compute as pc, pyarrow.parquet as pq, pathlib
t = pq.read_table(sys.argv[1])
col = "both_clip_q_slip"
moved = t.set_column(t.schema.get_field_index(col), col,
    pa.array([v + 1.0 if i == 0 else v for i, v in enumerate(t[col].to_pylist())]))
layouts = {
    "v1-dictionary-snappy": {},
    "v2-zstd": dict(data_page_version="2.0", compression="zstd"),
    "plain-gzip-row-group-per-trial": dict(use_dictionary=False, compression="gzip", row_group_size=1),
    "v2-one-value-pages": dict(data_page_version="2.0", data_page_size=1, write_batch_size=1, compression="none"),
    "brotli-no-statistics": dict(compression="brotli", write_statistics=False),
    "lz4": dict(compression="lz4"),
}
for name, options in layouts.items():
    for kind, table in (("same", t), ("moved", moved)):
        out = pathlib.Path(sys.argv[2]) / kind / name
        out.mkdir(parents=True)
        pq.write_table(table, out / "summary.parquet", **options)
"#;
    let work = tempfile::tempdir().expect("tmp");
    let work = work.path();
    let (_, base) = baseline(work);
    let written = work.join("pyarrow");
    let o = Command::new(python())
        .args(["-c", SCRIPT, s(&base.join("summary.parquet")), s(&written)])
        .output()
        .expect("python3 with pyarrow (the venv of tests/run.sh has it)");
    assert!(o.status.success(), "pyarrow: {}", stderr(&o));
    let layouts: Vec<PathBuf> = std::fs::read_dir(written.join("same"))
        .expect("layouts")
        .map(|e| e.expect("entry").path())
        .collect();
    assert_eq!(layouts.len(), 6);
    for same in layouts {
        let o = diff(work, &base, &same, &[]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}: {}{}",
            same.display(),
            stdout(&o),
            stderr(&o)
        );
        let moved = written.join("moved").join(same.file_name().expect("name"));
        let o = diff(work, &base, &moved, &[]);
        assert_eq!(
            o.status.code(),
            Some(1),
            "{}: {}",
            moved.display(),
            stderr(&o)
        );
        assert_eq!(
            table_rows(&stdout(&o)),
            [("run1".to_string(), "both_clip_q_slip".to_string())],
            "{}",
            moved.display()
        );
    }
}

/// Damaged summaries (truncated, bytes flipped: a deterministic mutation fuzz of a real
/// summary.parquet) are read or refused with an error naming the file, never a panic or an
/// abort. 20,000 mutations ran clean once (8.9 s); before the page check one in a few
/// thousand aborted the process in polars (a page's negative value count).
#[test]
fn damaged_summaries_are_refused_without_a_panic() {
    let work = tempfile::tempdir().expect("tmp");
    let work = work.path();
    let (_, base) = baseline(work);
    let good = std::fs::read(base.join("summary.parquet")).expect("read");
    let path = work.join("damaged.parquet");
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let baseline = SummaryTable::read(&base).expect("the baseline");
    let (mut refused, mut read) = (0, 0);
    for k in 0..2000 {
        let mut bytes = good.clone();
        if k % 4 == 0 {
            bytes.truncate((next() as usize) % good.len());
        } else {
            for _ in 0..=(k % 3) {
                let at = (next() as usize) % bytes.len();
                bytes[at] ^= (next() % 255 + 1) as u8;
            }
        }
        std::fs::write(&path, &bytes).expect("write");
        match SummaryTable::read(&path) {
            // What still reads (a flipped value) goes through the diff and its outputs.
            Ok(table) => {
                if let Ok(d) = diff_tables(&baseline, &table, &[]) {
                    let _ = (print::table(&print::rows(&d)), junit::junit_xml(&d));
                }
                read += 1;
            }
            Err(e) => {
                let message = e.to_string();
                assert!(message.contains(s(&path)), "{message}");
                assert_eq!(e.exit_code(), 2, "{message}");
                refused += 1;
            }
        }
    }
    assert!(
        refused > 1000 && read > 100,
        "{refused} refused, {read} read"
    );
}
