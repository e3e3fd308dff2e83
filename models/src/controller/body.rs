//! Body kinematics of a controller run, as the appendix motion analysis computes them
//! (Fig. 41, 42): element lengths summed along the body from the tail, the body held fixed
//! at its widest point (no slip), giving every element's position over time, the body
//! speed and the mean percent activation; and a subset of elements as marker tracks.
//!
//! Units: lengths in element units (rest length 0.5 per element), time in steps (the loop
//! variable `t`). [`MarkerOptions`] scales to metres and seconds.

use super::ControllerError;
use super::engine::{ControllerRun, StateArray};
use super::kernels::mech_boundary2;

/// The appendix's temporal smoothing of the posture arrays before the motion analysis.
pub const TEMPORAL_SMOOTHING: [f64; 9] = [0.03, 0.07, 0.1, 0.2, 0.2, 0.2, 0.1, 0.07, 0.03];

/// Options of [`body_kinematics`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicsOptions {
    /// First recorded row used (0-based; the appendix starts at `tt = 50`, row 49).
    pub start_row: usize,
    /// Smooth `LML`, `HML`, `HML2` over time with [`TEMPORAL_SMOOTHING`] (as the appendix;
    /// renormalised over the taps inside the run at its two ends, where the appendix
    /// zero-pads).
    pub smooth: bool,
    /// Apply the no-slip correction one step late, as the printed loop does (same mean
    /// speed); `false` keeps the previous widest element exactly in place.
    pub appendix_lag: bool,
    /// Running-mean window (steps, odd) for the smoothed speed and activation (Fig. 42).
    pub window: usize,
}

impl Default for KinematicsOptions {
    fn default() -> Self {
        KinematicsOptions {
            start_row: 49,
            smooth: true,
            appendix_lag: false,
            window: 101,
        }
    }
}

/// Positions and derived series of the body elements `1..=n_body`
/// (`n_body = worm_length - circumcision`: the head populations have no muscles).
#[derive(Debug, Clone, PartialEq)]
pub struct BodyKinematics {
    /// Rows (steps) analysed.
    pub steps: usize,
    /// Body elements per row.
    pub n_body: usize,
    /// Loop variable `t` of each row.
    pub time: Vec<f64>,
    /// Tail position (the tail end of element 1), element units.
    pub tail_x: Vec<f64>,
    /// `steps x n_body`: position of the head-side end of each element (element `e` ends
    /// at `tail + sum_{e' <= e} LML(e')`), element units, +x toward the head.
    pub node_x: Vec<f64>,
    /// `steps x n_body`: element height (smoothed `HML`), element units.
    pub height: Vec<f64>,
    /// Widest element (0-based) of each row, by `HML2 = HML MechBoundaryCond2`.
    pub widest: Vec<usize>,
    /// Position of the end of element `round(worm_length / 2)` (the appendix's
    /// `CenterPointX`).
    pub center_x: Vec<f64>,
    /// Body speed `d center_x / dt`, element units per step (central differences).
    pub speed: Vec<f64>,
    /// Running mean of `speed`.
    pub speed_smoothed: Vec<f64>,
    /// Mean percent activation: `100 mean_e (ELong + EHoop)` over the body elements.
    pub activation_pct: Vec<f64>,
    /// Running mean of `activation_pct`.
    pub activation_pct_smoothed: Vec<f64>,
}

impl BodyKinematics {
    /// Position of element `e` (0-based) end at row `s`.
    pub fn x(&self, s: usize, e: usize) -> f64 {
        self.node_x[s * self.n_body + e]
    }

    /// Mean speed between rows `a` and `b` (`center_x` displacement over time), element
    /// units per step.
    pub fn mean_speed(&self, a: usize, b: usize) -> f64 {
        if b <= a || b >= self.steps {
            return 0.0;
        }
        (self.center_x[b] - self.center_x[a]) / (self.time[b] - self.time[a])
    }

    /// Mean of `activation_pct` over rows `a..b`.
    pub fn mean_activation_pct(&self, a: usize, b: usize) -> f64 {
        let b = b.min(self.steps);
        if b <= a {
            return 0.0;
        }
        self.activation_pct[a..b].iter().sum::<f64>() / (b - a) as f64
    }
}

