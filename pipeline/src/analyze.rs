//! The `analyze` job: ingest, derive, fit, record, report — for one trial.

use std::path::{Path, PathBuf};

use peristalsis_ingest::LoadedTrial;
use peristalsis_models::RobotGeometry;
use peristalsis_models::fit::{
    self, FitOptions, FitProblem, FitResult, MarkerSeries, MeasuredStrainFit, Variant,
};
use peristalsis_reports::{Estimate, FitRow, Stance, ThesisReference, TrialSummary};
use serde_json::{Value, json};

use crate::derive::{self, DeriveOptions, Derived, RestLengthSource, geometry_from_meta};
use crate::error::PipelineError;
use crate::output;
use crate::record::{self, FittedHeadCurve, RecordingInput};

/// Which markers the position fit uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FitMarkers {
    /// All markers jointly (default).
    #[default]
    All,
    /// The head marker alone.
    Head,
}

/// Settings of one analysis.
#[derive(Debug, Clone)]
pub struct AnalyzeOptions {
    /// Derive settings.
    pub derive: DeriveOptions,
    /// Position-fit variants to run (the measured-strain fit always runs).
    pub variants: Vec<Variant>,
    /// Markers entering the position fit.
    pub fit_markers: FitMarkers,
    /// Solver settings.
    pub fit: FitOptions,
    /// Write the `.rrd` recording.
    pub write_rrd: bool,
    /// Write the HTML report (`report.html`).
    pub write_report: bool,
}

impl Default for AnalyzeOptions {
    fn default() -> Self {
        Self {
            derive: DeriveOptions::default(),
            variants: Variant::ALL.to_vec(),
            fit_markers: FitMarkers::All,
            fit: FitOptions::default(),
            write_rrd: true,
            write_report: true,
        }
    }
}

/// Result of the measured-strain mode.
#[derive(Debug, Clone)]
pub enum MeasuredOutcome {
    /// Fitted.
    Fitted(MeasuredStrainFit),
    /// Could not be fitted, with the reason.
    Failed(String),
}

/// A complete analysis of one trial.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// The ingested trial.
    pub trial: LoadedTrial,
    /// Derived quantities.
    pub derived: Derived,
    /// Geometry at the cycle frequency used.
    pub geometry: RobotGeometry,
    /// Actuator phase lag of each marker, rad.
    pub marker_phase_rad: Vec<f64>,
    /// Position-fit results, in the order of `AnalyzeOptions::variants`.
    pub fits: Vec<FitResult>,
    /// Measured-strain fit (Fig. 34).
    pub measured: MeasuredOutcome,
    /// Indices of the markers in the position fit.
    pub fitted_markers: Vec<usize>,
}

/// Runs ingest, derive and the fits in memory.
pub fn analyze(
    export: &Path,
    meta: Option<&Path>,
    options: &AnalyzeOptions,
) -> Result<Analysis, PipelineError> {
    let trial = peristalsis_ingest::load_trial(export, meta)?;
    analyze_loaded(trial, options)
}

/// Runs derive and the fits on an already loaded trial.
pub fn analyze_loaded(
    trial: LoadedTrial,
    options: &AnalyzeOptions,
) -> Result<Analysis, PipelineError> {
    let source = trial.source.clone();
    let derived = derive::derive(&trial.tracks, &trial.meta, &options.derive).map_err(|e| {
        PipelineError::Analysis {
            path: source.clone(),
            message: e.to_string(),
        }
    })?;
    let geometry = geometry_from_meta(&trial.meta, derived.cycle.frequency_hz);
    let n_markers = derived.markers.len();
    let actuators: Vec<usize> = match &trial.meta.marker_actuators {
        Some(list) => list.clone(),
        None => {
            if n_markers > geometry.n_actuators {
                return Err(PipelineError::Analysis {
                    path: source,
                    message: format!(
                        "{n_markers} markers but robot.n_actuators = {}: set `marker_actuators` in the sidecar",
                        geometry.n_actuators
                    ),
                });
            }
            (0..n_markers).collect()
        }
    };
    let marker_phase_rad: Vec<f64> = actuators
        .iter()
        .map(|&k| geometry.actuator_phase_rad(k))
        .collect();
    let fitted_markers: Vec<usize> = match options.fit_markers {
        FitMarkers::All => (0..n_markers).collect(),
        FitMarkers::Head => vec![0],
    };
    let problem = FitProblem {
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
    };
    let mut fits = Vec::with_capacity(options.variants.len());
    for &variant in &options.variants {
        let result =
            fit::fit(&problem, variant, &options.fit).map_err(|e| PipelineError::Analysis {
                path: source.clone(),
                message: format!("fit `{}`: {e}", variant.name()),
            })?;
        tracing::debug!(variant = variant.name(), status = ?result.status, "fitted");
        fits.push(result);
    }
    let strain: Vec<&[f64]> = derived.marker_strain.iter().map(Vec::as_slice).collect();
    let velocity: Vec<&[f64]> = derived
        .marker_velocity_mps
        .iter()
        .map(Vec::as_slice)
        .collect();
    let measured = match fit::fit_measured_strain(
        geometry.wave_speed_mps(),
        &derived.time_s,
        derived.cycle.frequency_hz,
        &strain,
        &velocity,
    ) {
        Ok(m) => MeasuredOutcome::Fitted(m),
        Err(e) => MeasuredOutcome::Failed(e.to_string()),
    };
    Ok(Analysis {
        trial,
        derived,
        geometry,
        marker_phase_rad,
        fits,
        measured,
        fitted_markers,
    })
}

