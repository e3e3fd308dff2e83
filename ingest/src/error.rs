//! One error enum for every reader, each variant carrying the file and position.

use std::path::{Path, PathBuf};

/// Why an export or sidecar could not be read. Every variant names the file; positions are
/// 1-based lines and columns of the file as a text editor shows them (columns count
/// characters, a byte-order mark is not counted). Where a CSV field is concerned, its
/// 1-based field number and header text are named as well.
#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    /// The file could not be read at all.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file that could not be read.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The sidecar is not valid TOML or violates the schema.
    #[error("{path}: invalid trial metadata: {message}")]
    Sidecar {
        /// The sidecar file.
        path: PathBuf,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The export is empty (or holds only whitespace and a byte-order mark).
    #[error(
        "{path}: the file is empty; expected a WINanalyze CSV export with a header row and data rows"
    )]
    Empty {
        /// The export.
        path: PathBuf,
    },
    /// The export starts with a UTF-8 byte-order mark but is not valid UTF-8.
    #[error(
        "{path}:{line}:{column}: invalid UTF-8 (byte offset {byte_offset}); expected UTF-8 text{hint}"
    )]
    NotUtf8 {
        /// The export.
        path: PathBuf,
        /// 1-based line of the first invalid byte.
        line: usize,
        /// 1-based character column of the first invalid byte.
        column: usize,
        /// 0-based byte offset of the first invalid byte in the file.
        byte_offset: usize,
        /// Extra advice, e.g. for UTF-16 or Latin-1 exports (may be empty).
        hint: &'static str,
    },
    /// The file is not text in any encoding an export comes in (a binary file, a
    /// broken UTF-16 file).
    #[error(
        "{path}:{line}:{column}: {found} at byte offset {byte_offset} is not text; expected a \
         text export in UTF-8, UTF-16 (with byte-order mark) or Windows-1252"
    )]
    NotText {
        /// The export.
        path: PathBuf,
        /// 1-based line of the offending character.
        line: usize,
        /// 1-based character column of the offending character.
        column: usize,
        /// 0-based byte offset in the file.
        byte_offset: usize,
        /// What was found (a control character, an unpaired surrogate).
        found: String,
    },
    /// No line of the file looks like a header row.
    #[error(
        "{path}: no header row in the first {lines_scanned} lines; expected a row of column names \
         separated by `;`, tab or `,` with a time column (`Time [s]`) or a frame column (`Frame`) \
         and coordinate columns `<name> X [unit]`, `<name> Y [unit]`"
    )]
    NoHeader {
        /// The export.
        path: PathBuf,
        /// How many non-blank lines were searched.
        lines_scanned: usize,
    },
    /// Two header columns have the same role (the same point's X or Y, or time, or frame).
    #[error(
        "{path}:{line}:{column}: field {field} `{header}` duplicates the {what} column of field \
         {first_field}; expected exactly one {what} column"
    )]
    DuplicateColumn {
        /// The export.
        path: PathBuf,
        /// 1-based header line.
        line: usize,
        /// 1-based character column of the duplicate.
        column: usize,
        /// 1-based field number of the duplicate.
        field: usize,
        /// 1-based field number of the first column with that role.
        first_field: usize,
        /// The duplicate's header text.
        header: String,
        /// The role, e.g. "`Head` X", "time", "frame".
        what: String,
    },
    /// A point has an X column but no Y column, or vice versa.
    #[error(
        "{path}:{line}:{column}: point `{point}` has a {found} column (field {field} `{header}`) \
         but no {missing} column; expected both `{point} X` and `{point} Y`"
    )]
    UnpairedCoordinate {
        /// The export.
        path: PathBuf,
        /// 1-based header line.
        line: usize,
        /// 1-based character column of the column that is present.
        column: usize,
        /// 1-based field number of the column that is present.
        field: usize,
        /// Header text of the column that is present.
        header: String,
        /// The point's name.
        point: String,
        /// The axis that is present (`X` or `Y`).
        found: char,
        /// The axis that is missing (`Y` or `X`).
        missing: char,
    },
    /// A cell that must hold a number does not.
    #[error(
        "{path}:{line}:{column}: field {field} `{header}`: expected {expected}, found `{text}`"
    )]
    InvalidCell {
        /// The export.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based character column where the cell starts.
        column: usize,
        /// 1-based field number.
        field: usize,
        /// Header text of the column.
        header: String,
        /// The cell as written (trimmed, without quotes).
        text: String,
        /// What the cell should have held.
        expected: String,
    },
    /// A metadata line (`Key: value` above the header) has a value that cannot be used.
    #[error("{path}:{line}:{column}: metadata `{key}`: expected {expected}, found `{value}`")]
    InvalidMetadata {
        /// The export.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based character column of the value.
        column: usize,
        /// The key as written.
        key: String,
        /// The value as written.
        value: String,
        /// What the value should have been.
        expected: String,
    },
    /// A data row has a different number of fields than the header.
    #[error(
        "{path}:{line}: the row has {found} fields; expected {expected} fields like the header \
         at line {header_line} (trailing empty fields are allowed)"
    )]
    RowLength {
        /// The export.
        path: PathBuf,
        /// 1-based line of the row.
        line: usize,
        /// Number of fields found (trailing empty fields not counted when there are too many).
        found: usize,
        /// Number of fields of the header.
        expected: usize,
        /// 1-based header line.
        header_line: usize,
    },
    /// Time (or frame number) does not strictly increase from one row to the next.
    #[error(
        "{path}:{line}:{column}: {what} {found} is not greater than {previous} at line \
         {previous_line}; expected strictly increasing {what} values"
    )]
    NotIncreasing {
        /// The export.
        path: PathBuf,
        /// 1-based line of the offending row.
        line: usize,
        /// 1-based character column of the offending cell.
        column: usize,
        /// 1-based line of the previous data row.
        previous_line: usize,
        /// `time` or `frame number`.
        what: &'static str,
        /// The previous value as written.
        previous: String,
        /// The offending value as written.
        found: String,
    },
    /// A unit (in header brackets, the unit row or a `Unit:` line) is not supported.
    #[error(
        "{path}:{line}:{column}: unknown unit `{unit}` for {what}; expected one of {supported}"
    )]
    UnknownUnit {
        /// The export.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based character column of the unit text.
        column: usize,
        /// The unit as written.
        unit: String,
        /// Which column or line it belongs to.
        what: String,
        /// The supported units.
        supported: &'static str,
    },
    /// Two sources give different units for the same column or point.
    #[error(
        "{path}:{line}:{column}: {what} is given in `{first}` and in `{second}`; expected one unit"
    )]
    UnitConflict {
        /// The export.
        path: PathBuf,
        /// 1-based line of the second unit.
        line: usize,
        /// 1-based character column of the second unit.
        column: usize,
        /// The column or point concerned.
        what: String,
        /// The first unit.
        first: String,
        /// The conflicting unit.
        second: String,
    },
    /// Coordinates are in pixels but no scale is known.
    #[error(
        "{path}: the coordinates of {points} are in pixels; expected a scale in the sidecar {}: \
         `calibration.metres_per_unit` (metres per pixel), or two points filmed on a ruler, \
         `calibration.scale_points_px = [[x1, y1], [x2, y2]]` with \
         `calibration.scale_distance_m` (their distance in metres)",
        sidecar_note(.sidecar.as_deref())
    )]
    PixelsWithoutCalibration {
        /// The export.
        path: PathBuf,
        /// The sidecar that was used, if any.
        sidecar: Option<PathBuf>,
        /// The pixel points, comma separated.
        points: String,
    },
    /// Coordinates have no unit at all and no scale is known.
    #[error(
        "{path}: no length unit for {points}; expected a unit in the header (`{example} X [mm]`), a \
         unit row, a `Unit: mm` line above the header, or `calibration.metres_per_unit` in the \
         sidecar {}",
        sidecar_note(.sidecar.as_deref())
    )]
    MissingUnit {
        /// The export.
        path: PathBuf,
        /// The sidecar that was used, if any.
        sidecar: Option<PathBuf>,
        /// The points without unit, comma separated.
        points: String,
        /// One point name for the example.
        example: String,
    },
    /// A marker listed in the sidecar is not a point of the export.
    #[error(
        "{sidecar}: marker `{marker}` listed in `markers` is not a point of {path}; expected one \
         of the points present: {present}"
    )]
    UnknownMarker {
        /// The export.
        path: PathBuf,
        /// The sidecar listing the marker.
        sidecar: PathBuf,
        /// The missing marker.
        marker: String,
        /// The points of the export, comma separated.
        present: String,
    },
    /// Fewer than three markers would remain.
    #[error(
        "{path}: only {found} marker(s) ({names}); expected at least 3 points with X and Y columns"
    )]
    TooFewMarkers {
        /// The export.
        path: PathBuf,
        /// How many markers there are.
        found: usize,
        /// Their names, comma separated.
        names: String,
    },
    /// The header is not followed by any data row.
    #[error(
        "{path}: no data rows after the header at line {header_line}; expected at least one row of numbers"
    )]
    NoDataRows {
        /// The export.
        path: PathBuf,
        /// 1-based header line.
        header_line: usize,
    },
    /// Neither a time column nor a frame rate is available.
    #[error(
        "{path}: cannot compute time: {} no time column, the export has no `Frame rate:` line \
         above the header, and the sidecar {} has no `frame_rate_hz`; expected one of them \
         (e.g. `frame_rate_hz = 100`)",
        header_note(*.header_line),
        sidecar_note(.sidecar.as_deref())
    )]
    MissingTime {
        /// The export.
        path: PathBuf,
        /// 1-based header line.
        header_line: usize,
        /// The sidecar that was used, if any.
        sidecar: Option<PathBuf>,
    },
    /// The MCAP container is damaged: truncated, a bad CRC, an undecodable record.
    #[error(
        "{path}: MCAP file broken at byte offset {offset} ({what}): {message}; {messages_read} \
         marker message(s) were read before the damage (rerun with `--salvage` to keep them)"
    )]
    McapBroken {
        /// The MCAP file.
        path: PathBuf,
        /// Byte offset of the record (or chunk) that could not be read.
        offset: u64,
        /// Which record: e.g. `chunk record 3`, `record 17 inside the chunk at byte 4096`.
        what: String,
        /// What went wrong, from the MCAP reader.
        message: String,
        /// Supported marker messages decoded before the damage.
        messages_read: u64,
    },
    /// A message of a marker channel does not match its schema.
    #[error(
        "{path}: message {index} on channel `{topic}` (schema {schema}, log time {log_time_ns} ns, \
         record at byte {offset}): {message}"
    )]
    McapMessage {
        /// The MCAP file.
        path: PathBuf,
        /// Topic of the channel.
        topic: String,
        /// Schema name.
        schema: String,
        /// 1-based index of the message on its channel.
        index: u64,
        /// Log time of the message, ns.
        log_time_ns: u64,
        /// Byte offset of the enclosing record (the chunk for chunked files).
        offset: u64,
        /// What is wrong and what was expected.
        message: String,
    },
    /// No channel carries a supported marker schema.
    #[error(
        "{path}: no marker channel; expected a channel with JSON messages of one of the schemas \
         {supported}; channels found: {found}"
    )]
    McapNoMarkers {
        /// The MCAP file.
        path: PathBuf,
        /// The supported schema names.
        supported: String,
        /// The channels present with their schemas and why each was skipped.
        found: String,
    },
    /// The messages name so many markers, each in so few frames, that the marker table
    /// would be far larger than the file.
    #[error(
        "{path}: the messages name {markers} markers over {frames} frames but hold only \
         {samples} marker samples; expected most markers in most frames (a damaged or \
         generated file?)"
    )]
    McapTrialShape {
        /// The MCAP file.
        path: PathBuf,
        /// Distinct marker names.
        markers: usize,
        /// Frames (messages with a timestamp).
        frames: usize,
        /// Marker samples in all messages.
        samples: usize,
    },
    /// The `peristalsis.trial` metadata record is invalid.
    #[error("{path}: metadata record `peristalsis.trial`: {message}")]
    McapTrialRecord {
        /// The MCAP file.
        path: PathBuf,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A canonical tracks table (Parquet) has the wrong columns or order.
    #[error("{path}: not a peristalsis tracks table: {message}")]
    InvalidTable {
        /// The table file.
        path: PathBuf,
        /// What is wrong and what was expected.
        message: String,
    },
    /// An HDF5 tracker file (DeepLabCut `.h5`, SLEAP `.analysis.h5`) that is damaged or
    /// not laid out as the tool writes it; `object` names the dataset or attribute.
    #[error("{path}: {format}, `{object}`: {message}")]
    Hdf5 {
        /// The file.
        path: PathBuf,
        /// Which layout it was read as.
        format: &'static str,
        /// The HDF5 object (`/tracks`, `/df_with_missing/table`, an attribute) at fault.
        object: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A tracker file (DeepLabCut, SLEAP, ...) whose layout is not the tool's.
    #[error("{path}:{line}: not a {format} file as the tool writes it: {message}")]
    TrackerLayout {
        /// The file.
        path: PathBuf,
        /// 1-based line of the offending row.
        line: usize,
        /// The format it was read as.
        format: &'static str,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The sidecar's `individual` is not in a multi-animal file.
    #[error(
        "{path}: individual `{individual}` (sidecar {}) is not in the file; expected one of: \
         {present}",
        sidecar_note(.sidecar.as_deref())
    )]
    UnknownIndividual {
        /// The file.
        path: PathBuf,
        /// The sidecar that named it.
        sidecar: Option<PathBuf>,
        /// The name asked for.
        individual: String,
        /// The individuals in the file.
        present: String,
    },
    /// The sidecar's `camera` is not one of a DLTdv8 file's cameras.
    #[error(
        "{path}: camera {camera} (sidecar {}) is not in the file; expected one of: {present}",
        sidecar_note(.sidecar.as_deref())
    )]
    UnknownCamera {
        /// The file.
        path: PathBuf,
        /// The sidecar that named it.
        sidecar: Option<PathBuf>,
        /// The camera asked for (1-based).
        camera: u32,
        /// The cameras in the file.
        present: String,
    },
    /// A trial video or frames folder that cannot be read or tracked; `frame` is the
    /// 0-based frame (or the frame file) at fault when there is one.
    #[error("{path}{}: {message}", frame_note(.frame.as_deref()))]
    Video {
        /// The video file or frames folder.
        path: PathBuf,
        /// The frame at fault (`frame 12`, `frame_0012.png`), when there is one.
        frame: Option<String>,
        /// What is wrong and what was expected.
        message: String,
    },
    /// An MCAP file could not be written.
    #[error("{path}: cannot write MCAP: {message}")]
    McapWrite {
        /// The output file.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

/// Where the columns are named: a text file's header line, or (line 0) a binary file.
fn header_note(header_line: usize) -> String {
    if header_line == 0 {
        "the file has".to_owned()
    } else {
        format!("the header (line {header_line}) has")
    }
}

/// How an optional sidecar is named in messages.
fn sidecar_note(sidecar: Option<&Path>) -> String {
    match sidecar {
        Some(path) => format!("`{}`", path.display()),
        None => "(none found: expected `<export stem>.toml` or `trial.toml` next to the export)"
            .to_owned(),
    }
}

impl IngestError {
    /// The file the error is about (the export, or the sidecar for sidecar errors).
    pub fn path(&self) -> &Path {
        match self {
            Self::UnknownMarker { sidecar, .. } => sidecar,
            Self::Io { path, .. }
            | Self::Sidecar { path, .. }
            | Self::Empty { path }
            | Self::NotUtf8 { path, .. }
            | Self::NotText { path, .. }
            | Self::NoHeader { path, .. }
            | Self::DuplicateColumn { path, .. }
            | Self::UnpairedCoordinate { path, .. }
            | Self::InvalidCell { path, .. }
            | Self::InvalidMetadata { path, .. }
            | Self::RowLength { path, .. }
            | Self::NotIncreasing { path, .. }
            | Self::UnknownUnit { path, .. }
            | Self::UnitConflict { path, .. }
            | Self::PixelsWithoutCalibration { path, .. }
            | Self::MissingUnit { path, .. }
            | Self::TooFewMarkers { path, .. }
            | Self::NoDataRows { path, .. }
            | Self::MissingTime { path, .. }
            | Self::McapBroken { path, .. }
            | Self::McapMessage { path, .. }
            | Self::McapNoMarkers { path, .. }
            | Self::McapTrialRecord { path, .. }
            | Self::McapTrialShape { path, .. }
            | Self::InvalidTable { path, .. }
            | Self::McapWrite { path, .. }
            | Self::TrackerLayout { path, .. }
            | Self::Hdf5 { path, .. }
            | Self::UnknownIndividual { path, .. }
            | Self::UnknownCamera { path, .. }
            | Self::Video { path, .. } => path,
        }
    }
}

fn frame_note(frame: Option<&str>) -> String {
    frame.map(|f| format!(", {f}")).unwrap_or_default()
}
