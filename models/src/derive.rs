//! Derive stage: from calibrated marker tracks to segment strain (eq. 3-1), marker velocity,
//! ground contact, cycle frequency, phase lags and the speed measures of eq. 2-1 and 2-2.
//!
//! [`derive`] runs the steps in order, each a function named after what it does:
//! [`fill_gaps`] -> [`segment_lengths`] -> [`choose_rest_lengths`] (and
//! [`rest_length_check`] against the data's own estimate) -> [`segment_strains`] ->
//! [`marker_strains`] -> [`marker_velocities`] -> [`ground_contact`] -> [`estimate_cycle`] ->
//! [`segment_phases`] -> [`speed_summary`] -> [`slip_fraction`].
//!
//! The input is plain data ([`MarkerTracks`], [`RobotDesign`]): the pipeline fills it from
//! the ingested tracks and the trial sidecar.

use serde::Serialize;

use crate::RobotGeometry;
use crate::analytic::StrainWave;
use crate::error::ModelError;
use crate::signal::{self, UniformSeries};

/// Calibrated marker tracks, head first. Series are `[marker][frame]`, `None` in gaps.
#[derive(Debug, Clone, Copy)]
pub struct MarkerTracks<'a> {
    /// Frame times, s.
    pub time_s: &'a [f64],
    /// Frame numbers.
    pub frame: &'a [u32],
    /// Marker names, head first.
    pub markers: &'a [String],
    /// Positions along the direction of travel, m.
    pub x_m: &'a [Vec<Option<f64>>],
    /// Heights, m.
    pub y_m: &'a [Vec<Option<f64>>],
}

/// What the derive stage needs to know of the robot (the trial sidecar's `[robot]` table).
#[derive(Debug, Clone, PartialEq)]
pub struct RobotDesign {
    /// Geometry at the sidecar's motor speed (`cam_frequency_hz = motor_rpm / 60`).
    pub geometry: RobotGeometry,
    /// The sidecar's motor speed, rpm (quoted in warnings as written).
    pub motor_rpm: f64,
    /// `robot.segment_rest_length_m`: one rest length for every segment, if given.
    pub segment_rest_length_m: Option<f64>,
    /// `marker_actuators`: the actuator under each marker, if given.
    pub marker_actuators: Option<Vec<usize>>,
}

/// Fastest mean speed accepted as real, m/s: 60 m/min, about 180 body lengths per minute
/// of the Table 1 robot (0.33 m), far beyond what a peristaltic robot can do.
pub const MAX_PLAUSIBLE_SPEED_MPS: f64 = 1.0;

/// Settings of the derive stage. Defaults and why: docs/science/derive.md.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeriveOptions {
    /// Savitzky-Golay window for velocities, s (rounded to an odd number of samples, at
    /// least 5). Quadratic fit: 0.1 s keeps 0.9 Hz motion within 2 % while averaging noise.
    pub savgol_window_s: f64,
    /// Interior gaps up to this duration are interpolated linearly, s; longer gaps exclude
    /// the marker's samples and are reported.
    pub max_gap_s: f64,
    /// A marker is in ground contact when its height is within this distance of the lowest
    /// marker of the frame, m.
    pub contact_tolerance_m: f64,
    /// Quantile of a segment's observed length reported as the data's rest-length estimate,
    /// a check beside the rest length used.
    pub rest_length_quantile: f64,
    /// Relative difference between the data's cycle frequency and the sidecar's rpm above
    /// which a warning is raised.
    pub rpm_tolerance: f64,
    /// Use the sidecar's rpm as the cycle frequency even when the strain spectrum has a
    /// clear peak (the peak is still estimated and reported). For generated trials, whose
    /// rpm is exact: a simulation analyzed over one or two cycles has too short a spectrum.
    pub trust_sidecar_rpm: bool,
}

impl Default for DeriveOptions {
    fn default() -> Self {
        Self {
            savgol_window_s: 0.1,
            max_gap_s: 0.1,
            contact_tolerance_m: 0.005,
            rest_length_quantile: 0.05,
            rpm_tolerance: 0.05,
            trust_sidecar_rpm: false,
        }
    }
}

/// Where the segment rest length came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RestLengthSource {
    /// `robot.segment_rest_length_m` of the sidecar.
    Sidecar,
    /// The design spacing: `robot.rest_length_m / robot.n_actuators` per actuator between
    /// the segment's markers. The wave speed (eq. 3-5) uses the same design wavelength, so
    /// strain and wave speed share one undeformed length (eq. 3-1, 3-5).
    Design,
}

