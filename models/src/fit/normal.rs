//! The Gauss-Newton normal equations at a parameter point, offsets profiled out: the
//! fitted unknowns, `J_c^T J_c`, `J_c^T r` and the per-block scores of the intervals.

use std::f64::consts::TAU;

use nalgebra::DMatrix;

use super::engine::{Engine, Nonlinear};
use super::options::FitOptions;
use super::problem::MarkerSeries;
use crate::analytic::{StrainWave, WaveParams};

/// Parameters of a variant in the order used for the Jacobian.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Unknown {
    QStrain,
    QSlip,
    Floor,
    Phase,
    Frequency,
}

/// Gauss-Newton normal equations at `params` on every sample, offsets profiled out:
/// `J_c^T J_c` and `J_c^T r` with per-marker centred Jacobian columns, and the same score
/// `J_c^T r` summed per time block (all markers together, since model error is shared).
pub(super) struct Normal {
    pub(super) unknowns: Vec<Unknown>,
    pub(super) jtj: DMatrix<f64>,
    pub(super) jtr: Vec<f64>,
    pub(super) block_scores: Vec<Vec<f64>>,
}

/// Per-block sums of one marker: `sum j r`, `sum j`, `sum r`, count. The centred score of a
/// block is `sum (j - mean_j)(r - mean_r)` over its samples, which these give once the
/// marker's means (its offset and its mean Jacobian row) are known.
#[derive(Debug, Clone, Copy, Default)]
struct BlockSums {
    jr: [f64; 5],
    j: [f64; 5],
    r: f64,
    n: f64,
}

impl BlockSums {
    /// Sums of the given values.
    fn new(jr: [f64; 5], j: [f64; 5], r: f64, n: f64) -> Self {
        Self { jr, j, r, n }
    }
}

/// Adds what the running sums gained since `mark` to block `open` (nothing while no block
/// is open, `open == usize::MAX`).
fn close_block(blocks: &mut [BlockSums], open: usize, now: &BlockSums, mark: &BlockSums) {
    if let Some(block) = blocks.get_mut(open) {
        for k in 0..5 {
            block.jr[k] += now.jr[k] - mark.jr[k];
            block.j[k] += now.j[k] - mark.j[k];
        }
        block.r += now.r - mark.r;
        block.n += now.n - mark.n;
    }
}

/// The unknowns the normal equations fit: the variant's factors, the floor when the plane
/// is active, the phase and (when refined) the frequency.
fn unknowns_of(engine: &Engine<'_>, params: &WaveParams, options: &FitOptions) -> Vec<Unknown> {
    let variant = engine.variant;
    let mut unknowns = Vec::new();
    if variant.fits_strain() {
        unknowns.push(Unknown::QStrain);
    }
    if variant.fits_slip() {
        unknowns.push(Unknown::QSlip);
    }
    let floor_active = params
        .eps_floor
        .is_some_and(|f| f > engine.eps_range.0 + 1e-6);
    if variant.fits_floor() && floor_active {
        unknowns.push(Unknown::Floor);
    }
    unknowns.push(Unknown::Phase);
    if options.refine_frequency {
        unknowns.push(Unknown::Frequency);
    }
    unknowns
}

/// Gauss-Newton normal equations at `params` on every sample, offsets profiled out (see
/// [`Normal`]).
pub(super) fn normal_equations(
    engine: &Engine<'_>,
    params: &WaveParams,
    options: &FitOptions,
) -> Normal {
    let unknowns = unknowns_of(engine, params, options);
    let p = unknowns.len();
    let problem = engine.problem;
    let base = Nonlinear {
        cam_phase_rad: params.cam_phase_rad,
        cam_frequency_hz: params.cam_frequency_hz,
        eps_floor: params.eps_floor,
    };
    let wave = engine.wave_for(params.eps_floor);
    let mut jtj = DMatrix::<f64>::zeros(p, p);
    let mut jtr = vec![0.0; p];
    let n_blocks = engine.blocks.map_or(0, |b| b.count());
    let mut block_scores = vec![vec![0.0; p]; n_blocks];
    let mut blocks = vec![BlockSums::default(); n_blocks];
    let slots: Vec<usize> = unknowns.iter().map(|&u| u as usize).collect();
    let model = Linearised {
        engine,
        wave: &wave,
        base,
        q: params.q_strain,
        s: params.q_slip,
        slots: &slots,
    };
    for (marker, samples) in problem.markers.iter().zip(&engine.full) {
        let n = samples.len() as f64;
        if n < 1.0 {
            continue;
        }
        blocks.fill(BlockSums::default());
        let sums = model.marker_sums(marker, samples, &mut blocks);
        sums.add_block_scores(&mut block_scores, &blocks, n, p);
        sums.add_centred(&mut jtj, &mut jtr, n, p);
    }
    Normal {
        unknowns,
        jtj,
        jtr,
        block_scores,
    }
}

/// The model at the parameters of the normal equations, linearised sample by sample.
struct Linearised<'f, 'a> {
    engine: &'f Engine<'a>,
    wave: &'f StrainWave,
    base: Nonlinear,
    /// `Q_strain`.
    q: f64,
    /// `Q_slip`.
    s: f64,
    /// The `Unknown` index of each fitted unknown, in the order of the equations.
    slots: &'f [usize],
}

