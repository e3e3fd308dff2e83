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
    /// For trials tracked from video: detections per frame and one tracked frame.
    pub tracking: Option<TrackingFrames>,
    /// The stance bars of the gait diagram (with `summary.gait`).
    pub gait_bars: Option<crate::plot::GaitBars>,
}

/// The per-frame side of a tracked video, for the report's tracking section.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingFrames {
    /// Markers detected in each frame (before linking), one per `TrialReport::time_s`.
    pub detections_per_frame: Vec<f64>,
    /// One frame with the tracked markers drawn on it.
    pub still: Option<TrackedStill>,
}

/// A video frame as a PNG with the tracked markers of that frame.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackedStill {
    /// 0-based frame index.
    pub frame: usize,
    /// Time of the frame, s.
    pub time_s: f64,
    /// The frame, PNG-encoded.
    pub png: Vec<u8>,
    /// Width and height of the PNG, pixels.
    pub size_px: (usize, usize),
    /// Video pixels per PNG pixel.
    pub scale: f64,
    /// Tracked markers in that frame: name and position in video pixels (0 = centre of
    /// the first pixel).
    pub markers: Vec<(String, f64, f64)>,
}

/// The tracking section of the page.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct TrackingPage {
    pub facts: Table,
    pub markers: Table,
    pub detections: Figure,
    pub still: Figure,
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
    /// Tracking QA of a trial tracked from video.
    pub tracking: Option<TrackingPage>,
    /// The gait section.
    pub gait: Option<crate::gait::GaitPage>,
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

/// The view model of a trial page: one step per part of the page, in page order.
pub(crate) fn trial_page(r: &TrialReport, kind: &str) -> Result<TrialPage, ReportError> {
    let s = &r.summary;
    let t = &r.time_s;
    let notes = frame_notes(t);
    let trajectories = trajectory_plot(r)?;
    let span = column_span(t);
    let strain_kymograph = strain_kymograph(r, span)?;
    let contact_kymograph = contact_kymograph(r, span)?;
    let (head_position, head_velocity) = head_plots(r)?;
    let variant_fits = variant_fit_plots(r)?;
    let measured_strain = measured_strain_plot(r)?;
    Ok(TrialPage {
        title: format!("{kind} {}", s.trial_id),
        subtitle: trial_subtitle(s),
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
        fit_note: fit_note(s),
        confidence: s.confidence.as_ref().map(confidence_table),
        tracking: match (&s.tracking, &r.tracking) {
            (Some(summary), Some(frames)) => Some(tracking_page(summary, frames, t)?),
            _ => None,
        },
        gait: match (&s.gait, &r.gait_bars) {
            (Some(g), Some(bars)) => Some(crate::gait::gait_page(g, bars)?),
            _ => None,
        },
        metadata: Table::key_value("metadata", ["key", "value"], &s.metadata, "No metadata."),
    })
}

/// The page notes on the time axis: a warning when there are fewer than two frames.
fn frame_notes(t: &[f64]) -> Vec<String> {
    let mut notes = Vec::new();
    if t.len() < 2 {
        notes.push(format!(
            "Only {} frame(s): plots over time show single points at most.",
            t.len()
        ));
    }
    notes
}

/// The subtitle under the title: frames, duration, markers head to tail and the source.
fn trial_subtitle(s: &TrialSummary) -> String {
    format!(
        "{} frames over {} s; {} markers head to tail: {}. Source: {}",
        s.n_frames,
        num(s.duration_s, 2),
        s.markers.len(),
        s.markers.join(", "),
        s.source
    )
}

/// Name of marker `i`: its name in the summary, else `marker <i + 1>`.
fn marker_name(s: &TrialSummary, i: usize) -> String {
    s.markers
        .get(i)
        .cloned()
        .unwrap_or_else(|| format!("marker {}", i + 1))
}

/// The marker trajectories: x over time, one line per marker, head first.
fn trajectory_plot(r: &TrialReport) -> Result<Figure, ReportError> {
    let t = &r.time_s;
    let n_markers = r.x_m.len();
    let lines: Vec<Line<'_>> = r
        .x_m
        .iter()
        .enumerate()
        .map(|(i, x)| {
            Line::new(
                marker_name(&r.summary, i),
                t,
                x,
                ordered_colour(i, n_markers),
            )
        })
        .collect();
    plot::line_plot(
        "marker-trajectories",
        "Marker x over time, one line per marker (head first, dark to light).",
        Axes {
            x: "time (s)",
            y: "x (m)",
        },
        &lines,
    )
}

/// The segment strain kymograph (eq. 3-1), or a note when no strain value is finite.
fn strain_kymograph(r: &TrialReport, span: (f64, f64)) -> Result<Figure, ReportError> {
    Ok(
        match Scale::auto(Ramp::Viridis, &r.segment_strain, "strain (-)") {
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
        },
    )
}

