//! `peristalsis compare`: one table and one recording of analyzed robot trials, simulations
//! and controller runs.
//!
//! A result folder is what `analyze`, `simulate` or `controller run` writes: `fit.json` and
//! `derived.parquet` (required), `derived.json` (speed, stride, efficiency, cycle; folders
//! written before it existed fall back to measures recomputed from `derived.parquet`, with
//! efficiency unknown) and, for simulations and controller runs, `run.json` with `kind`
//! `simulation` or `controller` (no `run.json`: a robot trial). A folder given on the command
//! line that is not a result folder is searched (up to 4 levels, hidden folders skipped) for
//! result folders, so a batch output or a `reproduce` folder can be passed whole.
//!
//! Errors: a folder that is neither a result folder nor holds one, or a result folder that
//! cannot be read, stops the comparison with exit code 2 and names the folder and what was
//! expected. A comparison silently missing a run would mislead, so there is no skipping.

use rrd::log_comparison;

pub mod rrd;

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Component, Path, PathBuf};

use peristalsis_reports::{
    ComparisonReport, ComparisonRun, Estimate, FitRow, SourceKind, ThesisReference,
    fit_table_markdown,
};
use polars::prelude::*;
use serde_json::Value;

use crate::error::PipelineError;
use crate::output;
use crate::record::{self};

/// Timeline of the comparison recording in cam cycles since each run's first sample. Rerun
/// timelines are integer sequences or times, so this is a duration timeline on which one
/// second reads as one cycle.
pub const TIMELINE_CYCLES: &str = "cycles";

use crate::trial::fit::{FIT_FIELDS, VARIANTS, estimate_part};

/// One run of the comparison, as read back from its result folder.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareRun {
    /// Run id (unique within the comparison).
    pub id: String,
    /// Source kind.
    pub kind: SourceKind,
    /// The result folder.
    pub dir: PathBuf,
    /// Distinguishing parameters in one line.
    pub parameters: String,
    /// Mean speed, m/s.
    pub mean_speed_mps: f64,
    /// Mean head-to-tail distance, m.
    pub body_length_m: f64,
    /// Speed, body lengths per minute.
    pub body_lengths_per_min: f64,
    /// Cycle time, s.
    pub cycle_time_s: f64,
    /// Stride length (eq. 2-1), m.
    pub stride_length_m: f64,
    /// Efficiency (eq. 2-2); NaN if the folder has no `derived.json`.
    pub efficiency: f64,
    /// Share of marker samples with backward velocity (from `derived.parquet`).
    pub slip_fraction: f64,
    /// Mean percent activation, controller runs only.
    pub mean_activation_pct: Option<f64>,
    /// Fit variants in [`VARIANTS`] order.
    pub fits: Vec<FitRow>,
    /// Frame times, s.
    pub time_s: Vec<f64>,
    /// Head marker x, m.
    pub head_x_m: Vec<f64>,
    /// Head marker velocity, m/s.
    pub head_velocity_mps: Vec<f64>,
    /// Marker whose displacement stands for "one segment" (Fig. 31): the middle one.
    pub segment_marker: String,
    /// Its x, m.
    pub segment_x_m: Vec<f64>,
    /// `run.json`, if any.
    pub run_json: Option<Value>,
    /// The gait columns of `derived.json`'s `gait` record (`gait_duty_factor_mean`, ...;
    /// the batch summary's); empty for folders written before the gait stage.
    pub gait: BTreeMap<String, Option<f64>>,
    /// The body wave's direction of that record (`head_to_tail`, ...).
    pub gait_direction: Option<String>,
}

impl CompareRun {
    /// A fit variant by name.
    pub fn fit(&self, variant: &str) -> Option<&FitRow> {
        self.fits.iter().find(|f| f.variant == variant)
    }
}

fn bad(dir: &Path, what: impl std::fmt::Display) -> PipelineError {
    PipelineError::Usage(format!("{}: {what}", dir.display()))
}

const EXPECTED: &str = "expected a result folder of `peristalsis analyze`, `simulate` or `controller run` (fit.json, derived.parquet, optional run.json) or a folder holding such folders";

