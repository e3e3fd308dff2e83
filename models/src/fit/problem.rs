//! The fit's input: the model variants, the marker series and the fit problem.

use crate::geometry::RobotGeometry;

/// The model variants the thesis compares (Fig. 32, 33, 36).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Variant {
    /// `Q_slip` only (`Q_strain = 1`).
    Slip,
    /// `Q_strain` only (`Q_slip = 0`).
    Strain,
    /// Both factors.
    Both,
    /// Both factors plus the strain clipping plane.
    BothClip,
}

impl Variant {
    /// All position-fit variants in the thesis order.
    pub const ALL: [Variant; 4] = [
        Variant::Slip,
        Variant::Strain,
        Variant::Both,
        Variant::BothClip,
    ];

    /// Stable name used in `fit.json` and recordings.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Slip => "slip",
            Variant::Strain => "strain",
            Variant::Both => "both",
            Variant::BothClip => "both_clip",
        }
    }

    /// Parses a stable name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|v| v.name() == name)
    }

    /// Whether the variant fits `Q_strain`.
    pub(super) fn fits_strain(self) -> bool {
        !matches!(self, Variant::Slip)
    }

    /// Whether the variant fits `Q_slip`.
    pub(super) fn fits_slip(self) -> bool {
        !matches!(self, Variant::Strain)
    }

    /// Whether the variant fits the clipping plane.
    pub(super) fn fits_floor(self) -> bool {
        matches!(self, Variant::BothClip)
    }
}

/// Positions of one marker to fit.
#[derive(Debug, Clone, Copy)]
pub struct MarkerSeries<'a> {
    /// Phase lag of the marker's actuator behind the head, rad.
    pub phase_rad: f64,
    /// Position along the direction of travel per sample, m; NaN excludes a sample.
    pub x_m: &'a [f64],
    /// Measured velocity per sample, m/s (NaN where unknown); used for the velocity RMSE.
    pub velocity_mps: &'a [f64],
}

/// One fit problem: a robot, the sample times and the marker series.
#[derive(Debug, Clone)]
pub struct FitProblem<'a> {
    /// Geometry of the robot (wavelength, strain wave, phases).
    pub geometry: RobotGeometry,
    /// Sample times, s.
    pub time_s: &'a [f64],
    /// Markers to fit jointly (one marker for a head-only fit).
    pub markers: Vec<MarkerSeries<'a>>,
    /// Cam frequency to start from, Hz (from the data's spectrum or the sidecar rpm).
    pub cam_frequency_hz: f64,
}
