//! Gait analysis: how the robot walked, cycle by cycle. Where the fit says how a trial
//! compares with eq. 3-10, this measures the gait as worm and worm-robot papers describe it
//! (Quillin 1999; Daltorio et al. 2013): when each marker is anchored (stance) and when it
//! swings, the duty factor, the stride per cycle, how far an anchored marker slips
//! backwards, and the speed and length of the body wave.
//!
//! [`measure_gait`] runs the steps in order, each a function named after what it does:
//! [`phases::stance_threshold_mps`] -> [`phases::classify_samples`] ->
//! [`phases::trust_inner_samples`] -> [`phases::phase_runs`] ->
//! [`phases::drop_short_phases`] (per marker) ->
//! [`cycles::marker_cycles`] -> [`slip_ratios`] -> [`marker_summary`] ->
//! [`contact_agreement`] -> [`wave::onset_lags`] -> [`wave::body_wave`] ->
//! [`command::commanded_vs_realised`] and [`command::cost_of_transport`] (when the trial
//! has commands or power) -> [`gait_checks`].
//!
//! Definitions, defaults and why: docs/science/gait.md.

pub mod command;
pub mod cycles;
pub mod phases;
pub mod stats;
pub mod wave;

use serde::Serialize;

use crate::error::{ModelError, check};
pub use command::{CommandComparison, CommandSeries, PowerSeries, Transport};
pub use cycles::Cycle;
pub use phases::Phase;
pub use stats::Stat;
pub use wave::{BodyWave, WaveDesign, WaveDirection};

/// Settings of the gait stage (the sidecar's `[gait]` table).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GaitOptions {
    /// A marker is in stance while its forward ground speed is below this share of its
    /// swing speed (the 95th percentile of its forward velocity). 0.5, the half-speed point,
    /// places a change in the middle of a speed-up or slow-down, so a symmetric smoothing
    /// (the velocity's Savitzky-Golay window) and the frame rate do not move it.
    pub stance_speed_fraction: f64,
    /// An absolute stance threshold instead, m/s (every marker the same).
    pub stance_speed_mps: Option<f64>,
    /// Phases shorter than this are flicker (tracking noise), not anchoring, s. Default
    /// 0.1 s, the velocity's smoothing window.
    pub min_phase_s: f64,
}

impl Default for GaitOptions {
    fn default() -> Self {
        Self {
            stance_speed_fraction: 0.5,
            stance_speed_mps: None,
            min_phase_s: 0.1,
        }
    }
}

impl GaitOptions {
    /// The fraction in (0, 1), a positive absolute threshold, a minimum phase >= 0.
    pub fn validate(&self) -> Result<(), ModelError> {
        let f = self.stance_speed_fraction;
        check(
            f > 0.0 && f < 1.0,
            "gait.stance_speed_fraction",
            f,
            "a share of the swing speed in (0, 1)",
        )?;
        if let Some(v) = self.stance_speed_mps {
            check(
                v.is_finite() && v > 0.0,
                "gait.stance_speed_mps",
                v,
                "a positive speed in m/s",
            )?;
        }
        check(
            self.min_phase_s.is_finite() && self.min_phase_s >= 0.0,
            "gait.min_phase_s",
            self.min_phase_s,
            "a duration >= 0 s",
        )
    }
}

/// What the gait stage reads: the derive stage's series and the robot's design. Series
/// are `[marker][frame]`, head first, NaN in gaps.
#[derive(Debug, Clone, Copy)]
pub struct GaitInput<'a> {
    /// Frame times, s.
    pub time_s: &'a [f64],
    /// Positions along the direction of travel, m.
    pub x_m: &'a [Vec<f64>],
    /// Forward velocity, m/s.
    pub velocity_mps: &'a [Vec<f64>],
    /// Ground contact by height.
    pub contact: &'a [Vec<bool>],
    /// Rest length of each segment (marker i to i + 1), m.
    pub segment_rest_length_m: &'a [f64],
    /// The actuator under each marker.
    pub actuators: &'a [usize],
    /// Samples at either end of a stretch of data whose velocity is not trusted: half the
    /// velocity's smoothing window (`Derived::savgol_window_samples / 2`).
    pub edge_samples: usize,
    /// The trial's cycle frequency, Hz.
    pub cycle_frequency_hz: f64,
    /// Stride of the lossless model (eq. 2-1), m.
    pub predicted_stride_m: f64,
    /// Mean forward speed, m/s.
    pub mean_speed_mps: f64,
    /// The design's wave.
    pub design: WaveDesign,
    /// Actuator commands on the trial's clock, if recorded.
    pub commands: Option<&'a CommandSeries>,
    /// Power drawn on the trial's clock, if recorded.
    pub power: Option<&'a PowerSeries>,
    /// The robot's mass, kg.
    pub mass_kg: Option<f64>,
}

