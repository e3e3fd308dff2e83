//! Commanded against realised: the phase of each marker's anchoring against the command of
//! its actuator ([`commanded_vs_realised`]), and the cost of transport from the power drawn
//! ([`cost_of_transport`]).

use std::f64::consts::TAU;

use serde::Serialize;

use crate::gait::phases::Phase;
use crate::gait::stats::Stat;
use crate::signal::{self, UniformSeries};

/// Standard gravity, m/s^2.
pub const G_MPS2: f64 = 9.80665;

/// Actuator commands over time: `values[actuator][sample]` at `time_s` (the trial's clock),
/// actuators head first.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CommandSeries {
    /// Sample times, s.
    pub time_s: Vec<f64>,
    /// One series per actuator, NaN where a message had no value.
    pub values: Vec<Vec<f64>>,
}

/// Power drawn over time, W, at `time_s` (the trial's clock).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PowerSeries {
    /// Sample times, s.
    pub time_s: Vec<f64>,
    /// Power, W.
    pub power_w: Vec<f64>,
}

/// One marker's anchoring against its actuator's command, at the cycle frequency.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MarkerCommand {
    /// Marker index.
    pub marker: usize,
    /// Its actuator (0 = head).
    pub actuator: usize,
    /// Phase of the command's fundamental, rad (a later peak is a more negative phase).
    pub command_phase_rad: f64,
    /// Phase of the stance state's fundamental (1 anchored, 0 in swing), rad.
    pub realised_phase_rad: f64,
    /// `command - realised`, wrapped to (-pi, pi], rad: how far the anchoring lags the
    /// command.
    pub lag_rad: f64,
    /// The lag in time, `lag / (2 pi f)`, s.
    pub delay_s: f64,
}

/// The anchoring of every marker against its command.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CommandComparison {
    /// The frequency both are compared at (the trial's cycle frequency), Hz.
    pub frequency_hz: f64,
    /// Per marker with a command.
    pub markers: Vec<MarkerCommand>,
    /// The lag over the markers, rad.
    pub lag_rad: Stat,
    /// The delay over the markers, s.
    pub delay_s: Stat,
}

/// The series `values(time_s)` cut to `[from_s, to_s]` and resampled every `dt_s`.
fn series_within(
    values: &[f64],
    time_s: &[f64],
    from_s: f64,
    to_s: f64,
    dt_s: f64,
) -> Option<UniformSeries> {
    let (t, v): (Vec<f64>, Vec<f64>) = time_s
        .iter()
        .zip(values)
        .filter(|(t, _)| (from_s..=to_s).contains(*t))
        .map(|(&t, &v)| (t, v))
        .unzip();
    UniformSeries::resample(&v, &t, dt_s)
}

/// The phase of each marker's stance state against its actuator's command at
/// `frequency_hz`, both over the trial's span and on one grid of `dt_s`. A marker whose
/// actuator has no command (or whose series has no variation) is left out.
pub fn commanded_vs_realised(
    time_s: &[f64],
    phases: &[Vec<Phase>],
    actuators: &[usize],
    commands: &CommandSeries,
    frequency_hz: f64,
    dt_s: f64,
) -> CommandComparison {
    let (from_s, to_s) = (
        time_s.first().copied().unwrap_or(0.0),
        time_s.last().copied().unwrap_or(0.0),
    );
    let mut markers = Vec::new();
    for (m, phase) in phases.iter().enumerate() {
        let Some(&actuator) = actuators.get(m) else {
            continue;
        };
        let Some(command) = commands.values.get(actuator) else {
            continue;
        };
        let stance: Vec<f64> = phase
            .iter()
            .map(|p| match p {
                Phase::Stance => 1.0,
                Phase::Swing => 0.0,
                Phase::Unknown => f64::NAN,
            })
            .collect();
        let realised = series_within(&stance, time_s, from_s, to_s, dt_s);
        let commanded = series_within(command, &commands.time_s, from_s, to_s, dt_s);
        let (Some(realised), Some(commanded)) = (realised, commanded) else {
            continue;
        };
        if realised.power(frequency_hz) <= 0.0 || commanded.power(frequency_hz) <= 0.0 {
            continue;
        }
        let command_phase_rad = signal::phase_at(&commanded, frequency_hz);
        let realised_phase_rad = signal::phase_at(&realised, frequency_hz);
        let lag_rad = signal::wrap_angle(command_phase_rad - realised_phase_rad);
        markers.push(MarkerCommand {
            marker: m,
            actuator,
            command_phase_rad,
            realised_phase_rad,
            lag_rad,
            delay_s: lag_rad / (TAU * frequency_hz),
        });
    }
    CommandComparison {
        frequency_hz,
        lag_rad: Stat::of(markers.iter().map(|c| c.lag_rad)),
        delay_s: Stat::of(markers.iter().map(|c| c.delay_s)),
        markers,
    }
}

