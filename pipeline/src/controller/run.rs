//! One controller run: the network stepped ([`simulate_network`]), its body's marker tracks
//! analyzed like a trial ([`analyze_tracks`]), `run.json` ([`run_json`]) and the run folder
//! written ([`write_run_folder`]).

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use peristalsis_ingest::{LoadedTrial, SourceFormat, Tracks, TrialMeta};
use peristalsis_models::controller::{
    self, BodyKinematics, ControllerParams, ControllerRun, KinematicsOptions, MarkerOptions,
    MarkerTracks, Noise, RunOptions, StateArray, TubeSchedule, WaveMeasures, WaveOptions,
};
use polars::prelude::*;
use serde_json::{Value, json};

use super::summary::{run_report, run_summary_markdown};
use super::{
    ControllerJob, METRES_PER_UNIT, NoiseSource, SECONDS_PER_STEP, controller_usage,
    read_noise_file, usage,
};
use crate::error::PipelineError;
use crate::output;
use crate::trial::{self as analyze, Analysis, AnalyzeOptions};

/// What the network and its body did: the states, the kinematics, the marker tracks and the
/// wave measures.
struct NetworkRun {
    run: ControllerRun,
    kin: BodyKinematics,
    tracks: MarkerTracks,
    wave: Option<WaveMeasures>,
    /// Mean speed over the analysed rows, m/s.
    mean_speed_mps: f64,
    /// Mean activation over the analysed rows, percent.
    mean_activation_pct: f64,
}

/// Runs the job and writes `<out>/<id>/`.
pub fn run_controller(job: &ControllerJob) -> anyhow::Result<RunOutcome> {
    let kin_opts = KinematicsOptions::default();
    if job.steps < kin_opts.start_row + 2 {
        return Err(usage(format!(
            "--steps {}: expected at least {} (the body kinematics start at step {})",
            job.steps,
            kin_opts.start_row + 2,
            kin_opts.start_row + 1
        ))
        .into());
    }
    super::check_id(&job.id)?;
    let mut warnings = Vec::new();
    let network = simulate_network(job, &kin_opts, &mut warnings)?;
    let meta = controller_meta(
        &job.id,
        &network.tracks,
        network.wave.as_ref(),
        &mut warnings,
    );
    let trial = tracks_trial(job, &network, meta.clone());
    let track_table = trial.tracks.clone();
    let analysis = analyze_tracks(trial, &mut warnings);
    let json = run_json(job, &network, analysis.as_ref(), &warnings)?;
    let files = RunFiles {
        meta: &meta,
        json: &json,
        summary_md: run_summary_markdown(
            &job.id,
            job.preset.name(),
            &job.params,
            &network.run,
            network.wave.as_ref(),
            network.mean_speed_mps,
            network.mean_activation_pct,
            &json,
            &warnings,
        ),
        report_html: peristalsis_reports::controller_html(&run_report(
            &job.id,
            &job.params,
            &network.run,
            &network.kin,
            network.wave.as_ref(),
            &warnings,
        ))
        .map_err(|e| PipelineError::Output {
            path: job.out.join(&job.id).join("report.html"),
            message: e.to_string(),
        })?,
        trial_md: analysis.as_ref().map_or_else(
            || "Not available: see the warnings.\n".to_string(),
            |a| peristalsis_reports::trial_markdown(&a.summary()),
        ),
    };
    let dir = write_run_folder(job, &network, analysis.as_ref(), &track_table, &files)?;
    Ok(RunOutcome {
        id: job.id.clone(),
        dir,
        preset: job.preset.name(),
        run: network.run,
        kin: network.kin,
        wave: network.wave,
        mean_speed_mps: network.mean_speed_mps,
        mean_activation_pct: network.mean_activation_pct,
        json,
    })
}

