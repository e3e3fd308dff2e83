//! The recording of one analyzed trial: markers, body, strain kymograph, velocities,
//! fitted curves and the trial's documents, column-wise, with the video layer when the
//! trial came from a video.

use crate::record::BODY_RADIUS_UI_PT;
use crate::record::CONTACT_RGB;
use crate::record::ENTITY_BODY;
use crate::record::ENTITY_FIT;
use crate::record::ENTITY_KYMOGRAPH;
use crate::record::ENTITY_MARKERS;
use crate::record::ENTITY_METADATA;
use crate::record::FREE_RGB;
use crate::record::FrameAxis;
use crate::record::MARKER_RADIUS_UI_PT;
use crate::record::MEASURED_LINE_WIDTH_UI_PT;
use crate::record::MEASURED_SERIES;
use crate::record::MODEL_LINE_WIDTH_UI_PT;
use crate::record::NEUTRAL_RGB;
use crate::record::RecordError;
use crate::record::SERIES_LINE_WIDTH_UI_PT;
use crate::record::TIMELINE_FRAME;
use crate::record::TIMELINE_TIME;
use crate::record::VideoLayer;
use crate::record::blueprint::Layout;
use crate::record::blueprint::blueprint_messages;
use crate::record::head_position_entity;
use crate::record::head_velocity_entity;
use crate::record::marker_velocity_entity;
use crate::record::palette;
use crate::record::rgb;
use crate::record::send_columns;
use crate::record::strain_segment_entity;
use crate::record::video;
use crate::record::write_atomic_recording;

use std::path::Path;
use std::sync::Arc;

use peristalsis_models::gait::Phase;
use re_sdk::external::arrow::array::StringArray;
use re_sdk::log::TimeColumn;
use re_sdk::{EntityPath, RecordingStream, SerializedComponentBatch, SerializedComponentColumn};
use re_sdk_types::archetypes::{
    LineStrips2D, Points2D, Scalars, SeriesLines, SeriesPoints, Tensor, TextDocument, Transform3D,
};
use re_sdk_types::components::{Color, LineStrip2D, MarkerShape, Radius, ValueRange};

/// Size of the gait timeline's points, UI points: neighbouring frames merge into a bar.
const GAIT_MARKER_SIZE_UI_PT: f32 = 2.0;
use re_sdk_types::datatypes::{TensorBuffer, TensorData};

/// A fitted model curve for the head, one per fit variant.
#[derive(Debug, Clone)]
pub struct FittedHeadCurve {
    /// Stable variant name (`slip`, `strain`, `both`, `both_clip`, `measured_strain`).
    pub variant: String,
    /// Model head position per frame, metres (NaN where undefined).
    pub head_x_m: Vec<f64>,
    /// Model head velocity per frame, metres per second.
    pub head_velocity_mps: Vec<f64>,
}

/// Everything the recording shows, as plain slices (no polars/arrow types cross here).
#[derive(Debug, Clone)]
pub struct RecordingInput<'a> {
    /// Trial identifier (also the recording name; the application id is [`APPLICATION_ID`]).
    pub trial_id: &'a str,
    /// Time of each frame, seconds from the first frame.
    pub time_s: &'a [f64],
    /// Frame number of each frame.
    pub frame: &'a [u32],
    /// Marker names, head first.
    pub markers: &'a [String],
    /// `x_m[marker][frame]`, metres along the direction of travel; NaN in gaps.
    pub x_m: &'a [Vec<f64>],
    /// `y_m[marker][frame]`, metres above the ground; NaN in gaps.
    pub y_m: &'a [Vec<f64>],
    /// `segment_strain[segment][frame]` (segment i joins markers i and i+1), NaN in gaps.
    pub segment_strain: &'a [Vec<f64>],
    /// `marker_velocity_mps[marker][frame]`, smoothed x velocity, NaN in gaps.
    pub marker_velocity_mps: &'a [Vec<f64>],
    /// `contact[marker][frame]`: marker on the ground.
    pub contact: &'a [Vec<bool>],
    /// `gait_phase[marker][frame]`: anchored (stance), swing or unknown, from the gait
    /// stage; empty when there is none (the markers are then coloured by `contact`).
    pub gait_phase: &'a [Vec<Phase>],
    /// Measured head position per frame, metres (NaN in gaps).
    pub head_x_m: &'a [f64],
    /// Measured head velocity per frame, metres per second.
    pub head_velocity_mps: &'a [f64],
    /// Model curves of each converged fit variant.
    pub fitted: &'a [FittedHeadCurve],
    /// The fit table as Markdown.
    pub fit_table_markdown: &'a str,
    /// Trial metadata and warnings as Markdown.
    pub metadata_markdown: &'a str,
    /// The trial video with the tracked markers on it, for trials tracked from video.
    pub video: Option<VideoLayer<'a>>,
}

