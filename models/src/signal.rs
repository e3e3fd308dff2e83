//! Signal processing on sampled series: smoothed derivatives, gap filling, spectra.
//! Gaps are NaN throughout.

use std::f64::consts::TAU;

/// Savitzky-Golay first derivative with a quadratic fit over `window` samples (odd, >= 3)
/// of a series sampled at `time_s`. For a quadratic fit the centre derivative is the
/// least-squares slope `sum(j x_j) / sum(j^2) / dt`. Near the ends of a run of valid samples
/// the window shrinks symmetrically; the first and last sample of a run, where no symmetric
/// window exists, get a quadratic least-squares fit over the run's first (last) `window`
/// samples, differentiated at their own time. Runs shorter than 3 samples give NaN.
pub fn savgol_derivative(values: &[f64], time_s: &[f64], window: usize) -> Vec<f64> {
    let n = values.len().min(time_s.len());
    let half = (window.max(3) / 2).max(1);
    let mut out = vec![f64::NAN; n];
    let mut start = 0;
    while start < n {
        if values[start].is_nan() {
            start += 1;
            continue;
        }
        let mut end = start;
        while end < n && !values[end].is_nan() {
            end += 1;
        }
        slope_over_run(
            &values[start..end],
            &time_s[start..end],
            half,
            &mut out[start..end],
        );
        start = end;
    }
    out
}

fn slope_over_run(x: &[f64], t: &[f64], half: usize, out: &mut [f64]) {
    let n = x.len();
    if n < 3 {
        return;
    }
    let edge = (2 * half + 1).min(n);
    out[0] = quadratic_slope_at(&x[..edge], &t[..edge], t[0]);
    out[n - 1] = quadratic_slope_at(&x[n - edge..], &t[n - edge..], t[n - 1]);
    for i in 1..n - 1 {
        let h = half.min(i).min(n - 1 - i).max(1);
        let (lo, hi) = if i < h {
            (0, 2.min(n - 1))
        } else if i + h >= n {
            (n - 3, n - 1)
        } else {
            (i - h, i + h)
        };
        // Least-squares slope on [lo, hi] with real time stamps (robust to jitter).
        let m = (hi - lo + 1) as f64;
        let (mut st, mut sx) = (0.0, 0.0);
        for j in lo..=hi {
            st += t[j];
            sx += x[j];
        }
        let (mt, mx) = (st / m, sx / m);
        let (mut num, mut den) = (0.0, 0.0);
        for j in lo..=hi {
            let dt = t[j] - mt;
            num += dt * (x[j] - mx);
            den += dt * dt;
        }
        out[i] = if den > 0.0 { num / den } else { f64::NAN };
    }
}

/// Derivative at `t0` of the least-squares quadratic through `(t, x)` (at least 3 points):
/// `x = a + b (t - t0) + c (t - t0)^2`, solved by Cramer's rule on the 3x3 normal equations
/// (times are centred on `t0`, so `b` is the derivative there).
fn quadratic_slope_at(x: &[f64], t: &[f64], t0: f64) -> f64 {
    let (mut s0, mut s1, mut s2, mut s3, mut s4) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut y0, mut y1, mut y2) = (0.0, 0.0, 0.0);
    for (&xj, &tj) in x.iter().zip(t) {
        let d = tj - t0;
        let d2 = d * d;
        s0 += 1.0;
        s1 += d;
        s2 += d2;
        s3 += d2 * d;
        s4 += d2 * d2;
        y0 += xj;
        y1 += xj * d;
        y2 += xj * d2;
    }
    let det3 = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let normal = [[s0, s1, s2], [s1, s2, s3], [s2, s3, s4]];
    let det = det3(normal);
    if det.abs() < f64::MIN_POSITIVE {
        return f64::NAN;
    }
    // Cramer: replace the column of `b` (the second) by the right-hand side.
    det3([[s0, y0, s2], [s1, y1, s3], [s2, y2, s4]]) / det
}

