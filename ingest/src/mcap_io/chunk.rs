//! Chunk records: decompression into a reused buffer, size and CRC checks, and the
//! records inside.

use std::io::Read;

use super::read::{Position, Reader};
use crate::error::IngestError;

/// Largest chunk the reader decompresses (a corrupt size field must not allocate the moon).
const MAX_CHUNK_BYTES: usize = 1 << 30;
/// Largest decompressed chunk reserved before decoding.
const RESERVE_LIMIT: usize = 64 << 20;

/// A reusable zstd context (the crate's type has no `Debug`).
pub(super) struct ZstdDecoder(zstd::bulk::Decompressor<'static>);

impl std::fmt::Debug for ZstdDecoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ZstdDecoder")
    }
}

impl Reader<'_> {
    /// Reads the records inside one chunk: decompressed into a reused buffer, CRC checked,
    /// then parsed in place (the `mcap` crate's chunk reader copies every record).
    pub(super) fn chunk(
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

    /// Parses and uses the records of a chunk's decompressed `body`, after checking its
    /// size and CRC against the chunk header.
    fn chunk_records(
        &mut self,
        body: &[u8],
        header: &mcap::records::ChunkHeader,
        pos: Position,
        chunk_no: u64,
    ) -> Result<(), IngestError> {
        self.check_chunk_body(body, header, pos, chunk_no)?;
        let mut at = 0usize;
        let mut k = 0u64;
        while at < body.len() {
            k += 1;
            let Some((opcode, data, end)) = record_at(body, at) else {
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

    /// Checks the decompressed records against the chunk header: as many bytes as it
    /// declares and, when it has one, the same CRC.
    fn check_chunk_body(
        &self,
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
        Ok(())
    }
}

/// The record at byte `at` of a chunk's records: opcode, body and the offset after it;
/// `None` when the records end inside it.
#[inline]
fn record_at(body: &[u8], at: usize) -> Option<(u8, &[u8], usize)> {
    body.get(at)
        .copied()
        .zip(body.get(at + 1..at + 9))
        .and_then(|(op, len)| {
            let len = usize::try_from(u64::from_le_bytes(len.try_into().ok()?)).ok()?;
            let end = (at + 9).checked_add(len)?;
            Some((op, body.get(at + 9..end)?, end))
        })
}
