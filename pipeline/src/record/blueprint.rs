//! The default layouts (blueprints) of the recordings: what the viewer shows first.

use crate::record::APPLICATION_ID;
use crate::record::ENTITY_BODY;
use crate::record::ENTITY_FIT;
use crate::record::ENTITY_KYMOGRAPH;
use crate::record::ENTITY_MARKERS;
use crate::record::ENTITY_METADATA;
use crate::record::ENTITY_TRACKING;
use crate::record::RecordError;
use crate::record::collecting_sink;
use crate::record::finish_stream;
use crate::record::stream_into;

use std::path::Path;
use std::sync::{Arc, Mutex, PoisonError};

use re_sdk::blueprint::components::{ViewClass, ViewFit};
use re_sdk::blueprint::{
    Blueprint, BlueprintActivation, Horizontal, Spatial2DView, Tabs, TensorView, TextDocumentView,
    TimeSeriesView, Vertical,
};
use re_sdk::external::re_log_types::BlueprintActivationCommand;
use re_sdk::log::{Chunk, LogMsg, RowId};
use re_sdk::{EntityPath, RecordingStreamBuilder, StoreId, StoreKind, TimePoint, Timeline};
use re_sdk_types::blueprint::archetypes::{TensorScalarMapping, TensorViewFit, ViewBlueprint};
use re_sdk_types::components::Colormap;

/// The default blueprint followed by its activation command, or nothing when `RERUN=off`.
///
/// The SDK builds blueprints through an internal stream that honours `RERUN=off` (and then
/// panics), so the blueprint is only attached while logging is enabled.
pub(crate) fn blueprint_messages(path: &Path, layout: Layout) -> Result<Vec<LogMsg>, RecordError> {
    if re_sdk::decide_logging_enabled(true) {
        let (mut messages, activation) = blueprint_template(path, layout)?.instantiate();
        messages.push(LogMsg::BlueprintActivationCommand(activation));
        Ok(messages)
    } else {
        tracing::warn!(
            path = %path.display(),
            "RERUN=off: writing the recording without its default blueprint"
        );
        Ok(Vec::new())
    }
}

/// The default blueprint's messages, captured once per process.
///
/// `Blueprint::send` in re_sdk 0.36.3 serializes the blueprint through an internal memory
/// stream that is never shut down (its storage keeps the stream alive: two threads leak per
/// call), so the blueprint is serialized once and replayed, under a fresh blueprint store id,
/// into every recording.
#[derive(Debug)]
pub(crate) struct BlueprintTemplate {
    /// `SetStoreInfo` and chunks of the blueprint store.
    messages: Vec<LogMsg>,
    /// Activation command sent after the blueprint.
    activation: BlueprintActivationCommand,
}

/// Which default layout a trial recording gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Layout {
    /// Body, kymograph, text and time series.
    Trial,
    /// The same below the trial video (trials tracked from video).
    WithVideo,
    /// The video and the tracking facts only (`peristalsis track`).
    VideoOnly,
}

/// One captured template per [`Layout`], in its order.
pub(crate) static BLUEPRINT_TEMPLATE: Mutex<[Option<Arc<BlueprintTemplate>>; 3]> =
    Mutex::new([None, None, None]);

pub(crate) fn blueprint_template(
    path: &Path,
    layout: Layout,
) -> Result<Arc<BlueprintTemplate>, RecordError> {
    let mut cached = BLUEPRINT_TEMPLATE
        .lock()
        .unwrap_or_else(PoisonError::into_inner);
    let slot = &mut cached[layout as usize];
    if let Some(template) = slot.as_ref() {
        return Ok(Arc::clone(template));
    }
    let template = Arc::new(BlueprintTemplate::capture(path, layout)?);
    *slot = Some(Arc::clone(&template));
    Ok(template)
}