/// Centered running mean over `window` samples (shrunk at the ends).
pub fn running_mean(v: &[f64], window: usize) -> Vec<f64> {
    let h = window / 2;
    let n = v.len();
    let mut prefix = Vec::with_capacity(n + 1);
    prefix.push(0.0);
    for x in v {
        let last = prefix.last().copied().unwrap_or(0.0);
        prefix.push(last + x);
    }
    (0..n)
        .map(|i| {
            let a = i.saturating_sub(h);
            let b = (i + h + 1).min(n);
            (prefix[b] - prefix[a]) / (b - a) as f64
        })
        .collect()
}

/// Temporal smoothing of a `steps x n` array with [`TEMPORAL_SMOOTHING`].
fn smooth_time(data: &[f64], steps: usize, n: usize) -> Vec<f64> {
    let k = &TEMPORAL_SMOOTHING;
    let h = k.len() / 2;
    let mut out = vec![0.0; data.len()];
    for s in 0..steps {
        let mut wsum = 0.0;
        for (j, &w) in k.iter().enumerate() {
            let src = s as isize + j as isize - h as isize;
            if src < 0 || src as usize >= steps {
                continue;
            }
            wsum += w;
            let row = &data[src as usize * n..(src as usize + 1) * n];
            for (o, x) in out[s * n..(s + 1) * n].iter_mut().zip(row) {
                *o += w * x;
            }
        }
        for o in &mut out[s * n..(s + 1) * n] {
            *o /= wsum;
        }
    }
    out
}

fn slope(v: &[f64], t: &[f64], i: usize) -> f64 {
    let n = v.len();
    if n < 2 {
        return 0.0;
    }
    let (a, b) = if i == 0 {
        (0, 1)
    } else if i == n - 1 {
        (n - 2, n - 1)
    } else {
        (i - 1, i + 1)
    };
    (v[b] - v[a]) / (t[b] - t[a])
}

/// Body kinematics of `run` (appendix motion analysis; Fig. 42 speed and activation).
pub fn body_kinematics(
    run: &ControllerRun,
    opts: &KinematicsOptions,
) -> Result<BodyKinematics, ControllerError> {
    let n = run.n_elements;
    let n_body = n - run.params.circumcision;
    if opts.start_row + 2 > run.steps {
        return Err(ControllerError::InsufficientData(format!(
            "body kinematics start at row {} but the run has {} steps",
            opts.start_row, run.steps
        )));
    }
    if opts.window == 0 {
        return Err(ControllerError::InvalidParameter {
            name: "window",
            value: 0.0,
            expected: ">= 1 step",
        });
    }
    let (lml, hml) = if opts.smooth {
        (
            smooth_time(run.array(StateArray::Lml), run.steps, n),
            smooth_time(run.array(StateArray::Hml), run.steps, n),
        )
    } else {
        (
            run.array(StateArray::Lml).to_vec(),
            run.array(StateArray::Hml).to_vec(),
        )
    };
    let mech2 = mech_boundary2(n, run.params.circumcision);
    let steps = run.steps - opts.start_row;
    let center = ((n as f64 / 2.0).round() as usize).clamp(1, n_body) - 1;
    let mut k = BodyKinematics {
        steps,
        n_body,
        time: run.time[opts.start_row..].to_vec(),
        tail_x: Vec::with_capacity(steps),
        node_x: Vec::with_capacity(steps * n_body),
        height: Vec::with_capacity(steps * n_body),
        widest: Vec::with_capacity(steps),
        center_x: Vec::with_capacity(steps),
        speed: Vec::new(),
        speed_smoothed: Vec::new(),
        activation_pct: Vec::with_capacity(steps),
        activation_pct_smoothed: Vec::new(),
    };
    let mut cum = vec![0.0; n_body];
    let mut prev_cum = vec![0.0; n_body];
    let mut tail = 0.0;
    let mut lagged_move = 0.0;
    for s in 0..steps {
        let row = opts.start_row + s;
        let l = &lml[row * n..row * n + n];
        let h = &hml[row * n..row * n + n];
        let mut acc = 0.0;
        for e in 0..n_body {
            acc += l[e];
            cum[e] = acc;
        }
        // First maximum of HML2 over the body, as MATLAB's max.
        let mut widest = 0;
        let mut best = f64::NEG_INFINITY;
        for e in 0..n_body {
            let v = h[e] * mech2[e];
            if v > best {
                best = v;
                widest = e;
            }
        }
        if s > 0 {
            let anchor = k.widest[s - 1];
            let moved = cum[anchor] - prev_cum[anchor];
            if opts.appendix_lag {
                tail -= lagged_move;
                lagged_move = moved;
            } else {
                tail -= moved;
            }
        }
        k.tail_x.push(tail);
        k.node_x.extend(cum.iter().map(|c| tail + c));
        k.height.extend_from_slice(&h[..n_body]);
        k.widest.push(widest);
        k.center_x.push(tail + cum[center]);
        let el = run.row(StateArray::ELong, row);
        let eh = run.row(StateArray::EHoop, row);
        let act: f64 = (0..n_body).map(|e| el[e] + eh[e]).sum::<f64>() / n_body as f64;
        k.activation_pct.push(100.0 * act);
        std::mem::swap(&mut cum, &mut prev_cum);
    }
    k.speed = (0..steps).map(|i| slope(&k.center_x, &k.time, i)).collect();
    k.speed_smoothed = running_mean(&k.speed, opts.window);
    k.activation_pct_smoothed = running_mean(&k.activation_pct, opts.window);
    Ok(k)
}