/// How the cycle frequency was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CycleEstimate {
    /// Frequency used downstream, Hz.
    pub frequency_hz: f64,
    /// Frequency of the strain spectrum's peak, Hz (None if the data has no clear peak).
    pub spectral_frequency_hz: Option<f64>,
    /// Peak power over the median power of the scanned band.
    pub peak_to_median: f64,
    /// The sidecar's `motor_rpm / 60`, Hz.
    pub sidecar_frequency_hz: f64,
    /// `spectral / sidecar - 1`.
    pub relative_mismatch: Option<f64>,
}

/// Gaps of one marker.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GapReport {
    /// Marker name.
    pub marker: String,
    /// Samples filled by interpolation.
    pub interpolated_samples: usize,
    /// Gaps left in place (too long, or at an end): `(start_s, end_s)` of each.
    pub excluded_s: Vec<(f64, f64)>,
    /// Samples excluded.
    pub excluded_samples: usize,
}

/// Speed, stride and efficiency (eq. 2-1, 2-2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpeedSummary {
    /// Mean forward speed (least-squares slope of every marker's position), m/s.
    pub mean_speed_mps: f64,
    /// The same in m/min.
    pub mean_speed_m_per_min: f64,
    /// Mean distance from head to tail marker, m.
    pub body_length_m: f64,
    /// Speed in body lengths per minute.
    pub body_lengths_per_min: f64,
    /// Cycle time, s (1 / cycle frequency).
    pub cycle_time_s: f64,
    /// Observed stride: distance per cycle, m (eq. 2-1).
    pub stride_length_m: f64,
    /// Stride of the lossless analytical model, m.
    pub predicted_stride_m: f64,
    /// Observed over predicted stride (eq. 2-2).
    pub efficiency: f64,
}

/// Everything the derive stage computes. Series are `[item][frame]`, NaN in gaps.
#[derive(Debug, Clone)]
pub struct Derived {
    /// Frame times, s.
    pub time_s: Vec<f64>,
    /// Frame numbers.
    pub frame: Vec<u32>,
    /// Marker names head first.
    pub markers: Vec<String>,
    /// Gap-filled positions, m.
    pub x_m: Vec<Vec<f64>>,
    /// Gap-filled heights, m.
    pub y_m: Vec<Vec<f64>>,
    /// Gaps per marker.
    pub gaps: Vec<GapReport>,
    /// Length of segment i (marker i to i+1) along x, m.
    pub segment_length_m: Vec<Vec<f64>>,
    /// Rest length per segment, m.
    pub segment_rest_length_m: Vec<f64>,
    /// Where the rest length came from.
    pub rest_length_source: RestLengthSource,
    /// The data's own estimate per segment: the `rest_length_quantile` of its observed
    /// length, m. A check beside the rest length used, never used for strain itself.
    pub estimated_rest_length_m: Vec<f64>,
    /// Engineering strain per segment (eq. 3-1).
    pub segment_strain: Vec<Vec<f64>>,
    /// Local strain at each marker: mean of its adjacent segments.
    pub marker_strain: Vec<Vec<f64>>,
    /// Smoothed x velocity per marker, m/s.
    pub marker_velocity_mps: Vec<Vec<f64>>,
    /// Ground contact per marker.
    pub contact: Vec<Vec<bool>>,
    /// Share of frames each marker is in contact.
    pub contact_fraction: Vec<f64>,
    /// Cycle frequency.
    pub cycle: CycleEstimate,
    /// Phase of each segment's strain relative to segment 0 at the cycle frequency, rad
    /// (negative = lags the head).
    pub segment_phase_rad: Vec<f64>,
    /// Mean phase lag between consecutive segments, rad (thesis design: 2 pi n_waves / n).
    pub mean_phase_lag_rad: f64,
    /// Speeds.
    pub speed: SpeedSummary,
    /// Share of marker samples with backward velocity.
    pub slip_fraction: f64,
    /// Savitzky-Golay window used, samples.
    pub savgol_window_samples: usize,
    /// Warnings for the summary.
    pub warnings: Vec<String>,
}

impl Derived {
    /// Head position, m.
    pub fn head_x_m(&self) -> &[f64] {
        &self.x_m[0]
    }

    /// Head velocity, m/s.
    pub fn head_velocity_mps(&self) -> &[f64] {
        &self.marker_velocity_mps[0]
    }

    /// Number of frames.
    pub fn n_frames(&self) -> usize {
        self.time_s.len()
    }
}

/// Relative difference between the data's rest-length estimate and the rest length used
/// above which a warning is raised.
pub const REST_LENGTH_TOLERANCE: f64 = 0.10;

