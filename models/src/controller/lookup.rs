//! The posture of one braided-mesh element (eq. 8-4 to 8-6) as the appendix solves it:
//! `LengthSolver2` and the `KinLookup` table built from it.

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::brent::BrentRoot;

use std::sync::{Arc, Mutex, OnceLock};

use super::ControllerError;

/// `a = 2 sqrt(1.5^2 - 0.5^2)`, the appendix's ratio of resting height to resting length.
pub fn height_ratio() -> f64 {
    2.0 * (1.5f64 * 1.5 - 0.5 * 0.5).sqrt()
}

/// Appendix `ForceSum` (eq. 8-6 as re-derived by K. Daltorio): the virtual-work residual of
/// an element of rest length `l` and length `x` under the horizontal (lengthwise muscle)
/// force `f1` and the vertical (hoop muscle) force `fc`, with spring constant `a_spring`:
/// `tan((x - l) pi/(2l)) A + F1 - Fc (l + x)/sqrt((1 + a^2) l^2 - (x + l)^2)`.
pub fn force_sum(f1: f64, fc: f64, a_spring: f64, l: f64, x: f64) -> f64 {
    let a = height_ratio();
    ((x - l) * (std::f64::consts::PI / 2.0) / l).tan() * a_spring + f1
        - fc * (l + x) / ((1.0 + a * a) * l * l - (x + l) * (x + l)).sqrt()
}

/// The bracket `[0.01, 2l - 0.06]` of the appendix's `fzero` call.
pub fn bracket(l: f64) -> (f64, f64) {
    (0.01, l * 2.0 - 0.06)
}

struct Residual {
    f1: f64,
    fc: f64,
    a_spring: f64,
    l: f64,
}

impl CostFunction for Residual {
    type Param = f64;
    type Output = f64;
    fn cost(&self, x: &f64) -> Result<f64, argmin::core::Error> {
        Ok(force_sum(self.f1, self.fc, self.a_spring, self.l, *x))
    }
}

/// Appendix `LengthSolver2(F1, Fc, A, L)`: the element length `x` in `[0.01, 2L - 0.06]`
/// where [`force_sum`] vanishes, by Brent's method (argmin `BrentRoot`, tolerance 0: it
/// stops at twice machine precision of the root, like MATLAB's `fzero`).
pub fn length_solver2(f1: f64, fc: f64, a_spring: f64, l: f64) -> Result<f64, ControllerError> {
    let (lo, hi) = bracket(l);
    let fail = |reason: String| ControllerError::LengthSolver { f1, fc, reason };
    let solver = BrentRoot::new(lo, hi, 0.0);
    let problem = Residual {
        f1,
        fc,
        a_spring,
        l,
    };
    let result = Executor::new(problem, solver)
        .configure(|s| s.max_iters(200))
        .run()
        .map_err(|e| fail(e.to_string()))?;
    let state = result.state();
    let x = *state
        .get_param()
        .ok_or_else(|| fail("no root returned".into()))?;
    if !x.is_finite() {
        return Err(fail(format!("root {x} is not finite")));
    }
    Ok(x)
}

/// Appendix `KinLookup`: `res x res` table,
/// `KinLookup(j, k) = LengthSolver2((j - 1)/res, (k - 1)/res, A, L)`; row `j` is the
/// lengthwise force (from `ELong`), column `k` the hoop force (from `EHoop`).
#[derive(Debug, Clone, PartialEq)]
pub struct KinLookup {
    res: usize,
    /// Row-major `res x res`, `table[(j - 1) * res + (k - 1)]`.
    table: Vec<f64>,
}

impl KinLookup {
    /// Builds the table by solving every entry.
    pub fn new(res: usize, a_spring: f64, rest_length: f64) -> Result<Self, ControllerError> {
        let mut table = Vec::with_capacity(res * res);
        for j in 1..=res {
            for k in 1..=res {
                table.push(length_solver2(
                    (j - 1) as f64 / res as f64,
                    (k - 1) as f64 / res as f64,
                    a_spring,
                    rest_length,
                )?);
            }
        }
        Ok(KinLookup { res, table })
    }

