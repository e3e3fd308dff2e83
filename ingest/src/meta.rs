//! Trial metadata: the `trial.toml` sidecar.
//!
//! A sidecar sits next to an export as `<name>.toml`, or as `trial.toml` in the trial's
//! folder. Every field is optional: the defaults describe the second prototype of the
//! thesis (Table 1, ch. 5-6), so an export without a sidecar can still be analyzed.
//! Unknown keys are an error so that a typo never passes silently.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::IngestError;

/// Everything known about one trial that is not in the marker export itself.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrialMeta {
    /// Trial identifier used for output folders and recordings. Default: the export's file
    /// stem.
    pub trial_id: Option<String>,
    /// Marker names in head-to-tail order. Default: every point in the export, ordered by
    /// mean x with the head at the largest x (after calibration).
    pub markers: Option<Vec<String>>,
    /// Hoop actuator index (0 = head) of each marker, in the order of `markers`. Default:
    /// marker k sits at actuator k, so it has the phase of actuator k.
    pub marker_actuators: Option<Vec<usize>>,
    /// Video frame rate in frames per second (Hz); used when the export has no time column.
    /// Default: the export's own `Frame rate:` metadata line, if any.
    pub frame_rate_hz: Option<f64>,
    /// Geometry and drive of the robot.
    pub robot: RobotMeta,
    /// How export coordinates map to metres in the canonical frame.
    pub calibration: Calibration,
    /// Files with several animals (DeepLabCut `individuals`): the one that is the robot.
    /// Default: the first, with a warning naming the others. Body parts of DeepLabCut's
    /// `single` individual (objects of the scene, such as a ruler) are always available.
    pub individual: Option<String>,
    /// Samples whose detection confidence (DeepLabCut likelihood, SLEAP score) is below this
    /// become gaps before derive. Default 0.6: DeepLabCut's `pcutoff` and the default of
    /// the `movement` package. Formats without a confidence are not affected.
    pub min_confidence: Option<f64>,
    /// DLTdv8 files digitised in several cameras: the camera (1-based) whose points are
    /// the trial. Default 1.
    pub camera: Option<u32>,
    /// How markers are found and linked when the trial is a video or a frames folder
    /// (`peristalsis track`); ignored for marker exports (and not written when default).
    #[serde(skip_serializing_if = "TrackingMeta::is_default")]
    pub tracking: TrackingMeta,
    /// How stance and swing are told apart and which MCAP topics carry actuator commands
    /// and power (the `[gait]` table; not written when default).
    #[serde(skip_serializing_if = "crate::gait_meta::GaitMeta::is_default")]
    pub gait: crate::gait_meta::GaitMeta,
}

/// The sidecar's `[tracking]` table: what the markers look like in the video and how far
/// they move between frames. Every key is optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingMeta {
    /// Apparent marker diameter in pixels, odd or even, 3 to 201 (default 9). Spots much
    /// larger than this are removed as background; set it to the size of a marker in a
    /// frame, rounded up.
    pub marker_diameter_px: f64,
    /// `"bright"` (default: white or retro-reflective dots) or `"dark"` markers.
    pub polarity: crate::video::Polarity,
    /// Region of interest `[x0, y0, x1, y1]` in pixels (x1, y1 excluded); markers outside
    /// are ignored. Default: the whole frame.
    pub roi_px: Option<[usize; 4]>,
    /// Smallest integrated brightness of a marker after the band-pass (trackpy's
    /// `minmass`). Default 0: the 6-sigma peak threshold alone decides.
    pub min_mass: f64,
    /// Largest eccentricity of a marker, in (0, 1] (default 0.6): longer streaks
    /// (reflections, strong motion blur) are not markers.
    pub max_eccentricity: f64,
    /// Markers on the robot. Default: `robot.n_actuators` (one per actuator).
    pub n_markers: Option<usize>,
    /// Largest distance a marker moves from its predicted position between two frames, in
    /// pixels. Default: twice the marker diameter.
    pub search_radius_px: Option<f64>,
    /// Frames sampled evenly over the trial for the median background (default 25).
    pub background_frames: usize,
}

impl Default for TrackingMeta {
    fn default() -> Self {
        Self {
            marker_diameter_px: 9.0,
            polarity: crate::video::Polarity::Bright,
            roi_px: None,
            min_mass: 0.0,
            max_eccentricity: 0.6,
            n_markers: None,
            search_radius_px: None,
            background_frames: 25,
        }
    }
}

