//! Wave measures of a controller run (Fig. 38, 39): temporal frequency (signed, + when the
//! waves travel from head to tail), spatial frequency (waves per body length) and wave
//! speed, from an excitatory array after the transients.
//!
//! Method, on the interior elements (`lr_spread` away from both ends, outside the soft
//! boundary) of the rows after `transient_steps`:
//! - temporal frequency `f0` (equally spaced rows assumed): upward crossings of each element's mean-removed series with
//!   hysteresis (`+-0.1` of its standard deviation), averaged over elements, per unit `t`;
//!   fewer than one cycle in the window counts as a static wave (`f0 = 0`);
//! - direction: the phase `phi_e` of each element at `f0` (a single-frequency DFT); the
//!   mean neighbour phase step `arg sum_e Z_{e+1} conj(Z_e)` is negative for waves moving
//!   toward the head (element n), positive toward the tail;
//! - spatial frequency: at every `spatial_stride`-th row, the least-squares sinusoid
//!   `a + b cos(2 pi k x) + c sin(2 pi k x)` (x in body lengths = elements / worm_length)
//!   with the largest explained variance over `k` in `[k_min, k_max]` waves per body
//!   length (grid of 0.1, then golden-section refinement); the median over rows;
//! - wave speed = temporal / spatial frequency, body lengths per unit `t` (signed).

use super::ControllerError;
use super::engine::{ControllerRun, StateArray};

/// Options of [`wave_measures`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaveOptions {
    /// Rows skipped at the start (transients).
    pub transient_steps: usize,
    /// The array measured.
    pub array: StateArray,
    /// Elements excluded at each end; `None` uses the run's `lr_spread`.
    pub margin: Option<usize>,
    /// Every how many rows the spatial frequency is fitted.
    pub spatial_stride: usize,
    /// Smallest spatial frequency searched, waves per body length.
    pub k_min: f64,
    /// Largest spatial frequency searched, waves per body length.
    pub k_max: f64,
}

impl Default for WaveOptions {
    fn default() -> Self {
        WaveOptions {
            transient_steps: 300,
            array: StateArray::ELong,
            margin: None,
            spatial_stride: 10,
            k_min: 0.3,
            k_max: 12.0,
        }
    }
}

/// The measures of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaveMeasures {
    /// Cycles per unit `t`; + head to tail, - tail to head, 0 static.
    pub temporal_frequency: f64,
    /// Waves per body length (`worm_length` elements).
    pub spatial_frequency: f64,
    /// Body lengths per unit `t`, signed like `temporal_frequency`.
    pub wave_speed: f64,
    /// Elements per unit `t`, signed.
    pub wave_speed_elements: f64,
}

/// Wave measures of a recorded run.
pub fn wave_measures(
    run: &ControllerRun,
    opts: &WaveOptions,
) -> Result<WaveMeasures, ControllerError> {
    let margin = opts.margin.unwrap_or(run.params.lr_spread);
    let start = opts.transient_steps.min(run.steps);
    let n = run.n_elements;
    let data = &run.array(opts.array)[start * n..];
    measures_from(data, &run.time[start..], n, margin, opts)
}

/// Wave measures of a `rows x n` array with its times.
pub(crate) fn measures_from(
    data: &[f64],
    time: &[f64],
    n: usize,
    margin: usize,
    opts: &WaveOptions,
) -> Result<WaveMeasures, ControllerError> {
    check_window(time.len(), n, margin, opts)?;
    let rows = time.len();
    let lo = margin;
    let hi = n - margin;
    let m = hi - lo;
    let span = time[rows - 1] - time[0];

    let series = centred_series(data, rows, n, lo, m);
    let f0 = temporal_frequency(&series, time, m);
    let moving = f0 * span >= 1.0;
    let signed = if moving {
        travel_sign(&series, time, m, f0)
    } else {
        0.0
    };
    let spatial = spatial_frequency(data, rows, n, lo, m, opts);
    let speed = if spatial > 0.0 { signed / spatial } else { 0.0 };
    Ok(WaveMeasures {
        temporal_frequency: signed,
        spatial_frequency: spatial,
        wave_speed: speed,
        wave_speed_elements: speed * n as f64,
    })
}

