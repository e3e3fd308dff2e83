//! SLEAP analysis CSV files (`File > Export Analysis CSV`, or sleap-io's
//! `write_labels(format="sleap")`).
//!
//! ```text
//! track,frame_idx,instance.score,seg01.x,seg01.y,seg01.score,...
//! track_0,0,nan,1149.668,591.666,,...
//! ```
//!
//! One row per frame and track (instance); per node `<node>.x`, `<node>.y` and
//! `<node>.score`, in any order (sleap-io sorts the node columns). `nan` and empty cells
//! are missing. Tracks are the file's individuals (the sidecar's `individual` picks one);
//! an untracked project writes an empty track name, read as `track_0`. Node scores are
//! peak values, not probabilities: they may exceed 1. Coordinates are image pixels, y down.

use std::path::Path;

use crate::error::IngestError;
use crate::tracker_text::{
    HeaderPoints, PointColumns, Slot, check_row_width, comma_header, content_lines, field_value,
    first_content_line, header_cells, layout_error, owned_cells, pixel_dialect, tracker_export,
    unquote,
};
use crate::winanalyze::{PointTrack, TextFormat, Unit, WinAnalyzeExport};

const FORMAT: &str = "SLEAP analysis CSV";

/// Whether `text` starts like a SLEAP analysis CSV: a header `track,frame_idx,...`.
pub fn is_sleap_csv(text: &str) -> bool {
    first_content_line(text).is_some_and(|l| {
        let mut cells = header_cells(l);
        cells.next() == Some("track") && cells.next() == Some("frame_idx")
    })
}

/// Reads a SLEAP analysis CSV already decoded to `text`: the node columns of the header
/// (`node_columns`), the rows per track (`track_rows`), one instance per track and
/// frame (`check_one_instance`), then every track's points over the union of frames
/// (`track_points`).
pub fn read_sleap_csv(
    text: &str,
    path: &Path,
    encoding: crate::TextEncoding,
    bom: bool,
) -> Result<WinAnalyzeExport, IngestError> {
    let mut lines = content_lines(text);
    let (header_line, columns) = comma_header(&mut lines, path)?;
    let nodes = node_columns(&columns, header_line, path)?;

    // The read columns, flat: every node's x, y and score.
    let used: Vec<usize> = nodes
        .iter()
        .flat_map(|n| [n.x, n.y, n.score])
        .flatten()
        .collect();
    let mut tracks = track_rows(lines, &columns, &used, header_line, path)?;
    check_one_instance(&tracks, path)?;
    let frames = union_frames(&tracks);
    let (points, row_lines) = track_points(&mut tracks, &nodes, &used, &frames);
    let track_names: Vec<&str> = tracks.iter().map(|t| t.name.as_str()).collect();
    let dialect = pixel_dialect(
        text,
        (encoding, bom),
        header_line,
        owned_cells(&columns),
        vec![
            ("Format".to_owned(), FORMAT.to_owned()),
            ("Tracks".to_owned(), track_names.join(", ")),
        ],
        TextFormat::SleapCsv,
    );
    Ok(WinAnalyzeExport {
        frame: Some(frames),
        ..tracker_export(dialect, points, row_lines)
    })
}