impl TrackingMeta {
    /// Whether every key has its default.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// The detection settings these keys give.
    pub fn detect_params(&self) -> crate::video::DetectParams {
        let mut p = crate::video::DetectParams::new(self.marker_diameter_px);
        p.polarity = self.polarity;
        p.roi = self.roi_px;
        p.min_mass = self.min_mass;
        p.max_eccentricity = self.max_eccentricity;
        p
    }

    /// The linking settings for a robot of `n_actuators` actuators.
    pub fn link_params(&self, n_actuators: usize) -> crate::video::LinkParams {
        let mut p = crate::video::LinkParams::new(
            self.n_markers.unwrap_or(n_actuators),
            self.marker_diameter_px,
        );
        if let Some(r) = self.search_radius_px {
            p.search_radius_px = r;
        }
        p
    }
}

/// Default of [`TrialMeta::min_confidence`].
pub const DEFAULT_MIN_CONFIDENCE: f64 = 0.6;

impl TrialMeta {
    /// The confidence cut-off in force.
    pub fn min_confidence(&self) -> f64 {
        self.min_confidence.unwrap_or(DEFAULT_MIN_CONFIDENCE)
    }
}

/// Robot geometry, Table 1 of the thesis (second prototype) unless stated otherwise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotMeta {
    /// Rest length of the actuated section, metres (Table 1: 0.33 m).
    pub rest_length_m: f64,
    /// Number of hoop actuators along the actuated section (Table 1: 12).
    pub n_actuators: usize,
    /// Number of whole waves on the body at any time (ch. 5.5: 2).
    pub n_waves: usize,
    /// Outer diameter of the braided mesh, metres (Table 1: 0.22 m); the maximum
    /// circumference of eq. 6-7 is `d = pi * outer_diameter_m`.
    pub outer_diameter_m: f64,
    /// Braid start angle alpha of eq. 6-6/6-7, degrees (ch. 10.2: 30 deg).
    pub braid_start_angle_deg: f64,
    /// Cam radius a, metres (Table 1: cam diameter 16 cm, so 0.08 m).
    pub cam_radius_m: f64,
    /// Crank arm length b, metres (Table 1: 5 cm).
    pub crank_arm_m: f64,
    /// Motor (cam) speed, revolutions per minute (ch. 10.2: 54 rpm).
    pub motor_rpm: f64,
    /// Cam revolutions for a wave to pass from head to tail (ch. 10.2: 2). One revolution
    /// moves the wave by one wavelength, so this must equal `n_waves`.
    pub cam_revolutions_per_wave_passage: f64,
    /// Rest length of one segment between consecutive markers, metres. Default: the design
    /// spacing `rest_length_m / n_actuators` per actuator between the markers (the data's
    /// low percentile of each segment's observed length is reported beside it).
    pub segment_rest_length_m: Option<f64>,
    /// Mass of the robot, kg, for the cost of transport (mean power / (m g v)); no default.
    pub mass_kg: Option<f64>,
}

impl Default for RobotMeta {
    fn default() -> Self {
        Self {
            rest_length_m: 0.33,
            n_actuators: 12,
            n_waves: 2,
            outer_diameter_m: 0.22,
            braid_start_angle_deg: 30.0,
            cam_radius_m: 0.08,
            crank_arm_m: 0.05,
            motor_rpm: 54.0,
            cam_revolutions_per_wave_passage: 2.0,
            segment_rest_length_m: None,
            mass_kg: None,
        }
    }
}

/// Direction of +x in the export relative to the direction of travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum AxisSign {
    /// Detect from the net displacement of the markers; a flip is reported as a warning.
    #[default]
    Auto,
    /// Export +x is the direction of travel.
    #[serde(rename = "+1", alias = "1", alias = "plus", alias = "positive")]
    Plus,
    /// Export -x is the direction of travel.
    #[serde(rename = "-1", alias = "minus", alias = "negative")]
    Minus,
}

