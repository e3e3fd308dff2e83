//! Synthetic trials with a known stance/swing gait (not the continuum model of ch. 3): each
//! marker is anchored for a duty factor of every cycle, sliding back by a known slip, then
//! swings forward so that it advances one stride per cycle; neighbouring markers anchor a
//! known lag apart (the body wave). Used to test the gait stage against a truth that does
//! not come from the fit model.
//!
//! The speed of a marker over one cycle, the cycle starting at its stance onset `tau = 0`
//! (`T` the cycle time, `D` the duty factor):
//!
//! * stance `[0, D T)`: `v_stance = -slip / (D T)`;
//! * swing `[D T, T)`: `v_swing = (stride + slip) / ((1 - D) T)`;
//! * both changes are raised-cosine ramps of `ramp_s` centred on the change, so the change
//!   is where the speed is half way between the two (the gait stage's default threshold,
//!   the half-speed point); a ramp moves a marker as far as a step at its centre would, so
//!   a cycle advances exactly `stride`.
//!
//! The height is `lift_m` times the swing share of the speed: the feet touch the ground in
//! stance. Marker k (at actuator k) follows the head's motion `k lag` later and `k` actuator
//! spacings behind, with `lag = T n_waves / n_actuators` (the thesis' phase lag, eq. 3-5):
//! the wave runs head to tail.

use std::f64::consts::{PI, TAU};

use serde::Serialize;

use crate::synth::{
    Rng, SynthSpec, SynthTrial, Truth, add_dropouts, add_tracking_noise, frame_times_s,
    marker_names,
};
use crate::trial::derive::geometry_from_meta;

/// The gait of a stance/swing trial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StanceSwing {
    /// Stance time over cycle time, in (0, 1).
    pub duty_factor: f64,
    /// Advance per cycle, m.
    pub stride_m: f64,
    /// Backward slide during each stance, m.
    pub stance_slip_m: f64,
    /// Duration of each speed-up and slow-down, s (0: steps).
    pub ramp_s: f64,
    /// Height of a foot in swing, m.
    pub lift_m: f64,
    /// The head's first stance onset, s.
    pub first_onset_s: f64,
    /// How long each marker's anchoring lags its actuator's command, s.
    pub command_delay_s: f64,
    /// Mean power drawn, W (an MCAP trial's power topic).
    pub mean_power_w: f64,
    /// The robot's mass, kg, for the truth's cost of transport.
    pub mass_kg: Option<f64>,
}

impl Default for StanceSwing {
    fn default() -> Self {
        Self {
            duty_factor: 0.6,
            stride_m: 0.03,
            stance_slip_m: 0.001,
            ramp_s: 0.06,
            lift_m: 0.01,
            first_onset_s: 0.25,
            command_delay_s: 0.05,
            mean_power_w: 4.0,
            mass_kg: None,
        }
    }
}

/// A cycle's speed profile with its parameters, evaluated in closed form.
#[derive(Debug, Clone, Copy)]
struct Profile {
    cycle_s: f64,
    stance_s: f64,
    ramp_s: f64,
    v_stance: f64,
    v_swing: f64,
    stride_m: f64,
}

impl Profile {
    fn new(g: &StanceSwing, cycle_s: f64) -> Self {
        let stance_s = g.duty_factor * cycle_s;
        let swing_s = cycle_s - stance_s;
        Self {
            cycle_s,
            stance_s,
            ramp_s: g.ramp_s,
            v_stance: -g.stance_slip_m / stance_s,
            v_swing: (g.stride_m + g.stance_slip_m) / swing_s,
            stride_m: g.stride_m,
        }
    }

