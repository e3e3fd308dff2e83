//! Integration tests that run the real `peristalsis` binary.

mod analyze;
mod batch;
mod browser;
mod controller;
mod diff;
mod fixtures;
mod gait;
mod hostile;
mod intervals;
mod malformed;
mod mcap;
mod rrd;
mod simulate;
mod trackers;
mod video;
