//! MCAP reading and writing: round trips in every layout, the trial record, damage and
//! salvage, skipped channels, and files written by the Python `mcap` package.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use peristalsis_ingest::mcap_io::{
    self, MARKER_FRAME_SCHEMA, McapReadOptions, read_mcap, record_to_toml, toml_to_record,
    write_mcap,
};
use peristalsis_ingest::{
    IngestError, LoadOptions, McapCompression, McapWriteOptions, PointTrack, SourceFormat,
    TimeColumn, TimeUnit, Unit, WinAnalyzeExport, load_trial, load_trial_with, read_mcap_file,
    read_winanalyze_file, trial_from_export, write_mcap_file,
};
use proptest::prelude::*;

use crate::common::{blank_dialect, write_file};

fn workspace_root() -> PathBuf {
    // Run-time value: a test binary may be reused from another checkout (shared target dir).
    PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("run by cargo test")).join("..")
}

fn default_fixture() -> PathBuf {
    workspace_root().join("fixtures/p2-semicolon-mm/trial.csv")
}

/// Every layout the writer offers.
pub(crate) fn layouts() -> Vec<(&'static str, McapWriteOptions)> {
    let small = 16 * 1024;
    vec![
        (
            "unchunked",
            McapWriteOptions {
                chunked: false,
                ..McapWriteOptions::default()
            },
        ),
        (
            "chunked-uncompressed",
            McapWriteOptions {
                compression: McapCompression::None,
                chunked: true,
                chunk_size_bytes: small,
            },
        ),
        (
            "zstd",
            McapWriteOptions {
                compression: McapCompression::Zstd,
                chunked: true,
                chunk_size_bytes: small,
            },
        ),
        (
            "lz4",
            McapWriteOptions {
                compression: McapCompression::Lz4,
                chunked: true,
                chunk_size_bytes: small,
            },
        ),
    ]
}

pub(crate) fn to_bytes(
    table: &WinAnalyzeExport,
    record: Option<&BTreeMap<String, String>>,
    options: &McapWriteOptions,
) -> Vec<u8> {
    write_mcap(
        Cursor::new(Vec::new()),
        Path::new("mem.mcap"),
        table,
        record,
        None,
        options,
    )
    .unwrap()
    .into_inner()
}

pub(crate) fn read_bytes(
    bytes: &[u8],
    options: &McapReadOptions,
) -> Result<mcap_io::McapExport, IngestError> {
    read_mcap(bytes, bytes.len() as u64, Path::new("mem.mcap"), options)
}

fn sidecar_record(path: &Path) -> BTreeMap<String, String> {
    let table: toml::Table = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    toml_to_record(&table)
}

// Guards issue 3's acceptance test: CSV -> MCAP -> tracks equals CSV -> tracks, in every
// layout (unchunked, chunked, zstd, lz4), bit for bit, with the sidecar carried inside.
#[test]
fn csv_to_mcap_to_tracks_equals_csv_to_tracks() {
    let dir = tempfile::tempdir().unwrap();
    let csv = default_fixture();
    let direct = load_trial(&csv, None).unwrap();
    let raw = read_winanalyze_file(&csv).unwrap();
    let record = sidecar_record(&csv.with_extension("toml"));
    for (name, options) in layouts() {
        let mcap = dir.path().join(format!("{name}.mcap"));
        write_mcap_file(&mcap, &raw, Some(&record), None, &options).unwrap();
        let via = load_trial(&mcap, None).unwrap();
        assert_eq!(via.tracks, direct.tracks, "layout {name}");
        assert_eq!(via.meta, direct.meta, "layout {name}");
        assert_eq!(via.warnings, direct.warnings, "layout {name}");
        let SourceFormat::Mcap(info) = &via.format else {
            panic!("not read as MCAP")
        };
        assert_eq!(
            info.marker_schema.map(|s| s.name()),
            Some(MARKER_FRAME_SCHEMA)
        );
        assert!(info.has_summary, "layout {name}: summary section");
        assert!(
            info.metadata_records
                .iter()
                .any(|r| r == "peristalsis.trial")
        );
        match name {
            "unchunked" => assert_eq!(info.chunks, 0),
            _ => assert!(info.chunks > 1, "layout {name}: {} chunks", info.chunks),
        }
        let expected_compression = match name {
            "chunked-uncompressed" => vec!["none".to_string()],
            "zstd" => vec!["zstd".to_string()],
            "lz4" => vec!["lz4".to_string()],
            _ => vec![],
        };
        assert_eq!(info.compressions, expected_compression, "layout {name}");
    }
}

