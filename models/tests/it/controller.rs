//! Guards the controller of issue 4: appendix checkpoints, kernels, look-up table, body
//! kinematics, noise, config, and the thesis claims of ch. 10 (Fig. 38-42).

use peristalsis_models::controller::kernels::{
    boundary_lr, conv_same, decrement, long_flat_offset_hat, mech_boundary, sigmoid,
};
use peristalsis_models::controller::lookup::{KinLookup, bracket, force_sum, length_solver2};
use peristalsis_models::controller::noise::noise_sequence;
use peristalsis_models::controller::*;

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

fn quiet(p: &ControllerParams, steps: usize) -> ControllerRun {
    run(
        p,
        &RunOptions {
            steps,
            noise: Noise::Off,
        },
    )
    .expect("run")
}

fn open(l: f64, r: f64) -> ControllerParams {
    ControllerParams {
        wie_left: l,
        wie_right: r,
        ..ControllerParams::open_loop()
    }
}

fn waves(p: &ControllerParams) -> WaveMeasures {
    wave_measures(&quiet(p, 1800), &WaveOptions::default()).expect("measures")
}

#[test]
fn closed_loop_noise_free_checkpoints_match_issue() {
    // Guards step-for-step agreement with the appendix (issue 4 checkpoints, sums over 150).
    let r = quiet(&ControllerParams::closed_loop(), 200);
    let expected = [
        (1, -4.9797166816, -7.4695749280, 72.9120126786),
        (10, -0.7809738422, 22.3870383120, 83.7048756111),
        (50, 22.5860402063, 29.3145837168, 88.1847068096),
        (200, 18.6589830216, 43.2141738119, 94.8155348406),
    ];
    for (t, el, eh, lml) in expected {
        let s = t - 1;
        let got = [
            r.row_sum(StateArray::ELong, s),
            r.row_sum(StateArray::EHoop, s),
            r.row_sum(StateArray::Lml, s),
        ];
        for (g, want, name) in [
            (got[0], el, "ELong"),
            (got[1], eh, "EHoop"),
            (got[2], lml, "LML"),
        ] {
            assert!(rel(g, want) < 1e-9, "t={t} {name} {g} vs {want}");
        }
    }
}

#[test]
fn sigmoid_matches_appendix_formula() {
    // Guards the generalized logistic: sigma(0) = 0, midpoint at 3/7, both bounds.
    assert!(sigmoid(0.0).abs() < 1e-16);
    let c = 1.0 / (1.0 + 3f64.exp());
    assert!((sigmoid(3.0 / 7.0) - (0.5 - c) * 1.05).abs() < 1e-15);
    assert!((sigmoid(-50.0) + c * 1.05).abs() < 1e-15);
    assert!((sigmoid(50.0) - (1.0 - c) * 1.05).abs() < 1e-15);
}

#[test]
fn long_flat_offset_hat_by_hand() {
    // Guards kernel taps exp(-(j - r - 1 - shift)^2 / se), normalised, 2r + 1 long.
    let k = long_flat_offset_hat(30.0, 2, 0.0);
    let raw = [
        (-4.0f64 / 30.0).exp(),
        (-1.0f64 / 30.0).exp(),
        1.0,
        (-1.0f64 / 30.0).exp(),
        (-4.0f64 / 30.0).exp(),
    ];
    let s: f64 = raw.iter().sum();
    for (a, b) in k.iter().zip(raw) {
        assert!((a - b / s).abs() < 1e-15);
    }
    let shifted = long_flat_offset_hat(180.0, 32, -13.0);
    assert_eq!(shifted.len(), 65);
    let peak = shifted
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, _)| i);
    assert_eq!(peak, Some(32 - 13), "IhatLeft peaks 13 taps left of centre");
    assert!((shifted.iter().sum::<f64>() - 1.0).abs() < 1e-14);
    let right = long_flat_offset_hat(180.0, 32, 13.0);
    for i in 0..65 {
        assert!(
            (right[i] - shifted[64 - i]).abs() < 1e-16,
            "IhatRight mirrors IhatLeft"
        );
    }
}

