//! Parameters of the 2-D dynamic simulation (ch. 7, Table 2) and their validation.

use std::f64::consts::{PI, TAU};

use serde::{Deserialize, Serialize};

use crate::geometry::RobotGeometry;

/// Why a simulation was rejected or stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A parameter is out of range; names the parameter, its value and what was expected.
    #[error("invalid simulation parameter `{name}` = {value}: expected {expected}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    /// The integration produced non-finite or exploding states.
    #[error("simulation became unstable at t = {time_s} s: {reason}")]
    Unstable { time_s: f64, reason: String },
}

fn check(ok: bool, name: &'static str, value: f64, expected: &'static str) -> Result<(), SimError> {
    if ok {
        Ok(())
    } else {
        Err(SimError::InvalidParameter {
            name,
            value,
            expected,
        })
    }
}

/// Every parameter of the simulation. Defaults: Table 2 and eq. 7-1 of the thesis; values the
/// thesis does not state are marked "(chosen)" and explained in the README.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimParams {
    /// Segments (hoop actuators) along the body, head first (12; the thesis tested 6 to 12).
    pub n_segments: usize,
    /// Waves on the body at any time (2; Fig. 31 compares 1, 2 and 3).
    pub n_waves: usize,
    /// Simulated time, s (10).
    pub duration_s: f64,
    /// Fixed time step of the integrator, s (1 ms; chosen).
    pub time_step_s: f64,
    /// Solver substeps per time step (rapier `num_solver_iterations`; 8, chosen: with 4 the
    /// pins drift by 6 mm and the three-wave speed is off by 20 %; 8 agrees with a halved
    /// time step to 1 %).
    pub solver_substeps: usize,
    /// Rate at which outputs are sampled, Hz (100; chosen, like motion capture).
    pub output_rate_hz: f64,
    /// `d` of eq. 7-1, m (0.5).
    pub actuator_d_m: f64,
    /// `a` of eq. 7-1 (cam radius), m (0.08).
    pub cam_radius_m: f64,
    /// `b` of eq. 7-1 (crank arm), m (0.07).
    pub crank_arm_m: f64,
    /// Time the deformation wave takes to cross the body once, s, the same for every wave
    /// count (ch. 10.1); the cam turns `n_waves` times in it. Default `2 / 0.9 Hz` = 2.22 s:
    /// the robot's 54 rpm cam with its two waves (ch. 10.2), the only cam speed the thesis
    /// gives (the simulation's own is not stated).
    pub body_wave_period_s: f64,
    /// Braid start angle `alpha` of eq. 6-7 of the undeformed segment, degrees (20; chosen so
    /// that eq. 6-7 predicts the thesis's peak strain of 4.2).
    pub braid_start_angle_deg: f64,
    /// Rigid pieces per bar (3).
    pub pieces_per_bar: usize,
    /// Torsional stiffness between the pieces of a bar and across strand crossings,
    /// N m/rad (6).
    pub torsion_stiffness_nm_per_rad: f64,
    /// Damping of the torsional springs, N m s/rad (0.001; chosen, small).
    pub torsion_damping_nms_per_rad: f64,
    /// Whether the torsional springs are real springs of `torsion_stiffness_nm_per_rad`
    /// (explicit torques plus an implicit damper `c + k dt`, see `sim/build.rs`), `false`
    /// (default, legacy): rapier 0.36.1 angular position motors, which give no position
    /// stiffness in 2-D (they act as dampers of about `2 k dt`), so the mesh is free-hinged.
    /// The default stays `false` because with `true` the Fig. 31 speed ordering breaks
    /// (README, "Torsional springs").
    pub explicit_torsion: bool,
    /// Hoop actuator stiffness, N/m (640).
    pub actuator_stiffness_n_per_m: f64,
    /// Hoop actuator damping, N s/m (1).
    pub actuator_damping_ns_per_m: f64,
    /// Axial return spring stiffness, N/m (127).
    pub axial_stiffness_n_per_m: f64,
    /// Axial return spring damping, N s/m (1, Table 2's damping).
    pub axial_damping_ns_per_m: f64,
    /// Axial return spring rest length, m (0.15, Table 2 "rest length").
    pub axial_rest_length_m: f64,
    /// Total mass of the body, kg (0.19), spread evenly over the bar pieces.
    pub total_mass_kg: f64,
    /// Gravity, m/s^2 (9.81).
    pub gravity_mps2: f64,
    /// Coefficient of static friction with the ground (0.3).
    pub static_friction: f64,
    /// Coefficient of kinetic friction with the ground (0.2).
    pub kinetic_friction: f64,
    /// Slip speed below which a contact uses the static coefficient, m/s (0.005; chosen).
    pub stick_speed_mps: f64,
    /// Start-up time over which the actuator commands blend from the relaxed length into
    /// eq. 7-1, s (0.5; chosen: the thesis's body "adjusts its pose" in the first 0.5 s).
    pub ramp_s: f64,
    /// Natural frequency of rapier's soft ground contact, Hz (200; chosen). Rapier scales
    /// contact stiffness with the (here gram-sized) body masses; its default of 60 Hz lets
    /// the 640 N/m actuators press the feet centimetres into the ground.
    pub contact_natural_frequency_hz: f64,
    /// Radius of the foot balls at the lower nodes, m (0.005; chosen).
    pub foot_radius_m: f64,
    /// Radius of the bar capsules, m (0.003; chosen).
    pub bar_radius_m: f64,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            n_segments: 12,
            n_waves: 2,
            duration_s: 10.0,
            time_step_s: 1e-3,
            solver_substeps: 8,
            output_rate_hz: 100.0,
            actuator_d_m: 0.5,
            cam_radius_m: 0.08,
            crank_arm_m: 0.07,
            body_wave_period_s: 2.0 / 0.9,
            braid_start_angle_deg: 20.0,
            pieces_per_bar: 3,
            torsion_stiffness_nm_per_rad: 6.0,
            torsion_damping_nms_per_rad: 0.001,
            explicit_torsion: false,
            actuator_stiffness_n_per_m: 640.0,
            actuator_damping_ns_per_m: 1.0,
            axial_stiffness_n_per_m: 127.0,
            axial_damping_ns_per_m: 1.0,
            axial_rest_length_m: 0.15,
            total_mass_kg: 0.19,
            gravity_mps2: 9.81,
            static_friction: 0.3,
            kinetic_friction: 0.2,
            stick_speed_mps: 0.005,
            ramp_s: 0.5,
            contact_natural_frequency_hz: 200.0,
            foot_radius_m: 0.005,
            bar_radius_m: 0.003,
        }
    }
}

