//! Plots as inline SVG strings, drawn with plotters' SVG backend.
//!
//! Axes, ticks and labels are plotters' `<text>` and `<polyline>` elements (so text stays
//! selectable). Heatmap cells are the one exception: plotters writes one `<rect>` of about
//! 100 bytes per cell, so a 12 x 800 kymograph would cost 1 MB; here cells are quantised to
//! [`COLOUR_LEVELS`] colours, merged into runs along each row and written as one `<path>`
//! per colour (about 15 bytes per run) underneath plotters' axes.
//!
//! Data that cannot be drawn (no finite value, mismatched lengths) gives a [`Figure`] with a
//! note instead of an SVG, never an error: errors are reserved for a failing backend.

use std::fmt::Write as _;

use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;

use crate::ReportError;
use crate::colour::{self, MEASURED, NO_DATA, Ramp};

/// Width of every plot, px.
pub const WIDTH: u32 = 860;
/// Height of a line plot, px.
pub const HEIGHT: u32 = 340;
/// A line keeps at most this many points (min/max per bucket, so peaks survive).
pub const MAX_LINE_POINTS: usize = 1600;
/// A heatmap keeps at most this many columns (block means along time).
pub const MAX_HEATMAP_COLUMNS: usize = 800;
/// A heatmap keeps at most this many rows.
pub const MAX_HEATMAP_ROWS: usize = 150;
/// A heatmap keeps at most this many cells (columns are reduced further to fit).
pub const MAX_HEATMAP_CELLS: usize = 40_000;
/// Colours of a continuous heatmap scale.
pub const COLOUR_LEVELS: usize = 32;
const COLOUR_BAR_WIDTH: u32 = 130;
const FONT: &str = "sans-serif";
/// Dashed lines are drawn with this opacity as a marker and turned into one
/// `stroke-dasharray` polyline afterwards: plotters' own dashed series writes one
/// `<polyline>` per dash, which for a 6000-sample trial costs about 100 kB per line.
const DASH_ALPHA: f64 = 0.999;
const DASH_MARK: &str = "opacity=\"0.999\"";
const DASH_STYLE: &str = "opacity=\"1\" stroke-dasharray=\"7 4\"";

/// One entry of a plot's HTML legend.
#[derive(Debug, Clone, Serialize)]
pub struct LegendEntry {
    /// Series name (escaped by the template).
    pub label: String,
    /// `#rrggbb`.
    pub colour: String,
    /// Drawn dashed.
    pub dashed: bool,
}

/// A plot ready for the page: an inline SVG, or a note saying why there is none.
#[derive(Debug, Clone, Serialize)]
pub struct Figure {
    /// `data-plot` name, stable for tests.
    pub name: String,
    /// Caption (escaped by the template).
    pub caption: String,
    /// The drawing.
    pub svg: Option<String>,
    /// Why nothing was drawn, or what was left out.
    pub note: Option<String>,
    /// Series names and colours.
    pub legend: Vec<LegendEntry>,
}

impl Figure {
    /// A figure with nothing drawn.
    pub fn note(name: &str, caption: &str, note: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            caption: caption.into(),
            svg: None,
            note: Some(note.into()),
            legend: Vec::new(),
        }
    }
}

fn plot_err<E: std::fmt::Display>(name: &str) -> impl Fn(E) -> ReportError + '_ {
    move |e| ReportError::Plot {
        plot: name.to_string(),
        message: e.to_string(),
    }
}

/// Range of the finite values, or `None`.
pub fn finite_range(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// Widens an empty range so plotters can draw it; adds `margin` (share of the span) on
/// both sides.
fn padded((lo, hi): (f64, f64), margin: f64) -> (f64, f64) {
    let span = hi - lo;
    if span.abs() <= f64::EPSILON * lo.abs().max(1.0) * 16.0 {
        let d = if lo.abs() > 0.0 { lo.abs() * 0.05 } else { 1.0 };
        return (lo - d, hi + d);
    }
    (lo - span * margin, hi + span * margin)
}

/// A series of a line plot.
#[derive(Debug, Clone)]
pub struct Line<'a> {
    /// Legend label.
    pub label: String,
    /// Abscissae.
    pub x: &'a [f64],
    /// Ordinates (same length as `x`).
    pub y: &'a [f64],
    /// Colour.
    pub colour: RGBColor,
    /// Stroke width, px.
    pub width: u32,
    /// Dashed stroke.
    pub dashed: bool,
}

