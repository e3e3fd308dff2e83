//! MCAP marker recordings: a streaming reader of three marker schemas and a writer of
//! `peristalsis.MarkerFrame` files.
//!
//! # Reading
//! [`read_mcap`] walks the file once, front to back, with the `mcap` crate's sans-I/O
//! reader: only the current record (or chunk) is held in memory, so memory grows with the
//! marker table, not the file. Chunked or not, zstd, lz4 or uncompressed chunks, with or
//! without a summary section and indexes: the linear pass needs none of them.
//!
//! Marker schemas (JSON message encoding only):
//! * `peristalsis.MarkerFrame` (see `schemas/peristalsis.MarkerFrame.schema.json`): one
//!   message per video frame with its timestamp, frame number, unit and named markers;
//! * `foxglove.Point3InFrame`: one channel per marker, named by the channel metadata key
//!   `marker` (or `name`), else by the last `/`-separated part of the topic; `point.x` and
//!   `point.y` are used, `z` is ignored; the unit is the channel metadata key `unit`
//!   (`m`, `mm`, `px`), metres by default as in Foxglove's schema;
//! * `foxglove.PointsAnnotation`: image pixel coordinates (unit px, so the trial needs
//!   `calibration.metres_per_unit`), points in head-to-tail order, named by the sidecar's
//!   `markers` list when it has as many names as there are points, else `p01`, `p02`, ...
//!
//! When several kinds are present the first of that list wins; the others are skipped and
//! reported. Frames are ordered by their timestamp; two frames with one timestamp are an
//! error.
//!
//! The metadata record `peristalsis.trial` holds trial metadata with the keys of
//! `trial.toml` in dotted form (`robot.n_actuators`, `calibration.metres_per_unit`); each
//! value is a TOML value (`12`, `0.0275`, `"T01"`, `["head", "m2"]`), and a value that is
//! not valid TOML is taken as a string. The record `winanalyze.metadata` keeps the title
//! and `Key: value` lines of a WINanalyze export converted to MCAP (`title.<n>` and
//! `pair.<n>.key`/`pair.<n>.value`), so a conversion back restores them.
//!
//! # Time
//! Timestamps are integer nanoseconds. They become seconds as `ns / 1e9` (correctly
//! rounded), so a time column written with at most nine decimals survives CSV -> MCAP ->
//! CSV bit for bit. Timestamps beyond 2^53 ns (104 days, e.g. Unix epoch times) are taken
//! relative to the first frame so no precision is lost.

mod chunk;
mod fast;
mod read;
mod records;
mod schemas;
pub mod signals;
mod table;
mod write;

use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

use serde::Serialize;

use crate::error::IngestError;
use crate::winanalyze::WinAnalyzeExport;

pub use read::read_mcap;
pub use records::{record_to_toml, toml_to_record};
pub use signals::{SignalKind, SignalTopic, SignalTrack};
pub use write::{
    McapCompression, McapWriteOptions, write_mcap, write_mcap_file, write_mcap_file_with_signals,
    write_mcap_with_signals,
};

/// Schema name of our own marker message.
pub const MARKER_FRAME_SCHEMA: &str = "peristalsis.MarkerFrame";
/// Foxglove's per-marker point schema.
pub const POINT3_SCHEMA: &str = "foxglove.Point3InFrame";
/// Foxglove's image annotation schema.
pub const POINTS_ANNOTATION_SCHEMA: &str = "foxglove.PointsAnnotation";
/// Every supported marker schema, in order of preference.
pub const SUPPORTED_SCHEMAS: [&str; 3] =
    [MARKER_FRAME_SCHEMA, POINT3_SCHEMA, POINTS_ANNOTATION_SCHEMA];
/// Name of the trial metadata record.
pub const TRIAL_RECORD: &str = "peristalsis.trial";
/// Name of the record holding a WINanalyze export's header block.
pub const WINANALYZE_RECORD: &str = "winanalyze.metadata";
/// The JSON Schema of `peristalsis.MarkerFrame`, written into every MCAP we produce.
pub const MARKER_FRAME_JSON_SCHEMA: &str =
    include_str!("../../schemas/peristalsis.MarkerFrame.schema.json");
