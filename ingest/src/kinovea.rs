//! Kinovea trajectory exports (`Export to spreadsheet > CSV trajectories`).
//!
//! ```text
//! "Time","seg01/0/X","seg01/0/Y","seg02/0/X","seg02/0/Y"
//! "0","189.668","-231.666","129.184","-238.712"
//! "0.01666667","192.183","-232.552",,
//! ```
//!
//! Every non-empty cell is quoted; the list separator is `,`, or `;` in locales with a
//! decimal comma. Columns are `<object>/<point>/X` and `.../Y`; a marker is named after its
//! object when the object has one point (a trajectory), `<object>/<point>` otherwise. An
//! empty cell is a frame where the trajectory has no position. Coordinates are Kinovea's
//! world space: pixels about the image centre with y up unless the video was calibrated,
//! then the calibration's unit (say which with `calibration.metres_per_unit`).
//!
//! `Time` is written in the user's time unit (Kinovea's `Options > Time`): the textual
//! time code `[h:][mm:]ss.xx` (read as seconds, an appended `(frame)` ignored) and plain
//! seconds are read; a frame-number column becomes the frames (the sidecar's
//! `frame_rate_hz` then gives the time); other units (total milliseconds or microseconds,
//! hundredths of a minute) are refused with what to choose instead, since their numbers
//! look like seconds.

use std::path::Path;

use crate::error::IngestError;
use crate::tracker_text::{
    HeaderPoints, PointColumns, Slot, check_row_width, content_lines, drop_empty_tail, field_value,
    first_content_line, header_row, layout_error, pixel_point, tracker_dialect, tracker_export,
    unquote,
};
use crate::winanalyze::{
    PointTrack, Separator, TextFormat, TimeColumn, TimeUnit, Unit, WinAnalyzeExport,
};

const FORMAT: &str = "Kinovea trajectories CSV";

/// `(object, point, axis)` of a coordinate column `<object>/<point>/X`.
fn coordinate_column(name: &str) -> Option<(&str, &str, char)> {
    let (rest, axis) = name.rsplit_once('/')?;
    let (object, point) = rest.rsplit_once('/')?;
    let axis = match axis {
        "X" | "x" => 'X',
        "Y" | "y" => 'Y',
        _ => return None,
    };
    (!object.is_empty()).then_some((object, point, axis))
}

/// The separator after the first header cell `"Time"`, if the text starts like a Kinovea
/// trajectory export.
fn header_separator(text: &str) -> Option<Separator> {
    let line = first_content_line(text)?.trim_start();
    let rest = line
        .strip_prefix("\"Time\"")
        .or_else(|| line.strip_prefix("Time"))?;
    let sep = match rest.chars().next()? {
        ',' => Separator::Comma,
        ';' => Separator::Semicolon,
        '\t' => Separator::Tab,
        _ => return None,
    };
    let second = rest[1..].split(char::from(sep.byte())).next()?;
    coordinate_column(unquote(second)).map(|_| sep)
}

/// Whether `text` starts like a Kinovea trajectory CSV: `"Time"` then `<object>/<point>/X`.
pub fn is_kinovea(text: &str) -> bool {
    header_separator(text).is_some()
}

/// Seconds of a textual time code `[h:][mm:]ss.xx`, with an optional ` (frame)` after it.
fn timecode_seconds(text: &str, decimal_comma: bool) -> Option<f64> {
    let code = text.split(" (").next()?.trim();
    let negative = code.starts_with('-');
    let code = code.trim_start_matches('-');
    let mut seconds = 0.0;
    let parts: Vec<&str> = code.split(':').collect();
    if parts.len() > 3 {
        return None;
    }
    for (k, part) in parts.iter().enumerate() {
        let last = k + 1 == parts.len();
        let value: f64 = if last && decimal_comma {
            crate::decimal::parse_comma_number(part.as_bytes(), false)?
        } else if last {
            crate::decimal::parse_point_number(part)?
        } else {
            f64::from(part.parse::<u32>().ok()?)
        };
        seconds = seconds * 60.0 + value;
    }
    seconds
        .is_finite()
        .then_some(if negative { -seconds } else { seconds })
}

