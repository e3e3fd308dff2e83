//! `peristalsis controller run|sweep`: the Wilson-Cowan soft-body controller of ch. 8, 10
//! and the appendix ([`peristalsis_models::controller`]) as comparison runs.
//!
//! `run` writes `<out>/<id>/`, built in a temporary sibling and renamed into place:
//! - `states.parquet`: long table, one row per step and element: `step` (u32, 1-based step
//!   index), `t` (f64, the appendix loop variable), `time_s` (f64, `(t - 1)` x
//!   [`SECONDS_PER_STEP`]), `element` (u32, 1 = tail ... 150 = head), `wie_left`,
//!   `wie_right` (f64, the descending weights in force), then one f64 column per state array
//!   with the appendix names `ELong`, `EHoop`, `IRight`, `ILeft`, `IHoopRight`,
//!   `IHoopLeft`, `LML`, `HML`. Values are the state after the step (as `MovieStorage`).
//! - `tracks.parquet`, `derived.parquet`, `fit.json`, `analysis.rrd`: the `analyze` outputs
//!   on the controller's marker tracks (see [`controller_meta`] for the scale);
//! - `summary.md`, `run.json`, `report.html`, `<id>.rrd` (see [`rrd`]).
//!
//! `sweep` writes `<out>/<id>/{sweep.parquet, sweep.rrd, report.html, summary.md}`.
//!
//! Scale (the thesis gives no physical scale for the controller): one element unit is
//! [`MarkerOptions::default`]'s 5 mm (the 132 body elements at rest length 0.5 measure
//! 0.33 m, the second prototype's actuated length), one step 10 ms (100 frames per second).

//! The job is a [`ControllerJob`] (one run, [`run::run_controller`]) or a [`SweepJob`]
//! ([`sweep::run_sweep`]); `peristalsis controller` builds them from its flags.

use std::path::{Path, PathBuf};

use peristalsis_models::controller::{ControllerError, ControllerParams, Fig40Profile, Preset};

use crate::error::PipelineError;

pub mod files;
pub mod rrd;
pub mod run;
pub mod summary;
pub mod sweep;

pub use files::{load_params, read_noise_file, read_schedule_file};
pub use run::{RunOutcome, controller_meta, run_controller, states_frame};
pub use sweep::{SweepJob, run_sweep, sweep_frame};

/// Seconds per controller step in every output (the scale of [`MarkerOptions::default`]).
pub const SECONDS_PER_STEP: f64 = 0.01;
/// Metres per element unit in every output (the scale of [`MarkerOptions::default`]).
pub const METRES_PER_UNIT: f64 = 0.005;

/// Where the Euler noise of a run comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum NoiseSource {
    /// The appendix's noise-free branch (`Noise = 0`).
    Off,
    /// The seeded generator (`controller::noise`).
    Seeded(u64),
    /// Standard normals read from a file (the format of `--noise-file`).
    File(PathBuf),
}

/// One controller run: the parameters in force and where the run goes.
#[derive(Debug, Clone)]
pub struct ControllerJob {
    /// The preset the parameters started from (named in the outputs).
    pub preset: Preset,
    /// The Fig. 40 blending profile, if one replaced the preset's.
    pub profile: Option<Fig40Profile>,
    /// The Fig. 41 narrowing tube.
    pub tube: bool,
    /// Parameters with the config, profile, tube and schedule applied, validated.
    pub params: ControllerParams,
    /// Steps to run.
    pub steps: usize,
    /// The noise.
    pub noise: NoiseSource,
    /// Run id: the output folder name.
    pub id: String,
    /// Output folder; the run goes to `<out>/<id>/`.
    pub out: PathBuf,
}

impl ControllerJob {
    /// A preset run as `reproduce` makes them: the preset's parameters, optionally in the
    /// Fig. 41 tube, noise off, the default id.
    pub fn preset_run(
        preset: Preset,
        tube: bool,
        steps: usize,
        out: &Path,
    ) -> Result<Self, PipelineError> {
        let params = resolve_params(preset, None, None, tube, None)?;
        Ok(Self {
            preset,
            profile: None,
            tube,
            params,
            steps,
            noise: NoiseSource::Off,
            id: default_run_id(preset, None, tube, &NoiseSource::Off),
            out: out.to_path_buf(),
        })
    }
}

/// The parameters of a run: the preset, the TOML `config` over it, a Fig. 40 `profile`
/// (which takes the length floor off), the Fig. 41 `tube`, a WieLeft/WieRight `schedule`
/// file; validated.
pub fn resolve_params(
    preset: Preset,
    config: Option<&Path>,
    profile: Option<Fig40Profile>,
    tube: bool,
    schedule: Option<&Path>,
) -> Result<ControllerParams, PipelineError> {
    let mut params = load_params(preset, config)?;
    if let Some(profile) = profile {
        params.blend = profile.blend();
        params.tube = peristalsis_models::controller::TubeSchedule::Off;
    }
    if tube {
        params.tube = peristalsis_models::controller::TubeSchedule::fig41();
    }
    if let Some(path) = schedule {
        params.wie_schedule = read_schedule_file(path)?;
    }
    params
        .validate()
        .map_err(|e| controller_usage("controller parameters", e))?;
    Ok(params)
}

/// The default run id: `controller-<preset>[-<profile>][-tube][-noise-off]`.
pub fn default_run_id(
    preset: Preset,
    profile: Option<Fig40Profile>,
    tube: bool,
    noise: &NoiseSource,
) -> String {
    let mut id = format!("controller-{}", preset.name());
    if let Some(p) = profile {
        id.push('-');
        id.push_str(p.name());
    }
    if tube {
        id.push_str("-tube");
    }
    if *noise == NoiseSource::Off {
        id.push_str("-noise-off");
    }
    id
}

/// A run or sweep id must be one plain folder name.
pub fn check_id(id: &str) -> Result<(), PipelineError> {
    if id.is_empty() || id.contains(['/', '\\']) || id.starts_with('.') {
        return Err(usage(format!("--id `{id}`: expected a plain folder name")));
    }
    Ok(())
}

pub(crate) fn usage(message: impl Into<String>) -> PipelineError {
    PipelineError::Usage(message.into())
}

pub(crate) fn controller_usage(what: &str, e: ControllerError) -> PipelineError {
    usage(format!("{what}: {e}"))
}
