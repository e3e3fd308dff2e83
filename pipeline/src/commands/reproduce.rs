//! `peristalsis reproduce`: the thesis comparisons in one run (the Fig. 31 simulations,
//! the controller presets, the committed robot fixtures) and `reproduce.md`.

use std::path::PathBuf;

use clap::Args;

use crate::reproduce;

/// `peristalsis reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Simulated time of each simulation, s (the models' Fig. 31 figures use 9 s).
    #[arg(long, value_name = "S", default_value_t = 9.0)]
    pub duration: f64,
    /// Folder of the committed robot fixtures (`p2-*/trial.csv` below it).
    #[arg(long, value_name = "DIR", default_value = "fixtures")]
    pub fixtures: PathBuf,
    /// Skip the Rerun recordings.
    #[arg(long)]
    pub no_rrd: bool,
}

/// `peristalsis reproduce`.
pub fn run(args: &ReproduceArgs) -> anyhow::Result<()> {
    let options = reproduce::ReproduceOptions {
        duration_s: args.duration,
        fixtures: Some(args.fixtures.clone()),
        write_rrd: !args.no_rrd,
        ..reproduce::ReproduceOptions::default()
    };
    let controller = reproduce::controller_presets();
    let outcome = reproduce::reproduce(&args.out, &options, controller.as_deref())?;
    out!("{}", reproduce::reproduce_markdown(&options, &outcome));
    outln!("\nresults: {}", args.out.display());
    Ok(())
}