#[test]
fn conv_same_by_hand() {
    // Guards MATLAB conv(u, v, 'same'): full [1 2 2 -2 -3], central part [2 2 -2].
    assert_eq!(
        conv_same(&[1.0, 2.0, 3.0], &[1.0, 0.0, -1.0]),
        vec![2.0, 2.0, -2.0]
    );
    // Asymmetric kernel: conv flips it (u = delta at 3 spreads to [.., 3, 2, 1] order).
    assert_eq!(
        conv_same(&[0.0, 0.0, 1.0, 0.0, 0.0], &[1.0, 2.0, 3.0]),
        vec![0.0, 1.0, 2.0, 3.0, 0.0]
    );
}

#[test]
fn boundary_and_decrement_profiles_by_hand() {
    // Guards BoundaryCondLR, MechBoundaryCond and Decrement (with its fliplr).
    let b = boundary_lr(150, 25);
    assert_eq!(b[0], 0.0);
    assert!((b[1] - (1.0f64 / 25.0).powf(1.3)).abs() < 1e-16);
    assert_eq!(b[25], 1.0);
    assert_eq!(b[124], 1.0);
    assert!((b[125] - (24.0f64 / 25.0).powf(1.3)).abs() < 1e-16);
    assert_eq!(b[149], 0.0);
    let m = mech_boundary(150, 18);
    assert_eq!(m[0], 0.0);
    assert!((m[20] - (20.0f64 / 40.0).powi(4)).abs() < 1e-16);
    assert!((m[111] - (20.0f64 / 30.0).powi(4)).abs() < 1e-16);
    assert!(m[131..].iter().all(|&v| v == 0.0));
    let d = decrement(150, 25, 0.7, 0.32, 1.0);
    let tail = 0.32 + (1.8f64 * 45.0).powi(4) / (1.4f64 * 105.0).powi(4);
    assert!((d[0] - tail).abs() < 1e-12, "tail {} vs {tail}", d[0]);
    assert!((d[45] - 0.32).abs() < 1e-12);
    assert_eq!(d[149], 1.0);
    assert!(
        decrement(150, 1130, 0.7, 0.32, 1.0)
            .iter()
            .all(|&v| v == 1.0)
    );
}

#[test]
fn length_solver2_root_and_lookup_table() {
    // Guards LengthSolver2 (residual zero at the root, inside the bracket) and KinLookup.
    let (lo, hi) = bracket(0.5);
    assert_eq!((lo, hi), (0.01, 0.94));
    assert!((length_solver2(0.0, 0.0, 0.65, 0.5).expect("root") - 0.5).abs() < 1e-15);
    for (f1, fc) in [
        (0.3, 0.1),
        (29.0 / 30.0, 0.0),
        (0.0, 29.0 / 30.0),
        (0.5, 0.5),
    ] {
        let x = length_solver2(f1, fc, 0.65, 0.5).expect("root");
        assert!((lo..=hi).contains(&x));
        assert!(
            force_sum(f1, fc, 0.65, 0.5, x).abs() < 1e-12,
            "residual at ({f1}, {fc})"
        );
    }
    // Hand value: Fc = 0 gives tan((x - L) pi/(2L)) A = -F1.
    let x = length_solver2(0.3, 0.0, 0.65, 0.5).expect("root");
    assert!((x - (0.5 + (-0.3f64 / 0.65).atan() / std::f64::consts::PI)).abs() < 1e-14);
    let t = KinLookup::new(30, 0.65, 0.5).expect("table");
    assert_eq!(
        t.get(1, 1),
        length_solver2(0.0, 0.0, 0.65, 0.5).expect("root")
    );
    assert_eq!(
        t.get(10, 4),
        length_solver2(9.0 / 30.0, 3.0 / 30.0, 0.65, 0.5).expect("root")
    );
    assert!(
        t.get(30, 1) < t.get(1, 1) && t.get(1, 30) > t.get(1, 1),
        "long shortens, hoop lengthens"
    );
    // MATLAB round (half away from zero) of max(E * 30, 1).
    assert_eq!(t.lookup(1.5 / 30.0, 0.0), t.get(2, 1));
    assert_eq!(t.lookup(1.49 / 30.0, -0.1), t.get(1, 1));
    assert_eq!(t.lookup(1.0, 1.0), t.get(30, 30));
}

