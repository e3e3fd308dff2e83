//! The profiled cost the search minimises: the residual sum of squares with the linear
//! parameters solved at every point, over the decoded nonlinear unknowns.

use std::f64::consts::TAU;

use argmin::core::CostFunction;

use super::engine::{Engine, Nonlinear, Subset};
use super::options::FitOptions;

/// The Nelder-Mead cost: profiled RSS over the nonlinear unknowns, scaled to O(1).
pub(super) struct ProfiledCost<'e, 'a> {
    pub(super) engine: &'e Engine<'a>,
    /// Reference time of the phase unknown, s: the phase is searched at the middle of the
    /// trial, where it is nearly uncorrelated with the frequency (at t = 0 the two form a
    /// narrow valley that Nelder-Mead crawls along).
    pub(super) t_ref_s: f64,
    base_frequency_hz: f64,
    frequency_window: f64,
    refine_frequency: bool,
    scale: f64,
    pub(super) evaluations: std::cell::Cell<u64>,
}

impl ProfiledCost<'_, '_> {
    /// Unknown vector layout: [cam phase at `t_ref_s` (rad), phase drift over half the trial
    /// from the frequency change (rad), floor]. Both phase-like unknowns are in radians so
    /// the simplex sees a well-conditioned cost.
    pub(super) fn decode(&self, p: &[f64]) -> (Nonlinear, f64) {
        let mut penalty = 0.0;
        let drift = if self.refine_frequency {
            p.get(1).copied().unwrap_or(0.0)
        } else {
            0.0
        };
        let mut rel = drift / (TAU * self.base_frequency_hz * self.t_ref_s.max(1e-9));
        if rel.abs() > self.frequency_window {
            penalty += (rel.abs() - self.frequency_window) * 1e3;
            rel = rel.clamp(-self.frequency_window, self.frequency_window);
        }
        let eps_floor = if self.engine.variant.fits_floor() {
            let raw = p.get(2).copied().unwrap_or(0.0);
            let clamped = self.engine.clamp_floor(raw);
            penalty += (raw - clamped).abs() * 10.0;
            Some(clamped)
        } else {
            None
        };
        let cam_frequency_hz = self.base_frequency_hz * (1.0 + rel);
        let nl = Nonlinear {
            cam_phase_rad: p.first().copied().unwrap_or(0.0)
                - TAU * cam_frequency_hz * self.t_ref_s,
            cam_frequency_hz,
            eps_floor,
        };
        (nl, penalty)
    }
}

impl CostFunction for ProfiledCost<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, p: &Self::Param) -> Result<f64, argmin::core::Error> {
        self.evaluations.set(self.evaluations.get() + 1);
        let (nl, penalty) = self.decode(p);
        let rss = self
            .engine
            .solve(&nl, Subset::Search)
            .map_or(f64::MAX / 4.0, |l| l.rss);
        Ok(rss / self.scale * (1.0 + penalty))
    }
}

impl<'e, 'a> ProfiledCost<'e, 'a> {
    /// The profiled cost of the search: the linear parameters solved at every point, the
    /// cost scaled by the first start's residual, the phase referred to mid-trial.
    pub(super) fn new(engine: &'e Engine<'a>, first: &Nonlinear, options: &FitOptions) -> Self {
        let problem = engine.problem;
        let scale = engine
            .solve(first, Subset::Search)
            .map_or(1.0, |l| l.rss.max(1e-30));
        let t_ref_s = 0.5
            * (problem.time_s.iter().copied().fold(f64::INFINITY, f64::min)
                + problem
                    .time_s
                    .iter()
                    .copied()
                    .fold(f64::NEG_INFINITY, f64::max));
        ProfiledCost {
            engine,
            t_ref_s,
            base_frequency_hz: problem.cam_frequency_hz,
            frequency_window: options.frequency_window,
            refine_frequency: options.refine_frequency,
            scale,
            evaluations: std::cell::Cell::new(0),
        }
    }
}
