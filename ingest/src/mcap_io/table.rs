//! From decoded frames to the export: the marker schema chosen, Point3InFrame channels
//! merged, and the checked marker table.

use std::collections::{BTreeMap, BTreeSet};

use super::read::{ChannelState, FrameRow, Frames, Reader};
use super::records::metadata_from_record;
use super::schemas::parse_frame_unit;
use super::{
    MARKER_FRAME_SCHEMA, MarkerSchema, McapExport, POINT3_SCHEMA, POINTS_ANNOTATION_SCHEMA,
    SUPPORTED_SCHEMAS, TRIAL_RECORD, WINANALYZE_RECORD,
};
use crate::error::IngestError;
use crate::winanalyze::{
    Dialect, LineEnding, Metadata, PointTrack, Separator, TimeColumn, TimeUnit, Unit,
    WinAnalyzeExport,
};

/// A marker table (markers x frames) may always have this many cells...
const MAX_SPARSE_CELLS: usize = 1 << 22;
/// ... and otherwise at most this many times the samples the messages hold.
const SPARSE_FACTOR: usize = 64;

/// One `Point3InFrame` sample: (ns, marker, x, y, channel, message index).
type Point3Sample = (u64, u32, f64, f64, u16, u64);

impl Reader<'_> {
    /// The export of everything read: the marker schema chosen, every channel reported
    /// (used or why skipped), the chosen frames as the marker table.
    pub(super) fn finish(mut self) -> Result<McapExport, IngestError> {
        self.info.compressions = std::mem::take(&mut self.compressions).into_iter().collect();
        let chosen = self.chosen_schema();
        let annotation_channel = self
            .annotations
            .iter()
            .find(|(_, f)| !f.rows.is_empty())
            .map(|(id, _)| *id);
        self.mark_skipped_channels(chosen, annotation_channel);
        for ch in self.channels.values_mut() {
            if ch.kind.is_none() && self.signals.contains_key(&ch.report.topic) {
                ch.report.skipped =
                    Some("not markers: read as a signal topic (sidecar `gait`)".to_owned());
            }
        }
        self.info.channels = self.channels.values().map(|c| c.report.clone()).collect();
        self.info.metadata_records = self.metadata_order.clone();
        self.info.marker_schema = chosen;
        let Some(chosen) = chosen else {
            return Err(self.no_markers_error());
        };
        let (frames, names, unit) = self.chosen_frames(chosen, annotation_channel)?;
        let first_frame_ns = frames.rows.iter().map(|r| r.ns).min().unwrap_or(0);
        let table = self.build_table(frames, names, unit)?;
        let trial_record = self.metadata.remove(TRIAL_RECORD);
        let signals = std::mem::take(&mut self.signals)
            .into_iter()
            .map(|(topic, samples)| {
                let track = super::signals::signal_track(&topic, samples, first_frame_ns);
                (topic, track)
            })
            .collect();
        Ok(McapExport {
            table,
            trial_record,
            info: self.info,
            signals,
        })
    }

    /// The schema whose markers are used: the first of [`SUPPORTED_SCHEMAS`] present
    /// (MarkerFrame as soon as it has a channel, the others when they have messages).
    fn chosen_schema(&self) -> Option<MarkerSchema> {
        let has = |m: &BTreeMap<u16, Frames>| m.values().any(|f| !f.rows.is_empty());
        if !self.marker_frames.rows.is_empty()
            || self
                .channels
                .values()
                .any(|c| c.kind == Some(MarkerSchema::MarkerFrame))
        {
            Some(MarkerSchema::MarkerFrame)
        } else if has(&self.point3) {
            Some(MarkerSchema::Point3InFrame)
        } else if has(&self.annotations) {
            Some(MarkerSchema::PointsAnnotation)
        } else {
            None
        }
    }

    /// Notes why marker channels are not used: another schema was chosen, or another
    /// PointsAnnotation channel is the one used.
    fn mark_skipped_channels(
        &mut self,
        chosen: Option<MarkerSchema>,
        annotation_channel: Option<u16>,
    ) {
        for c in self.channels.values_mut() {
            let Some(kind) = c.kind else { continue };
            if Some(kind) != chosen {
                c.report.skipped = Some(match chosen {
                    Some(ch) => format!("markers are taken from the {} channel(s)", ch.name()),
                    None => "no messages".to_owned(),
                });
            } else if kind == MarkerSchema::PointsAnnotation
                && Some(c.report.id) != annotation_channel
            {
                c.report.skipped = Some(format!(
                    "only one {POINTS_ANNOTATION_SCHEMA} channel is used (channel {})",
                    annotation_channel.unwrap_or_default()
                ));
            }
        }
    }

    /// The error of a file without marker messages, listing its channels and why each
    /// was skipped.
    fn no_markers_error(&self) -> IngestError {
        let found = if self.info.channels.is_empty() {
            "(none)".to_owned()
        } else {
            self.info
                .channels
                .iter()
                .map(|c| {
                    format!(
                        "`{}` ({}{})",
                        c.topic,
                        if c.schema.is_empty() {
                            "no schema".to_owned()
                        } else {
                            format!("schema `{}`", c.schema)
                        },
                        c.skipped
                            .as_ref()
                            .map(|s| format!(": {s}"))
                            .unwrap_or_default()
                    )
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        IngestError::McapNoMarkers {
            path: self.path.to_path_buf(),
            supported: SUPPORTED_SCHEMAS
                .iter()
                .map(|s| format!("`{s}`"))
                .collect::<Vec<_>>()
                .join(", "),
            found,
        }
    }

    /// The frames, marker names and unit of the chosen schema (PointsAnnotation points
    /// named by the sidecar's `markers` when the count fits, else `p01`, `p02`, ...).
    fn chosen_frames(
        &mut self,
        chosen: MarkerSchema,
        annotation_channel: Option<u16>,
    ) -> Result<(Frames, Vec<String>, Option<Unit>), IngestError> {
        Ok(match chosen {
            MarkerSchema::MarkerFrame => {
                let frames = std::mem::take(&mut self.marker_frames);
                let unit = frames.unit;
                (frames, std::mem::take(&mut self.names), unit)
            }
            MarkerSchema::Point3InFrame => self.merge_point3()?,
            MarkerSchema::PointsAnnotation => {
                let frames = annotation_channel
                    .and_then(|id| self.annotations.remove(&id))
                    .unwrap_or_default();
                let n = frames.rows.first().map_or(0, |r| r.n_marks);
                let names = match &self.options.marker_names {
                    Some(list) if list.len() == n => list.clone(),
                    _ => (1..=n).map(|k| format!("p{k:02}")).collect(),
                };
                (frames, names, Some(Unit::Px))
            }
        })
    }

    /// One frame per distinct timestamp over all `Point3InFrame` channels.
    fn merge_point3(&mut self) -> Result<(Frames, Vec<String>, Option<Unit>), IngestError> {
        let mut names = Vec::new();
        let mut units = BTreeSet::new();
        let mut samples: Vec<Point3Sample> = Vec::new();
        for (&id, frames) in &self.point3 {
            let Some(ch) = self.channels.get(&id) else {
                continue;
            };
            let name = point3_marker_name(ch);
            let unit = self.point3_unit(ch)?;
            units.insert(unit.as_str());
            let k = u32::try_from(names.len()).unwrap_or(u32::MAX);
            names.push(name);
            for row in &frames.rows {
                if let Some((_, Some(x), Some(y))) = frames.marks.get(row.first_mark) {
                    samples.push((row.ns, k, *x, *y, id, row.index));
                }
            }
        }
        if units.len() > 1 {
            return Err(IngestError::McapMessage {
                path: self.path.to_path_buf(),
                topic: String::new(),
                schema: POINT3_SCHEMA.into(),
                index: 0,
                log_time_ns: 0,
                offset: 0,
                message: format!(
                    "the marker channels have different units ({}); expected one unit",
                    units.into_iter().collect::<Vec<_>>().join(", ")
                ),
            });
        }
        let unit = units.into_iter().next().and_then(Unit::parse);
        samples.sort_by_key(|s| (s.0, s.1));
        let mut out = self.point3_frames(samples)?;
        out.unit = unit;
        Ok((out, names, unit))
    }

    /// A Point3InFrame channel's unit: the channel metadata key `unit`, metres without.
    fn point3_unit(&self, ch: &ChannelState) -> Result<Unit, IngestError> {
        Ok(match ch.metadata.get("unit") {
            Some(u) => parse_frame_unit(u).ok_or_else(|| IngestError::McapMessage {
                path: self.path.to_path_buf(),
                topic: ch.report.topic.clone(),
                schema: POINT3_SCHEMA.into(),
                index: 0,
                log_time_ns: 0,
                offset: 0,
                message: format!("channel metadata unit `{u}` is not one of `m`, `mm`, `px`"),
            })?,
            None => Unit::M,
        })
    }

    /// Groups the samples (sorted by time, then marker) into one frame per timestamp;
    /// two samples of one marker at one time are an error.
    fn point3_frames(&self, samples: Vec<Point3Sample>) -> Result<Frames, IngestError> {
        let mut out = Frames::default();
        for s in samples {
            let new_row = out.rows.last().is_none_or(|r| r.ns != s.0);
            if new_row {
                out.rows.push(FrameRow {
                    ns: s.0,
                    frame: None,
                    first_mark: out.marks.len(),
                    n_marks: 0,
                    channel: s.4,
                    index: s.5,
                });
            } else if out.marks.last().is_some_and(|m| m.0 == s.1) {
                return Err(IngestError::McapMessage {
                    path: self.path.to_path_buf(),
                    topic: self.topic(s.4),
                    schema: POINT3_SCHEMA.into(),
                    index: s.5,
                    log_time_ns: s.0,
                    offset: 0,
                    message: format!(
                        "a second point with timestamp {} ns on the same channel; expected one per frame",
                        s.0
                    ),
                });
            }
            out.marks.push((s.1, Some(s.2), Some(s.3)));
            if let Some(r) = out.rows.last_mut() {
                r.n_marks += 1;
            }
        }
        Ok(out)
    }

    /// The topic of channel `id` (empty if unknown), for errors.
    fn topic(&self, id: u16) -> String {
        self.channels
            .get(&id)
            .map(|c| c.report.topic.clone())
            .unwrap_or_default()
    }

    /// The marker table of `frames`, ordered by timestamp and checked: distinct
    /// timestamps, increasing frame numbers, a table not far larger than the samples.
    fn build_table(
        &self,
        mut frames: Frames,
        names: Vec<String>,
        unit: Option<Unit>,
    ) -> Result<WinAnalyzeExport, IngestError> {
        frames.rows.sort_by_key(|r| r.ns);
        self.check_distinct_timestamps(&frames.rows)?;
        self.check_frame_numbers(&frames.rows)?;
        let n = frames.rows.len();
        self.check_table_shape(names.len(), n, frames.marks.len())?;
        let time = seconds(&frames.rows);
        let frame = frames
            .rows
            .iter()
            .map(|r| r.frame)
            .collect::<Option<Vec<u32>>>();
        let points = point_tracks(&frames, names, unit);
        let mut metadata = Metadata::default();
        if let Some(record) = self.metadata.get(WINANALYZE_RECORD) {
            metadata = metadata_from_record(record);
        }
        let mut warnings = Vec::new();
        if let Some(where_) = &self.info.salvaged {
            warnings.push(format!("salvaged: {where_}"));
        }
        Ok(WinAnalyzeExport {
            dialect: mcap_dialect(unit, metadata),
            time: Some(TimeColumn {
                unit: TimeUnit::S,
                values: time,
            }),
            frame,
            points,
            extras: Vec::new(),
            row_lines: (1..=n).collect(),
            warnings,
        })
    }

    /// Two frames (sorted by time) with one timestamp are an error naming both messages.
    fn check_distinct_timestamps(&self, rows: &[FrameRow]) -> Result<(), IngestError> {
        for w in rows.windows(2) {
            if let [a, b] = w
                && a.ns == b.ns
            {
                return Err(IngestError::McapMessage {
                    path: self.path.to_path_buf(),
                    topic: self.topic(b.channel),
                    schema: self
                        .info
                        .marker_schema
                        .map(MarkerSchema::name)
                        .unwrap_or_default()
                        .to_owned(),
                    index: b.index,
                    log_time_ns: b.ns,
                    offset: 0,
                    message: format!(
                        "same timestamp {} ns as message {} on `{}`; expected one message per video frame",
                        b.ns,
                        a.index,
                        self.topic(a.channel)
                    ),
                });
            }
        }
        Ok(())
    }

    /// Frame numbers, when every frame has one, must increase in timestamp order.
    fn check_frame_numbers(&self, rows: &[FrameRow]) -> Result<(), IngestError> {
        let Some(frame_numbers) = rows.iter().map(|r| r.frame).collect::<Option<Vec<u32>>>() else {
            return Ok(());
        };
        for (w, rows) in frame_numbers.windows(2).zip(rows.windows(2)) {
            if let ([a, b], [_, rb]) = (w, rows)
                && b <= a
            {
                return Err(IngestError::McapMessage {
                    path: self.path.to_path_buf(),
                    topic: self.topic(rb.channel),
                    schema: MARKER_FRAME_SCHEMA.into(),
                    index: rb.index,
                    log_time_ns: rb.ns,
                    offset: 0,
                    message: format!(
                        "frame {b} does not increase over frame {a} of the previous timestamp; \
                         expected frame numbers in timestamp order"
                    ),
                });
            }
        }
        Ok(())
    }

    /// Refuses a table far larger than the samples read.
    ///
    /// The table is markers x frames; a file naming a new marker in every message would
    /// make that quadratic in the file size. Real recordings carry (nearly) every marker
    /// in every frame, so the table is refused when it would be far larger than the
    /// samples read.
    fn check_table_shape(
        &self,
        markers: usize,
        n: usize,
        samples: usize,
    ) -> Result<(), IngestError> {
        let cells = markers.saturating_mul(n);
        if cells > MAX_SPARSE_CELLS.max(SPARSE_FACTOR.saturating_mul(samples)) {
            return Err(IngestError::McapTrialShape {
                path: self.path.to_path_buf(),
                markers,
                frames: n,
                samples,
            });
        }
        Ok(())
    }
}

/// A Point3InFrame channel's marker: the channel metadata key `marker` (or `name`), else
/// the last `/`-separated part of the topic.
fn point3_marker_name(ch: &ChannelState) -> String {
    ch.metadata
        .get("marker")
        .or_else(|| ch.metadata.get("name"))
        .cloned()
        .unwrap_or_else(|| {
            ch.report
                .topic
                .trim_end_matches('/')
                .rsplit('/')
                .next()
                .unwrap_or(&ch.report.topic)
                .to_owned()
        })
}

/// The time of every frame in seconds, relative to the first frame when the timestamps
/// go beyond 2^53 ns.
#[inline]
fn seconds(rows: &[FrameRow]) -> Vec<f64> {
    let ns0 = rows.first().map_or(0, |r| r.ns);
    let relative = rows.last().is_some_and(|r| r.ns >= 1 << 53);
    rows.iter()
        .map(|r| {
            let ns = if relative { r.ns - ns0 } else { r.ns };
            // Exact: ns < 2^53 and 1e9 are both exact doubles, so this is the
            // correctly rounded seconds value.
            ns as f64 / 1e9
        })
        .collect()
}

/// One point per marker name, its samples placed at their frames (gaps elsewhere).
#[inline]
fn point_tracks(frames: &Frames, names: Vec<String>, unit: Option<Unit>) -> Vec<PointTrack> {
    let n = frames.rows.len();
    let mut points: Vec<PointTrack> = names
        .into_iter()
        .map(|name| PointTrack {
            name,
            unit,
            x: vec![None; n],
            y: vec![None; n],
            confidence: None,
            individual: None,
            camera: None,
        })
        .collect();
    for (f, row) in frames.rows.iter().enumerate() {
        let marks = frames
            .marks
            .get(row.first_mark..row.first_mark + row.n_marks)
            .unwrap_or(&[]);
        for &(id, x, y) in marks {
            if let Some(p) = points.get_mut(id as usize) {
                p.x[f] = x;
                p.y[f] = y;
            }
        }
    }
    points
}

/// The dialect of a table read from MCAP: UTF-8, `;`, LF, one unit, the header block of
/// the `winanalyze.metadata` record.
fn mcap_dialect(unit: Option<Unit>, metadata: Metadata) -> Dialect {
    Dialect {
        separator: Separator::Semicolon,
        decimal_comma: false,
        encoding: crate::encoding::TextEncoding::Utf8,
        bom: false,
        line_ending: LineEnding::Lf,
        unit,
        unit_row: false,
        header_line: 0,
        header: Vec::new(),
        metadata,
        format: Default::default(),
    }
}
