//! Noise for the Euler steps: a small seeded generator (deterministic on every platform) or
//! an external sequence for cross-implementation checks.
//!
//! Generator: [`LANES`] independent xoshiro256+ streams (Blackman and Vigna 2018; the `+`
//! variant is the one its authors recommend for floating-point output, whose top 52 bits
//! are used), seeded from one SplitMix64 sequence of the seed (lane 0's four state words,
//! then lane 1's, ...). Standard normals by the Box-Muller transform: for each lane, two
//! uniforms `u1 = 2 - (1 + a 2^-52)` in `(0, 1]` and `u2 = b 2^-52` in `[0, 1)` from the
//! top 52 bits of two successive outputs `a`, `b` give `r cos(2 pi u2)` and
//! `r sin(2 pi u2)`, `r = sqrt(-2 ln u1)`. One block is [`LANES`] cosines (lanes in order)
//! then [`LANES`] sines. `ln`, `cos`, `sin` are [`super::fastmath`]'s, so the lanes are
//! vectorised (AVX2 + FMA where the CPU has them) and the sequence is the same bits on
//! every machine.
//!
//! Layout of one step's noise (the appendix's six `NoiseVector` rows, `worm_length` values
//! each, tail first): `[ELong, IRight, ILeft, EHoop, IHoopRight, IHoopLeft]`. An external
//! sequence is `steps x 6 x worm_length` standard normals in that order, step-major.

use super::fastmath::{Fma, cos_sin_turns_with, ln_positive_with};
use super::simd;

/// Rows of one step's noise, in the order of the appendix's `NoiseVector(:, k)`.
pub const NOISE_ROWS: usize = 6;

/// Independent xoshiro256+ streams, one Box-Muller pair each per block.
pub const LANES: usize = 8;

/// Blocks generated per refill of the internal buffer.
const BLOCKS: usize = 32;
const BUFFER: usize = 2 * LANES * BLOCKS;
const ONE_BITS: u64 = 0x3FF0_0000_0000_0000;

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

/// [`LANES`] xoshiro256+ streams with Box-Muller standard normals, buffered.
#[derive(Debug, Clone)]
pub struct NormalRng {
    /// State word `w` of lane `l` at `[w][l]` (lanes side by side, for vector registers).
    s: [[u64; LANES]; 4],
    buffer: Box<[f64; BUFFER]>,
    /// Next unused value in `buffer` (`BUFFER` when empty).
    pos: usize,
}

impl NormalRng {
    /// Seeds lane `l`'s state with SplitMix64 outputs `4l .. 4l + 3` of `seed`.
    pub fn new(seed: u64) -> Self {
        let mut sm = SplitMix64::new(seed);
        let mut s = [[0u64; LANES]; 4];
        for l in 0..LANES {
            for word in &mut s {
                word[l] = sm.next_u64();
            }
        }
        NormalRng {
            s,
            buffer: Box::new([0.0; BUFFER]),
            pos: BUFFER,
        }
    }

    /// A standard normal.
    pub fn normal(&mut self) -> f64 {
        if self.pos == BUFFER {
            self.refill();
        }
        let z = self.buffer[self.pos];
        self.pos += 1;
        z
    }

    /// Fills `out` with standard normals: the sequence of repeated [`NormalRng::normal`]
    /// calls.
    pub fn fill(&mut self, out: &mut [f64]) {
        let mut rest = out;
        while !rest.is_empty() {
            if self.pos == BUFFER {
                self.refill();
            }
            let take = rest.len().min(BUFFER - self.pos);
            let (head, tail) = rest.split_at_mut(take);
            head.copy_from_slice(&self.buffer[self.pos..self.pos + take]);
            self.pos += take;
            rest = tail;
        }
    }

    /// The buffer as generated, without refilling (for tests comparing modes).
    #[cfg(test)]
    pub(crate) fn fill_from_buffer_for_test(&self, out: &mut [f64]) {
        out.copy_from_slice(&self.buffer[..out.len()]);
    }

    fn refill(&mut self) {
        simd::refill_normals(self);
        self.pos = 0;
    }

    /// One xoshiro256+ output per lane.
    #[inline(always)]
    fn next_lanes(&mut self) -> [u64; LANES] {
        let [s0, s1, s2, s3] = &mut self.s;
        let mut out = [0u64; LANES];
        for l in 0..LANES {
            out[l] = s0[l].wrapping_add(s3[l]);
            let t = s1[l] << 17;
            s2[l] ^= s0[l];
            s3[l] ^= s1[l];
            s1[l] ^= s2[l];
            s0[l] ^= s3[l];
            s2[l] ^= t;
            // rotate_left(45) spelled as shifts: LLVM keeps this in vector registers,
            // while its rotate intrinsic fell back to scalar `rol` per lane.
            s3[l] = (s3[l] << 45) | (s3[l] >> 19);
        }
        out
    }