/// The columns of each node in order of first appearance: `<node>.x`, `<node>.y` and an
/// optional `<node>.score` after `track` and `frame_idx` (`instance.score` skipped); any
/// other column, a duplicate or a node without x or y is an error.
fn node_columns(
    columns: &[&str],
    header_line: usize,
    path: &Path,
) -> Result<Vec<PointColumns<String>>, IngestError> {
    let mut nodes: HeaderPoints<String> = HeaderPoints::new();
    for (c, name) in columns.iter().enumerate().skip(2) {
        if *name == "instance.score" {
            continue;
        }
        let Some((node, part)) = name.rsplit_once('.') else {
            return Err(layout_error(
                path,
                header_line,
                FORMAT,
                format!(
                    "field {}: expected `<node>.x`, `<node>.y` or `<node>.score`, found `{name}`",
                    c + 1
                ),
            ));
        };
        let slot = match part {
            "x" => Slot::X,
            "y" => Slot::Y,
            "score" => Slot::Score,
            other => {
                return Err(layout_error(
                    path,
                    header_line,
                    FORMAT,
                    format!(
                        "field {}: node `{node}` has a column `.{other}`; expected .x, .y or .score",
                        c + 1
                    ),
                ));
            }
        };
        if !nodes.put(node.to_owned(), slot, c) {
            return Err(layout_error(
                path,
                header_line,
                FORMAT,
                format!("field {}: a second `{name}` column", c + 1),
            ));
        }
    }
    if let Some((node, missing)) = nodes.incomplete() {
        return Err(layout_error(
            path,
            header_line,
            FORMAT,
            format!(
                "node `{node}` has no .{} column; expected `{node}.x` and `{node}.y`",
                missing.letter().to_ascii_lowercase()
            ),
        ));
    }
    Ok(nodes.0)
}

/// The rows of one track: (frame, line) and the values of the read columns.
struct TrackRows {
    name: String,
    rows: Vec<(u32, usize)>,
    /// One column per entry of `used`, one value per row.
    columns: Vec<Vec<Option<f64>>>,
}

/// The data rows per track, tracks in order of first appearance (an empty track name is
/// `track_0`): each row's frame and line, and the values of the `used` columns.
fn track_rows<'t>(
    lines: impl Iterator<Item = (usize, &'t str)>,
    columns: &[&str],
    used: &[usize],
    header_line: usize,
    path: &Path,
) -> Result<Vec<TrackRows>, IngestError> {
    let width = columns.len();
    let mut tracks: Vec<TrackRows> = Vec::new();
    let mut fields: Vec<&str> = Vec::with_capacity(width);
    for (line, row) in lines {
        fields.clear();
        fields.extend(row.split(',').map(unquote));
        check_row_width(&fields, width, line, header_line, path)?;
        let name = if fields[0].is_empty() {
            "track_0"
        } else {
            fields[0]
        };
        let t = match tracks.iter().position(|x| x.name == name) {
            Some(t) => t,
            None => {
                tracks.push(TrackRows {
                    name: name.to_owned(),
                    rows: Vec::new(),
                    columns: vec![Vec::new(); used.len()],
                });
                tracks.len() - 1
            }
        };
        let frame: u32 = fields[1].parse().map_err(|_| IngestError::InvalidCell {
            path: path.to_path_buf(),
            line,
            column: fields[0].len() + 2,
            field: 2,
            header: "frame_idx".into(),
            text: fields[1].to_owned(),
            expected: "a frame number (0 or more, below 2^32)".into(),
        })?;
        let track = &mut tracks[t];
        track.rows.push((frame, line));
        for (k, &c) in used.iter().enumerate() {
            track.columns[k].push(field_value(path, line, &fields, c, columns[c], false)?);
        }
    }
    Ok(tracks)
}

/// Checks that every track has one instance (row) per frame.
fn check_one_instance(tracks: &[TrackRows], path: &Path) -> Result<(), IngestError> {
    for track in tracks {
        let mut order: Vec<&(u32, usize)> = track.rows.iter().collect();
        if !track.rows.windows(2).all(|w| w[0].0 < w[1].0) {
            order.sort_by_key(|r| (r.0, r.1));
        }
        if let Some(w) = order.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(layout_error(
                path,
                w[1].1,
                FORMAT,
                format!(
                    "a second row for track `{}` at frame {} (the first is at line {}); \
                     expected one instance per track and frame",
                    track.name, w[1].0, w[0].1
                ),
            ));
        }
    }
    Ok(())
}

