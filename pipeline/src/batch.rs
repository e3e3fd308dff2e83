//! `peristalsis batch`: analyze every trial of an archive, incrementally and in parallel.
//!
//! Discovery: every `*.csv` and `*.mcap` under the archive (hidden folders skipped) is a
//! trial; its
//! sidecar is `<stem>.toml` or `trial.toml` beside it, layered over every `archive.toml`
//! from the archive root down to the trial's folder. Each trial's results go to
//! `<out>/<trial key>/` (key = path below the archive without extension, `/` -> `__`, unless
//! the sidecar sets `trial_id`), written atomically. `<out>/manifest.json` records per trial
//! a content hash of its inputs and the settings; unchanged trials are skipped unless
//! `--force`. A batch killed at any point resumes cleanly: a trial counts as done only once
//! its folder has been renamed into place and the manifest rewritten.

use std::collections::BTreeMap;
use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use peristalsis_ingest::TrialMeta;
pub use peristalsis_reports::SummaryRow;
use polars::prelude::*;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::analyze::{self, Analysis, AnalyzeOptions};
use crate::error::PipelineError;
use crate::output::{self, write_atomic};

/// Name of the per-level defaults file.
pub const ARCHIVE_TOML: &str = "archive.toml";
/// Manifest file in the output folder.
pub const MANIFEST: &str = "manifest.json";
/// Per-trial manifest entry (input hash and summary row) kept in each trial's output
/// folder, written atomically with the results: the record a resumed batch trusts.
pub const ENTRY_FILE: &str = "batch-entry.json";
/// The manifest is rewritten after this many finished trials (and at the end): rewriting
/// it after every trial would cost O(trials^2).
const MANIFEST_SAVE_EVERY: usize = 32;

/// A trial found in the archive.
#[derive(Debug, Clone)]
pub struct TrialInput {
    /// Unique key: output folder name.
    pub key: String,
    /// The export.
    pub export: PathBuf,
    /// Sidecar layers, outermost first (`archive.toml`s, then the trial's sidecar).
    pub meta_layers: Vec<PathBuf>,
}

/// `--shard i/n`: process the trials whose key hashes to `i` modulo `n`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 0-based shard index (Slurm's `SLURM_ARRAY_TASK_ID` with `--array=0-(n-1)`).
    pub index: u64,
    /// Number of shards.
    pub count: u64,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("`{s}`: expected i/n, e.g. 0/4"))?;
        let index: u64 = i
            .trim()
            .parse()
            .map_err(|_| format!("`{s}`: shard index `{i}` is not a number"))?;
        let count: u64 = n
            .trim()
            .parse()
            .map_err(|_| format!("`{s}`: shard count `{n}` is not a number"))?;
        if count == 0 || index >= count {
            return Err(format!("`{s}`: expected 0 <= i < n"));
        }
        Ok(Self { index, count })
    }
}

