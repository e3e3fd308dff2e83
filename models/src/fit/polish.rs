//! The Gauss-Newton polish of the Nelder-Mead optimum on every sample.

use super::engine::{Engine, Nonlinear, Subset};
use super::normal::{Normal, Unknown, normal_equations};
use super::options::FitOptions;
use crate::analytic::WaveParams;

/// Gauss-Newton polish on every sample of the nonlinear unknowns found by Nelder-Mead on
/// the decimated copy (the linear ones are re-solved exactly after each step). A step is
/// taken only if it lowers the residual sum of squares; at most `max_steps` steps.
/// Returns the polished parameters and, when the last normal equations were formed at
/// them, those equations (for the standard errors).
pub(super) fn polish(
    engine: &Engine<'_>,
    params: WaveParams,
    rss: f64,
    options: &FitOptions,
    max_steps: usize,
) -> (WaveParams, Option<Normal>) {
    let nl_of = |p: &WaveParams| Nonlinear {
        cam_phase_rad: p.cam_phase_rad,
        cam_frequency_hz: p.cam_frequency_hz,
        eps_floor: p.eps_floor,
    };
    let mut best_rss = rss;
    let mut current = params;
    let mut last_normal = None;
    for _ in 0..max_steps {
        let normal = normal_equations(engine, &current, options);
        let Some(step) = normal
            .jtj
            .clone()
            .lu()
            .solve(&nalgebra::DVector::from_vec(normal.jtr.clone()))
        else {
            break;
        };
        // The Gauss-Newton model predicts the drop in RSS as J^T r . step; once that is
        // negligible the optimum is reached and no trial solve is needed.
        let predicted: f64 = normal.jtr.iter().zip(step.iter()).map(|(g, d)| g * d).sum();
        if !(predicted > 1e-9 * best_rss) {
            last_normal = Some(normal);
            break;
        }
        let mut improved = false;
        let mut scale = 1.0;
        for _ in 0..3 {
            let mut trial = current;
            for (u, d) in normal.unknowns.iter().zip(step.iter()) {
                match u {
                    Unknown::Floor => {
                        trial.eps_floor = trial.eps_floor.map(|f| engine.clamp_floor(f + scale * d))
                    }
                    Unknown::Phase => trial.cam_phase_rad += scale * d,
                    Unknown::Frequency => {
                        let f0 = engine.problem.cam_frequency_hz;
                        let w = options.frequency_window;
                        trial.cam_frequency_hz = (trial.cam_frequency_hz + scale * d)
                            .clamp(f0 * (1.0 - w), f0 * (1.0 + w));
                    }
                    Unknown::QStrain | Unknown::QSlip => {}
                }
            }
            if let Some(lin) = engine.solve(&nl_of(&trial), Subset::All)
                && lin.rss < best_rss
            {
                let gain = (best_rss - lin.rss) / best_rss.max(f64::MIN_POSITIVE);
                best_rss = lin.rss;
                trial.q_strain = lin.q_strain;
                trial.q_slip = lin.q_slip;
                current = trial;
                improved = gain > 1e-7;
                break;
            }
            scale *= 0.5;
        }
        if !improved {
            break;
        }
    }
    (current, last_normal)
}
