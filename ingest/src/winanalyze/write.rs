//! The writer: [`TextFormat`], [`WriteOptions`] and [`write_winanalyze`].

use std::io::Write;

use serde::Serialize;

use super::{Dialect, LineEnding, Metadata, PointTrack, Separator, Unit, WinAnalyzeExport};
use crate::encoding::{TextEncoding, UTF8_BOM};

/// The layout a text export was recognised as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize)]
pub enum TextFormat {
    /// WINanalyze-style columns (`<name> X [unit]`): the default.
    #[default]
    WinAnalyze,
    /// DeepLabCut CSV (`scorer` / `bodyparts` / `coords` rows), see [`crate::deeplabcut`].
    DeepLabCut,
    /// SLEAP analysis CSV (`track,frame_idx,...`), see [`crate::sleap`].
    SleapCsv,
    /// Open Source Physics Tracker data export (`t`, `x`, `y` per track), see
    /// [`crate::osp_tracker`].
    Tracker,
    /// Kinovea trajectory CSV (`"Time","<object>/<point>/X",...`), see [`crate::kinovea`].
    Kinovea,
    /// DLTdv8 `*xypts.csv` (`pt1_cam1_X,...`), see [`crate::dltdv`].
    DltDv,
    /// DeepLabCut `.h5` (pandas `df_with_missing` table), see [`crate::hdf5_pose`].
    DeepLabCutH5,
    /// SLEAP analysis HDF5 (`.analysis.h5`), see [`crate::hdf5_pose`].
    SleapH5,
    /// Markers tracked in a trial video or frames folder, see [`crate::video::track`].
    Video,
}

impl TextFormat {
    /// Stable name (`fit.json` `source_format`).
    pub fn name(self) -> &'static str {
        match self {
            Self::WinAnalyze => "winanalyze",
            Self::DeepLabCut => "deeplabcut",
            Self::SleapCsv => "sleap",
            Self::Tracker => "tracker",
            Self::Kinovea => "kinovea",
            Self::DltDv => "dltdv8",
            Self::DeepLabCutH5 => "deeplabcut-h5",
            Self::SleapH5 => "sleap-h5",
            Self::Video => "video",
        }
    }

    /// Whether the file's y axis points down (image coordinates): the loader flips it so
    /// that the canonical y points up, before `calibration.y_sign`.
    pub fn y_down(self) -> bool {
        matches!(
            self,
            Self::DeepLabCut
                | Self::SleapCsv
                | Self::DltDv
                | Self::DeepLabCutH5
                | Self::SleapH5
                | Self::Video
        )
    }

    /// Whether the file is HDF5, not text (its dialect's separator, encoding and lines
    /// mean nothing).
    pub fn is_hdf5(self) -> bool {
        matches!(self, Self::DeepLabCutH5 | Self::SleapH5)
    }
}

/// Where the writer puts units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum UnitStyle {
    /// In brackets after each column name: `Head X [mm]`.
    #[default]
    Brackets,
    /// In a unit row under the header: `;[s];[mm];[mm]`.
    UnitRow,
    /// Coordinates whose unit equals the `Unit:` metadata pair get no bracket; everything
    /// else (time, extras, points in another unit) keeps its bracket. The `Unit:` pair
    /// itself must be in `dialect.metadata.pairs`.
    Metadata,
}

/// How the writer joins point name and axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum NameStyle {
    /// `Head X`.
    #[default]
    Space,
    /// `Head_X`.
    Underscore,
    /// `Head.X`.
    Dot,
}

/// How the writer marks a gap.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum GapToken {
    /// An empty cell.
    #[default]
    Empty,
    /// `-`.
    Dash,
    /// `NaN`.
    NaN,
    /// `nan`.
    LowerNan,
}

impl GapToken {
    fn as_str(self) -> &'static str {
        match self {
            GapToken::Empty => "",
            GapToken::Dash => "-",
            GapToken::NaN => "NaN",
            GapToken::LowerNan => "nan",
        }
    }
}