/// One marker's gait: its threshold and its cycles' measures as `{mean, sd, n}`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MarkerGait {
    /// Marker index, head first.
    pub marker: usize,
    /// Stance threshold, m/s.
    pub stance_threshold_mps: f64,
    /// Share of the frames with a known phase that are stance.
    pub stance_fraction: f64,
    /// Share of the frames with a known phase and a height where the phase (stance or
    /// swing) agrees with the height-based contact (on the ground or not).
    pub contact_agreement: f64,
    /// Complete cycles.
    pub complete_cycles: usize,
    /// Pieces of cycles left out (at the ends, next to gaps).
    pub partial_cycles: usize,
    /// The measures over the complete cycles.
    pub measures: GaitMeasures,
}

/// The measures of a set of complete cycles, each `{mean, sd, n}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GaitMeasures {
    /// Stance time over cycle time.
    pub duty_factor: Stat,
    /// Cycle time, s.
    pub cycle_time_s: Stat,
    /// Stride length, m.
    pub stride_length_m: Stat,
    /// Backward slip during stance, m (positive = backward).
    pub stance_slip_m: Stat,
    /// Swing speed, m/s.
    pub swing_speed_mps: Stat,
    /// `1 - stride / model stride` (eq. 2-1).
    pub slip_ratio: Stat,
}

impl GaitMeasures {
    /// The statistics of `cycles`.
    pub fn of<'c>(cycles: impl Iterator<Item = &'c Cycle> + Clone) -> Self {
        let of = |f: fn(&Cycle) -> f64| Stat::of(cycles.clone().map(f));
        Self {
            duty_factor: of(|c| c.duty_factor),
            cycle_time_s: of(|c| c.cycle_time_s),
            stride_length_m: of(|c| c.stride_length_m),
            stance_slip_m: of(|c| c.stance_slip_m),
            swing_speed_mps: of(|c| c.swing_speed_mps),
            slip_ratio: of(|c| c.slip_ratio),
        }
    }
}

/// The gait of a trial.
#[derive(Debug, Clone, PartialEq)]
pub struct Gait {
    /// The settings used.
    pub options: GaitOptions,
    /// Per marker, head first.
    pub per_marker: Vec<MarkerGait>,
    /// Every complete cycle, marker by marker.
    pub cycles: Vec<Cycle>,
    /// The measures over all markers' complete cycles.
    pub overall: GaitMeasures,
    /// Pieces of cycles left out, all markers.
    pub partial_cycles: usize,
    /// Phase of every marker and frame.
    pub phases: Vec<Vec<Phase>>,
    /// Share of frames where phase and height-based contact agree, all markers.
    pub contact_agreement: f64,
    /// The body wave.
    pub wave: BodyWave,
    /// Stride of the lossless model (eq. 2-1) the slip ratio refers to, m.
    pub predicted_stride_m: f64,
    /// The anchoring against the actuator commands, when the trial has them.
    pub commands: Option<CommandComparison>,
    /// Mean power and cost of transport, when the trial has power.
    pub transport: Option<Transport>,
    /// What the numbers cannot be trusted for.
    pub warnings: Vec<String>,
}

