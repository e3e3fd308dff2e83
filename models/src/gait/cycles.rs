//! The cycles of one marker: from one stance onset to the next ([`marker_cycles`]), each
//! with its cycle time, duty factor, stride, backward slip during stance and swing speed.
//! A stance's position is the straight line fitted to the middle of it
//! ([`stance_line`]), so that tracking noise and the landing and lift-off at its ends do not
//! enter the stride and the slip.

use serde::Serialize;

use crate::gait::phases::{Phase, PhaseRun, transition_time_s};

/// Share of a stance trimmed at either end before its line is fitted: the landing and the
/// lift-off, where the marker still moves forward, are not slip.
pub const STANCE_CORE_TRIM: f64 = 0.2;

/// One complete cycle of one marker: a stance from its onset, then a swing, up to the next
/// stance onset. Times in s, lengths in m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Cycle {
    /// Marker index, head first.
    pub marker: usize,
    /// Number of the cycle among the marker's complete cycles, from 0.
    pub index: usize,
    /// Stance onset, s.
    pub start_s: f64,
    /// Swing onset (lift-off), s.
    pub swing_start_s: f64,
    /// The next stance onset, s.
    pub end_s: f64,
    /// `end_s - start_s`.
    pub cycle_time_s: f64,
    /// Time anchored, s.
    pub stance_time_s: f64,
    /// Time in swing, s.
    pub swing_time_s: f64,
    /// Stance time over cycle time.
    pub duty_factor: f64,
    /// Displacement from this stance to the next (each at its onset, on its fitted line), m.
    pub stride_length_m: f64,
    /// How far the marker slides backwards while anchored (positive = backward), m.
    pub stance_slip_m: f64,
    /// Displacement from lift-off to the next stance onset over the swing time, m/s.
    pub swing_speed_mps: f64,
    /// `1 - stride / lossless model stride` (eq. 2-1); NaN without a model stride.
    pub slip_ratio: f64,
}

/// The cycles of one marker and what was left out.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MarkerCycles {
    /// Complete cycles, in time order.
    pub cycles: Vec<Cycle>,
    /// Pieces of a cycle left out: at the ends of the trial and next to gaps.
    pub partial: usize,
    /// Every stance onset seen (a swing before it, no gap between), s.
    pub onsets_s: Vec<f64>,
}

/// The series of one marker the cycles are measured on.
#[derive(Debug, Clone, Copy)]
pub struct MarkerSeries<'a> {
    /// Marker index.
    pub marker: usize,
    /// Frame times, s.
    pub time_s: &'a [f64],
    /// Position along the direction of travel, m (NaN in gaps).
    pub x_m: &'a [f64],
    /// Forward velocity, m/s.
    pub velocity_mps: &'a [f64],
    /// The stance threshold, m/s.
    pub threshold_mps: f64,
}

impl MarkerSeries<'_> {
    /// The time the phase changes into run `runs[k]` (a seen change: `runs[k - 1]` is the
    /// other known phase), else the time of the run's first sample.
    fn start_s(&self, runs: &[PhaseRun], k: usize) -> f64 {
        if k > 0 && runs[k - 1].is_known() && runs[k].is_known() {
            transition_time_s(
                self.time_s,
                self.velocity_mps,
                self.threshold_mps,
                runs[k].start,
            )
        } else {
            self.time_s[runs[k].start]
        }
    }

    /// The time run `runs[k]` ends: the next run's start, else its last sample's time.
    fn end_s(&self, runs: &[PhaseRun], k: usize) -> f64 {
        if k + 1 < runs.len() {
            self.start_s(runs, k + 1)
        } else {
            self.time_s[runs[k].end - 1]
        }
    }
}

/// A stance's position over time: `x(t) = x_mid + slope (t - t_mid)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StanceLine {
    /// Time the line is centred on, s.
    pub t_mid_s: f64,
    /// Position there, m.
    pub x_mid_m: f64,
    /// Velocity, m/s.
    pub slope_mps: f64,
}

impl StanceLine {
    /// The position at `t_s`.
    pub fn at(&self, t_s: f64) -> f64 {
        self.x_mid_m + self.slope_mps * (t_s - self.t_mid_s)
    }
}