/// The result folders named by `dirs`, in order (folders below a non-result folder sorted).
pub fn discover(dirs: &[PathBuf]) -> Result<Vec<PathBuf>, PipelineError> {
    let mut found = Vec::new();
    for dir in dirs {
        if !dir.is_dir() {
            return Err(bad(dir, format!("no such folder; {EXPECTED}")));
        }
        if dir.join("fit.json").is_file() {
            found.push(dir.clone());
            continue;
        }
        let before = found.len();
        search(dir, 4, &mut found);
        if found.len() == before {
            return Err(bad(dir, format!("no fit.json here or below; {EXPECTED}")));
        }
    }
    Ok(found)
}

fn search(dir: &Path, depth: usize, found: &mut Vec<PathBuf>) {
    if depth == 0 {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut subdirs: Vec<PathBuf> = entries
        .flatten()
        .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect();
    subdirs.sort();
    for sub in subdirs {
        if sub.join("fit.json").is_file() {
            found.push(sub);
        } else {
            search(&sub, depth - 1, found);
        }
    }
}

fn read_json(path: &Path) -> Result<Value, PipelineError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let text = std::fs::read_to_string(path).map_err(|e| {
        bad(
            dir,
            format!(
                "cannot read {}: {e}",
                path.file_name().unwrap_or_default().to_string_lossy()
            ),
        )
    })?;
    serde_json::from_str(&text).map_err(|e| {
        bad(
            dir,
            format!(
                "{} is not valid JSON: {e}",
                path.file_name().unwrap_or_default().to_string_lossy()
            ),
        )
    })
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// The fit rows of a `fit.json`, in [`VARIANTS`] order.
pub fn fit_rows(fit: &Value) -> Vec<FitRow> {
    let est = |v: &Value| {
        v.get("value")
            .and_then(Value::as_f64)
            .map(|value| Estimate {
                value,
                std_error: v.get("std_error").and_then(Value::as_f64),
                ci95: v
                    .get("ci95_low")
                    .and_then(Value::as_f64)
                    .zip(v.get("ci95_high").and_then(Value::as_f64))
                    .map(|(low, high)| [low, high]),
            })
    };
    let mut rows = Vec::new();
    for name in VARIANTS {
        let Some(v) = fit["variants"].get(name) else {
            continue;
        };
        let converged = v["status"] == "converged";
        let measured = name == "measured_strain";
        rows.push(FitRow {
            variant: name.into(),
            failure: (!converged).then(|| v["reason"].as_str().unwrap_or("unknown").to_owned()),
            q_strain: (converged && !measured && v["q_strain_fixed"] != true)
                .then(|| est(&v["q_strain"]))
                .flatten(),
            q_slip: (converged && v["q_slip_fixed"] != true)
                .then(|| est(&v["q_slip"]))
                .flatten(),
            eps_floor: converged.then(|| est(&v["eps_floor"])).flatten(),
            rmse_position_m: (converged && !measured).then(|| f(&v["rmse_position_m"])),
            rmse_velocity_mps: f(&v["rmse_velocity_mps"]),
            r2_position: (converged && !measured).then(|| f(&v["r2_position"])),
            r2_velocity: f(&v["r2_velocity"]),
            model_speed_mps: v["model_mean_speed_mps"].as_f64(),
            iterations: v["iterations"].as_u64().unwrap_or(0),
            stance: match (v["stance_velocity_mps"].as_f64(), v["net_slip"].as_f64()) {
                (Some(velocity_mps), Some(net_slip)) if converged => {
                    Some(peristalsis_reports::Stance {
                        velocity_mps,
                        net_slip,
                    })
                }
                _ => None,
            },
        });
    }
    rows
}

/// Per-marker series of `derived.parquet`, markers in first-appearance (head-first) order.
struct DerivedSeries {
    markers: Vec<String>,
    time_s: Vec<f64>,
    x_m: Vec<Vec<f64>>,
    velocity_mps: Vec<Vec<f64>>,
}

fn read_derived(dir: &Path) -> Result<DerivedSeries, PipelineError> {
    let path = dir.join("derived.parquet");
    let file = std::fs::File::open(&path)
        .map_err(|e| bad(dir, format!("cannot open derived.parquet: {e}; {EXPECTED}")))?;
    let df = ParquetReader::new(file)
        .finish()
        .map_err(|e| bad(dir, format!("derived.parquet is not readable: {e}")))?;
    let col_err = |e: PolarsError| bad(dir, format!("derived.parquet: {e}"));
    let time = df.column("time_s").and_then(|c| c.f64()).map_err(col_err)?;
    let marker = df.column("marker").and_then(|c| c.str()).map_err(col_err)?;
    let x = df.column("x_m").and_then(|c| c.f64()).map_err(col_err)?;
    let v = df
        .column("velocity_mps")
        .and_then(|c| c.f64())
        .map_err(col_err)?;
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut s = DerivedSeries {
        markers: Vec::new(),
        time_s: Vec::new(),
        x_m: Vec::new(),
        velocity_mps: Vec::new(),
    };
    for (((t, m), x), v) in time.iter().zip(marker.iter()).zip(x.iter()).zip(v.iter()) {
        let m = m.unwrap_or("");
        let k = match index.get(m) {
            Some(&k) => k,
            None => {
                index.insert(m.to_owned(), s.markers.len());
                s.markers.push(m.to_owned());
                s.x_m.push(Vec::new());
                s.velocity_mps.push(Vec::new());
                s.markers.len() - 1
            }
        };
        if k == 0 {
            s.time_s.push(t.unwrap_or(f64::NAN));
        }
        s.x_m[k].push(x.unwrap_or(f64::NAN));
        s.velocity_mps[k].push(v.unwrap_or(f64::NAN));
    }
    if s.markers.len() < 2 || s.time_s.len() < 2 {
        return Err(bad(
            dir,
            "derived.parquet has fewer than 2 markers or 2 frames",
        ));
    }
    Ok(s)
}

/// Least-squares slope of the finite points.
fn slope(t: &[f64], x: &[f64]) -> f64 {
    let pts: Vec<(f64, f64)> = t
        .iter()
        .zip(x)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(&a, &b)| (a, b))
        .collect();
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return f64::NAN;
    }
    let (mt, mx) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = pts.iter().map(|p| (p.0 - mt) * (p.1 - mx)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mt).powi(2)).sum();
    sxy / sxx
}

