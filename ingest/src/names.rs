//! Names read from files that become path components: trial ids (a sidecar's `trial_id`,
//! an MCAP file's `peristalsis.trial` record), batch keys, run ids.
//!
//! Such a name is untrusted content. It becomes one folder or file name inside `--out`, so
//! it must be exactly one plain component: `../../x` or `/etc` would write (and, with
//! `--force`, delete) outside the output folder.

/// Longest accepted name in bytes. File systems allow 255; the atomic writers add up to
/// 20 bytes around it (`.<name>.old-<pid>`, `.<name>.tmpXXXXXX`, `<name>.rrd`).
pub const MAX_NAME_BYTES: usize = 200;

/// What a valid name is, for error messages.
pub const NAME_RULE: &str = "one plain file-name component: not empty, at most 200 bytes, \
     no `/` or `\\`, not `.` or `..`, not starting with `.`, no control characters";

/// Why `name` cannot be a path component, or `None` when it can.
///
/// A leading `.` is refused too: output folders keep their temporary and replaced folders
/// under hidden names (`.<trial>.tmp*`, `.<trial>.old-*`), which a resumed batch deletes.
pub fn path_component_problem(name: &str) -> Option<String> {
    if name.is_empty() {
        return Some("is empty".to_owned());
    }
    if name == "." || name == ".." {
        return Some(format!("is `{name}`, a reference to a folder"));
    }
    if let Some(c) = name.chars().find(|c| matches!(c, '/' | '\\')) {
        return Some(format!("contains the path separator `{c}`"));
    }
    if let Some(c) = name.chars().find(|c| c.is_control()) {
        return Some(format!(
            "contains the control character U+{:04X}",
            u32::from(c)
        ));
    }
    if name.starts_with('.') {
        return Some("starts with `.` (hidden and temporary names are reserved)".to_owned());
    }
    if name.len() > MAX_NAME_BYTES {
        return Some(format!(
            "is {} bytes long (at most {MAX_NAME_BYTES})",
            name.len()
        ));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    // Guards item 4 of issue 13: every way out of the output folder is refused.
    #[test]
    fn escapes_and_reserved_names_are_refused() {
        for bad in [
            "",
            ".",
            "..",
            "../../../pwned",
            "/etc",
            "a/b",
            "a\\b",
            ".hidden",
            "a\nb",
            "a\0b",
            "tab\there",
            &"x".repeat(MAX_NAME_BYTES + 1),
        ] {
            assert!(path_component_problem(bad).is_some(), "{bad:?} accepted");
        }
    }

    #[test]
    fn ordinary_ids_are_accepted() {
        for good in [
            "T01",
            "trial 3",
            "2012-05-01_run.2",
            "Größenversuch",
            "a..b",
            &"x".repeat(MAX_NAME_BYTES),
        ] {
            assert_eq!(path_component_problem(good), None, "{good:?}");
        }
    }
}