/// Reads a Kinovea trajectory CSV already decoded to `text`: the header's columns
/// (`header_columns`, `marker_columns`), the data rows (`read_rows`), the `Time`
/// column as seconds or frames (`time_or_frames`), then the export.
pub fn read_kinovea(
    text: &str,
    path: &Path,
    encoding: crate::TextEncoding,
    bom: bool,
) -> Result<WinAnalyzeExport, IngestError> {
    let Some(sep) = header_separator(text) else {
        return Err(IngestError::Empty {
            path: path.to_path_buf(),
        });
    };
    let mut lines = content_lines(text);
    let (header_line, header) = header_row(&mut lines, path)?;
    let columns = header_columns(header, sep);
    let markers = marker_columns(&columns, header_line, path)?;
    let decimal_comma = sep.allows_decimal_comma();
    let rows = read_rows(lines, &columns, &markers, sep, header_line, path)?;
    let (time, frame) = time_or_frames(&rows.times, header_line, path)?;
    let points = marker_points(&markers, rows.values);
    let dialect = tracker_dialect(
        text,
        (encoding, bom),
        (sep, decimal_comma),
        Some(Unit::Px),
        header_line,
        columns,
        vec![("Format".to_owned(), FORMAT.to_owned())],
        TextFormat::Kinovea,
    );
    Ok(WinAnalyzeExport {
        time,
        frame,
        ..tracker_export(dialect, points, rows.row_lines)
    })
}

/// The header's cells, trimmed: through the CSV parser, since object names may hold the
/// separator or quotes.
fn header_columns(header: &str, sep: Separator) -> Vec<String> {
    csv::ReaderBuilder::new()
        .has_headers(false)
        .delimiter(sep.byte())
        .from_reader(header.as_bytes())
        .records()
        .next()
        .and_then(Result::ok)
        .map(|r| r.iter().map(|c| c.trim().to_owned()).collect())
        .unwrap_or_default()
}

/// The X and Y column of each (object, point) in order of first appearance (an empty last
/// column skipped); any other column, a duplicate or a point without X or Y is an error.
fn marker_columns(
    columns: &[String],
    header_line: usize,
    path: &Path,
) -> Result<Vec<PointColumns<(String, String)>>, IngestError> {
    // Keyed by (object, point).
    let mut markers: HeaderPoints<(String, String)> = HeaderPoints::new();
    for (c, name) in columns.iter().enumerate().skip(1) {
        if name.is_empty() && c + 1 == columns.len() {
            continue;
        }
        let Some((object, point, axis)) = coordinate_column(name) else {
            return Err(layout_error(
                path,
                header_line,
                FORMAT,
                format!(
                    "field {}: expected `<object>/<point>/X` or `.../Y`, found `{name}`",
                    c + 1
                ),
            ));
        };
        let slot = if axis == 'X' { Slot::X } else { Slot::Y };
        if !markers.put((object.to_owned(), point.to_owned()), slot, c) {
            return Err(layout_error(
                path,
                header_line,
                FORMAT,
                format!("field {}: a second `{name}` column", c + 1),
            ));
        }
    }
    if let Some(((object, point), missing)) = markers.incomplete() {
        return Err(layout_error(
            path,
            header_line,
            FORMAT,
            format!(
                "`{object}/{point}` has no {} column; expected an X and a Y column per point",
                missing.letter()
            ),
        ));
    }
    Ok(markers.0)
}

/// The values of the data rows.
struct Rows {
    /// The `Time` cell of every row, in seconds or as written (a frame count).
    times: Vec<f64>,
    /// Per header column, its value per row (empty for columns that are not read).
    values: Vec<Vec<Option<f64>>>,
    /// 1-based file line of every row.
    row_lines: Vec<usize>,
}

/// Reads every data row (empty cells past the header's width dropped): its time and each
/// marker's X and Y; a row of another width or a bad cell is an error.
fn read_rows<'t>(
    lines: impl Iterator<Item = (usize, &'t str)>,
    columns: &[String],
    markers: &[PointColumns<(String, String)>],
    sep: Separator,
    header_line: usize,
    path: &Path,
) -> Result<Rows, IngestError> {
    let decimal_comma = sep.allows_decimal_comma();
    let width = columns.len();
    let mut times: Vec<f64> = Vec::new();
    let mut values: Vec<Vec<Option<f64>>> = vec![Vec::new(); width];
    let mut row_lines = Vec::new();
    let mut fields: Vec<&str> = Vec::with_capacity(width);
    for (line, row) in lines {
        fields.clear();
        fields.extend(row.split(char::from(sep.byte())).map(unquote));
        drop_empty_tail(&mut fields, width);
        check_row_width(&fields, width, line, header_line, path)?;
        times.push(row_time(&fields, decimal_comma, line, path)?);
        for m in markers {
            for c in [m.x, m.y].into_iter().flatten() {
                values[c].push(field_value(
                    path,
                    line,
                    &fields,
                    c,
                    &columns[c],
                    decimal_comma,
                )?);
            }
        }
        row_lines.push(line);
    }
    Ok(Rows {
        times,
        values,
        row_lines,
    })
}

