//! Open Source Physics Tracker data exports (`File > Export > Data`).
//!
//! ```text
//! #multi:                                   (only when several tracks are exported)
//! \tseg01\t\tseg02\t                        (track-name row: a name over each track's columns;
//!                                           one track alone: `seg01` on its own)
//! t\tx\ty\tx\ty                             (column row)
//! 0.000\t0.575\t6.417E-2\t0.545\t6.064E-2
//! ```
//!
//! The delimiter is Tracker's choice of tab (default), comma, semicolon or space; locales
//! with a decimal comma write `0,575` (never with the comma delimiter). Each name in the
//! track-name row starts that track's columns, which run to the next name; its `x` and `y`
//! columns are the point (other columns, such as `v_{x}`, are not read). The first
//! `t` column is the time in seconds. Values are world units (metres unless the user
//! calibrated in another unit, then `calibration.metres_per_unit` says which), y up. Frames
//! are the 0-based data rows; an empty cell is a frame where the track has no position.

use std::iter::Peekable;
use std::path::Path;

use crate::error::IngestError;
use crate::tracker_text::{
    content_lines, field_value, header_row, layout_error, owned_cells, row_length_error,
    split_cells, tracker_dialect, tracker_export,
};
use crate::winanalyze::WinAnalyzeExport;
use crate::winanalyze::{PointTrack, Separator, TextFormat, TimeColumn, TimeUnit, Unit};

const FORMAT: &str = "OSP Tracker data";

/// The line Tracker writes above the header when several tracks are exported.
const MULTI: &str = "#multi:";

/// The delimiter of Tracker's column row: the first of tab, `;`, `,` it contains, else a
/// space.
fn separator_of(column_row: &str) -> Separator {
    if column_row.contains('\t') {
        Separator::Tab
    } else if column_row.contains(';') {
        Separator::Semicolon
    } else if column_row.contains(',') {
        Separator::Comma
    } else {
        Separator::Space
    }
}

/// Cells of a row: split on `sep`, ASCII blanks around each cell removed (a Unicode-aware
/// trim costs a third of the read).
fn cells(row: &str, sep: Separator) -> impl Iterator<Item = &str> {
    row.split(char::from(sep.byte())).map(str::trim_ascii)
}

/// Whether `row` is a column row: first cell `t`, with an `x` and a `y` column.
fn is_column_row(row: &str) -> bool {
    let sep = separator_of(row);
    let mut it = cells(row, sep);
    it.next() == Some("t") && {
        let rest: Vec<&str> = it.collect();
        rest.contains(&"x") && rest.contains(&"y")
    }
}

/// Whether `text` starts like a Tracker data export: a `#multi:` line, or a track-name
/// row above a column row (`t`, ..., `x`, `y`). The name row of several tracks starts with
/// an empty cell (over `t`); a single track's export names it alone on the line
/// (`mass_A`), as Tracker writes it.
pub fn is_tracker(text: &str) -> bool {
    let mut it = content_lines(text).map(|(_, l)| l);
    match (it.next(), it.next()) {
        (Some(first), _) if first.trim() == MULTI => true,
        (Some(names), Some(columns)) => {
            let sep = separator_of(columns);
            is_column_row(columns) && {
                let mut name_cells = cells(names, sep);
                let first = name_cells.next();
                first == Some("")
                    || (first.is_some_and(|n| !n.is_empty()) && name_cells.next().is_none())
            }
        }
        _ => false,
    }
}

/// Where one track's values sit.
struct TrackColumns {
    name: String,
    x: usize,
    y: usize,
}

/// Reads a Tracker data export already decoded to `text`: the track-name and column rows
/// (`header_rows`, `track_columns`), the data rows (`read_rows`), then the export.
pub fn read_tracker(
    text: &str,
    path: &Path,
    encoding: crate::TextEncoding,
    bom: bool,
) -> Result<WinAnalyzeExport, IngestError> {
    let mut rows = content_lines(text).peekable();
    let HeaderRows {
        multi,
        names: (names_line, names_row),
        columns: (header_line, column_row),
    } = header_rows(&mut rows, path)?;
    let sep = separator_of(column_row);
    let mut columns: Vec<&str> = cells(column_row, sep).collect();
    while columns.last().is_some_and(|c| c.is_empty()) {
        columns.pop();
    }
    let tracks = track_columns(&columns, (names_line, names_row), header_line, sep, path)?;
    let time_column = columns.iter().position(|c| *c == "t");
    let decimal_comma = sep != Separator::Comma && body(text, header_line).contains(',');
    let values = read_rows(
        rows,
        &tracks,
        time_column,
        (sep, decimal_comma),
        columns.len(),
        header_line,
        path,
    )?;

    let points = track_points(&tracks, values.x, values.y);
    let mut pairs = vec![("Format".to_owned(), FORMAT.to_owned())];
    pairs.push((
        "Tracks".to_owned(),
        tracks
            .iter()
            .map(|t| t.name.as_str())
            .collect::<Vec<_>>()
            .join(", "),
    ));
    let mut warnings = Vec::new();
    if !multi && tracks.len() > 1 {
        warnings.push(
            "several tracks without Tracker's `#multi:` line; read by their names".to_owned(),
        );
    }
    let dialect = tracker_dialect(
        text,
        (encoding, bom),
        (sep, decimal_comma),
        Some(Unit::M),
        header_line,
        owned_cells(&columns),
        pairs,
        TextFormat::Tracker,
    );
    Ok(WinAnalyzeExport {
        time: time_column.map(|_| TimeColumn {
            unit: TimeUnit::S,
            values: values.time,
        }),
        warnings,
        ..tracker_export(dialect, points, values.row_lines)
    })
}

