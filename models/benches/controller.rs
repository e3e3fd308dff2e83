//! Benchmark of issue 4's speed targets:
//! - one 1800-step controller run (closed loop, noise on, all eight arrays recorded): target
//!   < 20 ms median. Also printed: the first run of the process (cold: page faults of the
//!   17 MB recording, the `LengthSolver2` table), the run without recording
//!   (`run_observed`), the noise generator alone, and the noise-free run;
//! - a 32 x 32 WieLeft x WieRight sweep of 1800-step runs on all cores: target < 30 s on
//!   2 cores (`BENCH_SWEEP_N=8` shrinks the grid to 8 x 8; `BENCH_SWEEP_N=0` skips it).
//!
//! Run: `cargo bench -p peristalsis-models --profile dev --bench controller` (the dev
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

fn main() {
    let runs = env_usize("BENCH_RUNS", 21);
    // `BENCH_PROFILE=1`: only the observed noise-free run, repeated, for `perf record`.
    // `BENCH_PROFILE=2`: observed runs with noise off, external, seeded, interleaved;
    // `BENCH_PROFILE=3`: seeded only.
    if env_usize("BENCH_PROFILE", 0) == 1 {
        let quiet = RunOptions {
            steps: 1800,
            noise: Noise::Off,
        };
        let params = ControllerParams::closed_loop();
        let mut times = Vec::with_capacity(runs);
        let mut last = 0.0;
        for _ in 0..runs {
            let t0 = Instant::now();
            run_observed(&params, &quiet, |step| {
                last += step.state(StateArray::Lml)[75]
            })
            .expect("run");
            times.push(t0.elapsed());
        }
        println!(
            "observed noise-free run: median {:.2} ms [check {last:.3}]",
            median(times).as_secs_f64() * 1e3
        );
        return;
    }
    if let p @ 2..=3 = env_usize("BENCH_PROFILE", 0) {
        let params = ControllerParams::closed_loop();
        let seq = peristalsis_models::controller::noise::noise_sequence(7, 1800, 150);
        let modes = if p == 2 {
            vec![Noise::Off, Noise::External(&seq), Noise::Seeded(7)]
        } else {
            vec![Noise::Seeded(7)]
        };
        let mut times = vec![Vec::with_capacity(runs); modes.len()];
        let mut last = 0.0;
        for _ in 0..runs {
            for (k, noise) in modes.iter().enumerate() {
                let opts = RunOptions {
                    steps: 1800,
                    noise: *noise,
                };
                let t0 = Instant::now();
                run_observed(&params, &opts, |step| {
                    last += step.state(StateArray::Lml)[75]
                })
                .expect("run");
                times[k].push(t0.elapsed());
            }
        }
        let names: &[&str] = if p == 2 {
            &["off", "external", "seeded"]
        } else {
            &["seeded"]
        };
        for (name, t) in names.iter().zip(times) {
            println!(
                "observed, noise {name}: median {:.2} ms (min {:.2})",
                median(t.clone()).as_secs_f64() * 1e3,
                min(&t).as_secs_f64() * 1e3
            );
        }
        println!("[check {last:.3}]");
        return;
    }
    let params = ControllerParams::closed_loop();
    let opts = RunOptions {
        steps: 1800,
        noise: Noise::Seeded(7),
    };
    let mut times = Vec::with_capacity(runs);
    let mut check = 0.0;
    let t0 = Instant::now();
    let cold = run(&params, &opts).expect("run");
    let cold_ms = t0.elapsed().as_secs_f64() * 1e3;
    check += cold.row_sum(StateArray::Lml, 1799);
    drop(cold);
    println!("controller run, first in the process (cold): {cold_ms:.2} ms");
    for _ in 0..runs {
        let t0 = Instant::now();
        let r = run(&params, &opts).expect("run");
        times.push(t0.elapsed());
        check += r.row_sum(StateArray::Lml, 1799);
    }
    println!(
        "controller run, 1800 steps, 150 elements: median {:.2} ms (min {:.2}) over {runs} runs (target < 20 ms) [check {check:.3}]",
        median(times.clone()).as_secs_f64() * 1e3,
        min(&times).as_secs_f64() * 1e3
    );
    let mut times = Vec::with_capacity(runs);
    for _ in 0..runs {
        let t0 = Instant::now();
        let mut last = 0.0;
        run_observed(&params, &opts, |step| {
            last = step.state(StateArray::Lml)[75]
        })
        .expect("run");
        times.push(t0.elapsed());
        check += last;
    }
    println!(
        "controller run, 1800 steps, noise on, observed without recording: median {:.2} ms (min {:.2}) [check {check:.3}]",
        median(times.clone()).as_secs_f64() * 1e3,
        min(&times).as_secs_f64() * 1e3
    );
    let mut times = Vec::with_capacity(runs);
    let mut buf = vec![0.0; 900];
    for seed in 0..runs {
        let t0 = Instant::now();
        let mut rng = NormalRng::new(seed as u64);
        for _ in 0..1800 {
            rng.fill(&mut buf);
            check += buf[7];
        }
        times.push(t0.elapsed());
    }
    println!(
        "noise of one run, 1800 x 900 normals: median {:.2} ms (min {:.2}) [check {check:.3}]",
        median(times.clone()).as_secs_f64() * 1e3,
        min(&times).as_secs_f64() * 1e3
    );
    let quiet = RunOptions {
        steps: 1800,
        noise: Noise::Off,
    };
    let mut times = Vec::with_capacity(runs);
    for _ in 0..runs {
        let t0 = Instant::now();
        let r = run(&params, &quiet).expect("run");
        times.push(t0.elapsed());
        check += r.row_sum(StateArray::ELong, 1799);
    }
    println!(
        "controller run, 1800 steps, noise off: median {:.2} ms (min {:.2}) over {runs} runs [check {check:.3}]",
        median(times.clone()).as_secs_f64() * 1e3,
        min(&times).as_secs_f64() * 1e3
    );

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