fn mean_finite(v: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v.filter(|x| x.is_finite()) {
        s += x;
        n += 1;
    }
    if n == 0 { f64::NAN } else { s / n as f64 }
}

fn short_parameters(kind: SourceKind, run: Option<&Value>, fit: &Value) -> String {
    match kind {
        SourceKind::Simulation => {
            let p = run.map(|r| &r["parameters"]).unwrap_or(&Value::Null);
            format!(
                "waves {}, segments {}, {} s",
                p["n_waves"], p["n_segments"], p["duration_s"]
            )
        }
        SourceKind::Controller => {
            if let Some(preset) = run.and_then(|r| r.get("preset")).and_then(Value::as_str) {
                return format!("preset {preset}");
            }
            let Some(p) = run.and_then(|r| r.get("parameters")) else {
                return "controller".into();
            };
            match p {
                Value::Object(map) => map
                    .iter()
                    .filter(|(_, v)| v.is_number() || v.is_string() || v.is_boolean())
                    .take(4)
                    .map(|(k, v)| format!("{k} {}", v.to_string().trim_matches('"')))
                    .collect::<Vec<_>>()
                    .join(", "),
                other => other.to_string(),
            }
        }
        SourceKind::Trial => {
            let source = fit["source"].as_str().unwrap_or("?");
            let name = Path::new(source)
                .components()
                .rev()
                .take(2)
                .collect::<Vec<_>>()
                .into_iter()
                .rev()
                .collect::<PathBuf>();
            format!(
                "robot trial {} ({})",
                name.display(),
                fit["source_format"].as_str().unwrap_or("?")
            )
        }
    }
}