/// Steps the network with the job's noise, then derives the body kinematics, the marker
/// tracks and the wave measures (a run too short for them is a warning).
fn simulate_network(
    job: &ControllerJob,
    kin_opts: &KinematicsOptions,
    warnings: &mut Vec<String>,
) -> Result<NetworkRun, PipelineError> {
    let external;
    let noise = match &job.noise {
        NoiseSource::File(path) => {
            external = read_noise_file(path, job.steps * 6 * job.params.worm_length)?;
            Noise::External(&external)
        }
        NoiseSource::Off => Noise::Off,
        NoiseSource::Seeded(seed) => Noise::Seeded(*seed),
    };
    let started = std::time::Instant::now();
    let run = controller::run(
        &job.params,
        &RunOptions {
            steps: job.steps,
            noise,
        },
    )
    .map_err(|e| controller_usage("controller run", e))?;
    let kin = controller::body_kinematics(&run, kin_opts)
        .map_err(|e| controller_usage("body kinematics", e))?;
    let tracks = controller::marker_tracks(&kin, &MarkerOptions::default())
        .map_err(|e| controller_usage("marker tracks", e))?;
    let wave = match controller::wave_measures(&run, &WaveOptions::default()) {
        Ok(w) => Some(w),
        Err(e) => {
            warnings.push(format!("no wave measures: {e}"));
            None
        }
    };
    let mean_speed_mps = kin.mean_speed(0, kin.steps - 1) * speed_scale();
    let mean_activation_pct = kin.mean_activation_pct(0, kin.steps);
    tracing::info!(
        elapsed_ms = started.elapsed().as_millis() as u64,
        "controller run"
    );
    Ok(NetworkRun {
        run,
        kin,
        tracks,
        wave,
        mean_speed_mps,
        mean_activation_pct,
    })
}

/// Element units per step in m/s.
fn speed_scale() -> f64 {
    METRES_PER_UNIT / SECONDS_PER_STEP
}

/// The marker tracks as a loaded trial on the clock of every output.
fn tracks_trial(job: &ControllerJob, network: &NetworkRun, meta: TrialMeta) -> LoadedTrial {
    let t_offset = (network.kin.time.first().copied().unwrap_or(1.0) - 1.0) * SECONDS_PER_STEP;
    loaded_trial(&job.id, &job.out, meta, &network.tracks, t_offset)
}

/// `analyze` on the marker tracks. A run too short for derive or the fit keeps its own
/// outputs; the analysis is reported as failed in `run.json` and the summary.
fn analyze_tracks(trial: LoadedTrial, warnings: &mut Vec<String>) -> Option<Analysis> {
    match analyze::analyze_loaded(trial, &AnalyzeOptions::default()) {
        Ok(a) => Some(a),
        Err(e) => {
            warnings.push(format!("analyze on the marker tracks failed: {e}"));
            None
        }
    }
}

/// `run.json`: the job, the parameters, the scale, the measures, the analysis status, the
/// tube windows and the warnings.
fn run_json(
    job: &ControllerJob,
    network: &NetworkRun,
    analysis: Option<&Analysis>,
    warnings: &[String],
) -> anyhow::Result<Value> {
    let kin = &network.kin;
    let windows = tube_windows(&job.params, kin).map(|[pre, post]| {
        let w = |(a, b): (usize, usize)| {
            json!({
                "t_from": kin.time[a],
                "t_to": kin.time[b - 1],
                "mean_activation_pct": kin.mean_activation_pct(a, b),
                "mean_speed_mps": kin.mean_speed(a, b - 1) * speed_scale(),
            })
        };
        json!({ "before_tube": w(pre), "in_tube": w(post) })
    });
    let parameters = serde_json::to_value(&job.params).context("serialising the parameters")?;
    let noise_json = match &job.noise {
        NoiseSource::File(p) => json!({ "kind": "file", "path": p.display().to_string() }),
        NoiseSource::Off => json!({ "kind": "off" }),
        NoiseSource::Seeded(seed) => json!({ "kind": "seeded", "seed": seed }),
    };
    let fit_speed = analysis.map_or(f64::NAN, |a| a.derived.speed.mean_speed_mps);
    Ok(json!({
        "kind": "controller",
        "id": job.id,
        "preset": job.preset.name(),
        "profile": job.profile.map(|p| p.name()),
        "tube": job.tube,
        "steps": job.steps,
        "noise": noise_json,
        "parameters": parameters,
        "scale": {
            "metres_per_element_unit": METRES_PER_UNIT,
            "seconds_per_step": SECONDS_PER_STEP,
            "markers": network.tracks.markers,
            "marker_elements": network.tracks.element,
            "kinematics_from_t": kin.time.first(),
        },
        "mean_activation_pct": finite(network.mean_activation_pct),
        "mean_speed_mps": finite(network.mean_speed_mps),
        "analyze_mean_speed_mps": finite(fit_speed),
        "analysis": if analysis.is_some() { "ok" } else { "failed" },
        "wave": network.wave.map(wave_json),
        "tube_windows": windows,
        "warnings": warnings,
    }))
}

