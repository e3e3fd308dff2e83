//! Synthetic frames with known marker centres, the ground truth of the detection and
//! linking tests (and of `synth`'s videos): markers as blurred discs on a textured,
//! unevenly lit background with sensor noise, rendered deterministically from a seed.

use super::detect::{GreyFrame, Polarity};

/// What a rendered frame looks like.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderParams {
    /// Frame width, pixels (default 960, the speed target's frame).
    pub width: usize,
    /// Frame height, pixels (default 360).
    pub height: usize,
    /// Apparent marker diameter, pixels (default 9): the disc radius is 0.3 of it and its
    /// edge is blurred over about a pixel, so the spot fades out inside this diameter.
    pub marker_diameter_px: f64,
    /// Marker contrast against the background, grey levels (default 120).
    pub contrast: f32,
    /// Bright or dark markers.
    pub polarity: Polarity,
    /// Mean background level, grey levels (default 60 for bright markers).
    pub background: f32,
    /// Amplitude of the background texture (sinusoids of 40 to 150 px), grey levels
    /// (default 15).
    pub texture: f32,
    /// Brightness change from the left edge to the right, grey levels (default 30: uneven
    /// light).
    pub gradient: f32,
    /// Standard deviation of the sensor noise, grey levels (default 3).
    pub noise_sigma: f32,
}

impl Default for RenderParams {
    fn default() -> Self {
        Self {
            width: 960,
            height: 360,
            marker_diameter_px: 9.0,
            contrast: 120.0,
            polarity: Polarity::Bright,
            background: 60.0,
            texture: 15.0,
            gradient: 30.0,
            noise_sigma: 3.0,
        }
    }
}

/// splitmix64: a small, seedable generator for the noise (the same frame for the same
/// seed on every machine).
struct SplitMix(u64);

impl SplitMix {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1].
    fn unit(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    /// Standard normal (Box-Muller).
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.unit(), self.unit());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// The background without markers or noise at `(x, y)`: level, left-to-right gradient and a
/// fixed texture (the same in every frame: a static scene).
fn scene(p: &RenderParams, x: f64, y: f64) -> f64 {
    let w = p.width.max(1) as f64;
    let texture = (x / 47.0).sin() * (y / 61.0).cos() + 0.6 * ((x + 2.0 * y) / 151.0).sin();
    f64::from(p.background)
        + f64::from(p.gradient) * (x / w - 0.5)
        + f64::from(p.texture) * texture / 1.6
}

/// One marker image: its centre (pixels, y down) and the share of the exposure it is there
/// (1 for a sharp marker; motion blur splits a marker into spots of smaller shares).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spot {
    /// Centre x, pixels.
    pub x_px: f64,
    /// Centre y, pixels, down.
    pub y_px: f64,
    /// Share of the exposure, (0, 1].
    pub weight: f64,
}

/// Renders frames of one scene: the background is computed once (it is static), each
/// frame adds its markers and fresh noise.
#[derive(Debug, Clone)]
pub struct Renderer {
    params: RenderParams,
    scene: Vec<f32>,
    /// Standard normal samples; each frame reads them from its own random offset (a frame's
    /// noise is as random as a fresh draw for detection, at the cost of a copy).
    noise: Vec<f32>,
}

/// Length of the renderer's noise table (2^20 normals, 4 MiB).
const NOISE_TABLE: usize = 1 << 20;

impl Renderer {
    /// The renderer of `params`' scene.
    pub fn new(params: &RenderParams) -> Self {
        let mut scene_px = Vec::with_capacity(params.width * params.height);
        for y in 0..params.height {
            for x in 0..params.width {
                scene_px.push(scene(params, x as f64, y as f64) as f32);
            }
        }
        let mut rng = SplitMix(0x9e3779b97f4a7c15);
        let noise = (0..NOISE_TABLE).map(|_| rng.normal() as f32).collect();
        Self {
            params: params.clone(),
            scene: scene_px,
            noise,
        }
    }

    /// A frame with `spots` (outside ones are cut off), noise drawn from `seed`.
    pub fn render(&self, spots: &[Spot], seed: u64) -> GreyFrame {
        let p = &self.params;
        let mut frame = GreyFrame {
            width: p.width,
            height: p.height,
            pixels: self.scene.clone(),
        };
        let radius = 0.3 * p.marker_diameter_px;
        // Logistic edge of 0.4 px: a disc blurred over about a pixel.
        let edge = 0.4;
        let reach = (radius + 8.0 * edge).ceil() as isize;
        let sign = match p.polarity {
            Polarity::Bright => 1.0,
            Polarity::Dark => -1.0,
        };
        for spot in spots {
            let (cx, cy) = (spot.x_px, spot.y_px);
            if !(cx.is_finite() && cy.is_finite()) {
                continue;
            }
            let (px, py) = (cx.round() as isize, cy.round() as isize);
            let amplitude = sign * f64::from(p.contrast) * spot.weight;
            for y in py - reach..=py + reach {
                for x in px - reach..=px + reach {
                    if x < 0 || y < 0 || x as usize >= p.width || y as usize >= p.height {
                        continue;
                    }
                    let d = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)).sqrt();
                    let cover = 1.0 / (1.0 + ((d - radius) / edge).exp());
                    if let Some(v) = frame.pixels.get_mut(y as usize * p.width + x as usize) {
                        *v += (amplitude * cover) as f32;
                    }
                }
            }
        }
        let mut rng = SplitMix(seed ^ 0x5eed_0f_f4a3e5);
        let sigma = p.noise_sigma;
        let mut at = (rng.next_u64() % (NOISE_TABLE - 4096) as u64) as usize;
        for chunk in frame.pixels.chunks_mut(4096) {
            // A fresh offset every 4096 pixels: no two frames share a long run of noise.
            let len = chunk.len();
            for (v, n) in chunk.iter_mut().zip(&self.noise[at..at + len]) {
                *v += sigma * n;
            }
            at = (rng.next_u64() % (NOISE_TABLE - 4096) as u64) as usize;
        }
        frame
    }
}

/// A frame with markers centred at `centres` (pixels, y down; outside ones are cut off),
/// noise drawn from `seed`.
pub fn render_frame(p: &RenderParams, centres: &[(f64, f64)], seed: u64) -> GreyFrame {
    let spots: Vec<Spot> = centres
        .iter()
        .map(|&(x_px, y_px)| Spot {
            x_px,
            y_px,
            weight: 1.0,
        })
        .collect();
    Renderer::new(p).render(&spots, seed)
}
