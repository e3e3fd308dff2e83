//! Integration tests that run the real `peristalsis` binary.

mod analyze;
mod fixtures;
mod malformed;
mod rrd;
