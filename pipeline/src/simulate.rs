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

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use clap::Args;
use peristalsis_ingest::{LoadedTrial, RobotMeta, SourceFormat, Tracks, TrialMeta};
use peristalsis_models::sim::summary::SimSummary;
use peristalsis_models::sim::{self, SimError, SimParams, SimRun, StripKind};
use polars::prelude::*;
use re_sdk::log::TimeColumn;
use re_sdk::{EntityPath, RecordingStream, SerializedComponentColumn};
use re_sdk_types::archetypes::{LineStrips2D, Points2D, Scalars, SeriesLines, Transform3D};
use re_sdk_types::components::{Color, LineStrip2D, Radius};
use serde_json::{Value, json};

use crate::analyze::{self, Analysis, AnalyzeOptions};
use crate::error::PipelineError;
use crate::output;
use crate::record::{RecordError, TIMELINE_FRAME, TIMELINE_TIME};

/// Highest rate at which the body is logged to the recording, Hz (the video frame rate of
/// the thesis' trials); faster simulation outputs are subsampled.
pub const RECORDING_RATE_HZ: f64 = 100.0;

/// `peristalsis simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Waves on the body at any time (Fig. 31 compares 1, 2 and 3).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=3))]
    pub waves: u8,
    /// Segments (hoop actuators), 6 to 12 (default 12, or the config's).
    #[arg(long)]
    pub segments: Option<usize>,
    /// Simulated time, s (default 10, or the config's).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// `SimParams` as TOML (any subset of the fields of `models::sim::SimParams`; unknown
    /// fields are rejected). `--waves`, `--segments` and `--duration` override it.
    #[arg(long, value_name = "TOML")]
    pub config: Option<PathBuf>,
    /// Run id: the output folder `<out>/<id>/` and the recording name (default
    /// `sim-<waves>w-<segments>s`).
    #[arg(long)]
    pub id: Option<String>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Start of the analyzed window, s (default: the start-up ramp plus two cam cycles,
    /// at most the run's end minus 1.5 cam cycles).
    #[arg(long, value_name = "S")]
    pub settle: Option<f64>,
    /// Skip the Rerun recording.
    #[arg(long)]
    pub no_rrd: bool,
    /// Skip the HTML report (`report.html`).
    #[arg(long)]
    pub no_report: bool,
}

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

/// Reads `--config` (if any) and applies the flags over it.
pub fn params_from_args(args: &SimulateArgs) -> Result<SimParams, PipelineError> {
    let mut params = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| {
                PipelineError::Usage(format!("{}: cannot read the config: {e}", path.display()))
            })?;
            toml::from_str::<SimParams>(&text).map_err(|e| {
                PipelineError::Usage(format!(
                    "{}: not a simulation config (SimParams TOML): {e}",
                    path.display()
                ))
            })?
        }
        None => SimParams::default(),
    };
    params.n_waves = usize::from(args.waves);
    if let Some(n) = args.segments {
        params.n_segments = n;
    }
    if let Some(d) = args.duration {
        params.duration_s = d;
    }
    params.validate().map_err(sim_usage)?;
    Ok(params)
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
    let p = params;
    let pair = |k: &str, v: String| (k.to_owned(), v);
    let parameters = vec![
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
    ];
    let contacts: usize = run
        .foot_contact
        .iter()
        .map(|c| c.iter().filter(|&&b| b).count())
        .sum();
    let samples: usize = run.foot_contact.iter().map(Vec::len).sum();
    let max_joint_error = run.joint_error_m.iter().copied().fold(0.0_f64, f64::max);
    let body = vec![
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
    ];
    SimReportParts {
        parameters,
        body,
        actuator_time_s: run.time_s.clone(),
        actuator_length_m: run.actuator_length_m.clone(),
        actuator_command_m: run.actuator_command_m.clone(),
        centre_of_mass_x_m: run.com_x_m.clone(),
    }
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
            let path = dir.join(crate::report::REPORT_FILE);
            let report = simulation_report_parts(&run, params)
                .into_report(crate::report::trial_report(&analysis));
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

