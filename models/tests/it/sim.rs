//! Guards the 2-D dynamic simulation of ch. 7 against the thesis results of ch. 10.1 and
//! against the physics it must keep (joints, ground, determinism).

use peristalsis_models::fit::{self, FitOptions, Variant};
use peristalsis_models::signal;
use peristalsis_models::sim::{self, SimError, SimParams, SimRun, StripKind, TorsionModel};

/// Settling time before the measured window, as the pipeline's `default_settle_s`: the ramp
/// plus two cam cycles (the thesis reaches its "maximum average speed after two cycles",
/// Fig. 34), shortened so that 1.5 cycles remain, but not below the ramp's end.
fn settle_s(p: &SimParams) -> f64 {
    let period = 1.0 / p.cam_frequency_hz();
    (p.ramp_s + 2.0 * period)
        .min(p.duration_s - 1.5 * period)
        .max(p.ramp_s.min(0.5 * p.duration_s))
}

fn fig31_run(n_waves: usize, duration_s: f64) -> SimRun {
    let p = SimParams {
        duration_s,
        ..SimParams::fig31(n_waves)
    };
    sim::simulate(&p).expect("simulation runs")
}

#[test]
#[ignore = "probe: prints figures"]
fn probe() {
    // Experiments: `W=123 TM=explicit DT=0.00025 BAR=0.168 cargo test -p peristalsis-models --test it
    // sim::probe -- --ignored --nocapture --exact` (env names below).
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let base = SimParams::default();
    let waves = std::env::var("W").unwrap_or_else(|_| "123".into());
    for w in waves.chars().filter_map(|c| c.to_digit(10)) {
        let p = SimParams {
            duration_s: env("D", 9.0),
            time_step_s: env("DT", base.time_step_s),
            solver_substeps: env("SUB", base.solver_substeps as f64) as usize,
            body_wave_period_s: env("TW", base.body_wave_period_s),
            torsion_stiffness_nm_per_rad: env("KT", base.torsion_stiffness_nm_per_rad),
            torsion_damping_nms_per_rad: env("CT", base.torsion_damping_nms_per_rad),
            axial_rest_length_m: env("AR", base.axial_rest_length_m),
            braid_start_angle_deg: env("AL", base.braid_start_angle_deg),
            axial_stiffness_n_per_m: env("KA", base.axial_stiffness_n_per_m),
            mesh_bar_length_m: std::env::var("BAR").ok().and_then(|s| s.parse().ok()),
            static_friction: env("MUS", base.static_friction),
            kinetic_friction: env("MUK", base.kinetic_friction),
            stick_speed_mps: env("VST", base.stick_speed_mps),
            torsion_model: match std::env::var("TM").as_deref() {
                Ok("explicit") => TorsionModel::Explicit,
                Ok("rapier_motor") => TorsionModel::RapierMotor,
                _ => base.torsion_model,
            },
            ..SimParams::fig31(w as usize)
        };
        let t0 = std::time::Instant::now();
        let run = sim::simulate(&p).expect("runs");
        let wall = t0.elapsed();
        for k in (0..run.time_s.len()).step_by(if env("V", 0.0) > 0.0 { 25 } else { 1_000_000 }) {
            let c: String = run
                .foot_contact
                .iter()
                .map(|c| if c[k] { '#' } else { '.' })
                .collect();
            let segs: String = run
                .segment_length_m
                .iter()
                .map(|s| format!("{:4.0}", s[k] * 1000.0))
                .collect();
            println!(
                "t {:5.2} com ({:7.4},{:6.4}) act0 {:.3}/{:.3} gap {:.4} bars {} {} {}",
                run.time_s[k],
                run.com_x_m[k],
                run.com_y_m[k],
                run.actuator_command_m[0][k],
                run.actuator_length_m[0][k],
                run.joint_error_m[k],
                run.bar_ground_contacts[k],
                c,
                segs
            );
        }
        for fr in std::env::var("FR")
            .unwrap_or_default()
            .split(',')
            .filter_map(|t| t.parse::<f64>().ok())
        {
            let k = ((fr * p.output_rate_hz).round() as usize).min(run.time_s.len() - 1);
            for strip in &run.body.strips {
                let pts: Vec<String> = run
                    .body
                    .strip_points(k, strip)
                    .iter()
                    .map(|(x, y)| format!("{x:.4},{y:.4}"))
                    .collect();
                println!(
                    "STRIP {} {:?} {} {}",
                    run.time_s[k],
                    strip.kind,
                    strip.segment,
                    pts.join(" ")
                );
            }
            for i in 0..p.n_segments {
                println!(
                    "FOOT {} {} {:.4} {:.4} {}",
                    run.time_s[k],
                    i,
                    run.foot_x_m[i][k],
                    run.foot_y_m[i][k],
                    run.foot_contact[i][k]
                );
            }
        }
        let s = run.summary(settle_s(&p)).expect("window");
        let both = fit_run(&run, Variant::Both);
        let bars = run.bar_ground_contacts.iter().sum::<usize>() as f64
            / run.bar_ground_contacts.len() as f64;
        println!(
            "bar contacts per sample {bars:.2}; feet backward/forward travel {:.3} (in contact {:.3})",
            s.retrograde_ratio, s.retrograde_in_contact_ratio
        );
        println!(
            "W {} BL/s {:.4} m/s {:.4} body {:.3} seg {:.3}..{:.3} peak {:.2} contact {:.2} maxgap {:.4} | Qstrain {:.3} Qslip {:.3} ratio {:.3} rmse {:.4} | wall {:.2?}",
            p.n_waves,
            s.speed_body_lengths_per_s,
            s.mean_speed_mps,
            s.mean_body_length_m,
            s.min_segment_length_m,
            s.max_segment_length_m,
            s.peak_strain,
            s.contact_fraction,
            run.joint_error_m.iter().fold(0.0f64, |m, &x| m.max(x)),
            both.params.q_strain,
            both.params.q_slip,
            both.params.q_slip / both.params.q_strain,
            both.rmse_position_m,
            wall
        );
    }
}

