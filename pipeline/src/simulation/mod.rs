//! `peristalsis simulate`: runs the 2-D dynamic simulation of ch. 7 ([`peristalsis_models::sim`])
//! and analyzes its feet exactly like a robot trial.
//!
//! The feet (lower nodes) are the markers `F1` (head) to `F<n>`, marker `i` at actuator `i`.
//! The analyzed window starts after a settling time (default: the start-up ramp plus two cam
//! cycles, as in ch. 10.1 and `models/tests/it/sim.rs`, shortened so that 1.5 cam cycles
//! remain), so derive and fit see the steady gait only; `sim.parquet` and the recording hold
//! the whole run. The cycle frequency is the exact cam speed (`trust_sidecar_rpm`): the
//! spectrum of a window of one or two cycles cannot resolve it.
//!
//! The trial metadata comes from the simulation's geometry ([`trial_meta`]): `n_actuators` =
//! segments, `n_waves`, motor rpm = the cam speed (`60 n_waves / body_wave_period_s`), rest
//! length = undeformed body, segment rest length = undeformed segment (eq. 6-6), and an outer
//! diameter of `relaxed height / pi`, so that the eq. 6-7 circumference is the mesh's relaxed
//! height as in [`SimParams::robot_geometry`].

use rrd::log_simulation;

pub mod rrd;

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use peristalsis_ingest::mcap_io::SignalTrack;
use peristalsis_ingest::{LoadedTrial, RobotMeta, SourceFormat, Tracks, TrialMeta, TrialSignals};
use peristalsis_models::sim::summary::SimSummary;
use peristalsis_models::sim::{self, SimError, SimParams, SimRun};
use polars::prelude::*;
use serde_json::{Value, json};

use crate::error::PipelineError;
use crate::output;
use crate::trial::{self as analyze, Analysis, AnalyzeOptions};

pub mod report;

pub use report::{SimReportParts, simulation_report_parts};

/// Highest rate at which the body is logged to the recording, Hz (the video frame rate of
/// the thesis' trials); faster simulation outputs are subsampled.
pub const RECORDING_RATE_HZ: f64 = 100.0;

/// A finished `simulate`: the run, its analysis and where it went.
#[derive(Debug, Clone)]
pub struct SimulationOutcome {
    /// The simulation.
    pub run: SimRun,
    /// Summary over whole cam cycles from `settle_s` (None if the window is too short).
    pub summary: Option<SimSummary>,
    /// Start of the analyzed window, s.
    pub settle_s: f64,
    /// The analysis of the feet.
    pub analysis: Analysis,
    /// The rigid no-slip body with the same parameters, measured over the same window.
    pub rigid: RigidReference,
    /// That body's run (feet, for fits).
    pub rigid_run: sim::KinematicRun,
    /// The result folder.
    pub dir: PathBuf,
}

/// The rigid no-slip reference of a simulation ([`sim::rigid_kinematics`]): the same
/// segments as rigid eq. 6-4 rhombi at exactly the eq. 7-1 hoop, standing on their tallest
/// feet. NaN where a measure is undefined (a window shorter than a cam cycle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidReference {
    /// Speed of the feet over whole cam cycles from the window's start, body lengths/s.
    pub speed_body_lengths_per_s: f64,
    /// Backward over forward travel of the feet.
    pub retrograde_ratio: f64,
    /// Change of one wavelength's length over a cam cycle, relative to the shortest: where
    /// it is not 0, feet one wavelength apart cannot all stand still.
    pub wavelength_length_change: f64,
}

/// The rigid reference of `params` from `from_s` on, and its run (for fits).
pub fn rigid_reference(
    params: &SimParams,
    from_s: f64,
) -> Result<(RigidReference, sim::KinematicRun), PipelineError> {
    let run = sim::rigid_kinematics(params).map_err(sim_usage)?;
    let (lo, hi) = sim::wavelength_length_range_m(params);
    let reference = RigidReference {
        speed_body_lengths_per_s: run.speed_body_lengths_per_s(from_s).unwrap_or(f64::NAN),
        retrograde_ratio: run.retrograde_ratio(from_s).unwrap_or(f64::NAN),
        wavelength_length_change: (hi - lo) / lo,
    };
    Ok((reference, run))
}

