//! What a diff shows: the table of what moved (trial, field, baseline, now, difference,
//! tolerance), the one-line verdict, GitHub Actions annotations and the Markdown of a job
//! summary. Every cell read from a file is shown with its control characters escaped, so a
//! hostile trial id cannot drive the terminal or forge a workflow command.

use super::{Change, FieldChange, Reading, Reason, Rule, SummaryDiff};

/// One row of the table of what moved.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Row {
    /// Trial id.
    pub trial: String,
    /// The field (`trial` for an added or missing trial, `status`, or the column).
    pub field: String,
    /// The baseline's value.
    pub baseline: String,
    /// The value now.
    pub now: String,
    /// The difference.
    pub difference: String,
    /// The tolerance it broke.
    pub tolerance: String,
    /// The kind of change: `added`, `missing`, `status` or `moved`.
    pub kind: &'static str,
}

impl Row {
    /// The cells in table order.
    pub fn cells(&self) -> [&str; 6] {
        [
            &self.trial,
            &self.field,
            &self.baseline,
            &self.now,
            &self.difference,
            &self.tolerance,
        ]
    }

    /// One line saying what moved: `field: baseline -> now (difference; tolerance ...)`.
    pub fn message(&self) -> String {
        match self.kind {
            "added" => format!("trial added (status {})", self.now),
            "missing" => format!("trial missing (status {} in the baseline)", self.baseline),
            _ => format!(
                "{}: {} -> {} ({}; tolerance: {})",
                self.field, self.baseline, self.now, self.difference, self.tolerance
            ),
        }
    }
}

/// The header of the table.
pub const HEADER: [&str; 6] = [
    "trial",
    "field",
    "baseline",
    "now",
    "difference",
    "tolerance",
];

/// The rows of the table, one per change, in trial order.
pub fn rows(diff: &SummaryDiff) -> Vec<Row> {
    diff.changes()
        .map(|(trial, change)| row(trial, change))
        .collect()
}

/// The row of one change of trial `trial`.
pub fn row(trial: &str, change: &Change) -> Row {
    let row = |field: &str, baseline: &str, now: &str, difference: &str, kind| Row {
        trial: trial.to_string(),
        field: field.to_string(),
        baseline: baseline.to_string(),
        now: now.to_string(),
        difference: difference.to_string(),
        tolerance: match kind {
            "added" => "in the baseline",
            "missing" => "in the results",
            _ => "equal",
        }
        .to_string(),
        kind,
    };
    match change {
        Change::Added { status } => row("trial", "-", status, "added", "added"),
        Change::Missing { status } => row("trial", status, "-", "missing", "missing"),
        Change::Status { baseline, now } => row("status", baseline, now, "changed", "status"),
        Change::Field(f) => field_row(trial, f),
    }
}

fn field_row(trial: &str, f: &FieldChange) -> Row {
    let (baseline, now) = pair(&f.baseline, &f.now);
    Row {
        trial: trial.to_string(),
        field: f.field.clone(),
        baseline,
        now,
        difference: difference(f),
        tolerance: tolerance(f),
        kind: "moved",
    }
}

/// The two readings as text, with enough digits that two different numbers differ.
fn pair(a: &Reading, b: &Reading) -> (String, String) {
    for digits in 6..=17 {
        let (x, y) = (reading(a, digits), reading(b, digits));
        if x != y || digits == 17 || a == b {
            return (x, y);
        }
    }
    (reading(a, 17), reading(b, 17))
}

fn reading(r: &Reading, digits: usize) -> String {
    match r {
        Reading::Missing => "null".into(),
        Reading::Integer(v) => v.to_string(),
        Reading::Text(s) => s.clone(),
        Reading::Number { value, interval } => match interval {
            Some((low, high)) => format!(
                "{} [{}, {}]",
                number(*value, digits),
                number(*low, digits),
                number(*high, digits)
            ),
            None => number(*value, digits),
        },
    }
}

