//! The trial summary (`summary.md`, the report's facts, the recording's metadata): what was
//! read, derived and fitted, beside the thesis results it compares with.

use peristalsis_models::derive::{DeriveOptions, RestLengthSource};
use peristalsis_reports::{ThesisReference, TrialSummary};

use crate::trial::Analysis;

impl Analysis {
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

    /// The trial summary: facts, motion, fits, confidence, tracking, metadata, warnings.
    pub fn summary(&self) -> TrialSummary {
        let d = &self.derived;
        let meta = &self.trial.meta;
        TrialSummary {
            trial_id: self.trial_id().into(),
            source: self.trial.source.display().to_string(),
            metadata: self.summary_metadata(),
            warnings: self.warnings(),
            n_frames: d.n_frames(),
            duration_s: d.time_s.last().copied().unwrap_or(0.0)
                - d.time_s.first().copied().unwrap_or(0.0),
            markers: d.markers.clone(),
            mean_speed_mps: d.speed.mean_speed_mps,
            body_length_m: d.speed.body_length_m,
            body_lengths_per_min: d.speed.body_lengths_per_min,
            cycle_frequency_hz: d.cycle.frequency_hz,
            cycle_note: self.cycle_note(),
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
            rest_length_note: self.rest_length_note(),
            fits: self.fit_rows(),
            reference: self.thesis_reference(),
            confidence: self.confidence_summary(),
            tracking: crate::trial::tracking::tracking_summary(&self.trial),
            gait: Some(self.gait_summary()),
        }
    }

    /// The summary's metadata lines: the sidecar, the format, the robot, the smoothing and
    /// the gaps of each marker.
    fn summary_metadata(&self) -> Vec<(String, String)> {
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
        metadata
    }

    /// Where the cycle frequency came from, beside the sidecar's rpm.
    fn cycle_note(&self) -> String {
        let d = &self.derived;
        match d.cycle.spectral_frequency_hz {
            Some(_) => format!(
                "strain spectrum; sidecar {:.1} rpm = {:.3} Hz, mismatch {:+.1} %",
                self.trial.meta.robot.motor_rpm,
                d.cycle.sidecar_frequency_hz,
                d.cycle.relative_mismatch.unwrap_or(0.0) * 100.0
            ),
            None => "sidecar rpm (no clear spectral peak)".into(),
        }
    }

    /// The rest length used and where it came from, beside the data's own estimate.
    fn rest_length_note(&self) -> String {
        let d = &self.derived;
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
        match d.rest_length_source {
            RestLengthSource::Sidecar => format!(
                "{} from the sidecar ({estimate})",
                range(&d.segment_rest_length_m)
            ),
            RestLengthSource::Design => format!(
                "{}, the design spacing rest_length_m / n_actuators ({estimate})",
                range(&d.segment_rest_length_m)
            ),
        }
    }
}

/// The recording's metadata document: the summary's metadata and warnings.
pub(crate) fn metadata_markdown(s: &TrialSummary) -> String {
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
