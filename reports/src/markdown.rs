//! The Markdown summary (`summary.md`) and fit table, used by `analyze` and the recording.

use std::fmt::Write as _;

/// A value with an optional standard error and 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Best estimate.
    pub value: f64,
    /// One standard error assuming independent residuals, if known.
    pub std_error: Option<f64>,
    /// 95 % interval `[low, high]` that holds under autocorrelated residuals, if known.
    pub ci95: Option<[f64; 2]>,
}

impl Estimate {
    /// A value with neither a standard error nor an interval.
    pub fn bare(value: f64) -> Self {
        Self {
            value,
            std_error: None,
            ci95: None,
        }
    }

    /// One part by its column suffix: `""` the value, `"se"`, `"ci95_low"`, `"ci95_high"`.
    pub fn part(&self, suffix: &str) -> Option<f64> {
        match suffix {
            "" => Some(self.value),
            "se" => self.std_error,
            "ci95_low" => self.ci95.map(|c| c[0]),
            "ci95_high" => self.ci95.map(|c| c[1]),
            _ => None,
        }
    }
}

/// How the fit tables read: the one place that says what `±` and the brackets are.
pub const ESTIMATE_LEGEND: &str = "Q values read `value ± standard error [95 % interval]`: the \
     standard error assumes independent residuals and is too small when tracking noise is \
     autocorrelated; the interval does not assume that (cam-cycle block sandwich, \
     docs/science/fit.md), so it is the one to quote.";

/// One row of the fit table.
#[derive(Debug, Clone, PartialEq)]
pub struct FitRow {
    /// Stable variant name.
    pub variant: String,
    /// `None` when converged, else the solver's reason.
    pub failure: Option<String>,
    /// `Q_strain` (None when held fixed).
    pub q_strain: Option<Estimate>,
    /// `Q_slip` (None when held fixed).
    pub q_slip: Option<Estimate>,
    /// Clipping plane (None when not fitted).
    pub eps_floor: Option<Estimate>,
    /// Position RMSE, m (None for velocity-only fits).
    pub rmse_position_m: Option<f64>,
    /// Velocity RMSE, m/s.
    pub rmse_velocity_mps: f64,
    /// R^2 of positions (None for velocity-only fits).
    pub r2_position: Option<f64>,
    /// R^2 of velocities.
    pub r2_velocity: f64,
    /// Model mean speed, m/s.
    pub model_speed_mps: Option<f64>,
    /// Solver iterations.
    pub iterations: u64,
    /// For a converged fit with a clipping plane: what the plane does to a foot at it.
    pub stance: Option<Stance>,
}

/// A foot at the clipping plane of a clipped fit: with
/// `v = V_wave Q_strain (max(eps, eps_floor) - Q_slip)` it moves at
/// `V_wave Q_strain (eps_floor - Q_slip)`, never standing still unless `eps_floor = Q_slip`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stance {
    /// Velocity of a foot at the plane, m/s (positive: forward).
    pub velocity_mps: f64,
    /// Net slip `Q_slip - eps_floor` (negative: the feet at the plane creep forward).
    pub net_slip: f64,
}

/// One sentence per clipped fit: the implied stance velocity and net slip, and how to read
/// them.
pub fn stance_notes(rows: &[FitRow]) -> Vec<String> {
    rows.iter()
        .filter(|r| r.failure.is_none())
        .filter_map(|r| {
            let s = r.stance?;
            let reading = if s.net_slip < 0.0 {
                "the feet at the plane creep forward: they never stand still"
            } else if s.net_slip > 0.0 {
                "the feet at the plane slip backward"
            } else {
                "the feet at the plane stand still"
            };
            Some(format!(
                "`{}`: a foot at the clipping plane moves at {:+.4} m/s = V_wave Q_strain \
                 (eps_floor - Q_slip); net slip Q_slip - eps_floor = {:+.3} ({reading}).",
                r.variant, s.velocity_mps, s.net_slip
            ))
        })
        .collect()
}

