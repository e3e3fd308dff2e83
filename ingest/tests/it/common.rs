//! Shared helpers and proptest strategies.

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use peristalsis_ingest::{
    Dialect, ExtraColumn, ExtraKind, GapToken, LineEnding, Metadata, NameStyle, PointTrack,
    Separator, TextEncoding, TimeColumn, TimeUnit, Unit, UnitStyle, WinAnalyzeExport, WriteOptions,
};
use proptest::prelude::*;

/// Writes `contents` to `dir/name` and returns the path.
pub fn write_file(dir: &Path, name: &str, contents: impl AsRef<[u8]>) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, contents).unwrap();
    path
}

/// A dialect placeholder for exports built in memory (the writer ignores it except for
/// `metadata`).
pub fn blank_dialect(metadata: Metadata) -> Dialect {
    Dialect {
        separator: Separator::Semicolon,
        decimal_comma: false,
        encoding: peristalsis_ingest::TextEncoding::Utf8,
        bom: false,
        line_ending: LineEnding::Lf,
        unit: None,
        unit_row: false,
        header_line: 1,
        header: Vec::new(),
        metadata,
        format: Default::default(),
    }
}

/// A valid table plus the options to write it with.
#[derive(Debug, Clone)]
pub struct Case {
    pub export: WinAnalyzeExport,
    pub options: WriteOptions,
}

pub fn separator() -> impl Strategy<Value = Separator> {
    prop_oneof![
        Just(Separator::Semicolon),
        Just(Separator::Tab),
        Just(Separator::Comma)
    ]
}

pub fn unit() -> impl Strategy<Value = Unit> {
    prop_oneof![
        Just(Unit::Px),
        Just(Unit::Mm),
        Just(Unit::Cm),
        Just(Unit::M)
    ]
}

/// A coordinate value: mostly moderate, sometimes any finite double (huge, tiny,
/// subnormal, signed zero), sometimes a gap.
pub fn value() -> impl Strategy<Value = Option<f64>> {
    let any_finite = prop::num::f64::POSITIVE
        | prop::num::f64::NEGATIVE
        | prop::num::f64::NORMAL
        | prop::num::f64::SUBNORMAL
        | prop::num::f64::ZERO;
    prop_oneof![
        2 => Just(None),
        12 => (-5000.0f64..5000.0).prop_map(Some),
        2 => (-100i32..100).prop_map(|v| Some(f64::from(v))),
        1 => any_finite.prop_map(Some),
    ]
}

/// A point name: letters, digits, spaces, `_ . -`, umlauts, quotes and the separator.
fn raw_name() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => "[A-Za-z][A-Za-z0-9 _.-]{0,10}",
        1 => "[A-Za-zÄÖÜäöüß][A-Za-z0-9 _.\"äöü;,-]{0,10}",
    ]
}

/// Strictly increasing values starting anywhere.
fn increasing(n: usize, start: f64, steps: Vec<f64>) -> Vec<f64> {
    let mut out = Vec::with_capacity(n);
    let mut t = start;
    for i in 0..n {
        if i > 0 {
            t += steps.get(i).copied().unwrap_or(0.01);
        }
        out.push(t);
    }
    out
}

fn metadata(decimal_comma: bool, unit_pair: Option<Unit>) -> impl Strategy<Value = Metadata> {
    let title = prop::collection::vec("[A-Z][A-Za-z0-9 ]{0,20}", 0..3);
    let notes = prop::collection::vec(
        ("Note[A-Za-z]{0,6}", "[A-Za-z0-9][A-Za-z0-9 ./]{0,15}"),
        0..3,
    );
    let rate_key = prop_oneof![
        Just("Frame rate"),
        Just("Framerate [fps]"),
        Just("fps"),
        Just("Bildrate")
    ];
    let rate = prop::option::of((rate_key, 1.0f64..10000.0));
    let project = prop::option::of("[A-Za-z][A-Za-z0-9 _]{0,12}");
    (title, notes, rate, project).prop_map(move |(title, notes, rate, project)| {
        let mut pairs: Vec<(String, String)> = Vec::new();
        if let Some(p) = project {
            pairs.push(("Project".to_owned(), p.trim().to_owned()));
        }
        if let Some((key, r)) = rate {
            let text = r.to_string();
            let text = if decimal_comma {
                text.replace('.', ",")
            } else {
                text
            };
            pairs.push((key.to_owned(), text));
        }
        if let Some(u) = unit_pair {
            pairs.push(("Unit".to_owned(), u.as_str().to_owned()));
        }
        for (k, v) in notes {
            pairs.push((k, v.trim().to_owned()));
        }
        Metadata {
            title: title.into_iter().map(|t| t.trim().to_owned()).collect(),
            pairs,
        }
    })
}

