//! Property tests: arbitrary bytes and mutated valid files never panic.

use std::path::Path;

use peristalsis_ingest::{
    Calibration, TrialMeta, read_winanalyze, trial_from_export, write_winanalyze,
};
use proptest::prelude::*;

use crate::common::case;

/// Bytes that matter to the reader.
fn interesting_byte() -> impl Strategy<Value = u8> {
    prop_oneof![
        Just(b';'),
        Just(b','),
        Just(b'\t'),
        Just(b'\n'),
        Just(b'\r'),
        Just(b'"'),
        Just(b'.'),
        Just(b'-'),
        Just(b' '),
        Just(b'['),
        Just(b']'),
        Just(b':'),
        Just(b'X'),
        Just(b'Y'),
        Just(b'e'),
        Just(0xEF),
        Just(0xBB),
        Just(0xBF),
        Just(0xFF),
        Just(0xC3),
        b'0'..=b'9',
        any::<u8>(),
    ]
}

#[derive(Debug, Clone)]
enum Mutation {
    Replace(usize, u8),
    Insert(usize, u8),
    Delete(usize),
    Truncate(usize),
    Duplicate(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), interesting_byte()).prop_map(|(i, b)| Mutation::Replace(i, b)),
        4 => (any::<usize>(), interesting_byte()).prop_map(|(i, b)| Mutation::Insert(i, b)),
        3 => any::<usize>().prop_map(Mutation::Delete),
        1 => any::<usize>().prop_map(Mutation::Truncate),
        1 => (any::<usize>(), 1usize..40).prop_map(|(i, n)| Mutation::Duplicate(i, n)),
    ]
}

fn apply(bytes: &mut Vec<u8>, m: &Mutation) {
    let len = bytes.len();
    match *m {
        Mutation::Replace(i, b) if len > 0 => bytes[i % len] = b,
        Mutation::Insert(i, b) => bytes.insert(i % (len + 1), b),
        Mutation::Delete(i) if len > 0 => {
            bytes.remove(i % len);
        }
        Mutation::Truncate(i) => bytes.truncate(i % (len + 1)),
        Mutation::Duplicate(i, n) if len > 0 => {
            let start = i % len;
            let end = (start + n).min(len);
            let chunk: Vec<u8> = bytes[start..end].to_vec();
            bytes.splice(start..start, chunk);
        }
        _ => {}
    }
}

/// Runs the reader and, if it succeeds, the loader with and without calibration.
fn exercise(bytes: &[u8]) {
    let path = Path::new("fuzz.csv");
    if let Ok(export) = read_winanalyze(bytes, path) {
        for meta in [
            TrialMeta::default(),
            TrialMeta {
                frame_rate_hz: Some(50.0),
                calibration: Calibration {
                    metres_per_unit: Some(0.5),
                    ..Calibration::default()
                },
                ..TrialMeta::default()
            },
        ] {
            if let Ok(t) = trial_from_export(&export, path, meta, None) {
                let _ = t.tracks.to_dataframe();
            }
        }
        let _ = write_winanalyze(&export, &Default::default());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(interesting_byte(), 0..600)) {
        exercise(&bytes);
    }

    #[test]
    fn random_text_never_panics(text in "(?s)[ -~\\t\\n\\r;,.\"äö\u{feff}]{0,400}") {
        exercise(text.as_bytes());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn mutated_files_never_panic(case in case(), mutations in prop::collection::vec(mutation(), 1..12)) {
        let mut bytes = write_winanalyze(&case.export, &case.options);
        for m in &mutations {
            apply(&mut bytes, m);
        }
        exercise(&bytes);
    }
}

#[test]
fn pathological_inputs_do_not_panic() {
    let cases: Vec<Vec<u8>> = vec![
        b"".to_vec(),
        b"\xEF\xBB\xBF".to_vec(),
        b"\xEF\xBB".to_vec(),
        b"\xFF\xFET\x00i\x00".to_vec(),
        b"\"".to_vec(),
        b"\"\"\"\n".to_vec(),
        b"Time;A X;A Y\n\"".to_vec(),
        b"Time;A X;A Y\n\"1;2;3".to_vec(),
        b"Time;A X;A Y\n1;\"2\"x;3".to_vec(),
        b"Time;A X;A Y\n;;\n".to_vec(),
        b"Time;A X;A Y\n\r\n\r".to_vec(),
        b"Time [s];A X [mm];A Y [mm];B X [mm];B Y [mm];C X [mm];C Y [mm]\n0;1e308;-1e308;1e308;-1e308;1e308;-1e308\n1;-1e308;1e308;-1e308;1e308;-1e308;1e308\n".to_vec(),
        format!("Time;A X;A Y\n0;{};1\n", "9".repeat(5000)).into_bytes(),
        format!("Time;A X;A Y\n0;{},5;1\n", "1".repeat(5000)).into_bytes(),
        "Frame;A X [mm];A Y [mm];B X [mm];B Y [mm];C X [mm];C Y [mm]\n4294967295;1;1;1;1;1;1\n".into(),
        "Frame;A X [mm];A Y [mm]\n4294967296;1;1\n".into(),
        ":\n:\n:::\nTime;A X\n".into(),
        "Unit: \nTime;A X;A Y\n".into(),
        "[\n]\n(\n)\nTime [;A X (;A Y ]\n1;2;3".into(),
    ];
    for bytes in cases {
        exercise(&bytes);
    }
}
