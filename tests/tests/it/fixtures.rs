//! Guards the fixtures' provenance: each is reproduced byte for byte by the `peristalsis
//! synth` command recorded in its `.truth.json`.

use peristalsis_tests::{run_in, stderr, workspace_root};

#[test]
fn fixtures_are_reproducible_from_their_recorded_commands() {
    let fixtures = workspace_root().join("fixtures");
    let mut checked = 0;
    for entry in std::fs::read_dir(&fixtures)
        .expect("fixtures dir")
        .flatten()
    {
        let truth_path = entry.path().join("trial.truth.json");
        if !truth_path.is_file() {
            continue;
        }
        let truth: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&truth_path).expect("truth"))
                .expect("json");
        let command = truth["command"].as_str().expect("command");
        let args: Vec<&str> = command.split_whitespace().skip(1).collect();
        assert_eq!(args.first(), Some(&"synth"), "{command}");
        let work = tempfile::tempdir().expect("tmp");
        let o = run_in(work.path(), &args);
        assert!(o.status.success(), "{command}: {}", stderr(&o));
        let name = entry.file_name();
        for file in ["trial.csv", "trial.toml", "trial.truth.json"] {
            let made = std::fs::read(work.path().join(&name).join(file)).expect("regenerated");
            let committed = std::fs::read(entry.path().join(file)).expect("committed");
            assert!(
                made == committed,
                "{}/{file} differs from `{command}` ({} vs {} bytes, {})",
                name.to_string_lossy(),
                made.len(),
                committed.len(),
                entry.path().join(file).display()
            );
        }
        checked += 1;
    }
    assert!(checked >= 4, "only {checked} fixtures found");
}
