//! `peristalsis summary diff`: a batch summary against an accepted baseline, trial by trial.
//!
//! Trials are matched by id: a trial only in the results is *added*, one only in the
//! baseline *missing*, one whose status differs *changed status*. For the trials in both
//! with the same status every field of the baseline is compared, generically by column:
//!
//! - a number with a 95 % interval in the baseline (`X` beside `X_ci95_low`,
//!   `X_ci95_high`) moved when the value now lies outside the baseline's interval, or the
//!   interval now no longer overlaps it, or the interval is gone; its parts (`X_se`,
//!   `X_ci95_low`, `X_ci95_high`) are judged through it, not on their own;
//! - any other floating-point number moved when it differs by more than
//!   [`DEFAULT_PERCENT`] % of the baseline value (at least [`DEFAULT_FLOOR`]);
//! - integers (`frames`) and text (`preferred_variant`, `<variant>_verdict`) moved when
//!   they differ;
//! - a value present on one side only (null on the other) moved;
//! - a `--tolerance FIELD=ABS|REL%` flag replaces the rule of the fields it names (the
//!   parts of an interval included).
//!
//! Columns only in the results are new and not compared until a new baseline is
//! accepted; the descriptive text columns ([`DESCRIPTIVE_COLUMNS`]) are never compared.

pub mod junit;
mod pages;
pub mod print;
pub mod table;
pub mod tolerance;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

pub use table::{Cell, DESCRIPTIVE_COLUMNS, SUMMARY_FILE, SummaryTable, Values};
pub use tolerance::{DEFAULT_FLOOR, DEFAULT_PERCENT, Limit, Rule, ToleranceSpec};

use crate::error::PipelineError;

/// What a diff found.
#[derive(Debug, Clone)]
pub struct SummaryDiff {
    /// The baseline's summary file.
    pub baseline: PathBuf,
    /// The results' summary file.
    pub results: PathBuf,
    /// Every trial of either side, sorted by id.
    pub trials: Vec<TrialDiff>,
    /// Trials on both sides with the same status, whose fields were compared.
    pub common: usize,
    /// Values compared (trial by field).
    pub compared: usize,
    /// Columns that were not compared, with why.
    pub not_compared: Vec<(String, String)>,
}

impl SummaryDiff {
    /// Whether anything moved.
    pub fn moved(&self) -> bool {
        self.trials.iter().any(|t| !t.changes.is_empty())
    }

    /// Every change with its trial, in table order.
    pub fn changes(&self) -> impl Iterator<Item = (&str, &Change)> {
        self.trials
            .iter()
            .flat_map(|t| t.changes.iter().map(move |c| (t.id.as_str(), c)))
    }
}

/// One trial of the diff.
#[derive(Debug, Clone)]
pub struct TrialDiff {
    /// Trial id.
    pub id: String,
    /// What moved (empty: nothing).
    pub changes: Vec<Change>,
}

/// Something that moved.
#[derive(Debug, Clone, PartialEq)]
pub enum Change {
    /// The trial is only in the results.
    Added {
        /// Its status now.
        status: String,
    },
    /// The trial is only in the baseline.
    Missing {
        /// Its status in the baseline.
        status: String,
    },
    /// The status differs (its fields are not compared).
    Status {
        /// Status in the baseline.
        baseline: String,
        /// Status now.
        now: String,
    },
    /// A field moved beyond its tolerance.
    Field(FieldChange),
}

/// A field that moved.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldChange {
    /// Column name.
    pub field: String,
    /// The baseline's value.
    pub baseline: Reading,
    /// The value now.
    pub now: Reading,
    /// The rule it was checked with.
    pub rule: Rule,
    /// Why it counts as moved.
    pub reason: Reason,
}

/// A value as compared: with its 95 % interval where it has one.
#[derive(Debug, Clone, PartialEq)]
pub enum Reading {
    /// Null.
    Missing,
    /// An integer.
    Integer(i64),
    /// A number, with its interval.
    Number {
        /// The value.
        value: f64,
        /// Its 95 % interval, when the summary has one.
        interval: Option<(f64, f64)>,
    },
    /// Text.
    Text(String),
}

impl Reading {
    /// The value as a number.
    pub fn number(&self) -> Option<f64> {
        match *self {
            Reading::Integer(v) => Some(v as f64),
            Reading::Number { value, .. } => Some(value),
            Reading::Missing | Reading::Text(_) => None,
        }
    }
}