/// The thesis results a run is shown beside in its summary and report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ThesisReference {
    /// A robot trial: the second prototype (ch. 10.2, Fig. 36).
    #[default]
    SecondPrototype,
    /// A 2-D simulation of ch. 7 with this many waves (ch. 10.1, Fig. 31 to 34).
    Simulation {
        /// Waves on the body.
        n_waves: usize,
    },
    /// Nothing of the kind in the thesis (controller runs: ch. 11 reports no fits).
    None,
}

impl ThesisReference {
    /// Heading of the thesis column of the motion table.
    pub fn column_title(self) -> &'static str {
        match self {
            Self::SecondPrototype => "thesis (2nd prototype)",
            Self::Simulation { .. } => "thesis (simulation, ch. 10.1)",
            Self::None => "thesis",
        }
    }

    /// The thesis's speed for this kind of run, in m/min.
    pub fn mean_speed(self) -> &'static str {
        match self {
            // 4.3 m/min is not a thesis figure: eq. 3-10 with Table 1 and Fig. 36's Q factors
            // gives it, so it is labelled as computed.
            Self::SecondPrototype => {
                "4 m/min measured (ch. 10.2); 4.3 m/min computed by eq. 3-10 from its parameters"
            }
            Self::Simulation { .. } | Self::None => "",
        }
    }

    /// The thesis's speed for this kind of run, in body lengths.
    pub fn body_lengths_speed(self) -> &'static str {
        match self {
            Self::SecondPrototype => "6 body lengths/min without the cam, 4.5 with it (ch. 10.3)",
            Self::Simulation { n_waves: 1 } => "10.2 body lengths/min = 0.17 /s (Fig. 31, 1 wave)",
            Self::Simulation { n_waves: 2 } => "7.2 body lengths/min = 0.12 /s (Fig. 31, 2 waves)",
            Self::Simulation { n_waves: 3 } => "4.7 body lengths/min = 0.078 /s (Fig. 31, 3 waves)",
            Self::Simulation { .. } | Self::None => "",
        }
    }

    /// The thesis's cam speed for this kind of run.
    pub fn cycle(self) -> &'static str {
        match self {
            Self::SecondPrototype => "54 rpm = 0.9 Hz",
            Self::Simulation { .. } | Self::None => "",
        }
    }

    /// The thesis's values for fit `variant` of this kind of run.
    pub fn fit(self, variant: &str) -> &'static str {
        match (self, variant) {
            (Self::SecondPrototype, "both") => "Q_strain 0.54, Q_slip 0.30 (Fig. 36 left)",
            (Self::SecondPrototype, "both_clip") => "Q_slip 0.09 with clipping (Fig. 36 right)",
            (Self::Simulation { n_waves: 1 }, "both") => {
                "Q_strain 0.4, Q_slip/Q_strain 2 (Fig. 33, 1 wave)"
            }
            (Self::Simulation { n_waves: 3 }, "both") => {
                "Q_strain 0.24, Q_slip/Q_strain 0.92 (Fig. 32, 3 waves)"
            }
            (Self::SecondPrototype | Self::Simulation { .. }, "measured_strain") => {
                "Q_slip 0.31 in simulation (Fig. 34)"
            }
            _ => "",
        }
    }
}

