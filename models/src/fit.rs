//! Least-squares fit of the analytical model (eq. 3-10) to marker positions.
//!
//! Unknowns: `Q_strain`, `Q_slip`, the clipping plane `eps_floor`, the cam phase at t = 0,
//! the cam frequency (refined within a narrow window around the estimate from the data) and
//! one position offset per marker. The model is linear in the offsets, in `Q_strain` and in
//! `Q_strain * Q_slip`, so these are solved in closed form for every trial of the nonlinear
//! unknowns (variable projection), with `Q_strain >= 0`. The remaining cost in (cam phase, frequency, floor) is
//! non-smooth because of the clipping plane, so it is minimised derivative-free: a grid scan
//! of the cam phase (and floor) on a decimated copy of the data, then Nelder-Mead (argmin)
//! from the best few grid points on a larger decimated copy (a robust multi-start: short
//! explorations, then the best run to convergence with restarts), and a Gauss-Newton polish;
//! the polish, the linear parameters, residuals and standard errors use every sample.

use std::f64::consts::TAU;

use argmin::core::{CostFunction, Executor, State, TerminationReason};
use argmin::solver::neldermead::NelderMead;
use nalgebra::DMatrix;

use crate::analytic::{StrainWave, WaveModel, WaveParams};
use crate::error::{ModelError, check};
use crate::geometry::RobotGeometry;
pub use crate::robust::Interval95;
use crate::robust::{CycleBlocks, block_sandwich};

/// Nelder-Mead stops when the standard deviation of the simplex's costs (scaled so the best
/// grid point costs 1) falls below this. Rounding in the profiled sums reaches 1e-10 of the
/// cost, so a tighter value would never be met; the Gauss-Newton polish refines further.
const SD_TOLERANCE: f64 = 1e-7;

/// The model variants the thesis compares (Fig. 32, 33, 36).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Variant {
    /// `Q_slip` only (`Q_strain = 1`).
    Slip,
    /// `Q_strain` only (`Q_slip = 0`).
    Strain,
    /// Both factors.
    Both,
    /// Both factors plus the strain clipping plane.
    BothClip,
}

impl Variant {
    /// All position-fit variants in the thesis order.
    pub const ALL: [Variant; 4] = [
        Variant::Slip,
        Variant::Strain,
        Variant::Both,
        Variant::BothClip,
    ];

    /// Stable name used in `fit.json` and recordings.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Slip => "slip",
            Variant::Strain => "strain",
            Variant::Both => "both",
            Variant::BothClip => "both_clip",
        }
    }

    /// Parses a stable name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|v| v.name() == name)
    }

    fn fits_strain(self) -> bool {
        !matches!(self, Variant::Slip)
    }

    fn fits_slip(self) -> bool {
        !matches!(self, Variant::Strain)
    }

    fn fits_floor(self) -> bool {
        matches!(self, Variant::BothClip)
    }
}

/// Positions of one marker to fit.
#[derive(Debug, Clone, Copy)]
pub struct MarkerSeries<'a> {
    /// Phase lag of the marker's actuator behind the head, rad.
    pub phase_rad: f64,
    /// Position along the direction of travel per sample, m; NaN excludes a sample.
    pub x_m: &'a [f64],
    /// Measured velocity per sample, m/s (NaN where unknown); used for the velocity RMSE.
    pub velocity_mps: &'a [f64],
}

/// One fit problem: a robot, the sample times and the marker series.
#[derive(Debug, Clone)]
pub struct FitProblem<'a> {
    /// Geometry of the robot (wavelength, strain wave, phases).
    pub geometry: RobotGeometry,
    /// Sample times, s.
    pub time_s: &'a [f64],
    /// Markers to fit jointly (one marker for a head-only fit).
    pub markers: Vec<MarkerSeries<'a>>,
    /// Cam frequency to start from, Hz (from the data's spectrum or the sidecar rpm).
    pub cam_frequency_hz: f64,
}

/// Solver settings, with defaults that need no tuning per trial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Cam-phase grid points of the scan.
    pub phase_grid: usize,
    /// Floor grid points of the scan (clipping variant).
    pub floor_grid: usize,
    /// Nelder-Mead starts from the best distinct grid points.
    pub starts: usize,
    /// Iteration cap per Nelder-Mead run; reaching it means "did not converge".
    pub max_iters: u64,
    /// Refine the cam frequency (relative window searched: `frequency_window`).
    pub refine_frequency: bool,
    /// Largest relative change of the cam frequency the refinement may make.
    pub frequency_window: f64,
    /// Sample budget of the decimated copy used by the grid scan.
    pub scan_samples: usize,
    /// Sample budget of the decimated copy used by Nelder-Mead. The linear parameters,
    /// residuals and standard errors are always computed on every sample.
    pub search_samples: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            phase_grid: 36,
            floor_grid: 8,
            starts: 2,
            max_iters: 1000,
            refine_frequency: true,
            frequency_window: 0.05,
            scan_samples: 600,
            search_samples: 1000,
        }
    }
}

impl FitOptions {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), ModelError> {
        check(
            self.phase_grid >= 8,
            "phase_grid",
            self.phase_grid as f64,
            ">= 8",
        )?;
        check(
            self.floor_grid >= 2,
            "floor_grid",
            self.floor_grid as f64,
            ">= 2",
        )?;
        check(self.starts >= 1, "starts", self.starts as f64, ">= 1")?;
        check(
            self.max_iters >= 10,
            "max_iters",
            self.max_iters as f64,
            ">= 10",
        )?;
        check(
            self.frequency_window > 0.0 && self.frequency_window < 0.5,
            "frequency_window",
            self.frequency_window,
            "in (0, 0.5)",
        )?;
        check(
            self.scan_samples >= 100,
            "scan_samples",
            self.scan_samples as f64,
            ">= 100",
        )?;
        check(
            self.search_samples >= 100,
            "search_samples",
            self.search_samples as f64,
            ">= 100",
        )
    }
}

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
fn judge(mut result: FitResult) -> FitResult {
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

/// One value per fitted parameter; `None` for a parameter that was held fixed or is not
/// identifiable (e.g. an inactive clipping plane).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerParameter<T> {
    /// Of `Q_strain`.
    pub q_strain: Option<T>,
    /// Of `Q_slip`.
    pub q_slip: Option<T>,
    /// Of `eps_floor`.
    pub eps_floor: Option<T>,
    /// Of the cam phase, rad.
    pub cam_phase_rad: Option<T>,
    /// Of the cam frequency, Hz.
    pub cam_frequency_hz: Option<T>,
}