/// `v` with `digits` significant digits, trailing zeros dropped; scientific notation
/// outside [1e-4, 1e6).
pub fn number(v: f64, digits: usize) -> String {
    if !v.is_finite() || v == 0.0 {
        return format!("{v}");
    }
    let magnitude = v.abs().log10().floor() as i32;
    if !(-4..6).contains(&magnitude) {
        let text = format!("{v:.*e}", digits.saturating_sub(1));
        return match text.split_once('e') {
            Some((mantissa, exponent)) => format!("{}e{exponent}", trim_zeros(mantissa)),
            None => text,
        };
    }
    let decimals = (digits as i32 - 1 - magnitude).max(0) as usize;
    trim_zeros(&format!("{v:.decimals$}")).to_string()
}

fn trim_zeros(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

/// The difference column: signed, with its percentage of the baseline.
fn difference(f: &FieldChange) -> String {
    match f.reason {
        Reason::Appeared => return "appeared".into(),
        Reason::Disappeared => return "gone".into(),
        Reason::IntervalGone => return "no interval now".into(),
        _ => {}
    }
    match (f.baseline.number(), f.now.number()) {
        (Some(a), Some(b)) if a.is_finite() && b.is_finite() => {
            let d = b - a;
            let sign = if d >= 0.0 { "+" } else { "" };
            if a == 0.0 {
                format!("{sign}{}", number(d, 3))
            } else {
                format!(
                    "{sign}{} ({sign}{} %)",
                    number(d, 3),
                    number(d / a.abs() * 100.0, 3)
                )
            }
        }
        _ => "changed".into(),
    }
}

/// The tolerance column: the rule the value broke.
fn tolerance(f: &FieldChange) -> String {
    if matches!(f.reason, Reason::Appeared | Reason::Disappeared) {
        return "present in both".into();
    }
    let base = f.baseline.number().unwrap_or(f64::NAN);
    match (f.rule, f.reason) {
        (Rule::Interval { low, high }, Reason::IntervalsApart) => {
            format!(
                "95 % interval overlapping [{}, {}]",
                number(low, 6),
                number(high, 6)
            )
        }
        (Rule::Interval { .. }, Reason::IntervalGone) => "a 95 % interval".into(),
        (Rule::Interval { low, high }, _) => {
            format!(
                "inside 95 % interval [{}, {}]",
                number(low, 6),
                number(high, 6)
            )
        }
        (Rule::Exact, _) => "equal".into(),
        (Rule::Absolute(a), _) => format!("±{}", number(a, 6)),
        (rule @ Rule::Relative { percent, .. }, _) => match rule.limit(base) {
            Some(limit) if limit.is_finite() => {
                format!("±{} % (±{})", number(percent, 6), number(limit, 3))
            }
            _ => format!("±{} %", number(percent, 6)),
        },
    }
}

/// The one-line verdict.
pub fn verdict(diff: &SummaryDiff) -> String {
    let count = |f: &dyn Fn(&Change) -> bool| {
        diff.trials
            .iter()
            .filter(|t| t.changes.iter().any(f))
            .count()
    };
    let fields = diff
        .changes()
        .filter(|(_, c)| matches!(c, Change::Field(_)))
        .count();
    let parts: Vec<String> = [
        (
            count(&|c| matches!(c, Change::Added { .. })),
            "added".to_string(),
        ),
        (
            count(&|c| matches!(c, Change::Missing { .. })),
            "missing".to_string(),
        ),
        (
            count(&|c| matches!(c, Change::Status { .. })),
            "with a changed status".to_string(),
        ),
        (
            count(&|c| matches!(c, Change::Field(_))),
            format!(
                "with {fields} moved field{}",
                if fields == 1 { "" } else { "s" }
            ),
        ),
    ]
    .into_iter()
    .filter(|(n, _)| *n > 0)
    .map(|(n, what)| format!("{n} {what}"))
    .collect();
    let moved = diff.trials.iter().filter(|t| !t.changes.is_empty()).count();
    let context = format!(
        "{} values of {} trials compared with the baseline {}",
        diff.compared,
        diff.common,
        diff.baseline.display()
    );
    if moved == 0 {
        format!("summary diff: OK, nothing moved beyond its tolerance ({context})")
    } else {
        format!(
            "summary diff: FAILED, {moved} of {} trials moved: {} ({context})",
            diff.trials.len(),
            parts.join(", ")
        )
    }
}

/// The columns that were not compared, as one line (None when all were).
pub fn not_compared(diff: &SummaryDiff) -> Option<String> {
    if diff.not_compared.is_empty() {
        return None;
    }
    let list: Vec<String> = diff
        .not_compared
        .iter()
        .map(|(name, why)| format!("{} ({why})", escape_controls(name)))
        .collect();
    Some(format!("not compared: {}", list.join(", ")))
}

/// The table as aligned text: a header, a rule and one line per row.
pub fn table(rows: &[Row]) -> String {
    let cells: Vec<[String; 6]> = rows
        .iter()
        .map(|r| r.cells().map(escape_controls))
        .collect();
    let mut widths = HEADER.map(|h| h.chars().count());
    for row in &cells {
        for (w, c) in widths.iter_mut().zip(row) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |cells: [&str; 6]| {
        let padded: Vec<String> = cells
            .iter()
            .zip(widths)
            .map(|(c, w)| format!("{c:<w$}"))
            .collect();
        padded.join("  ").trim_end().to_string() + "\n"
    };
    let mut out = line(HEADER);
    out.push_str(&line(
        widths.map(|w| "-".repeat(w)).each_ref().map(String::as_str),
    ));
    for row in &cells {
        out.push_str(&line(row.each_ref().map(String::as_str)));
    }
    out
}

/// A GitHub Actions `::error` workflow command per row.
pub fn github_annotations(rows: &[Row]) -> String {
    rows.iter()
        .map(|r| {
            format!(
                "::error title={}::{}\n",
                github_property(&escape_controls(&format!(
                    "peristalsis summary diff: trial {}",
                    r.trial
                ))),
                github_data(&escape_controls(&r.message()))
            )
        })
        .collect()
}

/// The verdict and the table as Markdown (for `$GITHUB_STEP_SUMMARY`).
pub fn markdown(diff: &SummaryDiff, rows: &[Row]) -> String {
    let cell = |s: &str| escape_controls(s).replace('|', "\\|");
    let mut out = format!(
        "\n## peristalsis summary diff\n\n{}\n",
        cell(&verdict(diff))
    );
    if !rows.is_empty() {
        out.push_str(&format!(
            "\n| {} |\n|{}\n",
            HEADER.join(" | "),
            "---|".repeat(6)
        ));
        for r in rows {
            let cells: Vec<String> = r.cells().iter().map(|c| cell(c)).collect();
            out.push_str(&format!("| {} |\n", cells.join(" | ")));
        }
    }
    out
}

/// `s` with control characters (escape sequences, newlines) written as Rust escapes.
pub fn escape_controls(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

/// The data of a workflow command, escaped as the runner expects.
fn github_data(s: &str) -> String {
    s.replace('%', "%25")
        .replace('\r', "%0D")
        .replace('\n', "%0A")
}

/// A property of a workflow command, escaped as the runner expects.
fn github_property(s: &str) -> String {
    github_data(s).replace(':', "%3A").replace(',', "%2C")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_have_six_significant_digits() {
        assert_eq!(number(0.297_963_11, 6), "0.297963");
        assert_eq!(number(0.071_694_0, 6), "0.071694");
        assert_eq!(number(6.0, 6), "6");
        assert_eq!(number(-1234.5678, 6), "-1234.57");
        assert_eq!(number(2.2e-5, 6), "2.2e-5");
        assert_eq!(number(0.0, 6), "0");
    }

    #[test]
    fn different_numbers_never_look_equal() {
        let a = Reading::Number {
            value: 0.297_963_1,
            interval: None,
        };
        let b = Reading::Number {
            value: 0.297_963_2,
            interval: None,
        };
        let (x, y) = pair(&a, &b);
        assert_ne!(x, y);
        assert_eq!(x, "0.2979631");
    }

    #[test]
    fn workflow_commands_cannot_be_forged() {
        assert_eq!(github_data("a%b\nc\r"), "a%25b%0Ac%0D");
        assert_eq!(github_property("t:1,2"), "t%3A1%2C2");
        assert_eq!(escape_controls("run\x1b[31m\n"), "run\\u{1b}[31m\\n");
    }
}