fn hand_run(
    lml: impl Fn(usize, usize) -> f64,
    hml: impl Fn(usize, usize) -> f64,
    steps: usize,
) -> ControllerRun {
    let p = ControllerParams::closed_loop();
    let n = p.worm_length;
    let mut arrays: [Vec<f64>; 8] = std::array::from_fn(|_| vec![0.0; steps * n]);
    for s in 0..steps {
        for e in 0..n {
            arrays[0][s * n + e] = 0.3;
            arrays[1][s * n + e] = 0.2;
            arrays[6][s * n + e] = lml(s, e);
            arrays[7][s * n + e] = hml(s, e);
        }
    }
    let time: Vec<f64> = (1..=steps).map(|t| t as f64).collect();
    ControllerRun::from_parts(p, time, vec![1.5; steps], vec![8.0; steps], arrays).expect("parts")
}

#[test]
fn kinematics_of_hand_made_posture() {
    // Guards summed lengths, no slip at the widest element, speed, activation, markers.
    // Element 10 (0-based 9) grows 0.1 per step; element 100 (0-based 99) is widest
    // (HML2 = HML MechBoundaryCond2 is 1 x HML there).
    let r = hand_run(
        |s, e| if e == 9 { 0.5 + 0.1 * s as f64 } else { 0.5 },
        |_, e| if e == 99 { 0.9 } else { 0.5 },
        10,
    );
    let opts = KinematicsOptions {
        start_row: 0,
        smooth: false,
        appendix_lag: false,
        window: 3,
    };
    let k = body_kinematics(&r, &opts).expect("kinematics");
    assert_eq!(k.n_body, 132);
    assert!(k.widest.iter().all(|&w| w == 99));
    for s in 0..10 {
        assert!(
            (k.x(s, 99) - 50.0).abs() < 1e-12,
            "anchor fixed at 100 x 0.5"
        );
        assert!(
            (k.tail_x[s] + 0.1 * s as f64).abs() < 1e-12,
            "tail pulled back"
        );
        assert!((k.x(s, 0) - (k.tail_x[s] + 0.5)).abs() < 1e-12);
        assert!((k.activation_pct[s] - 50.0).abs() < 1e-12);
    }
    // The centre element (75) is between the growing element and the anchor: fixed.
    assert!(k.speed.iter().all(|v| v.abs() < 1e-12));
    let lag = body_kinematics(
        &r,
        &KinematicsOptions {
            appendix_lag: true,
            ..opts
        },
    )
    .expect("lag");
    assert!(
        (lag.tail_x[3] + 0.2).abs() < 1e-12,
        "printed loop corrects one step late"
    );
    let m = marker_tracks(&k, &MarkerOptions::default()).expect("markers");
    assert_eq!(m.markers.len(), 12);
    assert_eq!(m.markers[0], "e132");
    assert_eq!(m.element[11], 11);
    assert!(
        (m.x_m[0][0] - 66.0 * 0.005).abs() < 1e-12,
        "head at 132 x 0.5 units"
    );
    assert!((m.time_s[9] - 0.09).abs() < 1e-12);
    assert!((m.y_m[0][0] - 0.5 * 0.005).abs() < 1e-15);
}

#[test]
fn kinematics_widest_element_moves_body() {
    // Guards the speed sign: anchored at the widest element 91, a growing element 81
    // between it and the centre element 75 pushes the rear body back (-x).
    let r = hand_run(
        |s, e| if e == 80 { 0.5 + 0.05 * s as f64 } else { 0.5 },
        |_, e| if e == 90 { 0.9 } else { 0.5 },
        8,
    );
    let k = body_kinematics(
        &r,
        &KinematicsOptions {
            start_row: 0,
            smooth: false,
            appendix_lag: false,
            window: 1,
        },
    )
    .expect("kinematics");
    assert!(k.widest.iter().all(|&w| w == 90));
    assert!((k.speed[4] + 0.05).abs() < 1e-12, "speed {}", k.speed[4]);
    assert!((k.mean_speed(0, 7) + 0.05).abs() < 1e-12);
    assert!(
        (k.x(7, 131) - 66.0).abs() < 1e-12,
        "front of the anchor does not move"
    );
}

