//! `peristalsis simulate`: the 2-D dynamic simulation of ch. 7, analyzed like a trial.

use std::path::PathBuf;

use clap::Args;
use peristalsis_models::sim::SimParams;

use crate::error::PipelineError;
use crate::simulation;
use crate::trial::AnalyzeOptions;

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
    params
        .validate()
        .map_err(|e| PipelineError::Usage(e.to_string()))?;
    Ok(params)
}

/// `peristalsis simulate`.
pub fn run(args: &SimulateArgs) -> anyhow::Result<()> {
    let params = params_from_args(args)?;
    let id = args
        .id
        .clone()
        .unwrap_or_else(|| simulation::default_id(&params));
    let options = simulation::SimulateOptions {
        analyze: AnalyzeOptions {
            write_rrd: !args.no_rrd,
            write_report: !args.no_report,
            ..AnalyzeOptions::default()
        },
        settle_s: args.settle,
    };
    let started = std::time::Instant::now();
    let outcome = simulation::run_simulation(&params, &id, &args.out, &options)?;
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
        crate::commands::analyze::short_table(&outcome.analysis, &outcome.dir)
    );
    tracing::info!(frames = d.n_frames(), "simulated and analyzed");
    Ok(())
}
