//! Which of the export's points, camera and individual become the trial's markers.

use super::*;

/// The points of the sidecar's `markers` list in its order (an unknown name is an error
/// listing the points present; the others are dropped with a warning), else every
/// candidate.
pub(super) fn select_markers<'a>(
    candidates: Vec<&'a PointTrack>,
    meta: &TrialMeta,
    source: &Path,
    sidecar: Option<&Path>,
    warnings: &mut Vec<String>,
) -> Result<Vec<&'a PointTrack>, IngestError> {
    let Some(list) = &meta.markers else {
        return Ok(candidates);
    };
    let mut chosen = Vec::with_capacity(list.len());
    for name in list {
        let point = candidates
            .iter()
            .copied()
            .find(|p| &p.name == name)
            .ok_or_else(|| IngestError::UnknownMarker {
                path: source.to_path_buf(),
                sidecar: sidecar
                    .map(Path::to_path_buf)
                    .unwrap_or_else(|| PathBuf::from("trial metadata")),
                marker: name.clone(),
                present: join_names(candidates.iter().map(|p| p.name.as_str())),
            })?;
        chosen.push(point);
    }
    let dropped: Vec<&str> = candidates
        .iter()
        .filter(|p| !list.contains(&p.name))
        .map(|p| p.name.as_str())
        .collect();
    if !dropped.is_empty() {
        warnings.push(format!(
            "points not in the sidecar's `markers` list were dropped: {}",
            join_names(dropped.iter().copied())
        ));
    }
    Ok(chosen)
}

/// At least 3 tracked markers (two segments); the never-tracked ones are named.
pub(super) fn require_markers(
    selected: &[&PointTrack],
    untracked: &[String],
    source: &Path,
    warnings: &mut Vec<String>,
) -> Result<(), IngestError> {
    if selected.len() < 3 {
        let mut names = join_names(selected.iter().map(|p| p.name.as_str()));
        if !untracked.is_empty() {
            names.push_str(&format!(
                "; never tracked, so dropped: {}",
                join_names(untracked.iter().map(String::as_str))
            ));
        }
        return Err(IngestError::TooFewMarkers {
            path: source.to_path_buf(),
            found: selected.len(),
            names,
        });
    }
    if !untracked.is_empty() {
        warnings.push(format!(
            "marker(s) never tracked (no frame with both X and Y) were dropped: {}; the \
             other markers keep their actuators",
            join_names(untracked.iter().map(String::as_str))
        ));
    }
    Ok(())
}

/// The points seen by one camera: for a DLTdv8 file (points digitised in several cameras),
/// those of the sidecar's `camera` (default 1, with a note naming the others); all points
/// otherwise.
pub(super) fn choose_camera<'a>(
    raw: &'a WinAnalyzeExport,
    meta: &TrialMeta,
    source: &Path,
    meta_source: Option<&Path>,
    warnings: &mut Vec<String>,
) -> Result<Vec<&'a PointTrack>, IngestError> {
    let mut cameras: Vec<u32> = raw.points.iter().filter_map(|p| p.camera).collect();
    cameras.sort_unstable();
    cameras.dedup();
    if cameras.is_empty() {
        if let Some(wanted) = meta.camera
            && wanted != 1
        {
            warnings.push(format!(
                "the sidecar names camera {wanted}, but the file has one view only"
            ));
        }
        return Ok(raw.points.iter().collect());
    }
    let wanted = meta.camera.unwrap_or(1);
    let listed = || {
        cameras
            .iter()
            .map(u32::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    };
    if !cameras.contains(&wanted) {
        return Err(IngestError::UnknownCamera {
            path: source.to_path_buf(),
            sidecar: meta_source.map(Path::to_path_buf),
            camera: wanted,
            present: listed(),
        });
    }
    if meta.camera.is_none() && cameras.len() > 1 {
        warnings.push(format!(
            "the file has points of {} cameras ({}); analysing camera {wanted}: set `camera` \
             in the sidecar to choose another",
            cameras.len(),
            listed()
        ));
    }
    Ok(raw
        .points
        .iter()
        .filter(|p| p.camera.is_none_or(|c| c == wanted))
        .collect())
}

