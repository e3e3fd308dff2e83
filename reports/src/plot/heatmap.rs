//! Heatmaps (kymographs, sweep grids): colour scales, block means down to the cell budget,
//! cells as one `<path>` per colour under plotters' axes, and the colour bar.

use std::fmt::Write as _;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::{
    COLOUR_LEVELS, FONT, Figure, MAX_HEATMAP_CELLS, MAX_HEATMAP_COLUMNS, MAX_HEATMAP_ROWS, WIDTH,
    finite_range, padded, plot_err,
};
use crate::ReportError;
use crate::colour::{self, NO_DATA, Ramp};

const COLOUR_BAR_WIDTH: u32 = 130;

/// How a heatmap's rows map onto its y axis.
#[derive(Debug, Clone)]
pub enum HeatY {
    /// Rows are numbered 1..=n (segments, body elements); `first_at_top` puts row 1 (the
    /// head) at the top.
    Index {
        /// Axis description.
        desc: String,
        /// Row 1 at the top.
        first_at_top: bool,
    },
    /// Rows evenly cover `lo..hi`, row 0 at the bottom (a sweep grid).
    Range {
        /// Axis description.
        desc: String,
        /// Lower edge of row 0.
        lo: f64,
        /// Upper edge of the last row.
        hi: f64,
    },
}

/// A heatmap's colour scale.
#[derive(Debug, Clone)]
pub struct Scale {
    /// Ramp.
    pub ramp: Ramp,
    /// Value at the ramp's start.
    pub lo: f64,
    /// Value at the ramp's end.
    pub hi: f64,
    /// Colour-bar description with unit.
    pub desc: String,
    /// For [`Ramp::Binary`]: names of the two classes (value < 0.5, >= 0.5).
    pub classes: Option<[String; 2]>,
}

impl Scale {
    /// A continuous scale over the finite values of `rows` (symmetric about 0 for
    /// [`Ramp::Diverging`]); `None` when there is no finite value.
    pub fn auto(ramp: Ramp, rows: &[Vec<f64>], desc: &str) -> Option<Self> {
        let (lo, hi) = finite_range(rows.iter().flatten().copied())?;
        let (lo, hi) = if ramp == Ramp::Diverging {
            let m = lo.abs().max(hi.abs());
            if m > 0.0 { (-m, m) } else { (-1.0, 1.0) }
        } else {
            padded((lo, hi), 0.0)
        };
        Some(Self {
            ramp,
            lo,
            hi,
            desc: desc.into(),
            classes: None,
        })
    }

    /// Two classes, value 0 and 1.
    pub fn binary(desc: &str, classes: [&str; 2]) -> Self {
        Self {
            ramp: Ramp::Binary,
            lo: 0.0,
            hi: 1.0,
            desc: desc.into(),
            classes: Some(classes.map(String::from)),
        }
    }

    fn levels(&self) -> usize {
        if self.ramp == Ramp::Binary {
            2
        } else {
            COLOUR_LEVELS
        }
    }

    /// Colour level of `v`, `None` for NaN.
    fn level(&self, v: f64) -> Option<usize> {
        if !v.is_finite() {
            return None;
        }
        let n = self.levels();
        let t = ((v - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0);
        Some(((t * n as f64) as usize).min(n - 1))
    }

    fn level_colour(&self, level: usize) -> RGBColor {
        self.ramp.at((level as f64 + 0.5) / self.levels() as f64)
    }
}

/// A matrix drawn as coloured cells with a colour bar.
#[derive(Debug, Clone)]
pub struct Heatmap<'a> {
    /// `data-plot` name.
    pub name: &'a str,
    /// Caption.
    pub caption: &'a str,
    /// `rows[r][c]`; all rows the same length.
    pub rows: &'a [Vec<f64>],
    /// Data x of the left edge of column 0 and the right edge of the last column.
    pub x_range: (f64, f64),
    /// x axis description.
    pub x_desc: &'a str,
    /// y axis.
    pub y: HeatY,
    /// Colours (see [`Scale::auto`]).
    pub scale: Scale,
    /// Height, px.
    pub height: u32,
}

/// Block means of `values` into `n_out` bins, ignoring NaN.
fn block_means(values: &[f64], n_out: usize) -> Vec<f64> {
    let n = values.len();
    (0..n_out)
        .map(|j| {
            let (a, b) = (j * n / n_out, ((j + 1) * n / n_out).max(j * n / n_out + 1));
            let (sum, count) = values[a..b.min(n)]
                .iter()
                .filter(|v| v.is_finite())
                .fold((0.0, 0usize), |(s, c), v| (s + v, c + 1));
            if count == 0 {
                f64::NAN
            } else {
                sum / count as f64
            }
        })
        .collect()
}

