//! `peristalsis reproduce`: the thesis comparisons of ch. 10 in one command.
//!
//! Runs the Fig. 31 simulations (1, 2 and 3 waves, 12 segments) into `<out>/simulations/`,
//! the controller presets into `<out>/controller/` (through [`ControllerRunner`]; see
//! [`controller_presets`], the extension point), analyzes the committed robot fixtures
//! (`<fixtures>/p2-*/trial.csv`) into `<out>/trials/`, compares everything into
//! `<out>/comparison/` and writes `<out>/reproduce.md`: the thesis figures beside ours, each
//! with a pass/fail on the ordering issue 5 demands, and the rigid no-slip reference of the
//! same body ([`RigidRow`]).

use std::path::{Path, PathBuf};

use peristalsis_models::fit::{FitOptions, Variant};
use peristalsis_models::sim::SimParams;
use peristalsis_models::sim::summary::SimSummary;
use peristalsis_reports::SourceKind;

use crate::compare::{self, CompareOptions, CompareRun};
use crate::error::PipelineError;
use crate::output;
use crate::simulation::{self, RigidReference, SimulateOptions, SimulationOutcome};
use crate::trial::{self as analyze, AnalyzeOptions};

/// Runs controller presets into the given folder and returns their result folders (each with
/// a `run.json` of kind `controller`, as `peristalsis controller run` writes them).
pub type ControllerRunner = dyn Fn(&Path) -> Result<Vec<PathBuf>, PipelineError>;

/// The controller runs of `reproduce`: the open- and closed-loop presets (noise off, 1800
/// steps), free and in the Fig. 41 tube, each into `dir/<run id>/` as `peristalsis
/// controller run` writes them.
pub fn controller_presets() -> Option<Box<ControllerRunner>> {
    use crate::controller::{ControllerJob, run_controller};
    use peristalsis_models::controller::Preset;
    Some(Box::new(|dir: &Path| {
        let mut dirs = Vec::new();
        for (preset, tube) in [
            (Preset::OpenLoop, false),
            (Preset::ClosedLoop, false),
            (Preset::OpenLoop, true),
            (Preset::ClosedLoop, true),
        ] {
            let job = ControllerJob::preset_run(preset, tube, 1800, dir)?;
            let outcome = run_controller(&job).map_err(|e| PipelineError::Analysis {
                path: dir.to_path_buf(),
                message: format!("controller {preset:?} (tube {tube}): {e:#}"),
            })?;
            dirs.push(outcome.dir);
        }
        Ok(dirs)
    }))
}

/// Settings of [`reproduce`].
#[derive(Debug, Clone)]
pub struct ReproduceOptions {
    /// Simulated time per simulation, s.
    pub duration_s: f64,
    /// Wave counts simulated (Fig. 31: 1, 2, 3).
    pub waves: Vec<usize>,
    /// Fixtures folder (`p2-*/trial.csv` below it); `None` skips the robot trials.
    pub fixtures: Option<PathBuf>,
    /// Write the recordings.
    pub write_rrd: bool,
}

impl Default for ReproduceOptions {
    fn default() -> Self {
        Self {
            duration_s: 9.0,
            waves: vec![1, 2, 3],
            fixtures: Some(PathBuf::from("fixtures")),
            write_rrd: true,
        }
    }
}

/// One line of `reproduce.md`.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// What is compared.
    pub figure: String,
    /// The thesis' value.
    pub thesis: String,
    /// Ours.
    pub ours: String,
    /// The criterion.
    pub criterion: String,
    /// Whether it holds (`None`: could not be evaluated).
    pub pass: Option<bool>,
}

/// What [`reproduce`] produced.
#[derive(Debug, Clone)]
pub struct ReproduceOutcome {
    /// Simulation summaries by wave count.
    pub simulations: Vec<(usize, Option<SimSummary>)>,
    /// The compared runs.
    pub runs: Vec<CompareRun>,
    /// The checks of `reproduce.md`.
    pub checks: Vec<Check>,
    /// The rigid no-slip reference, one row per simulated wave count.
    pub rigid: Vec<RigidRow>,
}

/// The rigid no-slip reference of one simulation (`models::sim::rigid_kinematics`), with
/// the fit `both` over the window the simulation is analyzed in (NaN if it fails).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidRow {
    /// Waves on the body.
    pub waves: usize,
    /// Speed, retrograde ratio and wavelength length change.
    pub reference: RigidReference,
    /// Fit `both`: Q_strain.
    pub q_strain: f64,
    /// Fit `both`: Q_slip.
    pub q_slip: f64,
}

