//! Reads an `.rrd` file back into a per-entity summary (used by tests and diagnostics).

use std::collections::{BTreeMap, BTreeSet};
use std::io::BufReader;
use std::path::Path;

use re_sdk::StoreKind;
use re_sdk::external::re_log_encoding::DecoderApp;
use re_sdk::log::{Chunk, LogMsg};
use re_sdk_types::archetypes::RecordingInfo;
use re_sdk_types::components::Name;

use super::RecordError;

/// What a recording holds for one entity, summed over all of its chunks.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct EntitySummary {
    /// Rows of the entity's temporal (time-indexed) chunks, summed: one per logged frame or
    /// sample, e.g. 50 for `/markers` of a 50-frame trial.
    pub rows: usize,
    /// Rows of the entity's static chunks, summed: styling (`SeriesLines`), the y-flip
    /// `Transform3D` of `/markers` and `/body`, the kymograph, the text documents.
    pub static_rows: usize,
    /// Timelines that the entity's temporal chunks are indexed by.
    pub timelines: BTreeSet<String>,
    /// Component identifiers seen, e.g. `Points2D:positions`, `Scalars:scalars`.
    pub components: BTreeSet<String>,
}

impl EntitySummary {
    /// All rows, temporal and static.
    pub fn total_rows(&self) -> usize {
        self.rows + self.static_rows
    }
}

/// Summary of a decoded `.rrd` file.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RrdSummary {
    /// Application ids of the recording stores in the file.
    pub application_ids: BTreeSet<String>,
    /// Recording names found in the recording properties.
    pub recording_names: BTreeSet<String>,
    /// Per entity path of the recording stores (displayed with a leading slash, e.g.
    /// `/markers`, `/strain/segment_0`); reserved entities such as `/__properties` are left out.
    pub entities: BTreeMap<String, EntitySummary>,
    /// Number of chunks in blueprint stores (0 when the file carries no blueprint).
    pub blueprint_chunks: usize,
    /// Entity paths of the blueprint stores, e.g. `/viewport`, `/view/<uuid>/TensorViewFit`.
    pub blueprint_entities: BTreeSet<String>,
    /// Number of blueprint activation commands.
    pub blueprint_activations: usize,
    /// Whether the file has a blueprint and all of it (including the activation command) comes
    /// before the first chunk of recording data, so the viewer applies it before building views.
    pub blueprint_precedes_data: bool,
    /// Whether the file ends with an RRD footer (i.e. the writer finished the stream).
    pub has_footer: bool,
}

impl RrdSummary {
    /// Summary of one entity; `path` may be given with or without the leading slash.
    pub fn entity(&self, path: &str) -> Option<&EntitySummary> {
        if path.starts_with('/') {
            self.entities.get(path)
        } else {
            self.entities.get(&format!("/{path}"))
        }
    }
}

/// Decodes the `.rrd` file at `path` and summarizes it per entity.
pub fn read_rrd_summary(path: &Path) -> Result<RrdSummary, RecordError> {
    let file = std::fs::File::open(path).map_err(|source| RecordError::Io {
        path: path.to_owned(),
        source,
    })?;
    let decode_error = |message: String| RecordError::Decode {
        path: path.to_owned(),
        message,
    };

    let mut summary = RrdSummary::default();
    let mut seen_recording_chunk = false;
    let mut blueprint_after_data = false;
    let mut messages = DecoderApp::decode_lazy(BufReader::new(file));
    for msg in &mut messages {
        match msg.map_err(|err| decode_error(err.to_string()))? {
            LogMsg::SetStoreInfo(info) => {
                let store_id = &info.info.store_id;
                if store_id.kind() == StoreKind::Recording {
                    summary
                        .application_ids
                        .insert(store_id.application_id().to_string());
                }
            }
            LogMsg::ArrowMsg(store_id, arrow_msg) => {
                let chunk = Chunk::from_arrow_msg(&arrow_msg)
                    .map_err(|err| decode_error(err.to_string()))?;
                if store_id.kind() == StoreKind::Recording {
                    seen_recording_chunk = true;
                    add_recording_chunk(&mut summary, &chunk);
                } else {
                    blueprint_after_data |= seen_recording_chunk;
                    summary.blueprint_chunks += 1;
                    summary
                        .blueprint_entities
                        .insert(chunk.entity_path().to_string());
                }
            }
            LogMsg::BlueprintActivationCommand(_) => {
                blueprint_after_data |= seen_recording_chunk;
                summary.blueprint_activations += 1;
            }
        }
    }
    summary.blueprint_precedes_data =
        summary.blueprint_activations > 0 && summary.blueprint_chunks > 0 && !blueprint_after_data;
    summary.has_footer = !messages
        .rrd_manifests()
        .map_err(|err| decode_error(err.to_string()))?
        .is_empty();
    Ok(summary)
}

fn add_recording_chunk(summary: &mut RrdSummary, chunk: &Chunk) {
    let entity_path = chunk.entity_path();
    if entity_path.starts_with(&re_sdk::EntityPath::properties()) {
        let name_component = RecordingInfo::descriptor_name().component;
        for names in chunk.iter_component::<Name>(name_component) {
            for name in names.iter() {
                summary.recording_names.insert(name.as_str().to_owned());
            }
        }
    }
    if entity_path.is_reserved() {
        return;
    }
    let entry = summary.entities.entry(entity_path.to_string()).or_default();
    if chunk.is_static() {
        entry.static_rows += chunk.num_rows();
    } else {
        entry.rows += chunk.num_rows();
    }
    entry
        .timelines
        .extend(chunk.timelines().keys().map(|name| name.to_string()));
    entry.components.extend(
        chunk
            .component_descriptors()
            .map(|descriptor| descriptor.component.to_string()),
    );
}