impl<T> Default for PerParameter<T> {
    fn default() -> Self {
        Self {
            q_strain: None,
            q_slip: None,
            eps_floor: None,
            cam_phase_rad: None,
            cam_frequency_hz: None,
        }
    }
}

impl<T> PerParameter<T> {
    /// Built from the value of each parameter.
    fn from_fn(mut f: impl FnMut(Unknown) -> Option<T>) -> Self {
        Self {
            q_strain: f(Unknown::QStrain),
            q_slip: f(Unknown::QSlip),
            eps_floor: f(Unknown::Floor),
            cam_phase_rad: f(Unknown::Phase),
            cam_frequency_hz: f(Unknown::Frequency),
        }
    }
}

/// Standard errors (1 sigma). They assume independent residuals, so with autocorrelated
/// tracking noise they are too small: [`Intervals`] are the ones to quote.
pub type StdErrors = PerParameter<f64>;

/// 95 % intervals that hold under autocorrelated residuals (the cam-cycle block sandwich
/// of [`crate::robust`]); `None` also when the trial has fewer than
/// [`crate::robust::MIN_BLOCKS`] blocks.
pub type Intervals = PerParameter<Interval95>;

/// Result of one variant.
#[derive(Debug, Clone)]
pub struct FitResult {
    /// The variant fitted.
    pub variant: Variant,
    /// Convergence of the nonlinear search.
    pub status: FitStatus,
    /// Fitted model parameters (fixed ones at their fixed values).
    pub params: WaveParams,
    /// Standard errors (independent residuals).
    pub std_errors: StdErrors,
    /// Autocorrelation-robust 95 % intervals.
    pub intervals: Intervals,
    /// Blocks the intervals' sandwich summed over (0: none computed).
    pub interval_blocks: usize,
    /// Position offset per marker, m, so that `x = offset + Q_strain (lambda/2pi E(psi) - V Q_slip t)`.
    pub offsets_m: Vec<f64>,
    /// Root-mean-square position residual, m.
    pub rmse_position_m: f64,
    /// Root-mean-square velocity residual against the measured velocity, m/s.
    pub rmse_velocity_mps: f64,
    /// Coefficient of determination of positions (about each marker's mean).
    pub r2_position: f64,
    /// Coefficient of determination of velocities.
    pub r2_velocity: f64,
    /// Nelder-Mead iterations of the winning start.
    pub iterations: u64,
    /// Cost evaluations over the scan and all starts.
    pub evaluations: u64,
    /// Samples used.
    pub n_samples: usize,
}

impl FitResult {
    /// Whether the fit converged.
    pub fn converged(&self) -> bool {
        self.status == FitStatus::Converged
    }

    /// The fitted analytical model.
    pub fn model(&self, geometry: RobotGeometry) -> Result<WaveModel, ModelError> {
        WaveModel::new(geometry, self.params)
    }

    /// Model position of marker `index` (phase `phase_rad`) at `time_s`, m.
    pub fn position_m(&self, model: &WaveModel, index: usize, phase_rad: f64, time_s: f64) -> f64 {
        let lambda_per_rad = model.geometry.wavelength_m() / TAU;
        let p = &self.params;
        let psi = model.cam_phase_at(phase_rad, time_s);
        self.offsets_m.get(index).copied().unwrap_or(f64::NAN)
            + p.q_strain
                * (lambda_per_rad * model.wave().integral(psi)
                    - model.wave_speed_mps() * p.q_slip * time_s)
    }
}

/// Nonlinear unknowns of one evaluation.
#[derive(Debug, Clone, Copy)]
struct Nonlinear {
    cam_phase_rad: f64,
    cam_frequency_hz: f64,
    eps_floor: Option<f64>,
}

/// Which samples an evaluation uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Subset {
    Scan,
    Search,
    All,
}

/// Linear solution for fixed nonlinear unknowns, with `Q_strain >= 0`: a strain efficiency
/// below zero would mean the markers move against the strain wave, and such a solution is
/// the same wave half a cycle off (the cam-phase search used to end there for three-wave
/// simulations, with a worse fit). On the bound, `q_slip` is undefined (NaN).
#[derive(Debug, Clone, Copy)]
struct Linear {
    q_strain: f64,
    q_slip: f64,
    rss: f64,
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

/// The evaluation engine shared by scan, search and error analysis.
#[derive(Debug)]
struct Engine<'a> {
    problem: &'a FitProblem<'a>,
    variant: Variant,
    lambda_per_rad: f64,
    wavelength_m: f64,
    /// Sample indices per marker (finite x only): all, and the decimated copies of the
    /// scan and the search.
    full: Vec<Vec<usize>>,
    scan: Vec<Vec<usize>>,
    search: Vec<Vec<usize>>,
    base_wave: StrainWave,
    eps_range: (f64, f64),
    /// Time blocks of the robust intervals (cam cycles at the starting frequency).
    blocks: Option<CycleBlocks>,
}

impl<'a> Engine<'a> {
    fn wave_for(&self, floor: Option<f64>) -> StrainWave {
        let mut wave = self.base_wave.clone();
        if floor.is_some() {
            wave.set_floor(floor);
        }
        wave
    }

    /// Model basis of marker `k` at sample `i`: `A = lambda/2pi E(psi)`, `B = V t`.
    #[inline(always)]
    fn basis(&self, wave: &StrainWave, nl: &Nonlinear, phase_rad: f64, t: f64) -> (f64, f64) {
        let psi = nl.cam_phase_rad + TAU * nl.cam_frequency_hz * t - phase_rad;
        (
            self.lambda_per_rad * wave.integral(psi),
            self.wavelength_m * nl.cam_frequency_hz * t,
        )
    }