/// Reads one result folder.
pub fn load_run(dir: &Path) -> Result<CompareRun, PipelineError> {
    if !dir.join("fit.json").is_file() {
        return Err(bad(dir, format!("no fit.json; {EXPECTED}")));
    }
    let fit = read_json(&dir.join("fit.json"))?;
    if !fit["variants"].is_object() {
        return Err(bad(dir, "fit.json has no `variants` object"));
    }
    let run_json = read_optional_json(&dir.join("run.json"))?;
    let kind = run_kind(dir, run_json.as_ref())?;
    let derived = read_derived(dir)?;
    let derived_json = read_optional_json(&dir.join("derived.json"))?;
    let gait = match &derived_json {
        Some(d) => Gait::from_derived_json(d),
        None => Gait::from_series(&derived, &fit),
    };
    let id = run_json
        .as_ref()
        .and_then(|r| r["id"].as_str())
        .or_else(|| fit["trial"].as_str())
        .map(str::to_owned)
        .unwrap_or_else(|| folder_name(dir));
    let mean_activation_pct = run_json.as_ref().and_then(|r| {
        r.get("mean_activation_pct")
            .or_else(|| r.get("summary").and_then(|s| s.get("mean_activation_pct")))
            .and_then(Value::as_f64)
    });
    if kind == SourceKind::Controller && mean_activation_pct.is_none() {
        tracing::warn!(dir = %dir.display(), "controller run.json without mean_activation_pct");
    }
    let gait_record = derived_json.as_ref().and_then(|d| d.get("gait"));
    let mid = derived.markers.len() / 2;
    Ok(CompareRun {
        id,
        kind,
        dir: dir.to_path_buf(),
        parameters: short_parameters(kind, run_json.as_ref(), &fit),
        mean_speed_mps: gait.speed_mps,
        body_length_m: gait.body_length_m,
        body_lengths_per_min: gait.speed_mps * 60.0 / gait.body_length_m,
        cycle_time_s: gait.cycle_time_s,
        stride_length_m: gait.stride_length_m,
        efficiency: gait.efficiency,
        slip_fraction: slip_fraction(&derived),
        mean_activation_pct,
        fits: fit_rows(&fit),
        time_s: derived.time_s.clone(),
        head_x_m: derived.x_m[0].clone(),
        head_velocity_mps: derived.velocity_mps[0].clone(),
        segment_marker: derived.markers[mid].clone(),
        segment_x_m: derived.x_m[mid].clone(),
        run_json,
        gait: gait_record.map_or_else(BTreeMap::new, crate::trial::gait::gait_columns_from_json),
        gait_direction: gait_record
            .and_then(|g| g["wave_direction"].as_str())
            .map(str::to_owned),
    })
}

/// A JSON file of the folder if it is there.
fn read_optional_json(path: &Path) -> Result<Option<Value>, PipelineError> {
    if path.is_file() {
        read_json(path).map(Some)
    } else {
        Ok(None)
    }
}

/// What made the folder: `run.json`'s `kind`, a trial when there is no `run.json`.
fn run_kind(dir: &Path, run_json: Option<&Value>) -> Result<SourceKind, PipelineError> {
    match run_json.map(|r| r["kind"].as_str()) {
        None => Ok(SourceKind::Trial),
        Some(Some("simulation")) => Ok(SourceKind::Simulation),
        Some(Some("controller")) => Ok(SourceKind::Controller),
        Some(Some("trial")) => Ok(SourceKind::Trial),
        Some(other) => Err(bad(
            dir,
            format!(
                "run.json has kind {:?}; expected \"simulation\" or \"controller\"",
                other.unwrap_or("(missing)")
            ),
        )),
    }
}

/// The share of finite marker velocities that are backwards (slip), NaN without any.
fn slip_fraction(derived: &DerivedSeries) -> f64 {
    let n_back: usize = derived
        .velocity_mps
        .iter()
        .flatten()
        .filter(|v| **v < 0.0)
        .count();
    let n_valid: usize = derived
        .velocity_mps
        .iter()
        .flatten()
        .filter(|v| v.is_finite())
        .count();
    if n_valid > 0 {
        n_back as f64 / n_valid as f64
    } else {
        f64::NAN
    }
}

