//! DeepLabCut CSV files: pose estimates and labelled data.
//!
//! Layout (pandas `DataFrame.to_csv` of a frame with MultiIndex columns):
//!
//! ```text
//! scorer,DLC_resnet50_worm,DLC_resnet50_worm,DLC_resnet50_worm,...
//! individuals,robot,robot,robot,...            (multi-animal files only)
//! bodyparts,seg01,seg01,seg01,...
//! coords,x,y,likelihood,...
//! 0,812.4,300.1,0.998,...
//! ```
//!
//! The first column is the row index, 0-based frame numbers for pose estimates; labelled
//! data (`CollectedData_<scorer>.csv`, coords `x`, `y` only) index rows by image path, in
//! one column (`labeled-data/trial/img0042.png`) or, since DeepLabCut 2.3, in three; the
//! frame is then the last number in the image name. Coords beyond `x`, `y`, `likelihood`
//! (the ensemble columns of EKS / LightningPose, `x_ens_median`, `x_ens_var`, ...) are
//! ignored with a warning. Missing values are empty cells (pandas' default) or `NaN`.
//! Coordinates are image pixels, origin top-left, y down.

use std::collections::BTreeSet;
use std::path::Path;

use crate::error::IngestError;
use crate::tracker_text::{
    CellAt, first_content_line, layout_error, number_cell, pixel_dialect, row_length_error,
    split_cells, tracker_export,
};
use crate::winanalyze::{PointTrack, TextFormat, Unit, WinAnalyzeExport};

/// The format layout errors name.
const FORMAT: &str = "DeepLabCut CSV";

/// The name of the level row that starts every DeepLabCut CSV.
const SCORER: &str = "scorer";

/// Whether `text` starts like a DeepLabCut CSV: its first non-blank line's first cell is
/// `scorer`.
pub fn is_deeplabcut(text: &str) -> bool {
    first_content_line(text)
        .and_then(|l| l.split(',').next())
        .is_some_and(|cell| unquote(cell) == SCORER)
}

/// A cell without blanks (Unicode ones too, unlike [`crate::tracker_text::unquote`]) and
/// one pair of double quotes around it.
fn unquote(cell: &str) -> &str {
    let cell = cell.trim();
    cell.strip_prefix('"')
        .and_then(|c| c.strip_suffix('"'))
        .unwrap_or(cell)
}

/// One record of the file with its 1-based line.
struct Record {
    line: usize,
    fields: Vec<String>,
}

/// The level rows (up to the `coords` row, at most four records) with their lines, and the
/// byte offset and line number where the data rows start. Only these few rows go through
/// the CSV parser; the data rows are split by [`data_fields`].
fn header_records(text: &str, path: &Path) -> Result<(Vec<Record>, usize, usize), IngestError> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut out = Vec::new();
    let mut record = csv::StringRecord::new();
    loop {
        let more = reader.read_record(&mut record).map_err(|e| {
            layout_error(
                path,
                e.position().map_or(0, |p| p.line() as usize),
                FORMAT,
                format!("not readable as CSV: {e}"),
            )
        })?;
        if !more {
            break;
        }
        if record.iter().all(|f| f.trim().is_empty()) {
            continue;
        }
        let line = record.position().map_or(0, |p| p.line() as usize);
        let fields: Vec<String> = record.iter().map(|f| f.trim().to_owned()).collect();
        let last = fields.first().is_some_and(|f| f == "coords");
        out.push(Record { line, fields });
        if last || out.len() >= 4 {
            break;
        }
    }
    let position = reader.position();
    Ok((out, position.byte() as usize, position.line() as usize))
}

/// The fields of a quoted data line (pandas quotes a cell only when it holds a comma or a
/// quote, so this is rare: an image path with a comma).
fn quoted_fields(line: &str) -> Vec<String> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(line.as_bytes());
    match reader.records().next() {
        Some(Ok(record)) => record.iter().map(|f| f.trim().to_owned()).collect(),
        _ => Vec::new(),
    }
}

