//! Parameters of the appendix controller, with the appendix's defaults and its two presets.
//! Field names are the appendix's in snake case (`WeeLong` -> `wee_long`); every field is
//! dimensionless (element lengths in units of the 150-element array, time in steps).

use serde::{Deserialize, Serialize};

use super::ControllerError;
use super::schedule::{BlendProfile, TubeSchedule, WieSchedule};

/// All parameters of one controller run. `Default` is the closed-loop preset (the appendix
/// as printed, `ClosedLoop = 1`). Load a TOML config over a preset with serde; unknown keys
/// are rejected. Call [`ControllerParams::validate`] (the engine does) before use.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerParams {
    /// `WormLength`: populations (elements) along the body, tail (1) to head (n).
    pub worm_length: usize,
    /// `Circumcision`: head populations that do not map to muscle elements.
    pub circumcision: usize,
    /// `alpha`: common scale of all weights inside the sigmoid.
    pub alpha: f64,
    /// `WeeLong`: self-excitation of `ELong`.
    pub wee_long: f64,
    /// `WeeHoop`: self-excitation of `EHoop`.
    pub wee_hoop: f64,
    /// `WeLML`: weight of the stretch-receptor input (eq. 8-3, `w_2`).
    pub we_lml: f64,
    /// `LMLOffset`: midpoint of the stretch receptor.
    pub lml_offset: f64,
    /// `RestLength`: element rest length `L` of eq. 8-4 (element units).
    pub rest_length: f64,
    /// `Wei`: excitatory drive of the inhibitory layers.
    pub wei: f64,
    /// `WieCross` (printed `WicCross`): cross inhibition between the hoop and long layers.
    pub wie_cross: f64,
    /// `Wii`: self-inhibition of the inhibitory layers.
    pub wii: f64,
    /// `WieLeft`: weight of the `IhatLeft`-shifted inhibition (toward the tail, element 1).
    pub wie_left: f64,
    /// `WieRight`: weight of the `IhatRight`-shifted inhibition (toward the head).
    pub wie_right: f64,
    /// `SenseStrength`: gain of the sensory share `(1 - G)`.
    pub sense_strength: f64,
    /// `CPGStrength`: gain of the network share.
    pub cpg_strength: f64,
    /// `DecStart` (1-based element): start of the decrement loop; beyond `worm_length` the
    /// decrement is off (`G = 1`, open loop).
    pub dec_start: usize,
    /// `DecCenter`: fraction of the length where the decrement bottoms out.
    pub dec_center: f64,
    /// `DecMin`: minimum CPG share.
    pub dec_min: f64,
    /// `DecMax`: maximum CPG share.
    pub dec_max: f64,
    /// `OffsetLeft`: shift of `IhatLeft` (elements).
    pub offset_left: f64,
    /// `OffsetRight`: shift of `IhatRight` (elements).
    pub offset_right: f64,
    /// `OffsetCenter`: shift of `IhatCenter` (elements).
    pub offset_center: f64,
    /// `ExcitatoryRadius`: kernel radius; every kernel has `2r + 1` taps.
    pub excitatory_radius: usize,
    /// `Espread`: spread of `Ehat`.
    pub espread: f64,
    /// `Ispread`: spread of the `Ihat` kernels (`6 Espread`).
    pub ispread: f64,
    /// `EspreadLarge`: spread of `EhatLarge`.
    pub espread_large: f64,
    /// `MaxOutput`: upper clip.
    pub max_output: f64,
    /// `MinOutput`: lower clip.
    pub min_output: f64,
    /// `tau`: extra time constant of the `/ti/tau` layers.
    pub tau: f64,
    /// `te`: time constant of `EHoop`.
    pub te: f64,
    /// `ti`: time constant of the layers divided by `ti` and `tau`.
    pub ti: f64,
    /// `dt`: Euler step; the loop variable is `t = 1, 1 + dt, ...`.
    pub dt: f64,
    /// `ne`: noise amplitude of the excitatory layers per `sqrt(dt)`.
    pub ne: f64,
    /// `ni`: noise amplitude of the inhibitory layers per `sqrt(dt)`.
    pub ni: f64,
    /// `LRSpread` (printed `LRspread`): width of the soft end boundary.
    pub lr_spread: usize,
    /// `KinRes`: size of the kinematic look-up table per axis.
    pub kin_res: usize,
    /// Spring constant `A` of `LengthSolver2` (0.65).
    pub spring_constant: f64,
    /// Floor of the element length where the constraint is on (`max(KinLookup, 0.49)`).
    pub min_length: f64,
    /// `SoftEndBoundaryCondition`.
    pub soft_end_boundary: bool,
    /// `Clipped`.
    pub clipped: bool,
    /// Initial `ELong` and `EHoop`.
    pub init_e: f64,
    /// Initial inhibitory layers.
    pub init_i: f64,
    /// Initial `LML`.
    pub init_lml: f64,
    /// Initial `HML`.
    pub init_hml: f64,
    /// `[G]` blending of network and sensory input (eq. 8-3, Fig. 40).
    pub blend: BlendProfile,
    /// `WieLeft`/`WieRight` over time (Fig. 38).
    pub wie_schedule: WieSchedule,
    /// Where the length floor applies (Fig. 41 tube).
    pub tube: TubeSchedule,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self::closed_loop()
    }
}

