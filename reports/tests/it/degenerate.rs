//! Empty and degenerate inputs give a complete page with notes, never a panic or an error.

use peristalsis_reports::{
    BatchReport, ComparisonReport, ControllerReport, ControllerSweep, SimulationReport, batch_html,
    comparison_html, controller_html, simulation_html, trial_html,
};

use crate::common::{self, check_balanced, structure};

/// A valid page: complete, balanced, every figure either drawn (one SVG) or a note.
fn assert_valid(html: &str) {
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.trim_end().ends_with("</html>"));
    check_balanced(html).expect("balanced");
    for line in structure(html).lines().filter(|l| l.starts_with("figure ")) {
        assert!(
            line.starts_with("figure plot ") && line.ends_with("svg=1")
                || line.starts_with("figure plot-empty ") && line.ends_with("svg=0"),
            "{line}"
        );
    }
}

fn empty_figures(html: &str) -> Vec<String> {
    structure(html)
        .lines()
        .filter(|l| l.starts_with("figure plot-empty"))
        .map(String::from)
        .collect()
}

// Guards a one-frame trial: lone points are drawn as dots, a note says why.
#[test]
fn one_frame_trial() {
    let html = trial_html(&common::trial("one", 1, 12)).expect("render");
    assert_valid(&html);
    assert!(html.contains("Only 1 frame(s)"));
    let fig = common::figure(&html, "marker-trajectories").expect("figure");
    assert!(fig.contains("<circle"), "single samples as dots");
}

// Guards a trial whose every number is NaN and that has no fits: all plots become notes.
#[test]
fn all_nan_trial_without_fits() {
    let mut r = common::trial("nan", 40, 4);
    for v in r.x_m.iter_mut().chain(r.segment_strain.iter_mut()) {
        v.iter_mut().for_each(|x| *x = f64::NAN);
    }
    r.head_velocity_mps.iter_mut().for_each(|x| *x = f64::NAN);
    r.fitted.clear();
    r.measured_strain_velocity_mps = None;
    r.summary.fits.clear();
    r.summary.mean_speed_mps = f64::NAN;
    let html = trial_html(&r).expect("render");
    assert_valid(&html);
    let empty = empty_figures(&html);
    for name in [
        "marker-trajectories",
        "strain-kymograph",
        "head-position",
        "head-velocity",
        "measured-strain-velocity",
    ] {
        assert!(
            empty.iter().any(|l| l.ends_with(&format!("{name} svg=0"))),
            "{name}: {empty:?}"
        );
    }
    assert!(html.contains("No fits were run."));
    assert!(!html.contains("NaN"), "NaN printed as -");
    // Contact is boolean, so its kymograph is still drawn.
    assert!(
        common::figure(&html, "contact-kymograph")
            .expect("fig")
            .contains("<svg")
    );
}

// Guards a trial with no frames and no markers at all.
#[test]
fn empty_trial() {
    let mut r = common::trial("empty", 0, 0);
    r.summary.markers.clear();
    let html = trial_html(&r).expect("render");
    assert_valid(&html);
    // Six plots, one per-variant panel figure for each of the three variants and the gait
    // diagram.
    assert_eq!(empty_figures(&html).len(), 10);
}

// Guards mismatched lengths (a marker shorter than the time axis) and ragged strain rows.
#[test]
fn mismatched_lengths_are_notes() {
    let mut r = common::trial("ragged", 100, 3);
    r.x_m[1].truncate(50);
    r.segment_strain[0].truncate(10);
    let html = trial_html(&r).expect("render");
    assert_valid(&html);
    assert!(html.contains("`P2` not drawn: 50 values for 100 abscissae"));
    assert!(html.contains("Rows differ in length"));
}

// Guards a batch where every trial failed, and an empty batch.
#[test]
fn all_failed_and_empty_batch() {
    let b = BatchReport {
        title: "bad".into(),
        rows: vec![
            common::failed_row("a", "no such file"),
            common::failed_row("b", "header has no time column"),
        ],
    };
    let html = batch_html(&b).expect("render");
    assert_valid(&html);
    assert_eq!(empty_figures(&html).len(), 3);
    assert!(html.contains("2 trials, 0 ok, 2 failed."));
    assert!(html.contains("header has no time column"));
    let html = batch_html(&BatchReport::default()).expect("render");
    assert_valid(&html);
    assert!(html.contains("No trials.") && html.contains("No failures."));
}

// Guards an empty comparison and a run without cycle time (no time-in-cycles line).
#[test]
fn degenerate_comparison() {
    let html = comparison_html(&ComparisonReport {
        title: String::new(),
        runs: Vec::new(),
    })
    .expect("render");
    assert_valid(&html);
    assert_eq!(empty_figures(&html).len(), 4);
    let mut c = common::comparison();
    for r in &mut c.runs {
        r.cycle_time_s = f64::NAN;
    }
    let html = comparison_html(&c).expect("render");
    assert_valid(&html);
    assert_eq!(
        empty_figures(&html).len(),
        2,
        "only the cycle plots are empty"
    );
}

// Guards controller outputs: nothing at all, a one-step run, an all-NaN or ragged sweep.
#[test]
fn degenerate_controller() {
    let html = controller_html(&ControllerReport::default()).expect("render");
    assert_valid(&html);
    assert!(html.contains("neither a run nor a sweep"));
    let mut run = common::controller_run(1);
    run.wave = None;
    let nan = ControllerSweep {
        temporal_frequency_hz: vec![vec![f64::NAN; 3]; 3],
        spatial_frequency_per_body: vec![vec![1.0; 2]; 3],
        wie_left: vec![1.0, 2.0, 3.0],
        wie_right: vec![1.0, 2.0, 3.0],
    };
    let html = controller_html(&ControllerReport {
        run: Some(run),
        sweep: Some(nan),
        ..ControllerReport::default()
    })
    .expect("render");
    assert_valid(&html);
    assert!(html.contains("No wave found anywhere on the grid."));
    assert!(html.contains("Grid is not 3 x 3"));
    assert!(html.contains("not available (run too short)"));
}

// Guards a simulation without recorded actuator commands or centre of mass.
#[test]
fn simulation_without_actuator_data() {
    let mut s: SimulationReport = common::simulation();
    s.actuator_command_m.clear();
    s.centre_of_mass_x_m.clear();
    s.actuator_length_m.clear();
    let html = simulation_html(&s).expect("render");
    assert_valid(&html);
    assert!(html.contains("No actuator commands recorded."));
}