fn sim_usage(e: SimError) -> PipelineError {
    PipelineError::Usage(e.to_string())
}

/// Default id of a run: `sim-<waves>w-<segments>s`.
pub fn default_id(params: &SimParams) -> String {
    format!("sim-{}w-{}s", params.n_waves, params.n_segments)
}

/// Settling time before the analyzed window, s: the start-up ramp plus two cam cycles (the
/// thesis reaches its "maximum average speed after two cycles", Fig. 34), shortened so that
/// one and a half cam cycles of the run remain (the fits need more than one), but not below
/// the ramp's end (or half the run, if shorter).
pub fn default_settle_s(params: &SimParams) -> f64 {
    let period = 1.0 / params.cam_frequency_hz();
    let wanted = params.ramp_s + 2.0 * period;
    wanted
        .min(params.duration_s - 1.5 * period)
        .max(params.ramp_s.min(params.duration_s * 0.5))
}

/// Trial metadata equivalent to the simulated robot (see the module docs).
pub fn trial_meta(params: &SimParams, id: &str) -> TrialMeta {
    TrialMeta {
        trial_id: Some(id.to_owned()),
        markers: Some(marker_names(params.n_segments)),
        marker_actuators: Some((0..params.n_segments).collect()),
        frame_rate_hz: Some(params.output_rate_hz),
        robot: RobotMeta {
            rest_length_m: params.rest_body_length_m(),
            n_actuators: params.n_segments,
            n_waves: params.n_waves,
            outer_diameter_m: params.relaxed_height_m() / PI,
            braid_start_angle_deg: params.braid_start_angle_deg,
            cam_radius_m: params.cam_radius_m,
            crank_arm_m: params.crank_arm_m,
            motor_rpm: 60.0 * params.cam_frequency_hz(),
            cam_revolutions_per_wave_passage: params.n_waves as f64,
            segment_rest_length_m: Some(params.rest_segment_length_m()),
            mass_kg: Some(params.total_mass_kg),
        },
        calibration: Default::default(),
        ..TrialMeta::default()
    }
}

/// Marker names of the feet, head first: `F1`..`F<n>`.
pub fn marker_names(n: usize) -> Vec<String> {
    (1..=n).map(|i| format!("F{i}")).collect()
}

/// The feet from `from_s` on as a loaded trial (`SourceFormat::Generated { "simulation" }`);
/// frame numbers are the simulation's sample indices, times its times.
pub fn loaded_trial(run: &SimRun, id: &str, from_s: f64) -> LoadedTrial {
    let i0 = run
        .time_s
        .iter()
        .position(|&t| t >= from_s - 1e-9)
        .unwrap_or(0);
    let n = run.params.n_segments;
    let tracks = Tracks {
        trial: id.to_owned(),
        markers: marker_names(n),
        frame: (i0..run.time_s.len()).map(|i| i as u32).collect(),
        time_s: run.time_s[i0..].to_vec(),
        x_m: run
            .foot_x_m
            .iter()
            .map(|x| x[i0..].iter().map(|&v| Some(v)).collect())
            .collect(),
        y_m: run
            .foot_y_m
            .iter()
            .map(|y| y[i0..].iter().map(|&v| Some(v)).collect())
            .collect(),
        confidence: None,
        pixels: None,
    };
    LoadedTrial {
        meta: trial_meta(&run.params, id),
        meta_source: None,
        tracks,
        format: SourceFormat::Generated {
            generator: "simulation".into(),
        },
        salvaged: None,
        untracked_markers: Vec::new(),
        low_confidence: Vec::new(),
        screening: Default::default(),
        warnings: vec![format!(
            "simulated run: feet analyzed from t = {:.3} s (settling time) to {:.3} s",
            run.time_s.get(i0).copied().unwrap_or(0.0),
            run.time_s.last().copied().unwrap_or(0.0)
        )],
        source: PathBuf::from(format!("simulation:{id}")),
        video: None,
        // The commands are exact: the gait stage compares the feet's anchoring with them.
        signals: Some(Box::new(TrialSignals {
            command: Some(SignalTrack {
                topic: "simulation: actuator_command_m (eq. 7-1)".into(),
                time_s: run.time_s[i0..].to_vec(),
                values: run
                    .actuator_command_m
                    .iter()
                    .map(|c| c[i0..].to_vec())
                    .collect(),
            }),
            power: None,
        })),
    }
}