/// The texts of the run folder, rendered before it is written.
struct RunFiles<'a> {
    meta: &'a TrialMeta,
    json: &'a Value,
    summary_md: String,
    report_html: String,
    trial_md: String,
}

/// Writes `<out>/<id>/` atomically: the analysis outputs (or only `tracks.parquet` when
/// the analysis failed), `states.parquet`, `run.json`, `meta.toml`, `summary.md`,
/// `report.html`, `<id>.rrd` and `analysis.rrd`.
fn write_run_folder(
    job: &ControllerJob,
    network: &NetworkRun,
    analysis: Option<&Analysis>,
    track_table: &Tracks,
    files: &RunFiles<'_>,
) -> Result<PathBuf, PipelineError> {
    let id = &job.id;
    let write_run_files = |dir: &Path| -> Result<(), PipelineError> {
        let mut states = states_frame(&network.run).map_err(|e| output::polars_err(dir, e))?;
        output::write_parquet(&dir.join("states.parquet"), &mut states)?;
        let run_json =
            serde_json::to_string_pretty(files.json).map_err(|e| PipelineError::Output {
                path: dir.join("run.json"),
                message: e.to_string(),
            })?;
        output::write_file(&dir.join("run.json"), run_json.as_bytes())?;
        let meta_toml = toml::to_string_pretty(files.meta).map_err(|e| PipelineError::Output {
            path: dir.join("meta.toml"),
            message: e.to_string(),
        })?;
        output::write_file(&dir.join("meta.toml"), meta_toml.as_bytes())?;
        output::write_file(
            &dir.join("summary.md"),
            format!(
                "{}\n---\n\n## Analysis of the marker tracks\n\n{}",
                files.summary_md, files.trial_md
            )
            .as_bytes(),
        )?;
        output::write_file(&dir.join("report.html"), files.report_html.as_bytes())?;
        let rrd = dir.join(format!("{id}.rrd"));
        super::rrd::write_run_rrd(
            &rrd,
            id,
            &super::rrd::RunRecording {
                run: &network.run,
                kin: &network.kin,
                seconds_per_step: SECONDS_PER_STEP,
                metres_per_unit: METRES_PER_UNIT,
            },
        )
        .map_err(|e| PipelineError::Output {
            path: rrd.clone(),
            message: e.to_string(),
        })
    };
    match analysis {
        Some(analysis) => {
            // The controller writes its own report.html and recordings.
            let options = AnalyzeOptions {
                write_rrd: false,
                write_report: false,
                ..AnalyzeOptions::default()
            };
            analysis.write_with(&job.out, &options, |dir| {
                write_run_files(dir)?;
                analysis.write_recording(&dir.join("analysis.rrd"))
            })
        }
        None => output::write_trial_dir(&job.out, id, |dir| {
            let mut tracks = track_table
                .to_dataframe()
                .map_err(|e| output::polars_err(dir, e))?;
            output::write_parquet(&dir.join("tracks.parquet"), &mut tracks)?;
            write_run_files(dir)
        }),
    }
}

