//! Guards `peristalsis simulate`, `compare` and `reproduce` end to end (issue 5): every
//! output, the Fig. 31 speed ordering, the comparison table's rows and kinds, the error on a
//! bogus folder, and the entities of the recordings.
//!
//! Simulations are the expensive part (about 0.3 s of wall time per simulated second on this
//! machine), so the two simulations are run once and shared by the tests that need them.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use peristalsis_pipeline::record::read_rrd_summary;
use peristalsis_tests::{run, stderr, stdout};
use polars::prelude::*;

/// Simulated time of the shared runs: the 1-wave window then covers 1.5 cam cycles after
/// 3.7 s of settling (ramp + start-up), enough for a stable speed (docs/science/simulation.md, "Torsional springs": 0.164 body
/// lengths/s over 9 s runs; the factor 2 between 1 and 3 waves leaves a wide margin).
const DURATION: &str = "7";

fn read_parquet(path: &Path) -> DataFrame {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    ParquetReader::new(file).finish().expect("parquet")
}

fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("json")
}

/// The shared simulation folder: `sim-1w-12s`, `sim-3w-12s` and the analyzed default
/// fixture `trial`.
fn shared() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        // Under the target dir (not /tmp), replaced on every run, so nothing accumulates.
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("it-simulate-shared");
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("mkdir");
        let out = dir.to_str().expect("utf8");
        for waves in ["1", "3"] {
            let o = run(&[
                "simulate",
                "--waves",
                waves,
                "--duration",
                DURATION,
                "--out",
                out,
            ]);
            assert!(o.status.success(), "simulate {waves}: {}", stderr(&o));
        }
        let o = run(&[
            "analyze",
            "fixtures/p2-semicolon-mm/trial.csv",
            "--out",
            out,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        dir
    })
}

#[test]
fn simulate_writes_every_output_and_one_wave_is_faster_than_three() {
    // Guards the simulate outputs (analysis + sim.parquet + run.json + recording) and the
    // Fig. 31 ordering through the command: 1 wave faster than 3 (thesis 0.17 > 0.078).
    let dir = shared();
    let mut speeds = Vec::new();
    for waves in [1, 3] {
        let id = format!("sim-{waves}w-12s");
        let d = dir.join(&id);
        for f in [
            "tracks.parquet",
            "derived.parquet",
            "derived.json",
            "fit.json",
            "summary.md",
            "sim.parquet",
            "run.json",
        ] {
            assert!(d.join(f).is_file(), "{id}: missing {f}");
        }
        assert!(d.join(format!("{id}.rrd")).is_file(), "{id}: no recording");
        let run_json = read_json(&d.join("run.json"));
        assert_eq!(run_json["kind"], "simulation");
        assert_eq!(run_json["id"], id.as_str());
        assert_eq!(run_json["parameters"]["n_waves"], waves);
        assert_eq!(run_json["parameters"]["n_segments"], 12);
        assert_eq!(run_json["parameters"]["duration_s"], 7.0);
        let s = &run_json["summary"];
        let bl = s["speed_body_lengths_per_s"].as_f64().expect("speed");
        assert!(
            s["peak_strain"].as_f64().expect("peak")
                < s["predicted_peak_strain"].as_f64().expect("pred"),
            "peak strain below eq. 6-7"
        );
        // The segment range and retrograde motion (ch. 10.1) are reported, and consistent.
        let (lo, hi) = (
            s["min_segment_length_m"].as_f64().expect("min"),
            s["max_segment_length_m"].as_f64().expect("max"),
        );
        assert!(
            0.0 < lo && lo < hi && hi < 1.0,
            "segment range {lo}..{hi} m"
        );
        let back = s["retrograde_ratio"].as_f64().expect("retrograde");
        let back_contact = s["retrograde_in_contact_ratio"]
            .as_f64()
            .expect("in contact");
        assert!((0.0..=1.0).contains(&back) && (0.0..=back).contains(&back_contact));
        // The rigid no-slip reference of the same body (ch. 10.1): with one wave faster than
        // the soft body (0.23 against 0.17 body lengths/s), with three about as fast (0.085
        // against 0.099); its wavelength nearly constant with 12 segments per wave, 11.5 %
        // off with 4.
        let rigid = &run_json["rigid_reference"];
        let rigid_bl = rigid["speed_body_lengths_per_s"]
            .as_f64()
            .expect("rigid speed");
        assert!(
            rigid_bl > 0.5 * bl && bl > 0.0,
            "rigid {rigid_bl}, soft {bl}"
        );
        if waves == 1 {
            assert!(rigid_bl > bl, "rigid {rigid_bl}, soft {bl}");
        }
        let change = rigid["wavelength_length_change"].as_f64().expect("change");
        let expected = if waves == 1 { 0.010 } else { 0.115 };
        assert!((change - expected).abs() < 0.002, "{waves} waves: {change}");
        speeds.push(bl);
        let fit = read_json(&d.join("fit.json"));
        assert_eq!(fit["source_format"], "generated");
        assert_eq!(fit["variants"]["both"]["status"], "converged");
        // sim.parquet: one row per sample (7 s at 100 Hz, plus t = 0) and segment.
        let sim = read_parquet(&d.join("sim.parquet"));
        assert_eq!(sim.height(), 701 * 12);
        for c in [
            "time_s",
            "com_x_m",
            "com_y_m",
            "foot_contact",
            "actuator_command_m",
            "actuator_length_m",
        ] {
            assert!(sim.column(c).is_ok(), "sim.parquet lacks {c}");
        }
        let tracks = read_parquet(&d.join("tracks.parquet"));
        assert_eq!(
            tracks.column("marker").expect("m").str().expect("s").get(0),
            Some("F1")
        );
    }
    assert!(
        speeds[0] > speeds[1],
        "1 wave {} body lengths/s should beat 3 waves {}",
        speeds[0],
        speeds[1]
    );
    // Within a factor of 2 of Fig. 31 even over this short run.
    assert!(speeds[0] > 0.085 && speeds[0] < 0.34, "{}", speeds[0]);
    assert!(speeds[1] > 0.039 && speeds[1] < 0.156, "{}", speeds[1]);
}

