//! Stage 2b, gait: the derived series and the sidecar's `[gait]` table handed to the pure
//! gait stage ([`peristalsis_models::gait`]: stance and swing, cycles, body wave, slip
//! ratio, commanded against realised), and its outputs: the `gait` record of
//! `derived.json`, `cycles.parquet`, and what the report and the batch summary show.

use std::collections::BTreeMap;

use peristalsis_ingest::{LoadedTrial, TrialSignals};
use peristalsis_models::derive::Derived;
use peristalsis_models::gait::{
    self, CommandSeries, Gait, GaitInput, GaitMeasures, GaitOptions, Phase, PowerSeries, Stat,
    WaveDesign,
};
use polars::prelude::*;
use serde_json::{Value, json};

use crate::error::PipelineError;
use crate::trial::Analysis;

/// The gait settings of the sidecar's `[gait]` table.
pub fn gait_options(trial: &LoadedTrial) -> GaitOptions {
    let g = &trial.meta.gait;
    GaitOptions {
        stance_speed_fraction: g.stance_speed_fraction,
        stance_speed_mps: g.stance_speed_mps,
        min_phase_s: g.min_phase_s,
    }
}

/// The actuator under each marker: `marker_actuators`, else marker k at actuator k.
fn marker_actuators(trial: &LoadedTrial, n_markers: usize) -> Vec<usize> {
    trial
        .meta
        .marker_actuators
        .clone()
        .unwrap_or_else(|| (0..n_markers).collect())
}

/// The design's wave of the sidecar's `[robot]` table, with the markers' actuator steps.
fn wave_design(trial: &LoadedTrial, actuators: &[usize]) -> WaveDesign {
    let r = &trial.meta.robot;
    let steps: Vec<usize> = actuators
        .windows(2)
        .map(|w| w[1].saturating_sub(w[0]).max(1))
        .collect();
    WaveDesign::new(
        r.rest_length_m,
        r.n_actuators,
        r.n_waves,
        r.motor_rpm,
        &steps,
    )
}

/// The commands and power of the trial's signal topics, as the gait stage reads them.
fn signal_series(signals: Option<&TrialSignals>) -> (Option<CommandSeries>, Option<PowerSeries>) {
    let Some(s) = signals else {
        return (None, None);
    };
    let commands = s.command.as_ref().map(|c| CommandSeries {
        time_s: c.time_s.clone(),
        values: c.values.clone(),
    });
    let power = s.power.as_ref().and_then(|p| {
        Some(PowerSeries {
            time_s: p.time_s.clone(),
            power_w: p.values.first()?.clone(),
        })
    });
    (commands, power)
}

/// Runs the gait stage on a derived trial; an error names the trial's source.
pub fn gait_trial(trial: &LoadedTrial, derived: &Derived) -> Result<Gait, PipelineError> {
    let actuators = marker_actuators(trial, derived.markers.len());
    let (commands, power) = signal_series(trial.signals.as_deref());
    let input = GaitInput {
        time_s: &derived.time_s,
        x_m: &derived.x_m,
        velocity_mps: &derived.marker_velocity_mps,
        contact: &derived.contact,
        segment_rest_length_m: &derived.segment_rest_length_m,
        actuators: &actuators,
        edge_samples: derived.savgol_window_samples / 2,
        cycle_frequency_hz: derived.cycle.frequency_hz,
        predicted_stride_m: derived.speed.predicted_stride_m,
        mean_speed_mps: derived.speed.mean_speed_mps,
        design: wave_design(trial, &actuators),
        commands: commands.as_ref(),
        power: power.as_ref(),
        mass_kg: trial.meta.robot.mass_kg,
    };
    let mut gait =
        gait::measure_gait(&input, &gait_options(trial)).map_err(|e| PipelineError::Analysis {
            path: trial.source.clone(),
            message: e.to_string(),
        })?;
    if trial.signals.is_none() && !trial.meta.gait.topics().is_empty() && !is_mcap(trial) {
        gait.warnings.push(
            "gait: `gait.command_topic` / `gait.power_topic` name MCAP topics; this trial is \
             not an MCAP recording, so there are no commands or power"
                .into(),
        );
    }
    if trial.signals.as_ref().is_some_and(|s| s.power.is_some())
        && trial.meta.robot.mass_kg.is_none()
    {
        gait.warnings.push(
            "gait: the trial has power but the sidecar no `robot.mass_kg`: no cost of transport"
                .into(),
        );
    }
    Ok(gait)
}

fn is_mcap(trial: &LoadedTrial) -> bool {
    matches!(trial.format, peristalsis_ingest::SourceFormat::Mcap(_))
}

