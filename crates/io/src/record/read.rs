//! Reading a recording back with Rerun's decoder: the chunks, what entities
//! and timelines they hold, and the values of a few archetypes. A recording
//! is read only if its content digest matches its bytes ([`super::digest`]).

use rerun::external::arrow::array::Array as _;
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};
use std::collections::BTreeMap;
use std::path::Path;

/// Why a file cannot be read as a recording.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file cannot be opened.
    #[error("{file}: cannot read: {message}")]
    Io {
        /// The file.
        file: String,
        /// The I/O error.
        message: String,
    },
    /// Not a Rerun recording, or cut short.
    #[error("{file}: not a complete Rerun recording ({message})")]
    Decode {
        /// The file.
        file: String,
        /// The decoder's message.
        message: String,
    },
    /// Decodes, but its bytes are not the ones written: cut or altered.
    #[error("{file}: damaged recording, refused: {message}")]
    Damaged {
        /// The file.
        file: String,
        /// What the check found.
        message: String,
    },
    /// A recording, but not one this program wrote.
    #[error("{file}: {message}")]
    Content {
        /// The file.
        file: String,
        /// What is missing.
        message: String,
    },
}

/// A decoded recording.
pub struct Recording {
    /// The file.
    pub file: String,
    /// Its recording id.
    pub recording_id: Option<String>,
    /// Every chunk, in file order.
    pub chunks: Vec<Chunk>,
    /// The chunks of the viewer layout sent with it (a blueprint store).
    pub blueprint: Vec<Chunk>,
}

impl Recording {
    /// The entity paths of the layout (`viewport`, `view/<id>`, ...).
    pub fn blueprint_entities(&self) -> Vec<String> {
        let mut out: Vec<String> = self.blueprint.iter().map(entity_of).collect();
        out.sort();
        out.dedup();
        out
    }
}

/// Decodes every chunk of `path`.
pub fn read(path: &Path) -> Result<Recording, ReadError> {
    let file = path.display().to_string();
    let f = std::fs::File::open(path).map_err(|e| ReadError::Io {
        file: file.clone(),
        message: e.to_string(),
    })?;
    let decode = |e: &dyn std::fmt::Display| ReadError::Decode {
        file: file.clone(),
        message: e.to_string(),
    };
    // Checked before Rerun's decoder sees it: some damage makes that panic.
    let digest = super::digest::check(path).map_err(|d| match d {
        super::digest::Damage::NotRrd(message) => ReadError::Decode {
            file: file.clone(),
            message,
        },
        super::digest::Damage::Damaged(message) => ReadError::Damaged {
            file: file.clone(),
            message,
        },
    })?;
    let reader = std::io::BufReader::new(f);
    let mut messages = DecoderApp::decode_eager(reader).map_err(|e| decode(&e))?;
    let mut chunks = Vec::new();
    let mut blueprint = Vec::new();
    let mut recording_id = None;
    let mut any = false;
    for msg in messages.by_ref() {
        let msg = msg.map_err(|e| decode(&e))?;
        any = true;
        if let LogMsg::ArrowMsg(store, arrow) = &msg {
            let chunk = Chunk::from_arrow_msg(arrow).map_err(|e| decode(&e))?;
            // The viewer layout is a store of its own, not content.
            if store.kind() == rerun::StoreKind::Blueprint {
                blueprint.push(chunk);
                continue;
            }
            recording_id.get_or_insert_with(|| store.recording_id().to_string());
            chunks.push(chunk);
        }
    }
    if !any {
        return Err(ReadError::Decode {
            file,
            message: "no messages".into(),
        });
    }
    // A complete file ends with a footer; a cut one stops between messages.
    let complete = messages.rrd_manifests().is_ok_and(|m| !m.is_empty());
    if !complete {
        return Err(ReadError::Decode {
            file,
            message: format!(
                "truncated: {} chunks decoded but no end-of-stream footer",
                chunks.len()
            ),
        });
    }
    let mut rec = Recording {
        file,
        recording_id,
        chunks,
        blueprint,
    };
    if rec.document(super::digest::DIGEST_ENTITY).as_deref() != Some(digest.as_str()) {
        return Err(ReadError::Damaged {
            file: rec.file,
            message: "altered: the decoded digest is not the one in its last message".into(),
        });
    }
    rec.chunks.retain(|c| !entity_of(c).starts_with(PROPERTIES));
    Ok(rec)
}

/// Where Rerun keeps recording properties (the digest): not content.
const PROPERTIES: &str = "__properties";

/// A chunk's entity path as this crate writes it: without the leading `/`.
fn entity_of(c: &Chunk) -> String {
    c.entity_path()
        .to_string()
        .trim_start_matches('/')
        .to_string()
}

/// One line strip's points, mm.
pub type Strip = Vec<[f32; 3]>;

/// Rows per entity, static and temporal.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct EntityRows {
    /// Static rows.
    pub static_rows: usize,
    /// Rows on a timeline.
    pub temporal_rows: usize,
}

