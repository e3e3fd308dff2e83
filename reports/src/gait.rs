//! The gait section of a trial's report and summary: the gait's numbers beside the design
//! and the model, per marker with their spreads, every cycle, the anchoring against the
//! commands, the cost of transport, and the gait diagram (Hildebrand style).

use std::fmt::Write as _;

use serde::Serialize;

use crate::ReportError;
use crate::format::num;
use crate::page::{Cell, Table};
use crate::plot::{self, Figure, GaitBars};

/// Mean, standard deviation and count of a measure.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Spread {
    /// Mean (NaN without values).
    pub mean: f64,
    /// Sample standard deviation (NaN with fewer than two).
    pub sd: f64,
    /// Number of values.
    pub n: usize,
}

impl Spread {
    /// `mean ± sd` with `digits` decimals after scaling by `scale`; `-` without values.
    fn text(&self, digits: usize, scale: f64, sep: &str) -> String {
        if self.n == 0 || !self.mean.is_finite() {
            return "-".into();
        }
        if self.sd.is_finite() {
            format!(
                "{}{sep}± {}",
                num(self.mean * scale, digits),
                num(self.sd * scale, digits)
            )
        } else {
            num(self.mean * scale, digits)
        }
    }
}

/// The measures of a set of cycles.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GaitMeasures {
    /// Stance time over cycle time.
    pub duty_factor: Spread,
    /// Cycle time, s.
    pub cycle_time_s: Spread,
    /// Stride length, m.
    pub stride_length_m: Spread,
    /// Backward slip during stance, m.
    pub stance_slip_m: Spread,
    /// Swing speed, m/s.
    pub swing_speed_mps: Spread,
    /// `1 - stride / model stride`.
    pub slip_ratio: Spread,
}

/// One marker's gait.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MarkerGait {
    /// Marker name.
    pub marker: String,
    /// Stance threshold, m/s.
    pub threshold_mps: f64,
    /// Complete cycles.
    pub complete_cycles: usize,
    /// Partial pieces left out.
    pub partial_cycles: usize,
    /// Its cycles' measures.
    pub measures: GaitMeasures,
    /// Share of frames where stance by speed agrees with contact by height.
    pub contact_agreement: f64,
}

/// One complete cycle.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GaitCycle {
    /// Marker name.
    pub marker: String,
    /// Cycle number within the marker, from 0.
    pub cycle: usize,
    /// Stance onset, s.
    pub start_s: f64,
    /// Cycle time, s.
    pub cycle_time_s: f64,
    /// Duty factor.
    pub duty_factor: f64,
    /// Stride, m.
    pub stride_length_m: f64,
    /// Backward slip in stance, m.
    pub stance_slip_m: f64,
    /// Swing speed, m/s.
    pub swing_speed_mps: f64,
    /// `1 - stride / model stride`.
    pub slip_ratio: f64,
}

/// The body wave and what the design says it should be.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GaitWave {
    /// Lag of stance onsets between neighbouring markers, s.
    pub lag_s: Spread,
    /// Wave speed, m/s.
    pub wave_speed_mps: Spread,
    /// Wavelength, m.
    pub wavelength_m: Spread,
    /// Marker spacings per wavelength.
    pub markers_per_wave: Spread,
    /// `head to tail`, `tail to head`, `mixed`, `none`.
    pub direction: String,
    /// The design's cycle time (60 / rpm), s.
    pub design_cycle_time_s: f64,
    /// The design's lag, s.
    pub design_lag_s: f64,
    /// V_wave of eq. 3-5, m/s.
    pub design_wave_speed_mps: f64,
    /// `rest_length / n_waves`, m.
    pub design_wavelength_m: f64,
    /// The design's markers per wave.
    pub design_markers_per_wave: f64,
}

/// The anchoring of one marker against its actuator's command.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MarkerCommand {
    /// Marker name.
    pub marker: String,
    /// Actuator, 0 = head.
    pub actuator: usize,
    /// Phase of the command, degrees.
    pub command_phase_deg: f64,
    /// Phase of the anchoring, degrees.
    pub realised_phase_deg: f64,
    /// Command minus anchoring, degrees.
    pub lag_deg: f64,
    /// The lag in time, s.
    pub delay_s: f64,
}

