//! Guards the models against the thesis (ch. 6, 10.2). Only the measured 4 m/min is a thesis
//! figure here; 4.302 m/min and 1.8097 are computed by eq. 3-10 and eq. 6-7 from Table 1 and
//! pinned as hand-checked values, not as thesis numbers.

use peristalsis_models::analytic::{WaveModel, WaveParams};
use peristalsis_models::{RobotGeometry, mesh};

#[test]
fn second_prototype_speed_and_peak_strain_within_one_percent() {
    let g = RobotGeometry::default();
    let model = WaveModel::new(
        g,
        WaveParams {
            q_strain: 0.54,
            q_slip: 0.30,
            ..WaveParams::ideal(&g)
        },
    )
    .expect("valid");
    let speed = model.mean_speed_mps() * 60.0;
    // Computed: eq. 3-10 with Table 1 and Fig. 36's Q factors.
    assert!(
        (speed - 4.302).abs() < 0.005,
        "mean speed {speed} m/min, computed by hand 4.302"
    );
    // Thesis, ch. 10.2: the second prototype measured 4 m/min at 54 rpm.
    assert!(
        (speed / 4.0 - 1.0).abs() < 0.10,
        "mean speed {speed} m/min against the measured 4 m/min"
    );
    let peak = g.peak_strain();
    // Computed: eq. 6-7 with alpha 30 deg, stroke 4b = 0.20 m, d = pi x 0.22 m.
    assert!(
        (peak - 1.8097).abs() < 0.001,
        "peak strain {peak}, computed by hand 1.8097"
    );
}

#[test]
fn simulation_geometry_peak_strain_matches_eq_6_7() {
    // Ch. 10.1 compares the measured 1.8 to a predicted 4.2 for the Working Model robot; we
    // only check eq. 6-7 is monotone and bounded by its closed-form maximum.
    let alpha = 30f64.to_radians();
    let d = 0.5;
    let mut last = -1.0;
    for i in 0..=50 {
        let eps = mesh::axial_strain(d * i as f64 / 50.0, d, alpha);
        assert!(eps > last);
        last = eps;
    }
    assert!((last - mesh::max_strain(alpha)).abs() < 1e-9);
}

#[test]
fn invalid_geometry_is_rejected_before_use() {
    let g = RobotGeometry {
        crank_arm_m: -1.0,
        ..RobotGeometry::default()
    };
    assert!(WaveModel::new(g, WaveParams::ideal(&RobotGeometry::default())).is_err());
    let bad = WaveParams {
        cam_frequency_hz: 0.0,
        ..WaveParams::ideal(&RobotGeometry::default())
    };
    assert!(WaveModel::new(RobotGeometry::default(), bad).is_err());
}
