//! Hand-written exports of specific dialect features.

#![allow(clippy::unwrap_used)]

use std::path::Path;

use peristalsis_ingest::{
    ExtraKind, LineEnding, Separator, TextEncoding, TimeUnit, Unit, WinAnalyzeExport,
    read_winanalyze,
};

fn read(text: impl AsRef<[u8]>) -> WinAnalyzeExport {
    match read_winanalyze(text.as_ref(), Path::new("t.csv")) {
        Ok(e) => e,
        Err(e) => panic!("{e}"),
    }
}

/// A German export as WINanalyze writes it on Windows ("ANSI" or "Unicode").
const GERMAN: &str = "Projekt: Größenversuch\r\n\
                      Einheit: mm\r\n\
                      Bild;Zeit [s];Kopf X;Kopf Y;Fuß X;Fuß Y;Schwanz X;Schwanz Y\r\n\
                      1;0,00;310,5;12,25;165,0;12,0;20,5;11,5\r\n\
                      2;0,01;311,5;12,5;166;12,5;21,25;11,75\r\n";

// Guards issue 13 item 2: Windows-1252 and UTF-16 exports read like their UTF-8 twin,
// with a warning naming the encoding.
#[test]
fn windows_encodings_read_like_utf8() {
    let utf8 = read(GERMAN);
    assert_eq!(utf8.dialect.encoding, TextEncoding::Utf8);
    assert!(utf8.warnings.is_empty(), "{:?}", utf8.warnings);
    let utf16le = TextEncoding::Utf16Le.encode(GERMAN).unwrap();
    let cases = [
        (
            TextEncoding::Windows1252,
            TextEncoding::Windows1252.encode(GERMAN).unwrap(),
            "Windows-1252",
        ),
        (
            TextEncoding::Utf16Le,
            utf16le.clone(),
            "UTF-16LE (byte-order mark)",
        ),
        (
            TextEncoding::Utf16Be,
            TextEncoding::Utf16Be.encode(GERMAN).unwrap(),
            "UTF-16BE (byte-order mark)",
        ),
        (
            TextEncoding::Utf16Le,
            utf16le[2..].to_vec(),
            "UTF-16LE (no byte-order mark",
        ),
    ];
    for (encoding, bytes, warning) in cases {
        let e = read(&bytes);
        assert_eq!(e.dialect.encoding, encoding, "{warning}");
        assert!(!e.dialect.bom);
        assert_eq!(e.dialect.metadata, utf8.dialect.metadata, "{warning}");
        assert_eq!(e.dialect.metadata.project(), Some("Größenversuch"));
        assert_eq!(e.points, utf8.points, "{warning}");
        assert_eq!(e.time, utf8.time, "{warning}");
        assert_eq!(e.dialect.header, utf8.dialect.header);
        assert!(
            e.warnings.iter().any(|w| w.contains(warning)),
            "{warning}: {:?}",
            e.warnings
        );
    }
    // The Windows-1252 warning says where the file stopped being UTF-8: `ö` of line 1.
    let e = read(TextEncoding::Windows1252.encode(GERMAN).unwrap());
    assert!(
        e.warnings[0].contains("byte 0xF6 at line 1, column 12, byte offset 11"),
        "{:?}",
        e.warnings
    );
}

