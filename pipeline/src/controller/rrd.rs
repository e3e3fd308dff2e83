//! Rerun recordings of the controller, written headless and atomically through
//! [`crate::record`]'s encoder.
//!
//! `<id>.rrd` of `controller run` (timelines `time`, duration `(t - 1)` x seconds per step,
//! and `step`, the appendix loop variable `t`):
//! - static kymographs, rows = elements with the head (element 150) at the top, columns =
//!   steps (Fig. 38): [`ENTITY_E_LONG`] (RGB image, black to green), [`ENTITY_E_CIRC`]
//!   (black to blue), [`ENTITY_E_BOTH`] (green = E_long, blue = E_circ in one image), and
//!   the f32 tensors [`ENTITY_LML`], [`ENTITY_HML`] (`[element, step]`, same row order);
//! - [`ENTITY_OUTLINE`]: the body outline, two line strips per recorded step (`x`, `+-HML/2`
//!   in metres, tail to head), every [`outline_stride`]-th analysed step;
//! - scalar series: `series/speed_mps` (running mean), `series/speed_raw_mps`,
//!   `series/activation_pct` (running mean), `series/activation_raw_pct`,
//!   `series/wie_left`, `series/wie_right`.
//!
//! `sweep.rrd` of `controller sweep` (all static): f32 tensors `[wie_left, wie_right]`
//! [`ENTITY_SWEEP_TEMPORAL`] (Hz, + head to tail) and [`ENTITY_SWEEP_SPATIAL`] (waves per
//! body), and heatmap images of both (`.../heatmap`, WieLeft across, WieRight up; temporal
//! frequency on a blue-white-red diverging map symmetric about 0, spatial frequency on
//! viridis; grey where not finite).

use std::path::Path;

use peristalsis_models::controller::{BodyKinematics, ControllerRun, StateArray, SweepResult};
use re_sdk::RecordingStream;
use re_sdk::log::TimeColumn;
use re_sdk_types::archetypes::{Image, LineStrips2D, Scalars, SeriesLines, Tensor, Transform3D};
use re_sdk_types::components::{Color, LineStrip2D, Radius, ValueRange};
use re_sdk_types::datatypes::{TensorBuffer, TensorData};

use crate::record::{RecordError, write_atomic_recording};

/// E_long kymograph image (green).
pub const ENTITY_E_LONG: &str = "kymograph/e_long";
/// E_circ (`EHoop`) kymograph image (blue).
pub const ENTITY_E_CIRC: &str = "kymograph/e_circ";
/// Both E arrays in one image (green and blue channels).
pub const ENTITY_E_BOTH: &str = "kymograph/e_both";
/// LML kymograph tensor.
pub const ENTITY_LML: &str = "kymograph/lml";
/// HML kymograph tensor.
pub const ENTITY_HML: &str = "kymograph/hml";
/// Body outline line strips.
pub const ENTITY_OUTLINE: &str = "body/outline";
/// Temporal-frequency grid tensor of a sweep.
pub const ENTITY_SWEEP_TEMPORAL: &str = "sweep/temporal_frequency_hz";
/// Spatial-frequency grid tensor of a sweep.
pub const ENTITY_SWEEP_SPATIAL: &str = "sweep/spatial_frequency";

/// Most outline rows written; longer runs are sampled evenly.
pub const MAX_OUTLINE_ROWS: usize = 900;

/// What a run recording shows.
#[derive(Debug, Clone, Copy)]
pub struct RunRecording<'a> {
    /// The recorded run.
    pub run: &'a ControllerRun,
    /// Its body kinematics.
    pub kin: &'a BodyKinematics,
    /// Seconds per step.
    pub seconds_per_step: f64,
    /// Metres per element unit.
    pub metres_per_unit: f64,
}

/// Every how many analysed steps an outline is written (at most [`MAX_OUTLINE_ROWS`]).
pub fn outline_stride(steps: usize) -> usize {
    steps.div_ceil(MAX_OUTLINE_ROWS).max(1)
}

fn sdk(path: &Path) -> impl Fn(re_sdk::RecordingStreamError) -> RecordError + '_ {
    move |e| RecordError::sdk(path, e)
}