/// 64-bit FNV-1a: a stable content hash (change detection, shard assignment), not a
/// cryptographic one.
pub fn fnv1a(chunks: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for chunk in chunks {
        for &b in *chunk {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        // Separate chunks so ("ab","c") and ("a","bc") differ.
        h ^= 0xff;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// Finds every trial under `archive`, sorted by key.
pub fn discover(archive: &Path) -> Result<Vec<TrialInput>, PipelineError> {
    let mut found = Vec::new();
    walk(archive, archive, &mut Vec::new(), &mut found)?;
    // `t.csv` and `t.mcap` in one folder would share the key `t`: keep the extension then.
    let mut count: BTreeMap<String, usize> = BTreeMap::new();
    for t in &found {
        *count.entry(t.key.clone()).or_default() += 1;
    }
    for t in &mut found {
        if count.get(&t.key).is_some_and(|&n| n > 1) {
            let ext = t
                .export
                .extension()
                .map(|e| e.to_string_lossy().to_lowercase())
                .unwrap_or_default();
            t.key = format!("{}.{ext}", t.key);
        }
    }
    found.sort_by(|a, b| a.key.cmp(&b.key));
    Ok(found)
}

fn walk(
    root: &Path,
    dir: &Path,
    layers: &mut Vec<PathBuf>,
    found: &mut Vec<TrialInput>,
) -> Result<(), PipelineError> {
    let io = |e: std::io::Error| {
        PipelineError::Usage(format!("{}: cannot read the archive: {e}", dir.display()))
    };
    let pushed = dir.join(ARCHIVE_TOML).is_file();
    if pushed {
        layers.push(dir.join(ARCHIVE_TOML));
    }
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .map_err(io)?
        .flatten()
        .map(|e| e.path())
        .collect();
    entries.sort();
    for path in entries {
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if name.starts_with('.') {
            continue;
        }
        if path.is_dir() && !is_frames_folder(&path) {
            walk(root, &path, layers, found)?;
        } else if is_frames_folder(&path) || is_trial_file(&path) {
            let rel = path.strip_prefix(root).unwrap_or(&path).with_extension("");
            let key = rel.to_string_lossy().replace(['/', '\\'], "__");
            let mut meta_layers = layers.clone();
            if let Some(own) = TrialMeta::sidecar_for(&path) {
                meta_layers.push(own);
            }
            found.push(TrialInput {
                key,
                export: path,
                meta_layers,
            });
        }
    }
    if pushed {
        layers.pop();
    }
    Ok(())
}

/// Extensions of the files `batch` takes as trials: marker exports, MCAP, HDF5 pose files
/// and videos (compared without case). Tracker's `.txt` exports are left out: an archive's
/// notes are `.txt` too; convert them or give them a `.csv` name.
const TRIAL_EXTENSIONS: [&str; 4] = ["csv", "mcap", "h5", "hdf5"];

fn is_trial_file(path: &Path) -> bool {
    path.is_file()
        && (peristalsis_ingest::video::is_video_input(path)
            || path
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| TRIAL_EXTENSIONS.iter().any(|t| t.eq_ignore_ascii_case(e))))
}

/// A folder holding numbered frame images is one trial (a video as frames), not a folder
/// of trials.
fn is_frames_folder(path: &Path) -> bool {
    path.is_dir()
        && std::fs::read_dir(path).is_ok_and(|entries| {
            entries.flatten().take(64).any(|e| {
                let p = e.path();
                p.is_file() && peristalsis_ingest::video::frames::is_frame_image(&p)
            })
        })
}

/// The summary row of a trial that failed with `error`.
fn failed_row(input: &TrialInput, error: String) -> SummaryRow {
    SummaryRow {
        id: input.key.clone(),
        source: input.export.display().to_string(),
        status: "failed".into(),
        error: Some(error),
        ..SummaryRow::default()
    }
}

/// The summary row of an analyzed trial.
fn analysis_row(id: &str, a: &Analysis) -> SummaryRow {
    let json = a.fit_json();
    let mut fits = BTreeMap::new();
    if let Some(variants) = json["variants"].as_object() {
        for (name, v) in variants {
            let get = |k: &str, f: &str| {
                v.get(k)
                    .and_then(|x| x.get(f))
                    .and_then(serde_json::Value::as_f64)
            };
            let mut cols = BTreeMap::new();
            for k in ["q_strain", "q_slip", "eps_floor"] {
                cols.insert(k.to_string(), get(k, "value"));
                cols.insert(format!("{k}_se"), get(k, "std_error"));
                cols.insert(format!("{k}_ci95_low"), get(k, "ci95_low"));
                cols.insert(format!("{k}_ci95_high"), get(k, "ci95_high"));
            }
            cols.insert(
                "rmse_position_m".into(),
                v.get("rmse_position_m").and_then(serde_json::Value::as_f64),
            );
            cols.insert(
                "rmse_velocity_mps".into(),
                v.get("rmse_velocity_mps")
                    .and_then(serde_json::Value::as_f64),
            );
            fits.insert(name.clone(), cols);
        }
    }
    let d = &a.derived;
    let fin = |v: f64| v.is_finite().then_some(v);
    SummaryRow {
        id: id.to_string(),
        source: a.trial.source.display().to_string(),
        status: "ok".into(),
        error: None,
        frames: Some(d.n_frames() as u64),
        duration_s: fin(
            d.time_s.last().copied().unwrap_or(0.0) - d.time_s.first().copied().unwrap_or(0.0)
        ),
        speed_mps: fin(d.speed.mean_speed_mps),
        body_lengths_per_min: fin(d.speed.body_lengths_per_min),
        efficiency: fin(d.speed.efficiency),
        fits,
        warnings: a.warnings().join("; "),
    }
}

/// One manifest entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestEntry {
    /// Hash of inputs and settings, hex.
    pub hash: String,
    /// The row written for this trial.
    pub row: SummaryRow,
}

/// `<out>/manifest.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Entries by trial key.
    pub trials: BTreeMap<String, ManifestEntry>,
}