    fn solve(&self, nl: &Nonlinear, subset: Subset) -> Option<Linear> {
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

    fn clamp_floor(&self, floor: f64) -> f64 {
        let (lo, hi) = self.eps_range;
        floor.clamp(lo, lo + 0.9 * (hi - lo))
    }
}

/// The Nelder-Mead cost: profiled RSS over the nonlinear unknowns, scaled to O(1).
struct ProfiledCost<'e, 'a> {
    engine: &'e Engine<'a>,
    /// Reference time of the phase unknown, s: the phase is searched at the middle of the
    /// trial, where it is nearly uncorrelated with the frequency (at t = 0 the two form a
    /// narrow valley that Nelder-Mead crawls along).
    t_ref_s: f64,
    base_frequency_hz: f64,
    frequency_window: f64,
    refine_frequency: bool,
    scale: f64,
    evaluations: std::cell::Cell<u64>,
}

impl ProfiledCost<'_, '_> {
    /// Unknown vector layout: [cam phase at `t_ref_s` (rad), phase drift over half the trial
    /// from the frequency change (rad), floor]. Both phase-like unknowns are in radians so
    /// the simplex sees a well-conditioned cost.
    fn decode(&self, p: &[f64]) -> (Nonlinear, f64) {
        let mut penalty = 0.0;
        let drift = if self.refine_frequency {
            p.get(1).copied().unwrap_or(0.0)
        } else {
            0.0
        };
        let mut rel = drift / (TAU * self.base_frequency_hz * self.t_ref_s.max(1e-9));
        if rel.abs() > self.frequency_window {
            penalty += (rel.abs() - self.frequency_window) * 1e3;
            rel = rel.clamp(-self.frequency_window, self.frequency_window);
        }
        let eps_floor = if self.engine.variant.fits_floor() {
            let raw = p.get(2).copied().unwrap_or(0.0);
            let clamped = self.engine.clamp_floor(raw);
            penalty += (raw - clamped).abs() * 10.0;
            Some(clamped)
        } else {
            None
        };
        let cam_frequency_hz = self.base_frequency_hz * (1.0 + rel);
        let nl = Nonlinear {
            cam_phase_rad: p.first().copied().unwrap_or(0.0)
                - TAU * cam_frequency_hz * self.t_ref_s,
            cam_frequency_hz,
            eps_floor,
        };
        (nl, penalty)
    }
}

impl CostFunction for ProfiledCost<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, p: &Self::Param) -> Result<f64, argmin::core::Error> {
        self.evaluations.set(self.evaluations.get() + 1);
        let (nl, penalty) = self.decode(p);
        let rss = self
            .engine
            .solve(&nl, Subset::Search)
            .map_or(f64::MAX / 4.0, |l| l.rss);
        Ok(rss / self.scale * (1.0 + penalty))
    }
}

/// Fits one variant. Errors only for invalid input; a failed search is a result with
/// [`FitStatus::NotConverged`].
pub fn fit(
    problem: &FitProblem<'_>,
    variant: Variant,
    options: &FitOptions,
) -> Result<FitResult, ModelError> {
    let (full, total) = usable_samples(problem, options)?;
    let engine = Engine::new(problem, variant, options, full, total);
    // 1. Scan cam phase (and, for `both_clip`, the floor) on the decimated data.
    let (starts, mut evaluations) = scan_starts(&engine, options)?;
    // 2. Nelder-Mead from each start on all samples, then converge the best one.
    let cost = ProfiledCost::new(&engine, &starts[0], options);
    let (mut best, steps, active) = explore_starts(&cost, &starts, options);
    if starts.len() > 1
        || best
            .as_ref()
            .is_some_and(|b| b.3 != Some(TerminationReason::SolverConverged))
    {
        converge_best(&cost, &mut best, &steps, &active, options);
    }
    evaluations += cost.evaluations.get();
    let Some((_, param, iterations, reason)) = best else {
        return Err(ModelError::InsufficientData(
            "no start could be evaluated".into(),
        ));
    };
    // 3. The linear parameters at the optimum, the status, the polish and the intervals.
    let (nl, _) = cost.decode(&param);
    let status = match reason {
        Some(TerminationReason::SolverConverged) => FitStatus::Converged,
        Some(other) => FitStatus::NotConverged(other.text().to_string()),
        None => FitStatus::NotConverged("solver stopped without a reason".into()),
    };
    let Some(lin) = engine.solve(&nl, Subset::All) else {
        return Ok(not_converged(
            variant,
            "singular normal equations at the optimum",
            problem,
            total,
            iterations,
            evaluations,
        ));
    };
    let status = optimum_status(variant, status, &lin);
    let params = WaveParams {
        q_strain: lin.q_strain,
        q_slip: lin.q_slip,
        eps_floor: nl.eps_floor,
        cam_phase_rad: nl.cam_phase_rad.rem_euclid(TAU),
        cam_frequency_hz: nl.cam_frequency_hz,
    };
    let (params, normal) = if status == FitStatus::Converged {
        polish(&engine, params, lin.rss, options, 4)
    } else {
        (params, None)
    };
    Ok(judge(finish(
        &engine,
        params,
        normal,
        status,
        iterations,
        evaluations,
        total,
        options,
    )))
}

/// Checks the problem and the options, and picks each marker's usable samples (finite x
/// and time): at least ten more than unknowns, over at least one cam cycle. Returns the
/// indices per marker and their total.
fn usable_samples(
    problem: &FitProblem<'_>,
    options: &FitOptions,
) -> Result<(Vec<Vec<usize>>, usize), ModelError> {
    problem.geometry.validate()?;
    options.validate()?;
    check(
        problem.cam_frequency_hz.is_finite() && problem.cam_frequency_hz > 0.0,
        "cam_frequency_hz",
        problem.cam_frequency_hz,
        "> 0 Hz",
    )?;
    if problem.markers.is_empty() {
        return Err(ModelError::InsufficientData("no marker to fit".into()));
    }
    let n_time = problem.time_s.len();
    let full: Vec<Vec<usize>> = problem
        .markers
        .iter()
        .map(|m| {
            (0..n_time.min(m.x_m.len()))
                .filter(|&i| m.x_m[i].is_finite() && problem.time_s[i].is_finite())
                .collect()
        })
        .collect();
    let total: usize = full.iter().map(Vec::len).sum();
    let n_params = 5 + problem.markers.len();
    if total < n_params + 10 {
        return Err(ModelError::InsufficientData(format!(
            "{total} valid samples for {n_params} unknowns"
        )));
    }
    let duration = problem
        .time_s
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max)
        - problem.time_s.iter().copied().fold(f64::INFINITY, f64::min);
    if duration * problem.cam_frequency_hz < 1.0 {
        return Err(ModelError::InsufficientData(format!(
            "{duration:.3} s cover less than one cam cycle at {:.3} Hz",
            problem.cam_frequency_hz
        )));
    }
    Ok((full, total))
}

