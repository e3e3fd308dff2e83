//! Models of continuous-wave peristalsis after Boxerbaum (2012), "Continuous Wave
//! Peristaltic Motion in a Robot": braided-mesh and cam kinematics (ch. 6), the analytical
//! model with slip and strain losses (ch. 3), its fit to marker tracks, and the signal
//! processing the derive stage needs. Pure functions on slices: no I/O.

pub mod analytic;
pub mod cam;
pub mod controller;
pub mod derive;
pub mod error;
pub mod fit;
pub mod gait;
pub mod geometry;
pub mod mesh;
pub mod robust;
pub mod signal;
pub mod sim;

pub use error::ModelError;
pub use geometry::RobotGeometry;
