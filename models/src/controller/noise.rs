//! Noise for the Euler steps: a small seeded generator (deterministic on every platform) or
//! an external sequence for cross-implementation checks.
//!
//! Generator: xoshiro256** (Blackman and Vigna 2018) seeded by four SplitMix64 outputs of
//! the seed; uniforms `u = (x >> 11) 2^-53`; standard normals by Marsaglia's polar form of
//! Box-Muller: `v1, v2 = 2u - 1` until `0 < s = v1^2 + v2^2 < 1`, then
//! `v1 sqrt(-2 ln(s)/s)` and `v2 sqrt(-2 ln(s)/s)`, used in turn (no trigonometry).
//!
//! Layout of one step's noise (the appendix's six `NoiseVector` rows, `worm_length` values
//! each, tail first): `[ELong, IRight, ILeft, EHoop, IHoopRight, IHoopLeft]`. An external
//! sequence is `steps x 6 x worm_length` standard normals in that order, step-major.

/// Rows of one step's noise, in the order of the appendix's `NoiseVector(:, k)`.
pub const NOISE_ROWS: usize = 6;

/// SplitMix64 (Steele, Lea, Flood 2014), used to expand a seed.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// Starts at `seed`.
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    /// Next output.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

/// xoshiro256** with Box-Muller standard normals.
#[derive(Debug, Clone)]
pub struct NormalRng {
    s: [u64; 4],
    spare: Option<f64>,
}

impl NormalRng {
    /// Seeds the state with four SplitMix64 outputs of `seed`.
    pub fn new(seed: u64) -> Self {
        let mut sm = SplitMix64::new(seed);
        NormalRng {
            s: [sm.next_u64(), sm.next_u64(), sm.next_u64(), sm.next_u64()],
            spare: None,
        }
    }

    /// Next xoshiro256** output.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform on `[0, 1)` with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal.
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let (a, b) = self.polar_pair();
        self.spare = Some(b);
        a
    }

    /// Fills `out` with standard normals: the sequence of repeated [`NormalRng::normal`]
    /// calls, written a pair at a time.
    pub fn fill(&mut self, out: &mut [f64]) {
        let mut rest = out;
        if let Some(z) = self.spare.take() {
            match rest.split_first_mut() {
                Some((first, tail)) => {
                    *first = z;
                    rest = tail;
                }
                None => {
                    self.spare = Some(z);
                    return;
                }
            }
        }
        let mut pairs = rest.chunks_exact_mut(2);
        for pair in &mut pairs {
            let (a, b) = self.polar_pair();
            pair[0] = a;
            pair[1] = b;
        }
        if let [last] = pairs.into_remainder() {
            let (a, b) = self.polar_pair();
            *last = a;
            self.spare = Some(b);
        }
    }

    /// One accepted polar pair `(v1 f, v2 f)`.
    #[inline]
    fn polar_pair(&mut self) -> (f64, f64) {
        loop {
            let v1 = 2.0 * self.uniform() - 1.0;
            let v2 = 2.0 * self.uniform() - 1.0;
            let s = v1 * v1 + v2 * v2;
            if s > 0.0 && s < 1.0 {
                let f = (-2.0 * s.ln() / s).sqrt();
                return (v1 * f, v2 * f);
            }
        }
    }
}

/// `steps x 6 x n` standard normals from [`NormalRng`] seeded with `seed`, in the layout the
/// engine draws them: a seeded run equals a run on this external sequence.
pub fn noise_sequence(seed: u64, steps: usize, n: usize) -> Vec<f64> {
    let mut rng = NormalRng::new(seed);
    let mut out = vec![0.0; steps * NOISE_ROWS * n];
    rng.fill(&mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fill_continues_the_normal_sequence() {
        // Guards that the pairwise fill draws exactly the normal() sequence, odd lengths
        // and the spare included, and pins its first values (seed 1, computed with the
        // one-at-a-time generator before the pairwise fill).
        let mut a = NormalRng::new(1);
        let mut b = NormalRng::new(1);
        let mut got = vec![0.0; 901];
        a.fill(&mut got[..1]);
        a.fill(&mut got[1..2]);
        a.fill(&mut got[2..]);
        let want: Vec<f64> = (0..901).map(|_| b.normal()).collect();
        assert_eq!(got, want);
        assert_eq!(a.normal(), b.normal());
        assert_eq!(got[0], 1.884396104787977);
        assert_eq!(got[1], 0.18978089448693036);
        assert_eq!(got[900], -0.7761222338231248);
        let mut c = NormalRng::new(1);
        let mut v = vec![0.0; 901];
        c.fill(&mut v);
        assert_eq!(c.normal(), -1.4753779782425738);
    }
}
