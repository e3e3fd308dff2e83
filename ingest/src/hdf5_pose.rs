//! Pose files in HDF5: DeepLabCut `.h5` and SLEAP `.analysis.h5`, read with the pure-Rust
//! `hdf5-pure` crate (no C library). Which one a file is comes from its content.
//!
//! **SLEAP analysis HDF5** (SLEAP <= 1.4 "Export Analysis HDF5", sleap-io
//! `save_analysis_h5`): datasets at the root,
//!
//! ```text
//! /tracks          float64 (n_tracks, 2, n_nodes, n_frames)   NaN = missing
//! /point_scores    float64 (n_tracks, n_nodes, n_frames)      optional; may exceed 1
//! /node_names      strings (n_nodes,)
//! /track_names     strings (n_tracks,), or an empty float64 (0,) when untracked
//! /track_occupancy uint8   (n_frames, n_tracks)               information only
//! ```
//!
//! The legacy writer transposes every matrix for MATLAB, so h5py (and this reader) sees
//! the frame axis last. sleap-io stores a JSON `dims` attribute on each array
//! (`["frame", "track", "node", "xy"]` for its `standard` preset); when present it gives
//! the axis order. One point per track and node; frames are 0..n_frames.
//!
//! **DeepLabCut** (`DataFrame.to_hdf(key="df_with_missing", format="table")`, PyTables):
//!
//! ```text
//! /df_with_missing                 group; attributes pandas_type, non_index_axes, info, ...
//! /df_with_missing/table           compound records {index: int64, values_block_0: f64[n]}
//!   @values_block_0_kind           pickle (protocol 0): [(scorer, bodypart, coord), ...]
//! ```
//!
//! Column labels are `(scorer, bodypart, coord)` tuples, `(scorer, individual, bodypart,
//! coord)` for multi-animal projects, read with the safe [`crate::pickle0`] reader (it
//! refuses anything but plain data). `index` is the frame number. Any single top-level
//! group holding a pandas table is accepted, not only `df_with_missing`.
//!
//! Files are untrusted: every dataset's declared size is checked against what the file
//! could hold before it is read (`hdf5-pure` allocates the declared size up front), every
//! shape against the others, and names are refused when they hold control characters or
//! are longer than [`MAX_NAME_BYTES`]. Coordinates are image pixels, y down.

use std::path::Path;

use hdf5_pure::{
    AttrValue, Dataset, Datatype, DatatypeByteOrder, File, Group, VlenStringReadOptions,
};

use crate::encoding::TextEncoding;
use crate::error::IngestError;
use crate::pickle0::{self, Value};
use crate::tracker_text::tracker_dialect;
use crate::winanalyze::{PointTrack, Separator, TextFormat, Unit, WinAnalyzeExport};

/// HDF5 signature.
pub const HDF5_MAGIC: &[u8; 8] = b"\x89HDF\r\n\x1a\n";

/// Longest body part, node, track or individual name accepted, in bytes.
pub const MAX_NAME_BYTES: usize = 200;

const SLEAP: &str = "SLEAP analysis HDF5";
const DLC: &str = "DeepLabCut pose estimates (HDF5)";
const HDF5: &str = "HDF5";

/// gzip at level 9 shrinks constant data up to ~1030:1; a dataset declaring more than
/// this many bytes per file byte cannot be real.
const MAX_EXPANSION: u64 = 1100;
/// Largest dataset read at all.
const MAX_DATASET_BYTES: u64 = 1 << 30;
/// Most points (tracks x nodes, or DeepLabCut columns) accepted: far above any project,
/// low enough that a hostile shape cannot make the point list itself huge.
const MAX_POINTS: usize = 100_000;

/// Whether `bytes` starts with the HDF5 signature (at 0 or, after a user block, at 512,
/// 1024, 2048, ...).
pub fn is_hdf5(bytes: &[u8]) -> bool {
    let mut at = 0usize;
    loop {
        match bytes.get(at..at.saturating_add(HDF5_MAGIC.len())) {
            Some(s) if s == HDF5_MAGIC => return true,
            Some(_) => {}
            None => return false,
        }
        at = if at == 0 { 512 } else { at.saturating_mul(2) };
    }
}