impl Manifest {
    /// Reads a manifest; a missing one is empty.
    pub fn load(out: &Path) -> Result<Self, PipelineError> {
        let path = out.join(MANIFEST);
        match std::fs::read_to_string(&path) {
            Ok(text) => serde_json::from_str(&text).map_err(|e| {
                PipelineError::Usage(format!(
                    "{}: not a peristalsis manifest: {e}",
                    path.display()
                ))
            }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Self::default()),
            Err(e) => Err(PipelineError::Output {
                path,
                message: e.to_string(),
            }),
        }
    }

    fn save(&self, out: &Path) -> Result<(), PipelineError> {
        let text = serde_json::to_string_pretty(self).map_err(|e| PipelineError::Output {
            path: out.join(MANIFEST),
            message: e.to_string(),
        })?;
        write_atomic(&out.join(MANIFEST), text.as_bytes())
    }
}

/// Settings of a batch.
#[derive(Debug, Clone)]
pub struct BatchOptions {
    /// Per-trial analysis settings.
    pub analyze: AnalyzeOptions,
    /// Worker threads (default: the number of cores).
    pub jobs: Option<usize>,
    /// Process only this shard.
    pub shard: Option<Shard>,
    /// Re-run unchanged trials.
    pub force: bool,
}

/// Outcome of a batch.
#[derive(Debug, Clone, Default)]
pub struct BatchReport {
    /// Trials analyzed now.
    pub analyzed: usize,
    /// Trials skipped as unchanged.
    pub skipped: usize,
    /// Failed trials with their errors.
    pub failed: Vec<(String, String)>,
    /// Rows of every trial of this run's selection (sorted by id).
    pub rows: Vec<SummaryRow>,
}

fn settings_fingerprint(options: &AnalyzeOptions) -> String {
    format!(
        "peristalsis {} | {:?} | {:?} | {:?} | {:?} | rrd {} | report {}",
        env!("CARGO_PKG_VERSION"),
        options.derive,
        options.variants,
        options.fit_markers,
        options.fit,
        options.write_rrd,
        options.write_report
    )
}

/// What stands for a frames folder's content in its hash: every file's name, size and
/// modification time (reading every frame of a long trial to see that nothing changed would
/// cost as much as tracking it).
fn folder_listing(dir: &Path) -> Result<Vec<u8>, PipelineError> {
    let err =
        |e: std::io::Error| PipelineError::Usage(format!("{}: cannot read: {e}", dir.display()));
    let mut rows: Vec<String> = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(err)? {
        let entry = entry.map_err(err)?;
        let meta = entry.metadata().map_err(err)?;
        let modified = meta
            .modified()
            .ok()
            .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
            .map_or(0, |d| d.as_nanos());
        rows.push(format!(
            "{}\t{}\t{modified}",
            entry.file_name().to_string_lossy(),
            meta.len()
        ));
    }
    rows.sort();
    Ok(rows.join("\n").into_bytes())
}

