//! Guards the Rerun recording written by `analyze`: complete file (footer), blueprint
//! first, entity paths and row counts matching the trial.

use peristalsis_pipeline::record::read_rrd_summary;
use peristalsis_tests::{run, stderr};

#[test]
fn recording_has_every_entity_with_one_row_per_frame() {
    let out = tempfile::tempdir().expect("tmp");
    let o = run(&[
        "analyze",
        "fixtures/p2-comma-decimal/trial.csv",
        "--out",
        out.path().to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rrd = out.path().join("trial").join("trial.rrd");
    let summary = read_rrd_summary(&rrd).expect("decodes");
    assert!(summary.has_footer, "stream finished");
    assert!(summary.application_ids.contains("peristalsis"));
    assert!(summary.recording_names.contains("trial"));
    assert!(summary.blueprint_chunks > 0 && summary.blueprint_precedes_data);

    // The fixture: 601 frames, 12 markers, two dropouts of 4 frames (interpolated, <= 0.1 s).
    let frames = 601;
    let markers = summary.entity("markers").expect("markers");
    assert_eq!(markers.rows, frames);
    assert!(markers.timelines.contains("time") && markers.timelines.contains("frame"));
    assert_eq!(summary.entity("body").expect("body").rows, frames);
    for s in 0..11 {
        let e = summary
            .entity(&format!("strain/segment_{s}"))
            .expect("segment series");
        assert_eq!(e.rows, frames, "segment {s}");
    }
    for m in 1..=12 {
        let e = summary
            .entity(&format!("velocity/P{m}"))
            .expect("velocity series");
        assert_eq!(e.rows, frames, "marker {m}");
    }
    assert_eq!(
        summary.entity("head/position/measured").expect("head").rows,
        frames
    );
    for v in ["slip", "strain", "both", "both_clip"] {
        assert_eq!(
            summary.entity(&format!("head/position/{v}")).expect(v).rows,
            frames,
            "{v}"
        );
        assert_eq!(
            summary.entity(&format!("head/velocity/{v}")).expect(v).rows,
            frames,
            "{v}"
        );
    }
    assert!(summary.entity("head/velocity/measured_strain").is_some());
    for e in ["strain/kymograph", "fit", "metadata"] {
        let s = summary.entity(e).unwrap_or_else(|| panic!("{e}"));
        assert!(s.static_rows >= 1, "{e} is static");
    }
}
