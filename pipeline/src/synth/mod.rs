//! Synthetic trials from a known ground truth: the continuum travelling-wave body of ch. 3
//! driven by the cam and mesh kinematics of ch. 6, with slip, strain loss, clipping, noise
//! and dropouts. Used for fixtures and tests.

use std::f64::consts::TAU;

use peristalsis_ingest::TrialMeta;
use peristalsis_models::analytic::StrainWave;
use peristalsis_models::controller::noise::SplitMix64;
use peristalsis_models::{cam, mesh};
use serde::Serialize;

use crate::trial::derive::geometry_from_meta;

pub mod export;
pub mod gait;
pub mod video;

/// Ground truth of a synthetic trial.
#[derive(Debug, Clone, Serialize)]
pub struct SynthTruth {
    /// Strain efficiency.
    pub q_strain: f64,
    /// Slip.
    pub q_slip: f64,
    /// Clipping plane (None: no clipping).
    pub eps_floor: Option<f64>,
    /// Cam angle of the head at t = 0, rad.
    pub cam_phase_rad: f64,
    /// Cam frequency, Hz.
    pub cam_frequency_hz: f64,
    /// Tracking noise (1 sigma) on x and y, m.
    pub noise_sigma_m: f64,
    /// Lag-one autocorrelation of the tracking noise (0: white).
    pub noise_ar1: f64,
    /// Frame rate, Hz.
    pub frame_rate_hz: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Random seed.
    pub seed: u64,
    /// Mean speed of the model, m/s.
    pub mean_speed_mps: f64,
}

/// Settings of one synthetic trial.
#[derive(Debug, Clone)]
pub struct SynthSpec {
    /// Geometry and calibration (its robot section is the truth's geometry).
    pub meta: TrialMeta,
    /// `Q_strain`.
    pub q_strain: f64,
    /// `Q_slip`.
    pub q_slip: f64,
    /// Clipping plane.
    pub eps_floor: Option<f64>,
    /// Head cam angle at t = 0, rad.
    pub cam_phase_rad: f64,
    /// Noise sigma, m (the marginal one when autocorrelated).
    pub noise_sigma_m: f64,
    /// Lag-one autocorrelation `rho` of the noise, in [0, 1): per marker and axis
    /// `n_t = rho n_{t-1} + sqrt(1 - rho^2) sigma w_t`, started stationary, so every sample
    /// keeps the marginal sigma (a tracker that follows a blob drifts, it does not jump).
    pub noise_ar1: f64,
    /// Frame rate, Hz.
    pub frame_rate_hz: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Number of dropout runs (random marker, random start).
    pub dropouts: usize,
    /// Length of each dropout, frames.
    pub dropout_frames: usize,
    /// Number of markers (default: one per actuator).
    pub n_markers: usize,
    /// Head x at t = 0, m.
    pub start_x_m: f64,
    /// Seed.
    pub seed: u64,
}

/// Marker positions in metres, `[marker][frame]`, NaN in dropouts.
#[derive(Debug, Clone)]
pub struct SynthTrial {
    /// Marker names head first.
    pub markers: Vec<String>,
    /// Frame times, s.
    pub time_s: Vec<f64>,
    /// x, m.
    pub x_m: Vec<Vec<f64>>,
    /// y, m.
    pub y_m: Vec<Vec<f64>>,
    /// The truth.
    pub truth: Truth,
    /// Actuator commands and power (stance/swing trials, for MCAP output).
    pub signals: Option<gait::SynthSignals>,
}

/// The ground truth of a synthetic trial: of the continuum model, or of a stance/swing gait.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum Truth {
    /// [`generate`]: the continuum model of ch. 3.
    Model(SynthTruth),
    /// [`gait::generate_stance_swing`]: a stance/swing gait.
    Gait(Box<gait::GaitTruth>),
}

impl Truth {
    /// Frame rate, Hz.
    pub fn frame_rate_hz(&self) -> f64 {
        match self {
            Self::Model(t) => t.frame_rate_hz,
            Self::Gait(t) => t.frame_rate_hz,
        }
    }
}

/// SplitMix64 (the controller noise's seed expander) with Box-Muller normals: small,
/// seeded, reproducible across platforms.
#[derive(Debug, Clone)]
pub struct Rng(SplitMix64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(SplitMix64::new(seed ^ 0x9E37_79B9_7F4A_7C15))
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
    }
}