/// Reads a DeepLabCut `.h5` or SLEAP `.analysis.h5` from memory (`path` only for
/// messages); recognises which from the content.
pub fn read_hdf5_pose(bytes: &[u8], path: &Path) -> Result<WinAnalyzeExport, IngestError> {
    if bytes.is_empty() {
        return Err(IngestError::Empty {
            path: path.to_path_buf(),
        });
    }
    let mut cx = Cx {
        path,
        format: HDF5,
        file_len: bytes.len() as u64,
    };
    if !is_hdf5(bytes) {
        return Err(cx.err("/", "no HDF5 signature; expected an HDF5 file"));
    }
    let file = File::from_bytes(bytes.to_vec())
        .map_err(|e| cx.err("/", format!("not a readable HDF5 file: {e}")))?;
    let root = file.root();
    let datasets = root.datasets().map_err(|e| cx.h5("/", e))?;
    if datasets.iter().any(|d| d == "tracks") {
        cx.format = SLEAP;
        return read_sleap(&cx, &root, &datasets);
    }
    if let Some(key) = pandas_group(&root) {
        cx.format = DLC;
        return read_deeplabcut(&cx, &root, &key);
    }
    if let Some(key) = pandas_fixed_group(&root) {
        return Err(cx.err(
            format!("/{key}"),
            "a pandas DataFrame in pandas' fixed format, as DeepLabCut 2.3 and later write \
             labelled data (`CollectedData_<scorer>.h5`); read its CSV twin \
             `CollectedData_<scorer>.csv` beside it, which holds the same labels",
        ));
    }
    Err(cx.err(
        "/",
        "neither a SLEAP analysis file (no /tracks) nor a DeepLabCut pose table (no \
         /df_with_missing/table); expected one of them",
    ))
}

/// The top-level group of a DataFrame in pandas' fixed format (`block0_values` beside the
/// axis datasets: `axis0`, or `axis0_level0`, `axis0_label0`, ... for a MultiIndex), if
/// there is one.
fn pandas_fixed_group(root: &Group) -> Option<String> {
    root.groups().ok()?.into_iter().find(|g| {
        root.group(g).and_then(|g| g.datasets()).is_ok_and(|d| {
            d.iter().any(|d| d == "block0_values") && d.iter().any(|d| d.starts_with("axis0"))
        })
    })
}

// ------------------------------------------------------------------------------------------
// Shared: errors, bounded reads, names
// ------------------------------------------------------------------------------------------

/// What every error needs: the file, the layout it is read as, the file size (the bound
/// on declared sizes).
struct Cx<'a> {
    path: &'a Path,
    format: &'static str,
    file_len: u64,
}

