//! A session's log: every message in and out, and the robot's notes, with
//! the wall and simulated time and the joints then.

/// Which way a message went.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// From the navigation software.
    In,
    /// From the robot.
    Out,
    /// Not a message: something the robot noted (a dropped message, the end).
    Note,
}

/// One line of a session's log.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SessionEntry {
    /// Wall seconds since the session began.
    pub wall_s: f64,
    /// Simulated seconds of the robot's physics then.
    pub sim_s: f64,
    /// In, out or a note.
    pub direction: Direction,
    /// The message (type, device, content) or the note.
    pub text: String,
    /// The robot's believed tip then, RAS mm (when calibrated).
    pub tip_ras_mm: Option<[f64; 3]>,
    /// The physics' joints then: translation (m), rotation (rad), insertion (m).
    pub joints: [f64; 3],
}

/// Everything a session said and heard, and how the robot moved.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct SessionLog {
    /// The client's address.
    pub peer: String,
    /// In order.
    pub entries: Vec<SessionEntry>,
    /// The robot at each streamed position while it moved (for the recording).
    #[serde(skip)]
    pub motion: Vec<crate::sim::StepSample>,
}
