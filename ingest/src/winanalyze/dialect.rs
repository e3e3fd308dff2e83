//! Dialect description: separator, line ending, units, metadata lines, [`Dialect`].

use std::fmt;

use serde::Serialize;

use super::cells::split_unit;
use super::write::TextFormat;
use crate::encoding::TextEncoding;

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
pub(super) enum MetaKey {
    FrameRate,
    Unit,
    Project,
    Other,
}

/// The meaning of a metadata key, its unit bracket, case, spaces and `_-.` ignored.
pub(super) fn classify_meta_key(key: &str) -> MetaKey {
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
pub(super) fn parse_rate(value: &str) -> Option<f64> {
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

impl Dialect {
    /// The dialect of a table made in memory, as the writer writes it by default: UTF-8
    /// without byte-order mark, LF, decimal point, no unit row, no header read.
    pub fn in_memory(
        format: TextFormat,
        separator: Separator,
        unit: Option<Unit>,
        metadata: Metadata,
    ) -> Self {
        Self {
            separator,
            decimal_comma: false,
            encoding: TextEncoding::Utf8,
            bom: false,
            line_ending: LineEnding::Lf,
            format,
            unit,
            unit_row: false,
            header_line: 0,
            header: Vec::new(),
            metadata,
        }
    }
}
