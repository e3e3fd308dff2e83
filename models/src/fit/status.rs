//! Whether a fit can be trusted: convergence, and plausibility of the converged numbers.

use super::linear::Linear;
use super::problem::Variant;
use super::result::FitResult;

/// Whether a fit can be trusted.
#[derive(Debug, Clone, PartialEq)]
pub enum FitStatus {
    /// The solver met its tolerance.
    Converged,
    /// The solver stopped for another reason (stated); its numbers must not be reported.
    NotConverged(String),
    /// The solver converged to numbers that cannot describe the robot (stated: a
    /// non-finite residual, a slip or strain factor far outside its physical range); they
    /// must not be reported either.
    Rejected(String),
}

/// Ranges outside which a fitted factor is nonsense rather than an unusual trial: ten
/// times the unit scale of both factors. They are wide on purpose: the simulation of
/// ch. 7 legitimately fits `Q_slip` near 3 (a body that slips back more than the strain
/// wave carries it forward), so only numbers no trial can produce are rejected.
pub const Q_STRAIN_RANGE: (f64, f64) = (0.0, 10.0);
/// See [`Q_STRAIN_RANGE`].
pub const Q_SLIP_RANGE: (f64, f64) = (-10.0, 10.0);

/// A number for a message: plain, or in exponent form when it is huge.
fn show(v: f64) -> String {
    if v.is_finite() && v.abs() >= 1e6 {
        format!("{v:.3e}")
    } else {
        format!("{v}")
    }
}

/// Why a converged result is nonsense, or `None` when it is plausible: residuals and
/// parameters must be finite and the factors inside [`Q_STRAIN_RANGE`] / [`Q_SLIP_RANGE`].
pub fn implausibility(
    q_strain: Option<f64>,
    q_slip: f64,
    rmse_position_m: Option<f64>,
    rmse_velocity_mps: f64,
) -> Option<String> {
    let finite =
        |name: &str, v: f64| (!v.is_finite()).then(|| format!("{name} = {v} is not finite"));
    // A velocity RMSE is NaN when no velocity sample exists; only an infinite one is damage.
    let velocity = || {
        rmse_velocity_mps
            .is_infinite()
            .then(|| format!("velocity RMSE = {rmse_velocity_mps} is not finite"))
    };
    let (s_lo, s_hi) = Q_SLIP_RANGE;
    let (e_lo, e_hi) = Q_STRAIN_RANGE;
    rmse_position_m
        .and_then(|r| finite("position RMSE", r))
        .or_else(velocity)
        .or_else(|| finite("Q_slip", q_slip))
        .or_else(|| q_strain.and_then(|q| finite("Q_strain", q)))
        .or_else(|| {
            (!(s_lo..=s_hi).contains(&q_slip)).then(|| {
                format!(
                    "Q_slip = {} is outside [{s_lo}, {s_hi}], beyond any physical value",
                    show(q_slip)
                )
            })
        })
        .or_else(|| {
            q_strain.filter(|q| !(*q > e_lo && *q <= e_hi)).map(|q| {
                format!(
                    "Q_strain = {} is outside ({e_lo}, {e_hi}], beyond any physical value",
                    show(q)
                )
            })
        })
}

/// Turns a converged but implausible result into [`FitStatus::Rejected`].
pub(super) fn judge(mut result: FitResult) -> FitResult {
    if result.status == FitStatus::Converged
        && let Some(why) = implausibility(
            Some(result.params.q_strain),
            result.params.q_slip,
            Some(result.rmse_position_m),
            result.rmse_velocity_mps,
        )
    {
        result.status = FitStatus::Rejected(why);
    }
    result
}

/// The status at the optimum: a strain fit whose `Q_strain` ended on its bound 0, or
/// non-finite linear parameters, have not converged.
pub(super) fn optimum_status(variant: Variant, status: FitStatus, lin: &Linear) -> FitStatus {
    if variant.fits_strain() && lin.q_strain <= 0.0 {
        FitStatus::NotConverged(
            "Q_strain ended on its bound 0: no cam phase makes the markers follow the strain wave"
                .into(),
        )
    } else if status == FitStatus::Converged
        && !(lin.q_strain.is_finite() && lin.q_slip.is_finite())
    {
        FitStatus::NotConverged("non-finite parameters".into())
    } else {
        status
    }
}