impl<'a> Line<'a> {
    /// A solid line of width 2.
    pub fn new(label: impl Into<String>, x: &'a [f64], y: &'a [f64], colour: RGBColor) -> Self {
        Self {
            label: label.into(),
            x,
            y,
            colour,
            width: 2,
            dashed: false,
        }
    }

    /// The measured series: black, width 2, dashed as in Fig. 33, 34, 36.
    pub fn measured(label: impl Into<String>, x: &'a [f64], y: &'a [f64]) -> Self {
        Self {
            dashed: true,
            ..Self::new(label, x, y, MEASURED)
        }
    }
}

/// Splits a series at non-finite points into finite pieces.
fn finite_pieces(x: &[f64], y: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let mut pieces = Vec::new();
    let mut cur = Vec::new();
    for (&a, &b) in x.iter().zip(y) {
        if a.is_finite() && b.is_finite() {
            cur.push((a, b));
        } else if !cur.is_empty() {
            pieces.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        pieces.push(cur);
    }
    pieces
}

/// Keeps at most `max` points: the minimum and maximum of each bucket, in order, so a
/// decimated line still reaches every peak.
pub fn decimate(points: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    if points.len() <= max || max < 4 {
        return points.to_vec();
    }
    let buckets = max / 2;
    let mut out = Vec::with_capacity(max);
    for b in 0..buckets {
        let start = b * points.len() / buckets;
        let end = ((b + 1) * points.len() / buckets).max(start + 1);
        let chunk = &points[start..end];
        let (mut imin, mut imax) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[imin].1 {
                imin = i;
            }
            if p.1 > chunk[imax].1 {
                imax = i;
            }
        }
        let (a, b) = if imin <= imax {
            (imin, imax)
        } else {
            (imax, imin)
        };
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    out
}

/// Axis descriptions, units included (`"time (s)"`).
#[derive(Debug, Clone, Copy)]
pub struct Axes<'a> {
    /// x axis.
    pub x: &'a str,
    /// y axis.
    pub y: &'a str,
}

/// Lines cut into finite, decimated pieces, with their joint ranges.
struct Prepared<'l, 'a> {
    drawn: Vec<(&'l Line<'a>, Vec<Vec<(f64, f64)>>)>,
    notes: Vec<String>,
    ranges: Option<((f64, f64), (f64, f64))>,
}