/// Speed, body length, cycle, stride and efficiency of a run.
struct Gait {
    speed_mps: f64,
    body_length_m: f64,
    cycle_time_s: f64,
    stride_length_m: f64,
    efficiency: f64,
}

impl Gait {
    /// As `derived.json`'s `speed` block states them.
    fn from_derived_json(d: &Value) -> Self {
        let s = &d["speed"];
        Self {
            speed_mps: f(&s["mean_speed_mps"]),
            body_length_m: f(&s["body_length_m"]),
            cycle_time_s: f(&s["cycle_time_s"]),
            stride_length_m: f(&s["stride_length_m"]),
            efficiency: f(&s["efficiency"]),
        }
    }

    /// Without `derived.json` (older folders): the mean slope of the markers, the mean
    /// head-to-tail distance and the cycle of the `both` fit's cam; no efficiency.
    fn from_series(derived: &DerivedSeries, fit: &Value) -> Self {
        let nm = derived.markers.len();
        let t = &derived.time_s;
        let speed = mean_finite(derived.x_m.iter().map(|x| slope(t, x)));
        let body = mean_finite(
            derived.x_m[0]
                .iter()
                .zip(&derived.x_m[nm - 1])
                .map(|(h, l)| h - l),
        );
        let cam = fit["variants"]["both"]["cam_frequency_hz"]["value"]
            .as_f64()
            .unwrap_or(f64::NAN);
        let cycle = 1.0 / cam;
        Self {
            speed_mps: speed,
            body_length_m: body,
            cycle_time_s: cycle,
            stride_length_m: speed * cycle,
            efficiency: f64::NAN,
        }
    }
}

fn folder_name(dir: &Path) -> String {
    dir.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| dir.display().to_string())
}

/// Reads every run; duplicate ids become the folder name, then get `-2`, `-3`, ...
pub fn load_runs(dirs: &[PathBuf]) -> Result<Vec<CompareRun>, PipelineError> {
    let mut runs = Vec::new();
    let mut seen = BTreeSet::new();
    for dir in discover(dirs)? {
        let mut run = load_run(&dir)?;
        if seen.contains(&run.id) {
            run.id = folder_name(&dir);
        }
        let base = run.id.clone();
        let mut k = 2;
        while seen.contains(&run.id) {
            run.id = format!("{base}-{k}");
            k += 1;
        }
        seen.insert(run.id.clone());
        runs.push(run);
    }
    Ok(runs)
}

fn fit_field(row: Option<&FitRow>, field: &str) -> Option<f64> {
    let row = row.filter(|r| r.failure.is_none())?;
    let v = match estimate_part(field) {
        Some((parameter, part)) => {
            let e = match parameter {
                "q_strain" => row.q_strain,
                "q_slip" => row.q_slip,
                _ => row.eps_floor,
            }?;
            e.part(part)
        }
        None => match field {
            "rmse_position_m" => row.rmse_position_m,
            "rmse_velocity_mps" => Some(row.rmse_velocity_mps),
            _ => None,
        },
    };
    v.filter(|x| x.is_finite())
}

