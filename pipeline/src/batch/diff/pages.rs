//! The page headers of a Parquet file checked against its footer, before polars decodes
//! the pages.
//!
//! polars trusts a page header's counts: a negative `num_values` becomes a 2^64-bit
//! allocation and the process aborts (found by the mutation test in tests/it/diff.rs), which
//! no `catch_unwind` can stop. So every page of every column chunk is walked here first, its
//! header read with a small bounded Thrift compact-protocol reader, and each count and size
//! checked against what the row group and the file can hold.

use std::ops::Range;

use polars::prelude::FileMetadataRef;

/// Largest decoded page accepted.
const MAX_PAGE_BYTES: i64 = 256 << 20;
/// Deepest Thrift nesting and most Thrift values read in one page header (statistics are
/// the only nested part of a header: a few structs and two values).
const MAX_DEPTH: usize = 16;
const MAX_VALUES: usize = 4096;

/// Checks every page header of every column chunk of `bytes` (the whole file) against the
/// row counts of `metadata`, its footer. The error says what is wrong and where.
pub fn check_pages(bytes: &[u8], metadata: &FileMetadataRef) -> Result<(), String> {
    // The pages end where the footer (its length and the magic) begins.
    let data_end = bytes.len().saturating_sub(8) as u64;
    let mut total_rows: u64 = 0;
    for (g, group) in metadata.row_groups.iter().enumerate() {
        let rows = group.num_rows() as u64;
        total_rows = total_rows.saturating_add(rows);
        for (c, chunk) in group.parquet_columns().iter().enumerate() {
            let at = |m: String| format!("row group {g}, column {c}: {m}");
            if chunk.descriptor().descriptor.max_rep_level != 0 {
                return Err(at(
                    "a nested (repeated) column; a summary has flat columns".into()
                ));
            }
            if u64::try_from(chunk.num_values()).ok() != Some(rows) {
                return Err(at(format!(
                    "{} values in a row group of {rows} rows",
                    chunk.num_values()
                )));
            }
            let range = chunk_range(
                chunk.dictionary_page_offset(),
                chunk.data_page_offset(),
                chunk.compressed_size(),
                data_end,
            )
            .map_err(at)?;
            walk_chunk(bytes, range, rows).map_err(at)?;
        }
    }
    if total_rows != metadata.num_rows as u64 {
        return Err(format!(
            "the row groups hold {total_rows} rows, the footer says {}",
            metadata.num_rows
        ));
    }
    Ok(())
}

/// The byte range of a column chunk, inside the file's data.
fn chunk_range(
    dictionary_offset: Option<i64>,
    data_offset: i64,
    compressed_size: i64,
    data_end: u64,
) -> Result<Range<usize>, String> {
    let start = dictionary_offset.unwrap_or(data_offset);
    let end = start.checked_add(compressed_size);
    match (u64::try_from(start), end.map(u64::try_from)) {
        (Ok(s), Some(Ok(e))) if s >= 4 && s <= e && e <= data_end => Ok(s as usize..e as usize),
        _ => Err(format!(
            "its pages at bytes {start}..{} lie outside the file's {data_end} bytes of data",
            end.map_or_else(|| "overflow".to_string(), |e| e.to_string())
        )),
    }
}

