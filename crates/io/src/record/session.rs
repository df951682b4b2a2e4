//! Recording `serve` sessions: every message in and out as a text log on
//! the `wall_time` timeline (with the robot's simulated time beside it), the
//! tip the robot reported, in the scanner's frame, and beside them the robot
//! itself (its links at each streamed position, on `sim_time`).

use super::{RecordError, Recorder};
use crate::serve::{Direction, SessionLog};
use std::path::Path;

/// The entity of the session messages.
pub(crate) const MESSAGES: &str = "session/messages";
/// The entity of the tip the robot reported (RAS, mm).
pub(crate) const REPORTED_TIP: &str = "world/reported_tip";

/// Writes `sessions` to `path` (through its `.partial`, as every recording).
pub fn write(
    path: &Path,
    sessions: &[SessionLog],
    model: &crate::model::RobotModel,
    config: &crate::sim::SimConfig,
    mri_from_robot_true: &crate::frames::Transform,
) -> Result<std::path::PathBuf, RecordError> {
    let texts: Vec<&str> = sessions
        .iter()
        .flat_map(|s| s.entries.iter().map(|e| e.text.as_str()))
        .collect();
    let bytes: Vec<&[u8]> = texts.iter().map(|t| t.as_bytes()).collect();
    let id = super::recording_id("serve", &bytes);
    let mut rec = Recorder::create(path, &id)?;
    let gland = config.gland().map(|g| mri_from_robot_true.apply(&g.centre));
    rec.layout(super::Layout::Session, &id, gland);
    // The robot's scene and its motion, one `target` entry per session.
    let mut robot = super::sim::SimRecorder::new(
        &mut rec,
        model,
        mri_from_robot_true,
        config,
        &[],
        sessions.len(),
        Vec::new(),
        1.0,
    );
    for (k, s) in sessions.iter().enumerate() {
        robot.log_samples(k, &s.motion);
    }
    robot.finish();
    let mut offset = 0.0;
    for (k, s) in sessions.iter().enumerate() {
        offset = messages(&mut rec, k, offset, s);
    }
    rec.finish()?;
    Ok(path.to_path_buf())
}

/// Logs session `k`'s messages (and the tips it reported) on `wall_time`
/// from `offset`; returns the offset of the next session.
fn messages(rec: &mut Recorder, k: usize, offset: f64, s: &SessionLog) -> f64 {
    rec.set_sequence("session", k as i64 + 1);
    let mut last = 0.0;
    for e in &s.entries {
        rec.set_wall_time(offset + e.wall_s);
        rec.set_sim_time(e.sim_s);
        let (arrow, level) = match e.direction {
            Direction::In => ("<-", "INFO"),
            Direction::Out => ("->", "DEBUG"),
            Direction::Note => ("--", "WARN"),
        };
        rec.log(
            MESSAGES,
            &rerun::TextLog::new(format!("{arrow} {}", e.text))
                .with_level(rerun::TextLogLevel::from(level)),
        );
        if e.direction == Direction::Out
            && e.text.starts_with("TRANSFORM CURRENT_POSITION")
            && let Some(t) = e.tip_ras_mm
        {
            rec.log(
                REPORTED_TIP,
                &rerun::Points3D::new([[t[0] as f32, t[1] as f32, t[2] as f32]])
                    .with_radii([0.8])
                    .with_colors([[255, 200, 40, 255]]),
            );
        }
        last = e.wall_s;
    }
    offset + last + 1.0
}

/// A `serve` watched live: each session goes to the viewer the moment it
/// ends (its motion and its messages), one `session` entry after another,
/// as the file written at the end holds them.
pub struct LiveSessions {
    rec: Recorder,
    model: crate::model::RobotModel,
    config: crate::sim::SimConfig,
    truth: crate::frames::Transform,
    sessions: usize,
    offset: f64,
}

impl LiveSessions {
    /// Opens the stream to `viewer` with the session layout; the
    /// recording's id is made of the address served.
    pub fn open(
        viewer: &super::Viewer,
        address: &str,
        model: &crate::model::RobotModel,
        config: &crate::sim::SimConfig,
        truth: &crate::frames::Transform,
    ) -> Result<Self, RecordError> {
        let id = super::recording_id("serve-live", &[address.as_bytes()]);
        let mut rec = Recorder::open(None, &id, Some(viewer))?;
        let gland = config.gland().map(|g| truth.apply(&g.centre));
        rec.layout(super::Layout::Session, &id, gland);
        Ok(Self {
            rec,
            model: model.clone(),
            config: *config,
            truth: *truth,
            sessions: 0,
            offset: 0.0,
        })
    }

    /// Sends one ended session.
    pub fn add(&mut self, s: &SessionLog) {
        let k = self.sessions;
        let mut robot = super::sim::SimRecorder::new(
            &mut self.rec,
            &self.model,
            &self.truth,
            &self.config,
            &[],
            k + 1,
            Vec::new(),
            1.0,
        );
        robot.log_samples(k, &s.motion);
        robot.finish();
        self.offset = messages(&mut self.rec, k, self.offset, s);
        self.sessions += 1;
        self.rec.flush();
    }

    /// Closes the stream (the viewer keeps what it received).
    pub fn close(self) -> Result<(), RecordError> {
        self.rec.finish().map(|_| ())
    }
}