impl BlueprintTemplate {
    fn capture(path: &Path, layout: Layout) -> Result<Self, RecordError> {
        let (sink, collected) = collecting_sink();
        let capture = stream_into(
            path,
            RecordingStreamBuilder::new(APPLICATION_ID).send_properties(false),
            sink,
        )?;
        // Default (not active) blueprint: a layout the user changed is kept; "reset blueprint"
        // in the viewer brings this one back.
        let activation = BlueprintActivation {
            make_active: false,
            make_default: true,
        };
        default_blueprint(layout)
            .send(&capture, activation)
            .map_err(|err| RecordError::sdk(path, err))?;
        let mut messages = Vec::new();
        let mut activation = None;
        finish_stream(path, capture)?;
        let captured =
            std::mem::take(&mut *collected.lock().unwrap_or_else(PoisonError::into_inner));
        for msg in captured {
            match msg {
                LogMsg::BlueprintActivationCommand(cmd) => activation = Some(cmd),
                // The SDK's internal stream announces the blueprint store twice; once is enough.
                LogMsg::SetStoreInfo(_)
                    if messages
                        .iter()
                        .any(|m: &LogMsg| matches!(m, LogMsg::SetStoreInfo(_))) => {}
                msg if msg.store_id().kind() == StoreKind::Blueprint => messages.push(msg),
                _ => {} // The capturing recording's own `SetStoreInfo`.
            }
        }
        let properties =
            kymograph_view_properties(&messages).map_err(|message| RecordError::Blueprint {
                path: path.to_owned(),
                message,
            })?;
        messages.extend(properties);
        match activation {
            Some(activation) if !messages.is_empty() => Ok(Self {
                messages,
                activation,
            }),
            _ => Err(RecordError::Blueprint {
                path: path.to_owned(),
                message: "the SDK produced no blueprint messages".to_owned(),
            }),
        }
    }

    /// The blueprint messages and activation command under a fresh blueprint store id.
    fn instantiate(&self) -> (Vec<LogMsg>, BlueprintActivationCommand) {
        let id = StoreId::random(StoreKind::Blueprint, APPLICATION_ID);
        let messages = self
            .messages
            .iter()
            .map(|msg| match msg {
                LogMsg::SetStoreInfo(info) => {
                    let mut info = info.clone();
                    info.info.store_id = id.clone();
                    LogMsg::SetStoreInfo(info)
                }
                LogMsg::ArrowMsg(_, arrow_msg) => LogMsg::ArrowMsg(id.clone(), arrow_msg.clone()),
                LogMsg::BlueprintActivationCommand(cmd) => {
                    let mut cmd = cmd.clone();
                    cmd.blueprint_id = id.clone();
                    LogMsg::BlueprintActivationCommand(cmd)
                }
            })
            .collect();
        let mut activation = self.activation.clone();
        activation.blueprint_id = id;
        (messages, activation)
    }
}

/// Entity path of the (first) blueprint view of class `class`, e.g. `view/<uuid>`.
pub(crate) fn find_view(messages: &[LogMsg], class: &str) -> Option<EntityPath> {
    messages.iter().find_map(|msg| {
        let LogMsg::ArrowMsg(_, arrow_msg) = msg else {
            return None;
        };
        let chunk = Chunk::from_arrow_msg(arrow_msg).ok()?;
        let class_component = ViewBlueprint::descriptor_class_identifier().component;
        chunk
            .iter_component::<ViewClass>(class_component)
            .any(|classes| classes.iter().any(|c| c.0.as_str() == class))
            .then(|| chunk.entity_path().clone())
    })
}

