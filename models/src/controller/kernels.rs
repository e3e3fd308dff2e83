//! Kernels and fixed profiles of the appendix controller: the generalized logistic, the
//! Gaussian convolution kernels (`longFlatOffsetHat`), MATLAB `conv(u, v, 'same')`, and the
//! boundary and blending profiles built before the time loop. Indices in comments are the
//! appendix's 1-based ones; the vectors here are 0-based (`v[i - 1]`).

/// Appendix `Sigmoid`: `(1/(1 + exp(-(7x - 3))) - 1/(1 + exp(3))) * 1.05`, the generalized
/// logistic of eq. 8-1 (`sigma(0) = 0`, range `(-0.0498, 1.0002)`), with libm's `exp`. The
/// engine uses [`super::fastmath::sigmoid_with`], the same formula with a vectorising
/// `exp` (within 4e-16 of this one).
pub fn sigmoid(x: f64) -> f64 {
    (1.0 / (1.0 + (-(x * 7.0 - 3.0)).exp()) - SIGMOID_OFFSET) * 1.05
}

/// `1/(1 + exp(3))`, the offset that puts `sigmoid(0)` at zero.
pub(crate) const SIGMOID_OFFSET: f64 = 0.047_425_873_177_566_78;

/// Appendix `longFlatOffsetHat(se, r, shift)`: `2r + 1` taps
/// `out(j) = exp(-((j - r - 1 - shift)^2)/se)`, normalised to sum 1.
pub fn long_flat_offset_hat(spread: f64, radius: usize, shift: f64) -> Vec<f64> {
    let r = radius as f64;
    let mut out: Vec<f64> = (1..=2 * radius + 1)
        .map(|j| {
            let d = j as f64 - r - 1.0 - shift;
            (-(d * d) / spread).exp()
        })
        .collect();
    let sum: f64 = out.iter().sum();
    for v in &mut out {
        *v /= sum;
    }
    out
}

use super::fastmath::Fma;

/// MATLAB `conv(u, v, 'same')` (and `conv2` on row vectors) for an odd-length kernel:
/// `out(i) = sum_m u(m) v(i - m + (len(v)+1)/2)`, zero outside `u`. Reference version
/// allocating its result; the engine uses [`Conv`] on padded buffers.
pub fn conv_same(u: &[f64], v: &[f64]) -> Vec<f64> {
    let half = v.len() / 2;
    let n = u.len();
    (0..n)
        .map(|i| {
            let mut acc = 0.0;
            for (t, &vt) in v.iter().enumerate() {
                // u index = i + half - t
                let m = i as isize + half as isize - t as isize;
                if m >= 0 && (m as usize) < n {
                    acc += vt * u[m as usize];
                }
            }
            acc
        })
        .collect()
}

/// A kernel prepared for fast `'same'` convolution of zero-padded inputs: reversed, so the
/// output is a correlation `out[i] = sum_s rev[s] * padded[i + s]` over contiguous memory.
#[derive(Debug, Clone)]
pub(crate) struct Conv {
    rev: Vec<f64>,
}

/// Outputs computed together in registers (8 doubles = 4 SSE2 registers per accumulator
/// set; two sets, even and odd taps, keep eight independent add chains in flight).
const BLOCK: usize = 8;

impl Conv {
    pub(crate) fn new(kernel: &[f64]) -> Self {
        Conv {
            rev: kernel.iter().rev().copied().collect(),
        }
    }

    /// Extra zeros [`Conv::apply`] wants after a padded input of `n` samples so that every
    /// output block, the last one included, runs the vectorised loop.
    pub(crate) fn tail_room(n: usize) -> usize {
        n.next_multiple_of(BLOCK) - n
    }

    /// `out[i] = conv(u, kernel, 'same')[i]`, where `padded` is `u` with `len(kernel)/2`
    /// zeros before and at least as many after (`padded.len() >= out.len() + len(kernel) -
    /// 1`; with [`Conv::tail_room`] more, the last partial block is computed whole into a
    /// scratch block instead of one output at a time). The sum runs over even and odd taps
    /// separately, added at the end.
    #[inline(always)]
    pub(crate) fn apply<F: Fma>(&self, padded: &[f64], out: &mut [f64]) {
        let k = &self.rev;
        let n = out.len();
        debug_assert!(padded.len() >= n + k.len() - 1);
        let mut i = 0;
        while i + BLOCK <= n {
            let block = self.block::<F>(&padded[i..i + BLOCK + k.len() - 1]);
            out[i..i + BLOCK].copy_from_slice(&block);
            i += BLOCK;
        }
        if i == n {
            return;
        }
        if padded.len() >= i + BLOCK + k.len() - 1 {
            let block = self.block::<F>(&padded[i..i + BLOCK + k.len() - 1]);
            out[i..].copy_from_slice(&block[..n - i]);
            return;
        }
        for (o, j) in out[i..].iter_mut().zip(i..) {
            let mut acc = 0.0;
            for (s, &ks) in k.iter().enumerate() {
                acc = F::fma(ks, padded[j + s], acc);
            }
            *o = acc;
        }
    }

