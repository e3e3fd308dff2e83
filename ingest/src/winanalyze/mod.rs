//! WINanalyze CSV exports: a tolerant reader and a writer for every dialect variant.
//!
//! WINanalyze has no published export specification, so the reader accepts the family of
//! variants seen in practice (docs/formats/winanalyze.md has the precise rules):
//!
//! * optional title lines and `Key: value` metadata lines above the header row
//!   (`Frame rate: 100`, `Unit: mm`, `Project: ...`);
//! * a header row with a time column (`Time [s]`, `t [s]`, `Zeit [s]`, `Time [ms]`) and/or
//!   a frame column (`Frame`, `Frame #`, `Bild`), then per point `<name> X [unit]` and
//!   `<name> Y [unit]` (also `<name>_X`, `<name>.X`), optional velocity/acceleration and
//!   other extra columns, and optionally a unit row under the header, bracketed or bare,
//!   its frame cell usually empty (`;[s];[mm];[mm]`, `;s;mm;mm`);
//! * separator `;`, tab or `,` and decimal point or (with `;`/tab) decimal comma, both
//!   detected; quoted fields; gaps as empty cells, `-` or `NaN`;
//! * UTF-8 with or without BOM, UTF-16 and Windows-1252 (see [`crate::encoding`]), LF or
//!   CRLF, blank lines anywhere.
//!
//! [`read_winanalyze`] returns the raw table in file units ([`WinAnalyzeExport`]);
//! calibration to metres happens in [`crate::load_trial`]. [`write_winanalyze`] writes any
//! dialect variant ([`WriteOptions`]) and is what synthetic data and the property tests use.
//!
//! The files: `dialect.rs` (separator, units, metadata, [`Dialect`]), `cells.rs` (lines,
//! fields, unit-row cells), `header.rs` (header classification and the row layout),
//! `rows.rs` (the data rows: the hot loop), `write.rs` (the writer, [`TextFormat`]); this
//! file holds the export types and the reader's steps.

mod cells;
mod dialect;
mod header;
mod rows;
mod write;

use std::path::{Path, PathBuf};

use serde::Serialize;

pub(crate) use cells::Lines;
use cells::{Cell, char_column, is_blank_line, is_unit_row, split_cells};
pub use dialect::{Dialect, LineEnding, Metadata, Separator, TimeUnit, Unit};
use dialect::{MetaKey, classify_meta_key, parse_rate};
use header::{HeaderContext, Layout, UnitText, header_score};
use rows::{Decimal, RowParser, parse_data_rows};
pub use write::{
    GapToken, NameStyle, TextFormat, UnitStyle, WriteOptions, write_winanalyze, write_winanalyze_to,
};

use crate::error::IngestError;

/// How many non-blank lines are searched for the header row.
pub const HEADER_SEARCH_LINES: usize = 1000;

// ------------------------------------------------------------------------------------------
// The raw table
// ------------------------------------------------------------------------------------------

/// The time column, in its own unit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimeColumn {
    /// Unit of `values`.
    pub unit: TimeUnit,
    /// One value per data row, strictly increasing.
    pub values: Vec<f64>,
}

impl TimeColumn {
    /// The values in seconds.
    pub fn seconds(&self) -> Vec<f64> {
        let scale = self.unit.seconds_per_unit();
        self.values.iter().map(|&t| t * scale).collect()
    }
}

/// One tracked point: its X and Y columns in file units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PointTrack {
    /// Point name as written in the header (without axis and unit).
    pub name: String,
    /// Length unit of both coordinates, if the file gives one.
    pub unit: Option<Unit>,
    /// X per data row; `None` is a gap.
    pub x: Vec<Option<f64>>,
    /// Y per data row; `None` is a gap.
    pub y: Vec<Option<f64>>,
    /// Detection confidence per data row (DeepLabCut likelihood, SLEAP score), `None` for
    /// formats without one; a `None` row inside is a sample without a score.
    pub confidence: Option<Vec<Option<f64>>>,
    /// The animal (DeepLabCut `individuals`, SLEAP track) the point belongs to, for files
    /// with several; `None` otherwise.
    pub individual: Option<String>,
    /// The camera (1-based) the point was digitised in, for DLTdv8 files (one column pair
    /// per point and camera); `None` otherwise.
    pub camera: Option<u32>,
}

