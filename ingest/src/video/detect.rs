//! Marker detection in one grey frame, after Crocker & Grier (1996) as trackpy does it:
//! subtract the background, band-pass, take local maxima above a threshold as candidates,
//! refine each to an intensity-weighted centroid (sub-pixel, iterated), and keep those whose
//! mass, size and eccentricity look like a marker.
//!
//! Frames are row-major, y down (image coordinates), one `f32` per pixel in any range (8 or
//! 16 bit values, or floats). Every step is a separable or running-sum filter, so a frame
//! costs O(pixels) whatever the marker diameter.

/// One grey frame: `pixels[y * width + x]`, y down.
#[derive(Debug, Clone, PartialEq)]
pub struct GreyFrame {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Row-major values.
    pub pixels: Vec<f32>,
}

impl GreyFrame {
    /// A frame of `width x height` pixels, all `value`.
    pub fn filled(width: usize, height: usize, value: f32) -> Self {
        Self {
            width,
            height,
            pixels: vec![value; width * height],
        }
    }

    /// The value at `(x, y)`, `None` outside.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> Option<f32> {
        (x < self.width)
            .then(|| self.pixels.get(y * self.width + x).copied())
            .flatten()
    }
}

/// Whether markers are brighter or darker than the background.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Polarity {
    /// Bright markers on a darker background (retro-reflective or white dots).
    #[default]
    Bright,
    /// Dark markers on a brighter background.
    Dark,
}

/// What a marker looks like; see [`DetectParams::validate`] for the ranges.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectParams {
    /// Apparent marker diameter, pixels (trackpy's `diameter`): the centroid mask is a disc
    /// of this diameter and the band-pass removes structures larger than it.
    pub diameter_px: f64,
    /// Bright or dark markers.
    pub polarity: Polarity,
    /// Smallest integrated brightness (after the band-pass) of a marker; fainter spots are
    /// noise. Default 0: set from the data (`DetectParams::default_min_mass`).
    pub min_mass: f64,
    /// Largest eccentricity (0 = round, 1 = a line) of a marker; motion blur and specular
    /// streaks are more elongated. Default 0.6.
    pub max_eccentricity: f64,
    /// Candidates closer than this are one marker (the brighter is kept), pixels. Default:
    /// the diameter.
    pub separation_px: f64,
    /// Region of interest `[x0, y0, x1, y1]` in pixels (half-open); default the frame.
    pub roi: Option<[usize; 4]>,
}

impl DetectParams {
    /// Defaults for markers of `diameter_px` (trackpy's: separation = diameter, eccentricity
    /// gate as tracking practice uses it).
    pub fn new(diameter_px: f64) -> Self {
        Self {
            diameter_px,
            polarity: Polarity::Bright,
            min_mass: 0.0,
            max_eccentricity: 0.6,
            separation_px: diameter_px,
            roi: None,
        }
    }

    /// Checks the ranges: diameter at least 3 px (a centroid needs pixels around the
    /// peak), eccentricity in (0, 1], mass and separation not negative.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.diameter_px.is_finite() && self.diameter_px >= 3.0 && self.diameter_px <= 201.0) {
            return Err(format!(
                "marker diameter {} px: expected 3 to 201 pixels",
                self.diameter_px
            ));
        }
        if !(self.max_eccentricity > 0.0 && self.max_eccentricity <= 1.0) {
            return Err(format!(
                "max eccentricity {}: expected a number in (0, 1]",
                self.max_eccentricity
            ));
        }
        if !(self.min_mass.is_finite() && self.min_mass >= 0.0) {
            return Err(format!("min mass {}: expected 0 or more", self.min_mass));
        }
        if !(self.separation_px.is_finite() && self.separation_px >= 0.0) {
            return Err(format!(
                "separation {} px: expected 0 or more",
                self.separation_px
            ));
        }
        Ok(())
    }

    /// Mask radius in whole pixels: `floor(diameter / 2)`.
    fn radius(&self) -> usize {
        (self.diameter_px / 2.0).floor() as usize
    }
}