/// Runs the gait stage: every step above, in order.
pub fn measure_gait(input: &GaitInput<'_>, options: &GaitOptions) -> Result<Gait, ModelError> {
    options.validate()?;
    let n_frames = input.time_s.len();
    if n_frames < 2 {
        return Err(ModelError::InsufficientData(format!(
            "{n_frames} frames; the gait needs at least 2"
        )));
    }
    let step_s = (input.time_s[n_frames - 1] - input.time_s[0]) / (n_frames - 1) as f64;
    let min_len = ((options.min_phase_s / step_s).round() as usize).max(1);
    let mut per_marker = Vec::with_capacity(input.x_m.len());
    let mut cycles = Vec::new();
    let mut phases = Vec::with_capacity(input.x_m.len());
    let mut onsets = Vec::with_capacity(input.x_m.len());
    let mut partial_cycles = 0;
    for (m, (x, v)) in input.x_m.iter().zip(input.velocity_mps).enumerate() {
        let threshold_mps = phases::stance_threshold_mps(v, options);
        let mut samples = phases::classify_samples(v, threshold_mps);
        phases::trust_inner_samples(&mut samples, input.edge_samples);
        let runs = phases::drop_short_phases(phases::phase_runs(&samples), min_len);
        let series = cycles::MarkerSeries {
            marker: m,
            time_s: input.time_s,
            x_m: x,
            velocity_mps: v,
            threshold_mps,
        };
        let mut mc = cycles::marker_cycles(&series, &runs);
        slip_ratios(&mut mc.cycles, input.predicted_stride_m);
        let phase = phases::phases_of_runs(&runs, n_frames);
        per_marker.push(marker_summary(
            m,
            threshold_mps,
            &phase,
            input.contact.get(m).map(Vec::as_slice),
            x,
            &mc,
        ));
        partial_cycles += mc.partial;
        cycles.extend(mc.cycles);
        onsets.push(mc.onsets_s);
        phases.push(phase);
    }
    let overall = GaitMeasures::of(cycles.iter());
    let cycle_time_s = if overall.cycle_time_s.n > 0 {
        stats::median(cycles.iter().map(|c| c.cycle_time_s))
    } else {
        1.0 / input.cycle_frequency_hz
    };
    let wave = wave::body_wave(
        wave::onset_lags(&onsets, cycle_time_s),
        input.segment_rest_length_m,
        cycle_time_s,
        step_s,
        input.design,
    );
    let commands = input.commands.map(|c| {
        command::commanded_vs_realised(
            input.time_s,
            &phases,
            input.actuators,
            c,
            input.cycle_frequency_hz,
            step_s,
        )
    });
    let transport = input.power.and_then(|p| {
        command::cost_of_transport(
            p,
            input.time_s[0],
            input.time_s[n_frames - 1],
            input.mass_kg,
            input.mean_speed_mps,
        )
    });
    let mut gait = Gait {
        options: *options,
        contact_agreement: contact_agreement(&phases, input.contact, input.x_m),
        per_marker,
        cycles,
        overall,
        partial_cycles,
        phases,
        wave,
        predicted_stride_m: input.predicted_stride_m,
        commands,
        transport,
        warnings: Vec::new(),
    };
    gait.warnings = gait_checks(&gait, input);
    Ok(gait)
}

/// Each cycle's slip ratio, `1 - stride / model stride` (eq. 2-1).
pub fn slip_ratios(cycles: &mut [Cycle], predicted_stride_m: f64) {
    for c in cycles {
        c.slip_ratio = if predicted_stride_m > 0.0 {
            1.0 - c.stride_length_m / predicted_stride_m
        } else {
            f64::NAN
        };
    }
}

/// One marker's summary: threshold, stance share, agreement with contact, counts and the
/// measures of its cycles.
pub fn marker_summary(
    marker: usize,
    threshold_mps: f64,
    phase: &[Phase],
    contact: Option<&[bool]>,
    x_m: &[f64],
    mc: &cycles::MarkerCycles,
) -> MarkerGait {
    let known = phase.iter().filter(|p| **p != Phase::Unknown).count();
    let stance = phase.iter().filter(|p| **p == Phase::Stance).count();
    let (agree, compared) = contact.map_or((0, 0), |c| agreement_counts(phase, c, x_m));
    MarkerGait {
        marker,
        stance_threshold_mps: threshold_mps,
        stance_fraction: share(stance, known),
        contact_agreement: share(agree, compared),
        complete_cycles: mc.cycles.len(),
        partial_cycles: mc.partial,
        measures: GaitMeasures::of(mc.cycles.iter()),
    }
}

