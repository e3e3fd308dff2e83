//! The measured-strain fit (Fig. 34): `Q_slip` alone from measured strain and velocity.

use nalgebra::DMatrix;

use super::status::implausibility;
use crate::error::{ModelError, check};
use crate::robust::{CycleBlocks, Interval95, block_sandwich};

/// Result of the measured-strain mode (Fig. 34): `v = V_wave (eps_measured - Q_slip)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredStrainFit {
    /// Fitted slip.
    pub q_slip: f64,
    /// Its standard error (independent residuals assumed: too small under autocorrelation).
    pub q_slip_se: f64,
    /// Autocorrelation-robust 95 % interval of `Q_slip` (cam-cycle blocks); `None` for
    /// trials with fewer than [`crate::robust::MIN_BLOCKS`] blocks.
    pub q_slip_ci95: Option<Interval95>,
    /// Blocks of the interval (0: none).
    pub blocks: usize,
    /// Velocity RMSE, m/s.
    pub rmse_velocity_mps: f64,
    /// Coefficient of determination of velocities.
    pub r2_velocity: f64,
    /// Samples used.
    pub n_samples: usize,
}

/// Fits `Q_slip` alone to `velocity = V_wave (local strain - Q_slip)` over all markers
/// (Fig. 34, Q_strain not needed because the strain is measured). Closed-form least squares.
/// `strain[k][i]` and `velocity_mps[k][i]` are marker `k` at `time_s[i]`; the cam frequency
/// lays out the blocks of the robust interval.
pub fn fit_measured_strain(
    wave_speed_mps: f64,
    time_s: &[f64],
    cam_frequency_hz: f64,
    strain: &[&[f64]],
    velocity_mps: &[&[f64]],
) -> Result<MeasuredStrainFit, ModelError> {
    check(
        wave_speed_mps.is_finite() && wave_speed_mps > 0.0,
        "wave_speed_mps",
        wave_speed_mps,
        "> 0 m/s",
    )?;
    // One pass of shifted sums (about the first slip sample, against cancellation): with
    // d = e - v/V per sample, the least-squares slip is mean(d) and the residual
    // v - V (e - q) is -V (d - q).
    let blocks = CycleBlocks::new(time_s, cam_frequency_hz);
    let n_blocks = blocks.map_or(0, |b| b.count());
    // Per block: sum of (d - d0) and count.
    let mut block_sums = vec![(0.0, 0.0); n_blocks];
    let (mut n, mut sum_d, mut sum_dd, mut sum_v, mut sum_vv) = (0usize, 0.0, 0.0, 0.0, 0.0);
    let mut d0 = None;
    for (e, v) in strain.iter().zip(velocity_mps) {
        for ((&t, &e), &v) in time_s.iter().zip(e.iter()).zip(v.iter()) {
            if !(t.is_finite() && e.is_finite() && v.is_finite()) {
                continue;
            }
            let d = e - v / wave_speed_mps;
            let shift = *d0.get_or_insert(d);
            let x = d - shift;
            n += 1;
            sum_d += x;
            sum_dd += x * x;
            sum_v += v;
            sum_vv += v * v;
            if let Some(b) = blocks {
                let block = &mut block_sums[b.index(t)];
                block.0 += x;
                block.1 += 1.0;
            }
        }
    }
    if n < 3 {
        return Err(ModelError::InsufficientData(format!(
            "{n} samples with both strain and velocity"
        )));
    }
    let nf = n as f64;
    let mean_x = sum_d / nf;
    let q = d0.unwrap_or(0.0) + mean_x;
    let sse = wave_speed_mps.powi(2) * (sum_dd - nf * mean_x * mean_x).max(0.0);
    let sst = sum_vv - sum_v * sum_v / nf;
    let s2 = sse / (n - 1) as f64;
    if let Some(why) = implausibility(None, q, None, (sse / nf).sqrt()) {
        return Err(ModelError::InsufficientData(format!(
            "the least-squares slip is not physical: {why}"
        )));
    }
    // q is a mean: J = 1 per sample, so H = n and the sandwich is the batch-means variance
    // of the block sums of d - q.
    let block_scores: Vec<Vec<f64>> = block_sums
        .iter()
        .map(|&(sum, count)| vec![sum - count * mean_x])
        .collect();
    let q_slip_ci95 = blocks.and_then(|b| {
        let cov = block_sandwich(&DMatrix::from_element(1, 1, 1.0 / nf), &block_scores)?;
        Interval95::around(q, b.critical_value() * cov[(0, 0)].max(0.0).sqrt())
    });
    Ok(MeasuredStrainFit {
        q_slip: q,
        q_slip_se: (s2 / nf).sqrt() / wave_speed_mps,
        q_slip_ci95,
        blocks: n_blocks,
        rmse_velocity_mps: (sse / nf).sqrt(),
        r2_velocity: if sst > 0.0 { 1.0 - sse / sst } else { f64::NAN },
        n_samples: n,
    })
}
