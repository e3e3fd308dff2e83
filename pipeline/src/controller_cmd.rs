//! `peristalsis controller run|sweep`: the Wilson-Cowan soft-body controller of ch. 8, 10
//! and the appendix ([`peristalsis_models::controller`]) as comparison runs.
//!
//! `run` writes `<out>/<id>/`, built in a temporary sibling and renamed into place:
//! - `states.parquet`: long table, one row per step and element: `step` (u32, 1-based step
//!   index), `t` (f64, the appendix loop variable), `time_s` (f64, `(t - 1)` x
//!   [`SECONDS_PER_STEP`]), `element` (u32, 1 = tail ... 150 = head), `wie_left`,
//!   `wie_right` (f64, the descending weights in force), then one f64 column per state array
//!   with the appendix names `ELong`, `EHoop`, `IRight`, `ILeft`, `IHoopRight`,
//!   `IHoopLeft`, `LML`, `HML`. Values are the state after the step (as `MovieStorage`).
//! - `tracks.parquet`, `derived.parquet`, `fit.json`, `analysis.rrd`: the `analyze` outputs
//!   on the controller's marker tracks (see [`controller_meta`] for the scale);
//! - `summary.md`, `run.json`, `report.html`, `<id>.rrd` (see [`crate::controller_record`]).
//!
//! `sweep` writes `<out>/<id>/{sweep.parquet, sweep.rrd, report.html, summary.md}`.
//!
//! Scale (the thesis gives no physical scale for the controller): one element unit is
//! [`MarkerOptions::default`]'s 5 mm (the 132 body elements at rest length 0.5 measure
//! 0.33 m, the second prototype's actuated length), one step 10 ms (100 frames per second).

use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use clap::{Args, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use peristalsis_ingest::{LoadedTrial, SourceFormat, Tracks, TrialMeta};
use peristalsis_models::controller::{
    self, BodyKinematics, ControllerError, ControllerParams, ControllerRun, Fig40Profile,
    KinematicsOptions, MarkerOptions, MarkerTracks, Noise, Preset, RunOptions, StateArray,
    SweepOptions, SweepResult, TubeSchedule, WaveMeasures, WaveOptions, WieSchedule,
};
use polars::prelude::*;
use serde_json::{Value, json};

use crate::analyze::{self, AnalyzeOptions};
use crate::error::PipelineError;
use crate::output;

/// Seconds per controller step in every output (the scale of [`MarkerOptions::default`]).
pub const SECONDS_PER_STEP: f64 = 0.01;
/// Metres per element unit in every output (the scale of [`MarkerOptions::default`]).
pub const METRES_PER_UNIT: f64 = 0.005;

/// `peristalsis controller ...`.
#[derive(Debug, Subcommand)]
pub enum ControllerCommand {
    /// One controller run: state arrays, marker tracks and their analysis, report, recording.
    #[command(
        after_help = "Examples:\n  peristalsis controller run --preset closed-loop --no-noise --out out\n  peristalsis controller run --preset open-loop --tube --out out\n  peristalsis controller run --profile pure-network --no-noise --out out\n\n\
Writes <out>/<id>/{states.parquet, tracks.parquet, derived.parquet, fit.json, analysis.rrd,\n\
summary.md, run.json, report.html, <id>.rrd}; <id> defaults to controller-<preset>[-<profile>][-tube][-noise-off].\n\
Exit codes: 0 ok, 1 run or analysis failed, 2 bad input or usage."
    )]
    Run(ControllerRunArgs),
    /// The WieLeft x WieRight map of temporal and spatial frequency (Fig. 39), in parallel.
    #[command(
        after_help = "Example:\n  peristalsis controller sweep --left 0:8:9 --right 0:8:9 --no-noise --out out\n\n\
Writes <out>/<id>/{sweep.parquet, sweep.rrd, report.html, summary.md}; <id> defaults to\n\
controller-sweep-<preset>. Exit codes: 0 ok, 1 failed, 2 bad input or usage."
    )]
    Sweep(ControllerSweepArgs),
}

/// A preset on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PresetArg {
    /// Appendix `ClosedLoop = 0`: WieLeft 3, WieRight 8, DecStart 1130 (no decrement).
    OpenLoop,
    /// Appendix `ClosedLoop = 1`: WieLeft 1.5, WieRight 8, DecStart 25 (the checkpoints).
    ClosedLoop,
}

impl From<PresetArg> for Preset {
    fn from(p: PresetArg) -> Self {
        match p {
            PresetArg::OpenLoop => Preset::OpenLoop,
            PresetArg::ClosedLoop => Preset::ClosedLoop,
        }
    }
}

/// A `[G]` blending profile of Fig. 40 on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ProfileArg {
    /// Upper left: network only (`G = 1`).
    PureNetwork,
    /// Upper right: sensing only (`G = 0`).
    PureSensory,
    /// Lower left: network for the first 200 steps, then sensing only.
    SensoryAfterNetworkStart,
    /// Lower right: decremented network, no sensing.
    DecrementedNetwork,
    /// Center: decremented network with sensing (the closed loop).
    DecrementedNetworkWithSensing,
}

