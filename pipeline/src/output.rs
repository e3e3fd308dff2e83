//! Atomic output: every trial folder is built in a temporary sibling and renamed into place.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::error::PipelineError;

pub(crate) fn polars_err(path: &Path, e: PolarsError) -> PipelineError {
    PipelineError::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn io_err(path: &Path, e: std::io::Error) -> PipelineError {
    PipelineError::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Writes `bytes` to `path` (inside a temporary folder, so no rename is needed here).
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), PipelineError> {
    let mut file = std::fs::File::create(path).map_err(|e| io_err(path, e))?;
    file.write_all(bytes).map_err(|e| io_err(path, e))?;
    file.sync_all().map_err(|e| io_err(path, e))
}

/// Writes a DataFrame as Parquet.
///
/// Buffered (the writer issues thousands of tiny writes otherwise), LZ4-compressed (zstd cost
/// ~6 % of a batch's CPU for files of a few hundred kB) and single-threaded: a parallel write
/// blocks a batch worker on polars' thread pool, and a rayon worker that blocks on another
/// pool steals further trials meanwhile, so trials nested on one stack and memory grew with
/// the archive (heaptrack: +0.9 MB per trial, 2.3 GiB RSS for 1000 trials on two jobs).
pub fn write_parquet(path: &Path, df: &mut DataFrame) -> Result<(), PipelineError> {
    let file = std::fs::File::create(path).map_err(|e| io_err(path, e))?;
    let mut buffered = std::io::BufWriter::with_capacity(256 * 1024, file);
    ParquetWriter::new(&mut buffered)
        .with_compression(ParquetCompression::Lz4Raw)
        .set_parallel(false)
        .finish(df)
        .map_err(|e| polars_err(path, e))?;
    let file = buffered
        .into_inner()
        .map_err(|e| io_err(path, e.into_error()))?;
    file.sync_all().map_err(|e| io_err(path, e))
}

/// Writes a file atomically: temporary file in the same folder, then rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), PipelineError> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(|e| io_err(dir, e))?;
    tmp.write_all(bytes).map_err(|e| io_err(path, e))?;
    tmp.as_file().sync_all().map_err(|e| io_err(path, e))?;
    set_public(tmp.path(), 0o644).map_err(|e| io_err(path, e))?;
    tmp.persist(path).map_err(|e| io_err(path, e.error))?;
    Ok(())
}

/// Gives a temporary file or folder the permissions of one made by `File::create` /
/// `create_dir` under a usual umask.
pub(crate) fn set_public(path: &Path, mode: u32) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode))
    }
    #[cfg(not(unix))]
    {
        let _ = (path, mode);
        Ok(())
    }
}

/// Builds `<out_dir>/<name>` by running `fill` on a fresh temporary folder inside `out_dir`
/// and renaming it into place; an existing folder is replaced only once the new one is
/// complete. On error nothing is left behind.
pub fn write_trial_dir(
    out_dir: &Path,
    name: &str,
    fill: impl FnOnce(&Path) -> Result<(), PipelineError>,
) -> Result<PathBuf, PipelineError> {
    // The name comes from file content (a sidecar's `trial_id`, an MCAP record, a run's
    // JSON): it must stay one component inside `out_dir`, for the rename and the
    // replace-and-delete below alike. Checked before anything is created.
    if let Some(problem) = peristalsis_ingest::names::path_component_problem(name) {
        return Err(PipelineError::Usage(format!(
            "{}: output folder name {name:?} {problem}; expected {}",
            out_dir.display(),
            peristalsis_ingest::names::NAME_RULE
        )));
    }
    let created_out = !out_dir.exists();
    std::fs::create_dir_all(out_dir).map_err(|e| io_err(out_dir, e))?;
    let cleanup_out = || {
        if created_out {
            let _ = std::fs::remove_dir(out_dir);
        }
    };
    let tmp = match tempfile::Builder::new()
        .prefix(&format!(".{name}.tmp"))
        .tempdir_in(out_dir)
    {
        Ok(t) => t,
        Err(e) => {
            cleanup_out();
            return Err(io_err(out_dir, e));
        }
    };
    if let Err(e) = fill(tmp.path()) {
        drop(tmp);
        cleanup_out();
        return Err(e);
    }
    let target = out_dir.join(name);
    // Temporary folders are private (0700); results are not.
    if let Err(e) = set_public(tmp.path(), 0o755) {
        drop(tmp);
        cleanup_out();
        return Err(io_err(&target, e));
    }
    let staged = tmp.keep();
    if target.exists() {
        let old = out_dir.join(format!(".{name}.old-{}", std::process::id()));
        std::fs::rename(&target, &old).map_err(|e| io_err(&target, e))?;
        std::fs::rename(&staged, &target).map_err(|e| io_err(&target, e))?;
        let _ = std::fs::remove_dir_all(&old);
    } else {
        std::fs::rename(&staged, &target).map_err(|e| io_err(&target, e))?;
    }
    Ok(target)
}

/// File name of every report.
pub const REPORT_FILE: &str = "report.html";

/// An error of the report renderer as an output error naming the report's path.
pub fn report_err(path: &Path, e: peristalsis_reports::ReportError) -> PipelineError {
    PipelineError::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}