/// The rows above the data rows.
struct HeaderRows<'t> {
    /// Whether the file starts with Tracker's `#multi:` line.
    multi: bool,
    /// The track-name row and its line.
    names: (usize, &'t str),
    /// The column row (`t`, `x`, `y`, ...) and its line.
    columns: (usize, &'t str),
}

/// Takes the optional `#multi:` line, the track-name row and the column row off `rows`; a
/// file that ends before the column row, or whose column row is not one, is an error.
fn header_rows<'t>(
    rows: &mut Peekable<impl Iterator<Item = (usize, &'t str)>>,
    path: &Path,
) -> Result<HeaderRows<'t>, IngestError> {
    let mut multi = false;
    if rows.peek().is_some_and(|(_, l)| l.trim() == MULTI) {
        multi = true;
        rows.next();
    }
    let (names_line, names_row) = header_row(rows, path)?;
    let Some((header_line, column_row)) = rows.next() else {
        return Err(layout_error(
            path,
            names_line,
            FORMAT,
            "the file ends after the track-name row; expected a column row `t x y ...` \
             and data rows"
                .to_owned(),
        ));
    };
    if !is_column_row(column_row) {
        return Err(layout_error(
            path,
            header_line,
            FORMAT,
            format!(
                "expected the column row `t`, `x`, `y`, ... under the track names, found `{}`",
                column_row.chars().take(60).collect::<String>()
            ),
        ));
    }
    Ok(HeaderRows {
        multi,
        names: (names_line, names_row),
        columns: (header_line, column_row),
    })
}

/// Every track as a point in metres, with its x and y values.
fn track_points(
    tracks: &[TrackColumns],
    x: Vec<Vec<Option<f64>>>,
    y: Vec<Vec<Option<f64>>>,
) -> Vec<PointTrack> {
    tracks
        .iter()
        .zip(x.into_iter().zip(y))
        .map(|(t, (x, y))| PointTrack::new(t.name.clone(), Some(Unit::M), x, y))
        .collect()
}

/// The text after the column row (line `header_line`), where the data rows are.
fn body(text: &str, header_line: usize) -> &str {
    let body_start = text
        .split('\n')
        .take(header_line)
        .map(|l| l.len() + 1)
        .sum::<usize>()
        .min(text.len());
    &text[body_start..]
}

/// Every track's `x` and `y` column: each name of the track-name row (`names`: its line
/// and text) starts a track whose columns run to the next name; a track without `x` or
/// `y`, or a second track of one name, is an error.
fn track_columns(
    columns: &[&str],
    (names_line, names_row): (usize, &str),
    header_line: usize,
    sep: Separator,
    path: &Path,
) -> Result<Vec<TrackColumns>, IngestError> {
    let names: Vec<&str> = cells(names_row, sep).collect();
    let starts: Vec<(usize, &str)> = names
        .iter()
        .enumerate()
        .filter(|(c, n)| !n.is_empty() && *c < columns.len())
        .map(|(c, n)| (c, *n))
        .collect();
    if starts.is_empty() {
        return Err(layout_error(
            path,
            names_line,
            FORMAT,
            "no track name; expected the name of each track over its columns".to_owned(),
        ));
    }
    let mut tracks: Vec<TrackColumns> = Vec::with_capacity(starts.len());
    for (k, &(start, name)) in starts.iter().enumerate() {
        let end = starts.get(k + 1).map_or(columns.len(), |s| s.0);
        let find = |axis: &str| (start..end).find(|&c| columns[c].eq_ignore_ascii_case(axis));
        let (Some(x), Some(y)) = (find("x"), find("y")) else {
            return Err(layout_error(
                path,
                header_line,
                FORMAT,
                format!(
                    "track `{name}` (fields {}-{end}) has no {} column; expected `x` and `y` \
                     under each track name",
                    start + 1,
                    if find("x").is_none() { "`x`" } else { "`y`" }
                ),
            ));
        };
        if tracks.iter().any(|t| t.name == name) {
            return Err(layout_error(
                path,
                names_line,
                FORMAT,
                format!("a second track named `{name}`; expected unique track names"),
            ));
        }
        tracks.push(TrackColumns {
            name: name.to_owned(),
            x,
            y,
        });
    }
    Ok(tracks)
}

