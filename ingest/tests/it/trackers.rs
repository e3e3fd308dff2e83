//! Guards the tracker readers against files written by the tools' own libraries
//! (`fixtures/trackers/`, made by `make_fixtures.py` with pandas) and against damaged
//! files: values equal to what pandas reads, confidence cut-off, individuals, errors that
//! name file and line, no panic on mutated input.

use std::path::{Path, PathBuf};

use peristalsis_ingest::{
    IngestError, PointTrack, TextFormat, TrialMeta, WinAnalyzeExport, read_winanalyze,
    read_winanalyze_file, trial_from_export,
};
use proptest::prelude::*;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fixtures/trackers")
        .join(name)
}

fn expected(name: &str) -> serde_json::Value {
    let path = fixture(&format!("{name}.expected.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("json")
}

/// Values of one marker in an expected-JSON map (`null` is a gap).
fn series(map: &serde_json::Value, key: &str) -> Vec<Option<f64>> {
    map[key]
        .as_array()
        .unwrap_or_else(|| panic!("no series `{key}`"))
        .iter()
        .map(serde_json::Value::as_f64)
        .collect()
}

fn assert_close(got: &[Option<f64>], want: &[Option<f64>], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        match (g, w) {
            (Some(g), Some(w)) => assert!(
                (g - w).abs() <= 1e-9 * w.abs().max(1.0),
                "{what}[{i}]: {g} vs {w}"
            ),
            (None, None) => {}
            _ => panic!("{what}[{i}]: {g:?} vs {w:?}"),
        }
    }
}

/// The point of `bodypart` (of `individual`, when the file has several).
fn point<'a>(
    export: &'a WinAnalyzeExport,
    bodypart: &str,
    individual: Option<&str>,
) -> &'a PointTrack {
    export
        .points
        .iter()
        .find(|p| {
            p.name == bodypart && (individual.is_none() || p.individual.as_deref() == individual)
        })
        .unwrap_or_else(|| panic!("no body part `{bodypart}` ({individual:?})"))
}

/// The point of an expected-JSON key: `individual/bodypart` for files with individuals,
/// else the body part.
fn by_bodypart<'a>(export: &'a WinAnalyzeExport, key: &str) -> &'a PointTrack {
    match key.split_once('/') {
        Some((individual, bodypart)) => point(export, bodypart, Some(individual)),
        None => point(export, key, None),
    }
}

/// Reads fixture `name` and compares it with what the tool's own Python reader returned
/// (its `.expected.json`): frames, every body part, coordinate and score.
fn matches_expected(name: &str, format: TextFormat) {
    matches_expected_by(name, format, by_bodypart);
}

/// [`matches_expected`] with the tool's own naming of points (`find` maps a key of the
/// expected JSON to the point read); also the time column where the file has one.
fn matches_expected_by(
    name: &str,
    format: TextFormat,
    find: impl for<'a> Fn(&'a WinAnalyzeExport, &str) -> &'a PointTrack,
) {
    let want = expected(name);
    let export = read_winanalyze_file(&fixture(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(export.dialect.format, format, "{name}");
    let frames: Vec<u32> = want["frames"]
        .as_array()
        .expect("frames")
        .iter()
        .filter_map(|v| v.as_u64().map(|f| f as u32))
        .collect();
    let read_frames = export
        .frame
        .clone()
        .unwrap_or_else(|| (0..export.n_rows() as u32).collect());
    assert_eq!(read_frames, frames, "{name}: frames");
    if let Some(times) = want["time_s"].as_array() {
        let times: Vec<Option<f64>> = times.iter().map(serde_json::Value::as_f64).collect();
        let read: Vec<Option<f64>> = export
            .time
            .as_ref()
            .unwrap_or_else(|| panic!("{name}: no time column"))
            .seconds()
            .into_iter()
            .map(Some)
            .collect();
        assert_close(&read, &times, &format!("{name} time"));
    }
    let x = &want["x"];
    let keys: Vec<String> = x.as_object().expect("x").keys().cloned().collect();
    assert_eq!(keys.len(), export.points.len(), "{name}: body parts");
    for key in keys {
        let p = find(&export, &key);
        assert_close(&p.x, &series(x, &key), &format!("{name} {key} x"));
        assert_close(&p.y, &series(&want["y"], &key), &format!("{name} {key} y"));
        match want["confidence"].get(&key) {
            Some(c) if !c.is_null() => assert_close(
                p.confidence
                    .as_deref()
                    .unwrap_or_else(|| panic!("{name} {key}: no score")),
                &series(&want["confidence"], &key),
                &format!("{name} {key} score"),
            ),
            _ => assert!(p.confidence.is_none(), "{name} {key}: unexpected score"),
        }
    }
}

fn fixtures_starting(prefix: &str, extension: &str) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(fixture(""))
        .expect("fixtures/trackers")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(prefix) && n.ends_with(extension))
        .collect();
    names.sort();
    names
}

