//! The writer of `peristalsis.MarkerFrame` MCAP files: options, schema and channel,
//! metadata records, one message per frame.

use std::collections::{BTreeMap, BTreeSet};
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;

use super::records::metadata_to_record;
use super::signals::SignalTopic;
use super::{
    MARKER_FRAME_JSON_SCHEMA, MARKER_FRAME_SCHEMA, MARKER_TOPIC, TRIAL_RECORD, WINANALYZE_RECORD,
};
use crate::error::IngestError;
use crate::winanalyze::{Unit, WinAnalyzeExport};

/// Chunk compression of [`write_mcap`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum McapCompression {
    /// Uncompressed chunks.
    None,
    /// zstd (the default).
    #[default]
    Zstd,
    /// lz4 frames.
    Lz4,
}

impl std::str::FromStr for McapCompression {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "none" => Ok(Self::None),
            "zstd" => Ok(Self::Zstd),
            "lz4" => Ok(Self::Lz4),
            other => Err(format!("`{other}`: expected zstd, lz4 or none")),
        }
    }
}

/// Layout of a written MCAP.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct McapWriteOptions {
    /// Chunk compression (ignored without chunks).
    pub compression: McapCompression,
    /// Write messages in chunks (with message and chunk indexes); else as bare records.
    pub chunked: bool,
    /// Target uncompressed chunk size, bytes.
    pub chunk_size_bytes: u64,
}

impl Default for McapWriteOptions {
    fn default() -> Self {
        Self {
            compression: McapCompression::Zstd,
            chunked: true,
            chunk_size_bytes: 1 << 20,
        }
    }
}

/// Writes a marker table as a `peristalsis.MarkerFrame` MCAP with a summary section, the
/// `peristalsis.trial` record (if given) and the table's WINanalyze header block. `path`
/// names the output in errors.
///
/// Coordinates are written as the shortest decimal that reads back to the same double, so
/// nothing is lost; timestamps as nanoseconds. A time column in ms is converted to s; an
/// export without time column gets `(frame - first frame) / frame_rate_hz`. Points in cm
/// are written in mm (x 10); unit-less points and mixing pixels with lengths are errors.
pub fn write_mcap<W: Write + Seek>(
    output: W,
    path: &Path,
    table: &WinAnalyzeExport,
    trial_record: Option<&BTreeMap<String, String>>,
    frame_rate_hz: Option<f64>,
    options: &McapWriteOptions,
) -> Result<W, IngestError> {
    write_mcap_with_signals(
        output,
        path,
        table,
        trial_record,
        frame_rate_hz,
        options,
        &[],
    )
}

/// [`write_mcap`] with signal topics (actuator commands, power) after the marker frames,
/// each on its own JSON channel ([`super::signals`]).
pub fn write_mcap_with_signals<W: Write + Seek>(
    output: W,
    path: &Path,
    table: &WinAnalyzeExport,
    trial_record: Option<&BTreeMap<String, String>>,
    frame_rate_hz: Option<f64>,
    options: &McapWriteOptions,
    signals: &[SignalTopic],
) -> Result<W, IngestError> {
    let err = |message: String| IngestError::McapWrite {
        path: path.to_path_buf(),
        message,
    };
    let (unit, scales) = marker_frame_unit(table).map_err(err)?;
    let time_s = frame_times_s(table, frame_rate_hz).map_err(err)?;
    let mut writer = open_writer(output, options).map_err(err)?;
    let channel = add_marker_channel(&mut writer).map_err(err)?;
    write_metadata_records(&mut writer, table, trial_record).map_err(err)?;
    write_frames(&mut writer, channel, table, &time_s, unit, &scales).map_err(err)?;
    super::signals::write_signals(&mut writer, signals).map_err(err)?;
    writer.finish().map_err(|e| err(e.to_string()))?;
    Ok(writer.into_inner())
}