// Guards that the header block (title and `Key: value` lines) survives CSV -> MCAP, so a
// conversion back writes the same metadata lines.
#[test]
fn header_block_round_trips() {
    let raw = read_winanalyze_file(&default_fixture()).unwrap();
    let bytes = to_bytes(&raw, None, &McapWriteOptions::default());
    let back = read_bytes(&bytes, &McapReadOptions::default()).unwrap();
    assert_eq!(back.table.dialect.metadata, raw.dialect.metadata);
    assert_eq!(back.table.frame, raw.frame);
    assert_eq!(back.table.time, raw.time);
    assert_eq!(back.table.points, raw.points);
}

// Guards the metadata precedence: archive defaults < the file's record < the sidecar.
#[test]
fn sidecar_overrides_trial_record() {
    let dir = tempfile::tempdir().unwrap();
    let raw = read_winanalyze_file(&default_fixture()).unwrap();
    let mut record = BTreeMap::new();
    record.insert("trial_id".to_string(), "\"from-record\"".to_string());
    record.insert("robot.motor_rpm".to_string(), "50.0".to_string());
    record.insert(
        "robot.segment_rest_length_m".to_string(),
        "0.0275".to_string(),
    );
    let mcap = dir.path().join("t.mcap");
    write_mcap_file(
        &mcap,
        &raw,
        Some(&record),
        None,
        &McapWriteOptions::default(),
    )
    .unwrap();
    let only_record = load_trial(&mcap, None).unwrap();
    assert_eq!(only_record.tracks.trial, "from-record");
    assert_eq!(only_record.meta.robot.motor_rpm, 50.0);
    assert_eq!(only_record.meta.robot.segment_rest_length_m, Some(0.0275));
    write_file(dir.path(), "t.toml", "[robot]\nmotor_rpm = 60.0\n");
    let with_sidecar = load_trial(&mcap, None).unwrap();
    assert_eq!(with_sidecar.meta.robot.motor_rpm, 60.0);
    // Keys the sidecar does not set still come from the record.
    assert_eq!(with_sidecar.tracks.trial, "from-record");
    assert_eq!(with_sidecar.meta.robot.segment_rest_length_m, Some(0.0275));
}

// Guards the record's value syntax: TOML values, plain text taken as a string, bad keys
// rejected with the record named.
#[test]
fn trial_record_values() {
    let mut record = BTreeMap::new();
    record.insert("trial_id".to_string(), "plain text id".to_string());
    record.insert("markers".to_string(), "[\"a\", \"b\"]".to_string());
    let text = record_to_toml(&record, Path::new("x.mcap")).unwrap();
    let table: toml::Table = toml::from_str(&text).unwrap();
    assert_eq!(table["trial_id"].as_str(), Some("plain text id"));
    assert_eq!(table["markers"].as_array().map(Vec::len), Some(2));
    let mut bad = BTreeMap::new();
    bad.insert("robot..rpm".to_string(), "1".to_string());
    let err = record_to_toml(&bad, Path::new("x.mcap")).unwrap_err();
    assert!(err.to_string().contains("peristalsis.trial"), "{err}");
}

pub(crate) fn small_table(rows: usize) -> WinAnalyzeExport {
    let names = ["head", "mid", "tail"];
    WinAnalyzeExport {
        dialect: blank_dialect(Default::default()),
        time: Some(TimeColumn {
            unit: TimeUnit::S,
            values: (0..rows).map(|i| i as f64 / 100.0).collect(),
        }),
        frame: Some((0..rows as u32).collect()),
        points: names
            .iter()
            .enumerate()
            .map(|(k, n)| PointTrack {
                name: (*n).into(),
                unit: Some(Unit::Mm),
                x: (0..rows)
                    .map(|i| Some(300.0 - 100.0 * k as f64 + i as f64 * 0.1))
                    .collect(),
                y: (0..rows).map(|i| Some((i % 7) as f64)).collect(),
                confidence: None,
                individual: None,
                camera: None,
            })
            .collect(),
        extras: Vec::new(),
        row_lines: Vec::new(),
        warnings: Vec::new(),
    }
}