/// The rigid row of a finished simulation: its reference, and the fit `both` of its rigid
/// run from the same settling time.
fn rigid_row(waves: usize, simulation: &SimulationOutcome) -> RigidRow {
    let both = simulation
        .rigid_run
        .fit(simulation.settle_s, Variant::Both, &FitOptions::default())
        .ok()
        .filter(|f| f.converged());
    RigidRow {
        waves,
        reference: simulation.rigid,
        q_strain: both.as_ref().map_or(f64::NAN, |f| f.params.q_strain),
        q_slip: both.as_ref().map_or(f64::NAN, |f| f.params.q_slip),
    }
}

/// Id of the Fig. 31 simulation with `waves` waves.
pub fn simulation_id(waves: usize) -> String {
    format!("sim-{waves}w-12s")
}

/// The default robot fixture, whose figures stand beside the second prototype's.
pub const DEFAULT_FIXTURE: &str = "p2-semicolon-mm";

/// The robot fixtures `<dir>/p2-*/trial.csv`, sorted.
pub fn fixture_exports(dir: &Path) -> Result<Vec<PathBuf>, PipelineError> {
    let entries = std::fs::read_dir(dir).map_err(|e| {
        PipelineError::Usage(format!(
            "--fixtures {}: {e}; expected the folder holding p2-*/trial.csv",
            dir.display()
        ))
    })?;
    let mut found: Vec<PathBuf> = entries
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("p2-"))
        .map(|e| e.path().join("trial.csv"))
        .filter(|p| p.is_file())
        .collect();
    found.sort();
    Ok(found)
}

/// Runs everything into `out` (see the module docs).
pub fn reproduce(
    out: &Path,
    options: &ReproduceOptions,
    controller: Option<&ControllerRunner>,
) -> Result<ReproduceOutcome, PipelineError> {
    let analyze_options = AnalyzeOptions {
        write_rrd: options.write_rrd,
        ..AnalyzeOptions::default()
    };
    let mut dirs = Vec::new();
    let mut simulations = Vec::new();
    let mut rigid = Vec::new();
    for &waves in &options.waves {
        let params = SimParams {
            duration_s: options.duration_s,
            ..SimParams::fig31(waves)
        };
        let id = simulation_id(waves);
        tracing::info!(%id, "simulating");
        let outcome = simulation::run_simulation(
            &params,
            &id,
            &out.join("simulations"),
            &SimulateOptions {
                analyze: analyze_options.clone(),
                settle_s: None,
            },
        )?;
        dirs.push(outcome.dir.clone());
        simulations.push((waves, outcome.summary));
        rigid.push(rigid_row(waves, &outcome));
    }
    if let Some(runner) = controller {
        let dir = out.join("controller");
        std::fs::create_dir_all(&dir).map_err(|e| PipelineError::Output {
            path: dir.clone(),
            message: e.to_string(),
        })?;
        dirs.extend(runner(&dir)?);
    }
    if let Some(fixtures) = &options.fixtures {
        for export in fixture_exports(fixtures)? {
            let name = export
                .parent()
                .and_then(Path::file_name)
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "trial".into());
            let mut trial = peristalsis_ingest::load_trial(&export, None)?;
            trial.tracks.trial = name;
            let analysis = analyze::analyze_loaded(trial, &analyze_options)?;
            dirs.push(analysis.write(&out.join("trials"), &analyze_options)?);
        }
    }
    if dirs.is_empty() {
        return Err(PipelineError::Usage(
            "reproduce: nothing to compare (no simulations, controller runs or fixtures)".into(),
        ));
    }
    let runs = compare::load_runs(&dirs)?;
    compare::write_comparison(
        &runs,
        &out.join("comparison"),
        &CompareOptions {
            title: "Reproduction of the thesis comparisons (ch. 10)".into(),
            write_rrd: options.write_rrd,
        },
    )?;
    let checks = checks(&simulations, &runs);
    let outcome = ReproduceOutcome {
        simulations,
        runs,
        checks,
        rigid,
    };
    output::write_atomic(
        &out.join("reproduce.md"),
        reproduce_markdown(options, &outcome).as_bytes(),
    )?;
    Ok(outcome)
}