/// Rows and columns reduced to the heatmap budget, by block means.
pub fn downsample(rows: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n_rows = rows.len();
    let n_cols = rows.first().map_or(0, Vec::len);
    let rows_out = n_rows.min(MAX_HEATMAP_ROWS);
    let cols_out = n_cols
        .min(MAX_HEATMAP_COLUMNS)
        .min((MAX_HEATMAP_CELLS / rows_out.max(1)).max(1));
    let cols: Vec<Vec<f64>> = rows.iter().map(|r| block_means(r, cols_out)).collect();
    if rows_out == n_rows {
        return cols;
    }
    (0..rows_out)
        .map(|i| {
            let (a, b) = (i * n_rows / rows_out, (i + 1) * n_rows / rows_out);
            (0..cols_out)
                .map(|j| {
                    let column: Vec<f64> = cols[a..b.max(a + 1)].iter().map(|r| r[j]).collect();
                    block_means(&column, 1)[0]
                })
                .collect()
        })
        .collect()
}

/// A heatmap's chart: f64 axes on the SVG backend.
type HeatChart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws a heatmap with its colour bar.
pub fn heatmap(h: &Heatmap<'_>) -> Result<Figure, ReportError> {
    if let Some(note) = undrawable(h) {
        return Ok(Figure::note(h.name, h.caption, note));
    }
    let cells = downsample(h.rows);
    let rows = RowAxis::new(h, cells.len());
    let mut svg = String::new();
    let runs = draw_heatmap(h, &cells, &rows, &mut svg)?;
    insert_under_axes(&mut svg, &cell_group(h, &runs), h.name)?;
    Ok(Figure {
        note: heatmap_note(h, &cells),
        ..Figure::drawn(h.name, h.caption, svg)
    })
}

/// Why `h` cannot be drawn, as the figure's note: no data, rows of different lengths, no
/// finite time axis, or no finite value.
fn undrawable(h: &Heatmap<'_>) -> Option<String> {
    let n_rows = h.rows.len();
    let n_cols = h.rows.first().map_or(0, Vec::len);
    if n_rows == 0 || n_cols == 0 {
        return Some("No data to plot.".into());
    }
    if let Some(bad) = h.rows.iter().position(|r| r.len() != n_cols) {
        return Some(format!(
            "Rows differ in length (row 1: {n_cols}, row {}: {}); not drawn.",
            bad + 1,
            h.rows[bad].len()
        ));
    }
    if !h.x_range.0.is_finite() || !h.x_range.1.is_finite() {
        return Some("No finite time axis.".into());
    }
    if !h.rows.iter().flatten().any(|v| v.is_finite()) {
        return Some("No finite data to plot.".into());
    }
    None
}

/// Where a heatmap's rows sit on its y axis.
struct RowAxis {
    /// Rows of the data (before block means).
    n_rows: usize,
    /// Lower end of the y axis.
    y0: f64,
    /// Upper end of the y axis.
    y1: f64,
    /// Edges of the drawn rows, `rows_out + 1` of them, in row coordinates.
    edges: Vec<f64>,
    /// Rows are numbered (an index axis).
    index: bool,
    /// Row 1 at the top (an index axis with the head at the top).
    first_at_top: bool,
}

impl RowAxis {
    /// The y axis of `h` with its data rows drawn as `rows_out` rows of cells.
    fn new(h: &Heatmap<'_>, rows_out: usize) -> Self {
        let n_rows = h.rows.len();
        let (y0, y1, edges): (f64, f64, Vec<f64>) = match &h.y {
            HeatY::Index { .. } => (
                0.5,
                n_rows as f64 + 0.5,
                (0..=rows_out)
                    .map(|i| 0.5 + (i * n_rows / rows_out) as f64)
                    .collect(),
            ),
            HeatY::Range { lo, hi, .. } => {
                let (lo, hi) = padded((*lo, *hi), 0.0);
                (
                    lo,
                    hi,
                    (0..=rows_out)
                        .map(|i| lo + (hi - lo) * i as f64 / rows_out as f64)
                        .collect(),
                )
            }
        };
        Self {
            n_rows,
            y0,
            y1,
            edges,
            index: matches!(h.y, HeatY::Index { .. }),
            first_at_top: matches!(
                h.y,
                HeatY::Index {
                    first_at_top: true,
                    ..
                }
            ),
        }
    }

    /// A row edge in axis coordinates: on a head-at-top index axis, row r sits at n - r.
    fn axis_y(&self, e: f64) -> f64 {
        if self.first_at_top {
            self.n_rows as f64 + 1.0 - e
        } else {
            e
        }
    }

