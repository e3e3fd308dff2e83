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

use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Record};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::{Deserialize, Serialize};

use crate::error::IngestError;
use crate::winanalyze::{
    Dialect, LineEnding, Metadata, PointTrack, Separator, TimeColumn, TimeUnit, Unit,
    WinAnalyzeExport,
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
    include_str!("../schemas/peristalsis.MarkerFrame.schema.json");
/// Topic of the marker channel in files we write.
pub const MARKER_TOPIC: &str = "/markers";

const MAGIC_LEN: u64 = 8;
const READ_BLOCK: usize = 256 * 1024;
/// Largest chunk the reader decompresses (a corrupt size field must not allocate the moon).
const MAX_CHUNK_BYTES: usize = 1 << 30;
/// Largest decompressed chunk reserved before decoding.
const RESERVE_LIMIT: usize = 64 << 20;
/// A marker table (markers x frames) may always have this many cells...
const MAX_SPARSE_CELLS: usize = 1 << 22;
/// ... and otherwise at most this many times the samples the messages hold.
const SPARSE_FACTOR: usize = 64;

/// Settings of [`read_mcap`].
#[derive(Debug, Clone, Default)]
pub struct McapReadOptions {
    /// Keep the messages read before a damaged record instead of failing.
    pub salvage: bool,
    /// Names for `foxglove.PointsAnnotation` points, head to tail (the sidecar's
    /// `markers`).
    pub marker_names: Option<Vec<String>>,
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

// ------------------------------------------------------------------------------------------
// Message bodies
// ------------------------------------------------------------------------------------------

#[derive(Debug, Deserialize)]
struct Stamp {
    sec: u64,
    nsec: u64,
}

impl Stamp {
    fn ns(&self) -> Result<u64, String> {
        if self.nsec >= 1_000_000_000 {
            return Err(format!(
                "timestamp.nsec = {} is not below 1e9; expected 0..=999999999",
                self.nsec
            ));
        }
        self.sec
            .checked_mul(1_000_000_000)
            .and_then(|s| s.checked_add(self.nsec))
            .ok_or_else(|| format!("timestamp.sec = {} is too large", self.sec))
    }
}

#[derive(Debug, Deserialize)]
struct MarkerFrameMsg<'a> {
    timestamp: Stamp,
    frame: u32,
    #[serde(borrow)]
    unit: Cow<'a, str>,
    #[serde(borrow)]
    markers: Vec<MarkerMsg<'a>>,
}

#[derive(Debug, Deserialize)]
struct MarkerMsg<'a> {
    #[serde(borrow)]
    name: Cow<'a, str>,
    x: Option<f64>,
    y: Option<f64>,
}

#[derive(Debug, Deserialize)]
struct Point3InFrameMsg {
    timestamp: Stamp,
    point: Xyz,
}

#[derive(Debug, Deserialize)]
struct Xyz {
    x: f64,
    y: f64,
}

#[derive(Debug, Deserialize)]
struct PointsAnnotationMsg {
    timestamp: Stamp,
    points: Vec<Xy>,
}

#[derive(Debug, Deserialize)]
struct Xy {
    x: f64,
    y: f64,
}

// ------------------------------------------------------------------------------------------
// Reader state
// ------------------------------------------------------------------------------------------

#[derive(Debug)]
struct ChannelState {
    report: ChannelReport,
    kind: Option<MarkerSchema>,
    metadata: BTreeMap<String, String>,
}

/// One decoded frame: timestamp, frame number and markers as (name id, x, y) in `marks`.
#[derive(Debug, Clone, Copy)]
struct FrameRow {
    ns: u64,
    frame: Option<u32>,
    first_mark: usize,
    n_marks: usize,
    /// Which channel / message it came from, for error messages.
    channel: u16,
    index: u64,
}

#[derive(Debug, Default)]
struct Frames {
    rows: Vec<FrameRow>,
    marks: Vec<(u32, Option<f64>, Option<f64>)>,
    unit: Option<Unit>,
}

#[derive(Debug)]
struct Reader<'p> {
    path: &'p Path,
    options: &'p McapReadOptions,
    schemas: HashMap<u16, (String, String)>,
    channels: BTreeMap<u16, ChannelState>,
    names: Vec<String>,
    name_ids: HashMap<String, u32>,
    /// Per marker schema: decoded frames (Point3InFrame keeps one `Frames` per channel).
    marker_frames: Frames,
    point3: BTreeMap<u16, Frames>,
    annotations: BTreeMap<u16, Frames>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    metadata_order: Vec<String>,
    info: McapInfo,
    marker_messages: u64,
    compressions: BTreeSet<String>,
    in_summary: bool,
    /// Decompressed records of the current chunk, reused across chunks.
    chunk_buffer: Vec<u8>,
    zstd: Option<ZstdDecoder>,
}

/// A reusable zstd context (the crate's type has no `Debug`).
struct ZstdDecoder(zstd::bulk::Decompressor<'static>);

impl std::fmt::Debug for ZstdDecoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ZstdDecoder")
    }
}

/// Where a record sits, for errors.
#[derive(Debug, Clone, Copy)]
struct Position {
    offset: u64,
}

impl<'p> Reader<'p> {
    fn new(path: &'p Path, options: &'p McapReadOptions) -> Self {
        Self {
            path,
            options,
            schemas: HashMap::new(),
            channels: BTreeMap::new(),
            names: Vec::new(),
            name_ids: HashMap::new(),
            marker_frames: Frames::default(),
            point3: BTreeMap::new(),
            annotations: BTreeMap::new(),
            metadata: BTreeMap::new(),
            metadata_order: Vec::new(),
            info: McapInfo::default(),
            marker_messages: 0,
            compressions: BTreeSet::new(),
            in_summary: false,
            chunk_buffer: Vec::new(),
            zstd: None,
        }
    }

    fn name_id(&mut self, name: &str) -> u32 {
        if let Some(&id) = self.name_ids.get(name) {
            return id;
        }
        let id = u32::try_from(self.names.len()).unwrap_or(u32::MAX);
        self.names.push(name.to_owned());
        self.name_ids.insert(name.to_owned(), id);
        id
    }

    fn broken(&self, pos: Position, what: String, message: String) -> IngestError {
        IngestError::McapBroken {
            path: self.path.to_path_buf(),
            offset: pos.offset,
            what,
            message,
            messages_read: self.marker_messages,
        }
    }

