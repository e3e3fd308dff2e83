//! `peristalsis open`: where a result folder's report and recordings are, and how to view
//! them.

use std::path::{Path, PathBuf};

use crate::error::PipelineError;

/// Runs `peristalsis open`.
pub fn run(dir: &Path) -> anyhow::Result<()> {
    out!("{}", open_text(dir)?);
    Ok(())
}

/// What `peristalsis open` prints: the report, the recordings and how to view them.
pub fn open_text(dir: &Path) -> Result<String, PipelineError> {
    if !dir.is_dir() {
        return Err(PipelineError::Usage(format!(
            "{}: not a folder; expected a result folder of analyze, batch, compare, simulate or controller run",
            dir.display()
        )));
    }
    let report = dir.join(crate::output::REPORT_FILE);
    let mut recordings: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| PipelineError::Usage(format!("{}: {e}", dir.display())))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "rrd"))
        .collect();
    recordings.sort();
    let nested = if recordings.is_empty() {
        // A batch folder: the recordings are one level down.
        std::fs::read_dir(dir)
            .map(|entries| {
                entries
                    .flatten()
                    .filter(|e| e.path().is_dir())
                    .filter(|e| {
                        std::fs::read_dir(e.path()).is_ok_and(|mut files| {
                            files.any(|f| {
                                f.is_ok_and(|f| f.path().extension().is_some_and(|x| x == "rrd"))
                            })
                        })
                    })
                    .count()
            })
            .unwrap_or(0)
    } else {
        0
    };
    if !report.is_file() && recordings.is_empty() && nested == 0 {
        return Err(PipelineError::Usage(format!(
            "{}: no report.html and no .rrd recording here; expected a result folder",
            dir.display()
        )));
    }
    let mut out = String::new();
    if report.is_file() {
        let abs = report.canonicalize().unwrap_or(report);
        out.push_str(&format!("report:    {}\n", abs.display()));
        out.push_str(&format!(
            "  open in a browser: xdg-open {}\n",
            abs.display()
        ));
    } else {
        out.push_str("report:    (none; written unless --no-report)\n");
    }
    for rrd in &recordings {
        let abs = rrd.canonicalize().unwrap_or_else(|_| rrd.clone());
        out.push_str(&format!("recording: {}\n", abs.display()));
        out.push_str(&format!("  view: rerun {}\n", abs.display()));
    }
    if nested > 0 {
        out.push_str(&format!(
            "recordings: {nested} trial folder(s) below with a .rrd each\n  view one: rerun {}/<trial>/<trial>.rrd\n",
            dir.display()
        ));
    }
    Ok(out)
}