/// Everything the trial summary shows.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialSummary {
    /// Trial id.
    pub trial_id: String,
    /// Export path.
    pub source: String,
    /// `key: value` metadata lines (sidecar, dialect).
    pub metadata: Vec<(String, String)>,
    /// Warnings raised anywhere in the analysis.
    pub warnings: Vec<String>,
    /// Frames and duration.
    pub n_frames: usize,
    /// Duration, s.
    pub duration_s: f64,
    /// Markers head first.
    pub markers: Vec<String>,
    /// Mean speed, m/s.
    pub mean_speed_mps: f64,
    /// Body length, m.
    pub body_length_m: f64,
    /// Body lengths per minute.
    pub body_lengths_per_min: f64,
    /// Cycle frequency used, Hz, and how it was found.
    pub cycle_frequency_hz: f64,
    /// Text on the cycle estimate (spectrum vs sidecar).
    pub cycle_note: String,
    /// Cycle time, s.
    pub cycle_time_s: f64,
    /// Observed stride, m.
    pub stride_length_m: f64,
    /// Predicted stride, m.
    pub predicted_stride_m: f64,
    /// Efficiency (eq. 2-2).
    pub efficiency: f64,
    /// Mean phase lag between consecutive segments, deg, and the design value.
    pub phase_lag_deg: (f64, f64),
    /// Share of samples moving backwards.
    pub slip_fraction: f64,
    /// Rest-length note ("estimated ..." or "from sidecar").
    pub rest_length_note: String,
    /// Fit rows.
    pub fits: Vec<FitRow>,
    /// The thesis results shown beside these.
    pub reference: ThesisReference,
    /// Per-marker detection confidence, for tracker files that score their points
    /// (DeepLabCut likelihood, SLEAP score); `None` for formats without one.
    pub confidence: Option<ConfidenceSummary>,
    /// How the markers were found, for trials tracked from video (`None` otherwise).
    pub tracking: Option<TrackingSummary>,
    /// The gait: stance and swing, cycles, body wave (`None` when not measured).
    pub gait: Option<crate::gait::GaitSummary>,
}

/// What tracking a trial video found: the source, the settings, detections per frame and
/// per marker the gaps.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingSummary {
    /// `key: value` facts: video, frames, frame times, settings.
    pub facts: Vec<(String, String)>,
    /// Markers the robot carries (the linker's count).
    pub expected_markers: usize,
    /// Frames with exactly, fewer and more detections than `expected_markers`.
    pub frames_exact_fewer_more: [usize; 3],
    /// Per marker (head first).
    pub markers: Vec<MarkerTracking>,
}

/// One marker's tracking statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerTracking {
    /// Marker name.
    pub marker: String,
    /// Frames with a position.
    pub tracked: usize,
    /// Frames without one (not found, or removed by screening).
    pub gaps: usize,
    /// Longest run of gap frames.
    pub longest_gap_frames: usize,
    /// Mean detection confidence of the tracked frames.
    pub mean_confidence: Option<f64>,
}

impl TrackingSummary {
    /// Column headers of [`Self::rows`].
    pub const HEADERS: [&'static str; 5] = [
        "marker",
        "tracked frames",
        "gap frames",
        "longest gap (frames)",
        "mean confidence",
    ];

    /// The per-marker rows as text cells.
    pub fn rows(&self) -> Vec<[String; 5]> {
        self.markers
            .iter()
            .map(|m| {
                [
                    m.marker.clone(),
                    m.tracked.to_string(),
                    m.gaps.to_string(),
                    m.longest_gap_frames.to_string(),
                    fmt_opt(m.mean_confidence, 3, 1.0),
                ]
            })
            .collect()
    }

    /// The facts plus the detection counts, as `key: value` rows.
    pub fn fact_rows(&self) -> Vec<(String, String)> {
        let [exact, fewer, more] = self.frames_exact_fewer_more;
        let mut rows = self.facts.clone();
        rows.push((
            "detections per frame".into(),
            format!(
                "{exact} with {n}, {fewer} with fewer, {more} with more",
                n = self.expected_markers
            ),
        ));
        rows
    }
}

/// How confident the tracker was, per marker, and what the cut-off removed.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfidenceSummary {
    /// The sidecar's `min_confidence` in force.
    pub min_confidence: f64,
    /// Markers head first.
    pub markers: Vec<MarkerConfidence>,
}

/// One marker's confidence statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerConfidence {
    /// Marker name.
    pub marker: String,
    /// Samples with a score.
    pub scored: usize,
    /// Mean score (`None` without any).
    pub mean: Option<f64>,
    /// Lowest score.
    pub min: Option<f64>,
    /// Samples below the cut-off, which became gaps.
    pub below_cut: usize,
}

