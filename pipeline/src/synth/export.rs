//! A synthetic trial laid out as a WINanalyze export (units, axis sign, time column).

use peristalsis_ingest::winanalyze::{
    Dialect, Metadata, PointTrack, Separator, TextFormat, TimeColumn, TimeUnit, Unit,
    WinAnalyzeExport,
};

use crate::synth::SynthTrial;

/// How a synthetic trial is laid out as a WINanalyze export.
#[derive(Debug, Clone)]
pub struct ExportLayout {
    /// Length unit of the coordinates.
    pub unit: Unit,
    /// File units per metre.
    pub per_metre: f64,
    /// +1, or -1 to write the robot travelling toward -x.
    pub x_sign: f64,
    /// Write a time column (else only the frame column and a `Frame rate:` line).
    pub with_time: bool,
    /// Frame rate for the `Frame rate:` metadata line, Hz.
    pub frame_rate_hz: f64,
    /// Title line.
    pub title: String,
}

/// The export of a synthetic trial: coordinates rounded to 1e-4 file units (0.1 um in mm,
/// like a digitiser's output), times to 1 us, gaps where the trial has NaN.
pub fn to_export(trial: &SynthTrial, layout: &ExportLayout) -> WinAnalyzeExport {
    let quantise = |v: f64| (v * 1e4).round() / 1e4;
    let to_file = |v: f64, s: f64| v.is_finite().then(|| quantise(s * v * layout.per_metre));
    let points = trial
        .markers
        .iter()
        .enumerate()
        .map(|(m, name)| {
            PointTrack::new(
                name.clone(),
                Some(layout.unit),
                trial.x_m[m]
                    .iter()
                    .map(|&v| to_file(v, layout.x_sign))
                    .collect(),
                trial.y_m[m].iter().map(|&v| to_file(v, 1.0)).collect(),
            )
        })
        .collect();
    let pairs = vec![
        ("Project".to_string(), "peristalsis synth".to_string()),
        (
            "Frame rate".to_string(),
            format!("{}", layout.frame_rate_hz),
        ),
    ];
    let dialect = Dialect::in_memory(
        TextFormat::default(),
        Separator::Semicolon,
        Some(layout.unit),
        Metadata {
            title: vec![layout.title.clone()],
            pairs,
        },
    );
    let time = layout.with_time.then(|| TimeColumn {
        unit: TimeUnit::S,
        values: trial
            .time_s
            .iter()
            .map(|&t| (t * 1e6).round() / 1e6)
            .collect(),
    });
    let frame = Some((0..trial.time_s.len() as u32).collect());
    WinAnalyzeExport::in_memory(dialect, time, frame, points)
}