#[test]
fn lookup_slices_equals_elementwise_lookup() {
    // Guards the vectorised posture look-up against the one-element form, on rounding
    // boundaries (k + 0.5)/30, below 1/30, at and above 1, and NaN.
    let t = KinLookup::new(30, 0.65, 0.5).expect("table");
    let mut e = Vec::new();
    for k in -3..=33 {
        for d in [-1e-12, 0.0, 1e-12, 0.25] {
            e.push((k as f64 + 0.5) / 30.0 + d);
        }
    }
    e.extend([f64::NAN, -0.1, 1.0, 1.2]);
    let h: Vec<f64> = e.iter().rev().copied().collect();
    let mut idx = vec![0; e.len()];
    let mut out = vec![0.0; e.len()];
    t.lookup_slices(&e, &h, &mut idx, &mut out);
    for i in 0..e.len() {
        assert_eq!(out[i], t.lookup(e[i], h[i]), "{} {}", e[i], h[i]);
    }
}

#[test]
fn reused_recording_buffer_is_fully_overwritten() {
    // Guards the recording pool: a run writing into the buffer a dropped run of the same
    // size left behind gets every value from its own steps (compared with the states
    // handed to `run_observed`).
    let steps = 400;
    let first = run(
        &ControllerParams::closed_loop(),
        &RunOptions {
            steps,
            noise: Noise::Seeded(3),
        },
    )
    .expect("first");
    drop(first);
    let p = ControllerParams::open_loop();
    let opts = RunOptions {
        steps,
        noise: Noise::Off,
    };
    let second = run(&p, &opts).expect("second");
    let mut observed: Vec<Vec<f64>> = vec![Vec::new(); StateArray::ALL.len()];
    run_observed(&p, &opts, |step| {
        for (o, a) in observed.iter_mut().zip(StateArray::ALL) {
            o.extend_from_slice(step.state(a));
        }
    })
    .expect("observed");
    for (o, a) in observed.iter().zip(StateArray::ALL) {
        assert_eq!(second.array(a), &o[..], "{}", a.name());
    }
}

#[test]
fn shared_lookup_table_is_built_once_and_equals_a_fresh_one() {
    // Guards the per-process table cache: one table per (res, spring, rest) key, equal to
    // a freshly solved one, a different key a different table.
    let a = KinLookup::shared(30, 0.65, 0.5).expect("a");
    let b = KinLookup::shared(30, 0.65, 0.5).expect("b");
    assert!(std::sync::Arc::ptr_eq(&a, &b));
    assert_eq!(*a, KinLookup::new(30, 0.65, 0.5).expect("fresh"));
    let c = KinLookup::shared(30, 0.7, 0.5).expect("c");
    assert!(!std::sync::Arc::ptr_eq(&a, &c));
    assert_ne!(a.get(30, 1), c.get(30, 1));
}

#[test]
fn noise_thread_gives_the_same_run_as_inline_and_external_noise() {
    // Guards the noise producer thread (long seeded runs off a rayon pool): the same draws,
    // in the same order, across block boundaries (301 steps = 9 blocks of 32 + 13), as the
    // generator on the run's own thread (inside a rayon pool) and the external sequence.
    let p = ControllerParams::closed_loop();
    let opts = RunOptions {
        steps: 301,
        noise: Noise::Seeded(5),
    };
    let threaded = run(&p, &opts).expect("threaded");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let inline = pool.install(|| run(&p, &opts)).expect("inline");
    let seq = noise_sequence(5, 301, 150);
    let external = run(
        &p,
        &RunOptions {
            steps: 301,
            noise: Noise::External(&seq),
        },
    )
    .expect("external");
    for arr in StateArray::ALL {
        assert_eq!(threaded.array(arr), inline.array(arr), "{}", arr.name());
        assert_eq!(threaded.array(arr), external.array(arr), "{}", arr.name());
    }
}

