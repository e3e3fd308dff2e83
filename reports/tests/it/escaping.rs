//! Text from data is escaped everywhere: trial ids, marker names, warnings, errors, run ids,
//! parameters; links from data never carry a scheme.

use peristalsis_reports::{batch_html, comparison_html, controller_html, trial_html};

use crate::common::{self, check_balanced};

const EVIL: &str = "<script>alert(\"x\")</script>&<b>";

fn assert_escaped(html: &str) {
    assert!(!html.contains("<script"), "raw <script> in output");
    assert!(!html.contains("<b>"), "raw <b> in output");
    assert!(html.contains("&lt;script&gt;"), "escaped text present");
    assert!(!html.to_ascii_lowercase().contains("javascript:"));
    check_balanced(html).expect("balanced");
}

// Guards the trial report: id, marker names, metadata and warnings are escaped.
#[test]
fn trial_text_is_escaped() {
    let mut r = common::trial(EVIL, 50, 3);
    r.summary.markers[1] = EVIL.into();
    r.summary.warnings.push(EVIL.into());
    r.summary.metadata.push((EVIL.into(), EVIL.into()));
    r.summary.fits[0].failure = Some(EVIL.into());
    r.fitted[0].variant = EVIL.into();
    assert_escaped(&trial_html(&r).expect("render"));
}

// Guards the batch report: ids, errors, warnings escaped; a scheme link is dropped.
#[test]
fn batch_text_is_escaped() {
    let mut b = common::batch();
    b.rows.push(common::failed_row(EVIL, EVIL));
    let mut row = common::batch_row("run-09", 0.5, 0.3, 0.06);
    row.summary.warnings = EVIL.into();
    row.report_href = Some("javascript:alert(1)".into());
    b.rows.push(row);
    let html = batch_html(&b).expect("render");
    assert_escaped(&html);
    // run-09 has no link; the others keep theirs.
    assert!(html.contains("<td>run-09</td>"));
    assert!(
        html.contains("href=\"run-01&#x2f;report.html\"")
            || html.contains("href=\"run-01/report.html\"")
    );
}

// Guards the comparison and controller reports (run ids also appear in plot legends).
#[test]
fn comparison_and_controller_text_is_escaped() {
    let mut c = common::comparison();
    c.runs[0].id = EVIL.into();
    c.runs[1].parameters = EVIL.into();
    assert_escaped(&comparison_html(&c).expect("render"));
    let mut k = common::controller();
    k.title = EVIL.into();
    k.warnings.push(EVIL.into());
    k.parameters.push((EVIL.into(), EVIL.into()));
    assert_escaped(&controller_html(&k).expect("render"));
}
