//! Reading one side of a diff: a batch summary (`summary.parquet`, of a batch output folder
//! or given as the file), checked as untrusted input.
//!
//! The columns are taken generically, by type: every number column and every text column
//! other than the descriptive ones is a field to compare, so that columns added to the
//! summary later are compared without a change here.

use std::collections::{BTreeMap, HashMap};
use std::io::Cursor;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::error::PipelineError;

/// The summary file of a batch output folder.
pub const SUMMARY_FILE: &str = "summary.parquet";

/// Text columns that describe a trial rather than give a result: the export's path differs
/// between checkouts, the error text of a failed trial is covered by its status, and the
/// warnings are prose. They are never compared.
pub const DESCRIPTIVE_COLUMNS: [&str; 3] = ["source", "error", "warnings"];

/// A summary of a million trials is far beyond any archive; the bounds keep a hostile file
/// from making the reader allocate what the file cannot hold.
const MAX_FILE_BYTES: u64 = 512 << 20;
const MAX_ROWS: usize = 1_000_000;
const MAX_COLUMNS: usize = 10_000;
/// Bound of the decoded size the file's row groups claim.
const MAX_DECODED_BYTES: usize = 2 << 30;
/// Longest trial id or text cell shown (a longer one is refused: ids are folder names).
const MAX_TEXT_CHARS: usize = 4096;

/// The values of one compared column, one per row.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// An integer column (`frames`): compared exactly unless a tolerance says otherwise.
    Integer(Vec<Option<i64>>),
    /// A floating-point column.
    Float(Vec<Option<f64>>),
    /// A text (or boolean) column other than the descriptive ones (`preferred_variant`,
    /// `<variant>_verdict`): a change is a moved field.
    Text(Vec<Option<String>>),
}

/// One value of a row.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell<'a> {
    /// Null.
    Missing,
    /// An integer.
    Integer(i64),
    /// A floating-point number (NaN and infinities are kept as read).
    Float(f64),
    /// Text.
    Text(&'a str),
}

impl Values {
    /// The value of row `row`.
    pub fn cell(&self, row: usize) -> Cell<'_> {
        let missing = || Cell::Missing;
        match self {
            Values::Integer(v) => v
                .get(row)
                .copied()
                .flatten()
                .map_or_else(missing, Cell::Integer),
            Values::Float(v) => v
                .get(row)
                .copied()
                .flatten()
                .map_or_else(missing, Cell::Float),
            Values::Text(v) => v
                .get(row)
                .and_then(Option::as_deref)
                .map_or_else(missing, Cell::Text),
        }
    }

    /// Whether the column holds numbers.
    pub fn is_number(&self) -> bool {
        !matches!(self, Values::Text(_))
    }
}

/// A batch summary read for a diff.
#[derive(Debug, Clone)]
pub struct SummaryTable {
    /// The file read.
    pub path: PathBuf,
    /// Trial ids, in file order (unique).
    pub ids: Vec<String>,
    /// Status of each trial (`ok`, `failed`).
    pub status: Vec<String>,
    /// The compared columns by name.
    pub columns: BTreeMap<String, Values>,
    /// Their names in file order.
    pub order: Vec<String>,
    /// Columns of a type that is not compared (lists, dates, ...), with the type.
    pub skipped: Vec<(String, String)>,
    rows: HashMap<String, usize>,
}

impl SummaryTable {
    /// Reads the summary of `path`: a batch output folder (its `summary.parquet`) or a
    /// summary file.
    pub fn read(path: &Path) -> Result<Self, PipelineError> {
        let file = summary_file(path)?;
        let df = read_parquet(&file)?;
        Self::from_frame(&df, &file)
    }