/// The sample spacing of a trial: duration over frames - 1, s.
fn mean_step_s(time_s: &[f64]) -> f64 {
    let n = time_s.len();
    (time_s[n - 1] - time_s[0]) / (n - 1) as f64
}

/// Runs the derive stage: every step below, in order.
pub fn derive(
    tracks: &MarkerTracks<'_>,
    robot: &RobotDesign,
    options: &DeriveOptions,
) -> Result<Derived, ModelError> {
    check_size(tracks)?;
    let time_s = tracks.time_s.to_vec();
    let n_frames = time_s.len();
    let duration_s = time_s[n_frames - 1] - time_s[0];
    let dt_s = mean_step_s(&time_s);
    let mut warnings = Vec::new();

    let filled = fill_gaps(tracks, options.max_gap_s, dt_s, &mut warnings)?;
    let segment_length_m = segment_lengths(&filled.x_m);
    let estimated_rest_length_m = estimate_rest_lengths(
        &segment_length_m,
        tracks.markers,
        options.rest_length_quantile,
    )?;
    let (segment_rest_length_m, rest_length_source) =
        choose_rest_lengths(robot, tracks.markers.len());
    warnings.extend(rest_length_check(
        &segment_rest_length_m,
        &estimated_rest_length_m,
        options.rest_length_quantile,
    ));
    let segment_strain = segment_strains(&segment_length_m, &segment_rest_length_m);
    let marker_strain = marker_strains(&segment_strain, tracks.markers.len(), n_frames);
    let window = savgol_window(options.savgol_window_s, dt_s);
    let marker_velocity_mps = marker_velocities(&filled.x_m, &time_s, window);
    let contact = ground_contact(&filled.y_m, options.contact_tolerance_m);
    let contact_fraction = contact_fractions(&contact);
    let spectral_dt = spectral_step_s(robot.motor_rpm / 60.0, dt_s);
    let cycle = estimate_cycle(
        &segment_strain,
        &time_s,
        spectral_dt,
        robot.motor_rpm,
        options,
        &mut warnings,
    );
    if duration_s * cycle.frequency_hz < 2.0 {
        warnings.push(format!(
            "only {:.1} cycles recorded; fits need several",
            duration_s * cycle.frequency_hz
        ));
    }
    let (segment_phase_rad, mean_phase_lag_rad) =
        segment_phases(&segment_strain, &time_s, spectral_dt, cycle.frequency_hz);
    let speed = speed_summary(
        &filled.x_m,
        &time_s,
        robot,
        cycle.frequency_hz,
        &mut warnings,
    )?;
    let slip_fraction = slip_fraction(&marker_velocity_mps);
    Ok(Derived {
        time_s,
        frame: tracks.frame.to_vec(),
        markers: tracks.markers.to_vec(),
        x_m: filled.x_m,
        y_m: filled.y_m,
        gaps: filled.gaps,
        segment_length_m,
        segment_rest_length_m,
        rest_length_source,
        estimated_rest_length_m,
        segment_strain,
        marker_strain,
        marker_velocity_mps,
        contact,
        contact_fraction,
        cycle,
        segment_phase_rad,
        mean_phase_lag_rad,
        speed,
        slip_fraction,
        savgol_window_samples: window,
        warnings,
    })
}

/// At least 3 markers (two segments) and 10 frames.
fn check_size(tracks: &MarkerTracks<'_>) -> Result<(), ModelError> {
    let n_markers = tracks.markers.len();
    let n_frames = tracks.time_s.len();
    if n_markers < 3 {
        return Err(ModelError::Tracks(format!(
            "{n_markers} markers; at least 3 are needed"
        )));
    }
    if n_frames < 10 {
        return Err(ModelError::Tracks(format!(
            "{n_frames} frames; at least 10 are needed"
        )));
    }
    Ok(())
}

/// Positions and heights with their short gaps filled, NaN in the gaps left.
#[derive(Debug)]
pub struct FilledTracks {
    /// Positions, m.
    pub x_m: Vec<Vec<f64>>,
    /// Heights, m.
    pub y_m: Vec<Vec<f64>>,
    /// What was filled and left, per marker.
    pub gaps: Vec<GapReport>,
}

