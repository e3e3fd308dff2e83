//! Guards the thesis reference numbers the models must reproduce (ch. 6, 10.2).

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
    assert!(
        (speed / 4.3 - 1.0).abs() < 0.01,
        "mean speed {speed} m/min, thesis ~4.3"
    );
    let peak = g.peak_strain();
    assert!(
        (peak / 1.81 - 1.0).abs() < 0.01,
        "peak strain {peak}, thesis 1.81"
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