/// `[element (head first)][step]` image bytes of `a`, `colour(v)` per cell.
fn kymograph_rgb(run: &ControllerRun, colour: impl Fn(usize, usize) -> [u8; 3]) -> Vec<u8> {
    let (steps, n) = (run.steps, run.n_elements);
    let mut bytes = Vec::with_capacity(steps * n * 3);
    for row in 0..n {
        let e = n - 1 - row;
        for s in 0..steps {
            bytes.extend_from_slice(&colour(s, e));
        }
    }
    bytes
}

fn level(v: f64) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

fn kymograph_tensor(run: &ControllerRun, a: StateArray) -> Tensor {
    let (steps, n) = (run.steps, run.n_elements);
    let mut values = Vec::with_capacity(steps * n);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for e in (0..n).rev() {
        for s in 0..steps {
            let v = run.get(a, s, e);
            lo = lo.min(v);
            hi = hi.max(v);
            values.push(v as f32);
        }
    }
    if !(lo.is_finite() && hi > lo) {
        (lo, hi) = (0.0, 1.0);
    }
    let data = TensorData::new(
        vec![n as u64, steps as u64],
        TensorBuffer::F32(values.into()),
    )
    .with_dim_names(["element", "step"]);
    Tensor::new(data).with_value_range(ValueRange::new(lo, hi))
}

fn series(
    path: &Path,
    rec: &RecordingStream,
    entity: &str,
    name: &str,
    colour: (u8, u8, u8),
    index: impl Fn() -> [TimeColumn; 2],
    values: &[f64],
) -> Result<(), RecordError> {
    rec.log_static(
        entity,
        &SeriesLines::new()
            .with_names([name])
            .with_colors([Color::from_rgb(colour.0, colour.1, colour.2)])
            .with_widths([1.5f32]),
    )
    .map_err(sdk(path))?;
    let columns: Vec<_> = Scalars::new(values.iter().copied())
        .columns_of_unit_batches()
        .map_err(|e| RecordError::serialization(path, entity, e))?
        .collect();
    rec.send_columns(entity, index(), columns)
        .map_err(sdk(path))
}

/// Writes the run recording (see the module documentation) to `path`, atomically.
pub fn write_run_rrd(path: &Path, id: &str, r: &RunRecording<'_>) -> Result<(), RecordError> {
    write_atomic_recording(path, id, Vec::new(), |rec| log_run(path, rec, r))
}

fn log_run(path: &Path, rec: &RecordingStream, r: &RunRecording<'_>) -> Result<(), RecordError> {
    log_kymographs(path, rec, r.run)?;
    log_series(path, rec, r)?;
    log_outline(path, rec, r)
}

/// The static kymographs: E_long, E_circ and both as RGB images, LML and HML as tensors.
fn log_kymographs(
    path: &Path,
    rec: &RecordingStream,
    run: &ControllerRun,
) -> Result<(), RecordError> {
    let (steps, n) = (run.steps, run.n_elements);
    let res = [steps as u32, n as u32];
    let el = |s, e| run.get(StateArray::ELong, s, e);
    let eh = |s, e| run.get(StateArray::EHoop, s, e);
    let images = [
        (
            ENTITY_E_LONG,
            kymograph_rgb(run, |s, e| [0, level(el(s, e)), 0]),
        ),
        (
            ENTITY_E_CIRC,
            kymograph_rgb(run, |s, e| [0, 0, level(eh(s, e))]),
        ),
        (
            ENTITY_E_BOTH,
            kymograph_rgb(run, |s, e| [0, level(el(s, e)), level(eh(s, e))]),
        ),
    ];
    for (entity, bytes) in images {
        rec.log_static(entity, &Image::from_rgb24(bytes, res))
            .map_err(sdk(path))?;
    }
    rec.log_static(ENTITY_LML, &kymograph_tensor(run, StateArray::Lml))
        .map_err(sdk(path))?;
    rec.log_static(ENTITY_HML, &kymograph_tensor(run, StateArray::Hml))
        .map_err(sdk(path))?;
    Ok(())
}