#[test]
fn simulation_recording_has_body_feet_and_actuators() {
    // Guards the simulate recording: the analysis entities plus the mesh as line strips per
    // sample, the feet as points and the actuator series, on the shared timelines.
    let rrd = shared().join("sim-3w-12s").join("sim-3w-12s.rrd");
    let s = read_rrd_summary(&rrd).expect("decodes");
    assert!(s.has_footer);
    assert!(s.recording_names.contains("sim-3w-12s"));
    let samples = 701;
    for e in ["sim/body/bars", "sim/body/actuators", "sim/body/springs"] {
        let e = s.entity(e).unwrap_or_else(|| panic!("{e}"));
        assert_eq!(e.rows, samples);
        assert!(
            e.components.iter().any(|c| c.contains("LineStrips2D")),
            "{:?}",
            e.components
        );
        assert!(e.timelines.contains("time") && e.timelines.contains("frame"));
    }
    let feet = s.entity("sim/feet").expect("feet");
    assert_eq!(feet.rows, samples);
    assert!(
        feet.components
            .iter()
            .any(|c| c.contains("Points2D:colors"))
    );
    for i in 0..12 {
        for kind in ["length", "command"] {
            let e = s
                .entity(&format!("sim/actuator/{kind}/{i}"))
                .unwrap_or_else(|| panic!("actuator {kind} {i}"));
            assert_eq!(e.rows, samples);
        }
    }
    assert_eq!(s.entity("sim/com/x").expect("com").rows, samples);
    // The analysis of the feet, as for a trial (the analyzed window only).
    let markers = s.entity("markers").expect("markers");
    assert!(
        markers.rows > 100 && markers.rows < samples,
        "{}",
        markers.rows
    );
    assert!(s.entity("head/position/both").is_some());
}