// Guards every DeepLabCut CSV layout of the fixtures (single, multi-animal, labelled data
// with one- and three-column index, EKS) against pandas' reading of the same file.
#[test]
fn deeplabcut_csv_files_read_as_pandas_reads_them() {
    let names = fixtures_starting("deeplabcut", ".csv");
    assert!(names.len() >= 6, "DeepLabCut fixtures: {names:?}");
    for name in names {
        matches_expected(&name, TextFormat::DeepLabCut);
    }
}

// Guards both SLEAP analysis CSV layouts (SLEAP's, with `nan` and empty cells; sleap-io's,
// with sorted node columns) against pandas' reading.
#[test]
fn sleap_csv_files_read_as_pandas_reads_them() {
    let names = fixtures_starting("sleap", ".csv");
    assert_eq!(names.len(), 2, "SLEAP CSV fixtures: {names:?}");
    for name in names {
        matches_expected(&name, TextFormat::SleapCsv);
    }
}

// Guards the three Open Source Physics Tracker fixtures (several tracks with `#multi:`, `;`
// with decimal comma and CRLF, one track) against the plain parse of the same text.
#[test]
fn tracker_files_read_as_written() {
    let names = fixtures_starting("tracker_osp", ".txt");
    assert_eq!(names.len(), 3, "Tracker fixtures: {names:?}");
    for name in names {
        matches_expected(&name, TextFormat::Tracker);
    }
}

// Guards both Kinovea fixtures (`,` and `;` with decimal comma) against Python's csv module:
// a trajectory (`seg01/0`) is named after its object, a two-point object per point.
#[test]
fn kinovea_files_read_as_pythons_csv_reads_them() {
    let names = fixtures_starting("kinovea", ".csv");
    assert_eq!(names.len(), 2, "Kinovea fixtures: {names:?}");
    for name in names {
        matches_expected_by(&name, TextFormat::Kinovea, |export, key| {
            let name = key.strip_suffix("/0").unwrap_or(key);
            point(export, name, None)
        });
    }
}

// Guards both DLTdv8 layouts (`pt1_cam1_X` up to 8.3, named `_U`/`_V` from 8.4): every point
// of every camera, NaN gaps, frames as rows.
#[test]
fn dltdv_files_read_as_written() {
    let names = fixtures_starting("dltdv8", ".csv");
    assert_eq!(names.len(), 2, "DLTdv fixtures: {names:?}");
    for name in names {
        matches_expected_by(&name, TextFormat::DltDv, |export, key| {
            let (point, camera) = key.rsplit_once("_cam").expect("key `<point>_cam<j>`");
            let camera: u32 = camera.parse().expect("camera");
            export
                .points
                .iter()
                .find(|p| p.name == point && p.camera == Some(camera))
                .unwrap_or_else(|| panic!("{name}: no `{point}` in camera {camera}"))
        });
    }
}

const SMALL: &str = "scorer,S,S,S,S,S,S,S,S,S\n\
bodyparts,a,a,a,b,b,b,c,c,c\n\
coords,x,y,likelihood,x,y,likelihood,x,y,likelihood\n\
0,300,100,0.99,200,100,0.99,100,100,0.99\n\
1,301,100,0.5,201,100,0.99,101,100,0.99\n\
2,302,100,0.99,202,100,0.99,102,100,0.95\n";

const SMALL_SLEAP: &str = "track,frame_idx,instance.score,a.x,a.y,a.score,b.x,b.y,b.score,c.x,c.y,c.score\n\
t,0,nan,300,100,0.9,200,100,0.9,100,100,0.9\n\
t,1,2.5,301,100,0.4,201,100,1.2,101,100,\n\
t,2,2.7,302,100,0.9,202,100,0.9,102,100,0.9\n";