/// The comparison table: one row per run. Columns: `id`, `kind`, `parameters`, `dir`,
/// `mean_speed_mps`, `mean_speed_m_per_min`, `body_length_m`, `body_lengths_per_min`,
/// `cycle_time_s`, `stride_length_m`, `efficiency`, `slip_fraction`, `mean_activation_pct`,
/// then `<variant>_status` and `<variant>_<field>` for every variant of [`VARIANTS`] and
/// `q_strain`, `q_slip`, `eps_floor` (the clipping plane), each with `_se`, `_ci95_low`,
/// `_ci95_high`, then `rmse_position_m`, `rmse_velocity_mps` (null where not fitted), then
/// the gait columns ([`gait_columns`]).
pub fn comparison_frame(runs: &[CompareRun]) -> PolarsResult<DataFrame> {
    let n = runs.len();
    let opt = |v: f64| v.is_finite().then_some(v);
    let text = |g: &dyn Fn(&CompareRun) -> String| runs.iter().map(g).collect::<Vec<_>>();
    let number =
        |g: &dyn Fn(&CompareRun) -> f64| runs.iter().map(|r| opt(g(r))).collect::<Vec<_>>();
    let mut columns = vec![
        Column::new("id".into(), text(&|r| r.id.clone())),
        Column::new("kind".into(), text(&|r| r.kind.name().to_owned())),
        Column::new("parameters".into(), text(&|r| r.parameters.clone())),
        Column::new("dir".into(), text(&|r| r.dir.display().to_string())),
        Column::new("mean_speed_mps".into(), number(&|r| r.mean_speed_mps)),
        Column::new(
            "mean_speed_m_per_min".into(),
            number(&|r| r.mean_speed_mps * 60.0),
        ),
        Column::new("body_length_m".into(), number(&|r| r.body_length_m)),
        Column::new(
            "body_lengths_per_min".into(),
            number(&|r| r.body_lengths_per_min),
        ),
        Column::new("cycle_time_s".into(), number(&|r| r.cycle_time_s)),
        Column::new("stride_length_m".into(), number(&|r| r.stride_length_m)),
        Column::new("efficiency".into(), number(&|r| r.efficiency)),
        Column::new("slip_fraction".into(), number(&|r| r.slip_fraction)),
        Column::new(
            "mean_activation_pct".into(),
            runs.iter()
                .map(|r| r.mean_activation_pct)
                .collect::<Vec<_>>(),
        ),
    ];
    for v in VARIANTS {
        columns.push(Column::new(
            format!("{v}_status").into(),
            runs.iter()
                .map(|r| {
                    r.fit(v).map(|f| {
                        if f.failure.is_none() {
                            "converged"
                        } else {
                            "not_converged"
                        }
                    })
                })
                .collect::<Vec<_>>(),
        ));
        for field in FIT_FIELDS {
            columns.push(Column::new(
                format!("{v}_{field}").into(),
                runs.iter()
                    .map(|r| fit_field(r.fit(v), field))
                    .collect::<Vec<_>>(),
            ));
        }
    }
    columns.extend(gait_columns(runs));
    DataFrame::new(n, columns)
}

/// The gait columns of the comparison: those of the batch summary
/// ([`crate::trial::gait::GAIT_COLUMNS`]) and `gait_wave_direction`.
fn gait_columns(runs: &[CompareRun]) -> Vec<Column> {
    let mut columns =
        crate::trial::gait::gait_frame_columns(&runs.iter().map(|r| &r.gait).collect::<Vec<_>>());
    columns.push(Column::new(
        "gait_wave_direction".into(),
        runs.iter()
            .map(|r| r.gait_direction.clone())
            .collect::<Vec<_>>(),
    ));
    columns
}

/// `comparison.md`'s gait table: each run's duty factor, cycle, stride, slip, swing speed
/// and body wave (mean ± sd over its cycles).
fn gait_markdown(runs: &[CompareRun]) -> String {
    let mut out = String::from(
        "\n## Gait\n\nMean ± sd over each run's complete cycles (stance onset to stance onset).\n\n\
         | run | source | cycles | duty factor | cycle (s) | stride (mm) | slip in stance (mm) | swing speed (mm/s) | wave speed (m/s) | markers per wave | wave direction |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in runs {
        let g = |name: &str, scale: f64, digits: usize| {
            let get = |suffix: &str| {
                r.gait
                    .get(&format!("gait_{name}_{suffix}"))
                    .copied()
                    .flatten()
            };
            match (get("mean"), get("sd")) {
                (Some(m), Some(sd)) => {
                    format!("{} ± {}", fmt(m * scale, digits), fmt(sd * scale, digits))
                }
                (Some(m), None) => fmt(m * scale, digits),
                _ => "-".into(),
            }
        };
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.id.replace('|', "/"),
            r.kind.name(),
            r.gait
                .get("gait_complete_cycles")
                .copied()
                .flatten()
                .map_or("-".into(), |c| format!("{c:.0}")),
            g("duty_factor", 1.0, 3),
            g("cycle_time_s", 1.0, 3),
            g("stride_length_m", 1e3, 2),
            g("stance_slip_m", 1e3, 2),
            g("swing_speed_mps", 1e3, 1),
            g("wave_speed_mps", 1.0, 4),
            g("markers_per_wave", 1.0, 2),
            r.gait_direction.as_deref().unwrap_or("-"),
        ));
    }
    out
}