/// Interpolates interior gaps up to `max_gap_s` linearly and reports the rest (a warning
/// per marker with gaps left). A sample is missing if either coordinate is. A marker
/// without a single valid sample is an error.
pub fn fill_gaps(
    tracks: &MarkerTracks<'_>,
    max_gap_s: f64,
    dt_s: f64,
    warnings: &mut Vec<String>,
) -> Result<FilledTracks, ModelError> {
    let time_s = tracks.time_s;
    let n_frames = time_s.len();
    let n_markers = tracks.markers.len();
    let max_gap = (max_gap_s / dt_s).round().max(0.0) as usize;
    let to_nan = |v: &Vec<Option<f64>>| {
        v.iter()
            .map(|x| x.unwrap_or(f64::NAN))
            .collect::<Vec<f64>>()
    };
    let mut x_m: Vec<Vec<f64>> = tracks.x_m.iter().map(to_nan).collect();
    let mut y_m: Vec<Vec<f64>> = tracks.y_m.iter().map(to_nan).collect();
    let mut gaps = Vec::with_capacity(n_markers);
    for m in 0..n_markers {
        for f in 0..n_frames {
            if x_m[m][f].is_nan() || y_m[m][f].is_nan() {
                x_m[m][f] = f64::NAN;
                y_m[m][f] = f64::NAN;
            }
        }
        let interpolated = signal::fill_short_gaps(&mut x_m[m], time_s, max_gap);
        signal::fill_short_gaps(&mut y_m[m], time_s, max_gap);
        let left = signal::gaps(&x_m[m]);
        let excluded_samples = left.iter().map(|g| g.len).sum();
        let excluded_s = left
            .iter()
            .map(|g| {
                (
                    time_s[g.start],
                    time_s[(g.start + g.len - 1).min(n_frames - 1)],
                )
            })
            .collect::<Vec<_>>();
        if !left.is_empty() {
            warnings.push(format!(
                "marker `{}`: {} gap(s) longer than {:.3} s or at an end excluded ({} samples)",
                tracks.markers[m],
                left.len(),
                max_gap_s,
                excluded_samples
            ));
        }
        if excluded_samples == n_frames {
            return Err(ModelError::Tracks(format!(
                "marker `{}` has no valid sample",
                tracks.markers[m]
            )));
        }
        gaps.push(GapReport {
            marker: tracks.markers[m].clone(),
            interpolated_samples: interpolated,
            excluded_s,
            excluded_samples,
        });
    }
    Ok(FilledTracks { x_m, y_m, gaps })
}

/// Length of segment i (marker i to i+1) along the direction of travel per frame, m
/// (axial length; heights do not enter).
pub fn segment_lengths(x_m: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n_frames = x_m.first().map_or(0, Vec::len);
    (0..x_m.len().saturating_sub(1))
        .map(|s| (0..n_frames).map(|f| x_m[s][f] - x_m[s + 1][f]).collect())
        .collect()
}

/// The data's rest-length estimate per segment: the `quantile` of its observed length. A
/// segment without a positive length means the markers are not in head-to-tail order.
pub fn estimate_rest_lengths(
    segment_length_m: &[Vec<f64>],
    markers: &[String],
    quantile: f64,
) -> Result<Vec<f64>, ModelError> {
    let mut estimated = Vec::with_capacity(segment_length_m.len());
    for (s, lengths) in segment_length_m.iter().enumerate() {
        match signal::quantile(lengths, quantile) {
            Some(q) if q > 0.0 => estimated.push(q),
            _ => {
                return Err(ModelError::Tracks(format!(
                    "segment {s} (`{}` to `{}`) has no positive length: are the markers in head-to-tail order?",
                    markers[s],
                    markers[s + 1]
                )));
            }
        }
    }
    Ok(estimated)
}

/// The rest length strain is measured against (eq. 3-1): the sidecar's
/// `robot.segment_rest_length_m` when given, else the design spacing
/// ([`design_rest_lengths`]).
pub fn choose_rest_lengths(robot: &RobotDesign, n_markers: usize) -> (Vec<f64>, RestLengthSource) {
    match robot.segment_rest_length_m {
        Some(len) => (
            vec![len; n_markers.saturating_sub(1)],
            RestLengthSource::Sidecar,
        ),
        None => (
            design_rest_lengths(robot, n_markers),
            RestLengthSource::Design,
        ),
    }
}

/// The design rest length of each segment: the actuator spacing `rest_length_m /
/// n_actuators` times the actuators between its two markers (`marker_actuators`, else one).
pub fn design_rest_lengths(robot: &RobotDesign, n_markers: usize) -> Vec<f64> {
    let g = &robot.geometry;
    let spacing = g.rest_length_m / g.n_actuators as f64;
    let actuators: Vec<usize> = match &robot.marker_actuators {
        Some(list) if list.len() == n_markers => list.clone(),
        _ => (0..n_markers).collect(),
    };
    actuators
        .windows(2)
        .map(|w| (w[1].saturating_sub(w[0])).max(1) as f64 * spacing)
        .collect()
}

