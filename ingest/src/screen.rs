//! Glitch screening: tracker samples no marker on a worm robot can produce become gaps.
//!
//! Trackers lose a marker and snap to something else for a few frames (a reflection, the
//! neighbouring marker: two markers swap), or write a garbage number. Such samples are
//! not noise: one of them moves a least-squares speed or fit arbitrarily far. The rule
//! looks at each marker's frame-to-frame steps on each axis (its velocity times the frame
//! interval), because a glitch is a jump away from the marker's path and a jump back:
//!
//! 1. a coordinate that is not finite or beyond [`ScreenOptions::max_abs_coordinate_m`]
//!    is a glitch outright;
//! 2. a step is a jump when it differs from the marker's median step by more than
//!    `n_sigma` robust standard deviations (1.4826 x the median absolute deviation of the
//!    steps: a Hampel rule on the velocity) and by at least
//!    [`ScreenOptions::min_jump_m`];
//! 3. a jump followed, within [`ScreenOptions::max_glitch_frames`] samples, by a jump
//!    back to where the path would be (within the threshold) encloses a glitch: the
//!    samples from the first jump up to the one before the return. A trial that starts
//!    (or ends) inside a glitch has only the return (or the departure); the shorter side,
//!    when it is at most `max_glitch_frames` long, is the glitch. A lone jump in the
//!    middle is a real displacement (or a relabelled marker) and is left alone.
//!
//! With the defaults a sample is removed only when the marker jumps 10 mm (a third of a
//! segment of the thesis robot, Table 1: 0.33 m / 12 actuators) between two frames and
//! back; the robot's markers move at most a few millimetres per frame at 25-100 Hz.
//! Glitched samples become gaps (the derive stage interpolates short ones). When two
//! markers glitch in the same frames, each where the other just was, they are reported
//! as swapped.

use serde::Serialize;

use crate::load::median;

/// Settings of [`screen_columns`]; the defaults are documented on each field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScreenOptions {
    /// Jump threshold in robust standard deviations of the steps (default 8: Gaussian
    /// tracking noise exceeds it once in 10^15 steps).
    pub n_sigma: f64,
    /// Smallest step that can be a jump, m (default 0.010).
    pub min_jump_m: f64,
    /// Longest glitch closed by a jump back, samples (default 60: 0.6 s at 100 Hz).
    pub max_glitch_frames: usize,
    /// Largest coordinate magnitude that is possible at all, m (default 100: no lab
    /// scene is larger).
    pub max_abs_coordinate_m: f64,
}

impl Default for ScreenOptions {
    fn default() -> Self {
        Self {
            n_sigma: 8.0,
            min_jump_m: 0.010,
            max_glitch_frames: 60,
            max_abs_coordinate_m: 100.0,
        }
    }
}

/// The largest glitch found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Glitch {
    /// Marker name.
    pub marker: String,
    /// 0-based row of the export.
    pub row: usize,
    /// Size of the jump into the glitch, m (infinite for a coordinate that is not a
    /// finite number in range).
    pub deviation_m: f64,
}

/// Two markers that took each other's place.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Swap {
    /// The two markers.
    pub markers: (String, String),
    /// Frames in which one of them sat on the other's path.
    pub frames: usize,
}

/// What screening removed.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ScreenReport {
    /// Samples (marker frames) turned into gaps.
    pub samples: usize,
    /// Per marker with at least one glitch: name and count.
    pub per_marker: Vec<(String, usize)>,
    /// The largest deviation.
    pub worst: Option<Glitch>,
    /// Marker pairs seen swapped.
    pub swaps: Vec<Swap>,
}