// Guards issue 3's damage handling: a truncated file names the byte offset where it broke
// and how many messages came before; `--salvage` keeps those messages and says so.
#[test]
fn truncated_file_error_and_salvage() {
    for (name, options) in layouts() {
        let bytes = to_bytes(&small_table(2000), None, &options);
        let cut = &bytes[..bytes.len() * 2 / 3];
        let err = read_bytes(cut, &McapReadOptions::default()).unwrap_err();
        let text = err.to_string();
        let IngestError::McapBroken {
            offset,
            messages_read,
            ..
        } = err
        else {
            panic!("{name}: wrong error {text}")
        };
        assert!(offset > 8 && offset <= cut.len() as u64, "{name}: {text}");
        assert!(text.contains("byte offset"), "{name}: {text}");
        assert!(text.contains("--salvage"), "{name}: {text}");
        assert!(messages_read > 0, "{name}: {text}");
        let salvaged = read_bytes(
            cut,
            &McapReadOptions {
                salvage: true,
                ..Default::default()
            },
        )
        .unwrap();
        let n = salvaged.table.frame.as_ref().map_or(0, Vec::len);
        assert_eq!(n as u64, messages_read, "{name}");
        assert!(n > 100 && n < 2000, "{name}: {n} frames kept");
        assert!(salvaged.info.salvaged.is_some());
        assert!(
            salvaged
                .table
                .warnings
                .iter()
                .any(|w| w.starts_with("salvaged")),
            "{name}"
        );
        // What is kept is exactly the first frames.
        let full = small_table(2000);
        assert_eq!(
            salvaged.table.points[0].x[..],
            full.points[0].x[..n],
            "{name}"
        );
    }
}

// Guards detection of corruption inside a compressed chunk (CRC or codec error), with the
// chunk's position in the message.
#[test]
fn corrupt_chunk_is_an_error_naming_the_chunk() {
    let options = McapWriteOptions {
        compression: McapCompression::Zstd,
        chunked: true,
        chunk_size_bytes: 16 * 1024,
    };
    let mut bytes = to_bytes(&small_table(2000), None, &options);
    // Flip bytes in the middle of the data section (inside some chunk's payload).
    let mid = bytes.len() / 3;
    for b in &mut bytes[mid..mid + 16] {
        *b ^= 0x5a;
    }
    let err = read_bytes(&bytes, &McapReadOptions::default()).unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(err, IngestError::McapBroken { .. }),
        "unexpected error {text}"
    );
    assert!(text.contains("chunk"), "{text}");
}

// Guards that a file with only foreign channels is an error listing the supported
// schemas and what was found.
#[test]
fn no_marker_channel_lists_supported_schemas() {
    let mut out = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
    let schema = out
        .add_schema("foxglove.CameraCalibration", "jsonschema", b"{}")
        .unwrap();
    let ch = out
        .add_channel(schema, "/camera/info", "json", &BTreeMap::new())
        .unwrap();
    out.write_to_known_channel(
        &mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        },
        b"{}",
    )
    .unwrap();
    out.finish().unwrap();
    let bytes = out.into_inner().into_inner();
    let err = read_bytes(&bytes, &McapReadOptions::default()).unwrap_err();
    let text = err.to_string();
    for s in mcap_io::SUPPORTED_SCHEMAS {
        assert!(text.contains(s), "{text}");
    }
    assert!(text.contains("/camera/info"), "{text}");
    assert!(text.contains("foxglove.CameraCalibration"), "{text}");
}

