//! Number and link formatting shared by the HTML reports. Non-finite numbers print as `-`.

use crate::markdown::Estimate;

/// `v` with `digits` decimals, `-` when not finite.
pub fn num(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "-".into()
    }
}

/// `v * scale` with `digits` decimals, `-` when absent or not finite.
pub fn opt(v: Option<f64>, digits: usize, scale: f64) -> String {
    v.map_or_else(|| "-".into(), |v| num(v * scale, digits))
}

/// `value ± se` with 4 decimals.
pub fn estimate(e: Option<Estimate>) -> String {
    match e {
        None => "-".into(),
        Some(Estimate {
            value,
            std_error: Some(se),
        }) if se.is_finite() => format!("{} ± {}", num(value, 4), num(se, 4)),
        Some(Estimate { value, .. }) => num(value, 4),
    }
}

/// A link target that stays inside the report folder tree: relative paths only (no scheme,
/// no leading `/`), percent-encoded outside `A-Z a-z 0-9 - . _ ~ /`. `None` otherwise, so a
/// trial id such as `javascript:alert(1)` can never become an active link.
pub fn relative_href(path: &str) -> Option<String> {
    let path = path.trim();
    if path.is_empty() || path.starts_with('/') || path.starts_with('\\') || path.contains(':') {
        return None;
    }
    let mut out = String::with_capacity(path.len());
    for b in path.bytes() {
        if b.is_ascii_alphanumeric() || matches!(b, b'-' | b'.' | b'_' | b'~' | b'/') {
            out.push(char::from(b));
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    // Guards link sanitising: schemes and absolute paths are refused, odd characters encoded.
    #[test]
    fn hrefs() {
        assert_eq!(relative_href("javascript:alert(1)"), None);
        assert_eq!(relative_href("/etc/passwd"), None);
        assert_eq!(relative_href("https://x.invalid/a"), None);
        assert_eq!(
            relative_href("run 07/report.html").as_deref(),
            Some("run%2007/report.html")
        );
        assert_eq!(relative_href("a\"b").as_deref(), Some("a%22b"));
    }

    // Guards NaN printing and the ± form.
    #[test]
    fn numbers() {
        assert_eq!(num(f64::NAN, 3), "-");
        assert_eq!(opt(Some(0.0012), 3, 1e3), "1.200");
        let e = Estimate {
            value: 0.5,
            std_error: Some(0.01),
        };
        assert_eq!(estimate(Some(e)), "0.5000 ± 0.0100");
    }
}