/// Why a field counts as moved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reason {
    /// Null in the baseline, a value now.
    Appeared,
    /// A value in the baseline, null now.
    Disappeared,
    /// Text or a number that differs by more than the rule allows.
    Beyond,
    /// Now outside the baseline's 95 % interval.
    OutsideInterval,
    /// The intervals no longer overlap.
    IntervalsApart,
    /// The baseline had an interval, the results have none.
    IntervalGone,
}

/// How one field of the baseline is compared.
#[derive(Debug, Clone, PartialEq)]
enum FieldKind {
    Text,
    Number {
        integer: bool,
    },
    /// A number with interval columns `low`, `high`.
    Estimate {
        low: String,
        high: String,
    },
    /// `_se`, `_ci95_low`, `_ci95_high` of an estimate: compared only when a flag names it.
    Part,
}

/// A field of the baseline with how it is compared and its `--tolerance` override.
#[derive(Debug, Clone)]
struct Field {
    name: String,
    kind: FieldKind,
    limit: Option<Limit>,
}

/// Reads both summaries and compares them.
pub fn diff_paths(
    baseline: &Path,
    results: &Path,
    tolerances: &[ToleranceSpec],
) -> Result<SummaryDiff, PipelineError> {
    let base = SummaryTable::read(baseline)?;
    let now = SummaryTable::read(results)?;
    diff_tables(&base, &now, tolerances)
}

/// Checks that every `--tolerance` names a compared field of the baseline.
pub fn check_tolerances(
    base: &SummaryTable,
    tolerances: &[ToleranceSpec],
) -> Result<(), PipelineError> {
    fields(base, tolerances).map(|_| ())
}

/// Compares two summaries.
pub fn diff_tables(
    base: &SummaryTable,
    now: &SummaryTable,
    tolerances: &[ToleranceSpec],
) -> Result<SummaryDiff, PipelineError> {
    let fields = fields(base, tolerances)?;
    check_types(base, now, &fields)?;
    let ids: BTreeSet<&str> = base
        .ids
        .iter()
        .chain(&now.ids)
        .map(String::as_str)
        .collect();
    let (mut common, mut compared) = (0, 0);
    let trials = ids
        .into_iter()
        .map(|id| {
            let changes = match (base.row(id), now.row(id)) {
                (Some(b), Some(n)) if base.status[b] != now.status[n] => vec![Change::Status {
                    baseline: base.status[b].clone(),
                    now: now.status[n].clone(),
                }],
                (Some(b), Some(n)) => {
                    common += 1;
                    fields
                        .iter()
                        .filter_map(|f| {
                            let change = compare_field(f, base, b, now, n)?;
                            compared += 1;
                            change
                        })
                        .collect()
                }
                (Some(b), None) => vec![Change::Missing {
                    status: base.status[b].clone(),
                }],
                (None, Some(n)) => vec![Change::Added {
                    status: now.status[n].clone(),
                }],
                (None, None) => Vec::new(),
            };
            TrialDiff {
                id: id.to_string(),
                changes,
            }
        })
        .collect();
    Ok(SummaryDiff {
        baseline: base.path.clone(),
        results: now.path.clone(),
        trials,
        common,
        compared,
        not_compared: not_compared(base, now),
    })
}

