//! The batch summary: one row per trial (`summary.{parquet,csv,md}`), and merging the
//! summaries of shards.

use crate::batch::MANIFEST;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use super::{Manifest, SummaryRow, TrialInput};
use crate::error::PipelineError;
use crate::output::{self, write_atomic};
use crate::trial::Analysis;
use crate::trial::fit::{FIT_FIELDS, VARIANTS, estimate_part, fit_json_key};
use crate::trial::gait::gait_frame_columns;

/// The summary row of a trial that failed with `error`.
pub(crate) fn failed_row(input: &TrialInput, error: String) -> SummaryRow {
    SummaryRow {
        id: input.key.clone(),
        source: input.export.display().to_string(),
        status: "failed".into(),
        error: Some(error),
        ..SummaryRow::default()
    }
}

/// The summary row of an analyzed trial.
pub(crate) fn analysis_row(id: &str, a: &Analysis) -> SummaryRow {
    let json = a.fit_json();
    let mut fits = BTreeMap::new();
    if let Some(variants) = json["variants"].as_object() {
        for (name, v) in variants {
            let get = |k: &str, f: &str| {
                v.get(k)
                    .and_then(|x| x.get(f))
                    .and_then(serde_json::Value::as_f64)
            };
            let cols = FIT_FIELDS
                .iter()
                .map(|&field| {
                    let value = match estimate_part(field) {
                        Some((parameter, part)) => get(parameter, fit_json_key(part)),
                        None => v.get(field).and_then(serde_json::Value::as_f64),
                    };
                    (field.to_string(), value)
                })
                .collect();
            fits.insert(name.clone(), cols);
        }
    }
    let d = &a.derived;
    let fin = |v: f64| v.is_finite().then_some(v);
    SummaryRow {
        id: id.to_string(),
        source: a.trial.source.display().to_string(),
        status: "ok".into(),
        error: None,
        frames: Some(d.n_frames() as u64),
        duration_s: fin(
            d.time_s.last().copied().unwrap_or(0.0) - d.time_s.first().copied().unwrap_or(0.0)
        ),
        speed_mps: fin(d.speed.mean_speed_mps),
        body_lengths_per_min: fin(d.speed.body_lengths_per_min),
        efficiency: fin(d.speed.efficiency),
        fits,
        gait: crate::trial::gait::gait_columns_from_json(&a.gait_json()),
        warnings: a.warnings().join("; "),
    }
}

/// The summary table: one row per trial.
pub fn summary_frame(rows: &[SummaryRow]) -> PolarsResult<DataFrame> {
    let n = rows.len();
    let s = |f: &dyn Fn(&SummaryRow) -> Option<String>| rows.iter().map(f).collect::<Vec<_>>();
    let mut columns = vec![
        Column::new("id".into(), s(&|r| Some(r.id.clone()))),
        Column::new("source".into(), s(&|r| Some(r.source.clone()))),
        Column::new("status".into(), s(&|r| Some(r.status.clone()))),
        Column::new("error".into(), s(&|r| r.error.clone())),
        Column::new(
            "frames".into(),
            rows.iter().map(|r| r.frames).collect::<Vec<_>>(),
        ),
        Column::new(
            "duration_s".into(),
            rows.iter().map(|r| r.duration_s).collect::<Vec<_>>(),
        ),
        Column::new(
            "speed_mps".into(),
            rows.iter().map(|r| r.speed_mps).collect::<Vec<_>>(),
        ),
        Column::new(
            "body_lengths_per_min".into(),
            rows.iter()
                .map(|r| r.body_lengths_per_min)
                .collect::<Vec<_>>(),
        ),
        Column::new(
            "efficiency".into(),
            rows.iter().map(|r| r.efficiency).collect::<Vec<_>>(),
        ),
    ];
    for v in VARIANTS {
        for f in FIT_FIELDS {
            let values: Vec<Option<f64>> = rows
                .iter()
                .map(|r| r.fits.get(v).and_then(|m| m.get(f)).copied().flatten())
                .collect();
            if values.iter().any(Option::is_some) {
                columns.push(Column::new(format!("{v}_{f}").into(), values));
            }
        }
    }
    columns.extend(gait_columns(rows));
    columns.push(Column::new(
        "warnings".into(),
        s(&|r| Some(r.warnings.clone())),
    ));
    DataFrame::new(n, columns)
}

/// The trial-level gait columns ([`crate::trial::gait::GAIT_COLUMNS`]), always present so that summaries of
/// different batches share them (null where a trial has no value).
fn gait_columns(rows: &[SummaryRow]) -> Vec<Column> {
    gait_frame_columns(&rows.iter().map(|r| &r.gait).collect::<Vec<_>>())
}

