//! Data rows: the hot loop ([`RowParser::row`]) and the pass over every data line.

use std::path::Path;

use super::Separator;
use super::cells::{Lines, char_column, count_fields, is_blank_line, is_gap, split_field};
use super::header::{Layout, Role};
use crate::decimal::{parse_comma_number, parse_point_number};
use crate::error::IngestError;

/// The decimal mark of the numbers, known from the first cell with a fractional part.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Decimal {
    Unknown,
    Point,
    Comma,
}

/// Why a cell failed to parse; turned into an `expected ...` text on the error path.
#[derive(Debug, Clone, Copy)]
enum CellError {
    NotNumber,
    Mixed,
    NotFinite,
    MissingTime,
    BadFrame,
}

/// Parses data rows into columns, checking every cell against the layout.
pub(super) struct RowParser<'a> {
    path: &'a Path,
    header_line: usize,
    sep: Separator,
    sep_byte: u8,
    trim_tab: bool,
    pub(super) decimal: Decimal,
    roles: &'a [Role],
    headers: &'a [String],
    pub(super) columns: Vec<Vec<Option<f64>>>,
    pub(super) time: Vec<f64>,
    pub(super) frame: Vec<u32>,
    pub(super) row_lines: Vec<usize>,
    /// Previous time and frame: (value, line).
    prev_time: Option<(f64, usize)>,
    prev_frame: Option<(u32, usize)>,
}

/// Byte offset of `line` (a slice of `text`) within `text`.
fn data_lines_start(text: &str, line: &str) -> usize {
    (line.as_ptr() as usize).saturating_sub(text.as_ptr() as usize)
}

/// Estimate of the number of data rows from the first row's length, to avoid regrowing
/// every column; at least 4 bytes per field are assumed so that a short first row (all
/// gaps) cannot make the estimate much too large.
fn estimated_rows(text: &str, first_row: &str, fields: usize) -> usize {
    let remaining = text.len().saturating_sub(data_lines_start(text, first_row));
    let row_bytes = (first_row.len() + 1).max(4 * fields);
    remaining / row_bytes + 1
}

/// Parses every non-blank line of `data_lines` as a data row of `layout` (the columns
/// reserved once, from the first row's length); a file without data rows is an error.
pub(super) fn parse_data_rows<'a>(
    text: &str,
    data_lines: Lines<'_>,
    path: &'a Path,
    header_line: usize,
    sep: Separator,
    layout: &'a Layout,
) -> Result<RowParser<'a>, IngestError> {
    let mut parser = RowParser::new(path, header_line, sep, layout);
    let mut reserved = false;
    for (line_no, line) in data_lines {
        if is_blank_line(line, parser.trim_tab) {
            continue;
        }
        if !reserved {
            reserved = true;
            parser.reserve(estimated_rows(text, line, layout.roles.len()));
        }
        parser.row(line, line_no)?;
    }
    if parser.row_lines.is_empty() {
        return Err(IngestError::NoDataRows {
            path: path.to_path_buf(),
            header_line,
        });
    }
    Ok(parser)
}

impl<'a> RowParser<'a> {
    /// A parser for the data rows of `layout`, no row read yet; the decimal mark is the
    /// point with `,` as separator, else found from the cells.
    fn new(path: &'a Path, header_line: usize, sep: Separator, layout: &'a Layout) -> Self {
        RowParser {
            path,
            header_line,
            sep,
            sep_byte: sep.byte(),
            trim_tab: sep != Separator::Tab,
            decimal: if sep.allows_decimal_comma() {
                Decimal::Unknown
            } else {
                Decimal::Point
            },
            roles: &layout.roles,
            headers: &layout.headers,
            columns: vec![Vec::new(); layout.roles.len()],
            time: Vec::new(),
            frame: Vec::new(),
            row_lines: Vec::new(),
            prev_time: None,
            prev_frame: None,
        }
    }

    /// Reserves room for `rows` rows in every column the layout reads.
    fn reserve(&mut self, rows: usize) {
        for (col, role) in self.columns.iter_mut().zip(self.roles) {
            if *role == Role::Value {
                col.reserve(rows);
            }
        }
        if self.roles.contains(&Role::Time) {
            self.time.reserve(rows);
        }
        if self.roles.contains(&Role::Frame) {
            self.frame.reserve(rows);
        }
        self.row_lines.reserve(rows);
    }

