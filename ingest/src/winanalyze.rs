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

use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::decimal::{parse_comma_number, parse_point_number};
use crate::error::IngestError;

/// How many non-blank lines are searched for the header row.
pub const HEADER_SEARCH_LINES: usize = 1000;

use crate::encoding::{TextEncoding, UTF8_BOM};

// ------------------------------------------------------------------------------------------
// Dialect description
// ------------------------------------------------------------------------------------------

/// Field separator of an export.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub enum Separator {
    /// `;` (the usual choice in German locales; allows a decimal comma).
    Semicolon,
    /// Horizontal tab (allows a decimal comma).
    Tab,
    /// `,` (the decimal must then be a point).
    Comma,
    /// A single space (OSP Tracker's "space" delimiter; never detected for WINanalyze).
    Space,
}

impl Separator {
    /// Every separator, in the order used to break detection ties.
    pub const ALL: [Separator; 3] = [Separator::Semicolon, Separator::Tab, Separator::Comma];

    /// The separator byte.
    pub fn byte(self) -> u8 {
        match self {
            Separator::Semicolon => b';',
            Separator::Tab => b'\t',
            Separator::Comma => b',',
            Separator::Space => b' ',
        }
    }

    /// Whether numbers may use a decimal comma with this separator.
    pub fn allows_decimal_comma(self) -> bool {
        self != Separator::Comma
    }
}

impl fmt::Display for Separator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Separator::Semicolon => "`;`",
            Separator::Tab => "tab",
            Separator::Comma => "`,`",
            Separator::Space => "space",
        })
    }
}

/// Line ending of an export (the first line break decides; mixed endings are read fine).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize)]
pub enum LineEnding {
    /// `\n`.
    #[default]
    Lf,
    /// `\r\n`.
    CrLf,
}

impl LineEnding {
    /// The line ending of `text`: its first line break decides.
    pub fn of(text: &str) -> Self {
        match text.find('\n') {
            Some(i) if i > 0 && text.as_bytes().get(i - 1) == Some(&b'\r') => LineEnding::CrLf,
            _ => LineEnding::Lf,
        }
    }

    /// The line break characters.
    pub fn as_str(self) -> &'static str {
        match self {
            LineEnding::Lf => "\n",
            LineEnding::CrLf => "\r\n",
        }
    }
}

impl fmt::Display for LineEnding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            LineEnding::Lf => "LF",
            LineEnding::CrLf => "CRLF",
        })
    }
}

/// Length unit of coordinate columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
pub enum Unit {
    /// Image pixels; needs `calibration.metres_per_unit`.
    Px,
    /// Millimetres.
    Mm,
    /// Centimetres.
    Cm,
    /// Metres.
    M,
}

impl Unit {
    /// The accepted spellings, for error messages.
    pub const SUPPORTED: &'static str = "px (also pix, pixel, pixels), mm, cm, m";

    /// Every unit.
    pub const ALL: [Unit; 4] = [Unit::Px, Unit::Mm, Unit::Cm, Unit::M];

    /// Parses a unit name (case-insensitive; surrounding spaces ignored).
    pub fn parse(text: &str) -> Option<Unit> {
        let t = text.trim();
        let is = |name: &str| t.eq_ignore_ascii_case(name);
        if is("px") || is("pix") || is("pixel") || is("pixels") {
            Some(Unit::Px)
        } else if is("mm") {
            Some(Unit::Mm)
        } else if is("cm") {
            Some(Unit::Cm)
        } else if is("m") {
            Some(Unit::M)
        } else {
            None
        }
    }

    /// Metres per unit; `None` for pixels, whose scale must come from the calibration.
    pub fn metres_per_unit(self) -> Option<f64> {
        match self {
            Unit::Px => None,
            Unit::Mm => Some(1e-3),
            Unit::Cm => Some(1e-2),
            Unit::M => Some(1.0),
        }
    }

    /// The canonical spelling (`px`, `mm`, `cm`, `m`).
    pub fn as_str(self) -> &'static str {
        match self {
            Unit::Px => "px",
            Unit::Mm => "mm",
            Unit::Cm => "cm",
            Unit::M => "m",
        }
    }
}

impl fmt::Display for Unit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Unit of the time column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize)]
pub enum TimeUnit {
    /// Seconds (also the default when the time column gives no unit).
    #[default]
    S,
    /// Milliseconds.
    Ms,
}

