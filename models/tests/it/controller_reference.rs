//! Guards step-for-step agreement of the optimised engine (FFT convolutions, SIMD kernels,
//! frequency-domain sums) with a plain transcription of the appendix: every one of the
//! eight state arrays, at every one of 1800 steps, for both presets, noise off and on.
//!
//! The reference below is written from the printed MATLAB (with the repairs), one
//! `conv(.., 'same')` per term, libm `exp`, no reassociation; it shares only the tested
//! building blocks (kernels, profiles, the `LengthSolver2` table) with the engine.

use peristalsis_models::controller::kernels::{
    boundary_lr, conv_same, decrement, long_flat_offset_hat, mech_boundary,
};
use peristalsis_models::controller::lookup::KinLookup;
use peristalsis_models::controller::noise::{NOISE_ROWS, noise_sequence};
use peristalsis_models::controller::*;

/// Appendix `Sigmoid`, with libm's `exp`.
fn sigmoid_ref(x: f64) -> f64 {
    (1.0 / (1.0 + (-(x * 7.0 - 3.0)).exp()) - 1.0 / (1.0 + 3f64.exp())) * 1.05
}

fn add(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x + y).collect()
}

/// The appendix loop for the presets' options (constant `WieLeft`/`WieRight`, the
/// `Decrement` blend, `SoilModel = 1` everywhere, soft ends, clipping). Returns the eight
/// arrays in [`StateArray::ALL`] order, `steps x n` row-major.
fn reference_run(p: &ControllerParams, steps: usize, noise: Option<&[f64]>) -> [Vec<f64>; 8] {
    assert!(matches!(p.blend, BlendProfile::Decrement));
    assert!(matches!(p.wie_schedule, WieSchedule::Constant));
    assert!(matches!(p.tube, TubeSchedule::Everywhere));
    let n = p.worm_length;
    let r = p.excitatory_radius;
    let ehat = long_flat_offset_hat(p.espread, r, 0.0);
    let ehat_large = long_flat_offset_hat(p.espread_large, r, 0.0);
    let ihat_left = long_flat_offset_hat(p.ispread, r, p.offset_left);
    let ihat_right = long_flat_offset_hat(p.ispread, r, p.offset_right);
    let ihat_center = long_flat_offset_hat(p.ispread, r, p.offset_center);
    let dec = decrement(n, p.dec_start, p.dec_center, p.dec_min, p.dec_max);
    let blr = boundary_lr(n, p.lr_spread);
    let mech = mech_boundary(n, p.circumcision);
    let table = KinLookup::new(p.kin_res, p.spring_constant, p.rest_length).expect("table");
    let res = p.kin_res as f64;

    let mut e_long = vec![p.init_e; n];
    let mut e_hoop = vec![p.init_e; n];
    let mut i_right = vec![p.init_i; n];
    let mut i_left = vec![p.init_i; n];
    let mut ih_right = vec![p.init_i; n];
    let mut ih_left = vec![p.init_i; n];
    let mut lml = vec![p.init_lml; n];
    let mut hml = vec![p.init_hml; n];
    let mut out: [Vec<f64>; 8] = std::array::from_fn(|_| Vec::with_capacity(steps * n));
    let (wl, wr) = (p.wie_left, p.wie_right);

    for s in 0..steps {
        let lml_n: Vec<f64> = lml.iter().map(|v| v - p.lml_offset).collect();
        let lml_neg: Vec<f64> = lml_n.iter().map(|v| v.min(0.0)).collect();
        let lml_pos: Vec<f64> = lml_n.iter().map(|v| v.max(0.0)).collect();
        let c_el = conv_same(&e_long, &ehat);
        let c_eh = conv_same(&e_hoop, &ehat);
        let ih_avg: Vec<f64> = add(&ih_right, &ih_left).iter().map(|v| v / 2.0).collect();
        let i_avg: Vec<f64> = add(&i_right, &i_left).iter().map(|v| v / 2.0).collect();
        let cross_el = conv_same(&ih_avg, &ehat_large);
        let cross_eh = conv_same(&i_avg, &ehat_large);
        let left_el = conv_same(&i_left, &ihat_left);
        let right_el = conv_same(&i_right, &ihat_right);
        let left_eh = conv_same(&ih_left, &ihat_left);
        let right_eh = conv_same(&ih_right, &ihat_right);
        let center_ir = conv_same(&i_right, &ihat_center);
        let center_il = conv_same(&i_left, &ihat_center);
        let center_ihr = conv_same(&ih_right, &ihat_center);
        let center_ihl = conv_same(&ih_left, &ihat_center);
        let c_lml = conv_same(&lml_n, &ehat);
        let c_neg = conv_same(&lml_neg, &ehat);
        let c_pos = conv_same(&lml_pos, &ehat);

        let mut d: [Vec<f64>; 6] = std::array::from_fn(|_| vec![0.0; n]);
        for i in 0..n {
            let g = dec[i];
            let ss = p.sense_strength * (1.0 - g);
            let tt = p.ti * p.tau;
            d[0][i] = (-e_long[i]
                + sigmoid_ref(
                    p.alpha
                        * (p.cpg_strength
                            * (p.wee_long * g * c_el[i]
                                - p.wie_cross * cross_el[i]
                                - wl * left_el[i]
                                - wr * right_el[i])
                            + ss * (-p.we_lml * c_lml[i].min(0.0))),
                ))
                / tt;
            d[1][i] = (-i_right[i]
                + sigmoid_ref(
                    p.alpha
                        * (p.cpg_strength * (p.wei * g * c_el[i] - p.wii * center_ir[i])
                            + ss * (-wl * c_neg[i])),
                ))
                / tt;
            d[2][i] = (-i_left[i]
                + sigmoid_ref(
                    p.alpha
                        * (p.cpg_strength * (p.wei * g * c_el[i] - p.wii * center_il[i])
                            + ss * (-wr * c_neg[i])),
                ))
                / tt;
            d[3][i] = (-e_hoop[i]
                + sigmoid_ref(
                    p.alpha
                        * (p.cpg_strength
                            * (p.wee_hoop * g * c_eh[i]
                                - p.wie_cross * cross_eh[i]
                                - wl * left_eh[i]
                                - wr * right_eh[i])
                            + ss * (p.we_lml * c_lml[i].max(0.0))),
                ))
                / p.te;
            d[4][i] = (-ih_right[i]
                + sigmoid_ref(
                    p.alpha
                        * (p.cpg_strength * (p.wei * g * c_eh[i] - p.wii * center_ihr[i])
                            + ss * (wl * c_pos[i])),
                ))
                / tt;
            d[5][i] = (-ih_left[i]
                + sigmoid_ref(
                    p.alpha
                        * (p.cpg_strength * (p.wei * g * c_eh[i] - p.wii * center_ihl[i])
                            + ss * (wr * c_pos[i])),
                ))
                / tt;
        }
        for i in 0..n {
            e_long[i] *= blr[i];
            e_hoop[i] *= blr[i];
            hml[i] *= blr[i];
            lml[i] *= blr[i];
        }
        // NoiseVector(:, k), k = 1..6: ELong, IRight, ILeft, EHoop, IHoopRight, IHoopLeft.
        let z = |k: usize, i: usize| match noise {
            Some(z) => z[s * NOISE_ROWS * n + k * n + i],
            None => 0.0,
        };
        let sdt = p.dt.sqrt();
        let states = [
            &mut e_long,
            &mut i_right,
            &mut i_left,
            &mut e_hoop,
            &mut ih_right,
            &mut ih_left,
        ];
        let derivs = [&d[0], &d[1], &d[2], &d[3], &d[4], &d[5]];
        for (k, (x, dx)) in states.into_iter().zip(derivs).enumerate() {
            let amp = if k == 0 || k == 3 { p.ne } else { p.ni };
            for i in 0..n {
                x[i] += dx[i] * p.dt;
                if noise.is_some() {
                    x[i] += sdt * z(k, i) * amp;
                }
                x[i] = x[i].max(p.min_output).min(p.max_output);
            }
        }
        for v in hml.iter_mut().chain(lml.iter_mut()) {
            *v = v.max(0.0).min(p.max_output);
        }
        for i in 1..n - 1 {
            let kk = (e_hoop[i] * res).max(1.0).round() as usize;
            let jj = (e_long[i] * res).max(1.0).round() as usize;
            lml[i] = table.get(jj, kk).max(p.min_length);
        }
        lml = conv_same(&lml, &ehat);
        for i in 0..n {
            hml[i] = 2.0 * (0.5f64.powi(2) - (lml[i] / 2.0).powi(2)).sqrt() * mech[i];
        }
        for (o, v) in out.iter_mut().zip([
            &e_long, &e_hoop, &i_right, &i_left, &ih_right, &ih_left, &lml, &hml,
        ]) {
            o.extend_from_slice(v);
        }
    }
    out
}