/// Walks the pages of one column chunk (its dictionary page first, if any): each header,
/// then its data, until the row group's values are all there, which is where polars stops
/// reading too.
fn walk_chunk(bytes: &[u8], range: Range<usize>, rows: u64) -> Result<(), String> {
    let mut pos = range.start;
    let mut seen: u64 = 0;
    let mut page = 0usize;
    while seen < rows {
        if pos >= range.end {
            return Err(format!("the pages hold {seen} of the {rows} values"));
        }
        let at = |m: String| format!("page {page} (byte {pos}): {m}");
        let mut reader = Thrift::new(&bytes[pos..range.end]);
        let header = PageHeader::read(&mut reader).map_err(at)?;
        if !(0..=MAX_PAGE_BYTES).contains(&header.uncompressed_size) {
            return Err(at(format!(
                "decoded size {} bytes",
                header.uncompressed_size
            )));
        }
        let end = usize::try_from(header.compressed_size)
            .ok()
            .and_then(|n| (pos + reader.pos).checked_add(n))
            .filter(|&end| end <= range.end)
            .ok_or_else(|| {
                at(format!(
                    "{} bytes of data past the column's end",
                    header.compressed_size
                ))
            })?;
        match header.kind {
            DATA_PAGE | DATA_PAGE_V2 => {
                let left = rows - seen;
                let n = u64::try_from(header.num_values)
                    .ok()
                    .filter(|&n| n <= left)
                    .ok_or_else(|| {
                        at(format!(
                            "{} values where {left} are left",
                            header.num_values
                        ))
                    })?;
                if header.kind == DATA_PAGE_V2 {
                    header.check_v2(n, end - pos - reader.pos).map_err(at)?;
                }
                seen += n;
            }
            DICTIONARY_PAGE => {
                if u64::try_from(header.num_values).map_or(true, |n| n > rows) {
                    return Err(at(format!(
                        "a dictionary of {} values for {rows} rows",
                        header.num_values
                    )));
                }
            }
            INDEX_PAGE => {}
            other => return Err(at(format!("unknown page type {other}"))),
        }
        pos = end;
        page += 1;
    }
    Ok(())
}

const DATA_PAGE: i64 = 0;
const INDEX_PAGE: i64 = 1;
const DICTIONARY_PAGE: i64 = 2;
const DATA_PAGE_V2: i64 = 3;

/// What is checked of a `PageHeader` (parquet.thrift).
#[derive(Debug, Default)]
struct PageHeader {
    kind: i64,
    uncompressed_size: i64,
    compressed_size: i64,
    num_values: i64,
    /// V2 only: nulls, rows, and the byte lengths of the levels.
    num_nulls: i64,
    num_rows: i64,
    levels_bytes: [i64; 2],
}

impl PageHeader {
    fn read(r: &mut Thrift<'_>) -> Result<Self, String> {
        let mut h = PageHeader {
            kind: -1,
            uncompressed_size: -1,
            compressed_size: -1,
            num_values: -1,
            ..PageHeader::default()
        };
        let mut seen_sub = false;
        r.read_struct(0, &mut |r, id, kind| {
            match (id, kind) {
                (1, I32) => h.kind = r.varint_signed()?,
                (2, I32) => h.uncompressed_size = r.varint_signed()?,
                (3, I32) => h.compressed_size = r.varint_signed()?,
                // data_page_header, dictionary_page_header, data_page_header_v2: field 1
                // is num_values in all three.
                (5 | 7 | 8, STRUCT) => {
                    seen_sub = true;
                    let v2 = id == 8;
                    r.read_struct(1, &mut |r, id, kind| {
                        match (id, kind) {
                            (1, I32) => h.num_values = r.varint_signed()?,
                            (2, I32) if v2 => h.num_nulls = r.varint_signed()?,
                            (3, I32) if v2 => h.num_rows = r.varint_signed()?,
                            (5, I32) if v2 => h.levels_bytes[0] = r.varint_signed()?,
                            (6, I32) if v2 => h.levels_bytes[1] = r.varint_signed()?,
                            _ => r.skip(kind, 2)?,
                        }
                        Ok(())
                    })?;
                }
                _ => r.skip(kind, 1)?,
            }
            Ok(())
        })?;
        if h.kind < 0 || h.compressed_size < 0 || h.uncompressed_size < 0 {
            return Err("a page header without its type or sizes".into());
        }
        if h.kind != INDEX_PAGE && !seen_sub {
            return Err(format!("a page of type {} without its own header", h.kind));
        }
        Ok(h)
    }