// Guards message validation: a MarkerFrame with a bad unit names the channel, message
// index and what was expected.
#[test]
fn bad_message_names_channel_and_index() {
    let mut out = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
    let schema = out
        .add_schema(MARKER_FRAME_SCHEMA, "jsonschema", b"{}")
        .unwrap();
    let ch = out
        .add_channel(schema, "/markers", "json", &BTreeMap::new())
        .unwrap();
    for (i, unit) in ["mm", "mm", "furlong"].iter().enumerate() {
        let body = format!(
            "{{\"timestamp\":{{\"sec\":0,\"nsec\":{i}}},\"frame\":{i},\"unit\":\"{unit}\",\"markers\":[]}}"
        );
        out.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: i as u32,
                log_time: i as u64,
                publish_time: i as u64,
            },
            body.as_bytes(),
        )
        .unwrap();
    }
    out.finish().unwrap();
    let bytes = out.into_inner().into_inner();
    let err = read_bytes(&bytes, &McapReadOptions::default()).unwrap_err();
    let text = err.to_string();
    assert!(text.contains("message 3"), "{text}");
    assert!(text.contains("/markers"), "{text}");
    assert!(text.contains("furlong"), "{text}");
}

// Guards gaps: a marker missing from a frame, or with a null coordinate, reads as a gap.
#[test]
fn gaps_round_trip() {
    let mut table = small_table(50);
    table.points[1].x[10] = None;
    table.points[1].y[10] = None;
    table.points[2].x[20] = None;
    let back = read_bytes(
        &to_bytes(&table, None, &McapWriteOptions::default()),
        &McapReadOptions::default(),
    )
    .unwrap();
    assert_eq!(back.table.points, table.points);
}

// Guards reading order: frames are sorted by timestamp even when the file's messages are
// not, and a repeated timestamp is an error.
#[test]
fn frames_sorted_by_timestamp_and_duplicates_rejected() {
    let write = |stamps: &[u64]| {
        let mut out = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
        let schema = out
            .add_schema(MARKER_FRAME_SCHEMA, "jsonschema", b"{}")
            .unwrap();
        let ch = out
            .add_channel(schema, "/markers", "json", &BTreeMap::new())
            .unwrap();
        for (i, &ns) in stamps.iter().enumerate() {
            let body = format!(
                "{{\"timestamp\":{{\"sec\":0,\"nsec\":{ns}}},\"frame\":{ns},\"unit\":\"m\",\"markers\":[{{\"name\":\"a\",\"x\":{ns},\"y\":0}}]}}"
            );
            out.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: i as u32,
                    log_time: ns,
                    publish_time: ns,
                },
                body.as_bytes(),
            )
            .unwrap();
        }
        out.finish().unwrap();
        out.into_inner().into_inner()
    };
    let back = read_bytes(&write(&[30, 10, 20]), &McapReadOptions::default()).unwrap();
    assert_eq!(back.table.frame, Some(vec![10, 20, 30]));
    assert_eq!(
        back.table.points[0].x,
        vec![Some(10.0), Some(20.0), Some(30.0)]
    );
    let err = read_bytes(&write(&[10, 20, 20]), &McapReadOptions::default()).unwrap_err();
    assert!(err.to_string().contains("same timestamp"), "{err}");
}

// Guards that pixel MCAP data (e.g. PointsAnnotation) needs calibration like pixel CSVs.
#[test]
fn pixels_need_calibration() {
    let dir = tempfile::tempdir().unwrap();
    let mut table = small_table(20);
    for p in &mut table.points {
        p.unit = Some(Unit::Px);
    }
    let path = dir.path().join("px.mcap");
    write_mcap_file(&path, &table, None, None, &McapWriteOptions::default()).unwrap();
    let err = load_trial(&path, None).unwrap_err();
    assert!(
        matches!(err, IngestError::PixelsWithoutCalibration { .. }),
        "{err}"
    );
    write_file(
        dir.path(),
        "px.toml",
        "[calibration]\nmetres_per_unit = 0.001\n",
    );
    let t = load_trial(&path, None).unwrap();
    assert_eq!(t.tracks.x_m[0][0], Some(0.3));
}

