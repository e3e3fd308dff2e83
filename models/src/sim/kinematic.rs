//! Rigid no-slip kinematics of the segmented body: the reference that separates what the
//! dynamic simulation owes to its segments from what it owes to its softness (ch. 10.1).
//!
//! Every segment is the rigid rhombus of Fig. 20 (eq. 6-4 with the simulation's bar) at
//! exactly the hoop eq. 7-1 commands, and all nodes stay on one straight axis, so the feet of
//! the tallest segments are the lowest points of the body and stand on the ground. A foot on
//! the ground does not move. With three waves on twelve segments, the segments one wavelength
//! apart have the same phase and stand at the same time; if the wavelength between them
//! changes length ([`wavelength_length_range_m`]) they cannot all stand still, and their mean
//! position is held (equal and opposite slip). No mass, no friction, no sag.
//!
//! The continuous model of ch. 3 has a moving anchor and gives every wave count the same
//! speed; twelve rigid segments already give Fig. 31's ordering (docs/science/simulation.md, "Rigid no-slip
//! reference").

use super::actuation::eq_7_1_length_m;
use super::params::{SimError, SimParams};
use super::summary::{FootTravel, fit_feet, mean_body_length_m, whole_cycles_to_s};
use crate::error::ModelError;
use crate::fit::{FitOptions, FitResult, Variant};

/// Two hoops closer than this stand together, m (the equal phases of three waves differ
/// only by rounding).
const SAME_HEIGHT_M: f64 = 1e-9;

/// Foot tracks of the rigid body, sampled at `output_rate_hz` from t = 0 (no start-up ramp:
/// the commands are eq. 7-1 from the first sample). Indexed `[segment][sample]`, head first.
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicRun {
    /// The parameters (geometry, cam, sampling; the dynamic ones are unused).
    pub params: SimParams,
    /// Sample times, s.
    pub time_s: Vec<f64>,
    /// Foot x per segment, m (+x the direction of travel, the first anchors' mean at 0).
    pub foot_x_m: Vec<Vec<f64>>,
    /// Whether each foot stands on the ground.
    pub anchored: Vec<Vec<bool>>,
    /// Axial length of each segment, m.
    pub segment_length_m: Vec<Vec<f64>>,
}

/// Axial length of a rigid segment with hoop `height_m`, m: the other diagonal of the
/// rhombus of side `bar_m` (eq. 6-4); 0 where the hoop is longer than the diagonal.
fn rhombus_length_m(bar_m: f64, height_m: f64) -> f64 {
    let diagonal = 2.0 * bar_m;
    (diagonal * diagonal - height_m * height_m).max(0.0).sqrt()
}

/// Runs the rigid kinematics for `params` (validated first).
pub fn rigid_kinematics(params: &SimParams) -> Result<KinematicRun, SimError> {
    params.validate()?;
    let n = params.n_segments;
    let bar = params.bar_length_m();
    let n_samples = (params.duration_s * params.output_rate_hz).floor() as usize + 1;
    let mut run = KinematicRun {
        params: params.clone(),
        time_s: Vec::with_capacity(n_samples),
        foot_x_m: vec![Vec::with_capacity(n_samples); n],
        anchored: vec![Vec::with_capacity(n_samples); n],
        segment_length_m: vec![Vec::with_capacity(n_samples); n],
    };
    let mut heights = vec![0.0; n];
    let mut relative = vec![0.0; n];
    let mut previous: Option<(Vec<bool>, Vec<f64>)> = None;
    for k in 0..n_samples {
        let t = k as f64 / params.output_rate_hz;
        // Feet relative to the head node: each at the middle of its rhombus.
        let mut node_x = 0.0;
        for i in 0..n {
            heights[i] = eq_7_1_length_m(params, i, t);
            let length = rhombus_length_m(bar, heights[i]);
            relative[i] = node_x - 0.5 * length;
            node_x -= length;
            run.segment_length_m[i].push(length);
        }
        let tallest = heights.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let standing: Vec<bool> = heights
            .iter()
            .map(|&h| h >= tallest - SAME_HEIGHT_M)
            .collect();
        // Feet that stood before and still stand keep their mean position; at a hand-over
        // without such a foot, the new anchors keep theirs from the last sample.
        let offset = match &previous {
            None => -mean_where(&relative, &standing),
            Some((stood, last_x)) => {
                let still: Vec<bool> = standing.iter().zip(stood).map(|(&a, &b)| a && b).collect();
                let mask = if still.contains(&true) {
                    &still
                } else {
                    &standing
                };
                let shift: Vec<f64> = last_x.iter().zip(&relative).map(|(x, r)| x - r).collect();
                mean_where(&shift, mask)
            }
        };
        let x: Vec<f64> = relative.iter().map(|r| r + offset).collect();
        run.time_s.push(t);
        for i in 0..n {
            run.foot_x_m[i].push(x[i]);
            run.anchored[i].push(standing[i]);
        }
        previous = Some((standing, x));
    }
    Ok(run)
}