fn options() -> impl Strategy<Value = WriteOptions> {
    (
        (
            separator(),
            any::<bool>(),
            any::<bool>(),
            any::<bool>(),
            prop_oneof![
                6 => Just(TextEncoding::Utf8),
                1 => Just(TextEncoding::Utf16Le),
                1 => Just(TextEncoding::Utf16Be),
                2 => Just(TextEncoding::Windows1252),
            ],
        ),
        (
            prop_oneof![
                Just(UnitStyle::Brackets),
                Just(UnitStyle::UnitRow),
                Just(UnitStyle::Metadata)
            ],
            prop_oneof![
                Just(NameStyle::Space),
                Just(NameStyle::Underscore),
                Just(NameStyle::Dot)
            ],
            any::<bool>(),
        ),
        (
            prop_oneof![Just("Time"), Just("t"), Just("Zeit"), Just("time")],
            prop_oneof![
                Just("Frame"),
                Just("Frame #"),
                Just("Bild"),
                Just("frame"),
                Just("Frame Nr.")
            ],
        ),
        (
            any::<bool>(),
            prop_oneof![
                Just(GapToken::Empty),
                Just(GapToken::Dash),
                Just(GapToken::NaN),
                Just(GapToken::LowerNan)
            ],
            any::<bool>(),
            0usize..3,
        ),
    )
        .prop_map(
            |(
                (separator, decimal_comma, bom, crlf, encoding),
                (unit_style, name_style, lowercase_axis),
                (time_label, frame_label),
                (quote_header, gap, trailing_separator, trailing_blank_lines),
            )| WriteOptions {
                separator,
                decimal_comma: decimal_comma && separator.allows_decimal_comma(),
                encoding,
                bom: bom && encoding == TextEncoding::Utf8,
                line_ending: if crlf {
                    LineEnding::CrLf
                } else {
                    LineEnding::Lf
                },
                unit_style,
                name_style,
                lowercase_axis,
                time_label: time_label.to_owned(),
                frame_label: frame_label.to_owned(),
                quote_header,
                gap,
                trailing_separator,
                trailing_blank_lines,
            },
        )
}