    /// Tick label of an index axis: the row number at a whole tick inside the rows, else
    /// nothing.
    fn index_label(&self, v: f64) -> String {
        let k = v.round();
        if (v - k).abs() > 1e-9 || k < 1.0 || k > self.n_rows as f64 {
            return String::new();
        }
        format!("{}", self.axis_y(k) as i64)
    }
}

/// Description of the y axis.
fn y_desc(y: &HeatY) -> &str {
    match y {
        HeatY::Index { desc, .. } | HeatY::Range { desc, .. } => desc,
    }
}

/// Draws the axes and the colour bar into `svg` and returns the cells as path data: one
/// string per colour level, the last for cells without data.
fn draw_heatmap(
    h: &Heatmap<'_>,
    cells: &[Vec<f64>],
    rows: &RowAxis,
    svg: &mut String,
) -> Result<Vec<String>, ReportError> {
    let err = plot_err(h.name);
    let x = padded(h.x_range, 0.0);
    let root = SVGBackend::with_string(svg, (WIDTH, h.height)).into_drawing_area();
    let (main, bar) = root.split_horizontally(WIDTH - COLOUR_BAR_WIDTH);
    let chart = heat_axes(&main, h, rows, x)?;
    let runs = cell_runs(&chart, &h.scale, cells, rows, x);
    colour_bar(&bar, &h.scale, h.name)?;
    root.present().map_err(&err)?;
    Ok(runs)
}

/// Builds the chart on `main` and draws its axes: `x` along x, the rows along y
/// (numbered on an index axis), no grid.
fn heat_axes<'a, 'b>(
    main: &'a DrawingArea<SVGBackend<'b>, Shift>,
    h: &Heatmap<'_>,
    rows: &RowAxis,
    (x0, x1): (f64, f64),
) -> Result<HeatChart<'a, 'b>, ReportError> {
    let err = plot_err(h.name);
    let index_fmt = |v: &f64| rows.index_label(*v);
    let mut chart = ChartBuilder::on(main)
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(78)
        .build_cartesian_2d(x0..x1, rows.y0..rows.y1)
        .map_err(&err)?;
    {
        let mut mesh = chart.configure_mesh();
        mesh.disable_mesh()
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .x_desc(h.x_desc)
            .y_desc(y_desc(&h.y));
        if rows.index {
            mesh.y_label_formatter(&index_fmt);
        }
        mesh.draw().map_err(&err)?;
    }
    Ok(chart)
}

/// The cells as path data in pixels of `chart`, one string per colour level (the last for
/// no data): each row's runs of one level become one rectangle.
fn cell_runs(
    chart: &HeatChart<'_, '_>,
    scale: &Scale,
    cells: &[Vec<f64>],
    rows: &RowAxis,
    (x0, x1): (f64, f64),
) -> Vec<String> {
    let cols_out = cells[0].len();
    let mut runs: Vec<String> = vec![String::new(); scale.levels() + 1];
    let px = |x: f64| chart.backend_coord(&(x, rows.y0)).0;
    let py = |y: f64| chart.backend_coord(&(x0, y)).1;
    let col_px: Vec<i32> = (0..=cols_out)
        .map(|j| px(x0 + (x1 - x0) * j as f64 / cols_out as f64))
        .collect();
    for (i, row) in cells.iter().enumerate() {
        let (ya, yb) = (
            py(rows.axis_y(rows.edges[i])),
            py(rows.axis_y(rows.edges[i + 1])),
        );
        let (top, bottom) = (ya.min(yb), ya.max(yb));
        if bottom <= top {
            continue;
        }
        push_row_runs(&mut runs, scale, row, &col_px, (top, bottom));
    }
    runs
}

/// Appends one row of cells, `top` to `bottom` px, to `runs`: neighbouring cells of one
/// colour level merge into one rectangle.
#[inline]
fn push_row_runs(
    runs: &mut [String],
    scale: &Scale,
    row: &[f64],
    col_px: &[i32],
    (top, bottom): (i32, i32),
) {
    let cols_out = row.len();
    let mut j = 0;
    while j < cols_out {
        let level = scale.level(row[j]);
        let start = j;
        while j < cols_out && scale.level(row[j]) == level {
            j += 1;
        }
        let (left, right) = (col_px[start], col_px[j]);
        if right > left {
            let slot = level.unwrap_or(scale.levels());
            let _ = write!(
                runs[slot],
                "M{left} {top}h{}v{}h-{}z",
                right - left,
                bottom - top,
                right - left
            );
        }
    }
}