    /// `BLOCK` outputs from `src = padded[i .. i + BLOCK + len(kernel) - 1]`.
    #[inline(always)]
    fn block<F: Fma>(&self, src: &[f64]) -> [f64; BLOCK] {
        let k = &self.rev;
        let pairs = k.len() / 2;
        let mut even = [0.0f64; BLOCK];
        let mut odd = [0.0f64; BLOCK];
        for s in 0..pairs {
            let (k0, k1) = (k[2 * s], k[2 * s + 1]);
            let w0 = &src[2 * s..2 * s + BLOCK];
            let w1 = &src[2 * s + 1..2 * s + 1 + BLOCK];
            for b in 0..BLOCK {
                even[b] = F::fma(k0, w0[b], even[b]);
                odd[b] = F::fma(k1, w1[b], odd[b]);
            }
        }
        if k.len() % 2 == 1 {
            let s = k.len() - 1;
            let w = &src[s..s + BLOCK];
            for b in 0..BLOCK {
                even[b] = F::fma(k[s], w[b], even[b]);
            }
        }
        let mut out = [0.0f64; BLOCK];
        for b in 0..BLOCK {
            out[b] = even[b] + odd[b];
        }
        out
    }
}

/// Appendix `BoundaryCondLR`, the soft end of the excitatory layers (ch. 8.2):
/// `((i - 1)/LRSpread)^1.3` for `i = 1..LRSpread`, `(-(i - n)/LRSpread)^1.3` for
/// `i = n down to n - LRSpread`, 1 elsewhere.
pub fn boundary_lr(n: usize, lr_spread: usize) -> Vec<f64> {
    let mut b = vec![1.0; n];
    let s = lr_spread as f64;
    for i in 1..=lr_spread.min(n) {
        b[i - 1] = ((i as f64 - 1.0) / s).powf(1.3);
    }
    let lo = n.saturating_sub(lr_spread).max(1);
    for i in (lo..=n).rev() {
        b[i - 1] = (-(i as f64 - n as f64) / s).powf(1.3);
    }
    b
}

/// Appendix `MechBoundaryCond` (exponent 4, head ramp `head` = 40) and `MechBoundaryCond2`
/// (exponents 3 and 6, ramp 80): the taper of the segment heights at both ends; the last
/// `circumcision` elements (the head populations without muscles) are 0.
fn mech_profile(n: usize, circumcision: usize, ramp: usize, p_ramp: i32, p_end: i32) -> Vec<f64> {
    let mut b = vec![1.0; n];
    for i in 1..=ramp.min(n) {
        b[i - 1] = ((i as f64 - 1.0) / ramp as f64).powi(p_ramp);
    }
    let end = n.saturating_sub(circumcision);
    let lo = end.saturating_sub(30).max(1);
    for i in (lo..=end).rev() {
        if i >= 1 {
            b[i - 1] = (-(i as f64 - end as f64) / 30.0).powi(p_end);
        }
    }
    for i in end.max(1)..=n {
        b[i - 1] = 0.0;
    }
    b
}

/// Appendix `MechBoundaryCond`, applied to `HML`.
pub fn mech_boundary(n: usize, circumcision: usize) -> Vec<f64> {
    mech_profile(n, circumcision, 40, 4, 4)
}

/// Appendix `MechBoundaryCond2`, applied to `HML2` (only used to find the widest segment in
/// the motion analysis).
pub fn mech_boundary2(n: usize, circumcision: usize) -> Vec<f64> {
    mech_profile(n, circumcision, 80, 3, 6)
}

/// Appendix `Decrement` (the `[G]` profile of eq. 8-3, CPG share; the sensory share is
/// `1 - G`): `DecMin + (1.8 (i - n DecCenter))^4 / (1.4 n DecCenter)^4` for
/// `i = DecStart..n`, clamped to `[DecMin, DecMax]`, then reversed (`fliplr`) so the head
/// (element n) is pure network.
pub fn decrement(
    n: usize,
    dec_start: usize,
    dec_center: f64,
    dec_min: f64,
    dec_max: f64,
) -> Vec<f64> {
    let mut d = vec![1.0; n];
    let c = n as f64 * dec_center;
    for i in dec_start.max(1)..=n {
        d[i - 1] = dec_min + 1.0 * (1.8 * (i as f64 - c)).powi(4) / (1.4 * c).powi(4);
    }
    for v in &mut d {
        *v = v.max(dec_min).min(dec_max);
    }
    d.reverse();
    d
}
