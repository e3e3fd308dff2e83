//! `{mean, sd, n}` of a measure over cycles, markers or lag samples.

use serde::Serialize;

/// Mean, sample standard deviation and count of the finite values of a measure. `mean` is
/// NaN without a value, `sd` NaN with fewer than two.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n - 1 in the denominator).
    pub sd: f64,
    /// Number of finite values.
    pub n: usize,
}

impl Stat {
    /// The statistics of the finite values of `values` (two passes: the mean first, then the
    /// squared deviations, which keeps the sd exact for values far from zero).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let finite: Vec<f64> = values.into_iter().filter(|v| v.is_finite()).collect();
        let n = finite.len();
        if n == 0 {
            return Self::EMPTY;
        }
        let mean = finite.iter().sum::<f64>() / n as f64;
        let sd = if n > 1 {
            (finite.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            f64::NAN
        };
        Self { mean, sd, n }
    }

    /// No values.
    pub const EMPTY: Self = Self {
        mean: f64::NAN,
        sd: f64::NAN,
        n: 0,
    };
}

/// The median of the finite values (mean of the middle two for an even count); NaN
/// without any.
pub fn median(values: impl IntoIterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Guards the spread: values 1, 2, 3, 6 have mean 3 and sample sd sqrt(14 / 3); NaN is
    // not a value; one value has no sd, none has no mean.
    #[test]
    fn mean_sd_and_count_by_hand() {
        let s = Stat::of([1.0, 2.0, f64::NAN, 3.0, 6.0]);
        assert_eq!(s.n, 4);
        assert!((s.mean - 3.0).abs() < 1e-15);
        assert!((s.sd - (14.0f64 / 3.0).sqrt()).abs() < 1e-15);
        let one = Stat::of([2.5]);
        assert_eq!((one.mean, one.n), (2.5, 1));
        assert!(one.sd.is_nan());
        assert_eq!(Stat::of([]).n, 0);
        assert!(Stat::of([f64::NAN]).mean.is_nan());
    }

    // Guards the median of odd and even counts.
    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median([3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median([4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median([f64::NAN]).is_nan());
    }
}
