//! Shared by both layouts: the error context, bounded dataset reads, checked names, and
//! the export every reader returns.

use std::path::Path;

use hdf5_pure::{AttrValue, Dataset, Datatype, VlenStringReadOptions};

use super::{MAX_DATASET_BYTES, MAX_EXPANSION, MAX_NAME_BYTES, MAX_POINTS};
use crate::encoding::TextEncoding;
use crate::error::IngestError;
use crate::tracker_text::tracker_dialect;
use crate::winanalyze::{PointTrack, Separator, TextFormat, Unit, WinAnalyzeExport};

/// What every error needs: the file, the layout it is read as, the file size (the bound
/// on declared sizes).
pub(super) struct Cx<'a> {
    pub(super) path: &'a Path,
    pub(super) format: &'static str,
    pub(super) file_len: u64,
}

impl Cx<'_> {
    /// An error on `object` of the file, in the layout it is read as.
    pub(super) fn err(&self, object: impl Into<String>, message: impl Into<String>) -> IngestError {
        IngestError::Hdf5 {
            path: self.path.to_path_buf(),
            format: self.format,
            object: object.into(),
            message: message.into(),
        }
    }

    /// An error of `hdf5-pure` (a damaged file) on `object`.
    pub(super) fn h5(&self, object: &str, e: hdf5_pure::Error) -> IngestError {
        self.err(object, format!("cannot be read (damaged file?): {e}"))
    }

    /// The shape of `ds`, refused when the data it declares could not come from this file:
    /// `hdf5-pure` allocates shape x element size before decoding, so a corrupt dataspace
    /// would otherwise abort the process.
    pub(super) fn bounded_shape(
        &self,
        ds: &Dataset,
        object: &str,
    ) -> Result<Vec<usize>, IngestError> {
        let shape = ds.shape().map_err(|e| self.h5(object, e))?;
        let element = ds.element_size().map_err(|e| self.h5(object, e))?;
        let bytes = shape.iter().try_fold(element, |acc, &d| acc.checked_mul(d));
        let limit = self
            .file_len
            .saturating_mul(MAX_EXPANSION)
            .min(MAX_DATASET_BYTES);
        match bytes {
            Some(n) if n <= limit => {}
            _ => {
                let n = bytes.map_or_else(|| "more than 2^64".to_owned(), |n| n.to_string());
                return Err(self.err(
                    object,
                    format!(
                        "shape {shape:?} declares {n} bytes, more than the file can hold \
                         ({} bytes, at most {limit} decompressed)",
                        self.file_len
                    ),
                ));
            }
        }
        shape
            .iter()
            .map(|&d| usize::try_from(d))
            .collect::<Result<_, _>>()
            .map_err(|_| self.err(object, "shape does not fit this platform"))
    }

    /// The shape of `ds`, which must have `rank` axes.
    pub(super) fn shape_of_rank(
        &self,
        ds: &Dataset,
        object: &str,
        rank: usize,
        what: &str,
    ) -> Result<Vec<usize>, IngestError> {
        let shape = self.bounded_shape(ds, object)?;
        if shape.len() != rank {
            return Err(self.err(
                object,
                format!(
                    "shape {shape:?} has {} axes; expected {rank} ({what})",
                    shape.len()
                ),
            ));
        }
        Ok(shape)
    }

    /// All values of a numeric dataset as f64, checked to be as many as its shape says.
    pub(super) fn read_f64(
        &self,
        ds: &Dataset,
        object: &str,
        shape: &[usize],
    ) -> Result<Vec<f64>, IngestError> {
        let values = ds.read_f64().map_err(|e| self.h5(object, e))?;
        let expected: usize = shape.iter().product();
        if values.len() != expected {
            return Err(self.err(
                object,
                format!(
                    "holds {} values; expected {expected} for shape {shape:?}",
                    values.len()
                ),
            ));
        }
        Ok(values)
    }

    /// A 1-D dataset of names (fixed-length or variable-length strings), each checked.
    pub(super) fn read_names(
        &self,
        ds: &Dataset,
        object: &str,
    ) -> Result<Vec<String>, IngestError> {
        let shape = self.shape_of_rank(ds, object, 1, "one name per entry")?;
        let n = shape.first().copied().unwrap_or(0);
        if n > MAX_POINTS {
            return Err(self.err(object, format!("{n} names; expected at most {MAX_POINTS}")));
        }
        let names = match ds.datatype().map_err(|e| self.h5(object, e))? {
            Datatype::String { .. } => ds.read_string().map_err(|e| self.h5(object, e))?,
            Datatype::VariableLength {
                is_string: true, ..
            } => {
                // Heap references may all point at one large object: bound the payload.
                let limits = VlenStringReadOptions::new()
                    .with_max_elements(n)
                    .with_max_payload_bytes(n.saturating_mul(MAX_NAME_BYTES + 1));
                ds.read_vlen_strings(limits)
                    .map_err(|e| self.h5(object, e))?
            }
            other => {
                return Err(self.err(
                    object,
                    format!("has datatype {}; expected strings", type_name(&other)),
                ));
            }
        };
        if names.len() != n {
            return Err(self.err(object, format!("holds {} names; expected {n}", names.len())));
        }
        for (k, name) in names.iter().enumerate() {
            self.check_name(object, &format!("entry {k}"), name)?;
        }
        if let Some(dup) = first_duplicate(&names) {
            return Err(self.err(
                object,
                format!("`{dup}` appears twice; expected distinct names"),
            ));
        }
        Ok(names)
    }

    /// A name from the file is untrusted text: it ends up in messages, reports and
    /// column headers (never in a path), so it must be short and printable.
    pub(super) fn check_name(
        &self,
        object: &str,
        which: &str,
        name: &str,
    ) -> Result<(), IngestError> {
        let bad = if name.is_empty() {
            Some("is empty".to_owned())
        } else if name.len() > MAX_NAME_BYTES {
            Some(format!("is {} bytes long", name.len()))
        } else {
            name.chars()
                .find(|c| c.is_control())
                .map(|c| format!("holds the control character U+{:04X}", u32::from(c)))
        };
        match bad {
            None => Ok(()),
            Some(why) => Err(self.err(
                object,
                format!(
                    "{which}: the name `{}` {why}; expected printable text of at most \
                     {MAX_NAME_BYTES} bytes",
                    name.chars().take(40).collect::<String>().escape_default()
                ),
            )),
        }
    }
}