/// The one unit of every frame (the points' shared one, cm written as mm, else metres)
/// and each point's factor into it; points without unit, or pixels mixed with lengths,
/// are errors.
fn marker_frame_unit(table: &WinAnalyzeExport) -> Result<(Unit, Vec<f64>), String> {
    let units: BTreeSet<Option<Unit>> = table.points.iter().map(|p| p.unit).collect();
    if units.contains(&None) {
        return Err("some points have no unit; peristalsis.MarkerFrame needs m, mm or px".into());
    }
    let units: BTreeSet<Unit> = units.into_iter().flatten().collect();
    if units.contains(&Unit::Px) && units.len() > 1 {
        return Err(
            "the points mix pixels with length units; one MarkerFrame unit cannot hold both".into(),
        );
    }
    // One unit for every frame: the shared one, else metres.
    let n_points = table.points.len();
    let (unit, scales): (Unit, Vec<f64>) = match units.len() {
        0 | 1 => match units.iter().next().copied().unwrap_or(Unit::M) {
            Unit::Cm => (Unit::Mm, vec![10.0; n_points]),
            u => (u, vec![1.0; n_points]),
        },
        _ => (
            Unit::M,
            table
                .points
                .iter()
                .map(|p| p.unit.and_then(Unit::metres_per_unit).unwrap_or(1.0))
                .collect(),
        ),
    };
    Ok((unit, scales))
}

/// The time of every row in seconds: the time column, else frame numbers (from the first)
/// or row numbers over the frame rate (given, else the export's `Frame rate:` line).
fn frame_times_s(table: &WinAnalyzeExport, frame_rate_hz: Option<f64>) -> Result<Vec<f64>, String> {
    let n = table.n_rows();
    Ok(match (&table.time, &table.frame) {
        (Some(t), _) => t.seconds(),
        (None, Some(frames)) => {
            let rate = frame_rate_hz
                .or_else(|| table.dialect.metadata.frame_rate_hz())
                .ok_or_else(|| {
                    "the export has neither a time column nor a frame rate".to_owned()
                })?;
            let f0 = frames.first().copied().unwrap_or(0);
            frames
                .iter()
                .map(|&f| f64::from(f.saturating_sub(f0)) / rate)
                .collect()
        }
        (None, None) => {
            let rate = frame_rate_hz
                .or_else(|| table.dialect.metadata.frame_rate_hz())
                .ok_or_else(|| {
                    "the export has neither a time column nor a frame rate".to_owned()
                })?;
            (0..n).map(|i| i as f64 / rate).collect()
        }
    })
}

/// An MCAP writer with our profile and library, chunked and compressed as `options` say.
fn open_writer<W: Write + Seek>(
    output: W,
    options: &McapWriteOptions,
) -> Result<mcap::Writer<W>, String> {
    let mcap_options = mcap::WriteOptions::new()
        .profile("peristalsis")
        .library(concat!("peristalsis-ingest/", env!("CARGO_PKG_VERSION")))
        .use_chunks(options.chunked)
        .chunk_size(Some(options.chunk_size_bytes))
        .compression(match options.compression {
            McapCompression::None => None,
            McapCompression::Zstd => Some(mcap::Compression::Zstd),
            McapCompression::Lz4 => Some(mcap::Compression::Lz4),
        });
    mcap::Writer::with_options(output, mcap_options).map_err(|e| e.to_string())
}

/// Registers the `peristalsis.MarkerFrame` schema and the [`MARKER_TOPIC`] JSON channel;
/// the channel id.
fn add_marker_channel<W: Write + Seek>(writer: &mut mcap::Writer<W>) -> Result<u16, String> {
    let schema = writer
        .add_schema(
            MARKER_FRAME_SCHEMA,
            "jsonschema",
            MARKER_FRAME_JSON_SCHEMA.as_bytes(),
        )
        .map_err(|e| e.to_string())?;
    writer
        .add_channel(schema, MARKER_TOPIC, "json", &BTreeMap::new())
        .map_err(|e| e.to_string())
}

