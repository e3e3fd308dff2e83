//! `controller sweep`: the WieLeft x WieRight map of temporal and spatial frequency
//! (Fig. 39), every cell a run, in parallel; `sweep.parquet`, `sweep.rrd`, `report.html`,
//! `summary.md`.

use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use peristalsis_models::controller::{
    self, ControllerParams, Preset, SweepOptions, SweepResult, WaveOptions,
};
use polars::prelude::*;

use super::summary::key_parameters;
use super::{SECONDS_PER_STEP, controller_usage, usage};
use crate::error::PipelineError;
use crate::output;

/// A sweep: the parameters every cell starts from and the grid.
#[derive(Debug, Clone)]
pub struct SweepJob {
    /// The preset the parameters started from (named in the outputs).
    pub preset: Preset,
    /// Parameters with the config applied, validated.
    pub params: ControllerParams,
    /// WieLeft values.
    pub left: Vec<f64>,
    /// WieRight values.
    pub right: Vec<f64>,
    /// Steps of every run.
    pub steps: usize,
    /// Seed of the noise (None: noise off).
    pub seed: Option<u64>,
    /// Runs in parallel (None: the number of cores).
    pub jobs: Option<usize>,
    /// Sweep id: the output folder name.
    pub id: String,
    /// Output folder; the sweep goes to `<out>/<id>/`.
    pub out: PathBuf,
}

/// Runs the sweep and writes `<out>/<id>/`; returns the folder, the runs and the seconds
/// they took.
pub fn run_sweep(job: &SweepJob) -> anyhow::Result<(PathBuf, usize, f64)> {
    let waves = WaveOptions::default();
    if job.steps < waves.transient_steps + 20 {
        return Err(usage(format!(
            "--steps {}: expected at least {} ({} transient steps + 20 measured)",
            job.steps,
            waves.transient_steps + 20,
            waves.transient_steps
        ))
        .into());
    }
    super::check_id(&job.id)?;
    let opts = SweepOptions {
        steps: job.steps,
        seed: job.seed,
        waves,
    };
    let started = std::time::Instant::now();
    let result = sweep_cells(job, &opts)?;
    let elapsed = started.elapsed().as_secs_f64();
    let dir = write_sweep_folder(job, &result, &opts, elapsed)?;
    Ok((dir, job.left.len() * job.right.len(), elapsed))
}

/// Every cell of the grid on the job's threads, with a progress bar (hidden when stderr is
/// not a terminal).
fn sweep_cells(job: &SweepJob, opts: &SweepOptions) -> Result<SweepResult, PipelineError> {
    let cells = job.left.len() * job.right.len();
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
        .num_threads(job.jobs.unwrap_or(0))
        .build()
        .map_err(|e| usage(format!("--jobs: {e}")))?;
    let result = pool
        .install(|| {
            controller::sweep_with_progress(&job.params, &job.left, &job.right, opts, &|| {
                bar.inc(1)
            })
        })
        .map_err(|e| controller_usage("controller sweep", e))?;
    bar.finish_and_clear();
    Ok(result)
}

/// Writes `<out>/<id>/{sweep.parquet, report.html, summary.md, sweep.rrd}` atomically.
fn write_sweep_folder(
    job: &SweepJob,
    result: &SweepResult,
    opts: &SweepOptions,
    elapsed: f64,
) -> Result<PathBuf, PipelineError> {
    let id = &job.id;
    let report = peristalsis_reports::ControllerReport {
        title: id.clone(),
        parameters: key_parameters(&job.params),
        warnings: Vec::new(),
        run: None,
        sweep: Some(peristalsis_reports::ControllerSweep {
            wie_left: job.left.clone(),
            wie_right: job.right.clone(),
            temporal_frequency_hz: grid(result, &result.temporal_frequency, 1.0 / SECONDS_PER_STEP),
            spatial_frequency_per_body: grid(result, &result.spatial_frequency, 1.0),
        }),
    };
    let html =
        peristalsis_reports::controller_html(&report).map_err(|e| PipelineError::Output {
            path: job.out.join(id).join("report.html"),
            message: e.to_string(),
        })?;
    let summary = sweep_summary_markdown(id, job.preset.name(), &job.params, result, opts, elapsed);
    output::write_trial_dir(&job.out, id, |dir: &Path| {
        let mut df = sweep_frame(result).map_err(|e| output::polars_err(dir, e))?;
        output::write_parquet(&dir.join("sweep.parquet"), &mut df)?;
        output::write_file(&dir.join("report.html"), html.as_bytes())?;
        output::write_file(&dir.join("summary.md"), summary.as_bytes())?;
        let rrd = dir.join("sweep.rrd");
        super::rrd::write_sweep_rrd(&rrd, id, result, SECONDS_PER_STEP).map_err(|e| {
            PipelineError::Output {
                path: rrd.clone(),
                message: e.to_string(),
            }
        })
    })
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
