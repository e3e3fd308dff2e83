//! Integration tests of the HTML reports: page structure snapshots, drawn plots, escaping,
//! degenerate inputs, and size budgets.

mod common;
mod degenerate;
mod escaping;
mod markdown;
mod plots;
mod samples;
mod size;
mod structure;