impl RecordingInput<'_> {
    /// Number of frames (rows of every per-frame series).
    pub fn num_frames(&self) -> usize {
        self.time_s.len()
    }

    /// Checks that every per-frame series has one value per frame and every per-marker table one
    /// row per marker, and that the frame times are finite.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.num_frames();
        let m = self.markers.len();
        if self.frame.len() != n {
            return Err(format!(
                "frame has {} entries but time_s has {n}",
                self.frame.len()
            ));
        }
        if let Some(i) = self.time_s.iter().position(|t| !t.is_finite()) {
            return Err(format!("time_s[{i}] is not finite"));
        }
        check_table("x_m", self.x_m, m, n)?;
        check_table("y_m", self.y_m, m, n)?;
        check_table("marker_velocity_mps", self.marker_velocity_mps, m, n)?;
        check_table("contact", self.contact, m, n)?;
        if !self.gait_phase.is_empty() {
            check_table("gait_phase", self.gait_phase, m, n)?;
        }
        if self.segment_strain.len() > m.saturating_sub(1) {
            return Err(format!(
                "segment_strain has {} segments but {m} markers allow at most {}",
                self.segment_strain.len(),
                m.saturating_sub(1)
            ));
        }
        check_table(
            "segment_strain",
            self.segment_strain,
            self.segment_strain.len(),
            n,
        )?;
        check_len("head_x_m", self.head_x_m.len(), n)?;
        check_len("head_velocity_mps", self.head_velocity_mps.len(), n)?;
        if let Some(video) = &self.video {
            video.validate(m, n)?;
        }
        for curve in self.fitted {
            check_len(
                &format!("fitted[{}].head_x_m", curve.variant),
                curve.head_x_m.len(),
                n,
            )?;
            check_len(
                &format!("fitted[{}].head_velocity_mps", curve.variant),
                curve.head_velocity_mps.len(),
                n,
            )?;
        }
        Ok(())
    }
}

pub(crate) fn check_len(what: &str, len: usize, num_frames: usize) -> Result<(), String> {
    if len == num_frames {
        Ok(())
    } else {
        Err(format!("{what} has {len} frames, expected {num_frames}"))
    }
}

pub(crate) fn check_table<T>(
    what: &str,
    table: &[Vec<T>],
    num_rows: usize,
    num_frames: usize,
) -> Result<(), String> {
    if table.len() != num_rows {
        return Err(format!(
            "{what} has {} rows, expected {num_rows}",
            table.len()
        ));
    }
    for (i, row) in table.iter().enumerate() {
        check_len(&format!("{what}[{i}]"), row.len(), num_frames)?;
    }
    Ok(())
}

