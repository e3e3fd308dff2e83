//! The three marker schemas: message bodies and their decoding into frames.

use std::borrow::Cow;

use mcap::records::MessageHeader;
use serde::Deserialize;

use super::read::{FrameRow, Position, Reader};
use super::{MARKER_FRAME_SCHEMA, MarkerSchema, POINT3_SCHEMA, POINTS_ANNOTATION_SCHEMA, fast};
use crate::error::IngestError;
use crate::winanalyze::Unit;

#[derive(Debug, Deserialize)]
pub(super) struct Stamp {
    pub(super) sec: u64,
    pub(super) nsec: u64,
}

impl Stamp {
    /// The timestamp in nanoseconds; `nsec` must be below 1e9.
    pub(super) fn ns(&self) -> Result<u64, String> {
        if self.nsec >= 1_000_000_000 {
            return Err(format!(
                "timestamp.nsec = {} is not below 1e9; expected 0..=999999999",
                self.nsec
            ));
        }
        self.sec
            .checked_mul(1_000_000_000)
            .and_then(|s| s.checked_add(self.nsec))
            .ok_or_else(|| format!("timestamp.sec = {} is too large", self.sec))
    }
}

#[derive(Debug, Deserialize)]
pub(super) struct MarkerFrameMsg<'a> {
    pub(super) timestamp: Stamp,
    pub(super) frame: u32,
    #[serde(borrow)]
    pub(super) unit: Cow<'a, str>,
    #[serde(borrow)]
    pub(super) markers: Vec<MarkerMsg<'a>>,
}

#[derive(Debug, Deserialize)]
pub(super) struct MarkerMsg<'a> {
    #[serde(borrow)]
    pub(super) name: Cow<'a, str>,
    pub(super) x: Option<f64>,
    pub(super) y: Option<f64>,
}

#[derive(Debug, Deserialize)]
struct Point3InFrameMsg {
    timestamp: Stamp,
    point: Xyz,
}

#[derive(Debug, Deserialize)]
struct Xyz {
    x: f64,
    y: f64,
}

#[derive(Debug, Deserialize)]
struct PointsAnnotationMsg {
    timestamp: Stamp,
    points: Vec<Xy>,
}

#[derive(Debug, Deserialize)]
struct Xy {
    x: f64,
    y: f64,
}

/// Where a marker message sits, for its errors.
#[derive(Debug, Clone, Copy)]
struct MessageAt {
    channel: u16,
    /// 1-based number of the message on its channel.
    index: u64,
    kind: MarkerSchema,
    log_time_ns: u64,
    pos: Position,
}