#[test]
fn german_export_with_bom_crlf_metadata_and_decimal_comma() {
    let text = "\u{feff}WINanalyze 2.4 Export\r\n\
                Projekt: Wurm 3\r\n\
                Framerate [fps]: 100\r\n\
                Einheit: mm\r\n\
                \r\n\
                Bild;Zeit [s];Kopf X;Kopf Y;Mitte X;Mitte Y;Schwanz X;Schwanz Y;\r\n\
                1;0,00;310,5;12,25;165,0;12,0;20,5;-;\r\n\
                2;0,01;311,5;12,5;166;NaN;21,25;11,75;\r\n\
                \r\n\r\n";
    let e = read(text);
    let d = &e.dialect;
    assert_eq!(d.separator, Separator::Semicolon);
    assert!(d.decimal_comma && d.bom && !d.unit_row);
    assert_eq!(d.line_ending, LineEnding::CrLf);
    assert_eq!(d.header_line, 6);
    assert_eq!(d.unit, Some(Unit::Mm));
    assert_eq!(d.metadata.title, ["WINanalyze 2.4 Export"]);
    assert_eq!(d.metadata.frame_rate_hz(), Some(100.0));
    assert_eq!(d.metadata.project(), Some("Wurm 3"));
    assert_eq!(d.metadata.unit(), Some(Unit::Mm));
    assert_eq!(d.metadata.pairs.len(), 3);
    assert_eq!(e.frame, Some(vec![1, 2]));
    let time = e.time.as_ref().unwrap();
    assert_eq!(
        (time.unit, time.values.as_slice()),
        (TimeUnit::S, &[0.0, 0.01][..])
    );
    let names: Vec<&str> = e.points.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["Kopf", "Mitte", "Schwanz"]);
    assert_eq!(e.points[0].x, [Some(310.5), Some(311.5)]);
    assert_eq!(e.points[1].y, [Some(12.0), None]);
    assert_eq!(e.points[2].y, [None, Some(11.75)]);
    assert_eq!(e.row_lines, [7, 8]);
}

#[test]
fn unit_row_and_milliseconds() {
    let text = "Frame;Time;A X;A Y;B X;B Y;C X;C Y\n\
                ;[ms];[cm];[cm];[px];[px];[m];[m]\n\
                0;0;1;2;3;4;5;6\n\
                1;10;1;2;3;4;5;6\n";
    let e = read(text);
    assert!(e.dialect.unit_row);
    let time = e.time.as_ref().unwrap();
    assert_eq!(time.unit, TimeUnit::Ms);
    assert_eq!(time.seconds(), [0.0, 0.01]);
    let units: Vec<_> = e.points.iter().map(|p| p.unit).collect();
    assert_eq!(units, [Some(Unit::Cm), Some(Unit::Px), Some(Unit::M)]);
    assert_eq!(e.dialect.unit, None);
    // `Time [ms]` in the header says the same.
    let e = read("Time [ms];A X [mm];A Y [mm]\n0;1;2\n5;1;2\n");
    assert_eq!(e.time.as_ref().unwrap().seconds(), [0.0, 0.005]);
}

/// Guards issue 13 item 1: the usual unit row has an empty frame cell (frames have no unit)
/// and often bare units; it is read as units, not as a data row.
#[test]
fn unit_row_with_empty_frame_cell_and_bare_units() {
    for (sep, units) in [
        (';', ";s;mm;mm;mm;mm;mm;mm"),
        ('\t', "\ts\tmm\tmm\tmm\tmm\tmm\tmm"),
        (',', ",s,mm,mm,mm,mm,mm,mm"),
        (';', ";[s];[mm];[mm];[mm];[mm];[mm];[mm]"),
        (';', " ; ms ; cm ; cm ; cm ; cm ; cm ; cm "),
    ] {
        let header =
            ["Frame", "Time", "A X", "A Y", "B X", "B Y", "C X", "C Y"].join(&sep.to_string());
        let row = |f: u32, t: &str| {
            [f.to_string().as_str(), t, "1", "2", "3", "4", "5", "6"].join(&sep.to_string())
        };
        let text = format!("{header}\n{units}\n{}\n{}\n", row(0, "0"), row(1, "10"));
        let e = read(&text);
        assert!(e.dialect.unit_row, "{units:?}");
        assert_eq!(e.row_lines, [3, 4], "{units:?}");
        let ms = units.contains("ms");
        let time = e.time.as_ref().unwrap();
        assert_eq!(
            time.unit,
            if ms { TimeUnit::Ms } else { TimeUnit::S },
            "{units:?}"
        );
        let unit = if ms { Unit::Cm } else { Unit::Mm };
        assert!(e.points.iter().all(|p| p.unit == Some(unit)), "{units:?}");
    }
    // A row of gaps under the header stays data: `NaN` is no unit.
    let e = read("Frame;Time;A X;A Y\n0;0;NaN;NaN\n1;0.01;1;2\n");
    assert!(!e.dialect.unit_row);
    assert_eq!(e.row_lines, [2, 3]);
}