/// Topic of the marker channel in files we write.
pub const MARKER_TOPIC: &str = "/markers";

/// Settings of [`read_mcap`].
#[derive(Debug, Clone, Default)]
pub struct McapReadOptions {
    /// Keep the messages read before a damaged record instead of failing.
    pub salvage: bool,
    /// Names for `foxglove.PointsAnnotation` points, head to tail (the sidecar's
    /// `markers`).
    pub marker_names: Option<Vec<String>>,
    /// Topics whose JSON messages are read as signals ([`signals`]): the sidecar's
    /// `gait.command_topic` and `gait.power_topic`. Those the file's own
    /// `peristalsis.trial` record names are added when the record comes before them.
    pub signal_topics: Vec<String>,
}

/// Which marker schema a channel carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
pub enum MarkerSchema {
    /// `peristalsis.MarkerFrame`.
    MarkerFrame,
    /// `foxglove.Point3InFrame`.
    Point3InFrame,
    /// `foxglove.PointsAnnotation`.
    PointsAnnotation,
}

impl MarkerSchema {
    /// The marker schema called `name`, if it is one.
    fn from_name(name: &str) -> Option<Self> {
        match name {
            MARKER_FRAME_SCHEMA => Some(Self::MarkerFrame),
            POINT3_SCHEMA => Some(Self::Point3InFrame),
            POINTS_ANNOTATION_SCHEMA => Some(Self::PointsAnnotation),
            _ => None,
        }
    }

    /// The schema name.
    pub fn name(self) -> &'static str {
        match self {
            Self::MarkerFrame => MARKER_FRAME_SCHEMA,
            Self::Point3InFrame => POINT3_SCHEMA,
            Self::PointsAnnotation => POINTS_ANNOTATION_SCHEMA,
        }
    }
}

/// One channel of the file as the reader saw it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChannelReport {
    /// Channel id.
    pub id: u16,
    /// Topic.
    pub topic: String,
    /// Schema name (empty for schemaless channels).
    pub schema: String,
    /// Message encoding.
    pub message_encoding: String,
    /// Messages read on the channel.
    pub messages: u64,
    /// `None` when its markers are used, else why the channel was skipped.
    pub skipped: Option<String>,
}

/// How the file is laid out, for `peristalsis inspect`.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct McapInfo {
    /// Header profile.
    pub profile: String,
    /// Header library (the writer).
    pub library: String,
    /// Chunk records read.
    pub chunks: u64,
    /// Distinct chunk compressions (`none`, `zstd`, `lz4`).
    pub compressions: Vec<String>,
    /// Whether the file has a summary section (repeated schemas, channels, statistics).
    pub has_summary: bool,
    /// Whether the file has chunk or message indexes.
    pub indexed: bool,
    /// Every message record read, on any channel.
    pub messages: u64,
    /// File size, bytes.
    pub file_bytes: u64,
    /// The schema whose markers were used.
    pub marker_schema: Option<MarkerSchema>,
    /// Every channel.
    pub channels: Vec<ChannelReport>,
    /// Names of the metadata records.
    pub metadata_records: Vec<String>,
    /// Where the file broke, when it was salvaged.
    pub salvaged: Option<String>,
}

/// An MCAP marker recording as a raw table in file units (same shape as a WINanalyze
/// export, so calibration is shared), plus what the file held besides.
#[derive(Debug, Clone)]
pub struct McapExport {
    /// The marker table: time column in seconds, frame column if the schema has frame
    /// numbers, one point per marker in order of first appearance, and the title and
    /// metadata lines of the `winanalyze.metadata` record.
    pub table: WinAnalyzeExport,
    /// The `peristalsis.trial` record, if present.
    pub trial_record: Option<BTreeMap<String, String>>,
    /// Layout, channels and salvage state.
    pub info: McapInfo,
    /// The signal topics read, by topic (every message of the topic's channels).
    pub signals: BTreeMap<String, signals::SignalTrack>,
}