/// The `Time` cell (the first of `fields`, at `line`): a time code or a number; anything
/// else, or a gap, is an error.
fn row_time(
    fields: &[&str],
    decimal_comma: bool,
    line: usize,
    path: &Path,
) -> Result<f64, IngestError> {
    let time = if fields[0].contains(':') {
        timecode_seconds(fields[0], decimal_comma)
    } else {
        field_value(path, line, fields, 0, "Time", decimal_comma)
            .ok()
            .flatten()
    };
    time.ok_or_else(|| IngestError::InvalidCell {
        path: path.to_path_buf(),
        line,
        column: 1,
        field: 1,
        header: "Time".into(),
        text: fields[0].to_owned(),
        expected: "a time in seconds or a time code `[h:][mm:]ss.xx`".into(),
    })
}

/// Every marker as a point (named after its object when the object has one point,
/// `<object>/<point>` otherwise), its X and Y values moved out of `values`.
fn marker_points(
    markers: &[PointColumns<(String, String)>],
    mut values: Vec<Vec<Option<f64>>>,
) -> Vec<PointTrack> {
    let single_point = |object: &str| markers.iter().filter(|m| m.key.0 == object).count() == 1;
    markers
        .iter()
        .map(|m| {
            let name = if single_point(&m.key.0) {
                m.key.0.clone()
            } else {
                format!("{}/{}", m.key.0, m.key.1)
            };
            pixel_point(name, m, &mut values)
        })
        .collect()
}

/// The `Time` column as seconds, or as frame numbers when it counts frames (whole numbers
/// stepping by 1); refused when its step is too long for seconds of video (a unit Kinovea
/// writes without saying which).
fn time_or_frames(
    times: &[f64],
    header_line: usize,
    path: &Path,
) -> Result<(Option<TimeColumn>, Option<Vec<u32>>), IngestError> {
    let whole = times
        .iter()
        .all(|t| t.fract() == 0.0 && *t >= 0.0 && *t < 4e9);
    let steps_by_one = times.windows(2).all(|w| w[1] - w[0] == 1.0);
    if times.len() >= 2 && whole && steps_by_one {
        let frames = times.iter().map(|&t| t as u32).collect();
        return Ok((None, Some(frames)));
    }
    let mut steps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    if let Some(step) = crate::load::median(&mut steps)
        && step > 0.5
    {
        return Err(layout_error(
            path,
            header_line,
            FORMAT,
            format!(
                "the Time column steps by {step} per frame (median), which is not seconds of \
                 video: it is in another of Kinovea's time units (total milliseconds or \
                 microseconds, hundredths of a minute, ...); export again with the time unit \
                 `[h:][mm:]ss.xx` or `Frame number` (Options > Time)"
            ),
        ));
    }
    Ok((
        Some(TimeColumn {
            unit: TimeUnit::S,
            values: times.to_vec(),
        }),
        None,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<WinAnalyzeExport, IngestError> {
        read_kinovea(text, Path::new("k.csv"), crate::TextEncoding::Utf8, false)
    }

    // Guards the layout: quoted cells, `;` with decimal comma, empty cells as gaps, a
    // trajectory named after its object, a two-point object named per point.
    #[test]
    fn objects_points_and_decimal_comma() {
        let text = "\"Time\";\"a/0/X\";\"a/0/Y\";\"l/0/X\";\"l/0/Y\";\"l/1/X\";\"l/1/Y\"\r\n\
                    \"0\";\"1,5\";\"2\";\"3\";\"4\";\"5\";\"6\"\r\n\
                    \"0,02\";;;\"3\";\"4\";\"5\";\"6\"\r\n";
        assert!(is_kinovea(text));
        let e = read(text).expect("read");
        let names: Vec<&str> = e.points.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["a", "l/0", "l/1"]);
        assert_eq!(e.points[0].x, vec![Some(1.5), None]);
        assert_eq!(e.time.expect("time").values, vec![0.0, 0.02]);
    }

    // Guards the time units: a time code is seconds, a frame count becomes frames, total
    // milliseconds are refused with what to choose.
    #[test]
    fn time_codes_frames_and_refused_units() {
        assert_eq!(timecode_seconds("1:10.48 (1762)", false), Some(70.48));
        assert_eq!(timecode_seconds("1:00:01,5", true), Some(3601.5));
        let frames = read("\"Time\",\"a/0/X\",\"a/0/Y\"\n\"3\",\"1\",\"2\"\n\"4\",\"1\",\"2\"\n")
            .expect("frames");
        assert_eq!(frames.frame, Some(vec![3, 4]));
        assert!(frames.time.is_none());
        let e = read("\"Time\",\"a/0/X\",\"a/0/Y\"\n\"0\",\"1\",\"2\"\n\"17\",\"1\",\"2\"\n")
            .expect_err("ms");
        assert!(
            e.to_string().contains("k.csv:1:") && e.to_string().contains("Frame number"),
            "{e}"
        );
    }
}
