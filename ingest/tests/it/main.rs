//! Integration tests of `peristalsis-ingest` (one test binary, one module per topic).

mod common;
mod dialects;
mod errors;
mod fuzz;
mod load;
mod mcap_files;
mod mcap_fuzz;
mod roundtrip;
mod sidecar;
mod throughput;
mod trackers;
mod video;
