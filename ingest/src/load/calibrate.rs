//! From file units to metres: the scale per point, the calibrated columns with the
//! confidence cut-off, the direction of travel, head first, and the actuators.

use super::*;

/// Metres per file unit of each point: the calibration's scale when every point has the
/// same unit (or none), else each unit's own factor (the scale then applies to pixel and
/// unit-less points only, with a warning). Pixels or unit-less points without a scale are
/// an error that shows both ways to give one.
pub(super) fn point_scales(
    selected: &[&PointTrack],
    meta: &TrialMeta,
    source: &Path,
    sidecar: Option<&Path>,
    warnings: &mut Vec<String>,
) -> Result<Vec<f64>, IngestError> {
    let cal = &meta.calibration;
    let pixels: Vec<&str> = selected
        .iter()
        .filter(|p| p.unit == Some(Unit::Px) && cal.scale().is_none())
        .map(|p| p.name.as_str())
        .collect();
    if !pixels.is_empty() {
        return Err(IngestError::PixelsWithoutCalibration {
            path: source.to_path_buf(),
            sidecar: sidecar.map(Path::to_path_buf),
            points: join_names(pixels.iter().copied()),
        });
    }
    let unitless: Vec<&str> = selected
        .iter()
        .filter(|p| p.unit.is_none() && cal.scale().is_none())
        .map(|p| p.name.as_str())
        .collect();
    if let Some(first) = unitless.first() {
        return Err(IngestError::MissingUnit {
            path: source.to_path_buf(),
            sidecar: sidecar.map(Path::to_path_buf),
            example: (*first).to_owned(),
            points: join_names(unitless.iter().copied()),
        });
    }
    let uniform = selected.windows(2).all(|w| match w {
        [a, b] => a.unit == b.unit,
        _ => true,
    });
    if let Some(scale) = cal.scale()
        && !uniform
        && selected
            .iter()
            .any(|p| p.unit.is_some_and(|u| u != Unit::Px))
    {
        warnings.push(format!(
            "the points have different units, so `calibration.metres_per_unit = {scale}` \
                 applies only to pixel and unit-less points; mm/cm/m points use their own factor"
        ));
    }
    Ok(selected
        .iter()
        .map(|p| {
            let own = p.unit.and_then(Unit::metres_per_unit);
            match (own, cal.scale()) {
                (Some(own), Some(given)) => {
                    if uniform {
                        given
                    } else {
                        own
                    }
                }
                (Some(own), None) => own,
                (None, Some(given)) => given,
                // Excluded above (pixel/unit-less without calibration is an error).
                (None, None) => f64::NAN,
            }
        })
        .collect())
}

/// The calibrated columns of the selected points, in their file order.
pub(super) struct Calibrated {
    pub(super) x_m: Vec<Vec<Option<f64>>>,
    pub(super) y_m: Vec<Vec<Option<f64>>>,
    /// Scores as read, per point; empty unless the format has scores.
    pub(super) confidence: Vec<Vec<Option<f64>>>,
    pub(super) has_confidence: bool,
    /// Samples the cut-off turned into gaps, per point that lost any.
    pub(super) low_confidence: Vec<(String, usize)>,
}

impl Calibrated {
    /// The columns in `order` (head first).
    #[allow(clippy::type_complexity)]
    pub(super) fn reordered(
        &mut self,
        order: &[usize],
    ) -> (
        Vec<Vec<Option<f64>>>,
        Vec<Vec<Option<f64>>>,
        Vec<Vec<Option<f64>>>,
    ) {
        let mut x_sorted = Vec::with_capacity(order.len());
        let mut y_sorted = Vec::with_capacity(order.len());
        let mut confidence_sorted = Vec::with_capacity(self.confidence.len());
        for &i in order {
            x_sorted.push(self.x_m.get_mut(i).map(std::mem::take).unwrap_or_default());
            y_sorted.push(self.y_m.get_mut(i).map(std::mem::take).unwrap_or_default());
            if let Some(c) = self.confidence.get_mut(i) {
                confidence_sorted.push(std::mem::take(c));
            }
        }
        (x_sorted, y_sorted, confidence_sorted)
    }
}