/// A warning when the data's low-percentile segment length differs from the rest length
/// in use by more than [`REST_LENGTH_TOLERANCE`] (median over segments). A segment that
/// never returns to its rest length (a strain floor: the ch. 10.2 mesh returns to about
/// 45 degrees, not its 30 degree start angle) makes the estimate too long.
pub fn rest_length_check(used: &[f64], estimated: &[f64], quantile: f64) -> Option<String> {
    let mut ratios: Vec<f64> = used
        .iter()
        .zip(estimated)
        .map(|(u, e)| e / u - 1.0)
        .filter(|r| r.is_finite())
        .collect();
    ratios.sort_by(f64::total_cmp);
    let median = *ratios.get(ratios.len() / 2)?;
    (median.abs() > REST_LENGTH_TOLERANCE).then(|| {
        format!(
            "the segments' {:.0}th-percentile length differs from the rest length used by {:+.0} % \
             (median over segments){}; strain and wave speed keep the rest length used, \
             set `robot.segment_rest_length_m` if it is wrong",
            quantile * 100.0,
            median * 100.0,
            if median > 0.0 {
                ": the segments never return to their rest length, a strain floor is the likely cause"
            } else {
                ""
            }
        )
    })
}

/// Engineering strain per segment and frame, `(l - l0) / l0` (eq. 3-1).
pub fn segment_strains(segment_length_m: &[Vec<f64>], rest_length_m: &[f64]) -> Vec<Vec<f64>> {
    segment_length_m
        .iter()
        .zip(rest_length_m)
        .map(|(len, rest)| len.iter().map(|l| (l - rest) / rest).collect())
        .collect()
}

/// Local strain at each marker: the mean of its adjacent segments (one at either end).
pub fn marker_strains(
    segment_strain: &[Vec<f64>],
    n_markers: usize,
    n_frames: usize,
) -> Vec<Vec<f64>> {
    let n_segments = segment_strain.len();
    (0..n_markers)
        .map(|m| {
            (0..n_frames)
                .map(
                    |f| match (m.checked_sub(1), (m < n_segments).then_some(m)) {
                        (Some(a), Some(b)) => 0.5 * (segment_strain[a][f] + segment_strain[b][f]),
                        (Some(a), None) => segment_strain[a][f],
                        (None, Some(b)) => segment_strain[b][f],
                        (None, None) => f64::NAN,
                    },
                )
                .collect()
        })
        .collect()
}

/// The Savitzky-Golay window in samples: `window_s` rounded, odd, at least 5.
pub fn savgol_window(window_s: f64, dt_s: f64) -> usize {
    let mut window = (window_s / dt_s).round() as usize;
    window = window.max(5);
    if window % 2 == 0 {
        window += 1;
    }
    window
}

/// Smoothed x velocity of each marker (Savitzky-Golay derivative), m/s.
pub fn marker_velocities(x_m: &[Vec<f64>], time_s: &[f64], window: usize) -> Vec<Vec<f64>> {
    x_m.iter()
        .map(|x| signal::savgol_derivative(x, time_s, window))
        .collect()
}

/// Ground contact per marker and frame: within `tolerance_m` of the lowest marker of the
/// frame.
pub fn ground_contact(y_m: &[Vec<f64>], tolerance_m: f64) -> Vec<Vec<bool>> {
    let n_markers = y_m.len();
    let n_frames = y_m.first().map_or(0, Vec::len);
    let mut contact = vec![vec![false; n_frames]; n_markers];
    for f in 0..n_frames {
        let lowest = (0..n_markers)
            .map(|m| y_m[m][f])
            .filter(|y| y.is_finite())
            .fold(f64::INFINITY, f64::min);
        if lowest.is_finite() {
            for m in 0..n_markers {
                contact[m][f] = y_m[m][f] <= lowest + tolerance_m;
            }
        }
    }
    contact
}

/// Share of frames each marker is in contact.
pub fn contact_fractions(contact: &[Vec<bool>]) -> Vec<f64> {
    contact
        .iter()
        .map(|c| c.iter().filter(|&&b| b).count() as f64 / c.len() as f64)
        .collect()
}

/// The resampling step of the strain spectrum, s: eight samples per cycle at the sidecar's
/// frequency (at least 0.5 Hz), within the data's own step and 0.1 s.
fn spectral_step_s(sidecar_frequency_hz: f64, dt_s: f64) -> f64 {
    (1.0 / (8.0 * sidecar_frequency_hz.max(0.5)))
        .max(dt_s)
        .min(0.1)
        .max(dt_s)
}