/// The first name that occurs twice.
fn first_duplicate(names: &[String]) -> Option<&str> {
    let mut seen = std::collections::HashSet::new();
    names
        .iter()
        .find(|n| !seen.insert(n.as_str()))
        .map(String::as_str)
}

/// A short name of an HDF5 datatype class, for messages.
pub(super) fn type_name(t: &Datatype) -> &'static str {
    match t {
        Datatype::FixedPoint { .. } => "integer",
        Datatype::FloatingPoint { .. } => "float",
        Datatype::String { .. } => "string",
        Datatype::Compound { .. } => "compound",
        Datatype::Array { .. } => "array",
        Datatype::VariableLength { .. } => "variable-length",
        Datatype::Enumeration { .. } => "enum",
        _ => "other",
    }
}

/// The text of a string attribute.
pub(super) fn attr_text(v: &AttrValue) -> Option<&str> {
    match v {
        AttrValue::String(s)
        | AttrValue::AsciiString(s)
        | AttrValue::VarLenString(s)
        | AttrValue::VarLenAsciiString(s) => Some(s),
        AttrValue::StringSized { value, .. } | AttrValue::AsciiStringSized { value, .. } => {
            Some(value)
        }
        _ => None,
    }
}

/// A value that is a coordinate or score: NaN (and inf, only in damaged data) is missing.
#[inline]
pub(super) fn present(v: Option<&f64>) -> Option<f64> {
    v.copied().filter(|v| v.is_finite())
}

/// Row-major strides of `shape`.
pub(super) fn strides(shape: &[usize]) -> Vec<usize> {
    let mut out = vec![1usize; shape.len()];
    for i in (0..shape.len().saturating_sub(1)).rev() {
        let next = out.get(i + 1).copied().unwrap_or(1);
        let dim = shape.get(i + 1).copied().unwrap_or(1);
        if let Some(s) = out.get_mut(i) {
            *s = next.saturating_mul(dim);
        }
    }
    out
}

/// The export every HDF5 reader returns: frames, record numbers as "lines", pixel dialect.
pub(super) fn export(
    header: Vec<String>,
    pairs: Vec<(String, String)>,
    format: TextFormat,
    frames: Vec<u32>,
    points: Vec<PointTrack>,
    warnings: Vec<String>,
) -> WinAnalyzeExport {
    // There are no text lines: the 1-based record (frame row) number stands in, so
    // messages about a row name something the user can find with h5py / pandas.
    let row_lines = (1..=frames.len()).collect();
    // No text, so the line ending is the default; header line 0 = no header line.
    let dialect = tracker_dialect(
        "",
        (TextEncoding::Utf8, false),
        (Separator::Comma, false),
        Some(Unit::Px),
        0,
        header,
        pairs,
        format,
    );
    WinAnalyzeExport {
        frame: Some(frames),
        warnings,
        ..crate::tracker_text::tracker_export(dialect, points, row_lines)
    }
}

/// The header label of a point's coordinate, keyed like the fixtures:
/// `individual/bodypart coord` or `bodypart coord`.
pub(super) fn label(individual: Option<&str>, name: &str, coord: &str) -> String {
    match individual {
        Some(i) => format!("{i}/{name} {coord}"),
        None => format!("{name} {coord}"),
    }
}