#[test]
fn name_styles_and_case() {
    let e = read(
        "t [s]\tHead_X [mm]\tHead_y [mm]\tmid.x [mm]\tmid.Y [mm]\tTail x\tTail Y\n0\t1\t2\t3\t4\t5\t6\n",
    );
    assert_eq!(e.dialect.separator, Separator::Tab);
    let names: Vec<&str> = e.points.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["Head", "mid", "Tail"]);
    assert_eq!(e.points[2].unit, None);
    assert_eq!(e.points[1].y, [Some(4.0)]);
}

#[test]
fn comma_separated_quoted_with_extras() {
    let text = "\"Time [s]\",\"A X [mm]\",\"A Y [mm]\",\"A vX [m/s]\",\"A v\",vY,\"B X [mm]\",\"B Y [mm]\",Comment,\"C, left X [mm]\",\"C, left Y [mm]\",\n\
                0.0,1.5,2.5,0.1,0.2,0.3,3,4,7,5,6,\n\
                0.5,-1e-3,,nan,-,,3,4,,5,6,,,\n";
    let e = read(text);
    assert_eq!(e.dialect.separator, Separator::Comma);
    assert!(!e.dialect.decimal_comma);
    let names: Vec<&str> = e.points.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["A", "B", "C, left"]);
    assert_eq!(e.points[0].x, [Some(1.5), Some(-1e-3)]);
    assert_eq!(e.points[0].y, [Some(2.5), None]);
    let extras: Vec<(&str, Option<&str>, ExtraKind, Option<&str>)> = e
        .extras
        .iter()
        .map(|x| {
            (
                x.name.as_str(),
                x.point.as_deref(),
                x.kind,
                x.unit.as_deref(),
            )
        })
        .collect();
    assert_eq!(
        extras,
        [
            ("A vX", Some("A"), ExtraKind::Velocity, Some("m/s")),
            ("A v", Some("A"), ExtraKind::Velocity, None),
            ("vY", None, ExtraKind::Velocity, None),
            ("Comment", None, ExtraKind::Other, None),
        ]
    );
    assert_eq!(e.extras[0].values, [Some(0.1), None]);
    assert!(
        e.warnings.iter().any(|w| w.contains("`Comment`")),
        "{:?}",
        e.warnings
    );
}

#[test]
fn column_order_is_free_and_blank_names_are_ignored() {
    let e = read("A Y [mm];;A X [mm];Frame #;B X [mm];B Y [mm]\n1;junk;2;7;3;4\n");
    assert_eq!(e.frame, Some(vec![7]));
    assert_eq!(e.points[0].x, [Some(2.0)]);
    assert_eq!(e.points[0].y, [Some(1.0)]);
    assert!(e.warnings.iter().any(|w| w.contains("no name")));
}

#[test]
fn tab_rows_of_gaps_and_trailing_tabs() {
    let e =
        read("A X [mm]\tA Y [mm]\tB X [mm]\tB Y [mm]\t\t\n1\t2\t3\t4\t\t\n\t\t\t\n\t\t\t\t\t\n");
    assert_eq!(e.n_rows(), 3);
    assert_eq!(e.points[1].y, [Some(4.0), None, None]);
}

#[test]
fn frame_rate_keys() {
    for (line, rate) in [
        ("Frame rate: 100", 100.0),
        ("Framerate [fps]: 50", 50.0),
        ("fps: 29.97", 29.97),
        ("FPS: 25,5 Hz", 25.5),
        ("Frames per second:;200;;", 200.0),
    ] {
        let e = read(format!("{line}\nFrame;A X;A Y\n0;1;2\n"));
        assert_eq!(e.dialect.metadata.frame_rate_hz(), Some(rate), "{line}");
    }
}

#[test]
fn decimal_comma_with_tab() {
    let e = read("Zeit [s]\tA X [mm]\tA Y [mm]\n0\t1\t2\n0,04\t1,5\t-2,25\n");
    assert!(e.dialect.decimal_comma);
    assert_eq!(e.points[0].y, [Some(2.0), Some(-2.25)]);
}
