//! Guards issue 27's gait stage end to end: synthetic stance/swing trials with a known gait
//! (`peristalsis synth --stance-swing`, not the fit model) analyzed through the binary give
//! back their duty factor (within 0.04), stride and cycle time (3 %), backward slip (1 mm),
//! wave speed (5 %) and the exact number of complete cycles per marker; gaps and noise
//! neither create nor merge cycles; an MCAP trial's commands and power give the anchoring's
//! delay and the cost of transport; `cycles.parquet`, the recording, the batch summary and
//! `compare` carry the gait.

use std::path::Path;

use peristalsis_pipeline::record::read_rrd_summary;
use peristalsis_tests::{run, run_in, s, stderr};
use polars::prelude::*;
use serde_json::Value;

/// Writes a stance/swing trial with `extra` synth flags into `dir` and analyzes it; returns
/// (the truth, the `derived.json` gait record, the trial's output folder).
fn analyzed(
    dir: &Path,
    name: &str,
    extra: &[&str],
    analyze: &[&str],
) -> (Value, Value, std::path::PathBuf) {
    let export = dir.join(name);
    let mut args = vec!["synth", "--out", s(&export), "--stance-swing"];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert!(o.status.success(), "synth: {}", stderr(&o));
    let out = dir.join("out");
    let mut args = vec!["analyze", s(&export), "--out", s(&out)];
    args.extend_from_slice(analyze);
    let o = run(&args);
    assert!(o.status.success(), "analyze: {}", stderr(&o));
    let stem = export.file_stem().and_then(|s| s.to_str()).expect("stem");
    let truth_path = export.with_file_name(format!("{stem}.truth.json"));
    let truth: Value =
        serde_json::from_str(&std::fs::read_to_string(truth_path).expect("truth")).expect("json");
    let trial_dir = out.join(stem);
    let derived: Value = serde_json::from_str(
        &std::fs::read_to_string(trial_dir.join("derived.json")).expect("derived.json"),
    )
    .expect("json");
    (truth["truth"].clone(), derived["gait"].clone(), trial_dir)
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// Every onset of the truth is clearly seen or clearly not (more than 0.2 s or less than
/// 0.07 s from both ends: the observability limit is 0.15 s), so the exact cycle count is
/// not decided by a sample either way.
fn assert_clear_ends(truth: &Value) {
    let duration = f(&truth["duration_s"]);
    for onsets in truth["stance_onsets_s"].as_array().expect("onsets") {
        for t in onsets.as_array().expect("onsets").iter().map(f) {
            for margin in [t, duration - t] {
                assert!(
                    !(0.07..=0.2).contains(&margin),
                    "test setup: onset {t} s is {margin:.3} s from an end, near the 0.15 s limit"
                );
            }
        }
    }
}

/// The tolerances of issue 27 on the trial-level numbers.
fn assert_gait_within_tolerance(truth: &Value, gait: &Value, what: &str) {
    let mean = |k: &str| f(&gait[k]["mean"]);
    let rel = |k: &str, t: &str| (mean(k) / f(&truth[t]) - 1.0).abs();
    assert!(
        (mean("duty_factor") - f(&truth["duty_factor"])).abs() <= 0.04,
        "{what}: duty {} vs {}",
        mean("duty_factor"),
        truth["duty_factor"]
    );
    assert!(
        rel("stride_length_m", "stride_length_m") <= 0.03,
        "{what}: stride {}",
        gait["stride_length_m"]
    );
    assert!(
        rel("cycle_time_s", "cycle_time_s") <= 0.03,
        "{what}: cycle {}",
        gait["cycle_time_s"]
    );
    assert!(
        (mean("stance_slip_m") - f(&truth["stance_slip_m"])).abs() <= 0.001,
        "{what}: slip {} vs {}",
        gait["stance_slip_m"],
        truth["stance_slip_m"]
    );
    assert!(
        rel("wave_speed_mps", "wave_speed_mps") <= 0.05,
        "{what}: wave {} vs {}",
        gait["wave_speed_mps"],
        truth["wave_speed_mps"]
    );
    assert_eq!(gait["wave_direction"], "head_to_tail", "{what}");
}

/// The true complete cycles of each marker, head first.
fn true_cycles(truth: &Value) -> Vec<u64> {
    truth["complete_cycles"]
        .as_array()
        .expect("counts")
        .iter()
        .map(|c| c.as_u64().expect("count"))
        .collect()
}

/// The complete cycles of each marker, head first, from `derived.json`.
fn cycles_per_marker(gait: &Value) -> Vec<u64> {
    gait["per_marker"]
        .as_array()
        .expect("per_marker")
        .iter()
        .map(|m| m["complete_cycles"].as_u64().expect("count"))
        .collect()
}

// Guards the tolerances and the exact cycle counts on two gaits: Table 1's robot at 100 fps
// (duty 0.6, 30 mm strides, 1 mm slip), and at 50 fps a slower one (45 rpm) with a short
// stance, longer strides and more slip; each also checks cycles.parquet (read by polars)
// and the first one the recording.
#[test]
fn stance_swing_trials_recover_their_gait() {
    let work = tempfile::tempdir().expect("tmp");
    let (truth, gait, dir) = analyzed(
        work.path(),
        "a.csv",
        &[
            "--duration-s",
            "8.02",
            "--first-onset-s",
            "0.03",
            "--seed",
            "11",
        ],
        &[],
    );
    assert_clear_ends(&truth);
    assert_gait_within_tolerance(&truth, &gait, "table 1");
    let expected = true_cycles(&truth);
    assert_eq!(cycles_per_marker(&gait), expected);
    assert!(gait["contact_agreement"].as_f64().expect("agreement") > 0.95);

    // cycles.parquet: one row per marker and cycle, the same numbers as derived.json.
    let file = std::fs::File::open(dir.join("cycles.parquet")).expect("cycles.parquet");
    let df = ParquetReader::new(file).finish().expect("parquet");
    assert_eq!(df.height() as u64, expected.iter().sum::<u64>());
    let duty = df
        .column("duty_factor")
        .and_then(|c| c.f64())
        .expect("duty")
        .mean();
    assert!((duty.expect("mean") - f(&gait["duty_factor"]["mean"])).abs() < 1e-12);

    // The recording: each marker's gait timeline has one point per anchored frame.
    let rrd = read_rrd_summary(&dir.join("a.rrd")).expect("rrd");
    let derived =
        ParquetReader::new(std::fs::File::open(dir.join("derived.parquet")).expect("derived"))
            .finish()
            .expect("parquet");
    let marker = derived
        .column("marker")
        .and_then(|c| c.str())
        .expect("marker");
    let phase = derived
        .column("phase")
        .and_then(|c| c.str())
        .expect("phase");
    let stance = marker
        .iter()
        .zip(phase.iter())
        .filter(|(m, p)| *m == Some("P1") && *p == Some("stance"))
        .count();
    assert_eq!(
        rrd.entity("gait/stance/P1").expect("gait timeline").rows,
        stance
    );

    let (truth, gait, _) = analyzed(
        &work.path().join("b"),
        "b.csv",
        &[
            "--rpm",
            "45",
            "--fps",
            "50",
            "--duty-factor",
            "0.45",
            "--stride-mm",
            "45",
            "--stance-slip-mm",
            "3",
            "--ramp-s",
            "0.08",
            "--duration-s",
            "9.6",
            "--first-onset-s",
            "0.05",
            "--noise-mm",
            "0.3",
            "--seed",
            "12",
        ],
        &["--no-rrd", "--no-report"],
    );
    assert_clear_ends(&truth);
    assert_gait_within_tolerance(&truth, &gait, "45 rpm, 50 fps");
    let expected = true_cycles(&truth);
    assert_eq!(cycles_per_marker(&gait), expected);
}

// Guards that gaps and noise neither create nor merge cycles: with 2 mm tracking noise (four
// times the fixtures') and long dropouts (0.25 s, left as gaps), every cycle found starts at
// a true stance onset of its marker and lasts one true cycle (a created or merged one would
// be off by a third or more); cycles through a gap are left out, never bridged, so there are
// fewer, and the trial-level numbers still meet the tolerances.
#[test]
fn gaps_and_noise_do_not_create_or_merge_cycles() {
    let work = tempfile::tempdir().expect("tmp");
    let (truth, gait, _) = analyzed(
        work.path(),
        "noisy.csv",
        &[
            "--duration-s",
            "8.02",
            "--first-onset-s",
            "0.03",
            "--noise-mm",
            "2",
            "--dropouts",
            "8",
            "--dropout-frames",
            "25",
            "--seed",
            "13",
        ],
        &["--no-rrd", "--no-report"],
    );
    let cycle = f(&truth["cycle_time_s"]);
    let onsets: Vec<Vec<f64>> = truth["stance_onsets_s"]
        .as_array()
        .expect("onsets")
        .iter()
        .map(|o| o.as_array().expect("onsets").iter().map(f).collect())
        .collect();
    let markers: Vec<String> = (1..=onsets.len()).map(|k| format!("P{k}")).collect();
    let cycles = gait["cycles"].as_array().expect("cycles");
    assert!(!cycles.is_empty());
    for c in cycles {
        let m = markers
            .iter()
            .position(|n| c["marker"] == n.as_str())
            .expect("marker");
        let start = f(&c["start_s"]);
        let nearest = onsets[m]
            .iter()
            .map(|t| (t - start).abs())
            .fold(f64::INFINITY, f64::min);
        // A cycle made by noise or across a gap starts away from a true onset, or lasts a
        // fraction or a multiple of a true cycle; timing noise is a few hundredths.
        assert!(
            nearest < 0.1,
            "a cycle of {} starts at {start} s, no true onset near",
            markers[m]
        );
        assert!(
            (f(&c["cycle_time_s"]) / cycle - 1.0).abs() < 0.15,
            "created or merged: {c}"
        );
    }
    let complete: u64 = true_cycles(&truth).iter().sum();
    let found = cycles.len() as u64;
    assert!(
        found < complete,
        "the gaps must cost cycles: {found} of {complete}"
    );
    assert!(
        found * 10 >= complete * 7,
        "too many lost: {found} of {complete}"
    );
    assert!(
        gait["partial_cycles"].as_u64().expect("partial") > 24,
        "gaps add partial pieces"
    );
    assert_gait_within_tolerance(&truth, &gait, "noise and gaps");

    // Noise alone (no gap): the exact count.
    let (truth, gait, _) = analyzed(
        &work.path().join("n"),
        "n.csv",
        &[
            "--duration-s",
            "8.02",
            "--first-onset-s",
            "0.03",
            "--noise-mm",
            "1.5",
            "--seed",
            "14",
        ],
        &["--no-rrd", "--no-report"],
    );
    let expected = true_cycles(&truth);
    assert_eq!(cycles_per_marker(&gait), expected);
}

// Guards commanded against realised and the cost of transport: a stance/swing MCAP trial
// carries actuator commands and power on the topics its record names; the anchoring lags
// each command by the true delay (within 5 ms) and the cost of transport is P / (m g v)
// within 3 %.
#[test]
fn mcap_commands_and_power_give_delay_and_cost_of_transport() {
    let work = tempfile::tempdir().expect("tmp");
    let (truth, gait, _) = analyzed(
        work.path(),
        "run.mcap",
        &[
            "--duration-s",
            "8.02",
            "--first-onset-s",
            "0.03",
            "--command-delay-s",
            "0.08",
            "--power-w",
            "6",
            "--mass-kg",
            "1.5",
            "--seed",
            "15",
        ],
        &["--no-rrd", "--no-report"],
    );
    let delay = &gait["commands"]["delay_s"];
    assert_eq!(delay["n"], 12, "{gait}");
    assert!(
        (f(&delay["mean"]) - f(&truth["command_delay_s"])).abs() < 0.005,
        "{delay}"
    );
    let t = &gait["transport"];
    assert!(
        (f(&t["mean_power_w"]) / f(&truth["mean_power_w"]) - 1.0).abs() < 0.03,
        "{t}"
    );
    assert!(
        (f(&t["cost_of_transport"]) / f(&truth["cost_of_transport"]) - 1.0).abs() < 0.03,
        "{t} vs {}",
        truth["cost_of_transport"]
    );
}

// Guards that the batch summary and `compare` carry the gait: a batch of a stance/swing
// trial and a continuum fixture has the `gait_*` columns (the stance/swing trial's duty
// factor near its truth); the comparison of that trial with a short simulation lists both
// runs' gait in comparison.csv, comparison.md and its report.
#[test]
fn batch_summary_and_compare_carry_the_gait() {
    let work = tempfile::tempdir().expect("tmp");
    let archive = work.path().join("archive");
    std::fs::create_dir_all(archive.join("p2")).expect("mkdir");
    let o = run(&[
        "synth",
        "--out",
        s(&archive.join("gait/run.csv")),
        "--stance-swing",
        "--duration-s",
        "6",
        "--seed",
        "16",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for file in ["trial.csv", "trial.toml"] {
        std::fs::copy(
            peristalsis_tests::workspace_root()
                .join("fixtures/p2-tab-frames")
                .join(file),
            archive.join("p2").join(file),
        )
        .expect("copy");
    }
    let batch = work.path().join("batch");
    let o = run(&["batch", s(&archive), "--out", s(&batch), "--no-rrd"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let file = std::fs::File::open(batch.join("summary.parquet")).expect("summary");
    let df = ParquetReader::new(file).finish().expect("parquet");
    for name in [
        "gait_duty_factor_mean",
        "gait_stride_length_m_sd",
        "gait_wave_speed_mps_mean",
        "gait_complete_cycles",
    ] {
        assert!(
            df.column(name).is_ok(),
            "{name} missing: {:?}",
            df.get_column_names()
        );
    }
    let ids = df.column("id").and_then(|c| c.str()).expect("id").clone();
    let duty = df
        .column("gait_duty_factor_mean")
        .and_then(|c| c.f64())
        .expect("duty")
        .clone();
    // Trials are named by their ids: the stance/swing trial is `run`.
    let row = ids
        .iter()
        .position(|i| i == Some("run"))
        .expect("the stance/swing trial's row");
    assert!((duty.get(row).expect("duty") - 0.6).abs() < 0.04);

    let sim = work.path().join("sim");
    let o = run_in(
        work.path(),
        &[
            "simulate",
            "--waves",
            "2",
            "--duration",
            "6",
            "--out",
            s(&sim),
            "--no-rrd",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let cmp = work.path().join("cmp");
    let trial_dir = batch.join("run");
    let o = run(&[
        "compare",
        s(&trial_dir),
        s(&sim),
        "--out",
        s(&cmp),
        "--no-rrd",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(cmp.join("comparison.csv")).expect("csv");
    let header = csv.lines().next().expect("header");
    assert!(header.contains("gait_duty_factor_mean") && header.contains("gait_wave_direction"));
    let md = std::fs::read_to_string(cmp.join("comparison.md")).expect("md");
    let gait_section = md.split("## Gait").nth(1).expect("gait section");
    assert_eq!(
        gait_section.matches("head_to_tail").count(),
        2,
        "{gait_section}"
    );
    let html = std::fs::read_to_string(cmp.join("report.html")).expect("report");
    assert!(html.contains("id=\"comparison-gait\""));
}