    /// Generates the whole buffer; inlined into [`simd::refill_normals`]'s variants.
    #[inline(always)]
    pub(crate) fn generate<F: Fma>(&mut self) {
        for b in 0..BLOCKS {
            let a = self.next_lanes();
            let c = self.next_lanes();
            let (cos_half, sin_half) =
                self.buffer[b * 2 * LANES..(b + 1) * 2 * LANES].split_at_mut(LANES);
            for l in 0..LANES {
                let u1 = 2.0 - f64::from_bits((a[l] >> 12) | ONE_BITS);
                let u2 = f64::from_bits((c[l] >> 12) | ONE_BITS) - 1.0;
                let r = (-2.0 * ln_positive_with::<F>(u1)).sqrt();
                let (cos, sin) = cos_sin_turns_with::<F>(u2);
                cos_half[l] = r * cos;
                sin_half[l] = r * sin;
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
        // Guards that fill draws exactly the normal() sequence whatever the chunking (odd
        // lengths, buffer boundaries), and pins its first values and the seeding.
        let mut a = NormalRng::new(1);
        let mut b = NormalRng::new(1);
        let mut got = vec![0.0; 1901];
        a.fill(&mut got[..1]);
        a.fill(&mut got[1..2]);
        a.fill(&mut got[2..515]);
        a.fill(&mut got[515..]);
        let want: Vec<f64> = (0..1901).map(|_| b.normal()).collect();
        assert_eq!(got, want);
        assert_eq!(a.normal(), b.normal());
        // By hand from the documented construction: lane 0's first outputs.
        let mut sm = SplitMix64::new(1);
        let w: Vec<u64> = (0..4).map(|_| sm.next_u64()).collect();
        let out1 = w[0].wrapping_add(w[3]);
        let t = w[1] << 17;
        let (mut s0, mut s1, mut s2, mut s3) = (w[0], w[1], w[2], w[3]);
        s2 ^= s0;
        s3 ^= s1;
        s1 ^= s2;
        s0 ^= s3;
        s2 ^= t;
        s3 = s3.rotate_left(45);
        let _ = s1;
        let _ = s2;
        let out2 = s0.wrapping_add(s3);
        let u1 = 2.0 - f64::from_bits((out1 >> 12) | ONE_BITS);
        let u2 = f64::from_bits((out2 >> 12) | ONE_BITS) - 1.0;
        let r = (-2.0 * u1.ln()).sqrt();
        let angle = u2 * std::f64::consts::TAU;
        assert!(
            (got[0] - r * angle.cos()).abs() < 1e-14,
            "{} vs {}",
            got[0],
            r * angle.cos()
        );
        assert!((got[LANES] - r * angle.sin()).abs() < 1e-14);
    }

    #[test]
    fn normals_have_standard_moments_and_distribution() {
        // Guards the transform: mean 0, variance 1, skew 0, kurtosis 3, and the CDF at nine
        // points, each within five standard errors of 2^21 draws.
        let n = 1 << 21;
        let mut z = vec![0.0; n];
        NormalRng::new(42).fill(&mut z);
        let nf = n as f64;
        let mean = z.iter().sum::<f64>() / nf;
        let m2 = z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / nf;
        let m3 = z.iter().map(|v| (v - mean).powi(3)).sum::<f64>() / nf;
        let m4 = z.iter().map(|v| (v - mean).powi(4)).sum::<f64>() / nf;
        assert!(mean.abs() < 5.0 / nf.sqrt(), "mean {mean}");
        assert!((m2 - 1.0).abs() < 5.0 * (2.0 / nf).sqrt(), "variance {m2}");
        assert!(m3.abs() < 5.0 * (6.0 / nf).sqrt(), "skew {m3}");
        assert!((m4 - 3.0).abs() < 5.0 * (96.0 / nf).sqrt(), "kurtosis {m4}");
        z.sort_by(f64::total_cmp);
        // Phi(q) = erfc(-q / sqrt 2) / 2, evaluated with Python's math.erfc.
        for (q, p) in [
            (-3.0, 0.001_349_898_031_630_095_7),
            (-2.0, 0.022_750_131_948_179_22),
            (-1.0, 0.158_655_253_931_457_07),
            (-0.5, 0.308_537_538_725_986_9),
            (0.0, 0.5),
            (0.5, 0.691_462_461_274_013_1),
            (1.0, 0.841_344_746_068_542_9),
            (2.0, 0.977_249_868_051_820_8),
            (3.0, 0.998_650_101_968_369_9),
        ] {
            let below = z.partition_point(|v| *v < q) as f64 / nf;
            let sd = (p * (1.0 - p) / nf).sqrt();
            assert!(
                (below - p).abs() < 5.0 * sd,
                "P(z < {q}) = {below}, want {p}"
            );
        }
        let lanes_differ = {
            let mut r = NormalRng::new(3);
            let mut v = vec![0.0; 2 * LANES];
            r.fill(&mut v);
            (1..LANES).all(|l| v[l] != v[0])
        };
        assert!(lanes_differ);
    }
}