// Guards the salvage flag through the loader: the trial is marked and keeps its frames.
#[test]
fn load_with_salvage_marks_trial() {
    let dir = tempfile::tempdir().unwrap();
    let options = McapWriteOptions {
        chunk_size_bytes: 16 * 1024,
        ..McapWriteOptions::default()
    };
    let bytes = to_bytes(&small_table(3000), None, &options);
    let path = write_file(dir.path(), "cut.mcap", &bytes[..bytes.len() / 2]);
    let err = load_trial(&path, None).unwrap_err();
    assert!(err.to_string().contains("cut.mcap"), "{err}");
    let t = load_trial_with(
        &path,
        None,
        &LoadOptions {
            salvage: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(t.salvaged.is_some());
    assert!(t.tracks.n_frames() > 100);
}

// ------------------------------------------------------------------------------------------
// Files written by the Python `mcap` package (fixtures/mcap-python, see its README).
// ------------------------------------------------------------------------------------------

#[derive(Debug, serde::Deserialize)]
struct Expected {
    unit: String,
    markers: Vec<String>,
    frame: Option<Vec<u32>>,
    time_s: Vec<f64>,
    x: Vec<Vec<Option<f64>>>,
    y: Vec<Vec<Option<f64>>>,
}

pub(crate) fn python_fixture(name: &str) -> PathBuf {
    workspace_root().join("fixtures/mcap-python").join(name)
}

fn check_against_expected(name: &str) -> mcap_io::McapExport {
    let path = python_fixture(&format!("{name}.mcap"));
    let expected: Expected = serde_json::from_str(
        &std::fs::read_to_string(python_fixture(&format!("{name}.expected.json"))).unwrap(),
    )
    .unwrap();
    // PointsAnnotation points are anonymous; the sidecar names them.
    let sidecar = path.with_extension("toml");
    let marker_names = sidecar.is_file().then(|| {
        let meta = peristalsis_ingest::TrialMeta::from_file(&sidecar).unwrap();
        meta.markers.unwrap()
    });
    let export = read_mcap_file(
        &path,
        &McapReadOptions {
            salvage: false,
            marker_names,
            signal_topics: Vec::new(),
        },
    )
    .unwrap();
    let t = &export.table;
    let names: Vec<&str> = t.points.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, expected.markers, "{name}");
    assert_eq!(t.frame, expected.frame, "{name}");
    assert_eq!(t.time.as_ref().unwrap().values, expected.time_s, "{name}");
    for (k, p) in t.points.iter().enumerate() {
        assert_eq!(
            p.unit.map(Unit::as_str),
            Some(expected.unit.as_str()),
            "{name}"
        );
        assert_eq!(p.x, expected.x[k], "{name} x of {}", p.name);
        assert_eq!(p.y, expected.y[k], "{name} y of {}", p.name);
    }
    export
}

// Guards interoperability: MarkerFrame files written by the Python `mcap` writer in four
// layouts read to the values the script computed.
#[test]
fn python_marker_frame_layouts() {
    for layout in ["unchunked", "chunked", "zstd", "lz4"] {
        let export = check_against_expected(&format!("marker_frame_{layout}"));
        assert!(export.trial_record.is_some(), "{layout}: trial record");
        let t = load_trial(
            &python_fixture(&format!("marker_frame_{layout}.mcap")),
            None,
        )
        .unwrap();
        assert_eq!(t.tracks.trial, "py-marker-frame");
        assert_eq!(t.meta.robot.segment_rest_length_m, Some(0.0275));
    }
}

// Guards foxglove.Point3InFrame: one channel per marker, names from metadata or topic,
// the foreign camera channel skipped and reported.
#[test]
fn python_point3_per_marker() {
    let export = check_against_expected("point3_per_marker");
    let skipped: Vec<_> = export
        .info
        .channels
        .iter()
        .filter(|c| c.skipped.is_some())
        .map(|c| c.topic.as_str())
        .collect();
    assert_eq!(skipped, ["/camera/info"]);
}

// Guards foxglove.PointsAnnotation: pixel points named by the sidecar and calibrated.
#[test]
fn python_points_annotation() {
    check_against_expected("points_annotation");
    let t = load_trial(&python_fixture("points_annotation.mcap"), None).unwrap();
    assert_eq!(t.tracks.markers.first().map(String::as_str), Some("head"));
    assert_eq!(t.tracks.markers.last().map(String::as_str), Some("tail"));
}

// Guards the error for a Python-written file without marker channels.
#[test]
fn python_no_markers() {
    let err = read_mcap_file(
        &python_fixture("no_markers.mcap"),
        &McapReadOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(err, IngestError::McapNoMarkers { .. }), "{err}");
    assert!(
        err.to_string().contains("diagnostic_msgs/DiagnosticArray"),
        "{err}"
    );
}

// ------------------------------------------------------------------------------------------
// Property test
// ------------------------------------------------------------------------------------------

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Random tables (any finite doubles, gaps, 1-300 frames, 3-12 markers) read back
    /// exactly through MCAP in a random layout.
    #[test]
    fn random_tables_round_trip(
        n_points in 3usize..=12,
        rows in 1usize..=300,
        layout in 0usize..4,
        unit in prop_oneof![Just(Unit::M), Just(Unit::Mm), Just(Unit::Px)],
        seed in any::<u64>(),
    ) {
        let mut s = seed | 1;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let mut value = || {
            let r = next();
            match r % 10 {
                0 => None,
                1 => Some(f64::from_bits(next() & !(0x7ffu64 << 52) | (0x3ffu64 << 52)) * 1e300),
                2 => Some(f64::from_bits((next() >> 12) | (0x001u64 << 52))),
                _ => Some(((r >> 8) % 2_000_000) as f64 / 997.0 - 1000.0),
            }
        };
        let points: Vec<PointTrack> = (0..n_points)
            .map(|k| PointTrack {
                name: format!("marker \"{k}\" ü"),
                unit: Some(unit),
                x: (0..rows).map(|_| value()).collect(),
                y: (0..rows).map(|_| value()).collect(),
                confidence: None,
                individual: None,
                camera: None,
            })
            .collect();
        let mut t = 0u64;
        let times: Vec<f64> = (0..rows)
            .map(|_| {
                t += 1 + next() % 50_000_000;
                t as f64 / 1e9
            })
            .collect();
        let table = WinAnalyzeExport {
            dialect: blank_dialect(Default::default()),
            time: Some(TimeColumn { unit: TimeUnit::S, values: times }),
            frame: Some((0..rows as u32).map(|i| i * 2 + 5).collect()),
            points,
            extras: Vec::new(),
            row_lines: Vec::new(),
            warnings: Vec::new(),
        };
        let options = layouts()[layout].1;
        let back = read_bytes(&to_bytes(&table, None, &options), &McapReadOptions::default()).unwrap();
        // A marker with no value in any frame never appears in a message, so it is absent.
        let present: Vec<&PointTrack> = table
            .points
            .iter()
            .filter(|p| p.x.iter().chain(&p.y).any(Option::is_some))
            .collect();
        // Points come in order of first appearance in the message stream.
        prop_assert_eq!(back.table.points.len(), present.len());
        for b in present {
            let a = back.table.points.iter().find(|a| a.name == b.name);
            prop_assert!(a.is_some(), "{} missing", b.name);
            let a = a.unwrap();
            prop_assert_eq!(&a.x, &b.x);
            prop_assert_eq!(&a.y, &b.y);
        }
        prop_assert_eq!(&back.table.time, &table.time);
        prop_assert_eq!(&back.table.frame, &table.frame);
        // And the tracks equal those of the same table loaded directly.
        let meta = peristalsis_ingest::TrialMeta {
            calibration: peristalsis_ingest::Calibration {
                metres_per_unit: Some(0.001),
                ..Default::default()
            },
            ..Default::default()
        };
        if back.table.points.len() >= 3 {
            let mut direct_table = table.clone();
            direct_table.points.retain(|p| p.x.iter().chain(&p.y).any(Option::is_some));
            let direct = trial_from_export(&direct_table, Path::new("a"), meta.clone(), None);
            let via = trial_from_export(&back.table, Path::new("a"), meta, None);
            match (direct, via) {
                (Ok(d), Ok(v)) => prop_assert_eq!(d.tracks, v.tracks),
                (Err(d), Err(v)) => prop_assert_eq!(d.to_string(), v.to_string()),
                (d, v) => prop_assert!(false, "direct {:?} vs via {:?}", d.is_ok(), v.is_ok()),
            }
        }
    }
}