// Okabe–Ito colours, as in `record.rs`.
const BAR_RGB: (u8, u8, u8) = (0xDD, 0xDD, 0xDD);
const ACTUATOR_RGB: (u8, u8, u8) = (0xE6, 0x9F, 0x00);
const SPRING_RGB: (u8, u8, u8) = (0x00, 0x9E, 0x73);
const CONTACT_RGB: (u8, u8, u8) = (0xD5, 0x5E, 0x00);
const FREE_RGB: (u8, u8, u8) = (0x56, 0xB4, 0xE9);

fn rgb(c: (u8, u8, u8)) -> Color {
    Color::from_rgb(c.0, c.1, c.2)
}

/// Entity of the strips of one kind: `sim/body/{bars,actuators,springs}`.
pub fn sim_body_entity(kind: &str) -> EntityPath {
    EntityPath::from(format!("sim/body/{kind}"))
}

/// Logs the simulated run under `/sim`: `sim/body/bars`, `sim/body/actuators` (a foot on the
/// ground colours its actuator like the contact), `sim/body/springs` (line strips per sample,
/// at most [`RECORDING_RATE_HZ`]), `sim/feet` (points, contact in vermillion, free in sky
/// blue), `sim/actuator/length/<i>`, `sim/actuator/command/<i>` and `sim/com/{x,y}` (scalars,
/// every sample). Timelines: `time` (simulated s) and `frame` (sample index), shared with the
/// analysis' entities.
pub fn log_simulation(path: &Path, rec: &RecordingStream, run: &SimRun) -> Result<(), RecordError> {
    let sdk = |e| RecordError::sdk(path, e);
    let ns = run.time_s.len();
    let every = (run.params.output_rate_hz / RECORDING_RATE_HZ)
        .ceil()
        .max(1.0) as usize;
    let frames: Vec<usize> = (0..ns).step_by(every).collect();
    let index = |rows: &[usize]| {
        [
            TimeColumn::new_duration_secs(TIMELINE_TIME, rows.iter().map(|&i| run.time_s[i])),
            TimeColumn::new_sequence(TIMELINE_FRAME, rows.iter().map(|&i| i as i64)),
        ]
    };
    rec.log_static("sim", &Transform3D::from_scale((1.0, -1.0, 1.0)))
        .map_err(sdk)?;
    let body = &run.body;
    for (name, colour_of) in [("bars", 0_u8), ("actuators", 1), ("springs", 2)] {
        let selected: Vec<_> = body
            .strips
            .iter()
            .filter(|s| match (colour_of, s.kind) {
                (0, StripKind::Bar(_)) => true,
                (1, StripKind::Actuator) => true,
                (2, StripKind::AxialSpring) => true,
                _ => false,
            })
            .collect();
        if selected.is_empty() || body.x_m.len() < ns * body.points_per_frame {
            continue;
        }
        let mut strips = Vec::with_capacity(frames.len() * selected.len());
        let mut colours = Vec::with_capacity(strips.capacity());
        for &f in &frames {
            for s in &selected {
                strips.push(LineStrip2D::from_iter(
                    body.strip_points(f, s)
                        .into_iter()
                        .map(|(x, y)| (x as f32, y as f32)),
                ));
                colours.push(rgb(match colour_of {
                    0 => BAR_RGB,
                    1 if run.foot_contact[s.segment][f] => CONTACT_RGB,
                    1 => ACTUATOR_RGB,
                    _ => SPRING_RGB,
                }));
            }
        }
        let what = format!("sim/body/{name} (LineStrips2D)");
        let mut columns: Vec<SerializedComponentColumn> = LineStrips2D::new(strips)
            .with_colors(colours)
            .columns(std::iter::repeat_n(selected.len(), frames.len()))
            .map_err(|e| RecordError::serialization(path, &what, e))?
            .collect();
        columns.extend(
            LineStrips2D::update_fields()
                .with_radii(std::iter::repeat_n(
                    Radius::new_ui_points(1.0),
                    frames.len(),
                ))
                .columns_of_unit_batches()
                .map_err(|e| RecordError::serialization(path, &what, e))?,
        );
        rec.send_columns(sim_body_entity(name), index(&frames), columns)
            .map_err(sdk)?;
    }
    let n = run.params.n_segments;
    let mut positions = Vec::with_capacity(frames.len() * n);
    let mut colours = Vec::with_capacity(frames.len() * n);
    for &f in &frames {
        for s in 0..n {
            positions.push((run.foot_x_m[s][f] as f32, run.foot_y_m[s][f] as f32));
            colours.push(rgb(if run.foot_contact[s][f] {
                CONTACT_RGB
            } else {
                FREE_RGB
            }));
        }
    }
    let what = "sim/feet (Points2D)";
    let mut columns: Vec<SerializedComponentColumn> = Points2D::new(positions)
        .with_colors(colours)
        .columns(std::iter::repeat_n(n, frames.len()))
        .map_err(|e| RecordError::serialization(path, what, e))?
        .collect();
    columns.extend(
        Points2D::update_fields()
            .with_radii(std::iter::repeat_n(
                Radius::new_ui_points(4.0),
                frames.len(),
            ))
            .columns_of_unit_batches()
            .map_err(|e| RecordError::serialization(path, what, e))?,
    );
    rec.send_columns("sim/feet", index(&frames), columns)
        .map_err(sdk)?;

    let all: Vec<usize> = (0..ns).collect();
    let series = |entity: EntityPath, name: String, values: &[f64]| {
        rec.log_static(entity.clone(), &SeriesLines::new().with_names([name]))
            .map_err(sdk)?;
        let columns: Vec<SerializedComponentColumn> = Scalars::new(values.iter().copied())
            .columns_of_unit_batches()
            .map_err(|e| RecordError::serialization(path, &entity.to_string(), e))?
            .collect();
        rec.send_columns(entity, index(&all), columns).map_err(sdk)
    };
    for s in 0..n {
        series(
            EntityPath::from(format!("sim/actuator/length/{s}")),
            format!("actuator {} length", s + 1),
            &run.actuator_length_m[s],
        )?;
        series(
            EntityPath::from(format!("sim/actuator/command/{s}")),
            format!("actuator {} command (eq. 7-1)", s + 1),
            &run.actuator_command_m[s],
        )?;
    }
    series(
        EntityPath::from("sim/com/x"),
        "centre of mass x".into(),
        &run.com_x_m,
    )?;
    series(
        EntityPath::from("sim/com/y"),
        "centre of mass y".into(),
        &run.com_y_m,
    )?;
    Ok(())
}

