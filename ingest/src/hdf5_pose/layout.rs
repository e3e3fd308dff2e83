//! The PyTables record layout of a DeepLabCut table: where the `index` and
//! `values_block_<k>` fields sit in a record, and reading frame numbers and value
//! columns out of the raw records.

use hdf5_pure::{CompoundMember, Dataset, Datatype, DatatypeByteOrder};

use super::common::{Cx, type_name};
use crate::error::IngestError;

/// A float column block of the table (`values_block_<k>`): where it sits in a record.
#[derive(Debug)]
pub(super) struct Block {
    pub(super) name: String,
    offset: usize,
    /// Columns in the block.
    pub(super) count: usize,
    /// 4 or 8.
    width: usize,
    big_endian: bool,
}

/// The integer `index` field.
#[derive(Debug)]
pub(super) struct IndexField {
    offset: usize,
    width: usize,
    signed: bool,
    big_endian: bool,
}

/// The record size, the `index` field and the `values_block_<k>` fields (in k order) of
/// the table's compound type, each checked to lie inside the record.
pub(super) fn record_layout(
    cx: &Cx<'_>,
    table: &Dataset,
    object: &str,
) -> Result<(usize, IndexField, Vec<Block>), IngestError> {
    let Datatype::Compound { size, members } = table.datatype().map_err(|e| cx.h5(object, e))?
    else {
        return Err(cx.err(
            object,
            "not a compound (records) dataset; expected a PyTables table",
        ));
    };
    let record = size as usize;
    let mut index = None;
    let mut blocks: Vec<(u64, Block)> = Vec::new();
    for m in &members {
        if m.name == "index" {
            index = Some(index_field(cx, object, record, m)?);
        } else if let Some(k) = m.name.strip_prefix("values_block_") {
            blocks.push(value_block(cx, object, record, m, k)?);
        }
        // Other fields (data_columns of other dtypes) hold no coordinates.
    }
    let index = index.ok_or_else(|| {
        cx.err(
            object,
            "no field `index`; expected a pandas table with a frame index",
        )
    })?;
    if blocks.is_empty() {
        return Err(cx.err(
            object,
            "no field `values_block_0`; expected the coordinate columns",
        ));
    }
    blocks.sort_by_key(|(k, _)| *k);
    Ok((record, index, blocks.into_iter().map(|(_, b)| b).collect()))
}

/// The `index` field `m`: an integer of 1 to 8 bytes (anything else, such as image
/// names, is not a pose estimate).
fn index_field(
    cx: &Cx<'_>,
    object: &str,
    record: usize,
    m: &CompoundMember,
) -> Result<IndexField, IngestError> {
    let Datatype::FixedPoint {
        size,
        byte_order,
        layout,
    } = &m.datatype
    else {
        return Err(cx.err(
            object,
            format!(
                "field `index` is {}; expected integer frame numbers (a labelled-data \
                 file indexed by image names is not a pose estimate: read its CSV \
                 twin `CollectedData_<scorer>.csv`, which holds the same labels)",
                type_name(&m.datatype)
            ),
        ));
    };
    let width = *size as usize;
    if !(1..=8).contains(&width) {
        return Err(cx.err(
            object,
            format!("field `index` is {width} bytes; expected 1 to 8"),
        ));
    }
    Ok(IndexField {
        offset: inside(cx, object, record, "index", m.byte_offset, width)?,
        width,
        signed: layout.signed,
        big_endian: is_big_endian(byte_order),
    })
}

/// The `values_block_<k>` field `m` (`k` the text after the prefix): its number and
/// block, an array of 4- or 8-byte floats (or a single float).
fn value_block(
    cx: &Cx<'_>,
    object: &str,
    record: usize,
    m: &CompoundMember,
    k: &str,
) -> Result<(u64, Block), IngestError> {
    let k: u64 = k.parse().map_err(|_| {
        cx.err(
            object,
            format!("field `{}`: expected values_block_<number>", m.name),
        )
    })?;
    let (base, count) = match &m.datatype {
        Datatype::Array {
            base_type,
            dimensions,
        } => (
            base_type.as_ref(),
            dimensions
                .iter()
                .try_fold(1usize, |a, &d| a.checked_mul(d as usize)),
        ),
        other => (other, Some(1)),
    };
    let (
        Datatype::FloatingPoint {
            size, byte_order, ..
        },
        Some(count),
    ) = (base, count)
    else {
        return Err(cx.err(
            object,
            format!(
                "field `{}` is not a float array; expected float64 coordinates",
                m.name
            ),
        ));
    };
    let width = *size as usize;
    if width != 4 && width != 8 {
        return Err(cx.err(
            object,
            format!("field `{}`: {width}-byte floats; expected 4 or 8", m.name),
        ));
    }
    let len = count.saturating_mul(width);
    Ok((
        k,
        Block {
            name: m.name.clone(),
            offset: inside(cx, object, record, &m.name, m.byte_offset, len)?,
            count,
            width,
            big_endian: is_big_endian(byte_order),
        },
    ))
}

