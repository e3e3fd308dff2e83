//! Run-time dispatch of the controller's hot loops to AVX2 + FMA code.
//!
//! The workspace builds for baseline x86-64 (SSE2), where the loops of one engine step and
//! of the noise generator run two lanes wide and have no fused multiply-add. The functions
//! here compile the same source a second time with AVX2 and FMA enabled and pick that copy
//! when the CPU has both. The copies differ only in [`super::fastmath::Fma`] mode: fused
//! in the AVX2 copy, [`Baseline`] in the other (fused on aarch64, unfused on x86-64). So
//! every machine with FMA computes the same bits, and x86-64 CPUs without it differ in the
//! last bits (about 1e-16 relative) instead of calling libm's slow software `fma`.
//!
//! This is the only module of the workspace with `unsafe`: calling a
//! `#[target_feature]` function is unsafe because it is undefined behaviour on a CPU
//! without the feature, and each call is guarded by a run-time check of exactly the
//! features the callee enables.
#![allow(unsafe_code)]

use super::engine::Engine;
use super::fastmath::{Baseline, Fused};
use super::noise::NormalRng;

/// Whether this CPU runs the AVX2 + FMA copies (checked once; the standard library caches
/// the CPUID result).
#[inline]
pub(crate) fn has_avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Fills the generator's buffer ([`NormalRng::generate`]).
pub(crate) fn refill_normals(rng: &mut NormalRng) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: the CPU supports AVX2 and FMA, the features `generate_avx2_fma` enables.
        unsafe { generate_avx2_fma(rng) };
        return;
    }
    rng.generate::<Baseline>();
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn generate_avx2_fma(rng: &mut NormalRng) {
    rng.generate::<Fused>();
}

/// One engine step ([`Engine::step_impl`]).
#[inline]
pub(crate) fn engine_step(engine: &mut Engine, t: f64, wie: (f64, f64), noise: Option<&[f64]>) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: the CPU supports AVX2 and FMA, the features `step_avx2_fma` enables.
        unsafe { step_avx2_fma(engine, t, wie, noise) };
        return;
    }
    engine.step_impl::<Baseline>(t, wie, noise);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn step_avx2_fma(engine: &mut Engine, t: f64, wie: (f64, f64), noise: Option<&[f64]>) {
    engine.step_impl::<Fused>(t, wie, noise);
}

#[cfg(test)]
mod tests {
    use super::super::engine::StateArray;
    use super::super::fastmath::Unfused;
    use super::super::params::ControllerParams;
    use super::*;

    #[test]
    fn baseline_and_fused_copies_agree() {
        // Guards the copy this machine does not pick (x86-64 without AVX2 + FMA runs it):
        // 300 noise-free closed-loop steps unfused and fused agree to rounding, and so do
        // their noise draws.
        let p = ControllerParams::closed_loop();
        let mut fused = Engine::new(&p).expect("engine");
        let mut unfused = fused.clone();
        for s in 0..300 {
            let t = 1.0 + s as f64;
            fused.step_impl::<Fused>(t, (p.wie_left, p.wie_right), None);
            unfused.step_impl::<Unfused>(t, (p.wie_left, p.wie_right), None);
        }
        for a in StateArray::ALL {
            let worst = fused
                .state(a)
                .iter()
                .zip(unfused.state(a))
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            assert!(worst < 1e-11, "{}: {worst:e}", a.name());
        }
        let mut f = NormalRng::new(9);
        let mut u = f.clone();
        f.generate::<Fused>();
        u.generate::<Unfused>();
        let (mut zf, mut zu) = (vec![0.0; 512], vec![0.0; 512]);
        f.fill_from_buffer_for_test(&mut zf);
        u.fill_from_buffer_for_test(&mut zu);
        for (a, b) in zf.iter().zip(&zu) {
            assert!((a - b).abs() < 1e-14, "{a} vs {b}");
        }
    }
}