/// Mean of `values` where `mask` holds (at least one does: the tallest segment).
fn mean_where(values: &[f64], mask: &[bool]) -> f64 {
    let (sum, count) = values
        .iter()
        .zip(mask)
        .filter(|(_, m)| **m)
        .fold((0.0, 0.0), |(s, c), (v, _)| (s + v, c + 1.0));
    sum / count
}

/// Shortest and longest length of one wavelength of the rigid body over a cam cycle, m: the
/// sum of `n_segments / n_waves` consecutive segments (eq. 6-4 of eq. 7-1), sampled at 0.1
/// degree of cam angle. Feet one wavelength apart have the same phase; whenever this length
/// changes, at least one of them must slip.
pub fn wavelength_length_range_m(params: &SimParams) -> (f64, f64) {
    let per_wave = (params.n_segments / params.n_waves.max(1)).max(1);
    let bar = params.bar_length_m();
    let period_s = 1.0 / params.cam_frequency_hz();
    let steps = 3600;
    (0..steps)
        .map(|j| {
            let t = period_s * j as f64 / steps as f64;
            (0..per_wave)
                .map(|i| rhombus_length_m(bar, eq_7_1_length_m(params, i, t)))
                .sum::<f64>()
        })
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), l| {
            (lo.min(l), hi.max(l))
        })
}

impl KinematicRun {
    /// Index of the first sample at or after `time_s`.
    fn index_from(&self, time_s: f64) -> Option<usize> {
        self.time_s.iter().position(|&t| t >= time_s - 1e-12)
    }

    /// Window of whole cam cycles from `from_s`: first and last sample index.
    fn window(&self, from_s: f64) -> Option<(usize, usize)> {
        let to_s = whole_cycles_to_s(&self.params, from_s, *self.time_s.last()?)?;
        let i0 = self.index_from(from_s)?;
        let i1 = self.index_from(to_s)?;
        (i1 > i0).then_some((i0, i1))
    }

    /// Mean speed of the feet over whole cam cycles from `from_s`, in body lengths per second
    /// (the mean body length over the same window); `None` if less than a cycle remains.
    pub fn speed_body_lengths_per_s(&self, from_s: f64) -> Option<f64> {
        let (i0, i1) = self.window(from_s)?;
        let n = self.foot_x_m.len() as f64;
        let moved: f64 = self.foot_x_m.iter().map(|x| x[i1] - x[i0]).sum::<f64>() / n;
        let speed_mps = moved / (self.time_s[i1] - self.time_s[i0]);
        Some(speed_mps / mean_body_length_m(&self.segment_length_m, i0, i1))
    }

    /// Backward over forward travel of the feet over whole cam cycles from `from_s` (as
    /// [`super::summary::SimSummary::retrograde_ratio`]).
    pub fn retrograde_ratio(&self, from_s: f64) -> Option<f64> {
        let (i0, i1) = self.window(from_s)?;
        let travel = FootTravel::over(&self.foot_x_m, &self.anchored, i0, i1);
        Some(travel.backward_m / travel.forward_m)
    }

    /// Fits the analytical model (eq. 3-10) to all feet from `from_s` on, as the simulation's
    /// feet are fitted ([`super::SimRun::fit_feet`]).
    pub fn fit(
        &self,
        from_s: f64,
        variant: Variant,
        options: &FitOptions,
    ) -> Result<FitResult, ModelError> {
        let feet: Vec<usize> = (0..self.foot_x_m.len()).collect();
        fit_feet(
            &self.params,
            &self.time_s,
            &self.foot_x_m,
            &feet,
            from_s,
            variant,
            options,
        )
    }
}
