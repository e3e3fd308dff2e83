//! Rendering times of the HTML reports (no target in the issue; recorded so regressions
//! show): a 60 s, 100 fps, 12-marker trial (12 x 6000 kymographs), a 150-element x 1800-step
//! controller run with a 32 x 32 sweep, and a 1000-trial batch.
//!
//! Run: `cargo bench --workspace --profile dev --bench render` (`BENCH_RUNS`, default 15).

use std::time::{Duration, Instant};

use peristalsis_reports::{ControllerReport, batch_html, controller_html, trial_html};

#[allow(dead_code)]
#[path = "../tests/it/common.rs"]
mod common;

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn time(name: &str, runs: usize, f: &dyn Fn() -> usize) {
    let mut bytes = 0;
    let times: Vec<Duration> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            bytes = f();
            t.elapsed()
        })
        .collect();
    println!(
        "{name:<44} median {:>8.1} ms over {runs} runs, {:>9} bytes",
        median(times).as_secs_f64() * 1e3,
        bytes
    );
}

fn main() {
    let runs: usize = std::env::var("BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(15);
    let trial = common::trial("bench", 6000, 12);
    time("trial 12 markers x 6000 frames", runs, &|| {
        trial_html(&trial).expect("render").len()
    });
    let controller = ControllerReport {
        run: Some(common::controller_run(1800)),
        sweep: Some(common::sweep(32)),
        ..common::controller()
    };
    time("controller 150 x 1800 + 32 x 32 sweep", runs, &|| {
        controller_html(&controller).expect("render").len()
    });
    let mut batch = common::batch();
    batch.rows = (0..1000)
        .map(|i| common::batch_row(&format!("t{i:04}"), 0.5 + (i % 7) as f64 * 0.01, 0.3, 0.06))
        .collect();
    time("batch 1000 trials", runs, &|| {
        batch_html(&batch).expect("render").len()
    });
}