/// Peak height over the noise of the band-passed frame that makes a candidate (see
/// [`detect`]).
pub const SIGNAL_TO_NOISE: f32 = 6.0;

/// Smallest peak, as a share of the third-brightest peak of the frame, that makes a
/// candidate (see [`detect`]): compression artefacts are a few percent of a marker.
pub const RELATIVE_PEAK_FLOOR: f32 = 0.1;

/// One detected marker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Centre x, pixels (0 = centre of the first column).
    pub x_px: f64,
    /// Centre y, pixels, down.
    pub y_px: f64,
    /// Integrated band-passed brightness inside the mask.
    pub mass: f64,
    /// Radius of gyration of the brightness, pixels.
    pub size_px: f64,
    /// 0 for a round spot, towards 1 for an elongated one.
    pub eccentricity: f64,
    /// Peak band-passed brightness.
    pub signal: f64,
}

/// The per-pixel median of `frames` (all of one size): the static background that
/// [`detect`] subtracts, so that lit patches and texture do not become markers. `None` for
/// no frames or frames of different sizes.
pub fn background(frames: &[&GreyFrame]) -> Option<GreyFrame> {
    let first = frames.first()?;
    if frames
        .iter()
        .any(|f| f.width != first.width || f.height != first.height)
    {
        return None;
    }
    let mut column: Vec<f32> = Vec::with_capacity(frames.len());
    let pixels = (0..first.pixels.len())
        .map(|i| {
            column.clear();
            column.extend(frames.iter().filter_map(|f| f.pixels.get(i).copied()));
            let mid = column.len() / 2;
            column.select_nth_unstable_by(mid, f32::total_cmp);
            column.get(mid).copied().unwrap_or(0.0)
        })
        .collect();
    Some(GreyFrame {
        width: first.width,
        height: first.height,
        pixels,
    })
}

// ------------------------------------------------------------------------------------------
// Separable filters. Each is a pass along the rows and a pass along the columns; the column
// pass works on whole rows at a time (row y of the output from rows y - r ..= y + r of the
// input), so both passes run over contiguous memory and the compiler vectorises them.
// Edges are clamped (the nearest pixel repeats), as trackpy's filters do.
// ------------------------------------------------------------------------------------------

