//! Pieces shared by the trackers' text readers ([`crate::deeplabcut`], [`crate::sleap`],
//! [`crate::osp_tracker`], [`crate::kinovea`], [`crate::dltdv`]): number cells, the
//! dialect of a tracker file.

use std::path::Path;

use crate::error::IngestError;
use crate::winanalyze::{Dialect, LineEnding, Lines, Metadata, Separator, TextFormat, Unit};

/// The non-blank lines of `text` with their 1-based numbers, line endings removed.
pub(crate) fn content_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    Lines::new(text).filter(|(_, l)| !l.trim().is_empty())
}

/// The first non-blank line of `text` (where every tracker layout is recognised).
pub(crate) fn first_content_line(text: &str) -> Option<&str> {
    content_lines(text).next().map(|(_, l)| l)
}

/// A cell without ASCII blanks and one pair of double quotes around it.
#[inline]
pub(crate) fn unquote(cell: &str) -> &str {
    let cell = cell.trim_ascii();
    cell.strip_prefix('"')
        .and_then(|c| c.strip_suffix('"'))
        .unwrap_or(cell)
}

/// Which column of a point a header cell names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Slot {
    X,
    Y,
    Score,
}

impl Slot {
    /// The axis letter for messages.
    pub fn letter(self) -> &'static str {
        match self {
            Slot::X => "X",
            Slot::Y => "Y",
            Slot::Score => "score",
        }
    }
}

/// The columns of one point found in a header; `key` names it (a node, an object and its
/// point, a point and its camera).
#[derive(Debug)]
pub(crate) struct PointColumns<K> {
    pub key: K,
    pub x: Option<usize>,
    pub y: Option<usize>,
    pub score: Option<usize>,
}

/// The points of a header in order of first appearance, each with its columns.
#[derive(Debug)]
pub(crate) struct HeaderPoints<K>(pub Vec<PointColumns<K>>);

impl<K: PartialEq> HeaderPoints<K> {
    pub fn new() -> Self {
        Self(Vec::new())
    }

    /// Records field `c` as the `slot` column of point `key`; `false` when the point
    /// already has one (a duplicated column).
    pub fn put(&mut self, key: K, slot: Slot, c: usize) -> bool {
        let k = match self.0.iter().position(|p| p.key == key) {
            Some(k) => k,
            None => {
                self.0.push(PointColumns {
                    key,
                    x: None,
                    y: None,
                    score: None,
                });
                self.0.len() - 1
            }
        };
        let Some(point) = self.0.get_mut(k) else {
            return false;
        };
        let column = match slot {
            Slot::X => &mut point.x,
            Slot::Y => &mut point.y,
            Slot::Score => &mut point.score,
        };
        column.replace(c).is_none()
    }

    /// The first point without an X or a Y column, and the one it lacks.
    pub fn incomplete(&self) -> Option<(&K, Slot)> {
        self.0.iter().find_map(|p| match (p.x, p.y) {
            (None, _) => Some((&p.key, Slot::X)),
            (_, None) => Some((&p.key, Slot::Y)),
            _ => None,
        })
    }
}

/// Appends the cells of `row`, split on the ASCII byte `sep` and with ASCII blanks around
/// each removed, to `out`. A byte loop: `str::split` with a char pattern searches with a
/// `memchr` call per cell, which costs more than the cell's number when cells are short.
#[inline]
pub(crate) fn split_cells<'a>(row: &'a str, sep: u8, out: &mut Vec<&'a str>) {
    let mut start = 0;
    for (i, &b) in row.as_bytes().iter().enumerate() {
        if b == sep {
            // `sep` is ASCII, so both ends are character boundaries.
            out.push(row.get(start..i).unwrap_or_default().trim_ascii());
            start = i + 1;
        }
    }
    out.push(row.get(start..).unwrap_or_default().trim_ascii());
}