impl From<ProfileArg> for Fig40Profile {
    fn from(p: ProfileArg) -> Self {
        match p {
            ProfileArg::PureNetwork => Fig40Profile::PureNetwork,
            ProfileArg::PureSensory => Fig40Profile::PureSensory,
            ProfileArg::SensoryAfterNetworkStart => Fig40Profile::SensoryAfterNetworkStart,
            ProfileArg::DecrementedNetwork => Fig40Profile::DecrementedNetwork,
            ProfileArg::DecrementedNetworkWithSensing => {
                Fig40Profile::DecrementedNetworkWithSensing
            }
        }
    }
}

/// Parameters shared by `run` and `sweep`.
#[derive(Debug, Args)]
pub struct ParamArgs {
    /// Parameter preset the config and flags apply over.
    #[arg(long, value_enum)]
    pub preset: Option<PresetArg>,
    /// TOML file of `ControllerParams` keys over the preset (snake-case appendix names, e.g.
    /// `wie_left = 2.5`, `tube = "off"`, `blend = { custom = { g = [...] } }`); unknown keys
    /// are rejected with the file and line named.
    #[arg(long, value_name = "TOML")]
    pub config: Option<PathBuf>,
    /// Steps to run (`RunTime / dt`; the appendix runs 1800).
    #[arg(long, default_value_t = 1800)]
    pub steps: usize,
    /// Seed of the Euler noise (8 xoshiro256+ lanes + Box-Muller, see `controller::noise`;
    /// default 0).
    #[arg(long, conflicts_with = "no_noise")]
    pub seed: Option<u64>,
    /// The appendix's noise-free branch (`Noise = 0`).
    #[arg(long)]
    pub no_noise: bool,
}

/// `peristalsis controller run`.
#[derive(Debug, Args)]
pub struct ControllerRunArgs {
    #[command(flatten)]
    pub params: ParamArgs,
    /// The narrowing tube of Fig. 41: the length floor on element i once
    /// `(150 - 3 i) < (t - 901)` (replaces the preset's floor everywhere).
    #[arg(long)]
    pub tube: bool,
    /// External noise: whitespace- or comma-separated numbers (`#` starts a comment),
    /// `steps x 6 x worm_length` standard normals, step-major; per step six rows of
    /// `worm_length` values (tail first) in the order ELong, IRight, ILeft, EHoop,
    /// IHoopRight, IHoopLeft (the appendix's `NoiseVector(:, k)`), scaled by `ne`/`ni`.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["no_noise", "seed"])]
    pub noise_file: Option<PathBuf>,
    /// A `[G]` blending profile of Fig. 40 (with no length floor, as Fig. 40 shows an
    /// unconstrained body, unless `--tube`).
    #[arg(long, value_enum)]
    pub profile: Option<ProfileArg>,
    /// WieLeft/WieRight over time: CSV `t,wie_left,wie_right` (a header line is allowed),
    /// `t` the loop variable (steps) ascending; each row holds until the next.
    #[arg(long, value_name = "CSV")]
    pub schedule_file: Option<PathBuf>,
    /// Run id (the output folder name).
    #[arg(long)]
    pub id: Option<String>,
    /// Output folder; the run goes to `<out>/<id>/`.
    #[arg(long)]
    pub out: PathBuf,
}

/// `peristalsis controller sweep`.
#[derive(Debug, Args)]
pub struct ControllerSweepArgs {
    #[command(flatten)]
    pub params: ParamArgs,
    /// WieLeft grid `A:B:N` (N values from A to B inclusive).
    #[arg(long, value_name = "A:B:N")]
    pub left: Grid,
    /// WieRight grid `A:B:N`.
    #[arg(long, value_name = "A:B:N")]
    pub right: Grid,
    /// Runs in parallel (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Sweep id (the output folder name).
    #[arg(long)]
    pub id: Option<String>,
    /// Output folder; the sweep goes to `<out>/<id>/`.
    #[arg(long)]
    pub out: PathBuf,
}

/// An evenly spaced grid `A:B:N`.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// First value.
    pub from: f64,
    /// Last value.
    pub to: f64,
    /// Number of values.
    pub n: usize,
}

impl std::str::FromStr for Grid {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let parts: Vec<&str> = s.split(':').collect();
        let [a, b, n] = parts.as_slice() else {
            return Err(format!("`{s}`: expected A:B:N, e.g. 0:8:9"));
        };
        let num = |v: &str, what: &str| {
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("`{s}`: {what} `{v}` is not a finite number"))
        };
        let n: usize = n
            .trim()
            .parse()
            .ok()
            .filter(|&n| (1..=1000).contains(&n))
            .ok_or_else(|| format!("`{s}`: N `{n}` is not a count in 1..=1000"))?;
        Ok(Grid {
            from: num(a, "A")?,
            to: num(b, "B")?,
            n,
        })
    }
}

