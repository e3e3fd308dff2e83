//! Stage 2, derive: the ingested tracks and the sidecar's robot handed to the pure derive
//! stage ([`peristalsis_models::derive`]: strain, velocity, contact, cycle, speed).

use peristalsis_ingest::{Tracks, TrialMeta};
use peristalsis_models::RobotGeometry;
use peristalsis_models::derive::{self, DeriveOptions, Derived, MarkerTracks, RobotDesign};

use crate::error::PipelineError;

/// Runs the derive stage on a loaded trial; an error names the trial's source.
pub fn derive(
    tracks: &Tracks,
    meta: &TrialMeta,
    options: &DeriveOptions,
) -> Result<Derived, peristalsis_models::ModelError> {
    let input = MarkerTracks {
        time_s: &tracks.time_s,
        frame: &tracks.frame,
        markers: &tracks.markers,
        x_m: &tracks.x_m,
        y_m: &tracks.y_m,
    };
    derive::derive(&input, &robot_design(meta), options)
}

/// [`derive`] with its error as the pipeline's analysis error for `source`.
pub fn derive_trial(
    trial: &peristalsis_ingest::LoadedTrial,
    options: &DeriveOptions,
) -> Result<Derived, PipelineError> {
    derive(&trial.tracks, &trial.meta, options).map_err(|e| PipelineError::Analysis {
        path: trial.source.clone(),
        message: e.to_string(),
    })
}

/// What derive needs of the sidecar's `[robot]` table.
fn robot_design(meta: &TrialMeta) -> RobotDesign {
    RobotDesign {
        geometry: geometry_from_meta(meta, meta.robot.motor_rpm / 60.0),
        motor_rpm: meta.robot.motor_rpm,
        segment_rest_length_m: meta.robot.segment_rest_length_m,
        marker_actuators: meta.marker_actuators.clone(),
    }
}

/// Robot geometry for the models from the sidecar, at cam frequency `cam_frequency_hz`.
pub fn geometry_from_meta(meta: &TrialMeta, cam_frequency_hz: f64) -> RobotGeometry {
    let r = &meta.robot;
    RobotGeometry {
        rest_length_m: r.rest_length_m,
        n_actuators: r.n_actuators,
        n_waves: r.n_waves,
        circumference_m: std::f64::consts::PI * r.outer_diameter_m,
        braid_start_angle_rad: r.braid_start_angle_deg.to_radians(),
        cam_radius_m: r.cam_radius_m,
        crank_arm_m: r.crank_arm_m,
        cam_frequency_hz,
    }
}