impl Reader<'_> {
    /// Counts a message record and decodes it into frames when its channel carries a
    /// marker schema.
    pub(super) fn message(
        &mut self,
        header: &MessageHeader,
        data: &[u8],
        pos: Position,
    ) -> Result<(), IngestError> {
        self.info.messages += 1;
        let Some(channel) = self.channels.get_mut(&header.channel_id) else {
            return Err(self.broken(
                pos,
                "message record".into(),
                format!(
                    "message on channel {} before that channel's record",
                    header.channel_id
                ),
            ));
        };
        channel.report.messages += 1;
        let index = channel.report.messages;
        let Some(kind) = channel.kind else {
            if self.signal_topics.contains(&channel.report.topic) {
                let topic = channel.report.topic.clone();
                return self.signal_message(topic, header, data, index, pos);
            }
            return Ok(());
        };
        let at = MessageAt {
            channel: header.channel_id,
            index,
            kind,
            log_time_ns: header.log_time,
            pos,
        };
        match kind {
            MarkerSchema::MarkerFrame => self.marker_frame_message(data, at)?,
            MarkerSchema::Point3InFrame => self.point3_message(data, at)?,
            MarkerSchema::PointsAnnotation => self.annotation_message(data, at)?,
        }
        self.marker_messages += 1;
        Ok(())
    }

    /// A message on a signal topic (JSON only): its time and values.
    fn signal_message(
        &mut self,
        topic: String,
        header: &MessageHeader,
        data: &[u8],
        index: u64,
        pos: Position,
    ) -> Result<(), IngestError> {
        let channel = self.channels.get(&header.channel_id);
        let schema = channel.map(|c| c.report.schema.clone()).unwrap_or_default();
        let encoding = channel
            .map(|c| c.report.message_encoding.clone())
            .unwrap_or_default();
        let error = |message: String| IngestError::McapMessage {
            path: self.path.to_path_buf(),
            topic: topic.clone(),
            schema: schema.clone(),
            index,
            log_time_ns: header.log_time,
            offset: pos.offset,
            message,
        };
        if !encoding.eq_ignore_ascii_case("json") {
            return Err(error(format!(
                "message encoding `{encoding}` on the signal topic (sidecar `gait`); \
                 expected json"
            )));
        }
        let row = super::signals::parse_signal(data, header.log_time).map_err(error)?;
        self.signals.entry(topic).or_default().rows.push(row);
        Ok(())
    }

    /// The error of a bad message: its channel's topic, schema, number and time.
    fn message_error(&self, at: MessageAt, message: String) -> IngestError {
        let ch = self.channels.get(&at.channel);
        IngestError::McapMessage {
            path: self.path.to_path_buf(),
            topic: ch.map(|c| c.report.topic.clone()).unwrap_or_default(),
            schema: at.kind.name().to_owned(),
            index: at.index,
            log_time_ns: at.log_time_ns,
            offset: at.pos.offset,
            message,
        }
    }

    /// A `peristalsis.MarkerFrame` message: one frame with its unit and named markers.
    #[inline]
    fn marker_frame_message(&mut self, data: &[u8], at: MessageAt) -> Result<(), IngestError> {
        // The fast path reads the canonical shape; anything else (escapes, extra
        // keys, errors) goes through serde_json, which also words the errors.
        let msg: MarkerFrameMsg<'_> = match fast::marker_frame(data) {
            Some(msg) => msg,
            None => serde_json::from_slice(data).map_err(|e| {
                self.message_error(at, format!("{e}; expected a {MARKER_FRAME_SCHEMA}"))
            })?,
        };
        let ns = msg.timestamp.ns().map_err(|e| self.message_error(at, e))?;
        self.check_frame_unit(&msg.unit, at)?;
        let first_mark = self.marker_frames.marks.len();
        for (k, m) in msg.markers.iter().enumerate() {
            self.push_frame_marker(k, m, first_mark, at)?;
        }
        self.marker_frames.rows.push(FrameRow {
            ns,
            frame: Some(msg.frame),
            first_mark,
            n_marks: msg.markers.len(),
            channel: at.channel,
            index: at.index,
        });
        Ok(())
    }

    /// Parses a MarkerFrame's unit, which must be that of the earlier messages.
    #[inline]
    fn check_frame_unit(&mut self, text: &str, at: MessageAt) -> Result<(), IngestError> {
        let unit = parse_frame_unit(text).ok_or_else(|| {
            self.message_error(at, format!("unit `{text}` is not one of `m`, `mm`, `px`"))
        })?;
        match self.marker_frames.unit {
            Some(u) if u != unit => {
                return Err(self.message_error(
                    at,
                    format!(
                        "unit `{}` differs from `{}` of earlier messages; expected one unit per trial",
                        unit.as_str(),
                        u.as_str()
                    ),
                ));
            }
            _ => self.marker_frames.unit = Some(unit),
        }
        Ok(())
    }

    /// Adds entry `k` of a MarkerFrame's markers to the frame starting at `first_mark`:
    /// its name numbered, checked to be new in the frame, non-finite coordinates as gaps.
    #[inline]
    fn push_frame_marker(
        &mut self,
        k: usize,
        m: &MarkerMsg<'_>,
        first_mark: usize,
        at: MessageAt,
    ) -> Result<(), IngestError> {
        // Markers usually come in the same order every frame.
        let name_id = match self.names.get(k) {
            Some(known) if *known == m.name => k as u32,
            _ => self.name_id(&m.name),
        };
        let dup = self.marker_frames.marks[first_mark..]
            .iter()
            .any(|(n, _, _)| *n == name_id);
        if dup {
            return Err(self.message_error(
                at,
                format!(
                    "marker `{}` appears twice (entry {}); expected each marker once per frame",
                    m.name,
                    k + 1
                ),
            ));
        }
        let finite = |v: Option<f64>| v.filter(|v| v.is_finite());
        self.marker_frames
            .marks
            .push((name_id, finite(m.x), finite(m.y)));
        Ok(())
    }

    /// A `foxglove.Point3InFrame` message: one point of its channel's marker.
    #[inline]
    fn point3_message(&mut self, data: &[u8], at: MessageAt) -> Result<(), IngestError> {
        let msg: Point3InFrameMsg = serde_json::from_slice(data)
            .map_err(|e| self.message_error(at, format!("{e}; expected a {POINT3_SCHEMA}")))?;
        let ns = msg.timestamp.ns().map_err(|e| self.message_error(at, e))?;
        let frames = self.point3.entry(at.channel).or_default();
        let first_mark = frames.marks.len();
        frames.marks.push((0, Some(msg.point.x), Some(msg.point.y)));
        frames.rows.push(FrameRow {
            ns,
            frame: None,
            first_mark,
            n_marks: 1,
            channel: at.channel,
            index: at.index,
        });
        Ok(())
    }

    /// A `foxglove.PointsAnnotation` message: the points of one frame, head to tail, as
    /// many as in the channel's first message.
    #[inline]
    fn annotation_message(&mut self, data: &[u8], at: MessageAt) -> Result<(), IngestError> {
        let msg: PointsAnnotationMsg = serde_json::from_slice(data).map_err(|e| {
            self.message_error(at, format!("{e}; expected a {POINTS_ANNOTATION_SCHEMA}"))
        })?;
        let ns = msg.timestamp.ns().map_err(|e| self.message_error(at, e))?;
        let expected = self
            .annotations
            .get(&at.channel)
            .and_then(|f| f.rows.first())
            .map(|r| r.n_marks);
        if let Some(n) = expected
            && n != msg.points.len()
        {
            return Err(self.message_error(
                at,
                format!(
                    "{} points, but the channel's first message has {n}; expected the \
                     same markers, head to tail, in every message",
                    msg.points.len()
                ),
            ));
        }
        let frames = self.annotations.entry(at.channel).or_default();
        let first_mark = frames.marks.len();
        for (k, p) in msg.points.iter().enumerate() {
            let k = u32::try_from(k).unwrap_or(u32::MAX);
            frames.marks.push((k, Some(p.x), Some(p.y)));
        }
        frames.rows.push(FrameRow {
            ns,
            frame: None,
            first_mark,
            n_marks: msg.points.len(),
            channel: at.channel,
            index: at.index,
        });
        Ok(())
    }
}

/// The unit of a MarkerFrame message or a Point3InFrame channel: `m`, `mm` or `px`.
pub(super) fn parse_frame_unit(text: &str) -> Option<Unit> {
    match text {
        "m" => Some(Unit::M),
        "mm" => Some(Unit::Mm),
        "px" => Some(Unit::Px),
        _ => None,
    }
}