    /// The counts of a V2 data page of `values` values and `data` bytes.
    fn check_v2(&self, values: u64, data: usize) -> Result<(), String> {
        let nulls_ok = u64::try_from(self.num_nulls).is_ok_and(|n| n <= values);
        let rows_ok = u64::try_from(self.num_rows).is_ok_and(|n| n <= values);
        let levels = self.levels_bytes[0].checked_add(self.levels_bytes[1]);
        let levels_ok = self.levels_bytes.iter().all(|&b| b >= 0)
            && levels
                .and_then(|l| usize::try_from(l).ok())
                .is_some_and(|l| l <= data);
        if nulls_ok && rows_ok && levels_ok {
            Ok(())
        } else {
            Err(format!(
                "a V2 page of {values} values claims {} nulls, {} rows and {:?} level bytes in {data} bytes",
                self.num_nulls, self.num_rows, self.levels_bytes
            ))
        }
    }
}

const BOOL_TRUE: u8 = 1;
const BOOL_FALSE: u8 = 2;
const BYTE: u8 = 3;
const I16: u8 = 4;
const I32: u8 = 5;
const I64: u8 = 6;
const DOUBLE: u8 = 7;
const BINARY: u8 = 8;
const LIST: u8 = 9;
const SET: u8 = 10;
const MAP: u8 = 11;
const STRUCT: u8 = 12;

/// A bounded reader of the Thrift compact protocol over a byte slice.
struct Thrift<'a> {
    bytes: &'a [u8],
    pos: usize,
    values: usize,
}