/// Mapping from export units to canonical metres:
/// `x_m = x_sign * (x - origin_x) * metres_per_unit`, `y_m = y_sign * (y - origin_y) * metres_per_unit`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Calibration {
    /// Metres per export unit. Required for pixel exports; for mm, cm and m exports it
    /// defaults to the unit's own factor and, if given, overrides it.
    pub metres_per_unit: Option<f64>,
    /// Sign of the x axis: `"auto"` (default), `"+1"` or `"-1"` so that +x is the direction of travel.
    pub x_sign: AxisSign,
    /// Sign of the y axis, `+1` (default) or `-1` (image coordinates grow downwards).
    pub y_sign: f64,
    /// Origin x in export units, subtracted before scaling (default 0).
    pub origin_x: f64,
    /// Origin y in export units, subtracted before scaling (default 0).
    pub origin_y: f64,
    /// Pixel formats: two points filmed on a ruler, `[[x1, y1], [x2, y2]]` in pixels, that
    /// are `scale_distance_m` apart; `metres_per_unit` becomes their distance ratio.
    pub scale_points_px: Option<[[f64; 2]; 2]>,
    /// Distance between the two `scale_points_px`, metres.
    pub scale_distance_m: Option<f64>,
}

impl Calibration {
    /// Metres per export unit: `metres_per_unit`, else the ruler scale
    /// `scale_distance_m / |p2 - p1|`, else `None`.
    pub fn scale(&self) -> Option<f64> {
        self.metres_per_unit.or_else(|| {
            let [[x1, y1], [x2, y2]] = self.scale_points_px?;
            Some(self.scale_distance_m? / (x2 - x1).hypot(y2 - y1))
        })
    }
}

impl Default for Calibration {
    fn default() -> Self {
        Self {
            metres_per_unit: None,
            x_sign: AxisSign::Auto,
            y_sign: 1.0,
            origin_x: 0.0,
            origin_y: 0.0,
            scale_points_px: None,
            scale_distance_m: None,
        }
    }
}