    /// The swing share of the speed at `tau` in `[0, T)`: 0 in stance, 1 in swing, a
    /// raised cosine across each change.
    fn swing_share(&self, tau: f64) -> f64 {
        let (r, h) = (self.ramp_s, 0.5 * self.ramp_s);
        let (ts, t) = (self.stance_s, self.cycle_s);
        if tau < h {
            // Second half of the landing ramp (centred on tau = 0).
            0.5 * (1.0 + (PI * (tau + h) / r).cos())
        } else if tau <= ts - h {
            0.0
        } else if tau < ts + h {
            0.5 * (1.0 - (PI * (tau - ts + h) / r).cos())
        } else if tau <= t - h {
            1.0
        } else {
            0.5 * (1.0 + (PI * (tau - t + h) / r).cos())
        }
    }

    /// `integral_0^tau swing_share`, in closed form.
    fn swing_share_integral(&self, tau: f64) -> f64 {
        let (r, h) = (self.ramp_s, 0.5 * self.ramp_s);
        let (ts, t) = (self.stance_s, self.cycle_s);
        if r <= 0.0 {
            return (tau - ts).clamp(0.0, t - ts);
        }
        // Integrals of the ramp shapes from their start: down (1 -> 0), up (0 -> 1).
        let down = |u: f64| 0.5 * (u + r / PI * (PI * u / r).sin());
        let up = |u: f64| 0.5 * (u - r / PI * (PI * u / r).sin());
        let after_landing = down(r) - down(h);
        if tau < h {
            down(tau + h) - down(h)
        } else if tau <= ts - h {
            after_landing
        } else if tau < ts + h {
            after_landing + up(tau - ts + h)
        } else if tau <= t - h {
            after_landing + h + (tau - ts - h)
        } else {
            after_landing + h + (t - ts - r) + down(tau - t + h)
        }
    }

    /// Position of a marker whose stance onset is at `t = 0`, relative to its position
    /// then: `k strides + integral of the speed over the current cycle`.
    fn position_m(&self, t: f64) -> f64 {
        let k = (t / self.cycle_s).floor();
        let tau = t - k * self.cycle_s;
        k * self.stride_m
            + self.v_stance * tau
            + (self.v_swing - self.v_stance) * self.swing_share_integral(tau)
    }

    /// The swing share at any time (stance onset at `t = 0`).
    fn share_at(&self, t: f64) -> f64 {
        self.swing_share(t.rem_euclid(self.cycle_s))
    }
}

/// The truth of a stance/swing trial (written to `<stem>.truth.json`).
#[derive(Debug, Clone, Serialize)]
pub struct GaitTruth {
    /// `stance_swing`.
    pub generator: &'static str,
    /// Cycle time, s (`60 / motor_rpm`).
    pub cycle_time_s: f64,
    /// Stance time over cycle time.
    pub duty_factor: f64,
    /// Advance per cycle, m.
    pub stride_length_m: f64,
    /// Backward slide during stance, m.
    pub stance_slip_m: f64,
    /// `(stride + slip) / swing time`, m/s.
    pub swing_speed_mps: f64,
    /// `stride / cycle time`, m/s.
    pub mean_speed_mps: f64,
    /// Speed-up and slow-down ramps, s.
    pub ramp_s: f64,
    /// Height in swing, m.
    pub lift_m: f64,
    /// The head's first stance onset, s.
    pub first_onset_s: f64,
    /// Stance onsets of neighbouring markers this far apart, s (tail side later).
    pub lag_s: f64,
    /// Actuator spacing over lag, m/s (eq. 3-5's V_wave for markers at every actuator).
    pub wave_speed_mps: f64,
    /// Wave speed times cycle time, m.
    pub wavelength_m: f64,
    /// Cycle time over lag.
    pub markers_per_wave: f64,
    /// `head_to_tail`.
    pub direction: &'static str,
    /// The minimum phase the complete cycles are counted with, s (the gait stage's
    /// default): a stance onset counts when at least this much of the trial, plus half the
    /// default velocity window (0.05 s, whose velocities the gait stage does not trust at
    /// an end), precedes it, and a cycle's closing onset when as much follows.
    pub min_phase_s: f64,
    /// Every stance onset within the trial, per marker, s.
    pub stance_onsets_s: Vec<Vec<f64>>,
    /// Complete cycles per marker (consecutive counted onsets).
    pub complete_cycles: Vec<usize>,
    /// How long the anchoring lags each actuator's command, s (MCAP trials).
    pub command_delay_s: f64,
    /// Mean power over the trial, W (MCAP trials).
    pub mean_power_w: f64,
    /// The robot's mass, kg.
    pub mass_kg: Option<f64>,
    /// `mean power / (m g mean speed)`, with a mass.
    pub cost_of_transport: Option<f64>,
    /// Tracking noise (1 sigma) on x and y, m.
    pub noise_sigma_m: f64,
    /// Lag-one autocorrelation of the noise.
    pub noise_ar1: f64,
    /// Frame rate, Hz.
    pub frame_rate_hz: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Dropout runs and their length in frames.
    pub dropouts: (usize, usize),
    /// Random seed.
    pub seed: u64,
}

