//! DLTdv8 point files (`*xypts.csv`, DLTdv8's flat export of digitised points).
//!
//! ```text
//! pt1_cam1_X,pt1_cam1_Y,pt1_cam2_X,pt1_cam2_Y,pt2_cam1_X,...
//! 1150.668000,592.666000,NaN,NaN,1090.184000,...
//! ```
//!
//! One row per video frame (row 1 is MATLAB frame 1, here frame 0), no frame column, one
//! X/Y pair per point and camera. DLTdv8a up to 8.3 names points `pt<i>`; from 8.4 the
//! columns carry the point's name and `_U`/`_V` instead of `_X`/`_Y`. `NaN` is a frame where
//! the point was not digitised. Coordinates are DLTdv's image coordinates: pixels, origin
//! at the upper left, y down, pixel centres at 1..width (the constant offset of one pixel
//! from other tools is kept: it cancels in every length). The sidecar's `camera` picks
//! the view (default 1).

use std::path::Path;

use crate::error::IngestError;
use crate::tracker_text::{
    HeaderPoints, PointColumns, Slot, check_row_width, comma_header, content_lines,
    drop_empty_tail, field_value, first_content_line, header_cells, layout_error, owned_cells,
    pixel_dialect, pixel_point, split_cells, tracker_export,
};
use crate::winanalyze::{PointTrack, TextFormat, WinAnalyzeExport};

const FORMAT: &str = "DLTdv8 xypts CSV";

/// `(point, camera, axis)` of a column `<point>_cam<j>_<X|Y|U|V>` (axis `X` or `Y`).
fn point_column(name: &str) -> Option<(&str, u32, char)> {
    let (rest, axis) = name.rsplit_once('_')?;
    let axis = match axis {
        "X" | "U" => 'X',
        "Y" | "V" => 'Y',
        _ => return None,
    };
    let (point, camera) = rest.rsplit_once("_cam")?;
    let camera: u32 = camera.parse().ok().filter(|&c| c >= 1)?;
    (!point.is_empty()).then_some((point, camera, axis))
}

/// Whether `text` starts like a DLTdv8 xypts file: every cell of the first line is
/// `<point>_cam<j>_<X|Y|U|V>`.
pub fn is_dltdv(text: &str) -> bool {
    first_content_line(text).is_some_and(|l| {
        let mut cells = header_cells(l);
        cells.clone().count() >= 2 && cells.all(|c| point_column(c).is_some())
    })
}

/// Reads a DLTdv8 xypts CSV already decoded to `text`: the point and camera of every
/// column (`view_columns`), the data rows (`read_rows`), then one point per point and
/// camera (`view_points`).
pub fn read_dltdv(
    text: &str,
    path: &Path,
    encoding: crate::TextEncoding,
    bom: bool,
) -> Result<WinAnalyzeExport, IngestError> {
    let mut lines = content_lines(text);
    let (header_line, columns) = comma_header(&mut lines, path)?;
    let views = view_columns(&columns, header_line, path)?;
    let rows = read_rows(lines, &columns, header_line, path)?;
    let mut cameras: Vec<u32> = views.iter().map(|v| v.key.1).collect();
    cameras.sort_unstable();
    cameras.dedup();
    let points = view_points(&views, rows.values);
    let pairs = vec![
        ("Format".to_owned(), FORMAT.to_owned()),
        (
            "Cameras".to_owned(),
            cameras
                .iter()
                .map(u32::to_string)
                .collect::<Vec<_>>()
                .join(", "),
        ),
    ];
    let dialect = pixel_dialect(
        text,
        (encoding, bom),
        header_line,
        owned_cells(&columns),
        pairs,
        TextFormat::DltDv,
    );
    Ok(tracker_export(dialect, points, rows.row_lines))
}

