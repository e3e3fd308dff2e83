//! Text encodings of exports: WINanalyze runs on Windows, so besides UTF-8 its exports come
//! as UTF-16 ("Unicode" in Windows dialogs) and Windows-1252 ("ANSI" on a German or English
//! Windows, a superset of Latin-1 for printable text).
//!
//! Detection, in this order:
//! 1. a UTF-8 byte-order mark: UTF-8 (invalid bytes after it are an error);
//! 2. a UTF-16 byte-order mark (`FF FE` little endian, `FE FF` big endian): UTF-16;
//! 3. valid UTF-8: UTF-8 (the common case; the text is borrowed, not copied);
//! 4. no BOM but zero bytes at every other position of the first KiB: UTF-16 without BOM;
//! 5. anything else: Windows-1252, which maps every byte to a character, so the decoded
//!    text is checked for control characters: a binary file is refused, not parsed.
//!
//! Every encoding but UTF-8 is reported as a warning naming it.

use std::borrow::Cow;
use std::fmt;
use std::path::Path;

use serde::Serialize;

use crate::error::IngestError;

/// The UTF-8 byte-order mark.
pub(crate) const UTF8_BOM: &[u8] = b"\xEF\xBB\xBF";
/// How much of a BOM-less file is looked at to recognise UTF-16.
const UTF16_SNIFF_BYTES: usize = 1024;

/// Text encoding of an export.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize)]
pub enum TextEncoding {
    /// UTF-8 (with or without byte-order mark).
    #[default]
    #[serde(rename = "UTF-8")]
    Utf8,
    /// UTF-16, little endian (Windows "Unicode").
    #[serde(rename = "UTF-16LE")]
    Utf16Le,
    /// UTF-16, big endian.
    #[serde(rename = "UTF-16BE")]
    Utf16Be,
    /// Windows-1252 (Latin-1 for printable characters).
    #[serde(rename = "Windows-1252")]
    Windows1252,
}

impl TextEncoding {
    /// The encoding's usual name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Utf8 => "UTF-8",
            Self::Utf16Le => "UTF-16LE",
            Self::Utf16Be => "UTF-16BE",
            Self::Windows1252 => "Windows-1252",
        }
    }

    /// Encodes `text` for writing; UTF-16 gets its byte-order mark (without one a reader
    /// has to guess). `None` when a character has no Windows-1252 byte.
    pub fn encode(self, text: &str) -> Option<Vec<u8>> {
        match self {
            Self::Utf8 => Some(text.as_bytes().to_vec()),
            Self::Utf16Le => Some(
                [0xFF, 0xFE]
                    .into_iter()
                    .chain(text.encode_utf16().flat_map(u16::to_le_bytes))
                    .collect(),
            ),
            Self::Utf16Be => Some(
                [0xFE, 0xFF]
                    .into_iter()
                    .chain(text.encode_utf16().flat_map(u16::to_be_bytes))
                    .collect(),
            ),
            Self::Windows1252 => {
                let (bytes, _, unmappable) = encoding_rs::WINDOWS_1252.encode(text);
                (!unmappable).then(|| bytes.into_owned())
            }
        }
    }
}

impl fmt::Display for TextEncoding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// An export decoded to text.
#[derive(Debug)]
pub(crate) struct Decoded<'a> {
    pub encoding: TextEncoding,
    /// Whether the file started with a UTF-8 byte-order mark.
    pub utf8_bom: bool,
    pub text: Cow<'a, str>,
    /// Why a non-UTF-8 encoding was chosen, for the export's warnings.
    pub warning: Option<String>,
}

/// Decodes an export (see the module documentation for the order of detection).
pub(crate) fn decode<'a>(bytes: &'a [u8], path: &Path) -> Result<Decoded<'a>, IngestError> {
    if let Some(body) = bytes.strip_prefix(UTF8_BOM) {
        let text = std::str::from_utf8(body)
            .map_err(|e| not_utf8_error(body, path, e.valid_up_to(), UTF8_BOM.len()))?;
        return Ok(Decoded {
            encoding: TextEncoding::Utf8,
            utf8_bom: true,
            text: Cow::Borrowed(text),
            warning: None,
        });
    }
    let bom_utf16 = match bytes {
        [0xFF, 0xFE, ..] => Some(TextEncoding::Utf16Le),
        [0xFE, 0xFF, ..] => Some(TextEncoding::Utf16Be),
        _ => None,
    };
    if let Some(encoding) = bom_utf16 {
        let text = decode_utf16(bytes.get(2..).unwrap_or(&[]), encoding, 2, path)?;
        return Ok(Decoded {
            encoding,
            utf8_bom: false,
            text: Cow::Owned(text),
            warning: Some(format!("read as {encoding} (byte-order mark)")),
        });
    }
    let first_bad = match std::str::from_utf8(bytes) {
        Ok(text) => {
            return Ok(Decoded {
                encoding: TextEncoding::Utf8,
                utf8_bom: false,
                text: Cow::Borrowed(text),
                warning: None,
            });
        }
        Err(e) => e.valid_up_to(),
    };
    if let Some(encoding) = sniff_utf16(bytes) {
        let text = decode_utf16(bytes, encoding, 0, path)?;
        return Ok(Decoded {
            encoding,
            utf8_bom: false,
            text: Cow::Owned(text),
            warning: Some(format!(
                "read as {encoding} (no byte-order mark; recognised by its zero bytes)"
            )),
        });
    }
    let (text, _) = encoding_rs::WINDOWS_1252.decode_without_bom_handling(bytes);
    if let Some((offset, c)) = text
        .char_indices()
        .find(|&(_, c)| c.is_control() && !matches!(c, '\t' | '\n' | '\r'))
    {
        // Windows-1252 has one byte per character: the file offset is the number of
        // characters before this one.
        let (line, column) = line_column(&text[..offset]);
        let byte_offset = byte_offset_1252(&text, offset);
        return Err(IngestError::NotText {
            path: path.to_path_buf(),
            line,
            column,
            byte_offset,
            found: format!("U+{:04X}", u32::from(c)),
        });
    }
    let byte = bytes.get(first_bad).copied().unwrap_or(0);
    let (line, column) = line_column(&text[..char_offset_1252(&text, first_bad)]);
    Ok(Decoded {
        encoding: TextEncoding::Windows1252,
        utf8_bom: false,
        warning: Some(format!(
            "read as Windows-1252: the file is not UTF-8 (byte {byte:#04X} at line {line}, \
             column {column}, byte offset {first_bad}); re-save it as UTF-8 if its text looks wrong"
        )),
        text,
    })
}

