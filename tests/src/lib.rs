//! Workspace-level integration tests of `peristalsis`: they run the real binary on the
//! committed fixtures and on a corpus of malformed exports. The tests live in
//! `tests/it/`; this library only holds shared helpers.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The workspace root. Taken from the `CARGO_MANIFEST_DIR` that `cargo test` sets when it
/// runs the test, not the one this library was compiled with: cargo reuses compiled
/// workspace crates across checkouts that share a target dir, so the compile-time path
/// may name another checkout.
pub fn workspace_root() -> PathBuf {
    let manifest_dir = std::env::var_os("CARGO_MANIFEST_DIR")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from);
    manifest_dir
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// Path of the `peristalsis` binary built alongside the running test (same target dir and
/// profile): `<target>/<profile>/deps/it-<hash>` -> `<target>/<profile>/peristalsis`.
pub fn binary() -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .unwrap_or_default();
    profile_dir.join(format!("peristalsis{}", std::env::consts::EXE_SUFFIX))
}

/// A path as a command-line argument (temporary paths are UTF-8).
pub fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Runs the binary with `args` in `cwd`.
pub fn run_in(cwd: &Path, args: &[&str]) -> Output {
    let bin = binary();
    assert!(
        bin.is_file(),
        "{} not built: run `cargo test --workspace`",
        bin.display()
    );
    Command::new(&bin)
        .args(args)
        .current_dir(cwd)
        .env("NO_COLOR", "1")
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", bin.display()))
}

/// Runs the binary in the workspace root.
pub fn run(args: &[&str]) -> Output {
    run_in(&workspace_root(), args)
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}
