//! The trial report (`analyze`): motion numbers, warnings, trajectories, strain and contact
//! kymographs, head position and velocity against every fitted variant (Fig. 32, 33, 36),
//! velocity against the measured-strain prediction (Fig. 34) and the fit table.

use serde::Serialize;

use crate::ReportError;
use crate::colour::{self, Ramp};
use crate::format::{estimate_stacked, num, opt};
use crate::markdown::{FitRow, ThesisReference, TrialSummary};
use crate::page::{self, Cell, Table};
use crate::plot::{self, Axes, Figure, HeatY, Heatmap, Line, Scale};

/// Model head curve of one fitted variant, per frame (as the recording's
/// `FittedHeadCurve`).
#[derive(Debug, Clone, PartialEq)]
pub struct FittedCurve {
    /// Stable variant name (`slip`, `strain`, `both`, `both_clip`).
    pub variant: String,
    /// Model head position, m (NaN where the variant has none).
    pub head_x_m: Vec<f64>,
    /// Model head velocity, m/s.
    pub head_velocity_mps: Vec<f64>,
}

/// Everything the trial report shows. Per-frame series share `time_s`; NaN marks a gap.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialReport {
    /// The numbers, metadata, warnings and fit rows of `summary.md`.
    pub summary: TrialSummary,
    /// Frame times, s.
    pub time_s: Vec<f64>,
    /// `x_m[marker][frame]`, m, markers head first (`summary.markers`); marker 0 is the head.
    pub x_m: Vec<Vec<f64>>,
    /// `segment_strain[segment][frame]` (eq. 3-1); segment k runs from marker k to k + 1.
    pub segment_strain: Vec<Vec<f64>>,
    /// `contact[marker][frame]`: the marker is on the ground.
    pub contact: Vec<Vec<bool>>,
    /// Measured head velocity, m/s (Savitzky-Golay).
    pub head_velocity_mps: Vec<f64>,
    /// Model head curves of the converged position-fit variants.
    pub fitted: Vec<FittedCurve>,
    /// Head velocity predicted from the measured strain, `V_wave (eps - Q_slip)` (eq. 3-10,
    /// Fig. 34), m/s; `None` when the measured-strain fit failed.
    pub measured_strain_velocity_mps: Option<Vec<f64>>,
}

/// The view model of `trial.html` (also the base of `simulation.html`).
#[derive(Debug, Clone, Serialize)]
pub(crate) struct TrialPage {
    pub title: String,
    pub subtitle: String,
    pub notes: Vec<String>,
    pub motion: Table,
    pub warnings: Vec<String>,
    pub trajectories: Figure,
    pub strain_kymograph: Figure,
    pub contact_kymograph: Figure,
    pub head_position: Figure,
    pub head_velocity: Figure,
    pub variant_fits: Vec<Figure>,
    pub measured_strain: Figure,
    pub fits: Table,
    pub fit_note: String,
    /// Per-marker tracker confidence; `None` for formats without scores.
    pub confidence: Option<Table>,
    pub metadata: Table,
}

/// The trial report as a self-contained HTML page.
pub fn trial_html(report: &TrialReport) -> Result<String, ReportError> {
    let page = trial_page(report, "Trial")?;
    page::render("trial.html", &page)
}

/// Colour of row `i` of `n` ordered rows (markers, actuators): viridis, without its
/// lightest end so every line shows on white.
pub(crate) fn ordered_colour(i: usize, n: usize) -> plotters::style::RGBColor {
    Ramp::Viridis.at(if n > 1 {
        0.85 * i as f64 / (n - 1) as f64
    } else {
        0.0
    })
}

/// A `data-plot` name from a variant name: lowercase ASCII letters, digits, `-` and `_`.
pub(crate) fn plot_name(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect()
}

/// Time span of the kymograph columns: column j covers one frame interval around `t_j`.
pub(crate) fn column_span(time_s: &[f64]) -> (f64, f64) {
    match plot::finite_range(time_s.iter().copied()) {
        None => (f64::NAN, f64::NAN),
        Some((a, b)) if time_s.len() > 1 => {
            let half = 0.5 * (b - a) / (time_s.len() - 1) as f64;
            (a - half, b + half)
        }
        Some((a, b)) => (a - 0.5, b + 0.5),
    }
}

