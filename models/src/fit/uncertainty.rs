//! Standard errors (independent residuals) and the autocorrelation-robust 95 % intervals
//! (cam-cycle block sandwich) at the optimum.

use nalgebra::DMatrix;

use super::engine::Engine;
use super::normal::{Normal, Unknown};
use super::result::{Intervals, StdErrors};
use crate::analytic::WaveParams;
use crate::robust::{Interval95, block_sandwich};

/// Standard errors from the Jacobian of the residuals, offsets profiled out:
/// `cov = s^2 (J_c^T J_c)^-1` with per-marker centred columns and
/// `s^2 = RSS / (N - p - n_markers)`; and the robust 95 % intervals from the cam-cycle block
/// sandwich `(J_c^T J_c)^-1 S (J_c^T J_c)^-1` with `t_{B-1}` (see [`crate::robust`]).
pub(super) fn uncertainty(
    engine: &Engine<'_>,
    params: &WaveParams,
    normal: &Normal,
    rss: f64,
    n_samples: usize,
) -> (StdErrors, Intervals, usize) {
    let Normal {
        unknowns,
        jtj,
        block_scores,
        ..
    } = normal;
    let p = unknowns.len();
    let dof = n_samples as f64 - p as f64 - engine.problem.markers.len() as f64;
    if dof <= 0.0 {
        return Default::default();
    }
    let Some(cov) = jtj.clone().try_inverse() else {
        return Default::default();
    };
    // The variance of unknown `u` in a covariance matrix, when it was fitted and is valid.
    let variance = |matrix: &DMatrix<f64>, u: Unknown| {
        let k = unknowns.iter().position(|&x| x == u)?;
        let v = matrix[(k, k)];
        (v.is_finite() && v >= 0.0).then_some(v)
    };
    let s2 = rss / dof;
    let std_errors = StdErrors::from_fn(|u| variance(&cov, u).map(|v| (v * s2).sqrt()));
    let value = |u: Unknown| match u {
        Unknown::QStrain => Some(params.q_strain),
        Unknown::QSlip => Some(params.q_slip),
        Unknown::Floor => params.eps_floor,
        Unknown::Phase => Some(params.cam_phase_rad),
        Unknown::Frequency => Some(params.cam_frequency_hz),
    };
    let Some((blocks, robust)) = engine.blocks.zip(block_sandwich(&cov, block_scores)) else {
        return (std_errors, Intervals::default(), 0);
    };
    let t = blocks.critical_value();
    let intervals =
        Intervals::from_fn(|u| Interval95::around(value(u)?, t * variance(&robust, u)?.sqrt()));
    (std_errors, intervals, blocks.count())
}