impl Grid {
    fn values(&self) -> Vec<f64> {
        controller::linspace(self.from, self.to, self.n)
    }
}

/// Runs a `controller` subcommand.
pub fn run(cmd: &ControllerCommand) -> anyhow::Result<()> {
    match cmd {
        ControllerCommand::Run(args) => {
            let done = run_controller(args)?;
            out!("{}", done.short_report());
            Ok(())
        }
        ControllerCommand::Sweep(args) => run_sweep(args),
    }
}

fn usage(message: impl Into<String>) -> PipelineError {
    PipelineError::Usage(message.into())
}

fn controller_usage(what: &str, e: ControllerError) -> PipelineError {
    usage(format!("{what}: {e}"))
}

/// The preset's parameters with the TOML file at `config` over them. Keys and types are
/// checked on the file's own text first, so an unknown key or a bad value names its line.
pub fn load_params(
    preset: Preset,
    config: Option<&Path>,
) -> Result<ControllerParams, PipelineError> {
    let base = preset.params();
    let Some(path) = config else {
        return Ok(base);
    };
    let text = std::fs::read_to_string(path)
        .map_err(|e| usage(format!("{}: cannot read the config: {e}", path.display())))?;
    let bad = |e: toml::de::Error| {
        usage(format!(
            "{}: invalid controller config: {}",
            path.display(),
            e.to_string().trim_end()
        ))
    };
    // Over the closed-loop defaults: catches unknown keys and wrong types with spans.
    toml::from_str::<ControllerParams>(&text).map_err(bad)?;
    let user: toml::Table = toml::from_str(&text).map_err(bad)?;
    let mut table = match toml::Value::try_from(&base) {
        Ok(toml::Value::Table(t)) => t,
        _ => return Err(usage("serialising the preset parameters failed")),
    };
    for (k, v) in user {
        table.insert(k, v);
    }
    toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| bad(e))
}

/// Reads an external noise file (format of `--noise-file`), expecting at least `needed`
/// numbers.
pub fn read_noise_file(path: &Path, needed: usize) -> Result<Vec<f64>, PipelineError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        usage(format!(
            "{}: cannot read the noise file: {e}",
            path.display()
        ))
    })?;
    let mut out = Vec::with_capacity(needed);
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("");
        for tok in line
            .split(|c: char| c.is_whitespace() || c == ',' || c == ';')
            .filter(|t| !t.is_empty())
        {
            match tok.parse::<f64>() {
                Ok(v) if v.is_finite() => out.push(v),
                _ => {
                    return Err(usage(format!(
                        "{}: line {}: `{tok}` is not a finite number (expected whitespace- or \
                         comma-separated standard normals)",
                        path.display(),
                        i + 1
                    )));
                }
            }
        }
    }
    if out.len() < needed {
        return Err(usage(format!(
            "{}: {} numbers, the run needs {needed} (steps x 6 x worm_length, step-major)",
            path.display(),
            out.len()
        )));
    }
    Ok(out)
}

