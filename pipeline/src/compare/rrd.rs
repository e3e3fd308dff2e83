//! The comparison recording: every run's head and middle segment on shared timelines.

use crate::record::TIMELINE_TIME;

use std::path::Path;

use re_sdk::log::TimeColumn;
use re_sdk::{EntityPath, EntityPathPart, RecordingStream, SerializedComponentColumn};
use re_sdk_types::archetypes::{Scalars, SeriesLines};
use re_sdk_types::components::Color;

use super::{CompareRun, TIMELINE_CYCLES};
use crate::record::RecordError;

const PALETTE: [(u8, u8, u8); 7] = [
    (0xE6, 0x9F, 0x00),
    (0x56, 0xB4, 0xE9),
    (0x00, 0x9E, 0x73),
    (0xF0, 0xE4, 0x42),
    (0xCC, 0x79, 0xA7),
    (0x00, 0x72, 0xB2),
    (0xD5, 0x5E, 0x00),
];

/// Entity `<group...>/<run id>` with the id escaped as one path part.
pub fn run_entity(group: &[&str], id: &str) -> EntityPath {
    let mut parts: Vec<EntityPathPart> = group.iter().map(|g| EntityPathPart::new(*g)).collect();
    parts.push(EntityPathPart::new(id));
    EntityPath::new(parts)
}

/// Logs the comparison: per run `head/position/<id>` (displacement from the first sample),
/// `head/velocity/<id>` and `segment/displacement/<id>` (the middle marker, Fig. 31), on the
/// timelines `time` (s since the run's first sample) and [`TIMELINE_CYCLES`].
pub fn log_comparison(
    path: &Path,
    rec: &RecordingStream,
    runs: &[CompareRun],
) -> Result<(), RecordError> {
    for (k, r) in runs.iter().enumerate() {
        let c = PALETTE[k % PALETTE.len()];
        let colour = Color::from_rgb(c.0, c.1, c.2);
        let t0 = r
            .time_s
            .iter()
            .copied()
            .find(|t| t.is_finite())
            .unwrap_or(0.0);
        let first = |x: &[f64]| x.iter().copied().find(|v| v.is_finite()).unwrap_or(0.0);
        let (h0, s0) = (first(&r.head_x_m), first(&r.segment_x_m));
        let head: Vec<f64> = r.head_x_m.iter().map(|x| x - h0).collect();
        let seg: Vec<f64> = r.segment_x_m.iter().map(|x| x - s0).collect();
        let label = format!("{} ({})", r.id, r.kind.name());
        for (entity, values, name) in [
            (
                run_entity(&["head", "position"], &r.id),
                &head,
                label.clone(),
            ),
            (
                run_entity(&["head", "velocity"], &r.id),
                &r.head_velocity_mps,
                label.clone(),
            ),
            (
                run_entity(&["segment", "displacement"], &r.id),
                &seg,
                format!("{label}, marker {}", r.segment_marker),
            ),
        ] {
            let rows: Vec<usize> = (0..values.len().min(r.time_s.len()))
                .filter(|&i| values[i].is_finite() && r.time_s[i].is_finite())
                .collect();
            if rows.is_empty() {
                continue;
            }
            rec.log_static(
                entity.clone(),
                &SeriesLines::new()
                    .with_names([name])
                    .with_colors([colour])
                    .with_widths([1.5]),
            )
            .map_err(|e| RecordError::sdk(path, e))?;
            let mut index = vec![TimeColumn::new_duration_secs(
                TIMELINE_TIME,
                rows.iter().map(|&i| r.time_s[i] - t0),
            )];
            if r.cycle_time_s.is_finite() && r.cycle_time_s > 0.0 {
                index.push(TimeColumn::new_duration_secs(
                    TIMELINE_CYCLES,
                    rows.iter().map(|&i| (r.time_s[i] - t0) / r.cycle_time_s),
                ));
            }
            let columns: Vec<SerializedComponentColumn> =
                Scalars::new(rows.iter().map(|&i| values[i]))
                    .columns_of_unit_batches()
                    .map_err(|e| RecordError::serialization(path, &entity.to_string(), e))?
                    .collect();
            rec.send_columns(entity, index, columns)
                .map_err(|e| RecordError::sdk(path, e))?;
        }
    }
    Ok(())
}