/// Writes the recording of one trial to `path`, atomically.
///
/// The data is encoded into a temporary file in the destination's directory, which is flushed,
/// fsynced and then renamed onto `path`; on error the temporary file is removed and `path` is
/// left untouched. The recording has application id [`APPLICATION_ID`], recording name
/// [`RecordingInput::trial_id`], the timelines [`TIMELINE_TIME`] (duration) and
/// [`TIMELINE_FRAME`] (sequence), and a default blueprint (the viewer uses it unless it already
/// has a layout of its own for [`APPLICATION_ID`]; "reset blueprint" brings it back).
pub fn write_rrd(path: &Path, input: &RecordingInput<'_>) -> Result<(), RecordError> {
    write_rrd_with(path, input, |_| Ok(()))
}

/// As [`write_rrd`], with `extra` logging more entities into the same recording after the
/// trial's (the simulation adds its body and actuators under `/sim`).
pub fn write_rrd_with(
    path: &Path,
    input: &RecordingInput<'_>,
    extra: impl FnOnce(&RecordingStream) -> Result<(), RecordError>,
) -> Result<(), RecordError> {
    input
        .validate()
        .map_err(|reason| RecordError::InvalidInput {
            path: path.to_owned(),
            reason,
        })?;
    if let Some(forced) = re_sdk::forced_sink_path() {
        return Err(RecordError::SinkForced {
            path: path.to_owned(),
            forced,
        });
    }
    let layout = if input.video.is_some() {
        Layout::WithVideo
    } else {
        Layout::Trial
    };
    let blueprint = blueprint_messages(path, layout)?;
    write_atomic_recording(path, input.trial_id, blueprint, |rec| {
        log_trial(path, rec, input)?;
        if let Some(layer) = &input.video {
            let axis = FrameAxis {
                time_s: input.time_s,
                frame: input.frame,
                markers: input.markers,
            };
            video::log_video(path, rec, &axis, layer)?;
        }
        extra(rec)
    })
}

/// The two index columns (`time`, `frame`) restricted to the frames in `rows`.
pub(crate) fn index_columns(input: &RecordingInput<'_>, rows: &[usize]) -> [TimeColumn; 2] {
    [
        TimeColumn::new_duration_secs(TIMELINE_TIME, rows.iter().map(|&i| input.time_s[i])),
        TimeColumn::new_sequence(
            TIMELINE_FRAME,
            rows.iter().map(|&i| i64::from(input.frame[i])),
        ),
    ]
}

/// Logs the whole trial into `rec`.
pub(crate) fn log_trial(
    path: &Path,
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
) -> Result<(), RecordError> {
    log_geometry(path, rec, input)?;
    log_strain(path, rec, input)?;
    log_marker_velocities(path, rec, input)?;
    log_head(path, rec, input)?;
    log_gait(path, rec, input)?;
    log_documents(path, rec, input)
}

/// Entity of a marker's stance series (`gait/stance/<marker>`).
pub fn gait_stance_entity(marker: &str) -> EntityPath {
    crate::record::child_path(&["gait", "stance"], marker)
}

/// The gait timeline: per marker a row of points at height `n - k` (head at the top) in
/// every frame it is anchored, so the time series view reads as a gait diagram
/// (Hildebrand style): stance is a bar, swing the space between bars.
fn log_gait(
    path: &Path,
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
) -> Result<(), RecordError> {
    let n = input.gait_phase.len();
    for (k, (marker, phase)) in input.markers.iter().zip(input.gait_phase).enumerate() {
        let rows: Vec<usize> = (0..phase.len())
            .filter(|&f| phase[f] == Phase::Stance)
            .collect();
        if rows.is_empty() {
            continue;
        }
        let entity = gait_stance_entity(marker);
        let style = SeriesPoints::new()
            .with_names([format!("{marker} stance")])
            .with_colors([palette(k)])
            .with_markers([MarkerShape::Square])
            .with_marker_sizes([GAIT_MARKER_SIZE_UI_PT]);
        rec.log_static(entity.clone(), &style)
            .map_err(|err| RecordError::sdk(path, err))?;
        let level = (n - k) as f64;
        let columns: Vec<SerializedComponentColumn> = Scalars::new(rows.iter().map(|_| level))
            .columns_of_unit_batches()
            .map_err(|err| RecordError::serialization(path, &entity.to_string(), err))?
            .collect();
        send_columns(path, rec, entity, index_columns(input, &rows), columns)?;
    }
    Ok(())
}