/// A gap (run of NaN) in a series: first index and length in samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Gap {
    /// Index of the first missing sample.
    pub start: usize,
    /// Number of missing samples.
    pub len: usize,
}

/// Runs of NaN in `values`.
pub fn gaps(values: &[f64]) -> Vec<Gap> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < values.len() {
        if values[i].is_nan() {
            let start = i;
            while i < values.len() && values[i].is_nan() {
                i += 1;
            }
            out.push(Gap {
                start,
                len: i - start,
            });
        } else {
            i += 1;
        }
    }
    out
}

/// Fills interior gaps of at most `max_len` samples by linear interpolation in time; gaps at
/// either end or longer than `max_len` stay NaN. Returns the number of samples filled.
pub fn fill_short_gaps(values: &mut [f64], time_s: &[f64], max_len: usize) -> usize {
    let mut filled = 0;
    for gap in gaps(values) {
        let before = gap.start.checked_sub(1);
        let after = gap.start + gap.len;
        let (Some(b), true) = (before, after < values.len()) else {
            continue;
        };
        if gap.len > max_len {
            continue;
        }
        let (t0, t1) = (time_s[b], time_s[after]);
        let (x0, x1) = (values[b], values[after]);
        for i in gap.start..after {
            let u = (time_s[i] - t0) / (t1 - t0);
            values[i] = x0 + u * (x1 - x0);
        }
        filled += gap.len;
    }
    filled
}

/// The `q`-quantile (0..=1) of the finite values, by linear interpolation between order
/// statistics; `None` when there is no finite value.
pub fn quantile(values: &[f64], q: f64) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    Some(v[lo] + (pos - lo as f64) * (v[hi] - v[lo]))
}