#[test]
fn defaults_are_table_2_and_validate() {
    // Guards the Table 2 / eq. 7-1 defaults and that they pass validation.
    let p = SimParams::default();
    assert_eq!(p.n_segments, 12);
    assert_eq!(p.pieces_per_bar, 3);
    assert_eq!(
        (p.actuator_d_m, p.cam_radius_m, p.crank_arm_m),
        (0.5, 0.08, 0.07)
    );
    assert_eq!(p.torsion_stiffness_nm_per_rad, 6.0);
    assert_eq!(p.torsion_model, TorsionModel::SpringPair);
    // The bar of eq. 6-3 (0.2437 m) against the one Table 2's shortest segment implies:
    // sqrt(0.073^2 + 0.48^2) / 2 = 0.2428 m.
    assert!((p.bar_length_m() - 0.2437).abs() < 1e-4);
    assert!((p.bar_length_m() - 0.2428).abs() < 0.005 * 0.2428);
    assert_eq!(p.built_height_m(), p.relaxed_height_m());
    assert!((p.built_segment_length_m() - p.rest_segment_length_m()).abs() < 1e-12);
    assert_eq!(
        (p.actuator_stiffness_n_per_m, p.actuator_damping_ns_per_m),
        (640.0, 1.0)
    );
    assert_eq!(
        (p.axial_stiffness_n_per_m, p.axial_rest_length_m),
        (127.0, 0.15)
    );
    assert_eq!(p.total_mass_kg, 0.19);
    assert_eq!((p.static_friction, p.kinetic_friction), (0.3, 0.2));
    p.validate().expect("defaults are valid");
    // eq. 6-7 with d = 0.48 m, stroke 0.28 m, alpha = 20 deg: 4.25 (thesis: 4.2).
    assert!((p.predicted_peak_strain() - 4.25).abs() < 0.01);
    // Same wave speed for every wave count: the cam turns n_waves times per crossing.
    assert!(
        (SimParams::fig31(3).cam_frequency_hz() - 3.0 * SimParams::fig31(1).cam_frequency_hz())
            .abs()
            < 1e-12
    );
}

