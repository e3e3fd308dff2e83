//! The WieLeft x WieRight map of Fig. 39: temporal and spatial frequency of the open network
//! over a grid of the two descending inhibition weights, one run per cell, in parallel
//! (rayon).

use rayon::prelude::*;

use super::ControllerError;
use super::engine::{Engine, Noise, RunOptions, StateArray};
use super::params::ControllerParams;
use super::schedule::WieSchedule;
use super::waves::{WaveMeasures, WaveOptions, measures_from};

/// Options of [`sweep`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepOptions {
    /// Steps per run.
    pub steps: usize,
    /// `None`: noise off; `Some(seed)`: cell `i` (row-major) uses seed `seed + i`.
    pub seed: Option<u64>,
    /// How each run is measured.
    pub waves: WaveOptions,
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions {
            steps: 1800,
            seed: None,
            waves: WaveOptions::default(),
        }
    }
}

/// Measures over the grid, row-major: cell `(i, j)` at `i * rights.len() + j` has
/// `WieLeft = lefts[i]`, `WieRight = rights[j]`.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepResult {
    /// `WieLeft` values (rows).
    pub lefts: Vec<f64>,
    /// `WieRight` values (columns).
    pub rights: Vec<f64>,
    /// Signed temporal frequency per cell (cycles per step, + head to tail).
    pub temporal_frequency: Vec<f64>,
    /// Spatial frequency per cell (waves per body length).
    pub spatial_frequency: Vec<f64>,
    /// Wave speed per cell (body lengths per step).
    pub wave_speed: Vec<f64>,
}

impl SweepResult {
    /// Index of cell `(i, j)`.
    pub fn index(&self, i: usize, j: usize) -> usize {
        i * self.rights.len() + j
    }
}

/// `n` values from `a` to `b` inclusive (`n = 1` gives `a`).
pub fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![a],
        _ => (0..n)
            .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
            .collect(),
    }
}

/// The sweep, without progress reports.
pub fn sweep(
    params: &ControllerParams,
    lefts: &[f64],
    rights: &[f64],
    opts: &SweepOptions,
) -> Result<SweepResult, ControllerError> {
    sweep_with_progress(params, lefts, rights, opts, &|| {})
}

/// The sweep, calling `progress()` once per finished cell (from worker threads).
pub fn sweep_with_progress(
    params: &ControllerParams,
    lefts: &[f64],
    rights: &[f64],
    opts: &SweepOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<SweepResult, ControllerError> {
    params.validate()?;
    for (name, v) in lefts
        .iter()
        .map(|v| ("lefts", *v))
        .chain(rights.iter().map(|v| ("rights", *v)))
    {
        if !v.is_finite() {
            return Err(ControllerError::InvalidParameter {
                name,
                value: v,
                expected: "finite weights",
            });
        }
    }
    let margin = opts.waves.margin.unwrap_or(params.lr_spread);
    let cells: Vec<(usize, f64, f64)> = lefts
        .iter()
        .flat_map(|&l| rights.iter().map(move |&r| (l, r)))
        .enumerate()
        .map(|(i, (l, r))| (i, l, r))
        .collect();
    let measures: Vec<WaveMeasures> = cells
        .par_iter()
        .map(|&(i, l, r)| {
            let p = ControllerParams {
                wie_left: l,
                wie_right: r,
                wie_schedule: WieSchedule::Constant,
                ..params.clone()
            };
            let m = cell(&p, i, opts, margin);
            progress();
            m
        })
        .collect::<Result<_, _>>()?;
    Ok(SweepResult {
        lefts: lefts.to_vec(),
        rights: rights.to_vec(),
        temporal_frequency: measures.iter().map(|m| m.temporal_frequency).collect(),
        spatial_frequency: measures.iter().map(|m| m.spatial_frequency).collect(),
        wave_speed: measures.iter().map(|m| m.wave_speed).collect(),
    })
}

/// One cell: a run recording only the measured array after the transients.
fn cell(
    p: &ControllerParams,
    i: usize,
    opts: &SweepOptions,
    margin: usize,
) -> Result<WaveMeasures, ControllerError> {
    let mut engine = Engine::new(p)?;
    let n = p.worm_length;
    let skip = opts.waves.transient_steps.min(opts.steps);
    let keep = opts.steps - skip;
    let mut data = Vec::with_capacity(keep * n);
    let mut time = Vec::with_capacity(keep);
    let mut s = 0;
    let run = RunOptions {
        steps: opts.steps,
        noise: match opts.seed {
            None => Noise::Off,
            Some(seed) => Noise::Seeded(seed.wrapping_add(i as u64)),
        },
    };
    let array: StateArray = opts.waves.array;
    engine.run(&run, |e, t, _| {
        if s >= skip {
            data.extend_from_slice(e.state(array));
            time.push(t);
        }
        s += 1;
    })?;
    measures_from(&data, &time, n, margin, &opts.waves)
}
