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
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use peristalsis_ingest::TrialMeta;
pub use peristalsis_reports::SummaryRow;
use rayon::prelude::*;

use crate::error::PipelineError;
use crate::output;
use crate::trial::{self as analyze, AnalyzeOptions};

pub mod diff;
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

/// Analyzes one trial of the batch and writes its folder (with its manifest entry).
fn analyze_one(
    input: &TrialInput,
    out: &Path,
    options: &AnalyzeOptions,
    claims: &Mutex<BTreeMap<String, String>>,
    hash: &str,
) -> Result<SummaryRow, PipelineError> {
    let trial = load_input(input)?;
    let id = trial.tracks.trial.clone();
    check_trial_key(input, &id)?;
    claim_output_id(input, &id, claims)?;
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

/// The sidecar layers of a trial (archive defaults first), each with its text.
fn read_layers(input: &TrialInput) -> Result<Vec<(PathBuf, String)>, PipelineError> {
    let mut layers = Vec::with_capacity(input.meta_layers.len());
    for p in &input.meta_layers {
        let text =
            std::fs::read_to_string(p).map_err(|source| peristalsis_ingest::IngestError::Io {
                path: p.clone(),
                source,
            })?;
        layers.push((p.clone(), text));
    }
    Ok(layers)
}

/// Loads a trial's export (a recording, a tracker file or a video) with its merged sidecar;
/// without a `trial_id` the trial is named by its key.
fn load_input(input: &TrialInput) -> Result<peristalsis_ingest::LoadedTrial, PipelineError> {
    let mut layers = read_layers(input)?;
    if peristalsis_ingest::mcap_io::is_mcap_file(&input.export) {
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
        Ok(trial)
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
        Ok(trial)
    }
}

/// A sidecar's or record's `trial_id` was checked when it was read; without one the id
/// is the key, the export's path below the archive, and a file name can hold anything.
fn check_trial_key(input: &TrialInput, id: &str) -> Result<(), PipelineError> {
    match peristalsis_ingest::names::path_component_problem(id) {
        Some(problem) => Err(PipelineError::Usage(format!(
            "{}: the trial key {id:?} (its path below the archive) {problem}; rename the file \
             or set `trial_id` in its sidecar to {}",
            input.export.display(),
            peristalsis_ingest::names::NAME_RULE
        ))),
        None => Ok(()),
    }
}

/// Claims output folder `id` for this trial: two trials must not share an output folder
/// (a sidecar's `trial_id` may repeat).
fn claim_output_id(
    input: &TrialInput,
    id: &str,
    claims: &Mutex<BTreeMap<String, String>>,
) -> Result<(), PipelineError> {
    if let Ok(mut claimed) = claims.lock() {
        if let Some(other) = claimed.get(id).filter(|k| **k != input.key) {
            return Err(PipelineError::Usage(format!(
                "{}: trial id `{id}` is also used by trial `{other}`; give one of them another `trial_id`",
                input.export.display()
            )));
        }
        claimed.insert(id.to_owned(), input.key.clone());
    }
    Ok(())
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
    let trials = select_trials(archive, options.shard)?;
    prepare_output(out)?;
    let manifest = Manifest::load(out)?;
    let run = BatchRun {
        out,
        options,
        settings: settings_fingerprint(&options.analyze),
        claims: Mutex::new(ok_id_claims(&manifest)),
        manifest: Mutex::new(manifest),
        bar: progress_bar(trials.len()),
        failed: AtomicUsize::new(0),
        finished: AtomicUsize::new(0),
        skipped: AtomicUsize::new(0),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(options.jobs.unwrap_or(0))
        // polars and the Rerun encoder nest deeply; the 2 MiB default overflowed.
        .stack_size(32 << 20)
        .build()
        .map_err(|e| PipelineError::Usage(format!("--jobs: {e}")))?;
    let rows: Vec<SummaryRow> =
        pool.install(|| trials.par_iter().map(|input| run.trial(input)).collect());
    run.bar.finish_and_clear();
    if let Ok(m) = run.manifest.lock() {
        m.save(out)?;
    }
    finish_batch(archive, out, rows, run.skipped.into_inner())
}

/// The archive's trials, only those of `shard` if given.
fn select_trials(archive: &Path, shard: Option<Shard>) -> Result<Vec<TrialInput>, PipelineError> {
    if !archive.is_dir() {
        return Err(PipelineError::Usage(format!(
            "{}: not a folder",
            archive.display()
        )));
    }
    let mut trials = discover(archive)?;
    if let Some(shard) = shard {
        trials.retain(|t| fnv1a(&[t.key.as_bytes()]) % shard.count == shard.index);
    }
    Ok(trials)
}

/// Creates the output folder and clears what a killed run left in it.
fn prepare_output(out: &Path) -> Result<(), PipelineError> {
    std::fs::create_dir_all(out).map_err(|e| PipelineError::Output {
        path: out.to_path_buf(),
        message: e.to_string(),
    })?;
    remove_stale_temporaries(out);
    Ok(())
}

/// Output ids already owned by other trials of the manifest (e.g. from an earlier run):
/// id -> trial key.
fn ok_id_claims(manifest: &Manifest) -> BTreeMap<String, String> {
    manifest
        .trials
        .iter()
        .filter(|(_, e)| e.row.status == "ok")
        .map(|(k, e)| (e.row.id.clone(), k.clone()))
        .collect()
}

/// The batch's progress bar on stderr, hidden when stderr is not a terminal.
fn progress_bar(trials: usize) -> ProgressBar {
    let bar = ProgressBar::new(trials as u64);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} trials, {msg} [{elapsed_precise}, {per_sec}, ETA {eta}]",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// What the worker threads of a batch share.
struct BatchRun<'a> {
    out: &'a Path,
    options: &'a BatchOptions,
    settings: String,
    manifest: Mutex<Manifest>,
    claims: Mutex<BTreeMap<String, String>>,
    bar: ProgressBar,
    failed: AtomicUsize,
    finished: AtomicUsize,
    skipped: AtomicUsize,
}

impl BatchRun<'_> {
    /// One trial: its unchanged earlier result, else a new analysis (or its failure row).
    fn trial(&self, input: &TrialInput) -> SummaryRow {
        let hash = input_hash(input, &self.settings)
            .map(|h| format!("{h:016x}"))
            .map_err(|e| e.to_string());
        let row = match (&hash, self.previous_entry(input)) {
            // Unchanged inputs: reuse the result, a recorded failure included
            // (its folder does not exist); `--force` re-runs.
            (Ok(h), Some(prev))
                if !self.options.force
                    && &prev.hash == h
                    && (prev.row.status == "failed" || self.out.join(&prev.row.id).is_dir()) =>
            {
                self.skipped.fetch_add(1, Ordering::Relaxed);
                prev.row
            }
            _ => {
                let row = self.analyze(input, &hash);
                if let Ok(h) = &hash {
                    self.record(input, h, &row);
                }
                row
            }
        };
        self.bar.set_message(format!(
            "{} failed, {} unchanged",
            self.failed.load(Ordering::Relaxed),
            self.skipped.load(Ordering::Relaxed)
        ));
        self.bar.inc(1);
        row
    }

    /// The manifest's entry of a trial, else the entry inside its trial folder that a
    /// killed run finished after its last manifest save.
    fn previous_entry(&self, input: &TrialInput) -> Option<ManifestEntry> {
        self.manifest
            .lock()
            .ok()
            .and_then(|m| m.trials.get(&input.key).cloned())
            .or_else(|| {
                let text =
                    std::fs::read_to_string(self.out.join(&input.key).join(ENTRY_FILE)).ok()?;
                serde_json::from_str::<ManifestEntry>(&text).ok()
            })
    }

    /// Analyzes a trial; a failure (of the input hash or the analysis) becomes its row.
    fn analyze(&self, input: &TrialInput, hash: &Result<String, String>) -> SummaryRow {
        let analyzed = hash.as_ref().map_err(Clone::clone).and_then(|h| {
            analyze_one(input, self.out, &self.options.analyze, &self.claims, h)
                .map_err(|e| e.to_string())
        });
        match analyzed {
            Ok(row) => row,
            Err(message) => {
                self.failed.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(trial = %input.key, "{message}");
                failed_row(input, message)
            }
        }
    }

    /// Records a trial's row in the manifest, saving it every [`MANIFEST_SAVE_EVERY`]
    /// finished trials.
    fn record(&self, input: &TrialInput, hash: &str, row: &SummaryRow) {
        if let Ok(mut m) = self.manifest.lock() {
            m.trials.insert(
                input.key.clone(),
                ManifestEntry {
                    hash: hash.to_owned(),
                    row: row.clone(),
                },
            );
            let done = self.finished.fetch_add(1, Ordering::Relaxed) + 1;
            if done % MANIFEST_SAVE_EVERY == 0
                && let Err(e) = m.save(self.out)
            {
                tracing::error!("{e}");
            }
        }
    }
}

/// Sorts the rows by id and writes the batch summary and its report.
fn finish_batch(
    archive: &Path,
    out: &Path,
    mut rows: Vec<SummaryRow>,
    skipped: usize,
) -> Result<BatchReport, PipelineError> {
    rows.sort_by(|a, b| a.id.cmp(&b.id));
    let failed: Vec<(String, String)> = rows
        .iter()
        .filter(|r| r.status == "failed")
        .map(|r| (r.id.clone(), r.error.clone().unwrap_or_default()))
        .collect();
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
