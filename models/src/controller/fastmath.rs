//! Branch-free `exp`, `ln` and `cos`/`sin` for the controller's inner loops.
//!
//! libm's functions are opaque calls, so a loop over 150 elements that calls `exp` runs one
//! element at a time. These are plain arithmetic (range reduction, a polynomial in Horner
//! form with `mul_add`, exponent bits), so LLVM vectorises the loops that use them; under
//! [`super::simd`]'s AVX2 + FMA dispatch that is four lanes with fused multiply-adds.
//!
//! Each function is generic over [`Fma`]: [`Fused`] (`mul_add`, one rounding) where the CPU
//! fuses in hardware (the AVX2 + FMA copy, aarch64), [`Unfused`] (multiply, then add) on
//! x86-64 CPUs without FMA, where `mul_add` would be a slow libm call. Runs on machines with
//! FMA therefore give the same bits; without FMA the last bits differ. The un-suffixed
//! public functions use [`Fused`]. Accuracy against libm: within 2 ulp on the ranges used
//! (tested below, both modes).

/// How `a * b + c` is evaluated in the polynomials.
pub trait Fma {
    /// `a * b + c`.
    fn fma(a: f64, b: f64, c: f64) -> f64;
}

/// One rounding: `a.mul_add(b, c)`.
#[derive(Debug, Clone, Copy)]
pub struct Fused;

/// Two roundings: `a * b + c`.
#[derive(Debug, Clone, Copy)]
pub struct Unfused;

