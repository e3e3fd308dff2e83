//! The comparison report (`compare`, `reproduce`): the comparison table of robot trials,
//! simulations and controller runs, the fitted Q values per variant, and head position and
//! velocity of all runs overlaid over time and over time in cycles.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::ReportError;
use crate::colour;
use crate::format::{estimate_stacked, num, opt, relative_href};
use crate::markdown::FitRow;
use crate::page::{self, Cell, Table};
use crate::plot::{self, Axes, Figure, Line};

/// Where a run comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SourceKind {
    /// An analyzed robot trial.
    Trial,
    /// A rapier2d simulation (ch. 7).
    Simulation,
    /// A Wilson-Cowan controller run (ch. 8).
    Controller,
}

impl SourceKind {
    /// Stable name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Trial => "trial",
            Self::Simulation => "simulation",
            Self::Controller => "controller",
        }
    }
}

/// One run of the comparison. Numbers that a run lacks are NaN (shown as `-`).
#[derive(Debug, Clone, PartialEq)]
pub struct ComparisonRun {
    /// Run id.
    pub id: String,
    /// Source kind.
    pub kind: SourceKind,
    /// The run's distinguishing parameters in one line (`waves 1, segments 12`).
    pub parameters: String,
    /// Mean speed, m/s.
    pub mean_speed_mps: f64,
    /// Speed, body lengths per minute.
    pub body_lengths_per_min: f64,
    /// Cycle time, s.
    pub cycle_time_s: f64,
    /// Stride length (eq. 2-1), m.
    pub stride_length_m: f64,
    /// Efficiency (eq. 2-2).
    pub efficiency: f64,
    /// Share of time with backward marker velocity.
    pub slip_fraction: f64,
    /// Mean percent activation (Fig. 42), controller runs only.
    pub mean_activation_percent: Option<f64>,
    /// Fitted variants (Q values with errors, clipping plane, RMSE).
    pub fits: Vec<FitRow>,
    /// Times of the head series, s.
    pub time_s: Vec<f64>,
    /// Head position, m.
    pub head_x_m: Vec<f64>,
    /// Head velocity, m/s.
    pub head_velocity_mps: Vec<f64>,
    /// The gait columns (`gait_duty_factor_mean`, `gait_duty_factor_sd`, ...; empty when
    /// the run has no gait record).
    pub gait: BTreeMap<String, Option<f64>>,
    /// The body wave's direction (`head_to_tail`, ...).
    pub gait_direction: Option<String>,
    /// The run's own report relative to the comparison report.
    pub report_href: Option<String>,
}

/// Everything the comparison report shows.
#[derive(Debug, Clone, PartialEq)]
pub struct ComparisonReport {
    /// Page title.
    pub title: String,
    /// Runs in table order.
    pub runs: Vec<ComparisonRun>,
}

#[derive(Debug, Clone, Serialize)]
struct ComparisonPage {
    title: String,
    subtitle: String,
    runs: Table,
    gait: Table,
    fits: Table,
    head_position: Figure,
    head_velocity: Figure,
    head_position_cycles: Figure,
    head_velocity_cycles: Figure,
}

/// The comparison report as a self-contained HTML page.
pub fn comparison_html(report: &ComparisonReport) -> Result<String, ReportError> {
    let runs = runs_table(report);
    let fits = fits_table(report);
    let [
        head_position,
        head_velocity,
        head_position_cycles,
        head_velocity_cycles,
    ] = head_plots(report)?;
    let page = ComparisonPage {
        title: comparison_title(report),
        subtitle: comparison_subtitle(report),
        runs,
        gait: gait_table(report),
        fits,
        head_position,
        head_velocity,
        head_position_cycles,
        head_velocity_cycles,
    };
    page::render("comparison.html", &page)
}