/// Actuator commands and power drawn, on the trial's clock (an MCAP trial's signal topics).
#[derive(Debug, Clone, PartialEq)]
pub struct SynthSignals {
    /// Sample times, s.
    pub time_s: Vec<f64>,
    /// `command[actuator][sample]`: `cos(2 pi (t - peak) / T)`, peaking `command_delay_s`
    /// before the middle of the stance of the marker at that actuator.
    pub command: Vec<Vec<f64>>,
    /// Power, W: `P (1 + 0.3 sin(2 pi t / T))`.
    pub power_w: Vec<f64>,
}

/// Rate of the signal topics, Hz (slower than the frames, as a motor controller logs).
pub const SIGNAL_RATE_HZ: f64 = 50.0;

/// Why a gait cannot be generated.
pub fn check(g: &StanceSwing, cycle_s: f64) -> Result<(), String> {
    let d = g.duty_factor;
    if !(d > 0.0 && d < 1.0) {
        return Err(format!("--duty-factor {d}: expected a share in (0, 1)"));
    }
    if !(g.stride_m.is_finite() && g.stride_m > 0.0) {
        return Err("--stride-mm: expected a positive length".into());
    }
    if !(g.stance_slip_m.is_finite() && g.lift_m.is_finite() && g.lift_m >= 0.0) {
        return Err("--stance-slip-mm and --lift-mm: expected finite lengths (lift >= 0)".into());
    }
    let shortest = d.min(1.0 - d) * cycle_s;
    if !(g.ramp_s >= 0.0 && g.ramp_s <= shortest) {
        return Err(format!(
            "--ramp-s {}: expected 0 to {shortest:.3} s, the shorter of stance and swing",
            g.ramp_s
        ));
    }
    if !g.first_onset_s.is_finite() || !g.command_delay_s.is_finite() {
        return Err("--first-onset-s and --command-delay-s: expected finite times".into());
    }
    Ok(())
}