impl ScreenReport {
    /// The warning for the trial, `None` when nothing was found. `time_of_row` turns the
    /// worst glitch's row into seconds.
    pub fn warning(&self, time_of_row: impl Fn(usize) -> Option<f64>) -> Option<String> {
        let worst = self.worst.as_ref()?;
        let per_marker = self
            .per_marker
            .iter()
            .map(|(m, n)| format!("`{m}` {n}"))
            .collect::<Vec<_>>()
            .join(", ");
        let at = time_of_row(worst.row).map_or_else(String::new, |t| format!(" at {t:.3} s"));
        let size = if worst.deviation_m.is_finite() {
            format!("a jump of {:.1} mm", worst.deviation_m * 1e3)
        } else {
            "a coordinate that is not a finite number in range".to_owned()
        };
        let mut text = format!(
            "{} impossible sample(s) turned into gaps ({per_marker}); worst: `{}` in row {}{at}, {size}",
            self.samples,
            worst.marker,
            worst.row + 1,
        );
        for s in &self.swaps {
            text.push_str(&format!(
                "; `{}` and `{}` swapped in {} frame(s)",
                s.markers.0, s.markers.1, s.frames
            ));
        }
        Some(text)
    }
}

/// Screens calibrated marker columns (`x[marker][row]`, `y[marker][row]`, metres) in
/// place: glitched samples become `None` in both coordinates.
pub fn screen_columns(
    names: &[String],
    x: &mut [Vec<Option<f64>>],
    y: &mut [Vec<Option<f64>>],
    options: &ScreenOptions,
) -> ScreenReport {
    let mut report = ScreenReport::default();
    // Per marker: the glitched row ranges of both axes (usually none at all, so nothing
    // per row is allocated or walked for a clean trial).
    let mut flagged: Vec<Vec<std::ops::Range<usize>>> = Vec::with_capacity(x.len());
    for (m, (xs, ys)) in x.iter().zip(y.iter()).enumerate() {
        let mut runs = Vec::new();
        for column in [xs, ys] {
            for glitch in glitches(column, options) {
                if report
                    .worst
                    .as_ref()
                    .is_none_or(|w| glitch.jump_m > w.deviation_m)
                {
                    report.worst = Some(Glitch {
                        marker: names.get(m).cloned().unwrap_or_default(),
                        row: glitch.rows.start,
                        deviation_m: glitch.jump_m,
                    });
                }
                runs.push(glitch.rows);
            }
        }
        runs.sort_by_key(|r| r.start);
        flagged.push(runs);
    }
    report.swaps = find_swaps(names, x, y, &flagged, options);
    for (m, runs) in flagged.iter().enumerate() {
        let mut count = 0;
        let mut done = 0usize;
        for run in runs {
            // Runs of the two axes may overlap: each row once.
            for row in run.start.max(done)..run.end {
                // Gaps (None) inside a glitch run were not samples.
                if x[m][row].is_some() || y[m][row].is_some() {
                    count += 1;
                }
                x[m][row] = None;
                y[m][row] = None;
            }
            done = done.max(run.end);
        }
        if count > 0 {
            report.samples += count;
            report
                .per_marker
                .push((names.get(m).cloned().unwrap_or_default(), count));
        }
    }
    report
}

/// Steps used for the robust centre and spread of a column (see [`glitches`]).
const ROBUST_SAMPLE: usize = 1024;

/// One glitch of one axis: the rows it covers and the size of the jump into it.
#[derive(Debug, Clone, PartialEq)]
struct AxisGlitch {
    rows: std::ops::Range<usize>,
    jump_m: f64,
}

