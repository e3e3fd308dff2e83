//! `<out>/manifest.json`: per trial the hash of its inputs and settings and its summary row,
//! so that an unchanged trial is skipped and a killed batch resumes.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{MANIFEST, SummaryRow};
use crate::error::PipelineError;
use crate::output::write_atomic;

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

    pub(crate) fn save(&self, out: &Path) -> Result<(), PipelineError> {
        let text = serde_json::to_string_pretty(self).map_err(|e| PipelineError::Output {
            path: out.join(MANIFEST),
            message: e.to_string(),
        })?;
        write_atomic(&out.join(MANIFEST), text.as_bytes())
    }
}
