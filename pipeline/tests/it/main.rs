//! The pipeline crate's integration tests (one binary): command-line surface and exit codes.

mod cli;
