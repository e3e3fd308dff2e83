//! The Nelder-Mead multi-start: short explorations from every start, then the best one
//! run to convergence with restarts.

use std::f64::consts::TAU;

use argmin::core::{CostFunction, Executor, State, TerminationReason};
use argmin::solver::neldermead::NelderMead;

use super::cost::ProfiledCost;
use super::engine::Nonlinear;
use super::options::FitOptions;

/// Nelder-Mead stops when the standard deviation of the simplex's costs (scaled so the best
/// grid point costs 1) falls below this. Rounding in the profiled sums reaches 1e-10 of the
/// cost, so a tighter value would never be met; the Gauss-Newton polish refines further.
const SD_TOLERANCE: f64 = 1e-7;

/// The first simplex of one start, in the layout of [`ProfiledCost::decode`].
struct StartSimplex {
    /// The start point.
    x0: Vec<f64>,
    /// The step of each coordinate; 0 for the placeholder of a frequency held fixed.
    steps: Vec<f64>,
    /// The start point and one vertex per moved coordinate.
    simplex: Vec<Vec<f64>>,
    /// The coordinates the simplex moves.
    active: Vec<usize>,
}

/// The simplex around `start`: half a phase grid step in phase, 0.1 rad of drift when the
/// frequency is refined, 5 % of the strain range in the floor.
fn start_simplex(
    cost: &ProfiledCost<'_, '_>,
    start: &Nonlinear,
    options: &FitOptions,
) -> StartSimplex {
    let problem = cost.engine.problem;
    let eps_range = cost.engine.eps_range;
    let phase_step = TAU / options.phase_grid as f64;
    let t_ref_s = cost.t_ref_s;
    let mut x0 = vec![start.cam_phase_rad + TAU * problem.cam_frequency_hz * t_ref_s];
    let mut steps = vec![phase_step * 0.5];
    if options.refine_frequency {
        x0.push(0.0);
        steps.push(0.1);
    }
    if let Some(floor) = start.eps_floor {
        while x0.len() < 2 {
            x0.push(0.0);
            steps.push(0.0);
        }
        x0.push(floor);
        steps.push(0.05 * (eps_range.1 - eps_range.0));
    }
    let mut simplex = vec![x0.clone()];
    for (d, &step) in steps.iter().enumerate() {
        if step == 0.0 {
            continue;
        }
        let mut v = x0.clone();
        v[d] += step;
        simplex.push(v);
    }
    // A zero-step placeholder dimension (frequency held fixed) must not enter the simplex.
    let active: Vec<usize> = steps
        .iter()
        .enumerate()
        .filter(|(_, s)| **s != 0.0)
        .map(|(d, _)| d)
        .collect();
    StartSimplex {
        x0,
        steps,
        simplex,
        active,
    }
}

/// Nelder-Mead from every start: each explores briefly (all of `max_iters` when there is
/// one start), so a start stuck on a plateau cannot eat the iteration budget. Returns the
/// best outcome with the simplex steps and active coordinates of the search.
pub(super) fn explore_starts(
    cost: &ProfiledCost<'_, '_>,
    starts: &[Nonlinear],
    options: &FitOptions,
) -> (Option<NelderMeadOutcome>, Vec<f64>, Vec<usize>) {
    let mut best: Option<NelderMeadOutcome> = None;
    let mut final_steps: Vec<f64> = Vec::new();
    let mut final_active: Vec<usize> = Vec::new();
    for start in starts {
        let StartSimplex {
            x0,
            steps,
            simplex,
            active,
        } = start_simplex(cost, start, options);
        let explore_iters = if starts.len() > 1 {
            (options.max_iters / 16).max(10)
        } else {
            options.max_iters
        };
        let outcome = run_nelder_mead(cost, &simplex, &active, &x0, explore_iters);
        match outcome {
            Ok((value, param, iters, reason)) => {
                if best.as_ref().is_none_or(|b| value < b.0) {
                    best = Some((value, param, iters, reason));
                }
            }
            Err(message) => {
                if best.is_none() {
                    best = Some((
                        f64::INFINITY,
                        x0.clone(),
                        0,
                        Some(TerminationReason::SolverExit(message)),
                    ));
                }
            }
        }
        final_steps = steps;
        final_active = active;
    }
    (best, final_steps, final_active)
}

