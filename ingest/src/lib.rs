//! Readers for motion-capture exports of worm-robot trials.
//!
//! Every reader produces the same canonical [`Tracks`] table (see docs/formats/ for the
//! WINanalyze CSV dialect it accepts), calibrated to metres with +x the direction of travel.
//!
//! * [`read_winanalyze`] parses a WINanalyze CSV export into its raw table (file units);
//!   [`write_winanalyze`] writes one in any dialect variant.
//! * [`load_trial`] reads an export plus its `trial.toml` sidecar and returns calibrated
//!   [`Tracks`] in a [`LoadedTrial`].
//! * [`deeplabcut`] reads DeepLabCut CSV files (pose estimates with likelihoods, labelled
//!   data), recognised from their content by [`read_winanalyze`].
//! * [`sleap`] reads SLEAP analysis CSV files, [`osp_tracker`] Open Source Physics Tracker
//!   data exports, [`kinovea`] Kinovea trajectory CSVs and [`dltdv`] DLTdv8 xypts files,
//!   likewise; [`hdf5_pose`] DeepLabCut `.h5` and SLEAP `.analysis.h5` files (pure Rust).
//! * [`mcap_io`] reads MCAP marker recordings (three schemas) and writes
//!   `peristalsis.MarkerFrame` files.
//! * [`inspect`] summarizes an export for `peristalsis inspect`.
//! * [`video`] finds markers in video frames (detection so far; linking and frame reading
//!   follow).

mod decimal;
pub mod deeplabcut;
pub mod dltdv;
pub mod encoding;
pub mod error;
pub mod gait_meta;
pub mod hdf5_pose;
pub mod inspect;
pub mod kinovea;
pub mod load;
pub mod mcap_io;
pub mod meta;
pub mod names;
pub mod osp_tracker;
pub mod pickle0;
pub mod screen;
pub mod sleap;
mod tracker_text;
pub mod tracks;
pub mod video;
pub mod winanalyze;

pub use encoding::TextEncoding;
pub use error::IngestError;
pub use gait_meta::GaitMeta;
pub use inspect::{FrameRateSource, InspectReport, MarkerReport, inspect};
pub use load::{
    LoadOptions, LoadedTrial, Progress, SourceFormat, TrialSignals, load_mcap, load_trial,
    load_trial_with, read_sidecar, resolve_meta, trial_from_export,
};
pub use mcap_io::{
    McapCompression, McapExport, McapInfo, McapWriteOptions, read_mcap_file, write_mcap_file,
};
pub use meta::{AxisSign, Calibration, DEFAULT_MIN_CONFIDENCE, RobotMeta, TrialMeta};
pub use tracks::{Tracks, read_tracks_parquet};
pub use winanalyze::{
    Dialect, ExtraColumn, ExtraKind, GapToken, LineEnding, Metadata, NameStyle, PointTrack,
    Separator, TextFormat, TimeColumn, TimeUnit, Unit, UnitStyle, WinAnalyzeExport, WriteOptions,
    read_winanalyze, read_winanalyze_file, write_winanalyze, write_winanalyze_to,
};