/// Writes the `peristalsis.trial` record (if given) and the table's WINanalyze header
/// block (if it has one).
fn write_metadata_records<W: Write + Seek>(
    writer: &mut mcap::Writer<W>,
    table: &WinAnalyzeExport,
    trial_record: Option<&BTreeMap<String, String>>,
) -> Result<(), String> {
    if let Some(record) = trial_record {
        writer
            .write_metadata(&mcap::records::Metadata {
                name: TRIAL_RECORD.into(),
                metadata: record.clone(),
            })
            .map_err(|e| e.to_string())?;
    }
    let header_block = metadata_to_record(&table.dialect.metadata);
    if !header_block.is_empty() {
        writer
            .write_metadata(&mcap::records::Metadata {
                name: WINANALYZE_RECORD.into(),
                metadata: header_block,
            })
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Writes one MarkerFrame message per row, stamped with its time in nanoseconds (which
/// must be finite and not negative).
fn write_frames<W: Write + Seek>(
    writer: &mut mcap::Writer<W>,
    channel: u16,
    table: &WinAnalyzeExport,
    time_s: &[f64],
    unit: Unit,
    scales: &[f64],
) -> Result<(), String> {
    let mut body = String::with_capacity(64 + 64 * table.points.len());
    for row in 0..table.n_rows() {
        let t = time_s.get(row).copied().unwrap_or(f64::NAN);
        if !(t.is_finite() && t >= 0.0) {
            return Err(format!(
                "row {} has time {t} s; MCAP timestamps must be finite and not negative",
                row + 1
            ));
        }
        let ns = (t * 1e9).round() as u64;
        frame_message_body(&mut body, table, row, ns, unit, scales);
        writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id: channel,
                    sequence: u32::try_from(row).unwrap_or(u32::MAX),
                    log_time: ns,
                    publish_time: ns,
                },
                body.as_bytes(),
            )
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The JSON of row `row`'s MarkerFrame into `body`: timestamp, frame (the frame column,
/// else the row number), unit and the markers with at least one coordinate, scaled into
/// `unit` and written as the shortest decimal that reads back to the same double.
#[inline]
fn frame_message_body(
    body: &mut String,
    table: &WinAnalyzeExport,
    row: usize,
    ns: u64,
    unit: Unit,
    scales: &[f64],
) {
    let frame = table
        .frame
        .as_ref()
        .and_then(|f| f.get(row).copied())
        .unwrap_or_else(|| u32::try_from(row).unwrap_or(u32::MAX));
    body.clear();
    body.push_str(&format!(
        "{{\"timestamp\":{{\"sec\":{},\"nsec\":{}}},\"frame\":{frame},\"unit\":\"{}\",\"markers\":[",
        ns / 1_000_000_000,
        ns % 1_000_000_000,
        unit.as_str()
    ));
    let mut first = true;
    for (p, scale) in table.points.iter().zip(scales) {
        let x = p.x.get(row).copied().flatten();
        let y = p.y.get(row).copied().flatten();
        if x.is_none() && y.is_none() {
            continue;
        }
        if !first {
            body.push(',');
        }
        first = false;
        let num = |v: Option<f64>| match v {
            Some(v) => serde_json::Number::from_f64(v * scale)
                .map_or_else(|| "null".to_owned(), |n| n.to_string()),
            None => "null".to_owned(),
        };
        let name = serde_json::Value::String(p.name.clone()).to_string();
        body.push_str(&format!(
            "{{\"name\":{name},\"x\":{},\"y\":{}}}",
            num(x),
            num(y)
        ));
    }
    body.push_str("]}");
}

/// Writes [`write_mcap`]'s output to `path` through a temporary file renamed into place, so
/// a failed write leaves nothing behind.
pub fn write_mcap_file(
    path: &Path,
    table: &WinAnalyzeExport,
    trial_record: Option<&BTreeMap<String, String>>,
    frame_rate_hz: Option<f64>,
    options: &McapWriteOptions,
) -> Result<(), IngestError> {
    write_mcap_file_with_signals(path, table, trial_record, frame_rate_hz, options, &[])
}

/// [`write_mcap_file`] with signal topics ([`write_mcap_with_signals`]).
pub fn write_mcap_file_with_signals(
    path: &Path,
    table: &WinAnalyzeExport,
    trial_record: Option<&BTreeMap<String, String>>,
    frame_rate_hz: Option<f64>,
    options: &McapWriteOptions,
    signals: &[SignalTopic],
) -> Result<(), IngestError> {
    let io = |source: std::io::Error| IngestError::McapWrite {
        path: path.to_path_buf(),
        message: source.to_string(),
    };
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    std::fs::create_dir_all(&dir).map_err(io)?;
    let tmp = tempfile::NamedTempFile::new_in(&dir).map_err(io)?;
    let file = std::io::BufWriter::new(tmp.reopen().map_err(io)?);
    let mut file = write_mcap_with_signals(
        file,
        path,
        table,
        trial_record,
        frame_rate_hz,
        options,
        signals,
    )?;
    file.flush().map_err(io)?;
    drop(file);
    // A temporary file is private (0600); give the result the usual permissions.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o644)).map_err(io)?;
    }
    tmp.persist(path).map_err(|e| io(e.error))?;
    Ok(())
}