/// The glitches of one coordinate column (see the module documentation).
///
/// Two passes: the median and MAD of the steps come from an evenly strided subsample of
/// at most [`ROBUST_SAMPLE`] steps (the same statistics to well below the jump floor),
/// then one pass over the rows keeps only the jumps, so a clean trial costs a few
/// operations per sample (screening must not slow the readers down, issue 13).
fn glitches(values: &[Option<f64>], options: &ScreenOptions) -> Vec<AxisGlitch> {
    let n = values.len();
    let possible = |v: Option<f64>| v.filter(|v| v.abs() <= options.max_abs_coordinate_m);
    let stride = n.div_ceil(ROBUST_SAMPLE).max(1);
    let mut sample: Vec<f64> = (1..n)
        .step_by(stride)
        .filter_map(|r| Some(possible(values[r])? - possible(values[r - 1])?))
        .collect();
    let typical = median(&mut sample).unwrap_or(0.0);
    for d in &mut sample {
        *d = (*d - typical).abs();
    }
    let mad = median(&mut sample).unwrap_or(0.0);
    let limit = (options.n_sigma * 1.4826 * mad).max(options.min_jump_m);

    let mut out = Vec::new();
    // (row, step into it): rows whose step from the previous sample is a jump. `last` is
    // NaN before the first sample, so the first step is NaN and compares false.
    let mut jumps: Vec<(usize, f64)> = Vec::new();
    let mut last = f64::NAN;
    let max_abs = options.max_abs_coordinate_m;
    let (low, high) = (typical - limit, typical + limit);
    for (row, v) in values.iter().enumerate() {
        let Some(v) = *v else { continue };
        // Plain comparisons: NaN fails all of them (this loop is the cost of screening).
        if v >= -max_abs && v <= max_abs {
            let step = v - last;
            if step < low || step > high {
                jumps.push((row, step));
            }
            last = v;
        } else {
            // Not finite, or beyond any scene: a glitch outright, left out of the steps.
            out.push(AxisGlitch {
                rows: row..row + 1,
                jump_m: f64::INFINITY,
            });
        }
    }
    if jumps.is_empty() {
        return out;
    }
    let Some(first_row) = values.iter().position(|v| possible(*v).is_some()) else {
        return out;
    };
    let last_row = values
        .iter()
        .rposition(|v| possible(*v).is_some())
        .unwrap_or(first_row);
    let value = |r: usize| values[r].unwrap_or(f64::NAN);
    let max_len = options.max_glitch_frames;
    let mut used = vec![false; jumps.len()];
    for (j, &(r1, step1)) in jumps.iter().enumerate() {
        if used[j] {
            continue;
        }
        // Departure into row r1; look for the row r2 that is back on the path.
        let away = step1 - typical;
        let before = value(r1) - step1;
        let back = jumps
            .iter()
            .enumerate()
            .skip(j + 1)
            .take_while(|(_, (r2, _))| *r2 - r1 <= max_len)
            .find(|(_, (r2, step2))| {
                let expected = before + typical * (*r2 - r1 + 1) as f64;
                (step2 - typical).signum() == -away.signum()
                    && (value(*r2) - expected).abs() <= limit
            });
        let glitch = match back {
            Some((j2, &(r2, _))) => {
                used[j2] = true;
                Some(r1..r2)
            }
            // No return: a glitch at the start or the end of the trial, the shorter side.
            None if r1 - first_row <= max_len && r1 - first_row <= last_row + 1 - r1 => {
                Some(first_row..r1)
            }
            None if last_row + 1 - r1 <= max_len => Some(r1..last_row + 1),
            None => None,
        };
        if let Some(rows) = glitch {
            used[j] = true;
            out.push(AxisGlitch {
                rows,
                jump_m: away.abs(),
            });
        }
    }
    out
}