/// Reads a `t,wie_left,wie_right` schedule.
pub fn read_schedule_file(path: &Path) -> Result<WieSchedule, PipelineError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        usage(format!(
            "{}: cannot read the schedule file: {e}",
            path.display()
        ))
    })?;
    let (mut time, mut left, mut right) = (Vec::new(), Vec::new(), Vec::new());
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split([',', ';', '\t']).map(str::trim).collect();
        let nums: Option<Vec<f64>> = cells
            .iter()
            .map(|c| c.parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect();
        match (nums, cells.len()) {
            (Some(v), 3) => {
                if let Some(&last) = time.last()
                    && v[0] <= last
                {
                    return Err(usage(format!(
                        "{}: line {}: t = {} does not increase (previous {last})",
                        path.display(),
                        i + 1,
                        v[0]
                    )));
                }
                time.push(v[0]);
                left.push(v[1]);
                right.push(v[2]);
            }
            (None, 3) if time.is_empty() && cells.iter().any(|c| c.parse::<f64>().is_err()) => {
                // A header line.
            }
            _ => {
                return Err(usage(format!(
                    "{}: line {}: `{}`: expected three numbers `t,wie_left,wie_right`",
                    path.display(),
                    i + 1,
                    raw.trim()
                )));
            }
        }
    }
    if time.is_empty() {
        return Err(usage(format!(
            "{}: no rows: expected lines `t,wie_left,wie_right`",
            path.display()
        )));
    }
    Ok(WieSchedule::Table {
        time,
        left,
        right,
        linear: false,
    })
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
    fn short_report(&self) -> String {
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

/// Runs `controller run` and writes its folder.
pub fn run_controller(args: &ControllerRunArgs) -> anyhow::Result<RunOutcome> {
    let pa = &args.params;
    let preset: Preset = pa.preset.unwrap_or(PresetArg::ClosedLoop).into();
    let mut params = load_params(preset, pa.config.as_deref())?;
    if let Some(profile) = args.profile {
        let profile: Fig40Profile = profile.into();
        params.blend = profile.blend();
        params.tube = TubeSchedule::Off;
    }
    if args.tube {
        params.tube = TubeSchedule::fig41();
    }
    if let Some(path) = &args.schedule_file {
        params.wie_schedule = read_schedule_file(path)?;
    }
    params
        .validate()
        .map_err(|e| controller_usage("controller parameters", e))?;
    let kin_opts = KinematicsOptions::default();
    if pa.steps < kin_opts.start_row + 2 {
        return Err(usage(format!(
            "--steps {}: expected at least {} (the body kinematics start at step {})",
            pa.steps,
            kin_opts.start_row + 2,
            kin_opts.start_row + 1
        ))
        .into());
    }
    let external;
    let noise = if let Some(path) = &args.noise_file {
        external = read_noise_file(path, pa.steps * 6 * params.worm_length)?;
        Noise::External(&external)
    } else if pa.no_noise {
        Noise::Off
    } else {
        Noise::Seeded(pa.seed.unwrap_or(0))
    };
    let id = match &args.id {
        Some(id) => id.clone(),
        None => {
            let mut id = format!("controller-{}", preset.name());
            if let Some(p) = args.profile {
                id.push('-');
                id.push_str(Fig40Profile::from(p).name());
            }
            if args.tube {
                id.push_str("-tube");
            }
            if pa.no_noise {
                id.push_str("-noise-off");
            }
            id
        }
    };
    if id.is_empty() || id.contains(['/', '\\']) || id.starts_with('.') {
        return Err(usage(format!("--id `{id}`: expected a plain folder name")).into());
    }
    let started = std::time::Instant::now();
    let run = controller::run(
        &params,
        &RunOptions {
            steps: pa.steps,
            noise,
        },
    )
    .map_err(|e| controller_usage("controller run", e))?;
    let kin = controller::body_kinematics(&run, &kin_opts)
        .map_err(|e| controller_usage("body kinematics", e))?;
    let marker_opts = MarkerOptions::default();
    let tracks = controller::marker_tracks(&kin, &marker_opts)
        .map_err(|e| controller_usage("marker tracks", e))?;
    let mut warnings = Vec::new();
    let wave = match controller::wave_measures(&run, &WaveOptions::default()) {
        Ok(w) => Some(w),
        Err(e) => {
            warnings.push(format!("no wave measures: {e}"));
            None
        }
    };
    let speed_scale = METRES_PER_UNIT / SECONDS_PER_STEP;
    let mean_speed_mps = kin.mean_speed(0, kin.steps - 1) * speed_scale;
    let mean_activation_pct = kin.mean_activation_pct(0, kin.steps);
    tracing::info!(
        elapsed_ms = started.elapsed().as_millis() as u64,
        "controller run"
    );

    let meta = controller_meta(&id, &tracks, wave.as_ref(), &mut warnings);
    let t_offset = (kin.time.first().copied().unwrap_or(1.0) - 1.0) * SECONDS_PER_STEP;
    let trial = loaded_trial(&id, &args.out, meta.clone(), &tracks, t_offset);
    let track_table = trial.tracks.clone();
    // A run too short for derive or the fit keeps its own outputs; the analysis is reported
    // as failed in run.json and the summary.
    let analysis = match analyze::analyze_loaded(trial, &AnalyzeOptions::default()) {
        Ok(a) => Some(a),
        Err(e) => {
            warnings.push(format!("analyze on the marker tracks failed: {e}"));
            None
        }
    };

    let windows = tube_windows(&params, &kin).map(|[pre, post]| {
        let w = |(a, b): (usize, usize)| {
            json!({
                "t_from": kin.time[a],
                "t_to": kin.time[b - 1],
                "mean_activation_pct": kin.mean_activation_pct(a, b),
                "mean_speed_mps": kin.mean_speed(a, b - 1) * speed_scale,
            })
        };
        json!({ "before_tube": w(pre), "in_tube": w(post) })
    });
    let parameters = serde_json::to_value(&params).context("serialising the parameters")?;
    let noise_json = match (&args.noise_file, pa.no_noise) {
        (Some(p), _) => json!({ "kind": "file", "path": p.display().to_string() }),
        (None, true) => json!({ "kind": "off" }),
        (None, false) => json!({ "kind": "seeded", "seed": pa.seed.unwrap_or(0) }),
    };
    let fit_speed = analysis
        .as_ref()
        .map_or(f64::NAN, |a| a.derived.speed.mean_speed_mps);
    let json = json!({
        "kind": "controller",
        "id": id,
        "preset": preset.name(),
        "profile": args.profile.map(|p| Fig40Profile::from(p).name()),
        "tube": args.tube,
        "steps": pa.steps,
        "noise": noise_json,
        "parameters": parameters,
        "scale": {
            "metres_per_element_unit": METRES_PER_UNIT,
            "seconds_per_step": SECONDS_PER_STEP,
            "markers": tracks.markers,
            "marker_elements": tracks.element,
            "kinematics_from_t": kin.time.first(),
        },
        "mean_activation_pct": finite(mean_activation_pct),
        "mean_speed_mps": finite(mean_speed_mps),
        "analyze_mean_speed_mps": finite(fit_speed),
        "analysis": if analysis.is_some() { "ok" } else { "failed" },
        "wave": wave.map(wave_json),
        "tube_windows": windows,
        "warnings": warnings,
    });
    let outcome_json = json.clone();
    let preset_name = preset.name();
    let summary_md = run_summary_markdown(
        &id,
        preset_name,
        &params,
        &run,
        wave.as_ref(),
        mean_speed_mps,
        mean_activation_pct,
        &json,
        &warnings,
    );
    let report = run_report(&id, &params, &run, &kin, wave.as_ref(), &warnings);
    let html =
        peristalsis_reports::controller_html(&report).map_err(|e| PipelineError::Output {
            path: args.out.join(&id).join("report.html"),
            message: e.to_string(),
        })?;
    let trial_md = analysis.as_ref().map_or_else(
        || "Not available: see the warnings.\n".to_string(),
        |a| peristalsis_reports::trial_markdown(&a.summary()),
    );
    let write_run_files = |dir: &Path| -> Result<(), PipelineError> {
        let mut states = states_frame(&run).map_err(|e| output::polars_err(dir, e))?;
        output::write_parquet(&dir.join("states.parquet"), &mut states)?;
        let run_json = serde_json::to_string_pretty(&json).map_err(|e| PipelineError::Output {
            path: dir.join("run.json"),
            message: e.to_string(),
        })?;
        output::write_file(&dir.join("run.json"), run_json.as_bytes())?;
        let meta_toml = toml::to_string_pretty(&meta).map_err(|e| PipelineError::Output {
            path: dir.join("meta.toml"),
            message: e.to_string(),
        })?;
        output::write_file(&dir.join("meta.toml"), meta_toml.as_bytes())?;
        output::write_file(
            &dir.join("summary.md"),
            format!("{summary_md}\n---\n\n## Analysis of the marker tracks\n\n{trial_md}")
                .as_bytes(),
        )?;
        output::write_file(&dir.join("report.html"), html.as_bytes())?;
        let rrd = dir.join(format!("{id}.rrd"));
        crate::controller_record::write_run_rrd(
            &rrd,
            &id,
            &crate::controller_record::RunRecording {
                run: &run,
                kin: &kin,
                seconds_per_step: SECONDS_PER_STEP,
                metres_per_unit: METRES_PER_UNIT,
            },
        )
        .map_err(|e| PipelineError::Output {
            path: rrd.clone(),
            message: e.to_string(),
        })
    };
    let dir = match &analysis {
        Some(analysis) => {
            // The controller writes its own report.html and recordings.
            let options = AnalyzeOptions {
                write_rrd: false,
                write_report: false,
                ..AnalyzeOptions::default()
            };
            analysis.write_with(&args.out, &options, |dir| {
                write_run_files(dir)?;
                analysis.write_recording(&dir.join("analysis.rrd"))
            })?
        }
        None => output::write_trial_dir(&args.out, &id, |dir| {
            let mut tracks = track_table
                .to_dataframe()
                .map_err(|e| output::polars_err(dir, e))?;
            output::write_parquet(&dir.join("tracks.parquet"), &mut tracks)?;
            write_run_files(dir)
        })?,
    };
    Ok(RunOutcome {
        id,
        dir,
        preset: preset_name,
        run,
        kin,
        wave,
        mean_speed_mps,
        mean_activation_pct,
        json: outcome_json,
    })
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

fn key_parameters(p: &ControllerParams) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = vec![
        (
            "worm_length / circumcision".into(),
            format!("{} / {}", p.worm_length, p.circumcision),
        ),
        (
            "wie_left / wie_right".into(),
            format!("{} / {}", p.wie_left, p.wie_right),
        ),
        (
            "wee_long / wee_hoop".into(),
            format!("{} / {}", p.wee_long, p.wee_hoop),
        ),
        (
            "we_lml / lml_offset".into(),
            format!("{} / {}", p.we_lml, p.lml_offset),
        ),
        (
            "wei / wie_cross / wii".into(),
            format!("{} / {} / {}", p.wei, p.wie_cross, p.wii),
        ),
        (
            "sense_strength / cpg_strength".into(),
            format!("{} / {}", p.sense_strength, p.cpg_strength),
        ),
        (
            "dec_start / dec_center / dec_min".into(),
            format!("{} / {} / {}", p.dec_start, p.dec_center, p.dec_min),
        ),
        (
            "alpha / tau / dt".into(),
            format!("{} / {} / {}", p.alpha, p.tau, p.dt),
        ),
        ("noise ne / ni".into(), format!("{} / {}", p.ne, p.ni)),
    ];
    v.push(("blend".into(), short_debug(&p.blend)));
    v.push(("wie_schedule".into(), short_debug(&p.wie_schedule)));
    v.push(("tube".into(), short_debug(&p.tube)));
    v
}

/// A single-line `Debug` text, long data (per-element profiles, tables) cut.
fn short_debug<T: std::fmt::Debug>(x: &T) -> String {
    let s = format!("{x:?}");
    if s.chars().count() > 120 {
        let cut: String = s.chars().take(117).collect();
        format!("{cut}...")
    } else {
        s
    }
}

#[allow(clippy::too_many_arguments)]
fn run_summary_markdown(
    id: &str,
    preset: &str,
    p: &ControllerParams,
    run: &ControllerRun,
    wave: Option<&WaveMeasures>,
    speed_mps: f64,
    activation_pct: f64,
    json: &Value,
    warnings: &[String],
) -> String {
    let mut s = format!("# Controller run {id}\n\n");
    s.push_str(&format!(
        "Wilson-Cowan soft-body controller (ch. 8, 10, appendix), preset `{preset}`, {} steps of \
         {} elements. Scale: 1 element unit = {} mm, 1 step = {} ms (132 body elements at rest \
         length {} = 0.33 m).\n\n## Parameters\n\n",
        run.steps,
        run.n_elements,
        METRES_PER_UNIT * 1e3,
        SECONDS_PER_STEP * 1e3,
        p.rest_length
    ));
    s.push_str("| parameter | value |\n|---|---|\n");
    for (k, v) in key_parameters(p) {
        s.push_str(&format!("| {k} | `{}` |\n", v.replace('|', "\\|")));
    }
    s.push_str(&format!(
        "| noise | `{}` |\n\n## Measures\n\n| measure | value |\n|---|---|\n",
        json["noise"]
    ));
    s.push_str(&format!(
        "| mean speed (no slip at the widest point) | {speed_mps:.5} m/s |\n| mean activation \
         (E_long + E_circ, body elements) | {activation_pct:.2} % |\n"
    ));
    match wave {
        Some(w) => s.push_str(&format!(
            "| temporal frequency (+ head to tail) | {:+.5} cycles/step = {:+.3} Hz |\n| \
             spatial frequency | {:.3} waves/body length |\n| wave speed | {:+.5} body \
             lengths/step = {:+.3} body lengths/s |\n",
            w.temporal_frequency,
            w.temporal_frequency / SECONDS_PER_STEP,
            w.spatial_frequency,
            w.wave_speed,
            w.wave_speed / SECONDS_PER_STEP
        )),
        None => s.push_str("| wave measures | not available |\n"),
    }
    if let Some(w) = json.get("tube_windows").filter(|w| !w.is_null()) {
        let f = |k: &str, m: &str| w[k][m].as_f64().unwrap_or(f64::NAN);
        s.push_str(&format!(
            "| activation before / in the tube | {:.2} % / {:.2} % |\n| speed before / in the \
             tube | {:.5} / {:.5} m/s |\n",
            f("before_tube", "mean_activation_pct"),
            f("in_tube", "mean_activation_pct"),
            f("before_tube", "mean_speed_mps"),
            f("in_tube", "mean_speed_mps"),
        ));
    }
    s.push_str("\n## Thesis claims\n\n| claim (thesis) | this run |\n|---|---|\n");
    let (wl, wr) = (p.wie_left, p.wie_right);
    let direction = match wave {
        Some(w) if w.temporal_frequency > 0.0 => "head to tail",
        Some(w) if w.temporal_frequency < 0.0 => "tail to head",
        Some(_) => "static",
        None => "not measured",
    };
    let expected = if wl < wr {
        "head to tail (weaker WieLeft, toward the tail)"
    } else if wl > wr {
        "tail to head (weaker WieRight, toward the head)"
    } else {
        "static (equal inhibition)"
    };
    s.push_str(&format!(
        "| waves travel toward the weaker inhibition; equal inhibition gives a static wave \
         (Fig. 38, 39) | WieLeft {wl}, WieRight {wr}: expected {expected}, measured {direction} \
         |\n| the sum of the weights raises the spatial frequency (Fig. 39) | sum {}: {} \
         waves/body (compare runs or `controller sweep`) |\n",
        wl + wr,
        wave.map_or("-".into(), |w| format!("{:.3}", w.spatial_frequency))
    ));
    s.push_str(
        "| in the narrowing tube the closed loop lowers its mean activation relative to the \
         open loop, with little speed loss (Fig. 41, 42) | compare `run.json` of the \
         `--tube` runs of both presets (README) |\n",
    );
    if !warnings.is_empty() {
        s.push_str("\n## Warnings\n\n");
        for w in warnings {
            s.push_str(&format!("- {w}\n"));
        }
    }
    s
}

fn run_report(
    id: &str,
    p: &ControllerParams,
    run: &ControllerRun,
    kin: &BodyKinematics,
    wave: Option<&WaveMeasures>,
    warnings: &[String],
) -> peristalsis_reports::ControllerReport {
    let n = run.n_elements;
    let head_first = |a: StateArray| -> Vec<Vec<f64>> {
        (0..n)
            .rev()
            .map(|e| (0..run.steps).map(|s| run.get(a, s, e)).collect())
            .collect()
    };
    // Speed and activation exist from the first analysed row on: NaN before.
    let pad = |v: &[f64], scale: f64| -> Vec<f64> {
        let mut out = vec![f64::NAN; run.steps - kin.steps];
        out.extend(v.iter().map(|x| x * scale));
        out
    };
    peristalsis_reports::ControllerReport {
        title: id.to_string(),
        parameters: key_parameters(p),
        warnings: warnings.to_vec(),
        run: Some(peristalsis_reports::ControllerRun {
            time_s: run
                .time
                .iter()
                .map(|t| (t - 1.0) * SECONDS_PER_STEP)
                .collect(),
            e_long: head_first(StateArray::ELong),
            e_circ: head_first(StateArray::EHoop),
            speed_mps: pad(&kin.speed_smoothed, METRES_PER_UNIT / SECONDS_PER_STEP),
            mean_activation_percent: pad(&kin.activation_pct_smoothed, 1.0),
            wave: wave.map(|w| peristalsis_reports::WaveMeasures {
                temporal_frequency_hz: w.temporal_frequency / SECONDS_PER_STEP,
                spatial_frequency_per_body: w.spatial_frequency,
                wave_speed_body_lengths_per_s: w.wave_speed / SECONDS_PER_STEP,
            }),
        }),
        sweep: None,
    }
}

/// `sweep.parquet`: one row per cell, `wie_left`, `wie_right`, `temporal_frequency`
/// (cycles per step, + head to tail), `spatial_frequency` (waves per body length),
/// `wave_speed` (body lengths per step), and `temporal_frequency_hz`, `wave_speed_bl_per_s`
/// at the outputs' scale.
pub fn sweep_frame(s: &SweepResult) -> PolarsResult<DataFrame> {
    let rows = s.lefts.len() * s.rights.len();
    let mut wl = Vec::with_capacity(rows);
    let mut wr = Vec::with_capacity(rows);
    for &l in &s.lefts {
        for &r in &s.rights {
            wl.push(l);
            wr.push(r);
        }
    }
    DataFrame::new(
        rows,
        vec![
            Column::new("wie_left".into(), wl),
            Column::new("wie_right".into(), wr),
            Column::new("temporal_frequency".into(), s.temporal_frequency.clone()),
            Column::new("spatial_frequency".into(), s.spatial_frequency.clone()),
            Column::new("wave_speed".into(), s.wave_speed.clone()),
            Column::new(
                "temporal_frequency_hz".into(),
                s.temporal_frequency
                    .iter()
                    .map(|f| f / SECONDS_PER_STEP)
                    .collect::<Vec<f64>>(),
            ),
            Column::new(
                "wave_speed_bl_per_s".into(),
                s.wave_speed
                    .iter()
                    .map(|f| f / SECONDS_PER_STEP)
                    .collect::<Vec<f64>>(),
            ),
        ],
    )
}

fn grid(s: &SweepResult, v: &[f64], scale: f64) -> Vec<Vec<f64>> {
    (0..s.lefts.len())
        .map(|i| {
            (0..s.rights.len())
                .map(|j| v[s.index(i, j)] * scale)
                .collect()
        })
        .collect()
}

fn run_sweep(args: &ControllerSweepArgs) -> anyhow::Result<()> {
    let pa = &args.params;
    let preset: Preset = pa.preset.unwrap_or(PresetArg::OpenLoop).into();
    let params = load_params(preset, pa.config.as_deref())?;
    params
        .validate()
        .map_err(|e| controller_usage("controller parameters", e))?;
    let (lefts, rights) = (args.left.values(), args.right.values());
    let waves = WaveOptions::default();
    if pa.steps < waves.transient_steps + 20 {
        return Err(usage(format!(
            "--steps {}: expected at least {} ({} transient steps + 20 measured)",
            pa.steps,
            waves.transient_steps + 20,
            waves.transient_steps
        ))
        .into());
    }
    let id = args
        .id
        .clone()
        .unwrap_or_else(|| format!("controller-sweep-{}", preset.name()));
    if id.is_empty() || id.contains(['/', '\\']) || id.starts_with('.') {
        return Err(usage(format!("--id `{id}`: expected a plain folder name")).into());
    }
    let opts = SweepOptions {
        steps: pa.steps,
        seed: if pa.no_noise {
            None
        } else {
            Some(pa.seed.unwrap_or(0))
        },
        waves,
    };
    let cells = lefts.len() * rights.len();
    let bar = ProgressBar::new(cells as u64);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} runs [{elapsed_precise}, {per_sec}, ETA {eta}]",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs.unwrap_or(0))
        .build()
        .map_err(|e| usage(format!("--jobs: {e}")))?;
    let started = std::time::Instant::now();
    let result = pool
        .install(|| {
            controller::sweep_with_progress(&params, &lefts, &rights, &opts, &|| bar.inc(1))
        })
        .map_err(|e| controller_usage("controller sweep", e))?;
    bar.finish_and_clear();
    let elapsed = started.elapsed().as_secs_f64();

    let report = peristalsis_reports::ControllerReport {
        title: id.clone(),
        parameters: key_parameters(&params),
        warnings: Vec::new(),
        run: None,
        sweep: Some(peristalsis_reports::ControllerSweep {
            wie_left: lefts.clone(),
            wie_right: rights.clone(),
            temporal_frequency_hz: grid(
                &result,
                &result.temporal_frequency,
                1.0 / SECONDS_PER_STEP,
            ),
            spatial_frequency_per_body: grid(&result, &result.spatial_frequency, 1.0),
        }),
    };
    let html =
        peristalsis_reports::controller_html(&report).map_err(|e| PipelineError::Output {
            path: args.out.join(&id).join("report.html"),
            message: e.to_string(),
        })?;
    let summary = sweep_summary_markdown(&id, preset.name(), &params, &result, &opts, elapsed);
    let dir = output::write_trial_dir(&args.out, &id, |dir| {
        let mut df = sweep_frame(&result).map_err(|e| output::polars_err(dir, e))?;
        output::write_parquet(&dir.join("sweep.parquet"), &mut df)?;
        output::write_file(&dir.join("report.html"), html.as_bytes())?;
        output::write_file(&dir.join("summary.md"), summary.as_bytes())?;
        let rrd = dir.join("sweep.rrd");
        crate::controller_record::write_sweep_rrd(&rrd, &id, &result, SECONDS_PER_STEP).map_err(
            |e| PipelineError::Output {
                path: rrd.clone(),
                message: e.to_string(),
            },
        )
    })?;
    outln!(
        "controller sweep {id}: {cells} runs of {} steps in {elapsed:.1} s\nresults: {}",
        pa.steps,
        dir.display()
    );
    Ok(())
}