fn fmt(v: f64, d: usize) -> String {
    if v.is_finite() {
        format!("{v:.d$}")
    } else {
        "-".into()
    }
}

fn both_q(run: Option<&CompareRun>) -> (f64, f64) {
    let both = run
        .and_then(|r| r.fit("both"))
        .filter(|f| f.failure.is_none());
    (
        both.and_then(|f| f.q_strain).map_or(f64::NAN, |e| e.value),
        both.and_then(|f| f.q_slip).map_or(f64::NAN, |e| e.value),
    )
}

fn finite_all(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// A check's verdict: `None` when a value it needs is not known.
fn eval(ok: bool, known: bool) -> Option<bool> {
    known.then_some(ok)
}

/// The checks of `reproduce.md` (thesis ch. 10.1 and 10.2).
pub fn checks(simulations: &[(usize, Option<SimSummary>)], runs: &[CompareRun]) -> Vec<Check> {
    let summary = |w: usize| {
        simulations
            .iter()
            .find(|(n, _)| *n == w)
            .and_then(|(_, s)| *s)
    };
    let sim_run = |w: usize| {
        runs.iter()
            .find(|r| r.kind == SourceKind::Simulation && r.id == simulation_id(w))
    };
    let speeds: Vec<f64> = (1..=3)
        .map(|w| summary(w).map_or(f64::NAN, |s| s.speed_body_lengths_per_s))
        .collect();
    let fixture = runs
        .iter()
        .find(|r| r.kind == SourceKind::Trial && r.id == DEFAULT_FIXTURE);
    let mut out = wave_speed_checks(&speeds);
    out.extend(wave_fit_checks(sim_run(1), sim_run(3)));
    out.push(peak_strain_check(summary(1)));
    out.push(fixture_speed_check(fixture));
    out.push(fixture_slip_check(fixture));
    out.push(fixture_clip_check(fixture));
    out
}

/// Fig. 31: the simulated speeds with 1, 2 and 3 waves, their order and each against the
/// thesis.
fn wave_speed_checks(speeds: &[f64]) -> Vec<Check> {
    let thesis_speeds = [0.17, 0.12, 0.078];
    vec![
        Check {
            figure: "Fig. 31: speed with 1 / 2 / 3 waves (body lengths/s)".into(),
            thesis: "0.17 / 0.12 / 0.078".into(),
            ours: speeds
                .iter()
                .map(|s| fmt(*s, 3))
                .collect::<Vec<_>>()
                .join(" / "),
            criterion: "1 wave > 2 waves > 3 waves".into(),
            pass: eval(
                speeds[0] > speeds[1] && speeds[1] > speeds[2],
                finite_all(speeds),
            ),
        },
        Check {
            figure: "Fig. 31: each speed against the thesis".into(),
            thesis: "0.17 / 0.12 / 0.078".into(),
            ours: speeds
                .iter()
                .zip(thesis_speeds)
                .map(|(s, t)| format!("{} x", fmt(s / t, 2)))
                .collect::<Vec<_>>()
                .join(" / "),
            criterion: "each within a factor of 2".into(),
            pass: eval(
                speeds
                    .iter()
                    .zip(thesis_speeds)
                    .all(|(s, t)| *s > t / 2.0 && *s < t * 2.0),
                finite_all(speeds),
            ),
        },
    ]
}

/// Fig. 32/33: the fits of the 1-wave and 3-wave simulations (Q_strain, and Q_slip
/// relative to it).
fn wave_fit_checks(one: Option<&CompareRun>, three: Option<&CompareRun>) -> [Check; 2] {
    let (qs1, qp1) = both_q(one);
    let (qs3, qp3) = both_q(three);
    let (r1, r3) = (qp1 / qs1, qp3 / qs3);
    [
        Check {
            figure: "Fig. 32/33: Q_strain, 1 wave vs 3 waves (fit `both`)".into(),
            thesis: "0.4 vs 0.24".into(),
            ours: format!("{} vs {}", fmt(qs1, 3), fmt(qs3, 3)),
            criterion: "3 waves < 1 wave".into(),
            pass: eval(qs3 < qs1, finite_all(&[qs1, qs3])),
        },
        Check {
            figure: "Fig. 32/33: Q_slip/Q_strain, 1 wave vs 3 waves (fit `both`)".into(),
            thesis: "2 vs 0.92".into(),
            ours: format!("{} vs {}", fmt(r1, 2), fmt(r3, 2)),
            criterion: "1 wave > 3 waves (more slip with one wave)".into(),
            pass: eval(r1 > r3, finite_all(&[r1, r3])),
        },
    ]
}

/// ch. 10.1: the 1-wave simulation's peak strain against eq. 6-7's prediction.
fn peak_strain_check(one_wave: Option<SimSummary>) -> Check {
    let (peak, predicted) = one_wave.map_or((f64::NAN, f64::NAN), |s| {
        (s.peak_strain, s.predicted_peak_strain)
    });
    Check {
        figure: "ch. 10.1: peak strain, 1 wave, against eq. 6-7".into(),
        thesis: "1.8 vs 4.2".into(),
        ours: format!("{} vs {}", fmt(peak, 2), fmt(predicted, 2)),
        criterion: "measured < predicted".into(),
        pass: eval(peak < predicted, finite_all(&[peak, predicted])),
    }
}

/// ch. 10.2: the default fixture's speed, predicted by its fit against measured.
fn fixture_speed_check(fixture: Option<&CompareRun>) -> Check {
    let measured = fixture.map_or(f64::NAN, |r| r.mean_speed_mps * 60.0);
    let predicted = fixture
        .and_then(|r| r.fit("both"))
        .and_then(|f| f.model_speed_mps)
        .map_or(f64::NAN, |v| v * 60.0);
    Check {
        figure: format!(
            "ch. 10.2: second prototype speed, predicted (fit `both`) vs measured (m/min; fixture {DEFAULT_FIXTURE})"
        ),
        // The thesis prints only the measured speed; 4.3 m/min is eq. 3-10 computed from
        // its parameters, so it is not in this column.
        thesis: "4 measured (prediction not stated)".into(),
        ours: format!("{} vs {}", fmt(predicted, 2), fmt(measured, 2)),
        criterion: "prediction within 20 % of the measurement (eq. 3-10 from the thesis's parameters: 4.3 vs 4, 7.5 %)".into(),
        pass: eval(
            (predicted / measured - 1.0).abs() < 0.2,
            finite_all(&[predicted, measured]),
        ),
    }
}

/// Fig. 36 left: the default fixture's Q_strain and Q_slip without the clipping plane.
fn fixture_slip_check(fixture: Option<&CompareRun>) -> Check {
    let (qs, qp) = both_q(fixture);
    // A slip factor below 0 is no slip at all but a body pushed forward: the check must be
    // able to fail on it (it passed with Q_slip = -0.037 when it only asked Q_slip < Q_strain).
    Check {
        figure: format!(
            "Fig. 36 left: second prototype Q_strain, Q_slip (fit `both`; fixture {DEFAULT_FIXTURE}, synthetic: truth 0.54, 0.09 with a 0.35 clipping plane)"
        ),
        thesis: "0.54, 0.3".into(),
        ours: format!("{}, {}", fmt(qs, 3), fmt(qp, 3)),
        criterion: "0 <= Q_slip < Q_strain (some slip, less than the strain loss)".into(),
        pass: eval((0.0..qs).contains(&qp), finite_all(&[qs, qp])),
    }
}

/// Fig. 36 right: the default fixture's Q_slip with the clipping plane.
fn fixture_clip_check(fixture: Option<&CompareRun>) -> Check {
    let (cs, cp) = fixture
        .and_then(|r| r.fit("both_clip"))
        .filter(|f| f.failure.is_none())
        .map_or((f64::NAN, f64::NAN), |f| {
            (
                f.q_strain.map_or(f64::NAN, |e| e.value),
                f.q_slip.map_or(f64::NAN, |e| e.value),
            )
        });
    Check {
        figure: format!(
            "Fig. 36 right: Q_slip with the clipping plane (fit `both_clip`, fixture {DEFAULT_FIXTURE})"
        ),
        thesis: "0.09 (from 0.3 without the plane)".into(),
        ours: format!("{} (Q_strain {})", fmt(cp, 3), fmt(cs, 3)),
        criterion: "0 <= Q_slip < Q_strain".into(),
        pass: eval((0.0..cs).contains(&cp), finite_all(&[cs, cp])),
    }
}

/// `reproduce.md`.
pub fn reproduce_markdown(options: &ReproduceOptions, outcome: &ReproduceOutcome) -> String {
    let (runs, checks) = (&outcome.runs, &outcome.checks);
    let mut out = String::from("# Reproduction of the thesis comparisons\n\n");
    out.push_str(&format!(
        "Simulations: {} waves, 12 segments, {} s each (analyzed after the ramp plus two cam cycles). \
Runs compared: {} ({} trials, {} simulations, {} controller runs); table in `comparison/comparison.md`.\n\n",
        options
            .waves
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join(", "),
        options.duration_s,
        runs.len(),
        runs.iter().filter(|r| r.kind == SourceKind::Trial).count(),
        runs.iter()
            .filter(|r| r.kind == SourceKind::Simulation)
            .count(),
        runs.iter()
            .filter(|r| r.kind == SourceKind::Controller)
            .count(),
    ));
    out.push_str("| figure | thesis | ours | criterion | result |\n|---|---|---|---|---|\n");
    for c in checks {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} |\n",
            c.figure,
            c.thesis,
            c.ours,
            c.criterion,
            match c.pass {
                Some(true) => "pass",
                Some(false) => "FAIL",
                None => "n/a",
            }
        ));
    }
    if !outcome.rigid.is_empty() {
        out.push_str(RIGID_INTRO);
        out.push_str(
            "| waves | speed (body lengths/s) | Q_strain | Q_slip | Q_slip/Q_strain | retrograde | wavelength length change |\n|---|---|---|---|---|---|---|\n",
        );
        for r in &outcome.rigid {
            out.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} % |\n",
                r.waves,
                fmt(r.reference.speed_body_lengths_per_s, 3),
                fmt(r.q_strain, 3),
                fmt(r.q_slip, 3),
                fmt(r.q_slip / r.q_strain, 2),
                fmt(r.reference.retrograde_ratio, 2),
                fmt(100.0 * r.reference.wavelength_length_change, 1),
            ));
        }
    }
    out
}