/// The markers and the body outline of every frame, drawn with "above the ground" up.
fn log_geometry(
    path: &Path,
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
) -> Result<(), RecordError> {
    let all_frames: Vec<usize> = (0..input.num_frames()).collect();
    if !all_frames.is_empty() {
        log_markers(path, rec, input, &all_frames)?;
        log_body(path, rec, input, &all_frames)?;
        // 2-D views draw y downwards (image convention); flip the display so that "above the
        // ground" is up. The logged positions stay (x_m, y_m).
        let flip_y = Transform3D::from_scale((1.0, -1.0, 1.0));
        for entity in [ENTITY_MARKERS, ENTITY_BODY] {
            rec.log_static(entity, &flip_y)
                .map_err(|err| RecordError::sdk(path, err))?;
        }
    }

    Ok(())
}

/// Each segment's strain series and the strain kymograph.
fn log_strain(
    path: &Path,
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
) -> Result<(), RecordError> {
    let num_segments = input.segment_strain.len();
    for (segment, strain) in input.segment_strain.iter().enumerate() {
        let name = match (input.markers.get(segment), input.markers.get(segment + 1)) {
            (Some(a), Some(b)) => format!("segment {segment} ({a}–{b})"),
            _ => format!("segment {segment}"),
        };
        let style = SeriesLines::new()
            .with_names([name])
            .with_colors([palette(segment)])
            .with_widths([SERIES_LINE_WIDTH_UI_PT]);
        log_series(
            path,
            rec,
            input,
            strain_segment_entity(segment),
            strain,
            &style,
        )?;
    }
    log_kymograph(path, rec, input, num_segments)?;

    Ok(())
}

/// Each marker's velocity series.
fn log_marker_velocities(
    path: &Path,
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
) -> Result<(), RecordError> {
    for (k, (marker, velocity)) in input
        .markers
        .iter()
        .zip(input.marker_velocity_mps)
        .enumerate()
    {
        let style = SeriesLines::new()
            .with_names([marker.as_str()])
            .with_colors([palette(k)])
            .with_widths([SERIES_LINE_WIDTH_UI_PT]);
        log_series(
            path,
            rec,
            input,
            marker_velocity_entity(marker),
            velocity,
            &style,
        )?;
    }

    Ok(())
}

/// The measured head position and velocity, and each fitted model's curves beside them.
fn log_head(
    path: &Path,
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
) -> Result<(), RecordError> {
    let measured_style = SeriesLines::new()
        .with_names([MEASURED_SERIES])
        .with_colors([rgb(NEUTRAL_RGB)])
        .with_widths([MEASURED_LINE_WIDTH_UI_PT]);
    log_series(
        path,
        rec,
        input,
        head_position_entity(MEASURED_SERIES),
        input.head_x_m,
        &measured_style,
    )?;
    log_series(
        path,
        rec,
        input,
        head_velocity_entity(MEASURED_SERIES),
        input.head_velocity_mps,
        &measured_style,
    )?;
    for (v, curve) in input.fitted.iter().enumerate() {
        let style = SeriesLines::new()
            .with_names([curve.variant.as_str()])
            .with_colors([palette(v)])
            .with_widths([MODEL_LINE_WIDTH_UI_PT]);
        log_series(
            path,
            rec,
            input,
            head_position_entity(&curve.variant),
            &curve.head_x_m,
            &style,
        )?;
        log_series(
            path,
            rec,
            input,
            head_velocity_entity(&curve.variant),
            &curve.head_velocity_mps,
            &style,
        )?;
    }

    Ok(())
}

