//! Rerun recordings: the only module that knows Rerun. It takes plain data
//! (poses, points, scalars, events) and writes one `.rrd` per run, completely
//! or not at all: the stream goes to `FILE.rrd.partial`, renamed to the final
//! name only when the run finished and the stream was flushed. Its last
//! message is a content digest of everything before it, which every read
//! checks before decoding ([`digest`]): a cut or altered file is refused.
//!
//! Everything is in millimetres, in the MRI frame at the root (`world`); the
//! robot hangs below it at `world/robot` through the ground-truth
//! `mri_from_robot`, and its links below that mirror the URDF link tree
//! (`world/robot/base_link/carriage/end_effector/needle/needle_tip`).

pub mod calibration;
pub mod campaign;
pub mod digest;
pub mod layout;
mod provenance;
mod read;
mod scene;
mod series;
pub mod session;
mod sim;

pub use provenance::{PROVENANCE, PlanEntry, RESULTS, SimProvenance, SimResults, SimSettings};
pub use read::{EntityRows, ReadError, Recording, Strip, read, target_and_landing};
pub use scene::{BELIEVED_GLAND, BELIEVED_TARGETS, link_poses, outcome_colour, target_path};
pub use series::Series;
pub use sim::{
    EVENTS, JOINT_SERIES, Live, PLOT_ACHIEVED, PLOT_COMMANDED, PLOT_TIP_ERROR, PLOT_TISSUE,
    SimRecorder, TIP, TISSUE_SERIES,
};

pub use layout::Layout;

use crate::frames::Transform;
use nalgebra::{Isometry3, Point3};
use rerun::RecordingStream;
use std::path::{Path, PathBuf};

/// The Rerun application id of every recording.
pub(crate) const APPLICATION_ID: &str = "needle-twin";

/// The root of the 3D scene: the MRI frame.
pub(crate) const WORLD: &str = "world";
/// The robot's base, below the world through `mri_from_robot`.
pub(crate) const ROBOT: &str = "world/robot";

/// Why a recording cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file cannot be created or renamed.
    #[error("{file}: cannot write the recording: {message}")]
    Io {
        /// The file.
        file: String,
        /// What failed.
        message: String,
    },
    /// Rerun refused to log or flush.
    #[error("{file}: Rerun: {message}")]
    Rerun {
        /// The file.
        file: String,
        /// Rerun's message.
        message: String,
    },
}

/// An open recording.
pub struct Recorder {
    rec: Option<RecordingStream>,
    partial: PathBuf,
    path: PathBuf,
    first_error: Option<String>,
}

