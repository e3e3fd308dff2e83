//! Hostile MCAP files (issue 13 item 3): mutations of valid files of every layout (ours and
//! the Python-written ones, with signal topics too, read as such) never panic, abort or
//! allocate beyond the file; damage is an error naming the file and, for container damage,
//! the byte offset.
//!
//! An abort (a failed huge allocation) kills this test binary, so it fails the run too.

#![allow(clippy::unwrap_used)]

use peristalsis_ingest::IngestError;
use peristalsis_ingest::mcap_io::{self, McapReadOptions};
use proptest::prelude::*;

use crate::mcap_files::{layouts, python_fixture, read_bytes, small_table, to_bytes};

/// Valid files: every layout of our writer and every Python-written fixture.
fn base_files() -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = layouts()
        .into_iter()
        .map(|(name, options)| (name.to_owned(), to_bytes(&small_table(120), None, &options)))
        .collect();
    for name in [
        "marker_frame_chunked",
        "marker_frame_lz4",
        "marker_frame_unchunked",
        "marker_frame_zstd",
        "point3_per_marker",
        "points_annotation",
        "no_markers",
        "signals",
    ] {
        let bytes = std::fs::read(python_fixture(&format!("{name}.mcap"))).unwrap();
        files.push((format!("python/{name}"), bytes));
    }
    files.push(("signal topics".into(), with_signals()));
    files
}

/// The topics the fuzzed reads take as signals (the `synth` ones and the Python fixture's).
const SIGNAL_TOPICS: [&str; 3] = ["/actuators/command", "/power", "/battery/power"];

/// A small trial with a command and a power topic, as `synth --stance-swing` writes them.
fn with_signals() -> Vec<u8> {
    use mcap_io::{SignalKind, SignalTopic};
    let table = small_table(60);
    let time_s: Vec<f64> = (0..30).map(|i| f64::from(i) * 0.02).collect();
    let topics = [
        SignalTopic {
            topic: "/actuators/command".into(),
            kind: SignalKind::Command,
            time_s: time_s.clone(),
            values: time_s
                .iter()
                .map(|t| vec![t.cos(), f64::NAN, 0.5])
                .collect(),
        },
        SignalTopic {
            topic: "/power".into(),
            kind: SignalKind::Power,
            time_s: time_s.clone(),
            values: time_s.iter().map(|t| vec![4.0 + t]).collect(),
        },
    ];
    mcap_io::write_mcap_with_signals(
        std::io::Cursor::new(Vec::new()),
        std::path::Path::new("mem.mcap"),
        &table,
        None,
        None,
        &Default::default(),
        &topics,
    )
    .unwrap()
    .into_inner()
}

/// Offsets of the length fields of the top-level records (opcode at `o`, u64 length at
/// `o + 1`), walked from the magic.
fn record_length_fields(bytes: &[u8]) -> Vec<usize> {
    let mut out = Vec::new();
    let mut at = 8usize;
    while let Some(len) = bytes.get(at + 1..at + 9) {
        out.push(at + 1);
        let len = u64::from_le_bytes(len.try_into().unwrap());
        match usize::try_from(len)
            .ok()
            .and_then(|l| (at + 9).checked_add(l))
        {
            Some(next) if next <= bytes.len() => at = next,
            _ => break,
        }
    }
    out
}

/// Reads with and without `--salvage`; an error must name the file, and container damage
/// its byte offset. Returns whether the plain read failed.
fn read_both(bytes: &[u8]) -> Result<bool, TestCaseError> {
    let mut failed = false;
    for salvage in [false, true] {
        let options = McapReadOptions {
            salvage,
            signal_topics: SIGNAL_TOPICS.iter().map(|t| (*t).to_owned()).collect(),
            ..McapReadOptions::default()
        };
        if let Err(e) = read_bytes(bytes, &options) {
            failed |= !salvage;
            let text = e.to_string();
            prop_assert!(text.starts_with("mem.mcap"), "{}", text);
            if let IngestError::McapBroken { .. } = e {
                prop_assert!(text.contains("byte offset"), "{}", text);
            }
        }
    }
    Ok(failed)
}