impl Fma for Fused {
    #[inline(always)]
    fn fma(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
}

impl Fma for Unfused {
    #[inline(always)]
    fn fma(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
}

/// The mode of code compiled for the build's baseline CPU: fused where the baseline has
/// FMA (aarch64, or x86-64 built with `target-feature=+fma`), unfused otherwise.
#[cfg(any(target_arch = "aarch64", target_feature = "fma"))]
pub type Baseline = Fused;
/// The mode of code compiled for the build's baseline CPU: fused where the baseline has
/// FMA (aarch64, or x86-64 built with `target-feature=+fma`), unfused otherwise.
#[cfg(not(any(target_arch = "aarch64", target_feature = "fma")))]
pub type Baseline = Unfused;

/// `1.5 * 2^52`: adding it to `|x| < 2^51` rounds `x` to an integer (ties to even) held in
/// the low mantissa bits, a branch-free `round` that vectorises without SSE4.1.
const MAGIC: f64 = 6_755_399_441_055_744.0;
const LOG2_E: f64 = std::f64::consts::LOG2_E;
/// `ln 2` split so that `n * LN2_HI` is exact for `|n| < 2^11` (fdlibm's constants).
const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-1;
const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
const ONE_BITS: u64 = 0x3FF0_0000_0000_0000;
const MANTISSA: u64 = 0x000F_FFFF_FFFF_FFFF;

/// The integer `n` of `MAGIC + n` as a float, from its bits.
#[inline(always)]
fn magic_int(t: f64) -> i64 {
    t.to_bits().wrapping_sub(MAGIC.to_bits()) as i64
}

/// The float of a small integer `n`, without an `i64 -> f64` conversion (which AVX2 does
/// not have in vector form).
#[inline(always)]
fn int_to_f64(n: i64) -> f64 {
    f64::from_bits(MAGIC.to_bits().wrapping_add(n as u64)) - MAGIC
}

/// `e^x`: `x = n ln 2 + r`, `|r| <= ln(2)/2`, Taylor polynomial of degree 13 for `e^r`
/// (truncation below 1e-17), times `2^n` from the exponent bits. Arguments are clamped to
/// `[-708, 708]` (the normal range of the result); NaN stays NaN. (A table of `2^(j/32)`
/// would halve the polynomial, but LLVM does not vectorise the table look-up, and the
/// scalar loop is slower.)
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    exp_with::<Fused>(x)
}

/// [`exp`] in mode `F`.
#[inline(always)]
pub fn exp_with<F: Fma>(x: f64) -> f64 {
    let x = if x < -708.0 {
        -708.0
    } else if x > 708.0 {
        708.0
    } else {
        x
    };
    let t = F::fma(x, LOG2_E, MAGIC);
    let n = t - MAGIC;
    let r = F::fma(-n, LN2_HI, x);
    let r = F::fma(-n, LN2_LO, r);
    // 1/k!, k = 13 down to 0.
    let mut p: f64 = 1.0 / 6_227_020_800.0;
    p = F::fma(p, r, 1.0 / 479_001_600.0);
    p = F::fma(p, r, 1.0 / 39_916_800.0);
    p = F::fma(p, r, 1.0 / 3_628_800.0);
    p = F::fma(p, r, 1.0 / 362_880.0);
    p = F::fma(p, r, 1.0 / 40_320.0);
    p = F::fma(p, r, 1.0 / 5_040.0);
    p = F::fma(p, r, 1.0 / 720.0);
    p = F::fma(p, r, 1.0 / 120.0);
    p = F::fma(p, r, 1.0 / 24.0);
    p = F::fma(p, r, 1.0 / 6.0);
    p = F::fma(p, r, 0.5);
    p = F::fma(p, r, 1.0);
    p = F::fma(p, r, 1.0);
    let scale = f64::from_bits(((magic_int(t) + 1023) as u64) << 52);
    p * scale
}

/// `ln u` for a positive normal `u` (the noise generator's uniforms): `u = 2^e m` with
/// `m` in `[sqrt(1/2), sqrt(2))`, `ln m = 2 atanh(s)`, `s = (m - 1)/(m + 1)`, `|s| < 0.172`,
/// odd series to `s^23` (truncation below 1e-18).
#[inline(always)]
pub fn ln_positive(u: f64) -> f64 {
    ln_positive_with::<Fused>(u)
}

/// [`ln_positive`] in mode `F`.
#[inline(always)]
pub fn ln_positive_with<F: Fma>(u: f64) -> f64 {
    let bits = u.to_bits();
    let e = (bits >> 52) as i64 - 1023;
    let m = f64::from_bits((bits & MANTISSA) | ONE_BITS);
    let big = m > std::f64::consts::SQRT_2;
    let m = if big { m * 0.5 } else { m };
    let e = int_to_f64(if big { e + 1 } else { e });
    let f = m - 1.0;
    let s = f / (2.0 + f);
    let z = s * s;
    // 1/(2k + 1), k = 11 down to 0.
    let mut p: f64 = 1.0 / 23.0;
    p = F::fma(p, z, 1.0 / 21.0);
    p = F::fma(p, z, 1.0 / 19.0);
    p = F::fma(p, z, 1.0 / 17.0);
    p = F::fma(p, z, 1.0 / 15.0);
    p = F::fma(p, z, 1.0 / 13.0);
    p = F::fma(p, z, 1.0 / 11.0);
    p = F::fma(p, z, 1.0 / 9.0);
    p = F::fma(p, z, 1.0 / 7.0);
    p = F::fma(p, z, 1.0 / 5.0);
    p = F::fma(p, z, 1.0 / 3.0);
    let ln_m = F::fma(2.0 * s, z * p, 2.0 * s);
    F::fma(e, LN2_HI, F::fma(e, LN2_LO, ln_m))
}

/// `(cos 2 pi v, sin 2 pi v)` for `v` in `[0, 1)` (turns): `v = q/4 + w`, `|w| <= 1/8`,
/// Taylor polynomials of `x = 2 pi w` (`|x| <= pi/4`, truncation below 1e-16), rotated by
/// `q` quarter turns.
#[inline(always)]
pub fn cos_sin_turns(v: f64) -> (f64, f64) {
    cos_sin_turns_with::<Fused>(v)
}

/// [`cos_sin_turns`] in mode `F`.
#[inline(always)]
pub fn cos_sin_turns_with<F: Fma>(v: f64) -> (f64, f64) {
    let t = (v * 4.0) + MAGIC;
    let q = magic_int(t);
    let w = F::fma(t - MAGIC, -0.25, v);
    let x = w * std::f64::consts::TAU;
    let x2 = x * x;
    // sin: (-1)^k / (2k + 1)!, k = 7 down to 0.
    let mut s: f64 = -1.0 / 1_307_674_368_000.0;
    s = F::fma(s, x2, 1.0 / 6_227_020_800.0);
    s = F::fma(s, x2, -1.0 / 39_916_800.0);
    s = F::fma(s, x2, 1.0 / 362_880.0);
    s = F::fma(s, x2, -1.0 / 5_040.0);
    s = F::fma(s, x2, 1.0 / 120.0);
    s = F::fma(s, x2, -1.0 / 6.0);
    let sin = F::fma(x * x2, s, x);
    // cos: (-1)^k / (2k)!, k = 8 down to 0.
    let mut c: f64 = 1.0 / 20_922_789_888_000.0;
    c = F::fma(c, x2, -1.0 / 87_178_291_200.0);
    c = F::fma(c, x2, 1.0 / 479_001_600.0);
    c = F::fma(c, x2, -1.0 / 3_628_800.0);
    c = F::fma(c, x2, 1.0 / 40_320.0);
    c = F::fma(c, x2, -1.0 / 720.0);
    c = F::fma(c, x2, 1.0 / 24.0);
    c = F::fma(c, x2, -0.5);
    let cos = F::fma(c, x2, 1.0);
    let (a, b) = if q & 1 != 0 { (-sin, cos) } else { (cos, sin) };
    if q & 2 != 0 { (-a, -b) } else { (a, b) }
}

/// Appendix `Sigmoid` (eq. 8-1, see [`super::kernels::sigmoid`]) with [`exp_with`]: the
/// engine's form, which vectorises.
#[inline(always)]
pub fn sigmoid_with<F: Fma>(x: f64) -> f64 {
    (1.0 / (1.0 + exp_with::<F>(-(x * 7.0 - 3.0))) - super::kernels::SIGMOID_OFFSET) * 1.05
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        ((a - b) / (b.abs() * f64::EPSILON).max(f64::MIN_POSITIVE)).abs()
    }