    /// A value cell: `None` for a gap; the first cell with a decimal mark decides the
    /// mark for every later cell.
    #[inline]
    fn number(&mut self, cell: &str) -> Result<Option<f64>, CellError> {
        let b = cell.as_bytes();
        if is_gap(b) {
            return Ok(None);
        }
        let value = match self.decimal {
            Decimal::Point => parse_point_number(cell).ok_or(CellError::NotNumber)?,
            Decimal::Comma => parse_comma_number(b, true).ok_or(CellError::NotNumber)?,
            Decimal::Unknown => {
                let comma = b.contains(&b',');
                let point = b.contains(&b'.');
                if comma {
                    if point {
                        return Err(CellError::Mixed);
                    }
                    let v = parse_comma_number(b, false).ok_or(CellError::NotNumber)?;
                    self.decimal = Decimal::Comma;
                    v
                } else {
                    let v = parse_point_number(cell).ok_or(CellError::NotNumber)?;
                    if point {
                        self.decimal = Decimal::Point;
                    }
                    v
                }
            }
        };
        if value.is_finite() {
            Ok(Some(value))
        } else {
            Err(CellError::NotFinite)
        }
    }

    /// The `expected ...` text of a cell error.
    fn expected(&self, err: CellError) -> String {
        const TAIL: &str = "`-`, `NaN` or an empty cell";
        match err {
            CellError::NotNumber => match (self.decimal, self.sep) {
                (Decimal::Point, Separator::Comma) | (Decimal::Unknown, Separator::Comma) => {
                    format!("a number with a decimal point (`,` separates fields), {TAIL}")
                }
                (Decimal::Point, _) => {
                    format!("a number with a decimal point like the cells above, {TAIL}")
                }
                (Decimal::Comma, _) => {
                    format!("a number with a decimal comma like the cells above, {TAIL}")
                }
                (Decimal::Unknown, _) => format!("a number, {TAIL}"),
            },
            CellError::Mixed => {
                "a number with either a decimal point or a decimal comma (no thousands separators)"
                    .to_owned()
            }
            CellError::NotFinite => "a finite number".to_owned(),
            CellError::MissingTime => "a time value (the time column cannot have gaps)".to_owned(),
            CellError::BadFrame => format!(
                "a whole frame number from 0 to {} (the frame column cannot have gaps)",
                u32::MAX
            ),
        }
    }

    /// Error for field `field` of `line`, unless the row has the wrong length (then that).
    fn cell_error(
        &self,
        err: CellError,
        line: &str,
        line_no: usize,
        field: usize,
        start: usize,
        cell: &str,
    ) -> IngestError {
        if let Some(e) = self.length_error(line, line_no) {
            return e;
        }
        IngestError::InvalidCell {
            path: self.path.to_path_buf(),
            line: line_no,
            column: char_column(line, start),
            field: field + 1,
            header: self.headers.get(field).cloned().unwrap_or_default(),
            text: cell.to_owned(),
            expected: self.expected(err),
        }
    }

    /// The error of a row with more or fewer fields than the header, if it has.
    fn length_error(&self, line: &str, line_no: usize) -> Option<IngestError> {
        let found = count_fields(line, self.sep_byte, self.trim_tab);
        let expected = self.roles.len();
        let b = line.as_bytes();
        // Too few fields: count all fields, including trailing empty ones.
        let mut all = 0;
        let mut i = 0;
        loop {
            let f = split_field(b, i, self.sep_byte, self.trim_tab);
            all += 1;
            match f.next {
                Some(n) => i = n,
                None => break,
            }
        }
        if found > expected || all < expected {
            Some(IngestError::RowLength {
                path: self.path.to_path_buf(),
                line: line_no,
                found: if found > expected { found } else { all },
                expected,
                header_line: self.header_line,
            })
        } else {
            None
        }
    }

