//! The JUnit XML of a diff, for the test views of CI systems (GitHub Actions reporters,
//! GitLab's `artifacts:reports:junit`, Jenkins): one test case per trial, one failure per
//! moved field. Everything read from the summaries is escaped, and characters that XML 1.0
//! cannot hold at all (control characters) are written as visible escapes.

use super::SummaryDiff;
use super::print::{row, verdict};

/// The suite name shown by CI systems.
pub const SUITE: &str = "peristalsis summary diff";
/// The class name of every test case.
pub const CLASSNAME: &str = "peristalsis.summary";

/// The JUnit XML document of `diff`.
pub fn junit_xml(diff: &SummaryDiff) -> String {
    let tests = diff.trials.len();
    let failures = diff.trials.iter().filter(|t| !t.changes.is_empty()).count();
    let counts = format!("tests=\"{tests}\" failures=\"{failures}\" errors=\"0\"");
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    out.push_str(&format!(
        "<testsuites name=\"{}\" {counts} time=\"0\">\n",
        attribute(SUITE)
    ));
    out.push_str(&format!(
        "  <testsuite name=\"{}\" {counts} skipped=\"0\" time=\"0\">\n    <properties>\n",
        attribute(SUITE)
    ));
    for (name, value) in [
        ("baseline", diff.baseline.display().to_string()),
        ("results", diff.results.display().to_string()),
        ("verdict", verdict(diff)),
    ] {
        out.push_str(&format!(
            "      <property name=\"{name}\" value=\"{}\"/>\n",
            attribute(&value)
        ));
    }
    out.push_str("    </properties>\n");
    for trial in &diff.trials {
        let open = format!(
            "    <testcase classname=\"{CLASSNAME}\" name=\"{}\" time=\"0\"",
            attribute(&trial.id)
        );
        if trial.changes.is_empty() {
            out.push_str(&open);
            out.push_str("/>\n");
            continue;
        }
        out.push_str(&open);
        out.push_str(">\n");
        for change in &trial.changes {
            let r = row(&trial.id, change);
            let body: String = super::print::HEADER
                .iter()
                .zip(r.cells())
                .map(|(h, c)| format!("{h}: {c}\n"))
                .collect();
            out.push_str(&format!(
                "      <failure type=\"{}\" message=\"{}\">{}</failure>\n",
                r.kind,
                attribute(&r.message()),
                text(&body)
            ));
        }
        out.push_str("    </testcase>\n");
    }
    out.push_str("  </testsuite>\n</testsuites>\n");
    out
}

/// `s` as XML character data.
fn text(s: &str) -> String {
    escape(s, false)
}

/// `s` as an XML attribute value (in double quotes); line breaks and tabs as character
/// references, so that attribute normalisation keeps them.
fn attribute(s: &str) -> String {
    escape(s, true)
}

fn escape(s: &str, in_attribute: bool) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' if in_attribute => out.push_str("&quot;"),
            '\'' if in_attribute => out.push_str("&apos;"),
            '\n' if in_attribute => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            '\t' if in_attribute => out.push_str("&#9;"),
            '\n' | '\t' => out.push(c),
            // Not allowed in XML 1.0, not even as a character reference.
            c if is_forbidden(c) => out.push_str(&c.escape_unicode().to_string()),
            c => out.push(c),
        }
    }
    out
}

/// Characters outside XML 1.0's `Char` production.
fn is_forbidden(c: char) -> bool {
    matches!(c, '\u{0}'..='\u{8}' | '\u{b}' | '\u{c}' | '\u{e}'..='\u{1f}' | '\u{fffe}' | '\u{ffff}')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup_quotes_and_forbidden_characters() {
        assert_eq!(
            attribute("a<b>&\"c'\n"),
            "a&lt;b&gt;&amp;&quot;c&apos;&#10;"
        );
        assert_eq!(text("x\u{1b}y\n"), "x\\u{1b}y\n");
        assert_eq!(text("]]>"), "]]&gt;");
    }
}
