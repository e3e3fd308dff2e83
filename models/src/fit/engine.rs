//! The evaluation engine: the usable samples, their decimated copies, the undeformed
//! strain wave and the model basis every stage evaluates.

use std::f64::consts::TAU;

use super::options::FitOptions;
use super::problem::{FitProblem, Variant};
use crate::analytic::StrainWave;
use crate::error::{ModelError, check};
use crate::robust::CycleBlocks;

/// Nonlinear unknowns of one evaluation.
#[derive(Debug, Clone, Copy)]
pub(super) struct Nonlinear {
    pub(super) cam_phase_rad: f64,
    pub(super) cam_frequency_hz: f64,
    pub(super) eps_floor: Option<f64>,
}

/// Which samples an evaluation uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Subset {
    Scan,
    Search,
    All,
}

/// The evaluation engine shared by scan, search and error analysis.
#[derive(Debug)]
pub(super) struct Engine<'a> {
    pub(super) problem: &'a FitProblem<'a>,
    pub(super) variant: Variant,
    pub(super) lambda_per_rad: f64,
    pub(super) wavelength_m: f64,
    /// Sample indices per marker (finite x only): all, and the decimated copies of the
    /// scan and the search.
    pub(super) full: Vec<Vec<usize>>,
    pub(super) scan: Vec<Vec<usize>>,
    pub(super) search: Vec<Vec<usize>>,
    pub(super) base_wave: StrainWave,
    pub(super) eps_range: (f64, f64),
    /// Time blocks of the robust intervals (cam cycles at the starting frequency).
    pub(super) blocks: Option<CycleBlocks>,
}

impl<'a> Engine<'a> {
    /// The undeformed strain wave, clipped at `floor` when there is one.
    pub(super) fn wave_for(&self, floor: Option<f64>) -> StrainWave {
        let mut wave = self.base_wave.clone();
        if floor.is_some() {
            wave.set_floor(floor);
        }
        wave
    }

    /// Model basis of marker `k` at sample `i`: `A = lambda/2pi E(psi)`, `B = V t`.
    #[inline(always)]
    pub(super) fn basis(
        &self,
        wave: &StrainWave,
        nl: &Nonlinear,
        phase_rad: f64,
        t: f64,
    ) -> (f64, f64) {
        let psi = nl.cam_phase_rad + TAU * nl.cam_frequency_hz * t - phase_rad;
        (
            self.lambda_per_rad * wave.integral(psi),
            self.wavelength_m * nl.cam_frequency_hz * t,
        )
    }

    /// `floor` clamped to the lower 90 % of the wave's strain range.
    pub(super) fn clamp_floor(&self, floor: f64) -> f64 {
        let (lo, hi) = self.eps_range;
        floor.clamp(lo, lo + 0.9 * (hi - lo))
    }
}

/// Checks the problem and the options, and picks each marker's usable samples (finite x
/// and time): at least ten more than unknowns, over at least one cam cycle. Returns the
/// indices per marker and their total.
pub(super) fn usable_samples(
    problem: &FitProblem<'_>,
    options: &FitOptions,
) -> Result<(Vec<Vec<usize>>, usize), ModelError> {
    problem.geometry.validate()?;
    options.validate()?;
    check(
        problem.cam_frequency_hz.is_finite() && problem.cam_frequency_hz > 0.0,
        "cam_frequency_hz",
        problem.cam_frequency_hz,
        "> 0 Hz",
    )?;
    if problem.markers.is_empty() {
        return Err(ModelError::InsufficientData("no marker to fit".into()));
    }
    let n_time = problem.time_s.len();
    let full: Vec<Vec<usize>> = problem
        .markers
        .iter()
        .map(|m| {
            (0..n_time.min(m.x_m.len()))
                .filter(|&i| m.x_m[i].is_finite() && problem.time_s[i].is_finite())
                .collect()
        })
        .collect();
    let total: usize = full.iter().map(Vec::len).sum();
    let n_params = 5 + problem.markers.len();
    if total < n_params + 10 {
        return Err(ModelError::InsufficientData(format!(
            "{total} valid samples for {n_params} unknowns"
        )));
    }
    let duration = problem
        .time_s
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max)
        - problem.time_s.iter().copied().fold(f64::INFINITY, f64::min);
    if duration * problem.cam_frequency_hz < 1.0 {
        return Err(ModelError::InsufficientData(format!(
            "{duration:.3} s cover less than one cam cycle at {:.3} Hz",
            problem.cam_frequency_hz
        )));
    }
    Ok((full, total))
}

impl<'a> Engine<'a> {
    /// The engine of one fit: the samples (all, and decimated to the scan and search
    /// budgets), the undeformed strain wave and its range, the cycle blocks of the intervals.
    pub(super) fn new(
        problem: &'a FitProblem<'a>,
        variant: Variant,
        options: &FitOptions,
        full: Vec<Vec<usize>>,
        total: usize,
    ) -> Self {
        let decimate = |budget: usize| -> Vec<Vec<usize>> {
            let stride = total.div_ceil(budget).max(1);
            full.iter()
                .map(|idx| idx.iter().copied().step_by(stride).collect())
                .collect()
        };
        let scan = decimate(options.scan_samples);
        let search = decimate(options.search_samples);
        let base_wave = StrainWave::new(&problem.geometry, None);
        let eps_range = base_wave.raw_range();
        let blocks = CycleBlocks::new(problem.time_s, problem.cam_frequency_hz);
        Engine {
            problem,
            variant,
            lambda_per_rad: problem.geometry.wavelength_m() / TAU,
            wavelength_m: problem.geometry.wavelength_m(),
            full,
            scan,
            search,
            base_wave,
            eps_range,
            blocks,
        }
    }
}