/// The comparison table: one row per run with its motion numbers.
fn runs_table(report: &ComparisonReport) -> Table {
    let mut runs = Table::new(
        "comparison",
        &[
            "run",
            "source",
            "parameters",
            "mean speed (m/s)",
            "mean speed (m/min)",
            "speed (body lengths/min)",
            "cycle time (s)",
            "stride length (m)",
            "efficiency",
            "slip fraction (%)",
            "mean activation (%)",
        ],
        "No runs.",
    );
    for r in &report.runs {
        runs.rows.push(vec![
            Cell {
                href: r.report_href.as_deref().and_then(relative_href),
                ..Cell::text(r.id.clone())
            },
            Cell::text(r.kind.name()),
            Cell::text(r.parameters.clone()),
            Cell::num(num(r.mean_speed_mps, 4)),
            Cell::num(num(r.mean_speed_mps * 60.0, 3)),
            Cell::num(num(r.body_lengths_per_min, 2)),
            Cell::num(num(r.cycle_time_s, 3)),
            Cell::num(num(r.stride_length_m, 4)),
            Cell::num(num(r.efficiency, 3)),
            Cell::num(num(r.slip_fraction * 100.0, 1)),
            Cell::num(opt(r.mean_activation_percent, 1, 1.0)),
        ]);
    }
    runs
}

/// The gait table: one row per run, each measure `mean ± sd` over its complete cycles.
fn gait_table(report: &ComparisonReport) -> Table {
    let mut t = Table::new(
        "comparison-gait",
        &[
            "run",
            "cycles",
            "duty factor",
            "cycle time (s)",
            "stride (mm)",
            "slip in stance (mm)",
            "swing speed (mm/s)",
            "wave speed (m/s)",
            "markers per wave",
            "wave direction",
        ],
        "No runs.",
    );
    for r in &report.runs {
        let get = |name: &str| r.gait.get(name).copied().flatten();
        let spread = |measure: &str, scale: f64, digits: usize| match (
            get(&format!("gait_{measure}_mean")),
            get(&format!("gait_{measure}_sd")),
        ) {
            (Some(m), Some(sd)) => {
                format!("{}\n± {}", num(m * scale, digits), num(sd * scale, digits))
            }
            (Some(m), None) => num(m * scale, digits),
            _ => "-".into(),
        };
        t.rows.push(vec![
            Cell::text(format!("{} ({})", r.id, r.kind.name())),
            Cell::num(opt(get("gait_complete_cycles"), 0, 1.0)),
            Cell::num(spread("duty_factor", 1.0, 3)),
            Cell::num(spread("cycle_time_s", 1.0, 3)),
            Cell::num(spread("stride_length_m", 1e3, 2)),
            Cell::num(spread("stance_slip_m", 1e3, 2)),
            Cell::num(spread("swing_speed_mps", 1e3, 1)),
            Cell::num(spread("wave_speed_mps", 1.0, 4)),
            Cell::num(spread("markers_per_wave", 1.0, 2)),
            Cell::text(
                r.gait_direction
                    .as_deref()
                    .map_or("-".into(), |d| d.replace('_', " ")),
            ),
        ]);
    }
    t
}

/// The fits table: one row per run and fitted variant; a variant that did not converge
/// shows its reason.
fn fits_table(report: &ComparisonReport) -> Table {
    let mut fits = Table::new(
        "comparison-fits",
        &[
            "run",
            "variant",
            "status",
            "Q_strain",
            "Q_slip",
            "eps_floor (clipping plane)",
            "RMSE x (mm)",
            "RMSE v (mm/s)",
        ],
        "No fits.",
    );
    for r in &report.runs {
        for f in &r.fits {
            let mut cells = vec![Cell::text(r.id.clone()), Cell::text(f.variant.clone())];
            match &f.failure {
                Some(reason) => {
                    cells.push(Cell::text(format!("not converged: {reason}")));
                    cells.extend((0..5).map(|_| Cell::num("-")));
                }
                None => cells.extend([
                    Cell::text("converged"),
                    Cell::num(estimate_stacked(f.q_strain)),
                    Cell::num(estimate_stacked(f.q_slip)),
                    Cell::num(estimate_stacked(f.eps_floor)),
                    Cell::num(opt(f.rmse_position_m, 3, 1e3)),
                    Cell::num(num(f.rmse_velocity_mps * 1e3, 2)),
                ]),
            }
            fits.rows.push(cells);
        }
    }
    fits
}

