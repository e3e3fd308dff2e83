//! Derive stage: from canonical tracks to segment strain, marker velocity, ground contact,
//! cycle frequency, phase lags and the speed measures of eq. 2-1 and 2-2.

use peristalsis_ingest::{Tracks, TrialMeta};
use peristalsis_models::RobotGeometry;
use peristalsis_models::analytic::StrainWave;
use peristalsis_models::signal::{self, UniformSeries};
use serde::Serialize;

/// Fastest mean speed accepted as real, m/s: 60 m/min, about 180 body lengths per minute
/// of the Table 1 robot (0.33 m), far beyond what a peristaltic robot can do.
pub const MAX_PLAUSIBLE_SPEED_MPS: f64 = 1.0;

/// Settings of the derive stage. Defaults are documented in the README.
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

/// Why the derive stage cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum DeriveError {
    /// Too little usable data.
    #[error("{0}")]
    Insufficient(String),
}

/// Relative difference between the data's rest-length estimate and the rest length used
/// above which a warning is raised.
pub const REST_LENGTH_TOLERANCE: f64 = 0.10;

/// The design rest length of each segment: the actuator spacing `rest_length_m /
/// n_actuators` times the actuators between its two markers (`marker_actuators`, else one).
fn design_rest_lengths(meta: &TrialMeta, n_markers: usize) -> Vec<f64> {
    let spacing = meta.robot.rest_length_m / meta.robot.n_actuators as f64;
    let actuators: Vec<usize> = match &meta.marker_actuators {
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
fn rest_length_check(used: &[f64], estimated: &[f64], quantile: f64) -> Option<String> {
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

/// Robot geometry for the models from the sidecar, at cam frequency `cam_frequency_hz`.
pub fn geometry_from_meta(meta: &TrialMeta, cam_frequency_hz: f64) -> RobotGeometry {
    let r = &meta.robot;
    RobotGeometry {
        rest_length_m: r.rest_length_m,
        n_actuators: r.n_actuators,
        n_waves: r.n_waves,
        circumference_m: std::f64::consts::PI * r.outer_diameter_m,
        braid_start_angle_rad: r.braid_start_angle_deg.to_radians(),
        cam_radius_m: r.cam_radius_m,
        crank_arm_m: r.crank_arm_m,
        cam_frequency_hz,
    }
}

/// Runs the derive stage.
pub fn derive(
    tracks: &Tracks,
    meta: &TrialMeta,
    options: &DeriveOptions,
) -> Result<Derived, DeriveError> {
    let n_frames = tracks.n_frames();
    let n_markers = tracks.n_markers();
    if n_markers < 3 {
        return Err(DeriveError::Insufficient(format!(
            "{n_markers} markers; at least 3 are needed"
        )));
    }
    if n_frames < 10 {
        return Err(DeriveError::Insufficient(format!(
            "{n_frames} frames; at least 10 are needed"
        )));
    }
    let time_s = tracks.time_s.clone();
    let duration_s = time_s[n_frames - 1] - time_s[0];
    let dt_s = duration_s / (n_frames - 1) as f64;
    let mut warnings = Vec::new();

    // Gaps: interpolate short ones, report the rest.
    let max_gap = (options.max_gap_s / dt_s).round().max(0.0) as usize;
    let to_nan = |v: &Vec<Option<f64>>| {
        v.iter()
            .map(|x| x.unwrap_or(f64::NAN))
            .collect::<Vec<f64>>()
    };
    let mut x_m: Vec<Vec<f64>> = tracks.x_m.iter().map(to_nan).collect();
    let mut y_m: Vec<Vec<f64>> = tracks.y_m.iter().map(to_nan).collect();
    let mut gaps = Vec::with_capacity(n_markers);
    for m in 0..n_markers {
        // A sample is missing if either coordinate is.
        for f in 0..n_frames {
            if x_m[m][f].is_nan() || y_m[m][f].is_nan() {
                x_m[m][f] = f64::NAN;
                y_m[m][f] = f64::NAN;
            }
        }
        let interpolated = signal::fill_short_gaps(&mut x_m[m], &time_s, max_gap);
        signal::fill_short_gaps(&mut y_m[m], &time_s, max_gap);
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
                options.max_gap_s,
                excluded_samples
            ));
        }
        if excluded_samples == n_frames {
            return Err(DeriveError::Insufficient(format!(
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

    // Segments along the direction of travel (axial length; heights do not enter).
    let n_segments = n_markers - 1;
    let segment_length_m: Vec<Vec<f64>> = (0..n_segments)
        .map(|s| (0..n_frames).map(|f| x_m[s][f] - x_m[s + 1][f]).collect())
        .collect();
    let mut estimated_rest_length_m = Vec::with_capacity(n_segments);
    for (s, lengths) in segment_length_m.iter().enumerate() {
        match signal::quantile(lengths, options.rest_length_quantile) {
            Some(q) if q > 0.0 => estimated_rest_length_m.push(q),
            _ => {
                return Err(DeriveError::Insufficient(format!(
                    "segment {s} (`{}` to `{}`) has no positive length: are the markers in head-to-tail order?",
                    tracks.markers[s],
                    tracks.markers[s + 1]
                )));
            }
        }
    }
    let (segment_rest_length_m, rest_length_source) = match meta.robot.segment_rest_length_m {
        Some(len) => (vec![len; n_segments], RestLengthSource::Sidecar),
        None => (
            design_rest_lengths(meta, n_markers),
            RestLengthSource::Design,
        ),
    };
    if let Some(warning) = rest_length_check(
        &segment_rest_length_m,
        &estimated_rest_length_m,
        options.rest_length_quantile,
    ) {
        warnings.push(warning);
    }
    let segment_strain: Vec<Vec<f64>> = segment_length_m
        .iter()
        .zip(&segment_rest_length_m)
        .map(|(len, rest)| len.iter().map(|l| (l - rest) / rest).collect())
        .collect();
    let marker_strain: Vec<Vec<f64>> = (0..n_markers)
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
        .collect();

    // Velocities.
    let mut window = (options.savgol_window_s / dt_s).round() as usize;
    window = window.max(5);
    if window % 2 == 0 {
        window += 1;
    }
    let marker_velocity_mps: Vec<Vec<f64>> = x_m
        .iter()
        .map(|x| signal::savgol_derivative(x, &time_s, window))
        .collect();

    // Ground contact: within tolerance of the lowest marker of the frame.
    let mut contact = vec![vec![false; n_frames]; n_markers];
    for f in 0..n_frames {
        let lowest = (0..n_markers)
            .map(|m| y_m[m][f])
            .filter(|y| y.is_finite())
            .fold(f64::INFINITY, f64::min);
        if lowest.is_finite() {
            for m in 0..n_markers {
                contact[m][f] = y_m[m][f] <= lowest + options.contact_tolerance_m;
            }
        }
    }
    let contact_fraction = contact
        .iter()
        .map(|c| c.iter().filter(|&&b| b).count() as f64 / n_frames as f64)
        .collect();

    // Cycle frequency from the strain spectrum.
    let sidecar_frequency_hz = meta.robot.motor_rpm / 60.0;
    let spectral_dt = (1.0 / (8.0 * sidecar_frequency_hz.max(0.5)))
        .max(dt_s)
        .min(0.1)
        .max(dt_s);
    // Four segments spread along the body carry the cycle as well as all of them do.
    let mut picks: Vec<usize> = (0..4).map(|k| k * (n_segments - 1) / 3).collect();
    picks.dedup();
    let series: Vec<UniformSeries> = picks
        .iter()
        .filter_map(|&s| UniformSeries::resample(&segment_strain[s], &time_s, spectral_dt))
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
                    meta.robot.motor_rpm,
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
                "no clear cycle in the strain spectrum; the sidecar's {:.1} rpm is used",
                meta.robot.motor_rpm
            ));
            (sidecar_frequency_hz, None)
        }
    };
    if duration_s * frequency_hz < 2.0 {
        warnings.push(format!(
            "only {:.1} cycles recorded; fits need several",
            duration_s * frequency_hz
        ));
    }
    let cycle = CycleEstimate {
        frequency_hz,
        spectral_frequency_hz: confident.map(|e| e.frequency_hz),
        peak_to_median: estimate.map_or(0.0, |e| e.peak_to_median),
        sidecar_frequency_hz,
        relative_mismatch,
    };

    // Phase lag between segments.
    let phases: Vec<f64> = segment_strain
        .iter()
        .map(|s| {
            UniformSeries::resample(s, &time_s, spectral_dt)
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
    let mean_phase_lag_rad = signal::finite_mean(&lags);

    // Speed: least-squares slope of each marker's x(t), averaged over markers.
    let mut slopes = Vec::new();
    for x in &x_m {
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
    let mean_speed_mps = signal::finite_mean(&slopes);
    // A speed no worm robot reaches is damaged input the glitch screening did not catch
    // (e.g. a constant offset in one marker's track); reporting it would be a lie.
    if !(mean_speed_mps.abs() <= MAX_PLAUSIBLE_SPEED_MPS) {
        return Err(DeriveError::Insufficient(format!(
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
    let spans: Vec<f64> = (0..n_frames)
        .map(|f| x_m[0][f] - x_m[n_markers - 1][f])
        .collect();
    let body_length_m = signal::finite_mean(&spans);
    let geometry = geometry_from_meta(meta, frequency_hz);
    let predicted_stride_m = geometry.wavelength_m() * StrainWave::new(&geometry, None).mean();
    let cycle_time_s = 1.0 / frequency_hz;
    let stride_length_m = mean_speed_mps * cycle_time_s;
    let speed = SpeedSummary {
        mean_speed_mps,
        mean_speed_m_per_min: mean_speed_mps * 60.0,
        body_length_m,
        body_lengths_per_min: mean_speed_mps * 60.0 / body_length_m,
        cycle_time_s,
        stride_length_m,
        predicted_stride_m,
        efficiency: stride_length_m / predicted_stride_m,
    };
    let (mut backward, mut valid) = (0usize, 0usize);
    for v in marker_velocity_mps.iter().flatten() {
        if v.is_finite() {
            valid += 1;
            if *v < 0.0 {
                backward += 1;
            }
        }
    }
    let slip_fraction = if valid > 0 {
        backward as f64 / valid as f64
    } else {
        f64::NAN
    };
    Ok(Derived {
        time_s,
        frame: tracks.frame.clone(),
        markers: tracks.markers.clone(),
        x_m,
        y_m,
        gaps,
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
