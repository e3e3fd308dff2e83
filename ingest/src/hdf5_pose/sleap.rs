//! SLEAP analysis HDF5: `/tracks` and its companions, in the legacy or a sleap-io
//! `dims` axis order.

use hdf5_pure::{Dataset, Group};

use super::common::{Cx, attr_text, export, label, present, strides};
use super::{MAX_NAME_BYTES, MAX_POINTS, SLEAP};
use crate::error::IngestError;
use crate::winanalyze::{PointTrack, TextFormat, Unit, WinAnalyzeExport};

/// Axis names of `/tracks` in the legacy (MATLAB, transposed) layout.
const TRACKS_LEGACY: [&str; 4] = ["track", "xy", "node", "frame"];
/// Axis names of `/point_scores` in the legacy layout.
const SCORES_LEGACY: [&str; 3] = ["track", "node", "frame"];
/// Axis names of `/track_occupancy`: (frames, tracks) in both layouts.
const OCCUPANCY_LEGACY: [&str; 2] = ["frame", "track"];

/// For each name of `canonical`, the axis of `ds` that holds it: from the JSON `dims`
/// attribute when there is one (sleap-io), else the legacy order.
fn axis_order<const N: usize>(
    cx: &Cx<'_>,
    ds: &Dataset,
    object: &str,
    canonical: [&str; N],
) -> Result<[usize; N], IngestError> {
    let attrs = ds.attrs().map_err(|e| cx.h5(object, e))?;
    let mut order = [0usize; N];
    let Some(dims) = attrs.get("dims") else {
        for (k, slot) in order.iter_mut().enumerate() {
            *slot = k;
        }
        return Ok(order);
    };
    let expected = || format!("expected a JSON list of the axis names {canonical:?} in some order");
    let names: Vec<String> = attr_text(dims)
        .and_then(|t| serde_json::from_str(t).ok())
        .ok_or_else(|| cx.err(format!("{object} @dims"), expected()))?;
    for (slot, want) in order.iter_mut().zip(canonical) {
        *slot = names.iter().position(|n| n == want).ok_or_else(|| {
            cx.err(
                format!("{object} @dims"),
                format!("no `{want}` axis; {}", expected()),
            )
        })?;
    }
    if names.len() != N {
        return Err(cx.err(
            format!("{object} @dims"),
            format!("{names:?}: {}", expected()),
        ));
    }
    Ok(order)
}

/// The sizes of the named axes (`order` from [`axis_order`]).
fn sizes<const N: usize>(shape: &[usize], order: [usize; N]) -> [usize; N] {
    order.map(|a| shape.get(a).copied().unwrap_or(0))
}

/// The flat index of the element whose named-axis coordinates are `at`.
#[inline]
pub(super) fn flat<const N: usize>(strides: &[usize], order: [usize; N], at: [usize; N]) -> usize {
    order
        .iter()
        .zip(at)
        .map(|(&a, i)| strides.get(a).copied().unwrap_or(0).saturating_mul(i))
        .fold(0usize, usize::saturating_add)
}

/// Reads a SLEAP analysis file: `/tracks` with its node and track names, and the scores
/// and occupancy when present.
pub(super) fn read_sleap(
    cx: &Cx<'_>,
    root: &Group,
    datasets: &[String],
) -> Result<WinAnalyzeExport, IngestError> {
    let has = |name: &str| datasets.iter().any(|d| d == name);
    let open = |name: &str| {
        root.dataset(name)
            .map_err(|e| cx.h5(&format!("/{name}"), e))
    };

    let tracks_ds = open("tracks")?;
    let (shape, order) = tracks_layout(cx, &tracks_ds)?;
    let [n_tracks, _, n_nodes, n_frames] = sizes(&shape, order);
    if !has("node_names") {
        return Err(cx.err("/node_names", "missing; expected the skeleton's node names"));
    }
    let nodes = node_names(cx, &open("node_names")?, &shape, n_nodes)?;
    let tracks = track_names(cx, root, has("track_names"), n_tracks)?;
    let n_frames_u32 = check_sleap_size(cx, n_tracks, n_nodes, n_frames)?;
    let data = cx.read_f64(&tracks_ds, "/tracks", &shape)?;
    let scores = if has("point_scores") {
        Some(point_scores(
            cx,
            &open("point_scores")?,
            [n_tracks, n_nodes, n_frames],
        )?)
    } else {
        None
    };
    let mut warnings = Vec::new();
    let occupancy = if has("track_occupancy") {
        occupancy_summary(
            cx,
            &open("track_occupancy")?,
            &tracks,
            n_frames,
            &mut warnings,
        )
    } else {
        None
    };
    let tracks_data = TracksData {
        data: &data,
        strides: strides(&shape),
        order,
        n_frames,
    };
    let (points, header) = sleap_points(&tracks, &nodes, &tracks_data, scores.as_ref());
    let pairs = sleap_pairs(root, &tracks, occupancy, &mut warnings);
    Ok(export(
        header,
        pairs,
        TextFormat::SleapH5,
        (0..n_frames_u32).collect(),
        points,
        warnings,
    ))
}

