//! A trial's `report.html`, assembled from its analysis (the `reports` crate renders it
//! from plain data).

use std::path::Path;

use peristalsis_reports::{FittedCurve, TrialReport};

use crate::error::PipelineError;
use crate::output::report_err;
use crate::trial::Analysis;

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
        tracking: crate::trial::tracking::tracking_frames(&a.trial),
        gait_bars: Some(a.gait_bars()),
    }
}

/// Renders a trial's `report.html`; `path` names it in errors.
pub fn trial_html(a: &Analysis, path: &Path) -> Result<String, PipelineError> {
    peristalsis_reports::trial_html(&trial_report(a)).map_err(|e| report_err(path, e))
}