fn prepare<'l, 'a>(lines: &'l [Line<'a>]) -> Prepared<'l, 'a> {
    let mut notes = Vec::new();
    let mut drawn = Vec::new();
    for line in lines {
        if line.x.len() != line.y.len() {
            notes.push(format!(
                "`{}` not drawn: {} values for {} abscissae",
                line.label,
                line.y.len(),
                line.x.len()
            ));
            continue;
        }
        let pieces: Vec<Vec<(f64, f64)>> = finite_pieces(line.x, line.y)
            .iter()
            .map(|p| decimate(p, MAX_LINE_POINTS))
            .collect();
        if pieces.is_empty() {
            notes.push(format!("`{}` has no finite values", line.label));
            continue;
        }
        drawn.push((line, pieces));
    }
    let all = || {
        drawn
            .iter()
            .flat_map(|(_, p): &(&Line<'_>, Vec<Vec<(f64, f64)>>)| p.iter().flatten())
    };
    let ranges = match (
        finite_range(all().map(|p| p.0)),
        finite_range(all().map(|p| p.1)),
    ) {
        (Some(x), Some(y)) => Some((x, y)),
        _ => None,
    };
    Prepared {
        drawn,
        notes,
        ranges,
    }
}

fn no_data_note(notes: &[String]) -> String {
    let mut note = "No finite data to plot.".to_string();
    for n in notes {
        note.push(' ');
        note.push_str(n);
        note.push('.');
    }
    note
}

fn draw_lines(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    name: &str,
    axes: Axes<'_>,
    p: &Prepared<'_, '_>,
    x_range: (f64, f64),
) -> Result<(), ReportError> {
    let Some((_, yr)) = p.ranges else {
        return Ok(());
    };
    let err = plot_err(name);
    let (x0, x1) = padded(x_range, 0.0);
    let (y0, y1) = padded(yr, 0.05);
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(78)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .light_line_style(RGBColor(0xee, 0xee, 0xee))
        .bold_line_style(RGBColor(0xdd, 0xdd, 0xdd))
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .x_desc(axes.x)
        .y_desc(axes.y)
        .draw()
        .map_err(&err)?;
    // Solid lines first, so the dashed measured data stays visible on top.
    let order = p
        .drawn
        .iter()
        .filter(|(l, _)| !l.dashed)
        .chain(p.drawn.iter().filter(|(l, _)| l.dashed));
    for (line, pieces) in order {
        let colour = if line.dashed {
            line.colour.mix(DASH_ALPHA)
        } else {
            line.colour.to_rgba()
        };
        let style = ShapeStyle::from(colour).stroke_width(line.width);
        for piece in pieces {
            if piece.len() == 1 {
                chart
                    .draw_series(std::iter::once(Circle::new(piece[0], 3, style.filled())))
                    .map_err(&err)?;
            } else {
                chart
                    .draw_series(LineSeries::new(piece.iter().copied(), style))
                    .map_err(&err)?;
            }
        }
    }
    Ok(())
}

fn legend(drawn: &[(&Line<'_>, Vec<Vec<(f64, f64)>>)]) -> Vec<LegendEntry> {
    let mut out: Vec<LegendEntry> = Vec::new();
    for (l, _) in drawn {
        if !out.iter().any(|e| e.label == l.label) {
            out.push(LegendEntry {
                label: l.label.clone(),
                colour: colour::hex(l.colour),
                dashed: l.dashed,
            });
        }
    }
    out
}

/// Lines over a common x axis. Non-finite samples leave gaps; a lone finite sample is
/// drawn as a dot.
pub fn line_plot(
    name: &str,
    caption: &str,
    axes: Axes<'_>,
    lines: &[Line<'_>],
) -> Result<Figure, ReportError> {
    let p = prepare(lines);
    let Some((xr, _)) = p.ranges else {
        return Ok(Figure::note(name, caption, no_data_note(&p.notes)));
    };
    let err = plot_err(name);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        draw_lines(&root, name, axes, &p, xr)?;
        root.present().map_err(&err)?;
    }
    let svg = svg.replace(DASH_MARK, DASH_STYLE);
    Ok(Figure {
        name: name.into(),
        caption: caption.into(),
        svg: Some(svg),
        note: (!p.notes.is_empty()).then(|| p.notes.join("; ")),
        legend: if p.drawn.len() > 1 {
            legend(&p.drawn)
        } else {
            Vec::new()
        },
    })
}

/// Panels stacked over one shared x range (as the position-over-velocity columns of
/// Fig. 32, 33 and 36); a panel without finite data is left out.
pub fn line_panels(
    name: &str,
    caption: &str,
    panels: &[(Axes<'_>, Vec<Line<'_>>)],
) -> Result<Figure, ReportError> {
    let prepared: Vec<(Axes<'_>, Prepared<'_, '_>)> =
        panels.iter().map(|(a, l)| (*a, prepare(l))).collect();
    let notes: Vec<String> = prepared.iter().flat_map(|p| p.1.notes.clone()).collect();
    let shown: Vec<&(Axes<'_>, Prepared<'_, '_>)> =
        prepared.iter().filter(|p| p.1.ranges.is_some()).collect();
    let Some(xr) = finite_range(
        shown
            .iter()
            .filter_map(|p| p.1.ranges)
            .flat_map(|(x, _)| [x.0, x.1]),
    ) else {
        return Ok(Figure::note(name, caption, no_data_note(&notes)));
    };
    let err = plot_err(name);
    let panel_height = 280;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, panel_height * shown.len() as u32))
            .into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let areas = root.split_evenly((shown.len(), 1));
        for (area, (axes, p)) in areas.iter().zip(&shown) {
            draw_lines(area, name, *axes, p, xr)?;
        }
        root.present().map_err(&err)?;
    }
    let svg = svg.replace(DASH_MARK, DASH_STYLE);
    let drawn: Vec<(&Line<'_>, Vec<Vec<(f64, f64)>>)> = shown
        .iter()
        .flat_map(|p| p.1.drawn.iter().map(|(l, _)| (*l, Vec::new())))
        .collect();
    Ok(Figure {
        name: name.into(),
        caption: caption.into(),
        svg: Some(svg),
        note: (!notes.is_empty()).then(|| notes.join("; ")),
        legend: legend(&drawn),
    })
}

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

/// Draws a heatmap with its colour bar.
pub fn heatmap(h: &Heatmap<'_>) -> Result<Figure, ReportError> {
    let n_rows = h.rows.len();
    let n_cols = h.rows.first().map_or(0, Vec::len);
    if n_rows == 0 || n_cols == 0 {
        return Ok(Figure::note(h.name, h.caption, "No data to plot."));
    }
    if let Some(bad) = h.rows.iter().position(|r| r.len() != n_cols) {
        return Ok(Figure::note(
            h.name,
            h.caption,
            format!(
                "Rows differ in length (row 1: {n_cols}, row {}: {}); not drawn.",
                bad + 1,
                h.rows[bad].len()
            ),
        ));
    }
    if !h.x_range.0.is_finite() || !h.x_range.1.is_finite() {
        return Ok(Figure::note(h.name, h.caption, "No finite time axis."));
    }
    if !h.rows.iter().flatten().any(|v| v.is_finite()) {
        return Ok(Figure::note(h.name, h.caption, "No finite data to plot."));
    }
    let cells = downsample(h.rows);
    let (rows_out, cols_out) = (cells.len(), cells[0].len());
    let (x0, x1) = padded(h.x_range, 0.0);
    let (y0, y1, row_edges): (f64, f64, Vec<f64>) = match &h.y {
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
    let first_at_top = matches!(
        h.y,
        HeatY::Index {
            first_at_top: true,
            ..
        }
    );
    // Row edges in axis coordinates: on a head-at-top index axis, row r sits at n - r.
    let axis_y = |e: f64| {
        if first_at_top {
            n_rows as f64 + 1.0 - e
        } else {
            e
        }
    };
    let y_desc = match &h.y {
        HeatY::Index { desc, .. } | HeatY::Range { desc, .. } => desc.clone(),
    };
    let err = plot_err(h.name);
    let mut svg = String::new();
    let mut runs: Vec<String> = vec![String::new(); h.scale.levels() + 1];
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, h.height)).into_drawing_area();
        let (main, bar) = root.split_horizontally(WIDTH - COLOUR_BAR_WIDTH);
        let index_fmt = |v: &f64| {
            let k = v.round();
            if (v - k).abs() > 1e-9 || k < 1.0 || k > n_rows as f64 {
                return String::new();
            }
            format!("{}", axis_y(k) as i64)
        };
        let mut chart = ChartBuilder::on(&main)
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(78)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(&err)?;
        {
            let mut mesh = chart.configure_mesh();
            mesh.disable_mesh()
                .label_style((FONT, 13))
                .axis_desc_style((FONT, 14))
                .x_desc(h.x_desc)
                .y_desc(y_desc.as_str());
            if matches!(h.y, HeatY::Index { .. }) {
                mesh.y_label_formatter(&index_fmt);
            }
            mesh.draw().map_err(&err)?;
        }
        let px = |x: f64| chart.backend_coord(&(x, y0)).0;
        let py = |y: f64| chart.backend_coord(&(x0, y)).1;
        let col_px: Vec<i32> = (0..=cols_out)
            .map(|j| px(x0 + (x1 - x0) * j as f64 / cols_out as f64))
            .collect();
        for (i, row) in cells.iter().enumerate() {
            let (ya, yb) = (py(axis_y(row_edges[i])), py(axis_y(row_edges[i + 1])));
            let (top, bottom) = (ya.min(yb), ya.max(yb));
            if bottom <= top {
                continue;
            }
            let mut j = 0;
            while j < cols_out {
                let level = h.scale.level(row[j]);
                let start = j;
                while j < cols_out && h.scale.level(row[j]) == level {
                    j += 1;
                }
                let (left, right) = (col_px[start], col_px[j]);
                if right > left {
                    let slot = level.unwrap_or(h.scale.levels());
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
        colour_bar(&bar, &h.scale, h.name)?;
        root.present().map_err(&err)?;
    }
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
    // Cells go first, under plotters' axes: right after the opening <svg ...> tag.
    let at = svg
        .find("<svg")
        .and_then(|s| svg[s..].find('>').map(|e| s + e + 1))
        .ok_or_else(|| ReportError::Plot {
            plot: h.name.into(),
            message: "backend wrote no <svg> element".into(),
        })?;
    svg.insert_str(at, &format!("\n{group}"));
    let mut notes = Vec::new();
    if cols_out < n_cols || rows_out < n_rows {
        notes.push(format!(
            "Shown as {rows_out} x {cols_out} block means of {n_rows} x {n_cols} samples."
        ));
    }
    if h.rows.iter().flatten().any(|v| !v.is_finite()) {
        notes.push("Grey cells: no data.".into());
    }
    Ok(Figure {
        name: h.name.into(),
        caption: h.caption.into(),
        svg: Some(svg),
        note: (!notes.is_empty()).then(|| notes.join(" ")),
        legend: Vec::new(),
    })
}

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

/// Values per category as dots, one row per category, with the median as a bar.
pub fn strip_plot(
    name: &str,
    caption: &str,
    x_desc: &str,
    groups: &[(String, Vec<f64>)],
) -> Result<Figure, ReportError> {
    let Some(xr) = finite_range(groups.iter().flat_map(|g| g.1.iter().copied())) else {
        return Ok(Figure::note(name, caption, "No finite values."));
    };
    let (x0, x1) = padded(xr, 0.05);
    let n = groups.len();
    let height = 90 + 46 * n as u32;
    let err = plot_err(name);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let mut chart = ChartBuilder::on(&root)
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(130)
            .build_cartesian_2d(x0..x1, -0.5..(n as f64 - 0.5))
            .map_err(&err)?;
        let names = |v: &f64| {
            let k = v.round();
            if (v - k).abs() > 1e-9 || k < 0.0 {
                return String::new();
            }
            groups
                .get(k as usize)
                .map_or(String::new(), |g| g.0.clone())
        };
        chart
            .configure_mesh()
            .disable_y_mesh()
            .light_line_style(RGBColor(0xee, 0xee, 0xee))
            .bold_line_style(RGBColor(0xdd, 0xdd, 0xdd))
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .x_desc(x_desc)
            .y_labels(n.max(1) * 2 + 1)
            .y_label_formatter(&names)
            .draw()
            .map_err(&err)?;
        for (k, (_, values)) in groups.iter().enumerate() {
            let c = colour::category(k);
            let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
            // Deterministic jitter (golden-ratio sequence) so overlapping trials separate.
            chart
                .draw_series(finite.iter().enumerate().map(|(i, &v)| {
                    let jitter = ((i as f64 * 0.618_033_988_75).fract() - 0.5) * 0.5;
                    Circle::new((v, k as f64 + jitter), 4, c.mix(0.75).filled())
                }))
                .map_err(&err)?;
            if let Some(m) = median(&finite) {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(m, k as f64 - 0.38), (m, k as f64 + 0.38)],
                        ShapeStyle::from(MEASURED).stroke_width(2),
                    )))
                    .map_err(&err)?;
            }
        }
        root.present().map_err(&err)?;
    }
    Ok(Figure {
        name: name.into(),
        caption: caption.into(),
        svg: Some(svg),
        note: None,
        legend: Vec::new(),
    })
}