#[test]
fn seeded_noise_is_reproducible_and_matches_external_sequence() {
    // Guards deterministic noise and the external-noise layout (steps x 6 x 150).
    let p = ControllerParams::closed_loop();
    let a = run(
        &p,
        &RunOptions {
            steps: 60,
            noise: Noise::Seeded(11),
        },
    )
    .expect("a");
    let b = run(
        &p,
        &RunOptions {
            steps: 60,
            noise: Noise::Seeded(11),
        },
    )
    .expect("b");
    let c = run(
        &p,
        &RunOptions {
            steps: 60,
            noise: Noise::Seeded(12),
        },
    )
    .expect("c");
    assert_eq!(a, b);
    assert_ne!(a.array(StateArray::ELong), c.array(StateArray::ELong));
    let seq = noise_sequence(11, 60, 150);
    let mean = seq.iter().sum::<f64>() / seq.len() as f64;
    let var = seq.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / seq.len() as f64;
    assert!(
        mean.abs() < 0.01 && (var - 1.0).abs() < 0.02,
        "standard normals: {mean} {var}"
    );
    let ext = run(
        &p,
        &RunOptions {
            steps: 60,
            noise: Noise::External(&seq),
        },
    )
    .expect("ext");
    for arr in StateArray::ALL {
        assert_eq!(ext.array(arr), a.array(arr), "{}", arr.name());
    }
    let short = run(
        &p,
        &RunOptions {
            steps: 61,
            noise: Noise::External(&seq),
        },
    );
    assert!(matches!(short, Err(ControllerError::NoiseTooShort { .. })));
}

#[test]
fn external_zero_noise_equals_noise_free_branch() {
    // Guards that noise enters only as sqrt(dt) N n (zero normals = noise-free branch).
    let p = ControllerParams::closed_loop();
    let zeros = vec![0.0; 30 * 6 * 150];
    let a = run(
        &p,
        &RunOptions {
            steps: 30,
            noise: Noise::External(&zeros),
        },
    )
    .expect("a");
    assert_eq!(a, quiet(&p, 30));
}

#[test]
fn config_loads_over_a_preset_and_rejects_unknown_keys() {
    // Guards serde: TOML over the open-loop preset, unknown keys and bad values rejected.
    let base = toml::Value::try_from(ControllerParams::open_loop()).expect("ser");
    let mut table = base.as_table().cloned().expect("table");
    let user: toml::Table = toml::from_str(
        "wie_left = 2.5\ntube = \"off\"\n[wie_schedule.test-cycle]\nwie_period = 150.0\n",
    )
    .expect("toml");
    for (k, v) in user {
        table.insert(k, v);
    }
    let p: ControllerParams = toml::Value::Table(table).try_into().expect("de");
    assert_eq!(p.wie_left, 2.5);
    assert_eq!(p.dec_start, 1130);
    assert_eq!(p.tube, TubeSchedule::Off);
    match &p.wie_schedule {
        WieSchedule::TestCycle(c) => assert_eq!((c.wie_period, c.delay), (150.0, 700.0)),
        other => panic!("schedule {other:?}"),
    }
    assert!(toml::from_str::<ControllerParams>("wie_lefty = 1.0").is_err());
    let bad = ControllerParams {
        dt: 0.0,
        ..ControllerParams::default()
    };
    assert!(matches!(
        bad.validate(),
        Err(ControllerError::InvalidParameter { name: "dt", .. })
    ));
    let bad = ControllerParams {
        blend: BlendProfile::Custom {
            g: vec![1.0; 3],
            sense: None,
        },
        ..ControllerParams::default()
    };
    assert!(matches!(
        bad.validate(),
        Err(ControllerError::InvalidSchedule(_))
    ));
    assert_eq!(
        Preset::parse("closed-loop").map(Preset::params),
        Some(ControllerParams::default())
    );
}

