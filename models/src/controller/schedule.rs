//! What changes along the body or over time: the `[G]` blending profiles of Fig. 40, the
//! descending `WieLeft`/`WieRight` signals of Fig. 38 and the tube of Fig. 41. Each is a
//! named preset or data (e.g. from a TOML file via serde).

use serde::{Deserialize, Serialize};

use super::ControllerError;
use super::kernels::decrement;
use super::params::ControllerParams;

/// `[G]` of eq. 8-3: the network share `G` (multiplying `Wee`/`Wei` excitation) and the
/// sensory share `S` (multiplying `SenseStrength` stretch input; `1 - G` unless stated).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum BlendProfile {
    /// The appendix `Decrement` from `dec_start`, `dec_center`, `dec_min`, `dec_max`,
    /// sensory share `1 - Decrement` (the closed loop; with the open-loop `DecStart = 1130`
    /// it is `G = 1`).
    Decrement,
    /// Fig. 40 upper left: `G = 1`, no sensing.
    PureNetwork,
    /// Fig. 40 upper right: `G = 0`, sensing only.
    PureSensory,
    /// Fig. 40 lower left: pure network until `switch_time` (inclusive), then pure sensory.
    SensoryAfterNetworkStart {
        /// Last time (`t`, steps) of the network start.
        switch_time: f64,
    },
    /// Fig. 40 lower right: `G = Decrement`, no sensing (`S = 0`).
    DecrementedNoSensing,
    /// Any profile given as data, tail (element 1) first; `sense` defaults to `1 - g`.
    Custom {
        /// Network share per element.
        g: Vec<f64>,
        /// Sensory share per element.
        #[serde(default)]
        sense: Option<Vec<f64>>,
    },
}

/// The five `[G]` filters of Fig. 40 (run with the closed-loop weights).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fig40Profile {
    /// Upper left.
    PureNetwork,
    /// Upper right.
    PureSensory,
    /// Lower left (network for the first [`FIG40_NETWORK_START`] steps).
    SensoryAfterNetworkStart,
    /// Lower right.
    DecrementedNetwork,
    /// Center: the closed loop.
    DecrementedNetworkWithSensing,
}

/// Steps of network-only start for [`Fig40Profile::SensoryAfterNetworkStart`]; the thesis
/// gives none. Patterns settle within 50 steps (ch. 8.2), so 200 starts a clean wave.
pub const FIG40_NETWORK_START: f64 = 200.0;

impl Fig40Profile {
    /// All five, in the order of the text.
    pub const ALL: [Fig40Profile; 5] = [
        Fig40Profile::PureNetwork,
        Fig40Profile::PureSensory,
        Fig40Profile::SensoryAfterNetworkStart,
        Fig40Profile::DecrementedNetwork,
        Fig40Profile::DecrementedNetworkWithSensing,
    ];

    /// Stable name.
    pub fn name(self) -> &'static str {
        match self {
            Fig40Profile::PureNetwork => "pure-network",
            Fig40Profile::PureSensory => "pure-sensory",
            Fig40Profile::SensoryAfterNetworkStart => "sensory-after-network-start",
            Fig40Profile::DecrementedNetwork => "decremented-network",
            Fig40Profile::DecrementedNetworkWithSensing => "decremented-network-with-sensing",
        }
    }

    /// Parses a [`Fig40Profile::name`].
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == s)
    }

    /// The blend of this filter.
    pub fn blend(self) -> BlendProfile {
        match self {
            Fig40Profile::PureNetwork => BlendProfile::PureNetwork,
            Fig40Profile::PureSensory => BlendProfile::PureSensory,
            Fig40Profile::SensoryAfterNetworkStart => BlendProfile::SensoryAfterNetworkStart {
                switch_time: FIG40_NETWORK_START,
            },
            Fig40Profile::DecrementedNetwork => BlendProfile::DecrementedNoSensing,
            Fig40Profile::DecrementedNetworkWithSensing => BlendProfile::Decrement,
        }
    }

    /// The closed-loop preset with this filter and no length floor (`tube = off`): Fig. 40
    /// shows an unconstrained body. (The printed `SoilModel = 1` floor everywhere acts like
    /// the narrow tube of Fig. 41: `LML >= 0.49` keeps `LMLNormalized >= -0.01`, which all
    /// but removes the stretch input of `ELong`.)
    pub fn params(self) -> ControllerParams {
        ControllerParams {
            blend: self.blend(),
            tube: TubeSchedule::Off,
            ..ControllerParams::closed_loop()
        }
    }
}

