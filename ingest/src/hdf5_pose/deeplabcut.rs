//! DeepLabCut `.h5` (pandas `to_hdf(format="table")`): the table's group, column labels
//! from the pickled attributes, body parts, and the points.

use hdf5_pure::{Dataset, Group};

use super::common::{Cx, attr_text, export, label};
use super::layout::{Block, Records, frame_numbers, record_layout};
use super::{DLC, MAX_POINTS};
use crate::error::IngestError;
use crate::pickle0::{self, Value};
use crate::winanalyze::{PointTrack, TextFormat, Unit, WinAnalyzeExport};

/// The top-level group holding the pandas table: `df_with_missing` (what DeepLabCut
/// writes), else the only group with a `table` dataset (another `to_hdf` key).
pub(super) fn pandas_group(root: &Group) -> Option<String> {
    let groups = root.groups().ok()?;
    let has_table = |g: &str| {
        root.group(g)
            .and_then(|g| g.datasets())
            .is_ok_and(|d| d.iter().any(|d| d == "table"))
    };
    if groups.iter().any(|g| g == "df_with_missing") && has_table("df_with_missing") {
        return Some("df_with_missing".to_owned());
    }
    let mut with_table = groups.into_iter().filter(|g| has_table(g));
    match (with_table.next(), with_table.next()) {
        (Some(g), None) => Some(g),
        _ => None,
    }
}

/// Where one body part's coordinates are (global column numbers).
#[derive(Debug)]
pub(super) struct Part {
    pub(super) individual: Option<String>,
    pub(super) bodypart: String,
    pub(super) x: Option<usize>,
    pub(super) y: Option<usize>,
    pub(super) likelihood: Option<usize>,
}

/// Reads a DeepLabCut pose table: the record layout, the column labels grouped into body
/// parts, frame numbers and coordinates from the records.
pub(super) fn read_deeplabcut(
    cx: &Cx<'_>,
    root: &Group,
    key: &str,
) -> Result<WinAnalyzeExport, IngestError> {
    let group_obj = format!("/{key}");
    let object = format!("/{key}/table");
    let group = root.group(key).map_err(|e| cx.h5(&group_obj, e))?;
    let table = group.dataset("table").map_err(|e| cx.h5(&object, e))?;
    let shape = cx.shape_of_rank(&table, &object, 1, "one record per frame")?;
    let n_rows = shape.first().copied().unwrap_or(0);
    let (record, index, blocks) = record_layout(cx, &table, &object)?;
    let n_columns: usize = blocks.iter().map(|b| b.count).sum();
    if n_columns > MAX_POINTS {
        return Err(cx.err(
            &object,
            format!("{n_columns} value columns; expected at most {MAX_POINTS}"),
        ));
    }
    let mut warnings = Vec::new();
    let labels = column_labels(
        cx,
        &group,
        &table,
        &group_obj,
        &object,
        &blocks,
        &mut warnings,
    )?;
    let levels = level_names(&group);
    let (parts, scorers, ignored) = body_parts(cx, &object, &labels, levels.as_deref())?;
    if n_rows == 0 || parts.is_empty() {
        return Err(IngestError::Empty {
            path: cx.path.to_path_buf(),
        });
    }
    let raw = read_records(cx, &table, &object, n_rows, record)?;
    let frames = frame_numbers(cx, &object, &raw, record, n_rows, &index)?;
    let records = Records {
        raw: &raw,
        record,
        n_rows,
        blocks: &blocks,
    };
    let (points, header) = dlc_points(&parts, &records);
    if !ignored.is_empty() {
        warnings.push(format!(
            "DeepLabCut coords other than x, y, likelihood were ignored: {}",
            ignored.join(", ")
        ));
    }
    Ok(export(
        header,
        dlc_pairs(&parts, &scorers),
        TextFormat::DeepLabCutH5,
        frames,
        points,
        warnings,
    ))
}

/// The table's raw records, checked to be `n_rows` records of `record` bytes.
fn read_records(
    cx: &Cx<'_>,
    table: &Dataset,
    object: &str,
    n_rows: usize,
    record: usize,
) -> Result<Vec<u8>, IngestError> {
    let raw = table.read_raw().map_err(|e| cx.h5(object, e))?;
    if Some(raw.len()) != n_rows.checked_mul(record) {
        return Err(cx.err(
            object,
            format!(
                "holds {} bytes; expected {n_rows} records of {record} bytes",
                raw.len()
            ),
        ));
    }
    Ok(raw)
}

