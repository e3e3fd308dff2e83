//! The controller report (`controller run`, `controller sweep`): E_long (green) and E_circ
//! (blue) kymographs as in Fig. 38 and 40, body speed and mean activation (Fig. 42), and the
//! sweep of temporal and spatial frequency over the WieLeft x WieRight grid (Fig. 39).

use serde::Serialize;

use crate::ReportError;
use crate::colour::{self, Ramp};
use crate::format::num;
use crate::page::{self, Cell, Table};
use crate::plot::{self, Axes, Figure, HeatY, Heatmap, Line, Scale};
use crate::trial::column_span;

/// Wave measures from the E arrays after transients (issue 4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaveMeasures {
    /// Temporal frequency, Hz; positive: head to tail.
    pub temporal_frequency_hz: f64,
    /// Spatial frequency, waves per body length.
    pub spatial_frequency_per_body: f64,
    /// Wave speed, body lengths per second (signed like the temporal frequency).
    pub wave_speed_body_lengths_per_s: f64,
}

/// One controller run. Times are in seconds through the run's step duration (pass 1 s per
/// step to show model time units).
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerRun {
    /// Time of each stored step, s.
    pub time_s: Vec<f64>,
    /// `e_long[element][step]`: longitudinal excitatory activity, clip range [-0.1, 1].
    pub e_long: Vec<Vec<f64>>,
    /// `e_circ[element][step]`: circumferential (hoop) excitatory activity.
    pub e_circ: Vec<Vec<f64>>,
    /// Body speed (no slip at the widest point), m/s, per step.
    pub speed_mps: Vec<f64>,
    /// Mean percent activation over E_long and E_circ (Fig. 42), smoothed, per step.
    pub mean_activation_percent: Vec<f64>,
    /// Wave measures, when the run was long enough.
    pub wave: Option<WaveMeasures>,
}

/// A WieLeft x WieRight sweep (Fig. 39). Values are `[i_left][i_right]`; NaN where no wave
/// was found.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerSweep {
    /// WieLeft values, evenly spaced, ascending.
    pub wie_left: Vec<f64>,
    /// WieRight values, evenly spaced, ascending.
    pub wie_right: Vec<f64>,
    /// Signed temporal frequency, Hz (+ head to tail).
    pub temporal_frequency_hz: Vec<Vec<f64>>,
    /// Spatial frequency, waves per body length.
    pub spatial_frequency_per_body: Vec<Vec<f64>>,
}

/// Everything the controller report shows: a run, a sweep, or both.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ControllerReport {
    /// Page title (preset or run name).
    pub title: String,
    /// Parameters as `name: value` pairs.
    pub parameters: Vec<(String, String)>,
    /// Warnings.
    pub warnings: Vec<String>,
    /// A single run.
    pub run: Option<ControllerRun>,
    /// A sweep.
    pub sweep: Option<ControllerSweep>,
}

#[derive(Debug, Clone, Serialize)]
struct RunSection {
    summary: Table,
    e_long: Figure,
    e_circ: Figure,
    speed: Figure,
    activation: Figure,
}

#[derive(Debug, Clone, Serialize)]
struct SweepSection {
    summary: Table,
    temporal: Figure,
    spatial: Figure,
}

#[derive(Debug, Clone, Serialize)]
struct ControllerPage {
    title: String,
    subtitle: String,
    warnings: Vec<String>,
    parameters: Table,
    run: Option<RunSection>,
    sweep: Option<SweepSection>,
}

/// The controller report as a self-contained HTML page.
pub fn controller_html(report: &ControllerReport) -> Result<String, ReportError> {
    let run = report.run.as_ref().map(run_section).transpose()?;
    let sweep = report.sweep.as_ref().map(sweep_section).transpose()?;
    let page = ControllerPage {
        title: if report.title.is_empty() {
            "Controller".into()
        } else {
            format!("Controller {}", report.title)
        },
        subtitle: "Wilson-Cowan soft-body controller (ch. 8, appendix).".into(),
        warnings: report.warnings.clone(),
        parameters: Table::key_value(
            "parameters",
            ["parameter", "value"],
            &report.parameters,
            "No parameters recorded.",
        ),
        run,
        sweep,
    };
    page::render("controller.html", &page)
}

fn activity(
    name: &'static str,
    caption: &'static str,
    rows: &[Vec<f64>],
    span: (f64, f64),
    ramp: Ramp,
    desc: &str,
) -> Result<Figure, ReportError> {
    plot::heatmap(&Heatmap {
        name,
        caption,
        rows,
        x_range: span,
        x_desc: "time (s)",
        y: HeatY::Index {
            desc: "element (1 = head)".into(),
            first_at_top: true,
        },
        // Fixed 0..1 so runs compare; the clip floor -0.1 shows as white like 0.
        scale: Scale {
            ramp,
            lo: 0.0,
            hi: 1.0,
            desc: desc.into(),
            classes: None,
        },
        height: 380,
    })
}