fn input_hash(input: &TrialInput, settings: &str) -> Result<u64, PipelineError> {
    let read = |p: &Path| {
        std::fs::read(p)
            .map_err(|e| PipelineError::Usage(format!("{}: cannot read: {e}", p.display())))
    };
    let mut blobs = vec![if input.export.is_dir() {
        folder_listing(&input.export)?
    } else {
        read(&input.export)?
    }];
    for layer in &input.meta_layers {
        blobs.push(layer.to_string_lossy().into_owned().into_bytes());
        blobs.push(read(layer)?);
    }
    blobs.push(settings.as_bytes().to_vec());
    let refs: Vec<&[u8]> = blobs.iter().map(Vec::as_slice).collect();
    Ok(fnv1a(&refs))
}

fn analyze_one(
    input: &TrialInput,
    out: &Path,
    options: &AnalyzeOptions,
    claims: &Mutex<BTreeMap<String, String>>,
    hash: &str,
) -> Result<SummaryRow, PipelineError> {
    let mut layers = Vec::with_capacity(input.meta_layers.len());
    for p in &input.meta_layers {
        let text =
            std::fs::read_to_string(p).map_err(|source| peristalsis_ingest::IngestError::Io {
                path: p.clone(),
                source,
            })?;
        layers.push((p.clone(), text));
    }
    let trial = if peristalsis_ingest::mcap_io::is_mcap_file(&input.export) {
        // The file's own `peristalsis.trial` record sits between the archive defaults and
        // the trial's sidecar.
        let own = input
            .meta_layers
            .last()
            .filter(|p| p.file_name().is_some_and(|n| n != ARCHIVE_TOML))
            .is_some();
        let sidecar = if own { layers.pop() } else { None };
        let (mut trial, _) = peristalsis_ingest::load_mcap(
            &input.export,
            layers,
            sidecar,
            &peristalsis_ingest::LoadOptions::default(),
        )?;
        if trial.meta.trial_id.is_none() {
            trial.tracks.trial = input.key.clone();
        }
        trial
    } else {
        let mut meta = TrialMeta::from_layers(&layers)?;
        if meta.trial_id.is_none() {
            meta.trial_id = Some(input.key.clone());
        }
        // A video is tracked here, with the merged sidecar's `[tracking]` settings.
        let (raw, video) = peristalsis_ingest::load::read_export(&input.export, &meta)?;
        let mut trial = peristalsis_ingest::trial_from_export(
            &raw,
            &input.export,
            meta,
            input.meta_layers.last().cloned(),
        )?;
        trial.video = video;
        trial
    };
    let id = trial.tracks.trial.clone();
    // A sidecar's or record's `trial_id` was checked when it was read; without one the id
    // is the key, the export's path below the archive, and a file name can hold anything.
    if let Some(problem) = peristalsis_ingest::names::path_component_problem(&id) {
        return Err(PipelineError::Usage(format!(
            "{}: the trial key {id:?} (its path below the archive) {problem}; rename the file \
             or set `trial_id` in its sidecar to {}",
            input.export.display(),
            peristalsis_ingest::names::NAME_RULE
        )));
    }
    // Two trials must not share an output folder (a sidecar's `trial_id` may repeat).
    if let Ok(mut claimed) = claims.lock() {
        if let Some(other) = claimed.get(&id).filter(|k| **k != input.key) {
            return Err(PipelineError::Usage(format!(
                "{}: trial id `{id}` is also used by trial `{other}`; give one of them another `trial_id`",
                input.export.display()
            )));
        }
        claimed.insert(id.clone(), input.key.clone());
    }
    let analysis = analyze::analyze_loaded(trial, options)?;
    let row = analysis_row(&id, &analysis);
    let entry = ManifestEntry {
        hash: hash.to_string(),
        row: row.clone(),
    };
    let row_json = serde_json::to_string_pretty(&entry).map_err(|e| PipelineError::Output {
        path: out.join(&id),
        message: e.to_string(),
    })?;
    analysis.write_with(out, options, |dir| {
        output::write_file(&dir.join(ENTRY_FILE), row_json.as_bytes())
    })?;
    Ok(row)
}