impl ConfidenceSummary {
    /// The rows as text cells: marker, scored samples, mean, min, below the cut-off (count
    /// and share of the scored samples).
    pub fn rows(&self) -> Vec<[String; 5]> {
        self.markers
            .iter()
            .map(|m| {
                [
                    m.marker.clone(),
                    m.scored.to_string(),
                    fmt_opt(m.mean, 3, 1.0),
                    fmt_opt(m.min, 3, 1.0),
                    if m.scored > 0 {
                        format!(
                            "{} ({:.1} %)",
                            m.below_cut,
                            100.0 * m.below_cut as f64 / m.scored as f64
                        )
                    } else {
                        m.below_cut.to_string()
                    },
                ]
            })
            .collect()
    }

    /// Column headers of [`Self::rows`].
    pub fn headers(&self) -> [String; 5] {
        [
            "marker".into(),
            "scored samples".into(),
            "mean score".into(),
            "lowest score".into(),
            format!("below {} (gaps)", self.min_confidence),
        ]
    }
}

fn fmt_opt(v: Option<f64>, digits: usize, scale: f64) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{:.*}", digits, v * scale))
}

/// The `## Tracking` section: facts, detection counts and the per-marker table.
pub fn tracking_markdown(t: &TrackingSummary) -> String {
    let mut out = String::from("## Tracking\n\n");
    for (k, v) in t.fact_rows() {
        let _ = writeln!(out, "- {k}: {v}");
    }
    out.push('\n');
    let _ = writeln!(out, "| {} |", TrackingSummary::HEADERS.join(" | "));
    out.push_str("|---|---|---|---|---|\n");
    for row in t.rows() {
        let _ = writeln!(out, "| {} |", row.join(" | "));
    }
    out.push('\n');
    out
}

/// The fit table as Markdown: one row per variant; a variant that did not converge shows
/// its reason instead of numbers.
pub fn fit_table_markdown(rows: &[FitRow], reference: ThesisReference) -> String {
    let mut out = String::new();
    out.push_str("| variant | status | Q_strain | Q_slip | eps_floor | RMSE x (mm) | RMSE v (mm/s) | R² x | R² v | model speed (m/min) | iterations | thesis |\n");
    out.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        if let Some(reason) = &r.failure {
            let _ = writeln!(
                out,
                "| {} | not converged: {} | - | - | - | - | - | - | - | - | {} | {} |",
                r.variant,
                reason,
                r.iterations,
                reference.fit(&r.variant)
            );
            continue;
        }
        let _ = writeln!(
            out,
            "| {} | converged | {} | {} | {} | {} | {:.2} | {} | {:.4} | {} | {} | {} |",
            r.variant,
            crate::format::estimate(r.q_strain),
            crate::format::estimate(r.q_slip),
            crate::format::estimate(r.eps_floor),
            fmt_opt(r.rmse_position_m, 3, 1e3),
            r.rmse_velocity_mps * 1e3,
            fmt_opt(r.r2_position, 5, 1.0),
            r.r2_velocity,
            fmt_opt(r.model_speed_mps, 3, 60.0),
            r.iterations,
            reference.fit(&r.variant)
        );
    }
    let _ = writeln!(out, "\n{ESTIMATE_LEGEND}");
    for note in stance_notes(rows) {
        let _ = writeln!(out, "\n{note}");
    }
    out
}