    /// Builds a table from a summary frame read from `path` (named in errors).
    pub fn from_frame(df: &DataFrame, path: &Path) -> Result<Self, PipelineError> {
        let bad = |message: String| bad_summary(path, message);
        let ids = required_text(df, "id", path)?;
        let status = required_text(df, "status", path)?;
        let mut rows = HashMap::with_capacity(ids.len());
        for (row, id) in ids.iter().enumerate() {
            if id.is_empty() {
                return Err(bad(format!("row {}: the trial id is empty", row + 1)));
            }
            if let Some(first) = rows.insert(id.clone(), row) {
                return Err(bad(format!(
                    "rows {} and {}: trial id {} appears twice",
                    first + 1,
                    row + 1,
                    quoted(id)
                )));
            }
        }
        let mut columns = BTreeMap::new();
        let mut order = Vec::new();
        let mut skipped = Vec::new();
        for column in df.columns() {
            let name = column.name().as_str();
            if ["id", "status"].contains(&name) || DESCRIPTIVE_COLUMNS.contains(&name) {
                continue;
            }
            match column_values(column, path)? {
                Some(values) => {
                    columns.insert(name.to_string(), values);
                    order.push(name.to_string());
                }
                None => skipped.push((name.to_string(), column.dtype().to_string())),
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            ids,
            status,
            columns,
            order,
            skipped,
            rows,
        })
    }

    /// The row of trial `id`.
    pub fn row(&self, id: &str) -> Option<usize> {
        self.rows.get(id).copied()
    }

    /// Value of column `name` in row `row` (missing when the column is absent).
    pub fn cell(&self, name: &str, row: usize) -> Cell<'_> {
        self.columns
            .get(name)
            .map_or(Cell::Missing, |values| values.cell(row))
    }
}

/// The summary file named by `path`: the file itself, or a folder's `summary.parquet`.
pub fn summary_file(path: &Path) -> Result<PathBuf, PipelineError> {
    if path.is_dir() {
        let file = path.join(SUMMARY_FILE);
        if file.is_file() {
            Ok(file)
        } else {
            Err(PipelineError::Usage(format!(
                "{}: not a batch output: no {SUMMARY_FILE} in it (expected the --out folder \
                 of `peristalsis batch`, or a summary.parquet file)",
                path.display()
            )))
        }
    } else if path.is_file() {
        Ok(path.to_path_buf())
    } else {
        Err(PipelineError::Usage(format!(
            "{}: no such folder or file (expected the --out folder of `peristalsis batch`, \
             or its {SUMMARY_FILE})",
            path.display()
        )))
    }
}

/// The error of a file that is not a readable batch summary.
fn bad_summary(path: &Path, message: String) -> PipelineError {
    PipelineError::Usage(format!(
        "{}: not a batch summary: {message}",
        path.display()
    ))
}

/// Reads the Parquet file within the bounds above; the footer is checked before any column
/// is decoded.
fn read_parquet(path: &Path) -> Result<DataFrame, PipelineError> {
    let bad = |message: String| bad_summary(path, message);
    let size = std::fs::metadata(path)
        .map_err(|e| bad(format!("cannot read: {e}")))?
        .len();
    if size > MAX_FILE_BYTES {
        return Err(bad(format!(
            "{size} bytes, more than the {MAX_FILE_BYTES} a summary may have"
        )));
    }
    let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    if bytes.len() < 12 || !bytes.starts_with(b"PAR1") || !bytes.ends_with(b"PAR1") {
        return Err(bad(
            "not a Parquet file (no PAR1 magic at its start and end)".into(),
        ));
    }
    // Read on this thread (a summary is small), so that a panic of the decoder is caught
    // quietly by `catching_panics`.
    let mut reader =
        ParquetReader::new(Cursor::new(bytes.clone())).read_parallel(ParallelStrategy::None);
    let metadata = catching_panics(|| reader.get_metadata().cloned())
        .map_err(|e| bad(format!("damaged Parquet footer: {e}")))?;
    check_bounds(&metadata).map_err(bad)?;
    super::pages::check_pages(&bytes, &metadata)
        .map_err(|e| bad(format!("damaged Parquet pages: {e}")))?;
    catching_panics(|| reader.finish()).map_err(|e| bad(format!("damaged Parquet data: {e}")))
}

/// The sizes the footer claims, against the bounds above.
fn check_bounds(metadata: &FileMetadataRef) -> Result<(), String> {
    let columns = metadata.schema_descr.columns().len();
    let decoded: usize = metadata
        .row_groups
        .iter()
        .map(|g| g.total_byte_size())
        .fold(0usize, usize::saturating_add);
    if metadata.num_rows > MAX_ROWS {
        return Err(format!(
            "{} rows, more than the {MAX_ROWS} trials a summary may have",
            metadata.num_rows
        ));
    }
    if columns > MAX_COLUMNS {
        return Err(format!(
            "{columns} columns, more than the {MAX_COLUMNS} a summary may have"
        ));
    }
    if decoded > MAX_DECODED_BYTES {
        return Err(format!(
            "its row groups claim {decoded} bytes decoded, more than the {MAX_DECODED_BYTES} \
             a summary may have"
        ));
    }
    Ok(())
}