impl PointTrack {
    /// A point with coordinates only: no confidence, individual or camera.
    pub fn new(
        name: impl Into<String>,
        unit: Option<Unit>,
        x: Vec<Option<f64>>,
        y: Vec<Option<f64>>,
    ) -> Self {
        Self {
            name: name.into(),
            unit,
            x,
            y,
            confidence: None,
            individual: None,
            camera: None,
        }
    }
}

/// What an extra (non-coordinate) column holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub enum ExtraKind {
    /// `v`, `vX`, `vY`, `vabs`.
    Velocity,
    /// `a`, `aX`, `aY`, `aabs`.
    Acceleration,
    /// Any other named numeric column.
    Other,
}

/// A numeric column that is neither time, frame nor a coordinate (velocities,
/// accelerations, anything else). Kept, never required.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExtraColumn {
    /// Header text without the unit bracket, e.g. `Head vX`.
    pub name: String,
    /// The point it belongs to (`Head` in `Head vX`), if any.
    pub point: Option<String>,
    /// What it holds.
    pub kind: ExtraKind,
    /// Unit text as written (free form, e.g. `m/s`), if any.
    pub unit: Option<String>,
    /// One value per data row; `None` is a gap.
    pub values: Vec<Option<f64>>,
}

/// A WINanalyze export as read: values in file units, points in file order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WinAnalyzeExport {
    /// How the file is written, plus its metadata lines.
    pub dialect: Dialect,
    /// The time column, if any.
    pub time: Option<TimeColumn>,
    /// The frame column, if any (strictly increasing).
    pub frame: Option<Vec<u32>>,
    /// Points in order of first appearance in the header.
    pub points: Vec<PointTrack>,
    /// Extra columns in header order.
    pub extras: Vec<ExtraColumn>,
    /// 1-based file line of every data row.
    pub row_lines: Vec<usize>,
    /// Things the reader tolerated but a user may want to know.
    pub warnings: Vec<String>,
}

impl WinAnalyzeExport {
    /// A table made in memory (converted, tracked or synthetic, not read from a file): no
    /// extra columns, no file lines, no warnings.
    pub fn in_memory(
        dialect: Dialect,
        time: Option<TimeColumn>,
        frame: Option<Vec<u32>>,
        points: Vec<PointTrack>,
    ) -> Self {
        Self {
            dialect,
            time,
            frame,
            points,
            extras: Vec::new(),
            row_lines: Vec::new(),
            warnings: Vec::new(),
        }
    }

    /// Number of data rows.
    pub fn n_rows(&self) -> usize {
        let mut n = self.row_lines.len();
        if let Some(t) = &self.time {
            n = n.max(t.values.len());
        }
        if let Some(f) = &self.frame {
            n = n.max(f.len());
        }
        for p in &self.points {
            n = n.max(p.x.len()).max(p.y.len());
        }
        for e in &self.extras {
            n = n.max(e.values.len());
        }
        n
    }

    /// The point with this name, if present.
    pub fn point(&self, name: &str) -> Option<&PointTrack> {
        self.points.iter().find(|p| p.name == name)
    }
}

// ------------------------------------------------------------------------------------------
// The reader
// ------------------------------------------------------------------------------------------

/// A tracker's text file (DeepLabCut, SLEAP, Tracker, Kinovea, DLTdv8), recognised from its
/// content and read by its reader; `None` for anything else.
fn read_tracker_text(
    text: &str,
    path: &Path,
    encoding: crate::TextEncoding,
    bom: bool,
) -> Option<Result<WinAnalyzeExport, IngestError>> {
    if crate::deeplabcut::is_deeplabcut(text) {
        Some(crate::deeplabcut::read_deeplabcut(
            text, path, encoding, bom,
        ))
    } else if crate::sleap::is_sleap_csv(text) {
        Some(crate::sleap::read_sleap_csv(text, path, encoding, bom))
    } else if crate::osp_tracker::is_tracker(text) {
        Some(crate::osp_tracker::read_tracker(text, path, encoding, bom))
    } else if crate::kinovea::is_kinovea(text) {
        Some(crate::kinovea::read_kinovea(text, path, encoding, bom))
    } else if crate::dltdv::is_dltdv(text) {
        Some(crate::dltdv::read_dltdv(text, path, encoding, bom))
    } else {
        None
    }
}

