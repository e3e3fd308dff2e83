//! Benchmark of the ch. 7 simulation: 10 s of simulated time, 12 segments, two waves.
//! Target: under 5 s wall on one core (issue 5). Run with
//! `cargo bench --workspace --profile dev --bench sim`.

use std::time::Instant;

use peristalsis_models::sim::{self, SimParams};

fn main() {
    let runs = 3;
    for waves in [1usize, 3] {
        let params = SimParams {
            duration_s: 10.0,
            ..SimParams::fig31(waves)
        };
        let mut times = Vec::with_capacity(runs);
        for _ in 0..runs {
            let start = Instant::now();
            let run = sim::simulate(&params).expect("simulation runs");
            times.push(start.elapsed().as_secs_f64());
            std::hint::black_box(run);
        }
        times.sort_by(f64::total_cmp);
        println!(
            "sim 10 s, 12 segments, {waves} wave(s), {} steps x {} substeps: median {:.3} s (min {:.3}, max {:.3}, {runs} runs)",
            (params.duration_s / params.time_step_s).round(),
            params.solver_substeps,
            times[runs / 2],
            times[0],
            times[runs - 1]
        );
    }
}