/// The X and Y column of each (point, camera) in order of first appearance; a column of
/// another name, `_U`/`_V` mixed with `_X`/`_Y`, a duplicate or a view without X or Y is
/// an error.
fn view_columns(
    columns: &[&str],
    header_line: usize,
    path: &Path,
) -> Result<Vec<PointColumns<(String, u32)>>, IngestError> {
    // Keyed by (point, camera).
    let mut views: HeaderPoints<(String, u32)> = HeaderPoints::new();
    // `_U`/`_V` (8.4 and later) or `_X`/`_Y`: one file writes one of them.
    let mut uv_style: Option<bool> = None;
    for (c, name) in columns.iter().enumerate() {
        let Some((point, camera, axis)) = point_column(name) else {
            return Err(layout_error(
                path,
                header_line,
                FORMAT,
                format!(
                    "field {}: expected `<point>_cam<j>_X` or `_Y` (`_U`/`_V` since DLTdv 8.4), \
                     found `{name}`",
                    c + 1
                ),
            ));
        };
        let uv = name.ends_with("_U") || name.ends_with("_V");
        if *uv_style.get_or_insert(uv) != uv {
            return Err(layout_error(
                path,
                header_line,
                FORMAT,
                format!(
                    "field {}: `{name}` mixes DLTdv's `_U`/`_V` and `_X`/`_Y` column names",
                    c + 1
                ),
            ));
        }
        let slot = if axis == 'X' { Slot::X } else { Slot::Y };
        if !views.put((point.to_owned(), camera), slot, c) {
            return Err(layout_error(
                path,
                header_line,
                FORMAT,
                format!(
                    "field {}: a second {axis} column for `{point}` in camera {camera}",
                    c + 1
                ),
            ));
        }
    }
    if let Some(((point, camera), missing)) = views.incomplete() {
        return Err(layout_error(
            path,
            header_line,
            FORMAT,
            format!(
                "`{point}` in camera {camera} has no {} column; expected a column pair per \
                 point and camera",
                missing.letter()
            ),
        ));
    }
    Ok(views.0)
}

/// The values of the data rows.
struct Rows {
    /// Per column, its value per row.
    values: Vec<Vec<Option<f64>>>,
    /// 1-based file line of every row.
    row_lines: Vec<usize>,
}

/// Every column's value per data row (empty cells past the header's width dropped), and
/// the line of each row; a row of another width or a bad cell is an error.
fn read_rows<'t>(
    lines: impl Iterator<Item = (usize, &'t str)>,
    columns: &[&str],
    header_line: usize,
    path: &Path,
) -> Result<Rows, IngestError> {
    let width = columns.len();
    let mut values: Vec<Vec<Option<f64>>> = vec![Vec::new(); width];
    let mut row_lines = Vec::new();
    let mut fields: Vec<&str> = Vec::with_capacity(width);
    for (line, row) in lines {
        fields.clear();
        split_cells(row, b',', &mut fields);
        drop_empty_tail(&mut fields, width);
        check_row_width(&fields, width, line, header_line, path)?;
        for (c, column) in values.iter_mut().enumerate() {
            column.push(field_value(path, line, &fields, c, columns[c], false)?);
        }
        row_lines.push(line);
    }
    Ok(Rows { values, row_lines })
}

/// Every (point, camera) as a point in pixels, its X and Y values moved out of `values`.
fn view_points(
    views: &[PointColumns<(String, u32)>],
    mut values: Vec<Vec<Option<f64>>>,
) -> Vec<PointTrack> {
    views
        .iter()
        .map(|v| PointTrack {
            camera: Some(v.key.1),
            ..pixel_point(v.key.0.clone(), v, &mut values)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<WinAnalyzeExport, IngestError> {
        read_dltdv(text, Path::new("d.csv"), crate::TextEncoding::Utf8, false)
    }

    // Guards the layout: points per camera, names with underscores, NaN gaps, U/V columns.
    #[test]
    fn points_per_camera() {
        let text = "seg_a_cam1_U,seg_a_cam1_V,seg_a_cam2_U,seg_a_cam2_V\n1,2,NaN,NaN\n3,4,5,6\n";
        assert!(is_dltdv(text));
        let e = read(text).expect("read");
        assert_eq!(e.points.len(), 2);
        assert_eq!(e.points[0].name, "seg_a");
        assert_eq!(e.points[1].camera, Some(2));
        assert_eq!(e.points[1].x, vec![None, Some(5.0)]);
        assert!(
            !is_dltdv("pt1_X,pt1_Y,pt1_Z\n1,2,3\n"),
            "xyzpts are not 2-D points"
        );
    }

    // Guards the errors: a point without its Y column, a row of the wrong length.
    #[test]
    fn errors_name_the_line() {
        let e = read("pt1_cam1_X,pt2_cam1_X,pt2_cam1_Y\n1,2,3\n").expect_err("no y");
        assert!(
            e.to_string().contains("d.csv:1:") && e.to_string().contains("`pt1`"),
            "{e}"
        );
        let e = read("pt1_cam1_X,pt1_cam1_Y\n1,2\n1\n").expect_err("short");
        assert!(e.to_string().contains("d.csv:3"), "{e}");
    }
}
