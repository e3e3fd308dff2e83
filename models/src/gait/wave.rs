//! The body wave from the anchoring: the lag of the stance onsets between neighbouring
//! markers ([`onset_lags`]), and from it the wave's speed, wavelength and direction
//! ([`body_wave`]), beside the design (`n_waves`, the cam's rpm: [`WaveDesign`]).

use serde::Serialize;

use crate::gait::stats::Stat;

/// One lag sample: marker `pair` (to `pair + 1`) anchored `lag_s` after marker `pair`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OnsetLag {
    /// The head-side marker of the pair.
    pub pair: usize,
    /// Stance onset of the head-side marker, s.
    pub onset_s: f64,
    /// Onset of the tail-side marker minus that, s (positive: the tail side anchors later,
    /// the wave runs head to tail).
    pub lag_s: f64,
}

/// For each stance onset of marker `m`, the nearest onset of marker `m + 1` within half a
/// cycle, as a lag. Onsets farther than half a cycle from any neighbour onset (a gap in one
/// of the two) give no lag.
pub fn onset_lags(onsets_s: &[Vec<f64>], cycle_time_s: f64) -> Vec<OnsetLag> {
    let mut lags = Vec::new();
    if !(cycle_time_s > 0.0) {
        return lags;
    }
    for (pair, w) in onsets_s.windows(2).enumerate() {
        let (head, tail) = (&w[0], &w[1]);
        for &t in head {
            let nearest = tail
                .iter()
                .map(|&u| u - t)
                .min_by(|a, b| a.abs().total_cmp(&b.abs()));
            if let Some(lag) = nearest.filter(|l| l.abs() < 0.5 * cycle_time_s) {
                lags.push(OnsetLag {
                    pair,
                    onset_s: t,
                    lag_s: lag,
                });
            }
        }
    }
    lags
}

/// Which way the wave of anchoring runs along the body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WaveDirection {
    /// Tail-side markers anchor later: the wave runs from head to tail (retrograde, as in
    /// the earthworm and the thesis robot).
    HeadToTail,
    /// Head-side markers anchor later: the wave runs from tail to head.
    TailToHead,
    /// Neither direction holds for [`DIRECTION_AGREEMENT`] of the lags.
    Mixed,
    /// No lag was measured.
    None,
}

/// Share of the lags that must agree in sign for a direction to be named.
pub const DIRECTION_AGREEMENT: f64 = 0.8;

/// The design's wave (eq. 3-5): one wavelength of `rest_length / n_waves` passes each
/// actuator once per cam revolution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WaveDesign {
    /// Cycle time of one cam revolution, s (`60 / motor_rpm`).
    pub cycle_time_s: f64,
    /// Undeformed wavelength `rest_length_m / n_waves`, m.
    pub wavelength_m: f64,
    /// Wave speed `wavelength / cycle time` (eq. 3-5), m/s.
    pub wave_speed_mps: f64,
    /// Lag between neighbouring markers (`n_waves x actuators between them / n_actuators`
    /// of a cycle, the mean over pairs), s.
    pub lag_s: f64,
    /// Marker spacings per wavelength (cycle time over lag).
    pub markers_per_wave: f64,
    /// Head to tail: actuator k lags the head by `2 pi n_waves k / n_actuators`.
    pub direction: WaveDirection,
}

impl WaveDesign {
    /// The design of a robot of `n_actuators` actuators, `n_waves` waves on a rest length
    /// of `rest_length_m`, at `motor_rpm`, with markers `actuator_steps` actuators apart
    /// (one entry per neighbour pair).
    pub fn new(
        rest_length_m: f64,
        n_actuators: usize,
        n_waves: usize,
        motor_rpm: f64,
        actuator_steps: &[usize],
    ) -> Self {
        let cycle_time_s = 60.0 / motor_rpm;
        let wavelength_m = rest_length_m / n_waves as f64;
        let mean_step = if actuator_steps.is_empty() {
            1.0
        } else {
            actuator_steps.iter().sum::<usize>() as f64 / actuator_steps.len() as f64
        };
        let lag_s = cycle_time_s * n_waves as f64 * mean_step / n_actuators as f64;
        Self {
            cycle_time_s,
            wavelength_m,
            wave_speed_mps: wavelength_m / cycle_time_s,
            lag_s,
            markers_per_wave: cycle_time_s / lag_s,
            direction: WaveDirection::HeadToTail,
        }
    }
}