/// Where one body part's values sit.
#[derive(Debug, Default)]
struct Columns {
    individual: Option<String>,
    bodypart: String,
    x: Option<usize>,
    y: Option<usize>,
    likelihood: Option<usize>,
}

/// Reads a DeepLabCut CSV already decoded to `text` (see [`crate::encoding`]): the level
/// rows ([`level_rows`]), the body parts' columns ([`body_part_columns`]), the data rows
/// ([`data_rows`]), then the export.
pub fn read_deeplabcut(
    text: &str,
    path: &Path,
    encoding: crate::TextEncoding,
    bom: bool,
) -> Result<WinAnalyzeExport, IngestError> {
    let (rows, data_start, data_line) = header_records(text, path)?;
    let levels = level_rows(&rows, path)?;
    let LevelRows {
        scorer_row,
        coords_row,
        index_columns,
        ..
    } = levels;
    let (parts, ignored) = body_part_columns(&levels, path)?;
    let body = text.get(data_start.min(text.len())..).unwrap_or("");
    let DataRows {
        mut frames,
        mut row_lines,
        mut values,
        short_rows,
        labelled,
    } = data_rows(body, data_line, &levels, &parts, path)?;
    if labelled {
        sort_by_frame(&mut frames, &mut row_lines, &mut values, path)?;
    }
    let warnings = read_warnings(&short_rows, ignored);
    let individuals: Vec<String> =
        parts
            .iter()
            .filter_map(|p| p.individual.clone())
            .fold(Vec::new(), |mut acc, i| {
                if !acc.contains(&i) {
                    acc.push(i);
                }
                acc
            });
    let points = parts
        .iter()
        .map(|p| PointTrack {
            name: p.bodypart.clone(),
            unit: Some(Unit::Px),
            x: p.x.map(|c| values[c].clone()).unwrap_or_default(),
            y: p.y.map(|c| values[c].clone()).unwrap_or_default(),
            confidence: p.likelihood.map(|c| values[c].clone()),
            individual: p.individual.clone(),
            camera: None,
        })
        .collect();
    let scorer = scorer_row
        .fields
        .get(index_columns)
        .cloned()
        .unwrap_or_default();
    let mut pairs = vec![
        (
            "Format".to_owned(),
            if labelled {
                "DeepLabCut labelled data (x, y)".to_owned()
            } else {
                "DeepLabCut pose estimates (x, y, likelihood)".to_owned()
            },
        ),
        ("Scorer".to_owned(), scorer),
    ];
    if !individuals.is_empty() {
        pairs.push(("Individuals".to_owned(), individuals.join(", ")));
    }
    let dialect = pixel_dialect(
        text,
        (encoding, bom),
        coords_row.line,
        coords_row.fields.clone(),
        pairs,
        TextFormat::DeepLabCut,
    );
    Ok(WinAnalyzeExport {
        frame: Some(frames),
        warnings,
        ..tracker_export(dialect, points, row_lines)
    })
}

/// The warnings of a read: rows shorter than the header (`short_rows`, their lines), and
/// the coords that were not read.
fn read_warnings(short_rows: &[usize], ignored: BTreeSet<String>) -> Vec<String> {
    let mut warnings = Vec::new();
    if let Some(first) = short_rows.first() {
        warnings.push(format!(
            "{} row(s) shorter than the header (first at line {first}): their missing \
             trailing cells are gaps, as pandas reads them",
            short_rows.len()
        ));
    }
    if !ignored.is_empty() {
        warnings.push(format!(
            "DeepLabCut coords other than x, y, likelihood were ignored: {}",
            ignored.into_iter().collect::<Vec<_>>().join(", ")
        ));
    }
    warnings
}

/// The level rows of the header (scorer, optional individuals, bodyparts, coords), all of
/// one width, and the index columns before the coordinates.
#[derive(Clone, Copy)]
struct LevelRows<'r> {
    scorer_row: &'r Record,
    individuals_row: Option<&'r Record>,
    bodyparts_row: &'r Record,
    coords_row: &'r Record,
    /// Index columns: one (frame or image path) or three (folder, trial, image).
    index_columns: usize,
    /// Fields of every row.
    width: usize,
}

