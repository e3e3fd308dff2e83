//! The batch report: one table of all trials sorted by id with min/median/max footers,
//! the failures with their errors, distributions of Q_strain, Q_slip and speed, and
//! relative links to each trial's report.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::ReportError;
use crate::format::{num, relative_href};
use crate::page::{self, Cell, Table};
use crate::plot::{self, Figure};

/// One trial's line of a batch summary, as `peristalsis batch` writes it (`summary.csv`,
/// `summary.parquet`, `summary.md`, `manifest.json`) and its report shows it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SummaryRow {
    /// Trial key (output folder).
    pub id: String,
    /// Export path.
    pub source: String,
    /// `ok` or `failed`.
    pub status: String,
    /// Error of a failed trial.
    pub error: Option<String>,
    /// Frames.
    pub frames: Option<u64>,
    /// Duration, s.
    pub duration_s: Option<f64>,
    /// Mean speed, m/s.
    pub speed_mps: Option<f64>,
    /// Speed, body lengths per minute.
    pub body_lengths_per_min: Option<f64>,
    /// Efficiency (eq. 2-2).
    pub efficiency: Option<f64>,
    /// Per variant: for each of `q_strain`, `q_slip`, `eps_floor` the value, `_se`,
    /// `_ci95_low` and `_ci95_high`; `rmse_position_m`, `rmse_velocity_mps` (None, null in
    /// JSON, when not converged).
    pub fits: BTreeMap<String, BTreeMap<String, Option<f64>>>,
    /// Trial-level gait numbers by column name (`gait_duty_factor_mean`, ...; None where
    /// not measured). Manifests written before the gait stage have none.
    #[serde(default)]
    pub gait: BTreeMap<String, Option<f64>>,
    /// Warnings joined by `; `.
    pub warnings: String,
}

impl SummaryRow {
    /// Whether the trial failed.
    pub fn is_failed(&self) -> bool {
        self.status != "ok" || self.error.is_some()
    }

    /// A finite gait column `name` (`gait_duty_factor_mean`, ...).
    pub fn gait(&self, name: &str) -> Option<f64> {
        self.gait
            .get(name)
            .copied()
            .flatten()
            .filter(|v| v.is_finite())
    }

    /// A finite fitted value `field` of `variant`.
    pub fn fit(&self, variant: &str, field: &str) -> Option<f64> {
        self.fits
            .get(variant)
            .and_then(|m| m.get(field))
            .copied()
            .flatten()
            .filter(|v| v.is_finite())
    }
}

/// One trial of the batch report: its summary and the link to its own report.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BatchRow {
    /// The summary line.
    pub summary: SummaryRow,
    /// The trial's report relative to the batch report (`<id>/report.html`); only
    /// relative paths become links.
    pub report_href: Option<String>,
}

/// Everything the batch report shows.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BatchReport {
    /// Page title, e.g. the archive's name.
    pub title: String,
    /// One row per trial, any order (the report sorts by id).
    pub rows: Vec<BatchRow>,
}

#[derive(Debug, Clone, Serialize)]
struct BatchPage {
    title: String,
    subtitle: String,
    trials: Table,
    failures: Table,
    q_strain: Figure,
    q_slip: Figure,
    speed: Figure,
}

/// Variants in the order of the analysis; others follow alphabetically.
const VARIANT_ORDER: [&str; 5] = ["slip", "strain", "both", "both_clip", "measured_strain"];

/// A numeric column: header, value per row, decimals.
type Column<'a> = (String, Box<dyn Fn(&BatchRow) -> Option<f64> + 'a>, usize);

/// The batch report as a self-contained HTML page.
pub fn batch_html(report: &BatchReport) -> Result<String, ReportError> {
    let rows = sorted_rows(report);
    let variants = variant_names(&rows);
    let columns = numeric_columns(&rows, &variants);
    let trials = trials_table(&rows, &columns);
    let failures = failures_table(&rows);
    let (q_strain, q_slip) = q_distributions(&rows, &variants)?;
    let speed = speed_distribution(&rows)?;
    let page = BatchPage {
        title: batch_title(report),
        subtitle: batch_subtitle(&rows),
        trials,
        failures,
        q_strain,
        q_slip,
        speed,
    };
    page::render("batch.html", &page)
}

