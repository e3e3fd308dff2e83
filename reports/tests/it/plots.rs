//! Plots hold drawn elements for given data: lines in the right colours, heatmap cells in
//! the expected runs, colour bars, dots and bars.

use peristalsis_reports::colour::Ramp;
use peristalsis_reports::plot::{
    self, Axes, COLOUR_LEVELS, HeatY, Heatmap, Line, MAX_LINE_POINTS, Scale,
};
use peristalsis_reports::{batch_html, comparison_html, controller_html, trial_html};

use crate::common::{self, count, figure};

/// Polylines of `svg` whose stroke is `colour` (uppercase hex, as plotters writes it).
fn polylines_with(svg: &str, colour: &str) -> usize {
    svg.split("<polyline")
        .skip(1)
        .filter(|p| p.contains(&format!("stroke=\"{colour}\"")))
        .count()
}

/// The `d` attribute of the cell path filled with `colour` (lowercase hex).
fn cell_path<'a>(svg: &'a str, colour: &str) -> Option<&'a str> {
    let key = format!("<path fill=\"{colour}\" d=\"");
    let start = svg.find(&key)? + key.len();
    let end = svg[start..].find('"')? + start;
    Some(&svg[start..end])
}

// Guards the head plots: the measured line (one dashed polyline) and one line per
// fitted variant in the Okabe-Ito order.
#[test]
fn head_velocity_draws_measured_and_every_variant() {
    let html = trial_html(&common::trial("run-07", 1200, 12)).expect("render");
    let fig = figure(&html, "head-velocity").expect("figure");
    assert!(fig.contains("<svg"));
    assert_eq!(count(fig, "stroke-dasharray"), 1, "measured line dashed");
    for c in ["#0072B2", "#D55E00", "#009E73"] {
        assert_eq!(polylines_with(fig, c), 1, "variant line {c}");
    }
    // The HTML legend names the series in the same order.
    let legend = &fig[fig.find("<ul class=\"legend\">").expect("legend")..];
    let a = legend.find("measured head").expect("measured");
    let b = legend.find("model `both_clip`").expect("both_clip");
    assert!(a < b);
}

// Guards the marker trajectories: one line per marker.
#[test]
fn trajectories_one_line_per_marker() {
    let html = trial_html(&common::trial("run-07", 300, 5)).expect("render");
    let fig = figure(&html, "marker-trajectories").expect("figure");
    // Mesh lines are polylines too, but grey: count the non-grey ones.
    let lines = fig
        .split("<polyline")
        .skip(1)
        .filter(|p| {
            !p.contains("stroke=\"#EEEEEE\"")
                && !p.contains("stroke=\"#DDDDDD\"")
                && !p.contains("stroke=\"#000000\"")
        })
        .count();
    assert_eq!(lines, 5);
}

// Guards heatmap cells exactly: binary rows [0,0,1,1] and [1,0,0,1] give three runs of
// each class; a NaN cell is grey; the colour bar has one swatch per class.
#[test]
fn heatmap_cells_are_merged_runs() {
    let rows = vec![vec![0.0, 0.0, 1.0, 1.0], vec![1.0, 0.0, 0.0, f64::NAN]];
    let fig = plot::heatmap(&Heatmap {
        name: "t",
        caption: "c",
        rows: &rows,
        x_range: (0.0, 4.0),
        x_desc: "time (s)",
        y: HeatY::Index {
            desc: "segment".into(),
            first_at_top: true,
        },
        scale: Scale::binary("contact", ["air", "ground"]),
        height: 300,
    })
    .expect("draw");
    let svg = fig.svg.expect("svg");
    let ground = cell_path(&svg, "#0072b2").expect("ground cells");
    let air = cell_path(&svg, "#eeeeee").expect("air cells");
    let nan = cell_path(&svg, "#bdbdbd").expect("no-data cells");
    assert_eq!(
        (count(ground, "M"), count(air, "M"), count(nan, "M")),
        (2, 2, 1)
    );
    // Row 1 (head) is on top: its ground run starts at column 3, right of row 2's.
    let first_y = |d: &str| -> Vec<(i32, i32)> {
        d.split('M')
            .skip(1)
            .map(|r| {
                let mut it = r.split(|c: char| c == ' ' || c == 'h');
                let x = it.next().expect("x").parse().expect("int");
                let y = it.next().expect("y").parse().expect("int");
                (x, y)
            })
            .collect()
    };
    let g = first_y(ground);
    let head = g.iter().min_by_key(|p| p.1).expect("runs");
    let tail = g.iter().max_by_key(|p| p.1).expect("runs");
    assert!(head.0 > tail.0, "head row run starts later: {g:?}");
    assert!(fig.note.expect("note").contains("no data"));
    // Colour bar: two class swatches, drawn by plotters as rects.
    assert!(svg.contains(">\nair\n") && svg.contains(">\nground\n"));
}