/// The least-squares line through the finite samples of `run` between `from_s` and `to_s`
/// shortened by [`STANCE_CORE_TRIM`] at either end; all of the run's samples when the core
/// holds fewer than 3; `None` with fewer than 2 finite samples.
pub fn stance_line(
    s: &MarkerSeries<'_>,
    run: &PhaseRun,
    from_s: f64,
    to_s: f64,
) -> Option<StanceLine> {
    let trim = STANCE_CORE_TRIM * (to_s - from_s);
    let (lo, hi) = (from_s + trim, to_s - trim);
    let pick = |core: bool| -> Vec<(f64, f64)> {
        (run.start..run.end)
            .filter(|&i| s.x_m[i].is_finite())
            .filter(|&i| !core || (lo..=hi).contains(&s.time_s[i]))
            .map(|i| (s.time_s[i], s.x_m[i]))
            .collect()
    };
    let mut points = pick(true);
    if points.len() < 3 {
        points = pick(false);
    }
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let t_mid = points.iter().map(|p| p.0).sum::<f64>() / n;
    let x_mid = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - t_mid).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - t_mid) * (p.1 - x_mid)).sum();
    (sxx > 0.0).then(|| StanceLine {
        t_mid_s: t_mid,
        x_mid_m: x_mid,
        slope_mps: sxy / sxx,
    })
}

/// The complete cycles of one marker from its phase runs (after
/// [`crate::gait::phases::drop_short_phases`]). A cycle is stance run `a` with a swing
/// before it (so its onset is seen), the swing `a + 1` and the stance `a + 2`, all known:
/// a gap anywhere in it leaves it out. In each stretch of known runs between gaps (or the
/// ends), the piece before the first seen onset and the piece after the last one are
/// partial cycles; a stretch without a seen onset is one partial cycle.
pub fn marker_cycles(s: &MarkerSeries<'_>, runs: &[PhaseRun]) -> MarkerCycles {
    let mut out = MarkerCycles::default();
    let mut k = 0;
    while k < runs.len() {
        if !runs[k].is_known() {
            k += 1;
            continue;
        }
        let mut end = k;
        while end < runs.len() && runs[end].is_known() {
            end += 1;
        }
        stretch_cycles(s, runs, k, end, &mut out);
        k = end;
    }
    out
}