#[test]
fn invalid_parameters_are_rejected_before_a_run() {
    // Guards validate(): each bad value is named in the error and nothing is simulated.
    let cases: Vec<(SimParams, &str)> = vec![
        (
            SimParams {
                n_segments: 5,
                ..SimParams::default()
            },
            "n_segments",
        ),
        (
            SimParams {
                n_waves: 0,
                ..SimParams::default()
            },
            "n_waves",
        ),
        (
            SimParams {
                time_step_s: 0.0,
                ..SimParams::default()
            },
            "time_step_s",
        ),
        (
            SimParams {
                static_friction: 0.1,
                ..SimParams::default()
            },
            "static_friction",
        ),
        (
            SimParams {
                actuator_d_m: 0.2,
                ..SimParams::default()
            },
            "actuator_d_m",
        ),
        (
            SimParams {
                total_mass_kg: f64::NAN,
                ..SimParams::default()
            },
            "total_mass_kg",
        ),
        (
            SimParams {
                torsion_damping_nms_per_rad: 0.03,
                ..SimParams::default()
            },
            "torsion_damping_nms_per_rad",
        ),
        (
            SimParams {
                mesh_bar_length_m: Some(0.05),
                ..SimParams::default()
            },
            "mesh_bar_length_m",
        ),
    ];
    for (p, name) in cases {
        match sim::simulate(&p) {
            Err(SimError::InvalidParameter { name: got, .. }) => assert_eq!(got, name),
            other => panic!("{name}: expected InvalidParameter, got {other:?}"),
        }
    }
}

#[test]
fn params_deserialize_with_defaults_and_reject_unknown_fields() {
    // Guards the serde contract of the config file: partial tables fill from defaults.
    let p: SimParams = serde_json_like("{\"n_waves\": 3}");
    assert_eq!(p.n_waves, 3);
    assert_eq!(p.n_segments, 12);
    assert!(
        serde::Deserialize::deserialize(serde::de::value::MapDeserializer::<
            _,
            serde::de::value::Error,
        >::new([("no_such_field", 1.0f64)].into_iter()))
        .map(|p: SimParams| p)
        .is_err()
    );
}

/// Deserializes a flat `{"key": number}` object without a JSON dependency.
fn serde_json_like(text: &str) -> SimParams {
    let body = text.trim().trim_start_matches('{').trim_end_matches('}');
    let pairs: Vec<(String, u64)> = body
        .split(',')
        .map(|kv| {
            let (k, v) = kv.split_once(':').expect("key: value");
            (
                k.trim().trim_matches('"').to_string(),
                v.trim().parse().expect("integer"),
            )
        })
        .collect();
    serde::Deserialize::deserialize(serde::de::value::MapDeserializer::<
        _,
        serde::de::value::Error,
    >::new(pairs.into_iter()))
    .expect("valid")
}

#[test]
fn two_runs_are_bit_identical() {
    // Guards determinism: same parameters, same bits (enhanced-determinism, fixed step).
    let p = SimParams {
        duration_s: 1.5,
        n_segments: 8,
        ..SimParams::default()
    };
    let a = sim::simulate(&p).expect("runs");
    let b = sim::simulate(&p).expect("runs");
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.com_x_m), bits(&b.com_x_m));
    for i in 0..p.n_segments {
        assert_eq!(bits(&a.foot_x_m[i]), bits(&b.foot_x_m[i]));
        assert_eq!(bits(&a.foot_y_m[i]), bits(&b.foot_y_m[i]));
        assert_eq!(bits(&a.actuator_length_m[i]), bits(&b.actuator_length_m[i]));
    }
    assert_eq!(bits(&a.body.x_m), bits(&b.body.x_m));
    assert_eq!(a, b);
}