// Guards the strain kymograph: every segment row drawn, and a full colour bar.
#[test]
fn strain_kymograph_rows_and_colour_bar() {
    let html = trial_html(&common::trial("run-07", 1200, 12)).expect("render");
    let fig = figure(&html, "strain-kymograph").expect("figure");
    let cells = &fig[fig.find("<g class=\"cells\"").expect("cells")..];
    let cells = &cells[..cells.find("</g>").expect("end")];
    assert!(count(cells, "M") >= 11 * 20, "11 rows of runs");
    assert!(count(fig, "<rect") >= COLOUR_LEVELS, "colour bar swatches");
    assert!(fig.contains("strain (-)"), "colour bar label with unit");
}

// Guards decimation inside a real plot: 6000 samples become at most MAX_LINE_POINTS.
#[test]
fn long_lines_are_decimated() {
    let x: Vec<f64> = (0..6000).map(f64::from).collect();
    let y: Vec<f64> = x.iter().map(|v| (v * 0.01).sin()).collect();
    let fig = plot::line_plot(
        "long",
        "c",
        Axes {
            x: "time (s)",
            y: "x (m)",
        },
        &[Line::new(
            "a",
            &x,
            &y,
            plotters::style::RGBColor(0, 0x72, 0xB2),
        )],
    )
    .expect("draw");
    let svg = fig.svg.expect("svg");
    let line = svg
        .split("<polyline")
        .find(|p| p.contains("stroke=\"#0072B2\""))
        .expect("line");
    let points = line.split("points=\"").nth(1).expect("points");
    let n = points[..points.find('"').expect("end")]
        .split_whitespace()
        .count();
    assert!(n <= MAX_LINE_POINTS && n > 100, "{n} points");
}

// Guards the batch distributions: one dot per fitted trial and variant, bars for speed.
#[test]
fn batch_distributions_have_dots_and_bars() {
    let html = batch_html(&common::batch()).expect("render");
    let q = figure(&html, "q-strain-distribution").expect("figure");
    assert_eq!(count(q, "<circle"), 6, "3 ok trials x 2 variants");
    let s = figure(&html, "speed-distribution").expect("figure");
    let bars = count(s, "fill=\"#0072B2\"");
    assert!((1..=3).contains(&bars), "{bars} bars for 3 trials");
}

// Guards the comparison overlays: one line per run in each of the four plots.
#[test]
fn comparison_overlays_every_run() {
    let html = comparison_html(&common::comparison()).expect("render");
    for name in [
        "head-position",
        "head-velocity",
        "head-position-cycles",
        "head-velocity-cycles",
    ] {
        let fig = figure(&html, name).expect("figure");
        for c in ["#0072B2", "#D55E00", "#009E73"] {
            assert_eq!(polylines_with(fig, c), 1, "{name}: run line {c}");
        }
    }
}

// Guards the controller colours: E_long cells on the white-green ramp, E_circ on the
// white-blue ramp (Fig. 38), all 150 element rows drawn.
#[test]
fn controller_kymograph_colours() {
    let html = controller_html(&common::controller()).expect("render");
    let long = figure(&html, "e-long-kymograph").expect("figure");
    let top = Ramp::Green.at((COLOUR_LEVELS as f64 - 0.5) / COLOUR_LEVELS as f64);
    assert!(long.contains(&format!(
        "<path fill=\"{}\"",
        peristalsis_reports::colour::hex(top)
    )));
    let circ = figure(&html, "e-circ-kymograph").expect("figure");
    let top = Ramp::Blue.at((COLOUR_LEVELS as f64 - 0.5) / COLOUR_LEVELS as f64);
    assert!(circ.contains(&format!(
        "<path fill=\"{}\"",
        peristalsis_reports::colour::hex(top)
    )));
    let cells = &long[long.find("<g class=\"cells\"").expect("cells")..];
    assert!(count(cells, "M") >= 150);
    for name in ["sweep-temporal-frequency", "sweep-spatial-frequency"] {
        let fig = figure(&html, name).expect("sweep");
        assert!(fig.contains("<g class=\"cells\""), "{name}");
        assert!(fig.contains("WieLeft"), "{name} axis");
    }
}

// Guards the per-variant panels (Fig. 32, 33, 36): position over velocity, each with the
// measured line and the variant's model in its colour.
#[test]
fn variant_panels_hold_position_and_velocity() {
    let html = trial_html(&common::trial("run-07", 600, 6)).expect("render");
    let fig = figure(&html, "fit-both_clip").expect("figure");
    assert!(fig.contains("head x (m)") && fig.contains("head velocity (m/s)"));
    assert_eq!(
        polylines_with(fig, "#009E73"),
        2,
        "model line in both panels"
    );
    assert_eq!(count(fig, "stroke-dasharray"), 2, "both dashed");
    assert_eq!(count(fig, "<svg"), 1);
}
