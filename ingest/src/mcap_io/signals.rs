//! Signal topics besides the markers: actuator commands and power drawn, read from the
//! topics the sidecar names (`gait.command_topic`, `gait.power_topic`) and written by
//! `peristalsis synth --stance-swing --format mcap`.
//!
//! A signal message is JSON (any schema name, message encoding `json`):
//! * a command: `{"timestamp": {"sec": s, "nsec": n}, "values": [v0, v1, ...]}`, one value
//!   per actuator head first (`null` for none); `data` is taken for `values`, as ROS'
//!   `std_msgs/Float64MultiArray` writes it;
//! * a power sample: `{"timestamp": ..., "power_w": p}`; `value` or `data` are taken for
//!   `power_w`.
//!
//! Without `timestamp`, the message's log time is its time. Times become seconds on the
//! trial's clock: from the first marker frame's timestamp, as the marker table's times.

use std::collections::{BTreeMap, BTreeSet};
use std::io::{Seek, Write};

use mcap::records::MessageHeader;
use serde::Serialize;
use serde_json::Value;

use super::schemas::Stamp;

/// Schema name of the command messages `synth` writes.
pub const COMMAND_SCHEMA: &str = "peristalsis.ActuatorCommand";
/// Schema name of the power messages `synth` writes.
pub const POWER_SCHEMA: &str = "peristalsis.Power";
/// Topic of the commands in the files `synth` writes.
pub const COMMAND_TOPIC: &str = "/actuators/command";
/// Topic of the power in the files `synth` writes.
pub const POWER_TOPIC: &str = "/power";
/// Most values one message may hold (actuators).
pub const MAX_SIGNAL_VALUES: usize = 4096;

const COMMAND_JSON_SCHEMA: &str = r#"{"title":"peristalsis.ActuatorCommand","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"values":{"type":"array","items":{"type":["number","null"]}}},"required":["values"]}"#;
const POWER_JSON_SCHEMA: &str = r#"{"title":"peristalsis.Power","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"power_w":{"type":"number"}},"required":["power_w"]}"#;

/// One signal topic as read: samples in time order on the trial's clock.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct SignalTrack {
    /// The topic.
    pub topic: String,
    /// Sample times, s, from the first marker frame.
    pub time_s: Vec<f64>,
    /// `values[component][sample]`: one component per actuator (commands) or one (power);
    /// NaN where a message had fewer values or `null`.
    pub values: Vec<Vec<f64>>,
}

/// The samples of one topic as they are read.
#[derive(Debug, Default)]
pub(super) struct SignalSamples {
    /// (timestamp ns, values).
    pub(super) rows: Vec<(u64, Vec<f64>)>,
}

/// The values and time of one signal message; `Err` says what was expected.
pub(super) fn parse_signal(data: &[u8], log_time_ns: u64) -> Result<(u64, Vec<f64>), String> {
    let msg: Value =
        serde_json::from_slice(data).map_err(|e| format!("{e}; expected a JSON signal message"))?;
    let Value::Object(map) = msg else {
        return Err("expected a JSON object".into());
    };
    let ns = match map.get("timestamp") {
        Some(stamp) => serde_json::from_value::<Stamp>(stamp.clone())
            .map_err(|e| format!("timestamp: {e}; expected {{\"sec\": s, \"nsec\": n}}"))?
            .ns()?,
        None => log_time_ns,
    };
    let number = |v: &Value, what: &str| match v {
        Value::Null => Ok(f64::NAN),
        Value::Number(n) => n
            .as_f64()
            .ok_or_else(|| format!("{what}: {n} is not a number")),
        other => Err(format!("{what}: {other} is not a number")),
    };
    for key in ["values", "data"] {
        if let Some(Value::Array(items)) = map.get(key) {
            if items.len() > MAX_SIGNAL_VALUES {
                return Err(format!(
                    "`{key}` holds {} values; at most {MAX_SIGNAL_VALUES} (one per actuator)",
                    items.len()
                ));
            }
            let values = items
                .iter()
                .map(|v| number(v, key))
                .collect::<Result<Vec<f64>, String>>()?;
            return Ok((ns, values));
        }
    }
    for key in ["power_w", "value", "data"] {
        if let Some(v) = map.get(key) {
            return Ok((ns, vec![number(v, key)?]));
        }
    }
    Err("expected `values` (one number per actuator) or `power_w` (W)".into())
}

/// The samples of `topic` in time order, as seconds from `first_frame_ns`.
pub(super) fn signal_track(
    topic: &str,
    mut samples: SignalSamples,
    first_frame_ns: u64,
) -> SignalTrack {
    samples.rows.sort_by_key(|r| r.0);
    let width = samples.rows.iter().map(|r| r.1.len()).max().unwrap_or(0);
    let mut values = vec![Vec::with_capacity(samples.rows.len()); width];
    let mut time_s = Vec::with_capacity(samples.rows.len());
    for (ns, row) in &samples.rows {
        // Exact for differences below 2^53 ns (104 days).
        time_s.push((i128::from(*ns) - i128::from(first_frame_ns)) as f64 / 1e9);
        for (c, column) in values.iter_mut().enumerate() {
            column.push(row.get(c).copied().unwrap_or(f64::NAN));
        }
    }
    SignalTrack {
        topic: topic.to_owned(),
        time_s,
        values,
    }
}

