//! Marker tracks from trial video (issue 16), in small named steps as trackpy has them:
//! [`detect`] finds the markers of one frame (background, band-pass, local maxima,
//! sub-pixel centroid, gates); [`link`] joins the detections of successive frames into one
//! track per marker (constant-velocity prediction, Hungarian assignment, the order along
//! the body kept); [`render`] draws synthetic frames with known centres, the ground truth
//! both are tested against; [`frames`] reads video files (ffmpeg) and frames folders;
//! [`track`] runs the steps over a whole trial.

pub mod detect;
pub mod frames;
pub mod link;
pub mod render;
pub mod track;

pub use detect::{DetectParams, Detection, GreyFrame, Polarity, background, bandpass, detect};
pub use frames::{FrameSource, VideoKind, is_video_input};
pub use link::{LinkError, LinkParams, LinkedTrack, assign, link};
pub use render::{RenderParams, Renderer, Spot, render_frame};
pub use track::{
    FrameTimes, StillFrame, VideoTracking, track_video, track_video_with, tracked_export,
};