/// The two presets of the appendix (`ClosedLoop = 1` or `0`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// `WieLeft = 3`, `WieRight = 8`, `DecStart = 1130` (no decrement: pure network).
    OpenLoop,
    /// `WieLeft = 1.5`, `WieRight = 8`, `DecStart = 25`.
    ClosedLoop,
}

impl Preset {
    /// Stable name (`open-loop`, `closed-loop`).
    pub fn name(self) -> &'static str {
        match self {
            Preset::OpenLoop => "open-loop",
            Preset::ClosedLoop => "closed-loop",
        }
    }

    /// Parses a [`Preset::name`].
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "open-loop" => Some(Preset::OpenLoop),
            "closed-loop" => Some(Preset::ClosedLoop),
            _ => None,
        }
    }

    /// The preset's parameters.
    pub fn params(self) -> ControllerParams {
        match self {
            Preset::OpenLoop => ControllerParams::open_loop(),
            Preset::ClosedLoop => ControllerParams::closed_loop(),
        }
    }
}

impl ControllerParams {
    /// The appendix with `ClosedLoop = 1` (all switches as printed: noise, soft ends,
    /// clipping, static model, decrement, `SoilModel = 1`, `WieTestCycle = 0`).
    pub fn closed_loop() -> Self {
        ControllerParams {
            worm_length: 150,
            circumcision: 18,
            alpha: 0.22,
            wee_long: 13.0,
            wee_hoop: 12.0,
            we_lml: 9.0,
            lml_offset: 0.5,
            rest_length: 0.5,
            wei: 7.0,
            wie_cross: 10.0,
            wii: 3.0,
            wie_left: 1.5,
            wie_right: 8.0,
            sense_strength: 2.0,
            cpg_strength: 1.5,
            dec_start: 25,
            dec_center: 0.7,
            dec_min: 0.32,
            dec_max: 1.0,
            offset_left: -13.0,
            offset_right: 13.0,
            offset_center: 0.0,
            excitatory_radius: 32,
            espread: 30.0,
            ispread: 180.0,
            espread_large: 90.0,
            max_output: 1.0,
            min_output: -0.1,
            tau: 1.5,
            te: 1.0,
            ti: 1.0,
            dt: 1.0,
            ne: 0.09,
            ni: 0.09,
            lr_spread: 25,
            kin_res: 30,
            spring_constant: 0.65,
            min_length: 0.49,
            soft_end_boundary: true,
            clipped: true,
            init_e: 0.0,
            init_i: 1.0,
            init_lml: 0.9,
            init_hml: 0.0,
            blend: BlendProfile::Decrement,
            wie_schedule: WieSchedule::Constant,
            tube: TubeSchedule::Everywhere,
        }
    }

    /// The appendix with `ClosedLoop = 0`: `WieLeft = 3`, `WieRight = 8`, `DecStart = 1130`.
    pub fn open_loop() -> Self {
        ControllerParams {
            wie_left: 3.0,
            wie_right: 8.0,
            dec_start: 1130,
            ..Self::closed_loop()
        }
    }

    /// Checks every parameter; names the first one out of range.
    pub fn validate(&self) -> Result<(), ControllerError> {
        self.validate_sizes()?;
        self.validate_finite()?;
        self.validate_signs()?;
        self.validate_ranges()?;
        self.blend.validate(self.worm_length)?;
        self.wie_schedule.validate()?;
        self.tube.validate(self.worm_length)?;
        Ok(())
    }

    /// The sizes: body length, kernel radius, circumcision, soft-end spread, look-up
    /// resolution and the first decrement element.
    fn validate_sizes(&self) -> Result<(), ControllerError> {
        let r = self.excitatory_radius;
        if self.worm_length < 2 * r + 2 || self.worm_length > 100_000 {
            return bad(
                "worm_length",
                self.worm_length as f64,
                "2 * excitatory_radius + 2 ..= 100000",
            );
        }
        if r == 0 || r > 1000 {
            return bad("excitatory_radius", r as f64, "1 ..= 1000");
        }
        if self.circumcision >= self.worm_length.saturating_sub(2) {
            return bad(
                "circumcision",
                self.circumcision as f64,
                "less than worm_length - 2",
            );
        }
        if self.lr_spread == 0 || 2 * self.lr_spread > self.worm_length {
            return bad("lr_spread", self.lr_spread as f64, "1 ..= worm_length / 2");
        }
        if self.kin_res < 2 || self.kin_res > 10_000 {
            return bad("kin_res", self.kin_res as f64, "2 ..= 10000");
        }
        if self.dec_start == 0 {
            return bad("dec_start", 0.0, ">= 1 (1-based element)");
        }
        Ok(())
    }