impl McapExport {
    /// The trial record as TOML text (one `key = value` line per entry), a sidecar layer
    /// below the trial's own sidecar.
    pub fn trial_record_toml(&self, path: &Path) -> Result<Option<String>, IngestError> {
        self.trial_record
            .as_ref()
            .map(|record| record_to_toml(record, path))
            .transpose()
    }
}

/// Whether `path` starts with the MCAP magic bytes.
pub fn is_mcap_file(path: &Path) -> bool {
    let mut magic = [0u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut magic))
        .is_ok()
        && magic.as_slice() == mcap::MAGIC
}

/// Reads an MCAP file; see the module documentation.
pub fn read_mcap_file(path: &Path, options: &McapReadOptions) -> Result<McapExport, IngestError> {
    let file = std::fs::File::open(path).map_err(|source| IngestError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let bytes = file
        .metadata()
        .map(|m| m.len())
        .map_err(|source| IngestError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    let mut export = read_mcap(file.take(bytes), bytes, path, options)?;
    export.info.file_bytes = bytes;
    Ok(export)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::schemas::MarkerFrameMsg;
    use super::*;

    fn both(text: &str) -> (Option<MarkerFrameMsg<'_>>, MarkerFrameMsg<'_>) {
        (
            fast::marker_frame(text.as_bytes()),
            serde_json::from_str(text).unwrap(),
        )
    }

    fn same(a: &MarkerFrameMsg<'_>, b: &MarkerFrameMsg<'_>) -> bool {
        a.timestamp.sec == b.timestamp.sec
            && a.timestamp.nsec == b.timestamp.nsec
            && a.frame == b.frame
            && a.unit == b.unit
            && a.markers.len() == b.markers.len()
            && a.markers.iter().zip(&b.markers).all(|(m, n)| {
                m.name == n.name
                    && m.x.map(f64::to_bits) == n.x.map(f64::to_bits)
                    && m.y.map(f64::to_bits) == n.y.map(f64::to_bits)
            })
    }

    // Guards the fast MarkerFrame reader: same doubles as serde_json on canonical and
    // reordered, spaced messages; declines (falls back) on escapes and unknown keys.
    #[test]
    fn fast_reader_agrees_with_serde() {
        for text in [
            r#"{"timestamp":{"sec":1,"nsec":5},"frame":7,"unit":"mm","markers":[{"name":"a","x":1.25,"y":-0.1},{"name":"b","x":null,"y":3e-7}]}"#,
            r#" { "markers" : [ { "y" : 2.2250738585072014e-308 , "x" : 0.1 , "name" : "ü" } ] , "unit":"px", "frame" : 0 , "timestamp" : { "nsec" : 0 , "sec" : 0 } } "#,
            r#"{"timestamp":{"sec":0,"nsec":0},"frame":1,"unit":"m","markers":[]}"#,
            r#"{"timestamp":{"sec":0,"nsec":0},"frame":1,"unit":"m","markers":[{"name":"a","x":123456789.123456789,"y":-0.0}]}"#,
        ] {
            let (fast, serde) = both(text);
            let fast = fast.unwrap_or_else(|| panic!("fast path declined {text}"));
            assert!(same(&fast, &serde), "{text}");
        }
        for text in [
            r#"{"timestamp":{"sec":0,"nsec":0},"frame":1,"unit":"m","markers":[{"name":"a\"b","x":1,"y":2}]}"#,
            r#"{"timestamp":{"sec":0,"nsec":0},"frame":1,"unit":"m","extra":1,"markers":[]}"#,
            r#"{"timestamp":{"sec":0,"nsec":0},"frame":1.5,"unit":"m","markers":[]}"#,
        ] {
            assert!(fast::marker_frame(text.as_bytes()).is_none(), "{text}");
        }
    }
}