/// Everything `controller run` computed.
#[derive(Debug)]
pub struct RunOutcome {
    /// Run id.
    pub id: String,
    /// Output folder.
    pub dir: PathBuf,
    /// Preset name.
    pub preset: &'static str,
    /// The recorded run.
    pub run: ControllerRun,
    /// Body kinematics.
    pub kin: BodyKinematics,
    /// Wave measures (`None` if the run is too short).
    pub wave: Option<WaveMeasures>,
    /// Mean speed over the analysed rows, m/s.
    pub mean_speed_mps: f64,
    /// Mean activation over the analysed rows, percent.
    pub mean_activation_pct: f64,
    /// `run.json`.
    pub json: Value,
}

impl RunOutcome {
    /// The lines `controller run` prints.
    pub fn short_report(&self) -> String {
        let mut s = format!(
            "controller {}: {} steps, mean speed {:.4} m/s, mean activation {:.1} %",
            self.id, self.run.steps, self.mean_speed_mps, self.mean_activation_pct
        );
        if let Some(w) = self.wave {
            s.push_str(&format!(
                ", temporal frequency {:+.4} Hz, spatial frequency {:.3} waves/body",
                w.temporal_frequency / SECONDS_PER_STEP,
                w.spatial_frequency
            ));
        }
        s.push_str(&format!("\nresults: {}\n", self.dir.display()));
        s
    }
}

/// The analysed window of a tube run: from 100 steps after the floor reaches element 2
/// (the last one) to the end; and the window before the tube reaches the head.
fn tube_windows(p: &ControllerParams, kin: &BodyKinematics) -> Option<[(usize, usize); 2]> {
    let TubeSchedule::Narrowing { head, slope, start } = p.tube else {
        return None;
    };
    // Element i is constrained once t - start > head - slope i.
    let full = start + head - 2.0 * slope + 100.0;
    let first = start + head - p.worm_length as f64 * slope;
    let row = |t: f64| kin.time.partition_point(|&x| x < t);
    let pre = (row(300.0).min(row(first)), row(first));
    let post = (row(full), kin.steps);
    (pre.1 > pre.0 + 10 && post.1 > post.0 + 10).then_some([pre, post])
}

