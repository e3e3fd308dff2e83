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

use crate::output::write_atomic;
use std::collections::BTreeMap;

use std::io::IsTerminal as _;
use std::path::Path;
use std::sync::Mutex;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use peristalsis_ingest::TrialMeta;
pub use peristalsis_reports::SummaryRow;
use rayon::prelude::*;

use crate::error::PipelineError;
use crate::output;
use crate::trial::{self as analyze, AnalyzeOptions};

pub mod discover;
pub mod manifest;
pub mod report;
pub mod summary;

pub use discover::{Shard, TrialInput, discover, fnv1a};
pub use manifest::{Manifest, ManifestEntry};
pub use summary::{merge_summaries, summary_frame, write_summary};

use discover::folder_listing;
use summary::{analysis_row, failed_row};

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
    let html = crate::batch::report::batch_html(&title, &rows, out)?;
    write_atomic(&out.join(crate::output::REPORT_FILE), html.as_bytes())?;
    Ok(BatchReport {
        analyzed: rows.len() - skipped,
        skipped,
        failed,
        rows,
    })
}