/// A number, `null` where it is not finite.
fn num(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// `{mean, sd, n}`.
pub fn stat_json(s: &Stat) -> Value {
    json!({ "mean": num(s.mean), "sd": num(s.sd), "n": s.n })
}

/// `{mean, sd, n}` of each measure, under its name.
fn measures_json(m: &GaitMeasures) -> serde_json::Map<String, Value> {
    let mut out = serde_json::Map::new();
    for (name, s) in measure_stats(m) {
        out.insert(name.into(), stat_json(&s));
    }
    out
}

/// The measures by their names in `derived.json` (and in the batch columns).
pub fn measure_stats(m: &GaitMeasures) -> [(&'static str, Stat); 6] {
    [
        ("duty_factor", m.duty_factor),
        ("stride_length_m", m.stride_length_m),
        ("cycle_time_s", m.cycle_time_s),
        ("stance_slip_m", m.stance_slip_m),
        ("swing_speed_mps", m.swing_speed_mps),
        ("slip_ratio", m.slip_ratio),
    ]
}

impl Analysis {
    /// The `gait` record of `derived.json` (layout: docs/formats/outputs.md).
    pub fn gait_json(&self) -> Value {
        let g = &self.gait;
        let d = &self.derived;
        let w = &g.wave;
        let name = |m: usize| d.markers.get(m).cloned().unwrap_or_default();
        let mut record = serde_json::Map::new();
        record.insert(
            "settings".into(),
            json!({
                "stance_speed_fraction": g.options.stance_speed_fraction,
                "stance_speed_mps": g.options.stance_speed_mps,
                "swing_speed_quantile": gait::phases::SWING_SPEED_QUANTILE,
                "min_phase_s": g.options.min_phase_s,
                "stance_core_trim": gait::cycles::STANCE_CORE_TRIM,
            }),
        );
        record.insert("complete_cycles".into(), json!(g.cycles.len()));
        record.insert("partial_cycles".into(), json!(g.partial_cycles));
        record.extend(measures_json(&g.overall));
        record.insert("predicted_stride_m".into(), num(g.predicted_stride_m));
        record.insert("fitted_q".into(), self.fitted_q_json());
        record.insert("lag_s".into(), stat_json(&w.lag_s));
        record.insert("wave_speed_mps".into(), stat_json(&w.wave_speed_mps));
        record.insert("wavelength_m".into(), stat_json(&w.wavelength_m));
        record.insert("markers_per_wave".into(), stat_json(&w.markers_per_wave));
        record.insert("wave_direction".into(), json!(w.direction));
        record.insert("unresolved_lags".into(), json!(w.unresolved_lags));
        record.insert(
            "design".into(),
            json!({
                "cycle_time_s": num(w.design.cycle_time_s),
                "wave_speed_mps": num(w.design.wave_speed_mps),
                "wavelength_m": num(w.design.wavelength_m),
                "markers_per_wave": num(w.design.markers_per_wave),
                "lag_s": num(w.design.lag_s),
                "direction": w.design.direction,
                "n_waves": self.trial.meta.robot.n_waves,
                "motor_rpm": self.trial.meta.robot.motor_rpm,
            }),
        );
        record.insert("contact_agreement".into(), num(g.contact_agreement));
        record.insert(
            "per_marker".into(),
            g.per_marker
                .iter()
                .map(|m| {
                    let mut row = serde_json::Map::new();
                    row.insert("marker".into(), json!(name(m.marker)));
                    row.insert("stance_threshold_mps".into(), num(m.stance_threshold_mps));
                    row.insert("stance_fraction".into(), num(m.stance_fraction));
                    row.insert(
                        "contact_fraction".into(),
                        num(d
                            .contact_fraction
                            .get(m.marker)
                            .copied()
                            .unwrap_or(f64::NAN)),
                    );
                    row.insert("contact_agreement".into(), num(m.contact_agreement));
                    row.insert("complete_cycles".into(), json!(m.complete_cycles));
                    row.insert("partial_cycles".into(), json!(m.partial_cycles));
                    row.extend(measures_json(&m.measures));
                    Value::Object(row)
                })
                .collect(),
        );
        record.insert(
            "cycles".into(),
            g.cycles
                .iter()
                .map(|c| {
                    json!({
                        "marker": name(c.marker),
                        "cycle": c.index,
                        "start_s": num(c.start_s),
                        "swing_start_s": num(c.swing_start_s),
                        "end_s": num(c.end_s),
                        "cycle_time_s": num(c.cycle_time_s),
                        "stance_time_s": num(c.stance_time_s),
                        "swing_time_s": num(c.swing_time_s),
                        "duty_factor": num(c.duty_factor),
                        "stride_length_m": num(c.stride_length_m),
                        "stance_slip_m": num(c.stance_slip_m),
                        "swing_speed_mps": num(c.swing_speed_mps),
                        "slip_ratio": num(c.slip_ratio),
                    })
                })
                .collect(),
        );
        record.insert(
            "commands".into(),
            g.commands.as_ref().map_or(Value::Null, |c| {
                json!({
                    "frequency_hz": num(c.frequency_hz),
                    "lag_deg": stat_json(&degrees(&c.lag_rad)),
                    "delay_s": stat_json(&c.delay_s),
                    "per_marker": c.markers.iter().map(|m| json!({
                        "marker": name(m.marker),
                        "actuator": m.actuator,
                        "command_phase_deg": num(m.command_phase_rad.to_degrees()),
                        "realised_phase_deg": num(m.realised_phase_rad.to_degrees()),
                        "lag_deg": num(m.lag_rad.to_degrees()),
                        "delay_s": num(m.delay_s),
                    })).collect::<Vec<_>>(),
                })
            }),
        );
        record.insert(
            "transport".into(),
            g.transport.as_ref().map_or(Value::Null, |t| {
                json!({
                    "mean_power_w": num(t.mean_power_w),
                    "samples": t.samples,
                    "mass_kg": t.mass_kg,
                    "mean_speed_mps": num(t.mean_speed_mps),
                    "cost_of_transport": t.cost_of_transport.map(num),
                })
            }),
        );
        record.insert("warnings".into(), json!(g.warnings));
        Value::Object(record)
    }

    /// The fitted `Q_strain` and `Q_slip` of every converged variant, for the slip ratio
    /// to be read beside.
    fn fitted_q_json(&self) -> Value {
        let mut out = serde_json::Map::new();
        for f in self.fits.iter().filter(|f| f.converged()) {
            out.insert(
                f.variant.name().into(),
                json!({ "q_strain": num(f.params.q_strain), "q_slip": num(f.params.q_slip) }),
            );
        }
        Value::Object(out)
    }
}

/// The trial-level gait columns of the batch summary and the comparison, from a
/// `derived.json` `gait` record (so a folder read back gives the same numbers): `{mean,
/// sd}` of each measure as `gait_<measure>_mean` / `_sd`, the counts, the agreement with
/// contact and the cost of transport ([`GAIT_COLUMNS`]); null where the record has none.
pub fn gait_columns_from_json(record: &Value) -> BTreeMap<String, Option<f64>> {
    let mut out = BTreeMap::new();
    for name in GAIT_COLUMNS {
        let key = name.trim_start_matches("gait_");
        let value = if let Some(measure) = key.strip_suffix("_mean") {
            record[measure]["mean"].as_f64()
        } else if let Some(measure) = key.strip_suffix("_sd") {
            record[measure]["sd"].as_f64()
        } else if key == "cost_of_transport" {
            record["transport"]["cost_of_transport"].as_f64()
        } else {
            record[key].as_f64()
        };
        out.insert(name.to_owned(), value.filter(|v| v.is_finite()));
    }
    out
}

/// The [`GAIT_COLUMNS`] of a table with one row per map (a trial's or a run's gait
/// columns), null where a row has no value.
pub fn gait_frame_columns(rows: &[&BTreeMap<String, Option<f64>>]) -> Vec<Column> {
    GAIT_COLUMNS
        .iter()
        .map(|&name| {
            Column::new(
                name.into(),
                rows.iter()
                    .map(|r| r.get(name).copied().flatten())
                    .collect::<Vec<_>>(),
            )
        })
        .collect()
}

/// The batch summary's gait columns, in order.
pub const GAIT_COLUMNS: [&str; 22] = [
    "gait_duty_factor_mean",
    "gait_duty_factor_sd",
    "gait_stride_length_m_mean",
    "gait_stride_length_m_sd",
    "gait_cycle_time_s_mean",
    "gait_cycle_time_s_sd",
    "gait_stance_slip_m_mean",
    "gait_stance_slip_m_sd",
    "gait_swing_speed_mps_mean",
    "gait_swing_speed_mps_sd",
    "gait_slip_ratio_mean",
    "gait_slip_ratio_sd",
    "gait_wave_speed_mps_mean",
    "gait_wave_speed_mps_sd",
    "gait_wavelength_m_mean",
    "gait_wavelength_m_sd",
    "gait_markers_per_wave_mean",
    "gait_markers_per_wave_sd",
    "gait_complete_cycles",
    "gait_partial_cycles",
    "gait_contact_agreement",
    "gait_cost_of_transport",
];

/// A statistic of radians in degrees.
fn degrees(s: &Stat) -> Stat {
    Stat {
        mean: s.mean.to_degrees(),
        sd: s.sd.to_degrees(),
        n: s.n,
    }
}

/// `cycles.parquet`: one row per marker and complete cycle (columns in
/// docs/formats/outputs.md).
pub fn cycles_frame(a: &Analysis) -> PolarsResult<DataFrame> {
    let g = &a.gait;
    let n = g.cycles.len();
    let opt = |v: f64| v.is_finite().then_some(v);
    let col = |name: &str, f: fn(&gait::Cycle) -> f64| {
        Column::new(
            name.into(),
            g.cycles.iter().map(|c| opt(f(c))).collect::<Vec<_>>(),
        )
    };
    DataFrame::new(
        n,
        vec![
            Column::new("trial".into(), vec![a.trial_id(); n]),
            Column::new(
                "marker".into(),
                g.cycles
                    .iter()
                    .map(|c| a.derived.markers[c.marker].as_str())
                    .collect::<Vec<_>>(),
            ),
            Column::new(
                "cycle".into(),
                g.cycles.iter().map(|c| c.index as u32).collect::<Vec<_>>(),
            ),
            col("start_s", |c| c.start_s),
            col("swing_start_s", |c| c.swing_start_s),
            col("end_s", |c| c.end_s),
            col("cycle_time_s", |c| c.cycle_time_s),
            col("stance_time_s", |c| c.stance_time_s),
            col("swing_time_s", |c| c.swing_time_s),
            col("duty_factor", |c| c.duty_factor),
            col("stride_length_m", |c| c.stride_length_m),
            col("stance_slip_m", |c| c.stance_slip_m),
            col("swing_speed_mps", |c| c.swing_speed_mps),
            col("slip_ratio", |c| c.slip_ratio),
        ],
    )
}

/// The phase of marker `m` at frame `f`, as `derived.parquet`'s `phase` column writes it.
pub fn phase_name(a: &Analysis, m: usize, f: usize) -> Option<&'static str> {
    a.gait
        .phases
        .get(m)
        .and_then(|p| p.get(f))
        .filter(|p| **p != Phase::Unknown)
        .map(|p| p.name())
}

/// A statistic as the report shows it.
fn spread(s: &Stat) -> peristalsis_reports::gait::Spread {
    peristalsis_reports::gait::Spread {
        mean: s.mean,
        sd: s.sd,
        n: s.n,
    }
}

/// The measures as the report shows them.
fn report_measures(m: &GaitMeasures) -> peristalsis_reports::gait::GaitMeasures {
    peristalsis_reports::gait::GaitMeasures {
        duty_factor: spread(&m.duty_factor),
        cycle_time_s: spread(&m.cycle_time_s),
        stride_length_m: spread(&m.stride_length_m),
        stance_slip_m: spread(&m.stance_slip_m),
        swing_speed_mps: spread(&m.swing_speed_mps),
        slip_ratio: spread(&m.slip_ratio),
    }
}

/// How the threshold was set, in one sentence.
fn settings_sentence(o: &GaitOptions) -> String {
    let threshold = match o.stance_speed_mps {
        Some(v) => format!(
            "its forward ground speed is below {:.1} mm/s (`gait.stance_speed_mps`)",
            v * 1e3
        ),
        None => format!(
            "its forward ground speed is below {} of its swing speed (the {:.0}th percentile of \
             its forward velocity; `gait.stance_speed_fraction`)",
            o.stance_speed_fraction,
            100.0 * gait::phases::SWING_SPEED_QUANTILE
        ),
    };
    format!(
        "A marker is anchored (in stance) while {threshold}; stance or swing phases shorter \
         than {} s (`gait.min_phase_s`) are flicker. A cycle runs from one stance onset to \
         the next; cycles cut by the ends of the trial or by gaps are left out and counted. \
         Definitions: docs/science/gait.md.",
        o.min_phase_s
    )
}

impl Analysis {
    /// The gait section of the summary and the report.
    pub fn gait_summary(&self) -> peristalsis_reports::GaitSummary {
        use peristalsis_reports::gait as rg;
        let g = &self.gait;
        let d = &self.derived;
        let w = &g.wave;
        let name = |m: usize| d.markers.get(m).cloned().unwrap_or_default();
        let direction = match w.direction {
            gait::WaveDirection::HeadToTail => "head to tail",
            gait::WaveDirection::TailToHead => "tail to head",
            gait::WaveDirection::Mixed => "mixed",
            gait::WaveDirection::None => "none",
        };
        rg::GaitSummary {
            settings: settings_sentence(&g.options),
            complete_cycles: g.cycles.len(),
            partial_cycles: g.partial_cycles,
            overall: report_measures(&g.overall),
            predicted_stride_m: g.predicted_stride_m,
            fitted_q_slip: self
                .fits
                .iter()
                // The `strain` variant holds Q_slip at 0: not a fitted value.
                .filter(|f| f.converged() && f.variant != peristalsis_models::fit::Variant::Strain)
                .map(|f| (f.variant.name().to_owned(), f.params.q_slip))
                .collect(),
            wave: rg::GaitWave {
                lag_s: spread(&w.lag_s),
                wave_speed_mps: spread(&w.wave_speed_mps),
                wavelength_m: spread(&w.wavelength_m),
                markers_per_wave: spread(&w.markers_per_wave),
                direction: direction.into(),
                design_cycle_time_s: w.design.cycle_time_s,
                design_lag_s: w.design.lag_s,
                design_wave_speed_mps: w.design.wave_speed_mps,
                design_wavelength_m: w.design.wavelength_m,
                design_markers_per_wave: w.design.markers_per_wave,
            },
            contact_agreement: g.contact_agreement,
            markers: g
                .per_marker
                .iter()
                .map(|m| rg::MarkerGait {
                    marker: name(m.marker),
                    threshold_mps: m.stance_threshold_mps,
                    complete_cycles: m.complete_cycles,
                    partial_cycles: m.partial_cycles,
                    measures: report_measures(&m.measures),
                    contact_agreement: m.contact_agreement,
                })
                .collect(),
            cycles: g
                .cycles
                .iter()
                .map(|c| rg::GaitCycle {
                    marker: name(c.marker),
                    cycle: c.index,
                    start_s: c.start_s,
                    cycle_time_s: c.cycle_time_s,
                    duty_factor: c.duty_factor,
                    stride_length_m: c.stride_length_m,
                    stance_slip_m: c.stance_slip_m,
                    swing_speed_mps: c.swing_speed_mps,
                    slip_ratio: c.slip_ratio,
                })
                .collect(),
            commands: g.commands.as_ref().map(|c| rg::GaitCommands {
                frequency_hz: c.frequency_hz,
                markers: c
                    .markers
                    .iter()
                    .map(|m| rg::MarkerCommand {
                        marker: name(m.marker),
                        actuator: m.actuator,
                        command_phase_deg: m.command_phase_rad.to_degrees(),
                        realised_phase_deg: m.realised_phase_rad.to_degrees(),
                        lag_deg: m.lag_rad.to_degrees(),
                        delay_s: m.delay_s,
                    })
                    .collect(),
                lag_deg: spread(&degrees(&c.lag_rad)),
                delay_s: spread(&c.delay_s),
            }),
            transport: g.transport.map(|t| rg::GaitTransport {
                mean_power_w: t.mean_power_w,
                mass_kg: t.mass_kg,
                mean_speed_mps: t.mean_speed_mps,
                cost_of_transport: t.cost_of_transport,
            }),
        }
    }

    /// The stance and unknown intervals of every marker, for the gait diagram: each run of
    /// frames of one phase spans from half a frame before its first frame to half a frame
    /// after its last.
    pub fn gait_bars(&self) -> peristalsis_reports::GaitBars {
        let t = &self.derived.time_s;
        let n = t.len();
        let edge = |i: usize| -> f64 {
            match i {
                0 => t[0] - 0.5 * (t.get(1).copied().unwrap_or(t[0]) - t[0]),
                i if i >= n => t[n - 1] + 0.5 * (t[n - 1] - t[n.saturating_sub(2)]),
                i => 0.5 * (t[i - 1] + t[i]),
            }
        };
        let intervals = |phases: &[Phase], want: Phase| -> Vec<(f64, f64)> {
            let mut out = Vec::new();
            let mut i = 0;
            while i < phases.len() {
                if phases[i] != want {
                    i += 1;
                    continue;
                }
                let start = i;
                while i < phases.len() && phases[i] == want {
                    i += 1;
                }
                out.push((edge(start), edge(i)));
            }
            out
        };
        let phases = &self.gait.phases;
        peristalsis_reports::GaitBars {
            markers: self.derived.markers.clone(),
            stance_s: phases.iter().map(|p| intervals(p, Phase::Stance)).collect(),
            unknown_s: phases
                .iter()
                .map(|p| intervals(p, Phase::Unknown))
                .collect(),
            time_range_s: if n > 0 {
                (edge(0), edge(n))
            } else {
                (f64::NAN, f64::NAN)
            },
        }
    }
}