    /// Parses one data row into the columns: values (gaps allowed), time and frame
    /// (increasing, no gaps); a cell that fails, or a row of the wrong length, is an error.
    #[inline]
    fn row(&mut self, line: &str, line_no: usize) -> Result<(), IngestError> {
        let b = line.as_bytes();
        let n_cols = self.roles.len();
        let mut i = 0;
        let mut field = 0;
        let mut overflow = false;
        loop {
            let f = split_field(b, i, self.sep_byte, self.trim_tab);
            let cell = line.get(f.start..f.end).unwrap_or("");
            match self.roles.get(field) {
                Some(Role::Value) => match self.number(cell) {
                    Ok(v) => {
                        if let Some(col) = self.columns.get_mut(field) {
                            col.push(v);
                        }
                    }
                    Err(e) => return Err(self.cell_error(e, line, line_no, field, f.start, cell)),
                },
                Some(Role::Time) => self.time_cell(line, line_no, field, f.start, cell)?,
                Some(Role::Frame) => self.frame_cell(line, line_no, field, f.start, cell)?,
                Some(Role::Ignore) => {}
                None => overflow |= f.end > f.start,
            }
            field += 1;
            match f.next {
                Some(next) => i = next,
                None => break,
            }
        }
        if (field < n_cols || overflow)
            && let Some(e) = self.length_error(line, line_no)
        {
            return Err(e);
        }
        self.row_lines.push(line_no);
        Ok(())
    }

    /// The time cell of a row (field `field`, starting at byte `start` of `line`): a number,
    /// never a gap, above the previous row's time.
    #[inline]
    fn time_cell(
        &mut self,
        line: &str,
        line_no: usize,
        field: usize,
        start: usize,
        cell: &str,
    ) -> Result<(), IngestError> {
        let t = match self.number(cell) {
            Ok(Some(t)) => t,
            Ok(None) => {
                let e = CellError::MissingTime;
                return Err(self.cell_error(e, line, line_no, field, start, cell));
            }
            Err(e) => {
                return Err(self.cell_error(e, line, line_no, field, start, cell));
            }
        };
        if let Some((prev, prev_line)) = self.prev_time
            && t <= prev
        {
            let previous = (prev.to_string(), prev_line);
            return Err(self.not_increasing("time", previous, line, line_no, start, cell));
        }
        self.prev_time = Some((t, line_no));
        self.time.push(t);
        Ok(())
    }

    /// The frame cell of a row (field `field`, starting at byte `start` of `line`): a whole
    /// number from 0 to `u32::MAX`, never a gap, above the previous row's frame.
    #[inline]
    fn frame_cell(
        &mut self,
        line: &str,
        line_no: usize,
        field: usize,
        start: usize,
        cell: &str,
    ) -> Result<(), IngestError> {
        let frame = match self.number(cell) {
            Ok(Some(v)) if v >= 0.0 && v <= f64::from(u32::MAX) && v.fract() == 0.0 => {
                // In range and whole, so the conversion is exact.
                v as u32
            }
            Ok(_) | Err(CellError::NotNumber | CellError::Mixed | CellError::NotFinite) => {
                let e = CellError::BadFrame;
                return Err(self.cell_error(e, line, line_no, field, start, cell));
            }
            Err(e) => {
                return Err(self.cell_error(e, line, line_no, field, start, cell));
            }
        };
        if let Some((prev, prev_line)) = self.prev_frame
            && frame <= prev
        {
            let previous = (prev.to_string(), prev_line);
            return Err(self.not_increasing("frame number", previous, line, line_no, start, cell));
        }
        self.prev_frame = Some((frame, line_no));
        self.frame.push(frame);
        Ok(())
    }

    /// The error for a time or frame cell (`what`) at byte `start` of `line` that is not
    /// above the previous row's value (`previous`: its text and line).
    #[cold]
    fn not_increasing(
        &self,
        what: &'static str,
        (previous, previous_line): (String, usize),
        line: &str,
        line_no: usize,
        start: usize,
        cell: &str,
    ) -> IngestError {
        IngestError::NotIncreasing {
            path: self.path.to_path_buf(),
            line: line_no,
            column: char_column(line, start),
            previous_line,
            what,
            previous,
            found: cell.to_owned(),
        }
    }
}