/// The fields of the baseline, classified, with their overrides; an override that names
/// no compared field is an error.
fn fields(base: &SummaryTable, tolerances: &[ToleranceSpec]) -> Result<Vec<Field>, PipelineError> {
    let is_float = |name: &str| matches!(base.columns.get(name), Some(Values::Float(_)));
    // `X_se`, `X_ci95_low`, `X_ci95_high` of an estimate `X` with both interval columns.
    let is_part = |name: &str| {
        ["_se", "_ci95_low", "_ci95_high"].iter().any(|suffix| {
            name.strip_suffix(suffix).is_some_and(|x| {
                is_float(x)
                    && is_float(&format!("{x}_ci95_low"))
                    && is_float(&format!("{x}_ci95_high"))
            })
        })
    };
    let mut fields: Vec<Field> = base
        .order
        .iter()
        .map(|name| {
            let kind = match &base.columns[name] {
                Values::Text(_) => FieldKind::Text,
                Values::Integer(_) => FieldKind::Number { integer: true },
                Values::Float(_) if is_part(name) => FieldKind::Part,
                Values::Float(_) => {
                    let (low, high) = (format!("{name}_ci95_low"), format!("{name}_ci95_high"));
                    if is_float(&low) && is_float(&high) {
                        FieldKind::Estimate { low, high }
                    } else {
                        FieldKind::Number { integer: false }
                    }
                }
            };
            Field {
                name: name.clone(),
                kind,
                limit: None,
            }
        })
        .collect();
    for spec in tolerances {
        let mut named = 0;
        let wildcard = spec.pattern.contains('*');
        for field in fields.iter_mut().filter(|f| spec.matches(&f.name)) {
            // A pattern passes over text fields; a text field named exactly is an error.
            if field.kind == FieldKind::Text && wildcard {
                continue;
            }
            if field.kind == FieldKind::Text {
                return Err(PipelineError::Usage(format!(
                    "--tolerance {spec}: `{}` is a text field, compared exactly",
                    field.name
                )));
            }
            // A later flag overrides an earlier one, as on any command line.
            field.limit = Some(spec.limit);
            named += 1;
        }
        if named == 0 {
            return Err(PipelineError::Usage(unknown_field(spec, base)));
        }
    }
    Ok(fields)
}

/// The error of a `--tolerance` that names no compared field.
fn unknown_field(spec: &ToleranceSpec, base: &SummaryTable) -> String {
    let numbers: Vec<&str> = base
        .order
        .iter()
        .filter(|n| base.columns[*n].is_number())
        .map(String::as_str)
        .collect();
    let why = if ["id", "status"].contains(&spec.pattern.as_str())
        || DESCRIPTIVE_COLUMNS.contains(&spec.pattern.as_str())
    {
        "is not a compared field".to_string()
    } else {
        format!("names no column of the baseline {}", base.path.display())
    };
    let stem = spec.pattern.replace('*', "");
    let near: Vec<&str> = numbers
        .iter()
        .filter(|n| !stem.is_empty() && n.contains(stem.as_str()))
        .copied()
        .collect();
    let hint = if near.is_empty() {
        format!("the number fields are: {}", numbers.join(", "))
    } else {
        format!("did you mean {}?", near.join(", "))
    };
    format!("--tolerance {spec}: `{}` {why}; {hint}", spec.pattern)
}

/// A column that is a number on one side and text on the other is not the same field.
fn check_types(
    base: &SummaryTable,
    now: &SummaryTable,
    fields: &[Field],
) -> Result<(), PipelineError> {
    for f in fields {
        if let (Some(b), Some(n)) = (base.columns.get(&f.name), now.columns.get(&f.name))
            && b.is_number() != n.is_number()
        {
            let kind = |v: &Values| if v.is_number() { "numbers" } else { "text" };
            return Err(PipelineError::Usage(format!(
                "column `{}` holds {} in the baseline {} and {} in the results {}: not \
                 the same summary layout",
                f.name,
                kind(b),
                base.path.display(),
                kind(n),
                now.path.display()
            )));
        }
    }
    Ok(())
}

/// What was not compared: the results' new columns and columns of other types.
fn not_compared(base: &SummaryTable, now: &SummaryTable) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = now
        .order
        .iter()
        .filter(|n| !base.columns.contains_key(*n))
        .map(|n| (n.clone(), "not in the baseline".to_string()))
        .collect();
    for (side, table) in [("baseline", base), ("results", now)] {
        for (name, dtype) in &table.skipped {
            out.push((name.clone(), format!("of type {dtype} in the {side}")));
        }
    }
    out
}

/// Compares field `f` of baseline row `b` and results row `n`: None when the field is not
/// compared (an interval part that no flag names), else whether it moved.
fn compare_field(
    f: &Field,
    base: &SummaryTable,
    b: usize,
    now: &SummaryTable,
    n: usize,
) -> Option<Option<Change>> {
    let (rule, baseline, current) = readings(f, base, b, now, n)?;
    Some(judge(rule, &baseline, &current).map(|reason| {
        Change::Field(FieldChange {
            field: f.name.clone(),
            baseline,
            now: current,
            rule,
            reason,
        })
    }))
}

