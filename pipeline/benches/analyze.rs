//! Benchmark of issue 2's speed targets, on one core:
//! - ingest + derive + fit (all four variants and the measured-strain fit) of a 60 s,
//!   100 fps, 12-marker trial: target < 100 ms median;
//! - the `.rrd` recording of that trial: target < 200 ms median;
//!
//! and of issue 27's: the gait stage (stance and swing, cycles, body wave) costs at most
//! 10 % of the analysis, on that trial and on a stance/swing trial of the same size.
//!
//! Run: `cargo bench --workspace --profile dev --bench analyze` (the dev profile builds the
//! workspace crates optimised, see Cargo.toml; a release build is faster still).
//! The trial is made by `peristalsis synth`'s generator and written as a WINanalyze CSV.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use peristalsis_ingest::TrialMeta;
use peristalsis_ingest::winanalyze::{Unit, WriteOptions, write_winanalyze};
use peristalsis_pipeline::synth::export::{ExportLayout, to_export};
use peristalsis_pipeline::synth::gait::{StanceSwing, generate_stance_swing};
use peristalsis_pipeline::synth::{SynthSpec, generate};
use peristalsis_pipeline::trial::gait::gait_trial;
use peristalsis_pipeline::trial::{AnalyzeOptions, analyze};

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn main() {
    let runs: usize = std::env::var("BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(15);
    let dir = tempfile::tempdir().expect("tmp");
    let (csv, csv_bytes) = write_bench_trial(dir.path());
    let options = AnalyzeOptions {
        write_rrd: false,
        ..AnalyzeOptions::default()
    };
    let (analysis, analyze_times) = time_analyze(&csv, &options, runs);
    let analyze_ms = median(analyze_times.clone()).as_secs_f64() * 1e3;
    print_stage_breakdown(&csv, &options, runs.min(7));
    print_gait_cost("continuum trial", &csv, analyze_ms, runs);
    let gait_csv = write_stance_swing_trial(dir.path());
    let (_, gait_times) = time_analyze(&gait_csv, &options, runs.min(7));
    print_gait_cost(
        "stance/swing trial",
        &gait_csv,
        median(gait_times).as_secs_f64() * 1e3,
        runs,
    );
    let rrd_times = time_recording(&analysis, dir.path(), runs);
    let clip = analysis
        .fits
        .iter()
        .find(|f| f.variant.name() == "both_clip")
        .expect("clip");
    println!(
        "trial: {} frames x {} markers, CSV {:.2} MB; both_clip {:?} after {} iterations ({} evaluations): Q_strain {:.4} Q_slip {:.4} eps_floor {:.4} (truth 0.54 0.09 0.35)",
        analysis.derived.n_frames(),
        analysis.derived.markers.len(),
        csv_bytes as f64 / 1e6,
        clip.status,
        clip.iterations,
        clip.evaluations,
        clip.params.q_strain,
        clip.params.q_slip,
        clip.params.eps_floor.unwrap_or(f64::NAN)
    );
    print_timing("ingest+derive+fit:", analyze_times, runs, 100);
    print_timing("rrd write:        ", rrd_times, runs, 200);
}

/// The benchmark trial (60 s, 100 fps, 12 markers, the fixture's truth) as a WINanalyze
/// CSV with its sidecar in `dir`; returns the CSV's path and size in bytes.
fn write_bench_trial(dir: &Path) -> (PathBuf, usize) {
    let spec = SynthSpec {
        q_strain: 0.54,
        q_slip: 0.09,
        eps_floor: Some(0.35),
        cam_phase_rad: 0.7,
        seed: 42,
        ..bench_spec()
    };
    write_trial(dir, "bench", &spec, &generate(&spec))
}

/// The sampling, noise and dropouts of the benchmark trials: Table 1's robot with the design
/// rest length, 60 s at 100 fps, 12 markers, 0.5 mm noise, four dropouts of 5 frames.
fn bench_spec() -> SynthSpec {
    let mut meta = TrialMeta::default();
    meta.robot.segment_rest_length_m = Some(0.0275);
    SynthSpec {
        meta,
        q_strain: 0.0,
        q_slip: 0.0,
        eps_floor: None,
        cam_phase_rad: 0.0,
        noise_sigma_m: 0.0005,
        noise_ar1: 0.0,
        frame_rate_hz: 100.0,
        duration_s: 60.0,
        dropouts: 4,
        dropout_frames: 5,
        n_markers: 12,
        start_x_m: 1.0,
        seed: 0,
    }
}

/// Writes `trial` as `<dir>/<name>.csv` with its sidecar; the CSV's path and size in bytes.
fn write_trial(
    dir: &Path,
    name: &str,
    spec: &SynthSpec,
    trial: &peristalsis_pipeline::synth::SynthTrial,
) -> (PathBuf, usize) {
    let csv = dir.join(format!("{name}.csv"));
    let bytes = write_winanalyze(&to_export(trial, &bench_layout()), &WriteOptions::default());
    std::fs::write(&csv, &bytes).expect("write csv");
    std::fs::write(
        dir.join(format!("{name}.toml")),
        toml::to_string(&spec.meta).expect("toml"),
    )
    .expect("write toml");
    (csv, bytes.len())
}

/// The export layout of the benchmark trials: mm, time column, 100 fps.
fn bench_layout() -> ExportLayout {
    ExportLayout {
        unit: Unit::Mm,
        per_metre: 1000.0,
        x_sign: 1.0,
        with_time: true,
        frame_rate_hz: 100.0,
        title: "bench".into(),
    }
}

/// A 60 s, 100 fps, 12-marker stance/swing trial (`synth --stance-swing` defaults, four
/// dropouts) as a CSV with its sidecar in `dir`; returns the CSV's path.
fn write_stance_swing_trial(dir: &Path) -> PathBuf {
    let spec = SynthSpec {
        seed: 43,
        ..bench_spec()
    };
    let trial = generate_stance_swing(&spec, &StanceSwing::default());
    write_trial(dir, "walk", &spec, &trial).0
}

/// The gait stage alone (median of `runs` on one derived trial) against the median of the
/// whole analysis, `analyze_ms`: issue 27's target is at most 10 %.
fn print_gait_cost(what: &str, csv: &Path, analyze_ms: f64, runs: usize) {
    let trial = peristalsis_ingest::load_trial(csv, None).expect("load");
    let derived = peristalsis_pipeline::trial::derive::derive(
        &trial.tracks,
        &trial.meta,
        &Default::default(),
    )
    .expect("derive");
    let mut times = Vec::with_capacity(runs);
    let mut cycles = 0;
    for _ in 0..runs {
        let start = Instant::now();
        let gait = gait_trial(&trial, &derived).expect("gait");
        times.push(start.elapsed());
        cycles = gait.cycles.len();
    }
    let gait_ms = median(times).as_secs_f64() * 1e3;
    println!(
        "gait stage ({what}, {cycles} cycles): median {gait_ms:.2} ms = {:.1} % of the analysis ({analyze_ms:.1} ms); target <= 10 %",
        100.0 * gait_ms / analyze_ms
    );
}

/// `runs` whole analyses (ingest + derive + fit); the last analysis and every time.
fn time_analyze(
    csv: &Path,
    options: &AnalyzeOptions,
    runs: usize,
) -> (peristalsis_pipeline::trial::Analysis, Vec<Duration>) {
    let mut analysis = None;
    let mut times = Vec::with_capacity(runs);
    for _ in 0..runs {
        let start = Instant::now();
        let a = analyze(csv, None, options).expect("analyze");
        times.push(start.elapsed());
        analysis = Some(a);
    }
    (analysis.expect("at least one run"), times)
}

/// Stage breakdown (medians of `runs`) to show where the time goes: load, derive, and each
/// fit variant (a one-variant analysis less load and derive).
fn print_stage_breakdown(csv: &Path, options: &AnalyzeOptions, runs: usize) {
    let mut load_t = Vec::new();
    let mut derive_t = Vec::new();
    let mut fit_t: Vec<Vec<Duration>> = vec![Vec::new(); options.variants.len()];
    for _ in 0..runs {
        let start = Instant::now();
        let trial = peristalsis_ingest::load_trial(csv, None).expect("load");
        load_t.push(start.elapsed());
        let start = Instant::now();
        let _ = peristalsis_pipeline::trial::derive::derive(
            &trial.tracks,
            &trial.meta,
            &options.derive,
        )
        .expect("derive");
        derive_t.push(start.elapsed());
        for (k, &variant) in options.variants.iter().enumerate() {
            let one = AnalyzeOptions {
                variants: vec![variant],
                ..options.clone()
            };
            let start = Instant::now();
            let _ = analyze(csv, None, &one).expect("analyze");
            fit_t[k].push(start.elapsed());
        }
    }
    let ms = |v: Vec<Duration>| median(v).as_secs_f64() * 1e3;
    let load_ms = ms(load_t);
    let derive_ms = ms(derive_t);
    println!("  load (CSV ingest) {load_ms:.1} ms, derive {derive_ms:.1} ms");
    for (k, t) in fit_t.into_iter().enumerate() {
        println!(
            "  fit {:<10} {:.1} ms",
            options.variants[k].name(),
            ms(t) - load_ms - derive_ms
        );
    }
}

/// `runs` writes of the analysis' `.rrd` recording into `dir`; every time.
fn time_recording(
    analysis: &peristalsis_pipeline::trial::Analysis,
    dir: &Path,
    runs: usize,
) -> Vec<Duration> {
    let mut times = Vec::with_capacity(runs);
    for i in 0..runs {
        let path = dir.join(format!("bench-{i}.rrd"));
        let start = Instant::now();
        analysis.write_recording(&path).expect("rrd");
        times.push(start.elapsed());
    }
    times
}

/// One result line: median and minimum against the target.
fn print_timing(what: &str, times: Vec<Duration>, runs: usize, target_ms: u32) {
    let min = times.iter().min().copied().unwrap_or_default();
    let med = median(times);
    println!(
        "{what} median {:.1} ms (min {:.1} ms) over {runs} runs; target < {target_ms} ms",
        med.as_secs_f64() * 1e3,
        min.as_secs_f64() * 1e3
    );
}