/// Finds and checks the level rows: each where DeepLabCut writes it, all as wide as the
/// `coords` row, and at least one coordinate column after the index.
fn level_rows<'r>(rows: &'r [Record], path: &Path) -> Result<LevelRows<'r>, IngestError> {
    let layout = |line: usize, message: String| layout_error(path, line, FORMAT, message);
    let level = |k: usize| {
        rows.get(k)
            .and_then(|r| r.fields.first())
            .map(String::as_str)
    };
    let scorer_row = rows
        .first()
        .filter(|_| level(0) == Some(SCORER))
        .ok_or_else(|| layout(1, "expected a first row starting with `scorer`".into()))?;
    let multi = level(1) == Some("individuals");
    let (individuals_row, bodyparts_at) = if multi {
        (Some(&rows[1]), 2)
    } else {
        (None, 1)
    };
    let line_after = |k: usize| rows.get(k - 1).map_or(1, |r| r.line + 1);
    let bodyparts_row = rows
        .get(bodyparts_at)
        .filter(|_| level(bodyparts_at) == Some("bodyparts"))
        .ok_or_else(|| {
            layout(
                rows.get(bodyparts_at)
                    .map_or(line_after(bodyparts_at), |r| r.line),
                format!(
                    "expected a `bodyparts` row after the `{}` row (found `{}`)",
                    if multi { "individuals" } else { SCORER },
                    level(bodyparts_at).unwrap_or("end of file")
                ),
            )
        })?;
    let coords_row = rows
        .get(bodyparts_at + 1)
        .filter(|_| level(bodyparts_at + 1) == Some("coords"))
        .ok_or_else(|| {
            layout(
                rows.get(bodyparts_at + 1)
                    .map_or(line_after(bodyparts_at + 1), |r| r.line),
                format!(
                    "expected a `coords` row (x, y, likelihood) after `bodyparts` (found `{}`)",
                    level(bodyparts_at + 1).unwrap_or("end of file")
                ),
            )
        })?;
    let header_rows: Vec<&Record> = [Some(scorer_row), individuals_row, Some(bodyparts_row)]
        .into_iter()
        .flatten()
        .chain([coords_row])
        .collect();
    let width = coords_row.fields.len();
    if let Some(short) = header_rows.iter().find(|r| r.fields.len() != width) {
        return Err(layout(
            short.line,
            format!(
                "the row has {} fields; expected {width} like the `coords` row at line {}",
                short.fields.len(),
                coords_row.line
            ),
        ));
    }
    // Index columns: the level name, then empty cells (three-column labelled-data index).
    let index_columns = 1 + coords_row.fields[1..]
        .iter()
        .take_while(|c| c.is_empty())
        .count();
    if index_columns >= width {
        return Err(layout(
            coords_row.line,
            "no coordinate columns after the index".into(),
        ));
    }

    Ok(LevelRows {
        scorer_row,
        individuals_row,
        bodyparts_row,
        coords_row,
        index_columns,
        width,
    })
}

