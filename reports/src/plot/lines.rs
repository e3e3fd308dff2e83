//! Line plots: series cut at gaps and decimated, drawn alone or as stacked panels over one
//! x range, with their HTML legend.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{
    FONT, Figure, HEIGHT, LegendEntry, MAX_LINE_POINTS, WIDTH, finite_range, padded, plot_err,
};
use crate::ReportError;
use crate::colour::{self, MEASURED};

/// Dashed lines are drawn with this opacity as a marker and turned into one
/// `stroke-dasharray` polyline afterwards: plotters' own dashed series writes one
/// `<polyline>` per dash, which for a 6000-sample trial costs about 100 kB per line.
const DASH_ALPHA: f64 = 0.999;
const DASH_MARK: &str = "opacity=\"0.999\"";
const DASH_STYLE: &str = "opacity=\"1\" stroke-dasharray=\"7 4\"";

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

/// A line to draw and its finite, decimated pieces.
type Drawn<'l, 'a> = (&'l Line<'a>, Vec<Vec<(f64, f64)>>);

/// Lines cut into finite, decimated pieces, with their joint ranges.
struct Prepared<'l, 'a> {
    drawn: Vec<Drawn<'l, 'a>>,
    notes: Vec<String>,
    ranges: Option<((f64, f64), (f64, f64))>,
}

/// Cuts each line into finite, decimated pieces and notes the lines that cannot be drawn.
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
            .flat_map(|(_, p): &Drawn<'_, '_>| p.iter().flatten())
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

/// The note of a plot with nothing to draw, with each line's reason.
fn no_data_note(notes: &[String]) -> String {
    let mut note = "No finite data to plot.".to_string();
    for n in notes {
        note.push(' ');
        note.push_str(n);
        note.push('.');
    }
    note
}

/// Draws the axes and the prepared lines on `area`: solid lines first, dashed on top.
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

/// The legend: one entry per distinct label, in drawing order.
fn legend(drawn: &[Drawn<'_, '_>]) -> Vec<LegendEntry> {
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
        note: (!p.notes.is_empty()).then(|| p.notes.join("; ")),
        legend: if p.drawn.len() > 1 {
            legend(&p.drawn)
        } else {
            Vec::new()
        },
        ..Figure::drawn(name, caption, svg)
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
    let drawn: Vec<Drawn<'_, '_>> = shown
        .iter()
        .flat_map(|p| p.1.drawn.iter().map(|(l, _)| (*l, Vec::new())))
        .collect();
    Ok(Figure {
        note: (!notes.is_empty()).then(|| notes.join("; ")),
        legend: legend(&drawn),
        ..Figure::drawn(name, caption, svg)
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
}
