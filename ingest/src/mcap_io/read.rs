//! The streaming reader: the walk over the file's records and the reader's state.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::Read;
use std::path::Path;

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::chunk::ZstdDecoder;
use super::{ChannelReport, MarkerSchema, McapExport, McapInfo, McapReadOptions};
use crate::error::IngestError;
use crate::winanalyze::Unit;

const MAGIC_LEN: u64 = 8;
const READ_BLOCK: usize = 256 * 1024;

#[derive(Debug)]
pub(super) struct ChannelState {
    pub(super) report: ChannelReport,
    pub(super) kind: Option<MarkerSchema>,
    pub(super) metadata: BTreeMap<String, String>,
}

/// One decoded frame: timestamp, frame number and markers as (name id, x, y) in `marks`.
#[derive(Debug, Clone, Copy)]
pub(super) struct FrameRow {
    pub(super) ns: u64,
    pub(super) frame: Option<u32>,
    pub(super) first_mark: usize,
    pub(super) n_marks: usize,
    /// Which channel / message it came from, for error messages.
    pub(super) channel: u16,
    pub(super) index: u64,
}

#[derive(Debug, Default)]
pub(super) struct Frames {
    pub(super) rows: Vec<FrameRow>,
    pub(super) marks: Vec<(u32, Option<f64>, Option<f64>)>,
    pub(super) unit: Option<Unit>,
}

#[derive(Debug)]
pub(super) struct Reader<'p> {
    pub(super) path: &'p Path,
    pub(super) options: &'p McapReadOptions,
    pub(super) schemas: HashMap<u16, (String, String)>,
    pub(super) channels: BTreeMap<u16, ChannelState>,
    pub(super) names: Vec<String>,
    pub(super) name_ids: HashMap<String, u32>,
    /// Per marker schema: decoded frames (Point3InFrame keeps one `Frames` per channel).
    pub(super) marker_frames: Frames,
    pub(super) point3: BTreeMap<u16, Frames>,
    pub(super) annotations: BTreeMap<u16, Frames>,
    pub(super) metadata: BTreeMap<String, BTreeMap<String, String>>,
    pub(super) metadata_order: Vec<String>,
    pub(super) info: McapInfo,
    pub(super) marker_messages: u64,
    pub(super) compressions: BTreeSet<String>,
    pub(super) in_summary: bool,
    /// Decompressed records of the current chunk, reused across chunks.
    pub(super) chunk_buffer: Vec<u8>,
    /// Signal topics to read, and their samples so far.
    pub(super) signal_topics: BTreeSet<String>,
    pub(super) signals: BTreeMap<String, super::signals::SignalSamples>,
    pub(super) zstd: Option<ZstdDecoder>,
}

/// Where a record sits, for errors.
#[derive(Debug, Clone, Copy)]
pub(super) struct Position {
    pub(super) offset: u64,
}