impl TimeUnit {
    /// The accepted spellings, for error messages.
    pub const SUPPORTED: &'static str = "s (also sec), ms (also msec)";

    /// Parses a time unit (case-insensitive).
    pub fn parse(text: &str) -> Option<TimeUnit> {
        let t = text.trim();
        let is = |name: &str| t.eq_ignore_ascii_case(name);
        if is("s") || is("sec") {
            Some(TimeUnit::S)
        } else if is("ms") || is("msec") {
            Some(TimeUnit::Ms)
        } else {
            None
        }
    }

    /// Seconds per unit.
    pub fn seconds_per_unit(self) -> f64 {
        match self {
            TimeUnit::S => 1.0,
            TimeUnit::Ms => 1e-3,
        }
    }

    /// The canonical spelling (`s`, `ms`).
    pub fn as_str(self) -> &'static str {
        match self {
            TimeUnit::S => "s",
            TimeUnit::Ms => "ms",
        }
    }
}

/// Title and `Key: value` lines found above the header row.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize)]
pub struct Metadata {
    /// Lines above the header without a `:`, trimmed, in file order.
    pub title: Vec<String>,
    /// Every `Key: value` line above the header, trimmed, in file order.
    pub pairs: Vec<(String, String)>,
}

/// What a metadata key means.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum MetaKey {
    FrameRate,
    Unit,
    Project,
    Other,
}

fn classify_meta_key(key: &str) -> MetaKey {
    let (base, _) = split_unit(key);
    let norm: String = base
        .chars()
        .filter(|c| !matches!(c, ' ' | '_' | '-' | '.'))
        .flat_map(char::to_lowercase)
        .collect();
    match norm.as_str() {
        "framerate" | "fps" | "framespersecond" | "bildrate" | "bildfrequenz" | "samplingrate"
        | "samplerate" | "aufnahmefrequenz" => MetaKey::FrameRate,
        "unit" | "units" | "einheit" | "lengthunit" => MetaKey::Unit,
        "project" | "projekt" | "projectname" => MetaKey::Project,
        _ => MetaKey::Other,
    }
}

/// Parses a frame-rate value such as `100`, `29,97`, `100 fps`, `100 Hz`.
fn parse_rate(value: &str) -> Option<f64> {
    let token = value
        .trim()
        .split(|c: char| c.is_whitespace() || c == '[' || c == '(')
        .next()
        .unwrap_or("");
    let parsed = token
        .parse::<f64>()
        .ok()
        .or_else(|| token.replace(',', ".").parse::<f64>().ok())?;
    (parsed.is_finite() && parsed > 0.0).then_some(parsed)
}

impl Metadata {
    /// The value of the first pair whose key means the same as `key` (e.g. `Framerate
    /// [fps]` and `fps`); keys without a known meaning are compared case-insensitively.
    pub fn get(&self, key: &str) -> Option<&str> {
        let wanted = classify_meta_key(key);
        self.pairs
            .iter()
            .find(|(k, _)| match wanted {
                MetaKey::Other => k.eq_ignore_ascii_case(key.trim()),
                meaning => classify_meta_key(k) == meaning,
            })
            .map(|(_, v)| v.as_str())
    }

    /// Frame rate in Hz from a `Frame rate:` / `Framerate [fps]:` / `fps:` line.
    pub fn frame_rate_hz(&self) -> Option<f64> {
        self.get("frame rate").and_then(parse_rate)
    }

    /// Length unit from a `Unit:` line.
    pub fn unit(&self) -> Option<Unit> {
        self.get("unit").and_then(Unit::parse)
    }

    /// Project name from a `Project:` line.
    pub fn project(&self) -> Option<&str> {
        self.get("project")
    }
}

/// Everything detected about how an export is written.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Dialect {
    /// Field separator.
    pub separator: Separator,
    /// Whether numbers use a decimal comma (`false` when no cell had a fractional part).
    pub decimal_comma: bool,
    /// Text encoding, detected (see [`crate::encoding`]).
    pub encoding: TextEncoding,
    /// Whether the file starts with a UTF-8 byte-order mark.
    pub bom: bool,
    /// Line ending of the first line.
    pub line_ending: LineEnding,
    /// Which program's layout the file has (WINanalyze unless a tracker's is recognised).
    pub format: TextFormat,
    /// The length unit shared by every point; `None` if none is given or points differ.
    pub unit: Option<Unit>,
    /// Whether a unit row (`;[s];[mm]...`) follows the header.
    pub unit_row: bool,
    /// 1-based line of the header row.
    pub header_line: usize,
    /// Header cells as written (unquoted, trimmed, trailing empty cells removed).
    pub header: Vec<String>,
    /// Title and metadata lines above the header.
    pub metadata: Metadata,
}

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
// Low-level text helpers
// ------------------------------------------------------------------------------------------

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
fn char_column(line: &str, byte: usize) -> usize {
    line.get(..byte)
        .map(|s| s.chars().count() + 1)
        .unwrap_or(byte + 1)
}

