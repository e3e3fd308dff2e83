//! Benchmark of issue 4's speed targets:
//! - one 1800-step controller run (closed loop, noise on, all eight arrays recorded): target
//!   < 20 ms median. Also printed: the first run of the process (cold: page faults of the
//!   17 MB recording, the `LengthSolver2` table), the run without recording
//!   (`run_observed`), the noise generator alone, and the noise-free run;
//! - a 32 x 32 WieLeft x WieRight sweep of 1800-step runs on all cores: target < 30 s on
//!   2 cores (`BENCH_SWEEP_N=8` shrinks the grid to 8 x 8; `BENCH_SWEEP_N=0` skips it).
//!
//! Run: `cargo bench --workspace --profile dev --bench controller` (the dev
//! profile builds the models crate at opt-level 3, see the workspace Cargo.toml).

use std::time::{Duration, Instant};

use peristalsis_models::controller::noise::NormalRng;
use peristalsis_models::controller::{
    ControllerParams, Noise, RunOptions, StateArray, SweepOptions, linspace, run, run_observed,
    sweep,
};

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

/// The fastest run: on a machine shared with other builds it is closer to the
/// uncontended figure than the median.
fn min(v: &[Duration]) -> Duration {
    v.iter().copied().min().unwrap_or_default()
}

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// Wall times of `runs` calls of `f`, and the sum of the check values `f` returns (printed,
/// so the work cannot be optimised away).
fn time_runs(runs: usize, mut f: impl FnMut(usize) -> f64) -> (Vec<Duration>, f64) {
    let mut times = Vec::with_capacity(runs);
    let mut check = 0.0;
    for k in 0..runs {
        let t0 = Instant::now();
        check += f(k);
        times.push(t0.elapsed());
    }
    (times, check)
}

/// `median M ms (min m)`.
fn summary(times: &[Duration]) -> String {
    format!(
        "median {:.2} ms (min {:.2})",
        median(times.to_vec()).as_secs_f64() * 1e3,
        min(times).as_secs_f64() * 1e3
    )
}

/// An observed (unrecorded) closed-loop run; returns a check value.
fn observed(params: &ControllerParams, noise: Noise) -> f64 {
    let opts = RunOptions { steps: 1800, noise };
    let mut last = 0.0;
    run_observed(params, &opts, |step| {
        last += step.state(StateArray::Lml)[75]
    })
    .expect("run");
    last
}

fn main() {
    let runs = env_usize("BENCH_RUNS", 21);
    let params = ControllerParams::closed_loop();
    // `BENCH_PROFILE=1`: only the observed noise-free run, repeated, for `perf record`;
    // `2`: observed runs with noise off, external and seeded, interleaved; `3`: seeded only.
    let profile = env_usize("BENCH_PROFILE", 0);
    if (1..=3).contains(&profile) {
        profile_runs(&params, profile, runs);
        return;
    }
    time_single_runs(&params, runs);
    time_sweep();
}

/// `BENCH_PROFILE` mode: observed runs only, one or several noise modes interleaved.
fn profile_runs(params: &ControllerParams, profile: usize, runs: usize) {
    let seq = peristalsis_models::controller::noise::noise_sequence(7, 1800, 150);
    let modes: Vec<(&str, Noise)> = match profile {
        1 => vec![("off", Noise::Off)],
        2 => vec![
            ("off", Noise::Off),
            ("external", Noise::External(&seq)),
            ("seeded", Noise::Seeded(7)),
        ],
        _ => vec![("seeded", Noise::Seeded(7))],
    };
    let mut times = vec![Vec::with_capacity(runs); modes.len()];
    let mut check = 0.0;
    for _ in 0..runs {
        for (k, (_, noise)) in modes.iter().enumerate() {
            let t0 = Instant::now();
            check += observed(params, *noise);
            times[k].push(t0.elapsed());
        }
    }
    for ((name, _), t) in modes.iter().zip(&times) {
        println!("observed, noise {name}: {}", summary(t));
    }
    println!("[check {check:.3}]");
}

/// Single 1800-step runs: the first (cold), recorded with noise, observed with noise, the
/// noise alone, recorded without noise.
fn time_single_runs(params: &ControllerParams, runs: usize) {
    let opts = RunOptions {
        steps: 1800,
        noise: Noise::Seeded(7),
    };
    let (cold, mut check) = time_runs(1, |_| {
        run(params, &opts)
            .expect("run")
            .row_sum(StateArray::Lml, 1799)
    });
    println!(
        "controller run, first in the process (cold): {:.2} ms",
        cold[0].as_secs_f64() * 1e3
    );
    let (times, c) = time_runs(runs, |_| {
        run(params, &opts)
            .expect("run")
            .row_sum(StateArray::Lml, 1799)
    });
    check += c;
    println!(
        "controller run, 1800 steps, 150 elements: {} over {runs} runs (target < 20 ms) [check {check:.3}]",
        summary(&times)
    );
    let (times, c) = time_runs(runs, |_| observed(params, Noise::Seeded(7)));
    check += c;
    println!(
        "controller run, 1800 steps, noise on, observed without recording: {} [check {check:.3}]",
        summary(&times)
    );
    let mut buf = vec![0.0; 900];
    let (times, c) = time_runs(runs, |seed| {
        let mut rng = NormalRng::new(seed as u64);
        let mut sum = 0.0;
        for _ in 0..1800 {
            rng.fill(&mut buf);
            sum += buf[7];
        }
        sum
    });
    check += c;
    println!(
        "noise of one run, 1800 x 900 normals: {} [check {check:.3}]",
        summary(&times)
    );
    let quiet = RunOptions {
        steps: 1800,
        noise: Noise::Off,
    };
    let (times, c) = time_runs(runs, |_| {
        run(params, &quiet)
            .expect("run")
            .row_sum(StateArray::ELong, 1799)
    });
    check += c;
    println!(
        "controller run, 1800 steps, noise off: {} over {runs} runs [check {check:.3}]",
        summary(&times)
    );
}

/// The open-loop sweep of `BENCH_SWEEP_N` x `BENCH_SWEEP_N` runs (default 32; 0 skips it).
fn time_sweep() {
    let n = env_usize("BENCH_SWEEP_N", 32);
    if n == 0 {
        return;
    }
    let grid = linspace(0.5, 8.0, n);
    let t0 = Instant::now();
    let s = sweep(
        &ControllerParams::open_loop(),
        &grid,
        &grid,
        &SweepOptions::default(),
    )
    .expect("sweep");
    let elapsed = t0.elapsed();
    let moving = s.temporal_frequency.iter().filter(|f| **f != 0.0).count();
    println!(
        "sweep {n} x {n} of 1800-step runs on {} threads: {:.2} s (target < 30 s for 32 x 32 on 2 cores) [{moving} moving cells]",
        rayon::current_num_threads(),
        elapsed.as_secs_f64()
    );
}
