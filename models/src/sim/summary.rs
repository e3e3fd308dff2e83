//! Measures of a simulation run that ch. 10.1 reports: speed in body lengths per second
//! (Fig. 31) and the peak segment strain against eq. 6-7.

use super::params::SimParams;
use super::run::SimRun;
use crate::error::ModelError;
use crate::fit::{self, FitOptions, FitProblem, FitResult, MarkerSeries, Variant};
use crate::signal;

/// Speed and strain measures of one run, taken over whole cam cycles after a settling time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimSummary {
    /// Start of the measured window, s.
    pub from_s: f64,
    /// End of the measured window (a whole number of cam cycles after `from_s`), s.
    pub to_s: f64,
    /// Mean speed of the centre of mass along +x, m/s.
    pub mean_speed_mps: f64,
    /// Mean body length (sum of the segments' axial lengths), m.
    pub mean_body_length_m: f64,
    /// `mean_speed_mps / mean_body_length_m`, body lengths/s (Fig. 31).
    pub speed_body_lengths_per_s: f64,
    /// Largest segment strain in the window, against the undeformed segment (eq. 6-5).
    pub peak_strain: f64,
    /// The eq. 6-7 prediction of the peak strain for the full cam stroke.
    pub predicted_peak_strain: f64,
    /// Share of foot samples in ground contact.
    pub contact_fraction: f64,
    /// Shortest segment (front to back node) in the window, m (Table 2: 0.073, one wave).
    pub min_segment_length_m: f64,
    /// Longest segment in the window, m (Table 2: 0.27, one wave).
    pub max_segment_length_m: f64,
    /// Retrograde motion (ch. 10.1): backward over forward travel of the feet in the window,
    /// summed over all feet and samples; 0 without any backward motion.
    pub retrograde_ratio: f64,
    /// The part of `retrograde_ratio` travelled while the foot touches the ground (slip of
    /// an anchor, rather than a lifted foot carried backwards).
    pub retrograde_in_contact_ratio: f64,
}

/// End of the whole cam cycles from `from_s` in a run ending at `end_s`, s; `None` if not
/// even one cycle fits.
pub(super) fn whole_cycles_to_s(params: &SimParams, from_s: f64, end_s: f64) -> Option<f64> {
    let period = 1.0 / params.cam_frequency_hz();
    let cycles = ((end_s - from_s) / period + 1e-9).floor();
    (cycles >= 1.0).then_some(from_s + cycles * period)
}

/// Mean over samples `i0..=i1` of the body length (the sum of `segment_length_m[segment]
/// [sample]` over segments), m.
pub(super) fn mean_body_length_m(segment_length_m: &[Vec<f64>], i0: usize, i1: usize) -> f64 {
    (i0..=i1)
        .map(|k| segment_length_m.iter().map(|s| s[k]).sum::<f64>())
        .sum::<f64>()
        / (i1 - i0 + 1) as f64
}

/// Fits the analytical model (eq. 3-10) jointly to the feet `feet` (segment indices) of a run
/// from `from_s` on: the run's geometry, actuator phases and cam frequency, velocities by a
/// Savitzky-Golay derivative over 11 samples.
pub(super) fn fit_feet(
    params: &SimParams,
    time_s: &[f64],
    foot_x_m: &[Vec<f64>],
    feet: &[usize],
    from_s: f64,
    variant: Variant,
    options: &FitOptions,
) -> Result<FitResult, ModelError> {
    let i0 = time_s
        .iter()
        .position(|&t| t >= from_s - 1e-12)
        .ok_or_else(|| ModelError::InsufficientData(format!("no sample after {from_s} s")))?;
    let time = &time_s[i0..];
    let tracks: Vec<(usize, &[f64], Vec<f64>)> = feet
        .iter()
        .filter_map(|&i| foot_x_m.get(i).map(|x| (i, x)))
        .map(|(i, x)| (i, &x[i0..], signal::savgol_derivative(&x[i0..], time, 11)))
        .collect();
    let geometry = params.robot_geometry();
    let problem = FitProblem {
        geometry,
        time_s: time,
        markers: tracks
            .iter()
            .map(|(i, x, v)| MarkerSeries {
                phase_rad: geometry.actuator_phase_rad(*i),
                x_m: x,
                velocity_mps: v,
            })
            .collect(),
        cam_frequency_hz: params.cam_frequency_hz(),
    };
    fit::fit(&problem, variant, options)
}