fn finite(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

fn wave_json(w: WaveMeasures) -> Value {
    json!({
        "temporal_frequency_per_step": finite(w.temporal_frequency),
        "temporal_frequency_hz": finite(w.temporal_frequency / SECONDS_PER_STEP),
        "spatial_frequency_per_body": finite(w.spatial_frequency),
        "wave_speed_body_lengths_per_step": finite(w.wave_speed),
        "wave_speed_body_lengths_per_s": finite(w.wave_speed / SECONDS_PER_STEP),
        "wave_speed_elements_per_step": finite(w.wave_speed_elements),
        "sign": "+ head to tail, - tail to head, 0 static",
    })
}

/// The trial metadata of controller tracks: the robot of Table 1 rescaled to the
/// controller. Actuated length 0.33 m (132 body elements x 0.5 x 5 mm), 12 actuators (one
/// per marker), segment rest length the rest spacing of the markers (11 elements x 0.5 x
/// 5 mm = 27.5 mm), the motor rpm from the measured temporal frequency (one cam revolution
/// per wave period), `n_waves` the measured waves on the 132-element body (rounded, at
/// least 1). Diameter, braid angle, cam and crank keep Table 1's values: the controller
/// has no cam, so `analyze`'s strain model is the prototype's.
pub fn controller_meta(
    id: &str,
    tracks: &MarkerTracks,
    wave: Option<&WaveMeasures>,
    warnings: &mut Vec<String>,
) -> TrialMeta {
    let mut meta = TrialMeta::default();
    let n_markers = tracks.markers.len();
    let spacing_elements = match tracks.element.as_slice() {
        [a, b, ..] => a.abs_diff(*b),
        _ => MarkerOptions::default().every,
    };
    let rest_units = ControllerParams::default().rest_length;
    meta.trial_id = Some(id.to_string());
    meta.markers = Some(tracks.markers.clone());
    meta.frame_rate_hz = Some(1.0 / SECONDS_PER_STEP);
    let seg = spacing_elements as f64 * rest_units * METRES_PER_UNIT;
    meta.robot.segment_rest_length_m = Some(seg);
    meta.robot.n_actuators = n_markers.max(2);
    meta.robot.rest_length_m = seg * n_markers as f64;
    let n_body = tracks.element.first().copied().unwrap_or(132) as f64;
    let params = ControllerParams::default();
    match wave {
        Some(w) if w.temporal_frequency.abs() > 0.0 && w.temporal_frequency.is_finite() => {
            meta.robot.motor_rpm = w.temporal_frequency.abs() / SECONDS_PER_STEP * 60.0;
            let waves = (w.spatial_frequency * n_body / params.worm_length as f64).round();
            let waves = if waves.is_finite() && waves >= 1.0 {
                waves as usize
            } else {
                1
            };
            meta.robot.n_waves = waves;
            meta.robot.cam_revolutions_per_wave_passage = waves as f64;
        }
        _ => warnings.push(
            "no travelling wave measured: the sidecar keeps Table 1's 54 rpm and 2 waves".into(),
        ),
    }
    meta
}

/// The controller tracks as a loaded trial; times on the clock of every output,
/// `(t - 1)` x [`SECONDS_PER_STEP`] (the tracks start at the first analysed step).
fn loaded_trial(
    id: &str,
    out: &Path,
    meta: TrialMeta,
    tracks: &MarkerTracks,
    t_offset: f64,
) -> LoadedTrial {
    let tracks = Tracks {
        trial: id.to_string(),
        markers: tracks.markers.clone(),
        frame: (0..tracks.time_s.len() as u32).collect(),
        time_s: tracks.time_s.iter().map(|t| t + t_offset).collect(),
        x_m: tracks
            .x_m
            .iter()
            .map(|v| v.iter().map(|&x| x.is_finite().then_some(x)).collect())
            .collect(),
        y_m: tracks
            .y_m
            .iter()
            .map(|v| v.iter().map(|&y| y.is_finite().then_some(y)).collect())
            .collect(),
        confidence: None,
        pixels: None,
    };
    LoadedTrial {
        meta,
        meta_source: Some(out.join(id).join("meta.toml")),
        tracks,
        format: SourceFormat::Generated {
            generator: "controller".into(),
        },
        salvaged: None,
        untracked_markers: Vec::new(),
        low_confidence: Vec::new(),
        screening: Default::default(),
        warnings: Vec::new(),
        source: out.join(id).join("states.parquet"),
        video: None,
        signals: None,
    }
}

/// `states.parquet` (layout in the module documentation).
pub fn states_frame(run: &ControllerRun) -> PolarsResult<DataFrame> {
    let (steps, n) = (run.steps, run.n_elements);
    let rows = steps * n;
    let mut step = Vec::with_capacity(rows);
    let mut t = Vec::with_capacity(rows);
    let mut time = Vec::with_capacity(rows);
    let mut element = Vec::with_capacity(rows);
    let mut wl = Vec::with_capacity(rows);
    let mut wr = Vec::with_capacity(rows);
    for s in 0..steps {
        for e in 0..n {
            step.push(s as u32 + 1);
            t.push(run.time[s]);
            time.push((run.time[s] - 1.0) * SECONDS_PER_STEP);
            element.push(e as u32 + 1);
            wl.push(run.wie_left[s]);
            wr.push(run.wie_right[s]);
        }
    }
    let mut columns = vec![
        Column::new("step".into(), step),
        Column::new("t".into(), t),
        Column::new("time_s".into(), time),
        Column::new("element".into(), element),
        Column::new("wie_left".into(), wl),
        Column::new("wie_right".into(), wr),
    ];
    for a in StateArray::ALL {
        columns.push(Column::new(a.name().into(), run.array(a)));
    }
    DataFrame::new(rows, columns)
}