#[test]
fn outputs_have_the_documented_shape_and_physics_holds() {
    // Guards output layout, mass, ground, joint drift and the actuator command of eq. 7-1.
    let p = SimParams {
        duration_s: 3.0,
        ..SimParams::fig31(2)
    };
    let run = sim::simulate(&p).expect("runs");
    let n = run.time_s.len();
    assert_eq!(n, 301, "100 Hz over 3 s plus t = 0");
    assert!((run.time_s[n - 1] - 3.0).abs() < 1e-9);
    for series in [
        &run.foot_x_m,
        &run.foot_y_m,
        &run.actuator_command_m,
        &run.actuator_length_m,
        &run.segment_length_m,
    ] {
        assert_eq!(series.len(), 12);
        assert!(series.iter().all(|s| s.len() == n));
    }
    assert!(run.foot_contact.iter().all(|s| s.len() == n));
    // Head first along +x.
    for i in 0..11 {
        assert!(run.foot_x_m[i][n - 1] > run.foot_x_m[i + 1][n - 1]);
    }
    // Feet never sink more than 3 mm into the ground; touching feet are low.
    for i in 0..12 {
        for k in 0..n {
            let y = run.foot_y_m[i][k];
            assert!(
                y > p.foot_radius_m - 0.003,
                "foot {i} at y = {y} m, t = {}",
                run.time_s[k]
            );
            if run.foot_contact[i][k] {
                assert!(y < p.foot_radius_m + 0.01, "foot {i} touching at y = {y}");
            }
        }
    }
    // The mesh holds together: pins stay within 4 mm (bar length 0.24 m).
    let worst = run.joint_error_m.iter().fold(0.0f64, |m, &x| m.max(x));
    assert!(worst < 0.004, "joint drift {worst} m");
    // After the ramp the command is eq. 7-1.
    let k = n - 1;
    assert_eq!(
        run.actuator_command_m[4][k],
        sim::eq_7_1_length_m(&p, 4, run.time_s[k])
    );
    // Strips: 4 bars of 4 points and 2 springs of 2 points per segment.
    assert_eq!(run.body.points_per_frame, 12 * (4 * 4 + 2 * 2));
    assert_eq!(run.body.x_m.len(), n * run.body.points_per_frame);
    let actuator = run
        .body
        .strips
        .iter()
        .find(|s| s.kind == StripKind::Actuator && s.segment == 4)
        .expect("strip");
    let pts = run.body.strip_points(k, actuator);
    let len = ((pts[0].0 - pts[1].0).powi(2) + (pts[0].1 - pts[1].1).powi(2)).sqrt();
    assert!((len - run.actuator_length_m[4][k]).abs() < 1e-12);
}

/// Fits the analytical model (eq. 3-10) to the feet of a simulated run, like the pipeline
/// does with robot markers: all feet jointly (or only foot `FOOT`), from the settling time.
fn fit_run(run: &SimRun, variant: Variant) -> fit::FitResult {
    let only: Option<usize> = std::env::var("FOOT").ok().and_then(|s| s.parse().ok());
    let feet: Vec<usize> = (0..run.params.n_segments)
        .filter(|i| only.is_none_or(|o| o == *i))
        .collect();
    run.fit_feet(
        settle_s(&run.params),
        &feet,
        variant,
        &FitOptions::default(),
    )
    .expect("fit runs")
}