fn sweep_summary_markdown(
    id: &str,
    preset: &str,
    p: &ControllerParams,
    s: &SweepResult,
    opts: &SweepOptions,
    elapsed_s: f64,
) -> String {
    let mut out = format!(
        "# Controller sweep {id}\n\nWieLeft x WieRight map of Fig. 39, preset `{preset}`, {} x \
         {} runs of {} steps ({}), measured after {} transient steps on `{}`; {elapsed_s:.1} s.\n\n",
        s.lefts.len(),
        s.rights.len(),
        opts.steps,
        opts.seed.map_or("noise off".to_string(), |seed| format!(
            "noise seeds {seed} + cell index"
        )),
        opts.waves.transient_steps,
        opts.waves.array.name(),
    );
    out.push_str("## Parameters\n\n| parameter | value |\n|---|---|\n");
    for (k, v) in key_parameters(p) {
        out.push_str(&format!("| {k} | `{}` |\n", v.replace('|', "\\|")));
    }
    out.push_str(
        "\n## Cells\n\n| WieLeft | WieRight | temporal frequency (cycles/step, + head to tail) | \
         Hz | spatial frequency (waves/body) | wave speed (body lengths/step) |\n|---|---|---|---|---|---|\n",
    );
    for (i, &l) in s.lefts.iter().enumerate() {
        for (j, &r) in s.rights.iter().enumerate() {
            let k = s.index(i, j);
            out.push_str(&format!(
                "| {l} | {r} | {:+.5} | {:+.3} | {:.3} | {:+.5} |\n",
                s.temporal_frequency[k],
                s.temporal_frequency[k] / SECONDS_PER_STEP,
                s.spatial_frequency[k],
                s.wave_speed[k]
            ));
        }
    }
    // The claims of Fig. 38, 39 checked on the grid.
    let mut diag = 0;
    let mut diag_static = 0;
    let mut off = 0;
    let mut toward_weaker = 0;
    let mut moving = 0;
    for (i, &l) in s.lefts.iter().enumerate() {
        for (j, &r) in s.rights.iter().enumerate() {
            let f = s.temporal_frequency[s.index(i, j)];
            if (l - r).abs() < 1e-12 {
                diag += 1;
                diag_static += usize::from(f == 0.0);
            } else {
                off += 1;
                moving += usize::from(f != 0.0);
                toward_weaker += usize::from((l < r && f > 0.0) || (l > r && f < 0.0));
            }
        }
    }
    out.push_str(&format!(
        "\n## Thesis claims\n\n| claim (thesis) | this sweep |\n|---|---|\n| equal inhibition \
         gives a static wave (Fig. 39) | {diag_static} of {diag} diagonal cells static |\n| waves \
         travel toward the weaker inhibition (Fig. 38, 39) | {toward_weaker} of {moving} \
         off-diagonal cells with a travelling wave ({} of {off} without one) |\n| faster as the difference grows; the sum of the weights raises spatial \
         frequency (Fig. 39) | see the table and heatmaps |\n",
        off - moving
    ));
    out
}