/// The fit table and the trial's metadata as Markdown documents.
fn log_documents(
    path: &Path,
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
) -> Result<(), RecordError> {
    rec.log_static(
        ENTITY_FIT,
        &TextDocument::from_markdown(input.fit_table_markdown),
    )
    .map_err(|err| RecordError::sdk(path, err))?;
    rec.log_static(
        ENTITY_METADATA,
        &TextDocument::from_markdown(input.metadata_markdown),
    )
    .map_err(|err| RecordError::sdk(path, err))?;
    Ok(())
}

/// `markers`: one `Points2D` row per frame, gaps omitted, coloured by the gait phase
/// (anchored, swing, unknown), or by the height contact without a gait.
pub(crate) fn log_markers(
    path: &Path,
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
    frames: &[usize],
) -> Result<(), RecordError> {
    let capacity = frames.len() * input.markers.len();
    let mut positions: Vec<(f32, f32)> = Vec::with_capacity(capacity);
    let mut labels: Vec<&str> = Vec::with_capacity(capacity);
    let mut colors: Vec<Color> = Vec::with_capacity(capacity);
    let mut lengths: Vec<usize> = Vec::with_capacity(frames.len());
    let (contact_color, free_color) = (rgb(CONTACT_RGB), rgb(FREE_RGB));
    for &f in frames {
        let before = positions.len();
        for (k, name) in input.markers.iter().enumerate() {
            let (x_m, y_m) = (input.x_m[k][f], input.y_m[k][f]);
            if !(x_m.is_finite() && y_m.is_finite()) {
                continue;
            }
            positions.push((x_m as f32, y_m as f32));
            labels.push(name.as_str());
            colors.push(match input.gait_phase.get(k).map(|p| p[f]) {
                Some(Phase::Stance) => contact_color,
                Some(Phase::Swing) => free_color,
                Some(Phase::Unknown) => rgb(NEUTRAL_RGB),
                None if input.contact[k][f] => contact_color,
                None => free_color,
            });
        }
        lengths.push(positions.len() - before);
    }

    let what = "markers (Points2D)";
    let mut points = Points2D::new(positions).with_colors(colors);
    // Same layout as `with_labels` (`Text` is an arrow `Utf8` array), minus one allocation per
    // label.
    points.labels = Some(SerializedComponentBatch::new(
        Arc::new(StringArray::from_iter_values(labels)),
        Points2D::descriptor_labels(),
    ));
    let mut columns: Vec<SerializedComponentColumn> = points
        .columns(lengths.iter().copied())
        .map_err(|err| RecordError::serialization(path, what, err))?
        .collect();
    columns.extend(
        Points2D::update_fields()
            .with_radii(std::iter::repeat_n(
                Radius::new_ui_points(MARKER_RADIUS_UI_PT),
                frames.len(),
            ))
            .columns_of_unit_batches()
            .map_err(|err| RecordError::serialization(path, what, err))?,
    );
    send_columns(
        path,
        rec,
        ENTITY_MARKERS,
        index_columns(input, frames),
        columns,
    )
}