/// `peristalsis simulate`.
pub fn run(args: &SimulateArgs) -> anyhow::Result<()> {
    let params = params_from_args(args)?;
    let id = args.id.clone().unwrap_or_else(|| default_id(&params));
    let options = SimulateOptions {
        analyze: AnalyzeOptions {
            write_rrd: !args.no_rrd,
            write_report: !args.no_report,
            ..AnalyzeOptions::default()
        },
        settle_s: args.settle,
    };
    let started = std::time::Instant::now();
    let outcome = run_simulation(&params, &id, &args.out, &options)?;
    let d = &outcome.analysis.derived;
    match &outcome.summary {
        Some(s) => outln!(
            "simulation {id}: {} waves, {} segments, {} s in {:.1} s wall; centre of mass {:.4} m/s = {:.4} body lengths/s, peak strain {:.2} (eq. 6-7 {:.2})",
            params.n_waves,
            params.n_segments,
            params.duration_s,
            started.elapsed().as_secs_f64(),
            s.mean_speed_mps,
            s.speed_body_lengths_per_s,
            s.peak_strain,
            s.predicted_peak_strain
        ),
        None => outln!(
            "simulation {id}: {} s simulated; window after {:.2} s shorter than one cam cycle (no summary)",
            params.duration_s,
            outcome.settle_s
        ),
    }
    let rigid = &outcome.rigid;
    let share = outcome
        .summary
        .map(|s| s.speed_body_lengths_per_s / rigid.speed_body_lengths_per_s)
        .filter(|x| x.is_finite())
        .map_or_else(String::new, |x| {
            format!("; the simulation reaches {:.0} % of it", 100.0 * x)
        });
    outln!(
        "rigid no-slip reference (same segments, tallest feet standing): {:.4} body lengths/s, retrograde {:.2}, wavelength length change {:.1} %{share}",
        rigid.speed_body_lengths_per_s,
        rigid.retrograde_ratio,
        100.0 * rigid.wavelength_length_change
    );
    out!(
        "{}",
        crate::cli::short_table(&outcome.analysis, &outcome.dir)
    );
    tracing::info!(frames = d.n_frames(), "simulated and analyzed");
    Ok(())
}