#[test]
fn wie_test_cycle_and_table_schedules() {
    // Guards the Fig. 38 descending schedule and schedules given as data.
    let c = WieTestCycle::default();
    assert_eq!(c.at(20.0, (3.0, 8.0)), (3.0, 8.0));
    let (l, r) = c.at(100.0, (3.0, 8.0));
    assert!((r - (4.0 + 4.0 * 0.5f64.sin())).abs() < 1e-15);
    assert!(
        (l - (4.0 - 4.0 * (100.0f64 / 200.0 / 0.8 - std::f64::consts::PI / 1.5).sin())).abs()
            < 1e-15
    );
    assert_eq!(c.at(801.0, (3.0, 8.0)), (0.5, 6.0));
    assert_eq!(c.at(1150.0, (3.0, 8.0)), (3.0, 3.0));
    assert_eq!(c.at(1301.0, (3.0, 8.0)), (2.5, 0.7));
    let t = WieSchedule::Table {
        time: vec![0.0, 100.0],
        left: vec![1.0, 3.0],
        right: vec![8.0, 4.0],
        linear: true,
    };
    assert_eq!(t.at(50.0, (0.0, 0.0)), (2.0, 6.0));
    assert_eq!(t.at(500.0, (0.0, 0.0)), (3.0, 4.0));
    let p = ControllerParams {
        wie_schedule: t,
        ..ControllerParams::open_loop()
    };
    let r = quiet(&p, 60);
    assert_eq!((r.wie_left[49], r.wie_right[49]), (2.0, 6.0));
}

#[test]
fn equal_inhibition_gives_a_static_wave() {
    // Guards Fig. 38: no difference in anterior and posterior inhibition, no travel.
    for w in [5.0, 8.0] {
        let r = quiet(&open(w, w), 1800);
        let m = wave_measures(&r, &WaveOptions::default()).expect("m");
        assert_eq!(m.temporal_frequency, 0.0);
        assert!(
            m.spatial_frequency > 1.5,
            "a wave pattern exists: {}",
            m.spatial_frequency
        );
        let a = r.row(StateArray::ELong, 1700);
        let b = r.row(StateArray::ELong, 1799);
        let d = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(d < 1e-3, "pattern frozen, max change {d}");
    }
}

#[test]
fn waves_travel_toward_weaker_inhibition_faster_with_larger_difference() {
    // Guards Fig. 38 A/B: direction follows the weaker side, speed grows with |difference|.
    let slow = waves(&open(6.0, 8.0));
    let mid = waves(&open(3.0, 8.0));
    let fast = waves(&open(1.5, 8.0));
    assert!(
        slow.temporal_frequency > 0.0,
        "weaker WieLeft: head to tail"
    );
    assert!(fast.temporal_frequency > mid.temporal_frequency);
    assert!(mid.temporal_frequency > slow.temporal_frequency);
    let mirrored = waves(&open(8.0, 3.0));
    assert!(
        mirrored.temporal_frequency < 0.0,
        "weaker WieRight: tail to head"
    );
    assert!((mirrored.temporal_frequency + mid.temporal_frequency).abs() < 1e-3);
    assert!(fast.wave_speed > mid.wave_speed && mid.wave_speed > slow.wave_speed);
}

#[test]
fn sum_of_weights_raises_spatial_frequency() {
    // Guards Fig. 38 D/E and 39: larger sum, more waves per body length.
    let small = waves(&open(4.0, 6.0)); // sum 10, difference 2
    let large = waves(&open(6.0, 8.0)); // sum 14, difference 2
    assert!(
        large.spatial_frequency > small.spatial_frequency + 0.2,
        "{small:?} {large:?}"
    );
    let s5 = waves(&open(5.0, 5.0));
    let s8 = waves(&open(8.0, 8.0));
    assert!(
        s8.spatial_frequency > s5.spatial_frequency + 0.5,
        "{s5:?} {s8:?}"
    );
}

