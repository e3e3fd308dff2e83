//! Guards issue 6's end-to-end check: the trial and batch reports open in headless Chromium
//! (Debian's `chromium`, installed by `.ci/run`) with no console messages, every plot has a
//! non-empty drawing, and a screenshot of each is saved as a test artefact under
//! `<target>/tmp/browser/`; and issue 27's: every report fits the page at 1280 and 900 px
//! (measured by `tests/browser/fit_page.py`, Playwright for Python driving the same
//! chromium).
//!
//! The page is loaded in an iframe of a small harness page, whose script inspects the
//! report's DOM (every `figure.plot` must hold an `<svg>` with a non-empty bounding box and
//! drawn elements) and writes its findings into an attribute that `--dump-dom` prints.

use std::path::{Path, PathBuf};
use std::process::Command;

use peristalsis_tests::{run, stderr, workspace_root};

const HARNESS: &str = r#"<!doctype html><html><head><title>harness</title></head><body>
<iframe id="f" src="REPORT_URL" style="width:1280px;height:2400px"></iframe>
<script>
const f = document.getElementById('f');
const out = {errors: [], plots: 0, empty: [], names: [], title: null};
f.addEventListener('load', () => {
  try {
    const d = f.contentDocument;
    if (!d) { out.errors.push('cannot read the report document'); } else {
      out.title = d.title;
      d.querySelectorAll('figure.plot').forEach(fig => {
        const name = fig.getAttribute('data-plot');
        const svg = fig.querySelector('svg');
        let ok = false;
        if (svg) {
          const b = svg.getBBox();
          const drawn = svg.querySelectorAll('path, rect, circle, polyline, line, polygon').length;
          ok = b.width > 0 && b.height > 0 && drawn > 0;
        }
        out.plots += 1;
        out.names.push(name);
        if (!ok) { out.empty.push(name); }
      });
    }
  } catch (e) { out.errors.push(String(e)); }
  document.body.setAttribute('data-result', JSON.stringify(out));
});
</script></body></html>"#;

fn chromium() -> Option<PathBuf> {
    ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .find_map(|name| {
            let out = Command::new("sh")
                .args(["-c", &format!("command -v {name}")])
                .output()
                .ok()?;
            let path = String::from_utf8_lossy(&out.stdout).trim().to_owned();
            (out.status.success() && !path.is_empty()).then(|| PathBuf::from(path))
        })
}

fn browser() -> PathBuf {
    chromium().unwrap_or_else(|| {
        panic!("no chromium on PATH: install it (`apt-get install -y chromium`, as .ci/run does)")
    })
}

fn artefact_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("browser");
    std::fs::create_dir_all(&dir).expect("artefact dir");
    dir
}

/// Loads `report` through the harness; returns the harness's findings and Chromium's log.
fn inspect(report: &Path, work: &Path) -> (serde_json::Value, String) {
    let report = report.canonicalize().expect("report path");
    let harness = work.join("harness.html");
    std::fs::write(
        &harness,
        HARNESS.replace("REPORT_URL", &format!("file://{}", report.display())),
    )
    .expect("harness");
    let out = Command::new(browser())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--allow-file-access-from-files",
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=15000",
            "--dump-dom",
        ])
        .arg(format!("file://{}", harness.display()))
        .output()
        .expect("run chromium");
    let dom = String::from_utf8_lossy(&out.stdout).into_owned();
    let log = String::from_utf8_lossy(&out.stderr).into_owned();
    let start = dom
        .find("data-result=\"")
        .unwrap_or_else(|| panic!("harness did not finish; chromium log:\n{log}"))
        + "data-result=\"".len();
    let end = dom[start..].find('"').expect("attribute end") + start;
    let json = dom[start..end]
        .replace("&quot;", "\"")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&");
    (serde_json::from_str(&json).expect("harness JSON"), log)
}

fn screenshot(report: &Path, name: &str) -> PathBuf {
    let png = artefact_dir().join(format!("{name}.png"));
    let out = Command::new(browser())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--window-size=1280,4000",
        ])
        .arg(format!("--screenshot={}", png.display()))
        .arg(format!(
            "file://{}",
            report.canonicalize().expect("path").display()
        ))
        .output()
        .expect("run chromium");
    assert!(
        png.is_file() && std::fs::metadata(&png).map(|m| m.len()).unwrap_or(0) > 10_000,
        "no screenshot {}: {}",
        png.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    png
}