impl<'a> Engine<'a> {
    /// The engine of one fit: the samples (all, and decimated to the scan and search
    /// budgets), the undeformed strain wave and its range, the cycle blocks of the intervals.
    fn new(
        problem: &'a FitProblem<'a>,
        variant: Variant,
        options: &FitOptions,
        full: Vec<Vec<usize>>,
        total: usize,
    ) -> Self {
        let decimate = |budget: usize| -> Vec<Vec<usize>> {
            let stride = total.div_ceil(budget).max(1);
            full.iter()
                .map(|idx| idx.iter().copied().step_by(stride).collect())
                .collect()
        };
        let scan = decimate(options.scan_samples);
        let search = decimate(options.search_samples);
        let base_wave = StrainWave::new(&problem.geometry, None);
        let eps_range = base_wave.raw_range();
        let blocks = CycleBlocks::new(problem.time_s, problem.cam_frequency_hz);
        Engine {
            problem,
            variant,
            lambda_per_rad: problem.geometry.wavelength_m() / TAU,
            wavelength_m: problem.geometry.wavelength_m(),
            full,
            scan,
            search,
            base_wave,
            eps_range,
            blocks,
        }
    }
}

/// The clipping planes the scan tries: `floor_grid` values over the lower 80 % of the
/// wave's strain range for a clipped fit (`both_clip`), no plane otherwise.
fn floor_grid(variant: Variant, eps_range: (f64, f64), options: &FitOptions) -> Vec<Option<f64>> {
    if variant.fits_floor() {
        let (lo, hi) = eps_range;
        (0..options.floor_grid)
            .map(|j| Some(lo + 0.8 * (hi - lo) * j as f64 / (options.floor_grid - 1) as f64))
            .collect()
    } else {
        vec![None]
    }
}

/// The starts of the search: the grid of cam phases (times the clipping planes of
/// [`floor_grid`]) solved on the scan samples, best first, at most `options.starts` that
/// differ by more than 1.5 grid steps in phase or in their plane. Returns them with the
/// evaluations spent.
fn scan_starts(
    engine: &Engine<'_>,
    options: &FitOptions,
) -> Result<(Vec<Nonlinear>, u64), ModelError> {
    let floors = floor_grid(engine.variant, engine.eps_range, options);
    let mut evaluations = 0u64;
    let mut grid = Vec::new();
    for j in 0..options.phase_grid {
        let phase = TAU * j as f64 / options.phase_grid as f64;
        for &eps_floor in &floors {
            let nl = Nonlinear {
                cam_phase_rad: phase,
                cam_frequency_hz: engine.problem.cam_frequency_hz,
                eps_floor,
            };
            evaluations += 1;
            if let Some(lin) = engine.solve(&nl, Subset::Scan) {
                grid.push((lin.rss, nl));
            }
        }
    }
    grid.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut starts: Vec<Nonlinear> = Vec::new();
    let phase_step = TAU / options.phase_grid as f64;
    for (_, nl) in &grid {
        let distinct = starts.iter().all(|s| {
            let dphase = crate::signal::wrap_angle(s.cam_phase_rad - nl.cam_phase_rad).abs();
            dphase > 1.5 * phase_step || s.eps_floor != nl.eps_floor
        });
        if distinct {
            starts.push(*nl);
        }
        if starts.len() >= options.starts {
            break;
        }
    }
    if starts.is_empty() {
        return Err(ModelError::InsufficientData(
            "the model basis is degenerate for every cam phase".into(),
        ));
    }
    Ok((starts, evaluations))
}

impl<'e, 'a> ProfiledCost<'e, 'a> {
    /// The profiled cost of the search: the linear parameters solved at every point, the
    /// cost scaled by the first start's residual, the phase referred to mid-trial.
    fn new(engine: &'e Engine<'a>, first: &Nonlinear, options: &FitOptions) -> Self {
        let problem = engine.problem;
        let scale = engine
            .solve(first, Subset::Search)
            .map_or(1.0, |l| l.rss.max(1e-30));
        let t_ref_s = 0.5
            * (problem.time_s.iter().copied().fold(f64::INFINITY, f64::min)
                + problem
                    .time_s
                    .iter()
                    .copied()
                    .fold(f64::NEG_INFINITY, f64::max));
        ProfiledCost {
            engine,
            t_ref_s,
            base_frequency_hz: problem.cam_frequency_hz,
            frequency_window: options.frequency_window,
            refine_frequency: options.refine_frequency,
            scale,
            evaluations: std::cell::Cell::new(0),
        }
    }
}

/// Nelder-Mead from every start: each explores briefly (all of `max_iters` when there is
/// one start), so a start stuck on a plateau cannot eat the iteration budget. Returns the
/// best outcome with the simplex steps and active coordinates of the search.
fn explore_starts(
    cost: &ProfiledCost<'_, '_>,
    starts: &[Nonlinear],
    options: &FitOptions,
) -> (Option<NelderMeadOutcome>, Vec<f64>, Vec<usize>) {
    let problem = cost.engine.problem;
    let eps_range = cost.engine.eps_range;
    let phase_step = TAU / options.phase_grid as f64;
    let t_ref_s = cost.t_ref_s;
    let mut best: Option<NelderMeadOutcome> = None;
    let mut final_steps: Vec<f64> = Vec::new();
    let mut final_active: Vec<usize> = Vec::new();
    for start in starts {
        let mut x0 = vec![start.cam_phase_rad + TAU * problem.cam_frequency_hz * t_ref_s];
        let mut steps = vec![phase_step * 0.5];
        if options.refine_frequency {
            x0.push(0.0);
            steps.push(0.1);
        }
        if let Some(floor) = start.eps_floor {
            while x0.len() < 2 {
                x0.push(0.0);
                steps.push(0.0);
            }
            x0.push(floor);
            steps.push(0.05 * (eps_range.1 - eps_range.0));
        }
        let mut simplex = vec![x0.clone()];
        for (d, &step) in steps.iter().enumerate() {
            if step == 0.0 {
                continue;
            }
            let mut v = x0.clone();
            v[d] += step;
            simplex.push(v);
        }
        // A zero-step placeholder dimension (frequency held fixed) must not enter the simplex.
        let active: Vec<usize> = steps
            .iter()
            .enumerate()
            .filter(|(_, s)| **s != 0.0)
            .map(|(d, _)| d)
            .collect();
        let explore_iters = if starts.len() > 1 {
            (options.max_iters / 16).max(10)
        } else {
            options.max_iters
        };
        let outcome = run_nelder_mead(cost, &simplex, &active, &x0, explore_iters);
        match outcome {
            Ok((value, param, iters, reason)) => {
                if best.as_ref().is_none_or(|b| value < b.0) {
                    best = Some((value, param, iters, reason));
                }
            }
            Err(message) => {
                if best.is_none() {
                    best = Some((
                        f64::INFINITY,
                        x0.clone(),
                        0,
                        Some(TerminationReason::SolverExit(message)),
                    ));
                }
            }
        }
        final_steps = steps;
        final_active = active;
    }
    (best, final_steps, final_active)
}