impl Recording {
    /// Row counts by entity path.
    pub fn entities(&self) -> BTreeMap<String, EntityRows> {
        let mut out: BTreeMap<String, EntityRows> = BTreeMap::new();
        for c in &self.chunks {
            let e = out.entry(entity_of(c)).or_default();
            if c.is_static() {
                e.static_rows += c.num_rows();
            } else {
                e.temporal_rows += c.num_rows();
            }
        }
        out
    }

    /// Each timeline's smallest and largest value (nanoseconds for
    /// `sim_time`, the sequence number otherwise).
    pub fn timelines(&self) -> BTreeMap<String, (i64, i64)> {
        let mut out: BTreeMap<String, (i64, i64)> = BTreeMap::new();
        for c in &self.chunks {
            for (name, col) in c.timelines() {
                let r = col.time_range();
                let (lo, hi) = (r.min().as_i64(), r.max().as_i64());
                let e = out.entry(name.to_string()).or_insert((lo, hi));
                e.0 = e.0.min(lo);
                e.1 = e.1.max(hi);
            }
        }
        out
    }

    fn chunks_of<'a>(&'a self, entity: &'a str) -> impl Iterator<Item = &'a Chunk> + 'a {
        self.chunks.iter().filter(move |c| entity_of(c) == entity)
    }

    /// The positions of every `Points3D` row at `entity`, with the row's
    /// `sim_time` in seconds (none for static rows), in time order.
    pub fn points(&self, entity: &str) -> Vec<(Option<f64>, Vec<[f32; 3]>)> {
        let component = rerun::Points3D::descriptor_positions().component;
        self.rows::<rerun::components::Position3D>(entity, component)
            .into_iter()
            .map(|(t, v)| (t, v.iter().map(|p| p.0.0).collect()))
            .collect()
    }

    /// The entities with a chunk whose `timeline` is not in time order
    /// (what `rerun rrd stats` calls an unsorted timeline).
    pub fn unsorted(&self, timeline: &'static str) -> Vec<String> {
        let name = rerun::TimelineName::from_static_str(timeline);
        let mut out: Vec<String> = self
            .chunks
            .iter()
            .filter(|c| c.timelines().get(&name).is_some_and(|t| !t.is_sorted()))
            .map(entity_of)
            .collect();
        out.dedup();
        out
    }

    /// The colours (RGBA) logged at `entity` by any of the shapes the twin
    /// draws (points, boxes, cylinders, capsules, ellipsoids), last row first.
    pub fn colours(&self, entity: &str) -> Vec<[u8; 4]> {
        let components = [
            rerun::Points3D::descriptor_colors().component,
            rerun::Boxes3D::descriptor_colors().component,
            rerun::Cylinders3D::descriptor_colors().component,
            rerun::Capsules3D::descriptor_colors().component,
            rerun::Ellipsoids3D::descriptor_colors().component,
        ];
        let mut out = Vec::new();
        for component in components {
            for (_, v) in self.rows::<rerun::components::Color>(entity, component) {
                out.extend(v.iter().map(|c| c.to_array()));
            }
        }
        out.reverse();
        out
    }

    /// The strips of every `LineStrips3D` row at `entity`.
    pub fn strips(&self, entity: &str) -> Vec<(Option<f64>, Vec<Strip>)> {
        let component = rerun::LineStrips3D::descriptor_strips().component;
        self.rows::<rerun::components::LineStrip3D>(entity, component)
            .into_iter()
            .map(|(t, v)| {
                (
                    t,
                    v.iter()
                        .map(|s| s.0.iter().map(|p| p.0).collect())
                        .collect(),
                )
            })
            .collect()
    }

    /// Every `Scalars` value at `entity`, with its `sim_time`, in time order.
    pub fn scalars(&self, entity: &str) -> Vec<(Option<f64>, f64)> {
        self.scalar_series(entity, 0)
    }

    /// Series `k` of the `Scalars` at `entity` (an entity may log several
    /// series per row), with its `sim_time`.
    pub fn scalar_series(&self, entity: &str, k: usize) -> Vec<(Option<f64>, f64)> {
        let component = rerun::Scalars::descriptor_scalars().component;
        self.rows::<rerun::components::Scalar>(entity, component)
            .into_iter()
            .filter_map(|(t, v)| v.get(k).map(|s| (t, s.0.0)))
            .collect()
    }

    /// Every `Transform3D` translation at `entity` (mm), with its `sim_time`.
    pub fn translations(&self, entity: &str) -> Vec<(Option<f64>, [f32; 3])> {
        let component = rerun::Transform3D::descriptor_translation().component;
        self.rows::<rerun::components::Translation3D>(entity, component)
            .into_iter()
            .filter_map(|(t, v)| v.first().map(|s| (t, s.0.0)))
            .collect()
    }

    /// Every `Transform3D` rotation at `entity` as a quaternion `[x, y, z, w]`,
    /// with its `sim_time`.
    pub fn rotations(&self, entity: &str) -> Vec<(Option<f64>, [f32; 4])> {
        let component = rerun::Transform3D::descriptor_quaternion().component;
        self.rows::<rerun::components::RotationQuat>(entity, component)
            .into_iter()
            .filter_map(|(t, v)| v.first().map(|q| (t, q.0.0)))
            .collect()
    }

    /// The text of the (last) static `TextDocument` at `entity`.
    pub fn document(&self, entity: &str) -> Option<String> {
        let component = rerun::TextDocument::descriptor_text().component;
        self.rows::<rerun::components::Text>(entity, component)
            .into_iter()
            .filter_map(|(_, v)| v.first().map(|t| t.as_str().to_string()))
            .next_back()
    }

    /// The run the recording names in its provenance
    /// ([`super::PROVENANCE`]'s `run_id`), if it names one.
    pub fn run_id(&self) -> Option<String> {
        let text = self.document(super::PROVENANCE)?;
        let v: serde_json::Value = serde_json::from_str(&text).ok()?;
        v["run_id"].as_str().map(str::to_string)
    }

    /// Every `TextLog` line at `entity`, with its `sim_time`.
    pub fn text_log(&self, entity: &str) -> Vec<(Option<f64>, String)> {
        self.text_log_on(entity, "sim_time")
    }

    fn rows<C: rerun::Component + Clone>(
        &self,
        entity: &str,
        component: rerun::ComponentIdentifier,
    ) -> Vec<(Option<f64>, Vec<C>)> {
        self.rows_on(entity, component, "sim_time")
    }

    /// [`Recording::text_log`] with the times of `timeline` (a duration), s.
    pub fn text_log_on(&self, entity: &str, timeline: &'static str) -> Vec<(Option<f64>, String)> {
        let component = rerun::TextLog::descriptor_text().component;
        self.rows_on::<rerun::components::Text>(entity, component, timeline)
            .into_iter()
            .filter_map(|(t, v)| v.first().map(|s| (t, s.as_str().to_string())))
            .collect()
    }

    fn rows_on<C: rerun::Component + Clone>(
        &self,
        entity: &str,
        component: rerun::ComponentIdentifier,
        timeline: &'static str,
    ) -> Vec<(Option<f64>, Vec<C>)> {
        let timeline = rerun::TimelineName::from_static_str(timeline);
        let mut out = Vec::new();
        for c in self.chunks_of(entity) {
            if !c.components().contains_component(component) {
                continue;
            }
            let times: Vec<Option<f64>> = if c.is_static() {
                vec![None; c.num_rows()]
            } else {
                match c.timelines().get(&timeline) {
                    Some(col) => col
                        .times_raw()
                        .iter()
                        .map(|t| Some(*t as f64 * 1e-9))
                        .collect(),
                    None => vec![None; c.num_rows()],
                }
            };
            let values: Vec<Vec<C>> = c
                .iter_component::<C>(component)
                .map(|s| s.to_vec())
                .collect();
            // Rows without this component yield no batch: pair by the component's own indices.
            let indices: Vec<usize> = (0..c.num_rows())
                .filter(|i| {
                    c.components()
                        .0
                        .get(&component)
                        .is_some_and(|col| col.list_array.is_valid(*i))
                })
                .collect();
            for (i, v) in indices.into_iter().zip(values) {
                out.push((times[i], v));
            }
        }
        out.sort_by(|a, b| a.0.unwrap_or(-1.0).total_cmp(&b.0.unwrap_or(-1.0)));
        out
    }

    /// The recording's content as sorted lines, one per entity, row and
    /// component (time points and values, no row ids): equal for two runs
    /// that logged the same data, whatever the chunking.
    pub fn canonical_content(&self) -> Vec<String> {
        let mut out = Vec::new();
        for c in &self.chunks {
            let entity = entity_of(c);
            let mut timelines: Vec<(String, Vec<i64>)> = c
                .timelines()
                .iter()
                .map(|(n, col)| (n.to_string(), col.times_raw().to_vec()))
                .collect();
            timelines.sort();
            for (id, col) in c.components().0.iter() {
                for row in 0..c.num_rows() {
                    if !col.list_array.is_valid(row) {
                        continue;
                    }
                    let time: Vec<String> = timelines
                        .iter()
                        .map(|(n, t)| format!("{n}={}", t[row]))
                        .collect();
                    out.push(format!(
                        "{entity} [{}] {id} {:?}",
                        time.join(","),
                        col.list_array.value(row)
                    ));
                }
            }
        }
        out.sort();
        out
    }
}

/// The recorded target and landed tip of entry `index` (0-based), robot frame, mm.
pub fn target_and_landing(
    recording: &Recording,
    index: usize,
) -> (Option<[f32; 3]>, Option<[f32; 3]>) {
    let path = super::scene::target_path(index);
    let first =
        |rows: Vec<(Option<f64>, Vec<[f32; 3]>)>| rows.last().and_then(|(_, p)| p.first().copied());
    (
        first(recording.points(&path)),
        first(recording.points(&format!("{path}/landed"))),
    )
}
