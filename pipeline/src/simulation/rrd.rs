//! The simulated body in the recording, under `/sim`.

use std::path::Path;

use peristalsis_models::sim::{SimRun, StripKind};
use re_sdk::log::TimeColumn;
use re_sdk::{EntityPath, RecordingStream, SerializedComponentColumn};
use re_sdk_types::archetypes::{LineStrips2D, Points2D, Scalars, SeriesLines, Transform3D};
use re_sdk_types::components::{LineStrip2D, Radius};

use super::RECORDING_RATE_HZ;
use crate::record::{
    CONTACT_RGB, FREE_RGB, NEUTRAL_RGB, RecordError, TIMELINE_FRAME, TIMELINE_TIME, rgb,
};

// Okabe–Ito colours: contact and free feet as the trial's markers, bars in the neutral grey.
const BAR_RGB: (u8, u8, u8) = NEUTRAL_RGB;
const ACTUATOR_RGB: (u8, u8, u8) = (0xE6, 0x9F, 0x00);
const SPRING_RGB: (u8, u8, u8) = (0x00, 0x9E, 0x73);

/// Entity of the strips of one kind: `sim/body/{bars,actuators,springs}`.
pub fn sim_body_entity(kind: &str) -> EntityPath {
    EntityPath::from(format!("sim/body/{kind}"))
}

/// Logs the simulated run under `/sim`: `sim/body/bars`, `sim/body/actuators` (a foot on the
/// ground colours its actuator like the contact), `sim/body/springs` (line strips per sample,
/// at most [`RECORDING_RATE_HZ`]), `sim/feet` (points, contact in vermillion, free in sky
/// blue), `sim/actuator/length/<i>`, `sim/actuator/command/<i>` and `sim/com/{x,y}` (scalars,
/// every sample). Timelines: `time` (simulated s) and `frame` (sample index), shared with the
/// analysis' entities.
pub fn log_simulation(path: &Path, rec: &RecordingStream, run: &SimRun) -> Result<(), RecordError> {
    let every = (run.params.output_rate_hz / RECORDING_RATE_HZ)
        .ceil()
        .max(1.0) as usize;
    let frames: Vec<usize> = (0..run.time_s.len()).step_by(every).collect();
    rec.log_static("sim", &Transform3D::from_scale((1.0, -1.0, 1.0)))
        .map_err(|e| RecordError::sdk(path, e))?;
    log_body_strips(path, rec, run, &frames)?;
    log_feet(path, rec, run, &frames)?;
    log_series(path, rec, run)
}

/// The `time` and `frame` index of samples `rows`.
fn sample_index(run: &SimRun, rows: &[usize]) -> [TimeColumn; 2] {
    [
        TimeColumn::new_duration_secs(TIMELINE_TIME, rows.iter().map(|&i| run.time_s[i])),
        TimeColumn::new_sequence(TIMELINE_FRAME, rows.iter().map(|&i| i as i64)),
    ]
}

/// `sim/body/{bars,actuators,springs}`: the body's line strips at samples `frames`; a foot
/// on the ground colours its actuator like the contact.
fn log_body_strips(
    path: &Path,
    rec: &RecordingStream,
    run: &SimRun,
    frames: &[usize],
) -> Result<(), RecordError> {
    let sdk = |e| RecordError::sdk(path, e);
    let ns = run.time_s.len();
    let body = &run.body;
    for (name, colour_of) in [("bars", 0_u8), ("actuators", 1), ("springs", 2)] {
        let selected: Vec<_> = body
            .strips
            .iter()
            .filter(|s| match (colour_of, s.kind) {
                (0, StripKind::Bar(_)) => true,
                (1, StripKind::Actuator) => true,
                (2, StripKind::AxialSpring) => true,
                _ => false,
            })
            .collect();
        if selected.is_empty() || body.x_m.len() < ns * body.points_per_frame {
            continue;
        }
        let mut strips = Vec::with_capacity(frames.len() * selected.len());
        let mut colours = Vec::with_capacity(strips.capacity());
        for &f in frames {
            for s in &selected {
                strips.push(LineStrip2D::from_iter(
                    body.strip_points(f, s)
                        .into_iter()
                        .map(|(x, y)| (x as f32, y as f32)),
                ));
                colours.push(rgb(match colour_of {
                    0 => BAR_RGB,
                    1 if run.foot_contact[s.segment][f] => CONTACT_RGB,
                    1 => ACTUATOR_RGB,
                    _ => SPRING_RGB,
                }));
            }
        }
        let what = format!("sim/body/{name} (LineStrips2D)");
        let mut columns: Vec<SerializedComponentColumn> = LineStrips2D::new(strips)
            .with_colors(colours)
            .columns(std::iter::repeat_n(selected.len(), frames.len()))
            .map_err(|e| RecordError::serialization(path, &what, e))?
            .collect();
        columns.extend(
            LineStrips2D::update_fields()
                .with_radii(std::iter::repeat_n(
                    Radius::new_ui_points(1.0),
                    frames.len(),
                ))
                .columns_of_unit_batches()
                .map_err(|e| RecordError::serialization(path, &what, e))?,
        );
        rec.send_columns(sim_body_entity(name), sample_index(run, frames), columns)
            .map_err(sdk)?;
    }
    Ok(())
}