/// Converges from the best start. Nelder-Mead can stall on a collapsed simplex, so it is
/// restarted with a fresh simplex around its best point; the fit has converged when a run
/// meets the tolerance, or when a fresh simplex no longer lowers the cost (relative gain
/// below 1e-10: a stationary point). The restarts share what the exploration left of
/// `max_iters`.
fn converge_best(
    cost: &ProfiledCost<'_, '_>,
    best: &mut Option<NelderMeadOutcome>,
    steps: &[f64],
    active: &[usize],
    options: &FitOptions,
) {
    let restarts = 4u64;
    let mut spent = best.as_ref().map_or(0, |b| b.2);
    let budget = options.max_iters.saturating_sub(spent) / restarts;
    for round in 0..if budget >= 5 { restarts } else { 0 } {
        let Some((value, param, _, _)) = best.clone() else {
            break;
        };
        if !value.is_finite() {
            break;
        }
        let shrink = 0.25f64.powi(round as i32 + 1);
        let mut simplex = vec![param.clone()];
        for &d in active {
            let mut v = param.clone();
            v[d] += shrink.max(1e-3) * steps[d];
            simplex.push(v);
        }
        let Ok((v2, p2, it2, r2)) = run_nelder_mead(cost, &simplex, active, &param, budget) else {
            break;
        };
        spent += it2;
        let gain = (value - v2) / value.abs().max(f64::MIN_POSITIVE);
        let converged =
            r2 == Some(TerminationReason::SolverConverged) || (round > 0 && gain.abs() < 1e-10);
        let reason = if converged {
            Some(TerminationReason::SolverConverged)
        } else {
            r2
        };
        *best = if v2 <= value {
            Some((v2, p2, spent, reason))
        } else {
            Some((value, param, spent, reason))
        };
        if converged {
            break;
        }
    }
}

/// The status at the optimum: a strain fit whose `Q_strain` ended on its bound 0, or
/// non-finite linear parameters, have not converged.
fn optimum_status(variant: Variant, status: FitStatus, lin: &Linear) -> FitStatus {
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

type NelderMeadOutcome = (f64, Vec<f64>, u64, Option<TerminationReason>);

/// Runs Nelder-Mead over the `active` coordinates of `x0`.
fn run_nelder_mead(
    cost: &ProfiledCost<'_, '_>,
    simplex: &[Vec<f64>],
    active: &[usize],
    x0: &[f64],
    max_iters: u64,
) -> Result<NelderMeadOutcome, String> {
    struct Projected<'c, 'e, 'a> {
        inner: &'c ProfiledCost<'e, 'a>,
        active: &'c [usize],
        x0: &'c [f64],
    }
    impl Projected<'_, '_, '_> {
        fn expand(&self, p: &[f64]) -> Vec<f64> {
            let mut full = self.x0.to_vec();
            for (&d, &v) in self.active.iter().zip(p) {
                full[d] = v;
            }
            full
        }
    }
    impl CostFunction for Projected<'_, '_, '_> {
        type Param = Vec<f64>;
        type Output = f64;
        fn cost(&self, p: &Self::Param) -> Result<f64, argmin::core::Error> {
            self.inner.cost(&self.expand(p))
        }
    }
    let reduced: Vec<Vec<f64>> = simplex
        .iter()
        .map(|v| active.iter().map(|&d| v[d]).collect())
        .collect();
    let projected = Projected {
        inner: cost,
        active,
        x0,
    };
    let solver = NelderMead::new(reduced)
        .with_sd_tolerance(SD_TOLERANCE)
        .map_err(|e| e.to_string())?;
    let result = Executor::new(projected, solver)
        .configure(|state| state.max_iters(max_iters))
        .run()
        .map_err(|e| e.to_string())?;
    let state = result.state();
    let best = state.get_best_param().cloned().ok_or("no best parameter")?;
    let mut full = x0.to_vec();
    for (&d, &v) in active.iter().zip(&best) {
        full[d] = v;
    }
    Ok((
        state.get_best_cost(),
        full,
        state.get_iter(),
        state.get_termination_reason().cloned(),
    ))
}

fn not_converged(
    variant: Variant,
    reason: &str,
    problem: &FitProblem<'_>,
    n_samples: usize,
    iterations: u64,
    evaluations: u64,
) -> FitResult {
    FitResult {
        variant,
        status: FitStatus::NotConverged(reason.into()),
        params: WaveParams {
            q_strain: f64::NAN,
            q_slip: f64::NAN,
            eps_floor: None,
            cam_phase_rad: f64::NAN,
            cam_frequency_hz: problem.cam_frequency_hz,
        },
        std_errors: StdErrors::default(),
        intervals: Intervals::default(),
        interval_blocks: 0,
        offsets_m: vec![f64::NAN; problem.markers.len()],
        rmse_position_m: f64::NAN,
        rmse_velocity_mps: f64::NAN,
        r2_position: f64::NAN,
        r2_velocity: f64::NAN,
        iterations,
        evaluations,
        n_samples,
    }
}