/// Heading and reading of the rigid reference table in `reproduce.md`.
const RIGID_INTRO: &str = "\n## Rigid no-slip reference\n\n\
The same twelve segments as rigid eq. 6-4 rhombi at exactly the eq. 7-1 hoop, standing on \
their tallest feet, without mass, softness or friction (`models::sim::rigid_kinematics`), \
fitted like the simulations. The segments alone order the speeds as Fig. 31, and the fit \
reads their discrete steps as slip that grows with the number of waves: with four segments \
per wave, feet one wavelength apart stand together while that wavelength changes length, so \
they must slip. The thesis's reverse slip ordering (2 against 0.92) is not in these \
kinematics.\n\n";

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn controller_runner_results_enter_the_comparison() {
        // Guards the controller extension point: folders returned by a ControllerRunner are
        // compared as controller runs (here a stand-in: an analyzed fixture plus run.json).
        let fixture =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/p2-comma-decimal/trial.csv");
        let runner = move |dir: &Path| -> Result<Vec<PathBuf>, PipelineError> {
            let mut trial = peristalsis_ingest::load_trial(&fixture, None)?;
            trial.tracks.trial = "preset-a".into();
            let options = AnalyzeOptions {
                write_rrd: false,
                ..AnalyzeOptions::default()
            };
            let analysis = analyze::analyze_loaded(trial, &options)?;
            let out = analysis.write_with(dir, &options, |d| {
                output::write_file(
                    &d.join("run.json"),
                    br#"{"kind": "controller", "id": "preset-a", "mean_activation_pct": 42.0}"#,
                )
            })?;
            Ok(vec![out])
        };
        let work = tempfile::tempdir().unwrap();
        let options = ReproduceOptions {
            waves: Vec::new(),
            fixtures: None,
            write_rrd: false,
            ..ReproduceOptions::default()
        };
        let outcome = reproduce(work.path(), &options, Some(&runner)).unwrap();
        assert_eq!(outcome.runs.len(), 1);
        assert_eq!(outcome.runs[0].kind, SourceKind::Controller);
        assert_eq!(outcome.runs[0].mean_activation_pct, Some(42.0));
        assert!(work.path().join("controller/preset-a/run.json").is_file());
        assert!(work.path().join("comparison/comparison.parquet").is_file());
        let md = std::fs::read_to_string(work.path().join("reproduce.md")).unwrap();
        assert!(
            md.contains("1 controller runs") && md.contains("| n/a |"),
            "{md}"
        );
    }

    #[test]
    fn the_controller_presets_are_hooked_in() {
        // Guards that `reproduce` runs the controller presets.
        assert!(controller_presets().is_some());
    }
}