// Guards the signal topics against another implementation: mcap-python wrote actuator
// commands as ROS 2 `Float64MultiArray` JSON (`data`, no timestamp: the log time) and power
// as `{"value": W}`, with the record naming both topics written after the messages. The
// loaded trial's commands and power are the script's values at its times (`null` is NaN),
// found although the record came last (a second pass), and the record's mass is read.
#[test]
fn python_signal_topics_are_read() {
    let path = python_fixture("signals.mcap");
    let expected: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(python_fixture("signals.expected.json")).unwrap(),
    )
    .unwrap();
    let numbers = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap_or(f64::NAN))
            .collect()
    };
    let same = |a: &[f64], b: &[f64]| {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
    };
    let trial = load_trial(&path, None).unwrap();
    assert_eq!(trial.meta.robot.mass_kg, Some(1.25));
    assert_eq!(
        trial.meta.gait.command_topic.as_deref(),
        Some("/actuators/command")
    );
    let signals = trial.signals.expect("signals");
    let command = signals.command.expect("command topic");
    assert!(same(&command.time_s, &numbers(&expected["command_time_s"])));
    let rows = expected["command"].as_array().unwrap();
    assert_eq!(command.values.len(), 12);
    for (a, column) in command.values.iter().enumerate() {
        let want: Vec<f64> = rows.iter().map(|r| numbers(r)[a]).collect();
        assert!(same(column, &want), "actuator {a}");
    }
    assert!(command.values[4][30].is_nan(), "null is a missing value");
    let power = signals.power.expect("power topic");
    assert!(same(&power.time_s, &numbers(&expected["power_time_s"])));
    assert!(same(&power.values[0], &numbers(&expected["power_w"])));
}

