//! Stage 1, ingest: a trial's export, recording or video read into the canonical marker
//! table with its sidecar ([`peristalsis_ingest::load_trial_with`]), with a progress bar
//! while a video is tracked. `analyze`, `track` and `simulate`'s analysis start here.

use std::io::IsTerminal as _;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use peristalsis_ingest::LoadedTrial;

/// [`peristalsis_ingest::load_trial_with`] with the tracking progress bar: `analyze` and
/// `track` load this way (for a marker export the bar never shows).
pub fn load_with_progress(
    export: &std::path::Path,
    meta: Option<&std::path::Path>,
    salvage: bool,
) -> Result<LoadedTrial, peristalsis_ingest::IngestError> {
    let bar = frames_bar();
    let progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let trial = peristalsis_ingest::load_trial_with(
        export,
        meta,
        &peristalsis_ingest::LoadOptions {
            salvage,
            progress: Some(&progress),
        },
    );
    bar.finish_and_clear();
    trial
}

/// The progress bar of tracking a video (frames detected), on stderr; hidden when stderr is
/// not a terminal and until the first frame is done (marker exports never show it).
fn frames_bar() -> ProgressBar {
    let bar = ProgressBar::hidden();
    if std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::stderr());
    }
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} frames tracked [{elapsed_precise}, {per_sec}, ETA {eta}]",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}
