//! The gait diagram (Hildebrand style): one row per marker, head at the top, a bar for every
//! stance over time; swing is the white between the bars, grey where the phase is unknown
//! (gaps, and too short to tell at the ends). Bars are one `<path>` per kind under plotters'
//! axes (as the heatmap cells), so a long trial stays small.

use std::fmt::Write as _;

use plotters::prelude::*;

use super::heatmap::insert_under_axes;
use super::{FONT, Figure, LegendEntry, WIDTH, padded, plot_err};
use crate::ReportError;
use crate::colour::{self, NO_DATA};

/// Colour of the stance bars: measured data is black.
const STANCE: RGBColor = colour::MEASURED;

/// What a gait diagram shows: per marker (head first) the stance and unknown intervals.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GaitBars {
    /// Marker names, head first (row labels).
    pub markers: Vec<String>,
    /// Per marker: `(start_s, end_s)` of every stance.
    pub stance_s: Vec<Vec<(f64, f64)>>,
    /// Per marker: `(start_s, end_s)` where the phase is unknown.
    pub unknown_s: Vec<Vec<(f64, f64)>>,
    /// The time axis, s.
    pub time_range_s: (f64, f64),
}

/// Height of one marker's row, px (the plot grows with the markers).
const ROW_PX: u32 = 22;

/// Draws the gait diagram, or a note when there is nothing to draw.
pub fn gait_diagram(name: &str, caption: &str, bars: &GaitBars) -> Result<Figure, ReportError> {
    let n = bars.markers.len();
    let (t0, t1) = bars.time_range_s;
    if n == 0 || !(t0.is_finite() && t1.is_finite() && t1 > t0) {
        return Ok(Figure::note(
            name,
            caption,
            "No frames to draw a gait from.",
        ));
    }
    if bars.stance_s.iter().all(Vec::is_empty) {
        return Ok(Figure::note(
            name,
            caption,
            "No stance was found (no marker ever slowed below its stance threshold).",
        ));
    }
    let err = plot_err(name);
    let height = 90 + ROW_PX * n as u32;
    let mut svg = String::new();
    let (x0, x1) = padded((t0, t1), 0.0);
    let mut paths = [String::new(), String::new()];
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, height)).into_drawing_area();
        let label = |v: &f64| {
            let k = v.round();
            if (v - k).abs() > 1e-9 || k < 1.0 || k > n as f64 {
                return String::new();
            }
            bars.markers[n - k as usize].clone()
        };
        let mut chart = ChartBuilder::on(&root)
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(78)
            .build_cartesian_2d(x0..x1, 0.5..n as f64 + 0.5)
            .map_err(&err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .label_style((FONT, 13))
            .axis_desc_style((FONT, 14))
            .x_desc("time (s)")
            .y_desc("marker (head at the top)")
            .y_labels(n.min(40))
            .y_label_formatter(&label)
            .draw()
            .map_err(&err)?;
        for (m, (stance, unknown)) in bars.stance_s.iter().zip(&bars.unknown_s).enumerate() {
            // Row of marker m (head = top row n).
            let y = (n - m) as f64;
            for (slot, intervals) in [(0usize, stance), (1, unknown)] {
                for &(a, b) in intervals {
                    let (left, top) = chart.backend_coord(&(a.max(x0), y + 0.32));
                    let (right, bottom) = chart.backend_coord(&(b.min(x1), y - 0.32));
                    let w = (right - left).max(1);
                    let _ = write!(
                        paths[slot],
                        "M{left} {top}h{w}v{}h-{w}z",
                        (bottom - top).max(1)
                    );
                }
            }
        }
        root.present().map_err(&err)?;
    }
    let group = format!(
        "<rect x=\"0\" y=\"0\" width=\"{WIDTH}\" height=\"{height}\" fill=\"#ffffff\"/>\n\
         <g class=\"bars\" shape-rendering=\"crispEdges\">\n\
         <path class=\"stance\" fill=\"{}\" d=\"{}\"/>\n<path class=\"unknown\" fill=\"{}\" d=\"{}\"/>\n</g>\n",
        colour::hex(STANCE),
        paths[0],
        colour::hex(NO_DATA),
        paths[1]
    );
    insert_under_axes(&mut svg, &group, name)?;
    let mut figure = Figure::drawn(name, caption, svg);
    figure.legend = vec![
        LegendEntry {
            label: "stance (anchored)".into(),
            colour: colour::hex(STANCE),
            dashed: false,
        },
        LegendEntry {
            label: "phase unknown (gap, or too short to tell)".into(),
            colour: colour::hex(NO_DATA),
            dashed: false,
        },
    ];
    Ok(figure)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    // Guards the diagram's content: one stance path with a rectangle per stance, the head's
    // name as a row label, and a note instead of a drawing without stances.
    #[test]
    fn bars_per_stance_and_notes() {
        let bars = GaitBars {
            markers: vec!["head".into(), "tail".into()],
            stance_s: vec![vec![(0.0, 0.6), (1.0, 1.6)], vec![(0.2, 0.8)]],
            unknown_s: vec![vec![], vec![(1.8, 2.0)]],
            time_range_s: (0.0, 2.0),
        };
        let f = gait_diagram("gait-diagram", "c", &bars).unwrap();
        let svg = f.svg.unwrap();
        let stance = svg.split("class=\"stance\"").nth(1).unwrap();
        let d = stance
            .split("d=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap();
        assert_eq!(d.matches('M').count(), 3);
        assert!(svg.contains("head\n</text>"), "row label");
        let none = GaitBars {
            stance_s: vec![vec![], vec![]],
            ..bars
        };
        assert!(gait_diagram("g", "c", &none).unwrap().svg.is_none());
    }
}