/// Commanded against realised.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GaitCommands {
    /// The frequency both are compared at, Hz.
    pub frequency_hz: f64,
    /// Per marker.
    pub markers: Vec<MarkerCommand>,
    /// Lag over the markers, degrees.
    pub lag_deg: Spread,
    /// Delay over the markers, s.
    pub delay_s: Spread,
}

/// Power and the cost of transport.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GaitTransport {
    /// Mean power, W.
    pub mean_power_w: f64,
    /// Mass, kg.
    pub mass_kg: Option<f64>,
    /// Mean forward speed, m/s.
    pub mean_speed_mps: f64,
    /// `P / (m g v)`.
    pub cost_of_transport: Option<f64>,
}

/// Everything the gait section shows.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GaitSummary {
    /// How stance and swing were told apart, in one sentence.
    pub settings: String,
    /// Complete cycles, all markers.
    pub complete_cycles: usize,
    /// Partial pieces left out, all markers.
    pub partial_cycles: usize,
    /// The measures over all markers' cycles.
    pub overall: GaitMeasures,
    /// Stride of the lossless model (eq. 2-1), m.
    pub predicted_stride_m: f64,
    /// `(variant, Q_slip)` of the converged fits, for the slip ratio to be read beside.
    pub fitted_q_slip: Vec<(String, f64)>,
    /// The body wave.
    pub wave: GaitWave,
    /// Share of frames where stance by speed agrees with contact by height.
    pub contact_agreement: f64,
    /// Per marker, head first.
    pub markers: Vec<MarkerGait>,
    /// Every complete cycle.
    pub cycles: Vec<GaitCycle>,
    /// Commanded against realised, when the trial has commands.
    pub commands: Option<GaitCommands>,
    /// Cost of transport, when the trial has power.
    pub transport: Option<GaitTransport>,
}

/// The gait section of `trial.html`.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct GaitPage {
    pub settings: String,
    pub facts: Table,
    pub diagram: Figure,
    pub markers: Table,
    pub cycles: Table,
    pub n_cycles: usize,
    pub commands: Option<Table>,
    pub transport: Option<Table>,
}

