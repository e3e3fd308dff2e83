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
    CellAt, HeaderPoints, Slot, content_lines, decimal_cell, first_content_line, tracker_dialect,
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

/// Reads a Kinovea trajectory CSV already decoded to `text`.
pub fn read_kinovea(
    text: &str,
    path: &Path,
    encoding: crate::TextEncoding,
    bom: bool,
) -> Result<WinAnalyzeExport, IngestError> {
    let layout = |line: usize, message: String| IngestError::TrackerLayout {
        path: path.to_path_buf(),
        line,
        format: FORMAT,
        message,
    };
    let Some(sep) = header_separator(text) else {
        return Err(IngestError::Empty {
            path: path.to_path_buf(),
        });
    };
    let mut lines = content_lines(text);
    let Some((header_line, header)) = lines.next() else {
        return Err(IngestError::Empty {
            path: path.to_path_buf(),
        });
    };
    // The header through the CSV parser: object names may hold the separator or quotes.
    let columns: Vec<String> = csv::ReaderBuilder::new()
        .has_headers(false)
        .delimiter(sep.byte())
        .from_reader(header.as_bytes())
        .records()
        .next()
        .and_then(Result::ok)
        .map(|r| r.iter().map(|c| c.trim().to_owned()).collect())
        .unwrap_or_default();
    // Keyed by (object, point).
    let mut markers: HeaderPoints<(String, String)> = HeaderPoints::new();
    for (c, name) in columns.iter().enumerate().skip(1) {
        if name.is_empty() && c + 1 == columns.len() {
            continue;
        }
        let Some((object, point, axis)) = coordinate_column(name) else {
            return Err(layout(
                header_line,
                format!(
                    "field {}: expected `<object>/<point>/X` or `.../Y`, found `{name}`",
                    c + 1
                ),
            ));
        };
        let slot = if axis == 'X' { Slot::X } else { Slot::Y };
        if !markers.put((object.to_owned(), point.to_owned()), slot, c) {
            return Err(layout(
                header_line,
                format!("field {}: a second `{name}` column", c + 1),
            ));
        }
    }
    if let Some(((object, point), missing)) = markers.incomplete() {
        return Err(layout(
            header_line,
            format!(
                "`{object}/{point}` has no {} column; expected an X and a Y column per point",
                missing.letter()
            ),
        ));
    }
    let markers = markers.0;
    let decimal_comma = sep.allows_decimal_comma();
    let width = columns.len();
    let mut times: Vec<f64> = Vec::new();
    let mut values: Vec<Vec<Option<f64>>> = vec![Vec::new(); width];
    let mut row_lines = Vec::new();
    let mut fields: Vec<&str> = Vec::with_capacity(width);
    for (line, row) in lines {
        fields.clear();
        fields.extend(row.split(char::from(sep.byte())).map(unquote));
        if fields.len() > width && fields[width..].iter().all(|f| f.is_empty()) {
            fields.truncate(width);
        }
        if fields.len() != width {
            return Err(IngestError::RowLength {
                path: path.to_path_buf(),
                line,
                found: fields.len(),
                expected: width,
                header_line,
            });
        }
        let time = if fields[0].contains(':') {
            timecode_seconds(fields[0], decimal_comma)
        } else {
            let at = CellAt {
                path,
                line,
                fields: &fields,
                field: 0,
                header: ("Time", ""),
            };
            decimal_cell(fields[0], decimal_comma, &at).ok().flatten()
        };
        let Some(time) = time else {
            return Err(IngestError::InvalidCell {
                path: path.to_path_buf(),
                line,
                column: 1,
                field: 1,
                header: "Time".into(),
                text: fields[0].to_owned(),
                expected: "a time in seconds or a time code `[h:][mm:]ss.xx`".into(),
            });
        };
        times.push(time);
        for m in &markers {
            for c in [m.x, m.y].into_iter().flatten() {
                let at = CellAt {
                    path,
                    line,
                    fields: &fields,
                    field: c,
                    header: (&columns[c], ""),
                };
                values[c].push(decimal_cell(fields[c], decimal_comma, &at)?);
            }
        }
        row_lines.push(line);
    }
    let (time, frame) = time_or_frames(&times, header_line, &layout)?;

    let single_point = |object: &str| markers.iter().filter(|m| m.key.0 == object).count() == 1;
    let points: Vec<PointTrack> = markers
        .iter()
        .map(|m| PointTrack {
            name: if single_point(&m.key.0) {
                m.key.0.clone()
            } else {
                format!("{}/{}", m.key.0, m.key.1)
            },
            unit: Some(Unit::Px),
            x: m.x
                .map(|c| std::mem::take(&mut values[c]))
                .unwrap_or_default(),
            y: m.y
                .map(|c| std::mem::take(&mut values[c]))
                .unwrap_or_default(),
            confidence: None,
            individual: None,
            camera: None,
        })
        .collect();
    Ok(WinAnalyzeExport {
        dialect: tracker_dialect(
            text,
            (encoding, bom),
            (sep, decimal_comma),
            Some(Unit::Px),
            header_line,
            columns,
            vec![("Format".to_owned(), FORMAT.to_owned())],
            TextFormat::Kinovea,
        ),
        time,
        frame,
        points,
        extras: Vec::new(),
        row_lines,
        warnings: Vec::new(),
    })
}

/// The `Time` column as seconds, or as frame numbers when it counts frames (whole numbers
/// stepping by 1); refused when its step is too long for seconds of video (a unit Kinovea
/// writes without saying which).
fn time_or_frames(
    times: &[f64],
    header_line: usize,
    layout: &dyn Fn(usize, String) -> IngestError,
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
        return Err(layout(
            header_line,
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
