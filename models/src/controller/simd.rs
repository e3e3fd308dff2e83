//! Run-time dispatch of the controller's hot loops to AVX2 + FMA code.
//!
//! The workspace builds for baseline x86-64 (SSE2), where the loops of one engine step and
//! of the noise generator run two lanes wide and every `mul_add` is a libm call. The
//! functions here compile the same source a second time with AVX2 and FMA enabled and pick
//! that copy when the CPU has both. The arithmetic is the same in both copies (no
//! reassociation, `mul_add` is fused in both), so the choice changes the speed, not the
//! bits.
//!
//! This is the only module of the workspace with `unsafe`: calling a
//! `#[target_feature]` function is unsafe because it is undefined behaviour on a CPU
//! without the feature, and each call is guarded by a run-time check of exactly the
//! features the callee enables.
#![allow(unsafe_code)]

use super::engine::Engine;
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
    rng.generate();
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn generate_avx2_fma(rng: &mut NormalRng) {
    rng.generate();
}

/// One engine step ([`Engine::step_impl`]).
#[inline]
pub(crate) fn engine_step(engine: &mut Engine, t: f64, wie: (f64, f64), noisy: bool) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: the CPU supports AVX2 and FMA, the features `step_avx2_fma` enables.
        unsafe { step_avx2_fma(engine, t, wie, noisy) };
        return;
    }
    engine.step_impl(t, wie, noisy);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn step_avx2_fma(engine: &mut Engine, t: f64, wie: (f64, f64), noisy: bool) {
    engine.step_impl(t, wie, noisy);
}