/// The frames of every track, sorted, each once.
fn union_frames(tracks: &[TrackRows]) -> Vec<u32> {
    let mut frames: Vec<u32> = tracks
        .iter()
        .flat_map(|t| t.rows.iter().map(|r| r.0))
        .collect();
    frames.sort_unstable();
    frames.dedup();
    frames
}

/// Every track's nodes as points over `frames` (a track's values moved out of `tracks`),
/// and the file line of each frame's row (the last line over tracks).
fn track_points(
    tracks: &mut [TrackRows],
    nodes: &[PointColumns<String>],
    used: &[usize],
    frames: &[u32],
) -> (Vec<PointTrack>, Vec<usize>) {
    let slot_of = |c: usize| used.iter().position(|&u| u == c);
    let n = frames.len();
    let mut row_lines = vec![0; n];
    let mut points: Vec<PointTrack> = Vec::with_capacity(tracks.len() * nodes.len());
    for track in tracks.iter_mut() {
        let targets: Vec<usize> = track
            .rows
            .iter()
            .map(|&(frame, _)| frames.binary_search(&frame).unwrap_or(0))
            .collect();
        for (&r, &(_, line)) in targets.iter().zip(&track.rows) {
            row_lines[r] = row_lines[r].max(line);
        }
        // A track present in every frame, in order (the usual single-track file), keeps
        // its columns as read; others are spread over the union of frames.
        let aligned = targets.len() == n && targets.iter().enumerate().all(|(i, &r)| i == r);
        for node in nodes {
            let mut column = |c: Option<usize>| -> Option<Vec<Option<f64>>> {
                let read = &mut track.columns[slot_of(c?)?];
                if aligned {
                    return Some(std::mem::take(read));
                }
                let mut out = vec![None; n];
                for (&r, &v) in targets.iter().zip(read.iter()) {
                    out[r] = v;
                }
                Some(out)
            };
            points.push(PointTrack {
                name: node.key.clone(),
                unit: Some(Unit::Px),
                x: column(node.x).unwrap_or_default(),
                y: column(node.y).unwrap_or_default(),
                confidence: column(node.score),
                individual: Some(track.name.clone()),
                camera: None,
            });
        }
    }
    (points, row_lines)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<WinAnalyzeExport, IngestError> {
        read_sleap_csv(text, Path::new("s.csv"), crate::TextEncoding::Utf8, false)
    }

    // Guards the layout: two tracks, rows in any order, `nan` and empty as missing, scores
    // above 1 kept, frames the union over tracks.
    #[test]
    fn two_tracks_any_order() {
        let text = "track,frame_idx,instance.score,a.x,a.y,a.score\n\
                    t2,1,3,5,6,1.5\nt1,0,nan,1,2,\nt1,1,2,3,4,0.9\n";
        assert!(is_sleap_csv(text));
        let e = read(text).expect("read");
        assert_eq!(e.frame, Some(vec![0, 1]));
        assert_eq!(e.points.len(), 2);
        let t1 = &e.points[1];
        assert_eq!(t1.individual.as_deref(), Some("t1"));
        assert_eq!(t1.x, vec![Some(1.0), Some(3.0)]);
        assert_eq!(t1.confidence, Some(vec![None, Some(0.9)]));
        assert_eq!(e.points[0].x, vec![None, Some(5.0)]);
        assert_eq!(e.points[0].confidence, Some(vec![None, Some(1.5)]));
    }

    // Guards the errors: a duplicate instance and a node without y name the line.
    #[test]
    fn errors_name_the_line() {
        let e = read("track,frame_idx,a.x,a.y\nt,0,1,2\nt,0,1,2\n").expect_err("dup");
        assert!(
            e.to_string().contains("s.csv:3:") && e.to_string().contains("line 2"),
            "{e}"
        );
        let e = read("track,frame_idx,a.x,a.score\nt,0,1,2\n").expect_err("no y");
        assert!(e.to_string().contains("no .y column"), "{e}");
    }
}