/// `sim/feet`: the feet at samples `frames`, contact in vermillion, free in sky blue.
fn log_feet(
    path: &Path,
    rec: &RecordingStream,
    run: &SimRun,
    frames: &[usize],
) -> Result<(), RecordError> {
    let sdk = |e| RecordError::sdk(path, e);
    let n = run.params.n_segments;
    let mut positions = Vec::with_capacity(frames.len() * n);
    let mut colours = Vec::with_capacity(frames.len() * n);
    for &f in frames {
        for s in 0..n {
            positions.push((run.foot_x_m[s][f] as f32, run.foot_y_m[s][f] as f32));
            colours.push(rgb(if run.foot_contact[s][f] {
                CONTACT_RGB
            } else {
                FREE_RGB
            }));
        }
    }
    let what = "sim/feet (Points2D)";
    let mut columns: Vec<SerializedComponentColumn> = Points2D::new(positions)
        .with_colors(colours)
        .columns(std::iter::repeat_n(n, frames.len()))
        .map_err(|e| RecordError::serialization(path, what, e))?
        .collect();
    columns.extend(
        Points2D::update_fields()
            .with_radii(std::iter::repeat_n(
                Radius::new_ui_points(4.0),
                frames.len(),
            ))
            .columns_of_unit_batches()
            .map_err(|e| RecordError::serialization(path, what, e))?,
    );
    rec.send_columns("sim/feet", sample_index(run, frames), columns)
        .map_err(sdk)?;

    Ok(())
}

/// The scalar series of every sample: `sim/actuator/length/<i>`, `sim/actuator/command/<i>`
/// (eq. 7-1) and `sim/com/{x,y}`.
fn log_series(path: &Path, rec: &RecordingStream, run: &SimRun) -> Result<(), RecordError> {
    let sdk = |e| RecordError::sdk(path, e);
    let ns = run.time_s.len();
    let n = run.params.n_segments;
    let all: Vec<usize> = (0..ns).collect();
    let series = |entity: EntityPath, name: String, values: &[f64]| {
        rec.log_static(entity.clone(), &SeriesLines::new().with_names([name]))
            .map_err(sdk)?;
        let columns: Vec<SerializedComponentColumn> = Scalars::new(values.iter().copied())
            .columns_of_unit_batches()
            .map_err(|e| RecordError::serialization(path, &entity.to_string(), e))?
            .collect();
        rec.send_columns(entity, sample_index(run, &all), columns)
            .map_err(sdk)
    };
    for s in 0..n {
        series(
            EntityPath::from(format!("sim/actuator/length/{s}")),
            format!("actuator {} length", s + 1),
            &run.actuator_length_m[s],
        )?;
        series(
            EntityPath::from(format!("sim/actuator/command/{s}")),
            format!("actuator {} command (eq. 7-1)", s + 1),
            &run.actuator_command_m[s],
        )?;
    }
    series(
        EntityPath::from("sim/com/x"),
        "centre of mass x".into(),
        &run.com_x_m,
    )?;
    series(
        EntityPath::from("sim/com/y"),
        "centre of mass y".into(),
        &run.com_y_m,
    )?;
    Ok(())
}
