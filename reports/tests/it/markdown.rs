//! The Markdown API the pipeline uses stays at the crate root.

use peristalsis_reports::{fit_table_markdown, thesis_reference, trial_markdown};

use crate::common;

// Guards the re-exports and the Markdown summary's main rows after the move to `markdown`.
#[test]
fn markdown_api_unchanged() {
    let s = common::summary("run-07", 100, 3);
    let md = trial_markdown(&s);
    assert!(md.starts_with("# Trial `run-07`\n"));
    assert!(md.contains("| mean speed | 0.0667 m/s = 4.002 m/min |"));
    let table = fit_table_markdown(&s.fits);
    assert_eq!(table.lines().count(), 2 + s.fits.len());
    assert_eq!(
        thesis_reference("both"),
        "Q_strain 0.54, Q_slip 0.30 (Fig. 36 left)"
    );
}