/// The columns of each body part (of each individual) in order of first appearance: one
/// x, one y, an optional likelihood; other coords (EKS ensemble columns) are returned to be
/// named in a warning.
fn body_part_columns(
    levels: &LevelRows<'_>,
    path: &Path,
) -> Result<(Vec<Columns>, BTreeSet<String>), IngestError> {
    let layout = |line: usize, message: String| layout_error(path, line, FORMAT, message);
    let LevelRows {
        individuals_row,
        bodyparts_row,
        coords_row,
        index_columns,
        width,
        ..
    } = *levels;
    let mut parts: Vec<Columns> = Vec::new();
    let mut ignored: BTreeSet<String> = BTreeSet::new();
    for c in index_columns..width {
        let bodypart = bodyparts_row.fields[c].clone();
        let individual = individuals_row.map(|r| r.fields[c].clone());
        let coord = coords_row.fields[c].as_str();
        if bodypart.is_empty() {
            return Err(layout(
                bodyparts_row.line,
                format!(
                    "field {}: expected a body part name, found an empty cell",
                    c + 1
                ),
            ));
        }
        let k = match parts
            .iter()
            .position(|p| p.bodypart == bodypart && p.individual == individual)
        {
            Some(k) => k,
            None => {
                parts.push(Columns {
                    individual: individual.clone(),
                    bodypart: bodypart.clone(),
                    ..Columns::default()
                });
                parts.len() - 1
            }
        };
        let slot = match coord {
            "x" => &mut parts[k].x,
            "y" => &mut parts[k].y,
            "likelihood" => &mut parts[k].likelihood,
            other => {
                ignored.insert(other.to_owned());
                continue;
            }
        };
        if slot.replace(c).is_some() {
            return Err(layout(
                coords_row.line,
                format!(
                    "field {}: body part `{bodypart}`{} has a second `{coord}` column; expected \
                     one x, y and likelihood per body part",
                    c + 1,
                    individual.map_or(String::new(), |i| format!(" of `{i}`"))
                ),
            ));
        }
    }
    for p in &parts {
        if p.x.is_none() || p.y.is_none() {
            return Err(layout(
                coords_row.line,
                format!(
                    "body part `{}`{} has no {} column; expected coords x and y (and \
                     likelihood) for every body part",
                    p.bodypart,
                    p.individual
                        .as_ref()
                        .map_or(String::new(), |i| format!(" of `{i}`")),
                    if p.x.is_none() { "x" } else { "y" }
                ),
            ));
        }
    }

    Ok((parts, ignored))
}

/// The data rows read into columns.
struct DataRows {
    frames: Vec<u32>,
    row_lines: Vec<usize>,
    /// Per field of the row; empty for fields not read.
    values: Vec<Vec<Option<f64>>>,
    /// Lines of rows shorter than the header.
    short_rows: Vec<usize>,
    /// Labelled data (no likelihood column): rows may come in any order.
    labelled: bool,
}

/// Reads the data rows: the frame from the index, then only the columns that are read
/// (EKS files carry six more per body part).
fn data_rows(
    body: &str,
    data_line: usize,
    levels: &LevelRows<'_>,
    parts: &[Columns],
    path: &Path,
) -> Result<DataRows, IngestError> {
    let mut reader = RowReader::new(body, levels, parts, path);
    let mut fields: Vec<&str> = Vec::with_capacity(levels.width);
    for (line, text_line) in body_lines(body, data_line) {
        if text_line.contains('"') {
            let owned = quoted_fields(text_line);
            let quoted: Vec<&str> = owned.iter().map(String::as_str).collect();
            reader.row(line, &quoted)?;
        } else {
            fields.clear();
            split_cells(text_line, b',', &mut fields);
            reader.row(line, &fields)?;
        }
    }
    Ok(reader.out)
}

/// The non-blank lines of the data rows (`body`, its first line at `data_line`) with their
/// numbers, line endings removed.
fn body_lines(body: &str, data_line: usize) -> impl Iterator<Item = (usize, &str)> {
    body.split('\n')
        .enumerate()
        .filter_map(move |(k, raw_line)| {
            let text_line = raw_line.strip_suffix('\r').unwrap_or(raw_line);
            (!text_line.trim().is_empty()).then_some((data_line + k, text_line))
        })
}

/// Which fields of a row are read: the x, y and likelihood of every body part.
fn used_fields(parts: &[Columns], width: usize) -> Vec<bool> {
    let mut used = vec![false; width];
    for p in parts {
        for c in [p.x, p.y, p.likelihood].into_iter().flatten() {
            used[c] = true;
        }
    }
    used
}

/// Reads data rows one at a time into [`DataRows`], against the level rows.
struct RowReader<'a> {
    levels: LevelRows<'a>,
    /// Per field, whether it is read ([`used_fields`]).
    used: Vec<bool>,
    path: &'a Path,
    out: DataRows,
}

