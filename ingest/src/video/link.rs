//! Linking detections of successive frames into one track per marker, using what is known
//! about the robot: a fixed number of markers in a row along the body.
//!
//! 1. **Start**: the first frame with exactly `n_markers` detections names the markers in
//!    image-x order (left to right), so the order along the body is fixed from the start.
//! 2. **Predict**: each track's next position is its last one moved by its last velocity
//!    (constant velocity; a marker in a gap keeps moving at that velocity).
//! 3. **Assign**: detections to tracks by minimum total squared distance (Hungarian
//!    method) among pairs inside the search radius; the radius grows with the frames a
//!    track has been missing, so a marker is re-acquired after a gap.
//! 4. **Keep the order**: an assignment that would put two markers out of their order along
//!    the body is dropped for both (an identity swap is worse than a gap). A marker without
//!    a detection is a gap: a position is never guessed.
//!
//! Confidence per sample: the detection's mass against the median mass of the markers in
//! the start frame (capped at 1), times how well it landed on the prediction
//! (`1 - (d / radius)^2`).

use super::detect::Detection;

/// How detections are linked; defaults from the robot (Table 1: 12 actuators, so 12
/// markers) and the marker size.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkParams {
    /// Markers on the robot (default: the sidecar's `robot.n_actuators`).
    pub n_markers: usize,
    /// Largest distance between a prediction and its detection, pixels (default: 2 marker
    /// diameters).
    pub search_radius_px: f64,
    /// How much the search radius grows per missed frame, as a share of itself (default
    /// 0.5: after two missed frames the radius is doubled).
    pub radius_growth_per_gap_frame: f64,
    /// Longest gap after which a marker is re-acquired, frames (default 30; then its
    /// prediction is too uncertain and the track stays a gap).
    pub max_gap_frames: usize,
}

impl LinkParams {
    /// Defaults for `n_markers` markers of `diameter_px`.
    pub fn new(n_markers: usize, diameter_px: f64) -> Self {
        Self {
            n_markers,
            search_radius_px: 2.0 * diameter_px,
            radius_growth_per_gap_frame: 0.5,
            max_gap_frames: 30,
        }
    }
}

/// One marker's track: per frame a position in pixels and a confidence, `None` in gaps.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LinkedTrack {
    /// Image x, pixels.
    pub x_px: Vec<Option<f64>>,
    /// Image y, pixels (down).
    pub y_px: Vec<Option<f64>>,
    /// Detection quality in [0, 1].
    pub confidence: Vec<Option<f64>>,
}

/// Why linking could not start.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkError {
    /// No frame has exactly the expected number of detections.
    NoStartFrame {
        /// Markers expected.
        expected: usize,
        /// The most common detection count seen, with its number of frames.
        most_common: Option<(usize, usize)>,
    },
}