/// `body`: one `LineStrips2D` row per frame through the markers, head to tail; a gap splits the
/// polyline rather than bridging the missing marker.
pub(crate) fn log_body(
    path: &Path,
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
    frames: &[usize],
) -> Result<(), RecordError> {
    let mut strips: Vec<LineStrip2D> = Vec::with_capacity(frames.len());
    let mut lengths: Vec<usize> = Vec::with_capacity(frames.len());
    let mut run: Vec<(f32, f32)> = Vec::with_capacity(input.markers.len());
    for &f in frames {
        let before = strips.len();
        run.clear();
        for k in 0..input.markers.len() {
            let (x_m, y_m) = (input.x_m[k][f], input.y_m[k][f]);
            if x_m.is_finite() && y_m.is_finite() {
                run.push((x_m as f32, y_m as f32));
            } else {
                if run.len() >= 2 {
                    strips.push(LineStrip2D::from_iter(run.iter().copied()));
                }
                run.clear();
            }
        }
        if run.len() >= 2 {
            strips.push(LineStrip2D::from_iter(run.iter().copied()));
        }
        lengths.push(strips.len() - before);
    }

    let what = "body (LineStrips2D)";
    let mut columns: Vec<SerializedComponentColumn> = LineStrips2D::new(strips)
        .columns(lengths.iter().copied())
        .map_err(|err| RecordError::serialization(path, what, err))?
        .collect();
    columns.extend(
        LineStrips2D::update_fields()
            .with_colors(std::iter::repeat_n(rgb(NEUTRAL_RGB), frames.len()))
            .with_radii(std::iter::repeat_n(
                Radius::new_ui_points(BODY_RADIUS_UI_PT),
                frames.len(),
            ))
            .columns_of_unit_batches()
            .map_err(|err| RecordError::serialization(path, what, err))?,
    );
    send_columns(
        path,
        rec,
        ENTITY_BODY,
        index_columns(input, frames),
        columns,
    )
}

/// One scalar series: static `SeriesLines` style plus one `Scalars` row per finite value, sent in
/// a single `send_columns` call. A series without any finite value is not logged at all.
pub(crate) fn log_series(
    path: &Path,
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
    entity: EntityPath,
    values: &[f64],
    style: &SeriesLines,
) -> Result<(), RecordError> {
    let rows: Vec<usize> = (0..values.len())
        .filter(|&i| values[i].is_finite())
        .collect();
    if rows.is_empty() {
        return Ok(());
    }
    rec.log_static(entity.clone(), style)
        .map_err(|err| RecordError::sdk(path, err))?;
    let columns: Vec<SerializedComponentColumn> = Scalars::new(rows.iter().map(|&i| values[i]))
        .columns_of_unit_batches()
        .map_err(|err| RecordError::serialization(path, &entity.to_string(), err))?
        .collect();
    send_columns(path, rec, entity, index_columns(input, &rows), columns)
}

/// Row-major `segments × frames` strain as f32, with NaN (gaps) mapped to 0 (zero strain, the
/// neutral value), plus the largest finite absolute strain (0 when there is none).
pub(crate) fn kymograph_values(segment_strain: &[Vec<f64>]) -> (Vec<f32>, f64) {
    let mut max_abs = 0.0_f64;
    let mut values = Vec::with_capacity(segment_strain.iter().map(Vec::len).sum());
    for strain in segment_strain {
        for &s in strain {
            if s.is_finite() {
                max_abs = max_abs.max(s.abs());
                values.push(s as f32);
            } else {
                values.push(0.0);
            }
        }
    }
    (values, max_abs)
}

/// `strain/kymograph`: static `Tensor` of shape `[segment, frame]`, f32, NaN → 0 and a value
/// range symmetric about 0 computed from the finite values only.
pub(crate) fn log_kymograph(
    path: &Path,
    rec: &RecordingStream,
    input: &RecordingInput<'_>,
    num_segments: usize,
) -> Result<(), RecordError> {
    let num_frames = input.num_frames();
    if num_segments == 0 || num_frames == 0 {
        return Ok(());
    }
    let (values, max_abs) = kymograph_values(input.segment_strain);
    let half_range = if max_abs > 0.0 { max_abs } else { 1.0 };
    let data = TensorData::new(
        vec![num_segments as u64, num_frames as u64],
        TensorBuffer::F32(values.into()),
    )
    .with_dim_names(["segment", "frame"]);
    let tensor = Tensor::new(data).with_value_range(ValueRange::new(-half_range, half_range));
    rec.log_static(ENTITY_KYMOGRAPH, &tensor)
        .map_err(|err| RecordError::sdk(path, err))
}