/// Every scalar series on the run's clock: the WieLeft/WieRight inputs of every step, the
/// speed (m/s) and mean activation (%) of every analysed step, raw and running mean.
fn log_series(path: &Path, rec: &RecordingStream, r: &RunRecording<'_>) -> Result<(), RecordError> {
    let run = r.run;
    let sps = r.seconds_per_step;
    let all_index = || {
        [
            TimeColumn::new_duration_secs("time", run.time.iter().map(|t| (t - 1.0) * sps)),
            TimeColumn::new_sequence("step", run.time.iter().map(|t| t.round() as i64)),
        ]
    };
    series(
        path,
        rec,
        "series/wie_left",
        "WieLeft",
        (0xE6, 0x9F, 0x00),
        all_index,
        &run.wie_left,
    )?;
    series(
        path,
        rec,
        "series/wie_right",
        "WieRight",
        (0x56, 0xB4, 0xE9),
        all_index,
        &run.wie_right,
    )?;
    let kin = r.kin;
    let kin_index = || {
        [
            TimeColumn::new_duration_secs("time", kin.time.iter().map(|t| (t - 1.0) * sps)),
            TimeColumn::new_sequence("step", kin.time.iter().map(|t| t.round() as i64)),
        ]
    };
    let v = r.metres_per_unit / sps;
    let scaled = |x: &[f64]| x.iter().map(|s| s * v).collect::<Vec<f64>>();
    series(
        path,
        rec,
        "series/speed_mps",
        "speed (running mean)",
        (0x00, 0x9E, 0x73),
        kin_index,
        &scaled(&kin.speed_smoothed),
    )?;
    series(
        path,
        rec,
        "series/speed_raw_mps",
        "speed",
        (0xDD, 0xDD, 0xDD),
        kin_index,
        &scaled(&kin.speed),
    )?;
    series(
        path,
        rec,
        "series/activation_pct",
        "mean activation (running mean)",
        (0xCC, 0x79, 0xA7),
        kin_index,
        &kin.activation_pct_smoothed,
    )?;
    series(
        path,
        rec,
        "series/activation_raw_pct",
        "mean activation",
        (0xDD, 0xDD, 0xDD),
        kin_index,
        &kin.activation_pct,
    )?;
    Ok(())
}

/// The body outline, upper and lower edge at +-HML/2 about the axis, tail to head, every
/// [`outline_stride`]-th analysed step.
fn log_outline(
    path: &Path,
    rec: &RecordingStream,
    r: &RunRecording<'_>,
) -> Result<(), RecordError> {
    let (kin, sps) = (r.kin, r.seconds_per_step);
    let stride = outline_stride(kin.steps);
    let rows: Vec<usize> = (0..kin.steps).step_by(stride).collect();
    let m = r.metres_per_unit;
    let mut strips = Vec::with_capacity(2 * rows.len());
    for &s in &rows {
        let h = &kin.height[s * kin.n_body..(s + 1) * kin.n_body];
        let x0 = kin.tail_x[s];
        let edge = |sign: f64| {
            LineStrip2D::from_iter(
                std::iter::once((x0 * m, sign * h[0] / 2.0 * m))
                    .chain((0..kin.n_body).map(|e| (kin.x(s, e) * m, sign * h[e] / 2.0 * m)))
                    .map(|(x, y)| (x as f32, y as f32)),
            )
        };
        strips.push(edge(1.0));
        strips.push(edge(-1.0));
    }
    let what = "body outline (LineStrips2D)";
    let mut columns: Vec<_> = LineStrips2D::new(strips)
        .columns(std::iter::repeat_n(2usize, rows.len()))
        .map_err(|e| RecordError::serialization(path, what, e))?
        .collect();
    columns.extend(
        LineStrips2D::update_fields()
            .with_colors(std::iter::repeat_n(
                Color::from_rgb(0xDD, 0xDD, 0xDD),
                rows.len(),
            ))
            .with_radii(std::iter::repeat_n(Radius::new_ui_points(1.0), rows.len()))
            .columns_of_unit_batches()
            .map_err(|e| RecordError::serialization(path, what, e))?,
    );
    let index = [
        TimeColumn::new_duration_secs("time", rows.iter().map(|&s| (kin.time[s] - 1.0) * sps)),
        TimeColumn::new_sequence("step", rows.iter().map(|&s| kin.time[s].round() as i64)),
    ];
    rec.send_columns(ENTITY_OUTLINE, index, columns)
        .map_err(sdk(path))?;
    // 2-D views draw y downwards; flip so the top edge is up.
    rec.log_static("body", &Transform3D::from_scale((1.0, -1.0, 1.0)))
        .map_err(sdk(path))?;
    Ok(())
}