/// Where a cell sits, for its error.
pub(crate) struct CellAt<'a> {
    pub path: &'a Path,
    pub line: usize,
    /// The row's fields (for the 1-based character column of field `field`).
    pub fields: &'a [&'a str],
    /// 0-based field index.
    pub field: usize,
    /// Header text of the column, in one or two parts (`seg01` `x`), joined by a space
    /// only for the message: a cell costs no allocation unless it is bad.
    pub header: (&'a str, &'a str),
}

/// A coordinate or score cell: empty or `NaN` (any case) is missing, a number otherwise;
/// a non-finite number is missing too (pandas writes `inf` only for damaged data).
#[inline]
pub(crate) fn number_cell(cell: &str, at: &CellAt<'_>) -> Result<Option<f64>, IngestError> {
    decimal_cell(cell, false, at)
}

/// [`number_cell`] for files that may write a decimal comma (`0,575`, `6,417E-2`): with
/// `decimal_comma` the comma is read as the decimal point, without an allocation.
#[inline]
pub(crate) fn decimal_cell(
    cell: &str,
    decimal_comma: bool,
    at: &CellAt<'_>,
) -> Result<Option<f64>, IngestError> {
    if cell.is_empty() || cell.eq_ignore_ascii_case("nan") {
        return Ok(None);
    }
    let parse = |cell: &str| {
        if decimal_comma {
            crate::decimal::parse_comma_number(cell.as_bytes(), false)
        } else {
            crate::decimal::parse_point_number(cell)
        }
    };
    // Java's number formats write the Unicode minus sign (U+2212) in some locales (Tracker
    // 6 in Norwegian: `5,426E−3`); only then is the cell copied.
    let parsed = parse(cell).or_else(|| {
        cell.contains('\u{2212}')
            .then(|| parse(&cell.replace('\u{2212}', "-")))
            .flatten()
    });
    let Some(v) = parsed else {
        return Err(IngestError::InvalidCell {
            path: at.path.to_path_buf(),
            line: at.line,
            column: 1 + at.fields[..at.field]
                .iter()
                .map(|f| f.len() + 1)
                .sum::<usize>(),
            field: at.field + 1,
            header: if at.header.1.is_empty() {
                at.header.0.to_owned()
            } else {
                format!("{} {}", at.header.0, at.header.1)
            },
            text: cell.to_owned(),
            expected: if decimal_comma {
                "a number (decimal comma or point), `NaN` or an empty cell".into()
            } else {
                "a number, `NaN` or an empty cell".into()
            },
        });
    };
    Ok(v.is_finite().then_some(v))
}

/// The dialect of a comma-separated tracker file in pixels.
pub(crate) fn pixel_dialect(
    text: &str,
    encoding: crate::TextEncoding,
    bom: bool,
    header_line: usize,
    header: Vec<String>,
    pairs: Vec<(String, String)>,
    format: TextFormat,
) -> Dialect {
    tracker_dialect(
        text,
        (encoding, bom),
        (Separator::Comma, false),
        Some(Unit::Px),
        header_line,
        header,
        pairs,
        format,
    )
}

/// The dialect of a tracker file: `(encoding, bom)`, `(separator, decimal_comma)`, the
/// length unit of its coordinates.
#[allow(clippy::too_many_arguments)]
pub(crate) fn tracker_dialect(
    text: &str,
    (encoding, bom): (crate::TextEncoding, bool),
    (separator, decimal_comma): (Separator, bool),
    unit: Option<Unit>,
    header_line: usize,
    header: Vec<String>,
    pairs: Vec<(String, String)>,
    format: TextFormat,
) -> Dialect {
    Dialect {
        separator,
        decimal_comma,
        encoding,
        bom,
        line_ending: LineEnding::of(text),
        unit,
        unit_row: false,
        header_line,
        header,
        metadata: Metadata {
            title: Vec::new(),
            pairs,
        },
        format,
    }
}