/// Mean of the finite values (NaN when there are none).
pub fn finite_mean(values: &[f64]) -> f64 {
    let (s, n) = values
        .iter()
        .filter(|x| x.is_finite())
        .fold((0.0, 0usize), |(s, n), &x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// A series resampled on a uniform grid, demeaned, with gaps as zeros (so they add no power).
#[derive(Debug, Clone)]
pub struct UniformSeries {
    /// Time of sample 0, s.
    pub t0_s: f64,
    /// Sample spacing, s.
    pub dt_s: f64,
    /// Demeaned samples, 0 in gaps.
    pub values: Vec<f64>,
}

impl UniformSeries {
    /// Resamples `values(time_s)` by linear interpolation at spacing `dt_s` (block means are
    /// not needed: callers pick `dt_s` well above the Nyquist rate of the motion).
    pub fn resample(values: &[f64], time_s: &[f64], dt_s: f64) -> Option<Self> {
        let n = values.len().min(time_s.len());
        if n < 4 || !(dt_s > 0.0) {
            return None;
        }
        let t0 = time_s[0];
        let span = time_s[n - 1] - t0;
        let m = (span / dt_s).floor() as usize + 1;
        let mut out = Vec::with_capacity(m);
        let mut j = 0;
        for k in 0..m {
            let t = t0 + k as f64 * dt_s;
            while j + 1 < n - 1 && time_s[j + 1] <= t {
                j += 1;
            }
            let (ta, tb) = (time_s[j], time_s[j + 1]);
            let u = if tb > ta {
                ((t - ta) / (tb - ta)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            out.push(values[j] + u * (values[j + 1] - values[j]));
        }
        let mean = finite_mean(&out);
        if !mean.is_finite() {
            return None;
        }
        for v in &mut out {
            *v = if v.is_finite() { *v - mean } else { 0.0 };
        }
        Some(Self {
            t0_s: t0,
            dt_s,
            values: out,
        })
    }

    /// Complex Fourier coefficient `sum x_k exp(-i 2 pi f t_k)` at `frequency_hz`, by
    /// rotation recurrence (exact to rounding for these lengths).
    pub fn fourier(&self, frequency_hz: f64) -> (f64, f64) {
        let w = TAU * frequency_hz * self.dt_s;
        let (sw, cw) = w.sin_cos();
        let phase0 = TAU * frequency_hz * self.t0_s;
        let (mut s, mut c) = (-phase0).sin_cos();
        let (mut re, mut im) = (0.0, 0.0);
        for (k, &x) in self.values.iter().enumerate() {
            re += x * c;
            im += x * s;
            // rotate by -w
            let c2 = c * cw + s * sw;
            s = s * cw - c * sw;
            c = c2;
            if k % 256 == 255 {
                // renormalise against drift
                let r = (c * c + s * s).sqrt();
                c /= r;
                s /= r;
            }
        }
        (re, im)
    }

    /// Power `|X(f)|^2`.
    pub fn power(&self, frequency_hz: f64) -> f64 {
        let (re, im) = self.fourier(frequency_hz);
        re * re + im * im
    }

    /// Duration covered, s.
    pub fn span_s(&self) -> f64 {
        self.dt_s * self.values.len().saturating_sub(1) as f64
    }
}

/// Dominant frequency of a set of signals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrequencyEstimate {
    /// Frequency of the largest summed periodogram peak, Hz.
    pub frequency_hz: f64,
    /// Peak power over the median power of the scanned band: a confidence measure
    /// (a clean periodic signal gives hundreds or more).
    pub peak_to_median: f64,
}

/// The frequency in `[f_lo_hz, f_hi_hz]` at which the summed periodogram of `signals` peaks:
/// a scan at a quarter of the Rayleigh resolution `1/T`, then golden-section refinement.
pub fn dominant_frequency(
    signals: &[UniformSeries],
    f_lo_hz: f64,
    f_hi_hz: f64,
) -> Option<FrequencyEstimate> {
    let span = signals
        .iter()
        .map(UniformSeries::span_s)
        .fold(0.0, f64::max);
    if signals.is_empty() || span <= 0.0 || !(f_hi_hz > f_lo_hz) || f_lo_hz <= 0.0 {
        return None;
    }
    let total = |f: f64| signals.iter().map(|s| s.power(f)).sum::<f64>();
    let step = 0.25 / span;
    let n = ((f_hi_hz - f_lo_hz) / step).ceil() as usize + 1;
    let mut powers = Vec::with_capacity(n);
    let mut best = (f_lo_hz, f64::NEG_INFINITY);
    for k in 0..n {
        let f = f_lo_hz + k as f64 * step;
        let p = total(f);
        powers.push(p);
        if p > best.1 {
            best = (f, p);
        }
    }
    let (mut a, mut b) = ((best.0 - step).max(f_lo_hz), (best.0 + step).min(f_hi_hz));
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut pc, mut pd) = (total(c), total(d));
    for _ in 0..40 {
        if pc > pd {
            b = d;
            d = c;
            pd = pc;
            c = b - g * (b - a);
            pc = total(c);
        } else {
            a = c;
            c = d;
            pc = pd;
            d = a + g * (b - a);
            pd = total(d);
        }
    }
    let f = 0.5 * (a + b);
    let peak = total(f).max(best.1);
    powers.sort_by(f64::total_cmp);
    let median = powers[powers.len() / 2].max(f64::MIN_POSITIVE);
    Some(FrequencyEstimate {
        frequency_hz: f,
        peak_to_median: peak / median,
    })
}

/// Phase of the Fourier component of `series` at `frequency_hz`, rad, in (-pi, pi].
pub fn phase_at(series: &UniformSeries, frequency_hz: f64) -> f64 {
    let (re, im) = series.fourier(frequency_hz);
    im.atan2(re)
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(rad: f64) -> f64 {
    let w = rad - TAU * ((rad + std::f64::consts::PI) / TAU).floor();
    if w <= -std::f64::consts::PI {
        w + TAU
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivative_of_quadratic_is_exact_inside() {
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.01).collect();
        let x: Vec<f64> = t.iter().map(|t| 3.0 * t * t - t).collect();
        let v = savgol_derivative(&x, &t, 7);
        for i in 3..47 {
            assert!((v[i] - (6.0 * t[i] - 1.0)).abs() < 1e-9, "{i}: {}", v[i]);
        }
    }

    // Guards the end samples (issue 14 item 5): the first and last sample of a run get the
    // derivative at their own time, exact for a quadratic (the neighbour's slope was
    // returned before: 6 t - 1 at t = 0.01 instead of t = 0).
    #[test]
    fn derivative_of_quadratic_is_exact_at_the_ends() {
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.01).collect();
        let x: Vec<f64> = t.iter().map(|t| 3.0 * t * t - t).collect();
        let v = savgol_derivative(&x, &t, 7);
        assert!((v[0] - (-1.0)).abs() < 1e-9, "first: {}", v[0]);
        assert!(
            (v[49] - (6.0 * t[49] - 1.0)).abs() < 1e-9,
            "last: {}",
            v[49]
        );
        // A run of exactly 3 samples: the quadratic through them.
        let v = savgol_derivative(&x[..3], &t[..3], 7);
        assert!(
            (v[0] + 1.0).abs() < 1e-9 && (v[2] - (6.0 * t[2] - 1.0)).abs() < 1e-9,
            "{v:?}"
        );
    }

    #[test]
    fn derivative_respects_gaps() {
        let t: Vec<f64> = (0..20).map(|i| i as f64).collect();
        let mut x: Vec<f64> = t.iter().map(|t| 2.0 * t).collect();
        x[10] = f64::NAN;
        let v = savgol_derivative(&x, &t, 5);
        assert!(v[10].is_nan());
        assert!((v[9] - 2.0).abs() < 1e-12 && (v[11] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn short_gaps_filled_long_kept() {
        let t: Vec<f64> = (0..10).map(|i| i as f64).collect();
        let mut x = vec![
            0.0,
            1.0,
            f64::NAN,
            3.0,
            f64::NAN,
            f64::NAN,
            f64::NAN,
            7.0,
            8.0,
            f64::NAN,
        ];
        let filled = fill_short_gaps(&mut x, &t, 2);
        assert_eq!(filled, 1);
        assert!((x[2] - 2.0).abs() < 1e-12);
        assert!(x[4].is_nan() && x[9].is_nan());
    }

    #[test]
    fn quantile_by_hand() {
        assert_eq!(quantile(&[3.0, 1.0, 2.0, f64::NAN], 0.5), Some(2.0));
        assert_eq!(quantile(&[0.0, 10.0], 0.25), Some(2.5));
        assert_eq!(quantile(&[f64::NAN], 0.5), None);
    }

    #[test]
    fn dominant_frequency_of_a_noisy_nonsinusoid() {
        let t: Vec<f64> = (0..2000).map(|i| i as f64 * 0.01).collect();
        let f0 = 0.9;
        let x: Vec<f64> = t
            .iter()
            .enumerate()
            .map(|(i, t)| {
                (2.0 * (TAU * f0 * t).cos()).exp() + 0.5 * ((i * 7919 % 101) as f64 / 101.0 - 0.5)
            })
            .collect();
        let s = UniformSeries::resample(&x, &t, 0.05).expect("series");
        let est = dominant_frequency(&[s], 0.1, 5.0).expect("estimate");
        assert!((est.frequency_hz - f0).abs() < 2e-3, "{est:?}");
        assert!(est.peak_to_median > 100.0);
    }

    #[test]
    fn phase_of_a_shifted_cosine() {
        let t: Vec<f64> = (0..1000).map(|i| i as f64 * 0.02).collect();
        let x: Vec<f64> = t.iter().map(|t| (TAU * 0.5 * t - 1.0).cos()).collect();
        let s = UniformSeries::resample(&x, &t, 0.02).expect("series");
        assert!((phase_at(&s, 0.5) - (-1.0)).abs() < 1e-2);
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    }
}