/// The cycle frequency: the strain spectrum's peak when it is clear (peak over median
/// above 20), else the sidecar's `motor_rpm / 60`; a warning when the two differ by more
/// than `rpm_tolerance` or when there is no clear peak.
pub fn estimate_cycle(
    segment_strain: &[Vec<f64>],
    time_s: &[f64],
    spectral_dt: f64,
    motor_rpm: f64,
    options: &DeriveOptions,
    warnings: &mut Vec<String>,
) -> CycleEstimate {
    let sidecar_frequency_hz = motor_rpm / 60.0;
    let duration_s = time_s[time_s.len() - 1] - time_s[0];
    let n_segments = segment_strain.len();
    // Four segments spread along the body carry the cycle as well as all of them do.
    let mut picks: Vec<usize> = (0..4).map(|k| k * (n_segments - 1) / 3).collect();
    picks.dedup();
    let series: Vec<UniformSeries> = picks
        .iter()
        .filter_map(|&s| UniformSeries::resample(&segment_strain[s], time_s, spectral_dt))
        .collect();
    let nyquist = 0.5 / spectral_dt;
    let f_lo = (1.5 / duration_s).max(0.02);
    let estimate = signal::dominant_frequency(&series, f_lo, 0.9 * nyquist);
    let confident = estimate.filter(|e| e.peak_to_median > 20.0);
    let (frequency_hz, relative_mismatch) = match confident {
        Some(e) => {
            let mismatch = e.frequency_hz / sidecar_frequency_hz - 1.0;
            if mismatch.abs() > options.rpm_tolerance {
                warnings.push(format!(
                    "rpm mismatch: the data cycles at {:.3} Hz ({:.1} rpm), the sidecar says {:.1} rpm; the {} frequency is used",
                    e.frequency_hz,
                    e.frequency_hz * 60.0,
                    motor_rpm,
                    if options.trust_sidecar_rpm { "sidecar's" } else { "data's" }
                ));
            }
            let used = if options.trust_sidecar_rpm {
                sidecar_frequency_hz
            } else {
                e.frequency_hz
            };
            (used, Some(mismatch))
        }
        None => {
            warnings.push(format!(
                "no clear cycle in the strain spectrum; the sidecar's {motor_rpm:.1} rpm is used"
            ));
            (sidecar_frequency_hz, None)
        }
    };
    CycleEstimate {
        frequency_hz,
        spectral_frequency_hz: confident.map(|e| e.frequency_hz),
        peak_to_median: estimate.map_or(0.0, |e| e.peak_to_median),
        sidecar_frequency_hz,
        relative_mismatch,
    }
}

/// Phase of each segment's strain relative to segment 0 at `frequency_hz`, rad (negative
/// lags the head), and the mean lag between consecutive segments.
pub fn segment_phases(
    segment_strain: &[Vec<f64>],
    time_s: &[f64],
    spectral_dt: f64,
    frequency_hz: f64,
) -> (Vec<f64>, f64) {
    let phases: Vec<f64> = segment_strain
        .iter()
        .map(|s| {
            UniformSeries::resample(s, time_s, spectral_dt)
                .map_or(f64::NAN, |u| signal::phase_at(&u, frequency_hz))
        })
        .collect();
    let segment_phase_rad: Vec<f64> = phases
        .iter()
        .map(|p| signal::wrap_angle(p - phases[0]))
        .collect();
    let lags: Vec<f64> = phases
        .windows(2)
        .map(|w| signal::wrap_angle(w[0] - w[1]))
        .filter(|l| l.is_finite())
        .collect();
    (segment_phase_rad, signal::finite_mean(&lags))
}

/// Mean forward speed: the least-squares slope of each marker's x(t) (markers with at
/// least 3 samples), averaged over markers, m/s.
pub fn mean_speed_mps(x_m: &[Vec<f64>], time_s: &[f64]) -> f64 {
    let mut slopes = Vec::new();
    for x in x_m {
        let pts: Vec<(f64, f64)> = time_s
            .iter()
            .zip(x)
            .filter(|(_, x)| x.is_finite())
            .map(|(t, x)| (*t, *x))
            .collect();
        if pts.len() < 3 {
            continue;
        }
        let n = pts.len() as f64;
        let mt = pts.iter().map(|p| p.0).sum::<f64>() / n;
        let mx = pts.iter().map(|p| p.1).sum::<f64>() / n;
        let num: f64 = pts.iter().map(|p| (p.0 - mt) * (p.1 - mx)).sum();
        let den: f64 = pts.iter().map(|p| (p.0 - mt).powi(2)).sum();
        if den > 0.0 {
            slopes.push(num / den);
        }
    }
    signal::finite_mean(&slopes)
}