/// The offset of field `name` (`len` bytes at `offset`), checked to end inside the
/// `record`-byte record.
fn inside(
    cx: &Cx<'_>,
    object: &str,
    record: usize,
    name: &str,
    offset: u64,
    len: usize,
) -> Result<usize, IngestError> {
    let offset = usize::try_from(offset).unwrap_or(usize::MAX);
    match offset.checked_add(len) {
        Some(end) if end <= record => Ok(offset),
        _ => Err(cx.err(
            object,
            format!("field `{name}` lies outside the {record}-byte record"),
        )),
    }
}

/// Whether a field is stored big-endian.
fn is_big_endian(o: &DatatypeByteOrder) -> bool {
    matches!(o, DatatypeByteOrder::BigEndian)
}

/// Decodes a 4- or 8-byte IEEE float.
#[inline]
fn float(s: &[u8], big_endian: bool) -> Option<f64> {
    match s.len() {
        8 => {
            let b: [u8; 8] = s.try_into().ok()?;
            Some(if big_endian {
                f64::from_be_bytes(b)
            } else {
                f64::from_le_bytes(b)
            })
        }
        4 => {
            let b: [u8; 4] = s.try_into().ok()?;
            Some(f64::from(if big_endian {
                f32::from_be_bytes(b)
            } else {
                f32::from_le_bytes(b)
            }))
        }
        _ => None,
    }
}

/// The frame number of every record: `index`, non-negative, below 2^32 and strictly
/// increasing.
pub(super) fn frame_numbers(
    cx: &Cx<'_>,
    object: &str,
    raw: &[u8],
    record: usize,
    n_rows: usize,
    index: &IndexField,
) -> Result<Vec<u32>, IngestError> {
    let mut frames: Vec<u32> = Vec::with_capacity(n_rows);
    for r in 0..n_rows {
        let at = r * record + index.offset;
        let bytes = raw.get(at..at + index.width).unwrap_or(&[]);
        let value = index_value(bytes, index);
        let frame = u32::try_from(value).map_err(|_| {
            cx.err(
                object,
                format!("field `index`, record {}: {value}; expected a frame number (0 or more, below 2^32)", r + 1),
            )
        })?;
        if let Some(&prev) = frames.last()
            && frame <= prev
        {
            return Err(cx.err(
                object,
                format!(
                    "field `index`, record {}: frame {frame} is not greater than {prev} of record \
                     {r}; expected strictly increasing frame numbers",
                    r + 1
                ),
            ));
        }
        frames.push(frame);
    }
    Ok(frames)
}

/// The integer in one record's `index` bytes, in its byte order and signedness.
#[inline]
fn index_value(bytes: &[u8], index: &IndexField) -> i128 {
    // Sign-extend a negative signed value (its top byte is first when big-endian).
    let top = if index.big_endian {
        bytes.first()
    } else {
        bytes.last()
    };
    let fill = if index.signed && top.is_some_and(|&b| b & 0x80 != 0) {
        0xFF
    } else {
        0
    };
    let mut buf = [0u8; 8];
    buf.fill(fill);
    if index.big_endian {
        if let Some(dst) = buf.get_mut(8 - bytes.len()..) {
            dst.copy_from_slice(bytes);
        }
        if index.signed {
            i128::from(i64::from_be_bytes(buf))
        } else {
            i128::from(u64::from_be_bytes(buf))
        }
    } else {
        if let Some(dst) = buf.get_mut(..bytes.len()) {
            dst.copy_from_slice(bytes);
        }
        if index.signed {
            i128::from(i64::from_le_bytes(buf))
        } else {
            i128::from(u64::from_le_bytes(buf))
        }
    }
}

/// The table's raw records with their layout, to read value columns from.
pub(super) struct Records<'a> {
    pub(super) raw: &'a [u8],
    /// Bytes per record.
    pub(super) record: usize,
    pub(super) n_rows: usize,
    pub(super) blocks: &'a [Block],
}

impl Records<'_> {
    /// Global column `c` -> (block, column within it).
    #[inline]
    fn locate(&self, c: usize) -> Option<(&Block, usize)> {
        let mut c = c;
        for b in self.blocks {
            if c < b.count {
                return Some((b, c));
            }
            c -= b.count;
        }
        None
    }

    /// The values of global column `c`, one per record; non-finite values are gaps.
    #[inline]
    pub(super) fn column(&self, c: usize) -> Vec<Option<f64>> {
        let Some((b, j)) = self.locate(c) else {
            return vec![None; self.n_rows];
        };
        (0..self.n_rows)
            .map(|r| {
                let at = r * self.record + b.offset + j * b.width;
                self.raw
                    .get(at..at + b.width)
                    .and_then(|s| float(s, b.big_endian))
                    .filter(|v| v.is_finite())
            })
            .collect()
    }
}
