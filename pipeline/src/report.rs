//! The HTML reports of issue 6, assembled from pipeline results (the `reports` crate renders
//! them from plain data).

use std::path::Path;

use peristalsis_reports::{BatchReport, BatchRow, FittedCurve, TrialReport};

use crate::analyze::Analysis;
use crate::batch::SummaryRow;
use crate::error::PipelineError;

/// File name of every report.
pub const REPORT_FILE: &str = "report.html";

fn report_err(path: &Path, e: peristalsis_reports::ReportError) -> PipelineError {
    PipelineError::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// The data of a trial's report: metadata, tracks, strain and contact kymographs, head
/// position and velocity against every fitted variant (Fig. 32, 33, 36) and the
/// measured-strain prediction (Fig. 34).
pub fn trial_report(a: &Analysis) -> TrialReport {
    let d = &a.derived;
    let mut fitted = Vec::new();
    let mut measured = None;
    for curve in a.head_curves() {
        if curve.variant == "measured_strain" {
            measured = Some(curve.head_velocity_mps);
        } else {
            fitted.push(FittedCurve {
                variant: curve.variant,
                head_x_m: curve.head_x_m,
                head_velocity_mps: curve.head_velocity_mps,
            });
        }
    }
    TrialReport {
        summary: a.summary(),
        time_s: d.time_s.clone(),
        x_m: d.x_m.clone(),
        segment_strain: d.segment_strain.clone(),
        contact: d.contact.clone(),
        head_velocity_mps: d.head_velocity_mps().to_vec(),
        fitted,
        measured_strain_velocity_mps: measured,
        tracking: crate::tracking_qa::tracking_frames(&a.trial),
    }
}

/// Renders a trial's `report.html`; `path` names it in errors.
pub fn trial_html(a: &Analysis, path: &Path) -> Result<String, PipelineError> {
    peristalsis_reports::trial_html(&trial_report(a)).map_err(|e| report_err(path, e))
}

/// Renders a batch's `report.html`: every trial (ok ones linked to their own report),
/// failures with their errors, and distributions across trials. `out` is the batch output
/// folder (links are relative to it).
pub fn batch_html(title: &str, rows: &[SummaryRow], out: &Path) -> Result<String, PipelineError> {
    let rows = rows
        .iter()
        .map(|r| BatchRow {
            report_href: (r.status == "ok" && out.join(&r.id).join(REPORT_FILE).is_file())
                .then(|| format!("{}/{REPORT_FILE}", r.id)),
            summary: r.clone(),
        })
        .collect();
    peristalsis_reports::batch_html(&BatchReport {
        title: title.to_owned(),
        rows,
    })
    .map_err(|e| report_err(&out.join(REPORT_FILE), e))
}