/// The header row of a WINanalyze export and its separator: per separator, the first
/// qualifying line within [`HEADER_SEARCH_LINES`] non-blank lines; the best score wins, an
/// earlier line on ties.
fn find_header(text: &str, path: &Path) -> Result<(usize, Separator), IngestError> {
    let mut best: Option<(usize, usize, Separator)> = None; // (score, line, sep)
    let mut lines_scanned = 0;
    for sep in Separator::ALL {
        let trim_tab = sep != Separator::Tab;
        let mut scanned = 0;
        for (line_no, line) in Lines::new(text) {
            if is_blank_line(line, true) {
                continue;
            }
            scanned += 1;
            if scanned > HEADER_SEARCH_LINES {
                break;
            }
            if let Some(score) = header_score(line, sep.byte(), trim_tab) {
                let better = match best {
                    None => true,
                    Some((s, l, _)) => score > s || (score == s && line_no < l),
                };
                if better {
                    best = Some((score, line_no, sep));
                }
                break;
            }
        }
        lines_scanned = lines_scanned.max(scanned.min(HEADER_SEARCH_LINES));
    }
    match best {
        Some((_, header_line, sep)) => Ok((header_line, sep)),
        None => Err(IngestError::NoHeader {
            path: path.to_path_buf(),
            lines_scanned,
        }),
    }
}

/// Reads a WINanalyze CSV export from memory; `path` is only used in error messages.
///
/// Values stay in file units; see [`crate::load_trial`] for calibration. Errors name the
/// file, the 1-based line and column, and what was expected. Never panics.
pub fn read_winanalyze(bytes: &[u8], path: &Path) -> Result<WinAnalyzeExport, IngestError> {
    // HDF5 (DeepLabCut `.h5`, SLEAP `.analysis.h5`) is binary: recognised by its signature.
    if crate::hdf5_pose::is_hdf5(bytes) {
        return crate::hdf5_pose::read_hdf5_pose(bytes, path);
    }
    let decoded = crate::encoding::decode(bytes, path)?;
    let (encoding, bom) = (decoded.encoding, decoded.utf8_bom);
    let text: &str = &decoded.text;
    if text.bytes().all(|b| b.is_ascii_whitespace()) {
        return Err(IngestError::Empty {
            path: path.to_path_buf(),
        });
    }
    // Trackers' text layouts are recognised from the content, not the extension.
    if let Some(export) = read_tracker_text(text, path, encoding, bom) {
        return export;
    }
    let line_ending = LineEnding::of(text);
    let (header_line, sep) = find_header(text, path)?;

    let mut lines = Lines::new(text);
    let preamble = read_preamble(&mut lines, header_line, sep, path)?;
    let (unit_row, data_lines) = find_unit_row(lines, sep);

    let mut warnings: Vec<String> = decoded.warning.clone().into_iter().collect();
    let ctx = HeaderContext {
        path,
        header_line,
        cells: &preamble.header_cells,
        unit_row: unit_row.as_ref().map(|(l, c)| (*l, c.as_slice())),
        meta_unit: preamble.meta_unit,
    };
    let layout = ctx.build(&mut warnings)?;
    let parser = parse_data_rows(text, data_lines, path, header_line, sep, &layout)?;

    let dialect = Dialect {
        separator: sep,
        decimal_comma: parser.decimal == Decimal::Comma,
        encoding,
        bom,
        line_ending,
        unit: shared_unit(&layout),
        unit_row: unit_row.is_some(),
        header_line,
        header: layout.headers.clone(),
        metadata: preamble.metadata,
        format: Default::default(),
    };
    Ok(assemble_export(&layout, parser, dialect, warnings))
}

/// The title and `Key: value` lines above the header row, and the header row's cells.
struct Preamble {
    metadata: Metadata,
    /// The unit of the first `Unit:` line, with where it is written.
    meta_unit: Option<(Unit, UnitText)>,
    header_cells: Vec<Cell>,
}