/// Every formatting choice of [`write_winanalyze`].
#[derive(Debug, Clone, PartialEq)]
pub struct WriteOptions {
    /// Field separator.
    pub separator: Separator,
    /// Decimal comma instead of point; ignored (point written) with [`Separator::Comma`].
    pub decimal_comma: bool,
    /// Text encoding; UTF-16 is written with its byte-order mark. Characters that
    /// Windows-1252 cannot hold make [`write_winanalyze_to`] fail (and are written as
    /// `&#...;` by [`write_winanalyze`], as `encoding_rs` does).
    pub encoding: TextEncoding,
    /// Start with a UTF-8 byte-order mark (UTF-8 only).
    pub bom: bool,
    /// Line ending.
    pub line_ending: LineEnding,
    /// Where units go.
    pub unit_style: UnitStyle,
    /// How point names and axes are joined.
    pub name_style: NameStyle,
    /// Write `x`/`y` instead of `X`/`Y`.
    pub lowercase_axis: bool,
    /// Name of the time column, e.g. `Time`, `t`, `Zeit`.
    pub time_label: String,
    /// Name of the frame column, e.g. `Frame`, `Frame #`, `Bild`.
    pub frame_label: String,
    /// Quote every header cell (cells containing the separator, `"` or outer spaces are
    /// always quoted).
    pub quote_header: bool,
    /// Gap marker.
    pub gap: GapToken,
    /// End header and data rows with a separator.
    pub trailing_separator: bool,
    /// Blank lines appended at the end.
    pub trailing_blank_lines: usize,
}

impl Default for WriteOptions {
    fn default() -> Self {
        Self {
            separator: Separator::Semicolon,
            decimal_comma: false,
            encoding: TextEncoding::Utf8,
            bom: false,
            line_ending: LineEnding::Lf,
            unit_style: UnitStyle::Brackets,
            name_style: NameStyle::Space,
            lowercase_axis: false,
            time_label: "Time".to_owned(),
            frame_label: "Frame".to_owned(),
            quote_header: false,
            gap: GapToken::Empty,
            trailing_separator: false,
            trailing_blank_lines: 0,
        }
    }
}

impl WriteOptions {
    /// Options reproducing a detected dialect's separator, decimal, BOM, line ending and
    /// unit placement (everything else default).
    pub fn from_dialect(dialect: &Dialect) -> Self {
        Self {
            separator: dialect.separator,
            decimal_comma: dialect.decimal_comma,
            encoding: dialect.encoding,
            bom: dialect.bom,
            line_ending: dialect.line_ending,
            unit_style: if dialect.unit_row {
                UnitStyle::UnitRow
            } else {
                UnitStyle::Brackets
            },
            ..Self::default()
        }
    }
}

/// Writes `export` as a WINanalyze CSV file: title lines and metadata pairs of
/// `export.dialect.metadata` verbatim, then header (frame, time, every point's X and Y,
/// extras), optional unit row and data rows; values are written with `{}` (shortest
/// round-trip form), so reading the output back gives bit-identical numbers. Every other
/// formatting choice comes from `options`; the rest of `export.dialect` is ignored.
pub fn write_winanalyze(export: &WinAnalyzeExport, options: &WriteOptions) -> Vec<u8> {
    let mut out: Vec<u8> = Vec::new();
    write_preamble(&mut out, &export.dialect.metadata, options);
    let header = header_cells(export, options);
    write_header_row(&mut out, &header, options);
    let row_style = options.unit_style == UnitStyle::UnitRow;
    if row_style && header.iter().any(|(_, unit)| !unit.is_empty()) {
        write_unit_row(&mut out, &header, options);
    }
    write_data_rows(&mut out, export, options);
    let eol = options.line_ending.as_str().as_bytes();
    for _ in 0..options.trailing_blank_lines {
        out.extend_from_slice(eol);
    }
    transcode(out, options.encoding).unwrap_or_else(|(bytes, _)| bytes)
}

