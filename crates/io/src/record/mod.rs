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
pub mod export;
pub mod layout;
mod provenance;
mod read;
mod scene;
mod series;
pub mod session;
mod sim;
pub mod study;
pub mod zframe;

pub use provenance::{PROVENANCE, PlanEntry, RESULTS, SimProvenance, SimResults, SimSettings};
pub use read::{EntityRows, ReadError, Recording, Strip, read, target_and_landing};
/// Rerun's default address of a viewer to stream to (`--connect` without a URL).
pub use rerun::DEFAULT_CONNECT_URL;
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

/// An open recording: a file, a live viewer, or both.
pub struct Recorder {
    /// The file's stream, while it is open.
    rec: Option<RecordingStream>,
    /// The same messages, streamed to a running viewer ([`Viewer`]).
    live: Option<RecordingStream>,
    /// The file (partial name, final name); none when only streamed.
    file: Option<(PathBuf, PathBuf)>,
    first_error: Option<String>,
    /// What went wrong with the viewer: said once, never costs the file.
    live_error: Option<String>,
    /// The viewer's address, for messages.
    live_url: String,
}

/// A running Rerun viewer (or any gRPC proxy, `rerun --serve-grpc`) that a
/// recording streams to as it is made, beside or instead of its file. The
/// viewer receives the same messages as the file, in the same order; a
/// viewer that goes away mid-run costs the stream, never the file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Viewer {
    url: String,
}

impl Viewer {
    /// The viewer at `url` (`rerun+http://HOST:PORT/proxy`; Rerun's default,
    /// 127.0.0.1:9876, when none), refused if the URL is not a proxy
    /// address or nothing listens there.
    pub fn connect(url: Option<&str>) -> Result<Self, String> {
        let url = url.unwrap_or(rerun::DEFAULT_CONNECT_URL);
        let parsed: rerun::external::re_uri::RedapUri = url.parse().map_err(|e| {
            format!(
                "'{url}' is not a Rerun viewer's address ({e}); give one like {}",
                rerun::DEFAULT_CONNECT_URL
            )
        })?;
        let rerun::external::re_uri::RedapUri::Proxy(proxy) = parsed else {
            return Err(format!(
                "'{url}' is not a viewer's gRPC proxy address: give one ending in /proxy, like {}",
                rerun::DEFAULT_CONNECT_URL
            ));
        };
        let origin = &proxy.origin;
        let host = origin.host.to_string();
        let host = host.trim_start_matches('[').trim_end_matches(']');
        let listening = std::net::ToSocketAddrs::to_socket_addrs(&(host, origin.port))
            .ok()
            .into_iter()
            .flatten()
            .any(|a| {
                std::net::TcpStream::connect_timeout(&a, std::time::Duration::from_secs(2)).is_ok()
            });
        if !listening {
            return Err(format!(
                "no Rerun viewer listens at {url}: start one (`rerun`, or `rerun --serve-grpc`) or use --spawn"
            ));
        }
        Ok(Self {
            url: url.to_string(),
        })
    }

    /// Starts a viewer (`rerun` on the PATH) on Rerun's default port, or
    /// uses the one already listening there.
    pub fn spawn() -> Result<Self, String> {
        let opts = rerun::SpawnOptions {
            wait_for_bind: true,
            ..Default::default()
        };
        let info =
            rerun::spawn(&opts).map_err(|e| format!("cannot start the Rerun viewer: {e}"))?;
        Ok(Self {
            url: format!("rerun+http://127.0.0.1:{}/proxy", info.port),
        })
    }