fn fmt(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "-".into()
    }
}

/// `comparison.md`: the runs table, then every run's fit table.
pub fn comparison_markdown(title: &str, runs: &[CompareRun]) -> String {
    let mut out = format!("# {title}\n\n{} runs.\n\n", runs.len());
    out.push_str("| run | source | parameters | speed (m/s) | speed (m/min) | speed (body lengths/min) | cycle (s) | stride (m) | efficiency | slip fraction (%) | Q_strain (both) | Q_slip (both) | eps_floor (both_clip) | RMSE x (mm, both_clip) | mean activation (%) |\n");
    out.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in runs {
        let both = r.fit("both").filter(|f| f.failure.is_none());
        let clip = r.fit("both_clip").filter(|f| f.failure.is_none());
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.id.replace('|', "/"),
            r.kind.name(),
            r.parameters.replace('|', "/"),
            fmt(r.mean_speed_mps, 4),
            fmt(r.mean_speed_mps * 60.0, 3),
            fmt(r.body_lengths_per_min, 2),
            fmt(r.cycle_time_s, 3),
            fmt(r.stride_length_m, 4),
            fmt(r.efficiency, 3),
            fmt(r.slip_fraction * 100.0, 1),
            peristalsis_reports::format_estimate(both.and_then(|f| f.q_strain)),
            peristalsis_reports::format_estimate(both.and_then(|f| f.q_slip)),
            peristalsis_reports::format_estimate(clip.and_then(|f| f.eps_floor)),
            fmt(
                clip.and_then(|f| f.rmse_position_m).unwrap_or(f64::NAN) * 1e3,
                2
            ),
            r.mean_activation_pct
                .map_or("-".into(), |a| format!("{a:.1}")),
        ));
    }
    out.push_str(&gait_markdown(runs));
    out.push_str("\n## Fits per run\n");
    for r in runs {
        out.push_str(&format!(
            "\n### {} ({})\n\n{}",
            r.id,
            r.kind.name(),
            fit_table_markdown(&r.fits, thesis_reference(r))
        ));
    }
    out
}

/// The thesis results a compared run stands beside (see `Analysis::thesis_reference`).
fn thesis_reference(r: &CompareRun) -> ThesisReference {
    match r.kind {
        SourceKind::Trial => ThesisReference::SecondPrototype,
        SourceKind::Simulation => ThesisReference::Simulation {
            n_waves: r
                .run_json
                .as_ref()
                .and_then(|j| j["parameters"]["n_waves"].as_u64())
                .map_or(0, |n| n as usize),
        },
        SourceKind::Controller => ThesisReference::None,
    }
}

/// `to` relative to the folder `from` (both made absolute; `None` if that fails).
fn relative(from: &Path, to: &Path) -> Option<String> {
    let norm = |p: &Path| -> Option<Vec<std::ffi::OsString>> {
        let mut out = Vec::new();
        for c in std::path::absolute(p).ok()?.components() {
            match c {
                Component::ParentDir => {
                    out.pop();
                }
                Component::Normal(s) => out.push(s.to_os_string()),
                _ => {}
            }
        }
        Some(out)
    };
    let (a, b) = (norm(from)?, norm(to)?);
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut rel = PathBuf::new();
    for _ in common..a.len() {
        rel.push("..");
    }
    for c in &b[common..] {
        rel.push(c);
    }
    Some(rel.to_string_lossy().replace('\\', "/"))
}