/// The points of the robot: for a file with several individuals, those of the sidecar's
/// `individual` (default the first, with a warning naming the others) plus DeepLabCut's
/// `single` body parts (scene objects, e.g. a ruler); all points otherwise.
pub(super) fn choose_individual<'a>(
    points: Vec<&'a PointTrack>,
    meta: &TrialMeta,
    source: &Path,
    meta_source: Option<&Path>,
    warnings: &mut Vec<String>,
) -> Result<Vec<&'a PointTrack>, IngestError> {
    const SHARED: &str = "single";
    let mut animals: Vec<&str> = Vec::new();
    for p in &points {
        if let Some(i) = p.individual.as_deref()
            && i != SHARED
            && !animals.contains(&i)
        {
            animals.push(i);
        }
    }
    let Some(&first) = animals.first() else {
        if let Some(wanted) = &meta.individual
            && points.iter().all(|p| p.individual.is_none())
        {
            warnings.push(format!(
                "the sidecar names individual `{wanted}`, but the file has no individuals"
            ));
        }
        return Ok(points);
    };
    let chosen = match &meta.individual {
        Some(wanted) => animals
            .iter()
            .copied()
            .find(|a| a == wanted)
            .ok_or_else(|| IngestError::UnknownIndividual {
                path: source.to_path_buf(),
                sidecar: meta_source.map(Path::to_path_buf),
                individual: wanted.clone(),
                present: join_names(animals.iter().copied()),
            })?,
        None => {
            if animals.len() > 1 {
                warnings.push(format!(
                    "the file has {} individuals ({}); analysing the first, `{first}`: set \
                     `individual` in the sidecar to choose another",
                    animals.len(),
                    join_names(animals.iter().copied())
                ));
            }
            first
        }
    };
    Ok(points
        .into_iter()
        .filter(|p| matches!(p.individual.as_deref(), Some(i) if i == chosen || i == SHARED))
        .collect())
}

/// Splits off the markers that have no frame with both coordinates (a marker the tracker
/// never found): they carry no information, and one of them must not stop the trial.
/// The actuator mapping of the others is kept: a `markers` list loses the names, and
/// `marker_actuators` (explicit, or the default "marker k at actuator k" of the list)
/// loses their entries. Without a `markers` list, [`body_slots`] places the others after
/// ordering.
pub(super) fn drop_untracked<'a>(
    selected: Vec<&'a PointTrack>,
    meta: &mut TrialMeta,
) -> (Vec<&'a PointTrack>, Vec<String>) {
    let tracked = |p: &PointTrack| {
        p.x.iter()
            .zip(&p.y)
            .any(|(x, y)| x.is_some_and(f64::is_finite) && y.is_some_and(f64::is_finite))
    };
    if selected.iter().all(|p| tracked(p)) {
        return (selected, Vec::new());
    }
    let keep: Vec<bool> = selected.iter().map(|p| tracked(p)).collect();
    let untracked: Vec<String> = selected
        .iter()
        .zip(&keep)
        .filter(|(_, k)| !**k)
        .map(|(p, _)| p.name.clone())
        .collect();
    if let Some(list) = &meta.markers {
        let actuators: Vec<usize> = match &meta.marker_actuators {
            Some(a) => a.clone(),
            None => (0..list.len()).collect(),
        };
        let (names, actuators): (Vec<String>, Vec<usize>) = list
            .iter()
            .zip(actuators)
            .filter(|(name, _)| !untracked.contains(name))
            .map(|(name, a)| (name.clone(), a))
            .unzip();
        meta.markers = Some(names);
        meta.marker_actuators = Some(actuators);
    }
    let kept = selected
        .into_iter()
        .zip(keep)
        .filter_map(|(p, k)| k.then_some(p))
        .collect();
    (kept, untracked)
}

/// Without a `markers` list: the slot on the body (0 = head) of each marker of the
/// head-to-tail order `markers`, counting the untracked ones too, read off the export's
/// column order when the tracked markers follow it (either way round). `None` when they
/// do not, so no slot can be inferred.
pub(super) fn body_slots(markers: &[String], column_order: &[String]) -> Option<Vec<usize>> {
    let ranks: Vec<usize> = markers
        .iter()
        .map(|m| column_order.iter().position(|c| c == m))
        .collect::<Option<_>>()?;
    if ranks.windows(2).all(|w| w[0] < w[1]) {
        Some(ranks)
    } else if ranks.windows(2).all(|w| w[0] > w[1]) {
        Some(ranks.iter().map(|r| column_order.len() - 1 - r).collect())
    } else {
        None
    }
}

pub(super) fn join_names<'a>(names: impl Iterator<Item = &'a str>) -> String {
    let list: Vec<String> = names.map(|n| format!("`{n}`")).collect();
    if list.is_empty() {
        "(none)".to_owned()
    } else {
        list.join(", ")
    }
}