#[derive(Debug, Clone)]
enum Mutation {
    FlipBit(usize, u8),
    /// A u64 written at a top-level record's length field (index into the list).
    RecordLength(usize, u64),
    /// A u32 or u64 written anywhere (string, map and chunk sizes are u32/u64 fields).
    Word32(usize, u32),
    Word64(usize, u64),
    Truncate(usize),
    Zero(usize, usize),
    Duplicate(usize, usize),
    /// Magic, then `n` pseudo-random bytes from `seed`.
    RandomAfterMagic(u64, usize),
}

fn huge() -> impl Strategy<Value = u64> {
    prop_oneof![
        Just(u64::MAX),
        Just(u64::MAX / 2),
        Just(1 << 44),
        Just(u64::from(u32::MAX)),
        Just(0),
        Just(1),
        any::<u64>(),
        0u64..100_000,
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        3 => (any::<usize>(), 0u8..8).prop_map(|(i, b)| Mutation::FlipBit(i, b)),
        3 => (any::<usize>(), huge()).prop_map(|(i, v)| Mutation::RecordLength(i, v)),
        2 => (any::<usize>(), prop_oneof![Just(u32::MAX), Just(1 << 31), any::<u32>()])
            .prop_map(|(i, v)| Mutation::Word32(i, v)),
        2 => (any::<usize>(), huge()).prop_map(|(i, v)| Mutation::Word64(i, v)),
        1 => any::<usize>().prop_map(Mutation::Truncate),
        2 => (any::<usize>(), 1usize..512).prop_map(|(i, n)| Mutation::Zero(i, n)),
        1 => (any::<usize>(), 1usize..256).prop_map(|(i, n)| Mutation::Duplicate(i, n)),
        1 => (any::<u64>(), 0usize..4096).prop_map(|(s, n)| Mutation::RandomAfterMagic(s, n)),
    ]
}

fn xorshift(mut state: u64, n: usize) -> Vec<u8> {
    state |= 1;
    (0..n)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state.to_le_bytes()[0]
        })
        .collect()
}

fn write_at(bytes: &mut [u8], at: usize, word: &[u8]) {
    if bytes.len() >= word.len() {
        let at = at % (bytes.len() - word.len() + 1);
        bytes[at..at + word.len()].copy_from_slice(word);
    }
}

fn apply(bytes: &mut Vec<u8>, m: &Mutation) {
    let len = bytes.len().max(1);
    match *m {
        Mutation::FlipBit(i, b) => {
            if let Some(x) = bytes.get_mut(i % len) {
                *x ^= 1 << b;
            }
        }
        Mutation::RecordLength(i, v) => {
            let fields = record_length_fields(bytes);
            if !fields.is_empty() {
                let at = fields[i % fields.len()];
                bytes[at..at + 8].copy_from_slice(&v.to_le_bytes());
            }
        }
        Mutation::Word32(i, v) => write_at(bytes, i, &v.to_le_bytes()),
        Mutation::Word64(i, v) => write_at(bytes, i, &v.to_le_bytes()),
        Mutation::Truncate(i) => bytes.truncate(i % len),
        Mutation::Zero(i, n) => {
            let start = i % len;
            let end = (start + n).min(bytes.len());
            bytes[start..end].fill(0);
        }
        Mutation::Duplicate(i, n) => {
            let start = i % len;
            let end = (start + n).min(bytes.len());
            let copy = bytes[start..end].to_vec();
            bytes.splice(end..end, copy);
        }
        Mutation::RandomAfterMagic(seed, n) => {
            bytes.truncate(8);
            bytes.extend(xorshift(seed, n));
        }
    }
}