/// Calibrates every point with x_sign = +1 (the sign is applied after detection): origin,
/// scale, and y flipped for image formats (y down) so that the canonical y points up.
/// Samples whose confidence is below the cut-off become gaps here, before screening and
/// derive see them (counted per point, with a warning).
pub(super) fn calibrate_columns(
    selected: &[&PointTrack],
    scales: &[f64],
    raw: &WinAnalyzeExport,
    meta: &TrialMeta,
    n: usize,
    warnings: &mut Vec<String>,
) -> Calibrated {
    let cal = &meta.calibration;
    let y_sign = if raw.dialect.format.y_down() {
        -cal.y_sign
    } else {
        cal.y_sign
    };
    let cut = meta.min_confidence();
    // Only formats with scores carry a confidence table (a WINanalyze trial would build
    // one column of nulls per marker for nothing).
    let has_confidence = selected.iter().any(|p| p.confidence.is_some());
    let mut x_m: Vec<Vec<Option<f64>>> = Vec::with_capacity(selected.len());
    let mut y_m: Vec<Vec<Option<f64>>> = Vec::with_capacity(selected.len());
    let mut confidence: Vec<Vec<Option<f64>>> = Vec::with_capacity(selected.len());
    let mut low_confidence: Vec<(String, usize)> = Vec::new();
    for (p, &scale) in selected.iter().zip(scales) {
        let score = |f: usize| {
            p.confidence
                .as_ref()
                .and_then(|c| c.get(f).copied().flatten())
        };
        let keep = |f: usize| score(f).is_none_or(|c| c >= cut);
        let column = |values: &[Option<f64>], origin: f64, sign: f64| -> Vec<Option<f64>> {
            (0..n)
                .map(|f| {
                    values
                        .get(f)
                        .copied()
                        .flatten()
                        .filter(|_| keep(f))
                        .map(|v| sign * (v - origin) * scale)
                })
                .collect()
        };
        let dropped = (0..n)
            .filter(|&f| !keep(f) && p.x.get(f).copied().flatten().is_some())
            .count();
        if dropped > 0 {
            low_confidence.push((p.name.clone(), dropped));
        }
        x_m.push(column(&p.x, cal.origin_x, 1.0));
        y_m.push(column(&p.y, cal.origin_y, y_sign));
        if has_confidence {
            confidence.push((0..n).map(score).collect());
        }
    }
    if !low_confidence.is_empty() {
        let total: usize = low_confidence.iter().map(|(_, k)| k).sum();
        warnings.push(format!(
            "{total} samples with a confidence below min_confidence = {cut} became gaps: {}",
            low_confidence
                .iter()
                .map(|(m, k)| format!("{m} {k}"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    Calibrated {
        x_m,
        y_m,
        confidence,
        has_confidence,
        low_confidence,
    }
}

/// The sign that makes +x the direction of travel: the sidecar's `x_sign`, or for `auto`
/// the sign of the markers' median net displacement (a flip is a warning).
pub(super) fn travel_sign(
    x_sign: AxisSign,
    x_m: &[Vec<Option<f64>>],
    warnings: &mut Vec<String>,
) -> f64 {
    match x_sign {
        AxisSign::Plus => 1.0,
        AxisSign::Minus => -1.0,
        AxisSign::Auto => {
            let mut net: Vec<f64> = x_m
                .iter()
                .filter_map(|xs| {
                    let first = xs.iter().flatten().next()?;
                    let last = xs.iter().rev().flatten().next()?;
                    Some(last - first)
                })
                .collect();
            match median(&mut net) {
                Some(m) if m < 0.0 => {
                    warnings.push(format!(
                        "x axis flipped: the median net x displacement of the markers is {m:.6} m, \
                         so export +x points against the direction of travel; set \
                         `calibration.x_sign = \"+1\"` in the sidecar to keep the export's axis"
                    ));
                    -1.0
                }
                _ => 1.0,
            }
        }
    }
}

/// The markers' head-to-tail order (indices into `selected`): the sidecar's list as given,
/// else mean x descending (head = largest x), markers without any x at the tail.
pub(super) fn head_to_tail(
    selected: &[&PointTrack],
    x_m: &[Vec<Option<f64>>],
    meta: &TrialMeta,
    warnings: &mut Vec<String>,
) -> Vec<usize> {
    let mut order: Vec<usize> = (0..selected.len()).collect();
    if meta.markers.is_some() {
        return order;
    }
    let means: Vec<Option<f64>> = x_m
        .iter()
        .map(|xs| mean(xs.iter().flatten().copied()))
        .collect();
    // Ties (no x value at all, or the same mean) go by name: the source order is not a
    // property of the trial (MCAP lists markers in order of first appearance), and the
    // same data must load to the same table whatever file it came from.
    let name = |i: usize| selected.get(i).map(|p| p.name.as_str());
    order.sort_by(|&a, &b| {
        let ma = means.get(a).copied().flatten();
        let mb = means.get(b).copied().flatten();
        match (ma, mb) {
            (Some(ma), Some(mb)) => mb.total_cmp(&ma),
            (Some(_), None) => std::cmp::Ordering::Less,
            (None, Some(_)) => std::cmp::Ordering::Greater,
            (None, None) => std::cmp::Ordering::Equal,
        }
        .then_with(|| name(a).cmp(&name(b)))
    });
    let empty: Vec<&str> = order
        .iter()
        .filter(|&&i| means.get(i).copied().flatten().is_none())
        .filter_map(|&i| selected.get(i).map(|p| p.name.as_str()))
        .collect();
    if !empty.is_empty() {
        warnings.push(format!(
            "markers without any x value were placed at the tail: {}",
            join_names(empty.iter().copied())
        ));
    }
    order
}

/// With untracked markers dropped and no `markers` list, the actuator under each remaining
/// marker from its place in the export's column order (a warning when the order does not
/// follow the columns).
pub(super) fn assign_actuators(
    meta: &mut TrialMeta,
    markers: &[String],
    column_order: &[String],
    untracked: &[String],
    warnings: &mut Vec<String>,
) {
    match body_slots(markers, column_order) {
        Some(slots) => {
            meta.marker_actuators = Some(match &meta.marker_actuators {
                Some(list) => slots.iter().filter_map(|&s| list.get(s).copied()).collect(),
                None => slots,
            });
        }
        None => warnings.push(format!(
            "the markers' head-to-tail order does not follow the export's column order, \
             so the actuators of the markers after the untracked {} are not known; list \
             `markers` (and `marker_actuators`) in the sidecar",
            join_names(untracked.iter().map(String::as_str))
        )),
    }
}

/// The image coordinates of a pixel export (every selected point in pixels), in the
/// markers' final order, with the gaps of the calibrated columns (cut-off, screening); `None`
/// for exports in other units.
pub(super) fn pixel_columns(
    selected: &[&PointTrack],
    order: &[usize],
    x_m: &[Vec<Option<f64>>],
    y_m: &[Vec<Option<f64>>],
) -> Option<PixelTracks> {
    if selected.is_empty() || selected.iter().any(|p| p.unit != Some(Unit::Px)) {
        return None;
    }
    let column = |raw: &[Option<f64>], calibrated: &[Option<f64>]| -> Vec<Option<f64>> {
        calibrated
            .iter()
            .enumerate()
            .map(|(f, c)| c.and(raw.get(f).copied().flatten()))
            .collect()
    };
    let mut pixels = PixelTracks::default();
    for (k, &i) in order.iter().enumerate() {
        let (p, xs, ys) = (selected.get(i)?, x_m.get(k)?, y_m.get(k)?);
        pixels.x_px.push(column(&p.x, xs));
        pixels.y_px.push(column(&p.y, ys));
    }
    Some(pixels)
}