/// The rule of field `f` in this row and the two values it compares; None for an interval
/// part that no flag names.
fn readings(
    f: &Field,
    base: &SummaryTable,
    b: usize,
    now: &SummaryTable,
    n: usize,
) -> Option<(Rule, Reading, Reading)> {
    let interval = match &f.kind {
        FieldKind::Estimate { low, high } => Some((low.as_str(), high.as_str())),
        _ => None,
    };
    Some(match (&f.kind, f.limit) {
        (FieldKind::Part, None) => return None,
        // `FIELD=inf`: not checked at all, a value appearing or disappearing included.
        (_, Some(Limit::Absolute(a) | Limit::Relative(a))) if a == f64::INFINITY => return None,
        (FieldKind::Text, _) => (Rule::Exact, text(base, &f.name, b), text(now, &f.name, n)),
        // The interval is shown, but the flag's limit is the rule.
        (_, Some(limit)) => (
            Rule::from_limit(limit),
            number(base, &f.name, b, interval),
            number(now, &f.name, n, interval),
        ),
        (FieldKind::Estimate { .. }, None) => {
            let baseline = number(base, &f.name, b, interval);
            // A degenerate (zero-width) or absent interval gives no tolerance: the default
            // for numbers applies.
            let rule = match baseline {
                Reading::Number {
                    interval: Some((low, high)),
                    ..
                } if high > low => Rule::Interval { low, high },
                _ => Rule::default_number(false),
            };
            (rule, baseline, number(now, &f.name, n, interval))
        }
        (FieldKind::Number { integer }, None) => {
            let baseline = number(base, &f.name, b, None);
            let integer = *integer && matches!(baseline, Reading::Integer(_));
            (
                Rule::default_number(integer),
                baseline,
                number(now, &f.name, n, None),
            )
        }
    })
}

/// Whether a value moved under `rule`, and why.
fn judge(rule: Rule, baseline: &Reading, now: &Reading) -> Option<Reason> {
    match (baseline, now) {
        (Reading::Missing, Reading::Missing) => None,
        (Reading::Missing, _) => Some(Reason::Appeared),
        (_, Reading::Missing) => Some(Reason::Disappeared),
        (Reading::Text(a), Reading::Text(b)) => (a != b).then_some(Reason::Beyond),
        (Reading::Integer(a), Reading::Integer(b)) if rule == Rule::Exact => {
            (a != b).then_some(Reason::Beyond)
        }
        _ => judge_number(rule, baseline, now),
    }
}

fn judge_number(rule: Rule, baseline: &Reading, now: &Reading) -> Option<Reason> {
    let (Some(a), Some(b)) = (baseline.number(), now.number()) else {
        return Some(Reason::Beyond);
    };
    if !a.is_finite() || !b.is_finite() {
        // NaN equals NaN here, an infinity itself; anything else has moved.
        let same = (a.is_nan() && b.is_nan()) || a == b;
        return (!same).then_some(Reason::Beyond);
    }
    match rule {
        Rule::Interval { low, high } => {
            if b < low || b > high {
                return Some(Reason::OutsideInterval);
            }
            match now {
                Reading::Number {
                    interval: Some((l, h)),
                    ..
                } if l.is_finite() && h.is_finite() => {
                    (*h < low || *l > high).then_some(Reason::IntervalsApart)
                }
                _ => Some(Reason::IntervalGone),
            }
        }
        _ => {
            let limit = rule.limit(a).unwrap_or(0.0);
            ((b - a).abs() > limit).then_some(Reason::Beyond)
        }
    }
}

/// A text cell.
fn text(table: &SummaryTable, name: &str, row: usize) -> Reading {
    match table.cell(name, row) {
        Cell::Text(s) => Reading::Text(s.to_string()),
        Cell::Missing => Reading::Missing,
        Cell::Integer(v) => Reading::Text(v.to_string()),
        Cell::Float(v) => Reading::Text(v.to_string()),
    }
}

/// A number cell with its interval columns (`low`, `high`) when given and present.
fn number(table: &SummaryTable, name: &str, row: usize, interval: Option<(&str, &str)>) -> Reading {
    let value = match table.cell(name, row) {
        Cell::Integer(v) => return Reading::Integer(v),
        Cell::Float(v) => v,
        Cell::Missing | Cell::Text(_) => return Reading::Missing,
    };
    let bound = |col: &str| match table.cell(col, row) {
        Cell::Float(v) => Some(v),
        Cell::Integer(v) => Some(v as f64),
        Cell::Missing | Cell::Text(_) => None,
    };
    let interval = interval.and_then(|(low, high)| Some((bound(low)?, bound(high)?)));
    Reading::Number { value, interval }
}