impl Cx<'_> {
    fn err(&self, object: impl Into<String>, message: impl Into<String>) -> IngestError {
        IngestError::Hdf5 {
            path: self.path.to_path_buf(),
            format: self.format,
            object: object.into(),
            message: message.into(),
        }
    }

    /// An error of `hdf5-pure` (a damaged file) on `object`.
    fn h5(&self, object: &str, e: hdf5_pure::Error) -> IngestError {
        self.err(object, format!("cannot be read (damaged file?): {e}"))
    }

    /// The shape of `ds`, refused when the data it declares could not come from this file:
    /// `hdf5-pure` allocates shape x element size before decoding, so a corrupt dataspace
    /// would otherwise abort the process.
    fn bounded_shape(&self, ds: &Dataset, object: &str) -> Result<Vec<usize>, IngestError> {
        let shape = ds.shape().map_err(|e| self.h5(object, e))?;
        let element = ds.element_size().map_err(|e| self.h5(object, e))?;
        let bytes = shape.iter().try_fold(element, |acc, &d| acc.checked_mul(d));
        let limit = self
            .file_len
            .saturating_mul(MAX_EXPANSION)
            .min(MAX_DATASET_BYTES);
        match bytes {
            Some(n) if n <= limit => {}
            _ => {
                let n = bytes.map_or_else(|| "more than 2^64".to_owned(), |n| n.to_string());
                return Err(self.err(
                    object,
                    format!(
                        "shape {shape:?} declares {n} bytes, more than the file can hold \
                         ({} bytes, at most {limit} decompressed)",
                        self.file_len
                    ),
                ));
            }
        }
        shape
            .iter()
            .map(|&d| usize::try_from(d))
            .collect::<Result<_, _>>()
            .map_err(|_| self.err(object, "shape does not fit this platform"))
    }

    /// The shape of `ds`, which must have `rank` axes.
    fn shape_of_rank(
        &self,
        ds: &Dataset,
        object: &str,
        rank: usize,
        what: &str,
    ) -> Result<Vec<usize>, IngestError> {
        let shape = self.bounded_shape(ds, object)?;
        if shape.len() != rank {
            return Err(self.err(
                object,
                format!(
                    "shape {shape:?} has {} axes; expected {rank} ({what})",
                    shape.len()
                ),
            ));
        }
        Ok(shape)
    }

    /// All values of a numeric dataset as f64, checked to be as many as its shape says.
    fn read_f64(
        &self,
        ds: &Dataset,
        object: &str,
        shape: &[usize],
    ) -> Result<Vec<f64>, IngestError> {
        let values = ds.read_f64().map_err(|e| self.h5(object, e))?;
        let expected: usize = shape.iter().product();
        if values.len() != expected {
            return Err(self.err(
                object,
                format!(
                    "holds {} values; expected {expected} for shape {shape:?}",
                    values.len()
                ),
            ));
        }
        Ok(values)
    }

    /// A 1-D dataset of names (fixed-length or variable-length strings), each checked.
    fn read_names(&self, ds: &Dataset, object: &str) -> Result<Vec<String>, IngestError> {
        let shape = self.shape_of_rank(ds, object, 1, "one name per entry")?;
        let n = shape.first().copied().unwrap_or(0);
        if n > MAX_POINTS {
            return Err(self.err(object, format!("{n} names; expected at most {MAX_POINTS}")));
        }
        let names = match ds.datatype().map_err(|e| self.h5(object, e))? {
            Datatype::String { .. } => ds.read_string().map_err(|e| self.h5(object, e))?,
            Datatype::VariableLength {
                is_string: true, ..
            } => {
                // Heap references may all point at one large object: bound the payload.
                let limits = VlenStringReadOptions::new()
                    .with_max_elements(n)
                    .with_max_payload_bytes(n.saturating_mul(MAX_NAME_BYTES + 1));
                ds.read_vlen_strings(limits)
                    .map_err(|e| self.h5(object, e))?
            }
            other => {
                return Err(self.err(
                    object,
                    format!("has datatype {}; expected strings", type_name(&other)),
                ));
            }
        };
        if names.len() != n {
            return Err(self.err(object, format!("holds {} names; expected {n}", names.len())));
        }
        for (k, name) in names.iter().enumerate() {
            self.check_name(object, &format!("entry {k}"), name)?;
        }
        if let Some(dup) = first_duplicate(&names) {
            return Err(self.err(
                object,
                format!("`{dup}` appears twice; expected distinct names"),
            ));
        }
        Ok(names)
    }

    /// A name from the file is untrusted text: it ends up in messages, reports and
    /// column headers (never in a path), so it must be short and printable.
    fn check_name(&self, object: &str, which: &str, name: &str) -> Result<(), IngestError> {
        let bad = if name.is_empty() {
            Some("is empty".to_owned())
        } else if name.len() > MAX_NAME_BYTES {
            Some(format!("is {} bytes long", name.len()))
        } else {
            name.chars()
                .find(|c| c.is_control())
                .map(|c| format!("holds the control character U+{:04X}", u32::from(c)))
        };
        match bad {
            None => Ok(()),
            Some(why) => Err(self.err(
                object,
                format!(
                    "{which}: the name `{}` {why}; expected printable text of at most \
                     {MAX_NAME_BYTES} bytes",
                    name.chars().take(40).collect::<String>().escape_default()
                ),
            )),
        }
    }
}

/// The first name that occurs twice.
fn first_duplicate(names: &[String]) -> Option<&str> {
    let mut seen = std::collections::HashSet::new();
    names
        .iter()
        .find(|n| !seen.insert(n.as_str()))
        .map(String::as_str)
}

