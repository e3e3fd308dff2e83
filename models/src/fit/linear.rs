//! The linear parameters in closed form (variable projection): the centred sums of the
//! model basis and the constrained least-squares solution of each variant.

use super::engine::{Engine, Nonlinear, Subset};
use super::problem::Variant;

/// Linear solution for fixed nonlinear unknowns, with `Q_strain >= 0`: a strain efficiency
/// below zero would mean the markers move against the strain wave, and such a solution is
/// the same wave half a cycle off (the cam-phase search used to end there for three-wave
/// simulations, with a worse fit). On the bound, `q_slip` is undefined (NaN).
#[derive(Debug, Clone, Copy)]
pub(super) struct Linear {
    pub(super) q_strain: f64,
    pub(super) q_slip: f64,
    pub(super) rss: f64,
}

/// Per-marker raw sums for the centred normal equations.
#[derive(Debug, Default, Clone, Copy)]
struct Sums {
    n: f64,
    a: f64,
    b: f64,
    y: f64,
    aa: f64,
    ab: f64,
    bb: f64,
    ay: f64,
    by: f64,
    yy: f64,
}

impl Sums {
    /// Adds one sample's basis values `a`, `b` and position `y`.
    #[inline]
    fn add(&mut self, a: f64, b: f64, y: f64) {
        self.n += 1.0;
        self.a += a;
        self.b += b;
        self.y += y;
        self.aa += a * a;
        self.ab += a * b;
        self.bb += b * b;
        self.ay += a * y;
        self.by += b * y;
        self.yy += y * y;
    }
}

/// Centred cross products summed over markers.
#[derive(Debug, Default, Clone, Copy)]
struct Centred {
    aa: f64,
    ab: f64,
    bb: f64,
    ay: f64,
    by: f64,
    yy: f64,
}

impl Centred {
    /// Adds one marker's sums, centred about its means.
    fn add(&mut self, s: &Sums) {
        if s.n < 1.0 {
            return;
        }
        let (ma, mb, my) = (s.a / s.n, s.b / s.n, s.y / s.n);
        self.aa += s.aa - s.n * ma * ma;
        self.ab += s.ab - s.n * ma * mb;
        self.bb += s.bb - s.n * mb * mb;
        self.ay += s.ay - s.n * ma * my;
        self.by += s.by - s.n * mb * my;
        self.yy += s.yy - s.n * my * my;
    }
}

impl Engine<'_> {
    /// The linear parameters and residual sum of squares at `nl` on the samples of `subset`.
    pub(super) fn solve(&self, nl: &Nonlinear, subset: Subset) -> Option<Linear> {
        let wave = self.wave_for(nl.eps_floor);
        let index = match subset {
            Subset::Scan => &self.scan,
            Subset::Search => &self.search,
            Subset::All => &self.full,
        };
        let mut c = Centred::default();
        for (marker, samples) in self.problem.markers.iter().zip(index) {
            let mut s = Sums::default();
            // Sums about the first sample's values: the centred cross products are shift
            // invariant, and the shift keeps cancellation out of them.
            let Some(&first) = samples.first() else {
                continue;
            };
            let (a0, b0) = self.basis(&wave, nl, marker.phase_rad, self.problem.time_s[first]);
            let y0 = marker.x_m[first];
            for &i in samples {
                let (a, b) = self.basis(&wave, nl, marker.phase_rad, self.problem.time_s[i]);
                s.add(a - a0, b - b0, marker.x_m[i] - y0);
            }
            c.add(&s);
        }
        self.linear(&c)
    }

    /// Closed-form linear parameters from the centred sums. Model `y = off + q A - q s B`.
    fn linear(&self, c: &Centred) -> Option<Linear> {
        let tiny = 1e-300;
        match self.variant {
            Variant::Slip => {
                // z = y - A = off - s B
                let zz = c.yy - 2.0 * c.ay + c.aa;
                let zb = c.by - c.ab;
                if c.bb <= tiny {
                    return None;
                }
                let slope = zb / c.bb;
                Some(Linear {
                    q_strain: 1.0,
                    q_slip: -slope,
                    rss: (zz - slope * zb).max(0.0),
                })
            }
            Variant::Strain => {
                if c.aa <= tiny {
                    return None;
                }
                // Q_strain >= 0 (see `Linear`): the constrained optimum of a quadratic in one
                // unknown is its clamped vertex.
                let q = (c.ay / c.aa).max(0.0);
                Some(Linear {
                    q_strain: q,
                    q_slip: 0.0,
                    rss: (c.yy - q * c.ay).max(0.0),
                })
            }
            Variant::Both | Variant::BothClip => {
                let det = c.aa * c.bb - c.ab * c.ab;
                if !(det.abs() > 1e-12 * (c.aa * c.bb).abs().max(tiny)) {
                    return None;
                }
                let q = (c.ay * c.bb - c.by * c.ab) / det;
                if q <= 0.0 {
                    // The unconstrained optimum lies at Q_strain <= 0, so the constrained one
                    // is on the bound Q_strain = 0: a pure drift `g B`. Its cost is
                    // continuous across the bound, which steers the search back to cam
                    // phases where the data follow the strain wave.
                    if c.bb <= tiny {
                        return None;
                    }
                    return Some(Linear {
                        q_strain: 0.0,
                        q_slip: f64::NAN,
                        rss: (c.yy - c.by * c.by / c.bb).max(0.0),
                    });
                }
                let g = (c.by * c.aa - c.ay * c.ab) / det; // g = -q s
                let rss = (c.yy - q * c.ay - g * c.by).max(0.0);
                let q_slip = if q.abs() > tiny { -g / q } else { f64::NAN };
                Some(Linear {
                    q_strain: q,
                    q_slip,
                    rss,
                })
            }
        }
    }
}