/// The motion table of a trial (`measure`, `value`, the thesis' figure where it has one),
/// one list for `summary.md` and the report.
pub(crate) fn motion_rows(s: &TrialSummary) -> Vec<[String; 3]> {
    use crate::format::num;
    let row =
        |measure: &str, value: String, thesis: &str| [measure.to_owned(), value, thesis.to_owned()];
    vec![
        row(
            "mean speed",
            format!(
                "{} m/s = {} m/min",
                num(s.mean_speed_mps, 4),
                num(s.mean_speed_mps * 60.0, 3)
            ),
            s.reference.mean_speed(),
        ),
        row(
            "body length (head to tail marker)",
            format!("{} m", num(s.body_length_m, 4)),
            "",
        ),
        row(
            "speed",
            format!("{} body lengths/min", num(s.body_lengths_per_min, 2)),
            s.reference.body_lengths_speed(),
        ),
        row(
            "cycle frequency",
            format!("{} Hz ({})", num(s.cycle_frequency_hz, 4), s.cycle_note),
            s.reference.cycle(),
        ),
        row("cycle time", format!("{} s", num(s.cycle_time_s, 4)), ""),
        row(
            "stride length (eq. 2-1)",
            format!("{} m", num(s.stride_length_m, 4)),
            "",
        ),
        row(
            "predicted stride (lossless model)",
            format!("{} m", num(s.predicted_stride_m, 4)),
            "",
        ),
        row("efficiency (eq. 2-2)", num(s.efficiency, 3), ""),
        row(
            "phase lag between segments",
            format!(
                "{}° (design {}°)",
                num(s.phase_lag_deg.0, 1),
                num(s.phase_lag_deg.1, 1)
            ),
            "",
        ),
        row(
            "samples moving backwards",
            format!("{} %", num(s.slip_fraction * 100.0, 1)),
            "",
        ),
        row("segment rest length", s.rest_length_note.clone(), ""),
    ]
}

/// The trial summary (`summary.md`).
pub fn trial_markdown(s: &TrialSummary) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Trial `{}`\n", s.trial_id);
    let _ = writeln!(out, "Source: `{}`  ", s.source);
    let _ = writeln!(
        out,
        "{} frames over {:.2} s; {} markers head to tail: {}\n",
        s.n_frames,
        s.duration_s,
        s.markers.len(),
        s.markers.join(", ")
    );
    let _ = writeln!(
        out,
        "## Motion\n\n| measure | value | {} |\n|---|---|---|",
        s.reference.column_title()
    );
    for [measure, value, thesis] in motion_rows(s) {
        // An empty thesis cell is `| |`, as a Markdown table writer leaves it.
        let thesis = if thesis.is_empty() {
            thesis
        } else {
            format!(" {thesis}")
        };
        let _ = writeln!(out, "| {measure} | {value} |{thesis} |");
    }
    out.push('\n');
    out.push_str("## Fits (eq. 3-10)\n\n");
    out.push_str(&fit_table_markdown(&s.fits, s.reference));
    out.push('\n');
    if let Some(c) = &s.confidence {
        out.push_str("## Tracker confidence\n\n");
        let _ = writeln!(out, "| {} |", c.headers().join(" | "));
        out.push_str("|---|---|---|---|---|\n");
        for row in c.rows() {
            let _ = writeln!(out, "| {} |", row.join(" | "));
        }
        out.push('\n');
    }
    if let Some(t) = &s.tracking {
        out.push_str(&tracking_markdown(t));
    }
    if let Some(g) = &s.gait {
        out.push_str(&crate::gait::gait_markdown(g));
    }
    out.push_str("## Metadata\n\n");
    for (k, v) in &s.metadata {
        let _ = writeln!(out, "- {k}: {v}");
    }
    out.push_str("\n## Warnings\n\n");
    if s.warnings.is_empty() {
        out.push_str("None.\n");
    }
    for w in &s.warnings {
        let _ = writeln!(out, "- {w}");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_fit_shows_no_numbers() {
        let row = FitRow {
            variant: "both".into(),
            failure: Some("Maximum number of iterations reached".into()),
            q_strain: Some(Estimate::bare(0.5)),
            q_slip: None,
            eps_floor: None,
            rmse_position_m: Some(0.001),
            rmse_velocity_mps: 0.01,
            r2_position: Some(0.9),
            r2_velocity: 0.9,
            model_speed_mps: Some(0.07),
            iterations: 600,
            stance: None,
        };
        let table = fit_table_markdown(&[row], ThesisReference::SecondPrototype);
        assert!(table.contains("not converged"));
        assert!(!table.contains("0.5000"));
    }
}