/// Removes the temporary folders and files a killed run left in `out` (hidden names made
/// by the atomic writers: `.<trial>.tmp*`, `.<trial>.old-*`, `.tmp*`).
fn remove_stale_temporaries(out: &Path) {
    let Ok(entries) = std::fs::read_dir(out) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.')
            && (name.contains(".tmp") || name.contains(".old-") || name.starts_with(".tmp"))
        {
            let path = entry.path();
            let _ = if path.is_dir() {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
        }
    }
}

/// Runs a batch. Failures of single trials are recorded, never returned as errors; an error
/// means the batch itself could not run (unreadable archive, bad output folder).
pub fn run_batch(
    archive: &Path,
    out: &Path,
    options: &BatchOptions,
) -> Result<BatchReport, PipelineError> {
    if !archive.is_dir() {
        return Err(PipelineError::Usage(format!(
            "{}: not a folder",
            archive.display()
        )));
    }
    let mut trials = discover(archive)?;
    if let Some(shard) = options.shard {
        trials.retain(|t| fnv1a(&[t.key.as_bytes()]) % shard.count == shard.index);
    }
    std::fs::create_dir_all(out).map_err(|e| PipelineError::Output {
        path: out.to_path_buf(),
        message: e.to_string(),
    })?;
    remove_stale_temporaries(out);
    let manifest = Mutex::new(Manifest::load(out)?);
    // Output ids already owned by other trials of the manifest (e.g. from an earlier run).
    let claims: Mutex<BTreeMap<String, String>> = Mutex::new(
        manifest
            .lock()
            .map(|m| {
                m.trials
                    .iter()
                    .filter(|(_, e)| e.row.status == "ok")
                    .map(|(k, e)| (e.row.id.clone(), k.clone()))
                    .collect()
            })
            .unwrap_or_default(),
    );
    let settings = settings_fingerprint(&options.analyze);
    let bar = ProgressBar::new(trials.len() as u64);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} trials, {msg} [{elapsed_precise}, {per_sec}, ETA {eta}]",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let failed_count = std::sync::atomic::AtomicUsize::new(0);
    let finished = std::sync::atomic::AtomicUsize::new(0);
    let skipped_count = std::sync::atomic::AtomicUsize::new(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs.unwrap_or(0))
        // polars and the Rerun encoder nest deeply; the 2 MiB default overflowed.
        .stack_size(32 << 20)
        .build()
        .map_err(|e| PipelineError::Usage(format!("--jobs: {e}")))?;
    let results: Vec<SummaryRow> = pool.install(|| {
        trials
            .par_iter()
            .map(|input| {
                let hash = input_hash(input, &settings)
                    .map(|h| format!("{h:016x}"))
                    .map_err(|e| e.to_string());
                // The manifest, else the entry inside a trial folder that a killed run
                // finished after its last manifest save.
                let previous = manifest
                    .lock()
                    .ok()
                    .and_then(|m| m.trials.get(&input.key).cloned())
                    .or_else(|| {
                        let text =
                            std::fs::read_to_string(out.join(&input.key).join(ENTRY_FILE)).ok()?;
                        serde_json::from_str::<ManifestEntry>(&text).ok()
                    });
                let row = match (&hash, previous) {
                    // Unchanged inputs: reuse the result, a recorded failure included
                    // (its folder does not exist); `--force` re-runs.
                    (Ok(h), Some(prev))
                        if !options.force
                            && &prev.hash == h
                            && (prev.row.status == "failed" || out.join(&prev.row.id).is_dir()) =>
                    {
                        skipped_count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        prev.row
                    }
                    _ => {
                        let row = match hash.as_ref().map_err(Clone::clone).and_then(|h| {
                            analyze_one(input, out, &options.analyze, &claims, h)
                                .map_err(|e| e.to_string())
                        }) {
                            Ok(row) => row,
                            Err(message) => {
                                failed_count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                                tracing::warn!(trial = %input.key, "{message}");
                                failed_row(input, message)
                            }
                        };
                        if let (Ok(h), Ok(mut m)) = (&hash, manifest.lock()) {
                            m.trials.insert(
                                input.key.clone(),
                                ManifestEntry {
                                    hash: h.clone(),
                                    row: row.clone(),
                                },
                            );
                            let done =
                                finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                            if done % MANIFEST_SAVE_EVERY == 0 {
                                if let Err(e) = m.save(out) {
                                    tracing::error!("{e}");
                                }
                            }
                        }
                        row
                    }
                };
                bar.set_message(format!(
                    "{} failed, {} unchanged",
                    failed_count.load(std::sync::atomic::Ordering::Relaxed),
                    skipped_count.load(std::sync::atomic::Ordering::Relaxed)
                ));
                bar.inc(1);
                row
            })
            .collect()
    });
    bar.finish_and_clear();
    if let Ok(m) = manifest.lock() {
        m.save(out)?;
    }
    let mut rows = results;
    rows.sort_by(|a, b| a.id.cmp(&b.id));
    let failed: Vec<(String, String)> = rows
        .iter()
        .filter(|r| r.status == "failed")
        .map(|r| (r.id.clone(), r.error.clone().unwrap_or_default()))
        .collect();
    let skipped = skipped_count.into_inner();
    write_summary(out, &rows)?;
    let title = format!("Batch {}", archive.display());
    let html = crate::report::batch_html(&title, &rows, out)?;
    write_atomic(&out.join(crate::report::REPORT_FILE), html.as_bytes())?;
    Ok(BatchReport {
        analyzed: rows.len() - skipped,
        skipped,
        failed,
        rows,
    })
}