/// Largest absolute difference per array between the engine and the reference, with the
/// step where it occurs.
fn compare(p: &ControllerParams, noise: Option<&[f64]>) {
    let steps = 1800;
    let want = reference_run(p, steps, noise);
    let got = run(
        p,
        &RunOptions {
            steps,
            noise: noise.map_or(Noise::Off, Noise::External),
        },
    )
    .expect("run");
    let n = p.worm_length;
    for (a, w) in StateArray::ALL.iter().zip(&want) {
        let g = got.array(*a);
        assert_eq!(g.len(), w.len(), "{}", a.name());
        let (worst, at) = g
            .iter()
            .zip(w)
            .map(|(x, y)| (x - y).abs())
            .enumerate()
            .fold(
                (0.0f64, 0),
                |(m, k), (j, d)| if d > m { (d, j) } else { (m, k) },
            );
        eprintln!("{}: max |engine - reference| {worst:.2e}", a.name());
        assert!(
            worst < 1e-10,
            "{}: |engine - reference| = {worst:e} at step {} element {}",
            a.name(),
            at / n + 1,
            at % n + 1
        );
    }
}

#[test]
fn closed_loop_noise_free_matches_reference_every_step() {
    // Guards the engine's optimisations against the printed algorithm (closed loop: sensing
    // and the Decrement profile on).
    compare(&ControllerParams::closed_loop(), None);
}

#[test]
fn open_loop_noise_free_matches_reference_every_step() {
    // Guards the open-loop path, where the engine skips the (zero) sensory convolutions.
    compare(&ControllerParams::open_loop(), None);
}

#[test]
fn closed_loop_external_noise_matches_reference_every_step() {
    // Guards the noise slots and amplitudes (NoiseVector(:, k) order) on a noisy run.
    let p = ControllerParams::closed_loop();
    let z = noise_sequence(11, 1800, p.worm_length);
    compare(&p, Some(&z));
}

#[test]
fn open_loop_external_noise_matches_reference_every_step() {
    // Guards the open loop with noise (the sweep's and the Fig. 38 runs' configuration).
    let p = ControllerParams::open_loop();
    let z = noise_sequence(5, 1800, p.worm_length);
    compare(&p, Some(&z));
}
