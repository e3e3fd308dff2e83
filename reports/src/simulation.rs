//! The simulation report (`simulate`): the trial report of the simulated feet (a simulation
//! is analyzed like a trial) plus the simulation's parameters, a body/feet summary, the
//! actuator lengths (eq. 7-1 commands against the lengths reached) and the centre of mass.

use serde::Serialize;

use crate::ReportError;
use crate::colour;
use crate::page::{self, Table};
use crate::plot::{self, Axes, Figure, Line};
use crate::trial::{TrialPage, TrialReport, ordered_colour, trial_page};

/// Everything the simulation report shows.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationReport {
    /// The analysis of the simulated feet, exactly as for a robot trial.
    pub trial: TrialReport,
    /// `SimParams` as `name: value with unit` pairs.
    pub parameters: Vec<(String, String)>,
    /// Body and feet summary (segments, mass, feet, contacts, ...) as pairs.
    pub body: Vec<(String, String)>,
    /// Times of the actuator samples, s.
    pub actuator_time_s: Vec<f64>,
    /// `actuator_length_m[actuator][sample]`: hoop actuator length reached, m.
    pub actuator_length_m: Vec<Vec<f64>>,
    /// `actuator_command_m[actuator][sample]`: rest length commanded by eq. 7-1, m
    /// (empty when not recorded).
    pub actuator_command_m: Vec<Vec<f64>>,
    /// Centre-of-mass x, m, at `actuator_time_s` (empty when not recorded).
    pub centre_of_mass_x_m: Vec<f64>,
}

#[derive(Debug, Clone, Serialize)]
struct SimSection {
    parameters: Table,
    body: Table,
    actuator_lengths: Figure,
    actuator_command: Figure,
    centre_of_mass: Figure,
}

#[derive(Debug, Clone, Serialize)]
struct SimulationPage {
    #[serde(flatten)]
    trial: TrialPage,
    sim: SimSection,
}

/// The simulation report as a self-contained HTML page.
pub fn simulation_html(report: &SimulationReport) -> Result<String, ReportError> {
    let trial = trial_page(&report.trial, "Simulation")?;
    let t = &report.actuator_time_s;
    let n = report.actuator_length_m.len();
    let lines: Vec<Line<'_>> = report
        .actuator_length_m
        .iter()
        .enumerate()
        .map(|(i, l)| Line::new(format!("actuator {}", i + 1), t, l, ordered_colour(i, n)))
        .collect();
    let actuator_lengths = plot::line_plot(
        "actuator-lengths",
        "Hoop actuator lengths reached, one line per actuator (head first, dark to light).",
        Axes {
            x: "time (s)",
            y: "actuator length (m)",
        },
        &lines,
    )?;
    let actuator_command = match (
        report.actuator_command_m.first(),
        report.actuator_length_m.first(),
    ) {
        (Some(cmd), Some(len)) => plot::line_plot(
            "actuator-command",
            "Actuator 1: rest length commanded by eq. 7-1 against the length reached (dashed).",
            Axes {
                x: "time (s)",
                y: "actuator length (m)",
            },
            &[
                Line::new("commanded (eq. 7-1)", t, cmd, colour::category(0)),
                Line::measured("reached", t, len),
            ],
        )?,
        _ => Figure::note(
            "actuator-command",
            "Actuator 1: commanded against reached length.",
            "No actuator commands recorded.",
        ),
    };
    let centre_of_mass = plot::line_plot(
        "centre-of-mass",
        "Centre-of-mass x over time.",
        Axes {
            x: "time (s)",
            y: "centre of mass x (m)",
        },
        &[Line::new(
            "centre of mass",
            t,
            &report.centre_of_mass_x_m,
            colour::category(0),
        )],
    )?;
    let page = SimulationPage {
        trial,
        sim: SimSection {
            parameters: Table::key_value(
                "sim-parameters",
                ["parameter", "value"],
                &report.parameters,
                "No parameters recorded.",
            ),
            body: Table::key_value(
                "sim-body",
                ["quantity", "value"],
                &report.body,
                "No body summary recorded.",
            ),
            actuator_lengths,
            actuator_command,
            centre_of_mass,
        },
    };
    page::render("simulation.html", &page)
}