/// The ground contact kymograph: contact as 0 (air) or 1 (ground) per marker and frame.
fn contact_kymograph(r: &TrialReport, span: (f64, f64)) -> Result<Figure, ReportError> {
    let contact: Vec<Vec<f64>> = r
        .contact
        .iter()
        .map(|m| m.iter().map(|&c| f64::from(u8::from(c))).collect())
        .collect();
    plot::heatmap(&Heatmap {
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
    })
}

/// The measured head position (marker 0), empty when there is no marker.
fn head_x(r: &TrialReport) -> &[f64] {
    r.x_m.first().map_or(&[][..], Vec::as_slice)
}

/// Lines of the head position and head velocity plots: measured first, then each fitted
/// variant (a variant without a finite position is left out of the position plot).
fn head_lines(r: &TrialReport) -> (Vec<Line<'_>>, Vec<Line<'_>>) {
    let t = &r.time_s;
    let mut pos_lines = vec![Line::measured("measured head", t, head_x(r))];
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
    (pos_lines, vel_lines)
}

/// Head position and head velocity, measured against every fitted variant (Fig. 32, 33,
/// 36); both say so when no variant converged.
fn head_plots(r: &TrialReport) -> Result<(Figure, Figure), ReportError> {
    let (pos_lines, vel_lines) = head_lines(r);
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
            append_note(f, "No fitted variant converged: measured data only.");
        }
    }
    Ok((head_position, head_velocity))
}

/// Adds `extra` to the figure's note (after a space), or makes it the note.
fn append_note(f: &mut Figure, extra: &str) {
    f.note = Some(
        f.note
            .take()
            .map_or(extra.into(), |n| format!("{n} {extra}")),
    );
}

/// One figure per fitted variant: its head position and velocity panels.
fn variant_fit_plots(r: &TrialReport) -> Result<Vec<Figure>, ReportError> {
    r.fitted
        .iter()
        .enumerate()
        .map(|(k, f)| variant_fit_plot(r, k, f))
        .collect::<Result<Vec<_>, _>>()
}

/// Variant `k`'s figure: head position (top) and velocity (bottom), measured against the
/// model.
fn variant_fit_plot(r: &TrialReport, k: usize, f: &FittedCurve) -> Result<Figure, ReportError> {
    let t = &r.time_s;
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
                    Line::measured("measured head", t, head_x(r)),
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
}

/// Head velocity against the measured-strain prediction (eq. 3-10, Fig. 34), or a note
/// when the measured-strain fit failed.
fn measured_strain_plot(r: &TrialReport) -> Result<Figure, ReportError> {
    let t = &r.time_s;
    Ok(match &r.measured_strain_velocity_mps {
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
    })
}

/// The note under the fit table: the estimate legend, the clipping plane and the stance
/// notes of the fits.
fn fit_note(s: &TrialSummary) -> String {
    [
        crate::markdown::ESTIMATE_LEGEND.to_owned(),
        "The clipping plane eps_floor is the strain floor of ch. 10.2.".to_owned(),
    ]
    .into_iter()
    .chain(crate::markdown::stance_notes(&s.fits))
    .collect::<Vec<_>>()
    .join(" ")
}

/// What `peristalsis track` reports: a tracked video without the analysis after it.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingReport {
    /// Trial id.
    pub trial_id: String,
    /// The video or frames folder.
    pub source: String,
    /// Warnings of the loader.
    pub warnings: Vec<String>,
    /// `key: value` metadata (sidecar, calibration).
    pub metadata: Vec<(String, String)>,
    /// Facts, detection counts and per-marker gaps.
    pub summary: crate::markdown::TrackingSummary,
    /// Detections per frame and the still.
    pub frames: TrackingFrames,
    /// Frame times, s.
    pub time_s: Vec<f64>,
    /// Marker names, head first.
    pub markers: Vec<String>,
    /// `x_m[marker][frame]`, calibrated, NaN in gaps.
    pub x_m: Vec<Vec<f64>>,
}

#[derive(Debug, Clone, Serialize)]
struct TrackingOnlyPage {
    title: String,
    subtitle: String,
    warnings: Vec<String>,
    tracking: TrackingPage,
    trajectories: Figure,
    metadata: Table,
}

/// The report of `peristalsis track` as a self-contained HTML page.
pub fn tracking_html(report: &TrackingReport) -> Result<String, ReportError> {
    let t = &report.time_s;
    let n = report.x_m.len();
    let lines: Vec<Line<'_>> = report
        .x_m
        .iter()
        .enumerate()
        .map(|(i, x)| {
            let name = report.markers.get(i).cloned().unwrap_or_default();
            Line::new(name, t, x, ordered_colour(i, n))
        })
        .collect();
    let trajectories = plot::line_plot(
        "marker-trajectories",
        "Marker x over time, one line per marker (head first, dark to light); gaps are breaks.",
        Axes {
            x: "time (s)",
            y: "x (m)",
        },
        &lines,
    )?;
    let page = TrackingOnlyPage {
        title: format!("Tracking {}", report.trial_id),
        subtitle: report.source.clone(),
        warnings: report.warnings.clone(),
        tracking: tracking_page(&report.summary, &report.frames, t)?,
        trajectories,
        metadata: Table::key_value(
            "metadata",
            ["key", "value"],
            &report.metadata,
            "No metadata.",
        ),
    };
    page::render("tracking.html", &page)
}

