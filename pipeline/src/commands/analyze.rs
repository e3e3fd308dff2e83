//! `peristalsis analyze`: one trial through every stage (load, derive, fit, outputs), then
//! the short table on stdout.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use clap::{Args, ValueEnum};
use peristalsis_models::fit::Variant;

use crate::error::PipelineError;
use crate::trial::{self as analyze, AnalyzeOptions, FitMarkers};

/// A fit variant on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum VariantArg {
    /// Q_slip only.
    Slip,
    /// Q_strain only.
    Strain,
    /// Both Q factors.
    Both,
    /// Both plus the strain clipping plane.
    #[value(name = "both_clip", alias = "both-clip")]
    BothClip,
}

impl From<VariantArg> for Variant {
    fn from(v: VariantArg) -> Self {
        match v {
            VariantArg::Slip => Variant::Slip,
            VariantArg::Strain => Variant::Strain,
            VariantArg::Both => Variant::Both,
            VariantArg::BothClip => Variant::BothClip,
        }
    }
}

/// `peristalsis analyze`.
#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// The export to analyze: a marker export (WINanalyze, DeepLabCut, SLEAP, Tracker,
    /// Kinovea, DLTdv8; detected by content), an MCAP recording, or a trial video or frames
    /// folder (tracked first, as `peristalsis track` does).
    pub export: PathBuf,
    /// Trial metadata; default: `<export stem>.toml` beside the export, else `trial.toml`
    /// in its folder, else the thesis' Table 1 defaults.
    #[arg(long, value_name = "TOML")]
    pub meta: Option<PathBuf>,
    /// Output folder; the trial's results go to `<out>/<trial id>/`.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Fit variants to run (repeatable or comma-separated); default all four. The
    /// measured-strain fit (Fig. 34) always runs.
    #[arg(long = "variant", value_enum, value_delimiter = ',')]
    pub variants: Vec<VariantArg>,
    /// Fit the head marker alone instead of all markers jointly.
    #[arg(long)]
    pub head_only: bool,
    /// Skip the Rerun recording.
    #[arg(long)]
    pub no_rrd: bool,
    /// Skip the HTML report (`report.html`).
    #[arg(long)]
    pub no_report: bool,
    /// Print the fit results as JSON on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// For a damaged MCAP file: analyze the messages before the damage and mark the trial
    /// as salvaged (in the warnings, `fit.json` and the summary).
    #[arg(long)]
    pub salvage: bool,
}

/// Runs `peristalsis analyze`.
pub fn run(args: &AnalyzeArgs) -> anyhow::Result<()> {
    let mut options = AnalyzeOptions::default();
    if !args.variants.is_empty() {
        let mut variants: Vec<Variant> = args.variants.iter().map(|&v| v.into()).collect();
        variants.sort();
        variants.dedup();
        options.variants = variants;
    }
    if args.head_only {
        options.fit_markers = FitMarkers::Head;
    }
    options.write_rrd = !args.no_rrd;
    options.write_report = !args.no_report;
    let started = std::time::Instant::now();
    let trial =
        crate::trial::load::load_with_progress(&args.export, args.meta.as_deref(), args.salvage)?;
    let analysis = analyze::analyze_loaded(trial, &options)?;
    let dir = analysis.write(&args.out, &options)?;
    tracing::info!(elapsed_ms = started.elapsed().as_millis() as u64, dir = %dir.display(), "analyzed");
    if args.json {
        let json = serde_json::to_string_pretty(&analysis.fit_json())
            .context("serialising fit results")?;
        outln!("{json}");
    } else {
        out!("{}", short_table(&analysis, &dir));
    }
    let failed: Vec<&str> = analysis
        .fits
        .iter()
        .filter(|f| !f.converged())
        .map(|f| f.variant.name())
        .collect();
    if !failed.is_empty() && failed.len() == analysis.fits.len() {
        return Err(PipelineError::Analysis {
            path: args.export.clone(),
            message: format!("no fit variant converged ({})", failed.join(", ")),
        }
        .into());
    }
    Ok(())
}

/// The short table `analyze` prints.
pub fn short_table(a: &analyze::Analysis, dir: &Path) -> String {
    let d = &a.derived;
    let mut out = format!(
        "trial {}: {} frames, {} markers, {:.3} m/min ({:.2} body lengths/min), cycle {:.3} Hz\n",
        a.trial_id(),
        d.n_frames(),
        d.markers.len(),
        d.speed.mean_speed_m_per_min,
        d.speed.body_lengths_per_min,
        d.cycle.frequency_hz
    );
    // Q values: value, then the robust 95 % interval (the independent-residual standard
    // error is in fit.json and summary.md; it is too small under autocorrelated noise).
    out.push_str(&format!(
        "{:<16} {:>10} {:>26} {:>26} {:>26} {:>12} {:>14}\n",
        "variant",
        "status",
        "Q_strain [95 %]",
        "Q_slip [95 %]",
        "eps_floor [95 %]",
        "RMSE x mm",
        "RMSE v mm/s"
    ));
    for row in a.fit_rows() {
        let est = |e: Option<peristalsis_reports::Estimate>| match e {
            Some(e) => match e.ci95 {
                Some([low, high]) => format!("{:.4} [{:.4},{:.4}]", e.value, low, high),
                None => format!("{:.4}", e.value),
            },
            None => "-".into(),
        };
        if let Some(reason) = &row.failure {
            out.push_str(&format!("{:<16} {:>10}  {reason}\n", row.variant, "FAILED"));
            continue;
        }
        out.push_str(&format!(
            "{:<16} {:>10} {:>26} {:>26} {:>26} {:>12} {:>14.2}\n",
            row.variant,
            "ok",
            est(row.q_strain),
            est(row.q_slip),
            est(row.eps_floor),
            row.rmse_position_m
                .map_or("-".into(), |r| format!("{:.3}", r * 1e3)),
            row.rmse_velocity_mps * 1e3
        ));
    }
    for w in a.warnings() {
        out.push_str(&format!("warning: {w}\n"));
    }
    out.push_str(&format!("results: {}\n", dir.display()));
    out
}