/// The trials sorted by id.
fn sorted_rows(report: &BatchReport) -> Vec<&BatchRow> {
    let mut rows: Vec<&BatchRow> = report.rows.iter().collect();
    rows.sort_by(|a, b| a.summary.id.cmp(&b.summary.id));
    rows
}

/// The fitted variants of any trial: those of [`VARIANT_ORDER`] in that order, then the
/// others alphabetically.
fn variant_names(rows: &[&BatchRow]) -> Vec<String> {
    let mut variants: Vec<String> = VARIANT_ORDER
        .iter()
        .filter(|v| rows.iter().any(|r| r.summary.fits.contains_key(**v)))
        .map(|v| (*v).to_string())
        .collect();
    let mut others: Vec<String> = rows
        .iter()
        .flat_map(|r| r.summary.fits.keys())
        .filter(|k| !VARIANT_ORDER.contains(&k.as_str()))
        .cloned()
        .collect();
    others.sort();
    others.dedup();
    variants.extend(others);
    variants
}

/// The numeric columns of the trials table: the motion numbers, then per variant each
/// fitted value that some trial has.
fn numeric_columns(rows: &[&BatchRow], variants: &[String]) -> Vec<Column<'static>> {
    let mut columns: Vec<Column<'static>> = vec![
        (
            "frames".into(),
            Box::new(|r: &BatchRow| r.summary.frames.map(|f| f as f64)),
            0,
        ),
        (
            "duration (s)".into(),
            Box::new(|r: &BatchRow| r.summary.duration_s),
            2,
        ),
        (
            "speed (m/min)".into(),
            Box::new(|r: &BatchRow| r.summary.speed_mps.map(|v| v * 60.0)),
            3,
        ),
        (
            "speed (body lengths/min)".into(),
            Box::new(|r: &BatchRow| r.summary.body_lengths_per_min),
            2,
        ),
        (
            "efficiency".into(),
            Box::new(|r: &BatchRow| r.summary.efficiency),
            3,
        ),
    ];
    for (name, header, scale, digits) in [
        ("gait_duty_factor_mean", "duty factor", 1.0, 3),
        ("gait_stride_length_m_mean", "stride per cycle (mm)", 1e3, 2),
    ] {
        if rows.iter().any(|r| r.summary.gait(name).is_some()) {
            columns.push((
                header.into(),
                Box::new(move |r: &BatchRow| r.summary.gait(name).map(|v| v * scale)),
                digits,
            ));
        }
    }
    for v in variants {
        for (field, header, scale, digits) in [
            ("q_strain", "Q_strain", 1.0, 4),
            ("q_slip", "Q_slip", 1.0, 4),
            ("eps_floor", "eps_floor", 1.0, 4),
            ("rmse_position_m", "RMSE x (mm)", 1e3, 3),
        ] {
            if rows.iter().any(|r| r.summary.fit(v, field).is_some()) {
                let v = v.clone();
                columns.push((
                    format!("{header} ({v})"),
                    Box::new(move |r: &BatchRow| r.summary.fit(&v, field).map(|x| x * scale)),
                    digits,
                ));
            }
        }
    }
    columns
}