/// The measured body wave.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BodyWave {
    /// Lag of the stance onsets between neighbouring markers, s (signed).
    pub lag_s: Stat,
    /// Wave speed over the body, m/s (magnitude): the rest spacings the wave crossed over
    /// the time it took ([`body_wave`]).
    pub wave_speed_mps: Stat,
    /// Wave speed times the cycle time, m.
    pub wavelength_m: Stat,
    /// Cycle time over the mean lag: marker spacings per wavelength.
    pub markers_per_wave: Stat,
    /// Which way the wave runs.
    pub direction: WaveDirection,
    /// Lags shorter than a frame interval, left out of the speed (the wave would be
    /// faster than the camera can tell).
    pub unresolved_lags: usize,
    /// Every lag sample.
    pub lags: Vec<OnsetLag>,
    /// The design it compares with.
    pub design: WaveDesign,
}

/// The wave from the lags. The speed is the distance the wave crossed over the time it
/// took, `sum of rest spacings / sum of |lag|` over the lag samples, where a pair's rest
/// spacing is its segment rest length (the undeformed length strain refers to, eq. 3-1, so
/// the speed compares with eq. 3-5's V_wave): a mean of single ratios would be ruled by the
/// shortest lags. `wavelength = speed x cycle time`, `markers per wave = cycle time / mean
/// |lag|`. Their sd is the lags' relative sd carried over to first order
/// (`sd(|lag|) / mean(|lag|)` times the value); `n` is the number of lags.
pub fn body_wave(
    lags: Vec<OnsetLag>,
    rest_spacing_m: &[f64],
    cycle_time_s: f64,
    frame_step_s: f64,
    design: WaveDesign,
) -> BodyWave {
    let resolved: Vec<(f64, f64)> = lags
        .iter()
        .filter(|l| l.lag_s.abs() >= frame_step_s)
        .filter_map(|l| rest_spacing_m.get(l.pair).map(|&d| (d, l.lag_s.abs())))
        .filter(|(d, _)| d.is_finite())
        .collect();
    let positive = lags.iter().filter(|l| l.lag_s > 0.0).count();
    let direction = if lags.is_empty() {
        WaveDirection::None
    } else if positive as f64 >= DIRECTION_AGREEMENT * lags.len() as f64 {
        WaveDirection::HeadToTail
    } else if (lags.len() - positive) as f64 >= DIRECTION_AGREEMENT * lags.len() as f64 {
        WaveDirection::TailToHead
    } else {
        WaveDirection::Mixed
    };
    let abs_lag = Stat::of(resolved.iter().map(|r| r.1));
    let (wave_speed_mps, wavelength_m, markers_per_wave) = if abs_lag.n == 0 {
        (Stat::EMPTY, Stat::EMPTY, Stat::EMPTY)
    } else {
        let speed =
            resolved.iter().map(|r| r.0).sum::<f64>() / resolved.iter().map(|r| r.1).sum::<f64>();
        let cv = abs_lag.sd / abs_lag.mean;
        let carried = |value: f64| Stat {
            mean: value,
            sd: value * cv,
            n: abs_lag.n,
        };
        (
            carried(speed),
            carried(speed * cycle_time_s),
            carried(cycle_time_s / abs_lag.mean),
        )
    };
    BodyWave {
        lag_s: Stat::of(lags.iter().map(|l| l.lag_s)),
        wave_speed_mps,
        wavelength_m,
        markers_per_wave,
        direction,
        unresolved_lags: lags.len() - resolved.len(),
        lags,
        design,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Guards the lag pairing: each head-side onset takes the nearest tail-side onset within
    // half a cycle (1 s cycles: 0.2 s lags; the tail's extra onset at 5.9 s pairs with
    // nothing; the head onset at 3.0 s finds none within 0.5 s).
    #[test]
    fn lags_pair_the_nearest_onsets() {
        let onsets = vec![vec![1.0, 2.0, 3.0], vec![1.2, 2.2, 5.9]];
        let lags = onset_lags(&onsets, 1.0);
        assert_eq!(lags.len(), 2);
        assert!(
            lags.iter()
                .all(|l| (l.lag_s - 0.2).abs() < 1e-12 && l.pair == 0)
        );
    }

    // Guards the wave numbers by hand: spacing 27.5 mm, lags 0.15 and 0.22 s (mean 0.185,
    // sd 0.0495), cycle 1.11 s: speed 0.055 m / 0.37 s = 0.14865 m/s (not the mean of
    // 0.1833 and 0.1250), wavelength 0.165 m, 6 markers per wave, each with a relative sd
    // of 0.0495 / 0.185; a lag below a frame interval is counted, not divided by.
    #[test]
    fn wave_speed_and_length_by_hand() {
        let lags = vec![
            OnsetLag {
                pair: 0,
                onset_s: 0.0,
                lag_s: 0.15,
            },
            OnsetLag {
                pair: 1,
                onset_s: 0.0,
                lag_s: 0.22,
            },
            OnsetLag {
                pair: 1,
                onset_s: 1.0,
                lag_s: 0.001,
            },
        ];
        let design = WaveDesign::new(0.33, 12, 2, 54.0, &[1, 1]);
        let w = body_wave(lags, &[0.0275, 0.0275], 1.11, 0.01, design);
        assert_eq!(w.direction, WaveDirection::HeadToTail);
        assert_eq!(w.unresolved_lags, 1);
        assert_eq!(w.wave_speed_mps.n, 2);
        let speed = 0.055 / 0.37;
        assert!((w.wave_speed_mps.mean - speed).abs() < 1e-12);
        let cv = (0.035f64 * 0.035 * 2.0).sqrt() / 0.185;
        assert!((w.wave_speed_mps.sd - speed * cv).abs() < 1e-12);
        assert!((w.wavelength_m.mean - speed * 1.11).abs() < 1e-12);
        assert!((w.markers_per_wave.mean - 6.0).abs() < 1e-12);
        assert!((w.markers_per_wave.sd - 6.0 * cv).abs() < 1e-12);
        assert_eq!(w.lag_s.n, 3);
    }

    // Guards the design: Table 1 (0.33 m, 12 actuators, 2 waves, 54 rpm), a marker per
    // actuator: cycle 1.111 s, wavelength 0.165 m, V_wave 0.1485 m/s (eq. 3-5), lag a
    // sixth of a cycle, 6 markers per wave.
    #[test]
    fn design_wave_of_table_1() {
        let d = WaveDesign::new(0.33, 12, 2, 54.0, &[1; 11]);
        assert!((d.cycle_time_s - 60.0 / 54.0).abs() < 1e-12);
        assert!((d.wavelength_m - 0.165).abs() < 1e-12);
        assert!((d.wave_speed_mps - 0.1485).abs() < 1e-12);
        assert!((d.lag_s - 60.0 / 54.0 / 6.0).abs() < 1e-12);
        assert!((d.markers_per_wave - 6.0).abs() < 1e-12);
    }

    // Guards the direction: mostly negative lags run tail to head; an even split is mixed.
    #[test]
    fn direction_from_the_sign_of_the_lags() {
        let design = WaveDesign::new(0.33, 12, 2, 54.0, &[1]);
        let lag = |l: f64| OnsetLag {
            pair: 0,
            onset_s: 0.0,
            lag_s: l,
        };
        let back = body_wave(vec![lag(-0.2); 5], &[0.03], 1.0, 0.01, design);
        assert_eq!(back.direction, WaveDirection::TailToHead);
        let mixed = body_wave(vec![lag(-0.2), lag(0.2)], &[0.03], 1.0, 0.01, design);
        assert_eq!(mixed.direction, WaveDirection::Mixed);
        assert_eq!(
            body_wave(Vec::new(), &[], 1.0, 0.01, design).direction,
            WaveDirection::None
        );
    }
}
