//! One trial's analysis: the options, the result ([`Analysis`]) and [`analyze_loaded`],
//! which runs the stages in order (derive, fit; the outputs are written by
//! [`Analysis::write`]).

use std::path::Path;

use peristalsis_ingest::LoadedTrial;
use peristalsis_models::RobotGeometry;
use peristalsis_models::derive::{DeriveOptions, Derived};
use peristalsis_models::fit::{self, FitOptions, FitResult, MeasuredStrainFit, Variant};
use peristalsis_reports::Stance;

use crate::error::PipelineError;
use crate::trial::derive::{derive_trial, geometry_from_meta};
use crate::trial::fit::{fit_measured_strain, fit_problem, marker_phases, run_position_fits};

/// Which markers the position fit uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FitMarkers {
    /// All markers jointly (default).
    #[default]
    All,
    /// The head marker alone.
    Head,
}

/// Settings of one analysis.
#[derive(Debug, Clone)]
pub struct AnalyzeOptions {
    /// Derive settings.
    pub derive: DeriveOptions,
    /// Position-fit variants to run (the measured-strain fit always runs).
    pub variants: Vec<Variant>,
    /// Markers entering the position fit.
    pub fit_markers: FitMarkers,
    /// Solver settings.
    pub fit: FitOptions,
    /// Write the `.rrd` recording.
    pub write_rrd: bool,
    /// Write the HTML report (`report.html`).
    pub write_report: bool,
}

impl Default for AnalyzeOptions {
    fn default() -> Self {
        Self {
            derive: DeriveOptions::default(),
            variants: Variant::ALL.to_vec(),
            fit_markers: FitMarkers::All,
            fit: FitOptions::default(),
            write_rrd: true,
            write_report: true,
        }
    }
}

/// Result of the measured-strain mode.
#[derive(Debug, Clone)]
pub enum MeasuredOutcome {
    /// Fitted.
    Fitted(MeasuredStrainFit),
    /// Could not be fitted, with the reason.
    Failed(String),
}

/// A complete analysis of one trial.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// The ingested trial.
    pub trial: LoadedTrial,
    /// Derived quantities.
    pub derived: Derived,
    /// The gait: stance and swing, cycles, body wave.
    pub gait: peristalsis_models::gait::Gait,
    /// Geometry at the cycle frequency used.
    pub geometry: RobotGeometry,
    /// Actuator phase lag of each marker, rad.
    pub marker_phase_rad: Vec<f64>,
    /// Position-fit results, in the order of `AnalyzeOptions::variants`.
    pub fits: Vec<FitResult>,
    /// Measured-strain fit (Fig. 34).
    pub measured: MeasuredOutcome,
    /// Indices of the markers in the position fit.
    pub fitted_markers: Vec<usize>,
}

/// Runs ingest, derive and the fits in memory.
pub fn analyze(
    export: &Path,
    meta: Option<&Path>,
    options: &AnalyzeOptions,
) -> Result<Analysis, PipelineError> {
    let trial = peristalsis_ingest::load_trial(export, meta)?;
    analyze_loaded(trial, options)
}

/// Runs derive and the fits on an already loaded trial.
pub fn analyze_loaded(
    trial: LoadedTrial,
    options: &AnalyzeOptions,
) -> Result<Analysis, PipelineError> {
    let derived = derive_trial(&trial, &options.derive)?;
    let gait = crate::trial::gait::gait_trial(&trial, &derived)?;
    let geometry = geometry_from_meta(&trial.meta, derived.cycle.frequency_hz);
    let marker_phase_rad = marker_phases(&trial, &derived, &geometry)?;
    let fitted_markers: Vec<usize> = match options.fit_markers {
        FitMarkers::All => (0..derived.markers.len()).collect(),
        FitMarkers::Head => vec![0],
    };
    let problem = fit_problem(&derived, geometry, &marker_phase_rad, &fitted_markers);
    let fits = run_position_fits(&problem, options, &trial.source)?;
    let measured = fit_measured_strain(&derived, &geometry);
    Ok(Analysis {
        trial,
        derived,
        gait,
        geometry,
        marker_phase_rad,
        fits,
        measured,
        fitted_markers,
    })
}

impl Analysis {
    /// For a converged clipped fit: the velocity of a foot at the clipping plane,
    /// `V_wave Q_strain (eps_floor - Q_slip)` (m/s), and the net slip `Q_slip - eps_floor`.
    pub fn stance(&self, f: &fit::FitResult) -> Option<Stance> {
        let floor = f.params.eps_floor.filter(|_| f.converged())?;
        let v_wave = self.geometry.wavelength_m() * f.params.cam_frequency_hz;
        Some(Stance {
            velocity_mps: v_wave * f.params.q_strain * (floor - f.params.q_slip),
            net_slip: f.params.q_slip - floor,
        })
    }

    /// Trial id.
    pub fn trial_id(&self) -> &str {
        &self.trial.tracks.trial
    }

    /// All warnings: ingest, derive, fits.
    pub fn warnings(&self) -> Vec<String> {
        let mut w = self.trial.warnings.clone();
        w.extend(self.derived.warnings.iter().cloned());
        w.extend(self.gait.warnings.iter().cloned());
        for f in &self.fits {
            match &f.status {
                fit::FitStatus::NotConverged(reason) => w.push(format!(
                    "fit `{}` did not converge: {reason}",
                    f.variant.name()
                )),
                fit::FitStatus::Rejected(reason) => w.push(format!(
                    "fit `{}` converged to a result that is not physical, so it is not \
                     reported: {reason}",
                    f.variant.name()
                )),
                fit::FitStatus::Converged => {}
            }
        }
        w
    }
}
