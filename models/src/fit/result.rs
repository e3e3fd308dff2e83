//! What a fit returns: per-parameter errors and intervals, and the result of one variant.

use std::f64::consts::TAU;

use super::normal::Unknown;
use super::problem::{FitProblem, Variant};
use super::status::FitStatus;
use crate::analytic::{WaveModel, WaveParams};
use crate::error::ModelError;
use crate::geometry::RobotGeometry;
use crate::robust::Interval95;

/// One value per fitted parameter; `None` for a parameter that was held fixed or is not
/// identifiable (e.g. an inactive clipping plane).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerParameter<T> {
    /// Of `Q_strain`.
    pub q_strain: Option<T>,
    /// Of `Q_slip`.
    pub q_slip: Option<T>,
    /// Of `eps_floor`.
    pub eps_floor: Option<T>,
    /// Of the cam phase, rad.
    pub cam_phase_rad: Option<T>,
    /// Of the cam frequency, Hz.
    pub cam_frequency_hz: Option<T>,
}

impl<T> Default for PerParameter<T> {
    fn default() -> Self {
        Self {
            q_strain: None,
            q_slip: None,
            eps_floor: None,
            cam_phase_rad: None,
            cam_frequency_hz: None,
        }
    }
}

impl<T> PerParameter<T> {
    /// Built from the value of each parameter.
    pub(super) fn from_fn(mut f: impl FnMut(Unknown) -> Option<T>) -> Self {
        Self {
            q_strain: f(Unknown::QStrain),
            q_slip: f(Unknown::QSlip),
            eps_floor: f(Unknown::Floor),
            cam_phase_rad: f(Unknown::Phase),
            cam_frequency_hz: f(Unknown::Frequency),
        }
    }
}

/// Standard errors (1 sigma). They assume independent residuals, so with autocorrelated
/// tracking noise they are too small: [`Intervals`] are the ones to quote.
pub type StdErrors = PerParameter<f64>;

/// 95 % intervals that hold under autocorrelated residuals (the cam-cycle block sandwich
/// of [`crate::robust`]); `None` also when the trial has fewer than
/// [`crate::robust::MIN_BLOCKS`] blocks.
pub type Intervals = PerParameter<Interval95>;

/// Result of one variant.
#[derive(Debug, Clone)]
pub struct FitResult {
    /// The variant fitted.
    pub variant: Variant,
    /// Convergence of the nonlinear search.
    pub status: FitStatus,
    /// Fitted model parameters (fixed ones at their fixed values).
    pub params: WaveParams,
    /// Standard errors (independent residuals).
    pub std_errors: StdErrors,
    /// Autocorrelation-robust 95 % intervals.
    pub intervals: Intervals,
    /// Blocks the intervals' sandwich summed over (0: none computed).
    pub interval_blocks: usize,
    /// Position offset per marker, m, so that `x = offset + Q_strain (lambda/2pi E(psi) - V Q_slip t)`.
    pub offsets_m: Vec<f64>,
    /// Root-mean-square position residual, m.
    pub rmse_position_m: f64,
    /// Root-mean-square velocity residual against the measured velocity, m/s.
    pub rmse_velocity_mps: f64,
    /// Coefficient of determination of positions (about each marker's mean).
    pub r2_position: f64,
    /// Coefficient of determination of velocities.
    pub r2_velocity: f64,
    /// Nelder-Mead iterations of the winning start.
    pub iterations: u64,
    /// Cost evaluations over the scan and all starts.
    pub evaluations: u64,
    /// Samples used.
    pub n_samples: usize,
}

impl FitResult {
    /// Whether the fit converged.
    pub fn converged(&self) -> bool {
        self.status == FitStatus::Converged
    }

    /// The fitted analytical model.
    pub fn model(&self, geometry: RobotGeometry) -> Result<WaveModel, ModelError> {
        WaveModel::new(geometry, self.params)
    }

    /// Model position of marker `index` (phase `phase_rad`) at `time_s`, m.
    pub fn position_m(&self, model: &WaveModel, index: usize, phase_rad: f64, time_s: f64) -> f64 {
        let lambda_per_rad = model.geometry.wavelength_m() / TAU;
        let p = &self.params;
        let psi = model.cam_phase_at(phase_rad, time_s);
        self.offsets_m.get(index).copied().unwrap_or(f64::NAN)
            + p.q_strain
                * (lambda_per_rad * model.wave().integral(psi)
                    - model.wave_speed_mps() * p.q_slip * time_s)
    }
}

/// The result of a search that failed: the status says why, every number is NaN.
pub(super) fn not_converged(
    variant: Variant,
    reason: &str,
    problem: &FitProblem<'_>,
    n_samples: usize,
    iterations: u64,
    evaluations: u64,
) -> FitResult {
    FitResult {
        variant,
        status: FitStatus::NotConverged(reason.into()),
        params: WaveParams {
            q_strain: f64::NAN,
            q_slip: f64::NAN,
            eps_floor: None,
            cam_phase_rad: f64::NAN,
            cam_frequency_hz: problem.cam_frequency_hz,
        },
        std_errors: StdErrors::default(),
        intervals: Intervals::default(),
        interval_blocks: 0,
        offsets_m: vec![f64::NAN; problem.markers.len()],
        rmse_position_m: f64::NAN,
        rmse_velocity_mps: f64::NAN,
        r2_position: f64::NAN,
        r2_velocity: f64::NAN,
        iterations,
        evaluations,
        n_samples,
    }
}