impl<'a> RowReader<'a> {
    /// A reader with its columns reserved for `body`: a row is at least one byte per field,
    /// so the file bounds the reservation.
    fn new(body: &str, levels: &LevelRows<'a>, parts: &[Columns], path: &'a Path) -> Self {
        let width = levels.width;
        let used = used_fields(parts, width);
        let capacity = body.len() / width.max(1);
        let out = DataRows {
            frames: Vec::with_capacity(capacity),
            row_lines: Vec::with_capacity(capacity),
            values: (0..width)
                .map(|c| Vec::with_capacity(if used[c] { capacity } else { 0 }))
                .collect(),
            // Rows shorter than the header: pandas reads the missing trailing cells as
            // NaN, so do we (counted in a warning); longer rows are an error.
            short_rows: Vec::new(),
            // Labelled data lists images in the order they were labelled (multi-animal
            // projects do not sort them): their rows are sorted by frame afterwards. Pose
            // estimates are one row per video frame, in order.
            labelled: parts.iter().all(|p| p.likelihood.is_none()),
        };
        Self {
            levels: *levels,
            used,
            path,
            out,
        }
    }

    /// Reads the data row `fields` at `line`: its length, its frame, then the values of the
    /// read fields.
    #[inline]
    fn row(&mut self, line: usize, fields: &[&str]) -> Result<(), IngestError> {
        self.check_length(line, fields)?;
        if fields.len() < self.levels.width {
            self.out.short_rows.push(line);
        }
        let frame = self.frame(line, fields)?;
        self.check_increasing(line, frame)?;
        self.out.frames.push(frame);
        self.out.row_lines.push(line);
        self.push_values(line, fields)
    }

    /// Checks that the row is longer than the index and no longer than the header.
    #[inline]
    fn check_length(&self, line: usize, fields: &[&str]) -> Result<(), IngestError> {
        let LevelRows {
            coords_row,
            index_columns,
            width,
            ..
        } = self.levels;
        if fields.len() > width || fields.len() <= index_columns {
            return Err(row_length_error(
                fields,
                width,
                line,
                coords_row.line,
                self.path,
            ));
        }
        Ok(())
    }

    /// The row's frame from its index ([`frame_of`]; the row's number without one); a
    /// frame of 2^32 or more is an error.
    #[inline]
    fn frame(&self, line: usize, fields: &[&str]) -> Result<u32, IngestError> {
        let index_columns = self.levels.index_columns;
        let frame = frame_of(&fields[..index_columns]).unwrap_or(self.out.frames.len() as u64);
        u32::try_from(frame).map_err(|_| IngestError::InvalidCell {
            path: self.path.to_path_buf(),
            line,
            column: 1,
            field: index_columns,
            header: "frame index".into(),
            text: fields[index_columns - 1].to_owned(),
            expected: "a frame number below 2^32".into(),
        })
    }

    /// Checks that a pose estimate's frame comes after the previous row's (labelled data
    /// may come in any order).
    #[inline]
    fn check_increasing(&self, line: usize, frame: u32) -> Result<(), IngestError> {
        if let Some(&last) = self.out.frames.last()
            && frame <= last
            && !self.out.labelled
        {
            return Err(IngestError::NotIncreasing {
                path: self.path.to_path_buf(),
                line,
                column: 1,
                previous_line: self.out.row_lines.last().copied().unwrap_or(0),
                what: "frame number",
                previous: last.to_string(),
                found: frame.to_string(),
            });
        }
        Ok(())
    }

    /// Appends the value of every read field after the index (a gap past a short row's
    /// end).
    #[inline]
    fn push_values(&mut self, line: usize, fields: &[&str]) -> Result<(), IngestError> {
        let LevelRows {
            bodyparts_row,
            coords_row,
            index_columns,
            width,
            ..
        } = self.levels;
        for c in index_columns..width {
            if !self.used[c] {
                continue;
            }
            let at = CellAt {
                path: self.path,
                line,
                fields,
                field: c,
                header: (&bodyparts_row.fields[c], &coords_row.fields[c]),
            };
            self.out.values[c].push(match fields.get(c) {
                Some(cell) => number_cell(cell, &at)?,
                None => None,
            });
        }
        Ok(())
    }
}

