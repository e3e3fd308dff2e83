//! `fit.json` and `derived.json` of a trial.

use crate::trial::MeasuredOutcome;

use peristalsis_models::fit::{self, Variant};
use serde_json::{Value, json};

use crate::trial::Analysis;

/// A number, `null` where it is not finite.
fn num(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// Every fitted parameter: the value, its independent-residual standard error and the
/// autocorrelation-robust 95 % interval (null where there is none).
fn estimate_json(v: f64, se: Option<f64>, ci: Option<fit::Interval95>) -> Value {
    json!({
        "value": num(v),
        "std_error": se.map(num),
        "ci95_low": ci.map(|c| num(c.low)),
        "ci95_high": ci.map(|c| num(c.high)),
    })
}

/// How the intervals were made, with the number of cam-cycle blocks.
fn interval_method_json(blocks: usize) -> Value {
    json!({
        "method": "HAC sandwich over cam-cycle blocks (batch means), Student t with blocks - 1 degrees of freedom",
        "blocks": blocks,
    })
}

impl Analysis {
    /// `fit.json`: one record per variant under its stable name.
    pub fn fit_json(&self) -> Value {
        let mut variants = serde_json::Map::new();
        for f in &self.fits {
            variants.insert(f.variant.name().into(), self.variant_json(f));
        }
        variants.insert("measured_strain".into(), self.measured_json());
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

    /// One variant's record: its status, and at a converged fit every estimate and measure.
    fn variant_json(&self, f: &fit::FitResult) -> Value {
        match &f.status {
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
                    "q_strain": estimate_json(f.params.q_strain, f.std_errors.q_strain, f.intervals.q_strain),
                    "q_slip": estimate_json(f.params.q_slip, f.std_errors.q_slip, f.intervals.q_slip),
                    "q_strain_fixed": f.variant == Variant::Slip,
                    "q_slip_fixed": f.variant == Variant::Strain,
                    "eps_floor": f.params.eps_floor.map(|v| estimate_json(v, f.std_errors.eps_floor, f.intervals.eps_floor)),
                    "cam_phase_rad": estimate_json(f.params.cam_phase_rad, f.std_errors.cam_phase_rad, f.intervals.cam_phase_rad),
                    "cam_frequency_hz": estimate_json(f.params.cam_frequency_hz, f.std_errors.cam_frequency_hz, f.intervals.cam_frequency_hz),
                    "interval": interval_method_json(f.interval_blocks),
                    "wave_speed_mps": num(self.geometry.wavelength_m() * f.params.cam_frequency_hz),
                    "model_mean_speed_mps": num(model_speed),
                    "offsets_m": f.offsets_m.iter().map(|&o| num(o)).collect::<Vec<_>>(),
                    "rmse_position_m": num(f.rmse_position_m),
                    "rmse_velocity_mps": num(f.rmse_velocity_mps),
                    "r2_position": num(f.r2_position),
                    "r2_velocity": num(f.r2_velocity),
                    // Clipped fits: what the plane does to a foot at it (docs/science/fit.md, "Clipping plane").
                    "stance_velocity_mps": self.stance(f).map(|s| num(s.velocity_mps)),
                    "net_slip": self.stance(f).map(|s| num(s.net_slip)),
                    "iterations": f.iterations,
                    "evaluations": f.evaluations,
                    "n_samples": f.n_samples,
                })
            }
        }
    }

    /// The measured-strain fit's record (Fig. 34).
    fn measured_json(&self) -> Value {
        match &self.measured {
            MeasuredOutcome::Fitted(m) => json!({
                "status": "converged",
                "q_slip": estimate_json(m.q_slip, Some(m.q_slip_se), m.q_slip_ci95),
                "interval": interval_method_json(m.blocks),
                "wave_speed_mps": num(self.geometry.wave_speed_mps()),
                "rmse_velocity_mps": num(m.rmse_velocity_mps),
                "r2_velocity": num(m.r2_velocity),
                "iterations": 0,
                "n_samples": m.n_samples,
            }),
            MeasuredOutcome::Failed(reason) => {
                json!({ "status": "not_converged", "reason": reason })
            }
        }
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
            "gait": self.gait_json(),
        })
    }
}