/// Viridis at `t` in [0, 1] (five stops, linear between).
fn viridis(t: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let x = t.clamp(0.0, 1.0) * 4.0;
    let i = (x.floor() as usize).min(3);
    let f = x - i as f64;
    let c = |k: usize| (STOPS[i][k] + f * (STOPS[i + 1][k] - STOPS[i][k])).round() as u8;
    [c(0), c(1), c(2)]
}

/// Blue (-1) - white (0) - red (+1).
fn diverging(t: f64) -> [u8; 3] {
    let t = t.clamp(-1.0, 1.0);
    let (lo, hi) = ([33.0, 102.0, 172.0], [178.0, 24.0, 43.0]);
    let end = if t < 0.0 { lo } else { hi };
    let a = t.abs();
    let c = |k: usize| (255.0 + a * (end[k] - 255.0)).round() as u8;
    [c(0), c(1), c(2)]
}

const NOT_FINITE_RGB: [u8; 3] = [0x60, 0x60, 0x60];

/// Heatmap image bytes: rows WieRight descending (largest at the top), columns WieLeft.
fn heatmap(s: &SweepResult, v: &[f64], colour: impl Fn(f64) -> [u8; 3]) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(v.len() * 3);
    for j in (0..s.rights.len()).rev() {
        for i in 0..s.lefts.len() {
            let x = v[s.index(i, j)];
            bytes.extend_from_slice(&if x.is_finite() {
                colour(x)
            } else {
                NOT_FINITE_RGB
            });
        }
    }
    bytes
}

fn grid_tensor(s: &SweepResult, v: &[f64], scale: f64) -> (Tensor, f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let values: Vec<f32> = v
        .iter()
        .map(|x| {
            let y = x * scale;
            if y.is_finite() {
                lo = lo.min(y);
                hi = hi.max(y);
            }
            y as f32
        })
        .collect();
    if !(lo.is_finite() && hi > lo) {
        (lo, hi) = (lo.min(0.0).max(-1.0), hi.max(0.0).min(1.0) + 1e-9);
    }
    let data = TensorData::new(
        vec![s.lefts.len() as u64, s.rights.len() as u64],
        TensorBuffer::F32(values.into()),
    )
    .with_dim_names(["wie_left", "wie_right"]);
    (
        Tensor::new(data).with_value_range(ValueRange::new(lo, hi)),
        lo,
        hi,
    )
}

/// Writes the sweep recording (see the module documentation) to `path`, atomically.
pub fn write_sweep_rrd(
    path: &Path,
    id: &str,
    s: &SweepResult,
    seconds_per_step: f64,
) -> Result<(), RecordError> {
    write_atomic_recording(path, id, Vec::new(), |rec| {
        let res = [s.lefts.len() as u32, s.rights.len() as u32];
        let (t, lo, hi) = grid_tensor(s, &s.temporal_frequency, 1.0 / seconds_per_step);
        rec.log_static(ENTITY_SWEEP_TEMPORAL, &t)
            .map_err(sdk(path))?;
        let half = lo.abs().max(hi.abs()).max(1e-12) * seconds_per_step;
        let img = heatmap(s, &s.temporal_frequency, |x| diverging(x / half));
        rec.log_static(
            format!("{ENTITY_SWEEP_TEMPORAL}/heatmap"),
            &Image::from_rgb24(img, res),
        )
        .map_err(sdk(path))?;
        let (t, lo, hi) = grid_tensor(s, &s.spatial_frequency, 1.0);
        rec.log_static(ENTITY_SWEEP_SPATIAL, &t)
            .map_err(sdk(path))?;
        let span = (hi - lo).max(1e-12);
        let img = heatmap(s, &s.spatial_frequency, |x| viridis((x - lo) / span));
        rec.log_static(
            format!("{ENTITY_SWEEP_SPATIAL}/heatmap"),
            &Image::from_rgb24(img, res),
        )
        .map_err(sdk(path))?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_maps_by_hand() {
        // Guards the heatmap colours: ends and midpoints of both maps.
        assert_eq!(diverging(0.0), [255, 255, 255]);
        assert_eq!(diverging(-1.0), [33, 102, 172]);
        assert_eq!(diverging(2.0), [178, 24, 43]);
        assert_eq!(viridis(0.0), [68, 1, 84]);
        assert_eq!(viridis(1.0), [253, 231, 37]);
        assert_eq!(viridis(0.5), [33, 145, 140]);
        assert_eq!(outline_stride(1751), 2);
        assert_eq!(outline_stride(900), 1);
    }
}
