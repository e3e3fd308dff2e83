//! How far a field may move: the defaults (from the baseline's 95 % interval where it has
//! one, documented fixed tolerances otherwise) and the `--tolerance FIELD=ABS|REL%` flags.

use std::fmt;
use std::str::FromStr;

/// Default relative tolerance of a number without a baseline interval, percent of the
/// baseline value.
pub const DEFAULT_PERCENT: f64 = 1.0;
/// The default relative tolerance never goes below this absolute difference, so that a
/// value at zero (a strain floor on its bound) does not fail on rounding. The columns are in
/// SI units (`_m`, `_mps`, `_s`) or dimensionless, so this is a micrometre, a micrometre per
/// second, a microsecond or a millionth.
pub const DEFAULT_FLOOR: f64 = 1e-6;

/// A limit given on the command line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Limit {
    /// `FIELD=ABS`: the absolute difference may be at most this (`inf`: not checked).
    Absolute(f64),
    /// `FIELD=REL%`: the difference may be at most this percentage of the baseline value.
    Relative(f64),
}

/// One `--tolerance FIELD=ABS|REL%` flag. `FIELD` is a summary column name, and may hold
/// `*` wildcards (`*_q_slip=2%`).
#[derive(Debug, Clone, PartialEq)]
pub struct ToleranceSpec {
    /// The column name or pattern.
    pub pattern: String,
    /// Its limit.
    pub limit: Limit,
}

impl FromStr for ToleranceSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (pattern, limit) = s.split_once('=').ok_or_else(|| {
            format!(
                "`{s}`: expected FIELD=ABS or FIELD=REL% (e.g. both_clip_q_slip=0.01, speed_mps=2%)"
            )
        })?;
        let pattern = pattern.trim();
        if pattern.is_empty() {
            return Err(format!("`{s}`: the field name is empty"));
        }
        let limit = limit.trim();
        let (number, relative) = match limit.strip_suffix('%') {
            Some(number) => (number.trim(), true),
            None => (limit, false),
        };
        let value: f64 = number.parse().map_err(|_| {
            format!("`{s}`: `{limit}` is not a number or a percentage (e.g. 0.01, 2%, inf)")
        })?;
        if value.is_nan() || value < 0.0 {
            return Err(format!(
                "`{s}`: a tolerance is a number >= 0 (or inf), not `{limit}`"
            ));
        }
        Ok(Self {
            pattern: pattern.to_string(),
            limit: if relative {
                Limit::Relative(value)
            } else {
                Limit::Absolute(value)
            },
        })
    }
}

impl fmt::Display for ToleranceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.limit {
            Limit::Absolute(a) => write!(f, "{}={a}", self.pattern),
            Limit::Relative(p) => write!(f, "{}={p}%", self.pattern),
        }
    }
}

impl ToleranceSpec {
    /// Whether the flag names `field` (`*` matches any run of characters).
    pub fn matches(&self, field: &str) -> bool {
        glob_match(self.pattern.as_bytes(), field.as_bytes())
    }
}

/// `*`-only glob matching, iterative with one backtrack point (linear in practice).
fn glob_match(pattern: &[u8], text: &[u8]) -> bool {
    let (mut p, mut t) = (0, 0);
    let mut star: Option<(usize, usize)> = None;
    while t < text.len() {
        if p < pattern.len() && pattern[p] == b'*' {
            star = Some((p, t));
            p += 1;
        } else if p < pattern.len() && pattern[p] == text[t] {
            p += 1;
            t += 1;
        } else if let Some((sp, st)) = star {
            p = sp + 1;
            t = st + 1;
            star = Some((sp, st + 1));
        } else {
            return false;
        }
    }
    pattern[p..].iter().all(|&c| c == b'*')
}

/// The rule a value was checked with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rule {
    /// Equal values: text, and integers by default.
    Exact,
    /// `|now - baseline| <= limit`.
    Absolute(f64),
    /// `|now - baseline| <= max(percent / 100 * |baseline|, floor)`.
    Relative {
        /// Percent of the baseline value.
        percent: f64,
        /// Smallest absolute limit.
        floor: f64,
    },
    /// The baseline's 95 % interval: the value now must lie inside it, and the interval
    /// now must overlap it.
    Interval {
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
}

impl Rule {
    /// The default rule of a number without a baseline interval.
    pub fn default_number(integer: bool) -> Self {
        if integer {
            Rule::Exact
        } else {
            Rule::Relative {
                percent: DEFAULT_PERCENT,
                floor: DEFAULT_FLOOR,
            }
        }
    }

    /// The rule of a `--tolerance` limit.
    pub fn from_limit(limit: Limit) -> Self {
        match limit {
            Limit::Absolute(a) => Rule::Absolute(a),
            Limit::Relative(percent) => Rule::Relative {
                percent,
                floor: 0.0,
            },
        }
    }

    /// The largest allowed absolute difference from `baseline` (None for the interval
    /// rule, which is not a difference).
    pub fn limit(&self, baseline: f64) -> Option<f64> {
        match *self {
            Rule::Exact => Some(0.0),
            Rule::Absolute(a) => Some(a),
            Rule::Relative { percent, floor } => {
                Some((percent / 100.0 * baseline.abs()).max(floor))
            }
            Rule::Interval { .. } => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_absolute_relative_and_infinite_limits() {
        let spec: ToleranceSpec = "both_clip_q_slip=0.01".parse().expect("abs");
        assert_eq!(spec.limit, Limit::Absolute(0.01));
        let spec: ToleranceSpec = "speed_mps = 2.5 %".parse().expect("rel");
        assert_eq!(
            (spec.pattern.as_str(), spec.limit),
            ("speed_mps", Limit::Relative(2.5))
        );
        let spec: ToleranceSpec = "duration_s=inf".parse().expect("inf");
        assert_eq!(spec.limit, Limit::Absolute(f64::INFINITY));
    }

    #[test]
    fn refuses_malformed_limits() {
        for bad in [
            "speed_mps",
            "=1",
            "speed_mps=",
            "speed_mps=-1",
            "speed_mps=NaN",
            "x=1e",
            "x=%",
        ] {
            assert!(bad.parse::<ToleranceSpec>().is_err(), "{bad}");
        }
    }

    #[test]
    fn wildcards_match_runs_of_characters() {
        let spec: ToleranceSpec = "*_q_slip=1%".parse().expect("spec");
        assert!(spec.matches("both_clip_q_slip"));
        assert!(spec.matches("slip_q_slip"));
        assert!(!spec.matches("both_clip_q_slip_se"));
        let spec: ToleranceSpec = "both*rmse*=1".parse().expect("spec");
        assert!(spec.matches("both_clip_rmse_position_m"));
        assert!(spec.matches("both_rmse_velocity_mps"));
        assert!(!spec.matches("slip_rmse_position_m"));
        assert!(glob_match(b"**", b""));
        assert!(!glob_match(b"a", b""));
    }

    #[test]
    fn relative_default_has_a_floor() {
        let rule = Rule::default_number(false);
        assert_eq!(rule.limit(0.0), Some(DEFAULT_FLOOR));
        assert_eq!(rule.limit(-2.0), Some(0.02));
        assert_eq!(Rule::default_number(true).limit(5.0), Some(0.0));
    }
}