/// Which elements become markers and how element units map to metres and seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkerOptions {
    /// A marker at the head-side end of every `every`-th body element (`every, 2 every,
    /// ...`, up to `n_body`); default 11 gives 12 markers at elements 11..132.
    pub every: usize,
    /// Metres per element unit. Default 0.005: the 132 body elements at rest length 0.5
    /// measure 0.33 m, the second prototype's actuated length (ch. 10.2).
    pub metres_per_unit: f64,
    /// Seconds per step. Default 0.01 (100 frames per second, as the synthetic trials);
    /// the thesis gives no time scale for the controller.
    pub seconds_per_step: f64,
}

impl Default for MarkerOptions {
    fn default() -> Self {
        MarkerOptions {
            every: 11,
            metres_per_unit: 0.005,
            seconds_per_step: 0.01,
        }
    }
}

/// Marker tracks in the canonical frame of `ingest::Tracks` (head first, +x forward, y the
/// height above the ground, metres; time from the first row, seconds).
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerTracks {
    /// Marker names, head first: `e<element>` (1-based element whose head-side end it is).
    pub markers: Vec<String>,
    /// Element (1-based) of each marker.
    pub element: Vec<usize>,
    /// Time of each frame, seconds from the first analysed row.
    pub time_s: Vec<f64>,
    /// `x_m[marker][frame]`.
    pub x_m: Vec<Vec<f64>>,
    /// `y_m[marker][frame]`: the element's height (top of the body resting on the ground).
    pub y_m: Vec<Vec<f64>>,
}

/// The documented subset of elements of `kin` as marker tracks.
pub fn marker_tracks(
    kin: &BodyKinematics,
    opts: &MarkerOptions,
) -> Result<MarkerTracks, ControllerError> {
    if opts.every == 0 || opts.every > kin.n_body {
        return Err(ControllerError::InvalidParameter {
            name: "every",
            value: opts.every as f64,
            expected: "1 ..= number of body elements",
        });
    }
    for (name, v) in [
        ("metres_per_unit", opts.metres_per_unit),
        ("seconds_per_step", opts.seconds_per_step),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(ControllerError::InvalidParameter {
                name,
                value: v,
                expected: "> 0",
            });
        }
    }
    let element: Vec<usize> = (1..=kin.n_body / opts.every)
        .rev()
        .map(|k| k * opts.every)
        .collect();
    let t0 = kin.time.first().copied().unwrap_or(0.0);
    let m = opts.metres_per_unit;
    Ok(MarkerTracks {
        markers: element.iter().map(|e| format!("e{e}")).collect(),
        time_s: kin
            .time
            .iter()
            .map(|t| (t - t0) * opts.seconds_per_step)
            .collect(),
        x_m: element
            .iter()
            .map(|&e| (0..kin.steps).map(|s| kin.x(s, e - 1) * m).collect())
            .collect(),
        y_m: element
            .iter()
            .map(|&e| {
                (0..kin.steps)
                    .map(|s| kin.height[s * kin.n_body + e - 1] * m)
                    .collect()
            })
            .collect(),
        element,
    })
}