/// One point per body part with its x, y and likelihood columns, and the header labels
/// of the columns it has.
#[inline]
fn dlc_points(parts: &[Part], records: &Records<'_>) -> (Vec<PointTrack>, Vec<String>) {
    let column = |c: usize| records.column(c);
    let mut header = Vec::with_capacity(parts.len() * 3);
    let points: Vec<PointTrack> = parts
        .iter()
        .map(|p| {
            for (c, name) in [(p.x, "x"), (p.y, "y"), (p.likelihood, "likelihood")] {
                if c.is_some() {
                    header.push(label(p.individual.as_deref(), &p.bodypart, name));
                }
            }
            PointTrack {
                name: p.bodypart.clone(),
                unit: Some(Unit::Px),
                x: p.x.map(column).unwrap_or_default(),
                y: p.y.map(column).unwrap_or_default(),
                confidence: p.likelihood.map(column),
                individual: p.individual.clone(),
                camera: None,
            }
        })
        .collect();
    (points, header)
}

/// The header pairs: the format, the scorers and the individuals (in order of first
/// appearance).
fn dlc_pairs(parts: &[Part], scorers: &[String]) -> Vec<(String, String)> {
    let mut individuals: Vec<&str> = Vec::new();
    for i in parts.iter().filter_map(|p| p.individual.as_deref()) {
        if !individuals.contains(&i) {
            individuals.push(i);
        }
    }
    let mut pairs = vec![
        ("Format".to_owned(), DLC.to_owned()),
        ("Scorer".to_owned(), scorers.join(", ")),
    ];
    if !individuals.is_empty() {
        pairs.push(("Individuals".to_owned(), individuals.join(", ")));
    }
    pairs
}

/// The label tuple of every column, in record order: from each block's
/// `values_block_<k>_kind` attribute, else (one block only) from the group's
/// `non_index_axes`.
fn column_labels(
    cx: &Cx<'_>,
    group: &Group,
    table: &Dataset,
    group_obj: &str,
    object: &str,
    blocks: &[Block],
    warnings: &mut Vec<String>,
) -> Result<Vec<Vec<String>>, IngestError> {
    let table_attrs = table.attrs().map_err(|e| cx.h5(object, e))?;
    let mut labels = Vec::new();
    let mut missing = Vec::new();
    for b in blocks {
        let attr = format!("{}_kind", b.name);
        let Some(text) = table_attrs.get(&attr) else {
            missing.push(attr);
            continue;
        };
        let where_ = format!("{object} @{attr}");
        let text = attr_text(text)
            .ok_or_else(|| cx.err(&where_, "not a string; expected a pickled list"))?;
        let value = pickle0::unpickle(text)
            .map_err(|e| cx.err(&where_, format!("unreadable pickle: {e}")))?;
        let items = value
            .items()
            .ok_or_else(|| cx.err(&where_, "expected a list of column tuples"))?;
        if items.len() != b.count {
            return Err(cx.err(
                &where_,
                format!(
                    "{} column labels for the {} columns of field `{}`",
                    items.len(),
                    b.count,
                    b.name
                ),
            ));
        }
        for item in items {
            labels.push(label_tuple(cx, &where_, item)?);
        }
    }
    if missing.is_empty() {
        return Ok(labels);
    }
    if blocks.len() != 1 {
        return Err(cx.err(
            object,
            format!(
                "no attribute {}; expected one label list per value block",
                missing.join(", ")
            ),
        ));
    }
    // One block: its columns are the frame's columns in order.
    let where_ = format!("{group_obj} @non_index_axes");
    let attrs = group.attrs().map_err(|e| cx.h5(group_obj, e))?;
    let text = attrs
        .get("non_index_axes")
        .and_then(attr_text)
        .ok_or_else(|| cx.err(object, "no attribute values_block_0_kind nor the group's non_index_axes; expected the column labels"))?;
    let value =
        pickle0::unpickle(text).map_err(|e| cx.err(&where_, format!("unreadable pickle: {e}")))?;
    // [(1, [labels...])]: the axis number, then the labels of that axis.
    let items = value
        .items()
        .and_then(|axes| {
            axes.iter().find_map(|a| match a.items() {
                Some([Value::Int(1), l]) => l.items(),
                _ => None,
            })
        })
        .ok_or_else(|| cx.err(&where_, "expected [(1, [column tuples])]"))?;
    let count = blocks.first().map_or(0, |b| b.count);
    if items.len() != count {
        return Err(cx.err(
            &where_,
            format!("{} column labels for {count} columns", items.len()),
        ));
    }
    warnings.push(format!(
        "{object}: no values_block_0_kind; column labels taken from non_index_axes"
    ));
    items.iter().map(|i| label_tuple(cx, &where_, i)).collect()
}

/// One column label: a tuple of strings (a MultiIndex column) or a single string.
fn label_tuple(cx: &Cx<'_>, where_: &str, item: &Value) -> Result<Vec<String>, IngestError> {
    let parts: Vec<String> = match item {
        Value::Str(s) => vec![s.clone()],
        Value::Tuple(v) => v
            .iter()
            .map(|p| p.as_str().map(str::to_owned))
            .collect::<Option<_>>()
            .ok_or_else(|| cx.err(where_, "a column tuple holds a non-string; expected names"))?,
        _ => return Err(cx.err(where_, "a column label is neither a tuple nor a string")),
    };
    for p in &parts {
        cx.check_name(where_, "column label", p)?;
    }
    Ok(parts)
}

