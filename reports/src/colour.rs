//! Colour-blind-safe palettes: Okabe-Ito for lines and categories, viridis for sequential
//! heatmaps, a blue-white-vermillion diverging ramp for signed values, and white-to-green /
//! white-to-blue luminance ramps for the E_long / E_circ kymographs of Fig. 38 and 40.
//! Every ramp is monotonic in lightness, so it also reads in greyscale.

use plotters::style::RGBColor;

/// Okabe & Ito (2008), ordered for lines on white: yellow (poor contrast) comes last.
pub const OKABE_ITO: [RGBColor; 7] = [
    RGBColor(0x00, 0x72, 0xB2), // blue
    RGBColor(0xD5, 0x5E, 0x00), // vermillion
    RGBColor(0x00, 0x9E, 0x73), // bluish green
    RGBColor(0xCC, 0x79, 0xA7), // reddish purple
    RGBColor(0xE6, 0x9F, 0x00), // orange
    RGBColor(0x56, 0xB4, 0xE9), // sky blue
    RGBColor(0xF0, 0xE4, 0x42), // yellow
];

/// Measured data is drawn in black, models in the Okabe-Ito colours.
pub const MEASURED: RGBColor = RGBColor(0, 0, 0);

/// Cells without data (NaN) in every heatmap.
pub const NO_DATA: RGBColor = RGBColor(0xBD, 0xBD, 0xBD);

/// The i-th categorical colour (cycles after seven).
pub fn category(i: usize) -> RGBColor {
    OKABE_ITO[i % OKABE_ITO.len()]
}

/// Viridis at 11 evenly spaced stops (matplotlib's `viridis`).
const VIRIDIS: [(u8, u8, u8); 11] = [
    (0x44, 0x01, 0x54),
    (0x48, 0x24, 0x75),
    (0x41, 0x44, 0x87),
    (0x35, 0x5f, 0x8d),
    (0x2a, 0x78, 0x8e),
    (0x21, 0x91, 0x8c),
    (0x22, 0xa8, 0x84),
    (0x44, 0xbf, 0x70),
    (0x7a, 0xd1, 0x51),
    (0xbd, 0xdf, 0x26),
    (0xfd, 0xe7, 0x25),
];

const DIVERGING: [(u8, u8, u8); 3] = [(0x00, 0x72, 0xB2), (0xF7, 0xF7, 0xF7), (0xD5, 0x5E, 0x00)];
const GREEN: [(u8, u8, u8); 3] = [(0xFF, 0xFF, 0xFF), (0x00, 0x9E, 0x73), (0x00, 0x3D, 0x2C)];
const BLUE: [(u8, u8, u8); 3] = [(0xFF, 0xFF, 0xFF), (0x00, 0x72, 0xB2), (0x00, 0x2A, 0x45)];
const BINARY: [(u8, u8, u8); 2] = [(0xEE, 0xEE, 0xEE), (0x00, 0x72, 0xB2)];

/// A colour ramp for heatmaps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ramp {
    /// Sequential, perceptually uniform.
    Viridis,
    /// Signed values: blue (negative), white (zero), vermillion (positive).
    Diverging,
    /// White to green: E_long (Fig. 38, 40).
    Green,
    /// White to blue: E_circ (Fig. 38, 40).
    Blue,
    /// Two classes (e.g. ground contact): light grey, blue.
    Binary,
}

impl Ramp {
    fn stops(self) -> &'static [(u8, u8, u8)] {
        match self {
            Self::Viridis => &VIRIDIS,
            Self::Diverging => &DIVERGING,
            Self::Green => &GREEN,
            Self::Blue => &BLUE,
            Self::Binary => &BINARY,
        }
    }

    /// Colour at `t` in [0, 1] (clamped), linear between stops.
    pub fn at(self, t: f64) -> RGBColor {
        let stops = self.stops();
        let t = if t.is_finite() {
            t.clamp(0.0, 1.0)
        } else {
            0.0
        };
        if self == Self::Binary {
            let (r, g, b) = stops[usize::from(t >= 0.5)];
            return RGBColor(r, g, b);
        }
        let pos = t * (stops.len() - 1) as f64;
        let i = (pos.floor() as usize).min(stops.len() - 2);
        let f = pos - i as f64;
        let lerp = |a: u8, b: u8| (f64::from(a) + (f64::from(b) - f64::from(a)) * f).round() as u8;
        let (a, b) = (stops[i], stops[i + 1]);
        RGBColor(lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
    }
}

/// `#rrggbb`.
pub fn hex(c: RGBColor) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

#[cfg(test)]
mod tests {
    use super::*;

    // Guards the ramp ends: viridis runs dark purple to yellow, the E ramps start at white.
    #[test]
    fn ramp_ends() {
        assert_eq!(hex(Ramp::Viridis.at(0.0)), "#440154");
        assert_eq!(hex(Ramp::Viridis.at(1.0)), "#fde725");
        assert_eq!(hex(Ramp::Green.at(0.0)), "#ffffff");
        assert_eq!(hex(Ramp::Diverging.at(0.5)), "#f7f7f7");
        assert_eq!(hex(Ramp::Binary.at(0.7)), "#0072b2");
        assert_eq!(hex(Ramp::Viridis.at(f64::NAN)), "#440154");
    }
}