/// One marker's running sums over its samples: per fitted unknown `sum j`, `sum j r` and
/// the upper triangle of `sum j j^T`, and `sum r`.
struct MarkerSums {
    sum: [f64; 5],
    sum_jr: [f64; 5],
    sum_r: f64,
    cross: [[f64; 5]; 5],
}

impl Linearised<'_, '_> {
    /// The model position (offset excluded) of a marker of phase `phase_rad` at time `t`
    /// and its derivative by every unknown, in `Unknown` order: the basis of
    /// `Engine::basis` and the Jacobian from one table lookup.
    #[inline(always)]
    fn at(&self, phase_rad: f64, t: f64) -> (f64, [f64; 5]) {
        let (engine, base, q, s) = (self.engine, &self.base, self.q, self.s);
        let psi = base.cam_phase_rad + TAU * base.cam_frequency_hz * t - phase_rad;
        let point = self.wave.evaluate(psi);
        let a = engine.lambda_per_rad * point.integral;
        let b = engine.wavelength_m * base.cam_frequency_hz * t;
        let model = q * (a - s * b);
        let phase_slope = q * engine.lambda_per_rad * point.strain;
        let all = [
            a - s * b,
            -q * b,
            // d/d floor of (lambda/2pi) E(psi) is (lambda/2pi) times the clipped measure
            // of [0, psi]; the constant at psi(t = 0) is absorbed by the offsets.
            q * engine.lambda_per_rad * point.clipped_measure,
            phase_slope,
            phase_slope * TAU * t - q * s * engine.wavelength_m * t,
        ];
        (model, all)
    }

    /// Sums the Jacobian rows and residuals of one marker's samples, and adds each cam-cycle
    /// block's share of them to `blocks` (which start at zero).
    #[inline]
    fn marker_sums(
        &self,
        marker: &MarkerSeries<'_>,
        samples: &[usize],
        blocks: &mut [BlockSums],
    ) -> MarkerSums {
        let problem = self.engine.problem;
        let p = self.slots.len();
        // At most five unknowns: fixed arrays keep the per-sample accumulation in registers.
        let mut row = [0.0; 5];
        let mut sum = [0.0; 5];
        let mut sum_jr = [0.0; 5];
        let mut sum_r = 0.0;
        let mut cross = [[0.0; 5]; 5];
        // A block's sums are differences of the running sums at its ends: the per-sample
        // cost is two comparisons (summing into the blocks sample by sample cost 12 % of a
        // fit, and splitting the loop into per-block runs 28 % of this function's
        // instructions). Any time order works: a sample outside the open block closes it.
        let (mut open, mut open_from, mut open_to) = (usize::MAX, f64::INFINITY, f64::NEG_INFINITY);
        let mut mark = BlockSums::default();
        let mut taken = 0.0;
        for &i in samples {
            let t = problem.time_s[i];
            if let Some(cycles) = self.engine.blocks
                && !(t >= open_from && t < open_to)
            {
                let running = BlockSums::new(sum_jr, sum, sum_r, taken);
                close_block(blocks, open, &running, &mark);
                mark = running;
                open = cycles.index(t);
                (open_from, open_to) = cycles.bounds(open);
            }
            let (model, all) = self.at(marker.phase_rad, t);
            let residual = marker.x_m[i] - model;
            // Every derivative, in `Unknown` order; `row` takes the fitted ones.
            for (slot, &k) in row.iter_mut().zip(self.slots) {
                *slot = all[k];
            }
            sum_r += residual;
            for r in 0..p {
                sum[r] += row[r];
                sum_jr[r] += row[r] * residual;
                for c in r..p {
                    cross[r][c] += row[r] * row[c];
                }
            }
            taken += 1.0;
        }
        close_block(
            blocks,
            open,
            &BlockSums::new(sum_jr, sum, sum_r, taken),
            &mark,
        );
        MarkerSums {
            sum,
            sum_jr,
            sum_r,
            cross,
        }
    }
}

impl MarkerSums {
    /// Adds each block's centred score of this marker (`n` samples, `p` unknowns) to
    /// `block_scores`.
    #[inline]
    fn add_block_scores(
        &self,
        block_scores: &mut [Vec<f64>],
        blocks: &[BlockSums],
        n: f64,
        p: usize,
    ) {
        let (sum, sum_r) = (&self.sum, self.sum_r);
        // sum_b (j - mj)(r - mr) = jr - mj r - mr j + n mj mr, with the marker's means.
        let mean_r = sum_r / n;
        for (score, block) in block_scores.iter_mut().zip(blocks) {
            for r in 0..p {
                let mean_j = sum[r] / n;
                score[r] += block.jr[r] - mean_j * block.r - mean_r * block.j[r]
                    + block.n * mean_j * mean_r;
            }
        }
    }

    /// Adds this marker's centred `J^T r` and `J^T J` (`n` samples, `p` unknowns).
    #[inline]
    fn add_centred(&self, jtj: &mut DMatrix<f64>, jtr: &mut [f64], n: f64, p: usize) {
        let (sum, sum_jr, sum_r, cross) = (&self.sum, &self.sum_jr, self.sum_r, &self.cross);
        for r in 0..p {
            jtr[r] += sum_jr[r] - sum[r] * sum_r / n;
            for c in r..p {
                let centred = cross[r][c] - sum[r] * sum[c] / n;
                jtj[(r, c)] += centred;
                if c != r {
                    jtj[(c, r)] += centred;
                }
            }
        }
    }
}