/// The column level names (`scorer`, `bodyparts`, `coords`, ...) from the group's pickled
/// `info` attribute (`{1: {"names": [...], "type": "MultiIndex"}, ...}`), if readable.
fn level_names(group: &Group) -> Option<Vec<String>> {
    let attrs = group.attrs().ok()?;
    let info = pickle0::unpickle(attrs.get("info").and_then(attr_text)?).ok()?;
    let names = info
        .get(&Value::Int(1))?
        .get(&Value::Str("names".into()))?
        .items()?;
    names
        .iter()
        .map(|n| n.as_str().map(str::to_owned))
        .collect()
}

/// Groups the columns into body parts (per individual) and collects the scorers and the
/// coords that are not read.
#[allow(clippy::type_complexity)]
pub(super) fn body_parts(
    cx: &Cx<'_>,
    object: &str,
    labels: &[Vec<String>],
    levels: Option<&[String]>,
) -> Result<(Vec<Part>, Vec<String>, Vec<String>), IngestError> {
    let (scorer, individual, bodypart, coord) = label_levels(cx, object, labels, levels)?;
    let mut parts: Vec<Part> = Vec::new();
    let mut scorers: Vec<String> = Vec::new();
    let mut ignored: Vec<String> = Vec::new();
    let get = |l: &[String], k: usize| l.get(k).cloned().unwrap_or_default();
    for (c, l) in labels.iter().enumerate() {
        if let Some(s) = scorer.map(|k| get(l, k))
            && !scorers.contains(&s)
        {
            scorers.push(s);
        }
        let ind = individual.map(|k| get(l, k));
        let bp = get(l, bodypart);
        let k = match parts
            .iter()
            .position(|p| p.bodypart == bp && p.individual == ind)
        {
            Some(k) => k,
            None => {
                parts.push(Part {
                    individual: ind.clone(),
                    bodypart: bp.clone(),
                    x: None,
                    y: None,
                    likelihood: None,
                });
                parts.len() - 1
            }
        };
        let coord_name = get(l, coord);
        let Some(part) = parts.get_mut(k) else {
            continue;
        };
        let slot = match coord_name.as_str() {
            "x" => &mut part.x,
            "y" => &mut part.y,
            "likelihood" => &mut part.likelihood,
            other => {
                if !ignored.iter().any(|i| i == other) {
                    ignored.push(other.to_owned());
                }
                continue;
            }
        };
        if slot.replace(c).is_some() {
            return Err(cx.err(
                object,
                format!(
                    "column {}: body part `{bp}`{} has a second `{coord_name}` column; expected \
                     one x, y and likelihood per body part",
                    c + 1,
                    ind.map_or(String::new(), |i| format!(" of `{i}`"))
                ),
            ));
        }
    }
    if let Some(p) = parts.iter().find(|p| p.x.is_none() || p.y.is_none()) {
        return Err(cx.err(
            object,
            format!(
                "body part `{}`{} has no {} column; expected coords x and y (and likelihood) for \
                 every body part",
                p.bodypart,
                p.individual
                    .as_ref()
                    .map_or(String::new(), |i| format!(" of `{i}`")),
                if p.x.is_none() { "x" } else { "y" }
            ),
        ));
    }
    Ok((parts, scorers, ignored))
}

/// Which position of the label tuples is the scorer, individual, body part and coord
/// level: the `info` level names when they fit, else DeepLabCut's order for 3 or 4
/// levels. Every tuple must have the same length.
fn label_levels(
    cx: &Cx<'_>,
    object: &str,
    labels: &[Vec<String>],
    levels: Option<&[String]>,
) -> Result<(Option<usize>, Option<usize>, usize, usize), IngestError> {
    let width = labels.first().map_or(0, Vec::len);
    if let Some(bad) = labels.iter().position(|l| l.len() != width) {
        return Err(cx.err(
            object,
            format!("column {}: label tuples of different lengths", bad + 1),
        ));
    }
    // Which tuple position is which level: the `info` names when they fit, else DLC's order.
    let at = |name: &str| {
        levels
            .filter(|l| l.len() == width)
            .and_then(|l| l.iter().position(|n| n == name))
    };
    Ok(
        match (
            at("scorer"),
            at("individuals"),
            at("bodyparts"),
            at("coords"),
        ) {
            (s, i, Some(b), Some(c)) => (s, i, b, c),
            _ => match width {
                3 => (Some(0), None, 1, 2),
                4 => (Some(0), Some(1), 2, 3),
                _ => {
                    return Err(cx.err(
                        object,
                        format!(
                            "column labels have {width} levels; expected (scorer, bodyparts, coords) \
                             or (scorer, individuals, bodyparts, coords)"
                        ),
                    ));
                }
            },
        },
    )
}