impl Analysis {
    /// For a converged clipped fit: the velocity of a foot at the clipping plane,
    /// `V_wave Q_strain (eps_floor - Q_slip)` (m/s), and the net slip `Q_slip - eps_floor`.
    pub fn stance(&self, f: &fit::FitResult) -> Option<Stance> {
        let floor = f.params.eps_floor.filter(|_| f.converged())?;
        let v_wave = self.geometry.wavelength_m() * f.params.cam_frequency_hz;
        Some(Stance {
            velocity_mps: v_wave * f.params.q_strain * (floor - f.params.q_slip),
            net_slip: f.params.q_slip - floor,
        })
    }

    /// Trial id.
    pub fn trial_id(&self) -> &str {
        &self.trial.tracks.trial
    }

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

    /// All warnings: ingest, derive, fits.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = self.trial.warnings.clone();
        w.extend(self.derived.warnings.iter().cloned());
        for f in &self.fits {
            match &f.status {
                fit::FitStatus::NotConverged(reason) => w.push(format!(
                    "fit `{}` did not converge: {reason}",
                    f.variant.name()
                )),
                fit::FitStatus::Rejected(reason) => w.push(format!(
                    "fit `{}` converged to a result that is not physical, so it is not \
                     reported: {reason}",
                    f.variant.name()
                )),
                fit::FitStatus::Converged => {}
            }
        }
        w
    }

    /// `fit.json`: one record per variant under its stable name.
    pub fn fit_json(&self) -> Value {
        let num = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
        // Every fitted parameter: the value, its independent-residual standard error and the
        // autocorrelation-robust 95 % interval (null where there is none).
        let est = |v: f64, se: Option<f64>, ci: Option<fit::Interval95>| {
            json!({
                "value": num(v),
                "std_error": se.map(num),
                "ci95_low": ci.map(|c| num(c.low)),
                "ci95_high": ci.map(|c| num(c.high)),
            })
        };
        let interval_method = |blocks: usize| {
            json!({
                "method": "HAC sandwich over cam-cycle blocks (batch means), Student t with blocks - 1 degrees of freedom",
                "blocks": blocks,
            })
        };
        let mut variants = serde_json::Map::new();
        for f in &self.fits {
            let record = match &f.status {
                fit::FitStatus::NotConverged(reason) => json!({
                    "status": "not_converged",
                    "reason": reason,
                    "iterations": f.iterations,
                    "evaluations": f.evaluations,
                }),
                fit::FitStatus::Rejected(reason) => json!({
                    "status": "rejected",
                    "reason": reason,
                    "iterations": f.iterations,
                    "evaluations": f.evaluations,
                }),
                fit::FitStatus::Converged => {
                    let model_speed = f
                        .model(self.geometry)
                        .map(|m| m.mean_speed_mps())
                        .unwrap_or(f64::NAN);
                    json!({
                        "status": "converged",
                        "q_strain": est(f.params.q_strain, f.std_errors.q_strain, f.intervals.q_strain),
                        "q_slip": est(f.params.q_slip, f.std_errors.q_slip, f.intervals.q_slip),
                        "q_strain_fixed": f.variant == Variant::Slip,
                        "q_slip_fixed": f.variant == Variant::Strain,
                        "eps_floor": f.params.eps_floor.map(|v| est(v, f.std_errors.eps_floor, f.intervals.eps_floor)),
                        "cam_phase_rad": est(f.params.cam_phase_rad, f.std_errors.cam_phase_rad, f.intervals.cam_phase_rad),
                        "cam_frequency_hz": est(f.params.cam_frequency_hz, f.std_errors.cam_frequency_hz, f.intervals.cam_frequency_hz),
                        "interval": interval_method(f.interval_blocks),
                        "wave_speed_mps": num(self.geometry.wavelength_m() * f.params.cam_frequency_hz),
                        "model_mean_speed_mps": num(model_speed),
                        "offsets_m": f.offsets_m.iter().map(|&o| num(o)).collect::<Vec<_>>(),
                        "rmse_position_m": num(f.rmse_position_m),
                        "rmse_velocity_mps": num(f.rmse_velocity_mps),
                        "r2_position": num(f.r2_position),
                        "r2_velocity": num(f.r2_velocity),
                        // Clipped fits: what the plane does to a foot at it (README, Fit).
                        "stance_velocity_mps": self.stance(f).map(|s| num(s.velocity_mps)),
                        "net_slip": self.stance(f).map(|s| num(s.net_slip)),
                        "iterations": f.iterations,
                        "evaluations": f.evaluations,
                        "n_samples": f.n_samples,
                    })
                }
            };
            variants.insert(f.variant.name().into(), record);
        }
        variants.insert(
            "measured_strain".into(),
            match &self.measured {
                MeasuredOutcome::Fitted(m) => json!({
                    "status": "converged",
                    "q_slip": est(m.q_slip, Some(m.q_slip_se), m.q_slip_ci95),
                    "interval": interval_method(m.blocks),
                    "wave_speed_mps": num(self.geometry.wave_speed_mps()),
                    "rmse_velocity_mps": num(m.rmse_velocity_mps),
                    "r2_velocity": num(m.r2_velocity),
                    "iterations": 0,
                    "n_samples": m.n_samples,
                }),
                MeasuredOutcome::Failed(reason) => {
                    json!({ "status": "not_converged", "reason": reason })
                }
            },
        );
        json!({
            "trial": self.trial_id(),
            "source": self.trial.source.display().to_string(),
            "source_format": self.trial.format.name(),
            "salvaged": self.trial.salvaged,
            "fit_markers": self.fitted_markers.iter().map(|&m| self.derived.markers[m].clone()).collect::<Vec<_>>(),
            // Strain (eq. 3-1) and the wave speed of the measured-strain fit (eq. 3-5) use
            // this one reference length; the data's estimate is the check beside it.
            "segment_rest_length": {
                "source": self.derived.rest_length_source,
                "value_m": self.derived.segment_rest_length_m,
                "estimated_m": self.derived.estimated_rest_length_m,
            },
            "solver": "variable projection: closed-form Q_strain, Q_strain*Q_slip and offsets; cam-phase/floor grid scan then argmin Nelder-Mead multi-start over cam phase, cam frequency and eps_floor",
            "variants": Value::Object(variants),
        })
    }

    /// `derived.json`: the per-trial measures of the derive stage (speed, stride and
    /// efficiency of eq. 2-1/2-2, cycle estimate, slip and contact fractions), which
    /// `compare` reads back.
    pub fn derived_json(&self) -> Value {
        let d = &self.derived;
        let num = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
        json!({
            "trial": self.trial_id(),
            "n_frames": d.n_frames(),
            "duration_s": num(d.time_s.last().copied().unwrap_or(f64::NAN)
                - d.time_s.first().copied().unwrap_or(f64::NAN)),
            "markers": d.markers,
            // What loading removed: markers never tracked, glitched samples (issue 13), and
            // samples below the tracker-confidence cut-off (issue 15).
            "untracked_markers": self.trial.untracked_markers,
            "low_confidence": {
                "min_confidence": self.trial.meta.min_confidence(),
                "per_marker": self.trial.low_confidence.iter()
                    .map(|(m, n)| json!({ "marker": m, "samples": n }))
                    .collect::<Vec<_>>(),
            },
            "glitches": {
                "samples": self.trial.screening.samples,
                "per_marker": self.trial.screening.per_marker.iter()
                    .map(|(m, n)| json!({ "marker": m, "samples": n }))
                    .collect::<Vec<_>>(),
                "worst": self.trial.screening.worst.as_ref().map(|w| json!({
                    "marker": w.marker,
                    "row": w.row,
                    "time_s": self.trial.tracks.time_s.get(w.row).copied().map(num),
                    "jump_m": num(w.deviation_m),
                })),
                "swaps": self.trial.screening.swaps.iter()
                    .map(|s| json!({ "markers": [s.markers.0, s.markers.1], "frames": s.frames }))
                    .collect::<Vec<_>>(),
            },
            "speed": {
                "mean_speed_mps": num(d.speed.mean_speed_mps),
                "mean_speed_m_per_min": num(d.speed.mean_speed_m_per_min),
                "body_length_m": num(d.speed.body_length_m),
                "body_lengths_per_min": num(d.speed.body_lengths_per_min),
                "cycle_time_s": num(d.speed.cycle_time_s),
                "stride_length_m": num(d.speed.stride_length_m),
                "predicted_stride_m": num(d.speed.predicted_stride_m),
                "efficiency": num(d.speed.efficiency),
            },
            "cycle_frequency_hz": num(d.cycle.frequency_hz),
            "slip_fraction": num(d.slip_fraction),
            "contact_fraction": d.contact_fraction.iter().map(|&c| num(c)).collect::<Vec<_>>(),
            "mean_phase_lag_rad": num(d.mean_phase_lag_rad),
        })
    }

    /// The thesis results this analysis stands beside: the simulations of ch. 10.1 for a
    /// simulated run, none for a controller run, else the second prototype.
    pub fn thesis_reference(&self) -> ThesisReference {
        match &self.trial.format {
            peristalsis_ingest::SourceFormat::Generated { generator }
                if generator == "simulation" =>
            {
                ThesisReference::Simulation {
                    n_waves: self.trial.meta.robot.n_waves,
                }
            }
            peristalsis_ingest::SourceFormat::Generated { generator }
                if generator == "controller" =>
            {
                ThesisReference::None
            }
            _ => ThesisReference::SecondPrototype,
        }
    }

    /// Per-marker tracker confidence (scores as read, before the cut-off) and the samples
    /// the cut-off removed; `None` for formats without scores.
    fn confidence_summary(&self) -> Option<peristalsis_reports::ConfidenceSummary> {
        let tracks = &self.trial.tracks;
        let scores = tracks.confidence.as_ref()?;
        let markers = tracks
            .markers
            .iter()
            .zip(scores)
            .map(|(marker, column)| {
                let values: Vec<f64> = column.iter().flatten().copied().collect();
                let scored = values.len();
                peristalsis_reports::MarkerConfidence {
                    marker: marker.clone(),
                    scored,
                    mean: (scored > 0).then(|| values.iter().sum::<f64>() / scored as f64),
                    min: values.iter().copied().reduce(f64::min),
                    below_cut: self
                        .trial
                        .low_confidence
                        .iter()
                        .find(|(m, _)| m == marker)
                        .map_or(0, |(_, n)| *n),
                }
            })
            .collect();
        Some(peristalsis_reports::ConfidenceSummary {
            min_confidence: self.trial.meta.min_confidence(),
            markers,
        })
    }

    /// The Markdown summary.
    pub fn summary(&self) -> TrialSummary {
        let d = &self.derived;
        let meta = &self.trial.meta;
        let mut metadata = vec![
            (
                "sidecar".into(),
                self.trial
                    .meta_source
                    .as_ref()
                    .map_or("none (Table 1 defaults)".into(), |p| {
                        p.display().to_string()
                    }),
            ),
            format_line(&self.trial.format),
            (
                "rest length of actuated section".into(),
                format!("{} m", meta.robot.rest_length_m),
            ),
            (
                "actuators / waves".into(),
                format!("{} / {}", meta.robot.n_actuators, meta.robot.n_waves),
            ),
            (
                "outer diameter".into(),
                format!("{} m", meta.robot.outer_diameter_m),
            ),
            (
                "braid start angle".into(),
                format!("{} deg", meta.robot.braid_start_angle_deg),
            ),
            (
                "cam radius / crank arm".into(),
                format!(
                    "{} m / {} m",
                    meta.robot.cam_radius_m, meta.robot.crank_arm_m
                ),
            ),
            ("motor".into(), format!("{} rpm", meta.robot.motor_rpm)),
            (
                "wave speed (undeformed)".into(),
                format!("{:.4} m/s", self.geometry.wave_speed_mps()),
            ),
            (
                "velocity smoothing".into(),
                format!(
                    "Savitzky-Golay, quadratic, {} samples",
                    d.savgol_window_samples
                ),
            ),
        ];
        for g in &d.gaps {
            if g.interpolated_samples > 0 || g.excluded_samples > 0 {
                metadata.push((
                    format!("gaps `{}`", g.marker),
                    format!(
                        "{} interpolated, {} excluded samples",
                        g.interpolated_samples, g.excluded_samples
                    ),
                ));
            }
        }
        let cycle_note = match d.cycle.spectral_frequency_hz {
            Some(_) => format!(
                "strain spectrum; sidecar {:.1} rpm = {:.3} Hz, mismatch {:+.1} %",
                meta.robot.motor_rpm,
                d.cycle.sidecar_frequency_hz,
                d.cycle.relative_mismatch.unwrap_or(0.0) * 100.0
            ),
            None => "sidecar rpm (no clear spectral peak)".into(),
        };
        let range = |v: &[f64]| {
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if (hi - lo).abs() < 5e-5 {
                format!("{lo:.4} m")
            } else {
                format!("{lo:.4} to {hi:.4} m")
            }
        };
        let estimate = format!(
            "the data's {:.0}th percentile of observed length: {}",
            100.0 * DeriveOptions::default().rest_length_quantile,
            range(&d.estimated_rest_length_m)
        );
        let rest_length_note = match d.rest_length_source {
            RestLengthSource::Sidecar => format!(
                "{} from the sidecar ({estimate})",
                range(&d.segment_rest_length_m)
            ),
            RestLengthSource::Design => format!(
                "{}, the design spacing rest_length_m / n_actuators ({estimate})",
                range(&d.segment_rest_length_m)
            ),
        };
        TrialSummary {
            trial_id: self.trial_id().into(),
            source: self.trial.source.display().to_string(),
            metadata,
            warnings: self.warnings(),
            n_frames: d.n_frames(),
            duration_s: d.time_s.last().copied().unwrap_or(0.0)
                - d.time_s.first().copied().unwrap_or(0.0),
            markers: d.markers.clone(),
            mean_speed_mps: d.speed.mean_speed_mps,
            body_length_m: d.speed.body_length_m,
            body_lengths_per_min: d.speed.body_lengths_per_min,
            cycle_frequency_hz: d.cycle.frequency_hz,
            cycle_note,
            cycle_time_s: d.speed.cycle_time_s,
            stride_length_m: d.speed.stride_length_m,
            predicted_stride_m: d.speed.predicted_stride_m,
            efficiency: d.speed.efficiency,
            phase_lag_deg: (
                d.mean_phase_lag_rad.to_degrees(),
                (std::f64::consts::TAU * meta.robot.n_waves as f64 / meta.robot.n_actuators as f64)
                    .to_degrees(),
            ),
            slip_fraction: d.slip_fraction,
            rest_length_note,
            fits: self.fit_rows(),
            reference: self.thesis_reference(),
            confidence: self.confidence_summary(),
            tracking: crate::tracking_qa::tracking_summary(&self.trial),
        }
    }

    /// Writes the Rerun recording of this analysis to `path` (atomically).
    pub fn write_recording(&self, path: &Path) -> Result<(), PipelineError> {
        self.write_recording_with(path, |_| Ok(()))
    }

    /// As [`write_recording`](Self::write_recording), with `extra` logging more entities
    /// into the same recording (`simulate` adds the simulated body under `/sim`).
    pub fn write_recording_with(
        &self,
        path: &Path,
        extra: impl FnOnce(&re_sdk::RecordingStream) -> Result<(), record::RecordError>,
    ) -> Result<(), PipelineError> {
        let d = &self.derived;
        let curves = self.head_curves();
        // One summary serves both text documents (it holds the fit rows too).
        let summary = self.summary();
        let fit_md = peristalsis_reports::fit_table_markdown(&summary.fits, summary.reference);
        let metadata_md = metadata_markdown(&summary);
        let input = RecordingInput {
            trial_id: self.trial_id(),
            time_s: &d.time_s,
            frame: &d.frame,
            markers: &d.markers,
            x_m: &d.x_m,
            y_m: &d.y_m,
            segment_strain: &d.segment_strain,
            marker_velocity_mps: &d.marker_velocity_mps,
            contact: &d.contact,
            head_x_m: d.head_x_m(),
            head_velocity_mps: d.head_velocity_mps(),
            fitted: &curves,
            fit_table_markdown: &fit_md,
            metadata_markdown: &metadata_md,
            video: record::VideoLayer::of_trial(&self.trial),
        };
        record::write_rrd_with(path, &input, extra).map_err(|e| PipelineError::Output {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// Writes `<out>/<trial>/{tracks.parquet, derived.parquet, fit.json, derived.json, summary.md,
    /// <trial>.rrd}`
    /// atomically: everything goes to a temporary folder that replaces the old one at the end.
    pub fn write(
        &self,
        out_dir: &Path,
        options: &AnalyzeOptions,
    ) -> Result<PathBuf, PipelineError> {
        self.write_with(out_dir, options, |_| Ok(()))
    }

    /// As [`write`](Self::write), with `extra` adding files to the trial folder before it is
    /// renamed into place.
    pub fn write_with(
        &self,
        out_dir: &Path,
        options: &AnalyzeOptions,
        extra: impl FnOnce(&Path) -> Result<(), PipelineError>,
    ) -> Result<PathBuf, PipelineError> {
        let trial_id = self.trial_id().to_string();
        let summary_md = peristalsis_reports::trial_markdown(&self.summary());
        output::write_trial_dir(out_dir, &trial_id, |dir| {
            let mut tracks = self
                .trial
                .tracks
                .to_dataframe()
                .map_err(|e| output::polars_err(dir, e))?;
            output::write_parquet(&dir.join("tracks.parquet"), &mut tracks)?;
            let mut derived =
                output::derived_frame(self).map_err(|e| output::polars_err(dir, e))?;
            output::write_parquet(&dir.join("derived.parquet"), &mut derived)?;
            let json = serde_json::to_string_pretty(&self.fit_json()).map_err(|e| {
                PipelineError::Output {
                    path: dir.join("fit.json"),
                    message: e.to_string(),
                }
            })?;
            output::write_file(&dir.join("fit.json"), json.as_bytes())?;
            let json = serde_json::to_string_pretty(&self.derived_json()).map_err(|e| {
                PipelineError::Output {
                    path: dir.join("derived.json"),
                    message: e.to_string(),
                }
            })?;
            output::write_file(&dir.join("derived.json"), json.as_bytes())?;
            output::write_file(&dir.join("summary.md"), summary_md.as_bytes())?;
            if options.write_rrd {
                self.write_recording(&dir.join(format!("{trial_id}.rrd")))?;
            }
            if options.write_report {
                let path = dir.join(crate::report::REPORT_FILE);
                let html = crate::report::trial_html(self, &path)?;
                output::write_file(&path, html.as_bytes())?;
            }
            extra(dir)?;
            Ok(())
        })
    }
}

fn metadata_markdown(s: &TrialSummary) -> String {
    let mut out = format!("# {}\n\n", s.trial_id);
    for (k, v) in &s.metadata {
        out.push_str(&format!("- **{k}**: {v}\n"));
    }
    out.push_str("\n## Warnings\n\n");
    for w in &s.warnings {
        out.push_str(&format!("- {w}\n"));
    }
    if s.warnings.is_empty() {
        out.push_str("None.\n");
    }
    out
}

/// The summary's line on the export format: the CSV dialect, or the MCAP layout.
fn format_line(format: &peristalsis_ingest::SourceFormat) -> (String, String) {
    match format {
        peristalsis_ingest::SourceFormat::WinAnalyze(d) => (
            "dialect".into(),
            format!(
                "separator {:?}, decimal {}, unit {}, {}{}{}",
                d.separator,
                if d.decimal_comma { "comma" } else { "point" },
                d.unit.map_or("per column".to_string(), |u| u.to_string()),
                d.line_ending.as_str(),
                if d.bom { ", BOM" } else { "" },
                if d.unit_row { ", unit row" } else { "" },
            ),
        ),
        peristalsis_ingest::SourceFormat::Generated { generator } => {
            ("source".into(), format!("generated by {generator}"))
        }
        peristalsis_ingest::SourceFormat::Mcap(info) => (
            "mcap".into(),
            format!(
                "schema {}, {} chunk(s) ({}), {}{}",
                info.marker_schema.map_or("-", |s| s.name()),
                info.chunks,
                if info.compressions.is_empty() {
                    "unchunked".to_owned()
                } else {
                    info.compressions.join(", ")
                },
                if info.has_summary {
                    "summary section"
                } else {
                    "no summary section"
                },
                info.salvaged
                    .as_ref()
                    .map(|s| format!(", SALVAGED: {s}"))
                    .unwrap_or_default()
            ),
        ),
    }
}