thread_local! {
    /// Frame-sized buffers of this thread, reused from frame to frame: a fresh allocation
    /// of this size is a fresh mapping, and its page faults cost more than the filters.
    static POOL: std::cell::RefCell<Vec<Vec<f32>>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// A buffer of `len` copies of `fill`, from this thread's pool when it has one.
fn buffer(len: usize, fill: f32) -> Vec<f32> {
    let mut v = POOL.with(|p| p.borrow_mut().pop()).unwrap_or_default();
    v.clear();
    v.resize(len, fill);
    v
}

/// Gives a buffer back to this thread's pool (at most 12 are kept).
fn recycle(v: Vec<f32>) {
    POOL.with(|p| {
        let mut p = p.borrow_mut();
        if p.len() < 12 {
            p.push(v);
        }
    });
}

/// `src` with `pad` copies of its first and last sample (or of `fill`) on either side.
fn pad_line(src: &[f32], pad: usize, fill: Option<f32>, out: &mut Vec<f32>) {
    out.clear();
    let first = fill.unwrap_or_else(|| src.first().copied().unwrap_or(0.0));
    let last = fill.unwrap_or_else(|| src.last().copied().unwrap_or(0.0));
    out.extend(std::iter::repeat_n(first, pad));
    out.extend_from_slice(src);
    out.extend(std::iter::repeat_n(last, pad));
}

/// Row `y + offset` of a `w`-wide image of `h` rows, clamped to the image.
fn row_at(pixels: &[f32], w: usize, h: usize, y: usize, offset: isize) -> &[f32] {
    let yy = (y as isize + offset).clamp(0, h as isize - 1) as usize;
    &pixels[yy * w..(yy + 1) * w]
}

/// Convolution with a centred kernel along rows, then columns.
fn convolve_2d(img: &GreyFrame, kernel: &[f32]) -> Vec<f32> {
    let (w, h) = (img.width, img.height);
    let half = kernel.len() / 2;
    let mut rows = buffer(w * h, 0.0);
    let mut pad = Vec::with_capacity(w + 2 * half);
    for (src, dst) in img.pixels.chunks_exact(w).zip(rows.chunks_exact_mut(w)) {
        pad_line(src, half, None, &mut pad);
        for (k, &wk) in kernel.iter().enumerate() {
            for (d, &p) in dst.iter_mut().zip(&pad[k..k + w]) {
                *d += wk * p;
            }
        }
    }
    let mut out = buffer(w * h, 0.0);
    for (y, dst) in out.chunks_exact_mut(w).enumerate() {
        for (k, &wk) in kernel.iter().enumerate() {
            let src = row_at(&rows, w, h, y, k as isize - half as isize);
            for (d, &p) in dst.iter_mut().zip(src) {
                *d += wk * p;
            }
        }
    }
    recycle(rows);
    out
}

/// Mean over a centred `(2 r + 1)^2` window: running sums along rows, then running sums of
/// whole rows down the columns (O(pixels) whatever `r`).
fn box_mean_2d(img: &GreyFrame, r: usize) -> Vec<f32> {
    let (w, h) = (img.width, img.height);
    let width = (2 * r + 1) as f32;
    let mut rows = buffer(w * h, 0.0);
    let mut pad = Vec::with_capacity(w + 2 * r);
    for (src, dst) in img.pixels.chunks_exact(w).zip(rows.chunks_exact_mut(w)) {
        pad_line(src, r, None, &mut pad);
        let mut sum: f32 = pad[..2 * r + 1].iter().sum();
        for (x, d) in dst.iter_mut().enumerate() {
            *d = sum;
            if x + 1 < w {
                sum += pad[x + 2 * r + 1] - pad[x];
            }
        }
    }
    let mut out = buffer(w * h, 0.0);
    let mut sum = vec![0.0f32; w];
    for k in -(r as isize)..=r as isize {
        for (s, &p) in sum.iter_mut().zip(row_at(&rows, w, h, 0, k)) {
            *s += p;
        }
    }
    let scale = 1.0 / (width * width);
    for y in 0..h {
        for (d, &s) in out[y * w..(y + 1) * w].iter_mut().zip(&sum) {
            *d = s * scale;
        }
        if y + 1 < h {
            let (enter, leave) = (
                row_at(&rows, w, h, y, r as isize + 1),
                row_at(&rows, w, h, y, -(r as isize)),
            );
            for ((s, &a), &b) in sum.iter_mut().zip(enter).zip(leave) {
                *s += a - b;
            }
        }
    }
    recycle(rows);
    out
}

/// Maximum over a centred `(2 r + 1)^2` window (outside the frame counts as -inf): along
/// rows, then over whole rows down the columns. Windows of `2^k` samples are built by
/// doubling and two overlapping ones cover any width, so a pass costs O(log r) per pixel.
fn max_2d(img: &GreyFrame, r: usize) -> Vec<f32> {
    let (w, h) = (img.width, img.height);
    let span = 2 * r + 1;
    // Largest power of two not above the window.
    let mut p2 = 1usize;
    while p2 * 2 <= span {
        p2 *= 2;
    }
    let mut rows = buffer(w * h, 0.0);
    let mut pad = Vec::with_capacity(w + 2 * r);
    let mut run = Vec::with_capacity(w + 2 * r);
    for (src, dst) in img.pixels.chunks_exact(w).zip(rows.chunks_exact_mut(w)) {
        pad_line(src, r, Some(f32::NEG_INFINITY), &mut pad);
        run.clear();
        run.extend_from_slice(&pad);
        let mut len = 1;
        while len < p2 {
            // run[i] = max(pad[i .. i + 2 len]) from max(pad[i .. i + len]).
            for i in 0..run.len() - len {
                run[i] = run[i].max(run[i + len]);
            }
            len *= 2;
        }
        for (x, d) in dst.iter_mut().enumerate() {
            *d = run[x].max(run[x + span - p2]);
        }
    }
    // Columns: the same doubling over rows (padded with -inf rows).
    let padded_h = h + 2 * r;
    let mut col = buffer(padded_h * w, f32::NEG_INFINITY);
    col[r * w..(r + h) * w].copy_from_slice(&rows);
    recycle(rows);
    let mut len = 1;
    while len < p2 {
        for y in 0..padded_h - len {
            let (head, tail) = col.split_at_mut((y + len) * w);
            for (a, &b) in head[y * w..(y + 1) * w].iter_mut().zip(&tail[..w]) {
                *a = a.max(b);
            }
        }
        len *= 2;
    }
    let mut out = buffer(w * h, 0.0);
    for (y, dst) in out.chunks_exact_mut(w).enumerate() {
        let a = &col[y * w..(y + 1) * w];
        let b = &col[(y + span - p2) * w..(y + span - p2 + 1) * w];
        for ((d, &a), &b) in dst.iter_mut().zip(a).zip(b) {
            *d = a.max(b);
        }
    }
    recycle(col);
    out
}

/// Gaussian weights of standard deviation `sigma`, truncated at 4 sigma, summing to 1.
fn gaussian_kernel(sigma: f64) -> Vec<f32> {
    let half = (4.0 * sigma).ceil().max(1.0) as isize;
    let w: Vec<f64> = (-half..=half)
        .map(|k| (-(k * k) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let total: f64 = w.iter().sum();
    w.iter().map(|v| (v / total) as f32).collect()
}

/// Band-pass (trackpy's `bandpass`): a Gaussian of 1 px removes pixel noise, minus a box
/// mean of `2 r + 1` px removes what is larger than a marker (uneven light, texture);
/// negative values are clipped to 0, so only marker-sized bright structure remains. Also
/// returns the noise level of the result: the robust standard deviation (1.4826 x median
/// absolute deviation) of the unclipped difference, which is mostly noise.
pub fn bandpass(img: &GreyFrame, radius: usize) -> (GreyFrame, f32) {
    if img.width == 0 || img.height == 0 || img.pixels.len() != img.width * img.height {
        return (GreyFrame::filled(img.width, img.height, 0.0), 0.0);
    }
    let kernel = gaussian_kernel(1.0);
    let mut diff = convolve_2d(img, &kernel);
    let large = box_mean_2d(img, radius);
    for (d, l) in diff.iter_mut().zip(&large) {
        *d -= l;
    }
    recycle(large);
    // A sample of the frame is enough for the noise level.
    let mut sample: Vec<f32> = diff.iter().step_by(5).copied().collect();
    let noise = if sample.is_empty() {
        0.0
    } else {
        let mid = sample.len() / 2;
        sample.select_nth_unstable_by(mid, f32::total_cmp);
        let median = sample.get(mid).copied().unwrap_or(0.0);
        for v in &mut sample {
            *v = (*v - median).abs();
        }
        sample.select_nth_unstable_by(mid, f32::total_cmp);
        1.4826 * sample.get(mid).copied().unwrap_or(0.0)
    };
    (
        GreyFrame {
            width: img.width,
            height: img.height,
            pixels: {
                for v in &mut diff {
                    *v = v.max(0.0);
                }
                diff
            },
        },
        noise,
    )
}

/// Candidates: pixels that are the maximum of their `(2 r + 1)^2` neighbourhood and above
/// `threshold`, inside `roi`, as `(x, y, value)`.
fn local_maxima(
    img: &GreyFrame,
    r: usize,
    threshold: f32,
    roi: [usize; 4],
) -> Vec<(usize, usize, f32)> {
    if img.pixels.len() != img.width * img.height || img.width == 0 {
        return Vec::new();
    }
    let dilated = max_2d(img, r);
    let [x0, y0, x1, y1] = roi;
    let (xa, xb) = (x0.max(r), x1.min(img.width.saturating_sub(r)));
    let mut out = Vec::new();
    if xa >= xb {
        return out;
    }
    for y in y0.max(r)..y1.min(img.height.saturating_sub(r)) {
        let row = y * img.width;
        let values = &img.pixels[row + xa..row + xb];
        let maxima = &dilated[row + xa..row + xb];
        for (dx, (&v, &m)) in values.iter().zip(maxima).enumerate() {
            if v > threshold && v >= m {
                out.push((xa + dx, y, v));
            }
        }
    }
    recycle(dilated);
    out
}

/// The intensity-weighted centroid of the disc of radius `r` around `(x, y)`, moved to the
/// nearest pixel and recomputed while it shifts by more than half a pixel (at most 10
/// times): trackpy's refinement. With the mass, radius of gyration and eccentricity of the
/// final disc. `None` when the disc holds no brightness.
fn refine(img: &GreyFrame, x: usize, y: usize, r: usize) -> Option<Detection> {
    let (mut cx, mut cy) = (x as isize, y as isize);
    let ri = r as isize;
    let r2 = (r * r) as isize;
    for _ in 0..10 {
        let (mut m, mut sx, mut sy) = (0.0f64, 0.0f64, 0.0f64);
        let mut moments = [0.0f64; 3]; // xx, yy, xy (about the pixel centre)
        let mut peak = 0.0f64;
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                if dx * dx + dy * dy > r2 {
                    continue;
                }
                let (px, py) = (cx + dx, cy + dy);
                if px < 0 || py < 0 {
                    continue;
                }
                let Some(v) = img.get(px as usize, py as usize) else {
                    continue;
                };
                let v = f64::from(v);
                m += v;
                sx += v * dx as f64;
                sy += v * dy as f64;
                moments[0] += v * (dx * dx) as f64;
                moments[1] += v * (dy * dy) as f64;
                moments[2] += v * (dx * dy) as f64;
                peak = peak.max(v);
            }
        }
        if m <= 0.0 {
            return None;
        }
        let (ox, oy) = (sx / m, sy / m);
        if ox.abs() > 0.5 || oy.abs() > 0.5 {
            let (nx, ny) = (cx + ox.round() as isize, cy + oy.round() as isize);
            if (nx, ny) != (cx, cy) && nx >= 0 && ny >= 0 {
                cx = nx;
                cy = ny;
                continue;
            }
        }
        // Second moments about the centroid.
        let xx = moments[0] / m - ox * ox;
        let yy = moments[1] / m - oy * oy;
        let xy = moments[2] / m - ox * oy;
        let trace = xx + yy;
        let spread = ((xx - yy).powi(2) + 4.0 * xy * xy).sqrt();
        let (major, minor) = ((trace + spread) / 2.0, ((trace - spread) / 2.0).max(0.0));
        let eccentricity = if major > 0.0 {
            (1.0 - minor / major).max(0.0).sqrt()
        } else {
            0.0
        };
        return Some(Detection {
            x_px: cx as f64 + ox,
            y_px: cy as f64 + oy,
            mass: m,
            size_px: trace.max(0.0).sqrt(),
            eccentricity,
            signal: peak,
        });
    }
    None
}

/// The markers of `frame`: background subtracted (when given, same size), band-passed,
/// candidates refined and gated by [`DetectParams`]; brightest first. Dark markers are
/// found on the inverted frame.
pub fn detect(
    frame: &GreyFrame,
    background: Option<&GreyFrame>,
    params: &DetectParams,
) -> Vec<Detection> {
    let r = params.radius().max(1);
    let sign = match params.polarity {
        Polarity::Bright => 1.0f32,
        Polarity::Dark => -1.0,
    };
    let mut pixels = buffer(frame.pixels.len(), 0.0);
    match background.filter(|b| b.pixels.len() == frame.pixels.len()) {
        Some(b) => {
            for ((p, v), b) in pixels.iter_mut().zip(&frame.pixels).zip(&b.pixels) {
                *p = sign * (v - b);
            }
        }
        None => {
            for (p, v) in pixels.iter_mut().zip(&frame.pixels) {
                *p = sign * v;
            }
        }
    }
    let signal = GreyFrame {
        width: frame.width,
        height: frame.height,
        pixels,
    };
    let (filtered, noise) = bandpass(&signal, r);
    recycle(signal.pixels);
    // Threshold on the peak: six times the noise of the filtered frame (a Gaussian noise
    // pixel exceeds it once in 10^9, about once in 3000 frames of 960 x 360), and at least
    // a small fraction of the brightest pixel so that a noise-free flat frame yields nothing.
    let max = filtered.pixels.iter().copied().fold(0.0f32, f32::max);
    let threshold = (SIGNAL_TO_NOISE * noise).max(0.02 * max);
    let roi = params.roi.unwrap_or([0, 0, frame.width, frame.height]);
    let mut peaks = local_maxima(&filtered, r, threshold, roi);
    // Compressed video has lost its sensor noise, so the noise level says little there and
    // block and ringing artefacts of a few percent of a marker pass 6 sigma. Markers are of
    // a kind: keep the peaks of at least a tenth of the third brightest (not the brightest,
    // so one specular highlight does not hide the markers).
    let mut signals: Vec<f32> = peaks.iter().map(|p| p.2).collect();
    signals.sort_by(|a, b| b.total_cmp(a));
    if let Some(&reference) = signals.get(2).or(signals.last()) {
        peaks.retain(|p| p.2 >= RELATIVE_PEAK_FLOOR * reference);
    }
    let mut found: Vec<Detection> = peaks
        .into_iter()
        .filter_map(|(x, y, _)| refine(&filtered, x, y, r))
        .filter(|d| d.mass >= params.min_mass && d.eccentricity <= params.max_eccentricity)
        .collect();
    recycle(filtered.pixels);
    found.sort_by(|a, b| b.mass.total_cmp(&a.mass));
    // One marker per separation: plateaus and refinements converging on the same spot.
    let min_d2 = params.separation_px * params.separation_px;
    let mut kept: Vec<Detection> = Vec::with_capacity(found.len());
    for d in found {
        if kept
            .iter()
            .all(|k| (k.x_px - d.x_px).powi(2) + (k.y_px - d.y_px).powi(2) >= min_d2)
        {
            kept.push(d);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::video::render::{RenderParams, render_frame};

    // Guards the separable filters (both passes, edges, every window up to r = 6) against
    // their definitions computed pixel by pixel.
    #[test]
    fn filters_match_brute_force() {
        let (w, h) = (17usize, 11usize);
        let img = GreyFrame {
            width: w,
            height: h,
            pixels: (0..w * h).map(|i| ((i * 7919) % 13) as f32).collect(),
        };
        let at = |x: isize, y: isize| {
            img.pixels
                [y.clamp(0, h as isize - 1) as usize * w + x.clamp(0, w as isize - 1) as usize]
        };
        let kernel = gaussian_kernel(1.0);
        let half = (kernel.len() / 2) as isize;
        let conv = convolve_2d(&img, &kernel);
        for r in 0..7usize {
            let boxed = box_mean_2d(&img, r);
            let maxed = max_2d(&img, r);
            let ri = r as isize;
            for y in 0..h as isize {
                for x in 0..w as isize {
                    let i = y as usize * w + x as usize;
                    let mut sum = 0.0;
                    let mut max = f32::MIN;
                    for dy in -ri..=ri {
                        for dx in -ri..=ri {
                            sum += at(x + dx, y + dy);
                            let (xx, yy) = (x + dx, y + dy);
                            if xx >= 0 && yy >= 0 && xx < w as isize && yy < h as isize {
                                max = max.max(at(xx, yy));
                            }
                        }
                    }
                    let mean = sum / ((2 * r + 1) * (2 * r + 1)) as f32;
                    assert!((boxed[i] - mean).abs() < 1e-3, "box r {r} ({x}, {y})");
                    assert_eq!(maxed[i], max, "max r {r} ({x}, {y})");
                    if r == 0 {
                        let mut c = 0.0;
                        for (ky, wy) in kernel.iter().enumerate() {
                            for (kx, wx) in kernel.iter().enumerate() {
                                c += wy * wx * at(x + kx as isize - half, y + ky as isize - half);
                            }
                        }
                        assert!((conv[i] - c).abs() < 1e-3, "gauss ({x}, {y})");
                    }
                }
            }
        }
    }

    // Guards the sub-pixel centroid: markers rendered as blurred discs at known centres on
    // an unevenly lit, textured, noisy background are all found, nothing else is, and the
    // centre error is below 0.3 px RMS (issue 16's accuracy target).
    #[test]
    fn rendered_markers_are_found_within_a_third_of_a_pixel() {
        let params = RenderParams::default();
        let centres: Vec<(f64, f64)> = (0..12)
            .map(|k| {
                (
                    80.0 + 65.3 * k as f64 + 0.37 * k as f64,
                    180.0 + 9.7 * ((k as f64) * 0.9).sin(),
                )
            })
            .collect();
        let frames: Vec<GreyFrame> = (0..9)
            .map(|f| {
                let shifted: Vec<(f64, f64)> = centres
                    .iter()
                    .map(|&(x, y)| (x + 3.1 * f as f64, y - 0.7 * f as f64))
                    .collect();
                render_frame(&params, &shifted, f as u64)
            })
            .collect();
        let refs: Vec<&GreyFrame> = frames.iter().collect();
        let bg = background(&refs).expect("background");
        let detect_params = DetectParams::new(params.marker_diameter_px);
        let mut sq = 0.0;
        let mut n = 0;
        for (f, frame) in frames.iter().enumerate() {
            let found = detect(frame, Some(&bg), &detect_params);
            assert_eq!(found.len(), centres.len(), "frame {f}: {found:?}");
            for &(x, y) in &centres {
                let (x, y) = (x + 3.1 * f as f64, y - 0.7 * f as f64);
                let d = found
                    .iter()
                    .map(|d| (d.x_px - x).powi(2) + (d.y_px - y).powi(2))
                    .fold(f64::INFINITY, f64::min);
                sq += d;
                n += 1;
            }
        }
        let rms = (sq / n as f64).sqrt();
        assert!(rms < 0.3, "centre RMS error {rms} px");
    }

    // Guards dark markers (found on the inverted frame) and the region of interest.
    #[test]
    fn dark_markers_and_roi() {
        let params = RenderParams {
            polarity: Polarity::Dark,
            background: 200.0,
            ..RenderParams::default()
        };
        let centres = [(100.0, 100.0), (300.5, 120.25), (700.0, 200.0)];
        let frame = render_frame(&params, &centres, 1);
        let mut p = DetectParams::new(params.marker_diameter_px);
        p.polarity = Polarity::Dark;
        let found = detect(&frame, None, &p);
        assert_eq!(found.len(), 3, "{found:?}");
        p.roi = Some([0, 0, 400, 360]);
        assert_eq!(detect(&frame, None, &p).len(), 2);
    }
}