/// Glitched samples of one marker lying (within the jump floor on both axes) where
/// another marker, glitched in the same frame, was in the last frame before the glitch:
/// the tracker swapped the two.
fn find_swaps(
    names: &[String],
    x: &[Vec<Option<f64>>],
    y: &[Vec<Option<f64>>],
    flagged: &[Vec<std::ops::Range<usize>>],
    options: &ScreenOptions,
) -> Vec<Swap> {
    let near = options.min_jump_m;
    let is_flagged = |m: usize, row: usize| flagged[m].iter().any(|r| r.contains(&row));
    let mut frames: std::collections::BTreeMap<(usize, usize), usize> = Default::default();
    for (a, runs) in flagged.iter().enumerate() {
        for run in runs {
            // The last frame before the glitch in which marker `a` was itself.
            let Some(reference) = (0..run.start)
                .rev()
                .find(|&r| !is_flagged(a, r) && x[a][r].is_some() && y[a][r].is_some())
            else {
                continue;
            };
            for row in run.clone() {
                let (Some(xa), Some(ya)) = (x[a][row], y[a][row]) else {
                    continue;
                };
                let other = (0..x.len()).find(|&b| {
                    b != a
                        && is_flagged(b, row)
                        && matches!(
                            (x[b][reference], y[b][reference]),
                            (Some(xb), Some(yb)) if (xa - xb).abs() <= near && (ya - yb).abs() <= near
                        )
                });
                if let Some(b) = other {
                    *frames.entry((a.min(b), a.max(b))).or_default() += 1;
                }
            }
        }
    }
    frames
        .into_iter()
        .map(|((a, b), count)| Swap {
            markers: (
                names.get(a).cloned().unwrap_or_default(),
                names.get(b).cloned().unwrap_or_default(),
            ),
            // Both markers of a swapped frame are counted: frames, not samples.
            frames: count.div_ceil(2),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn column(n: usize, f: impl Fn(usize) -> f64) -> Vec<Option<f64>> {
        (0..n).map(|i| Some(f(i))).collect()
    }

    // Guards the rule on hand-made tracks: a spike, a plateau of 8 frames, a garbage
    // number and a swap are flagged; the smooth anchor-and-slide path and its noise not.
    #[test]
    fn flags_glitches_not_motion() {
        let n = 400;
        // Anchor-and-slide: 0.5 mm per frame for half of each 50-frame cycle, plus a
        // +-0.2 mm deterministic jitter; markers 27.5 mm apart.
        let path = |i: usize, k: usize| {
            let cycle = i / 50;
            let phase = i % 50;
            let slid = cycle as f64 * 25.0 + phase.min(25) as f64;
            (0.3 - 0.0275 * k as f64) + slid * 0.5e-3 + 0.2e-3 * ((i * 7 + k) % 5) as f64 / 4.0
        };
        let names: Vec<String> = (0..3).map(|k| format!("m{k}")).collect();
        let mut x: Vec<Vec<Option<f64>>> = (0..3).map(|k| column(n, |i| path(i, k))).collect();
        let mut y: Vec<Vec<Option<f64>>> = (0..3)
            .map(|_| column(n, |i| 0.01 + 1e-4 * (i % 3) as f64))
            .collect();
        x[0][100] = Some(x[0][100].unwrap() + 0.05); // spike
        for i in 200..208 {
            x[1][i] = Some(x[1][i].unwrap() + 0.04); // 40 mm for 8 frames
        }
        x[2][300] = Some(1e308); // garbage
        for i in 350..354 {
            let (a, b) = (x[1][i], x[2][i]);
            x[1][i] = b;
            x[2][i] = a;
        }
        let report = screen_columns(&names, &mut x, &mut y, &ScreenOptions::default());
        assert_eq!(report.samples, 1 + 8 + 1 + 8, "{report:?}");
        assert!(x[0][100].is_none() && y[0][100].is_none());
        assert!((200..208).all(|i| x[1][i].is_none()));
        assert!(x[2][300].is_none());
        assert_eq!(
            report.worst.as_ref().map(|w| (w.marker.as_str(), w.row)),
            Some(("m2", 300))
        );
        assert_eq!(
            report.swaps,
            vec![Swap {
                markers: ("m1".into(), "m2".into()),
                frames: 4
            }]
        );
        let warning = report.warning(|r| Some(r as f64 / 100.0)).unwrap();
        assert!(warning.starts_with("18 impossible sample(s)"), "{warning}");
        assert!(warning.contains("`m2` in row 301 at 3.000 s"), "{warning}");
        assert!(
            warning.contains("`m1` and `m2` swapped in 4 frame(s)"),
            "{warning}"
        );
        // Everything else is untouched.
        let clean = screen_columns(&names, &mut x, &mut y, &ScreenOptions::default());
        assert_eq!(clean.samples, 0, "{clean:?}");
    }
}
