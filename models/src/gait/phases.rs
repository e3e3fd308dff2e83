//! Stance (anchored) and swing phases of one marker from its forward ground speed: the
//! threshold ([`stance_threshold_mps`]), the samples classified ([`classify_samples`]),
//! the samples at the ends of the data not trusted ([`trust_inner_samples`]), runs of one
//! phase ([`phase_runs`]), phases too short to be real removed ([`drop_short_phases`]) and
//! the time of each change ([`transition_time_s`]).

use serde::Serialize;

use crate::gait::GaitOptions;
use crate::signal;

/// The phase of a marker at one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Anchored: the forward ground speed is below the stance threshold (a marker sliding
    /// backwards is in stance too: that is slip).
    Stance,
    /// Moving forward at or above the threshold.
    Swing,
    /// No velocity (a gap), or a phase too short to tell at a gap or an end of the trial.
    Unknown,
}

impl Phase {
    /// `stance`, `swing`, `unknown` (as in `derived.parquet`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Stance => "stance",
            Self::Swing => "swing",
            Self::Unknown => "unknown",
        }
    }
}

/// The quantile of a marker's forward velocity that stands for its swing speed: high
/// enough to be a swing speed at duty factors up to 0.9, low enough that a few glitched
/// samples do not set it.
pub const SWING_SPEED_QUANTILE: f64 = 0.95;

/// The marker's stance threshold, m/s: `stance_speed_mps` when set, else
/// `stance_speed_fraction` of its swing speed (the [`SWING_SPEED_QUANTILE`] of its
/// forward velocity). NaN when the marker has no finite velocity.
pub fn stance_threshold_mps(velocity_mps: &[f64], options: &GaitOptions) -> f64 {
    match options.stance_speed_mps {
        Some(v) => v,
        None => signal::quantile(velocity_mps, SWING_SPEED_QUANTILE)
            .map_or(f64::NAN, |q| options.stance_speed_fraction * q),
    }
}

/// Stance below the threshold, swing at or above it, unknown where the velocity is not
/// finite.
pub fn classify_samples(velocity_mps: &[f64], threshold_mps: f64) -> Vec<Phase> {
    velocity_mps
        .iter()
        .map(|&v| {
            if !v.is_finite() || !threshold_mps.is_finite() {
                Phase::Unknown
            } else if v < threshold_mps {
                Phase::Stance
            } else {
                Phase::Swing
            }
        })
        .collect()
}

/// Marks the first and last `edge` samples of every stretch of known samples unknown: their
/// velocity comes from a shrunken smoothing window (at the last sample a 3-point or
/// one-sided fit), several times noisier than inside, so a phase there would be a guess.
pub fn trust_inner_samples(phases: &mut [Phase], edge: usize) {
    if edge == 0 {
        return;
    }
    let n = phases.len();
    let mut i = 0;
    while i < n {
        if phases[i] == Phase::Unknown {
            i += 1;
            continue;
        }
        let start = i;
        while i < n && phases[i] != Phase::Unknown {
            i += 1;
        }
        let len = i - start;
        let cut = edge.min(len);
        for p in &mut phases[start..start + cut] {
            *p = Phase::Unknown;
        }
        for p in &mut phases[i - edge.min(len)..i] {
            *p = Phase::Unknown;
        }
    }
}

/// A run of samples `start..end` of one phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PhaseRun {
    /// The phase.
    pub phase: Phase,
    /// First sample.
    pub start: usize,
    /// One past the last sample.
    pub end: usize,
}

impl PhaseRun {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.end - self.start
    }

    /// Whether the run holds no sample.
    pub fn is_empty(&self) -> bool {
        self.end == self.start
    }

    /// Whether the phase is stance or swing.
    pub fn is_known(&self) -> bool {
        self.phase != Phase::Unknown
    }
}

/// The maximal runs of equal phase, in order.
pub fn phase_runs(phases: &[Phase]) -> Vec<PhaseRun> {
    let mut runs: Vec<PhaseRun> = Vec::new();
    for (i, &phase) in phases.iter().enumerate() {
        match runs.last_mut() {
            Some(run) if run.phase == phase => run.end = i + 1,
            _ => runs.push(PhaseRun {
                phase,
                start: i,
                end: i + 1,
            }),
        }
    }
    runs
}