/// Generates the marker tracks. Marker k sits at actuator k (material coordinate
/// `k * rest_length / n_actuators`). Positions follow the continuum model: the segment
/// between two markers holds the integral of the clipped, `Q_strain`-scaled strain wave, and
/// every point moves at `V_wave Q_strain (eps_c - Q_slip)` (eq. 3-10). Feet lift by the hoop's
/// change in radius, `c / (2 pi)` (eq. 6-1). Tracking noise and dropouts as
/// [`add_tracking_noise`] and [`add_dropouts`].
pub fn generate(spec: &SynthSpec) -> SynthTrial {
    let r = &spec.meta.robot;
    let frequency_hz = r.motor_rpm / 60.0;
    let geometry = geometry_from_meta(&spec.meta, frequency_hz);
    let wave = StrainWave::new(&geometry, spec.eps_floor);
    let lambda_per_rad = geometry.wavelength_m() / TAU;
    let v_wave = geometry.wave_speed_mps();
    let spacing = geometry.actuator_spacing_m();
    let time_s = frame_times_s(spec.duration_s, spec.frame_rate_hz);
    let theta0 = spec.cam_phase_rad;
    let e0 = wave.integral(theta0);
    let mut x_m = Vec::with_capacity(spec.n_markers);
    let mut y_m = Vec::with_capacity(spec.n_markers);
    for k in 0..spec.n_markers {
        let phase = geometry.actuator_phase_rad(k);
        let mut xs = Vec::with_capacity(time_s.len());
        let mut ys = Vec::with_capacity(time_s.len());
        for &t in &time_s {
            let psi = theta0 + TAU * frequency_hz * t - phase;
            let x = spec.start_x_m - k as f64 * spacing
                + spec.q_strain
                    * (lambda_per_rad * (wave.integral(psi) - e0) - v_wave * spec.q_slip * t);
            // The hoop follows the strain actually reached: invert eq. 6-7 for the clipped,
            // Q-scaled strain to get the contraction, and lift the foot by the radius change.
            let strain = spec.q_strain * wave.strain(psi);
            let c = mesh::hoop_contraction_m(
                strain,
                geometry.circumference_m,
                geometry.braid_start_angle_rad,
            )
            .unwrap_or_else(|| {
                cam::cable_displacement_m(psi, geometry.cam_radius_m, geometry.crank_arm_m)
            });
            xs.push(x);
            ys.push(c / TAU);
        }
        x_m.push(xs);
        y_m.push(ys);
    }
    let mut rng = Rng::new(spec.seed);
    add_tracking_noise(
        &mut x_m,
        &mut y_m,
        spec.noise_sigma_m,
        spec.noise_ar1,
        &mut rng,
    );
    add_dropouts(
        &mut x_m,
        &mut y_m,
        spec.dropouts,
        spec.dropout_frames,
        &mut rng,
    );
    let markers = marker_names(spec.n_markers);
    let mean_speed_mps = v_wave * spec.q_strain * (wave.mean() - spec.q_slip);
    SynthTrial {
        markers,
        time_s,
        x_m,
        y_m,
        truth: Truth::Model(SynthTruth {
            q_strain: spec.q_strain,
            q_slip: spec.q_slip,
            eps_floor: spec.eps_floor,
            cam_phase_rad: theta0,
            cam_frequency_hz: frequency_hz,
            noise_sigma_m: spec.noise_sigma_m,
            noise_ar1: spec.noise_ar1,
            frame_rate_hz: spec.frame_rate_hz,
            duration_s: spec.duration_s,
            seed: spec.seed,
            mean_speed_mps,
        }),
        signals: None,
    }
}

/// Marker names head first: `P1`, `P2`, ...
pub fn marker_names(n: usize) -> Vec<String> {
    (1..=n).map(|k| format!("P{k}")).collect()
}

/// Frame times `0, 1 / rate, ...` up to `duration_s`, s.
pub fn frame_times_s(duration_s: f64, frame_rate_hz: f64) -> Vec<f64> {
    let n_frames = (duration_s * frame_rate_hz).round() as usize + 1;
    (0..n_frames).map(|i| i as f64 / frame_rate_hz).collect()
}

/// Adds tracking noise to every position and height: per marker and axis
/// `n_t = rho n_{t-1} + sqrt(1 - rho^2) sigma w_t` (AR(1), started stationary), drawn marker
/// by marker, frame by frame, x before y (the order the committed fixtures were made in).
pub fn add_tracking_noise(
    x_m: &mut [Vec<f64>],
    y_m: &mut [Vec<f64>],
    sigma_m: f64,
    rho: f64,
    rng: &mut Rng,
) {
    let innovation = (1.0 - rho * rho).max(0.0).sqrt();
    let ar1 = |state: &mut Option<f64>, w: f64| {
        let n = state.map_or(w, |prev| rho * prev + innovation * w);
        *state = Some(n);
        n
    };
    for (xs, ys) in x_m.iter_mut().zip(y_m.iter_mut()) {
        // Draws in the same order as white noise, so rho = 0 writes the same trial.
        let (mut noise_x, mut noise_y) = (None::<f64>, None::<f64>);
        for (x, y) in xs.iter_mut().zip(ys.iter_mut()) {
            let nx = ar1(&mut noise_x, rng.normal());
            let ny = ar1(&mut noise_y, rng.normal());
            *x += sigma_m * nx;
            *y += sigma_m * ny;
        }
    }
}

/// Cuts `dropouts` runs of `dropout_frames` missing samples (NaN) into random markers at
/// random starts (never the first frame).
pub fn add_dropouts(
    x_m: &mut [Vec<f64>],
    y_m: &mut [Vec<f64>],
    dropouts: usize,
    dropout_frames: usize,
    rng: &mut Rng,
) {
    let n_markers = x_m.len();
    let n_frames = x_m.first().map_or(0, Vec::len);
    for _ in 0..dropouts {
        if n_markers == 0 || n_frames <= dropout_frames + 2 {
            break;
        }
        let m = (rng.next_u64() % n_markers as u64) as usize;
        let start = 1 + (rng.next_u64() % (n_frames - dropout_frames - 1) as u64) as usize;
        for f in start..start + dropout_frames {
            x_m[m][f] = f64::NAN;
            y_m[m][f] = f64::NAN;
        }
    }
}