impl<'p> Reader<'p> {
    /// An empty state for reading `path`.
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
            signal_topics: options.signal_topics.iter().cloned().collect(),
            signals: BTreeMap::new(),
        }
    }

    /// The number of marker `name`, numbered in order of first appearance.
    pub(super) fn name_id(&mut self, name: &str) -> u32 {
        if let Some(&id) = self.name_ids.get(name) {
            return id;
        }
        let id = u32::try_from(self.names.len()).unwrap_or(u32::MAX);
        self.names.push(name.to_owned());
        self.name_ids.insert(name.to_owned(), id);
        id
    }

    /// The error of a damaged record at `pos`, with the marker messages read so far.
    pub(super) fn broken(&self, pos: Position, what: String, message: String) -> IngestError {
        IngestError::McapBroken {
            path: self.path.to_path_buf(),
            offset: pos.offset,
            what,
            message,
            messages_read: self.marker_messages,
        }
    }

    /// Uses one parsed record: header, schema, channel, message, metadata; notes the
    /// summary and index records.
    pub(super) fn record(&mut self, record: Record<'_>, pos: Position) -> Result<(), IngestError> {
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
            Record::Channel(c) => self.add_channel(c),
            Record::Message { header, data } if !self.in_summary => {
                self.message(&header, &data, pos)?;
            }
            Record::Metadata(m) => {
                if m.name == super::TRIAL_RECORD {
                    // The file's own record may name signal topics (a self-contained trial).
                    self.signal_topics
                        .extend(super::signals::record_topics(&m.metadata));
                }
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
            Record::Footer(f) if f.summary_start != 0 => self.info.has_summary = true,
            _ => {}
        }
        Ok(())
    }

    /// Registers a channel (the first record of an id wins) with its marker schema, or
    /// why it is skipped: no schema, not a marker schema, not JSON.
    fn add_channel(&mut self, c: mcap::records::Channel) {
        if self.channels.contains_key(&c.id) {
            return;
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

    /// Whether a record with `opcode` is to be parsed; a record that is not is only
    /// noted (indexes, summary records) or skipped ([`record_use`]).
    pub(super) fn wants_parse(&mut self, opcode: u8) -> bool {
        match record_use(opcode) {
            RecordUse::Parse => return true,
            RecordUse::Index => self.info.indexed = true,
            RecordUse::Summary => self.info.has_summary = true,
            RecordUse::Skip => {}
        }
        false
    }

    /// Parses a top-level record the reader needs and uses it; a chunk is read with its
    /// records ([`Reader::chunk`]).
    #[inline]
    fn top_level_record(
        &mut self,
        opcode: u8,
        data: &[u8],
        pos: Position,
        record_no: u64,
        chunk_no: &mut u64,
    ) -> Result<(), IngestError> {
        if !self.wants_parse(opcode) {
            return Ok(());
        }
        match mcap::parse_record(opcode, data) {
            Ok(Record::Chunk { header, data }) => {
                *chunk_no += 1;
                self.info.chunks = *chunk_no;
                self.chunk(header, &data, pos, *chunk_no)
            }
            Ok(record) => self.record(record, pos),
            Err(e) => Err(self.broken(
                pos,
                format!("record {record_no} (opcode {opcode:#04x})"),
                e.to_string(),
            )),
        }
    }

    /// The error for damage the `mcap` reader found in the record after `record_no`
    /// (at byte 0 when the file does not even start like an MCAP).
    fn stream_error(
        &self,
        e: mcap::McapError,
        size_bytes: u64,
        pos: Position,
        record_no: u64,
    ) -> IngestError {
        let message = match e {
            mcap::McapError::UnexpectedEof => {
                "the file ends in the middle of a record (truncated?)".to_owned()
            }
            mcap::McapError::BadMagic => {
                "bad magic bytes; expected an MCAP file starting with \\x89MCAP0\\r\\n".to_owned()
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
        let at = if pos.offset == MAGIC_LEN && record_no == 0 {
            Position { offset: 0 }
        } else {
            pos
        };
        self.broken(at, format!("record {}", record_no + 1), message)
    }

    /// After the walk stopped at `err`: keeps what was read (noting where the file broke)
    /// when salvaging damage after at least one marker message, else fails with `err`.
    fn salvage(&mut self, err: IngestError) -> Result<(), IngestError> {
        // A bad message (schema violation) is the content's fault, not damage: never salvage.
        let salvageable = matches!(err, IngestError::McapBroken { .. });
        if !(self.options.salvage && salvageable) || self.marker_messages == 0 {
            return Err(err);
        }
        self.info.salvaged = Some(match &err {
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
        tracing::warn!("{}: salvaged after damage: {err}", self.path.display());
        Ok(())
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
                let read = read_block(&mut input, buf, path)?;
                reader.notify_read(read);
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                record_no += 1;
                offset += 9 + data.len() as u64;
                if let Err(e) = state.top_level_record(opcode, data, pos, record_no, &mut chunk_no)
                {
                    broke = Some(e);
                    break;
                }
            }
            Err(e) => {
                broke = Some(state.stream_error(e, size_bytes, pos, record_no));
                break;
            }
        }
    }
    if let Some(err) = broke {
        state.salvage(err)?;
    }
    state.finish()
}

/// Reads the next block of `input` into `buf`, retrying when interrupted; the bytes read.
#[inline]
fn read_block<R: Read>(input: &mut R, buf: &mut [u8], path: &Path) -> Result<usize, IngestError> {
    loop {
        match input.read(buf) {
            Ok(n) => return Ok(n),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(source) => {
                return Err(IngestError::Io {
                    path: path.to_path_buf(),
                    source,
                });
            }
        }
    }
}