/// Offsets, residual statistics and standard errors at the optimum.
fn finish(
    engine: &Engine<'_>,
    params: WaveParams,
    normal: Option<Normal>,
    status: FitStatus,
    iterations: u64,
    evaluations: u64,
    n_samples: usize,
    options: &FitOptions,
) -> FitResult {
    let problem = engine.problem;
    let wave = engine.wave_for(params.eps_floor);
    let nl = Nonlinear {
        cam_phase_rad: params.cam_phase_rad,
        cam_frequency_hz: params.cam_frequency_hz,
        eps_floor: params.eps_floor,
    };
    let v_wave = engine.wavelength_m * params.cam_frequency_hz;
    let mut offsets = Vec::with_capacity(problem.markers.len());
    let (mut rss, mut sst) = (0.0, 0.0);
    let (mut v_sse, mut v_sum, mut v_sumsq, mut v_n) = (0.0, 0.0, 0.0, 0.0);
    let mut model_buf: Vec<f64> = Vec::new();
    for (marker, samples) in problem.markers.iter().zip(&engine.full) {
        let model_at = |i: usize| {
            let (a, b) = engine.basis(&wave, &nl, marker.phase_rad, problem.time_s[i]);
            params.q_strain * (a - params.q_slip * b)
        };
        let n = samples.len() as f64;
        let (mut resid_sum, mut y_sum) = (0.0, 0.0);
        model_buf.clear();
        for &i in samples {
            let m = model_at(i);
            model_buf.push(m);
            resid_sum += marker.x_m[i] - m;
            y_sum += marker.x_m[i];
        }
        let offset = if n > 0.0 { resid_sum / n } else { f64::NAN };
        let y_mean = if n > 0.0 { y_sum / n } else { 0.0 };
        for (&i, &m) in samples.iter().zip(&model_buf) {
            let r = marker.x_m[i] - offset - m;
            rss += r * r;
            sst += (marker.x_m[i] - y_mean).powi(2);
        }
        offsets.push(offset);
        for (i, &v) in marker
            .velocity_mps
            .iter()
            .enumerate()
            .take(problem.time_s.len())
        {
            if !v.is_finite() {
                continue;
            }
            let psi =
                nl.cam_phase_rad + TAU * nl.cam_frequency_hz * problem.time_s[i] - marker.phase_rad;
            let model_v = v_wave * params.q_strain * (wave.strain(psi) - params.q_slip);
            v_sse += (v - model_v).powi(2);
            v_sum += v;
            v_sumsq += v * v;
            v_n += 1.0;
        }
    }
    let v_sst = v_sumsq - if v_n > 0.0 { v_sum * v_sum / v_n } else { 0.0 };
    let normal = normal.unwrap_or_else(|| normal_equations(engine, &params, options));
    let (std_errors, intervals, interval_blocks) =
        uncertainty(engine, &params, &normal, rss, n_samples);
    FitResult {
        variant: engine.variant,
        status,
        params,
        std_errors,
        intervals,
        interval_blocks,
        offsets_m: offsets,
        rmse_position_m: (rss / n_samples.max(1) as f64).sqrt(),
        rmse_velocity_mps: if v_n > 0.0 {
            (v_sse / v_n).sqrt()
        } else {
            f64::NAN
        },
        r2_position: if sst > 0.0 { 1.0 - rss / sst } else { f64::NAN },
        r2_velocity: if v_sst > 0.0 {
            1.0 - v_sse / v_sst
        } else {
            f64::NAN
        },
        iterations,
        evaluations,
        n_samples,
    }
}

/// Parameters of a variant in the order used for the Jacobian.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Unknown {
    QStrain,
    QSlip,
    Floor,
    Phase,
    Frequency,
}

/// Gauss-Newton normal equations at `params` on every sample, offsets profiled out:
/// `J_c^T J_c` and `J_c^T r` with per-marker centred Jacobian columns, and the same score
/// `J_c^T r` summed per time block (all markers together, since model error is shared).
struct Normal {
    unknowns: Vec<Unknown>,
    jtj: DMatrix<f64>,
    jtr: Vec<f64>,
    block_scores: Vec<Vec<f64>>,
}

/// Per-block sums of one marker: `sum j r`, `sum j`, `sum r`, count. The centred score of a
/// block is `sum (j - mean_j)(r - mean_r)` over its samples, which these give once the
/// marker's means (its offset and its mean Jacobian row) are known.
#[derive(Debug, Clone, Copy, Default)]
struct BlockSums {
    jr: [f64; 5],
    j: [f64; 5],
    r: f64,
    n: f64,
}

impl BlockSums {
    fn new(jr: [f64; 5], j: [f64; 5], r: f64, n: f64) -> Self {
        Self { jr, j, r, n }
    }
}

/// Adds what the running sums gained since `mark` to block `open` (nothing while no block
/// is open, `open == usize::MAX`).
fn close_block(blocks: &mut [BlockSums], open: usize, now: &BlockSums, mark: &BlockSums) {
    if let Some(block) = blocks.get_mut(open) {
        for k in 0..5 {
            block.jr[k] += now.jr[k] - mark.jr[k];
            block.j[k] += now.j[k] - mark.j[k];
        }
        block.r += now.r - mark.r;
        block.n += now.n - mark.n;
    }
}

fn unknowns_of(engine: &Engine<'_>, params: &WaveParams, options: &FitOptions) -> Vec<Unknown> {
    let variant = engine.variant;
    let mut unknowns = Vec::new();
    if variant.fits_strain() {
        unknowns.push(Unknown::QStrain);
    }
    if variant.fits_slip() {
        unknowns.push(Unknown::QSlip);
    }
    let floor_active = params
        .eps_floor
        .is_some_and(|f| f > engine.eps_range.0 + 1e-6);
    if variant.fits_floor() && floor_active {
        unknowns.push(Unknown::Floor);
    }
    unknowns.push(Unknown::Phase);
    if options.refine_frequency {
        unknowns.push(Unknown::Frequency);
    }
    unknowns
}