/// Network and sensory shares per element, possibly switching once in time.
#[derive(Debug, Clone)]
pub(crate) struct ResolvedBlend {
    g: Vec<f64>,
    sense: Vec<f64>,
    /// `(switch_time, g, sense)` in force for `t > switch_time`.
    after: Option<(f64, Vec<f64>, Vec<f64>)>,
    /// Whether `sense`, and the `after` sense, have a non-zero element (decided once, not
    /// every step).
    senses: (bool, bool),
}

impl ResolvedBlend {
    fn new(g: Vec<f64>, sense: Vec<f64>, after: Option<(f64, Vec<f64>, Vec<f64>)>) -> Self {
        let any = |s: &[f64]| s.iter().any(|&v| v != 0.0);
        let senses = (any(&sense), after.as_ref().is_some_and(|(_, _, s)| any(s)));
        ResolvedBlend {
            g,
            sense,
            after,
            senses,
        }
    }

    /// `(G, sensory share, whether any sensory share is non-zero)` in force at `t`.
    pub(crate) fn at(&self, t: f64) -> (&[f64], &[f64], bool) {
        match &self.after {
            Some((ts, g, s)) if t > *ts => (g, s, self.senses.1),
            _ => (&self.g, &self.sense, self.senses.0),
        }
    }
}