/// The shape of `/tracks` (4 axes) and the axis order of (tracks, xy, nodes, frames),
/// whose xy axis must have 2 entries.
fn tracks_layout(
    cx: &Cx<'_>,
    tracks_ds: &Dataset,
) -> Result<(Vec<usize>, [usize; 4]), IngestError> {
    let shape = cx.shape_of_rank(tracks_ds, "/tracks", 4, "tracks, xy, nodes, frames")?;
    let order = axis_order(cx, tracks_ds, "/tracks", TRACKS_LEGACY)?;
    let [_, n_xy, _, _] = sizes(&shape, order);
    if n_xy != 2 {
        return Err(cx.err(
            "/tracks",
            format!("shape {shape:?}: the xy axis has {n_xy} entries; expected 2 (x, y)"),
        ));
    }
    Ok((shape, order))
}

/// `/node_names`, one per node of `/tracks` (of `shape`).
fn node_names(
    cx: &Cx<'_>,
    ds: &Dataset,
    shape: &[usize],
    n_nodes: usize,
) -> Result<Vec<String>, IngestError> {
    let nodes = cx.read_names(ds, "/node_names")?;
    if nodes.len() != n_nodes {
        return Err(cx.err(
            "/node_names",
            format!(
                "{} names, but /tracks {shape:?} has {n_nodes} nodes; expected one name per node",
                nodes.len()
            ),
        ));
    }
    Ok(nodes)
}

/// Checks the size of `/tracks`: at most [`MAX_POINTS`] points, fewer than 2^32 frames
/// (returned as `u32`), and not empty.
fn check_sleap_size(
    cx: &Cx<'_>,
    n_tracks: usize,
    n_nodes: usize,
    n_frames: usize,
) -> Result<u32, IngestError> {
    if n_tracks.saturating_mul(n_nodes) > MAX_POINTS {
        return Err(cx.err(
            "/tracks",
            format!("{n_tracks} tracks x {n_nodes} nodes; expected at most {MAX_POINTS} points"),
        ));
    }
    let n_frames_u32 = u32::try_from(n_frames).map_err(|_| {
        cx.err(
            "/tracks",
            format!("{n_frames} frames; expected fewer than 2^32"),
        )
    })?;
    if n_frames == 0 || n_tracks == 0 || n_nodes == 0 {
        return Err(IngestError::Empty {
            path: cx.path.to_path_buf(),
        });
    }
    Ok(n_frames_u32)
}

/// The values of `/tracks` with their strides and axis order.
struct TracksData<'a> {
    data: &'a [f64],
    strides: Vec<usize>,
    order: [usize; 4],
    n_frames: usize,
}

/// `/point_scores` with its strides and axis order (see [`point_scores`]).
type Scores = (Vec<f64>, Vec<usize>, [usize; 3]);

/// One point per track and node (tracks outer), its x, y and score per frame, and the
/// header labels of its three columns.
#[inline]
fn sleap_points(
    tracks: &[Option<String>],
    nodes: &[String],
    t_data: &TracksData<'_>,
    scores: Option<&Scores>,
) -> (Vec<PointTrack>, Vec<String>) {
    let TracksData {
        data,
        strides: st,
        order,
        n_frames,
    } = t_data;
    let (order, n_frames) = (*order, *n_frames);
    let mut points = Vec::with_capacity(tracks.len() * nodes.len());
    let mut header = Vec::with_capacity(tracks.len() * nodes.len() * 3);
    for (t, track) in tracks.iter().enumerate() {
        for (k, node) in nodes.iter().enumerate() {
            let coord = |c: usize| -> Vec<Option<f64>> {
                (0..n_frames)
                    .map(|f| present(data.get(flat(st, order, [t, c, k, f]))))
                    .collect()
            };
            let confidence = scores.map(|(values, st, order)| {
                (0..n_frames)
                    .map(|f| present(values.get(flat(st, *order, [t, k, f]))))
                    .collect()
            });
            for c in ["x", "y", "score"] {
                header.push(label(track.as_deref(), node, c));
            }
            points.push(PointTrack {
                name: node.clone(),
                unit: Some(Unit::Px),
                x: coord(0),
                y: coord(1),
                confidence,
                individual: track.clone(),
                camera: None,
            });
        }
    }
    (points, header)
}

/// The header pairs: the format, the named tracks, the occupancy summary, the sleap-io
/// file attributes.
fn sleap_pairs(
    root: &Group,
    tracks: &[Option<String>],
    occupancy: Option<String>,
    warnings: &mut Vec<String>,
) -> Vec<(String, String)> {
    let mut pairs = vec![("Format".to_owned(), SLEAP.to_owned())];
    let named: Vec<&str> = tracks.iter().flatten().map(String::as_str).collect();
    if !named.is_empty() {
        pairs.push(("Tracks".to_owned(), named.join(", ")));
    }
    if let Some(o) = occupancy {
        pairs.push(("Occupied frames".to_owned(), o));
    }
    pairs.extend(sleap_io_attrs(root, warnings));
    pairs
}