fn normal_equations(engine: &Engine<'_>, params: &WaveParams, options: &FitOptions) -> Normal {
    let unknowns = unknowns_of(engine, params, options);
    let p = unknowns.len();
    let problem = engine.problem;
    let base = Nonlinear {
        cam_phase_rad: params.cam_phase_rad,
        cam_frequency_hz: params.cam_frequency_hz,
        eps_floor: params.eps_floor,
    };
    let wave = engine.wave_for(params.eps_floor);
    let (q, s) = (params.q_strain, params.q_slip);
    let mut jtj = DMatrix::<f64>::zeros(p, p);
    let mut jtr = vec![0.0; p];
    let n_blocks = engine.blocks.map_or(0, |b| b.count());
    let mut block_scores = vec![vec![0.0; p]; n_blocks];
    let mut blocks = vec![BlockSums::default(); n_blocks];
    // At most five unknowns: fixed arrays keep the per-sample accumulation in registers.
    let mut row = [0.0; 5];
    let slots: Vec<usize> = unknowns.iter().map(|&u| u as usize).collect();
    for (marker, samples) in problem.markers.iter().zip(&engine.full) {
        let n = samples.len() as f64;
        if n < 1.0 {
            continue;
        }
        let mut sum = [0.0; 5];
        let mut sum_jr = [0.0; 5];
        let mut sum_r = 0.0;
        let mut cross = [[0.0; 5]; 5];
        blocks.fill(BlockSums::default());
        // A block's sums are differences of the running sums at its ends: the per-sample
        // cost is two comparisons (summing into the blocks sample by sample cost 12 % of a
        // fit, and splitting the loop into per-block runs 28 % of this function's
        // instructions). Any time order works: a sample outside the open block closes it.
        let (mut open, mut open_from, mut open_to) = (usize::MAX, f64::INFINITY, f64::NEG_INFINITY);
        let mut mark = BlockSums::default();
        let mut taken = 0.0;
        for &i in samples {
            let t = problem.time_s[i];
            if let Some(cycles) = engine.blocks
                && !(t >= open_from && t < open_to)
            {
                let running = BlockSums::new(sum_jr, sum, sum_r, taken);
                close_block(&mut blocks, open, &running, &mark);
                mark = running;
                open = cycles.index(t);
                (open_from, open_to) = cycles.bounds(open);
            }
            // The basis of `Engine::basis` and the Jacobian from one table lookup.
            let psi = base.cam_phase_rad + TAU * base.cam_frequency_hz * t - marker.phase_rad;
            let point = wave.evaluate(psi);
            let a = engine.lambda_per_rad * point.integral;
            let b = engine.wavelength_m * base.cam_frequency_hz * t;
            let residual = marker.x_m[i] - q * (a - s * b);
            let phase_slope = q * engine.lambda_per_rad * point.strain;
            // Every derivative, in `Unknown` order; `row` takes the fitted ones.
            let all = [
                a - s * b,
                -q * b,
                // d/d floor of (lambda/2pi) E(psi) is (lambda/2pi) times the clipped measure
                // of [0, psi]; the constant at psi(t = 0) is absorbed by the offsets.
                q * engine.lambda_per_rad * point.clipped_measure,
                phase_slope,
                phase_slope * TAU * t - q * s * engine.wavelength_m * t,
            ];
            for (slot, &k) in row.iter_mut().zip(&slots) {
                *slot = all[k];
            }
            sum_r += residual;
            for r in 0..p {
                sum[r] += row[r];
                sum_jr[r] += row[r] * residual;
                for c in r..p {
                    cross[r][c] += row[r] * row[c];
                }
            }
            taken += 1.0;
        }
        close_block(
            &mut blocks,
            open,
            &BlockSums::new(sum_jr, sum, sum_r, taken),
            &mark,
        );
        // sum_b (j - mj)(r - mr) = jr - mj r - mr j + n mj mr, with the marker's means.
        let mean_r = sum_r / n;
        for (score, block) in block_scores.iter_mut().zip(&blocks) {
            for r in 0..p {
                let mean_j = sum[r] / n;
                score[r] += block.jr[r] - mean_j * block.r - mean_r * block.j[r]
                    + block.n * mean_j * mean_r;
            }
        }
        for r in 0..p {
            jtr[r] += sum_jr[r] - sum[r] * sum_r / n;
            for c in r..p {
                let centred = cross[r][c] - sum[r] * sum[c] / n;
                jtj[(r, c)] += centred;
                if c != r {
                    jtj[(c, r)] += centred;
                }
            }
        }
    }
    Normal {
        unknowns,
        jtj,
        jtr,
        block_scores,
    }
}

/// Gauss-Newton polish on every sample of the nonlinear unknowns found by Nelder-Mead on
/// the decimated copy (the linear ones are re-solved exactly after each step). A step is
/// taken only if it lowers the residual sum of squares; at most `max_steps` steps.
/// Returns the polished parameters and, when the last normal equations were formed at
/// them, those equations (for the standard errors).
fn polish(
    engine: &Engine<'_>,
    params: WaveParams,
    rss: f64,
    options: &FitOptions,
    max_steps: usize,
) -> (WaveParams, Option<Normal>) {
    let nl_of = |p: &WaveParams| Nonlinear {
        cam_phase_rad: p.cam_phase_rad,
        cam_frequency_hz: p.cam_frequency_hz,
        eps_floor: p.eps_floor,
    };
    let mut best_rss = rss;
    let mut current = params;
    let mut last_normal = None;
    for _ in 0..max_steps {
        let normal = normal_equations(engine, &current, options);
        let Some(step) = normal
            .jtj
            .clone()
            .lu()
            .solve(&nalgebra::DVector::from_vec(normal.jtr.clone()))
        else {
            break;
        };
        // The Gauss-Newton model predicts the drop in RSS as J^T r . step; once that is
        // negligible the optimum is reached and no trial solve is needed.
        let predicted: f64 = normal.jtr.iter().zip(step.iter()).map(|(g, d)| g * d).sum();
        if !(predicted > 1e-9 * best_rss) {
            last_normal = Some(normal);
            break;
        }
        let mut improved = false;
        let mut scale = 1.0;
        for _ in 0..3 {
            let mut trial = current;
            for (u, d) in normal.unknowns.iter().zip(step.iter()) {
                match u {
                    Unknown::Floor => {
                        trial.eps_floor = trial.eps_floor.map(|f| engine.clamp_floor(f + scale * d))
                    }
                    Unknown::Phase => trial.cam_phase_rad += scale * d,
                    Unknown::Frequency => {
                        let f0 = engine.problem.cam_frequency_hz;
                        let w = options.frequency_window;
                        trial.cam_frequency_hz = (trial.cam_frequency_hz + scale * d)
                            .clamp(f0 * (1.0 - w), f0 * (1.0 + w));
                    }
                    Unknown::QStrain | Unknown::QSlip => {}
                }
            }
            if let Some(lin) = engine.solve(&nl_of(&trial), Subset::All) {
                if lin.rss < best_rss {
                    let gain = (best_rss - lin.rss) / best_rss.max(f64::MIN_POSITIVE);
                    best_rss = lin.rss;
                    trial.q_strain = lin.q_strain;
                    trial.q_slip = lin.q_slip;
                    current = trial;
                    improved = gain > 1e-7;
                    break;
                }
            }
            scale *= 0.5;
        }
        if !improved {
            break;
        }
    }
    (current, last_normal)
}