fn run_section(run: &ControllerRun) -> Result<RunSection, ReportError> {
    let span = column_span(&run.time_s);
    let e_long = activity(
        "e-long-kymograph",
        "E_long (green): longitudinal activity along the body over time, head at the top (Fig. 38, 40).",
        &run.e_long,
        span,
        Ramp::Green,
        "E_long activity (-)",
    )?;
    let e_circ = activity(
        "e-circ-kymograph",
        "E_circ (blue): circumferential activity along the body over time, head at the top (Fig. 38, 40).",
        &run.e_circ,
        span,
        Ramp::Blue,
        "E_circ activity (-)",
    )?;
    let t = &run.time_s;
    let speed = plot::line_plot(
        "controller-speed",
        "Body speed, no slip at the widest point (Fig. 42).",
        Axes {
            x: "time (s)",
            y: "speed (m/s)",
        },
        &[Line::new("speed", t, &run.speed_mps, colour::category(0))],
    )?;
    let activation = plot::line_plot(
        "controller-activation",
        "Mean percent activation over E_long and E_circ, running mean (Fig. 42).",
        Axes {
            x: "time (s)",
            y: "mean activation (%)",
        },
        &[Line::new(
            "activation",
            t,
            &run.mean_activation_percent,
            colour::category(1),
        )],
    )?;
    let mean = |v: &[f64]| {
        let f: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        if f.is_empty() {
            f64::NAN
        } else {
            f.iter().sum::<f64>() / f.len() as f64
        }
    };
    let mut summary = Table::new("run-summary", &["measure", "value"], "");
    let mut row = |k: &str, v: String| summary.rows.push(vec![Cell::text(k), Cell::num(v)]);
    row(
        "steps x elements",
        format!("{} x {}", run.time_s.len(), run.e_long.len()),
    );
    row(
        "mean speed",
        format!("{} m/s", num(mean(&run.speed_mps), 4)),
    );
    row(
        "mean activation",
        format!("{} %", num(mean(&run.mean_activation_percent), 1)),
    );
    match run.wave {
        Some(w) => {
            row(
                "temporal frequency (+ head to tail)",
                format!("{} Hz", num(w.temporal_frequency_hz, 4)),
            );
            row(
                "spatial frequency",
                format!("{} waves/body length", num(w.spatial_frequency_per_body, 3)),
            );
            row(
                "wave speed",
                format!("{} body lengths/s", num(w.wave_speed_body_lengths_per_s, 4)),
            );
        }
        None => row("wave measures", "not available (run too short)".into()),
    }
    Ok(RunSection {
        summary,
        e_long,
        e_circ,
        speed,
        activation,
    })
}

/// `[i_left][i_right]` to heatmap rows `[i_right][i_left]` (WieRight up, WieLeft across).
fn transpose(grid: &[Vec<f64>], n_left: usize, n_right: usize) -> Option<Vec<Vec<f64>>> {
    if grid.len() != n_left || grid.iter().any(|r| r.len() != n_right) {
        return None;
    }
    Some(
        (0..n_right)
            .map(|j| (0..n_left).map(|i| grid[i][j]).collect())
            .collect(),
    )
}

/// Edges of evenly spaced cell centres.
fn edges(centres: &[f64]) -> Option<(f64, f64)> {
    let (lo, hi) = plot::finite_range(centres.iter().copied())?;
    let half = if centres.len() > 1 {
        0.5 * (hi - lo) / (centres.len() - 1) as f64
    } else {
        0.5
    };
    Some((lo - half, hi + half))
}

fn sweep_map(
    s: &ControllerSweep,
    name: &'static str,
    caption: &'static str,
    grid: &[Vec<f64>],
    ramp: Ramp,
    desc: &str,
) -> Result<Figure, ReportError> {
    let (nl, nr) = (s.wie_left.len(), s.wie_right.len());
    let Some(rows) = transpose(grid, nl, nr) else {
        return Ok(Figure::note(
            name,
            caption,
            format!("Grid is not {nl} x {nr} (WieLeft x WieRight); not drawn."),
        ));
    };
    let (Some(x_range), Some((lo, hi))) = (edges(&s.wie_left), edges(&s.wie_right)) else {
        return Ok(Figure::note(name, caption, "No finite grid values."));
    };
    let Some(scale) = Scale::auto(ramp, &rows, desc) else {
        return Ok(Figure::note(
            name,
            caption,
            "No wave found anywhere on the grid.",
        ));
    };
    plot::heatmap(&Heatmap {
        name,
        caption,
        rows: &rows,
        x_range,
        x_desc: "WieLeft (inhibition weight)",
        y: HeatY::Range {
            desc: "WieRight (inhibition weight)".into(),
            lo,
            hi,
        },
        scale,
        height: 460,
    })
}

fn sweep_section(s: &ControllerSweep) -> Result<SweepSection, ReportError> {
    let temporal = sweep_map(
        s,
        "sweep-temporal-frequency",
        "Temporal frequency over the WieLeft x WieRight grid (Fig. 39); positive: waves travel head to tail, zero on the diagonal of equal inhibition (static wave).",
        &s.temporal_frequency_hz,
        Ramp::Diverging,
        "temporal frequency (Hz)",
    )?;
    let spatial = sweep_map(
        s,
        "sweep-spatial-frequency",
        "Spatial frequency over the WieLeft x WieRight grid (Fig. 39); it grows with the sum of the weights.",
        &s.spatial_frequency_per_body,
        Ramp::Viridis,
        "spatial frequency (waves/body)",
    )?;
    let mut summary = Table::new("sweep-summary", &["axis", "from", "to", "points"], "");
    for (name, v) in [("WieLeft", &s.wie_left), ("WieRight", &s.wie_right)] {
        let r = plot::finite_range(v.iter().copied());
        summary.rows.push(vec![
            Cell::text(name),
            Cell::num(r.map_or("-".into(), |r| num(r.0, 3))),
            Cell::num(r.map_or("-".into(), |r| num(r.1, 3))),
            Cell::num(v.len().to_string()),
        ]);
    }
    Ok(SweepSection {
        summary,
        temporal,
        spatial,
    })
}