/// The rows of the facts table: measure, measured, design or model.
pub fn gait_fact_rows(g: &GaitSummary, sep: &str) -> Vec<[String; 3]> {
    let o = &g.overall;
    let w = &g.wave;
    let q_slip = if g.fitted_q_slip.is_empty() {
        String::new()
    } else {
        format!(
            "fitted Q_slip: {}",
            g.fitted_q_slip
                .iter()
                .map(|(v, q)| format!("{v} {}", num(*q, 3)))
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    let row = |a: &str, b: String, c: String| [a.to_owned(), b, c];
    vec![
        row(
            "complete cycles (all markers)",
            format!(
                "{} ({} partial left out)",
                g.complete_cycles, g.partial_cycles
            ),
            String::new(),
        ),
        row(
            "duty factor",
            o.duty_factor.text(3, 1.0, sep),
            String::new(),
        ),
        row(
            "cycle time (s)",
            o.cycle_time_s.text(3, 1.0, sep),
            format!("design 60 / rpm: {}", num(w.design_cycle_time_s, 3)),
        ),
        row(
            "stride length (mm)",
            o.stride_length_m.text(2, 1e3, sep),
            format!(
                "lossless model (eq. 2-1): {}",
                num(g.predicted_stride_m * 1e3, 2)
            ),
        ),
        row(
            "backward slip in stance (mm)",
            o.stance_slip_m.text(2, 1e3, sep),
            String::new(),
        ),
        row(
            "swing speed (mm/s)",
            o.swing_speed_mps.text(1, 1e3, sep),
            String::new(),
        ),
        row(
            "slip ratio, 1 - stride / model stride",
            o.slip_ratio.text(3, 1.0, sep),
            q_slip,
        ),
        row(
            "stance onset lag, neighbours (s)",
            w.lag_s.text(3, 1.0, sep),
            format!("design: {}", num(w.design_lag_s, 3)),
        ),
        row(
            "wave speed (m/s)",
            w.wave_speed_mps.text(4, 1.0, sep),
            format!("V_wave (eq. 3-5): {}", num(w.design_wave_speed_mps, 4)),
        ),
        row(
            "wavelength (m)",
            w.wavelength_m.text(3, 1.0, sep),
            format!(
                "design rest length / n_waves: {}",
                num(w.design_wavelength_m, 3)
            ),
        ),
        row(
            "markers per wave",
            w.markers_per_wave.text(2, 1.0, sep),
            format!("design: {}", num(w.design_markers_per_wave, 2)),
        ),
        row(
            "wave direction",
            w.direction.clone(),
            "design: head to tail".into(),
        ),
        row(
            "stance by speed = contact by height",
            format!("{} % of frames", num(g.contact_agreement * 100.0, 1)),
            String::new(),
        ),
    ]
}

/// The headers and rows of the per-marker table.
fn marker_rows(g: &GaitSummary, sep: &str) -> (Vec<&'static str>, Vec<Vec<String>>) {
    let headers = vec![
        "marker",
        "threshold (mm/s)",
        "cycles (partial)",
        "duty factor",
        "cycle time (s)",
        "stride (mm)",
        "slip (mm)",
        "swing speed (mm/s)",
        "agrees with contact (%)",
    ];
    let rows = g
        .markers
        .iter()
        .map(|m| {
            let s = &m.measures;
            vec![
                m.marker.clone(),
                num(m.threshold_mps * 1e3, 1),
                format!("{} ({})", m.complete_cycles, m.partial_cycles),
                s.duty_factor.text(3, 1.0, sep),
                s.cycle_time_s.text(3, 1.0, sep),
                s.stride_length_m.text(2, 1e3, sep),
                s.stance_slip_m.text(2, 1e3, sep),
                s.swing_speed_mps.text(1, 1e3, sep),
                num(m.contact_agreement * 100.0, 1),
            ]
        })
        .collect();
    (headers, rows)
}

/// A table of `rows` under `headers`: the first column text, the others numbers.
fn table(id: &str, headers: &[&str], rows: Vec<Vec<String>>, empty: &str) -> Table {
    let mut t = Table::new(id, headers, empty);
    t.rows = rows
        .into_iter()
        .map(|r| {
            r.into_iter()
                .enumerate()
                .map(|(i, c)| if i == 0 { Cell::text(c) } else { Cell::num(c) })
                .collect()
        })
        .collect();
    t
}

/// The section's view model: the tables, and the diagram of `bars`.
pub(crate) fn gait_page(g: &GaitSummary, bars: &GaitBars) -> Result<GaitPage, ReportError> {
    let mut facts = Table::new(
        "gait",
        &["measure", "mean ± sd over cycles", "design or model"],
        "",
    );
    for [a, b, c] in gait_fact_rows(g, " ") {
        facts
            .rows
            .push(vec![Cell::text(a), Cell::num(b), Cell::text(c)]);
    }
    let (headers, rows) = marker_rows(g, "\n");
    let markers = table("gait-markers", &headers, rows, "No markers.");
    let cycles = table(
        "gait-cycles",
        &[
            "marker",
            "cycle",
            "start (s)",
            "cycle time (s)",
            "duty factor",
            "stride (mm)",
            "slip (mm)",
            "swing speed (mm/s)",
            "slip ratio",
        ],
        g.cycles
            .iter()
            .map(|c| {
                vec![
                    c.marker.clone(),
                    c.cycle.to_string(),
                    num(c.start_s, 3),
                    num(c.cycle_time_s, 3),
                    num(c.duty_factor, 3),
                    num(c.stride_length_m * 1e3, 2),
                    num(c.stance_slip_m * 1e3, 2),
                    num(c.swing_speed_mps * 1e3, 1),
                    num(c.slip_ratio, 3),
                ]
            })
            .collect(),
        "No complete cycle.",
    );
    let diagram = plot::gait_diagram(
        "gait-diagram",
        "Gait diagram (Hildebrand style): a bar for each stance (anchored: forward speed \
         below the stance threshold) of each marker over time, head at the top; white is \
         swing. A wave running from head to tail shows as bars shifting later down the body.",
        bars,
    )?;
    Ok(GaitPage {
        settings: g.settings.clone(),
        facts,
        diagram,
        markers,
        cycles,
        n_cycles: g.cycles.len(),
        commands: g.commands.as_ref().map(commands_table),
        transport: g.transport.as_ref().map(transport_table),
    })
}

/// Commanded against realised: one row per marker, the spread in the footer.
fn commands_table(c: &GaitCommands) -> Table {
    let mut t = table(
        "gait-commands",
        &[
            "marker",
            "actuator",
            "command phase (°)",
            "anchoring phase (°)",
            "lag (°)",
            "delay (s)",
        ],
        c.markers
            .iter()
            .map(|m| {
                vec![
                    m.marker.clone(),
                    m.actuator.to_string(),
                    num(m.command_phase_deg, 1),
                    num(m.realised_phase_deg, 1),
                    num(m.lag_deg, 1),
                    num(m.delay_s, 3),
                ]
            })
            .collect(),
        "No marker has a command.",
    );
    t.foot = vec![vec![
        Cell::text("mean ± sd"),
        Cell::num(format!("{} markers", c.lag_deg.n)),
        Cell::num(""),
        Cell::num(""),
        Cell::num(c.lag_deg.text(1, 1.0, " ")),
        Cell::num(c.delay_s.text(3, 1.0, " ")),
    ]];
    t
}

/// Power and cost of transport as key-value rows.
fn transport_table(t: &GaitTransport) -> Table {
    Table::key_value(
        "gait-transport",
        ["measure", "value"],
        &transport_rows(t),
        "",
    )
}

/// Mean power, mass, speed and the cost of transport.
fn transport_rows(t: &GaitTransport) -> Vec<(String, String)> {
    vec![
        ("mean power".into(), format!("{} W", num(t.mean_power_w, 3))),
        (
            "mass (robot.mass_kg)".into(),
            t.mass_kg
                .map_or("not given".into(), |m| format!("{} kg", num(m, 3))),
        ),
        (
            "mean forward speed".into(),
            format!("{} m/s", num(t.mean_speed_mps, 4)),
        ),
        (
            "cost of transport, P / (m g v)".into(),
            t.cost_of_transport
                .map_or("- (needs robot.mass_kg)".into(), |c| num(c, 2)),
        ),
    ]
}

/// The `## Gait` section of `summary.md`: the facts, the per-marker table, the commands and
/// the cost of transport (every cycle is in `cycles.parquet` and `derived.json`).
pub fn gait_markdown(g: &GaitSummary) -> String {
    let mut out = String::from("## Gait\n\n");
    let _ = writeln!(out, "{}\n", g.settings);
    out.push_str("| measure | mean ± sd over cycles | design or model |\n|---|---|---|\n");
    for [a, b, c] in gait_fact_rows(g, " ") {
        let _ = writeln!(out, "| {a} | {b} | {c} |");
    }
    let (headers, rows) = marker_rows(g, " ");
    let _ = writeln!(out, "\n| {} |", headers.join(" | "));
    let _ = writeln!(out, "|{}", "---|".repeat(headers.len()));
    for r in rows {
        let _ = writeln!(out, "| {} |", r.join(" | "));
    }
    if let Some(c) = &g.commands {
        let _ = writeln!(
            out,
            "\nAnchoring against the actuator commands at {} Hz: lag {} °, delay {} s \
             ({} markers).",
            num(c.frequency_hz, 3),
            c.lag_deg.text(1, 1.0, " "),
            c.delay_s.text(3, 1.0, " "),
            c.lag_deg.n
        );
    }
    if let Some(t) = &g.transport {
        out.push('\n');
        for (k, v) in transport_rows(t) {
            let _ = writeln!(out, "- {k}: {v}");
        }
    }
    out.push('\n');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    // Guards the spread's text: `mean ± sd`, the mean alone with one value, `-` with none.
    #[test]
    fn spread_text() {
        let s = Spread {
            mean: 0.6,
            sd: 0.01,
            n: 5,
        };
        assert_eq!(s.text(3, 1.0, " "), "0.600 ± 0.010");
        assert_eq!(s.text(1, 1e3, "\n"), "600.0\n± 10.0");
        let one = Spread {
            sd: f64::NAN,
            n: 1,
            ..s
        };
        assert_eq!(one.text(3, 1.0, " "), "0.600");
        assert_eq!(Spread::default().text(3, 1.0, " "), "-");
    }
}