/// Writes the UTF-8 byte-order mark if asked for, then the title lines and `Key: value`
/// pairs of `meta` verbatim.
fn write_preamble(out: &mut Vec<u8>, meta: &Metadata, options: &WriteOptions) {
    let eol = options.line_ending.as_str().as_bytes();
    if options.bom && options.encoding == TextEncoding::Utf8 {
        out.extend_from_slice(UTF8_BOM);
    }
    for title in &meta.title {
        out.extend_from_slice(title.as_bytes());
        out.extend_from_slice(eol);
    }
    for (key, value) in &meta.pairs {
        out.extend_from_slice(key.as_bytes());
        out.extend_from_slice(b": ");
        out.extend_from_slice(value.as_bytes());
        out.extend_from_slice(eol);
    }
}

/// Every column's (header cell, unit-row cell), in the order frame, time, each point's X
/// and Y, extras.
fn header_cells(export: &WinAnalyzeExport, options: &WriteOptions) -> Vec<(String, String)> {
    let meta_unit = export.dialect.metadata.unit();
    let row_style = options.unit_style == UnitStyle::UnitRow;
    let mut header: Vec<(String, String)> = Vec::new();
    if export.frame.is_some() {
        header.push((options.frame_label.clone(), String::new()));
    }
    if let Some(time) = &export.time {
        header.push(bracket(
            options.time_label.clone(),
            Some(time.unit.as_str()),
            !row_style,
        ));
    }
    for point in &export.points {
        for letter in ['X', 'Y'] {
            header.push(coordinate_header(point, letter, meta_unit, options));
        }
    }
    for extra in &export.extras {
        header.push(bracket(
            extra.name.clone(),
            extra.unit.as_deref(),
            !row_style,
        ));
    }
    header
}

/// A column's (header cell, unit-row cell): the unit in brackets after the name when
/// `in_header`, else in the unit-row cell.
fn bracket(name: String, unit: Option<&str>, in_header: bool) -> (String, String) {
    match unit {
        Some(u) if in_header => (format!("{name} [{u}]"), String::new()),
        Some(u) => (name, format!("[{u}]")),
        None => (name, String::new()),
    }
}

/// The (header cell, unit-row cell) of `point`'s `letter` (`X` or `Y`) column: name and
/// axis joined as `options` say, the unit where the unit style puts it (no bracket under
/// [`UnitStyle::Metadata`] when the `Unit:` pair, `meta_unit`, gives it).
fn coordinate_header(
    point: &PointTrack,
    letter: char,
    meta_unit: Option<Unit>,
    options: &WriteOptions,
) -> (String, String) {
    let axis = if options.lowercase_axis {
        letter.to_ascii_lowercase()
    } else {
        letter
    };
    let name = match options.name_style {
        NameStyle::Space => format!("{} {}", point.name, axis),
        NameStyle::Underscore => format!("{}_{}", point.name, axis),
        NameStyle::Dot => format!("{}.{}", point.name, axis),
    };
    let in_header = match options.unit_style {
        UnitStyle::Brackets => true,
        UnitStyle::UnitRow => false,
        UnitStyle::Metadata => point.unit != meta_unit,
    };
    let unit = match options.unit_style {
        UnitStyle::Metadata if !in_header => None,
        _ => point.unit.map(Unit::as_str),
    };
    bracket(name, unit, in_header)
}

/// Ends a header or data row: the trailing separator if asked for, then the line ending.
fn end_row(out: &mut Vec<u8>, options: &WriteOptions) {
    if options.trailing_separator {
        out.push(options.separator.byte());
    }
    out.extend_from_slice(options.line_ending.as_str().as_bytes());
}

/// Writes the header row; a cell is quoted when `options.quote_header` says so or when it
/// holds the separator, a `"` or outer blanks.
fn write_header_row(out: &mut Vec<u8>, header: &[(String, String)], options: &WriteOptions) {
    let sep = options.separator.byte();
    let sep_char = char::from(sep);
    let needs_quotes = |cell: &str| {
        cell.contains(sep_char)
            || cell.contains('"')
            || cell.starts_with([' ', '\t'])
            || cell.ends_with([' ', '\t'])
    };
    for (i, (name, _)) in header.iter().enumerate() {
        if i > 0 {
            out.push(sep);
        }
        if options.quote_header || needs_quotes(name) {
            out.push(b'"');
            out.extend_from_slice(name.replace('"', "\"\"").as_bytes());
            out.push(b'"');
        } else {
            out.extend_from_slice(name.as_bytes());
        }
    }
    end_row(out, options);
}