fn check_report(report: &Path, name: &str, min_plots: u64, work: &Path) {
    assert!(report.is_file(), "{} missing", report.display());
    let (result, log) = inspect(report, work);
    let console: Vec<&str> = log.lines().filter(|l| l.contains("CONSOLE")).collect();
    assert!(
        console.is_empty(),
        "{name}: console messages:\n{}",
        console.join("\n")
    );
    assert_eq!(result["errors"], serde_json::json!([]), "{name}: {result}");
    assert!(
        result["plots"].as_u64().unwrap_or(0) >= min_plots,
        "{name}: too few plots: {result}"
    );
    assert_eq!(
        result["empty"],
        serde_json::json!([]),
        "{name}: empty plots: {result}"
    );
    let png = screenshot(report, name);
    println!(
        "{name}: {} plots, screenshot {}",
        result["plots"],
        png.display()
    );
}

#[test]
fn trial_and_batch_reports_render_in_chromium() {
    let work = tempfile::tempdir().expect("tmp");
    let out = work.path().join("out");
    let o = run(&[
        "analyze",
        "fixtures/p2-semicolon-mm/trial.csv",
        "--out",
        out.to_str().expect("utf8"),
        "--no-rrd",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    check_report(&out.join("trial/report.html"), "trial", 8, work.path());

    // A batch of two good trials and a broken one: the report lists the failure too.
    let archive = work.path().join("archive");
    for fixture in ["p2-comma-decimal", "p2-tab-frames"] {
        let dir = archive.join(fixture);
        std::fs::create_dir_all(&dir).expect("mkdir");
        for file in ["trial.csv", "trial.toml"] {
            std::fs::copy(
                workspace_root().join("fixtures").join(fixture).join(file),
                dir.join(file),
            )
            .expect("copy");
        }
        // Distinct ids: both sidecars say `trial`.
        let toml = std::fs::read_to_string(dir.join("trial.toml")).expect("toml");
        std::fs::write(
            dir.join("trial.toml"),
            toml.replace("trial_id = \"trial\"", &format!("trial_id = \"{fixture}\"")),
        )
        .expect("toml");
    }
    std::fs::create_dir_all(archive.join("broken")).expect("mkdir");
    std::fs::write(archive.join("broken/bad.csv"), "not;a;header\n1;2\n").expect("bad");
    let batch_out = work.path().join("batch");
    let o = run(&[
        "batch",
        archive.to_str().expect("utf8"),
        "--out",
        batch_out.to_str().expect("utf8"),
        "--no-rrd",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let html = std::fs::read_to_string(batch_out.join("report.html"))
        .expect("batch report")
        .replace("&#x2f;", "/");
    assert!(
        html.contains("p2-comma-decimal/report.html"),
        "no link to the trial report"
    );
    assert!(html.contains("broken__bad"), "failure not listed");
    check_report(&batch_out.join("report.html"), "batch", 3, work.path());
}

/// The venv's Python with Playwright (`tests/run.sh` installs it there): `PERISTALSIS_VENV`,
/// else `~/.cache/peristalsis-venv`.
fn playwright_python() -> PathBuf {
    let venv = std::env::var_os("PERISTALSIS_VENV").map_or_else(
        || {
            PathBuf::from(std::env::var_os("HOME").unwrap_or_default())
                .join(".cache/peristalsis-venv")
        },
        PathBuf::from,
    );
    let python = venv.join("bin/python");
    let ok = Command::new(&python)
        .args(["-c", "import playwright"])
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(
        ok,
        "{} has no playwright: run tests/run.sh (it installs it) or `{} -m pip install \
         playwright==1.66.1` (Debian's chromium is used, no browser download)",
        python.display(),
        python.display()
    );
    python
}

/// Widest a table of this many columns may be and still have to fit its page.
const FITTING_COLUMNS: u64 = 10;

/// Checks one report at one width: the page does not scroll sideways, tables of up to
/// [`FITTING_COLUMNS`] columns fit their box, wider ones scroll inside a box that stays in
/// the page, every figure and its drawing stay inside the main column.
fn check_fit(name: &str, m: &serde_json::Value) -> Vec<String> {
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let mut problems = Vec::new();
    let main_right = f(&m["main_right"]) + 1.0;
    if f(&m["page_width"]) > f(&m["viewport"]) {
        problems.push(format!(
            "{name}: the page is {} px wide in a {} px window",
            m["page_width"], m["viewport"]
        ));
    }
    for t in m["tables"].as_array().into_iter().flatten() {
        let columns = t["columns"].as_u64().unwrap_or(0);
        if columns <= FITTING_COLUMNS && f(&t["width"]) > f(&t["box_width"]) + 1.0 {
            problems.push(format!(
                "{name}: table `{}` ({columns} columns) is {} px wide in a {} px box",
                t["id"], t["width"], t["box_width"]
            ));
        }
        if f(&t["box_right"]) > main_right {
            problems.push(format!(
                "{name}: the box of table `{}` ends at {} px, past the page's {main_right} px",
                t["id"], t["box_right"]
            ));
        }
    }
    for fig in m["figures"].as_array().into_iter().flatten() {
        for edge in ["right", "drawing_right"] {
            if fig[edge].is_number() && f(&fig[edge]) > main_right {
                problems.push(format!(
                    "{name}: figure `{}` ({edge}) ends at {} px, past the page's {main_right} px",
                    fig["name"], fig[edge]
                ));
            }
        }
    }
    problems
}

// Guards issue 27's page widths: as a new user opens them, at 1280 and 900 px wide, the
// reports of a trial with the synth's default sidecar, one without any sidecar (Table 1
// defaults: the long rest-length note), a stance/swing trial (the gait section), a trial
// tracked from video (the tracking section), a batch and a comparison all fit the page;
// tables up to ten columns need no scrolling, wider grids scroll in their own box.
// Screenshots of each go to `<target>/tmp/browser/fit-*.png`.
#[test]
fn reports_fit_the_page_at_1280_and_900_px() {
    let python = playwright_python();
    let work = tempfile::tempdir().expect("tmp");
    let w = work.path();
    let out = w.join("out");
    let fixture = workspace_root().join("fixtures/p2-comma-decimal/trial.csv");
    std::fs::create_dir_all(w.join("bare")).expect("mkdir");
    std::fs::copy(&fixture, w.join("bare/plain.csv")).expect("copy");
    let steps: Vec<Vec<String>> = vec![
        vec![
            "analyze",
            "fixtures/p2-semicolon-mm/trial.csv",
            "--out",
            "OUT/default",
        ],
        vec!["analyze", "WORK/bare/plain.csv", "--out", "OUT/bare"],
        vec![
            "synth",
            "--out",
            "WORK/gait/walk.csv",
            "--stance-swing",
            "--duration-s",
            "6",
        ],
        vec!["analyze", "WORK/gait/walk.csv", "--out", "OUT/gait"],
        vec![
            "synth",
            "--out",
            "WORK/video/frames",
            "--format",
            "png",
            "--duration-s",
            "3",
            "--fps",
            "25",
            "--frame-width",
            "640",
            "--frame-height",
            "240",
        ],
        vec!["analyze", "WORK/video/frames", "--out", "OUT/video"],
        vec!["batch", "WORK/gait", "--out", "OUT/batch"],
        vec![
            "compare",
            "OUT/default/trial",
            "OUT/gait/walk",
            "--out",
            "OUT/compare",
        ],
    ]
    .into_iter()
    .map(|step| {
        step.iter()
            .map(|a| {
                a.replace("OUT", out.to_str().expect("utf8"))
                    .replace("WORK", w.to_str().expect("utf8"))
            })
            .chain(
                ["--no-rrd".to_owned()]
                    .into_iter()
                    .filter(|_| step[0] != "synth"),
            )
            .collect()
    })
    .collect();
    for step in &steps {
        let args: Vec<&str> = step.iter().map(String::as_str).collect();
        let o = run(&args);
        assert!(o.status.success(), "{}: {}", step.join(" "), stderr(&o));
    }
    let reports = [
        ("fit-trial", out.join("default/trial/report.html")),
        ("fit-no-sidecar", out.join("bare/plain/report.html")),
        ("fit-gait", out.join("gait/walk/report.html")),
        ("fit-video", out.join("video/frames/report.html")),
        ("fit-batch", out.join("batch/report.html")),
        ("fit-compare", out.join("compare/report.html")),
    ];
    let mut cmd = Command::new(&python);
    cmd.arg(workspace_root().join("tests/browser/fit_page.py"))
        .arg(browser())
        .arg(artefact_dir());
    for (name, path) in &reports {
        assert!(path.is_file(), "{} missing", path.display());
        cmd.arg(format!("{name}={}", path.display()));
    }
    let o = cmd.output().expect("run playwright");
    assert!(
        o.status.success(),
        "fit_page.py failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let result: serde_json::Value =
        serde_json::from_slice(&o.stdout).expect("fit_page.py prints JSON");
    assert_eq!(result["console"], serde_json::json!([]), "console messages");
    let measured = result["reports"].as_object().expect("reports");
    assert_eq!(measured.len(), 2 * reports.len());
    let problems: Vec<String> = measured
        .iter()
        .flat_map(|(name, m)| check_fit(name, m))
        .collect();
    assert!(
        problems.is_empty(),
        "reports wider than the page:\n{}",
        problems.join("\n")
    );
    // The gait section is there, with its diagram drawn.
    let gait = &measured["fit-gait@900"];
    assert!(
        gait["figures"]
            .as_array()
            .expect("figures")
            .iter()
            .any(|f| f["name"] == "gait-diagram" && f["drawing_right"].is_number()),
        "{gait}"
    );
}