/// Random valid tables: 3-14 points, 1-200 frames, random gaps and values, optional
/// time/frame columns, extras, metadata, every unit; paired with random write options.
pub fn case() -> impl Strategy<Value = Case> {
    (options(), 3usize..=14, 1usize..=200).prop_flat_map(|(options, n_points, n_rows)| {
        let sep_char = char::from(options.separator.byte());
        let names = prop::collection::vec(raw_name(), n_points).prop_map(move |raw| {
            // Only the chosen separator may appear in names (it gets quoted); other
            // separator characters could make another separator score higher.
            let mut names: Vec<String> = Vec::new();
            for (i, name) in raw.into_iter().enumerate() {
                let mut name: String = name
                    .chars()
                    .filter(|&c| !matches!(c, ';' | ',') || c == sep_char)
                    .collect::<String>()
                    .trim()
                    .to_owned();
                if name.is_empty() {
                    name = format!("P{i}");
                }
                while names.contains(&name) {
                    name.push_str(&i.to_string());
                }
                names.push(name);
            }
            names
        });
        let point_unit = prop::option::weighted(0.85, unit());
        let shared_unit = unit();
        let mixed = any::<bool>();
        let units = prop::collection::vec(point_unit, n_points);
        let coords = prop::collection::vec(
            (
                prop::collection::vec(value(), n_rows),
                prop::collection::vec(value(), n_rows),
            ),
            n_points,
        );
        let time = prop::option::of((
            prop_oneof![Just(TimeUnit::S), Just(TimeUnit::Ms)],
            -1000.0f64..1000.0,
            prop::collection::vec(1e-4f64..10.0, n_rows),
        ));
        let frame = prop::option::of((0u32..1_000_000, prop::collection::vec(1u32..5, n_rows)));
        let extras = prop::collection::vec(
            (
                prop::option::of(0..n_points),
                prop_oneof![
                    Just("v"),
                    Just("vX"),
                    Just("vY"),
                    Just("a"),
                    Just("aX"),
                    Just("aY"),
                    Just("Angle")
                ],
                prop::option::of(prop_oneof![
                    Just("m/s"),
                    Just("mm/s"),
                    Just("m/s²"),
                    Just("deg")
                ]),
                prop::collection::vec(value(), n_rows),
            ),
            0..3,
        );
        let decimal_comma = options.decimal_comma;
        (
            Just(options),
            names,
            (shared_unit, mixed, units, any::<bool>(), unit()),
            coords,
            time,
            frame,
            extras,
        )
            .prop_flat_map(
                move |(options, names, units, coords, time, frame, extras)| {
                    let (shared, mixed, units, unit_pair, pair_choice) = units;
                    let metadata_style = options.unit_style == UnitStyle::Metadata;
                    // With a `Unit:` line a point without unit would inherit it, so the
                    // metadata style needs a unit on every point.
                    let units: Vec<Option<Unit>> = if !mixed {
                        vec![Some(shared); n_points]
                    } else if metadata_style {
                        units.into_iter().map(|u| u.or(Some(shared))).collect()
                    } else {
                        units
                    };
                    let pair_unit = if metadata_style {
                        units.first().copied().flatten()
                    } else if unit_pair && units.iter().all(Option::is_some) {
                        // Overridden by brackets / the unit row, so any unit will do.
                        Some(pair_choice)
                    } else {
                        None
                    };
                    metadata(decimal_comma, pair_unit).prop_map(move |metadata| {
                        let points = names
                            .iter()
                            .zip(&units)
                            .zip(&coords)
                            .map(|((name, unit), (x, y))| PointTrack {
                                name: name.clone(),
                                unit: *unit,
                                x: x.clone(),
                                y: y.clone(),
                                confidence: None,
                                individual: None,
                                camera: None,
                            })
                            .collect();
                        let time = time.clone().map(|(unit, start, steps)| TimeColumn {
                            unit,
                            values: increasing(n_rows, start, steps),
                        });
                        let frame = frame.clone().map(|(start, steps)| {
                            let mut f = start;
                            (0..n_rows)
                                .map(|i| {
                                    if i > 0 {
                                        f += steps.get(i).copied().unwrap_or(1);
                                    }
                                    f
                                })
                                .collect()
                        });
                        let extras = extras
                            .iter()
                            .map(|(point, quantity, unit, values)| {
                                let kind = match quantity.chars().next() {
                                    Some('v') => ExtraKind::Velocity,
                                    Some('a') => ExtraKind::Acceleration,
                                    _ => ExtraKind::Other,
                                };
                                let point = point
                                    .filter(|_| kind != ExtraKind::Other)
                                    .and_then(|i| names.get(i).cloned());
                                ExtraColumn {
                                    name: match &point {
                                        Some(p) => format!("{p} {quantity}"),
                                        None => (*quantity).to_owned(),
                                    },
                                    point,
                                    kind,
                                    unit: unit.map(str::to_owned),
                                    values: values.clone(),
                                }
                            })
                            .collect();
                        Case {
                            export: WinAnalyzeExport {
                                dialect: blank_dialect(metadata),
                                time,
                                frame,
                                points,
                                extras,
                                row_lines: Vec::new(),
                                warnings: Vec::new(),
                            },
                            options: options.clone(),
                        }
                    })
                },
            )
    })
}