/// The trials table: one row per trial, then min/median/max footers.
fn trials_table(rows: &[&BatchRow], columns: &[Column<'_>]) -> Table {
    let mut headers: Vec<&str> = vec!["trial", "status"];
    headers.extend(columns.iter().map(|c| c.0.as_str()));
    headers.push("warnings");
    let mut trials = Table::new("trials", &headers, "No trials.");
    for r in rows {
        trials.rows.push(trial_row(r, columns));
    }
    if !rows.is_empty() {
        trials.foot = summary_footers(rows, columns);
    }
    trials
}

/// One trial's row: id (linked to its report), status, the columns and its warnings.
fn trial_row(r: &BatchRow, columns: &[Column<'_>]) -> Vec<Cell> {
    let mut cells = vec![
        Cell {
            href: r.report_href.as_deref().and_then(relative_href),
            ..Cell::text(r.summary.id.clone())
        },
        Cell::text(if r.summary.is_failed() {
            "failed"
        } else {
            "ok"
        }),
    ];
    cells.extend(
        columns
            .iter()
            .map(|(_, f, d)| Cell::num(f(r).map_or("-".into(), |v| num(v, *d)))),
    );
    cells.push(Cell::text(r.summary.warnings.clone()));
    cells
}

/// The footer rows: minimum, median and maximum of each column over the trials.
fn summary_footers(rows: &[&BatchRow], columns: &[Column<'_>]) -> Vec<Vec<Cell>> {
    let mut foot = Vec::new();
    for (label, pick) in [("min", 0usize), ("median", 1), ("max", 2)] {
        let mut cells = vec![Cell::text(label), Cell::text("")];
        for (_, f, d) in columns {
            let values: Vec<f64> = rows.iter().filter_map(|r| f(r)).collect();
            let v = match pick {
                0 => plot::finite_range(values.iter().copied()).map(|r| r.0),
                1 => plot::median(&values),
                _ => plot::finite_range(values.iter().copied()).map(|r| r.1),
            };
            cells.push(Cell::num(v.map_or("-".into(), |v| num(v, *d))));
        }
        cells.push(Cell::text(""));
        foot.push(cells);
    }
    foot
}

/// The failures table: id, source and error of each failed trial.
fn failures_table(rows: &[&BatchRow]) -> Table {
    let mut failures = Table::new("failures", &["trial", "source", "error"], "No failures.");
    for r in rows.iter().filter(|r| r.summary.is_failed()) {
        failures.rows.push(vec![
            Cell::text(r.summary.id.clone()),
            Cell::text(r.summary.source.clone()),
            Cell::text(
                r.summary
                    .error
                    .clone()
                    .unwrap_or_else(|| format!("status `{}`", r.summary.status)),
            ),
        ]);
    }
    failures
}

/// The finite values of `field` per variant, leaving out variants without any.
fn fit_groups(rows: &[&BatchRow], variants: &[String], field: &str) -> Vec<(String, Vec<f64>)> {
    variants
        .iter()
        .map(|v| {
            (
                v.clone(),
                rows.iter()
                    .filter_map(|r| r.summary.fit(v, field))
                    .collect::<Vec<_>>(),
            )
        })
        .filter(|(_, vals)| !vals.is_empty())
        .collect()
}

/// The strip plots of Q_strain and Q_slip, one row per fitted variant.
fn q_distributions(
    rows: &[&BatchRow],
    variants: &[String],
) -> Result<(Figure, Figure), ReportError> {
    let q_strain = plot::strip_plot(
        "q-strain-distribution",
        "Q_strain per trial (dots) and its median (bar), one row per fitted variant.",
        "Q_strain (-)",
        &fit_groups(rows, variants, "q_strain"),
    )?;
    let q_slip = plot::strip_plot(
        "q-slip-distribution",
        "Q_slip per trial (dots) and its median (bar), one row per fitted variant.",
        "Q_slip (-)",
        &fit_groups(rows, variants, "q_slip"),
    )?;
    Ok((q_strain, q_slip))
}

/// The histogram of the trials' mean speeds, m/min.
fn speed_distribution(rows: &[&BatchRow]) -> Result<Figure, ReportError> {
    let speeds: Vec<f64> = rows
        .iter()
        .filter_map(|r| r.summary.speed_mps)
        .map(|v| v * 60.0)
        .collect();
    plot::histogram(
        "speed-distribution",
        "Mean speed of the trials.",
        "mean speed (m/min)",
        &speeds,
    )
}

/// `Batch <title>`, or `Batch` without a title.
fn batch_title(report: &BatchReport) -> String {
    if report.title.is_empty() {
        "Batch".into()
    } else {
        format!("Batch {}", report.title)
    }
}

/// Counts of trials, ok and failed.
fn batch_subtitle(rows: &[&BatchRow]) -> String {
    let n_failed = rows.iter().filter(|r| r.summary.is_failed()).count();
    format!(
        "{} trials, {} ok, {} failed.",
        rows.len(),
        rows.len() - n_failed,
        n_failed
    )
}
