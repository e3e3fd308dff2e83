//! The batch's `report.html`: every trial, failures, distributions across trials.

use std::path::Path;

use peristalsis_reports::{BatchReport, BatchRow};

use crate::batch::SummaryRow;
use crate::error::PipelineError;
use crate::output::{REPORT_FILE, report_err};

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