/// The tracking section: facts, per-marker gaps, detections per frame and the still.
fn tracking_page(
    summary: &crate::markdown::TrackingSummary,
    frames: &TrackingFrames,
    time_s: &[f64],
) -> Result<TrackingPage, ReportError> {
    use crate::markdown::TrackingSummary;
    let mut markers = Table::new("tracking-markers", &TrackingSummary::HEADERS, "No markers.");
    markers.rows = marker_rows(summary.rows());
    let expected = vec![summary.expected_markers as f64; time_s.len()];
    let n = frames.detections_per_frame.len().min(time_s.len());
    let detections = plot::line_plot(
        "tracking-detections",
        "Markers detected per frame (before linking) against the markers on the robot: dips \
         are frames where markers were not found and became gaps.",
        Axes {
            x: "time (s)",
            y: "detections",
        },
        &[
            Line::new(
                "detected",
                &time_s[..n],
                &frames.detections_per_frame[..n],
                colour::category(0),
            ),
            Line {
                dashed: true,
                ..Line::new(
                    "on the robot",
                    &time_s[..n],
                    &expected[..n],
                    colour::category(1),
                )
            },
        ],
    )?;
    let still = match &frames.still {
        Some(still) => Figure {
            name: "tracking-still".into(),
            caption: format!(
                "Frame {} (t = {:.3} s) with the tracked markers (circles, named head to tail).",
                still.frame, still.time_s
            ),
            svg: Some(still_svg(still)),
            note: None,
            legend: Vec::new(),
        },
        None => Figure::note("tracking-still", "A tracked frame.", "No frame was kept."),
    };
    Ok(TrackingPage {
        facts: Table::key_value("tracking", ["key", "value"], &summary.fact_rows(), ""),
        markers,
        detections,
        still,
    })
}

/// The still as an SVG: the PNG (embedded) under a circle and label per tracked marker.
fn still_svg(still: &TrackedStill) -> String {
    let (w, h) = still.size_px;
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 {w} {h}\" width=\"100%\" \
         role=\"img\" aria-label=\"tracked frame\"><image width=\"{w}\" height=\"{h}\" \
         style=\"image-rendering: pixelated\" href=\"data:image/png;base64,{}\"/>",
        base64(&still.png)
    );
    // One bright colour with a dark outline: markers are seen on any background.
    for (name, x, y) in &still.markers {
        // Video pixel centres sit at i + 0.5 in the image's coordinates.
        let (cx, cy) = ((x + 0.5) / still.scale, (y + 0.5) / still.scale);
        svg.push_str(&format!(
            "<circle cx=\"{cx:.2}\" cy=\"{cy:.2}\" r=\"7\" fill=\"none\" stroke=\"#ffd400\" \
             stroke-width=\"1.5\"/><text x=\"{cx:.2}\" y=\"{:.2}\" font-size=\"11\" \
             text-anchor=\"middle\" fill=\"#fff\" stroke=\"#000\" stroke-width=\"2.5\" \
             paint-order=\"stroke\">{}</text>",
            cy - 11.0,
            escape_xml(name)
        ));
    }
    svg.push_str("</svg>");
    svg
}

fn escape_xml(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Standard base64 with padding (RFC 4648), for the embedded PNG.
fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk.first().copied().unwrap_or(0),
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let v = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(char::from(ALPHABET[((v >> (18 - 6 * k)) & 63) as usize]));
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// The per-marker confidence table: numbers right-aligned, marker names as text.
fn confidence_table(c: &crate::markdown::ConfidenceSummary) -> Table {
    let headers = c.headers();
    let headers: Vec<&str> = headers.iter().map(String::as_str).collect();
    let mut t = Table::new("confidence", &headers, "No scored markers.");
    t.rows = marker_rows(c.rows());
    t
}

/// Table rows of per-marker statistics: the marker name as text, the numbers
/// right-aligned.
fn marker_rows<const N: usize>(rows: Vec<[String; N]>) -> Vec<Vec<Cell>> {
    rows.into_iter()
        .map(|row| {
            let mut cells = row.into_iter();
            cells
                .next()
                .map(Cell::text)
                .into_iter()
                .chain(cells.map(Cell::num))
                .collect()
        })
        .collect()
}

fn motion_table(s: &TrialSummary) -> Table {
    let mut t = Table::new(
        "motion",
        &["measure", "value", s.reference.column_title()],
        "",
    );
    // Values are numbers with their units and notes (the cycle's source, the rest length's
    // origin): text that wraps, so the table fits the page.
    for [measure, value, thesis] in crate::markdown::motion_rows(s) {
        t.rows.push(vec![
            Cell::text(measure),
            Cell::text(value),
            Cell::text(thesis),
        ]);
    }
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

#[cfg(test)]
mod base64_tests {
    // Guards the embedded PNG's encoding against RFC 4648's test vectors.
    #[test]
    fn rfc_4648_vectors() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(super::base64(plain.as_bytes()), coded);
        }
    }
}