#[test]
fn fig31_one_wave_fastest_three_slowest_within_factor_two() {
    // Guards Fig. 31 and ch. 10.1: 0.17 > 0.12 > 0.078 body lengths/s for 1, 2, 3 waves
    // at the same wave speed, each within a factor of 2; and the Fig. 32/33 fits.
    let thesis = [0.17, 0.12, 0.078];
    let mut speeds = Vec::new();
    let mut runs = Vec::new();
    for waves in 1..=3 {
        let run = fig31_run(waves, 9.0);
        let s = run.summary(settle_s(&run.params)).expect("window");
        println!(
            "{waves} wave(s): {:.4} BL/s (thesis {}), {:.4} m/s, body {:.3} m, segments {:.3}..{:.3} m, peak strain {:.2} (eq. 6-7 {:.2}), contact {:.2}, retrograde {:.3} (in contact {:.3})",
            s.speed_body_lengths_per_s,
            thesis[waves - 1],
            s.mean_speed_mps,
            s.mean_body_length_m,
            s.min_segment_length_m,
            s.max_segment_length_m,
            s.peak_strain,
            s.predicted_peak_strain,
            s.contact_fraction,
            s.retrograde_ratio,
            s.retrograde_in_contact_ratio
        );
        speeds.push(s.speed_body_lengths_per_s);
        // The measured peak strain stays below the eq. 6-7 prediction (ch. 10.1: 1.8 < 4.2).
        assert!(s.peak_strain > 0.5 && s.peak_strain < s.predicted_peak_strain);
        runs.push(run);
    }
    assert!(speeds[0] > speeds[1] && speeds[1] > speeds[2], "{speeds:?}");
    for (got, want) in speeds.iter().zip(thesis) {
        assert!(
            *got > want / 2.0 && *got < want * 2.0,
            "{got} not within a factor of 2 of {want}"
        );
    }
    let mut q = Vec::new();
    for (i, run) in runs.iter().enumerate() {
        let both = fit_run(run, Variant::Both);
        println!(
            "{} wave(s) fit `both`: Q_strain {:.3}, Q_slip {:.3}, Q_slip/Q_strain {:.3}, rmse {:.4} m, r2 {:.3}, {:?}",
            i + 1,
            both.params.q_strain,
            both.params.q_slip,
            both.params.q_slip / both.params.q_strain,
            both.rmse_position_m,
            both.r2_position,
            both.status
        );
        q.push((both.params.q_strain, both.params.q_slip));
    }
    // Fig. 32/33: three waves lose more strain than one (thesis 0.24 < 0.4). The slip
    // ordering (thesis Q_slip/Q_strain 2 for one wave > 0.92 for three) does not hold here
    // (1.71 < 2.84; the three-wave body really slips more, retrograde 0.33 against 0.05) and
    // is only reported (docs/science/simulation.md, "What was tried for the slip ordering").
    assert!(q.iter().all(|(qs, _)| *qs > 0.0 && *qs <= 1.5));
    assert!(
        q[2].0 < q[0].0,
        "Q_strain 3 waves {} vs 1 wave {}",
        q[2].0,
        q[0].0
    );
    // The clipped fit of the three-wave run used to end half a cycle off, with Q_strain
    // -1.48 and Q_slip 4.20 (a strain wave running backwards); Q_strain >= 0 keeps it on
    // the wave the cam drives.
    let clipped = fit_run(&runs[2], Variant::BothClip);
    println!(
        "3 waves fit `both_clip`: Q_strain {:.3}, Q_slip {:.3}, floor {:?}, rmse {:.4} m, {:?}",
        clipped.params.q_strain,
        clipped.params.q_slip,
        clipped.params.eps_floor,
        clipped.rmse_position_m,
        clipped.status
    );
    assert!(clipped.converged(), "{:?}", clipped.status);
    assert!(
        clipped.params.q_strain > 0.0,
        "Q_strain {}",
        clipped.params.q_strain
    );
    let phase_error = signal::wrap_angle(clipped.params.cam_phase_rad);
    assert!(phase_error.abs() < 0.5, "cam phase {phase_error} rad off");
}

#[test]
fn every_torsion_model_runs_stable() {
    // Guards the three torsional spring models: the mesh holds together and stays finite at
    // the default step.
    for torsion_model in [
        TorsionModel::SpringPair,
        TorsionModel::Explicit,
        TorsionModel::RapierMotor,
    ] {
        let p = SimParams {
            duration_s: 2.0,
            n_segments: 8,
            torsion_model,
            ..SimParams::default()
        };
        let run = sim::simulate(&p).expect("runs");
        let worst = run.joint_error_m.iter().fold(0.0f64, |m, &x| m.max(x));
        assert!(worst < 0.004, "{torsion_model:?}: joint drift {worst} m");
        assert!(
            run.com_y_m
                .iter()
                .all(|y| y.is_finite() && *y > 0.0 && *y < 1.0),
            "{torsion_model:?}"
        );
    }
}