/// One field of a line: byte range of its content (unquoted, trimmed) and where the next
/// field starts (`None` at the end of the line).
#[derive(Debug, Clone, Copy)]
struct Field {
    start: usize,
    end: usize,
    quoted: bool,
    next: Option<usize>,
}

#[inline]
fn is_pad(b: u8, trim_tab: bool) -> bool {
    b == b' ' || (trim_tab && b == b'\t')
}

/// Splits the field starting at byte `i` of `b`. A field whose first non-blank character is
/// `"` is quoted (`""` inside is a literal quote); a malformed quoted field is read raw.
#[inline]
fn split_field(b: &[u8], i: usize, sep: u8, trim_tab: bool) -> Field {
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
struct Cell {
    text: String,
    column: usize,
}

/// Splits a whole line into cells (allocating; for header-like lines only). Trailing empty
/// cells are removed.
fn split_cells(line: &str, sep: u8, trim_tab: bool) -> Vec<Cell> {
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
fn count_fields(line: &str, sep: u8, trim_tab: bool) -> usize {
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
fn is_blank_line(line: &str, trim_tab: bool) -> bool {
    line.bytes().all(|b| is_pad(b, trim_tab))
}

/// Whether a (trimmed) cell is a gap token: empty, `-`, or `NaN` in any case.
#[inline]
fn is_gap(b: &[u8]) -> bool {
    match b.len() {
        0 => true,
        1 => b.first() == Some(&b'-'),
        3 => b.eq_ignore_ascii_case(b"nan"),
        _ => false,
    }
}

/// Whether a header-candidate cell is a number (so the line is data, not a header).
fn looks_numeric(cell: &str) -> bool {
    let t = cell.trim();
    !t.is_empty() && (t.parse::<f64>().is_ok() || t.replace(',', ".").parse::<f64>().is_ok())
}

/// Whether the line under the header is a unit row: every non-empty cell is a unit, bracketed
/// (`[mm]`, `(s)`) or bare (`mm`, `s`, `mm/s`), and at least one is a length or time unit or
/// bracketed. Cells may be empty: the frame column has no unit, so the usual row is
/// `;s;mm;mm` or `;[s];[mm];[mm]`.
fn is_unit_row(cells: &[Cell]) -> bool {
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
fn unit_row_unit(text: &str) -> Option<&str> {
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
fn split_unit(text: &str) -> (&str, Option<&str>) {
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

// ------------------------------------------------------------------------------------------
// Header classification
// ------------------------------------------------------------------------------------------

/// Coordinate axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Axis {
    X,
    Y,
}

impl Axis {
    fn letter(self) -> char {
        match self {
            Axis::X => 'X',
            Axis::Y => 'Y',
        }
    }
}

/// What a header cell denotes.
#[derive(Debug, Clone, PartialEq)]
enum ColumnKind {
    Empty,
    Time {
        unit: Option<String>,
    },
    Frame,
    Coord {
        name: String,
        axis: Axis,
        unit: Option<String>,
    },
    Extra {
        name: String,
        point: Option<String>,
        kind: ExtraKind,
        unit: Option<String>,
    },
}

impl ColumnKind {
    fn is_recognized(&self) -> bool {
        matches!(
            self,
            ColumnKind::Time { .. } | ColumnKind::Frame | ColumnKind::Coord { .. }
        )
    }
}

const NAME_SEPARATORS: [char; 4] = [' ', '_', '.', '-'];

fn classify_header(text: &str) -> ColumnKind {
    let (base, unit) = split_unit(text);
    if base.is_empty() && unit.is_none() {
        return ColumnKind::Empty;
    }
    let unit_owned = unit.map(str::to_owned);
    let lower = base.to_lowercase();
    if matches!(lower.as_str(), "time" | "t" | "zeit") {
        return ColumnKind::Time { unit: unit_owned };
    }
    let frame_norm: String = lower.chars().filter(|c| !matches!(c, ' ' | '.')).collect();
    if matches!(
        frame_norm.as_str(),
        "frame"
            | "frame#"
            | "frameno"
            | "framenr"
            | "framenumber"
            | "bild"
            | "bild#"
            | "bildnr"
            | "bildnummer"
    ) {
        return ColumnKind::Frame;
    }
    let velocity_unit = unit.is_some_and(|u| u.contains('/'));
    let mut rev = base.chars().rev();
    if let (Some(last), Some(before)) = (rev.next(), rev.next()) {
        let axis = match last {
            'X' | 'x' => Some(Axis::X),
            'Y' | 'y' => Some(Axis::Y),
            _ => None,
        };
        if let Some(axis) = axis
            && NAME_SEPARATORS.contains(&before)
            && !velocity_unit
        {
            // Both are ASCII, so the cut is on a character boundary.
            let name = base.get(..base.len() - 2).unwrap_or("").trim();
            if !name.is_empty() {
                return ColumnKind::Coord {
                    name: name.to_owned(),
                    axis,
                    unit: unit_owned,
                };
            }
        }
    }
    let (point, token) = match base.rfind(NAME_SEPARATORS) {
        Some(at) => (
            base.get(..at).unwrap_or("").trim(),
            base.get(at + 1..).unwrap_or(""),
        ),
        None => ("", base),
    };
    let kind = match token.to_lowercase().as_str() {
        "v" | "vx" | "vy" | "vabs" => ExtraKind::Velocity,
        "a" | "ax" | "ay" | "aabs" => ExtraKind::Acceleration,
        _ => ExtraKind::Other,
    };
    let point = (kind != ExtraKind::Other && !point.is_empty()).then(|| point.to_owned());
    ColumnKind::Extra {
        name: base.to_owned(),
        point,
        kind,
        unit: unit_owned,
    }
}

/// Scores a line as header candidate: `Some(recognized columns)` if it qualifies.
fn header_score(line: &str, sep: u8, trim_tab: bool) -> Option<usize> {
    let cells = split_cells(line, sep, trim_tab);
    let non_empty = cells.iter().filter(|c| !c.text.is_empty()).count();
    if non_empty < 2 || cells.iter().any(|c| looks_numeric(&c.text)) {
        return None;
    }
    let recognized = cells
        .iter()
        .filter(|c| classify_header(&c.text).is_recognized())
        .count();
    (recognized > 0).then_some(recognized)
}

// ------------------------------------------------------------------------------------------
// Layout: what each field of a data row means
// ------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Ignore,
    Time,
    Frame,
    Value,
}

#[derive(Debug)]
struct PointLayout {
    name: String,
    x: Option<usize>,
    y: Option<usize>,
    unit: Option<Unit>,
}

#[derive(Debug)]
struct ExtraLayout {
    field: usize,
    name: String,
    point: Option<String>,
    kind: ExtraKind,
    unit: Option<String>,
}

#[derive(Debug)]
struct Layout {
    roles: Vec<Role>,
    headers: Vec<String>,
    time: Option<(usize, TimeUnit)>,
    frame: Option<usize>,
    points: Vec<PointLayout>,
    extras: Vec<ExtraLayout>,
}

/// A unit as written, with its position (for error messages).
#[derive(Debug, Clone)]
struct UnitText {
    text: String,
    line: usize,
    column: usize,
}

struct HeaderContext<'a> {
    path: &'a Path,
    header_line: usize,
    cells: &'a [Cell],
    unit_row: Option<(usize, &'a [Cell])>,
    meta_unit: Option<(Unit, UnitText)>,
}

impl HeaderContext<'_> {
    /// The unit of field `i` from the header bracket and/or the unit row.
    fn unit_text(
        &self,
        i: usize,
        header_unit: Option<&str>,
    ) -> (Option<UnitText>, Option<UnitText>) {
        let column = self.cells.get(i).map_or(1, |c| c.column);
        let from_header = header_unit.map(|u| UnitText {
            text: u.to_owned(),
            line: self.header_line,
            column,
        });
        let from_row = self.unit_row.and_then(|(line, cells)| {
            let cell = cells.get(i)?;
            unit_row_unit(&cell.text).map(|u| UnitText {
                text: u.to_owned(),
                line,
                column: cell.column,
            })
        });
        (from_header, from_row)
    }

    fn header_text(&self, i: usize) -> String {
        self.cells
            .get(i)
            .map(|c| c.text.clone())
            .unwrap_or_default()
    }

    fn resolve<U: Copy + PartialEq>(
        &self,
        what: &str,
        sources: (Option<UnitText>, Option<UnitText>),
        parse: fn(&str) -> Option<U>,
        supported: &'static str,
    ) -> Result<Option<(U, UnitText)>, IngestError> {
        let mut found: Option<(U, UnitText)> = None;
        for src in [sources.0, sources.1].into_iter().flatten() {
            let unit = parse(&src.text).ok_or_else(|| IngestError::UnknownUnit {
                path: self.path.to_path_buf(),
                line: src.line,
                column: src.column,
                unit: src.text.clone(),
                what: what.to_owned(),
                supported,
            })?;
            match &found {
                Some((first, first_text)) if *first != unit => {
                    return Err(IngestError::UnitConflict {
                        path: self.path.to_path_buf(),
                        line: src.line,
                        column: src.column,
                        what: what.to_owned(),
                        first: first_text.text.clone(),
                        second: src.text,
                    });
                }
                Some(_) => {}
                None => found = Some((unit, src)),
            }
        }
        Ok(found)
    }

    fn build(&self, warnings: &mut Vec<String>) -> Result<Layout, IngestError> {
        let path = self.path;
        let n = self.cells.len();
        let mut layout = Layout {
            roles: vec![Role::Ignore; n],
            headers: self.cells.iter().map(|c| c.text.clone()).collect(),
            time: None,
            frame: None,
            points: Vec::new(),
            extras: Vec::new(),
        };
        let duplicate = |i: usize, first: usize, what: String| IngestError::DuplicateColumn {
            path: path.to_path_buf(),
            line: self.header_line,
            column: self.cells.get(i).map_or(1, |c| c.column),
            field: i + 1,
            first_field: first + 1,
            header: self.header_text(i),
            what,
        };
        // Per point: the resolved unit of each axis with its source, for conflict reports.
        let mut axis_units: Vec<[Option<(Unit, UnitText)>; 2]> = Vec::new();
        for (i, cell) in self.cells.iter().enumerate() {
            match classify_header(&cell.text) {
                ColumnKind::Empty => {
                    warnings.push(format!(
                        "line {}, field {}: the column has no name; its cells are ignored",
                        self.header_line,
                        i + 1
                    ));
                }
                ColumnKind::Time { unit } => {
                    if let Some((first, _)) = layout.time {
                        return Err(duplicate(i, first, "time".to_owned()));
                    }
                    let sources = self.unit_text(i, unit.as_deref());
                    let resolved = self.resolve(
                        &format!("the time column `{}`", cell.text),
                        sources,
                        TimeUnit::parse,
                        TimeUnit::SUPPORTED,
                    )?;
                    let unit = resolved.map_or(TimeUnit::S, |(u, _)| u);
                    layout.time = Some((i, unit));
                    if let Some(r) = layout.roles.get_mut(i) {
                        *r = Role::Time;
                    }
                }
                ColumnKind::Frame => {
                    if let Some(first) = layout.frame {
                        return Err(duplicate(i, first, "frame".to_owned()));
                    }
                    layout.frame = Some(i);
                    if let Some(r) = layout.roles.get_mut(i) {
                        *r = Role::Frame;
                    }
                }
                ColumnKind::Coord { name, axis, unit } => {
                    let sources = self.unit_text(i, unit.as_deref());
                    let what = format!("column `{}`", cell.text);
                    let resolved = self
                        .resolve(&what, sources, Unit::parse, Unit::SUPPORTED)?
                        .or_else(|| self.meta_unit.clone());
                    let idx = match layout.points.iter().position(|p| p.name == name) {
                        Some(idx) => idx,
                        None => {
                            layout.points.push(PointLayout {
                                name: name.clone(),
                                x: None,
                                y: None,
                                unit: None,
                            });
                            axis_units.push([None, None]);
                            layout.points.len() - 1
                        }
                    };
                    let (Some(point), Some(units)) =
                        (layout.points.get_mut(idx), axis_units.get_mut(idx))
                    else {
                        continue;
                    };
                    let (slot, unit_slot) = match axis {
                        Axis::X => (&mut point.x, &mut units[0]),
                        Axis::Y => (&mut point.y, &mut units[1]),
                    };
                    if let Some(first) = *slot {
                        return Err(duplicate(i, first, format!("`{name}` {}", axis.letter())));
                    }
                    *slot = Some(i);
                    *unit_slot = resolved;
                    if let Some(r) = layout.roles.get_mut(i) {
                        *r = Role::Value;
                    }
                }
                ColumnKind::Extra {
                    name,
                    point,
                    kind,
                    unit,
                } => {
                    let (from_header, from_row) = self.unit_text(i, unit.as_deref());
                    if let (Some(h), Some(r)) = (&from_header, &from_row)
                        && h.text != r.text
                    {
                        warnings.push(format!(
                            "line {}: column `{}` has unit `{}` in the header and `{}` in \
                                 the unit row; the header's unit is kept",
                            r.line, cell.text, h.text, r.text
                        ));
                    }
                    if kind == ExtraKind::Other {
                        warnings.push(format!(
                            "line {}, field {}: column `{}` is not a time, frame, coordinate, \
                             velocity or acceleration column; it is kept as an extra column",
                            self.header_line,
                            i + 1,
                            cell.text
                        ));
                    }
                    layout.extras.push(ExtraLayout {
                        field: i,
                        name,
                        point,
                        kind,
                        unit: from_header.or(from_row).map(|u| u.text),
                    });
                    if let Some(r) = layout.roles.get_mut(i) {
                        *r = Role::Value;
                    }
                }
            }
        }
        for (point, units) in layout.points.iter_mut().zip(&axis_units) {
            let (field, found, missing) = match (point.x, point.y) {
                (Some(_), Some(_)) => {
                    let [x_unit, y_unit] = units;
                    if let (Some((xu, xt)), Some((yu, yt))) = (x_unit, y_unit)
                        && xu != yu
                    {
                        return Err(IngestError::UnitConflict {
                            path: path.to_path_buf(),
                            line: yt.line,
                            column: yt.column,
                            what: format!("point `{}` (X and Y)", point.name),
                            first: xt.text.clone(),
                            second: yt.text.clone(),
                        });
                    }
                    point.unit = x_unit.as_ref().or(y_unit.as_ref()).map(|(u, _)| *u);
                    continue;
                }
                (Some(x), None) => (x, 'X', 'Y'),
                (None, Some(y)) => (y, 'Y', 'X'),
                (None, None) => continue,
            };
            return Err(IngestError::UnpairedCoordinate {
                path: path.to_path_buf(),
                line: self.header_line,
                column: self.cells.get(field).map_or(1, |c| c.column),
                field: field + 1,
                header: self.header_text(field),
                point: point.name.clone(),
                found,
                missing,
            });
        }
        Ok(layout)
    }
}

// ------------------------------------------------------------------------------------------
// Data rows: the hot loop
// ------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Decimal {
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

struct RowParser<'a> {
    path: &'a Path,
    header_line: usize,
    sep: Separator,
    sep_byte: u8,
    trim_tab: bool,
    decimal: Decimal,
    roles: &'a [Role],
    headers: &'a [String],
    columns: Vec<Vec<Option<f64>>>,
    time: Vec<f64>,
    frame: Vec<u32>,
    row_lines: Vec<usize>,
    /// Previous time and frame: (value, line).
    prev_time: Option<(f64, usize)>,
    prev_frame: Option<(u32, usize)>,
}

/// Byte offset of `line` (a slice of `text`) within `text`.
fn data_lines_start(text: &str, line: &str) -> usize {
    (line.as_ptr() as usize).saturating_sub(text.as_ptr() as usize)
}

impl RowParser<'_> {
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
                Some(Role::Time) => {
                    let t = match self.number(cell) {
                        Ok(Some(t)) => t,
                        Ok(None) => {
                            let e = CellError::MissingTime;
                            return Err(self.cell_error(e, line, line_no, field, f.start, cell));
                        }
                        Err(e) => {
                            return Err(self.cell_error(e, line, line_no, field, f.start, cell));
                        }
                    };
                    if let Some((prev, prev_line)) = self.prev_time
                        && t <= prev
                    {
                        return Err(IngestError::NotIncreasing {
                            path: self.path.to_path_buf(),
                            line: line_no,
                            column: char_column(line, f.start),
                            previous_line: prev_line,
                            what: "time",
                            previous: prev.to_string(),
                            found: cell.to_owned(),
                        });
                    }
                    self.prev_time = Some((t, line_no));
                    self.time.push(t);
                }
                Some(Role::Frame) => {
                    let frame = match self.number(cell) {
                        Ok(Some(v)) if v >= 0.0 && v <= f64::from(u32::MAX) && v.fract() == 0.0 => {
                            // In range and whole, so the conversion is exact.
                            v as u32
                        }
                        Ok(_)
                        | Err(CellError::NotNumber | CellError::Mixed | CellError::NotFinite) => {
                            let e = CellError::BadFrame;
                            return Err(self.cell_error(e, line, line_no, field, f.start, cell));
                        }
                        Err(e) => {
                            return Err(self.cell_error(e, line, line_no, field, f.start, cell));
                        }
                    };
                    if let Some((prev, prev_line)) = self.prev_frame
                        && frame <= prev
                    {
                        return Err(IngestError::NotIncreasing {
                            path: self.path.to_path_buf(),
                            line: line_no,
                            column: char_column(line, f.start),
                            previous_line: prev_line,
                            what: "frame number",
                            previous: prev.to_string(),
                            found: cell.to_owned(),
                        });
                    }
                    self.prev_frame = Some((frame, line_no));
                    self.frame.push(frame);
                }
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
    let sep_byte = sep.byte();
    let trim_tab = sep != Separator::Tab;

    // Preamble (title and metadata), header, optional unit row.
    let mut lines = Lines::new(text);
    let mut metadata = Metadata::default();
    let mut meta_unit: Option<(Unit, UnitText)> = None;
    let mut header_cells = Vec::new();
    for (line_no, line) in lines.by_ref() {
        if line_no == header_line {
            header_cells = split_cells(line, sep_byte, trim_tab);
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
                let bad = |expected: &str| IngestError::InvalidMetadata {
                    path: path.to_path_buf(),
                    line: line_no,
                    column,
                    key: key.clone(),
                    value: value_trimmed.to_owned(),
                    expected: expected.to_owned(),
                };
                match classify_meta_key(&key) {
                    MetaKey::FrameRate => {
                        if parse_rate(value_trimmed).is_none() {
                            return Err(bad(
                                "a positive frame rate in Hz, e.g. `100` or `29,97 fps`",
                            ));
                        }
                    }
                    MetaKey::Unit => {
                        let unit =
                            Unit::parse(value_trimmed).ok_or_else(|| IngestError::UnknownUnit {
                                path: path.to_path_buf(),
                                line: line_no,
                                column,
                                unit: value_trimmed.to_owned(),
                                what: format!("the `{key}:` line"),
                                supported: Unit::SUPPORTED,
                            })?;
                        if meta_unit.is_none() {
                            meta_unit = Some((
                                unit,
                                UnitText {
                                    text: value_trimmed.to_owned(),
                                    line: line_no,
                                    column,
                                },
                            ));
                        }
                    }
                    MetaKey::Project | MetaKey::Other => {}
                }
                metadata.pairs.push((key, value_trimmed.to_owned()));
            }
            _ => metadata.title.push(line.trim_matches(strip).to_owned()),
        }
    }

    // Unit row: the next non-blank line, if all its non-empty cells are bracketed.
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

    let mut warnings: Vec<String> = decoded.warning.clone().into_iter().collect();
    let ctx = HeaderContext {
        path,
        header_line,
        cells: &header_cells,
        unit_row: unit_row.as_ref().map(|(l, c)| (*l, c.as_slice())),
        meta_unit,
    };
    let layout = ctx.build(&mut warnings)?;

    let mut parser = RowParser {
        path,
        header_line,
        sep,
        sep_byte,
        trim_tab,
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
    };
    let mut reserved = false;
    for (line_no, line) in data_lines {
        if is_blank_line(line, trim_tab) {
            continue;
        }
        if !reserved {
            // Estimate the row count from the first row's length to avoid regrowing
            // every column; at least 4 bytes per field are assumed so that a short first
            // row (all gaps) cannot make the estimate much too large.
            reserved = true;
            let remaining = text.len().saturating_sub(data_lines_start(text, line));
            let row_bytes = (line.len() + 1).max(4 * layout.roles.len());
            let rows = remaining / row_bytes + 1;
            parser.reserve(rows);
        }
        parser.row(line, line_no)?;
    }
    if parser.row_lines.is_empty() {
        return Err(IngestError::NoDataRows {
            path: path.to_path_buf(),
            header_line,
        });
    }

    let decimal_comma = parser.decimal == Decimal::Comma;
    let mut columns = std::mem::take(&mut parser.columns);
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
    let unit = match points.first() {
        Some(first) if points.iter().all(|p| p.unit == first.unit) => first.unit,
        _ => None,
    };
    let time = layout.time.map(|(_, unit)| TimeColumn {
        unit,
        values: std::mem::take(&mut parser.time),
    });
    let frame = layout.frame.map(|_| std::mem::take(&mut parser.frame));
    let row_lines = std::mem::take(&mut parser.row_lines);
    Ok(WinAnalyzeExport {
        dialect: Dialect {
            separator: sep,
            decimal_comma,
            encoding,
            bom,
            line_ending,
            unit,
            unit_row: unit_row.is_some(),
            header_line,
            header: layout.headers.clone(),
            metadata,
            format: Default::default(),
        },
        time,
        frame,
        points,
        extras,
        row_lines,
        warnings,
    })
}