impl TrialMeta {
    /// Parses a sidecar from TOML text; `path` is only used in error messages.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self, IngestError> {
        let meta: TrialMeta = toml::from_str(text).map_err(|err| IngestError::Sidecar {
            path: path.to_path_buf(),
            message: err.to_string(),
        })?;
        meta.validate(path)?;
        Ok(meta)
    }

    /// Reads and validates a sidecar file.
    pub fn from_file(path: &Path) -> Result<Self, IngestError> {
        let text = std::fs::read_to_string(path).map_err(|source| IngestError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, path)
    }

    /// The sidecar that belongs to `export`: `<stem>.toml` beside it, else (for a frames
    /// folder) `trial.toml` inside it, else `trial.toml` in the same folder.
    pub fn sidecar_for(export: &Path) -> Option<PathBuf> {
        let own = export.with_extension("toml");
        if own.is_file() && own != export {
            return Some(own);
        }
        // A frames folder may carry its sidecar inside.
        let inside = export.join("trial.toml");
        if export.is_dir() && inside.is_file() {
            return Some(inside);
        }
        let folder = export.parent()?;
        let shared = folder.join("trial.toml");
        shared.is_file().then_some(shared)
    }

    /// Checks ranges and consistency; `path` names the sidecar in errors.
    pub fn validate(&self, path: &Path) -> Result<(), IngestError> {
        self.check_trial_id(path)?;
        self.robot.check(path)?;
        if let Some(rate) = self.frame_rate_hz
            && !positive(rate)
        {
            return Err(bad(path, "frame_rate_hz", "a positive frame rate in Hz"));
        }
        self.tracking.check(path)?;
        self.gait.check(path)?;
        self.calibration.check_scale(path)?;
        if let Some(cut) = self.min_confidence
            && !(cut.is_finite() && cut >= 0.0)
        {
            return Err(bad(
                path,
                "min_confidence",
                "a confidence >= 0 (0 keeps every sample)",
            ));
        }
        if self.camera == Some(0) {
            return Err(bad(
                path,
                "camera",
                "a camera number, 1 or more (DLTdv counts from 1)",
            ));
        }
        self.calibration.check_axes(path)?;
        self.check_markers(path)?;
        self.check_marker_actuators(path)
    }

    /// The trial id must be usable as a folder name.
    fn check_trial_id(&self, path: &Path) -> Result<(), IngestError> {
        // Not deferred to the merge of layers (the message does not start with a backquote):
        // the layer that set the id is the one to name.
        if let Some(id) = &self.trial_id
            && let Some(problem) = crate::names::path_component_problem(id)
        {
            return Err(IngestError::Sidecar {
                path: path.to_path_buf(),
                message: format!(
                    "trial_id {id:?} {problem}; the trial id names the output folder, so it must be {}",
                    crate::names::NAME_RULE
                ),
            });
        }
        Ok(())
    }

    /// `markers`: at least 3, each name once.
    fn check_markers(&self, path: &Path) -> Result<(), IngestError> {
        if let Some(markers) = &self.markers {
            if markers.len() < 3 {
                return Err(bad(path, "markers", "at least 3 marker names"));
            }
            let mut seen = std::collections::HashSet::new();
            for name in markers {
                if !seen.insert(name) {
                    return Err(bad(
                        path,
                        "markers",
                        &format!("unique names, but `{name}` appears twice"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// `marker_actuators`: one per marker, below `robot.n_actuators`, strictly increasing.
    fn check_marker_actuators(&self, path: &Path) -> Result<(), IngestError> {
        if let Some(actuators) = &self.marker_actuators {
            if let Some(markers) = &self.markers
                && markers.len() != actuators.len()
            {
                return Err(bad(
                    path,
                    "marker_actuators",
                    "one actuator index per entry of `markers`",
                ));
            }
            if actuators.iter().any(|&a| a >= self.robot.n_actuators) {
                return Err(bad(
                    path,
                    "marker_actuators",
                    "indices below robot.n_actuators",
                ));
            }
            if actuators.windows(2).any(|w| w[1] <= w[0]) {
                return Err(bad(
                    path,
                    "marker_actuators",
                    "strictly increasing indices (head to tail)",
                ));
            }
        }
        Ok(())
    }
}

impl RobotMeta {
    /// The `[robot]` table: positive lengths and speed, at least 2 actuators and 1 wave,
    /// a braid angle in (0, 180) degrees, a cable stroke shorter than the circumference,
    /// one cam revolution per wave.
    fn check(&self, path: &Path) -> Result<(), IngestError> {
        let r = self;
        if !positive(r.rest_length_m) {
            return Err(bad(
                path,
                "robot.rest_length_m",
                "a positive length in metres",
            ));
        }
        if r.n_actuators < 2 {
            return Err(bad(path, "robot.n_actuators", "at least 2 actuators"));
        }
        if r.n_waves == 0 {
            return Err(bad(path, "robot.n_waves", "at least 1 wave"));
        }
        if !positive(r.outer_diameter_m) {
            return Err(bad(
                path,
                "robot.outer_diameter_m",
                "a positive diameter in metres",
            ));
        }
        if !(r.braid_start_angle_deg > 0.0 && r.braid_start_angle_deg < 180.0) {
            return Err(bad(
                path,
                "robot.braid_start_angle_deg",
                "an angle in (0, 180) degrees",
            ));
        }
        if !positive(r.cam_radius_m) || !positive(r.crank_arm_m) {
            return Err(bad(
                path,
                "robot.cam_radius_m / robot.crank_arm_m",
                "positive lengths in metres",
            ));
        }
        if 4.0 * r.crank_arm_m >= std::f64::consts::PI * r.outer_diameter_m {
            return Err(bad(
                path,
                "robot.crank_arm_m",
                "a cable stroke 4*b shorter than the circumference pi*outer_diameter_m",
            ));
        }
        if !positive(r.motor_rpm) {
            return Err(bad(path, "robot.motor_rpm", "a positive speed in rpm"));
        }
        if (r.cam_revolutions_per_wave_passage - r.n_waves as f64).abs() > 1e-9 {
            return Err(bad(
                path,
                "robot.cam_revolutions_per_wave_passage",
                "the same number as robot.n_waves (one cam revolution moves the wave one wavelength)",
            ));
        }
        if let Some(len) = r.segment_rest_length_m
            && !positive(len)
        {
            return Err(bad(
                path,
                "robot.segment_rest_length_m",
                "a positive length in metres",
            ));
        }
        if let Some(mass) = r.mass_kg
            && !positive(mass)
        {
            return Err(bad(path, "robot.mass_kg", "a positive mass in kg"));
        }
        Ok(())
    }
}

impl TrackingMeta {
    /// The `[tracking]` table: detection parameters, region of interest, marker count,
    /// search radius, background frames.
    fn check(&self, path: &Path) -> Result<(), IngestError> {
        let t = self;
        if let Err(message) = t.detect_params().validate() {
            return Err(IngestError::Sidecar {
                path: path.to_path_buf(),
                message: format!("`tracking`: {message}"),
            });
        }
        if let Some([x0, y0, x1, y1]) = t.roi_px
            && (x1 <= x0 || y1 <= y0)
        {
            return Err(bad(
                path,
                "tracking.roi_px",
                "[x0, y0, x1, y1] with x1 > x0 and y1 > y0, pixels",
            ));
        }
        if t.n_markers.is_some_and(|n| !(2..=256).contains(&n)) {
            return Err(bad(path, "tracking.n_markers", "2 to 256 markers"));
        }
        if let Some(r) = t.search_radius_px
            && !positive(r)
        {
            return Err(bad(
                path,
                "tracking.search_radius_px",
                "a positive distance in pixels",
            ));
        }
        if !(3..=200).contains(&t.background_frames) {
            return Err(bad(path, "tracking.background_frames", "3 to 200 frames"));
        }
        Ok(())
    }
}

impl Calibration {
    /// The scale: a positive `metres_per_unit`, or a ruler (two distinct points and a
    /// positive distance), not both.
    fn check_scale(&self, path: &Path) -> Result<(), IngestError> {
        let c = self;
        if let Some(scale) = c.metres_per_unit
            && !positive(scale)
        {
            return Err(bad(
                path,
                "calibration.metres_per_unit",
                "a positive scale in metres per unit",
            ));
        }
        match (c.scale_points_px, c.scale_distance_m) {
            (None, None) => {}
            (Some([[x1, y1], [x2, y2]]), Some(d)) => {
                if ![x1, y1, x2, y2].iter().all(|v| v.is_finite()) || (x1, y1) == (x2, y2) {
                    return Err(bad(
                        path,
                        "calibration.scale_points_px",
                        "two distinct points [[x1, y1], [x2, y2]] in pixels",
                    ));
                }
                if !positive(d) {
                    return Err(bad(
                        path,
                        "calibration.scale_distance_m",
                        "a positive distance in metres",
                    ));
                }
                if c.metres_per_unit.is_some() {
                    return Err(bad(
                        path,
                        "calibration.scale_points_px",
                        "either a ruler scale or `metres_per_unit`, not both",
                    ));
                }
            }
            _ => {
                return Err(bad(
                    path,
                    "calibration.scale_points_px / scale_distance_m",
                    "both (two ruler points in pixels and their distance in metres) or neither",
                ));
            }
        }
        Ok(())
    }

    /// The axes: `y_sign` 1 or -1, a finite origin.
    fn check_axes(&self, path: &Path) -> Result<(), IngestError> {
        let c = self;
        if c.y_sign != 1.0 && c.y_sign != -1.0 {
            return Err(bad(path, "calibration.y_sign", "1 or -1"));
        }
        if !c.origin_x.is_finite() || !c.origin_y.is_finite() {
            return Err(bad(
                path,
                "calibration.origin_x / origin_y",
                "finite numbers",
            ));
        }
        Ok(())
    }
}

/// A finite number above zero.
fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

/// A sidecar error on `field`: `` `field`: expected <expected> ``.
fn bad(path: &Path, field: &str, expected: &str) -> IngestError {
    IngestError::Sidecar {
        path: path.to_path_buf(),
        message: format!("`{field}`: expected {expected}"),
    }
}

impl TrialMeta {
    /// Merges sidecar layers, outermost first (e.g. `archive.toml` files from the archive
    /// root down, then the trial's own sidecar): a key in a later layer overrides the same
    /// key of an earlier one, tables merge key by key. Each layer must be valid on its own
    /// (unknown keys are an error naming that file); the merge is validated as a whole.
    pub fn from_layers(layers: &[(PathBuf, String)]) -> Result<Self, IngestError> {
        let mut merged = toml::Table::new();
        for (path, text) in layers {
            Self::from_toml_str(text, path).or_else(|e| match e {
                // A layer may leave cross-field checks to the merge (e.g. only n_waves set).
                IngestError::Sidecar { ref message, .. } if message.starts_with('`') => {
                    Ok(Self::default())
                }
                other => Err(other),
            })?;
            let table: toml::Table = toml::from_str(text).map_err(|err| IngestError::Sidecar {
                path: path.clone(),
                message: err.to_string(),
            })?;
            merge_tables(&mut merged, table);
        }
        let last = layers
            .last()
            .map_or_else(|| PathBuf::from("<defaults>"), |(p, _)| p.clone());
        let meta: TrialMeta =
            toml::Value::Table(merged)
                .try_into()
                .map_err(|err: toml::de::Error| IngestError::Sidecar {
                    path: last.clone(),
                    message: err.to_string(),
                })?;
        meta.validate(&last)?;
        Ok(meta)
    }
}

fn merge_tables(into: &mut toml::Table, from: toml::Table) {
    for (key, value) in from {
        match (into.get_mut(&key), value) {
            (Some(toml::Value::Table(existing)), toml::Value::Table(incoming)) => {
                merge_tables(existing, incoming)
            }
            (_, value) => {
                into.insert(key, value);
            }
        }
    }
}