thread_local! {
    /// Set while [`catching_panics`] runs on this thread: the panic hook stays quiet.
    static QUIET_PANICS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs a polars read, turning a panic into an error. polars' Parquet decoder panics on
/// some damaged files (its thrift footer reader `expect`s each field's type: found by the
/// mutation test in tests/it/diff.rs), and a damaged file must give a clear error. The
/// panic message is kept off stderr while this thread runs `read`.
fn catching_panics<T>(read: impl FnOnce() -> PolarsResult<T>) -> Result<T, String> {
    static QUIET_HOOK: std::sync::Once = std::sync::Once::new();
    QUIET_HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET_PANICS.with(std::cell::Cell::get) {
                previous(info);
            }
        }));
    });
    QUIET_PANICS.with(|q| q.set(true));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(read));
    QUIET_PANICS.with(|q| q.set(false));
    match result {
        Ok(read) => read.map_err(|e| e.to_string()),
        Err(payload) => Err(payload
            .downcast_ref::<&str>()
            .map(|s| (*s).to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .map_or_else(
                || "the Parquet decoder gave up".to_string(),
                |m| format!("the Parquet decoder gave up ({m})"),
            )),
    }
}

/// A text column that every row must have (`id`, `status`).
fn required_text(df: &DataFrame, name: &str, path: &Path) -> Result<Vec<String>, PipelineError> {
    let bad = |message: String| bad_summary(path, message);
    let column = df
        .column(name)
        .map_err(|_| bad(format!("no `{name}` column")))?;
    let text = column.str().map_err(|_| {
        bad(format!(
            "the `{name}` column is {}, not text",
            column.dtype()
        ))
    })?;
    text.iter()
        .enumerate()
        .map(|(row, v)| match v {
            None => Err(bad(format!("row {}: `{name}` is null", row + 1))),
            Some(v) if v.chars().count() > MAX_TEXT_CHARS => Err(bad(format!(
                "row {}: `{name}` is longer than {MAX_TEXT_CHARS} characters",
                row + 1
            ))),
            Some(v) => Ok(v.to_string()),
        })
        .collect()
}

/// The values of a column, or None for a type that is not compared.
fn column_values(column: &Column, path: &Path) -> Result<Option<Values>, PipelineError> {
    let name = column.name().as_str();
    let dtype = column.dtype();
    let cast_err = |e: PolarsError| bad_summary(path, format!("column `{name}` ({dtype}): {e}"));
    let values = if dtype.is_integer() {
        // A strict cast: an unsigned value beyond i64 is an error, not a null.
        let cast = column.strict_cast(&DataType::Int64).map_err(cast_err)?;
        Values::Integer(cast.i64().map_err(cast_err)?.iter().collect())
    } else if dtype.is_float() {
        let cast = column.cast(&DataType::Float64).map_err(cast_err)?;
        Values::Float(cast.f64().map_err(cast_err)?.iter().collect())
    } else if dtype.is_string() || dtype.is_bool() {
        let cast = column.cast(&DataType::String).map_err(cast_err)?;
        let text = cast.str().map_err(cast_err)?;
        let mut values = Vec::with_capacity(text.len());
        for (row, v) in text.iter().enumerate() {
            if v.is_some_and(|v| v.chars().count() > MAX_TEXT_CHARS) {
                return Err(bad_summary(
                    path,
                    format!(
                        "row {}: `{name}` is longer than {MAX_TEXT_CHARS} characters",
                        row + 1
                    ),
                ));
            }
            values.push(v.map(str::to_string));
        }
        Values::Text(values)
    } else {
        return Ok(None);
    };
    Ok(Some(values))
}

/// `s` quoted for a message, control characters escaped.
pub fn quoted(s: &str) -> String {
    format!("{s:?}")
}
