//! Solver settings of the fit and their check.

use crate::error::{ModelError, check};

/// Solver settings, with defaults that need no tuning per trial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Cam-phase grid points of the scan.
    pub phase_grid: usize,
    /// Floor grid points of the scan (clipping variant).
    pub floor_grid: usize,
    /// Nelder-Mead starts from the best distinct grid points.
    pub starts: usize,
    /// Iteration cap per Nelder-Mead run; reaching it means "did not converge".
    pub max_iters: u64,
    /// Refine the cam frequency (relative window searched: `frequency_window`).
    pub refine_frequency: bool,
    /// Largest relative change of the cam frequency the refinement may make.
    pub frequency_window: f64,
    /// Sample budget of the decimated copy used by the grid scan.
    pub scan_samples: usize,
    /// Sample budget of the decimated copy used by Nelder-Mead. The linear parameters,
    /// residuals and standard errors are always computed on every sample.
    pub search_samples: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            phase_grid: 36,
            floor_grid: 8,
            starts: 2,
            max_iters: 1000,
            refine_frequency: true,
            frequency_window: 0.05,
            scan_samples: 600,
            search_samples: 1000,
        }
    }
}

impl FitOptions {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), ModelError> {
        check(
            self.phase_grid >= 8,
            "phase_grid",
            self.phase_grid as f64,
            ">= 8",
        )?;
        check(
            self.floor_grid >= 2,
            "floor_grid",
            self.floor_grid as f64,
            ">= 2",
        )?;
        check(self.starts >= 1, "starts", self.starts as f64, ">= 1")?;
        check(
            self.max_iters >= 10,
            "max_iters",
            self.max_iters as f64,
            ">= 10",
        )?;
        check(
            self.frequency_window > 0.0 && self.frequency_window < 0.5,
            "frequency_window",
            self.frequency_window,
            "in (0, 0.5)",
        )?;
        check(
            self.scan_samples >= 100,
            "scan_samples",
            self.scan_samples as f64,
            ">= 100",
        )?;
        check(
            self.search_samples >= 100,
            "search_samples",
            self.search_samples as f64,
            ">= 100",
        )
    }
}