/// Reads `lines` up to and including the header row (line `header_line`): every line
/// above it is a title line, or a `Key: value` metadata pair whose value is checked when
/// the key has a known meaning (frame rate, unit).
fn read_preamble(
    lines: &mut Lines<'_>,
    header_line: usize,
    sep: Separator,
    path: &Path,
) -> Result<Preamble, IngestError> {
    let sep_byte = sep.byte();
    let trim_tab = sep != Separator::Tab;
    let mut preamble = Preamble {
        metadata: Metadata::default(),
        meta_unit: None,
        header_cells: Vec::new(),
    };
    for (line_no, line) in lines.by_ref() {
        if line_no == header_line {
            preamble.header_cells = split_cells(line, sep_byte, trim_tab);
            break;
        }
        if is_blank_line(line, true) {
            continue;
        }
        let strip: &[char] = &[' ', '\t', '"', char::from(sep_byte)];
        match line.split_once(':') {
            Some((key, value)) if !key.trim_matches(strip).is_empty() => {
                let key = key.trim_matches(strip).to_owned();
                let value_trimmed = value.trim_matches(strip);
                let value_start = line.len() - value.len()
                    + (value.len() - value.trim_start_matches(strip).len());
                let column = char_column(line, value_start);
                let unit = check_metadata_value(&key, value_trimmed, line_no, column, path)?;
                if let Some(unit) = unit
                    && preamble.meta_unit.is_none()
                {
                    preamble.meta_unit = Some((
                        unit,
                        UnitText {
                            text: value_trimmed.to_owned(),
                            line: line_no,
                            column,
                        },
                    ));
                }
                preamble
                    .metadata
                    .pairs
                    .push((key, value_trimmed.to_owned()));
            }
            _ => preamble
                .metadata
                .title
                .push(line.trim_matches(strip).to_owned()),
        }
    }
    Ok(preamble)
}

/// Checks the value of metadata pair `key: value` (at `line`, `column`) when its key has a
/// known meaning: a frame rate must be a positive number, a unit a supported unit (which
/// is returned).
fn check_metadata_value(
    key: &str,
    value: &str,
    line: usize,
    column: usize,
    path: &Path,
) -> Result<Option<Unit>, IngestError> {
    match classify_meta_key(key) {
        MetaKey::FrameRate => {
            if parse_rate(value).is_none() {
                return Err(IngestError::InvalidMetadata {
                    path: path.to_path_buf(),
                    line,
                    column,
                    key: key.to_owned(),
                    value: value.to_owned(),
                    expected: "a positive frame rate in Hz, e.g. `100` or `29,97 fps`".to_owned(),
                });
            }
            Ok(None)
        }
        MetaKey::Unit => {
            let unit = Unit::parse(value).ok_or_else(|| IngestError::UnknownUnit {
                path: path.to_path_buf(),
                line,
                column,
                unit: value.to_owned(),
                what: format!("the `{key}:` line"),
                supported: Unit::SUPPORTED,
            })?;
            Ok(Some(unit))
        }
        MetaKey::Project | MetaKey::Other => Ok(None),
    }
}

/// The unit row: the next non-blank line after the header, if it is one (see
/// [`is_unit_row`]), with the lines where the data rows start (after the unit row, else
/// right after the header).
fn find_unit_row(mut lines: Lines<'_>, sep: Separator) -> (Option<(usize, Vec<Cell>)>, Lines<'_>) {
    let sep_byte = sep.byte();
    let trim_tab = sep != Separator::Tab;
    let mut data_lines = lines.clone();
    let mut unit_row: Option<(usize, Vec<Cell>)> = None;
    for (line_no, line) in lines.by_ref() {
        if is_blank_line(line, trim_tab) {
            continue;
        }
        let cells = split_cells(line, sep_byte, trim_tab);
        if is_unit_row(&cells) {
            unit_row = Some((line_no, cells));
            data_lines = lines.clone();
        }
        break;
    }
    (unit_row, data_lines)
}

/// The length unit shared by every point; `None` if there is no point or they differ.
fn shared_unit(layout: &Layout) -> Option<Unit> {
    match layout.points.first() {
        Some(first) if layout.points.iter().all(|p| p.unit == first.unit) => first.unit,
        _ => None,
    }
}