/// The variants whose columns the summary carries, in order.
const SUMMARY_VARIANTS: [&str; 5] = ["slip", "strain", "both", "both_clip", "measured_strain"];

/// The summary table: one row per trial.
pub fn summary_frame(rows: &[SummaryRow]) -> PolarsResult<DataFrame> {
    let n = rows.len();
    let s = |f: &dyn Fn(&SummaryRow) -> Option<String>| rows.iter().map(f).collect::<Vec<_>>();
    let mut columns = vec![
        Column::new("id".into(), s(&|r| Some(r.id.clone()))),
        Column::new("source".into(), s(&|r| Some(r.source.clone()))),
        Column::new("status".into(), s(&|r| Some(r.status.clone()))),
        Column::new("error".into(), s(&|r| r.error.clone())),
        Column::new(
            "frames".into(),
            rows.iter().map(|r| r.frames).collect::<Vec<_>>(),
        ),
        Column::new(
            "duration_s".into(),
            rows.iter().map(|r| r.duration_s).collect::<Vec<_>>(),
        ),
        Column::new(
            "speed_mps".into(),
            rows.iter().map(|r| r.speed_mps).collect::<Vec<_>>(),
        ),
        Column::new(
            "body_lengths_per_min".into(),
            rows.iter()
                .map(|r| r.body_lengths_per_min)
                .collect::<Vec<_>>(),
        ),
        Column::new(
            "efficiency".into(),
            rows.iter().map(|r| r.efficiency).collect::<Vec<_>>(),
        ),
    ];
    for v in SUMMARY_VARIANTS {
        for f in crate::compare::FIT_FIELDS {
            let values: Vec<Option<f64>> = rows
                .iter()
                .map(|r| r.fits.get(v).and_then(|m| m.get(f)).copied().flatten())
                .collect();
            if values.iter().any(Option::is_some) {
                columns.push(Column::new(format!("{v}_{f}").into(), values));
            }
        }
    }
    columns.push(Column::new(
        "warnings".into(),
        s(&|r| Some(r.warnings.clone())),
    ));
    DataFrame::new(n, columns)
}