impl BlendProfile {
    pub(crate) fn validate(&self, n: usize) -> Result<(), ControllerError> {
        match self {
            BlendProfile::SensoryAfterNetworkStart { switch_time } if !switch_time.is_finite() => {
                Err(ControllerError::InvalidParameter {
                    name: "blend.switch_time",
                    value: *switch_time,
                    expected: "a finite time",
                })
            }
            BlendProfile::Custom { g, sense } => {
                check_profile("blend.g", g, n)?;
                if let Some(s) = sense {
                    check_profile("blend.sense", s, n)?;
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// Network share and sensory share for `p` (validated).
    pub(crate) fn resolve(&self, p: &ControllerParams) -> ResolvedBlend {
        let n = p.worm_length;
        let dec = || decrement(n, p.dec_start, p.dec_center, p.dec_min, p.dec_max);
        let one_minus = |g: &[f64]| g.iter().map(|v| 1.0 - v).collect::<Vec<_>>();
        let plain = |g: Vec<f64>, sense: Vec<f64>| ResolvedBlend::new(g, sense, None);
        match self {
            BlendProfile::Decrement => {
                let g = dec();
                let s = one_minus(&g);
                plain(g, s)
            }
            BlendProfile::PureNetwork => plain(vec![1.0; n], vec![0.0; n]),
            BlendProfile::PureSensory => plain(vec![0.0; n], vec![1.0; n]),
            BlendProfile::SensoryAfterNetworkStart { switch_time } => ResolvedBlend::new(
                vec![1.0; n],
                vec![0.0; n],
                Some((*switch_time, vec![0.0; n], vec![1.0; n])),
            ),
            BlendProfile::DecrementedNoSensing => plain(dec(), vec![0.0; n]),
            BlendProfile::Custom { g, sense } => {
                let s = sense.clone().unwrap_or_else(|| one_minus(g));
                plain(g.clone(), s)
            }
        }
    }
}

fn check_profile(name: &'static str, v: &[f64], n: usize) -> Result<(), ControllerError> {
    if v.len() != n {
        return Err(ControllerError::InvalidSchedule(format!(
            "{name} has {} values, expected worm_length = {n}",
            v.len()
        )));
    }
    if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(ControllerError::InvalidSchedule(format!(
            "{name}[{i}] = {x} is not finite"
        )));
    }
    Ok(())
}

/// The descending signals `WieLeft`/`WieRight` over time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum WieSchedule {
    /// `WieTestCycle = 0`: the parameters' `wie_left`, `wie_right` throughout.
    Constant,
    /// `WieTestCycle = 1` (Fig. 38).
    TestCycle(WieTestCycle),
    /// Breakpoints given as data: `time` ascending (steps, the loop variable `t`), the
    /// value at `t` is that of the last breakpoint `<= t` (or interpolated linearly when
    /// `linear`); before the first breakpoint the first values hold.
    Table {
        /// Breakpoint times.
        time: Vec<f64>,
        /// `WieLeft` at each breakpoint.
        left: Vec<f64>,
        /// `WieRight` at each breakpoint.
        right: Vec<f64>,
        /// Interpolate linearly between breakpoints instead of holding.
        #[serde(default)]
        linear: bool,
    },
}

/// The appendix's `WieTestCycle` block (all its lines inside `if WieTestCycle == 1`): for
/// `t > start`, `WieRight = c + m sin(t/P)`, `WieLeft = c - m sin(t/P/0.8 - pi/1.5)`; then
/// seven levels after `delay + k step` (k = 1..7): (L, R) = (0.5, 6), (4, 6), (2, 8), (3, 3),
/// (8, 1), (2.5, 0.7), and finally the mirrored sines `R = c - m sin(t/P)`,
/// `L = c + m sin(t/P/0.8 - pi/1.5)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WieTestCycle {
    /// `WieCenter`.
    pub wie_center: f64,
    /// `WieMag`.
    pub wie_mag: f64,
    /// `WiePeriod`.
    pub wie_period: f64,
    /// Time after which the sines start (30).
    pub start: f64,
    /// `delay` (700).
    pub delay: f64,
    /// `step` (100).
    pub step: f64,
}

impl Default for WieTestCycle {
    fn default() -> Self {
        WieTestCycle {
            wie_center: 4.0,
            wie_mag: 4.0,
            wie_period: 200.0,
            start: 30.0,
            delay: 700.0,
            step: 100.0,
        }
    }
}

/// The fixed `(WieLeft, WieRight)` levels of the test cycle, k = 1..6.
const TEST_LEVELS: [(f64, f64); 6] = [
    (0.5, 6.0),
    (4.0, 6.0),
    (2.0, 8.0),
    (3.0, 3.0),
    (8.0, 1.0),
    (2.5, 0.7),
];

impl WieTestCycle {
    /// `(WieLeft, WieRight)` at time `t`, given the values before the cycle starts.
    pub fn at(&self, t: f64, base: (f64, f64)) -> (f64, f64) {
        let c = self.wie_center;
        let m = self.wie_mag;
        let p = self.wie_period;
        let phase = std::f64::consts::PI / 1.5;
        let mut lr = base;
        if t > self.start {
            lr = (c - m * (t / p / 0.8 - phase).sin(), c + m * (t / p).sin());
        }
        for (k, &level) in TEST_LEVELS.iter().enumerate() {
            if t - self.delay > self.step * (k + 1) as f64 {
                lr = level;
            }
        }
        if t - self.delay > self.step * 7.0 {
            lr = (c + m * (t / p / 0.8 - phase).sin(), c - m * (t / p).sin());
        }
        lr
    }
}

impl WieSchedule {
    /// `(WieLeft, WieRight)` at time `t` (the loop variable of the appendix).
    pub fn at(&self, t: f64, base: (f64, f64)) -> (f64, f64) {
        match self {
            WieSchedule::Constant => base,
            WieSchedule::TestCycle(c) => c.at(t, base),
            WieSchedule::Table {
                time,
                left,
                right,
                linear,
            } => {
                let k = time.partition_point(|&x| x <= t);
                if k == 0 {
                    return (left[0], right[0]);
                }
                let i = k - 1;
                if !*linear || i + 1 >= time.len() {
                    return (left[i], right[i]);
                }
                let f = (t - time[i]) / (time[i + 1] - time[i]);
                (
                    left[i] + f * (left[i + 1] - left[i]),
                    right[i] + f * (right[i + 1] - right[i]),
                )
            }
        }
    }