impl std::fmt::Display for LinkError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LinkError::NoStartFrame {
                expected,
                most_common,
            } => {
                write!(
                    f,
                    "no frame has exactly {expected} markers detected, so the markers cannot \
                     be named"
                )?;
                if let Some((count, frames)) = most_common {
                    write!(
                        f,
                        "; most frames ({frames}) have {count}: check `tracking.n_markers`, the \
                         marker diameter, polarity and minimum mass"
                    )?;
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for LinkError {}

/// Cost of a forbidden pair (outside the gate).
const FORBIDDEN: f64 = 1e30;

/// Minimum-cost assignment of rows to distinct columns (`rows <= cols`), the Hungarian
/// method with potentials (O(rows^2 cols)); `cost[r][c]`. Returns the column of each row.
pub fn assign(cost: &[Vec<f64>]) -> Vec<usize> {
    let n = cost.len();
    let m = cost.first().map_or(0, Vec::len);
    if n == 0 || m < n {
        return Vec::new();
    }
    let at = |r: usize, c: usize| {
        cost.get(r)
            .and_then(|row| row.get(c))
            .copied()
            .unwrap_or(FORBIDDEN)
    };
    // 1-based arrays as in the textbook formulation; index 0 is the virtual row/column.
    let mut u = vec![0.0f64; n + 1];
    let mut v = vec![0.0f64; m + 1];
    let mut row_of = vec![0usize; m + 1];
    let mut way = vec![0usize; m + 1];
    for i in 1..=n {
        row_of[0] = i;
        let mut j0 = 0usize;
        let mut minv = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = row_of[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0usize;
            for j in 1..=m {
                if used[j] {
                    continue;
                }
                let cur = at(i0 - 1, j - 1) - u[i0] - v[j];
                if cur < minv[j] {
                    minv[j] = cur;
                    way[j] = j0;
                }
                if minv[j] < delta {
                    delta = minv[j];
                    j1 = j;
                }
            }
            if j1 == 0 {
                break;
            }
            for j in 0..=m {
                if used[j] {
                    u[row_of[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if row_of[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            row_of[j0] = row_of[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut out = vec![0usize; n];
    for j in 1..=m {
        if row_of[j] > 0
            && let Some(o) = out.get_mut(row_of[j] - 1)
        {
            *o = j - 1;
        }
    }
    out
}

/// State of one track while linking.
#[derive(Debug, Clone, Copy)]
struct State {
    x: f64,
    y: f64,
    vx: f64,
    vy: f64,
    /// Frames since the last detection (0: seen in the previous frame).
    missed: usize,
}

/// Links per-frame detections (`frames[f]`) into `params.n_markers` tracks, in image-x
/// order (left to right).
pub fn link(frames: &[Vec<Detection>], params: &LinkParams) -> Result<Vec<LinkedTrack>, LinkError> {
    let n = params.n_markers;
    let n_frames = frames.len();
    let Some(start) = frames.iter().position(|d| d.len() == n && n > 0) else {
        let mut counts: Vec<(usize, usize)> = Vec::new();
        for d in frames {
            match counts.iter_mut().find(|(c, _)| *c == d.len()) {
                Some((_, k)) => *k += 1,
                None => counts.push((d.len(), 1)),
            }
        }
        return Err(LinkError::NoStartFrame {
            expected: n,
            most_common: counts.into_iter().max_by_key(|&(_, k)| k),
        });
    };
    let mut tracks = vec![
        LinkedTrack {
            x_px: vec![None; n_frames],
            y_px: vec![None; n_frames],
            confidence: vec![None; n_frames],
        };
        n
    ];
    let mut first: Vec<Detection> = frames.get(start).cloned().unwrap_or_default();
    first.sort_by(|a, b| a.x_px.total_cmp(&b.x_px));
    let mut masses: Vec<f64> = first.iter().map(|d| d.mass).collect();
    masses.sort_by(f64::total_cmp);
    let reference_mass = masses
        .get(masses.len() / 2)
        .copied()
        .unwrap_or(1.0)
        .max(f64::MIN_POSITIVE);
    let quality = |d: &Detection, distance2: f64, radius: f64| -> f64 {
        let mass = (d.mass / reference_mass).min(1.0);
        let fit = (1.0 - distance2 / (radius * radius)).clamp(0.0, 1.0);
        mass * fit
    };
    let states: Vec<State> = first
        .iter()
        .map(|d| State {
            x: d.x_px,
            y: d.y_px,
            vx: 0.0,
            vy: 0.0,
            missed: 0,
        })
        .collect();
    for (k, d) in first.iter().enumerate() {
        if let Some(t) = tracks.get_mut(k) {
            t.x_px[start] = Some(d.x_px);
            t.y_px[start] = Some(d.y_px);
            t.confidence[start] = Some((d.mass / reference_mass).min(1.0));
        }
    }
    // Forward from the start frame, then backward from it: both begin at rest at the start
    // positions (a velocity is measured from the first step on).
    let forward: Vec<usize> = (start + 1..n_frames).collect();
    let backward: Vec<usize> = (0..start).rev().collect();
    let initial = states;
    for order in [forward, backward] {
        let mut states = initial.clone();
        for f in order {
            let detections = frames.get(f).map_or(&[][..], Vec::as_slice);
            step(&mut states, detections, params, |k, d, d2, radius| {
                if let Some(t) = tracks.get_mut(k) {
                    t.x_px[f] = Some(d.x_px);
                    t.y_px[f] = Some(d.y_px);
                    t.confidence[f] = Some(quality(d, d2, radius));
                }
            });
        }
    }
    Ok(tracks)
}

/// One frame of linking: predict, gate, assign, keep the order, update; `accept(track,
/// detection, squared distance, radius)` records each kept assignment.
fn step(
    states: &mut [State],
    detections: &[Detection],
    params: &LinkParams,
    mut accept: impl FnMut(usize, &Detection, f64, f64),
) {
    let n = states.len();
    let predicted: Vec<(f64, f64, f64)> = states
        .iter()
        .map(|s| {
            let ahead = (s.missed + 1) as f64;
            let radius = params.search_radius_px
                * (1.0 + params.radius_growth_per_gap_frame * s.missed as f64);
            (s.x + s.vx * ahead, s.y + s.vy * ahead, radius)
        })
        .collect();
    // Tracks as rows; pad the columns with one forbidden dummy per track so that every
    // track can stay unassigned.
    let m = detections.len() + n;
    let cost: Vec<Vec<f64>> = predicted
        .iter()
        .zip(states.iter())
        .map(|(&(px, py, radius), s)| {
            (0..m)
                .map(|c| match detections.get(c) {
                    Some(d) if s.missed <= params.max_gap_frames => {
                        let d2 = (d.x_px - px).powi(2) + (d.y_px - py).powi(2);
                        if d2 <= radius * radius { d2 } else { FORBIDDEN }
                    }
                    // The dummies: staying unassigned costs more than any gated pair.
                    _ => FORBIDDEN / 2.0,
                })
                .collect()
        })
        .collect();
    let columns = assign(&cost);
    let mut chosen: Vec<Option<usize>> = (0..n)
        .map(|k| {
            let c = *columns.get(k)?;
            let d2 = *cost.get(k)?.get(c)?;
            (c < detections.len() && d2 < FORBIDDEN / 2.0).then_some(c)
        })
        .collect();
    // The order along the body: assigned x must increase with the track index; a pair out
    // of order loses both assignments (repeat until none is left).
    loop {
        let assigned: Vec<(usize, f64)> = chosen
            .iter()
            .enumerate()
            .filter_map(|(k, c)| Some((k, detections.get((*c)?)?.x_px)))
            .collect();
        let Some(w) = assigned.windows(2).find(|w| w[0].1 >= w[1].1) else {
            break;
        };
        chosen[w[0].0] = None;
        chosen[w[1].0] = None;
    }
    for (k, s) in states.iter_mut().enumerate() {
        match chosen[k].and_then(|c| detections.get(c)) {
            Some(d) => {
                let (px, py, radius) = predicted[k];
                let d2 = (d.x_px - px).powi(2) + (d.y_px - py).powi(2);
                // Velocity over the frames since the last detection.
                let steps = (s.missed + 1) as f64;
                s.vx = (d.x_px - s.x) / steps;
                s.vy = (d.y_px - s.y) / steps;
                s.x = d.x_px;
                s.y = d.y_px;
                s.missed = 0;
                accept(k, d, d2, radius);
            }
            None => s.missed += 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(x: f64, y: f64) -> Detection {
        Detection {
            x_px: x,
            y_px: y,
            mass: 100.0,
            size_px: 2.0,
            eccentricity: 0.1,
            signal: 10.0,
        }
    }

    // Guards the assignment against brute force on small random cost matrices.
    #[test]
    fn hungarian_finds_the_minimum() {
        let mut state = 12345u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % 1000) as f64
        };
        for _ in 0..200 {
            let cost: Vec<Vec<f64>> = (0..3).map(|_| (0..4).map(|_| next()).collect()).collect();
            let got = assign(&cost);
            let total: f64 = got.iter().enumerate().map(|(r, &c)| cost[r][c]).sum();
            let mut best = f64::INFINITY;
            for a in 0..4 {
                for b in 0..4 {
                    for c in 0..4 {
                        if a != b && b != c && a != c {
                            best = best.min(cost[0][a] + cost[1][b] + cost[2][c]);
                        }
                    }
                }
            }
            assert_eq!(total, best, "{cost:?} -> {got:?}");
        }
    }

    // Guards linking: markers moving right at constant speed keep their identities through
    // a missing detection (a gap, then re-acquired), a spurious extra detection and
    // detections listed in another order.
    #[test]
    fn identities_survive_gaps_extras_and_reordering() {
        let n = 4;
        let mut frames: Vec<Vec<Detection>> = (0..20)
            .map(|f| {
                (0..n)
                    .map(|k| det(100.0 + 50.0 * k as f64 + 2.0 * f as f64, 200.0))
                    .collect()
            })
            .collect();
        frames[5].remove(2); // marker 2 not found in frame 5
        frames[6].remove(2); // nor in frame 6
        frames[8].push(det(400.0, 50.0)); // noise far from every marker
        frames[12].reverse();
        let tracks = link(&frames, &LinkParams::new(n, 9.0)).expect("link");
        assert_eq!(tracks.len(), n);
        assert_eq!(tracks[2].x_px[5], None);
        assert_eq!(tracks[2].x_px[6], None);
        assert_eq!(tracks[2].x_px[7], Some(100.0 + 100.0 + 14.0), "re-acquired");
        for (k, t) in tracks.iter().enumerate() {
            for (f, x) in t.x_px.iter().enumerate() {
                let truth = 100.0 + 50.0 * k as f64 + 2.0 * f as f64;
                if (k, f) != (2, 5) && (k, f) != (2, 6) {
                    assert_eq!(*x, Some(truth), "marker {k} frame {f}");
                }
            }
        }
    }

    // Guards the order along the body: when the predictions of two neighbours cross (one
    // speeds up towards the other), the assignment that would put them out of order is
    // dropped for both: gaps, not a swap.
    #[test]
    fn crossing_neighbours_become_gaps() {
        let frames = vec![
            vec![det(100.0, 0.0), det(105.0, 0.0)],
            vec![det(103.0, 0.0), det(105.0, 0.0)],
            vec![det(106.0, 0.0), det(105.0, 0.0)],
        ];
        let tracks = link(&frames, &LinkParams::new(2, 9.0)).expect("link");
        assert_eq!(tracks[0].x_px, [Some(100.0), Some(103.0), None]);
        assert_eq!(tracks[1].x_px, [Some(105.0), Some(105.0), None]);
    }

    // Guards the start: without a frame of the expected count the error says what was seen.
    #[test]
    fn no_start_frame_names_the_counts() {
        let frames = vec![vec![det(1.0, 1.0), det(30.0, 1.0)]; 3];
        let e = link(&frames, &LinkParams::new(3, 9.0)).expect_err("no start");
        assert!(
            e.to_string().contains("exactly 3") && e.to_string().contains("(3) have 2"),
            "{e}"
        );
    }
}