/// Whether `rows` rows of `n` elements, `margin` cut at each end, and the options can be
/// measured: at least 20 rows, 8 elements and a valid wavenumber range.
fn check_window(
    rows: usize,
    n: usize,
    margin: usize,
    opts: &WaveOptions,
) -> Result<(), ControllerError> {
    if rows < 20 {
        return Err(ControllerError::InsufficientData(format!(
            "wave measures need at least 20 rows after the transients, got {rows}"
        )));
    }
    if 2 * margin + 8 > n {
        return Err(ControllerError::InsufficientData(format!(
            "margin {margin} leaves fewer than 8 of {n} elements"
        )));
    }
    if !(opts.k_min > 0.0 && opts.k_max > opts.k_min && opts.spatial_stride > 0) {
        return Err(ControllerError::InvalidParameter {
            name: "k_min",
            value: opts.k_min,
            expected: "0 < k_min < k_max and spatial_stride >= 1",
        });
    }
    Ok(())
}

/// The mean-removed series of the `m` interior elements from `lo` on, stored
/// element-major (`rows` values each).
fn centred_series(data: &[f64], rows: usize, n: usize, lo: usize, m: usize) -> Vec<f64> {
    let mut series = vec![0.0; m * rows];
    for e in 0..m {
        let col = &mut series[e * rows..(e + 1) * rows];
        for (s, c) in col.iter_mut().enumerate() {
            *c = data[s * n + lo + e];
        }
        let mean = col.iter().sum::<f64>() / rows as f64;
        for c in col.iter_mut() {
            *c -= mean;
        }
    }
    series
}

/// The temporal frequency `f0`: upward crossings of each element's series with hysteresis
/// (`+-0.1` of its standard deviation), cycles per unit `t` averaged over the `m` elements
/// (an element with fewer than two crossings, or flat, counts as 0).
fn temporal_frequency(series: &[f64], time: &[f64], m: usize) -> f64 {
    let rows = time.len();
    let mut freq_sum = 0.0;
    for e in 0..m {
        let col = &series[e * rows..(e + 1) * rows];
        let sd = (col.iter().map(|x| x * x).sum::<f64>() / rows as f64).sqrt();
        if sd < 1e-6 {
            continue;
        }
        let h = 0.1 * sd;
        let mut low = col[0] < -h;
        let mut crossings = Vec::new();
        for (s, &x) in col.iter().enumerate() {
            if low && x > h {
                crossings.push(s);
                low = false;
            } else if x < -h {
                low = true;
            }
        }
        if crossings.len() >= 2 {
            let first = time[crossings[0]];
            let last = time[crossings[crossings.len() - 1]];
            freq_sum += (crossings.len() - 1) as f64 / (last - first);
        }
    }
    freq_sum / m as f64
}

/// `f0` signed by the direction of travel: the mean neighbour phase step at `f0` (a
/// single-frequency DFT of each element) is positive toward the tail, which is `+`.
fn travel_sign(series: &[f64], time: &[f64], m: usize, f0: f64) -> f64 {
    let rows = time.len();
    let w = std::f64::consts::TAU * f0;
    let (mut zr_prev, mut zi_prev) = (0.0, 0.0);
    let (mut pr, mut pi) = (0.0, 0.0);
    for e in 0..m {
        let col = &series[e * rows..(e + 1) * rows];
        let (mut zr, mut zi) = (0.0, 0.0);
        let (mut sn, mut cs) = (w * time[0]).sin_cos();
        let (dsn, dcs) = (w * (time[1] - time[0])).sin_cos();
        for &x in col {
            zr += x * cs;
            zi -= x * sn;
            let c_next = cs * dcs - sn * dsn;
            sn = sn * dcs + cs * dsn;
            cs = c_next;
        }
        if e > 0 {
            // Z_e conj(Z_{e-1})
            pr += zr * zr_prev + zi * zi_prev;
            pi += zi * zr_prev - zr * zi_prev;
        }
        zr_prev = zr;
        zi_prev = zi;
    }
    let step = pi.atan2(pr);
    // Toward the tail the phase grows with e (positive step): head-to-tail is +.
    if step > 0.0 { f0 } else { -f0 }
}