/// A short name of an HDF5 datatype class, for messages.
fn type_name(t: &Datatype) -> &'static str {
    match t {
        Datatype::FixedPoint { .. } => "integer",
        Datatype::FloatingPoint { .. } => "float",
        Datatype::String { .. } => "string",
        Datatype::Compound { .. } => "compound",
        Datatype::Array { .. } => "array",
        Datatype::VariableLength { .. } => "variable-length",
        Datatype::Enumeration { .. } => "enum",
        _ => "other",
    }
}

/// The text of a string attribute.
fn attr_text(v: &AttrValue) -> Option<&str> {
    match v {
        AttrValue::String(s)
        | AttrValue::AsciiString(s)
        | AttrValue::VarLenString(s)
        | AttrValue::VarLenAsciiString(s) => Some(s),
        AttrValue::StringSized { value, .. } | AttrValue::AsciiStringSized { value, .. } => {
            Some(value)
        }
        _ => None,
    }
}

/// A value that is a coordinate or score: NaN (and inf, only in damaged data) is missing.
#[inline]
fn present(v: Option<&f64>) -> Option<f64> {
    v.copied().filter(|v| v.is_finite())
}

/// Row-major strides of `shape`.
fn strides(shape: &[usize]) -> Vec<usize> {
    let mut out = vec![1usize; shape.len()];
    for i in (0..shape.len().saturating_sub(1)).rev() {
        let next = out.get(i + 1).copied().unwrap_or(1);
        let dim = shape.get(i + 1).copied().unwrap_or(1);
        if let Some(s) = out.get_mut(i) {
            *s = next.saturating_mul(dim);
        }
    }
    out
}

/// The export every HDF5 reader returns: frames, record numbers as "lines", pixel dialect.
fn export(
    header: Vec<String>,
    pairs: Vec<(String, String)>,
    format: TextFormat,
    frames: Vec<u32>,
    points: Vec<PointTrack>,
    warnings: Vec<String>,
) -> WinAnalyzeExport {
    // There are no text lines: the 1-based record (frame row) number stands in, so
    // messages about a row name something the user can find with h5py / pandas.
    let row_lines = (1..=frames.len()).collect();
    WinAnalyzeExport {
        // No text, so the line ending is the default; header line 0 = no header line.
        dialect: tracker_dialect(
            "",
            (TextEncoding::Utf8, false),
            (Separator::Comma, false),
            Some(Unit::Px),
            0,
            header,
            pairs,
            format,
        ),
        time: None,
        frame: Some(frames),
        points,
        extras: Vec::new(),
        row_lines,
        warnings,
    }
}

/// The header label of a point's coordinate, keyed like the fixtures:
/// `individual/bodypart coord` or `bodypart coord`.
fn label(individual: Option<&str>, name: &str, coord: &str) -> String {
    match individual {
        Some(i) => format!("{i}/{name} {coord}"),
        None => format!("{name} {coord}"),
    }
}

// ------------------------------------------------------------------------------------------
// SLEAP
// ------------------------------------------------------------------------------------------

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
fn flat<const N: usize>(strides: &[usize], order: [usize; N], at: [usize; N]) -> usize {
    order
        .iter()
        .zip(at)
        .map(|(&a, i)| strides.get(a).copied().unwrap_or(0).saturating_mul(i))
        .fold(0usize, usize::saturating_add)
}