/// `run.json` of a simulation: `{"kind": "simulation", "id", "parameters", "summary",
/// "rigid_reference", "analysis_from_s"}`.
pub fn run_json(
    id: &str,
    params: &SimParams,
    summary: Option<&SimSummary>,
    rigid: &RigidReference,
    from_s: f64,
) -> Value {
    let num = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
    json!({
        "rigid_reference": {
            "speed_body_lengths_per_s": num(rigid.speed_body_lengths_per_s),
            "retrograde_ratio": num(rigid.retrograde_ratio),
            "wavelength_length_change": num(rigid.wavelength_length_change),
        },
        "kind": "simulation",
        "id": id,
        "parameters": serde_json::to_value(params).unwrap_or(Value::Null),
        "analysis_from_s": num(from_s),
        "summary": summary.map(|s| json!({
            "from_s": num(s.from_s),
            "to_s": num(s.to_s),
            "mean_speed_mps": num(s.mean_speed_mps),
            "mean_body_length_m": num(s.mean_body_length_m),
            "speed_body_lengths_per_s": num(s.speed_body_lengths_per_s),
            "peak_strain": num(s.peak_strain),
            "predicted_peak_strain": num(s.predicted_peak_strain),
            "contact_fraction": num(s.contact_fraction),
            "min_segment_length_m": num(s.min_segment_length_m),
            "max_segment_length_m": num(s.max_segment_length_m),
            "retrograde_ratio": num(s.retrograde_ratio),
            "retrograde_in_contact_ratio": num(s.retrograde_in_contact_ratio),
        })),
    })
}

/// `sim.parquet`: one row per sample and segment (head first): `sample`, `time_s`, `segment`,
/// centre of mass `com_x_m`/`com_y_m` (repeated per segment), `foot_x_m`, `foot_y_m`,
/// `foot_contact`, `actuator_command_m` (eq. 7-1 with the ramp), `actuator_length_m`,
/// `segment_length_m`, `segment_strain` (eq. 6-5 against the undeformed segment).
pub fn sim_frame(run: &SimRun) -> PolarsResult<DataFrame> {
    let (ns, nseg) = (run.time_s.len(), run.params.n_segments);
    let n = ns * nseg;
    let strain: Vec<Vec<f64>> = (0..nseg).map(|s| run.segment_strain(s)).collect();
    let mut cols: [Vec<f64>; 9] = Default::default();
    let (mut sample, mut segment, mut contact) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    for k in 0..ns {
        for s in 0..nseg {
            sample.push(k as u32);
            segment.push(s as u32);
            contact.push(run.foot_contact[s][k]);
            for (c, v) in cols.iter_mut().zip([
                run.time_s[k],
                run.com_x_m[k],
                run.com_y_m[k],
                run.foot_x_m[s][k],
                run.foot_y_m[s][k],
                run.actuator_command_m[s][k],
                run.actuator_length_m[s][k],
                run.segment_length_m[s][k],
                strain[s][k],
            ]) {
                c.push(v);
            }
        }
    }
    let [time, cx, cy, fx, fy, cmd, len, seg_len, seg_strain] = cols;
    DataFrame::new(
        n,
        vec![
            Column::new("sample".into(), sample),
            Column::new("time_s".into(), time),
            Column::new("segment".into(), segment),
            Column::new("com_x_m".into(), cx),
            Column::new("com_y_m".into(), cy),
            Column::new("foot_x_m".into(), fx),
            Column::new("foot_y_m".into(), fy),
            Column::new("foot_contact".into(), contact),
            Column::new("actuator_command_m".into(), cmd),
            Column::new("actuator_length_m".into(), len),
            Column::new("segment_length_m".into(), seg_len),
            Column::new("segment_strain".into(), seg_strain),
        ],
    )
}