/// The spatial frequency: the median over every `spatial_stride`-th row of the best-fitting
/// wavenumber of the interior profile (rows with a flat profile left out; 0 without any).
fn spatial_frequency(
    data: &[f64],
    rows: usize,
    n: usize,
    lo: usize,
    m: usize,
    opts: &WaveOptions,
) -> f64 {
    let mut ks = Vec::new();
    let mut profile = vec![0.0; m];
    let xs: Vec<f64> = (0..m).map(|e| (lo + e) as f64 / n as f64).collect();
    for s in (0..rows).step_by(opts.spatial_stride) {
        for (e, p) in profile.iter_mut().enumerate() {
            *p = data[s * n + lo + e];
        }
        if let Some(k) = best_wavenumber(&xs, &profile, opts.k_min, opts.k_max) {
            ks.push(k);
        }
    }
    median(&mut ks)
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let k = v.len() / 2;
    if v.len() % 2 == 1 {
        v[k]
    } else {
        0.5 * (v[k - 1] + v[k])
    }
}

/// Explained sum of squares of the least-squares fit `a + b cos(2 pi k x) + c sin(2 pi k x)`.
fn explained(xs: &[f64], y: &[f64], k: f64) -> f64 {
    let w = std::f64::consts::TAU * k;
    // Normal equations of [1, c, s].
    let (mut n, mut sc, mut ss, mut scc, mut scs, mut sss) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut y1, mut yc, mut ys, mut yy) = (0.0, 0.0, 0.0, 0.0);
    // xs are equally spaced: rotate (cos, sin) by one step instead of evaluating each.
    let x0 = xs.first().copied().unwrap_or(0.0);
    let dx = if xs.len() > 1 { xs[1] - xs[0] } else { 0.0 };
    let (mut s, mut c) = (w * x0).sin_cos();
    let (ds, dc) = (w * dx).sin_cos();
    for &v in y {
        n += 1.0;
        sc += c;
        ss += s;
        scc += c * c;
        scs += c * s;
        sss += s * s;
        y1 += v;
        yc += v * c;
        ys += v * s;
        yy += v * v;
        let c_next = c * dc - s * ds;
        s = s * dc + c * ds;
        c = c_next;
    }
    let a = nalgebra::Matrix3::new(n, sc, ss, sc, scc, scs, ss, scs, sss);
    let b = nalgebra::Vector3::new(y1, yc, ys);
    let Some(sol) = a.lu().solve(&b) else {
        return 0.0;
    };
    let fitted = sol.dot(&b);
    let mean_part = y1 * y1 / n;
    let _ = yy;
    fitted - mean_part
}

/// The `k` in `[k_min, k_max]` maximising [`explained`], or `None` for a flat profile.
fn best_wavenumber(xs: &[f64], y: &[f64], k_min: f64, k_max: f64) -> Option<f64> {
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let var: f64 = y.iter().map(|v| (v - mean) * (v - mean)).sum();
    if var < 1e-10 {
        return None;
    }
    let steps = ((k_max - k_min) / 0.1).ceil().max(2.0) as usize;
    let dk = (k_max - k_min) / steps as f64;
    let mut best = (k_min, f64::NEG_INFINITY);
    for i in 0..=steps {
        let k = k_min + i as f64 * dk;
        let v = explained(xs, y, k);
        if v > best.1 {
            best = (k, v);
        }
    }
    // Golden-section refinement within one grid step on each side.
    let (mut a, mut b) = ((best.0 - dk).max(k_min), (best.0 + dk).min(k_max));
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = b - g * (b - a);
    let mut d = a + g * (b - a);
    let (mut fc, mut fd) = (explained(xs, y, c), explained(xs, y, d));
    for _ in 0..30 {
        if fc > fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = explained(xs, y, c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = explained(xs, y, d);
        }
    }
    Some(0.5 * (a + b))
}
