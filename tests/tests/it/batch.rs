//! Guards `peristalsis batch` and `summary merge`: failure isolation and exit code,
//! archive.toml layering, incremental reruns, resumption after SIGKILL, and shards whose
//! merged summary equals an unsharded run.

use std::path::Path;
use std::process::Command;

use peristalsis_tests::{binary, run_in, stderr, stdout, workspace_root};

/// An archive of `good` synthetic trials in two day folders, plus one malformed export.
fn archive(dir: &Path, good: usize) {
    for k in 0..good {
        let day = dir.join(format!("day{}", k % 2 + 1));
        std::fs::create_dir_all(&day).expect("mkdir");
        let csv = day.join(format!("run{k}.csv"));
        let seed = (20 + k).to_string();
        let o = run_in(
            dir,
            &[
                "synth",
                "--out",
                csv.to_str().expect("utf8"),
                "--duration-s",
                "6",
                "--fps",
                "50",
                "--seed",
                &seed,
                "--q-strain",
                "0.5",
                "--q-slip",
                "0.2",
            ],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        // Batch keys trials by path; let the sidecar's id not collide across days.
        std::fs::remove_file(day.join(format!("run{k}.toml"))).expect("rm sidecar");
    }
    std::fs::copy(
        workspace_root().join("tests/corpus/non_numeric.csv"),
        dir.join("day1/broken.csv"),
    )
    .expect("copy");
    // Archive-level defaults: the data runs at 54 rpm; day2 claims 40 rpm, which the
    // derive stage must flag as a mismatch (proof that the layer is applied).
    std::fs::write(dir.join("archive.toml"), "[robot]\nmotor_rpm = 54.0\n").expect("write");
    std::fs::write(dir.join("day2/archive.toml"), "[robot]\nmotor_rpm = 40.0\n").expect("write");
}

fn summary_rows(out: &Path) -> Vec<String> {
    let csv = std::fs::read_to_string(out.join("summary.csv")).expect("summary.csv");
    csv.lines().skip(1).map(str::to_string).collect()
}

#[test]
fn batch_isolates_failures_layers_defaults_and_is_incremental() {
    let work = tempfile::tempdir().expect("tmp");
    let arch = work.path().join("archive");
    archive(&arch, 4);
    let out = work.path().join("out");
    let (a, o) = (arch.to_str().expect("utf8"), out.to_str().expect("utf8"));
    let first = run_in(
        work.path(),
        &["batch", a, "--out", o, "--no-rrd", "--jobs", "2"],
    );
    assert_eq!(
        first.status.code(),
        Some(1),
        "a failed trial gives exit 1: {}",
        stderr(&first)
    );
    let text = stdout(&first);
    assert!(
        text.contains("FAILED day1__broken") && text.contains("found `abc`"),
        "{text}"
    );
    assert!(
        text.contains("5 trials: 5 analyzed, 0 unchanged, 1 failed"),
        "{text}"
    );
    for f in [
        "summary.parquet",
        "summary.csv",
        "summary.md",
        "manifest.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let rows = summary_rows(&out);
    assert_eq!(rows.len(), 5);
    assert!(
        rows.iter()
            .any(|r| r.starts_with("day1__broken,") && r.contains("failed"))
    );
    let day2 = rows
        .iter()
        .find(|r| r.starts_with("day2__run1,"))
        .expect("day2 row");
    assert!(
        day2.contains("rpm mismatch"),
        "archive.toml of day2 applied: {day2}"
    );
    let day1 = rows
        .iter()
        .find(|r| r.starts_with("day1__run0,"))
        .expect("day1 row");
    assert!(!day1.contains("rpm mismatch"), "{day1}");
    assert!(out.join("day1__run0/fit.json").is_file());

    // Unchanged inputs: nothing is redone.
    let again = run_in(work.path(), &["batch", a, "--out", o, "--no-rrd"]);
    assert!(
        stdout(&again).contains("0 analyzed, 5 unchanged"),
        "{}",
        stdout(&again)
    );
    assert_eq!(summary_rows(&out), rows);

    // A changed sidecar layer re-runs exactly the trials below it.
    std::fs::write(
        arch.join("day2/archive.toml"),
        "[robot]\nmotor_rpm = 54.0\n",
    )
    .expect("write");
    let changed = run_in(work.path(), &["batch", a, "--out", o, "--no-rrd"]);
    assert!(
        stdout(&changed).contains("2 analyzed, 3 unchanged"),
        "{}",
        stdout(&changed)
    );

    let forced = run_in(
        work.path(),
        &["batch", a, "--out", o, "--no-rrd", "--force"],
    );
    assert!(
        stdout(&forced).contains("5 analyzed, 0 unchanged"),
        "{}",
        stdout(&forced)
    );
}

#[test]
fn shards_merge_to_the_unsharded_summary() {
    let work = tempfile::tempdir().expect("tmp");
    let arch = work.path().join("archive");
    archive(&arch, 5);
    let a = arch.to_str().expect("utf8");
    let whole = work.path().join("whole");
    let _ = run_in(
        work.path(),
        &[
            "batch",
            a,
            "--out",
            whole.to_str().expect("utf8"),
            "--no-rrd",
        ],
    );
    let mut shard_dirs = Vec::new();
    let mut total = 0;
    for i in 0..3 {
        let dir = work.path().join(format!("shard-{i}"));
        let o = run_in(
            work.path(),
            &[
                "batch",
                a,
                "--out",
                dir.to_str().expect("utf8"),
                "--no-rrd",
                "--shard",
                &format!("{i}/3"),
            ],
        );
        assert!(matches!(o.status.code(), Some(0 | 1)), "{}", stderr(&o));
        if dir.join("manifest.json").is_file() && !summary_rows(&dir).is_empty() {
            total += summary_rows(&dir).len();
            shard_dirs.push(dir.to_str().expect("utf8").to_string());
        }
    }
    assert_eq!(total, 6, "every trial in exactly one shard");
    let merged = work.path().join("merged");
    let mut args = vec!["summary", "merge"];
    args.extend(shard_dirs.iter().map(String::as_str));
    args.extend(["--out", merged.to_str().expect("utf8")]);
    let o = run_in(work.path(), &args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(merged.join("summary.csv")).expect("merged"),
        std::fs::read_to_string(whole.join("summary.csv")).expect("whole")
    );
    let bad = run_in(work.path(), &["batch", a, "--out", "x", "--shard", "3/3"]);
    assert_eq!(bad.status.code(), Some(2));
}

/// SIGKILL at several points of a batch (with recordings, so trials take a while): the
/// rerun completes, every trial folder is whole, and no temporary is left behind.
#[test]
fn batch_killed_at_any_point_resumes_cleanly() {
    let work = tempfile::tempdir().expect("tmp");
    let arch = work.path().join("archive");
    archive(&arch, 6);
    let out = work.path().join("out");
    for delay_ms in [40u64, 150, 400] {
        let mut child = Command::new(binary())
            .args([
                "batch",
                arch.to_str().expect("utf8"),
                "--out",
                out.to_str().expect("utf8"),
                "--jobs",
                "2",
                "--force",
            ])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("spawn");
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        let _ = child.kill(); // SIGKILL on Unix
        let _ = child.wait();
        // Whatever exists is complete: a trial folder has its fit and recording.
        for entry in std::fs::read_dir(&out).into_iter().flatten().flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if entry.path().is_dir() && !name.starts_with('.') {
                for f in [
                    "fit.json",
                    "batch-entry.json",
                    "summary.md",
                    "tracks.parquet",
                    "derived.parquet",
                ] {
                    assert!(
                        entry.path().join(f).is_file(),
                        "{name}/{f} missing after kill at {delay_ms} ms"
                    );
                }
            }
        }
    }
    let o = run_in(
        work.path(),
        &[
            "batch",
            arch.to_str().expect("utf8"),
            "--out",
            out.to_str().expect("utf8"),
        ],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(summary_rows(&out).len(), 7);
    let leftovers: Vec<String> = std::fs::read_dir(&out)
        .expect("out")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    for k in 0..6 {
        let dir = out.join(format!("day{}__run{k}", k % 2 + 1));
        assert!(
            dir.join(format!("day{}__run{k}.rrd", k % 2 + 1)).is_file(),
            "{}",
            dir.display()
        );
    }
}