/// The comparison report's data, with links to each run's `report.html` where one exists.
pub fn comparison_report(title: &str, runs: &[CompareRun], out: &Path) -> ComparisonReport {
    ComparisonReport {
        title: title.to_owned(),
        runs: runs
            .iter()
            .map(|r| ComparisonRun {
                id: r.id.clone(),
                kind: r.kind,
                parameters: r.parameters.clone(),
                mean_speed_mps: r.mean_speed_mps,
                body_lengths_per_min: r.body_lengths_per_min,
                cycle_time_s: r.cycle_time_s,
                stride_length_m: r.stride_length_m,
                efficiency: r.efficiency,
                slip_fraction: r.slip_fraction,
                mean_activation_percent: r.mean_activation_pct,
                fits: r.fits.clone(),
                time_s: r.time_s.clone(),
                head_x_m: r.head_x_m.clone(),
                head_velocity_mps: r.head_velocity_mps.clone(),
                gait: r.gait.clone(),
                gait_direction: r.gait_direction.clone(),
                report_href: r
                    .dir
                    .join("report.html")
                    .is_file()
                    .then(|| relative(out, &r.dir.join("report.html")))
                    .flatten(),
            })
            .collect(),
    }
}

/// Settings of [`compare`].
#[derive(Debug, Clone)]
pub struct CompareOptions {
    /// Report title.
    pub title: String,
    /// Write `comparison.rrd`.
    pub write_rrd: bool,
}

impl Default for CompareOptions {
    fn default() -> Self {
        Self {
            title: "Comparison".into(),
            write_rrd: true,
        }
    }
}

fn is_within(inner: &Path, outer: &Path) -> bool {
    match (std::path::absolute(inner), std::path::absolute(outer)) {
        (Ok(i), Ok(o)) => {
            let (i, o) = (i.canonicalize().unwrap_or(i), o.canonicalize().unwrap_or(o));
            i.starts_with(&o)
        }
        _ => false,
    }
}

/// Compares the runs below `dirs` and writes `out` atomically (built in a temporary sibling,
/// renamed into place): `comparison.parquet`, `comparison.csv`, `comparison.md`,
/// `comparison.rrd`, `report.html`.
pub fn compare(
    dirs: &[PathBuf],
    out: &Path,
    options: &CompareOptions,
) -> Result<Vec<CompareRun>, PipelineError> {
    let runs = load_runs(dirs)?;
    if let Some(r) = runs.iter().find(|r| is_within(&r.dir, out)) {
        return Err(PipelineError::Usage(format!(
            "--out {}: holds the input {}; the comparison replaces its output folder, so choose another",
            out.display(),
            r.dir.display()
        )));
    }
    write_comparison(&runs, out, options)?;
    Ok(runs)
}

/// Writes the comparison of `runs` to `out` (see [`compare`]).
pub fn write_comparison(
    runs: &[CompareRun],
    out: &Path,
    options: &CompareOptions,
) -> Result<PathBuf, PipelineError> {
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| {
            PipelineError::Usage(format!("--out {}: expected a folder name", out.display()))
        })?;
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let report = comparison_report(&options.title, runs, out);
    let html =
        peristalsis_reports::comparison_html(&report).map_err(|e| PipelineError::Output {
            path: out.join("report.html"),
            message: e.to_string(),
        })?;
    output::write_trial_dir(parent, &name, |dir| {
        let mut df = comparison_frame(runs).map_err(|e| output::polars_err(dir, e))?;
        output::write_parquet(&dir.join("comparison.parquet"), &mut df)?;
        let mut csv = Vec::new();
        CsvWriter::new(&mut csv)
            .finish(&mut df)
            .map_err(|e| output::polars_err(dir, e))?;
        output::write_file(&dir.join("comparison.csv"), &csv)?;
        output::write_file(
            &dir.join("comparison.md"),
            comparison_markdown(&options.title, runs).as_bytes(),
        )?;
        output::write_file(&dir.join("report.html"), html.as_bytes())?;
        if options.write_rrd {
            let path = dir.join("comparison.rrd");
            record::write_rrd_custom(&path, "comparison", |rec| log_comparison(&path, rec, runs))
                .map_err(|e| PipelineError::Output {
                path: path.clone(),
                message: e.to_string(),
            })?;
        }
        Ok(())
    })
}
