//! Stage 3, fit: the position fits of eq. 3-10 (every variant, clipped or not) and the
//! measured-strain fit (Fig. 34) on the derived tracks, and their results as table rows and
//! model curves.

use std::path::Path;

use peristalsis_ingest::LoadedTrial;
use peristalsis_models::RobotGeometry;
use peristalsis_models::derive::Derived;
use peristalsis_models::fit::{self, FitProblem, FitResult, MarkerSeries, Variant};
use peristalsis_reports::{Estimate, FitRow};

use crate::error::PipelineError;
use crate::record::FittedHeadCurve;
use crate::trial::{Analysis, AnalyzeOptions, MeasuredOutcome};

/// Fit variants in table order: the position fits, then the measured-strain fit.
pub const VARIANTS: [&str; 5] = ["slip", "strain", "both", "both_clip", "measured_strain"];

/// The per-variant fit columns of the comparison and batch summaries, in order; each
/// estimate with its standard error and 95 % interval.
pub const FIT_FIELDS: [&str; 14] = [
    "q_strain",
    "q_strain_se",
    "q_strain_ci95_low",
    "q_strain_ci95_high",
    "q_slip",
    "q_slip_se",
    "q_slip_ci95_low",
    "q_slip_ci95_high",
    "eps_floor",
    "eps_floor_se",
    "eps_floor_ci95_low",
    "eps_floor_ci95_high",
    "rmse_position_m",
    "rmse_velocity_mps",
];

/// The estimated parameter and its part of a [`FIT_FIELDS`] name, the part as
/// [`peristalsis_reports::Estimate::part`] names it: `q_slip` -> (`q_slip`, ``),
/// `q_slip_se` -> (`q_slip`, `se`), `q_slip_ci95_low` -> (`q_slip`, `ci95_low`); None for
/// the fields that are not estimates.
pub fn estimate_part(field: &str) -> Option<(&'static str, &str)> {
    ["q_strain", "q_slip", "eps_floor"]
        .into_iter()
        .find_map(|p| {
            let part = field.strip_prefix(p)?;
            let part = match part.strip_prefix('_') {
                Some(suffix @ ("se" | "ci95_low" | "ci95_high")) => suffix,
                None if part.is_empty() => part,
                _ => return None,
            };
            Some((p, part))
        })
}

/// The key of an estimate's part in `fit.json` (`value`, `std_error`, `ci95_low`,
/// `ci95_high`) for a part named as [`estimate_part`] names it.
pub fn fit_json_key(part: &str) -> &str {
    match part {
        "" => "value",
        "se" => "std_error",
        other => other,
    }
}

/// The actuator phase lag of each marker, rad: marker i sits at actuator
/// `marker_actuators[i]` of the sidecar, else at actuator i (an error if there are more
/// markers than actuators).
pub fn marker_phases(
    trial: &LoadedTrial,
    derived: &Derived,
    geometry: &RobotGeometry,
) -> Result<Vec<f64>, PipelineError> {
    let n_markers = derived.markers.len();
    let actuators: Vec<usize> = match &trial.meta.marker_actuators {
        Some(list) => list.clone(),
        None => {
            if n_markers > geometry.n_actuators {
                return Err(PipelineError::Analysis {
                    path: trial.source.clone(),
                    message: format!(
                        "{n_markers} markers but robot.n_actuators = {}: set `marker_actuators` in the sidecar",
                        geometry.n_actuators
                    ),
                });
            }
            (0..n_markers).collect()
        }
    };
    Ok(actuators
        .iter()
        .map(|&k| geometry.actuator_phase_rad(k))
        .collect())
}

/// The position fit's data: the fitted markers' positions and velocities with their phases.
pub fn fit_problem<'a>(
    derived: &'a Derived,
    geometry: RobotGeometry,
    marker_phase_rad: &[f64],
    fitted_markers: &[usize],
) -> FitProblem<'a> {
    FitProblem {
        geometry,
        time_s: &derived.time_s,
        markers: fitted_markers
            .iter()
            .map(|&m| MarkerSeries {
                phase_rad: marker_phase_rad[m],
                x_m: &derived.x_m[m],
                velocity_mps: &derived.marker_velocity_mps[m],
            })
            .collect(),
        cam_frequency_hz: derived.cycle.frequency_hz,
    }
}

/// Every position-fit variant of the options (eq. 3-10; `both_clip` starts the clipped
/// fit), in their order. A variant that does not converge is a result, not an error.
pub fn run_position_fits(
    problem: &FitProblem<'_>,
    options: &AnalyzeOptions,
    source: &Path,
) -> Result<Vec<FitResult>, PipelineError> {
    let mut fits = Vec::with_capacity(options.variants.len());
    for &variant in &options.variants {
        let result =
            fit::fit(problem, variant, &options.fit).map_err(|e| PipelineError::Analysis {
                path: source.to_path_buf(),
                message: format!("fit `{}`: {e}", variant.name()),
            })?;
        tracing::debug!(variant = variant.name(), status = ?result.status, "fitted");
        fits.push(result);
    }
    Ok(fits)
}