/// View properties the Rust blueprint API of re_sdk 0.36.3 cannot set: the kymograph is
/// `segments × frames` (e.g. 11 × 6000), so it is stretched to fill the view instead of keeping
/// its aspect ratio, and coloured with the diverging, colour-blind-safe `CyanToYellow` map
/// (zero strain, and the gaps mapped to it, are dark grey).
pub(crate) fn kymograph_view_properties(messages: &[LogMsg]) -> Result<Vec<LogMsg>, String> {
    let (Some(view), Some(first)) = (find_view(messages, "Tensor"), messages.first()) else {
        return Ok(Vec::new());
    };
    let store_id = first.store_id().clone();
    // Blueprint data lives at time 0 of the `blueprint` timeline (as `Blueprint::send` logs it).
    let timepoint = TimePoint::default().with(Timeline::new_sequence("blueprint"), 0);
    let fit = TensorViewFit::new().with_scaling(ViewFit::Fill);
    let mapping = TensorScalarMapping::new().with_colormap(Colormap::CyanToYellow);
    let chunks = [
        Chunk::builder(view.join(&EntityPath::from_single_string("TensorViewFit")))
            .with_archetype(RowId::new(), timepoint.clone(), &fit)
            .build(),
        Chunk::builder(view.join(&EntityPath::from_single_string("TensorScalarMapping")))
            .with_archetype(RowId::new(), timepoint, &mapping)
            .build(),
    ];
    chunks
        .into_iter()
        .map(|chunk| {
            let arrow_msg = chunk
                .and_then(|chunk| chunk.to_arrow_msg())
                .map_err(|err| err.to_string())?;
            Ok(LogMsg::ArrowMsg(store_id.clone(), arrow_msg))
        })
        .collect()
}

/// Default layout: body view, kymograph and text on the left; time series on the right;
/// for a trial tracked from video, the video with its tracked markers above all of it.
pub(crate) fn default_blueprint(layout: Layout) -> Blueprint {
    let video_view = || Spatial2DView::new("Video with tracked markers (px)").with_origin("/video");
    if layout == Layout::VideoOnly {
        let facts = TextDocumentView::new("Tracking").with_origin(format!("/{ENTITY_TRACKING}"));
        return Blueprint::new(
            Vertical::new([video_view().into(), facts.into()]).with_row_shares([0.75, 0.25]),
        );
    }
    let body_view = Spatial2DView::new("Body (x, y in m)")
        .with_origin("/")
        .with_contents([
            format!("+ /{ENTITY_MARKERS}"),
            format!("+ /{ENTITY_BODY}"),
            // `simulate` recordings: the mesh and the feet of the whole run.
            "+ /sim/body/**".to_owned(),
            "+ /sim/feet".to_owned(),
        ]);
    let kymograph_view = TensorView::new("Strain kymograph (segment × frame)")
        .with_origin(format!("/{ENTITY_KYMOGRAPH}"));
    let text_tabs = Tabs::new([
        TextDocumentView::new("Fit")
            .with_origin(format!("/{ENTITY_FIT}"))
            .into(),
        TextDocumentView::new("Metadata")
            .with_origin(format!("/{ENTITY_METADATA}"))
            .into(),
    ]);
    let left = Vertical::new([body_view.into(), kymograph_view.into(), text_tabs.into()])
        .with_row_shares([0.45, 0.3, 0.25]);

    let right = Vertical::new([
        TimeSeriesView::new("Head position (m)")
            .with_origin("/head/position")
            .into(),
        TimeSeriesView::new("Head velocity (m/s)")
            .with_origin("/head/velocity")
            .into(),
        TimeSeriesView::new("Segment strain")
            .with_origin("/strain")
            .with_contents(["+ $origin/**".to_owned(), format!("- /{ENTITY_KYMOGRAPH}")])
            .into(),
        TimeSeriesView::new("Marker velocity (m/s)")
            .with_origin("/velocity")
            .into(),
        TimeSeriesView::new("Gait: stance per marker (head at the top)")
            .with_origin("/gait")
            .into(),
    ]);

    let trial = Horizontal::new([left.into(), right.into()]).with_column_shares([0.45, 0.55]);
    match layout {
        Layout::Trial => Blueprint::new(trial),
        Layout::WithVideo | Layout::VideoOnly => Blueprint::new(
            Vertical::new([video_view().into(), trial.into()]).with_row_shares([0.4, 0.6]),
        ),
    }
}
