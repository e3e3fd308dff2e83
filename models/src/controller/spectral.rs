//! FFT convolution of the engine's population arrays: the fifteen 65-tap `conv(.., 'same')`
//! calls of one step as four forward and five inverse complex FFTs of length
//! [`FFT_LEN`] (the same sums, reassociated).
//!
//! Two real signals ride in one complex FFT (`x + i y`); a product with the spectrum of a
//! real kernel keeps them apart (the inverse gives `k*x + i k*y`), so no spectra need
//! separating. Inhibition terms that enter a derivative as a sum (`WieCross`, `WieLeft`,
//! `WieRight` terms of eq. 8-2) are summed in the frequency domain before one inverse.
//!
//! `rustfft`'s planner picks its AVX (or SSE, NEON) code at run time. Runs repeat bit for
//! bit on one machine and on machines with the same SIMD level; between levels (an x86-64
//! without AVX against one with it) the sums differ in the last bits (about 1e-16
//! relative, 1e-12 absolute after 1800 steps: the bound of the engine's reference test).

use std::fmt;
use std::sync::Arc;

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

/// FFT length: circular convolution of 150 inputs with a 65-tap kernel aligned on its
/// centre equals MATLAB `'same'` on outputs `0..150` when `len >= 150 + 32 = 182`
/// (wrap-around terms are `>= len - 181` apart); `192 = 2^6 3` factors well.
pub(crate) fn fft_len(n: usize, radius: usize) -> usize {
    let min = n + radius;
    // Smallest 2^a 3^b >= min: short mixed-radix plans.
    let mut best = usize::MAX;
    let mut p3 = 1usize;
    while p3 < 2 * min.max(1) {
        let mut v = p3;
        while v < min {
            v *= 2;
        }
        best = best.min(v);
        p3 *= 3;
    }
    best
}

/// Forward and inverse plans with their scratch space and time-domain staging buffer.
#[derive(Clone)]
pub(crate) struct Spectral {
    len: usize,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
    scratch: Vec<Complex<f64>>,
}

impl fmt::Debug for Spectral {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Spectral").field("len", &self.len).finish()
    }
}

impl Spectral {
    pub(crate) fn new(len: usize) -> Self {
        let mut planner = FftPlanner::<f64>::new();
        let fwd = planner.plan_fft_forward(len);
        let inv = planner.plan_fft_inverse(len);
        let scratch_len = fwd
            .get_inplace_scratch_len()
            .max(inv.get_inplace_scratch_len());
        Spectral {
            len,
            fwd,
            inv,
            scratch: vec![Complex::new(0.0, 0.0); scratch_len],
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// Spectrum of a `2r + 1`-tap kernel centred on index 0 (tap `t` at `t - r` modulo the
    /// length), divided by the length so that the unnormalised inverse gives the
    /// convolution.
    pub(crate) fn kernel(&mut self, taps: &[f64]) -> Vec<Complex<f64>> {
        let len = self.len;
        let r = taps.len() / 2;
        let mut buf = vec![Complex::new(0.0, 0.0); len];
        for (t, &v) in taps.iter().enumerate() {
            buf[(t + len - r) % len].re = v;
        }
        self.fwd.process_with_scratch(&mut buf, &mut self.scratch);
        let scale = 1.0 / len as f64;
        for z in &mut buf {
            *z *= scale;
        }
        buf
    }

    /// `out = FFT(x + i y)`, both zero-padded to the length.
    pub(crate) fn forward_pair(&mut self, x: &[f64], y: &[f64], out: &mut [Complex<f64>]) {
        for ((o, &a), &b) in out.iter_mut().zip(x).zip(y) {
            *o = Complex::new(a, b);
        }
        out[x.len()..].fill(Complex::new(0.0, 0.0));
        self.fwd.process_with_scratch(out, &mut self.scratch);
    }

    /// Inverse FFT of `spec` in place (the real and imaginary parts are the two
    /// convolutions).
    pub(crate) fn inverse(&mut self, spec: &mut [Complex<f64>]) {
        self.inv.process_with_scratch(spec, &mut self.scratch);
    }
}