/// Converges from the best start. Nelder-Mead can stall on a collapsed simplex, so it is
/// restarted with a fresh simplex around its best point; the fit has converged when a run
/// meets the tolerance, or when a fresh simplex no longer lowers the cost (relative gain
/// below 1e-10: a stationary point). The restarts share what the exploration left of
/// `max_iters`.
pub(super) fn converge_best(
    cost: &ProfiledCost<'_, '_>,
    best: &mut Option<NelderMeadOutcome>,
    steps: &[f64],
    active: &[usize],
    options: &FitOptions,
) {
    let restarts = 4u64;
    let mut spent = best.as_ref().map_or(0, |b| b.2);
    let budget = options.max_iters.saturating_sub(spent) / restarts;
    for round in 0..if budget >= 5 { restarts } else { 0 } {
        let Some((value, param, _, _)) = best.clone() else {
            break;
        };
        if !value.is_finite() {
            break;
        }
        let shrink = 0.25f64.powi(round as i32 + 1);
        let mut simplex = vec![param.clone()];
        for &d in active {
            let mut v = param.clone();
            v[d] += shrink.max(1e-3) * steps[d];
            simplex.push(v);
        }
        let Ok((v2, p2, it2, r2)) = run_nelder_mead(cost, &simplex, active, &param, budget) else {
            break;
        };
        spent += it2;
        let gain = (value - v2) / value.abs().max(f64::MIN_POSITIVE);
        let converged =
            r2 == Some(TerminationReason::SolverConverged) || (round > 0 && gain.abs() < 1e-10);
        let reason = if converged {
            Some(TerminationReason::SolverConverged)
        } else {
            r2
        };
        *best = if v2 <= value {
            Some((v2, p2, spent, reason))
        } else {
            Some((value, param, spent, reason))
        };
        if converged {
            break;
        }
    }
}

/// The best cost, its unknowns, the iterations spent and why the solver stopped.
pub(super) type NelderMeadOutcome = (f64, Vec<f64>, u64, Option<TerminationReason>);

/// Runs Nelder-Mead over the `active` coordinates of `x0`.
fn run_nelder_mead(
    cost: &ProfiledCost<'_, '_>,
    simplex: &[Vec<f64>],
    active: &[usize],
    x0: &[f64],
    max_iters: u64,
) -> Result<NelderMeadOutcome, String> {
    struct Projected<'c, 'e, 'a> {
        inner: &'c ProfiledCost<'e, 'a>,
        active: &'c [usize],
        x0: &'c [f64],
    }
    impl Projected<'_, '_, '_> {
        fn expand(&self, p: &[f64]) -> Vec<f64> {
            let mut full = self.x0.to_vec();
            for (&d, &v) in self.active.iter().zip(p) {
                full[d] = v;
            }
            full
        }
    }
    impl CostFunction for Projected<'_, '_, '_> {
        type Param = Vec<f64>;
        type Output = f64;
        fn cost(&self, p: &Self::Param) -> Result<f64, argmin::core::Error> {
            self.inner.cost(&self.expand(p))
        }
    }
    let reduced: Vec<Vec<f64>> = simplex
        .iter()
        .map(|v| active.iter().map(|&d| v[d]).collect())
        .collect();
    let projected = Projected {
        inner: cost,
        active,
        x0,
    };
    let solver = NelderMead::new(reduced)
        .with_sd_tolerance(SD_TOLERANCE)
        .map_err(|e| e.to_string())?;
    let result = Executor::new(projected, solver)
        .configure(|state| state.max_iters(max_iters))
        .run()
        .map_err(|e| e.to_string())?;
    let state = result.state();
    let best = state.get_best_param().cloned().ok_or("no best parameter")?;
    let mut full = x0.to_vec();
    for (&d, &v) in active.iter().zip(&best) {
        full[d] = v;
    }
    Ok((
        state.get_best_cost(),
        full,
        state.get_iter(),
        state.get_termination_reason().cloned(),
    ))
}