/// The SVG group of the cells: a white background, then one `<path>` per colour level
/// used (grey for no data).
fn cell_group(h: &Heatmap<'_>, runs: &[String]) -> String {
    let mut group = format!(
        "<rect x=\"0\" y=\"0\" width=\"{WIDTH}\" height=\"{}\" fill=\"#ffffff\"/>\n<g class=\"cells\" shape-rendering=\"crispEdges\">\n",
        h.height
    );
    for (slot, d) in runs.iter().enumerate() {
        if d.is_empty() {
            continue;
        }
        let c = if slot == h.scale.levels() {
            NO_DATA
        } else {
            h.scale.level_colour(slot)
        };
        let _ = writeln!(group, "<path fill=\"{}\" d=\"{d}\"/>", colour::hex(c));
    }
    group.push_str("</g>\n");
    group
}

/// Puts the cells first, under plotters' axes: right after the opening `<svg ...>` tag.
pub(super) fn insert_under_axes(
    svg: &mut String,
    group: &str,
    name: &str,
) -> Result<(), ReportError> {
    let at = svg
        .find("<svg")
        .and_then(|s| svg[s..].find('>').map(|e| s + e + 1))
        .ok_or_else(|| ReportError::Plot {
            plot: name.into(),
            message: "backend wrote no <svg> element".into(),
        })?;
    svg.insert_str(at, &format!("\n{group}"));
    Ok(())
}

/// The figure's note: the block means shown, if the data was reduced, and what grey
/// cells mean, if there are any.
fn heatmap_note(h: &Heatmap<'_>, cells: &[Vec<f64>]) -> Option<String> {
    let n_rows = h.rows.len();
    let n_cols = h.rows.first().map_or(0, Vec::len);
    let (rows_out, cols_out) = (cells.len(), cells[0].len());
    let mut notes = Vec::new();
    if cols_out < n_cols || rows_out < n_rows {
        notes.push(format!(
            "Shown as {rows_out} x {cols_out} block means of {n_rows} x {n_cols} samples."
        ));
    }
    if h.rows.iter().flatten().any(|v| !v.is_finite()) {
        notes.push("Grey cells: no data.".into());
    }
    (!notes.is_empty()).then(|| notes.join(" "))
}

/// Draws the colour bar: one rectangle per colour level, labelled with the values (or the
/// two class names of a binary scale).
fn colour_bar(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    scale: &Scale,
    name: &str,
) -> Result<(), ReportError> {
    let err = plot_err(name);
    let binary = scale.classes.clone();
    let (lo, hi) = if binary.is_some() {
        (-0.5, 1.5)
    } else {
        (scale.lo, scale.hi)
    };
    let class_fmt = |v: &f64| match &binary {
        Some(names) if v.abs() < 1e-9 => names[0].clone(),
        Some(names) if (v - 1.0).abs() < 1e-9 => names[1].clone(),
        Some(_) => String::new(),
        None => format!("{v:.3}"),
    };
    let mut chart = ChartBuilder::on(area)
        .margin_top(12)
        .margin_bottom(56)
        .margin_right(4)
        .y_label_area_size(if binary.is_some() { 90 } else { 96 })
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(&err)?;
    {
        let mut mesh = chart.configure_mesh();
        mesh.disable_mesh()
            .disable_x_axis()
            .label_style((FONT, 12))
            .axis_desc_style((FONT, 13))
            .y_desc(scale.desc.as_str())
            .y_label_formatter(&class_fmt);
        if binary.is_some() {
            mesh.y_labels(3);
        }
        mesh.draw().map_err(&err)?;
    }
    let n = scale.levels();
    let step = (hi - lo) / n as f64;
    chart
        .draw_series((0..n).map(|k| {
            let a = lo + step * k as f64;
            Rectangle::new(
                [(0.15, a), (0.85, a + step)],
                scale.level_colour(k).filled(),
            )
        }))
        .map_err(&err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    // Guards the heatmap budget: 12 x 6000 becomes 12 x 800; 150 x 1800 fits the cell budget.
    #[test]
    fn downsample_budget() {
        let rows = vec![vec![1.0; 6000]; 12];
        let d = downsample(&rows);
        assert_eq!((d.len(), d[0].len()), (12, 800));
        let rows = vec![vec![1.0; 1800]; 150];
        let d = downsample(&rows);
        assert!(d.len() * d[0].len() <= MAX_HEATMAP_CELLS);
        // Block means ignore NaN: [1, NaN, 3] in one block is 2.
        assert_eq!(block_means(&[1.0, f64::NAN, 3.0], 1), vec![2.0]);
    }
}
