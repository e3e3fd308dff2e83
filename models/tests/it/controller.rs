//! Guards the controller of issue 4: appendix checkpoints, kernels, look-up, thesis claims.

use peristalsis_models::controller::{ControllerParams, Noise, RunOptions, StateArray, run};

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

#[test]
fn closed_loop_noise_free_checkpoints_match_issue() {
    // Guards step-for-step agreement with the appendix (issue 4 checkpoints, sums over 150).
    let p = ControllerParams::closed_loop();
    let r = run(
        &p,
        &RunOptions {
            steps: 200,
            noise: Noise::Off,
        },
    )
    .expect("run");
    let expected = [
        (1, -4.9797166816, -7.4695749280, 72.9120126786),
        (10, -0.7809738422, 22.3870383120, 83.7048756111),
        (50, 22.5860402063, 29.3145837168, 88.1847068096),
        (200, 18.6589830216, 43.2141738119, 94.8155348406),
    ];
    for (t, el, eh, lml) in expected {
        let s = t - 1;
        let got = (
            r.row_sum(StateArray::ELong, s),
            r.row_sum(StateArray::EHoop, s),
            r.row_sum(StateArray::Lml, s),
        );
        println!("t={t}: {got:?}");
        assert!(rel(got.0, el) < 1e-9, "t={t} ELong {} vs {el}", got.0);
        assert!(rel(got.1, eh) < 1e-9, "t={t} EHoop {} vs {eh}", got.1);
        assert!(rel(got.2, lml) < 1e-9, "t={t} LML {} vs {lml}", got.2);
    }
}