fn read_sleap(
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
    let shape = cx.shape_of_rank(&tracks_ds, "/tracks", 4, "tracks, xy, nodes, frames")?;
    let order = axis_order(cx, &tracks_ds, "/tracks", TRACKS_LEGACY)?;
    let [n_tracks, n_xy, n_nodes, n_frames] = sizes(&shape, order);
    if n_xy != 2 {
        return Err(cx.err(
            "/tracks",
            format!("shape {shape:?}: the xy axis has {n_xy} entries; expected 2 (x, y)"),
        ));
    }
    if !has("node_names") {
        return Err(cx.err("/node_names", "missing; expected the skeleton's node names"));
    }
    let nodes = cx.read_names(&open("node_names")?, "/node_names")?;
    if nodes.len() != n_nodes {
        return Err(cx.err(
            "/node_names",
            format!(
                "{} names, but /tracks {shape:?} has {n_nodes} nodes; expected one name per node",
                nodes.len()
            ),
        ));
    }
    let tracks = track_names(cx, root, has("track_names"), n_tracks)?;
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

    let st = strides(&shape);
    let mut points = Vec::with_capacity(n_tracks * n_nodes);
    let mut header = Vec::with_capacity(n_tracks * n_nodes * 3);
    for (t, track) in tracks.iter().enumerate() {
        for (k, node) in nodes.iter().enumerate() {
            let coord = |c: usize| -> Vec<Option<f64>> {
                (0..n_frames)
                    .map(|f| present(data.get(flat(&st, order, [t, c, k, f]))))
                    .collect()
            };
            let confidence = scores.as_ref().map(|(values, st, order)| {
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

    let mut pairs = vec![("Format".to_owned(), SLEAP.to_owned())];
    let named: Vec<&str> = tracks.iter().flatten().map(String::as_str).collect();
    if !named.is_empty() {
        pairs.push(("Tracks".to_owned(), named.join(", ")));
    }
    if let Some(o) = occupancy {
        pairs.push(("Occupied frames".to_owned(), o));
    }
    pairs.extend(sleap_io_attrs(root, &mut warnings));
    Ok(export(
        header,
        pairs,
        TextFormat::SleapH5,
        (0..n_frames_u32).collect(),
        points,
        warnings,
    ))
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
#[allow(clippy::type_complexity)]
fn point_scores(
    cx: &Cx<'_>,
    ds: &Dataset,
    expected: [usize; 3],
) -> Result<(Vec<f64>, Vec<usize>, [usize; 3]), IngestError> {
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

// ------------------------------------------------------------------------------------------
// DeepLabCut
// ------------------------------------------------------------------------------------------

/// The top-level group holding the pandas table: `df_with_missing` (what DeepLabCut
/// writes), else the only group with a `table` dataset (another `to_hdf` key).
fn pandas_group(root: &Group) -> Option<String> {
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

/// A float column block of the table (`values_block_<k>`): where it sits in a record.
#[derive(Debug)]
struct Block {
    name: String,
    offset: usize,
    /// Columns in the block.
    count: usize,
    /// 4 or 8.
    width: usize,
    big_endian: bool,
}

/// The integer `index` field.
#[derive(Debug)]
struct IndexField {
    offset: usize,
    width: usize,
    signed: bool,
    big_endian: bool,
}

/// Where one body part's coordinates are (global column numbers).
#[derive(Debug)]
struct Part {
    individual: Option<String>,
    bodypart: String,
    x: Option<usize>,
    y: Option<usize>,
    likelihood: Option<usize>,
}

fn read_deeplabcut(cx: &Cx<'_>, root: &Group, key: &str) -> Result<WinAnalyzeExport, IngestError> {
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

    let raw = table.read_raw().map_err(|e| cx.h5(&object, e))?;
    if Some(raw.len()) != n_rows.checked_mul(record) {
        return Err(cx.err(
            &object,
            format!(
                "holds {} bytes; expected {n_rows} records of {record} bytes",
                raw.len()
            ),
        ));
    }
    let frames = frame_numbers(cx, &object, &raw, record, n_rows, &index)?;
    // Global column -> (block, column within it).
    let locate = |c: usize| -> Option<(&Block, usize)> {
        let mut c = c;
        for b in &blocks {
            if c < b.count {
                return Some((b, c));
            }
            c -= b.count;
        }
        None
    };
    let column = |c: usize| -> Vec<Option<f64>> {
        let Some((b, j)) = locate(c) else {
            return vec![None; n_rows];
        };
        (0..n_rows)
            .map(|r| {
                let at = r * record + b.offset + j * b.width;
                raw.get(at..at + b.width)
                    .and_then(|s| float(s, b.big_endian))
                    .filter(|v| v.is_finite())
            })
            .collect()
    };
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

    if !ignored.is_empty() {
        warnings.push(format!(
            "DeepLabCut coords other than x, y, likelihood were ignored: {}",
            ignored.join(", ")
        ));
    }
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
    Ok(export(
        header,
        pairs,
        TextFormat::DeepLabCutH5,
        frames,
        points,
        warnings,
    ))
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

/// The record size, the `index` field and the `values_block_<k>` fields (in k order) of
/// the table's compound type, each checked to lie inside the record.
fn record_layout(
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
    let big = |o: &DatatypeByteOrder| matches!(o, DatatypeByteOrder::BigEndian);
    let inside = |name: &str, offset: u64, len: usize| -> Result<usize, IngestError> {
        let offset = usize::try_from(offset).unwrap_or(usize::MAX);
        match offset.checked_add(len) {
            Some(end) if end <= record => Ok(offset),
            _ => Err(cx.err(
                object,
                format!("field `{name}` lies outside the {record}-byte record"),
            )),
        }
    };
    let mut index = None;
    let mut blocks: Vec<(u64, Block)> = Vec::new();
    for m in &members {
        if m.name == "index" {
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
            index = Some(IndexField {
                offset: inside("index", m.byte_offset, width)?,
                width,
                signed: layout.signed,
                big_endian: big(byte_order),
            });
        } else if let Some(k) = m.name.strip_prefix("values_block_") {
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
            blocks.push((
                k,
                Block {
                    name: m.name.clone(),
                    offset: inside(&m.name, m.byte_offset, len)?,
                    count,
                    width,
                    big_endian: big(byte_order),
                },
            ));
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

/// The frame number of every record: `index`, non-negative, below 2^32 and strictly
/// increasing.
fn frame_numbers(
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
        let value: i128 = if index.big_endian {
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
        };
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
fn body_parts(
    cx: &Cx<'_>,
    object: &str,
    labels: &[Vec<String>],
    levels: Option<&[String]>,
) -> Result<(Vec<Part>, Vec<String>, Vec<String>), IngestError> {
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
    let (scorer, individual, bodypart, coord) = match (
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
    };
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

#[cfg(test)]
mod tests {
    use super::*;

    // Guards recognition: the signature, at 0 or after a user block.
    #[test]
    fn signature() {
        assert!(is_hdf5(b"\x89HDF\r\n\x1a\n rest"));
        let mut ub = vec![0u8; 512];
        ub.extend_from_slice(HDF5_MAGIC);
        assert!(is_hdf5(&ub));
        assert!(!is_hdf5(b"\x89HDF"));
        assert!(!is_hdf5(b"scorer,DLC\n"));
    }

    // Guards the errors: empty, not HDF5, truncated HDF5 all name the problem, no panic.
    #[test]
    fn not_hdf5_errors() {
        let p = Path::new("a.h5");
        assert!(matches!(
            read_hdf5_pose(b"", p),
            Err(IngestError::Empty { .. })
        ));
        let e = read_hdf5_pose(b"hello", p).expect_err("text");
        assert!(e.to_string().contains("no HDF5 signature"), "{e}");
        let mut trunc = HDF5_MAGIC.to_vec();
        trunc.extend_from_slice(&[0; 40]);
        let e = read_hdf5_pose(&trunc, p).expect_err("truncated");
        assert!(matches!(e, IngestError::Hdf5 { .. }), "{e}");
    }

    // Guards the axis bookkeeping: legacy and `dims` orders address the same element.
    #[test]
    fn strides_and_flat_index() {
        let st = strides(&[2, 3, 4]);
        assert_eq!(st, vec![12, 4, 1]);
        // Named axes (a, b, c) stored as (c, a, b): shape (4, 2, 3).
        let st = strides(&[4, 2, 3]);
        assert_eq!(flat(&st, [1, 2, 0], [1, 2, 3]), 3 * 6 + 3 + 2);
    }

    // Guards name checks: control characters and long names are refused.
    #[test]
    fn names_checked() {
        let cx = Cx {
            path: Path::new("a.h5"),
            format: SLEAP,
            file_len: 1,
        };
        assert!(cx.check_name("/node_names", "entry 0", "seg01").is_ok());
        assert!(
            cx.check_name("/node_names", "entry 0", "a\u{1b}[2J")
                .is_err()
        );
        assert!(
            cx.check_name("/node_names", "entry 0", &"n".repeat(201))
                .is_err()
        );
        assert!(cx.check_name("/node_names", "entry 0", "").is_err());
    }

    // Guards the DLC column grouping: individuals, ignored coords, a missing y.
    #[test]
    fn body_parts_grouping() {
        let cx = Cx {
            path: Path::new("a.h5"),
            format: DLC,
            file_len: 1,
        };
        let l = |v: &[&str]| v.iter().map(|s| (*s).to_owned()).collect::<Vec<_>>();
        let labels = vec![
            l(&["S", "r", "a", "x"]),
            l(&["S", "r", "a", "y"]),
            l(&["S", "r", "a", "likelihood"]),
            l(&["S", "r", "a", "x_var"]),
            l(&["S", "single", "b", "x"]),
            l(&["S", "single", "b", "y"]),
        ];
        let (parts, scorers, ignored) = body_parts(&cx, "/t", &labels, None).expect("parts");
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[1].individual.as_deref(), Some("single"));
        assert_eq!(
            (parts[0].x, parts[0].y, parts[0].likelihood),
            (Some(0), Some(1), Some(2))
        );
        assert_eq!(scorers, vec!["S"]);
        assert_eq!(ignored, vec!["x_var"]);
        let e = body_parts(&cx, "/t", &labels[..1], None).expect_err("no y");
        assert!(e.to_string().contains("no y column"), "{e}");
    }

    fn sleap_file(nodes: &[&str], dims: Option<&str>) -> Vec<u8> {
        let mut b = hdf5_pure::FileBuilder::new();
        // Two tracks, 3 nodes, 4 frames, legacy axes (track, xy, node, frame);
        // value = 1000 t + 100 xy + 10 node + frame, NaN at track 1 node 2 frame 3.
        let mut data = Vec::new();
        for t in 0..2 {
            for c in 0..2 {
                for k in 0..3 {
                    for f in 0..4 {
                        let v = (1000 * t + 100 * c + 10 * k + f) as f64;
                        data.push(if (t, k, f) == (1, 2, 3) { f64::NAN } else { v });
                    }
                }
            }
        }
        let ds = b
            .create_dataset("tracks")
            .with_f64_data(&data)
            .with_shape(&[2, 2, 3, 4]);
        if let Some(d) = dims {
            ds.set_attr("dims", AttrValue::VarLenString(d.into()));
        }
        b.create_dataset("node_names")
            .with_ascii_strings(nodes)
            .expect("names");
        b.create_dataset("track_names")
            .with_ascii_strings(&["a", "b"])
            .expect("names");
        b.finish().expect("file")
    }

    // Guards the SLEAP layout: two tracks, sleap-io `dims` in the matlab order, no
    // point_scores (confidence None), NaN as a gap.
    #[test]
    fn sleap_two_tracks_without_scores() {
        let bytes = sleap_file(
            &["n0", "n1", "n2"],
            Some(r#"["track", "xy", "node", "frame"]"#),
        );
        let e = read_hdf5_pose(&bytes, Path::new("s.h5")).expect("read");
        assert_eq!(e.dialect.format, TextFormat::SleapH5);
        assert_eq!(e.frame, Some(vec![0, 1, 2, 3]));
        assert_eq!(e.n_rows(), 4);
        assert_eq!(e.points.len(), 6);
        let p = &e.points[5];
        assert_eq!(
            (p.name.as_str(), p.individual.as_deref()),
            ("n2", Some("b"))
        );
        assert_eq!(p.x, vec![Some(1020.0), Some(1021.0), Some(1022.0), None]);
        assert_eq!(p.y[0], Some(1120.0));
        assert_eq!(p.confidence, None);
        // A `dims` that does not name the axes is an error naming the attribute.
        let bytes = sleap_file(&["n0", "n1", "n2"], Some(r#"["a", "b", "c", "d"]"#));
        let err = read_hdf5_pose(&bytes, Path::new("s.h5")).expect_err("dims");
        assert!(err.to_string().contains("/tracks @dims"), "{err}");
    }

    // Guards shape checks and untrusted names: a node count mismatch and a control
    // character are errors naming /node_names.
    #[test]
    fn sleap_bad_nodes() {
        let err =
            read_hdf5_pose(&sleap_file(&["n0", "n1"], None), Path::new("s.h5")).expect_err("count");
        assert!(err.to_string().contains("`/node_names`: 2 names"), "{err}");
        let err = read_hdf5_pose(
            &sleap_file(&["n0", "n\u{7}", "n2"], None),
            Path::new("s.h5"),
        )
        .expect_err("control");
        assert!(err.to_string().contains("control character"), "{err}");
    }

    // Guards the message for DeepLabCut 2.3+ labelled data (pandas' fixed format, a
    // MultiIndex over `block0_values`): it names the group and the CSV twin to read.
    #[test]
    fn pandas_fixed_format_points_to_the_csv() {
        let mut b = hdf5_pure::FileBuilder::new();
        let mut g = b.create_group("df_with_missing");
        g.create_dataset("axis0_level0")
            .with_ascii_strings(&["dlc"])
            .expect("level");
        g.create_dataset("block0_values")
            .with_f64_data(&[1.0, 2.0])
            .with_shape(&[1, 2]);
        b.add_group(g.finish());
        let bytes = b.finish().expect("file");
        let e = read_hdf5_pose(&bytes, Path::new("CollectedData_dlc.h5")).expect_err("fixed");
        let message = e.to_string();
        assert!(
            message.contains("/df_with_missing")
                && message.contains("fixed format")
                && message.contains("CollectedData_<scorer>.csv"),
            "{message}"
        );
    }

    // Guards the DeepLabCut layout: a multi-animal table under another key (`df`),
    // labels from `non_index_axes` when `values_block_0_kind` is missing, and an index
    // that must increase.
    #[test]
    fn deeplabcut_multi_animal_fallback_labels() {
        let table = |index: [i64; 2]| {
            let mut b = hdf5_pure::FileBuilder::new();
            let mut g = b.create_group("df");
            let dt = hdf5_pure::CompoundTypeBuilder::new()
                .i64_field("index")
                .field(
                    "values_block_0",
                    Datatype::Array {
                        base_type: Box::new(hdf5_pure::make_f64_type()),
                        dimensions: vec![4],
                    },
                )
                .build()
                .expect("type");
            let mut raw = Vec::new();
            for (r, i) in index.iter().enumerate() {
                raw.extend_from_slice(&i.to_le_bytes());
                for v in [1.0 + r as f64, 2.0, f64::NAN, 0.5] {
                    raw.extend_from_slice(&f64::to_le_bytes(v));
                }
            }
            g.create_dataset("table").with_compound_data(dt, raw, 2);
            let axes = "(lp0\n(I1\n(lp1\n(VS\np2\nVw1\np3\nVhead\np4\nVx\ntp5\na(g2\ng3\ng4\nVy\nta(g2\nVsingle\nVr\nVx\nta(g2\nVsingle\nVr\nVy\ntatp6\na.";
            g.set_attr("non_index_axes", AttrValue::AsciiString(axes.into()));
            b.add_group(g.finish());
            b.finish().expect("file")
        };
        let e = read_hdf5_pose(&table([0, 7]), Path::new("d.h5")).expect("read");
        assert_eq!(e.dialect.format, TextFormat::DeepLabCutH5);
        assert_eq!(e.frame, Some(vec![0, 7]));
        assert_eq!(e.points.len(), 2);
        assert_eq!(e.points[0].individual.as_deref(), Some("w1"));
        assert_eq!(e.points[0].x, vec![Some(1.0), Some(2.0)]);
        assert_eq!(e.points[0].confidence, None);
        assert_eq!(e.points[1].individual.as_deref(), Some("single"));
        assert_eq!(e.points[1].x, vec![None, None]);
        assert_eq!(e.points[1].y, vec![Some(0.5), Some(0.5)]);
        assert!(e.warnings.iter().any(|w| w.contains("non_index_axes")));
        assert!(
            e.dialect
                .metadata
                .pairs
                .contains(&("Individuals".into(), "w1, single".into()))
        );
        let err = read_hdf5_pose(&table([3, 3]), Path::new("d.h5")).expect_err("index");
        assert!(err.to_string().contains("field `index`, record 2"), "{err}");
    }
}
