//! Guards the command-line contract: help, usage errors (exit 2).

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_peristalsis"))
}

#[test]
fn help_lists_the_commands() {
    let o = bin().arg("--help").output().expect("run");
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    for cmd in ["analyze", "inspect", "synth"] {
        assert!(text.contains(cmd), "{text}");
    }
}

#[test]
fn usage_errors_exit_2() {
    let o = bin().args(["analyze"]).output().expect("run");
    assert_eq!(o.status.code(), Some(2));
    let o = bin()
        .args([
            "synth",
            "--out",
            "/tmp/x.csv",
            "--separator",
            "comma",
            "--decimal-comma",
        ])
        .output()
        .expect("run");
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn missing_export_exits_2_and_names_it() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("out");
    let o = bin()
        .args([
            "analyze",
            "/nonexistent/trial.csv",
            "--out",
            out.to_str().expect("utf8"),
        ])
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/trial.csv"));
    assert!(!out.exists(), "no output directory on bad input");
}
