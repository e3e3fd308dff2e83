//! The simulation's `report.html` parts: parameters, body and feet, actuator lengths and
//! commands (eq. 7-1), centre of mass.

use peristalsis_models::sim::{SimParams, SimRun};

/// What [`peristalsis_reports::SimulationReport`] needs besides the trial part.
#[derive(Debug, Clone, PartialEq)]
pub struct SimReportParts {
    /// `SimParams` as `name: value with unit` pairs.
    pub parameters: Vec<(String, String)>,
    /// Body and feet summary pairs.
    pub body: Vec<(String, String)>,
    /// Sample times, s.
    pub actuator_time_s: Vec<f64>,
    /// `[actuator][sample]` length reached, m.
    pub actuator_length_m: Vec<Vec<f64>>,
    /// `[actuator][sample]` eq. 7-1 command, m.
    pub actuator_command_m: Vec<Vec<f64>>,
    /// Centre-of-mass x, m.
    pub centre_of_mass_x_m: Vec<f64>,
}

impl SimReportParts {
    /// The full report, given the trial part (built from the analysis like a trial's).
    pub fn into_report(
        self,
        trial: peristalsis_reports::TrialReport,
    ) -> peristalsis_reports::SimulationReport {
        peristalsis_reports::SimulationReport {
            trial,
            parameters: self.parameters,
            body: self.body,
            actuator_time_s: self.actuator_time_s,
            actuator_length_m: self.actuator_length_m,
            actuator_command_m: self.actuator_command_m,
            centre_of_mass_x_m: self.centre_of_mass_x_m,
        }
    }
}

/// The simulation-specific data of the simulation report.
pub fn simulation_report_parts(run: &SimRun, params: &SimParams) -> SimReportParts {
    SimReportParts {
        parameters: parameter_rows(params),
        body: body_rows(run, params),
        actuator_time_s: run.time_s.clone(),
        actuator_length_m: run.actuator_length_m.clone(),
        actuator_command_m: run.actuator_command_m.clone(),
        centre_of_mass_x_m: run.com_x_m.clone(),
    }
}

/// A table row: key and value.
fn pair(k: &str, v: String) -> (String, String) {
    (k.to_owned(), v)
}

/// The parameters table: every setting of the run (Table 2's quantities).
fn parameter_rows(p: &SimParams) -> Vec<(String, String)> {
    vec![
        pair("segments", p.n_segments.to_string()),
        pair("waves", p.n_waves.to_string()),
        pair("duration", format!("{} s", p.duration_s)),
        pair(
            "time step / solver substeps",
            format!("{} ms / {}", p.time_step_s * 1e3, p.solver_substeps),
        ),
        pair("output rate", format!("{} Hz", p.output_rate_hz)),
        pair(
            "eq. 7-1 d, a, b",
            format!(
                "{} m, {} m, {} m",
                p.actuator_d_m, p.cam_radius_m, p.crank_arm_m
            ),
        ),
        pair(
            "body wave period / cam speed",
            format!(
                "{:.3} s / {:.3} Hz ({:.1} rpm)",
                p.body_wave_period_s,
                p.cam_frequency_hz(),
                60.0 * p.cam_frequency_hz()
            ),
        ),
        pair(
            "braid start angle",
            format!("{} deg", p.braid_start_angle_deg),
        ),
        pair("pieces per bar", p.pieces_per_bar.to_string()),
        pair(
            "torsional springs",
            format!(
                "{} N m/rad, {} N m s/rad, {}",
                p.torsion_stiffness_nm_per_rad,
                p.torsion_damping_nms_per_rad,
                p.torsion_model.name()
            ),
        ),
        pair(
            "hoop actuators",
            format!(
                "{} N/m, {} N s/m",
                p.actuator_stiffness_n_per_m, p.actuator_damping_ns_per_m
            ),
        ),
        pair(
            "axial springs",
            format!(
                "{} N/m, {} N s/m, rest {} m",
                p.axial_stiffness_n_per_m, p.axial_damping_ns_per_m, p.axial_rest_length_m
            ),
        ),
        pair("total mass", format!("{} kg", p.total_mass_kg)),
        pair("gravity", format!("{} m/s^2", p.gravity_mps2)),
        pair(
            "friction static / kinetic",
            format!(
                "{} / {} (stick below {} m/s)",
                p.static_friction, p.kinetic_friction, p.stick_speed_mps
            ),
        ),
        pair("start-up ramp", format!("{} s", p.ramp_s)),
        pair(
            "contact natural frequency",
            format!("{} Hz", p.contact_natural_frequency_hz),
        ),
        pair(
            "foot / bar radius",
            format!("{} m / {} m", p.foot_radius_m, p.bar_radius_m),
        ),
    ]
}

/// The body table: the body the parameters give and what the run did with it.
fn body_rows(run: &SimRun, p: &SimParams) -> Vec<(String, String)> {
    let contacts: usize = run
        .foot_contact
        .iter()
        .map(|c| c.iter().filter(|&&b| b).count())
        .sum();
    let samples: usize = run.foot_contact.iter().map(Vec::len).sum();
    let max_joint_error = run.joint_error_m.iter().copied().fold(0.0_f64, f64::max);
    vec![
        pair("feet (markers)", format!("{} (F1 = head)", p.n_segments)),
        pair(
            "rest segment / body length",
            format!(
                "{:.4} m / {:.3} m",
                p.rest_segment_length_m(),
                p.rest_body_length_m()
            ),
        ),
        pair("relaxed height", format!("{:.3} m", p.relaxed_height_m())),
        pair("bar length", format!("{:.4} m", p.bar_length_m())),
        pair(
            "eq. 6-7 peak strain",
            format!("{:.3}", p.predicted_peak_strain()),
        ),
        pair(
            "feet in contact",
            format!(
                "{:.1} % of foot samples",
                100.0 * contacts as f64 / samples.max(1) as f64
            ),
        ),
        pair(
            "largest pin-joint gap",
            format!("{:.2} mm", max_joint_error * 1e3),
        ),
        pair(
            "time steps / samples",
            format!("{} / {}", run.steps, run.time_s.len()),
        ),
    ]
}