/// One individual per track: the names of `/track_names`, or `None` for the single
/// anonymous track of an untracked project (h5py stores its empty list as float64 (0,)).
fn track_names(
    cx: &Cx<'_>,
    root: &Group,
    present: bool,
    n_tracks: usize,
) -> Result<Vec<Option<String>>, IngestError> {
    let names = if present {
        let ds = root
            .dataset("track_names")
            .map_err(|e| cx.h5("/track_names", e))?;
        let shape = cx.bounded_shape(&ds, "/track_names")?;
        if shape.iter().product::<usize>() == 0 {
            Vec::new()
        } else {
            cx.read_names(&ds, "/track_names")?
        }
    } else {
        Vec::new()
    };
    if names.is_empty() {
        if n_tracks > 1 {
            return Err(cx.err(
                "/track_names",
                format!("empty, but /tracks has {n_tracks} tracks; expected one name per track"),
            ));
        }
        return Ok(vec![None; n_tracks]);
    }
    if names.len() != n_tracks {
        return Err(cx.err(
            "/track_names",
            format!(
                "{} names, but /tracks has {n_tracks} tracks; expected one name per track",
                names.len()
            ),
        ));
    }
    Ok(names.into_iter().map(Some).collect())
}

/// `/point_scores` with its strides and axis order, checked against `/tracks`'s
/// (tracks, nodes, frames).
fn point_scores(cx: &Cx<'_>, ds: &Dataset, expected: [usize; 3]) -> Result<Scores, IngestError> {
    let object = "/point_scores";
    let shape = cx.shape_of_rank(ds, object, 3, "tracks, nodes, frames")?;
    let order = axis_order(cx, ds, object, SCORES_LEGACY)?;
    if sizes(&shape, order) != expected {
        return Err(cx.err(
            object,
            format!(
                "shape {shape:?}; expected {expected:?} tracks, nodes, frames like /tracks \
                 (in the order of its `dims`, if any)"
            ),
        ));
    }
    let values = cx.read_f64(ds, object, &shape)?;
    Ok((values, strides(&shape), order))
}

/// `/track_occupancy` as information (`track_0: 290 of 301`): SLEAP marks the frames
/// where a track has an instance, but the coordinates say the same, so no frame is
/// dropped. A damaged occupancy matrix is only a warning.
fn occupancy_summary(
    cx: &Cx<'_>,
    ds: &Dataset,
    tracks: &[Option<String>],
    n_frames: usize,
    warnings: &mut Vec<String>,
) -> Option<String> {
    let object = "/track_occupancy";
    let n_tracks = tracks.len();
    let read = || -> Result<String, IngestError> {
        let shape = cx.shape_of_rank(ds, object, 2, "frames, tracks")?;
        let order = axis_order(cx, ds, object, OCCUPANCY_LEGACY)?;
        if sizes(&shape, order) != [n_frames, n_tracks] {
            return Err(cx.err(
                object,
                format!("shape {shape:?}; expected ({n_frames} frames, {n_tracks} tracks)"),
            ));
        }
        let values = cx.read_f64(ds, object, &shape)?;
        let st = strides(&shape);
        Ok((0..n_tracks)
            .map(|t| {
                let n = (0..n_frames)
                    .filter(|&f| {
                        values
                            .get(flat(&st, order, [f, t]))
                            .is_some_and(|&v| v != 0.0)
                    })
                    .count();
                match tracks.get(t).and_then(Option::as_deref) {
                    Some(name) => format!("{name}: {n} of {n_frames}"),
                    None => format!("{n} of {n_frames}"),
                }
            })
            .collect::<Vec<_>>()
            .join(", "))
    };
    match read() {
        Ok(s) => Some(s),
        Err(e) => {
            warnings.push(format!("ignored (information only): {e}"));
            None
        }
    }
}

/// The sleap-io file attributes worth showing (`preset`, `format`, `sleap_io_version`).
fn sleap_io_attrs(root: &Group, warnings: &mut Vec<String>) -> Vec<(String, String)> {
    let Ok(attrs) = root.attrs() else {
        warnings.push("the file attributes could not be read".into());
        return Vec::new();
    };
    ["preset", "format", "sleap_io_version"]
        .into_iter()
        .filter_map(|key| {
            let value = attrs.get(key).and_then(attr_text)?;
            if value.len() > MAX_NAME_BYTES || value.chars().any(char::is_control) {
                warnings.push(format!(
                    "file attribute `{key}` is not short printable text; ignored"
                ));
                return None;
            }
            Some((key.to_owned(), value.to_owned()))
        })
        .collect()
}
