//! Guards `peristalsis controller run|sweep` (issue 4): every output written, the appendix
//! checkpoints reproduced through the CLI, `analyze` on the controller tracks, the Fig. 41/42
//! claim via `run.json`, the Fig. 39 sweep, config/noise/schedule errors, the recordings.

use std::path::Path;

use peristalsis_pipeline::record::read_rrd_summary;
use peristalsis_tests::{run, stderr, stdout};
use polars::prelude::*;

fn parquet(path: &Path) -> DataFrame {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    ParquetReader::new(file).finish().expect("parquet")
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("json")
}

fn out_str(p: &Path) -> &str {
    p.to_str().expect("utf8")
}

/// Sum of `array` over the elements at 1-based `step`.
fn step_sum(df: &DataFrame, step: u32, array: &str) -> f64 {
    let mask = df
        .column("step")
        .expect("step")
        .u32()
        .expect("u32")
        .equal(step);
    let rows = df.filter(&mask).expect("filter");
    assert_eq!(rows.height(), 150, "150 elements at step {step}");
    rows.column(array)
        .expect(array)
        .f64()
        .expect("f64")
        .sum()
        .expect("sum")
}

#[test]
fn closed_loop_noise_free_run_writes_every_output_at_the_checkpoints() {
    // Guards that the CLI runs the appendix algorithm (issue 4 checkpoints at t = 1, 200 from
    // states.parquet), writes every output, and that analyze's fit ran on the tracks.
    let tmp = tempfile::tempdir().expect("tmp");
    let o = run(&[
        "controller",
        "run",
        "--preset",
        "closed-loop",
        "--no-noise",
        "--out",
        out_str(tmp.path()),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("controller-closed-loop-noise-off"));
    let dir = tmp.path().join("controller-closed-loop-noise-off");
    for f in [
        "states.parquet",
        "tracks.parquet",
        "derived.parquet",
        "fit.json",
        "summary.md",
        "run.json",
        "report.html",
        "meta.toml",
        "analysis.rrd",
        "controller-closed-loop-noise-off.rrd",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let states = parquet(&dir.join("states.parquet"));
    assert_eq!(states.height(), 1800 * 150);
    let rel = |a: f64, b: f64| ((a - b) / b).abs();
    for (t, el, eh, lml) in [
        (1, -4.9797166816, -7.4695749280, 72.9120126786),
        (200, 18.6589830216, 43.2141738119, 94.8155348406),
    ] {
        for (name, want) in [("ELong", el), ("EHoop", eh), ("LML", lml)] {
            let got = step_sum(&states, t, name);
            assert!(rel(got, want) < 1e-9, "t={t} {name}: {got} vs {want}");
        }
    }
    // The tracks: 12 markers over the 1751 analysed steps, canonical long table.
    let tracks = parquet(&dir.join("tracks.parquet"));
    assert_eq!(tracks.height(), 12 * 1751);
    for c in ["trial", "frame", "time_s", "marker", "x_m", "y_m"] {
        assert!(tracks.column(c).is_ok(), "tracks column {c}");
    }
    let fit = json(&dir.join("fit.json"));
    assert_eq!(fit["source_format"], "generated");
    assert_eq!(fit["variants"]["both"]["status"], "converged");
    let r = json(&dir.join("run.json"));
    assert_eq!(r["kind"], "controller");
    assert_eq!(r["id"], "controller-closed-loop-noise-off");
    assert_eq!(r["preset"], "closed-loop");
    assert_eq!(r["parameters"]["wie_left"], 1.5);
    assert!(r["analyze_mean_speed_mps"].as_f64().expect("speed") > 0.0);
    assert!(r["mean_speed_mps"].as_f64().expect("speed") > 0.0);
    let act = r["mean_activation_pct"].as_f64().expect("activation");
    assert!(act > 0.0 && act < 100.0, "{act}");
    // WieLeft 1.5 < WieRight 8: the wave travels toward the tail (+).
    assert!(r["wave"]["temporal_frequency_hz"].as_f64().expect("f0") > 0.0);
    let summary = std::fs::read_to_string(dir.join("summary.md")).expect("summary");
    assert!(summary.contains("Thesis claims") && summary.contains("spatial frequency"));
    let html = std::fs::read_to_string(dir.join("report.html")).expect("html");
    assert!(html.contains("e-long-kymograph") && html.contains("e-circ-kymograph"));

    let rrd = read_rrd_summary(&dir.join("controller-closed-loop-noise-off.rrd")).expect("rrd");
    assert!(rrd.has_footer);
    for e in [
        "kymograph/e_long",
        "kymograph/e_circ",
        "kymograph/e_both",
        "kymograph/lml",
        "kymograph/hml",
    ] {
        let s = rrd.entity(e).unwrap_or_else(|| panic!("{e} missing"));
        assert_eq!(s.static_rows, 1, "{e}");
    }
    assert!(
        rrd.entity("kymograph/e_long")
            .expect("e_long")
            .components
            .iter()
            .any(|c| c.starts_with("Image:"))
    );
    assert!(
        rrd.entity("kymograph/lml")
            .expect("lml")
            .components
            .contains("Tensor:data")
    );
    // 1751 analysed steps, every second one outlined.
    let outline = rrd.entity("body/outline").expect("outline");
    assert_eq!(outline.rows, 876);
    assert!(outline.timelines.contains("time") && outline.timelines.contains("step"));
    for (e, rows) in [
        ("series/speed_mps", 1751),
        ("series/activation_pct", 1751),
        ("series/wie_left", 1800),
    ] {
        assert_eq!(rrd.entity(e).expect(e).rows, rows, "{e}");
    }
}

#[test]
fn closed_loop_lowers_mean_activation_in_the_tube() {
    // Guards Fig. 41, 42 through run.json: in the narrowing tube the closed loop has the lower
    // mean activation (whole run and inside the tube) with no speed loss.
    let tmp = tempfile::tempdir().expect("tmp");
    let mut runs = Vec::new();
    for preset in ["open-loop", "closed-loop"] {
        let o = run(&[
            "controller",
            "run",
            "--preset",
            preset,
            "--tube",
            "--no-noise",
            "--out",
            out_str(tmp.path()),
        ]);
        assert!(o.status.success(), "{preset}: {}", stderr(&o));
        runs.push(json(
            &tmp.path()
                .join(format!("controller-{preset}-tube-noise-off"))
                .join("run.json"),
        ));
    }
    let f = |v: &serde_json::Value| v.as_f64().expect("number");
    let (open, closed) = (&runs[0], &runs[1]);
    assert_eq!(open["tube"], true);
    assert!(f(&closed["mean_activation_pct"]) < f(&open["mean_activation_pct"]));
    let w = |r: &serde_json::Value, k: &str, m: &str| f(&r["tube_windows"][k][m]);
    assert!(
        w(closed, "in_tube", "mean_activation_pct")
            < 0.9 * w(closed, "before_tube", "mean_activation_pct"),
        "closed loop drops its activation in the tube"
    );
    assert!(
        (w(open, "in_tube", "mean_activation_pct") / w(open, "before_tube", "mean_activation_pct")
            - 1.0)
            .abs()
            < 0.02,
        "open loop keeps its activation"
    );
    assert!(
        w(closed, "in_tube", "mean_speed_mps") > 0.95 * w(open, "in_tube", "mean_speed_mps"),
        "little speed loss"
    );
}

#[test]
fn sweep_on_a_three_by_three_grid_writes_parquet_and_rrd() {
    // Guards the Fig. 39 sweep: 9 rows, static diagonal, waves toward the weaker inhibition,
    // heatmap entities in the recording.
    let tmp = tempfile::tempdir().expect("tmp");
    let o = run(&[
        "controller",
        "sweep",
        "--left",
        "4:8:3",
        "--right",
        "4:8:3",
        "--steps",
        "900",
        "--no-noise",
        "--out",
        out_str(tmp.path()),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let dir = tmp.path().join("controller-sweep-open-loop");
    for f in ["sweep.parquet", "sweep.rrd", "report.html", "summary.md"] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let df = parquet(&dir.join("sweep.parquet"));
    assert_eq!(df.height(), 9);
    let col = |name: &str| -> Vec<f64> {
        df.column(name)
            .expect(name)
            .f64()
            .expect("f64")
            .into_no_null_iter()
            .collect()
    };
    let (l, r, f0) = (col("wie_left"), col("wie_right"), col("temporal_frequency"));
    assert_eq!(l, vec![4.0, 4.0, 4.0, 6.0, 6.0, 6.0, 8.0, 8.0, 8.0]);
    assert_eq!(r, vec![4.0, 6.0, 8.0, 4.0, 6.0, 8.0, 4.0, 6.0, 8.0]);
    for k in 0..9 {
        if l[k] == r[k] {
            assert_eq!(f0[k], 0.0, "static at {} {}", l[k], r[k]);
        } else {
            assert_eq!(f0[k] > 0.0, l[k] < r[k], "direction at {} {}", l[k], r[k]);
        }
    }
    // Faster as the difference grows (4/6 vs 4/8); the sum raises the spatial frequency
    // (4 + 6 vs 6 + 8).
    assert!(f0[2].abs() > f0[1].abs(), "{f0:?}");
    let k = col("spatial_frequency");
    assert!(k[5] > k[1], "{k:?}");
    assert!(col("wave_speed").iter().all(|v| v.is_finite()));
    let rrd = read_rrd_summary(&dir.join("sweep.rrd")).expect("rrd");
    for e in [
        "sweep/temporal_frequency_hz",
        "sweep/spatial_frequency",
        "sweep/temporal_frequency_hz/heatmap",
        "sweep/spatial_frequency/heatmap",
    ] {
        assert!(rrd.entity(e).is_some(), "{e} missing");
    }
    let html = std::fs::read_to_string(dir.join("report.html")).expect("html");
    assert!(html.contains("sweep-temporal-frequency"));
}

#[test]
fn unknown_config_key_is_a_usage_error_naming_key_file_and_line() {
    // Guards the config: unknown keys rejected (exit 2) with the key, the file and its line.
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = tmp.path().join("bad.toml");
    std::fs::write(&cfg, "wie_left = 2.0\nwie_lefty = 1.0\n").expect("write");
    let o = run(&[
        "controller",
        "run",
        "--config",
        out_str(&cfg),
        "--out",
        out_str(tmp.path()),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("wie_lefty"), "{e}");
    assert!(e.contains("bad.toml"), "{e}");
    assert!(e.contains("line 2"), "{e}");
    assert!(!tmp.path().join("controller-closed-loop").exists());
}

#[test]
fn config_over_the_preset_and_schedule_file_reach_the_run() {
    // Guards that config keys apply over the chosen preset and a schedule file drives
    // WieLeft/WieRight (recorded per step in states.parquet).
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = tmp.path().join("c.toml");
    std::fs::write(&cfg, "wie_right = 6.5\n").expect("write");
    let sched = tmp.path().join("s.csv");
    std::fs::write(&sched, "t,wie_left,wie_right\n1,3,8\n40,8,3\n").expect("write");
    let o = run(&[
        "controller",
        "run",
        "--preset",
        "open-loop",
        "--config",
        out_str(&cfg),
        "--steps",
        "60",
        "--no-noise",
        "--id",
        "cfg",
        "--out",
        out_str(tmp.path()),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = json(&tmp.path().join("cfg").join("run.json"));
    assert_eq!(r["parameters"]["wie_right"], 6.5);
    // 60 steps are too short for the fit: the run is written, the analysis marked failed.
    assert_eq!(r["analysis"], "failed");
    assert_eq!(r["parameters"]["dec_start"], 1130, "open-loop preset kept");
    let o = run(&[
        "controller",
        "run",
        "--preset",
        "open-loop",
        "--schedule-file",
        out_str(&sched),
        "--steps",
        "60",
        "--no-noise",
        "--id",
        "sched",
        "--out",
        out_str(tmp.path()),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let df = parquet(&tmp.path().join("sched").join("states.parquet"));
    let at = |step: u32, c: &str| {
        let mask = df.column("step").expect("s").u32().expect("u").equal(step);
        df.filter(&mask)
            .expect("f")
            .column(c)
            .expect(c)
            .f64()
            .expect("f")
            .get(0)
    };
    assert_eq!(at(39, "wie_left"), Some(3.0));
    assert_eq!(at(40, "wie_left"), Some(8.0));
    assert_eq!(at(40, "wie_right"), Some(3.0));
    std::fs::write(&sched, "t,wie_left,wie_right\n1,3,8\n2,x,3\n").expect("write");
    let o = run(&[
        "controller",
        "run",
        "--schedule-file",
        out_str(&sched),
        "--out",
        out_str(tmp.path()),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("s.csv: line 3"), "{}", stderr(&o));
}

#[test]
fn zero_noise_file_equals_the_noise_free_branch_and_bad_files_name_the_line() {
    // Guards the --noise-file format: 60 x 6 x 150 zeros reproduce --no-noise exactly; a bad
    // token names file and line; a short file says how many numbers are needed.
    let tmp = tempfile::tempdir().expect("tmp");
    let noise = tmp.path().join("zeros.txt");
    let row = vec!["0"; 150].join(" ");
    let text = (0..60 * 6)
        .map(|_| row.clone())
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(&noise, text).expect("write");
    for (id, extra) in [
        ("ext", vec!["--noise-file", out_str(&noise)]),
        ("off", vec!["--no-noise"]),
    ] {
        let mut args = vec!["controller", "run", "--steps", "60", "--id", id, "--out"];
        args.push(out_str(tmp.path()));
        args.extend(extra);
        let o = run(&args);
        assert!(o.status.success(), "{id}: {}", stderr(&o));
    }
    let a = parquet(&tmp.path().join("ext").join("states.parquet"));
    let b = parquet(&tmp.path().join("off").join("states.parquet"));
    for c in [
        "ELong",
        "EHoop",
        "IRight",
        "ILeft",
        "IHoopRight",
        "IHoopLeft",
        "LML",
        "HML",
    ] {
        assert!(
            a.column(c).expect(c).equals(b.column(c).expect(c)),
            "{c} differs"
        );
    }
    std::fs::write(&noise, "0 0\n0 nope 0\n").expect("write");
    let o = run(&[
        "controller",
        "run",
        "--noise-file",
        out_str(&noise),
        "--out",
        out_str(tmp.path()),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("zeros.txt: line 2: `nope`"),
        "{}",
        stderr(&o)
    );
    std::fs::write(&noise, "0 0 0\n").expect("write");
    let o = run(&[
        "controller",
        "run",
        "--steps",
        "60",
        "--noise-file",
        out_str(&noise),
        "--out",
        out_str(tmp.path()),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("3 numbers, the run needs 54000"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn fig40_profile_sets_the_blend_without_floor_and_names_the_run() {
    // Guards --profile: the named Fig. 40 blend reaches the run, the floor is off, the id
    // says so.
    let tmp = tempfile::tempdir().expect("tmp");
    let o = run(&[
        "controller",
        "run",
        "--profile",
        "pure-sensory",
        "--no-noise",
        "--steps",
        "400",
        "--out",
        out_str(tmp.path()),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = json(
        &tmp.path()
            .join("controller-closed-loop-pure-sensory-noise-off")
            .join("run.json"),
    );
    assert_eq!(r["profile"], "pure-sensory");
    assert_eq!(r["parameters"]["blend"], "pure-sensory");
    assert_eq!(r["parameters"]["tube"], "off");
}