/// A stable 64-bit FNV-1a hash, so that recording ids do not change with
/// the Rust release (std's hasher may).
pub(crate) fn fnv1a(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for part in parts {
        for b in part.iter().chain(&[0xff]) {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// The recording id of a run: the command and a hash of everything that
/// determines it (scenario, URDF, arguments, seed), so a rerun gives the same id.
pub fn recording_id(command: &str, inputs: &[&[u8]]) -> String {
    format!("needle-twin-{command}-{:016x}", fnv1a(inputs))
}

/// `[x, y, z]` in mm as f32, from metres.
pub fn mm3(p: &Point3<f64>) -> [f32; 3] {
    [(p.x * 1e3) as f32, (p.y * 1e3) as f32, (p.z * 1e3) as f32]
}

/// A rigid transform (metres) as a Rerun `Transform3D` in millimetres.
pub(crate) fn transform_mm(iso: &Isometry3<f64>) -> rerun::Transform3D {
    let t = iso.translation.vector * 1e3;
    let q = iso.rotation;
    rerun::Transform3D::from_translation_rotation(
        [t.x as f32, t.y as f32, t.z as f32],
        rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
    )
}

impl Recorder {
    /// Opens `path` for a recording with id `recording_id`; the data goes to
    /// a partial file beside `path` until [`Recorder::finish`].
    pub fn create(path: &Path, recording_id: &str) -> Result<Self, RecordError> {
        let file = path.display().to_string();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| RecordError::Io {
                file: file.clone(),
                message: format!("cannot create {}: {e}", dir.display()),
            })?;
        }
        let partial = crate::files::partial_path(path);
        let rec = rerun::RecordingStreamBuilder::new(APPLICATION_ID)
            .recording_id(recording_id)
            .send_properties(false)
            .save(&partial)
            .map_err(|e| RecordError::Rerun {
                file: file.clone(),
                message: e.to_string(),
            })?;
        // Wall-clock timelines would make two identical runs differ.
        rec.set_log_time_enabled(false);
        rec.set_log_tick_enabled(false);
        Ok(Self {
            rec: Some(rec),
            partial,
            path: path.to_path_buf(),
            first_error: None,
        })
    }

    /// Sends the viewer layout of `layout` with the recording (see
    /// [`layout`]), its camera on `focus` (MRI frame, m: the gland).
    pub fn layout(&mut self, layout: Layout, recording_id: &str, focus: Option<Point3<f64>>) {
        let msgs = match layout.messages(recording_id, focus.as_ref().map(mm3)) {
            Ok(m) => m,
            Err(e) => {
                self.first_error.get_or_insert(e);
                return;
            }
        };
        let Some(rerun::log::LogMsg::SetStoreInfo(info)) = msgs.first() else {
            self.first_error
                .get_or_insert_with(|| "the layout has no store".into());
            return;
        };
        let cmd = rerun::external::re_log_types::BlueprintActivationCommand {
            blueprint_id: info.info.store_id.clone(),
            make_active: true,
            make_default: true,
        };
        if let Some(rec) = self.stream() {
            rec.send_blueprint(msgs, cmd);
        }
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn stream(&self) -> Option<&RecordingStream> {
        self.rec.as_ref()
    }

    fn note(&mut self, r: Result<(), rerun::RecordingStreamError>) {
        if let Err(e) = r
            && self.first_error.is_none()
        {
            self.first_error = Some(e.to_string());
        }
    }

    /// Logs `data` at `entity` at the current time.
    pub fn log<A: rerun::AsComponents + ?Sized>(&mut self, entity: &str, data: &A) {
        if let Some(rec) = self.stream() {
            let r = rec.log(entity, data);
            self.note(r);
        }
    }

    /// Logs `data` at `entity` as static (timeless) data.
    pub fn log_static<A: rerun::AsComponents + ?Sized>(&mut self, entity: &str, data: &A) {
        if let Some(rec) = self.stream() {
            let r = rec.log_static(entity, data);
            self.note(r);
        }
    }

    /// Logs whole columns at `entity`: one row per time in `indexes`.
    pub fn send_columns(
        &mut self,
        entity: &str,
        indexes: Vec<rerun::log::TimeColumn>,
        columns: impl IntoIterator<Item = rerun::SerializedComponentColumn>,
    ) {
        if let Some(rec) = self.stream() {
            let r = rec.send_columns(entity, indexes, columns);
            self.note(r);
        }
    }

    /// Waits until everything logged so far is written to the file. Rerun's
    /// stream queues without bound: a campaign of 2,000 recorded targets
    /// held 1.2 GB when only the end flushed.
    pub fn flush(&mut self) {
        if let Some(rec) = self.stream() {
            let r = rec.flush_blocking().map_err(|e| e.to_string());
            if let Err(e) = r
                && self.first_error.is_none()
            {
                self.first_error = Some(e);
            }
        }
    }

    /// Notes a failure to serialise data for the recording.
    pub fn note_serialization(&mut self, e: rerun::SerializationError) {
        if self.first_error.is_none() {
            self.first_error = Some(e.to_string());
        }
    }

    /// Sets the `sim_time` timeline, seconds.
    pub fn set_sim_time(&self, seconds: f64) {
        if let Some(rec) = self.stream() {
            rec.set_duration_secs("sim_time", seconds);
        }
    }

    /// Sets the `wall_time` timeline (a `serve` session's wall clock), seconds.
    pub fn set_wall_time(&self, seconds: f64) {
        if let Some(rec) = self.stream() {
            rec.set_duration_secs("wall_time", seconds);
        }
    }

    /// Sets a sequence timeline (`target`, `trial`, `session`).
    pub fn set_sequence(&self, timeline: &'static str, value: i64) {
        if let Some(rec) = self.stream() {
            rec.set_time_sequence(timeline, value);
        }
    }

    /// Logs a static text document (JSON, TOML or plain text) at `entity`.
    pub fn document(&mut self, entity: &str, text: &str, media_type: &str) {
        let doc = rerun::TextDocument::new(text).with_media_type(media_type);
        self.log_static(entity, &doc);
    }

    /// The static transform of the robot in the scanner.
    pub fn robot_in_world(&mut self, mri_from_robot: &Transform) {
        self.log_static(WORLD, &rerun::ViewCoordinates::RIGHT_HAND_Z_UP());
        self.log_static(ROBOT, &transform_mm(&mri_from_robot.iso));
    }

    /// Flushes the stream and moves the file to its final name.
    pub fn finish(self) -> Result<PathBuf, RecordError> {
        let staged = self.finish_staged()?;
        let file = staged.path().display().to_string();
        staged.commit().map_err(|e| RecordError::Io {
            file,
            message: e.to_string(),
        })
    }

    /// Flushes the stream; the complete file waits under its partial name
    /// to be renamed with the other outputs of its run.
    pub fn finish_staged(mut self) -> Result<crate::files::Staged, RecordError> {
        let file = self.path.display().to_string();
        if let Some(e) = self.first_error.take() {
            // Drop removes the partial file.
            return Err(RecordError::Rerun { file, message: e });
        }
        if let Some(rec) = self.rec.take() {
            // Everything so far on disk, then its digest, then Rerun's footer.
            let flushed = rec
                .flush_blocking()
                .map_err(|e| e.to_string())
                .and_then(|()| digest::stamp(&self.partial).map_err(|e| e.to_string()))
                .and_then(|d| {
                    rec.send_property(digest::DIGEST, &rerun::TextDocument::new(d))
                        .map_err(|e| e.to_string())
                })
                .and_then(|()| rec.flush_blocking().map_err(|e| e.to_string()));
            rec.disconnect();
            drop(rec);
            if let Err(e) = flushed {
                crate::files::discard_partial(&self.partial);
                return Err(RecordError::Rerun { file, message: e });
            }
        }
        Ok(crate::files::Staged::new(
            self.partial.clone(),
            self.path.clone(),
        ))
    }
}

impl Drop for Recorder {
    /// A recording that was not finished leaves no file behind.
    fn drop(&mut self) {
        if let Some(rec) = self.rec.take() {
            rec.disconnect();
            drop(rec);
            crate::files::discard_partial(&self.partial);
        }
    }
}