const SMALL_TRACKER: &str = "#multi:\n\ta\t\tb\t\tc\t\nt\tx\ty\tx\ty\tx\ty\t\n\
0.000\t0.300\t0.1\t0.200\t0.1\t0.100\t0.1\n\
0.100\t0.301\t0.1\t0.201\t0.1\t\t\n\
0.200\t0.302\t0.1\t0.202\t0.1\t0.102\t0.1\n";

const SMALL_KINOVEA: &str = "\"Time\",\"a/0/X\",\"a/0/Y\",\"b/0/X\",\"b/0/Y\",\"c/0/X\",\"c/0/Y\"\r\n\
\"0\",\"300\",\"100\",\"200\",\"100\",\"100\",\"100\"\r\n\
\"0.1\",\"301\",\"100\",\"201\",\"100\",\"101\",\"100\"\r\n\
\"0.2\",\"302\",\"100\",\"202\",\"100\",,\r\n";

const SMALL_DLTDV: &str = "a_cam1_X,a_cam1_Y,a_cam2_X,a_cam2_Y,b_cam1_X,b_cam1_Y,b_cam2_X,b_cam2_Y,\
c_cam1_X,c_cam1_Y,c_cam2_X,c_cam2_Y\n\
300,100,NaN,NaN,200,100,NaN,NaN,100,100,50,9\n\
301,100,151,8,201,100,101,8,101,100,51,8\n\
302,100,152,8,202,100,102,8,102,100,52,8\n";

fn load(text: &str, meta: TrialMeta) -> Result<peristalsis_ingest::LoadedTrial, IngestError> {
    let path = Path::new("small.csv");
    let raw = read_winanalyze(text.as_bytes(), path)?;
    trial_from_export(&raw, path, meta, None)
}

fn pixel_meta() -> TrialMeta {
    let mut meta = TrialMeta {
        frame_rate_hz: Some(10.0),
        ..TrialMeta::default()
    };
    meta.calibration.scale_points_px = Some([[0.0, 0.0], [1000.0, 0.0]]);
    meta.calibration.scale_distance_m = Some(0.5);
    meta
}

// Guards the confidence cut-off (default 0.6: the 0.5 sample becomes a gap and is counted),
// the ruler scale (1000 px = 0.5 m), time from the frame rate, image y flipped up, and the
// confidence column of the tracks.
#[test]
fn likelihood_below_the_cut_off_becomes_a_gap() {
    let trial = load(SMALL, pixel_meta()).expect("load");
    let t = &trial.tracks;
    assert_eq!(t.markers, ["a", "b", "c"]);
    assert_eq!(t.time_s, [0.0, 0.1, 0.2]);
    assert_eq!(t.x_m[0][1], None, "likelihood 0.5 < 0.6");
    assert_eq!(trial.low_confidence, [("a".to_owned(), 1)]);
    assert!((t.x_m[1][0].expect("x") - 0.1).abs() < 1e-12);
    assert!(
        (t.y_m[1][0].expect("y") + 0.05).abs() < 1e-12,
        "y down in the image is up here"
    );
    let scores = t.confidence.as_ref().expect("confidence");
    assert_eq!(
        scores[0][1],
        Some(0.5),
        "the score is kept where the sample was cut"
    );
    assert!(
        trial
            .warnings
            .iter()
            .any(|w| w.contains("min_confidence = 0.6")),
        "{:?}",
        trial.warnings
    );
    // SLEAP: the same cut-off on node scores (which may exceed 1).
    let sleap = load(SMALL_SLEAP, pixel_meta()).expect("sleap");
    assert_eq!(sleap.low_confidence, [("a".to_owned(), 1)]);
    assert_eq!(
        sleap.tracks.x_m[1][1].map(|x| x > 0.0),
        Some(true),
        "score 1.2 kept"
    );
    let mut keep_all = pixel_meta();
    keep_all.min_confidence = Some(0.0);
    assert!(load(SMALL, keep_all).expect("load").tracks.x_m[0][1].is_some());
}

