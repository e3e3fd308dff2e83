//! One front end per command family: its clap flags (documented where defined), the job
//! settings they give, the job, and what is printed. The jobs live in the crate's other
//! modules; nothing here computes.

pub mod analyze;
pub mod batch;
pub mod compare;
pub mod controller;
pub mod convert;
pub mod diff;
pub mod inspect;
pub mod open;
pub mod reproduce;
pub mod simulate;
pub mod synth;
pub mod track;