    pub(crate) fn validate(&self) -> Result<(), ControllerError> {
        match self {
            WieSchedule::Constant => Ok(()),
            WieSchedule::TestCycle(c) => {
                for (name, v) in [
                    ("wie_schedule.wie_center", c.wie_center),
                    ("wie_schedule.wie_mag", c.wie_mag),
                    ("wie_schedule.start", c.start),
                    ("wie_schedule.delay", c.delay),
                    ("wie_schedule.step", c.step),
                ] {
                    if !v.is_finite() {
                        return Err(ControllerError::InvalidParameter {
                            name,
                            value: v,
                            expected: "a finite number",
                        });
                    }
                }
                if !(c.wie_period.is_finite() && c.wie_period > 0.0) {
                    return Err(ControllerError::InvalidParameter {
                        name: "wie_schedule.wie_period",
                        value: c.wie_period,
                        expected: "> 0",
                    });
                }
                Ok(())
            }
            WieSchedule::Table {
                time, left, right, ..
            } => {
                if time.is_empty() || time.len() != left.len() || time.len() != right.len() {
                    return Err(ControllerError::InvalidSchedule(format!(
                        "wie_schedule table needs equal, non-empty time/left/right, got {}/{}/{}",
                        time.len(),
                        left.len(),
                        right.len()
                    )));
                }
                if let Some(i) = (0..time.len()).find(|&i| {
                    !(time[i].is_finite() && left[i].is_finite() && right[i].is_finite())
                }) {
                    return Err(ControllerError::InvalidSchedule(format!(
                        "wie_schedule row {i} is not finite: t = {}, left = {}, right = {}",
                        time[i], left[i], right[i]
                    )));
                }
                if let Some(i) = (1..time.len()).find(|&i| time[i] <= time[i - 1]) {
                    return Err(ControllerError::InvalidSchedule(format!(
                        "wie_schedule time must increase strictly: time[{}] = {} after {}",
                        i,
                        time[i],
                        time[i - 1]
                    )));
                }
                Ok(())
            }
        }
    }
}

/// Where the element-length floor `max(KinLookup, min_length)` applies: the constraint
/// "no shrinking below rest length" of Fig. 30/41 (a tube the body cannot widen beyond).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum TubeSchedule {
    /// Every element at every step: the appendix as printed (`SoilModel = 1`); the
    /// checkpoints use this.
    Everywhere,
    /// Never: plain `KinLookup`.
    Off,
    /// Element `i` (1-based) is constrained when `(head - slope i) < (t - start)`: the
    /// appendix comment `(150 - i*3) < (t - 901)` with `head = 150, slope = 3, start = 901`
    /// (the tube reaches the head at t = 602 and element 2 at t = 1046), Fig. 41.
    Narrowing {
        /// Intercept (150).
        head: f64,
        /// Elements per step (3).
        slope: f64,
        /// Time offset (901).
        start: f64,
    },
    /// Element `i` (1-based) is constrained when `t > onset[i - 1]` (data).
    Onset {
        /// Onset time per element, tail first.
        onset: Vec<f64>,
    },
}

impl TubeSchedule {
    /// The Fig. 41 tube, `(150 - 3i) < (t - 901)`.
    pub fn fig41() -> Self {
        TubeSchedule::Narrowing {
            head: 150.0,
            slope: 3.0,
            start: 901.0,
        }
    }

    /// Whether element `i` (1-based) has the length floor at time `t`.
    #[inline]
    pub fn constrained(&self, i: usize, t: f64) -> bool {
        match self {
            TubeSchedule::Everywhere => true,
            TubeSchedule::Off => false,
            TubeSchedule::Narrowing { head, slope, start } => {
                (head - i as f64 * slope) < (t - start)
            }
            TubeSchedule::Onset { onset } => t > onset[i - 1],
        }
    }

    pub(crate) fn validate(&self, n: usize) -> Result<(), ControllerError> {
        match self {
            TubeSchedule::Narrowing { head, slope, start } => {
                for (name, v) in [
                    ("tube.head", *head),
                    ("tube.slope", *slope),
                    ("tube.start", *start),
                ] {
                    if !v.is_finite() {
                        return Err(ControllerError::InvalidParameter {
                            name,
                            value: v,
                            expected: "a finite number",
                        });
                    }
                }
                Ok(())
            }
            TubeSchedule::Onset { onset } => {
                if onset.len() != n {
                    return Err(ControllerError::InvalidSchedule(format!(
                        "tube.onset has {} values, expected worm_length = {n}",
                        onset.len()
                    )));
                }
                if let Some((i, v)) = onset.iter().enumerate().find(|(_, v)| v.is_nan()) {
                    return Err(ControllerError::InvalidSchedule(format!(
                        "tube.onset[{i}] = {v} (use +inf for never)"
                    )));
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }
}