/// `a / b`, NaN for `b = 0`.
fn share(a: usize, b: usize) -> f64 {
    if b == 0 {
        f64::NAN
    } else {
        a as f64 / b as f64
    }
}

/// Frames (known phase, finite position) where stance coincides with height contact and
/// swing with no contact; and how many were compared.
fn agreement_counts(phase: &[Phase], contact: &[bool], x_m: &[f64]) -> (usize, usize) {
    let mut agree = 0;
    let mut compared = 0;
    for ((p, &c), x) in phase.iter().zip(contact).zip(x_m) {
        if *p == Phase::Unknown || !x.is_finite() {
            continue;
        }
        compared += 1;
        if (*p == Phase::Stance) == c {
            agree += 1;
        }
    }
    (agree, compared)
}

/// The share of frames, all markers, where the phase from the ground speed agrees with the
/// contact from the height.
pub fn contact_agreement(phases: &[Vec<Phase>], contact: &[Vec<bool>], x_m: &[Vec<f64>]) -> f64 {
    let (agree, compared) = phases
        .iter()
        .zip(contact)
        .zip(x_m)
        .map(|((p, c), x)| agreement_counts(p, c, x))
        .fold((0, 0), |(a, n), (b, m)| (a + b, n + m));
    share(agree, compared)
}

/// Relative difference between the gait's cycle time and the trial's cycle frequency
/// above which a warning is raised: a stance missed or seen twice per cycle.
pub const CYCLE_TIME_TOLERANCE: f64 = 0.15;