/// Removes phases shorter than `min_len` samples, so that noise neither creates nor
/// splits a cycle:
///
/// 1. a short run between two runs of the other phase is absorbed by them (the three
///    become one), shortest first, so a flicker at a real change leaves the change where
///    the longer side puts it;
/// 2. a short known run at an end of the trial or next to a gap becomes unknown: whether it
///    is a phase or a flicker cannot be told, and a change after it is not a seen change.
///
/// Runs of equal phase that end up side by side are joined.
pub fn drop_short_phases(runs: Vec<PhaseRun>, min_len: usize) -> Vec<PhaseRun> {
    let mut runs = runs;
    absorb_short_interior_runs(&mut runs, min_len);
    for run in &mut runs {
        if run.is_known() && run.len() < min_len {
            // Only edge runs are left short after step 1.
            run.phase = Phase::Unknown;
        }
    }
    join_equal_neighbours(runs)
}

/// Step 1 of [`drop_short_phases`], shortest run first (ties: the earlier one). The runs
/// form a doubly linked list; a heap holds the short interior candidates, entries made
/// stale by a merge are skipped when popped.
fn absorb_short_interior_runs(runs: &mut Vec<PhaseRun>, min_len: usize) {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let n = runs.len();
    if n < 3 || min_len <= 1 {
        return;
    }
    let mut prev: Vec<Option<usize>> = (0..n).map(|i| i.checked_sub(1)).collect();
    let mut next: Vec<Option<usize>> = (0..n).map(|i| (i + 1 < n).then_some(i + 1)).collect();
    let mut alive = vec![true; n];
    let interior =
        |runs: &[PhaseRun], prev: &[Option<usize>], next: &[Option<usize>], k: usize| match (
            prev[k], next[k],
        ) {
            (Some(p), Some(q)) => {
                runs[k].is_known()
                    && runs[p].is_known()
                    && runs[q].is_known()
                    && runs[p].phase != runs[k].phase
                    && runs[q].phase == runs[p].phase
            }
            _ => false,
        };
    let mut heap: BinaryHeap<Reverse<(usize, usize)>> = (0..n)
        .filter(|&k| runs[k].len() < min_len && interior(runs, &prev, &next, k))
        .map(|k| Reverse((runs[k].len(), k)))
        .collect();
    while let Some(Reverse((len, k))) = heap.pop() {
        if !alive[k] || runs[k].len() != len || !interior(runs, &prev, &next, k) {
            continue;
        }
        let (Some(p), Some(q)) = (prev[k], next[k]) else {
            continue;
        };
        // p absorbs k and q.
        runs[p].end = runs[q].end;
        alive[k] = false;
        alive[q] = false;
        next[p] = next[q];
        if let Some(r) = next[q] {
            prev[r] = Some(p);
        }
        if runs[p].len() < min_len && interior(runs, &prev, &next, p) {
            heap.push(Reverse((runs[p].len(), p)));
        }
        // p's neighbours may have become interior short runs between known runs.
        for j in [prev[p], next[p]].into_iter().flatten() {
            if runs[j].len() < min_len && interior(runs, &prev, &next, j) {
                heap.push(Reverse((runs[j].len(), j)));
            }
        }
    }
    let mut kept = Vec::with_capacity(n);
    for (k, run) in runs.iter().enumerate() {
        if alive[k] {
            kept.push(*run);
        }
    }
    *runs = kept;
}

/// Joins neighbouring runs of one phase.
fn join_equal_neighbours(runs: Vec<PhaseRun>) -> Vec<PhaseRun> {
    let mut out: Vec<PhaseRun> = Vec::with_capacity(runs.len());
    for run in runs {
        match out.last_mut() {
            Some(last) if last.phase == run.phase => last.end = run.end,
            _ => out.push(run),
        }
    }
    out
}

/// The phase of every sample after [`drop_short_phases`].
pub fn phases_of_runs(runs: &[PhaseRun], n: usize) -> Vec<Phase> {
    let mut out = vec![Phase::Unknown; n];
    for run in runs {
        for p in &mut out[run.start..run.end.min(n)] {
            *p = run.phase;
        }
    }
    out
}

/// When the phase changes at sample `i` (the first sample of the new phase): where the
/// velocity crosses the threshold between samples `i - 1` and `i`, linearly interpolated,
/// s. Falls back to the midpoint when the two samples do not straddle the threshold (a
/// change placed there by [`drop_short_phases`] always does; this only guards rounding).
pub fn transition_time_s(
    time_s: &[f64],
    velocity_mps: &[f64],
    threshold_mps: f64,
    i: usize,
) -> f64 {
    let (ta, tb) = (time_s[i - 1], time_s[i]);
    let (va, vb) = (
        velocity_mps[i - 1] - threshold_mps,
        velocity_mps[i] - threshold_mps,
    );
    let u = va / (va - vb);
    if u.is_finite() && (0.0..=1.0).contains(&u) {
        ta + u * (tb - ta)
    } else {
        0.5 * (ta + tb)
    }
}