/// The values of the data rows.
struct Values {
    /// The `t` column (empty without one).
    time: Vec<f64>,
    /// Per track, x and y per row.
    x: Vec<Vec<Option<f64>>>,
    y: Vec<Vec<Option<f64>>>,
    /// 1-based file line of every row.
    row_lines: Vec<usize>,
}

/// Reads every data row: the time (a number, not a gap) and each track's x and y; a row
/// too short for the columns read is an error (`width`: the column row's fields).
fn read_rows<'t>(
    rows: impl Iterator<Item = (usize, &'t str)>,
    tracks: &[TrackColumns],
    time_column: Option<usize>,
    (sep, decimal_comma): (Separator, bool),
    width: usize,
    header_line: usize,
    path: &Path,
) -> Result<Values, IngestError> {
    let last_used = tracks
        .iter()
        .flat_map(|t| [t.x, t.y])
        .chain(time_column)
        .max()
        .unwrap_or(0);
    let mut time: Vec<f64> = Vec::new();
    let mut x: Vec<Vec<Option<f64>>> = vec![Vec::new(); tracks.len()];
    let mut y: Vec<Vec<Option<f64>>> = vec![Vec::new(); tracks.len()];
    let mut row_lines = Vec::new();
    let mut fields: Vec<&str> = Vec::with_capacity(width + 1);
    for (line, row) in rows {
        fields.clear();
        split_cells(row, sep.byte(), &mut fields);
        if fields.len() <= last_used {
            return Err(row_length_error(&fields, width, line, header_line, path));
        }
        if let Some(c) = time_column {
            match field_value(path, line, &fields, c, "t", decimal_comma)? {
                Some(t) => time.push(t),
                None => {
                    return Err(IngestError::InvalidCell {
                        path: path.to_path_buf(),
                        line,
                        column: 1 + fields[..c].iter().map(|f| f.len() + 1).sum::<usize>(),
                        field: c + 1,
                        header: "t".into(),
                        text: fields[c].to_owned(),
                        expected: "the time of the frame in seconds".into(),
                    });
                }
            }
        }
        for (k, track) in tracks.iter().enumerate() {
            x[k].push(field_value(
                path,
                line,
                &fields,
                track.x,
                "x",
                decimal_comma,
            )?);
            y[k].push(field_value(
                path,
                line,
                &fields,
                track.y,
                "y",
                decimal_comma,
            )?);
        }
        row_lines.push(line);
    }
    Ok(Values {
        time,
        x,
        y,
        row_lines,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<WinAnalyzeExport, IngestError> {
        read_tracker(text, Path::new("t.txt"), crate::TextEncoding::Utf8, false)
    }

    // Guards the layout: `#multi:`, names over their columns, extra columns of a track
    // skipped, empty cells as gaps, decimal comma with `;`.
    #[test]
    fn tracks_by_name_with_gaps_and_decimal_comma() {
        let text = "#multi:\n;a;;;b;\nt;x;y;v;x;y\n0,0;1,5;2;9;3;4\n0,1;;;9;3,5;4\n";
        assert!(is_tracker(text));
        let e = read(text).expect("read");
        assert!(e.dialect.decimal_comma);
        assert_eq!(e.points.len(), 2);
        assert_eq!(e.points[0].name, "a");
        assert_eq!(e.points[0].x, vec![Some(1.5), None]);
        assert_eq!(e.points[1].x, vec![Some(3.0), Some(3.5)]);
        assert_eq!(e.time.expect("t").values, vec![0.0, 0.1]);
    }

    // Guards the errors: a track without y, a time cell that is not a number.
    #[test]
    fn errors_name_line_and_track() {
        let e = read("\ta\t\tb\nt\tx\ty\tx\n0\t1\t2\t3\n").expect_err("no y");
        assert!(
            e.to_string().contains("t.txt:2:") && e.to_string().contains("`b`"),
            "{e}"
        );
        let e = read("\ta\t\nt\tx\ty\n0\t1\t2\nzero\t1\t2\n").expect_err("time");
        assert!(e.to_string().contains("t.txt:4:"), "{e}");
    }
}