/// Generates the trial (see the module docs); `spec` gives the robot, the sampling, the
/// noise and the dropouts (its model fields are not used).
pub fn generate_stance_swing(spec: &SynthSpec, g: &StanceSwing) -> SynthTrial {
    let r = &spec.meta.robot;
    let cycle_s = 60.0 / r.motor_rpm;
    let geometry = geometry_from_meta(&spec.meta, 1.0 / cycle_s);
    let spacing = geometry.actuator_spacing_m();
    let lag_s = cycle_s * r.n_waves as f64 / r.n_actuators as f64;
    let profile = Profile::new(g, cycle_s);
    let time_s = frame_times_s(spec.duration_s, spec.frame_rate_hz);
    let onset = |k: usize| g.first_onset_s + k as f64 * lag_s;
    let mut x_m = Vec::with_capacity(spec.n_markers);
    let mut y_m = Vec::with_capacity(spec.n_markers);
    for k in 0..spec.n_markers {
        let t0 = onset(k);
        x_m.push(
            time_s
                .iter()
                .map(|&t| {
                    spec.start_x_m - k as f64 * spacing + profile.position_m(t - t0)
                        - profile.position_m(-t0)
                })
                .collect(),
        );
        y_m.push(
            time_s
                .iter()
                .map(|&t| g.lift_m * profile.share_at(t - t0))
                .collect(),
        );
    }
    let mut rng = Rng::new(spec.seed);
    add_tracking_noise(
        &mut x_m,
        &mut y_m,
        spec.noise_sigma_m,
        spec.noise_ar1,
        &mut rng,
    );
    add_dropouts(
        &mut x_m,
        &mut y_m,
        spec.dropouts,
        spec.dropout_frames,
        &mut rng,
    );
    let duration_s = time_s.last().copied().unwrap_or(0.0);
    let onsets: Vec<Vec<f64>> = (0..spec.n_markers)
        .map(|k| onsets_within(onset(k), cycle_s, duration_s))
        .collect();
    let min_phase_s = peristalsis_ingest::gait_meta::DEFAULT_MIN_PHASE_S;
    // The velocity within half a smoothing window of an end is not trusted (gait stage).
    let margin_s =
        min_phase_s + 0.5 * peristalsis_models::derive::DeriveOptions::default().savgol_window_s;
    let complete_cycles = onsets
        .iter()
        .map(|o| complete_cycles(o, duration_s, margin_s))
        .collect();
    let mean_speed_mps = g.stride_m / cycle_s;
    let mean_power_w = mean_power(g.mean_power_w, cycle_s, duration_s);
    let truth = GaitTruth {
        generator: "stance_swing",
        cycle_time_s: cycle_s,
        duty_factor: g.duty_factor,
        stride_length_m: g.stride_m,
        stance_slip_m: g.stance_slip_m,
        swing_speed_mps: profile.v_swing,
        mean_speed_mps,
        ramp_s: g.ramp_s,
        lift_m: g.lift_m,
        first_onset_s: g.first_onset_s,
        lag_s,
        wave_speed_mps: spacing / lag_s,
        wavelength_m: spacing / lag_s * cycle_s,
        markers_per_wave: cycle_s / lag_s,
        direction: "head_to_tail",
        min_phase_s,
        stance_onsets_s: onsets,
        complete_cycles,
        command_delay_s: g.command_delay_s,
        mean_power_w,
        mass_kg: g.mass_kg,
        cost_of_transport: g.mass_kg.map(|m| {
            mean_power_w / (m * peristalsis_models::gait::command::G_MPS2 * mean_speed_mps)
        }),
        noise_sigma_m: spec.noise_sigma_m,
        noise_ar1: spec.noise_ar1,
        frame_rate_hz: spec.frame_rate_hz,
        duration_s,
        dropouts: (spec.dropouts, spec.dropout_frames),
        seed: spec.seed,
    };
    SynthTrial {
        markers: marker_names(spec.n_markers),
        time_s,
        x_m,
        y_m,
        truth: Truth::Gait(Box::new(truth)),
        signals: Some(signals(g, cycle_s, lag_s, r.n_actuators, duration_s)),
    }
}

/// The stance onsets `first + j T` within `[0, duration]`.
fn onsets_within(first_s: f64, cycle_s: f64, duration_s: f64) -> Vec<f64> {
    let j0 = (-first_s / cycle_s).ceil() as i64;
    (j0..)
        .map(|j| first_s + j as f64 * cycle_s)
        .take_while(|&t| t <= duration_s)
        .collect()
}

/// Complete cycles between the onsets that can be seen: an onset with at least
/// `min_phase_s` of the trial before it, closing onsets with at least that much after.
fn complete_cycles(onsets_s: &[f64], duration_s: f64, min_phase_s: f64) -> usize {
    let seen: Vec<f64> = onsets_s
        .iter()
        .copied()
        .filter(|&t| t >= min_phase_s && duration_s - t >= min_phase_s)
        .collect();
    seen.len().saturating_sub(1)
}