    /// Table size per axis (`KinRes`).
    pub fn res(&self) -> usize {
        self.res
    }

    /// The table for `(res, a_spring, rest_length)`, built once per process and shared:
    /// it costs 900 root solves (0.7 ms), as much as a tenth of a run, and every run of a
    /// sweep or a batch asks for the same one.
    pub fn shared(
        res: usize,
        a_spring: f64,
        rest_length: f64,
    ) -> Result<Arc<Self>, ControllerError> {
        type Key = (usize, u64, u64);
        static CACHE: OnceLock<Mutex<Vec<(Key, Arc<KinLookup>)>>> = OnceLock::new();
        let key = (res, a_spring.to_bits(), rest_length.to_bits());
        let cache = CACHE.get_or_init(|| Mutex::new(Vec::new()));
        if let Some(hit) = cache.lock().ok().and_then(|c| {
            c.iter()
                .find(|(k, _)| *k == key)
                .map(|(_, t)| Arc::clone(t))
        }) {
            return Ok(hit);
        }
        // Built outside the lock; two threads racing here build the same table twice.
        let table = Arc::new(KinLookup::new(res, a_spring, rest_length)?);
        if let Ok(mut c) = cache.lock() {
            // A handful of distinct tables at most in practice; keep the newest 16.
            if c.len() >= 16 {
                c.remove(0);
            }
            c.push((key, Arc::clone(&table)));
        }
        Ok(table)
    }

    /// `KinLookup(j, k)` with the appendix's 1-based indices.
    #[inline(always)]
    pub fn get(&self, j: usize, k: usize) -> f64 {
        self.table[(j - 1) * self.res + (k - 1)]
    }

    /// The appendix's look-up for one element: `jj = round(max(ELong * res, 1))`,
    /// `kk = round(max(EHoop * res, 1))` (MATLAB `round`, half away from zero), clamped to
    /// the table (the clip keeps E <= 1, so the clamp only guards against `MaxOutput > 1`).
    #[inline(always)]
    pub fn lookup(&self, e_long: f64, e_hoop: f64) -> f64 {
        self.table[self.index(e_long, e_hoop) as usize]
    }

    /// Row-major table index `(jj - 1) res + (kk - 1)` of [`KinLookup::lookup`], in `i32`
    /// arithmetic so that a loop over elements vectorises.
    #[inline(always)]
    fn index(&self, e_long: f64, e_hoop: f64) -> u32 {
        let r = self.res as f64;
        let jj = (e_long * r).max(1.0).round().min(r) as i32;
        let kk = (e_hoop * r).max(1.0).round().min(r) as i32;
        ((jj - 1) * self.res as i32 + (kk - 1)) as u32
    }

    /// [`KinLookup::lookup`] of every element pair: `out[i] = lookup(e_long[i], e_hoop[i])`.
    /// The table indices are computed first in a loop that vectorises (the rounding and the
    /// conversion to `i32`), then read; `index` is scratch of the same length.
    #[inline(always)]
    pub fn lookup_slices(
        &self,
        e_long: &[f64],
        e_hoop: &[f64],
        index: &mut [u32],
        out: &mut [f64],
    ) {
        let n = out
            .len()
            .min(e_long.len())
            .min(e_hoop.len())
            .min(index.len());
        for ((ix, &e), &h) in index[..n].iter_mut().zip(&e_long[..n]).zip(&e_hoop[..n]) {
            *ix = self.index(e, h);
        }
        let last = self.table.len() - 1;
        for (o, &ix) in out[..n].iter_mut().zip(&index[..n]) {
            *o = self.table[(ix as usize).min(last)];
        }
    }

    /// The table, row-major.
    pub fn as_slice(&self) -> &[f64] {
        &self.table
    }
}