/// The cycles of the stretch `runs[from..to]` of known, alternating runs.
fn stretch_cycles(
    s: &MarkerSeries<'_>,
    runs: &[PhaseRun],
    from: usize,
    to: usize,
    out: &mut MarkerCycles,
) {
    // Stance runs whose onset is seen: a swing before them within the stretch.
    let onsets: Vec<usize> = (from + 1..to)
        .filter(|&k| runs[k].phase == Phase::Stance && runs[k - 1].phase == Phase::Swing)
        .collect();
    out.onsets_s
        .extend(onsets.iter().map(|&k| s.start_s(runs, k)));
    if onsets.is_empty() {
        out.partial += 1;
        return;
    }
    out.partial += 2;
    for pair in onsets.windows(2) {
        let (a, c) = (pair[0], pair[1]);
        // Alternating known runs: c = a + 2, and a + 1 is the swing.
        debug_assert_eq!(c, a + 2);
        let start_s = s.start_s(runs, a);
        let swing_start_s = s.start_s(runs, a + 1);
        let end_s = s.start_s(runs, c);
        let this = stance_line(s, &runs[a], start_s, swing_start_s);
        let next = stance_line(s, &runs[c], end_s, s.end_s(runs, c));
        let nan = f64::NAN;
        let (stride, slip, swing_speed) = match (this, next) {
            (Some(l), Some(m)) => (
                m.at(end_s) - l.at(start_s),
                l.at(start_s) - l.at(swing_start_s),
                (m.at(end_s) - l.at(swing_start_s)) / (end_s - swing_start_s),
            ),
            (Some(l), None) => (nan, l.at(start_s) - l.at(swing_start_s), nan),
            _ => (nan, nan, nan),
        };
        let cycle_time_s = end_s - start_s;
        out.cycles.push(Cycle {
            marker: s.marker,
            index: out.cycles.len(),
            start_s,
            swing_start_s,
            end_s,
            cycle_time_s,
            stance_time_s: swing_start_s - start_s,
            swing_time_s: end_s - swing_start_s,
            duty_factor: (swing_start_s - start_s) / cycle_time_s,
            stride_length_m: stride,
            stance_slip_m: slip,
            swing_speed_mps: swing_speed,
            slip_ratio: nan,
        });
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::gait::phases::{classify_samples, drop_short_phases, phase_runs};

    /// A marker sampled at 10 Hz: stance (sliding back 1 mm/s) for 6 samples, swing
    /// (100 mm/s) for 4, three times over, starting in swing for 2 samples.
    fn hand_marker() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let pattern: Vec<f64> =
            std::iter::repeat_n(0.1, 2)
                .chain((0..3).flat_map(|_| {
                    std::iter::repeat_n(-0.001, 6).chain(std::iter::repeat_n(0.1, 4))
                }))
                .collect();
        let t: Vec<f64> = (0..pattern.len()).map(|i| i as f64 * 0.1).collect();
        // Position: the integral of the velocity pattern (sample i moves by v_i * 0.1 s).
        let mut x = vec![0.0];
        for v in &pattern[..pattern.len() - 1] {
            x.push(x.last().unwrap() + v * 0.1);
        }
        (t, x, pattern)
    }

    // Guards the cycle measures by hand. Samples: swing 0-1, stance 2-7, swing 8-11,
    // stance 12-17, swing 18-21, stance 22-27, swing 28-31; threshold 0.0495 m/s, half way between the stance and
    // the swing velocity, so each change is half way between two samples:
    // stance onsets at 1.5, 11.5, 21.5 (x 0.1 s), lift-offs at 7.5, 17.5. Two complete
    // cycles of 1.0 s, stance 0.6 s: duty 0.6. The stance line slides at -1 mm/s, so the
    // slip over 0.6 s is 0.6 mm; the stride is the net advance per cycle,
    // 4 x 10 mm - 6 x 0.1 mm = 39.4 mm; the swing from line to line covers 39.4 + 0.6 mm
    // in 0.4 s: 100 mm/s. Partial pieces: before the first onset and after the last.
    #[test]
    fn cycle_measures_by_hand() {
        let (t, x, v) = hand_marker();
        let runs = drop_short_phases(phase_runs(&classify_samples(&v, 0.0495)), 2);
        let s = MarkerSeries {
            marker: 0,
            time_s: &t,
            x_m: &x,
            velocity_mps: &v,
            threshold_mps: 0.0495,
        };
        let mc = marker_cycles(&s, &runs);
        assert_eq!(mc.cycles.len(), 2);
        assert_eq!(mc.partial, 2);
        assert_eq!(mc.onsets_s.len(), 3);
        for (j, c) in mc.cycles.iter().enumerate() {
            assert!((c.start_s - (0.15 + j as f64)).abs() < 1e-9, "{c:?}");
            assert!((c.swing_start_s - (0.75 + j as f64)).abs() < 1e-9);
            assert!((c.cycle_time_s - 1.0).abs() < 1e-9);
            assert!((c.duty_factor - 0.6).abs() < 1e-9);
            assert!(
                (c.stance_slip_m - 0.0006).abs() < 1e-9,
                "{}",
                c.stance_slip_m
            );
            assert!(
                (c.stride_length_m - 0.0394).abs() < 1e-9,
                "{}",
                c.stride_length_m
            );
            assert!(
                (c.swing_speed_mps - 0.1).abs() < 1e-9,
                "{}",
                c.swing_speed_mps
            );
        }
    }

    // Guards the gap rule: a gap inside the second cycle's swing leaves that cycle out
    // and makes two more partial pieces; no cycle spans the gap.
    #[test]
    fn a_gap_leaves_its_cycle_out() {
        let (t, mut x, mut v) = hand_marker();
        for i in 19..21 {
            x[i] = f64::NAN;
            v[i] = f64::NAN;
        }
        let runs = drop_short_phases(phase_runs(&classify_samples(&v, 0.0495)), 2);
        let s = MarkerSeries {
            marker: 3,
            time_s: &t,
            x_m: &x,
            velocity_mps: &v,
            threshold_mps: 0.0495,
        };
        let mc = marker_cycles(&s, &runs);
        assert_eq!(mc.cycles.len(), 1);
        assert!((mc.cycles[0].start_s - 0.15).abs() < 1e-9);
        assert_eq!(mc.cycles[0].marker, 3);
        // The 1-sample swings at 18 and 21 beside the gap are edge runs: unknown.
        // Stretch 1: [swing, stance, swing, stance 12-17] -> 1 complete, 2 partial.
        // Stretch 2: [stance 22-27, swing]: no seen onset -> 1 partial.
        assert_eq!(mc.partial, 3);
    }

    // Guards the stance line: a noise-free line is recovered; the core (middle 60 %) is
    // used, so a forward step in the first and last sample does not tilt it.
    #[test]
    fn stance_line_uses_the_core() {
        let t: Vec<f64> = (0..11).map(|i| i as f64 * 0.1).collect();
        let mut x: Vec<f64> = t.iter().map(|t| 1.0 - 0.002 * t).collect();
        x[0] += 0.01;
        x[10] += 0.01;
        let v = vec![0.0; 11];
        let s = MarkerSeries {
            marker: 0,
            time_s: &t,
            x_m: &x,
            velocity_mps: &v,
            threshold_mps: 0.05,
        };
        let run = PhaseRun {
            phase: Phase::Stance,
            start: 0,
            end: 11,
        };
        let line = stance_line(&s, &run, 0.0, 1.0).unwrap();
        assert!((line.slope_mps + 0.002).abs() < 1e-12);
        assert!((line.at(0.0) - 1.0).abs() < 1e-12);
    }
}