pub(crate) fn trial_page(r: &TrialReport, kind: &str) -> Result<TrialPage, ReportError> {
    let s = &r.summary;
    let t = &r.time_s;
    let mut notes = Vec::new();
    if t.len() < 2 {
        notes.push(format!(
            "Only {} frame(s): plots over time show single points at most.",
            t.len()
        ));
    }
    let n_markers = r.x_m.len();
    let marker_name = |i: usize| {
        s.markers
            .get(i)
            .cloned()
            .unwrap_or_else(|| format!("marker {}", i + 1))
    };
    let lines: Vec<Line<'_>> = r
        .x_m
        .iter()
        .enumerate()
        .map(|(i, x)| Line::new(marker_name(i), t, x, ordered_colour(i, n_markers)))
        .collect();
    let trajectories = plot::line_plot(
        "marker-trajectories",
        "Marker x over time, one line per marker (head first, dark to light).",
        Axes {
            x: "time (s)",
            y: "x (m)",
        },
        &lines,
    )?;
    let span = column_span(t);
    let strain_kymograph = match Scale::auto(Ramp::Viridis, &r.segment_strain, "strain (-)") {
        None => Figure::note(
            "strain-kymograph",
            "Segment strain over time.",
            "No finite strain values.",
        ),
        Some(scale) => plot::heatmap(&Heatmap {
            name: "strain-kymograph",
            caption: "Segment strain (eq. 3-1) over time; segment 1 (head) at the top.",
            rows: &r.segment_strain,
            x_range: span,
            x_desc: "time (s)",
            y: HeatY::Index {
                desc: "segment (1 = head)".into(),
                first_at_top: true,
            },
            scale,
            height: 320,
        })?,
    };
    let contact: Vec<Vec<f64>> = r
        .contact
        .iter()
        .map(|m| m.iter().map(|&c| f64::from(u8::from(c))).collect())
        .collect();
    let contact_kymograph = plot::heatmap(&Heatmap {
        name: "contact-kymograph",
        caption: "Ground contact of each marker over time; marker 1 (head) at the top. A column that averages several frames shows contact when the marker touched in at least half of them.",
        rows: &contact,
        x_range: span,
        x_desc: "time (s)",
        y: HeatY::Index {
            desc: "marker (1 = head)".into(),
            first_at_top: true,
        },
        scale: Scale::binary("ground contact", ["air", "ground"]),
        height: 300,
    })?;
    let head_x = r.x_m.first().map_or(&[][..], Vec::as_slice);
    let mut pos_lines = vec![Line::measured("measured head", t, head_x)];
    let mut vel_lines = vec![Line::measured("measured head", t, &r.head_velocity_mps)];
    for (k, f) in r.fitted.iter().enumerate() {
        let c = colour::category(k);
        if f.head_x_m.iter().any(|v| v.is_finite()) {
            pos_lines.push(Line::new(
                format!("model `{}`", f.variant),
                t,
                &f.head_x_m,
                c,
            ));
        }
        vel_lines.push(Line::new(
            format!("model `{}`", f.variant),
            t,
            &f.head_velocity_mps,
            c,
        ));
    }
    let no_fit = r.fitted.is_empty();
    let mut head_position = plot::line_plot(
        "head-position",
        "Head position: measured (dashed black) against each fitted variant (as Fig. 32, 33, 36).",
        Axes {
            x: "time (s)",
            y: "head x (m)",
        },
        &pos_lines,
    )?;
    let mut head_velocity = plot::line_plot(
        "head-velocity",
        "Head velocity: measured (dashed black) against each fitted variant (as Fig. 32, 33, 36).",
        Axes {
            x: "time (s)",
            y: "head velocity (m/s)",
        },
        &vel_lines,
    )?;
    if no_fit {
        for f in [&mut head_position, &mut head_velocity] {
            let extra = "No fitted variant converged: measured data only.";
            f.note = Some(
                f.note
                    .take()
                    .map_or(extra.into(), |n| format!("{n} {extra}")),
            );
        }
    }
    let variant_fits = r
        .fitted
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let c = colour::category(k);
            let model = format!("model `{}`", f.variant);
            plot::line_panels(
                &format!("fit-{}", plot_name(&f.variant)),
                &format!(
                    "Variant `{}`: head position (top) and velocity (bottom), measured (dashed black) against the model.",
                    f.variant
                ),
                &[
                    (
                        Axes {
                            x: "time (s)",
                            y: "head x (m)",
                        },
                        vec![
                            Line::measured("measured head", t, head_x),
                            Line::new(model.clone(), t, &f.head_x_m, c),
                        ],
                    ),
                    (
                        Axes {
                            x: "time (s)",
                            y: "head velocity (m/s)",
                        },
                        vec![
                            Line::measured("measured head", t, &r.head_velocity_mps),
                            Line::new(model.clone(), t, &f.head_velocity_mps, c),
                        ],
                    ),
                ],
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    let measured_strain = match &r.measured_strain_velocity_mps {
        Some(pred) => plot::line_plot(
            "measured-strain-velocity",
            "Head velocity (dashed black) against the velocity predicted from the measured strain, V_wave (eps - Q_slip) (eq. 3-10, as Fig. 34).",
            Axes {
                x: "time (s)",
                y: "head velocity (m/s)",
            },
            &[
                Line::measured("measured head velocity", t, &r.head_velocity_mps),
                Line::new("measured-strain prediction", t, pred, colour::category(0)),
            ],
        )?,
        None => Figure::note(
            "measured-strain-velocity",
            "Head velocity against the measured-strain prediction (Fig. 34).",
            "The measured-strain fit did not succeed; see the fit table.",
        ),
    };
    Ok(TrialPage {
        title: format!("{kind} {}", s.trial_id),
        subtitle: format!(
            "{} frames over {} s; {} markers head to tail: {}. Source: {}",
            s.n_frames,
            num(s.duration_s, 2),
            s.markers.len(),
            s.markers.join(", "),
            s.source
        ),
        notes,
        motion: motion_table(s),
        warnings: s.warnings.clone(),
        trajectories,
        strain_kymograph,
        contact_kymograph,
        head_position,
        head_velocity,
        variant_fits,
        measured_strain,
        fits: fit_table(&s.fits, s.reference),
        fit_note: [
            crate::markdown::ESTIMATE_LEGEND.to_owned(),
            "The clipping plane eps_floor is the strain floor of ch. 10.2.".to_owned(),
        ]
        .into_iter()
        .chain(crate::markdown::stance_notes(&s.fits))
        .collect::<Vec<_>>()
        .join(" "),
        confidence: s.confidence.as_ref().map(confidence_table),
        metadata: Table::key_value("metadata", ["key", "value"], &s.metadata, "No metadata."),
    })
}

/// The per-marker confidence table: numbers right-aligned, marker names as text.
fn confidence_table(c: &crate::markdown::ConfidenceSummary) -> Table {
    let headers = c.headers();
    let headers: Vec<&str> = headers.iter().map(String::as_str).collect();
    let mut t = Table::new("confidence", &headers, "No scored markers.");
    t.rows = c
        .rows()
        .into_iter()
        .map(|[marker, rest @ ..]| {
            std::iter::once(Cell::text(marker))
                .chain(rest.into_iter().map(Cell::num))
                .collect()
        })
        .collect();
    t
}

fn motion_table(s: &TrialSummary) -> Table {
    let mut t = Table::new(
        "motion",
        &["measure", "value", s.reference.column_title()],
        "",
    );
    let mut row = |m: &str, v: String, thesis: &str| {
        t.rows
            .push(vec![Cell::text(m), Cell::num(v), Cell::text(thesis)]);
    };
    row(
        "mean speed",
        format!(
            "{} m/s = {} m/min",
            num(s.mean_speed_mps, 4),
            num(s.mean_speed_mps * 60.0, 3)
        ),
        s.reference.mean_speed(),
    );
    row(
        "speed",
        format!("{} body lengths/min", num(s.body_lengths_per_min, 2)),
        s.reference.body_lengths_speed(),
    );
    row(
        "body length (head to tail marker)",
        format!("{} m", num(s.body_length_m, 4)),
        "",
    );
    row(
        "cycle frequency",
        format!("{} Hz ({})", num(s.cycle_frequency_hz, 4), s.cycle_note),
        s.reference.cycle(),
    );
    row("cycle time", format!("{} s", num(s.cycle_time_s, 4)), "");
    row(
        "stride length (eq. 2-1)",
        format!("{} m", num(s.stride_length_m, 4)),
        "",
    );
    row(
        "predicted stride (lossless model)",
        format!("{} m", num(s.predicted_stride_m, 4)),
        "",
    );
    row("efficiency (eq. 2-2)", num(s.efficiency, 3), "");
    row(
        "phase lag between segments",
        format!(
            "{}° (design {}°)",
            num(s.phase_lag_deg.0, 1),
            num(s.phase_lag_deg.1, 1)
        ),
        "",
    );
    row(
        "samples moving backwards",
        format!("{} %", num(s.slip_fraction * 100.0, 1)),
        "",
    );
    row("segment rest length", s.rest_length_note.clone(), "");
    t
}

/// The fit table: one row per variant; a variant that did not converge shows its reason.
pub(crate) fn fit_table(rows: &[FitRow], reference: ThesisReference) -> Table {
    let mut t = Table::new(
        "fit-table",
        &[
            "variant",
            "status",
            "Q_strain",
            "Q_slip",
            "eps_floor (clipping plane)",
            "RMSE x (mm)",
            "RMSE v (mm/s)",
            "R² x",
            "R² v",
            "model speed (m/min)",
            "iterations",
            "thesis",
        ],
        "No fits were run.",
    );
    for r in rows {
        let mut cells = vec![Cell::text(r.variant.clone())];
        match &r.failure {
            Some(reason) => {
                cells.push(Cell::text(format!("not converged: {reason}")));
                cells.extend((0..8).map(|_| Cell::num("-")));
            }
            None => {
                cells.push(Cell::text("converged"));
                cells.extend([
                    Cell::num(estimate_stacked(r.q_strain)),
                    Cell::num(estimate_stacked(r.q_slip)),
                    Cell::num(estimate_stacked(r.eps_floor)),
                    Cell::num(opt(r.rmse_position_m, 3, 1e3)),
                    Cell::num(num(r.rmse_velocity_mps * 1e3, 2)),
                    Cell::num(opt(r.r2_position, 5, 1.0)),
                    Cell::num(num(r.r2_velocity, 4)),
                    Cell::num(opt(r.model_speed_mps, 3, 60.0)),
                ]);
            }
        }
        cells.push(Cell::num(r.iterations.to_string()));
        cells.push(Cell::text(reference.fit(&r.variant)));
        t.rows.push(cells);
    }
    t
}