/// Writes the unit row: each column's unit-row cell.
fn write_unit_row(out: &mut Vec<u8>, header: &[(String, String)], options: &WriteOptions) {
    let sep = options.separator.byte();
    for (i, (_, unit)) in header.iter().enumerate() {
        if i > 0 {
            out.push(sep);
        }
        out.extend_from_slice(unit.as_bytes());
    }
    end_row(out, options);
}

/// Writes one data row per row of `export`: frame, time, each point's X and Y, extras.
fn write_data_rows(out: &mut Vec<u8>, export: &WinAnalyzeExport, options: &WriteOptions) {
    let sep = options.separator.byte();
    let decimal_comma = options.decimal_comma && options.separator.allows_decimal_comma();
    let gap = options.gap.as_str().as_bytes();
    for row in 0..export.n_rows() {
        let mut first = true;
        let mut next_cell = |out: &mut Vec<u8>| {
            if !first {
                out.push(sep);
            }
            first = false;
        };
        if let Some(frames) = &export.frame {
            next_cell(out);
            if let Some(f) = frames.get(row) {
                let _ = write!(out, "{f}");
            }
        }
        if let Some(time) = &export.time {
            next_cell(out);
            write_value(out, time.values.get(row).copied(), decimal_comma, gap);
        }
        for point in &export.points {
            next_cell(out);
            write_value(out, point.x.get(row).copied().flatten(), decimal_comma, gap);
            next_cell(out);
            write_value(out, point.y.get(row).copied().flatten(), decimal_comma, gap);
        }
        for extra in &export.extras {
            next_cell(out);
            write_value(
                out,
                extra.values.get(row).copied().flatten(),
                decimal_comma,
                gap,
            );
        }
        end_row(out, options);
    }
}

/// Writes a value in its shortest round-trip form (`.` turned into `,` with
/// `decimal_comma`), or the `gap` token for `None`.
#[inline]
fn write_value(out: &mut Vec<u8>, value: Option<f64>, decimal_comma: bool, gap: &[u8]) {
    match value {
        Some(v) => {
            let start = out.len();
            // Writing to a Vec cannot fail.
            let _ = write!(out, "{v}");
            if decimal_comma && let Some(tail) = out.get_mut(start..) {
                for b in tail.iter_mut().filter(|b| **b == b'.') {
                    *b = b',';
                }
            }
        }
        None => out.extend_from_slice(gap),
    }
}

/// UTF-8 output in `encoding`; `Err` holds the output with `&#...;` for the characters
/// Windows-1252 cannot hold, and the first of them.
fn transcode(utf8: Vec<u8>, encoding: TextEncoding) -> Result<Vec<u8>, (Vec<u8>, char)> {
    if encoding == TextEncoding::Utf8 {
        return Ok(utf8);
    }
    let text = String::from_utf8(utf8).unwrap_or_else(|e| {
        // The writer only concatenates `str`s, so this cannot happen; keep the bytes readable.
        String::from_utf8_lossy(e.as_bytes()).into_owned()
    });
    match encoding.encode(&text) {
        Some(bytes) => Ok(bytes),
        None => {
            let bad = text
                .chars()
                .find(|c| TextEncoding::Windows1252.encode(&c.to_string()).is_none())
                .unwrap_or('?');
            let (bytes, _, _) = encoding_rs::WINDOWS_1252.encode(&text);
            Err((bytes.into_owned(), bad))
        }
    }
}

/// [`write_winanalyze`] into any writer.
pub fn write_winanalyze_to<W: Write>(
    mut writer: W,
    export: &WinAnalyzeExport,
    options: &WriteOptions,
) -> std::io::Result<()> {
    let utf8 = write_winanalyze(
        export,
        &WriteOptions {
            encoding: TextEncoding::Utf8,
            ..options.clone()
        },
    );
    let bytes = transcode(utf8, options.encoding).map_err(|(_, c)| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("`{c}` cannot be written in {}", options.encoding),
        )
    })?;
    writer.write_all(&bytes)
}