#[test]
fn closed_loop_lowers_activation_in_the_tube_with_little_speed_loss() {
    // Guards Fig. 41, 42: in the narrowing tube only the closed loop lowers its mean
    // activation, and it loses no speed relative to the open loop.
    let opts = KinematicsOptions::default();
    let kin = |p: ControllerParams| {
        let p = ControllerParams {
            tube: TubeSchedule::fig41(),
            ..p
        };
        body_kinematics(&quiet(&p, 1800), &opts).expect("kin")
    };
    let open_k = kin(ControllerParams::open_loop());
    let closed_k = kin(ControllerParams::closed_loop());
    // Rows from start_row 49: 300..550 is t = 350..600 (before the tube), 1100..1700 is
    // t = 1150..1750 (whole body constrained).
    let (pre, post) = ((300, 550), (1100, 1700));
    let act = |k: &BodyKinematics, w: (usize, usize)| k.mean_activation_pct(w.0, w.1);
    let speed = |k: &BodyKinematics, w: (usize, usize)| k.mean_speed(w.0, w.1);
    assert!(
        (act(&open_k, post) / act(&open_k, pre) - 1.0).abs() < 0.02,
        "open loop unchanged"
    );
    assert!(
        act(&closed_k, post) < 0.9 * act(&closed_k, pre),
        "closed loop drops"
    );
    assert!(act(&closed_k, post) < act(&open_k, post));
    assert!(
        speed(&open_k, post) < speed(&open_k, pre),
        "speed drops in the tube"
    );
    assert!(speed(&closed_k, post) < speed(&closed_k, pre));
    assert!(
        speed(&closed_k, post) > 0.95 * speed(&open_k, post),
        "no speed loss vs open loop"
    );
    assert!(closed_k.activation_pct_smoothed.len() == closed_k.steps);
}

#[test]
fn fig40_blends_network_and_sensing() {
    // Guards Fig. 40: sensing alone sustains no wave, even after a network start; the
    // decrement weakens the tail, sensing restores it.
    let tail_sd = |p: Fig40Profile| {
        let r = quiet(&p.params(), 1800);
        let mut total = 0.0;
        for e in 25..60 {
            let col: Vec<f64> = (300..1800)
                .map(|s| r.get(StateArray::ELong, s, e))
                .collect();
            let m = col.iter().sum::<f64>() / col.len() as f64;
            total += (col.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / col.len() as f64).sqrt();
        }
        total / 35.0
    };
    let network = tail_sd(Fig40Profile::PureNetwork);
    let dec = tail_sd(Fig40Profile::DecrementedNetwork);
    let closed = tail_sd(Fig40Profile::DecrementedNetworkWithSensing);
    assert!(tail_sd(Fig40Profile::PureSensory) < 1e-3);
    assert!(tail_sd(Fig40Profile::SensoryAfterNetworkStart) < 1e-3);
    assert!(
        dec < 0.9 * network,
        "decrement weakens the tail: {dec} vs {network}"
    );
    assert!(
        closed > dec * 1.1,
        "sensing carries the wave: {closed} vs {dec}"
    );
}

#[test]
fn sweep_maps_direction_over_the_grid() {
    // Guards the Fig. 39 sweep: cells match single runs, sign follows WieRight - WieLeft.
    let opts = SweepOptions {
        steps: 900,
        ..SweepOptions::default()
    };
    let s = sweep(
        &ControllerParams::open_loop(),
        &[2.0, 8.0],
        &[2.0, 8.0],
        &opts,
    )
    .expect("sweep");
    let f = |i, j| s.temporal_frequency[s.index(i, j)];
    assert!(f(0, 1) > 0.0 && f(1, 0) < 0.0);
    assert_eq!(f(1, 1), 0.0);
    let single = wave_measures(&quiet(&open(2.0, 8.0), 900), &opts.waves).expect("m");
    assert_eq!(single.temporal_frequency, f(0, 1));
    assert_eq!(single.spatial_frequency, s.spatial_frequency[s.index(0, 1)]);
    assert_eq!(linspace(1.0, 2.0, 3), vec![1.0, 1.5, 2.0]);
}
