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

mod common;
mod deeplabcut;
mod layout;
mod sleap;

use std::path::Path;

use hdf5_pure::{File, Group};

use crate::error::IngestError;
use crate::winanalyze::WinAnalyzeExport;

use common::Cx;
use deeplabcut::{pandas_group, read_deeplabcut};
use sleap::read_sleap;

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

#[cfg(test)]
mod tests {
    use hdf5_pure::{AttrValue, Datatype};

    use super::common::{Cx, strides};
    use super::deeplabcut::body_parts;
    use super::sleap::flat;
    use super::*;
    use crate::winanalyze::TextFormat;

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
