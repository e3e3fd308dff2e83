//! 2-D dynamic simulation of the worm robot (ch. 7), rebuilt on rapier2d (f64).
//!
//! [`simulate`] runs a [`SimParams`] and returns a [`SimRun`]: foot (lower node) marker
//! tracks, centre of mass, contacts, actuator commands and lengths, and the body as line
//! strips per sample. [`summary`] holds the measures of ch. 10.1 (speed in body lengths/s,
//! peak strain). [`rigid_kinematics`] is the same body without softness, mass or slip.

mod actuation;
mod build;
mod friction;
mod kinematic;
mod params;
mod run;
pub mod summary;

pub use actuation::{cam_angle_rad, command_m, eq_7_1_length_m, ramp_weight};
pub use build::BarSide;
pub use kinematic::{KinematicRun, rigid_kinematics, wavelength_length_range_m};
pub use params::{MAX_SPRING_PAIR_DAMPING_NMS_PER_RAD, SimError, SimParams, TorsionModel};
pub use run::{BodyFrames, SimRun, Strip, StripKind, simulate};
