//! Pieces shared by the trackers' text readers ([`crate::deeplabcut`], [`crate::sleap`],
//! [`crate::osp_tracker`], [`crate::kinovea`], [`crate::dltdv`]): header rows, row widths,
//! number cells, layout errors, the points, dialect and export of a tracker file.

use std::path::Path;

use crate::error::IngestError;
use crate::winanalyze::{
    Dialect, LineEnding, Lines, Metadata, PointTrack, Separator, TextFormat, Unit, WinAnalyzeExport,
};

/// The non-blank lines of `text` with their 1-based numbers, line endings removed.
pub(crate) fn content_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    Lines::new(text).filter(|(_, l)| !l.trim().is_empty())
}

/// The first non-blank line of `text` (where every tracker layout is recognised).
pub(crate) fn first_content_line(text: &str) -> Option<&str> {
    content_lines(text).next().map(|(_, l)| l)
}

/// The next line of `lines`, where a header row must be, with its number; none is
/// [`IngestError::Empty`].
pub(crate) fn header_row<'t>(
    lines: &mut impl Iterator<Item = (usize, &'t str)>,
    path: &Path,
) -> Result<(usize, &'t str), IngestError> {
    lines.next().ok_or_else(|| IngestError::Empty {
        path: path.to_path_buf(),
    })
}

/// The cells of a comma-separated header line, each without blanks and double quotes
/// around it.
pub(crate) fn header_cells(line: &str) -> impl Iterator<Item = &str> + Clone {
    line.split(',').map(|c| c.trim().trim_matches('"'))
}

/// The header of a comma-separated tracker file, taken off its non-blank `lines`: its
/// line number and its cells ([`header_cells`]).
pub(crate) fn comma_header<'t>(
    lines: &mut impl Iterator<Item = (usize, &'t str)>,
    path: &Path,
) -> Result<(usize, Vec<&'t str>), IngestError> {
    let (header_line, header) = header_row(lines, path)?;
    Ok((header_line, header_cells(header).collect()))
}

/// The header's cells as owned strings, for the dialect.
pub(crate) fn owned_cells(cells: &[&str]) -> Vec<String> {
    cells.iter().map(|c| (*c).to_owned()).collect()
}

/// A layout error of a tracker file of `format` at `line`.
pub(crate) fn layout_error(
    path: &Path,
    line: usize,
    format: &'static str,
    message: String,
) -> IngestError {
    IngestError::TrackerLayout {
        path: path.to_path_buf(),
        line,
        format,
        message,
    }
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

/// Drops the empty cells past the header's `width` (a separator at the end of the row), so
/// that such a row counts as the header's width.
#[inline]
pub(crate) fn drop_empty_tail(fields: &mut Vec<&str>, width: usize) {
    if fields.len() > width && fields[width..].iter().all(|f| f.is_empty()) {
        fields.truncate(width);
    }
}

/// Checks that the data row at `line` has the header's `width` fields; a row of another
/// width is an error naming the header's line.
#[inline]
pub(crate) fn check_row_width(
    fields: &[&str],
    width: usize,
    line: usize,
    header_line: usize,
    path: &Path,
) -> Result<(), IngestError> {
    if fields.len() != width {
        return Err(row_length_error(fields, width, line, header_line, path));
    }
    Ok(())
}

/// The error of the data row `fields` at `line` whose length does not fit the header's
/// `width` fields (the header at `header_line`).
pub(crate) fn row_length_error(
    fields: &[&str],
    width: usize,
    line: usize,
    header_line: usize,
    path: &Path,
) -> IngestError {
    IngestError::RowLength {
        path: path.to_path_buf(),
        line,
        found: fields.len(),
        expected: width,
        header_line,
    }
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

/// Field `field` of the data row `fields` at `line` as a number ([`decimal_cell`]);
/// `header` names its column in an error.
#[inline]
pub(crate) fn field_value(
    path: &Path,
    line: usize,
    fields: &[&str],
    field: usize,
    header: &str,
    decimal_comma: bool,
) -> Result<Option<f64>, IngestError> {
    let at = CellAt {
        path,
        line,
        fields,
        field,
        header: (header, ""),
    };
    decimal_cell(fields[field], decimal_comma, &at)
}

/// A point in pixels named `name`, its X and Y values moved out of `values` (one per header
/// column).
pub(crate) fn pixel_point<K>(
    name: String,
    columns: &PointColumns<K>,
    values: &mut [Vec<Option<f64>>],
) -> PointTrack {
    let mut take = |c: Option<usize>| {
        c.map(|c| std::mem::take(&mut values[c]))
            .unwrap_or_default()
    };
    let x = take(columns.x);
    let y = take(columns.y);
    PointTrack::new(name, Some(Unit::Px), x, y)
}

/// The export of a tracker file: its dialect, points and the line of every data row,
/// without time, frame, extra columns or warnings (a reader sets those it has).
pub(crate) fn tracker_export(
    dialect: Dialect,
    points: Vec<PointTrack>,
    row_lines: Vec<usize>,
) -> WinAnalyzeExport {
    WinAnalyzeExport {
        row_lines,
        ..WinAnalyzeExport::in_memory(dialect, None, None, points)
    }
}

/// The dialect of a comma-separated tracker file in pixels: `(encoding, bom)` as for
/// [`tracker_dialect`].
pub(crate) fn pixel_dialect(
    text: &str,
    (encoding, bom): (crate::TextEncoding, bool),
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