    /// Every real parameter is a finite number.
    fn validate_finite(&self) -> Result<(), ControllerError> {
        let finite: [(&'static str, f64); 35] = [
            ("alpha", self.alpha),
            ("wee_long", self.wee_long),
            ("wee_hoop", self.wee_hoop),
            ("we_lml", self.we_lml),
            ("lml_offset", self.lml_offset),
            ("rest_length", self.rest_length),
            ("wei", self.wei),
            ("wie_cross", self.wie_cross),
            ("wii", self.wii),
            ("wie_left", self.wie_left),
            ("wie_right", self.wie_right),
            ("sense_strength", self.sense_strength),
            ("cpg_strength", self.cpg_strength),
            ("dec_center", self.dec_center),
            ("dec_min", self.dec_min),
            ("dec_max", self.dec_max),
            ("offset_left", self.offset_left),
            ("offset_right", self.offset_right),
            ("offset_center", self.offset_center),
            ("espread", self.espread),
            ("ispread", self.ispread),
            ("espread_large", self.espread_large),
            ("max_output", self.max_output),
            ("min_output", self.min_output),
            ("tau", self.tau),
            ("te", self.te),
            ("ti", self.ti),
            ("dt", self.dt),
            ("ne", self.ne),
            ("ni", self.ni),
            ("spring_constant", self.spring_constant),
            ("min_length", self.min_length),
            ("init_e", self.init_e),
            ("init_i", self.init_i),
            ("init_lml", self.init_lml),
        ];
        for (name, v) in finite {
            if !v.is_finite() {
                return bad(name, v, "a finite number");
            }
        }
        if !self.init_hml.is_finite() {
            return bad("init_hml", self.init_hml, "a finite number");
        }
        Ok(())
    }

    /// The spreads, time constants, time step and spring constant are positive, the noise
    /// amplitudes not negative.
    fn validate_signs(&self) -> Result<(), ControllerError> {
        for (name, v) in [
            ("espread", self.espread),
            ("ispread", self.ispread),
            ("espread_large", self.espread_large),
            ("tau", self.tau),
            ("te", self.te),
            ("ti", self.ti),
            ("dt", self.dt),
            ("spring_constant", self.spring_constant),
        ] {
            if v <= 0.0 {
                return bad(name, v, "> 0");
            }
        }
        if self.ne < 0.0 {
            return bad("ne", self.ne, ">= 0");
        }
        if self.ni < 0.0 {
            return bad("ni", self.ni, ">= 0");
        }
        Ok(())
    }

    /// The ranges: output clip, decrement profile, rest and minimum length, and the kernel
    /// offsets within the kernel radius.
    fn validate_ranges(&self) -> Result<(), ControllerError> {
        let r = self.excitatory_radius;
        if self.min_output >= self.max_output {
            return bad("min_output", self.min_output, "< max_output");
        }
        if self.dec_min > self.dec_max {
            return bad("dec_min", self.dec_min, "<= dec_max");
        }
        if self.dec_center <= 0.0 {
            return bad("dec_center", self.dec_center, "> 0");
        }
        // The bracket [0.01, 2L - 0.06] must be non-empty and inside the mesh's reach
        // ((x + L) < sqrt(1 + a^2) L, i.e. L > 0.03 for a^2 = 8).
        if !(0.04..=100.0).contains(&self.rest_length) {
            return bad("rest_length", self.rest_length, "0.04 ..= 100");
        }
        if self.min_length < 0.0 || self.min_length > 2.0 * self.rest_length {
            return bad("min_length", self.min_length, "0 ..= 2 * rest_length");
        }
        // MATLAB sqrt of a negative LML^2 term would turn HML complex.
        if self.max_output > 1.0 {
            return bad(
                "max_output",
                self.max_output,
                "<= 1 (LML clip keeps HML real)",
            );
        }
        for (name, v) in [
            ("offset_left", self.offset_left),
            ("offset_right", self.offset_right),
            ("offset_center", self.offset_center),
        ] {
            if v.abs() > r as f64 {
                return bad(name, v, "|offset| <= excitatory_radius");
            }
        }
        Ok(())
    }
}

/// The error naming parameter `name`, its `value` and what was `expected`.
fn bad(name: &'static str, value: f64, expected: &'static str) -> Result<(), ControllerError> {
    Err(ControllerError::InvalidParameter {
        name,
        value,
        expected,
    })
}