/// UTF-16 without BOM: at least a quarter of the first KiB are zero bytes, nearly all on
/// one parity (ASCII text in UTF-16LE has its zero byte second).
fn sniff_utf16(bytes: &[u8]) -> Option<TextEncoding> {
    let head = bytes.get(..UTF16_SNIFF_BYTES).unwrap_or(bytes);
    let (mut even, mut odd) = (0usize, 0usize);
    for (i, _) in head.iter().enumerate().filter(|(_, b)| **b == 0) {
        if i % 2 == 0 {
            even += 1;
        } else {
            odd += 1;
        }
    }
    let zeros = even + odd;
    if head.len() < 4 || zeros * 4 < head.len() {
        return None;
    }
    if odd * 10 >= zeros * 9 {
        Some(TextEncoding::Utf16Le)
    } else if even * 10 >= zeros * 9 {
        Some(TextEncoding::Utf16Be)
    } else {
        None
    }
}

/// Decodes UTF-16 code units; an odd length or an unpaired surrogate is an error naming
/// its position (`skipped` = BOM bytes before `body`).
fn decode_utf16(
    body: &[u8],
    encoding: TextEncoding,
    skipped: usize,
    path: &Path,
) -> Result<String, IngestError> {
    let units = body.chunks_exact(2).map(|pair| match (encoding, pair) {
        (TextEncoding::Utf16Be, [a, b]) => u16::from_be_bytes([*a, *b]),
        (_, [a, b]) => u16::from_le_bytes([*a, *b]),
        _ => 0,
    });
    let mut text = String::with_capacity(body.len() / 2);
    let mut unit_index = 0usize;
    for decoded in char::decode_utf16(units) {
        match decoded {
            Ok(c) => {
                unit_index += c.len_utf16();
                text.push(c);
            }
            Err(e) => {
                let (line, column) = line_column(&text);
                return Err(IngestError::NotText {
                    path: path.to_path_buf(),
                    line,
                    column,
                    byte_offset: skipped + 2 * unit_index,
                    found: format!(
                        "the unpaired {encoding} surrogate {:#06X}",
                        e.unpaired_surrogate()
                    ),
                });
            }
        }
    }
    if body.len() % 2 == 1 {
        let (line, column) = line_column(&text);
        return Err(IngestError::NotText {
            path: path.to_path_buf(),
            line,
            column,
            byte_offset: skipped + body.len() - 1,
            found: format!("a single byte at the end of {encoding} text (truncated?)"),
        });
    }
    Ok(text)
}

/// 1-based line and character column just after `prefix`.
fn line_column(prefix: &str) -> (usize, usize) {
    let line = prefix.matches('\n').count() + 1;
    let start = prefix.rfind('\n').map_or(0, |i| i + 1);
    let column = prefix.get(start..).map_or(1, |s| s.chars().count() + 1);
    (line, column)
}

/// Byte offset in the file of the character at UTF-8 offset `at` of Windows-1252 text
/// (one file byte per character).
fn byte_offset_1252(text: &str, at: usize) -> usize {
    text.get(..at).map_or(0, |s| s.chars().count())
}

/// UTF-8 offset in Windows-1252 text of the character of file byte `byte`.
fn char_offset_1252(text: &str, byte: usize) -> usize {
    text.char_indices().nth(byte).map_or(text.len(), |(i, _)| i)
}

/// The error for invalid UTF-8 after a UTF-8 byte-order mark.
fn not_utf8_error(body: &[u8], path: &Path, valid_up_to: usize, skipped: usize) -> IngestError {
    let prefix = body
        .get(..valid_up_to)
        .and_then(|p| std::str::from_utf8(p).ok())
        .unwrap_or("");
    let (line, column) = line_column(prefix);
    IngestError::NotUtf8 {
        path: path.to_path_buf(),
        line,
        column,
        byte_offset: valid_up_to + skipped,
        hint: " (the file starts with a UTF-8 byte-order mark; re-save it as UTF-8, or as \
               Windows-1252 or UTF-16 without that mark)",
    }
}
