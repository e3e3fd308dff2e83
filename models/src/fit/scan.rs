//! Where the search starts: a grid scan of the cam phase (and, for the clipped fit, the
//! clipping plane) on the scan samples.

use std::f64::consts::TAU;

use super::engine::{Engine, Nonlinear, Subset};
use super::options::FitOptions;
use super::problem::Variant;
use crate::error::ModelError;

/// The clipping planes the scan tries: `floor_grid` values over the lower 80 % of the
/// wave's strain range for a clipped fit (`both_clip`), no plane otherwise.
fn floor_grid(variant: Variant, eps_range: (f64, f64), options: &FitOptions) -> Vec<Option<f64>> {
    if variant.fits_floor() {
        let (lo, hi) = eps_range;
        (0..options.floor_grid)
            .map(|j| Some(lo + 0.8 * (hi - lo) * j as f64 / (options.floor_grid - 1) as f64))
            .collect()
    } else {
        vec![None]
    }
}

/// The starts of the search: the grid of cam phases (times the clipping planes of
/// [`floor_grid`]) solved on the scan samples, best first, at most `options.starts` that
/// differ by more than 1.5 grid steps in phase or in their plane. Returns them with the
/// evaluations spent.
pub(super) fn scan_starts(
    engine: &Engine<'_>,
    options: &FitOptions,
) -> Result<(Vec<Nonlinear>, u64), ModelError> {
    let floors = floor_grid(engine.variant, engine.eps_range, options);
    let mut evaluations = 0u64;
    let mut grid = Vec::new();
    for j in 0..options.phase_grid {
        let phase = TAU * j as f64 / options.phase_grid as f64;
        for &eps_floor in &floors {
            let nl = Nonlinear {
                cam_phase_rad: phase,
                cam_frequency_hz: engine.problem.cam_frequency_hz,
                eps_floor,
            };
            evaluations += 1;
            if let Some(lin) = engine.solve(&nl, Subset::Scan) {
                grid.push((lin.rss, nl));
            }
        }
    }
    grid.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut starts: Vec<Nonlinear> = Vec::new();
    let phase_step = TAU / options.phase_grid as f64;
    for (_, nl) in &grid {
        let distinct = starts.iter().all(|s| {
            let dphase = crate::signal::wrap_angle(s.cam_phase_rad - nl.cam_phase_rad).abs();
            dphase > 1.5 * phase_step || s.eps_floor != nl.eps_floor
        });
        if distinct {
            starts.push(*nl);
        }
        if starts.len() >= options.starts {
            break;
        }
    }
    if starts.is_empty() {
        return Err(ModelError::InsufficientData(
            "the model basis is degenerate for every cam phase".into(),
        ));
    }
    Ok((starts, evaluations))
}