/// Speed, body length, stride and efficiency (eq. 2-1, 2-2) at the cycle frequency. A mean
/// speed beyond [`MAX_PLAUSIBLE_SPEED_MPS`] is an error; a negative one a warning.
pub fn speed_summary(
    x_m: &[Vec<f64>],
    time_s: &[f64],
    robot: &RobotDesign,
    frequency_hz: f64,
    warnings: &mut Vec<String>,
) -> Result<SpeedSummary, ModelError> {
    let mean_speed_mps = mean_speed_mps(x_m, time_s);
    // A speed no worm robot reaches is damaged input the glitch screening did not catch
    // (e.g. a constant offset in one marker's track); reporting it would be a lie.
    if !(mean_speed_mps.abs() <= MAX_PLAUSIBLE_SPEED_MPS) {
        return Err(ModelError::Tracks(format!(
            "the mean forward speed comes out as {mean_speed_mps:.6e} m/s, beyond the \
             {MAX_PLAUSIBLE_SPEED_MPS} m/s any peristaltic robot reaches: check the tracks \
             (`peristalsis inspect` lists gaps and glitches) and the calibration"
        )));
    }
    if mean_speed_mps < 0.0 {
        warnings.push(
            "the robot moves backwards (negative mean speed): check calibration.x_sign".into(),
        );
    }
    let n_markers = x_m.len();
    let n_frames = time_s.len();
    let spans: Vec<f64> = (0..n_frames)
        .map(|f| x_m[0][f] - x_m[n_markers - 1][f])
        .collect();
    let body_length_m = signal::finite_mean(&spans);
    let geometry = RobotGeometry {
        cam_frequency_hz: frequency_hz,
        ..robot.geometry
    };
    let predicted_stride_m = geometry.wavelength_m() * StrainWave::new(&geometry, None).mean();
    let cycle_time_s = 1.0 / frequency_hz;
    let stride_length_m = mean_speed_mps * cycle_time_s;
    Ok(SpeedSummary {
        mean_speed_mps,
        mean_speed_m_per_min: mean_speed_mps * 60.0,
        body_length_m,
        body_lengths_per_min: mean_speed_mps * 60.0 / body_length_m,
        cycle_time_s,
        stride_length_m,
        predicted_stride_m,
        efficiency: stride_length_m / predicted_stride_m,
    })
}