/// Standard errors from the Jacobian of the residuals, offsets profiled out:
/// `cov = s^2 (J_c^T J_c)^-1` with per-marker centred columns and
/// `s^2 = RSS / (N - p - n_markers)`; and the robust 95 % intervals from the cam-cycle block
/// sandwich `(J_c^T J_c)^-1 S (J_c^T J_c)^-1` with `t_{B-1}` (see [`crate::robust`]).
fn uncertainty(
    engine: &Engine<'_>,
    params: &WaveParams,
    normal: &Normal,
    rss: f64,
    n_samples: usize,
) -> (StdErrors, Intervals, usize) {
    let Normal {
        unknowns,
        jtj,
        block_scores,
        ..
    } = normal;
    let p = unknowns.len();
    let dof = n_samples as f64 - p as f64 - engine.problem.markers.len() as f64;
    if dof <= 0.0 {
        return Default::default();
    }
    let Some(cov) = jtj.clone().try_inverse() else {
        return Default::default();
    };
    // The variance of unknown `u` in a covariance matrix, when it was fitted and is valid.
    let variance = |matrix: &DMatrix<f64>, u: Unknown| {
        let k = unknowns.iter().position(|&x| x == u)?;
        let v = matrix[(k, k)];
        (v.is_finite() && v >= 0.0).then_some(v)
    };
    let s2 = rss / dof;
    let std_errors = StdErrors::from_fn(|u| variance(&cov, u).map(|v| (v * s2).sqrt()));
    let value = |u: Unknown| match u {
        Unknown::QStrain => Some(params.q_strain),
        Unknown::QSlip => Some(params.q_slip),
        Unknown::Floor => params.eps_floor,
        Unknown::Phase => Some(params.cam_phase_rad),
        Unknown::Frequency => Some(params.cam_frequency_hz),
    };
    let Some((blocks, robust)) = engine.blocks.zip(block_sandwich(&cov, block_scores)) else {
        return (std_errors, Intervals::default(), 0);
    };
    let t = blocks.critical_value();
    let intervals =
        Intervals::from_fn(|u| Interval95::around(value(u)?, t * variance(&robust, u)?.sqrt()));
    (std_errors, intervals, blocks.count())
}

/// Result of the measured-strain mode (Fig. 34): `v = V_wave (eps_measured - Q_slip)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredStrainFit {
    /// Fitted slip.
    pub q_slip: f64,
    /// Its standard error (independent residuals assumed: too small under autocorrelation).
    pub q_slip_se: f64,
    /// Autocorrelation-robust 95 % interval of `Q_slip` (cam-cycle blocks); `None` for
    /// trials with fewer than [`crate::robust::MIN_BLOCKS`] blocks.
    pub q_slip_ci95: Option<Interval95>,
    /// Blocks of the interval (0: none).
    pub blocks: usize,
    /// Velocity RMSE, m/s.
    pub rmse_velocity_mps: f64,
    /// Coefficient of determination of velocities.
    pub r2_velocity: f64,
    /// Samples used.
    pub n_samples: usize,
}

/// Fits `Q_slip` alone to `velocity = V_wave (local strain - Q_slip)` over all markers
/// (Fig. 34, Q_strain not needed because the strain is measured). Closed-form least squares.
/// `strain[k][i]` and `velocity_mps[k][i]` are marker `k` at `time_s[i]`; the cam frequency
/// lays out the blocks of the robust interval.
pub fn fit_measured_strain(
    wave_speed_mps: f64,
    time_s: &[f64],
    cam_frequency_hz: f64,
    strain: &[&[f64]],
    velocity_mps: &[&[f64]],
) -> Result<MeasuredStrainFit, ModelError> {
    check(
        wave_speed_mps.is_finite() && wave_speed_mps > 0.0,
        "wave_speed_mps",
        wave_speed_mps,
        "> 0 m/s",
    )?;
    // One pass of shifted sums (about the first slip sample, against cancellation): with
    // d = e - v/V per sample, the least-squares slip is mean(d) and the residual
    // v - V (e - q) is -V (d - q).
    let blocks = CycleBlocks::new(time_s, cam_frequency_hz);
    let n_blocks = blocks.map_or(0, |b| b.count());
    // Per block: sum of (d - d0) and count.
    let mut block_sums = vec![(0.0, 0.0); n_blocks];
    let (mut n, mut sum_d, mut sum_dd, mut sum_v, mut sum_vv) = (0usize, 0.0, 0.0, 0.0, 0.0);
    let mut d0 = None;
    for (e, v) in strain.iter().zip(velocity_mps) {
        for ((&t, &e), &v) in time_s.iter().zip(e.iter()).zip(v.iter()) {
            if !(t.is_finite() && e.is_finite() && v.is_finite()) {
                continue;
            }
            let d = e - v / wave_speed_mps;
            let shift = *d0.get_or_insert(d);
            let x = d - shift;
            n += 1;
            sum_d += x;
            sum_dd += x * x;
            sum_v += v;
            sum_vv += v * v;
            if let Some(b) = blocks {
                let block = &mut block_sums[b.index(t)];
                block.0 += x;
                block.1 += 1.0;
            }
        }
    }
    if n < 3 {
        return Err(ModelError::InsufficientData(format!(
            "{n} samples with both strain and velocity"
        )));
    }
    let nf = n as f64;
    let mean_x = sum_d / nf;
    let q = d0.unwrap_or(0.0) + mean_x;
    let sse = wave_speed_mps.powi(2) * (sum_dd - nf * mean_x * mean_x).max(0.0);
    let sst = sum_vv - sum_v * sum_v / nf;
    let s2 = sse / (n - 1) as f64;
    if let Some(why) = implausibility(None, q, None, (sse / nf).sqrt()) {
        return Err(ModelError::InsufficientData(format!(
            "the least-squares slip is not physical: {why}"
        )));
    }
    // q is a mean: J = 1 per sample, so H = n and the sandwich is the batch-means variance
    // of the block sums of d - q.
    let block_scores: Vec<Vec<f64>> = block_sums
        .iter()
        .map(|&(sum, count)| vec![sum - count * mean_x])
        .collect();
    let q_slip_ci95 = blocks.and_then(|b| {
        let cov = block_sandwich(&DMatrix::from_element(1, 1, 1.0 / nf), &block_scores)?;
        Interval95::around(q, b.critical_value() * cov[(0, 0)].max(0.0).sqrt())
    });
    Ok(MeasuredStrainFit {
        q_slip: q,
        q_slip_se: (s2 / nf).sqrt() / wave_speed_mps,
        q_slip_ci95,
        blocks: n_blocks,
        rmse_velocity_mps: (sse / nf).sqrt(),
        r2_velocity: if sst > 0.0 { 1.0 - sse / sst } else { f64::NAN },
        n_samples: n,
    })
}
