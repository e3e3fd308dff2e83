//! Which files and folders of an archive are trials, their keys and sidecar layers, and the
//! shard a trial belongs to.

use crate::batch::ARCHIVE_TOML;
use std::collections::BTreeMap;

use std::path::{Path, PathBuf};

use peristalsis_ingest::TrialMeta;

use crate::error::PipelineError;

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

/// What stands for a frames folder's content in its hash: every file's name, size and
/// modification time (reading every frame of a long trial to see that nothing changed would
/// cost as much as tracking it).
pub(crate) fn folder_listing(dir: &Path) -> Result<Vec<u8>, PipelineError> {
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
