//! Robot geometry and drive: the parameters every model of the robot shares.

use std::f64::consts::{PI, TAU};

use crate::error::{ModelError, check};
use crate::{cam, mesh};

/// Geometry and drive of a cam-driven braided-mesh robot. Defaults: the second prototype,
/// Table 1 and ch. 10.2 of the thesis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotGeometry {
    /// Rest length of the actuated section, m (0.33).
    pub rest_length_m: f64,
    /// Number of hoop actuators (12).
    pub n_actuators: usize,
    /// Waves on the body (2).
    pub n_waves: usize,
    /// Maximum circumference `d` of eq. 6-7, m (`pi * 0.22`).
    pub circumference_m: f64,
    /// Braid start angle alpha, rad (30 deg).
    pub braid_start_angle_rad: f64,
    /// Cam radius a, m (0.08).
    pub cam_radius_m: f64,
    /// Crank arm b, m (0.05).
    pub crank_arm_m: f64,
    /// Cam revolutions per second, Hz (54 rpm = 0.9 Hz).
    pub cam_frequency_hz: f64,
}

impl Default for RobotGeometry {
    fn default() -> Self {
        Self {
            rest_length_m: 0.33,
            n_actuators: 12,
            n_waves: 2,
            circumference_m: PI * 0.22,
            braid_start_angle_rad: 30f64.to_radians(),
            cam_radius_m: 0.08,
            crank_arm_m: 0.05,
            cam_frequency_hz: 54.0 / 60.0,
        }
    }
}

impl RobotGeometry {
    /// Checks every parameter; models call this before they compute.
    pub fn validate(&self) -> Result<(), ModelError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        check(
            pos(self.rest_length_m),
            "rest_length_m",
            self.rest_length_m,
            "> 0 m",
        )?;
        check(
            self.n_actuators >= 2,
            "n_actuators",
            self.n_actuators as f64,
            ">= 2",
        )?;
        check(self.n_waves >= 1, "n_waves", self.n_waves as f64, ">= 1")?;
        check(
            pos(self.circumference_m),
            "circumference_m",
            self.circumference_m,
            "> 0 m",
        )?;
        check(
            self.braid_start_angle_rad > 0.0 && self.braid_start_angle_rad < PI,
            "braid_start_angle_rad",
            self.braid_start_angle_rad,
            "in (0, pi)",
        )?;
        check(
            pos(self.cam_radius_m),
            "cam_radius_m",
            self.cam_radius_m,
            "> 0 m",
        )?;
        check(
            pos(self.crank_arm_m),
            "crank_arm_m",
            self.crank_arm_m,
            "> 0 m",
        )?;
        check(
            self.max_cable_displacement_m() < self.circumference_m,
            "crank_arm_m",
            self.crank_arm_m,
            "a stroke 4 min(a, b) below the circumference",
        )?;
        check(
            pos(self.cam_frequency_hz),
            "cam_frequency_hz",
            self.cam_frequency_hz,
            "> 0 Hz",
        )?;
        Ok(())
    }

    /// Undeformed wavelength, m: `rest_length / n_waves`.
    pub fn wavelength_m(&self) -> f64 {
        self.rest_length_m / self.n_waves as f64
    }

    /// Cam period, s.
    pub fn cam_period_s(&self) -> f64 {
        1.0 / self.cam_frequency_hz
    }

    /// Cam angular speed, rad/s.
    pub fn cam_angular_speed_radps(&self) -> f64 {
        TAU * self.cam_frequency_hz
    }

    /// Wave speed in undeformed coordinates, m/s (ch. 6.2: one wavelength per revolution).
    pub fn wave_speed_mps(&self) -> f64 {
        cam::wave_speed_mps(self.rest_length_m, self.n_waves, self.cam_period_s())
    }

    /// Phase lag of actuator `k` behind the head, rad.
    pub fn actuator_phase_rad(&self, k: usize) -> f64 {
        cam::actuator_phase_rad(k, self.n_actuators, self.n_waves)
    }

    /// Rest spacing of the hoop actuators, m: `rest_length / n_actuators`, so that
    /// `n_actuators / n_waves` spacings make one wavelength.
    pub fn actuator_spacing_m(&self) -> f64 {
        self.rest_length_m / self.n_actuators as f64
    }

    /// Largest cable pull, m: `4 min(a, b)`.
    pub fn max_cable_displacement_m(&self) -> f64 {
        4.0 * self.cam_radius_m.min(self.crank_arm_m)
    }

    /// Axial strain at cam angle `theta_rad`: eq. 6-7 of the cam pull (ch. 6.2).
    pub fn strain_at_cam_angle(&self, theta_rad: f64) -> f64 {
        let c = cam::cable_displacement_m(theta_rad, self.cam_radius_m, self.crank_arm_m);
        mesh::axial_strain(c, self.circumference_m, self.braid_start_angle_rad)
    }

    /// Peak strain of the cam-driven wave (at `theta = pi`).
    pub fn peak_strain(&self) -> f64 {
        self.strain_at_cam_angle(PI)
    }
}