/// Puts labelled-data rows in frame order (the values of every column with them); two
/// rows of the same frame are an error naming both lines.
fn sort_by_frame(
    frames: &mut Vec<u32>,
    row_lines: &mut Vec<usize>,
    values: &mut [Vec<Option<f64>>],
    path: &Path,
) -> Result<(), IngestError> {
    if frames.windows(2).all(|w| w[0] < w[1]) {
        return Ok(());
    }
    let mut order: Vec<usize> = (0..frames.len()).collect();
    order.sort_by_key(|&i| (frames[i], row_lines[i]));
    if let Some(w) = order.windows(2).find(|w| frames[w[0]] == frames[w[1]]) {
        return Err(layout_error(
            path,
            row_lines[w[1]],
            FORMAT,
            format!(
                "frame {} is labelled twice (also at line {}); expected one row per image",
                frames[w[0]], row_lines[w[0]]
            ),
        ));
    }
    *frames = order.iter().map(|&i| frames[i]).collect();
    *row_lines = order.iter().map(|&i| row_lines[i]).collect();
    for column in values.iter_mut().filter(|c| !c.is_empty()) {
        *column = order.iter().map(|&i| column[i]).collect();
    }
    Ok(())
}

/// The frame number of a row index: an integer, or the last number in an image name
/// (`img0042.png`, `labeled-data/trial/img0042.png`); `None` when there is none.
fn frame_of(index: &[&str]) -> Option<u64> {
    let last = index.last()?;
    if let Ok(frame) = last.parse::<u64>() {
        return Some(frame);
    }
    let name = last.rsplit(['/', '\\']).next()?;
    let stem = name.rsplit_once('.').map_or(name, |(stem, _)| stem);
    let digits: String = stem
        .chars()
        .rev()
        .skip_while(|c| !c.is_ascii_digit())
        .take_while(char::is_ascii_digit)
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    digits.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<WinAnalyzeExport, IngestError> {
        read_deeplabcut(text, Path::new("t.csv"), crate::TextEncoding::Utf8, false)
    }

    // Guards the single-animal layout: body parts, likelihood as confidence, empty cells as
    // gaps, frame numbers from the index.
    #[test]
    fn single_animal() {
        let text = "scorer,S,S,S,S,S,S\nbodyparts,a,a,a,b,b,b\ncoords,x,y,likelihood,x,y,likelihood\n\
                    0,1.5,2,0.9,3,4,0.1\n1,,,,5,6,0.95\n";
        assert!(is_deeplabcut(text));
        let e = read(text).expect("read");
        assert_eq!(e.frame, Some(vec![0, 1]));
        assert_eq!(e.points.len(), 2);
        assert_eq!(e.points[0].x, vec![Some(1.5), None]);
        assert_eq!(e.points[1].confidence, Some(vec![Some(0.1), Some(0.95)]));
        assert_eq!(e.dialect.header_line, 3);
    }

    // Guards the three-column labelled-data index: frames from the image names, no
    // confidence.
    #[test]
    fn labelled_data_three_column_index() {
        let text = "scorer,,,me,me\nbodyparts,,,a,a\ncoords,,,x,y\n\
                    labeled-data,trial,img0010.png,1,2\nlabeled-data,trial,img0020.png,3,4\n";
        let e = read(text).expect("read");
        assert_eq!(e.frame, Some(vec![10, 20]));
        assert!(e.points[0].confidence.is_none());
    }

    // Guards the errors: a missing coords row and a body part without y name their line.
    #[test]
    fn layout_errors_name_the_line() {
        let e = read("scorer,S,S\nbodyparts,a,a\n0,1,2\n").expect_err("no coords");
        assert!(
            e.to_string().contains("t.csv:3:") && e.to_string().contains("coords"),
            "{e}"
        );
        let e = read("scorer,S,S\nbodyparts,a,a\ncoords,x,likelihood\n0,1,2\n").expect_err("no y");
        assert!(e.to_string().contains("no y column"), "{e}");
    }
}