/// Reads a WINanalyze CSV export from a file.
pub fn read_winanalyze_file(path: &Path) -> Result<WinAnalyzeExport, IngestError> {
    let bytes = std::fs::read(path).map_err(|source| IngestError::Io {
        path: PathBuf::from(path),
        source,
    })?;
    read_winanalyze(&bytes, path)
}

// ------------------------------------------------------------------------------------------
// The writer
// ------------------------------------------------------------------------------------------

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
    let eol = options.line_ending.as_str().as_bytes();
    let sep = options.separator.byte();
    let sep_char = char::from(sep);
    let decimal_comma = options.decimal_comma && options.separator.allows_decimal_comma();
    if options.bom && options.encoding == TextEncoding::Utf8 {
        out.extend_from_slice(UTF8_BOM);
    }
    let meta = &export.dialect.metadata;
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

    let meta_unit = meta.unit();
    let bracket = |name: String, unit: Option<&str>, in_header: bool| -> (String, String) {
        match unit {
            Some(u) if in_header => (format!("{name} [{u}]"), String::new()),
            Some(u) => (name, format!("[{u}]")),
            None => (name, String::new()),
        }
    };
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
    let axis = |letter: char| {
        if options.lowercase_axis {
            letter.to_ascii_lowercase()
        } else {
            letter
        }
    };
    for point in &export.points {
        for letter in ['X', 'Y'] {
            let name = match options.name_style {
                NameStyle::Space => format!("{} {}", point.name, axis(letter)),
                NameStyle::Underscore => format!("{}_{}", point.name, axis(letter)),
                NameStyle::Dot => format!("{}.{}", point.name, axis(letter)),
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
            header.push(bracket(name, unit, in_header));
        }
    }
    for extra in &export.extras {
        header.push(bracket(
            extra.name.clone(),
            extra.unit.as_deref(),
            !row_style,
        ));
    }

    let needs_quotes = |cell: &str| {
        cell.contains(sep_char)
            || cell.contains('"')
            || cell.starts_with([' ', '\t'])
            || cell.ends_with([' ', '\t'])
    };
    let push_row_end = |out: &mut Vec<u8>| {
        if options.trailing_separator {
            out.push(sep);
        }
        out.extend_from_slice(eol);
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
    push_row_end(&mut out);
    if row_style && header.iter().any(|(_, unit)| !unit.is_empty()) {
        for (i, (_, unit)) in header.iter().enumerate() {
            if i > 0 {
                out.push(sep);
            }
            out.extend_from_slice(unit.as_bytes());
        }
        push_row_end(&mut out);
    }

    let gap = options.gap.as_str().as_bytes();
    let write_value = |out: &mut Vec<u8>, value: Option<f64>| match value {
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
    };
    for row in 0..export.n_rows() {
        let mut first = true;
        let mut next_cell = |out: &mut Vec<u8>| {
            if !first {
                out.push(sep);
            }
            first = false;
        };
        if let Some(frames) = &export.frame {
            next_cell(&mut out);
            if let Some(f) = frames.get(row) {
                let _ = write!(out, "{f}");
            }
        }
        if let Some(time) = &export.time {
            next_cell(&mut out);
            write_value(&mut out, time.values.get(row).copied());
        }
        for point in &export.points {
            next_cell(&mut out);
            write_value(&mut out, point.x.get(row).copied().flatten());
            next_cell(&mut out);
            write_value(&mut out, point.y.get(row).copied().flatten());
        }
        for extra in &export.extras {
            next_cell(&mut out);
            write_value(&mut out, extra.values.get(row).copied().flatten());
        }
        push_row_end(&mut out);
    }
    for _ in 0..options.trailing_blank_lines {
        out.extend_from_slice(eol);
    }
    transcode(out, options.encoding).unwrap_or_else(|(bytes, _)| bytes)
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

#[cfg(test)]
mod tests {
    use super::*;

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