/// Head positions relative to each run's first finite sample, so runs share one axis
/// (Fig. 31).
fn displacements(report: &ComparisonReport) -> Vec<Vec<f64>> {
    report
        .runs
        .iter()
        .map(|r| {
            let x0 = r
                .head_x_m
                .iter()
                .copied()
                .find(|v| v.is_finite())
                .unwrap_or(0.0);
            r.head_x_m.iter().map(|x| x - x0).collect()
        })
        .collect()
}

/// Times in cycles from each run's first finite sample; NaN for a run without a positive
/// cycle time.
fn times_in_cycles(report: &ComparisonReport) -> Vec<Vec<f64>> {
    report
        .runs
        .iter()
        .map(|r| {
            let t0 = r
                .time_s
                .iter()
                .copied()
                .find(|v| v.is_finite())
                .unwrap_or(0.0);
            let valid = r.cycle_time_s.is_finite() && r.cycle_time_s > 0.0;
            r.time_s
                .iter()
                .map(|t| {
                    if valid {
                        (t - t0) / r.cycle_time_s
                    } else {
                        f64::NAN
                    }
                })
                .collect()
        })
        .collect()
}

/// Head displacement and velocity of all runs overlaid, over time and over time in
/// cycles: `[position, velocity, position in cycles, velocity in cycles]`.
fn head_plots(report: &ComparisonReport) -> Result<[Figure; 4], ReportError> {
    let displacement = displacements(report);
    let cycles = times_in_cycles(report);
    let time: Vec<&[f64]> = report.runs.iter().map(|r| r.time_s.as_slice()).collect();
    let vel: Vec<&[f64]> = report
        .runs
        .iter()
        .map(|r| r.head_velocity_mps.as_slice())
        .collect();
    let disp: Vec<&[f64]> = displacement.iter().map(Vec::as_slice).collect();
    let cyc: Vec<&[f64]> = cycles.iter().map(Vec::as_slice).collect();
    let head_position = plot::line_plot(
        "head-position",
        "Head displacement from its first sample, all runs.",
        Axes {
            x: "time (s)",
            y: "head displacement (m)",
        },
        &overlay(report, &time, &disp),
    )?;
    let head_velocity = plot::line_plot(
        "head-velocity",
        "Head velocity, all runs.",
        Axes {
            x: "time (s)",
            y: "head velocity (m/s)",
        },
        &overlay(report, &time, &vel),
    )?;
    let head_position_cycles = plot::line_plot(
        "head-position-cycles",
        "Head displacement over time in cycles (time from the first sample / cycle time).",
        Axes {
            x: "time (cycles)",
            y: "head displacement (m)",
        },
        &overlay(report, &cyc, &disp),
    )?;
    let head_velocity_cycles = plot::line_plot(
        "head-velocity-cycles",
        "Head velocity over time in cycles.",
        Axes {
            x: "time (cycles)",
            y: "head velocity (m/s)",
        },
        &overlay(report, &cyc, &vel),
    )?;
    Ok([
        head_position,
        head_velocity,
        head_position_cycles,
        head_velocity_cycles,
    ])
}

/// The report's title, `Comparison` without one.
fn comparison_title(report: &ComparisonReport) -> String {
    if report.title.is_empty() {
        "Comparison".into()
    } else {
        report.title.clone()
    }
}

/// Counts of runs by source kind.
fn comparison_subtitle(report: &ComparisonReport) -> String {
    format!(
        "{} runs: {} trials, {} simulations, {} controller runs.",
        report.runs.len(),
        count(report, SourceKind::Trial),
        count(report, SourceKind::Simulation),
        count(report, SourceKind::Controller)
    )
}

/// Runs of source kind `kind`.
fn count(report: &ComparisonReport, kind: SourceKind) -> usize {
    report.runs.iter().filter(|r| r.kind == kind).count()
}

/// One line per run (in the run's category colour) of `ys[i]` over `xs[i]`.
fn overlay<'a>(report: &ComparisonReport, xs: &[&'a [f64]], ys: &[&'a [f64]]) -> Vec<Line<'a>> {
    report
        .runs
        .iter()
        .enumerate()
        .map(|(i, r)| {
            Line::new(
                format!("{} ({})", r.id, r.kind.name()),
                xs[i],
                ys[i],
                colour::category(i),
            )
        })
        .collect()
}