/// Writes `summary.parquet`, `summary.csv` and `summary.md` atomically.
pub fn write_summary(out: &Path, rows: &[SummaryRow]) -> Result<(), PipelineError> {
    let mut df = summary_frame(rows).map_err(|e| output::polars_err(out, e))?;
    let mut parquet = Vec::new();
    ParquetWriter::new(&mut parquet)
        .finish(&mut df)
        .map_err(|e| output::polars_err(out, e))?;
    write_atomic(&out.join("summary.parquet"), &parquet)?;
    let mut csv = Vec::new();
    CsvWriter::new(&mut csv)
        .finish(&mut df)
        .map_err(|e| output::polars_err(out, e))?;
    write_atomic(&out.join("summary.csv"), &csv)?;
    write_atomic(&out.join("summary.md"), summary_markdown(rows).as_bytes())
}

fn summary_markdown(rows: &[SummaryRow]) -> String {
    let fmt = |v: Option<f64>, d: usize| v.map_or("-".to_string(), |v| format!("{v:.d$}"));
    let mut out = String::from("# Batch summary\n\n");
    let failed = rows.iter().filter(|r| r.status == "failed").count();
    out.push_str(&format!(
        "{} trials, {} ok, {} failed.\n\n",
        rows.len(),
        rows.len() - failed,
        failed
    ));
    out.push_str(
        "Q values are `value [95 % interval]` (the interval holds under autocorrelated \
         tracking noise; standard errors, which do not, are in summary.csv).\n\n",
    );
    out.push_str("| id | status | frames | duration (s) | speed (m/min) | Q_strain (both_clip) | Q_slip (both_clip) | eps_floor | RMSE x (mm) | efficiency | warnings |\n");
    out.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let clip = |k: &str| {
            r.fits
                .get("both_clip")
                .and_then(|m| m.get(k))
                .copied()
                .flatten()
        };
        let estimate = |k: &str| match (
            clip(k),
            clip(&format!("{k}_ci95_low")),
            clip(&format!("{k}_ci95_high")),
        ) {
            (Some(v), Some(lo), Some(hi)) => format!("{v:.4} [{lo:.4}, {hi:.4}]"),
            (v, _, _) => fmt(v, 4),
        };
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.id,
            r.status,
            r.frames.map_or("-".into(), |f| f.to_string()),
            fmt(r.duration_s, 2),
            fmt(r.speed_mps.map(|v| v * 60.0), 3),
            estimate("q_strain"),
            estimate("q_slip"),
            estimate("eps_floor"),
            fmt(clip("rmse_position_m").map(|v| v * 1e3), 3),
            fmt(r.efficiency, 3),
            r.warnings.replace('|', "/"),
        ));
    }
    if failed > 0 {
        out.push_str("\n## Failures\n\n");
        for r in rows.iter().filter(|r| r.status == "failed") {
            out.push_str(&format!(
                "- `{}`: {}\n",
                r.id,
                r.error.clone().unwrap_or_default().replace('\n', " ")
            ));
        }
    }
    out
}

/// `peristalsis summary merge`: the union of the manifests of shard outputs, written as
/// one summary to `out`. Equal to the summary of an unsharded run.
pub fn merge_summaries(dirs: &[PathBuf], out: &Path) -> Result<Vec<SummaryRow>, PipelineError> {
    let mut rows: BTreeMap<String, SummaryRow> = BTreeMap::new();
    for dir in dirs {
        let manifest = Manifest::load(dir)?;
        if manifest.trials.is_empty() {
            return Err(PipelineError::Usage(format!(
                "{}: no {MANIFEST} with trials",
                dir.display()
            )));
        }
        for (key, entry) in manifest.trials {
            if rows.insert(key.clone(), entry.row).is_some() {
                return Err(PipelineError::Usage(format!(
                    "trial `{key}` appears in more than one shard ({})",
                    dir.display()
                )));
            }
        }
    }
    std::fs::create_dir_all(out).map_err(|e| PipelineError::Output {
        path: out.to_path_buf(),
        message: e.to_string(),
    })?;
    let rows: Vec<SummaryRow> = rows.into_values().collect();
    write_summary(out, &rows)?;
    // Trial reports stay in the shard folders, so the merged report has no links.
    let html = crate::batch::report::batch_html("Merged batch summary", &rows, out)?;
    write_atomic(&out.join(crate::output::REPORT_FILE), html.as_bytes())?;
    Ok(rows)
}