impl<'a> Thrift<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        Self {
            bytes,
            pos: 0,
            values: 0,
        }
    }

    fn byte(&mut self) -> Result<u8, String> {
        let b = *self
            .bytes
            .get(self.pos)
            .ok_or("the page header runs past the column's end")?;
        self.pos += 1;
        Ok(b)
    }

    fn take(&mut self, n: usize) -> Result<(), String> {
        match self.pos.checked_add(n) {
            Some(end) if end <= self.bytes.len() => {
                self.pos = end;
                Ok(())
            }
            _ => Err("the page header runs past the column's end".into()),
        }
    }

    /// An unsigned LEB128 varint of at most 10 bytes.
    fn varint(&mut self) -> Result<u64, String> {
        let mut value: u64 = 0;
        for shift in (0..70).step_by(7) {
            let b = self.byte()?;
            value |= u64::from(b & 0x7f).checked_shl(shift).unwrap_or(0);
            if b & 0x80 == 0 {
                return Ok(value);
            }
        }
        Err("a varint longer than 10 bytes in a page header".into())
    }

    /// A zigzag-encoded signed varint.
    fn varint_signed(&mut self) -> Result<i64, String> {
        let v = self.varint()?;
        Ok((v >> 1) as i64 ^ -((v & 1) as i64))
    }

    fn count_value(&mut self) -> Result<(), String> {
        self.values += 1;
        if self.values > MAX_VALUES {
            return Err(format!("a page header of more than {MAX_VALUES} values"));
        }
        Ok(())
    }

    /// Reads a struct, calling `field` with the reader, the id and the type of each field
    /// (`field` reads or skips the value).
    fn read_struct(
        &mut self,
        depth: usize,
        field: &mut dyn FnMut(&mut Self, i64, u8) -> Result<(), String>,
    ) -> Result<(), String> {
        if depth > MAX_DEPTH {
            return Err("a page header nested too deeply".into());
        }
        let mut last_id: i64 = 0;
        loop {
            let b = self.byte()?;
            if b == 0 {
                return Ok(());
            }
            self.count_value()?;
            let kind = b & 0x0f;
            let delta = i64::from(b >> 4);
            let id = if delta == 0 {
                self.varint_signed()?
            } else {
                last_id + delta
            };
            last_id = id;
            field(self, id, kind)?;
        }
    }

    /// Skips a value of type `kind`.
    fn skip(&mut self, kind: u8, depth: usize) -> Result<(), String> {
        if depth > MAX_DEPTH {
            return Err("a page header nested too deeply".into());
        }
        match kind {
            BOOL_TRUE | BOOL_FALSE => Ok(()),
            BYTE => self.take(1),
            I16 | I32 | I64 => self.varint().map(|_| ()),
            DOUBLE => self.take(8),
            BINARY => {
                let n = self.varint()?;
                self.take(usize::try_from(n).map_err(|_| "a binary longer than the file")?)
            }
            LIST | SET => {
                let b = self.byte()?;
                let size = match b >> 4 {
                    15 => self.varint()?,
                    n => u64::from(n),
                };
                let elem = b & 0x0f;
                for _ in 0..size {
                    self.count_value()?;
                    // Booleans in a list are one byte each.
                    if matches!(elem, BOOL_TRUE | BOOL_FALSE) {
                        self.take(1)?;
                    } else {
                        self.skip(elem, depth + 1)?;
                    }
                }
                Ok(())
            }
            MAP => {
                let size = self.varint()?;
                if size == 0 {
                    return Ok(());
                }
                let types = self.byte()?;
                for _ in 0..size {
                    self.count_value()?;
                    for kind in [types >> 4, types & 0x0f] {
                        if matches!(kind, BOOL_TRUE | BOOL_FALSE) {
                            self.take(1)?;
                        } else {
                            self.skip(kind, depth + 1)?;
                        }
                    }
                }
                Ok(())
            }
            STRUCT => self.read_struct(depth + 1, &mut |r, _, kind| r.skip(kind, depth + 2)),
            other => Err(format!("unknown Thrift type {other} in a page header")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A V1 data page header: type 0, sizes, and data_page_header { num_values, encodings }.
    fn data_page(num_values: i64, compressed: i64) -> Vec<u8> {
        let zigzag = |v: i64| ((v << 1) ^ (v >> 63)) as u64;
        let varint = |mut v: u64, out: &mut Vec<u8>| loop {
            let b = (v & 0x7f) as u8;
            v >>= 7;
            if v == 0 {
                out.push(b);
                break;
            }
            out.push(b | 0x80);
        };
        let mut out = Vec::new();
        for (delta, value) in [(1u8, 0i64), (1, compressed), (1, compressed)] {
            out.push((delta << 4) | I32);
            varint(zigzag(value), &mut out);
        }
        out.push((2 << 4) | STRUCT); // field 5
        out.push((1 << 4) | I32);
        varint(zigzag(num_values), &mut out);
        out.push((1 << 4) | I32); // encoding
        varint(zigzag(0), &mut out);
        out.push(0);
        out.push(0);
        out
    }

    #[test]
    fn reads_a_page_header() {
        let bytes = data_page(3, 24);
        let h = PageHeader::read(&mut Thrift::new(&bytes)).expect("header");
        assert_eq!((h.kind, h.compressed_size, h.num_values), (0, 24, 3));
    }

    #[test]
    fn a_negative_count_is_refused() {
        let mut bytes = data_page(-5, 0);
        let len = bytes.len();
        bytes.extend([0; 8]);
        let e = walk_chunk(&bytes, 0..len, 3).expect_err("negative");
        assert!(e.contains("-5 values where 3 are left"), "{e}");
        let mut bytes = data_page(4, 0);
        let len = bytes.len();
        bytes.extend([0; 8]);
        assert!(walk_chunk(&bytes, 0..len, 3).is_err());
    }

    #[test]
    fn truncated_and_deep_headers_are_errors_not_panics() {
        let bytes = data_page(3, 0);
        for n in 0..bytes.len() {
            assert!(
                PageHeader::read(&mut Thrift::new(&bytes[..n])).is_err(),
                "{n}"
            );
        }
        // A struct in a struct in ...: refused at MAX_DEPTH.
        let deep = vec![(1 << 4) | STRUCT; 1000];
        assert!(PageHeader::read(&mut Thrift::new(&deep)).is_err());
        // A list claiming 2^60 elements ends at MAX_VALUES or the end of the bytes.
        let mut list = vec![(4 << 4) | LIST, 0xf0 | I32];
        list.extend([0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x0f]);
        assert!(PageHeader::read(&mut Thrift::new(&list)).is_err());
    }
}