// Guards the loading of the manual trackers: Tracker is metres with y up and time from its
// `t` column; Kinovea is pixels with y up (not flipped); DLTdv is pixels with y down, camera
// 1 by default (a warning names the others), the sidecar's `camera` picks another, and a
// camera that is not in the file lists those that are.
#[test]
fn tracker_kinovea_and_dltdv_load_calibrated() {
    let tracker = load(SMALL_TRACKER, TrialMeta::default()).expect("tracker");
    assert_eq!(tracker.tracks.time_s, [0.0, 0.1, 0.2]);
    assert_eq!(tracker.tracks.x_m[0][0], Some(0.3));
    assert_eq!(tracker.tracks.y_m[2][1], None, "empty cells are a gap");
    assert_eq!(tracker.tracks.y_m[0][0], Some(0.1), "y up stays up");
    let mut kinovea_meta = TrialMeta::default();
    kinovea_meta.calibration.metres_per_unit = Some(0.001);
    let kinovea = load(SMALL_KINOVEA, kinovea_meta).expect("kinovea");
    assert_eq!(kinovea.tracks.markers, ["a", "b", "c"]);
    assert!((kinovea.tracks.y_m[0][0].expect("y") - 0.1).abs() < 1e-12);
    assert_eq!(kinovea.tracks.x_m[2][2], None);
    let dltdv = load(SMALL_DLTDV, pixel_meta()).expect("dltdv");
    assert!(
        (dltdv.tracks.y_m[0][0].expect("y") + 0.05).abs() < 1e-12,
        "y down flipped"
    );
    assert!(
        dltdv
            .warnings
            .iter()
            .any(|w| w.contains("2 cameras (1, 2)")),
        "{:?}",
        dltdv.warnings
    );
    let mut second = pixel_meta();
    second.camera = Some(2);
    let view2 = load(SMALL_DLTDV, second).expect("camera 2");
    assert_eq!(view2.tracks.x_m[0][0], None, "NaN in camera 2");
    assert!((view2.tracks.x_m[0][1].expect("x") - 0.0755).abs() < 1e-12);
    let mut third = pixel_meta();
    third.camera = Some(3);
    let e = load(SMALL_DLTDV, third).expect_err("camera 3");
    assert!(
        e.to_string().contains("camera 3") && e.to_string().contains("1, 2"),
        "{e}"
    );
}

// Guards the layout errors of the manual trackers: each names file, line and what was
// expected.
#[test]
fn manual_tracker_layout_errors_name_the_line() {
    for (text, line, wanted) in [
        (
            "#multi:\n\ta\t\tb\t\nt\tx\ty\tv\n0\t1\t2\t3\n",
            "small.csv:3:",
            "`b`",
        ),
        ("#multi:\n\ta\t\tb\t\n", "small.csv:2:", "column row"),
        (
            "\"Time\",\"a/0/X\",\"a/0/Y\",\"b/0/X\"\n\"0\",\"1\",\"2\",\"3\"\n",
            "small.csv:1:",
            "`b/0` has no Y",
        ),
        (
            "\"Time\",\"a/0/X\",\"a/0/Y\"\n\"0\",\"1\",\"2\"\n\"x\",\"1\",\"2\"\n",
            "small.csv:3:",
            "time code",
        ),
        ("a_cam1_X,a_cam1_Y\n1,2\n1,2,3\n", "small.csv:3", "2 fields"),
        (
            "a_cam1_X,a_cam1_Y\n1,2\nNaN,z\n",
            "small.csv:3:",
            "a_cam1_Y",
        ),
    ] {
        let e = load(text, pixel_meta()).expect_err(text);
        let message = e.to_string();
        assert!(
            message.contains(line) && message.contains(wanted),
            "{text:?}: {message}"
        );
    }
}

// Guards the messages a user sees: pixels without a scale names both ways to give one; a
// missing frame rate; an individual that is not in the file lists those that are.
#[test]
fn errors_say_what_was_expected() {
    let e = load(SMALL, TrialMeta::default()).expect_err("no scale");
    assert!(
        e.to_string().contains("scale_points_px") && e.to_string().contains("metres_per_unit"),
        "{e}"
    );
    let mut no_rate = pixel_meta();
    no_rate.frame_rate_hz = None;
    assert!(matches!(
        load(SMALL, no_rate),
        Err(IngestError::MissingTime { .. })
    ));
    let multi = "scorer,S,S,S,S,S,S,S,S,S,S,S,S\n\
individuals,w1,w1,w1,w1,w1,w1,w2,w2,w2,w2,w2,w2\n\
bodyparts,a,a,b,b,c,c,a,a,b,b,c,c\n\
coords,x,y,x,y,x,y,x,y,x,y,x,y\n\
0,3,1,2,1,1,1,3,5,2,5,1,5\n1,4,1,3,1,2,1,4,5,3,5,2,5\n";
    let trial = load(multi, pixel_meta()).expect("first individual");
    assert!(
        trial.warnings.iter().any(|w| w.contains("`w1`, `w2`")),
        "{:?}",
        trial.warnings
    );
    let mut second = pixel_meta();
    second.individual = Some("w2".into());
    let trial = load(multi, second).expect("w2");
    assert!((trial.tracks.y_m[0][0].expect("y") + 5.0 * 0.0005).abs() < 1e-12);
    let mut nobody = pixel_meta();
    nobody.individual = Some("w3".into());
    let e = load(multi, nobody).expect_err("w3");
    assert!(
        e.to_string().contains("`w3`") && e.to_string().contains("`w1`, `w2`"),
        "{e}"
    );
    let e = load("scorer,S,S\ncoords,x,y\n0,1,2\n", pixel_meta()).expect_err("no bodyparts");
    assert!(
        e.to_string().contains("small.csv:2:") && e.to_string().contains("bodyparts"),
        "{e}"
    );
    let e = load(&SMALL.replace("0,300,100", "0,3o0,100"), pixel_meta()).expect_err("cell");
    assert!(
        e.to_string().contains("small.csv:4:") && e.to_string().contains("a x"),
        "{e}"
    );
}

