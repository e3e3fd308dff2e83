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

/// Largest torsional damping the spring-pair model takes, N m s/rad: its linear dampers
/// (`c / (2 l^2)`, 19 N s/m on 1.3 g pieces at 0.03 N m s/rad) made the 1 ms runs diverge.
pub const MAX_SPRING_PAIR_DAMPING_NMS_PER_RAD: f64 = 0.01;

/// How the torsional springs of the mesh (Table 2: 6 N m/rad) are integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TorsionModel {
    /// Each spring is a pair of rapier linear spring joints across its pin (implicit, like
    /// the actuators), lever `l` = a quarter of a bar piece, stiffness `k / (2 l^2)` each, so
    /// that the pair's torsional stiffness is `k` (within 3 % up to 1 rad of bending). Default.
    SpringPair,
    /// Explicit torque `-k theta` per step plus an implicit pin damper `c + k dt`. Needs a
    /// step of 0.25 ms to converge (at 1 ms the three-wave run is 2.5 times too fast).
    Explicit,
    /// rapier's revolute position motor with `k`: in rapier2d-f64 0.36.1 it has no position
    /// stiffness (a damper of about `2 k dt`), so the mesh is free-hinged. The model before
    /// issue 5's slip work, kept for comparison.
    RapierMotor,
}

impl TorsionModel {
    /// Stable name (as in a config file).
    pub fn name(self) -> &'static str {
        match self {
            TorsionModel::SpringPair => "spring_pair",
            TorsionModel::Explicit => "explicit",
            TorsionModel::RapierMotor => "rapier_motor",
        }
    }
}