#[cfg(test)]
mod tests {
    use super::Phase::{Stance as S, Swing as W, Unknown as U};
    use super::*;

    fn expand(runs: &[(Phase, usize)]) -> Vec<Phase> {
        runs.iter()
            .flat_map(|&(p, n)| std::iter::repeat_n(p, n))
            .collect()
    }

    fn lengths(runs: &[PhaseRun]) -> Vec<(Phase, usize)> {
        runs.iter().map(|r| (r.phase, r.len())).collect()
    }

    // Guards the classification: below the threshold is stance (backward slip too), at or
    // above it swing, NaN unknown.
    #[test]
    fn samples_below_the_threshold_are_stance() {
        let v = [-0.01, 0.0, 0.02, 0.05, f64::NAN, 0.049];
        assert_eq!(classify_samples(&v, 0.05), vec![S, S, S, W, U, S]);
    }

    // Guards the threshold: a fraction of the 95th percentile of the forward velocity, or
    // the sidecar's absolute value. 0..=100 mm/s in 1 mm/s steps: the 95th percentile is
    // 95 mm/s, half of it 47.5 mm/s.
    #[test]
    fn threshold_is_a_fraction_of_the_swing_speed() {
        let v: Vec<f64> = (0..=100).map(|i| f64::from(i) * 1e-3).collect();
        let options = GaitOptions::default();
        assert!((stance_threshold_mps(&v, &options) - 0.0475).abs() < 1e-12);
        let fixed = GaitOptions {
            stance_speed_mps: Some(0.01),
            ..options
        };
        assert_eq!(stance_threshold_mps(&v, &fixed), 0.01);
        assert!(stance_threshold_mps(&[f64::NAN], &options).is_nan());
    }

    // Guards the removal of flickers: a 2-sample swing inside stance and a 1-sample stance
    // inside swing are absorbed (minimum 3 samples); the 6-sample stance at the end stays.
    #[test]
    fn short_interior_phases_are_absorbed() {
        let phases = expand(&[(S, 10), (W, 2), (S, 8), (W, 10), (S, 1), (W, 5), (S, 6)]);
        let runs = drop_short_phases(phase_runs(&phases), 3);
        assert_eq!(lengths(&runs), vec![(S, 20), (W, 16), (S, 6)]);
    }

    // Guards the shortest-first order: stance 10, swing 2, stance 1, swing 10. The 1-sample
    // stance goes first (swing 2 + 1 + 10 = 13), so the change is after stance 10.
    #[test]
    fn shortest_flicker_is_absorbed_first() {
        let phases = expand(&[(S, 10), (W, 2), (S, 1), (W, 10)]);
        let runs = drop_short_phases(phase_runs(&phases), 3);
        assert_eq!(lengths(&runs), vec![(S, 10), (W, 13)]);
    }

    // Guards the edges: a short run at the start of the trial or next to a gap is unknown
    // (not a seen phase); the runs beside a gap are not joined across it.
    #[test]
    fn short_runs_at_edges_and_gaps_become_unknown() {
        let phases = expand(&[(W, 2), (S, 10), (U, 4), (W, 1), (S, 9), (W, 2)]);
        let runs = drop_short_phases(phase_runs(&phases), 3);
        assert_eq!(
            lengths(&runs),
            vec![(U, 2), (S, 10), (U, 5), (S, 9), (U, 2)]
        );
        assert_eq!(phases_of_runs(&runs, 28)[10..17], [S, S, U, U, U, U, U]);
    }

    // Guards the trust in the inner samples: 2 at each end of each stretch (the trial's ends
    // and either side of a gap) become unknown; a stretch of 3 is unknown whole.
    #[test]
    fn stretch_edges_are_not_trusted() {
        let mut p = expand(&[(S, 6), (U, 1), (W, 3), (U, 2), (S, 5)]);
        trust_inner_samples(&mut p, 2);
        assert_eq!(p, expand(&[(U, 2), (S, 2), (U, 10), (S, 1), (U, 2)]));
    }

    // Guards the change time: v goes 0.02 -> 0.08 m/s between t = 1.00 and 1.01 s, the
    // threshold 0.05 is crossed half way, at 1.005 s.
    #[test]
    fn change_time_is_interpolated() {
        let t = [1.0, 1.01];
        let v = [0.02, 0.08];
        assert!((transition_time_s(&t, &v, 0.05, 1) - 1.005).abs() < 1e-12);
        // Not straddling (cannot happen after drop_short_phases): the midpoint.
        assert!((transition_time_s(&t, &[0.06, 0.08], 0.05, 1) - 1.005).abs() < 1e-12);
    }
}