// Guards the errors of a signal topic: a message that is neither a command nor a power sample
// names the file, topic, schema and message number and says what was expected; the same
// file read without the topic ignores the channel.
#[test]
fn bad_signal_message_is_an_error_naming_it() {
    let mut writer = mcap::Writer::new(Cursor::new(Vec::new())).unwrap();
    let schema = writer
        .add_schema(
            MARKER_FRAME_SCHEMA,
            "jsonschema",
            mcap_io::MARKER_FRAME_JSON_SCHEMA.as_bytes(),
        )
        .unwrap();
    let markers = writer
        .add_channel(schema, "/markers", "json", &BTreeMap::new())
        .unwrap();
    let cmd_schema = writer.add_schema("x.Volts", "jsonschema", b"{}").unwrap();
    let cmd = writer
        .add_channel(cmd_schema, "/cmd", "json", &BTreeMap::new())
        .unwrap();
    let header = |channel_id: u16, ns: u64| mcap::records::MessageHeader {
        channel_id,
        sequence: 0,
        log_time: ns,
        publish_time: ns,
    };
    for f in 0..3u64 {
        let body = format!(
            r#"{{"timestamp":{{"sec":0,"nsec":{}}},"frame":{f},"unit":"mm","markers":[{{"name":"a","x":1,"y":2}},{{"name":"b","x":0,"y":2}},{{"name":"c","x":-1,"y":2}}]}}"#,
            f * 10_000_000
        );
        writer
            .write_to_known_channel(&header(markers, f * 10_000_000), body.as_bytes())
            .unwrap();
    }
    writer
        .write_to_known_channel(&header(cmd, 5), br#"{"volts": [1, 2]}"#)
        .unwrap();
    writer.finish().unwrap();
    let bytes = writer.into_inner().into_inner();
    let options = McapReadOptions {
        signal_topics: vec!["/cmd".into()],
        ..McapReadOptions::default()
    };
    let e = read_bytes(&bytes, &options).unwrap_err().to_string();
    for part in ["mem.mcap", "/cmd", "x.Volts", "`values`", "`power_w`"] {
        assert!(e.contains(part), "{part} missing from: {e}");
    }
    let plain = read_bytes(&bytes, &McapReadOptions::default()).unwrap();
    assert!(plain.signals.is_empty());
}