/// Share of finite marker velocity samples that point backwards.
pub fn slip_fraction(marker_velocity_mps: &[Vec<f64>]) -> f64 {
    let (mut backward, mut valid) = (0usize, 0usize);
    for v in marker_velocity_mps.iter().flatten() {
        if v.is_finite() {
            valid += 1;
            if *v < 0.0 {
                backward += 1;
            }
        }
    }
    if valid > 0 {
        backward as f64 / valid as f64
    } else {
        f64::NAN
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn names(n: usize) -> Vec<String> {
        (1..=n).map(|i| format!("m{i}")).collect()
    }

    // Guards eq. 3-1 and the marker mean: segment strain (l - l0) / l0, a marker's strain
    // the mean of its neighbouring segments (one at either end). Hand values, exact.
    #[test]
    fn strain_of_segments_and_markers() {
        let x = vec![vec![0.30, 0.33], vec![0.20, 0.22], vec![0.10, 0.10]];
        let lengths = segment_lengths(&x);
        assert_eq!(lengths.len(), 2);
        assert!((lengths[0][0] - 0.10).abs() < 1e-12);
        assert!((lengths[1][1] - 0.12).abs() < 1e-12);
        let strain = segment_strains(&lengths, &[0.1, 0.1]);
        assert!((strain[0][1] - 0.1).abs() < 1e-12); // 0.11 / 0.1 - 1
        assert!((strain[1][1] - 0.2).abs() < 1e-12); // 0.12 / 0.1 - 1
        let local = marker_strains(&strain, 3, 2);
        assert!((local[0][1] - 0.1).abs() < 1e-12);
        assert!((local[1][1] - 0.15).abs() < 1e-12);
        assert!((local[2][1] - 0.2).abs() < 1e-12);
    }

    // Guards where the rest length is chosen: the sidecar's value wins, else the design
    // spacing times the actuators between two markers.
    #[test]
    fn rest_length_from_sidecar_or_design() {
        let mut robot = RobotDesign {
            geometry: RobotGeometry {
                rest_length_m: 0.33,
                n_actuators: 12,
                ..RobotGeometry::default()
            },
            motor_rpm: 54.0,
            segment_rest_length_m: None,
            marker_actuators: Some(vec![0, 2, 3]),
        };
        let (design, source) = choose_rest_lengths(&robot, 3);
        assert_eq!(source, RestLengthSource::Design);
        assert!((design[0] - 0.055).abs() < 1e-12); // two actuators of 27.5 mm
        assert!((design[1] - 0.0275).abs() < 1e-12);
        robot.segment_rest_length_m = Some(0.03);
        assert_eq!(
            choose_rest_lengths(&robot, 3),
            (vec![0.03, 0.03], RestLengthSource::Sidecar)
        );
    }

    // Guards the data's estimate check: a 20 % longer low percentile warns and names the
    // strain floor; 5 % does not.
    #[test]
    fn rest_length_check_warns_beyond_ten_percent() {
        let warning = rest_length_check(&[0.1, 0.1], &[0.12, 0.12], 0.05).unwrap();
        assert!(warning.contains("+20 %") && warning.contains("strain floor"));
        assert!(rest_length_check(&[0.1, 0.1], &[0.105, 0.105], 0.05).is_none());
    }

    // Guards the Savitzky-Golay window: rounded to samples, odd, never below 5.
    #[test]
    fn savgol_window_is_odd_and_at_least_five() {
        assert_eq!(savgol_window(0.1, 0.01), 11);
        assert_eq!(savgol_window(0.1, 0.0125), 9); // 8 samples -> 9
        assert_eq!(savgol_window(0.01, 0.01), 5);
    }

    // Guards ground contact: within the tolerance of the frame's lowest marker; a frame
    // without heights has no contact.
    #[test]
    fn contact_is_near_the_lowest_marker() {
        let y = vec![
            vec![0.0, f64::NAN],
            vec![0.004, f64::NAN],
            vec![0.02, f64::NAN],
        ];
        let c = ground_contact(&y, 0.005);
        assert_eq!(c[0], vec![true, false]);
        assert_eq!(c[1], vec![true, false]);
        assert_eq!(c[2], vec![false, false]);
        assert_eq!(contact_fractions(&c), vec![0.5, 0.5, 0.0]);
    }

    // Guards the speed: the least-squares slope of x(t), markers averaged, gaps skipped.
    #[test]
    fn mean_speed_is_the_slope_of_position() {
        let t: Vec<f64> = (0..10).map(|i| i as f64 * 0.1).collect();
        let a: Vec<f64> = t.iter().map(|t| 0.02 * t + 1.0).collect();
        let mut b: Vec<f64> = t.iter().map(|t| 0.04 * t).collect();
        b[3] = f64::NAN;
        assert!((mean_speed_mps(&[a, b], &t) - 0.03).abs() < 1e-12);
    }

    // Guards the slip share: backward samples over finite samples.
    #[test]
    fn slip_fraction_counts_backward_samples() {
        let v = vec![vec![0.1, -0.1, f64::NAN], vec![-0.2, 0.3, 0.0]];
        assert!((slip_fraction(&v) - 0.4).abs() < 1e-12);
        assert!(slip_fraction(&[vec![f64::NAN]]).is_nan());
    }

    // Guards gap filling: a one-sample gap is interpolated, a gap at the end is left and
    // reported, a marker without data is an error naming it.
    #[test]
    fn short_gaps_are_filled_long_ones_reported() {
        let t: Vec<f64> = (0..12).map(|i| i as f64 * 0.01).collect();
        let full: Vec<Option<f64>> = t.iter().map(|&t| Some(t)).collect();
        let mut gappy = full.clone();
        gappy[4] = None;
        gappy[11] = None;
        let markers = names(2);
        let x = vec![full.clone(), gappy];
        let y = vec![full.clone(), full.clone()];
        let tracks = MarkerTracks {
            time_s: &t,
            frame: &[],
            markers: &markers,
            x_m: &x,
            y_m: &y,
        };
        let mut warnings = Vec::new();
        let filled = fill_gaps(&tracks, 0.02, 0.01, &mut warnings).unwrap();
        assert!((filled.x_m[1][4] - 0.04).abs() < 1e-12);
        assert!(filled.x_m[1][11].is_nan());
        assert_eq!(filled.gaps[1].interpolated_samples, 1);
        assert_eq!(filled.gaps[1].excluded_samples, 1);
        assert_eq!(warnings.len(), 1);
        assert!(warnings[0].contains("`m2`"));
        let empty = vec![full, vec![None; 12]];
        let tracks = MarkerTracks {
            x_m: &empty,
            ..tracks
        };
        let err = fill_gaps(&tracks, 0.02, 0.01, &mut warnings).unwrap_err();
        assert_eq!(err.to_string(), "marker `m2` has no valid sample");
    }
}