/// The export: the parsed columns handed to their points (in header order of first
/// appearance) and extra columns, with the time and frame columns the layout has.
fn assemble_export(
    layout: &Layout,
    parser: RowParser<'_>,
    dialect: Dialect,
    warnings: Vec<String>,
) -> WinAnalyzeExport {
    let mut columns = parser.columns;
    let mut take = |field: Option<usize>| {
        field
            .and_then(|f| columns.get_mut(f))
            .map(std::mem::take)
            .unwrap_or_default()
    };
    let points: Vec<PointTrack> = layout
        .points
        .iter()
        .map(|p| PointTrack {
            name: p.name.clone(),
            unit: p.unit,
            x: take(p.x),
            y: take(p.y),
            confidence: None,
            individual: None,
            camera: None,
        })
        .collect();
    let extras = layout
        .extras
        .iter()
        .map(|e| ExtraColumn {
            name: e.name.clone(),
            point: e.point.clone(),
            kind: e.kind,
            unit: e.unit.clone(),
            values: take(Some(e.field)),
        })
        .collect();
    let time = layout.time.map(|(_, unit)| TimeColumn {
        unit,
        values: parser.time,
    });
    let frame = layout.frame.map(|_| parser.frame);
    WinAnalyzeExport {
        dialect,
        time,
        frame,
        points,
        extras,
        row_lines: parser.row_lines,
        warnings,
    }
}

/// Reads a WINanalyze CSV export from a file.
pub fn read_winanalyze_file(path: &Path) -> Result<WinAnalyzeExport, IngestError> {
    let bytes = std::fs::read(path).map_err(|source| IngestError::Io {
        path: PathBuf::from(path),
        source,
    })?;
    read_winanalyze(&bytes, path)
}

#[cfg(test)]
mod tests {
    use super::header::{Axis, ColumnKind, classify_header};
    use super::*;
    use crate::decimal::parse_comma_number;

    #[test]
    fn classifies_headers() {
        assert_eq!(
            classify_header("Time [s]"),
            ColumnKind::Time {
                unit: Some("s".into())
            }
        );
        assert_eq!(classify_header("t"), ColumnKind::Time { unit: None });
        assert_eq!(
            classify_header("Zeit (ms)"),
            ColumnKind::Time {
                unit: Some("ms".into())
            }
        );
        assert_eq!(classify_header("Frame #"), ColumnKind::Frame);
        assert_eq!(classify_header("Bild Nr."), ColumnKind::Frame);
        assert_eq!(
            classify_header("Head X [mm]"),
            ColumnKind::Coord {
                name: "Head".into(),
                axis: Axis::X,
                unit: Some("mm".into())
            }
        );
        assert_eq!(
            classify_header("P 1_y"),
            ColumnKind::Coord {
                name: "P 1".into(),
                axis: Axis::Y,
                unit: None
            }
        );
        assert_eq!(
            classify_header("Head vX [m/s]"),
            ColumnKind::Extra {
                name: "Head vX".into(),
                point: Some("Head".into()),
                kind: ExtraKind::Velocity,
                unit: Some("m/s".into())
            }
        );
        assert_eq!(
            classify_header("vY"),
            ColumnKind::Extra {
                name: "vY".into(),
                point: None,
                kind: ExtraKind::Velocity,
                unit: None
            }
        );
        assert!(matches!(
            classify_header("Tail a"),
            ColumnKind::Extra {
                kind: ExtraKind::Acceleration,
                ..
            }
        ));
        assert_eq!(classify_header("  "), ColumnKind::Empty);
    }

    #[test]
    fn splits_quoted_fields() {
        let cells = split_cells(r#""a;b" ; "c""d";e;;"#, b';', true);
        let texts: Vec<_> = cells.iter().map(|c| c.text.as_str()).collect();
        assert_eq!(texts, ["a;b", "c\"d", "e"]);
        assert_eq!(
            cells.iter().map(|c| c.column).collect::<Vec<_>>(),
            [2, 10, 16]
        );
    }

    #[test]
    fn meta_keys() {
        assert_eq!(classify_meta_key("Framerate [fps]"), MetaKey::FrameRate);
        assert_eq!(classify_meta_key("Frame rate"), MetaKey::FrameRate);
        assert_eq!(classify_meta_key("FPS"), MetaKey::FrameRate);
        assert_eq!(classify_meta_key("Unit"), MetaKey::Unit);
        assert_eq!(parse_rate("29,97 fps"), Some(29.97));
        assert_eq!(parse_rate("0"), None);
    }

    #[test]
    fn comma_numbers() {
        assert_eq!(parse_comma_number(b"-1,5", true), Some(-1.5));
        assert_eq!(parse_comma_number(b"1.5", true), None);
        assert_eq!(parse_comma_number(b"1.5", false), Some(1.5));
        let long = format!("0,{}1", "0".repeat(100));
        assert_eq!(parse_comma_number(long.as_bytes(), true), Some(1e-101));
        assert_eq!(
            parse_comma_number(format!("{long}.").as_bytes(), true),
            None
        );
    }
}
