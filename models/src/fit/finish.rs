//! The result at the optimum: each marker's offset, the position and velocity residual
//! statistics, and the standard errors and intervals.

use std::f64::consts::TAU;

use super::engine::{Engine, Nonlinear};
use super::normal::{Normal, normal_equations};
use super::options::FitOptions;
use super::problem::MarkerSeries;
use super::result::FitResult;
use super::status::FitStatus;
use super::uncertainty::uncertainty;
use crate::analytic::{StrainWave, WaveParams};

/// Velocity residual sums over all markers: squared residuals, and the sum, the sum of
/// squares and the count of the measured velocities.
#[derive(Debug, Default, Clone, Copy)]
struct VelocitySums {
    sse: f64,
    sum: f64,
    sumsq: f64,
    n: f64,
}

/// Offsets, residual statistics and standard errors at the optimum.
#[allow(clippy::too_many_arguments)] // the search's status and counts pass through unchanged
pub(super) fn finish(
    engine: &Engine<'_>,
    params: WaveParams,
    normal: Option<Normal>,
    status: FitStatus,
    iterations: u64,
    evaluations: u64,
    n_samples: usize,
    options: &FitOptions,
) -> FitResult {
    let problem = engine.problem;
    let wave = engine.wave_for(params.eps_floor);
    let nl = Nonlinear {
        cam_phase_rad: params.cam_phase_rad,
        cam_frequency_hz: params.cam_frequency_hz,
        eps_floor: params.eps_floor,
    };
    let mut offsets = Vec::with_capacity(problem.markers.len());
    let (mut rss, mut sst) = (0.0, 0.0);
    let mut velocity = VelocitySums::default();
    let mut model_buf: Vec<f64> = Vec::new();
    for (marker, samples) in problem.markers.iter().zip(&engine.full) {
        let fit = MarkerFit {
            engine,
            wave: &wave,
            nl: &nl,
            params: &params,
            marker,
        };
        offsets.push(fit.position_residuals(samples, &mut model_buf, &mut rss, &mut sst));
        fit.velocity_residuals(&mut velocity);
    }
    let VelocitySums {
        sse: v_sse,
        sum: v_sum,
        sumsq: v_sumsq,
        n: v_n,
    } = velocity;
    let v_sst = v_sumsq - if v_n > 0.0 { v_sum * v_sum / v_n } else { 0.0 };
    let normal = normal.unwrap_or_else(|| normal_equations(engine, &params, options));
    let (std_errors, intervals, interval_blocks) =
        uncertainty(engine, &params, &normal, rss, n_samples);
    FitResult {
        variant: engine.variant,
        status,
        params,
        std_errors,
        intervals,
        interval_blocks,
        offsets_m: offsets,
        rmse_position_m: (rss / n_samples.max(1) as f64).sqrt(),
        rmse_velocity_mps: if v_n > 0.0 {
            (v_sse / v_n).sqrt()
        } else {
            f64::NAN
        },
        r2_position: if sst > 0.0 { 1.0 - rss / sst } else { f64::NAN },
        r2_velocity: if v_sst > 0.0 {
            1.0 - v_sse / v_sst
        } else {
            f64::NAN
        },
        iterations,
        evaluations,
        n_samples,
    }
}

/// The fitted model at one marker.
struct MarkerFit<'f, 'a> {
    engine: &'f Engine<'a>,
    wave: &'f StrainWave,
    nl: &'f Nonlinear,
    params: &'f WaveParams,
    marker: &'f MarkerSeries<'a>,
}

impl MarkerFit<'_, '_> {
    /// The marker's offset (its mean residual without offset, NaN without samples); adds
    /// its squared position residuals to `rss` and its squared deviations from its mean
    /// position to `sst`. `model_buf` holds the model positions between the two passes.
    fn position_residuals(
        &self,
        samples: &[usize],
        model_buf: &mut Vec<f64>,
        rss: &mut f64,
        sst: &mut f64,
    ) -> f64 {
        let (engine, params, marker) = (self.engine, self.params, self.marker);
        let problem = engine.problem;
        let model_at = |i: usize| {
            let (a, b) = engine.basis(self.wave, self.nl, marker.phase_rad, problem.time_s[i]);
            params.q_strain * (a - params.q_slip * b)
        };
        let n = samples.len() as f64;
        let (mut resid_sum, mut y_sum) = (0.0, 0.0);
        model_buf.clear();
        for &i in samples {
            let m = model_at(i);
            model_buf.push(m);
            resid_sum += marker.x_m[i] - m;
            y_sum += marker.x_m[i];
        }
        let offset = if n > 0.0 { resid_sum / n } else { f64::NAN };
        let y_mean = if n > 0.0 { y_sum / n } else { 0.0 };
        for (&i, &m) in samples.iter().zip(model_buf.iter()) {
            let r = marker.x_m[i] - offset - m;
            *rss += r * r;
            *sst += (marker.x_m[i] - y_mean).powi(2);
        }
        offset
    }

    /// Adds the marker's velocity residuals against `V_wave Q_strain (eps(psi) - Q_slip)`
    /// at every sample with a finite measured velocity.
    fn velocity_residuals(&self, sums: &mut VelocitySums) {
        let (params, marker, nl, wave) = (self.params, self.marker, self.nl, self.wave);
        let problem = self.engine.problem;
        let v_wave = self.engine.wavelength_m * params.cam_frequency_hz;
        for (i, &v) in marker
            .velocity_mps
            .iter()
            .enumerate()
            .take(problem.time_s.len())
        {
            if !v.is_finite() {
                continue;
            }
            let psi =
                nl.cam_phase_rad + TAU * nl.cam_frequency_hz * problem.time_s[i] - marker.phase_rad;
            let model_v = v_wave * params.q_strain * (wave.strain(psi) - params.q_slip);
            sums.sse += (v - model_v).powi(2);
            sums.sum += v;
            sums.sumsq += v * v;
            sums.n += 1.0;
        }
    }
}