/// What the gait numbers cannot be trusted for: no cycles; a marker that is never in
/// stance or never swings; a cycle time that disagrees with the trial's cycle frequency.
pub fn gait_checks(gait: &Gait, input: &GaitInput<'_>) -> Vec<String> {
    let mut warnings = Vec::new();
    if gait.cycles.is_empty() {
        warnings.push(
            "gait: no complete stance/swing cycle was found; the gait measures are empty \
             (check `[gait]` stance_speed_fraction / stance_speed_mps and min_phase_s)"
                .to_owned(),
        );
        return warnings;
    }
    let never: Vec<usize> = gait
        .per_marker
        .iter()
        .filter(|m| m.stance_fraction == 0.0 || m.stance_fraction == 1.0)
        .map(|m| m.marker + 1)
        .collect();
    if !never.is_empty() {
        warnings.push(format!(
            "gait: marker(s) {never:?} (1 = head) never change phase: always in stance or \
             always in swing"
        ));
    }
    let expected_s = 1.0 / input.cycle_frequency_hz;
    let median_s = stats::median(gait.cycles.iter().map(|c| c.cycle_time_s));
    if (median_s / expected_s - 1.0).abs() > CYCLE_TIME_TOLERANCE {
        warnings.push(format!(
            "gait: the median cycle from stance onset to stance onset is {median_s:.3} s, \
             the trial cycles at {:.3} Hz ({expected_s:.3} s): stances are missed or split \
             (see `[gait]` in the sidecar)",
            input.cycle_frequency_hz
        ));
    }
    warnings
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    // Guards the options' checks: the fraction in (0, 1), a positive threshold.
    #[test]
    fn options_are_checked() {
        assert!(GaitOptions::default().validate().is_ok());
        let bad = GaitOptions {
            stance_speed_fraction: 1.0,
            ..GaitOptions::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("stance_speed_fraction")
        );
        let bad = GaitOptions {
            stance_speed_mps: Some(-1.0),
            ..GaitOptions::default()
        };
        assert!(bad.validate().is_err());
    }

    // Guards the slip ratio: stride 30 mm against a model stride of 40 mm is 0.25.
    #[test]
    fn slip_ratio_by_hand() {
        let mut c = vec![Cycle {
            marker: 0,
            index: 0,
            start_s: 0.0,
            swing_start_s: 0.6,
            end_s: 1.0,
            cycle_time_s: 1.0,
            stance_time_s: 0.6,
            swing_time_s: 0.4,
            duty_factor: 0.6,
            stride_length_m: 0.03,
            stance_slip_m: 0.001,
            swing_speed_mps: 0.0775,
            slip_ratio: f64::NAN,
        }];
        slip_ratios(&mut c, 0.04);
        assert!((c[0].slip_ratio - 0.25).abs() < 1e-12);
    }

    /// Two markers at 100 Hz over 5.5 s, 1 s cycles with stance 0.6 s (speed 0) and swing
    /// 0.4 s at 0.1 m/s; stance onsets of the first at 0.255 s + k (between two frames),
    /// of the second 0.2 s later, 25 mm behind it.
    fn two_markers() -> (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>) {
        let t: Vec<f64> = (0..=550).map(|i| f64::from(i) * 0.01).collect();
        let foot = |t: f64| {
            let (k, u) = (t.div_euclid(1.0), t.rem_euclid(1.0));
            0.04 * k + 0.1 * (u - 0.6).max(0.0)
        };
        let speed = |t: f64| if t.rem_euclid(1.0) >= 0.6 { 0.1 } else { 0.0 };
        let x = vec![
            t.iter().map(|&t| 1.0 + foot(t - 0.255)).collect(),
            t.iter().map(|&t| 0.975 + foot(t - 0.455)).collect(),
        ];
        let v = vec![
            t.iter().map(|&t| speed(t - 0.255)).collect(),
            t.iter().map(|&t| speed(t - 0.455)).collect(),
        ];
        (t, x, v)
    }

    // Guards the whole stage on exact kinematics: duty 0.6, cycle 1 s, stride 40 mm, no
    // slip, swing 0.1 m/s; lag 0.2 s, so over a 25 mm rest spacing the wave runs head to
    // tail at 0.125 m/s, 0.125 m long, 5 markers per wave; stance by speed agrees with a
    // contact that is its copy.
    #[test]
    fn exact_gait_of_two_markers() {
        let (t, x, v) = two_markers();
        let contact: Vec<Vec<bool>> = v
            .iter()
            .map(|v| v.iter().map(|&v| v < 0.05).collect())
            .collect();
        let input = GaitInput {
            time_s: &t,
            x_m: &x,
            velocity_mps: &v,
            contact: &contact,
            segment_rest_length_m: &[0.025],
            actuators: &[0, 1],
            edge_samples: 0,
            cycle_frequency_hz: 1.0,
            predicted_stride_m: 0.05,
            mean_speed_mps: 0.04,
            design: WaveDesign::new(0.25, 10, 2, 60.0, &[1]),
            commands: None,
            power: None,
            mass_kg: None,
        };
        let g = measure_gait(&input, &GaitOptions::default()).unwrap();
        // Onsets of marker 1 at 0.255 + k, k = 0..5: 5 complete cycles. Marker 2's last
        // onset, 5.455 s, starts a stance of 5 frames before the end, shorter than the
        // minimum phase (0.1 s): not seen, so 4 cycles (onsets 0.455 + k, k = 0..4).
        assert_eq!(g.per_marker[0].complete_cycles, 5);
        assert_eq!(g.per_marker[1].complete_cycles, 4);
        assert_eq!(g.per_marker[0].partial_cycles, 2);
        let o = &g.overall;
        assert!((o.duty_factor.mean - 0.6).abs() < 1e-3, "{o:?}");
        assert!((o.cycle_time_s.mean - 1.0).abs() < 1e-3);
        assert!((o.stride_length_m.mean - 0.04).abs() < 1e-6);
        assert!(o.stance_slip_m.mean.abs() < 1e-9);
        assert!((o.swing_speed_mps.mean - 0.1).abs() < 1e-3);
        assert!((o.slip_ratio.mean - 0.2).abs() < 1e-4);
        assert_eq!(g.wave.direction, WaveDirection::HeadToTail);
        assert!((g.wave.lag_s.mean - 0.2).abs() < 1e-3);
        assert!((g.wave.wave_speed_mps.mean - 0.125).abs() < 1e-3);
        assert!((g.wave.markers_per_wave.mean - 5.0).abs() < 0.03);
        assert_eq!(g.contact_agreement, 1.0);
        assert!(g.warnings.is_empty(), "{:?}", g.warnings);
    }
}
