//! Guards issue 6's end-to-end check: the trial and batch reports open in headless Chromium
//! (Debian's `chromium`, installed by `.ci/run`) with no console messages, every plot has a
//! non-empty drawing, and a screenshot of each is saved as a test artefact under
//! `<target>/tmp/browser/`.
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