    fn record(&mut self, record: Record<'_>, pos: Position) -> Result<(), IngestError> {
        match record {
            Record::Header(h) => {
                self.info.profile = h.profile;
                self.info.library = h.library;
            }
            Record::Schema { header, .. } => {
                self.schemas
                    .entry(header.id)
                    .or_insert((header.name, header.encoding));
            }
            Record::Channel(c) => {
                if self.channels.contains_key(&c.id) {
                    return Ok(());
                }
                let (schema, _) = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                let kind = MarkerSchema::from_name(&schema);
                let skipped = match kind {
                    None if schema.is_empty() => {
                        Some("no schema; not a supported marker schema".to_owned())
                    }
                    None => Some(format!("schema `{schema}` is not a marker schema")),
                    Some(_) if !c.message_encoding.eq_ignore_ascii_case("json") => Some(format!(
                        "message encoding `{}` is not supported (json only)",
                        c.message_encoding
                    )),
                    Some(_) => None,
                };
                let kind = if skipped.is_none() { kind } else { None };
                self.channels.insert(
                    c.id,
                    ChannelState {
                        report: ChannelReport {
                            id: c.id,
                            topic: c.topic,
                            schema,
                            message_encoding: c.message_encoding,
                            messages: 0,
                            skipped,
                        },
                        kind,
                        metadata: c.metadata,
                    },
                );
            }
            Record::Message { header, data } => {
                if !self.in_summary {
                    self.message(&header, &data, pos)?;
                }
            }
            Record::Metadata(m) => {
                if !self.metadata.contains_key(&m.name) {
                    self.metadata_order.push(m.name.clone());
                }
                self.metadata.insert(m.name, m.metadata);
            }
            Record::DataEnd(_) => self.in_summary = true,
            Record::ChunkIndex(_) | Record::MessageIndex(_) => self.info.indexed = true,
            Record::Statistics(_)
            | Record::SummaryOffset(_)
            | Record::MetadataIndex(_)
            | Record::AttachmentIndex(_) => self.info.has_summary = true,
            Record::Footer(f) => {
                if f.summary_start != 0 {
                    self.info.has_summary = true;
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn message(
        &mut self,
        header: &MessageHeader,
        data: &[u8],
        pos: Position,
    ) -> Result<(), IngestError> {
        self.info.messages += 1;
        let Some(channel) = self.channels.get_mut(&header.channel_id) else {
            return Err(self.broken(
                pos,
                "message record".into(),
                format!(
                    "message on channel {} before that channel's record",
                    header.channel_id
                ),
            ));
        };
        channel.report.messages += 1;
        let index = channel.report.messages;
        let Some(kind) = channel.kind else {
            return Ok(());
        };
        let id = header.channel_id;
        let fail = |me: &Self, message: String| {
            let ch = me.channels.get(&id);
            IngestError::McapMessage {
                path: me.path.to_path_buf(),
                topic: ch.map(|c| c.report.topic.clone()).unwrap_or_default(),
                schema: kind.name().to_owned(),
                index,
                log_time_ns: header.log_time,
                offset: pos.offset,
                message,
            }
        };
        match kind {
            MarkerSchema::MarkerFrame => {
                // The fast path reads the canonical shape; anything else (escapes, extra
                // keys, errors) goes through serde_json, which also words the errors.
                let msg: MarkerFrameMsg<'_> = match fast::marker_frame(data) {
                    Some(msg) => msg,
                    None => serde_json::from_slice(data).map_err(|e| {
                        fail(self, format!("{e}; expected a {MARKER_FRAME_SCHEMA}"))
                    })?,
                };
                let ns = msg.timestamp.ns().map_err(|e| fail(self, e))?;
                let unit = parse_frame_unit(&msg.unit).ok_or_else(|| {
                    fail(
                        self,
                        format!("unit `{}` is not one of `m`, `mm`, `px`", msg.unit),
                    )
                })?;
                match self.marker_frames.unit {
                    Some(u) if u != unit => {
                        return Err(fail(
                            self,
                            format!(
                                "unit `{}` differs from `{}` of earlier messages; expected one unit per trial",
                                unit.as_str(),
                                u.as_str()
                            ),
                        ));
                    }
                    _ => self.marker_frames.unit = Some(unit),
                }
                let first_mark = self.marker_frames.marks.len();
                for (k, m) in msg.markers.iter().enumerate() {
                    // Markers usually come in the same order every frame.
                    let name_id = match self.names.get(k) {
                        Some(known) if *known == m.name => k as u32,
                        _ => self.name_id(&m.name),
                    };
                    let dup = self.marker_frames.marks[first_mark..]
                        .iter()
                        .any(|(n, _, _)| *n == name_id);
                    if dup {
                        return Err(fail(
                            self,
                            format!(
                                "marker `{}` appears twice (entry {}); expected each marker once per frame",
                                m.name,
                                k + 1
                            ),
                        ));
                    }
                    let finite = |v: Option<f64>| v.filter(|v| v.is_finite());
                    self.marker_frames
                        .marks
                        .push((name_id, finite(m.x), finite(m.y)));
                }
                self.marker_frames.rows.push(FrameRow {
                    ns,
                    frame: Some(msg.frame),
                    first_mark,
                    n_marks: msg.markers.len(),
                    channel: id,
                    index,
                });
            }
            MarkerSchema::Point3InFrame => {
                let msg: Point3InFrameMsg = serde_json::from_slice(data)
                    .map_err(|e| fail(self, format!("{e}; expected a {POINT3_SCHEMA}")))?;
                let ns = msg.timestamp.ns().map_err(|e| fail(self, e))?;
                let frames = self.point3.entry(id).or_default();
                let first_mark = frames.marks.len();
                frames.marks.push((0, Some(msg.point.x), Some(msg.point.y)));
                frames.rows.push(FrameRow {
                    ns,
                    frame: None,
                    first_mark,
                    n_marks: 1,
                    channel: id,
                    index,
                });
            }
            MarkerSchema::PointsAnnotation => {
                let msg: PointsAnnotationMsg = serde_json::from_slice(data).map_err(|e| {
                    fail(self, format!("{e}; expected a {POINTS_ANNOTATION_SCHEMA}"))
                })?;
                let ns = msg.timestamp.ns().map_err(|e| fail(self, e))?;
                let expected = self
                    .annotations
                    .get(&id)
                    .and_then(|f| f.rows.first())
                    .map(|r| r.n_marks);
                if let Some(n) = expected
                    && n != msg.points.len()
                {
                    return Err(fail(
                        self,
                        format!(
                            "{} points, but the channel's first message has {n}; expected the \
                             same markers, head to tail, in every message",
                            msg.points.len()
                        ),
                    ));
                }
                let frames = self.annotations.entry(id).or_default();
                let first_mark = frames.marks.len();
                for (k, p) in msg.points.iter().enumerate() {
                    let k = u32::try_from(k).unwrap_or(u32::MAX);
                    frames.marks.push((k, Some(p.x), Some(p.y)));
                }
                frames.rows.push(FrameRow {
                    ns,
                    frame: None,
                    first_mark,
                    n_marks: msg.points.len(),
                    channel: id,
                    index,
                });
            }
        }
        self.marker_messages += 1;
        Ok(())
    }

    /// Reads the records inside one chunk: decompressed into a reused buffer, CRC checked,
    /// then parsed in place (the `mcap` crate's chunk reader copies every record).
    fn chunk(
        &mut self,
        header: mcap::records::ChunkHeader,
        data: &[u8],
        pos: Position,
        chunk_no: u64,
    ) -> Result<(), IngestError> {
        let what = || format!("chunk record {chunk_no}");
        let compression = if header.compression.is_empty() {
            "none".to_owned()
        } else {
            header.compression.clone()
        };
        self.compressions.insert(compression.clone());
        let size = usize::try_from(header.uncompressed_size)
            .ok()
            .filter(|&n| n <= MAX_CHUNK_BYTES)
            .ok_or_else(|| {
                self.broken(
                    pos,
                    what(),
                    format!(
                        "uncompressed size {} bytes exceeds the limit of {MAX_CHUNK_BYTES}",
                        header.uncompressed_size
                    ),
                )
            })?;
        let mut buffer = std::mem::take(&mut self.chunk_buffer);
        let result = self.decompress(&compression, data, size, &mut buffer);
        let body: &[u8] = match result {
            Ok(true) => &buffer,
            Ok(false) => data,
            Err(message) => {
                self.chunk_buffer = buffer;
                return Err(self.broken(pos, what(), message));
            }
        };
        let outcome = self.chunk_records(body, &header, pos, chunk_no);
        self.chunk_buffer = buffer;
        outcome
    }

    /// Decompresses into `buffer`; `Ok(false)` means the data is not compressed.
    fn decompress(
        &mut self,
        compression: &str,
        data: &[u8],
        size: usize,
        buffer: &mut Vec<u8>,
    ) -> Result<bool, String> {
        buffer.clear();
        match compression {
            "none" => return Ok(false),
            // A declared size beyond what real chunks have (a few MiB) is not reserved up
            // front: the data is decoded as a stream, at most one byte past the declared
            // size, so a lying header costs only what the data really expands to.
            "zstd" if size > RESERVE_LIMIT => {
                let mut decoder = zstd::stream::read::Decoder::new(data)
                    .map_err(|e| format!("zstd: {e}"))?
                    .take(size as u64 + 1);
                decoder
                    .read_to_end(buffer)
                    .map_err(|e| format!("zstd: {e}"))?;
            }
            "zstd" => {
                buffer.reserve(size);
                let decoder = match &mut self.zstd {
                    Some(d) => d,
                    None => self.zstd.insert(ZstdDecoder(
                        zstd::bulk::Decompressor::new().map_err(|e| e.to_string())?,
                    )),
                };
                decoder
                    .0
                    .decompress_to_buffer(data, buffer)
                    .map_err(|e| format!("zstd: {e}"))?;
            }
            "lz4" => {
                buffer.reserve(size.min(RESERVE_LIMIT));
                let decoder = lz4::Decoder::new(data).map_err(|e| format!("lz4: {e}"))?;
                // At most one byte more than declared: enough to see that it is too much.
                decoder
                    .take(size as u64 + 1)
                    .read_to_end(buffer)
                    .map_err(|e| format!("lz4: {e}"))?;
            }
            other => {
                return Err(format!(
                    "unsupported chunk compression `{other}`; expected zstd, lz4 or none"
                ));
            }
        }
        if buffer.len() != size {
            return Err(format!(
                "decompressed to {} bytes, the chunk header says {size}",
                buffer.len()
            ));
        }
        Ok(true)
    }

    /// Whether a record with `opcode` is to be parsed; a record that is not is only
    /// noted (indexes, summary records) or skipped ([`record_use`]).
    fn wants_parse(&mut self, opcode: u8) -> bool {
        match record_use(opcode) {
            RecordUse::Parse => return true,
            RecordUse::Index => self.info.indexed = true,
            RecordUse::Summary => self.info.has_summary = true,
            RecordUse::Skip => {}
        }
        false
    }

    fn chunk_records(
        &mut self,
        body: &[u8],
        header: &mcap::records::ChunkHeader,
        pos: Position,
        chunk_no: u64,
    ) -> Result<(), IngestError> {
        if body.len() as u64 != header.uncompressed_size {
            return Err(self.broken(
                pos,
                format!("chunk record {chunk_no}"),
                format!(
                    "{} bytes of records, the chunk header says {}",
                    body.len(),
                    header.uncompressed_size
                ),
            ));
        }
        if header.uncompressed_crc != 0 {
            let crc = crc32fast::hash(body);
            if crc != header.uncompressed_crc {
                return Err(self.broken(
                    pos,
                    format!("chunk record {chunk_no}"),
                    format!(
                        "CRC of the records is {crc:08X}, the chunk header says {:08X}",
                        header.uncompressed_crc
                    ),
                ));
            }
        }
        let mut at = 0usize;
        let mut k = 0u64;
        while at < body.len() {
            k += 1;
            let record = body
                .get(at)
                .copied()
                .zip(body.get(at + 1..at + 9))
                .and_then(|(op, len)| {
                    let len = usize::try_from(u64::from_le_bytes(len.try_into().ok()?)).ok()?;
                    let end = (at + 9).checked_add(len)?;
                    Some((op, body.get(at + 9..end)?, end))
                });
            let Some((opcode, data, end)) = record else {
                return Err(self.broken(
                    pos,
                    format!("record {k} inside chunk record {chunk_no}"),
                    "the chunk ends in the middle of a record".into(),
                ));
            };
            if !self.wants_parse(opcode) {
                at = end;
                continue;
            }
            let parsed = mcap::parse_record(opcode, data).map_err(|e| {
                self.broken(
                    pos,
                    format!("record {k} inside chunk record {chunk_no}"),
                    e.to_string(),
                )
            })?;
            self.record(parsed, pos)?;
            at = end;
        }
        Ok(())
    }

    fn finish(mut self) -> Result<McapExport, IngestError> {
        self.info.compressions = std::mem::take(&mut self.compressions).into_iter().collect();
        let has = |m: &BTreeMap<u16, Frames>| m.values().any(|f| !f.rows.is_empty());
        let chosen = if !self.marker_frames.rows.is_empty()
            || self
                .channels
                .values()
                .any(|c| c.kind == Some(MarkerSchema::MarkerFrame))
        {
            Some(MarkerSchema::MarkerFrame)
        } else if has(&self.point3) {
            Some(MarkerSchema::Point3InFrame)
        } else if has(&self.annotations) {
            Some(MarkerSchema::PointsAnnotation)
        } else {
            None
        };
        let annotation_channel = self
            .annotations
            .iter()
            .find(|(_, f)| !f.rows.is_empty())
            .map(|(id, _)| *id);
        for c in self.channels.values_mut() {
            let Some(kind) = c.kind else { continue };
            if Some(kind) != chosen {
                c.report.skipped = Some(match chosen {
                    Some(ch) => format!("markers are taken from the {} channel(s)", ch.name()),
                    None => "no messages".to_owned(),
                });
            } else if kind == MarkerSchema::PointsAnnotation
                && Some(c.report.id) != annotation_channel
            {
                c.report.skipped = Some(format!(
                    "only one {POINTS_ANNOTATION_SCHEMA} channel is used (channel {})",
                    annotation_channel.unwrap_or_default()
                ));
            }
        }
        self.info.channels = self.channels.values().map(|c| c.report.clone()).collect();
        self.info.metadata_records = self.metadata_order.clone();
        self.info.marker_schema = chosen;
        let Some(chosen) = chosen else {
            let found = if self.info.channels.is_empty() {
                "(none)".to_owned()
            } else {
                self.info
                    .channels
                    .iter()
                    .map(|c| {
                        format!(
                            "`{}` ({}{})",
                            c.topic,
                            if c.schema.is_empty() {
                                "no schema".to_owned()
                            } else {
                                format!("schema `{}`", c.schema)
                            },
                            c.skipped
                                .as_ref()
                                .map(|s| format!(": {s}"))
                                .unwrap_or_default()
                        )
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            return Err(IngestError::McapNoMarkers {
                path: self.path.to_path_buf(),
                supported: SUPPORTED_SCHEMAS
                    .iter()
                    .map(|s| format!("`{s}`"))
                    .collect::<Vec<_>>()
                    .join(", "),
                found,
            });
        };
        let (frames, names, unit) = match chosen {
            MarkerSchema::MarkerFrame => {
                let frames = std::mem::take(&mut self.marker_frames);
                let unit = frames.unit;
                (frames, std::mem::take(&mut self.names), unit)
            }
            MarkerSchema::Point3InFrame => self.merge_point3()?,
            MarkerSchema::PointsAnnotation => {
                let frames = annotation_channel
                    .and_then(|id| self.annotations.remove(&id))
                    .unwrap_or_default();
                let n = frames.rows.first().map_or(0, |r| r.n_marks);
                let names = match &self.options.marker_names {
                    Some(list) if list.len() == n => list.clone(),
                    _ => (1..=n).map(|k| format!("p{k:02}")).collect(),
                };
                (frames, names, Some(Unit::Px))
            }
        };
        let table = self.build_table(frames, names, unit)?;
        let trial_record = self.metadata.remove(TRIAL_RECORD);
        Ok(McapExport {
            table,
            trial_record,
            info: self.info,
        })
    }

    /// One frame per distinct timestamp over all `Point3InFrame` channels.
    fn merge_point3(&mut self) -> Result<(Frames, Vec<String>, Option<Unit>), IngestError> {
        let mut names = Vec::new();
        let mut units = BTreeSet::new();
        let mut samples: Vec<(u64, u32, f64, f64, u16, u64)> = Vec::new();
        for (&id, frames) in &self.point3 {
            let Some(ch) = self.channels.get(&id) else {
                continue;
            };
            let name = ch
                .metadata
                .get("marker")
                .or_else(|| ch.metadata.get("name"))
                .cloned()
                .unwrap_or_else(|| {
                    ch.report
                        .topic
                        .trim_end_matches('/')
                        .rsplit('/')
                        .next()
                        .unwrap_or(&ch.report.topic)
                        .to_owned()
                });
            let unit = match ch.metadata.get("unit") {
                Some(u) => parse_frame_unit(u).ok_or_else(|| IngestError::McapMessage {
                    path: self.path.to_path_buf(),
                    topic: ch.report.topic.clone(),
                    schema: POINT3_SCHEMA.into(),
                    index: 0,
                    log_time_ns: 0,
                    offset: 0,
                    message: format!("channel metadata unit `{u}` is not one of `m`, `mm`, `px`"),
                })?,
                None => Unit::M,
            };
            units.insert(unit.as_str());
            let k = u32::try_from(names.len()).unwrap_or(u32::MAX);
            names.push(name);
            for row in &frames.rows {
                if let Some((_, Some(x), Some(y))) = frames.marks.get(row.first_mark) {
                    samples.push((row.ns, k, *x, *y, id, row.index));
                }
            }
        }
        if units.len() > 1 {
            return Err(IngestError::McapMessage {
                path: self.path.to_path_buf(),
                topic: String::new(),
                schema: POINT3_SCHEMA.into(),
                index: 0,
                log_time_ns: 0,
                offset: 0,
                message: format!(
                    "the marker channels have different units ({}); expected one unit",
                    units.into_iter().collect::<Vec<_>>().join(", ")
                ),
            });
        }
        let unit = units.into_iter().next().and_then(Unit::parse);
        samples.sort_by_key(|s| (s.0, s.1));
        let mut out = Frames::default();
        for s in samples {
            let new_row = out.rows.last().is_none_or(|r| r.ns != s.0);
            if new_row {
                out.rows.push(FrameRow {
                    ns: s.0,
                    frame: None,
                    first_mark: out.marks.len(),
                    n_marks: 0,
                    channel: s.4,
                    index: s.5,
                });
            } else if out.marks.last().is_some_and(|m| m.0 == s.1) {
                return Err(IngestError::McapMessage {
                    path: self.path.to_path_buf(),
                    topic: self
                        .channels
                        .get(&s.4)
                        .map(|c| c.report.topic.clone())
                        .unwrap_or_default(),
                    schema: POINT3_SCHEMA.into(),
                    index: s.5,
                    log_time_ns: s.0,
                    offset: 0,
                    message: format!(
                        "a second point with timestamp {} ns on the same channel; expected one per frame",
                        s.0
                    ),
                });
            }
            out.marks.push((s.1, Some(s.2), Some(s.3)));
            if let Some(r) = out.rows.last_mut() {
                r.n_marks += 1;
            }
        }
        out.unit = unit;
        Ok((out, names, unit))
    }

    fn build_table(
        &self,
        mut frames: Frames,
        names: Vec<String>,
        unit: Option<Unit>,
    ) -> Result<WinAnalyzeExport, IngestError> {
        frames.rows.sort_by_key(|r| r.ns);
        for w in frames.rows.windows(2) {
            if let [a, b] = w
                && a.ns == b.ns
            {
                let topic = |c: u16| {
                    self.channels
                        .get(&c)
                        .map(|c| c.report.topic.clone())
                        .unwrap_or_default()
                };
                return Err(IngestError::McapMessage {
                    path: self.path.to_path_buf(),
                    topic: topic(b.channel),
                    schema: self
                        .info
                        .marker_schema
                        .map(MarkerSchema::name)
                        .unwrap_or_default()
                        .to_owned(),
                    index: b.index,
                    log_time_ns: b.ns,
                    offset: 0,
                    message: format!(
                        "same timestamp {} ns as message {} on `{}`; expected one message per video frame",
                        b.ns,
                        a.index,
                        topic(a.channel)
                    ),
                });
            }
        }
        if let Some(frame_numbers) = frames
            .rows
            .iter()
            .map(|r| r.frame)
            .collect::<Option<Vec<u32>>>()
        {
            for (w, rows) in frame_numbers.windows(2).zip(frames.rows.windows(2)) {
                if let ([a, b], [_, rb]) = (w, rows)
                    && b <= a
                {
                    return Err(IngestError::McapMessage {
                        path: self.path.to_path_buf(),
                        topic: self
                            .channels
                            .get(&rb.channel)
                            .map(|c| c.report.topic.clone())
                            .unwrap_or_default(),
                        schema: MARKER_FRAME_SCHEMA.into(),
                        index: rb.index,
                        log_time_ns: rb.ns,
                        offset: 0,
                        message: format!(
                            "frame {b} does not increase over frame {a} of the previous timestamp; \
                             expected frame numbers in timestamp order"
                        ),
                    });
                }
            }
        }
        let n = frames.rows.len();
        // The table is markers x frames; a file naming a new marker in every message would
        // make that quadratic in the file size. Real recordings carry (nearly) every marker
        // in every frame, so the table is refused when it would be far larger than the
        // samples read.
        let cells = names.len().saturating_mul(n);
        if cells > MAX_SPARSE_CELLS.max(SPARSE_FACTOR.saturating_mul(frames.marks.len())) {
            return Err(IngestError::McapTrialShape {
                path: self.path.to_path_buf(),
                markers: names.len(),
                frames: n,
                samples: frames.marks.len(),
            });
        }
        let ns0 = frames.rows.first().map_or(0, |r| r.ns);
        let relative = frames.rows.last().is_some_and(|r| r.ns >= 1 << 53);
        let time: Vec<f64> = frames
            .rows
            .iter()
            .map(|r| {
                let ns = if relative { r.ns - ns0 } else { r.ns };
                // Exact: ns < 2^53 and 1e9 are both exact doubles, so this is the
                // correctly rounded seconds value.
                ns as f64 / 1e9
            })
            .collect();
        let frame = frames
            .rows
            .iter()
            .map(|r| r.frame)
            .collect::<Option<Vec<u32>>>();
        let mut points: Vec<PointTrack> = names
            .into_iter()
            .map(|name| PointTrack {
                name,
                unit,
                x: vec![None; n],
                y: vec![None; n],
                confidence: None,
                individual: None,
                camera: None,
            })
            .collect();
        for (f, row) in frames.rows.iter().enumerate() {
            let marks = frames
                .marks
                .get(row.first_mark..row.first_mark + row.n_marks)
                .unwrap_or(&[]);
            for &(id, x, y) in marks {
                if let Some(p) = points.get_mut(id as usize) {
                    p.x[f] = x;
                    p.y[f] = y;
                }
            }
        }
        let mut metadata = Metadata::default();
        if let Some(record) = self.metadata.get(WINANALYZE_RECORD) {
            metadata = metadata_from_record(record);
        }
        let mut warnings = Vec::new();
        if let Some(where_) = &self.info.salvaged {
            warnings.push(format!("salvaged: {where_}"));
        }
        Ok(WinAnalyzeExport {
            dialect: Dialect {
                separator: Separator::Semicolon,
                decimal_comma: false,
                encoding: crate::encoding::TextEncoding::Utf8,
                bom: false,
                line_ending: LineEnding::Lf,
                unit,
                unit_row: false,
                header_line: 0,
                header: Vec::new(),
                metadata,
                format: Default::default(),
            },
            time: Some(TimeColumn {
                unit: TimeUnit::S,
                values: time,
            }),
            frame,
            points,
            extras: Vec::new(),
            row_lines: (1..=n).collect(),
            warnings,
        })
    }
}

/// A reader for `peristalsis.MarkerFrame` messages in the shape our writer (and most
/// writers) produce: the four keys, marker objects with `name`, `x`, `y`, strings without
/// escapes. It returns `None` for anything else so the caller can fall back to serde_json;
/// numbers are parsed by `str::parse`, correctly rounded like serde_json's
/// `float_roundtrip`, so both paths give the same doubles.
mod fast {
    use std::borrow::Cow;

    use super::{MarkerFrameMsg, MarkerMsg, Stamp};

    struct Cursor<'a> {
        bytes: &'a [u8],
        at: usize,
    }

    impl<'a> Cursor<'a> {
        fn ws(&mut self) {
            while let Some(b' ' | b'\n' | b'\r' | b'\t') = self.bytes.get(self.at) {
                self.at += 1;
            }
        }

        fn eat(&mut self, byte: u8) -> Option<()> {
            self.ws();
            (self.bytes.get(self.at) == Some(&byte)).then(|| self.at += 1)
        }

        fn peek(&mut self) -> Option<u8> {
            self.ws();
            self.bytes.get(self.at).copied()
        }

        fn string(&mut self) -> Option<&'a str> {
            self.eat(b'"')?;
            let start = self.at;
            loop {
                match self.bytes.get(self.at)? {
                    b'"' => break,
                    b'\\' => return None,
                    c if *c < 0x20 => return None,
                    _ => self.at += 1,
                }
            }
            let text = std::str::from_utf8(self.bytes.get(start..self.at)?).ok()?;
            self.at += 1;
            Some(text)
        }

        /// An object key as raw bytes (keys are compared with ASCII names, so no UTF-8
        /// check is needed; a key with an escape declines the fast path).
        fn key(&mut self) -> Option<&'a [u8]> {
            self.eat(b'"')?;
            let start = self.at;
            loop {
                match self.bytes.get(self.at)? {
                    b'"' => break,
                    b'\\' => return None,
                    _ => self.at += 1,
                }
            }
            let key = self.bytes.get(start..self.at)?;
            self.at += 1;
            self.eat(b':')?;
            Some(key)
        }

        fn integer(&mut self) -> Option<u64> {
            self.ws();
            let start = self.at;
            let mut value: u64 = 0;
            while let Some(d @ b'0'..=b'9') = self.bytes.get(self.at) {
                value = value.checked_mul(10)?.checked_add(u64::from(d - b'0'))?;
                self.at += 1;
            }
            (self.at > start && !matches!(self.bytes.get(self.at), Some(b'.' | b'e' | b'E')))
                .then_some(value)
        }

        fn number_or_null(&mut self) -> Option<Option<f64>> {
            self.ws();
            if self.bytes.get(self.at..self.at + 4) == Some(b"null") {
                self.at += 4;
                return Some(None);
            }
            let start = self.at;
            while let Some(b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E') = self.bytes.get(self.at)
            {
                self.at += 1;
            }
            let raw = self.bytes.get(start..self.at)?;
            if let Some(v) = simple_decimal(raw) {
                return Some(Some(v));
            }
            let text = std::str::from_utf8(raw).ok()?;
            // JSON has no leading `+`, `.5` or `5.`; leave those to serde_json's errors.
            let first = *text.as_bytes().first()?;
            if first == b'+' || first == b'.' || text.ends_with('.') {
                return None;
            }
            text.parse::<f64>().ok().filter(|v| v.is_finite()).map(Some)
        }
    }

    /// `-?digits(.digits)?` with at most 15 significant digits, converted exactly: the digits
    /// form an integer below 2^53 and 10^k (k <= 22) is exact, so one IEEE division gives the
    /// correctly rounded value (Clinger's fast path), the same double `str::parse` returns.
    fn simple_decimal(raw: &[u8]) -> Option<f64> {
        const POW10: [f64; 23] = [
            1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
            1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
        ];
        let (negative, digits) = match raw.split_first()? {
            (b'-', rest) => (true, rest),
            _ => (false, raw),
        };
        let mut mantissa: u64 = 0;
        let mut significant = 0usize;
        let mut decimals = 0usize;
        let mut seen_point = false;
        let mut any = false;
        for (i, &b) in digits.iter().enumerate() {
            match b {
                b'0'..=b'9' => {
                    any = true;
                    // A leading zero before more digits is not JSON; let the parser judge.
                    if i == 0 && b == b'0' && digits.get(1).is_some_and(u8::is_ascii_digit) {
                        return None;
                    }
                    mantissa = mantissa * 10 + u64::from(b - b'0');
                    if mantissa != 0 {
                        significant += 1;
                    }
                    if seen_point {
                        decimals += 1;
                    }
                    if significant > 15 {
                        return None;
                    }
                }
                b'.' if !seen_point && any => seen_point = true,
                _ => return None,
            }
        }
        if !any || (seen_point && decimals == 0) {
            return None;
        }
        let value = mantissa as f64 / *POW10.get(decimals)?;
        Some(if negative { -value } else { value })
    }

    pub(super) fn marker_frame(bytes: &[u8]) -> Option<MarkerFrameMsg<'_>> {
        let mut c = Cursor { bytes, at: 0 };
        c.eat(b'{')?;
        let (mut stamp, mut frame, mut unit, mut markers) = (None, None, None, None);
        loop {
            match c.key()? {
                b"timestamp" => {
                    c.eat(b'{')?;
                    let (mut sec, mut nsec) = (None, None);
                    loop {
                        match c.key()? {
                            b"sec" if sec.is_none() => sec = Some(c.integer()?),
                            b"nsec" if nsec.is_none() => nsec = Some(c.integer()?),
                            _ => return None,
                        }
                        if c.eat(b',').is_none() {
                            break;
                        }
                    }
                    c.eat(b'}')?;
                    stamp = Some(Stamp {
                        sec: sec?,
                        nsec: nsec?,
                    });
                }
                b"frame" if frame.is_none() => {
                    frame = Some(u32::try_from(c.integer()?).ok()?);
                }
                b"unit" if unit.is_none() => {
                    unit = Some(c.string()?);
                }
                b"markers" if markers.is_none() => {
                    c.eat(b'[')?;
                    let mut list = Vec::with_capacity(16);
                    if c.peek()? == b']' {
                        c.at += 1;
                    } else {
                        loop {
                            c.eat(b'{')?;
                            let (mut name, mut x, mut y) = (None, None, None);
                            loop {
                                match c.key()? {
                                    b"name" if name.is_none() => name = Some(c.string()?),
                                    b"x" if x.is_none() => x = Some(c.number_or_null()?),
                                    b"y" if y.is_none() => y = Some(c.number_or_null()?),
                                    _ => return None,
                                }
                                if c.eat(b',').is_none() {
                                    break;
                                }
                            }
                            c.eat(b'}')?;
                            list.push(MarkerMsg {
                                name: Cow::Borrowed(name?),
                                x: x?,
                                y: y?,
                            });
                            if c.eat(b',').is_none() {
                                break;
                            }
                        }
                        c.eat(b']')?;
                    }
                    markers = Some(list);
                }
                _ => return None,
            }
            if c.eat(b',').is_none() {
                break;
            }
        }
        c.eat(b'}')?;
        c.ws();
        if c.at != bytes.len() {
            return None;
        }
        Some(MarkerFrameMsg {
            timestamp: stamp?,
            frame: frame?,
            unit: Cow::Borrowed(unit?),
            markers: markers?,
        })
    }
}

fn parse_frame_unit(text: &str) -> Option<Unit> {
    match text {
        "m" => Some(Unit::M),
        "mm" => Some(Unit::Mm),
        "px" => Some(Unit::Px),
        _ => None,
    }
}

/// What the reader does with a record, by opcode, before parsing it.
enum RecordUse {
    /// Parse it with the `mcap` crate and use it.
    Parse,
    /// Only note that the file has indexes.
    Index,
    /// Only note that the file has a summary section.
    Summary,
    /// Not needed (attachments, unknown opcodes): skipped unparsed.
    Skip,
}

/// Records the reader needs are parsed; the rest are skipped unparsed, so the damage they
/// may carry cannot reach a parser (the `mcap` crate's attachment parser slices at
/// `len - 4` unchecked, for one).
fn record_use(opcode: u8) -> RecordUse {
    use mcap::records::op;
    match opcode {
        op::HEADER
        | op::FOOTER
        | op::SCHEMA
        | op::CHANNEL
        | op::MESSAGE
        | op::CHUNK
        | op::METADATA
        | op::DATA_END => RecordUse::Parse,
        op::MESSAGE_INDEX | op::CHUNK_INDEX => RecordUse::Index,
        op::STATISTICS | op::SUMMARY_OFFSET | op::METADATA_INDEX | op::ATTACHMENT_INDEX => {
            RecordUse::Summary
        }
        _ => RecordUse::Skip,
    }
}

/// Reads an MCAP stream of `size_bytes` bytes front to back; `path` names it in errors.
/// See the module documentation for the schemas and the salvage behaviour.
///
/// Every allocation is bounded by what the stream can still hold: a record whose length
/// field is larger than `size_bytes` is damage (the `mcap` crate would allocate and
/// zero that many bytes first), chunks decompress to at most their declared size and at
/// most 1 GiB, and the marker table is refused when it would be far larger than the
/// samples the file holds.
pub fn read_mcap<R: Read>(
    mut input: R,
    size_bytes: u64,
    path: &Path,
    options: &McapReadOptions,
) -> Result<McapExport, IngestError> {
    let mut state = Reader::new(path, options);
    let record_limit = usize::try_from(size_bytes).unwrap_or(usize::MAX);
    let mut reader = LinearReader::new_with_options(
        // Chunks are decompressed and CRC-checked by `Reader::chunk`.
        LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_record_length_limit(record_limit),
    );
    // Offset of the next top-level record: records are opcode (1) + length (8) + body.
    let mut offset = MAGIC_LEN;
    let mut record_no: u64 = 0;
    let mut chunk_no: u64 = 0;
    let mut broke: Option<IngestError> = None;
    while let Some(event) = reader.next_event() {
        let pos = Position { offset };
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let buf = reader.insert(need.max(READ_BLOCK));
                let read = loop {
                    match input.read(buf) {
                        Ok(n) => break n,
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                        Err(source) => {
                            return Err(IngestError::Io {
                                path: path.to_path_buf(),
                                source,
                            });
                        }
                    }
                };
                reader.notify_read(read);
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                record_no += 1;
                offset += 9 + data.len() as u64;
                if !state.wants_parse(opcode) {
                    continue;
                }
                let result = match mcap::parse_record(opcode, data) {
                    Ok(Record::Chunk { header, data }) => {
                        chunk_no += 1;
                        state.info.chunks = chunk_no;
                        state.chunk(header, &data, pos, chunk_no)
                    }
                    Ok(record) => state.record(record, pos),
                    Err(e) => Err(state.broken(
                        pos,
                        format!("record {record_no} (opcode {opcode:#04x})"),
                        e.to_string(),
                    )),
                };
                if let Err(e) = result {
                    broke = Some(e);
                    break;
                }
            }
            Err(e) => {
                let message = match e {
                    mcap::McapError::UnexpectedEof => {
                        "the file ends in the middle of a record (truncated?)".to_owned()
                    }
                    mcap::McapError::BadMagic => {
                        "bad magic bytes; expected an MCAP file starting with \\x89MCAP0\\r\\n"
                            .to_owned()
                    }
                    mcap::McapError::RecordTooLarge { opcode, len } => format!(
                        "the length field of a record (opcode {opcode:#04x}) says {len} bytes, \
                         but the whole file has {size_bytes}; expected a length within the file"
                    ),
                    mcap::McapError::ChunkTooLarge(len) => format!(
                        "the length field of a chunk says {len} bytes, but the whole file has \
                         {size_bytes}; expected a length within the file"
                    ),
                    other => other.to_string(),
                };
                let at = if offset == MAGIC_LEN && record_no == 0 {
                    Position { offset: 0 }
                } else {
                    pos
                };
                broke = Some(state.broken(at, format!("record {}", record_no + 1), message));
                break;
            }
        }
    }
    if let Some(err) = broke {
        // A bad message (schema violation) is the content's fault, not damage: never salvage.
        let salvageable = matches!(err, IngestError::McapBroken { .. });
        if !(options.salvage && salvageable) || state.marker_messages == 0 {
            return Err(err);
        }
        state.info.salvaged = Some(match &err {
            IngestError::McapBroken {
                offset,
                what,
                message,
                messages_read,
                ..
            } => format!(
                "the file broke at byte offset {offset} ({what}: {message}); the \
                 {messages_read} marker message(s) before it are kept"
            ),
            other => other.to_string(),
        });
        tracing::warn!("{}: salvaged after damage: {err}", path.display());
    }
    state.finish()
}

// ------------------------------------------------------------------------------------------
// Metadata records
// ------------------------------------------------------------------------------------------

/// The trial record as TOML text: `key = value` per entry, values that are not TOML taken
/// as strings. Checked here so that an error names the record, not a temporary file.
pub fn record_to_toml(
    record: &BTreeMap<String, String>,
    path: &Path,
) -> Result<String, IngestError> {
    let mut text = String::new();
    for (key, value) in record {
        let valid_key = !key.is_empty()
            && key.split('.').all(|part| {
                !part.is_empty()
                    && part
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            });
        if !valid_key {
            return Err(IngestError::McapTrialRecord {
                path: path.to_path_buf(),
                message: format!(
                    "key `{key}` is not a trial.toml key; expected dotted names such as \
                     `robot.n_actuators`"
                ),
            });
        }
        let line = format!("{key} = {value}\n");
        if toml::from_str::<toml::Table>(&line).is_ok() {
            text.push_str(&line);
        } else {
            let quoted = toml::Value::String(value.clone()).to_string();
            text.push_str(&format!("{key} = {quoted}\n"));
        }
    }
    toml::from_str::<toml::Table>(&text).map_err(|e| IngestError::McapTrialRecord {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    Ok(text)
}

/// Flattens a TOML table into the record form: dotted keys, TOML value text.
pub fn toml_to_record(table: &toml::Table) -> BTreeMap<String, String> {
    fn walk(prefix: &str, table: &toml::Table, out: &mut BTreeMap<String, String>) {
        for (k, v) in table {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(t) => walk(&key, t, out),
                other => {
                    out.insert(key, other.to_string());
                }
            }
        }
    }
    let mut out = BTreeMap::new();
    walk("", table, &mut out);
    out
}

fn metadata_from_record(record: &BTreeMap<String, String>) -> Metadata {
    let mut titles: BTreeMap<usize, String> = BTreeMap::new();
    let mut pairs: BTreeMap<usize, (String, String)> = BTreeMap::new();
    for (k, v) in record {
        let mut parts = k.split('.');
        match (parts.next(), parts.next(), parts.next()) {
            (Some("title"), Some(n), None) => {
                if let Ok(n) = n.parse() {
                    titles.insert(n, v.clone());
                }
            }
            (Some("pair"), Some(n), Some(which)) => {
                if let Ok(n) = n.parse::<usize>() {
                    let e = pairs.entry(n).or_default();
                    if which == "key" {
                        e.0 = v.clone();
                    } else if which == "value" {
                        e.1 = v.clone();
                    }
                }
            }
            _ => {}
        }
    }
    Metadata {
        title: titles.into_values().collect(),
        pairs: pairs.into_values().collect(),
    }
}

fn metadata_to_record(meta: &Metadata) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for (i, t) in meta.title.iter().enumerate() {
        out.insert(format!("title.{i:04}"), t.clone());
    }
    for (i, (k, v)) in meta.pairs.iter().enumerate() {
        out.insert(format!("pair.{i:04}.key"), k.clone());
        out.insert(format!("pair.{i:04}.value"), v.clone());
    }
    out
}

// ------------------------------------------------------------------------------------------
// Writer
// ------------------------------------------------------------------------------------------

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
    let err = |message: String| IngestError::McapWrite {
        path: path.to_path_buf(),
        message,
    };
    let n = table.n_rows();
    let units: BTreeSet<Option<Unit>> = table.points.iter().map(|p| p.unit).collect();
    if units.contains(&None) {
        return Err(err(
            "some points have no unit; peristalsis.MarkerFrame needs m, mm or px".into(),
        ));
    }
    let units: BTreeSet<Unit> = units.into_iter().flatten().collect();
    if units.contains(&Unit::Px) && units.len() > 1 {
        return Err(err(
            "the points mix pixels with length units; one MarkerFrame unit cannot hold both".into(),
        ));
    }
    // One unit for every frame: the shared one, else metres.
    let (unit, scale_of): (Unit, Box<dyn Fn(Option<Unit>) -> f64>) = match units.len() {
        0 | 1 => match units.iter().next().copied().unwrap_or(Unit::M) {
            Unit::Cm => (Unit::Mm, Box::new(|_| 10.0)),
            u => (u, Box::new(|_| 1.0)),
        },
        _ => (
            Unit::M,
            Box::new(|u: Option<Unit>| u.and_then(Unit::metres_per_unit).unwrap_or(1.0)),
        ),
    };
    let time_s: Vec<f64> = match (&table.time, &table.frame) {
        (Some(t), _) => t.seconds(),
        (None, Some(frames)) => {
            let rate = frame_rate_hz
                .or_else(|| table.dialect.metadata.frame_rate_hz())
                .ok_or_else(|| {
                    err("the export has neither a time column nor a frame rate".into())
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
                    err("the export has neither a time column nor a frame rate".into())
                })?;
            (0..n).map(|i| i as f64 / rate).collect()
        }
    };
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
    let mut writer =
        mcap::Writer::with_options(output, mcap_options).map_err(|e| err(e.to_string()))?;
    let schema = writer
        .add_schema(
            MARKER_FRAME_SCHEMA,
            "jsonschema",
            MARKER_FRAME_JSON_SCHEMA.as_bytes(),
        )
        .map_err(|e| err(e.to_string()))?;
    let channel = writer
        .add_channel(schema, MARKER_TOPIC, "json", &BTreeMap::new())
        .map_err(|e| err(e.to_string()))?;
    if let Some(record) = trial_record {
        writer
            .write_metadata(&mcap::records::Metadata {
                name: TRIAL_RECORD.into(),
                metadata: record.clone(),
            })
            .map_err(|e| err(e.to_string()))?;
    }
    let header_block = metadata_to_record(&table.dialect.metadata);
    if !header_block.is_empty() {
        writer
            .write_metadata(&mcap::records::Metadata {
                name: WINANALYZE_RECORD.into(),
                metadata: header_block,
            })
            .map_err(|e| err(e.to_string()))?;
    }
    let scales: Vec<f64> = table.points.iter().map(|p| scale_of(p.unit)).collect();
    let mut body = String::with_capacity(64 + 64 * table.points.len());
    for row in 0..n {
        let t = time_s.get(row).copied().unwrap_or(f64::NAN);
        if !(t.is_finite() && t >= 0.0) {
            return Err(err(format!(
                "row {} has time {t} s; MCAP timestamps must be finite and not negative",
                row + 1
            )));
        }
        let ns = (t * 1e9).round() as u64;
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
        for (p, scale) in table.points.iter().zip(&scales) {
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
            .map_err(|e| err(e.to_string()))?;
    }
    writer.finish().map_err(|e| err(e.to_string()))?;
    Ok(writer.into_inner())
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
    let mut file = write_mcap(file, path, table, trial_record, frame_rate_hz, options)?;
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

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
