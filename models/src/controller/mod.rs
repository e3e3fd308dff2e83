//! The Wilson-Cowan soft-body controller of ch. 8 and 10 (thesis ch. 9 and 11 in the OCR
//! text) exactly as the appendix MATLAB code runs it, with the repairs of issue 4: arrays of
//! excitatory (`ELong`, `EHoop`) and inhibitory (`ILeft`, `IRight`, `IHoopLeft`,
//! `IHoopRight`) populations along a 150-element body (eq. 8-1 to 8-3), driving the
//! quasi-static braided-mesh posture (`LML`, `HML`; eq. 8-4 to 8-6) through a look-up table.
//!
//! - [`params`]: [`ControllerParams`] (appendix defaults, presets, `validate`);
//! - [`schedule`]: `[G]` blends (Fig. 40), `WieLeft`/`WieRight` schedules (Fig. 38), tube
//!   (Fig. 41);
//! - [`kernels`]: sigmoid, Gaussian kernels, `conv(.., 'same')`, boundary profiles;
//! - [`lookup`]: `LengthSolver2` and `KinLookup`;
//! - [`engine`]: [`run`] and the recorded [`ControllerRun`];
//! - [`noise`]: seeded generator and external sequences;
//! - [`body`]: body kinematics (no slip at the widest point), speed, activation, marker
//!   tracks;
//! - [`waves`]: temporal and spatial frequency, wave speed;
//! - [`sweep`]: the WieLeft x WieRight map of Fig. 39, in parallel.
//!
//! Orientation: element 1 (index 0) is the tail, element `worm_length` the head (the
//! `Circumcision` head populations and the `fliplr`ed decrement sit there).

pub mod body;
pub mod engine;
pub mod fastmath;
pub mod kernels;
pub mod lookup;
pub mod noise;
pub mod params;
pub mod schedule;
mod simd;
mod spectral;
pub mod sweep;
pub mod waves;

pub use body::{
    BodyKinematics, KinematicsOptions, MarkerOptions, MarkerTracks, body_kinematics, marker_tracks,
};
pub use engine::{ControllerRun, Noise, RunOptions, StateArray, StepView, run, run_observed};
pub use params::{ControllerParams, Preset};
pub use schedule::{BlendProfile, Fig40Profile, TubeSchedule, WieSchedule, WieTestCycle};
pub use sweep::{SweepOptions, SweepResult, linspace, sweep, sweep_with_progress};
pub use waves::{WaveMeasures, WaveOptions, wave_measures};

/// Errors of the controller: rejected parameters, schedules or inputs, with context.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// A parameter is out of range.
    #[error("invalid controller parameter `{name}` = {value}: expected {expected}")]
    InvalidParameter {
        /// Parameter name as in the config.
        name: &'static str,
        /// Rejected value.
        value: f64,
        /// What is accepted.
        expected: &'static str,
    },
    /// A schedule or profile given as data is malformed.
    #[error("invalid controller schedule: {0}")]
    InvalidSchedule(String),
    /// `LengthSolver2` found no root.
    #[error("LengthSolver2(F1 = {f1}, Fc = {fc}) failed: {reason}")]
    LengthSolver {
        /// Horizontal force.
        f1: f64,
        /// Vertical force.
        fc: f64,
        /// Why.
        reason: String,
    },
    /// The external noise sequence is shorter than the run needs.
    #[error(
        "external noise has {got} values, a run of {steps} steps needs {needed} (steps x 6 x {n})"
    )]
    NoiseTooShort {
        /// Values given.
        got: usize,
        /// Values needed.
        needed: usize,
        /// Steps requested.
        steps: usize,
        /// Elements.
        n: usize,
    },
    /// The run is too short or otherwise unusable for a measure.
    #[error("insufficient data: {0}")]
    InsufficientData(String),
    /// The thread drawing a seeded run's noise stopped before the run ended (it only can by
    /// panicking, which the scope then reports too).
    #[error("the noise generator thread stopped before the run ended")]
    NoiseThread,
}
