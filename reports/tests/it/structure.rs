//! Structure snapshots: headings, figures (`data-plot` names, one SVG each), table headers
//! and link targets of each report, compared with `tests/it/snapshots/<report>.txt`.
//! Regenerate with `UPDATE_SNAPSHOTS=1 cargo test -p peristalsis-reports structure`.

use std::path::PathBuf;

use peristalsis_reports::{
    batch_html, comparison_html, controller_html, simulation_html, trial_html,
};

use crate::common::{self, check_balanced, structure};

fn snapshot(name: &str, html: &str) {
    check_balanced(html).unwrap_or_else(|e| panic!("{name}: unbalanced HTML: {e}"));
    let got = structure(html);
    // Run-time value: the binary may have been compiled in another checkout.
    let path = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("run by cargo test"))
        .join("tests/it/snapshots")
        .join(format!("{name}.txt"));
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
        std::fs::create_dir_all(path.parent().expect("parent")).expect("mkdir");
        std::fs::write(&path, &got).expect("write snapshot");
        return;
    }
    let want = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}; run with UPDATE_SNAPSHOTS=1", path.display()));
    if got != want {
        let diff: Vec<String> = want
            .lines()
            .zip(got.lines())
            .filter(|(a, b)| a != b)
            .map(|(a, b)| format!("- {a}\n+ {b}"))
            .take(10)
            .collect();
        panic!(
            "{name}: structure differs from {} ({} vs {} lines):\n{}\n--- got ---\n{got}",
            path.display(),
            want.lines().count(),
            got.lines().count(),
            diff.join("\n")
        );
    }
}

// Guards the trial report's sections, plots and tables.
#[test]
fn trial_structure() {
    let html = trial_html(&common::trial("run-07", 1200, 12)).expect("render");
    snapshot("trial", &html);
}

// Guards the batch report: sorted trial links, footers, failures, distributions.
#[test]
fn batch_structure() {
    let html = batch_html(&common::batch()).expect("render");
    snapshot("batch", &html);
}

// Guards the comparison report's tables and the four overlaid plots.
#[test]
fn comparison_structure() {
    let html = comparison_html(&common::comparison()).expect("render");
    snapshot("comparison", &html);
}

// Guards the controller report with a run and a sweep.
#[test]
fn controller_structure() {
    let html = controller_html(&common::controller()).expect("render");
    snapshot("controller", &html);
}

// Guards the simulation report: the trial sections plus the simulation section.
#[test]
fn simulation_structure() {
    let html = simulation_html(&common::simulation()).expect("render");
    snapshot("simulation", &html);
}

// Guards the extractor itself on a hand-written page, so a broken extractor cannot make
// every snapshot pass.
#[test]
fn extractor_reads_a_known_page() {
    let html = r#"<html><head><title>T &amp; U</title></head><body><h1>A</h1>
<figure class="plot" data-plot="p"><svg><rect/></svg></figure>
<table id="t"><thead><tr><th>x (m)</th><th>y</th></tr></thead><tbody><tr><td><a href="a/b.html">k</a></td></tr></tbody></table>
</body></html>"#;
    assert_eq!(
        structure(html),
        "title T & U\nh1 A\nfigure plot p svg=1\ntable t: x (m) | y\na a/b.html\n"
    );
    assert!(check_balanced(html).is_ok());
    assert!(check_balanced("<div><p></div>").is_err());
}