/// Power over the trial and what it costs to move (Tucker's cost of transport).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Transport {
    /// Time-weighted mean power over the trial's span, W.
    pub mean_power_w: f64,
    /// Power samples within the span.
    pub samples: usize,
    /// The robot's mass, kg (sidecar `robot.mass_kg`), if given.
    pub mass_kg: Option<f64>,
    /// The trial's mean forward speed, m/s.
    pub mean_speed_mps: f64,
    /// `mean power / (m g v)`, dimensionless; `None` without a mass or a forward speed.
    pub cost_of_transport: Option<f64>,
}

/// The time-weighted (trapezoid) mean of the finite power samples within `[from_s, to_s]`
/// and the cost of transport `P / (m g v)` with it.
pub fn cost_of_transport(
    power: &PowerSeries,
    from_s: f64,
    to_s: f64,
    mass_kg: Option<f64>,
    mean_speed_mps: f64,
) -> Option<Transport> {
    let points: Vec<(f64, f64)> = power
        .time_s
        .iter()
        .zip(&power.power_w)
        .filter(|(t, p)| (from_s..=to_s).contains(*t) && p.is_finite())
        .map(|(&t, &p)| (t, p))
        .collect();
    let mean_power_w = match points.as_slice() {
        [] => return None,
        [(_, p)] => *p,
        _ => {
            let span = points[points.len() - 1].0 - points[0].0;
            if span > 0.0 {
                points
                    .windows(2)
                    .map(|w| 0.5 * (w[0].1 + w[1].1) * (w[1].0 - w[0].0))
                    .sum::<f64>()
                    / span
            } else {
                points.iter().map(|p| p.1).sum::<f64>() / points.len() as f64
            }
        }
    };
    let cost = mass_kg
        .filter(|m| *m > 0.0)
        .filter(|_| mean_speed_mps > 0.0)
        .map(|m| mean_power_w / (m * G_MPS2 * mean_speed_mps));
    Some(Transport {
        mean_power_w,
        samples: points.len(),
        mass_kg,
        mean_speed_mps,
        cost_of_transport: cost,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    // Guards the phase comparison: at 1 Hz the command peaks at t = 0.3 s + k and the
    // stance (60 % of each cycle) is centred 0.1 s later, at 0.4 s + k: the anchoring lags
    // the command by 0.1 s = 36 degrees. Sampled at 100 Hz over 10 whole cycles.
    #[test]
    fn anchoring_lags_the_command_by_hand() {
        let t: Vec<f64> = (0..1000).map(|i| f64::from(i) * 0.01).collect();
        let command: Vec<f64> = t.iter().map(|t| (TAU * (t - 0.3)).cos()).collect();
        let phase: Vec<Phase> = t
            .iter()
            .map(|t| {
                let u = (t - 0.4 + 0.5).rem_euclid(1.0) - 0.5;
                if u.abs() < 0.3 {
                    Phase::Stance
                } else {
                    Phase::Swing
                }
            })
            .collect();
        let commands = CommandSeries {
            time_s: t.clone(),
            values: vec![command],
        };
        let c = commanded_vs_realised(&t, &[phase], &[0], &commands, 1.0, 0.01);
        assert_eq!(c.markers.len(), 1);
        assert!(
            (c.markers[0].delay_s - 0.1).abs() < 2e-3,
            "{:?}",
            c.markers[0]
        );
        assert!((c.lag_rad.mean.to_degrees() - 36.0).abs() < 0.8);
    }

    // Guards the cost of transport by hand: 10 W over the first second, 20 W over the next
    // (the step at 1 s sampled on both sides; the sample at 5 s is outside the trial): a
    // mean of 15 W; mass 2 kg, speed 0.05 m/s: CoT = 15 / (2 * 9.80665 * 0.05) = 15.296.
    #[test]
    fn cost_of_transport_by_hand() {
        let power = PowerSeries {
            time_s: vec![0.0, 1.0, 1.0, 2.0, 5.0],
            power_w: vec![10.0, 10.0, 20.0, 20.0, 99.0],
        };
        let t = cost_of_transport(&power, 0.0, 2.0, Some(2.0), 0.05).unwrap();
        assert_eq!(t.samples, 4);
        assert!((t.mean_power_w - 15.0).abs() < 1e-12);
        assert!((t.cost_of_transport.unwrap() - 15.0 / (2.0 * G_MPS2 * 0.05)).abs() < 1e-12);
        let no_mass = cost_of_transport(&power, 0.0, 2.0, None, 0.05).unwrap();
        assert!(no_mass.cost_of_transport.is_none());
        assert!(cost_of_transport(&power, 10.0, 20.0, Some(2.0), 0.05).is_none());
    }
}
