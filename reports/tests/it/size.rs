//! Size budgets: a 12 x 6000 trial and a 150 x 1800 controller run with a 32 x 32 sweep
//! stay below 3 MB each (kymographs are block-averaged, lines decimated).

use peristalsis_reports::{
    ControllerReport, batch_html, controller_html, plot::MAX_HEATMAP_COLUMNS, trial_html,
};

use crate::common::{self, count, figure};

const BUDGET: usize = 3 * 1024 * 1024;

// Guards the trial budget and the kymograph downsampling to 800 columns.
#[test]
fn long_trial_stays_small() {
    let html = trial_html(&common::trial("long", 6000, 12)).expect("render");
    assert!(html.len() < BUDGET, "{} bytes", html.len());
    let fig = figure(&html, "strain-kymograph").expect("figure");
    assert!(fig.contains(&format!(
        "11 x {MAX_HEATMAP_COLUMNS} block means of 11 x 6000"
    )));
    eprintln!("12 x 6000 trial report: {} bytes", html.len());
}

// Guards the controller budget: 150 elements x 1800 steps twice, plus a 32 x 32 sweep.
#[test]
fn controller_run_and_sweep_stay_small() {
    let html = controller_html(&ControllerReport {
        run: Some(common::controller_run(1800)),
        sweep: Some(common::sweep(32)),
        ..common::controller()
    })
    .expect("render");
    assert!(html.len() < BUDGET, "{} bytes", html.len());
    eprintln!(
        "150 x 1800 controller report with 32 x 32 sweep: {} bytes",
        html.len()
    );
}

// Guards a 1000-trial batch: one table row per trial, page still small.
#[test]
fn large_batch_stays_small() {
    let mut b = common::batch();
    b.rows = (0..1000)
        .map(|i| common::batch_row(&format!("t{i:04}"), 0.5 + (i % 7) as f64 * 0.01, 0.3, 0.06))
        .collect();
    let html = batch_html(&b).expect("render");
    assert!(html.len() < BUDGET, "{} bytes", html.len());
    assert_eq!(count(&html, "<a href=\"t"), 1000);
}