#[test]
fn wavelength_of_the_rigid_body_changes_length_by_hand() {
    // Guards `wavelength_length_range_m` (eq. 6-4 of eq. 7-1) with three waves, four segments
    // per wave: rhombus diagonal 2f = 0.48 / cos(10 deg) = 0.487399 m; hoop
    // h = 0.5 - 2 sqrt(a^2 + b^2 - 2ab cos theta), length sqrt((2f)^2 - h^2). Phases 0, 90,
    // 180, 270 deg: 0.084637 + 2 * 0.393651 + 0.444475 = 1.316414 m (shortest); phases 45,
    // 135, 225, 315 deg: 2 * (0.300531 + 0.433531) = 1.468124 m (longest): 11 % change.
    let (lo, hi) = sim::wavelength_length_range_m(&SimParams::fig31(3));
    assert!((lo - 1.316414).abs() < 2e-5, "{lo}");
    assert!((hi - 1.468124).abs() < 1e-4, "{hi}");
    // Twelve segments per wave nearly keep their length (1 %).
    let (lo1, hi1) = sim::wavelength_length_range_m(&SimParams::fig31(1));
    assert!(
        (hi1 - lo1) / lo1 < 0.011 && (hi1 - lo1) / lo1 > 0.009,
        "{lo1} {hi1}"
    );
}

#[test]
fn rigid_kinematics_give_fig31_ordering_and_more_fitted_slip_with_more_waves() {
    // Guards the rigid no-slip reference of ch. 10.1: twelve rigid segments alone, standing on
    // their tallest feet, order the speeds as Fig. 31 (within a factor 2 of each figure), and
    // the eq. 3-10 fit reads the discrete steps as slip that grows with the number of waves
    // (Q_slip/Q_strain 0.98 / 1.89 / 2.86): the thesis's reverse slip ordering cannot come
    // from the kinematics of eq. 6-4 and eq. 7-1.
    let thesis = [0.17, 0.12, 0.078];
    let mut speeds = Vec::new();
    let mut ratios = Vec::new();
    for waves in 1..=3 {
        let p = SimParams {
            duration_s: 9.0,
            ..SimParams::fig31(waves)
        };
        let run = sim::rigid_kinematics(&p).expect("kinematics");
        let from = settle_s(&p);
        // A foot that stands in two consecutive samples does not move (one anchor at a time
        // with one wave; with three, the three anchors slip symmetrically).
        if waves == 1 {
            for (x, stand) in run.foot_x_m.iter().zip(&run.anchored) {
                for k in 1..x.len() {
                    if stand[k] && stand[k - 1] {
                        assert!((x[k] - x[k - 1]).abs() < 1e-12);
                    }
                }
            }
        }
        let speed = run.speed_body_lengths_per_s(from).expect("window");
        let both = run
            .fit(from, Variant::Both, &FitOptions::default())
            .expect("fit");
        assert!(both.converged(), "{:?}", both.status);
        let ratio = both.params.q_slip / both.params.q_strain;
        println!(
            "rigid, {waves} wave(s): {speed:.3} BL/s (thesis {}), Q_strain {:.3}, Q_slip {:.3}, ratio {ratio:.2}, retrograde {:.2}",
            thesis[waves - 1],
            both.params.q_strain,
            both.params.q_slip,
            run.retrograde_ratio(from).expect("window")
        );
        assert!(speed > thesis[waves - 1] / 2.0 && speed < thesis[waves - 1] * 2.0);
        speeds.push(speed);
        ratios.push(ratio);
    }
    assert!(speeds[0] > speeds[1] && speeds[1] > speeds[2], "{speeds:?}");
    assert!(ratios[0] < ratios[1] && ratios[1] < ratios[2], "{ratios:?}");
    assert!(ratios[0] < 1.2 && ratios[2] > 2.0, "{ratios:?}");
}
