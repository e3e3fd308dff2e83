//! Writes one sample of each report to `$REPORTS_SAMPLE_DIR` (when set), for looking at
//! them in a browser and for the end-to-end browser test's fixtures.

use peristalsis_reports::{
    batch_html, comparison_html, controller_html, simulation_html, trial_html,
};

use crate::common;

// Guards that every sample renders; writes the files only when asked.
#[test]
fn sample_reports() {
    let pages = [
        ("trial.html", trial_html(&common::trial("run-07", 2000, 12))),
        ("batch.html", batch_html(&common::batch())),
        ("comparison.html", comparison_html(&common::comparison())),
        ("controller.html", controller_html(&common::controller())),
        ("simulation.html", simulation_html(&common::simulation())),
    ];
    let dir = std::env::var_os("REPORTS_SAMPLE_DIR").map(std::path::PathBuf::from);
    for (name, page) in pages {
        let html = page.expect("render");
        if let Some(dir) = &dir {
            std::fs::create_dir_all(dir).expect("mkdir");
            std::fs::write(dir.join(name), html).expect("write");
        }
    }
}