/// The measured-strain fit (Fig. 34): `Q_slip` from the markers' own strain and velocity.
pub fn fit_measured_strain(derived: &Derived, geometry: &RobotGeometry) -> MeasuredOutcome {
    let strain: Vec<&[f64]> = derived.marker_strain.iter().map(Vec::as_slice).collect();
    let velocity: Vec<&[f64]> = derived
        .marker_velocity_mps
        .iter()
        .map(Vec::as_slice)
        .collect();
    match fit::fit_measured_strain(
        geometry.wave_speed_mps(),
        &derived.time_s,
        derived.cycle.frequency_hz,
        &strain,
        &velocity,
    ) {
        Ok(m) => MeasuredOutcome::Fitted(m),
        Err(e) => MeasuredOutcome::Failed(e.to_string()),
    }
}

impl Analysis {
    /// Model head position and velocity of each converged variant, per frame.
    pub fn head_curves(&self) -> Vec<FittedHeadCurve> {
        let mut out = Vec::new();
        for fit in self.fits.iter().filter(|f| f.converged()) {
            let Ok(model) = fit.model(self.geometry) else {
                continue;
            };
            let phase = self.marker_phase_rad[0];
            let head_index = self
                .fitted_markers
                .iter()
                .position(|&m| m == 0)
                .unwrap_or(0);
            out.push(FittedHeadCurve {
                variant: fit.variant.name().to_string(),
                head_x_m: self
                    .derived
                    .time_s
                    .iter()
                    .map(|&t| fit.position_m(&model, head_index, phase, t))
                    .collect(),
                head_velocity_mps: self
                    .derived
                    .time_s
                    .iter()
                    .map(|&t| model.velocity_mps(phase, t))
                    .collect(),
            });
        }
        if let MeasuredOutcome::Fitted(m) = &self.measured {
            let v_wave = self.geometry.wave_speed_mps();
            let head_strain = &self.derived.marker_strain[0];
            out.push(FittedHeadCurve {
                variant: "measured_strain".into(),
                head_x_m: vec![f64::NAN; self.derived.n_frames()],
                head_velocity_mps: head_strain
                    .iter()
                    .map(|e| v_wave * (e - m.q_slip))
                    .collect(),
            });
        }
        out
    }

    /// Rows of the fit table.
    pub fn fit_rows(&self) -> Vec<FitRow> {
        let mut rows: Vec<FitRow> = self
            .fits
            .iter()
            .map(|f| {
                let est = |value: f64, se: Option<f64>, ci: Option<fit::Interval95>| {
                    Some(Estimate {
                        value,
                        std_error: se,
                        ci95: ci.map(|c| [c.low, c.high]),
                    })
                };
                let model_speed = f.model(self.geometry).ok().map(|m| m.mean_speed_mps());
                FitRow {
                    variant: f.variant.name().into(),
                    failure: match &f.status {
                        fit::FitStatus::Converged => None,
                        fit::FitStatus::NotConverged(r) | fit::FitStatus::Rejected(r) => {
                            Some(r.clone())
                        }
                    },
                    q_strain: (f.variant != Variant::Slip)
                        .then(|| {
                            est(
                                f.params.q_strain,
                                f.std_errors.q_strain,
                                f.intervals.q_strain,
                            )
                        })
                        .flatten(),
                    q_slip: (f.variant != Variant::Strain)
                        .then(|| est(f.params.q_slip, f.std_errors.q_slip, f.intervals.q_slip))
                        .flatten(),
                    eps_floor: f
                        .params
                        .eps_floor
                        .and_then(|v| est(v, f.std_errors.eps_floor, f.intervals.eps_floor)),
                    rmse_position_m: Some(f.rmse_position_m),
                    rmse_velocity_mps: f.rmse_velocity_mps,
                    r2_position: Some(f.r2_position),
                    r2_velocity: f.r2_velocity,
                    model_speed_mps: model_speed,
                    iterations: f.iterations,
                    stance: self.stance(f),
                }
            })
            .collect();
        rows.push(match &self.measured {
            MeasuredOutcome::Fitted(m) => FitRow {
                variant: "measured_strain".into(),
                failure: None,
                q_strain: None,
                q_slip: Some(Estimate {
                    value: m.q_slip,
                    std_error: Some(m.q_slip_se),
                    ci95: m.q_slip_ci95.map(|c| [c.low, c.high]),
                }),
                eps_floor: None,
                rmse_position_m: None,
                rmse_velocity_mps: m.rmse_velocity_mps,
                r2_position: None,
                r2_velocity: m.r2_velocity,
                model_speed_mps: None,
                iterations: 0,
                stance: None,
            },
            MeasuredOutcome::Failed(reason) => FitRow {
                variant: "measured_strain".into(),
                failure: Some(reason.clone()),
                q_strain: None,
                q_slip: None,
                eps_floor: None,
                rmse_position_m: None,
                rmse_velocity_mps: f64::NAN,
                r2_position: None,
                r2_velocity: f64::NAN,
                model_speed_mps: None,
                iterations: 0,
                stance: None,
            },
        });
        rows
    }
}