/// Forward and backward travel of the feet between two samples, summed over feet and steps.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct FootTravel {
    pub forward_m: f64,
    pub backward_m: f64,
    /// Backward travel while the foot touches the ground.
    pub backward_in_contact_m: f64,
}

impl FootTravel {
    /// Travel of `foot_x_m[foot][sample]` from sample `i0` to `i1`, with `contact` per foot
    /// and sample.
    pub(super) fn over(foot_x_m: &[Vec<f64>], contact: &[Vec<bool>], i0: usize, i1: usize) -> Self {
        let mut travel = Self::default();
        for (x, contact) in foot_x_m.iter().zip(contact) {
            for k in i0 + 1..=i1 {
                let dx = x[k] - x[k - 1];
                if dx >= 0.0 {
                    travel.forward_m += dx;
                } else {
                    travel.backward_m -= dx;
                    if contact[k] {
                        travel.backward_in_contact_m -= dx;
                    }
                }
            }
        }
        travel
    }
}

impl SimRun {
    /// Strain of segment `segment` per sample: `(length - e) / e` with `e` the undeformed
    /// segment length of eq. 6-6 (eq. 6-5), the analytical model's, also when
    /// `mesh_bar_length_m` gives the mesh another bar.
    pub fn segment_strain(&self, segment: usize) -> Vec<f64> {
        let e = self.params.rest_segment_length_m();
        self.segment_length_m
            .get(segment)
            .map_or_else(Vec::new, |l| l.iter().map(|x| (x - e) / e).collect())
    }

    /// Summary over whole cam cycles starting at `from_s`; `None` if the run has less than
    /// one full cycle after `from_s`.
    pub fn summary(&self, from_s: f64) -> Option<SimSummary> {
        let to_s = whole_cycles_to_s(&self.params, from_s, *self.time_s.last()?)?;
        let i0 = self.index_at(from_s)?;
        let i1 = self.index_at(to_s)?;
        if i1 <= i0 {
            return None;
        }
        let span = self.time_s[i1] - self.time_s[i0];
        let mean_speed_mps = (self.com_x_m[i1] - self.com_x_m[i0]) / span;
        let n = (i1 - i0 + 1) as f64;
        let mean_body_length_m = mean_body_length_m(&self.segment_length_m, i0, i1);
        let e = self.params.rest_segment_length_m();
        let peak_strain = self
            .segment_length_m
            .iter()
            .flat_map(|s| s[i0..=i1].iter())
            .fold(f64::NEG_INFINITY, |m, &l| m.max((l - e) / e));
        let (min_segment_length_m, max_segment_length_m) = self
            .segment_length_m
            .iter()
            .flat_map(|s| s[i0..=i1].iter())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &l| {
                (lo.min(l), hi.max(l))
            });
        let travel = FootTravel::over(&self.foot_x_m, &self.foot_contact, i0, i1);
        let contacts: usize = self
            .foot_contact
            .iter()
            .map(|c| c[i0..=i1].iter().filter(|&&b| b).count())
            .sum();
        Some(SimSummary {
            from_s: self.time_s[i0],
            to_s: self.time_s[i1],
            mean_speed_mps,
            mean_body_length_m,
            speed_body_lengths_per_s: mean_speed_mps / mean_body_length_m,
            peak_strain,
            predicted_peak_strain: self.params.predicted_peak_strain(),
            contact_fraction: contacts as f64 / (n * self.foot_contact.len() as f64),
            min_segment_length_m,
            max_segment_length_m,
            retrograde_ratio: travel.backward_m / travel.forward_m,
            retrograde_in_contact_ratio: travel.backward_in_contact_m / travel.forward_m,
        })
    }

    /// Fits the analytical model (eq. 3-10) jointly to the feet `feet` (segment indices, head
    /// = 0) from `from_s` on, as the pipeline fits robot markers.
    pub fn fit_feet(
        &self,
        from_s: f64,
        feet: &[usize],
        variant: Variant,
        options: &FitOptions,
    ) -> Result<FitResult, ModelError> {
        fit_feet(
            &self.params,
            &self.time_s,
            &self.foot_x_m,
            feet,
            from_s,
            variant,
            options,
        )
    }

    /// Index of the sample nearest `time_s`.
    fn index_at(&self, time_s: f64) -> Option<usize> {
        let first = *self.time_s.first()?;
        let last = self.time_s.len() - 1;
        let dt = if last > 0 {
            (self.time_s[last] - first) / last as f64
        } else {
            return Some(0);
        };
        let i = ((time_s - first) / dt).round();
        (i >= 0.0 && i <= last as f64).then_some(i as usize)
    }
}