impl SimParams {
    /// The thesis's Fig. 31 runs: 12 segments, `n_waves` waves, everything else default.
    pub fn fig31(n_waves: usize) -> Self {
        Self {
            n_waves,
            ..Self::default()
        }
    }

    /// Checks every parameter; [`simulate`](super::simulate) calls it before it builds
    /// anything.
    pub fn validate(&self) -> Result<(), SimError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        check(
            (6..=12).contains(&self.n_segments),
            "n_segments",
            self.n_segments as f64,
            "6 to 12 (ch. 7)",
        )?;
        check(
            self.n_waves >= 1 && 2 * self.n_waves <= self.n_segments,
            "n_waves",
            self.n_waves as f64,
            ">= 1 and at least 2 segments per wave",
        )?;
        check(pos(self.duration_s), "duration_s", self.duration_s, "> 0 s")?;
        check(
            pos(self.time_step_s) && self.time_step_s <= 5e-3,
            "time_step_s",
            self.time_step_s,
            "in (0, 0.005] s",
        )?;
        check(
            self.duration_s / self.time_step_s <= 1e8,
            "duration_s",
            self.duration_s,
            "at most 1e8 time steps",
        )?;
        check(
            (1..=64).contains(&self.solver_substeps),
            "solver_substeps",
            self.solver_substeps as f64,
            "1 to 64",
        )?;
        check(
            pos(self.output_rate_hz) && self.output_rate_hz * self.time_step_s <= 1.0 + 1e-9,
            "output_rate_hz",
            self.output_rate_hz,
            "> 0 Hz and at most one sample per time step",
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
            self.actuator_d_m.is_finite()
                && self.actuator_d_m > 2.0 * (self.cam_radius_m + self.crank_arm_m),
            "actuator_d_m",
            self.actuator_d_m,
            "> 2 (a + b), so that eq. 7-1 stays positive",
        )?;
        check(
            (self.cam_radius_m - self.crank_arm_m).abs() > 1e-6,
            "crank_arm_m",
            self.crank_arm_m,
            "different from the cam radius (a = b makes the stroke singular)",
        )?;
        check(
            pos(self.body_wave_period_s),
            "body_wave_period_s",
            self.body_wave_period_s,
            "> 0 s",
        )?;
        check(
            self.braid_start_angle_deg > 1.0 && self.braid_start_angle_deg < 120.0,
            "braid_start_angle_deg",
            self.braid_start_angle_deg,
            "in (1, 120) degrees",
        )?;
        check(
            (1..=8).contains(&self.pieces_per_bar),
            "pieces_per_bar",
            self.pieces_per_bar as f64,
            "1 to 8",
        )?;
        for (name, v) in [
            (
                "torsion_stiffness_nm_per_rad",
                self.torsion_stiffness_nm_per_rad,
            ),
            (
                "actuator_stiffness_n_per_m",
                self.actuator_stiffness_n_per_m,
            ),
            ("axial_rest_length_m", self.axial_rest_length_m),
            ("total_mass_kg", self.total_mass_kg),
            ("foot_radius_m", self.foot_radius_m),
            (
                "contact_natural_frequency_hz",
                self.contact_natural_frequency_hz,
            ),
            ("bar_radius_m", self.bar_radius_m),
        ] {
            check(pos(v), name, v, "> 0")?;
        }
        for (name, v) in [
            (
                "torsion_damping_nms_per_rad",
                self.torsion_damping_nms_per_rad,
            ),
            ("actuator_damping_ns_per_m", self.actuator_damping_ns_per_m),
            ("axial_stiffness_n_per_m", self.axial_stiffness_n_per_m),
            ("axial_damping_ns_per_m", self.axial_damping_ns_per_m),
            ("gravity_mps2", self.gravity_mps2),
            ("stick_speed_mps", self.stick_speed_mps),
            ("ramp_s", self.ramp_s),
        ] {
            check(nonneg(v), name, v, ">= 0")?;
        }
        check(
            nonneg(self.kinetic_friction),
            "kinetic_friction",
            self.kinetic_friction,
            ">= 0",
        )?;
        check(
            self.static_friction.is_finite() && self.static_friction >= self.kinetic_friction,
            "static_friction",
            self.static_friction,
            ">= kinetic_friction",
        )?;
        check(
            self.bar_radius_m < self.foot_radius_m,
            "bar_radius_m",
            self.bar_radius_m,
            "below foot_radius_m, so that the feet touch the ground first",
        )?;
        check(
            self.foot_radius_m < 0.25 * self.rest_segment_length_m(),
            "foot_radius_m",
            self.foot_radius_m,
            "below a quarter of the rest segment length",
        )?;
        Ok(())
    }

    /// Cam angular speed `omega` of eq. 7-1, rad/s: `2 pi n_waves / body_wave_period_s`, so
    /// the wave speed in body lengths is the same for every wave count (ch. 10.1).
    pub fn cam_angular_speed_radps(&self) -> f64 {
        TAU * self.cam_frequency_hz()
    }

    /// Cam revolutions per second, Hz.
    pub fn cam_frequency_hz(&self) -> f64 {
        self.n_waves as f64 / self.body_wave_period_s
    }

    /// Longest actuator command of eq. 7-1, `d - 2 |a - b|`, m: the relaxed hoop. The mesh
    /// is built with this height, so eq. 6-7 strain is 0 there (as in the cam model of
    /// ch. 6.2 and [`crate::cam::cable_displacement_m`]).
    pub fn relaxed_height_m(&self) -> f64 {
        self.actuator_d_m - 2.0 * (self.cam_radius_m - self.crank_arm_m).abs()
    }

    /// Braid start angle, rad.
    pub fn braid_start_angle_rad(&self) -> f64 {
        self.braid_start_angle_deg.to_radians()
    }

    /// Length of one bar (side of the Fig. 20 element, `f` of eq. 6-3), m.
    pub fn bar_length_m(&self) -> f64 {
        self.relaxed_height_m() / (2.0 * (0.5 * self.braid_start_angle_rad()).cos())
    }

    /// Axial length of an undeformed segment, `e` of eq. 6-6, m.
    pub fn rest_segment_length_m(&self) -> f64 {
        self.relaxed_height_m() * (0.5 * self.braid_start_angle_rad()).tan()
    }

    /// Undeformed body length, m.
    pub fn rest_body_length_m(&self) -> f64 {
        self.n_segments as f64 * self.rest_segment_length_m()
    }

    /// Wave speed in undeformed coordinates, m/s.
    pub fn wave_speed_mps(&self) -> f64 {
        self.rest_body_length_m() / self.body_wave_period_s
    }

    /// The analytical robot equivalent to this simulation, for the fits of ch. 10.1:
    /// circumference `d` of eq. 6-7 = the relaxed height, cam `a`, `b` of eq. 7-1, one
    /// actuator per segment and the undeformed body length.
    pub fn robot_geometry(&self) -> RobotGeometry {
        RobotGeometry {
            rest_length_m: self.rest_body_length_m(),
            n_actuators: self.n_segments,
            n_waves: self.n_waves,
            circumference_m: self.relaxed_height_m(),
            braid_start_angle_rad: self.braid_start_angle_rad(),
            cam_radius_m: self.cam_radius_m,
            crank_arm_m: self.crank_arm_m,
            cam_frequency_hz: self.cam_frequency_hz(),
        }
    }

    /// Peak strain predicted by eq. 6-7 for the full cam stroke.
    pub fn predicted_peak_strain(&self) -> f64 {
        self.robot_geometry().strain_at_cam_angle(PI)
    }
}