/// Median of finite values.
pub fn median(values: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Counts of finite values in equal bins (about sqrt(n), 5 to 30).
pub fn histogram(
    name: &str,
    caption: &str,
    x_desc: &str,
    values: &[f64],
) -> Result<Figure, ReportError> {
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let Some(range) = finite_range(finite.iter().copied()) else {
        return Ok(Figure::note(name, caption, "No finite values."));
    };
    let (lo, hi) = padded(range, 0.02);
    let bins = ((finite.len() as f64).sqrt().ceil() as usize).clamp(5, 30);
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0u32; bins];
    for v in &finite {
        counts[(((v - lo) / width) as usize).min(bins - 1)] += 1;
    }
    let top = f64::from(counts.iter().copied().max().unwrap_or(1)) * 1.1;
    let err = plot_err(name);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(&err)?;
        let mut chart = ChartBuilder::on(&root)
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(78)
            .build_cartesian_2d(lo..hi, 0.0..top)
            .map_err(&err)?;
        let int_fmt = |v: &f64| {
            if (v - v.round()).abs() < 1e-9 {
                format!("{}", v.round() as i64)
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .light_line_style(RGBColor(0xee, 0xee, 0xee))
            .bold_line_style(RGBColor(0xdd, 0xdd, 0xdd))
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .x_desc(x_desc)
            .y_desc("trials")
            .y_label_formatter(&int_fmt)
            .draw()
            .map_err(&err)?;
        chart
            .draw_series(
                counts
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| **c > 0)
                    .map(|(i, &c)| {
                        let a = lo + width * i as f64;
                        Rectangle::new(
                            [(a, 0.0), (a + width, f64::from(c))],
                            colour::category(0).filled(),
                        )
                    }),
            )
            .map_err(&err)?;
        root.present().map_err(&err)?;
    }
    Ok(Figure {
        name: name.into(),
        caption: caption.into(),
        svg: Some(svg),
        note: None,
        legend: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    // Guards decimation: the budget holds and the extremes survive.
    #[test]
    fn decimate_keeps_peaks() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| {
                (
                    i as f64,
                    if i == 4321 {
                        9.0
                    } else {
                        (i as f64 * 0.01).sin()
                    },
                )
            })
            .collect();
        let d = decimate(&pts, 1000);
        assert!(d.len() <= 1000);
        assert!(d.iter().any(|p| p.1 == 9.0));
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
    }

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

    // Guards the median of an even count.
    #[test]
    fn median_even() {
        assert_eq!(median(&[4.0, 1.0, f64::NAN, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(&[f64::NAN]), None);
    }
}