#[test]
fn compare_two_simulations_and_a_trial() {
    // Guards `compare`: one row per run with the right kinds, every output, the fit columns
    // and the recording's per-run entities on the time and cycle timelines.
    let dir = shared();
    let out = tempfile::tempdir().expect("tmp");
    let cmp = out.path().join("cmp");
    let o = run(&[
        "compare",
        dir.join("sim-1w-12s").to_str().expect("utf8"),
        dir.join("sim-3w-12s").to_str().expect("utf8"),
        dir.join("trial").to_str().expect("utf8"),
        "--out",
        cmp.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "comparison.parquet",
        "comparison.csv",
        "comparison.md",
        "comparison.rrd",
        "report.html",
    ] {
        assert!(cmp.join(f).is_file(), "missing {f}");
    }
    let df = read_parquet(&cmp.join("comparison.parquet"));
    assert_eq!(df.height(), 3);
    let kinds: Vec<&str> = df
        .column("kind")
        .expect("kind")
        .str()
        .expect("str")
        .iter()
        .map(|v| v.unwrap_or(""))
        .collect();
    assert_eq!(kinds, ["simulation", "simulation", "trial"]);
    let ids: Vec<&str> = df
        .column("id")
        .expect("id")
        .str()
        .expect("str")
        .iter()
        .map(|v| v.unwrap_or(""))
        .collect();
    assert_eq!(ids, ["sim-1w-12s", "sim-3w-12s", "trial"]);
    for c in [
        "mean_speed_mps",
        "mean_speed_m_per_min",
        "body_lengths_per_min",
        "cycle_time_s",
        "stride_length_m",
        "efficiency",
        "slip_fraction",
        "mean_activation_pct",
        "both_q_strain",
        "both_q_strain_se",
        "both_clip_eps_floor",
        "both_clip_rmse_position_m",
    ] {
        assert!(df.column(c).is_ok(), "comparison lacks {c}");
    }
    let speed = df.column("mean_speed_mps").expect("s").f64().expect("f64");
    assert!(speed.get(0).expect("1w") > speed.get(1).expect("3w"));
    // The default fixture: synthetic, 0.0909 m/s (trial.truth.json), 0.9 Hz cam.
    assert!((speed.get(2).expect("trial") - 0.0909).abs() < 0.005);
    let cycle = df.column("cycle_time_s").expect("c").f64().expect("f64");
    assert!((cycle.get(2).expect("trial") - 1.0 / 0.9).abs() < 0.02);
    let slip = df.column("slip_fraction").expect("c").f64().expect("f64");
    for i in 0..3 {
        let v = slip.get(i).expect("slip");
        assert!((0.0..=1.0).contains(&v), "{v}");
    }
    let csv = std::fs::read_to_string(cmp.join("comparison.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 4, "header + 3 rows");
    let md = std::fs::read_to_string(cmp.join("comparison.md")).expect("md");
    assert!(md.contains("| sim-1w-12s | simulation |") && md.contains("| trial | trial |"));
    let html = std::fs::read_to_string(cmp.join("report.html")).expect("html");
    assert!(html.contains("data-plot=\"head-position\""));

    let s = read_rrd_summary(&cmp.join("comparison.rrd")).expect("decodes");
    assert!(s.has_footer);
    for id in ["sim-1w-12s", "sim-3w-12s", "trial"] {
        for group in ["head/position", "head/velocity", "segment/displacement"] {
            let e = s
                .entity(&format!("{group}/{id}"))
                .unwrap_or_else(|| panic!("{group}/{id}"));
            assert!(e.rows > 100, "{group}/{id}: {}", e.rows);
            assert!(e.timelines.contains("time") && e.timelines.contains("cycles"));
        }
    }
}

#[test]
fn compare_rejects_a_bogus_folder_with_exit_2() {
    // Guards the error on a folder that is not a result folder: exit 2, naming it.
    let work = tempfile::tempdir().expect("tmp");
    let bogus = work.path().join("not-a-result");
    std::fs::create_dir_all(bogus.join("sub")).expect("mkdir");
    std::fs::write(bogus.join("sub").join("notes.txt"), "x").expect("write");
    let o = run(&[
        "compare",
        bogus.to_str().expect("utf8"),
        "--out",
        work.path().join("cmp").to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("not-a-result") && err.contains("fit.json"),
        "{err}"
    );
    assert!(!work.path().join("cmp").exists());
    // A result folder with a broken run.json is named too.
    let broken = work.path().join("broken");
    std::fs::create_dir_all(&broken).expect("mkdir");
    std::fs::write(broken.join("fit.json"), r#"{"variants": {}}"#).expect("write");
    std::fs::write(broken.join("run.json"), r#"{"kind": "teleport"}"#).expect("write");
    let o = run(&[
        "compare",
        broken.to_str().expect("utf8"),
        "--out",
        work.path().join("cmp").to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("broken") && stderr(&o).contains("teleport"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn compare_reads_controller_runs_and_parent_folders() {
    // Guards the controller kind (run.json `kind: controller`, mean activation) and the
    // search of a parent folder, on a copy of an analyzed trial.
    let work = tempfile::tempdir().expect("tmp");
    let parent = work.path().join("runs");
    let ctl = parent.join("ctl-a");
    std::fs::create_dir_all(&ctl).expect("mkdir");
    let trial = shared().join("trial");
    for f in [
        "fit.json",
        "derived.parquet",
        "derived.json",
        "tracks.parquet",
    ] {
        std::fs::copy(trial.join(f), ctl.join(f)).expect("copy");
    }
    std::fs::write(
        ctl.join("run.json"),
        r#"{"kind": "controller", "id": "ctl-a", "preset": "fig42", "mean_activation_pct": 37.5}"#,
    )
    .expect("write");
    let cmp = work.path().join("cmp");
    let o = run(&[
        "compare",
        parent.to_str().expect("utf8"),
        "--out",
        cmp.to_str().expect("utf8"),
        "--no-rrd",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let df = read_parquet(&cmp.join("comparison.parquet"));
    assert_eq!(df.height(), 1);
    assert_eq!(
        df.column("kind").expect("k").str().expect("s").get(0),
        Some("controller")
    );
    assert_eq!(
        df.column("mean_activation_pct")
            .expect("a")
            .f64()
            .expect("f")
            .get(0),
        Some(37.5)
    );
    assert!(stdout(&o).contains("preset fig42"), "{}", stdout(&o));
    // An --out holding an input would replace it: refused, the input kept.
    let o = run(&[
        "compare",
        ctl.to_str().expect("utf8"),
        "--out",
        parent.to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(ctl.join("fit.json").is_file());
}

/// End to end and the slowest test here (three short simulations, four controller runs and
/// four fixtures).
#[test]
fn reproduce_runs_end_to_end_short() {
    // Guards `reproduce`: simulations, fixtures, comparison and reproduce.md with the thesis
    // figures and a result per check.
    let work = tempfile::tempdir().expect("tmp");
    let out = work.path().join("repro");
    let o = run(&[
        "reproduce",
        "--out",
        out.to_str().expect("utf8"),
        "--duration",
        "6",
        "--no-rrd",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let df = read_parquet(&out.join("comparison").join("comparison.parquet"));
    assert_eq!(
        df.height(),
        3 + 4 + 4,
        "3 simulations + 4 controller runs (open/closed loop, free and in the tube) + 4 fixtures"
    );
    let kinds = df.column("kind").expect("kind").str().expect("str").clone();
    let controllers = kinds.iter().filter(|k| *k == Some("controller")).count();
    assert_eq!(controllers, 4, "controller runs in the comparison");
    let md = std::fs::read_to_string(out.join("reproduce.md")).expect("reproduce.md");
    for thesis in [
        "0.17 / 0.12 / 0.078",
        "0.4 vs 0.24",
        "2 vs 0.92",
        "1.8 vs 4.2",
        "4 measured (prediction not stated)",
        "0.54, 0.3",
        "0.09 (from 0.3 without the plane)",
    ] {
        assert!(md.contains(thesis), "{thesis} missing:\n{md}");
    }
    let (checks, rigid) = md
        .split_once("## Rigid no-slip reference")
        .expect("rigid reference section");
    let rows: Vec<&str> = checks
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| figure"))
        .collect();
    assert_eq!(rows.len(), 8, "{md}");
    assert!(
        rows.iter()
            .all(|r| r.ends_with("| pass |") || r.ends_with("| FAIL |")),
        "{md}"
    );
    // The orderings the issue asserts hold even on 6 s runs.
    assert!(
        rows[0].ends_with("| pass |"),
        "Fig. 31 ordering: {}",
        rows[0]
    );
    assert!(
        rows[2].ends_with("| pass |"),
        "Q_strain ordering: {}",
        rows[2]
    );
    assert!(rows[4].ends_with("| pass |"), "peak strain: {}", rows[4]);
    // Fig. 36 (issue 14 item 2): the unclipped fit of the clipped fixture gives a negative
    // slip, which the check now fails; the clipped fit passes.
    assert!(rows[6].ends_with("| FAIL |"), "Fig. 36 left: {}", rows[6]);
    assert!(rows[7].ends_with("| pass |"), "Fig. 36 right: {}", rows[7]);
    // The rigid reference: one row per wave count, its speeds in Fig. 31's order.
    let rigid_speeds: Vec<f64> = rigid
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| waves"))
        .map(|l| {
            l.split('|')
                .nth(2)
                .expect("speed")
                .trim()
                .parse()
                .expect("number")
        })
        .collect();
    assert_eq!(rigid_speeds.len(), 3, "{rigid}");
    assert!(
        rigid_speeds[0] > rigid_speeds[1] && rigid_speeds[1] > rigid_speeds[2],
        "{rigid}"
    );
}