/// Settings of [`run_simulation`].
#[derive(Debug, Clone, Default)]
pub struct SimulateOptions {
    /// Analysis settings (the recording flag included).
    pub analyze: AnalyzeOptions,
    /// Start of the analyzed window, s (None: [`default_settle_s`]).
    pub settle_s: Option<f64>,
}

/// Runs `params`, analyzes the feet and writes `<out>/<id>/`: the analysis outputs (as
/// `analyze`), `sim.parquet`, `run.json` and `<id>.rrd` (the analysis' recording plus the
/// simulated body under `/sim`).
pub fn run_simulation(
    params: &SimParams,
    id: &str,
    out: &Path,
    options: &SimulateOptions,
) -> Result<SimulationOutcome, PipelineError> {
    if id.is_empty() || id.starts_with('.') || id.contains(['/', '\\']) {
        return Err(PipelineError::Usage(format!(
            "run id `{id}`: expected a plain folder name"
        )));
    }
    let run = sim::simulate(params).map_err(|e| match e {
        SimError::InvalidParameter { .. } => sim_usage(e),
        SimError::Unstable { .. } => PipelineError::Analysis {
            path: PathBuf::from(format!("simulation:{id}")),
            message: e.to_string(),
        },
    })?;
    let settle_s = options.settle_s.unwrap_or_else(|| default_settle_s(params));
    if !(settle_s.is_finite() && settle_s >= 0.0 && settle_s < params.duration_s) {
        return Err(PipelineError::Usage(format!(
            "--settle {settle_s}: expected 0 <= settle < duration ({} s)",
            params.duration_s
        )));
    }
    let summary = run.summary(settle_s);
    let (rigid, rigid_run) = rigid_reference(params, settle_s)?;
    let trial = loaded_trial(&run, id, settle_s);
    // The simulated cam speed is exact; the spectrum of a one-cycle window is not.
    let mut analyze_options = options.analyze.clone();
    analyze_options.derive.trust_sidecar_rpm = true;
    let analysis = analyze::analyze_loaded(trial, &analyze_options)?;
    let write_rrd = options.analyze.write_rrd;
    let write_report = options.analyze.write_report;
    analyze_options.write_rrd = false;
    // The simulation report replaces the trial report (it contains it).
    analyze_options.write_report = false;
    let dir = analysis.write_with(out, &analyze_options, |dir| {
        if write_report {
            let path = dir.join(crate::output::REPORT_FILE);
            let report = simulation_report_parts(&run, params)
                .into_report(crate::trial::report::trial_report(&analysis));
            let html = peristalsis_reports::simulation_html(&report).map_err(|e| {
                PipelineError::Output {
                    path: path.clone(),
                    message: e.to_string(),
                }
            })?;
            output::write_file(&path, html.as_bytes())?;
        }
        let mut df = sim_frame(&run).map_err(|e| output::polars_err(dir, e))?;
        output::write_parquet(&dir.join("sim.parquet"), &mut df)?;
        let json =
            serde_json::to_string_pretty(&run_json(id, params, summary.as_ref(), &rigid, settle_s))
                .map_err(|e| PipelineError::Output {
                    path: dir.join("run.json"),
                    message: e.to_string(),
                })?;
        output::write_file(&dir.join("run.json"), json.as_bytes())?;
        if write_rrd {
            let path = dir.join(format!("{id}.rrd"));
            analysis.write_recording_with(&path, |rec| log_simulation(&path, rec, &run))?;
        }
        Ok(())
    })?;
    Ok(SimulationOutcome {
        run,
        summary,
        settle_s,
        analysis,
        rigid,
        rigid_run,
        dir,
    })
}
