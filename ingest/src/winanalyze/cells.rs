//! Low-level text helpers: lines, fields and cells of a line, unit-row cells.

use super::{TimeUnit, Unit};

/// Iterates over lines: (1-based number, line without `\n`/`\r\n`), LF or CRLF.
#[derive(Debug, Clone)]
pub(crate) struct Lines<'a> {
    text: &'a str,
    pos: usize,
    line_no: usize,
}

impl<'a> Lines<'a> {
    pub(crate) fn new(text: &'a str) -> Self {
        Self {
            text,
            pos: 0,
            line_no: 0,
        }
    }
}

impl<'a> Iterator for Lines<'a> {
    type Item = (usize, &'a str);

    #[inline]
    fn next(&mut self) -> Option<Self::Item> {
        let rest = self.text.get(self.pos..)?;
        if rest.is_empty() {
            return None;
        }
        let (line, advance) = match rest.find('\n') {
            Some(i) => (rest.get(..i).unwrap_or(""), i + 1),
            None => (rest, rest.len()),
        };
        self.pos += advance;
        self.line_no += 1;
        Some((self.line_no, line.strip_suffix('\r').unwrap_or(line)))
    }
}

/// 1-based character column of byte offset `byte` within `line`.
pub(super) fn char_column(line: &str, byte: usize) -> usize {
    line.get(..byte)
        .map(|s| s.chars().count() + 1)
        .unwrap_or(byte + 1)
}

/// One field of a line: byte range of its content (unquoted, trimmed) and where the next
/// field starts (`None` at the end of the line).
#[derive(Debug, Clone, Copy)]
pub(super) struct Field {
    pub(super) start: usize,
    pub(super) end: usize,
    pub(super) quoted: bool,
    pub(super) next: Option<usize>,
}

/// Whether `b` pads a field: a space, or a tab when tabs do not separate fields.
#[inline]
fn is_pad(b: u8, trim_tab: bool) -> bool {
    b == b' ' || (trim_tab && b == b'\t')
}

/// Splits the field starting at byte `i` of `b`. A field whose first non-blank character is
/// `"` is quoted (`""` inside is a literal quote); a malformed quoted field is read raw.
#[inline]
pub(super) fn split_field(b: &[u8], i: usize, sep: u8, trim_tab: bool) -> Field {
    let n = b.len();
    let mut s = i;
    while s < n && b.get(s).is_some_and(|&c| is_pad(c, trim_tab)) {
        s += 1;
    }
    if b.get(s) == Some(&b'"') {
        let mut j = s + 1;
        let mut closed = None;
        while j < n {
            if b.get(j) == Some(&b'"') {
                if b.get(j + 1) == Some(&b'"') {
                    j += 2;
                    continue;
                }
                closed = Some(j);
                break;
            }
            j += 1;
        }
        if let Some(close) = closed {
            let mut k = close + 1;
            while k < n && b.get(k).is_some_and(|&c| is_pad(c, trim_tab)) {
                k += 1;
            }
            if k >= n {
                return Field {
                    start: s + 1,
                    end: close,
                    quoted: true,
                    next: None,
                };
            }
            if b.get(k) == Some(&sep) {
                return Field {
                    start: s + 1,
                    end: close,
                    quoted: true,
                    next: Some(k + 1),
                };
            }
        }
        // Unterminated or followed by junk: read the field raw up to the separator.
    }
    let mut e = s;
    while e < n && b.get(e) != Some(&sep) {
        e += 1;
    }
    let next = (e < n).then_some(e + 1);
    let mut end = e;
    while end > s && b.get(end - 1).is_some_and(|&c| is_pad(c, trim_tab)) {
        end -= 1;
    }
    Field {
        start: s,
        end,
        quoted: false,
        next,
    }
}

/// A header or unit-row cell: unescaped text and 1-based character column.
#[derive(Debug, Clone)]
pub(super) struct Cell {
    pub(super) text: String,
    pub(super) column: usize,
}

/// Splits a whole line into cells (allocating; for header-like lines only). Trailing empty
/// cells are removed.
pub(super) fn split_cells(line: &str, sep: u8, trim_tab: bool) -> Vec<Cell> {
    let b = line.as_bytes();
    let mut cells = Vec::new();
    let mut i = 0;
    loop {
        let f = split_field(b, i, sep, trim_tab);
        let raw = line.get(f.start..f.end).unwrap_or("");
        let text = if f.quoted {
            raw.replace("\"\"", "\"")
        } else {
            raw.to_owned()
        };
        cells.push(Cell {
            text,
            column: char_column(line, f.start),
        });
        match f.next {
            Some(n) => i = n,
            None => break,
        }
    }
    while cells.last().is_some_and(|c| c.text.is_empty()) {
        cells.pop();
    }
    cells
}

/// Number of fields of a line, not counting trailing empty ones.
pub(super) fn count_fields(line: &str, sep: u8, trim_tab: bool) -> usize {
    let b = line.as_bytes();
    let mut i = 0;
    let mut count = 0;
    let mut last_nonempty = 0;
    loop {
        let f = split_field(b, i, sep, trim_tab);
        count += 1;
        if f.end > f.start {
            last_nonempty = count;
        }
        match f.next {
            Some(n) => i = n,
            None => break,
        }
    }
    last_nonempty
}

/// Whether a line is blank: only spaces, and tabs unless tab is the separator (a line of
/// tabs in a tab-separated file is a row of empty cells).
pub(super) fn is_blank_line(line: &str, trim_tab: bool) -> bool {
    line.bytes().all(|b| is_pad(b, trim_tab))
}

/// Whether a (trimmed) cell is a gap token: empty, `-`, or `NaN` in any case.
#[inline]
pub(super) fn is_gap(b: &[u8]) -> bool {
    match b.len() {
        0 => true,
        1 => b.first() == Some(&b'-'),
        3 => b.eq_ignore_ascii_case(b"nan"),
        _ => false,
    }
}

/// Whether a header-candidate cell is a number (so the line is data, not a header).
pub(super) fn looks_numeric(cell: &str) -> bool {
    let t = cell.trim();
    !t.is_empty() && (t.parse::<f64>().is_ok() || t.replace(',', ".").parse::<f64>().is_ok())
}

/// Whether the line under the header is a unit row: every non-empty cell is a unit, bracketed
/// (`[mm]`, `(s)`) or bare (`mm`, `s`, `mm/s`), and at least one is a length or time unit or
/// bracketed. Cells may be empty: the frame column has no unit, so the usual row is
/// `;s;mm;mm` or `;[s];[mm];[mm]`.
pub(super) fn is_unit_row(cells: &[Cell]) -> bool {
    let non_empty = || {
        cells
            .iter()
            .map(|c| c.text.trim())
            .filter(|t| !t.is_empty())
    };
    let known = |t: &str| {
        bracketed_unit(t).is_some() || Unit::parse(t).is_some() || TimeUnit::parse(t).is_some()
    };
    non_empty().next().is_some()
        && non_empty().all(|t| unit_row_unit(t).is_some() || bracketed_unit(t) == Some(""))
        && non_empty().any(known)
}

/// The inside of a cell that is `[unit]` or `(unit)` as a whole (possibly empty).
fn bracketed_unit(text: &str) -> Option<&str> {
    let t = text.trim();
    [('[', ']'), ('(', ')')]
        .into_iter()
        .find_map(|(open, close)| {
            t.strip_prefix(open)
                .and_then(|rest| rest.strip_suffix(close))
                .map(str::trim)
        })
}

/// The unit a unit-row cell names: the inside of `[unit]`/`(unit)`, or a bare unit-like
/// token (starts with a letter; letters, digits, `/`, `^`, `²`, `³`, `·`, `*`, `°`, `%`; at
/// most 16 characters, so a title or a name is never taken for a unit). `None` when empty.
pub(super) fn unit_row_unit(text: &str) -> Option<&str> {
    if let Some(inner) = bracketed_unit(text) {
        return (!inner.is_empty()).then_some(inner);
    }
    let t = text.trim();
    let unit_like = t.chars().count() <= 16
        && t.chars().next().is_some_and(char::is_alphabetic)
        && t.chars().all(|c| {
            c.is_alphanumeric() || matches!(c, '/' | '^' | '²' | '³' | '·' | '*' | '°' | '%')
        });
    unit_like.then_some(t)
}

/// Splits a trailing `[unit]` or `(unit)` off a header cell: (base, unit).
pub(super) fn split_unit(text: &str) -> (&str, Option<&str>) {
    let t = text.trim();
    for (open, close) in [('[', ']'), ('(', ')')] {
        if let Some(inner_end) = t.strip_suffix(close)
            && let Some(at) = inner_end.rfind(open)
        {
            let base = inner_end.get(..at).unwrap_or("").trim_end();
            let unit = inner_end.get(at + open.len_utf8()..).unwrap_or("").trim();
            return (base, (!unit.is_empty()).then_some(unit));
        }
    }
    (t, None)
}
