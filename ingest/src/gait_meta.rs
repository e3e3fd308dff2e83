//! The sidecar's `[gait]` table: how stance and swing are told apart, and which MCAP topics
//! carry the actuator commands and the power drawn. Every key is optional; the defaults
//! and why they are what they are: docs/science/gait.md.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::IngestError;

/// Default of [`GaitMeta::stance_speed_fraction`]: the half-speed point.
pub const DEFAULT_STANCE_SPEED_FRACTION: f64 = 0.5;
/// Default of [`GaitMeta::min_phase_s`], s.
pub const DEFAULT_MIN_PHASE_S: f64 = 0.1;

/// The `[gait]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GaitMeta {
    /// A marker is in stance (anchored) while its forward ground speed is below this share
    /// of its swing speed (the 95th percentile of its forward velocity), in (0, 1).
    /// Default 0.5.
    pub stance_speed_fraction: f64,
    /// An absolute stance threshold, m/s, for every marker instead of the fraction.
    pub stance_speed_mps: Option<f64>,
    /// Shorter stance or swing phases are flicker, not anchoring, s (default 0.1).
    pub min_phase_s: f64,
    /// MCAP topic with the actuator commands: JSON messages with `values` (or `data`), one
    /// number per actuator head first, stamped by `timestamp` `{sec, nsec}` or the log time.
    pub command_topic: Option<String>,
    /// MCAP topic with the power drawn, W: JSON messages with `power_w` (or `value`,
    /// `data`), stamped likewise.
    pub power_topic: Option<String>,
}

impl Default for GaitMeta {
    fn default() -> Self {
        Self {
            stance_speed_fraction: DEFAULT_STANCE_SPEED_FRACTION,
            stance_speed_mps: None,
            min_phase_s: DEFAULT_MIN_PHASE_S,
            command_topic: None,
            power_topic: None,
        }
    }
}

/// Longest minimum phase accepted, s: a phase of a minute is not a gait.
pub const MAX_MIN_PHASE_S: f64 = 60.0;

impl GaitMeta {
    /// Whether every key has its default.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// The topics to read from an MCAP recording besides the markers.
    pub fn topics(&self) -> Vec<String> {
        self.command_topic
            .iter()
            .chain(&self.power_topic)
            .cloned()
            .collect()
    }

    /// The fraction in (0, 1), a positive absolute threshold, a minimum phase in
    /// [0, 60] s, topics that are not empty; `path` names the sidecar.
    pub fn check(&self, path: &Path) -> Result<(), IngestError> {
        let bad = |field: &str, expected: &str| IngestError::Sidecar {
            path: path.to_path_buf(),
            message: format!("`gait.{field}`: expected {expected}"),
        };
        let f = self.stance_speed_fraction;
        if !(f > 0.0 && f < 1.0) {
            return Err(bad(
                "stance_speed_fraction",
                "a share of the swing speed between 0 and 1 (default 0.5)",
            ));
        }
        if let Some(v) = self.stance_speed_mps
            && !(v.is_finite() && v > 0.0)
        {
            return Err(bad("stance_speed_mps", "a positive speed in m/s"));
        }
        if !(self.min_phase_s.is_finite() && (0.0..=MAX_MIN_PHASE_S).contains(&self.min_phase_s)) {
            return Err(bad(
                "min_phase_s",
                "a duration from 0 to 60 s (default 0.1)",
            ));
        }
        for (field, topic) in [
            ("command_topic", &self.command_topic),
            ("power_topic", &self.power_topic),
        ] {
            if topic.as_ref().is_some_and(|t| t.trim().is_empty()) {
                return Err(bad(
                    field,
                    "an MCAP topic name, e.g. \"/actuators/command\"",
                ));
            }
        }
        Ok(())
    }
}

/// The `gait.*_topic` values of a sidecar layer's TOML text, without validating the rest
/// (the layer may leave cross-field checks to the merge): which MCAP topics to read.
pub fn topics_in_layer(text: &str) -> Vec<String> {
    let Ok(table) = toml::from_str::<toml::Table>(text) else {
        return Vec::new();
    };
    let Some(gait) = table.get("gait").and_then(toml::Value::as_table) else {
        return Vec::new();
    };
    ["command_topic", "power_topic"]
        .iter()
        .filter_map(|k| gait.get(*k).and_then(toml::Value::as_str))
        .map(str::to_owned)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    // Guards the `[gait]` checks: each bad value names its key and what is expected.
    #[test]
    fn bad_gait_keys_are_named() {
        let path = Path::new("t.toml");
        assert!(GaitMeta::default().check(path).is_ok());
        for (meta, key) in [
            (
                GaitMeta {
                    stance_speed_fraction: 1.5,
                    ..GaitMeta::default()
                },
                "gait.stance_speed_fraction",
            ),
            (
                GaitMeta {
                    stance_speed_mps: Some(0.0),
                    ..GaitMeta::default()
                },
                "gait.stance_speed_mps",
            ),
            (
                GaitMeta {
                    min_phase_s: f64::NAN,
                    ..GaitMeta::default()
                },
                "gait.min_phase_s",
            ),
            (
                GaitMeta {
                    power_topic: Some(" ".into()),
                    ..GaitMeta::default()
                },
                "gait.power_topic",
            ),
        ] {
            let e = meta.check(path).expect_err(key).to_string();
            assert!(e.contains(key), "{e}");
        }
    }

    // Guards the topic look-up in a layer that is not a whole sidecar.
    #[test]
    fn topics_of_a_layer() {
        let text = "[gait]\ncommand_topic = \"/cmd\"\npower_topic = \"/power\"\n";
        assert_eq!(topics_in_layer(text), vec!["/cmd", "/power"]);
        assert!(topics_in_layer("not toml [").is_empty());
    }
}