    /// The viewer's address.
    pub fn url(&self) -> &str {
        &self.url
    }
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
        Self::open(Some(path), recording_id, None)
    }

    /// Opens a recording to the file `path`, to `viewer`, or to both (at
    /// least one). The file goes through its partial name as
    /// [`Recorder::create`]'s; the viewer gets the same messages as they
    /// are logged.
    pub fn open(
        path: Option<&Path>,
        recording_id: &str,
        viewer: Option<&Viewer>,
    ) -> Result<Self, RecordError> {
        let builder = || {
            rerun::RecordingStreamBuilder::new(APPLICATION_ID)
                .recording_id(recording_id)
                .send_properties(false)
        };
        let mut file = None;
        let mut rec = None;
        if let Some(path) = path {
            let name = path.display().to_string();
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|e| RecordError::Io {
                    file: name.clone(),
                    message: format!("cannot create {}: {e}", dir.display()),
                })?;
            }
            let partial = crate::files::partial_path(path);
            let stream = builder().save(&partial).map_err(|e| RecordError::Rerun {
                file: name,
                message: e.to_string(),
            })?;
            rec = Some(stream);
            file = Some((partial, path.to_path_buf()));
        }
        let live = match viewer {
            Some(v) => Some(builder().connect_grpc_opts(v.url.clone()).map_err(|e| {
                RecordError::Rerun {
                    file: v.url.clone(),
                    message: e.to_string(),
                }
            })?),
            None => None,
        };
        // Wall-clock timelines would make two identical runs differ.
        for s in rec.iter().chain(&live) {
            s.set_log_time_enabled(false);
            s.set_log_tick_enabled(false);
        }
        Ok(Self {
            rec,
            live,
            file,
            first_error: None,
            live_error: None,
            live_url: viewer.map(|v| v.url.clone()).unwrap_or_default(),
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
        for rec in self.streams() {
            rec.send_blueprint(msgs.clone(), cmd.clone());
        }
    }

    /// The file's final path, if the recording has a file.
    pub fn path(&self) -> Option<&Path> {
        self.file.as_ref().map(|(_, p)| p.as_path())
    }

    /// The file's stream, then the viewer's.
    fn streams(&self) -> impl Iterator<Item = &RecordingStream> {
        self.rec.iter().chain(&self.live)
    }

    /// Does `f` on each stream; the file's first failure fails the
    /// recording, the viewer's is kept to be said.
    fn each(&mut self, f: impl Fn(&RecordingStream) -> Result<(), rerun::RecordingStreamError>) {
        if let Some(rec) = &self.rec
            && let Err(e) = f(rec)
        {
            self.first_error.get_or_insert(e.to_string());
        }
        if let Some(live) = &self.live
            && let Err(e) = f(live)
        {
            self.live_error.get_or_insert(e.to_string());
        }
    }

    /// Logs `data` at `entity` at the current time.
    pub fn log<A: rerun::AsComponents + ?Sized>(&mut self, entity: &str, data: &A) {
        self.each(|rec| rec.log(entity, data));
    }

    /// Logs `data` at `entity` as static (timeless) data.
    pub fn log_static<A: rerun::AsComponents + ?Sized>(&mut self, entity: &str, data: &A) {
        self.each(|rec| rec.log_static(entity, data));
    }

    /// Logs whole columns at `entity`: one row per time in `indexes`.
    pub fn send_columns(
        &mut self,
        entity: &str,
        indexes: Vec<rerun::log::TimeColumn>,
        columns: impl IntoIterator<Item = rerun::SerializedComponentColumn>,
    ) {
        let columns: Vec<_> = columns.into_iter().collect();
        self.each(|rec| rec.send_columns(entity, indexes.clone(), columns.clone()));
    }

    /// Waits until everything logged so far is written to the file (and
    /// sent to the viewer). Rerun's stream queues without bound: a campaign
    /// of 2,000 recorded targets held 1.2 GB when only the end flushed.
    pub fn flush(&mut self) {
        if let Some(rec) = &self.rec
            && let Err(e) = rec.flush_blocking()
        {
            self.first_error.get_or_insert(e.to_string());
        }
        self.flush_live();
    }

    /// Waits (a bounded time) for the viewer to take what was sent.
    fn flush_live(&mut self) {
        if let Some(live) = &self.live
            && let Err(e) = live.flush_with_timeout(std::time::Duration::from_secs(10))
        {
            self.live_error.get_or_insert(e.to_string());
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
        for rec in self.streams() {
            rec.set_duration_secs("sim_time", seconds);
        }
    }

    /// Sets the `wall_time` timeline (a `serve` session's wall clock), seconds.
    pub fn set_wall_time(&self, seconds: f64) {
        for rec in self.streams() {
            rec.set_duration_secs("wall_time", seconds);
        }
    }

    /// Sets a sequence timeline (`target`, `trial`, `session`).
    pub fn set_sequence(&self, timeline: &'static str, value: i64) {
        for rec in self.streams() {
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

    /// Flushes the stream and moves the file to its final name (none when
    /// the recording was only streamed).
    pub fn finish(self) -> Result<Option<PathBuf>, RecordError> {
        let Some(staged) = self.finish_staged()? else {
            return Ok(None);
        };
        let file = staged.path().display().to_string();
        staged.commit().map(Some).map_err(|e| RecordError::Io {
            file,
            message: e.to_string(),
        })
    }

    /// Flushes the stream; the complete file waits under its partial name
    /// to be renamed with the other outputs of its run. The viewer gets the
    /// digest too, and a warning on stderr if it did not take everything.
    pub fn finish_staged(mut self) -> Result<Option<crate::files::Staged>, RecordError> {
        let file = self.file.as_ref().map(|(_, p)| p.display().to_string());
        if let Some(e) = self.first_error.take() {
            // Drop removes the partial file.
            return Err(RecordError::Rerun {
                file: file.unwrap_or_else(|| self.live_url.clone()),
                message: e,
            });
        }
        let flushed = match (self.rec.take(), self.file.clone()) {
            (Some(rec), Some((partial, _))) => {
                // Everything so far on disk, then its digest, then Rerun's footer.
                let done = rec
                    .flush_blocking()
                    .map_err(|e| e.to_string())
                    .and_then(|()| digest::stamp(&partial).map_err(|e| e.to_string()))
                    .and_then(|d| {
                        let doc = rerun::TextDocument::new(d);
                        if let Some(live) = &self.live
                            && let Err(e) = live.send_property(digest::DIGEST, &doc)
                        {
                            self.live_error.get_or_insert(e.to_string());
                        }
                        rec.send_property(digest::DIGEST, &doc)
                            .map_err(|e| e.to_string())
                    })
                    .and_then(|()| rec.flush_blocking().map_err(|e| e.to_string()));
                rec.disconnect();
                drop(rec);
                if let Err(e) = done {
                    crate::files::discard_partial(&partial);
                    self.file = None;
                    return Err(RecordError::Rerun {
                        file: file.unwrap_or_default(),
                        message: e,
                    });
                }
                true
            }
            _ => false,
        };
        self.close_live();
        let staged = self
            .file
            .take()
            .filter(|_| flushed)
            .map(|(partial, path)| crate::files::Staged::new(partial, path));
        Ok(staged)
    }

    /// Flushes the viewer's stream, closes it and says on stderr if the
    /// viewer did not take everything (the file does not depend on it).
    fn close_live(&mut self) {
        self.flush_live();
        if let Some(live) = self.live.take() {
            live.disconnect();
        }
        if let Some(e) = self.live_error.take() {
            eprintln!(
                "warning: the viewer at {} did not receive the whole recording: {e}",
                self.live_url
            );
        }
    }
}

impl Drop for Recorder {
    /// A recording that was not finished leaves no file behind.
    fn drop(&mut self) {
        if let Some(rec) = self.rec.take() {
            rec.disconnect();
            drop(rec);
        }
        if let Some((partial, _)) = self.file.take() {
            crate::files::discard_partial(&partial);
        }
        if let Some(live) = self.live.take() {
            live.disconnect();
        }
    }
}