/// The topic names a `peristalsis.trial` record gives as `gait.command_topic` and
/// `gait.power_topic` (values are TOML text; a value that is not TOML is the name itself).
pub(super) fn record_topics(record: &BTreeMap<String, String>) -> BTreeSet<String> {
    ["gait.command_topic", "gait.power_topic"]
        .iter()
        .filter_map(|k| record.get(*k))
        .map(
            |v| match toml::from_str::<toml::Table>(&format!("v = {v}")) {
                Ok(t) => t
                    .get("v")
                    .and_then(toml::Value::as_str)
                    .map_or_else(|| v.clone(), str::to_owned),
                Err(_) => v.clone(),
            },
        )
        .collect()
}

/// A signal topic to write: its schema and its samples (time s, values).
#[derive(Debug, Clone, PartialEq)]
pub struct SignalTopic {
    /// Topic name.
    pub topic: String,
    /// What the messages hold.
    pub kind: SignalKind,
    /// Sample times, s (finite, not negative).
    pub time_s: Vec<f64>,
    /// `values[sample]`: one value per actuator (commands) or one (power).
    pub values: Vec<Vec<f64>>,
}

/// The kind of a written signal topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SignalKind {
    /// [`COMMAND_SCHEMA`]: `values`.
    Command,
    /// [`POWER_SCHEMA`]: `power_w`.
    Power,
}

/// Writes each signal topic on its own JSON channel, one message per sample.
pub(super) fn write_signals<W: Write + Seek>(
    writer: &mut mcap::Writer<W>,
    topics: &[SignalTopic],
) -> Result<(), String> {
    for topic in topics {
        let (name, schema) = match topic.kind {
            SignalKind::Command => (COMMAND_SCHEMA, COMMAND_JSON_SCHEMA),
            SignalKind::Power => (POWER_SCHEMA, POWER_JSON_SCHEMA),
        };
        let schema = writer
            .add_schema(name, "jsonschema", schema.as_bytes())
            .map_err(|e| e.to_string())?;
        let channel = writer
            .add_channel(schema, &topic.topic, "json", &BTreeMap::new())
            .map_err(|e| e.to_string())?;
        for (i, (t, row)) in topic.time_s.iter().zip(&topic.values).enumerate() {
            if !(t.is_finite() && *t >= 0.0) {
                return Err(format!(
                    "`{}` sample {} has time {t} s; expected finite and not negative",
                    topic.topic,
                    i + 1
                ));
            }
            let ns = (t * 1e9).round() as u64;
            let stamp = serde_json::json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000});
            let num = |v: f64| serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number);
            let body = match topic.kind {
                SignalKind::Command => serde_json::json!({
                    "timestamp": stamp,
                    "values": row.iter().map(|&v| num(v)).collect::<Vec<_>>(),
                }),
                SignalKind::Power => serde_json::json!({
                    "timestamp": stamp,
                    "power_w": num(row.first().copied().unwrap_or(f64::NAN)),
                }),
            };
            writer
                .write_to_known_channel(
                    &MessageHeader {
                        channel_id: channel,
                        sequence: u32::try_from(i).unwrap_or(u32::MAX),
                        log_time: ns,
                        publish_time: ns,
                    },
                    body.to_string().as_bytes(),
                )
                .map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    // Guards the signal layouts: our command message, ROS' `data` array, a power sample
    // with the log time, `null` as a missing value; and the errors' wording.
    #[test]
    fn signal_messages_in_their_layouts() {
        let (ns, v) = parse_signal(
            br#"{"timestamp":{"sec":2,"nsec":5},"values":[1.5,null,-2]}"#,
            9,
        )
        .unwrap();
        assert_eq!(ns, 2_000_000_005);
        assert_eq!(v[0], 1.5);
        assert!(v[1].is_nan());
        assert_eq!(v[2], -2.0);
        assert_eq!(parse_signal(br#"{"data":[3]}"#, 7).unwrap(), (7, vec![3.0]));
        assert_eq!(
            parse_signal(br#"{"power_w":4.25}"#, 1).unwrap(),
            (1, vec![4.25])
        );
        assert_eq!(parse_signal(br#"{"data":4.0}"#, 1).unwrap(), (1, vec![4.0]));
        let e = parse_signal(br#"{"volts":1}"#, 0).unwrap_err();
        assert!(e.contains("`values`") && e.contains("`power_w`"), "{e}");
        assert!(
            parse_signal(br#"{"values":["a"]}"#, 0)
                .unwrap_err()
                .contains("not a number")
        );
        assert!(parse_signal(b"[1]", 0).is_err());
        let many = format!(
            "{{\"values\":[{}]}}",
            vec!["1"; MAX_SIGNAL_VALUES + 1].join(",")
        );
        assert!(
            parse_signal(many.as_bytes(), 0)
                .unwrap_err()
                .contains("at most")
        );
    }

    // Guards the clock: samples sorted, times from the first marker frame (earlier ones
    // negative), short rows padded with NaN.
    #[test]
    fn signal_track_on_the_trial_clock() {
        let samples = SignalSamples {
            rows: vec![(3_000_000_000, vec![1.0, 2.0]), (500_000_000, vec![0.5])],
        };
        let track = signal_track("/cmd", samples, 1_000_000_000);
        assert_eq!(track.time_s, vec![-0.5, 2.0]);
        assert_eq!(track.values[0], vec![0.5, 1.0]);
        assert!(track.values[1][0].is_nan());
    }

    // Guards the topics named in a trial record, quoted (TOML) or bare.
    #[test]
    fn topics_of_a_trial_record() {
        let mut record = BTreeMap::new();
        record.insert("gait.command_topic".to_owned(), "\"/cmd\"".to_owned());
        record.insert("gait.power_topic".to_owned(), "/power".to_owned());
        let topics = record_topics(&record);
        assert!(topics.contains("/cmd") && topics.contains("/power"));
    }
}