/// Every parameter of the simulation. Defaults: Table 2 and eq. 7-1 of the thesis; values the
/// thesis does not state are marked "(chosen)" and explained in docs/science/simulation.md.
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
    /// Length of one mesh bar (side `f` of the Fig. 20 rhombus), m. `None` (default): eq. 6-3
    /// with the relaxed hoop and the braid start angle, `relaxed_height / (2 cos(alpha/2))` =
    /// 0.2437 m, which Table 2 confirms: its shortest one-wave segment, 0.073 m at the relaxed
    /// 0.48 m hoop, gives `sqrt(0.073^2 + 0.48^2) / 2` = 0.2428 m. `Some(0.168)` is the bar that
    /// Table 2's longest segment (0.27 m) at the shortest eq. 7-1 hoop (0.20 m) would imply
    /// (docs/science/simulation.md, "What was tried for the slip ordering"). A bar shorter than half the relaxed hoop cannot reach it:
    /// the body is then built at the axial rest length instead.
    pub mesh_bar_length_m: Option<f64>,
    /// Rigid pieces per bar (3).
    pub pieces_per_bar: usize,
    /// Torsional stiffness between the pieces of a bar and across strand crossings,
    /// N m/rad (6).
    pub torsion_stiffness_nm_per_rad: f64,
    /// Damping of the torsional springs, N m s/rad (0.001; chosen, small; at most 0.01 with
    /// the spring-pair model).
    pub torsion_damping_nms_per_rad: f64,
    /// How the torsional springs are integrated (default [`TorsionModel::SpringPair`], the
    /// Table 2 springs; see `sim/build.rs` and docs/science/simulation.md, "Torsional springs").
    pub torsion_model: TorsionModel,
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
            mesh_bar_length_m: None,
            pieces_per_bar: 3,
            torsion_stiffness_nm_per_rad: 6.0,
            torsion_damping_nms_per_rad: 0.001,
            torsion_model: TorsionModel::SpringPair,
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
        self.validate_run()?;
        self.validate_drive()?;
        self.validate_mesh()?;
        self.validate_constants()?;
        self.validate_friction()?;
        self.validate_proportions()
    }

    /// The run: segments and waves (ch. 7), duration, time step, solver and output rate.
    fn validate_run(&self) -> Result<(), SimError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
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
        )
    }

    /// The drive of eq. 7-1: cam radius, crank arm, `d` and the body wave period.
    fn validate_drive(&self) -> Result<(), SimError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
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
        )
    }

    /// The mesh: braid start angle and pieces per bar.
    fn validate_mesh(&self) -> Result<(), SimError> {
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
        )
    }

    /// The physical constants: stiffnesses, lengths, mass and radii positive; dampings,
    /// gravity, stick speed and ramp not negative.
    fn validate_constants(&self) -> Result<(), SimError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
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
        Ok(())
    }

    /// Friction with the ground: kinetic not negative, static at least kinetic.
    fn validate_friction(&self) -> Result<(), SimError> {
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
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
        )
    }

    /// The limits between parameters: the spring-pair damping, the bar and foot radii, the
    /// bar length against the axial rest length and the shortest hoop, the foot against the
    /// segment.
    fn validate_proportions(&self) -> Result<(), SimError> {
        check(
            self.torsion_model != TorsionModel::SpringPair
                || self.torsion_damping_nms_per_rad <= MAX_SPRING_PAIR_DAMPING_NMS_PER_RAD,
            "torsion_damping_nms_per_rad",
            self.torsion_damping_nms_per_rad,
            "at most 0.01 N m s/rad with the spring-pair torsion (0.03 diverges at the 1 ms step)",
        )?;
        check(
            self.bar_radius_m < self.foot_radius_m,
            "bar_radius_m",
            self.bar_radius_m,
            "below foot_radius_m, so that the feet touch the ground first",
        )?;
        if let Some(f) = self.mesh_bar_length_m {
            check(
                f.is_finite()
                    && 2.0 * f > self.axial_rest_length_m.max(self.shortest_command_m()) + 1e-3,
                "mesh_bar_length_m",
                f,
                "twice it longer than the axial rest length and the shortest eq. 7-1 hoop",
            )?;
        }
        check(
            self.foot_radius_m < 0.25 * self.built_segment_length_m(),
            "foot_radius_m",
            self.foot_radius_m,
            "below a quarter of the rest segment length",
        )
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

    /// Shortest actuator command of eq. 7-1, `d - 2 (a + b)`, m: the fully contracted hoop.
    pub fn shortest_command_m(&self) -> f64 {
        self.actuator_d_m - 2.0 * (self.cam_radius_m + self.crank_arm_m)
    }

    /// Braid start angle, rad.
    pub fn braid_start_angle_rad(&self) -> f64 {
        self.braid_start_angle_deg.to_radians()
    }

    /// Length of one bar (side of the Fig. 20 element, `f` of eq. 6-3), m: `mesh_bar_length_m`
    /// or, by default, eq. 6-3 with the relaxed hoop.
    pub fn bar_length_m(&self) -> f64 {
        self.mesh_bar_length_m.unwrap_or_else(|| {
            self.relaxed_height_m() / (2.0 * (0.5 * self.braid_start_angle_rad()).cos())
        })
    }

    /// Whether the mesh can reach the relaxed hoop (its diagonal `2 f` is longer).
    fn reaches_relaxed_hoop(&self) -> bool {
        2.0 * self.bar_length_m() > self.relaxed_height_m() + 1e-9
    }

    /// Hoop (rhombus height) of the body as built, m: the relaxed hoop if the mesh reaches it
    /// (the default; strain 0 as in eq. 6-7), else the height at the axial rest length.
    pub fn built_height_m(&self) -> f64 {
        if self.reaches_relaxed_hoop() {
            self.relaxed_height_m()
        } else {
            let (d, e) = (2.0 * self.bar_length_m(), self.axial_rest_length_m);
            (d * d - e * e).max(0.0).sqrt()
        }
    }

    /// Segment length of the body as built, m (with the default bar, `e` of eq. 6-6).
    pub fn built_segment_length_m(&self) -> f64 {
        let (d, h) = (2.0 * self.bar_length_m(), self.built_height_m());
        (d * d - h * h).max(0.0).sqrt()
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