    fn exp_worst<F: Fma>() -> f64 {
        let mut worst = 0.0f64;
        for k in -200_000..=200_000 {
            let x = k as f64 * 3.5e-3 + 1e-7;
            worst = worst.max(ulps(exp_with::<F>(x), x.exp()));
        }
        worst
    }

    fn ln_worst<F: Fma>() -> f64 {
        let mut worst = 0.0f64;
        for k in 1..=400_000u64 {
            let u = k as f64 / 400_000.0;
            worst = worst.max(ulps(ln_positive_with::<F>(u), u.ln()));
            let tiny = f64::from_bits(ONE_BITS - k * 7_919_993) * 1e-300;
            worst = worst.max(ulps(ln_positive_with::<F>(tiny), tiny.ln()));
        }
        worst
    }

    fn cos_sin_worst<F: Fma>() -> f64 {
        let mut worst = 0.0f64;
        for k in 0..400_000 {
            let v = k as f64 / 400_000.0;
            let (c, s) = cos_sin_turns_with::<F>(v);
            let x = v * std::f64::consts::TAU;
            worst = worst.max((c - x.cos()).abs()).max((s - x.sin()).abs());
        }
        worst
    }

    #[test]
    fn exp_within_two_ulp_of_libm() {
        // Guards the polynomial and the exponent bits over the sigmoid's range and beyond,
        // fused and unfused.
        for worst in [exp_worst::<Fused>(), exp_worst::<Unfused>()] {
            assert!(worst <= 2.0, "worst {worst} ulp");
        }
        assert_eq!(exp(0.0), 1.0);
        assert!((exp(-708.0) - (-708f64).exp()).abs() <= 2.0 * 2.2e-16 * (-708f64).exp());
        assert_eq!(exp(-1000.0), exp(-708.0));
        assert!(exp(f64::NAN).is_nan());
    }

    #[test]
    fn ln_within_two_ulp_of_libm() {
        // Guards the mantissa split at sqrt(2) and the series, on the uniforms' range.
        for worst in [ln_worst::<Fused>(), ln_worst::<Unfused>()] {
            assert!(worst <= 2.0, "worst {worst} ulp");
        }
        assert_eq!(ln_positive(1.0), 0.0);
    }

    #[test]
    fn cos_sin_turns_match_libm() {
        // Guards the quarter-turn rotation (every quadrant) and the polynomials. libm gets
        // `2 pi v` rounded (up to 4.4e-16 off): the bound covers both errors.
        for worst in [cos_sin_worst::<Fused>(), cos_sin_worst::<Unfused>()] {
            assert!(worst < 1e-15, "worst {worst:e}");
        }
        assert_eq!(cos_sin_turns(0.0), (1.0, 0.0));
        let (c, s) = cos_sin_turns(0.25);
        assert!(c.abs() < 1e-16 && s == 1.0);
    }

    #[test]
    fn sigmoid_with_matches_the_libm_formula() {
        // Guards the engine's sigmoid against the appendix formula with libm's exp.
        for k in -20_000..=20_000 {
            let x = k as f64 * 1e-3;
            let want = super::super::kernels::sigmoid(x);
            for got in [sigmoid_with::<Fused>(x), sigmoid_with::<Unfused>(x)] {
                assert!((got - want).abs() < 4e-16, "x {x}: {got} vs {want}");
            }
        }
    }
}
