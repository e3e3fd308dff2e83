//! `peristalsis controller run|sweep`: the Wilson-Cowan controller of ch. 8 as comparison
//! runs, and the WieLeft x WieRight map of Fig. 39.

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};
use peristalsis_models::controller::{self, Fig40Profile, Preset};

use crate::controller::{
    ControllerJob, NoiseSource, SweepJob, default_run_id, resolve_params, run_controller, run_sweep,
};
use crate::error::PipelineError;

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
            let done = run_controller(&args.job()?)?;
            out!("{}", done.short_report());
        }
        ControllerCommand::Sweep(args) => {
            let (dir, cells, elapsed) = run_sweep(&args.job()?)?;
            outln!(
                "controller sweep {}: {cells} runs of {} steps in {elapsed:.1} s\nresults: {}",
                dir.file_name()
                    .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
                args.params.steps,
                dir.display()
            );
        }
    }
    Ok(())
}

impl ControllerRunArgs {
    /// The run these flags ask for (preset closed-loop unless given).
    pub fn job(&self) -> Result<ControllerJob, PipelineError> {
        let pa = &self.params;
        let preset: Preset = pa.preset.unwrap_or(PresetArg::ClosedLoop).into();
        let profile = self.profile.map(Fig40Profile::from);
        let params = resolve_params(
            preset,
            pa.config.as_deref(),
            profile,
            self.tube,
            self.schedule_file.as_deref(),
        )?;
        let noise = match (&self.noise_file, pa.no_noise) {
            (Some(path), _) => NoiseSource::File(path.clone()),
            (None, true) => NoiseSource::Off,
            (None, false) => NoiseSource::Seeded(pa.seed.unwrap_or(0)),
        };
        Ok(ControllerJob {
            preset,
            profile,
            tube: self.tube,
            params,
            steps: pa.steps,
            id: self
                .id
                .clone()
                .unwrap_or_else(|| default_run_id(preset, profile, self.tube, &noise)),
            noise,
            out: self.out.clone(),
        })
    }
}

impl ControllerSweepArgs {
    /// The sweep these flags ask for (preset open-loop unless given).
    pub fn job(&self) -> Result<SweepJob, PipelineError> {
        let pa = &self.params;
        let preset: Preset = pa.preset.unwrap_or(PresetArg::OpenLoop).into();
        let params = resolve_params(preset, pa.config.as_deref(), None, false, None)?;
        Ok(SweepJob {
            preset,
            params,
            left: self.left.values(),
            right: self.right.values(),
            steps: pa.steps,
            seed: (!pa.no_noise).then(|| pa.seed.unwrap_or(0)),
            jobs: self.jobs,
            id: self
                .id
                .clone()
                .unwrap_or_else(|| format!("controller-sweep-{}", preset.name())),
            out: self.out.clone(),
        })
    }
}