// Guards the HDF5 readers against the files pandas/PyTables and h5py wrote: the DeepLabCut
// `.h5` (column labels from PyTables' pickled attributes) and the three SLEAP analysis
// layouts (legacy transposed, untracked with an empty track_names, sleap-io's `dims`).
#[test]
fn hdf5_files_read_as_pandas_and_h5py_read_them() {
    matches_expected("deeplabcut_single.h5", TextFormat::DeepLabCutH5);
    let names = fixtures_starting("sleap", ".h5");
    assert_eq!(names.len(), 3, "SLEAP HDF5 fixtures: {names:?}");
    for name in names {
        matches_expected(&name, TextFormat::SleapH5);
    }
}

// Guards damaged HDF5: truncations and byte edits of each fixture give a value or an error
// that names the file, never a panic or an allocation the file cannot back.
#[test]
fn damaged_hdf5_never_panics() {
    for name in [
        "deeplabcut_single.h5",
        "sleap.analysis.h5",
        "sleap_newer.analysis.h5",
    ] {
        let bytes = std::fs::read(fixture(name)).expect("fixture");
        let path = Path::new("damaged.h5");
        // A cut after the data the reader needs may still read (it reads lazily).
        let cuts: Vec<usize> = (8..bytes.len()).step_by(bytes.len() / 97 + 1).collect();
        let errors = cuts
            .iter()
            .filter(|&&cut| read_winanalyze(&bytes[..cut], path).is_err())
            .count();
        assert!(
            errors * 10 >= cuts.len() * 8,
            "{name}: {errors} of {} truncations refused",
            cuts.len()
        );
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        for _ in 0..300 {
            let mut copy = bytes.clone();
            for _ in 0..4 {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let at = (state % copy.len() as u64) as usize;
                copy[at] = (state >> 32) as u8;
            }
            match read_winanalyze(&copy, path) {
                Ok(raw) => {
                    let _ = trial_from_export(&raw, path, pixel_meta(), None);
                }
                Err(e) => assert!(e.to_string().contains("damaged.h5"), "{e}"),
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    // Guards the readers against damage: any byte edits of a valid file of each text
    // format give a value or an error, never a panic.
    #[test]
    fn mutated_tracker_text_never_panics(
        which in 0usize..5,
        edits in proptest::collection::vec((0usize..400, any::<u8>()), 1..6),
        cut in 0usize..400,
    ) {
        let text = [SMALL, SMALL_SLEAP, SMALL_TRACKER, SMALL_KINOVEA, SMALL_DLTDV][which];
        let mut bytes = text.as_bytes().to_vec();
        for (at, b) in edits {
            let at = at % bytes.len();
            bytes[at] = b;
        }
        bytes.truncate(cut.max(8).min(bytes.len()));
        let path = Path::new("m.csv");
        if let Ok(raw) = read_winanalyze(&bytes, path) {
            let _ = trial_from_export(&raw, path, pixel_meta(), None);
        }
    }
}

/// Reads `text` as the file `name` would be read.
fn read_text(name: &str, text: &str) -> Result<WinAnalyzeExport, IngestError> {
    read_winanalyze(text.as_bytes(), Path::new(name))
}

// Guards the layout of real single-track Tracker exports (seen in files saved by Tracker 5
// and 6): the track's name alone on the first line, no leading delimiter; Tracker 6 in a
// decimal-comma locale writes the exponent's minus as U+2212.
#[test]
fn tracker_single_track_as_tracker_saves_it() {
    let text = "mass_A\r\nt\tx\ty\r\n0,000\t5,426E\u{2212}3\t0,407\r\n0,033\t1,037E\u{2212}2\t\u{2212}0,404\r\n";
    let export = read_text("Ball-1.txt", text).expect("single track");
    assert_eq!(export.dialect.format, TextFormat::Tracker);
    assert_eq!(export.points.len(), 1);
    let p = &export.points[0];
    assert_eq!(p.name, "mass_A");
    assert_eq!(p.x, vec![Some(5.426e-3), Some(1.037e-2)]);
    assert_eq!(p.y, vec![Some(0.407), Some(-0.404)]);
    // Semicolons and a UTF-8 BOM, as other exports of the same layout.
    let text = "\u{feff}Kule\nt;x;y;v_{x}\n0.0;1.5E-1;2.0E-1;\n1.0E-2;1.6E-1;2.1E-1;1.0\n";
    let export = read_text("data.txt", text).expect("semicolon single track");
    assert_eq!(export.points[0].name, "Kule");
    assert_eq!(export.points[0].x, vec![Some(0.15), Some(0.16)]);
}

const DLC_MULTI_HEAD: &str =
    "scorer,dlc,dlc,dlc,dlc\nindividuals,a,a,b,b\nbodyparts,p,p,q,q\ncoords,x,y,x,y\n";

// Guards multi-animal labelled data, whose rows are in labelling order, not frame order
// (DeepLabCut's own CollectedData files): read in frame order, every value with its row;
// an image labelled twice is an error naming both lines.
#[test]
fn labelled_rows_in_any_order_are_sorted_by_frame() {
    let text = format!(
        "{DLC_MULTI_HEAD}labeled-data/v/img26.png,1,2,3,4\nlabeled-data/v/img11.png,5,6,,\nlabeled-data/v/img17.png,9,10,11,12\n"
    );
    let export = read_text("CollectedData_dlc.csv", &text).expect("unordered labels");
    assert_eq!(export.frame, Some(vec![11, 17, 26]));
    assert_eq!(export.row_lines, vec![6, 7, 5]);
    assert_eq!(export.points[0].x, vec![Some(5.0), Some(9.0), Some(1.0)]);
    assert_eq!(export.points[1].y, vec![None, Some(12.0), Some(4.0)]);
    let text = format!(
        "{DLC_MULTI_HEAD}labeled-data/v/img26.png,1,2,3,4\nlabeled-data/v/img26.png,5,6,7,8\n"
    );
    let e = read_text("CollectedData_dlc.csv", &text).expect_err("twice");
    let message = e.to_string();
    assert!(
        message.contains("CollectedData_dlc.csv:6:") && message.contains("line 5"),
        "{message}"
    );
    // Pose estimates stay one row per frame, in order.
    let text = "scorer,s,s,s\nbodyparts,p,p,p\ncoords,x,y,likelihood\n1,1,2,0.9\n0,1,2,0.9\n";
    let e = read_text("pose.csv", text).expect_err("pose rows out of order");
    assert!(e.to_string().contains("pose.csv:5"), "{e}");
}

// Guards rows shorter than the header (files pandas reads with NaN for the missing trailing
// cells): gaps, and a warning counting them; a longer row stays an error.
#[test]
fn short_deeplabcut_rows_are_gaps() {
    let text = "scorer,s,s,s,s,s,s\nbodyparts,p,p,p,q,q,q\ncoords,x,y,likelihood,x,y,likelihood\n0,1,2,0.9,3,4,0.8\n1,1,2,0.9\n";
    let export = read_text("short.csv", text).expect("short row");
    assert_eq!(export.points[1].x, vec![Some(3.0), None]);
    assert_eq!(export.points[1].confidence, Some(vec![Some(0.8), None]));
    assert!(
        export
            .warnings
            .iter()
            .any(|w| w.contains("1 row(s) shorter") && w.contains("line 5")),
        "{:?}",
        export.warnings
    );
    let text = "scorer,s,s,s\nbodyparts,p,p,p\ncoords,x,y,likelihood\n0,1,2,0.9,7\n";
    let e = read_text("long.csv", text).expect_err("long row");
    assert!(e.to_string().contains("long.csv:4"), "{e}");
}