/// Writes `summary.parquet`, `summary.csv` and `summary.md` atomically.
pub fn write_summary(out: &Path, rows: &[SummaryRow]) -> Result<(), PipelineError> {
    let mut df = summary_frame(rows).map_err(|e| output::polars_err(out, e))?;
    let mut parquet = Vec::new();
    ParquetWriter::new(&mut parquet)
        .finish(&mut df)
        .map_err(|e| output::polars_err(out, e))?;
    write_atomic(&out.join("summary.parquet"), &parquet)?;
    let mut csv = Vec::new();
    CsvWriter::new(&mut csv)
        .finish(&mut df)
        .map_err(|e| output::polars_err(out, e))?;
    write_atomic(&out.join("summary.csv"), &csv)?;
    write_atomic(&out.join("summary.md"), summary_markdown(rows).as_bytes())
}

fn summary_markdown(rows: &[SummaryRow]) -> String {
    let fmt = |v: Option<f64>, d: usize| v.map_or("-".to_string(), |v| format!("{v:.d$}"));
    let mut out = String::from("# Batch summary\n\n");
    let failed = rows.iter().filter(|r| r.status == "failed").count();
    out.push_str(&format!(
        "{} trials, {} ok, {} failed.\n\n",
        rows.len(),
        rows.len() - failed,
        failed
    ));
    out.push_str(
        "Q values are `value [95 % interval]` (the interval holds under autocorrelated \
         tracking noise; standard errors, which do not, are in summary.csv).\n\n",
    );
    out.push_str("| id | status | frames | duration (s) | speed (m/min) | Q_strain (both_clip) | Q_slip (both_clip) | eps_floor | RMSE x (mm) | efficiency | warnings |\n");
    out.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let clip = |k: &str| {
            r.fits
                .get("both_clip")
                .and_then(|m| m.get(k))
                .copied()
                .flatten()
        };
        let estimate = |k: &str| match (
            clip(k),
            clip(&format!("{k}_ci95_low")),
            clip(&format!("{k}_ci95_high")),
        ) {
            (Some(v), Some(lo), Some(hi)) => format!("{v:.4} [{lo:.4}, {hi:.4}]"),
            (v, _, _) => fmt(v, 4),
        };
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.id,
            r.status,
            r.frames.map_or("-".into(), |f| f.to_string()),
            fmt(r.duration_s, 2),
            fmt(r.speed_mps.map(|v| v * 60.0), 3),
            estimate("q_strain"),
            estimate("q_slip"),
            estimate("eps_floor"),
            fmt(clip("rmse_position_m").map(|v| v * 1e3), 3),
            fmt(r.efficiency, 3),
            r.warnings.replace('|', "/"),
        ));
    }
    if failed > 0 {
        out.push_str("\n## Failures\n\n");
        for r in rows.iter().filter(|r| r.status == "failed") {
            out.push_str(&format!(
                "- `{}`: {}\n",
                r.id,
                r.error.clone().unwrap_or_default().replace('\n', " ")
            ));
        }
    }
    out
}

/// `peristalsis summary merge`: the union of the manifests of shard outputs, written as
/// one summary to `out`. Equal to the summary of an unsharded run.
pub fn merge_summaries(dirs: &[PathBuf], out: &Path) -> Result<Vec<SummaryRow>, PipelineError> {
    let mut rows: BTreeMap<String, SummaryRow> = BTreeMap::new();
    for dir in dirs {
        let manifest = Manifest::load(dir)?;
        if manifest.trials.is_empty() {
            return Err(PipelineError::Usage(format!(
                "{}: no {MANIFEST} with trials",
                dir.display()
            )));
        }
        for (key, entry) in manifest.trials {
            if rows.insert(key.clone(), entry.row).is_some() {
                return Err(PipelineError::Usage(format!(
                    "trial `{key}` appears in more than one shard ({})",
                    dir.display()
                )));
            }
        }
    }
    std::fs::create_dir_all(out).map_err(|e| PipelineError::Output {
        path: out.to_path_buf(),
        message: e.to_string(),
    })?;
    let rows: Vec<SummaryRow> = rows.into_values().collect();
    write_summary(out, &rows)?;
    // Trial reports stay in the shard folders, so the merged report has no links.
    let html = crate::report::batch_html("Merged batch summary", &rows, out)?;
    write_atomic(&out.join(crate::report::REPORT_FILE), html.as_bytes())?;
    Ok(rows)
}