/// The mean of `P (1 + 0.3 sin(2 pi t / T))` over `[0, duration]`, W.
fn mean_power(mean_w: f64, cycle_s: f64, duration_s: f64) -> f64 {
    let w = TAU / cycle_s;
    mean_w * (1.0 + 0.3 * (1.0 - (w * duration_s).cos()) / (w * duration_s))
}

/// The command and power topics at [`SIGNAL_RATE_HZ`] over the trial.
fn signals(
    g: &StanceSwing,
    cycle_s: f64,
    lag_s: f64,
    n_actuators: usize,
    duration_s: f64,
) -> SynthSignals {
    let n = (duration_s * SIGNAL_RATE_HZ).floor() as usize + 1;
    let time_s: Vec<f64> = (0..n).map(|i| i as f64 / SIGNAL_RATE_HZ).collect();
    let command = (0..n_actuators)
        .map(|a| {
            let peak = g.first_onset_s + a as f64 * lag_s + 0.5 * g.duty_factor * cycle_s
                - g.command_delay_s;
            time_s
                .iter()
                .map(|t| (TAU * (t - peak) / cycle_s).cos())
                .collect()
        })
        .collect();
    let power_w = time_s
        .iter()
        .map(|t| g.mean_power_w * (1.0 + 0.3 * (TAU * t / cycle_s).sin()))
        .collect();
    SynthSignals {
        time_s,
        command,
        power_w,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn profile() -> Profile {
        Profile::new(&StanceSwing::default(), 1.0)
    }

    // Guards the closed form: the integral of the swing share equals a fine numerical
    // integral everywhere in the cycle, and a cycle advances exactly one stride.
    #[test]
    fn position_is_the_integral_of_the_speed() {
        let p = profile();
        let n = 200_000;
        let dt = p.cycle_s / n as f64;
        let mut sum = 0.0;
        for i in 0..n {
            let tau = (i as f64 + 0.5) * dt;
            sum += p.swing_share(tau) * dt;
            if i % 10_000 == 9_999 {
                let closed = p.swing_share_integral((i + 1) as f64 * dt);
                assert!((closed - sum).abs() < 1e-9, "at {tau}: {closed} vs {sum}");
            }
        }
        assert!((p.position_m(1.0) - 0.03).abs() < 1e-12);
        assert!((p.position_m(2.5) - p.position_m(1.5) - 0.03).abs() < 1e-12);
    }

    // Guards the stance slip: from onset to lift-off the marker slides back `slip` (the
    // stance speed times the stance time; the half ramps at either end balance).
    #[test]
    fn stance_speed_gives_the_slip() {
        let p = profile();
        assert!((p.v_stance * p.stance_s + 0.001).abs() < 1e-12);
        // The half-speed points are the changes.
        assert!((p.swing_share(0.0) - 0.5).abs() < 1e-12);
        assert!((p.swing_share(p.stance_s) - 0.5).abs() < 1e-12);
        assert_eq!(p.swing_share(0.3), 0.0);
        assert_eq!(p.swing_share(0.8), 1.0);
    }

    // Guards the counting of complete cycles: over 4 s, onsets at 0.05 (too early to be
    // seen), 1.05, 2.05 and 3.05 s make two complete cycles; so do 0.5, 1.5, 2.5 and 3.95 s
    // (the last one 0.05 s before the end: its stance is too short to be seen).
    #[test]
    fn complete_cycles_leave_out_unseen_onsets() {
        let onsets = onsets_within(0.05, 1.0, 4.0);
        assert_eq!(onsets.len(), 4);
        assert_eq!(complete_cycles(&onsets, 4.0, 0.1), 2);
        let onsets = onsets_within(-0.5, 1.0, 4.0);
        assert!((onsets[0] - 0.5).abs() < 1e-12);
        assert_eq!(complete_cycles(&[0.5, 1.5, 2.5, 3.95], 4.0, 0.1), 2);
    }
}
