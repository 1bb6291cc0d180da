//! Reading a `.rrd` back with rerun's own decoder (`re_log_encoding`): which entities it holds,
//! how many rows each, and how many instances of each component. Used by the tests and by
//! `egi view --list`.

use std::collections::BTreeMap;
use std::io::BufReader;
use std::path::Path;

use rerun::external::arrow::array::{Array as _, ListArray};
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};

use crate::VizError;

/// What one entity holds.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EntityStats {
    /// Rows (one per logged time point; 1 for each static log call).
    pub rows: usize,
    pub static_rows: usize,
    /// Component (e.g. `Points3D:positions`) → instances over all rows.
    pub instances: BTreeMap<String, usize>,
    /// Components that are lists of lists (strips, line strings) → vertices over all rows.
    pub vertices: BTreeMap<String, usize>,
    /// Timelines the entity's temporal rows are on.
    pub timelines: Vec<String>,
}

/// The decoded contents of a recording.
#[derive(Clone, Debug, Default)]
pub struct RrdContents {
    /// Entities of the recording store, by path (without the leading `/`).
    pub entities: BTreeMap<String, EntityStats>,
    /// Messages of the blueprint store (the layout).
    pub blueprint_messages: usize,
    pub recording_messages: usize,
}

impl RrdContents {
    pub fn rows(&self, entity: &str) -> usize {
        self.entities.get(entity).map_or(0, |e| e.rows)
    }
    pub fn vertices(&self, entity: &str, component: &str) -> usize {
        self.entities.get(entity).and_then(|e| e.vertices.get(component)).copied().unwrap_or(0)
    }
    pub fn instances(&self, entity: &str, component: &str) -> usize {
        self.entities.get(entity).and_then(|e| e.instances.get(component)).copied().unwrap_or(0)
    }
}

/// Decode `path` completely; any decoding error names the file and the message index.
pub fn read_rrd(path: &Path) -> Result<RrdContents, VizError> {
    let err = |m: String| VizError::Read { path: path.to_path_buf(), message: m };
    let file = std::fs::File::open(path).map_err(|e| err(e.to_string()))?;
    let len = file.metadata().map_err(|e| err(e.to_string()))?.len();
    let mut out = RrdContents::default();
    let mut it = DecoderApp::decode_lazy(BufReader::new(file));
    let mut i = 0usize;
    while let Some(msg) = it.next() {
        i += 1;
        let msg = msg.map_err(|e| err(format!("message {i}, byte {}: {e}", it.num_bytes_processed())))?;
        let LogMsg::ArrowMsg(store, arrow) = &msg else { continue };
        if store.kind() == rerun::StoreKind::Blueprint {
            out.blueprint_messages += 1;
            continue;
        }
        out.recording_messages += 1;
        let chunk = Chunk::from_arrow_msg(arrow).map_err(|e| err(format!("message {i}: {e}")))?;
        let name = chunk.entity_path().to_string();
        let name = name.trim_start_matches('/').to_string();
        let e = out.entities.entry(name).or_default();
        e.rows += chunk.num_rows();
        if chunk.is_static() {
            e.static_rows += chunk.num_rows();
        }
        for t in chunk.timelines().keys() {
            let t = t.to_string();
            if !e.timelines.contains(&t) {
                e.timelines.push(t);
            }
        }
        for col in chunk.components().0.values() {
            let name = col.descriptor.component.to_string();
            let values = col.list_array.values();
            *e.instances.entry(name.clone()).or_default() += values.len();
            // strips and line strings are lists of lists: count their vertices too
            if let Some(inner) = values.as_any().downcast_ref::<ListArray>() {
                *e.vertices.entry(name).or_default() += inner.values().len();
            }
        }
    }
    // the decoder stops quietly at a cut-off frame: a file it did not consume is truncated
    let done = it.num_bytes_processed();
    if done < len {
        return Err(err(format!("truncated or trailing data: decoded {i} messages up to byte {done} of {len}")));
    }
    Ok(out)
}
