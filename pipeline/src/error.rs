//! Errors of the pipeline, each mapped to an exit code.

use std::path::PathBuf;

use peristalsis_ingest::IngestError;

/// Why a pipeline job failed.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// Bad input: the export or sidecar cannot be read (exit code 2).
    #[error(transparent)]
    Ingest(#[from] IngestError),
    /// Bad usage: flags or settings (exit code 2).
    #[error("{0}")]
    Usage(String),
    /// The data was read but cannot be analyzed (exit code 1).
    #[error("{path}: analysis failed: {message}")]
    Analysis { path: PathBuf, message: String },
    /// An output could not be written (exit code 1).
    #[error("{path}: cannot write: {message}")]
    Output { path: PathBuf, message: String },
    /// Results moved against their baseline (`summary diff`, `batch --baseline`; exit
    /// code 1).
    #[error("{0}")]
    Moved(String),
}

impl PipelineError {
    /// Process exit code: 2 for bad input or usage, 1 for a failed analysis.
    pub fn exit_code(&self) -> u8 {
        match self {
            PipelineError::Ingest(_) | PipelineError::Usage(_) => 2,
            PipelineError::Analysis { .. }
            | PipelineError::Output { .. }
            | PipelineError::Moved(_) => 1,
        }
    }
}
