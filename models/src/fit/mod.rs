//! Least-squares fit of the analytical model (eq. 3-10) to marker positions.
//!
//! Unknowns: `Q_strain`, `Q_slip`, the clipping plane `eps_floor`, the cam phase at t = 0,
//! the cam frequency (refined within a narrow window around the estimate from the data) and
//! one position offset per marker. The model is linear in the offsets, in `Q_strain` and in
//! `Q_strain * Q_slip`, so these are solved in closed form for every trial of the nonlinear
//! unknowns (variable projection), with `Q_strain >= 0`. The remaining cost in (cam phase, frequency, floor) is
//! non-smooth because of the clipping plane, so it is minimised derivative-free: a grid scan
//! of the cam phase (and floor) on a decimated copy of the data, then Nelder-Mead (argmin)
//! from the best few grid points on a larger decimated copy (a robust multi-start: short
//! explorations, then the best run to convergence with restarts), and a Gauss-Newton polish;
//! the polish, the linear parameters, residuals and standard errors use every sample.
//!
//! Files: `problem` (variants, markers, the problem), `options` (solver settings),
//! `engine` (usable samples, the decimated copies, the model basis), `linear` (the
//! closed-form linear parameters), `scan` (the grid where the search starts), `cost`
//! (the profiled cost), `search` (the Nelder-Mead multi-start), `status` (convergence
//! and plausibility), `polish` and `normal` (the Gauss-Newton polish and its normal
//! equations), `finish` (offsets and residual statistics), `uncertainty` (standard
//! errors and the cam-cycle block intervals), `result` (what a fit returns) and
//! `measured` (the measured-strain fit of Fig. 34).

mod cost;
mod engine;
mod finish;
mod linear;
mod measured;
mod normal;
mod options;
mod polish;
mod problem;
mod result;
mod scan;
mod search;
mod status;
mod uncertainty;

use std::f64::consts::TAU;

use argmin::core::TerminationReason;

use crate::analytic::WaveParams;
use crate::error::ModelError;
pub use crate::robust::Interval95;

use cost::ProfiledCost;
use engine::{Engine, Subset, usable_samples};
use finish::finish;
pub use measured::{MeasuredStrainFit, fit_measured_strain};
pub use options::FitOptions;
use polish::polish;
pub use problem::{FitProblem, MarkerSeries, Variant};
use result::not_converged;
pub use result::{FitResult, Intervals, PerParameter, StdErrors};
use scan::scan_starts;
use search::{converge_best, explore_starts};
pub use status::{FitStatus, Q_SLIP_RANGE, Q_STRAIN_RANGE, implausibility};
use status::{judge, optimum_status};

/// Fits one variant. Errors only for invalid input; a failed search is a result with
/// [`FitStatus::NotConverged`].
pub fn fit(
    problem: &FitProblem<'_>,
    variant: Variant,
    options: &FitOptions,
) -> Result<FitResult, ModelError> {
    let (full, total) = usable_samples(problem, options)?;
    let engine = Engine::new(problem, variant, options, full, total);
    // 1. Scan cam phase (and, for `both_clip`, the floor) on the decimated data.
    let (starts, mut evaluations) = scan_starts(&engine, options)?;
    // 2. Nelder-Mead from each start on all samples, then converge the best one.
    let cost = ProfiledCost::new(&engine, &starts[0], options);
    let (mut best, steps, active) = explore_starts(&cost, &starts, options);
    if starts.len() > 1
        || best
            .as_ref()
            .is_some_and(|b| b.3 != Some(TerminationReason::SolverConverged))
    {
        converge_best(&cost, &mut best, &steps, &active, options);
    }
    evaluations += cost.evaluations.get();
    let Some((_, param, iterations, reason)) = best else {
        return Err(ModelError::InsufficientData(
            "no start could be evaluated".into(),
        ));
    };
    // 3. The linear parameters at the optimum, the status, the polish and the intervals.
    let (nl, _) = cost.decode(&param);
    let status = match reason {
        Some(TerminationReason::SolverConverged) => FitStatus::Converged,
        Some(other) => FitStatus::NotConverged(other.text().to_string()),
        None => FitStatus::NotConverged("solver stopped without a reason".into()),
    };
    let Some(lin) = engine.solve(&nl, Subset::All) else {
        return Ok(not_converged(
            variant,
            "singular normal equations at the optimum",
            problem,
            total,
            iterations,
            evaluations,
        ));
    };
    let status = optimum_status(variant, status, &lin);
    let params = WaveParams {
        q_strain: lin.q_strain,
        q_slip: lin.q_slip,
        eps_floor: nl.eps_floor,
        cam_phase_rad: nl.cam_phase_rad.rem_euclid(TAU),
        cam_frequency_hz: nl.cam_frequency_hz,
    };
    let (params, normal) = if status == FitStatus::Converged {
        polish(&engine, params, lin.rss, options, 4)
    } else {
        (params, None)
    };
    Ok(judge(finish(
        &engine,
        params,
        normal,
        status,
        iterations,
        evaluations,
        total,
        options,
    )))
}