// Guards the two reproductions: valid magic followed by random bytes, and a
// record length field set huge (the abort `memory allocation of 17584233644041 bytes`).
#[test]
fn random_bytes_after_magic_and_huge_lengths_are_errors() {
    let (_, valid) = base_files().remove(0);
    for seed in 1..200u64 {
        let mut bytes = valid[..8].to_vec();
        bytes.extend(xorshift(seed, 64 * 1024));
        assert!(read_both(&bytes).unwrap(), "seed {seed} read as valid");
    }
    for (name, valid) in base_files() {
        for (k, at) in record_length_fields(&valid).into_iter().enumerate() {
            for huge in [u64::MAX, 17_584_233_644_041, 1 << 40, valid.len() as u64] {
                let mut bytes = valid.clone();
                bytes[at..at + 8].copy_from_slice(&huge.to_le_bytes());
                let failed = read_both(&bytes).unwrap();
                assert!(
                    failed,
                    "{name}: record {k} with length {huge} read as valid"
                );
                let e = read_bytes(&bytes, &McapReadOptions::default()).unwrap_err();
                assert!(
                    matches!(e, IngestError::McapBroken { .. }),
                    "{name}: record {k}: {e}"
                );
            }
        }
    }
}

// Guards the chunk decoders: a chunk header claiming up to the 1 GiB limit of
// uncompressed data, in front of a few KiB of zstd or lz4, is an error after decoding what
// is really there, not an allocation of the claimed size.
#[test]
fn chunk_claiming_a_gigabyte_is_an_error() {
    for (name, options) in layouts().into_iter().skip(1) {
        let valid = to_bytes(&small_table(120), None, &options);
        let chunk = record_length_fields(&valid)
            .into_iter()
            .map(|at| at - 1)
            .find(|&at| valid[at] == 0x06)
            .expect("a chunk record");
        // Chunk body: start time, end time (u64 each), then the uncompressed size.
        let field = chunk + 9 + 16;
        let mut bytes = valid.clone();
        bytes[field..field + 8].copy_from_slice(&((1u64 << 30) - 1).to_le_bytes());
        let e = read_bytes(&bytes, &McapReadOptions::default()).unwrap_err();
        assert!(matches!(e, IngestError::McapBroken { .. }), "{name}: {e}");
        assert!(e.to_string().contains("chunk record 1"), "{name}: {e}");
    }
}

// Guards a table blown up by names: a new marker in every message is refused, not
// allocated as markers x frames (2100 x 2100 cells from 2100 samples).
#[test]
fn sparse_marker_names_are_refused() {
    let mut writer = mcap::Writer::new(std::io::Cursor::new(Vec::new())).unwrap();
    let schema = writer
        .add_schema(mcap_io::MARKER_FRAME_SCHEMA, "jsonschema", b"{}")
        .unwrap();
    let channel = writer
        .add_channel(
            schema,
            "/markers",
            "json",
            &std::collections::BTreeMap::new(),
        )
        .unwrap();
    for i in 0..2100u32 {
        let body = format!(
            "{{\"timestamp\":{{\"sec\":{},\"nsec\":{}}},\"frame\":{i},\"unit\":\"mm\",\
             \"markers\":[{{\"name\":\"m{i}\",\"x\":1.0,\"y\":2.0}}]}}",
            i / 100,
            (i % 100) * 10_000_000
        );
        let ns = u64::from(i) * 10_000_000;
        writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: i,
                    log_time: ns,
                    publish_time: ns,
                },
                body.as_bytes(),
            )
            .unwrap();
    }
    writer.finish().unwrap();
    let bytes = writer.into_inner().into_inner();
    let e = read_bytes(&bytes, &McapReadOptions::default()).unwrap_err();
    assert!(
        matches!(
            e,
            IngestError::McapTrialShape {
                markers: 2100,
                frames: 2100,
                samples: 2100,
                ..
            }
        ),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains("expected most markers in most frames"),
        "{e}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    /// One to three mutations of any valid file: an error or a table, never a panic.
    #[test]
    fn mutated_files_never_panic(
        file in 0usize..11,
        mutations in prop::collection::vec(mutation(), 1..=3),
    ) {
        let files = base_files_cached();
        let (_, valid) = &files[file % files.len()];
        let mut bytes = valid.clone();
        for m in &mutations {
            apply(&mut bytes, m);
        }
        read_both(&bytes)?;
    }
}

/// [`base_files`] once per test binary (proptest calls the body thousands of times).
fn base_files_cached() -> &'static [(String, Vec<u8>)] {
    static FILES: std::sync::OnceLock<Vec<(String, Vec<u8>)>> = std::sync::OnceLock::new();
    FILES.get_or_init(base_files)
}
