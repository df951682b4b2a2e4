//! What one target's execution went through and measured: its phases,
//! how it ended, its events and its measurement.

use crate::kinematics::JointValues;
use crate::model::JointId;
use crate::sim::world::EventKind;
use nalgebra::{Point3, Vector3};
use serde::Serialize;

/// A stage of the motion sequence.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Needle back to its lower limit before the guide moves.
    Retract,
    /// Translation and rotation to their setpoints.
    Align,
    /// Needle out to its setpoint (or, before a fired throw, to the
    /// throw's stroke short of it).
    Insert,
    /// A biopsy gun's throw to the setpoint.
    Fire,
    /// Holding until the tip is still.
    Settle,
    /// Needle back after the measurement.
    Withdraw,
}

impl Phase {
    /// Its name in reports and recordings.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Retract => "retract",
            Phase::Align => "align",
            Phase::Insert => "insert",
            Phase::Fire => "fire",
            Phase::Settle => "settle",
            Phase::Withdraw => "withdraw",
        }
    }
}

/// How a target's execution ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Outcome {
    /// Settled on the setpoints and measured.
    Settled,
    /// A setpoint lay beyond a joint limit and the physics held the joint at the limit.
    HeldAtLimit {
        /// The joints held.
        joints: Vec<JointId>,
    },
    /// Did not settle within the time limit.
    NotSettled {
        /// Seconds waited.
        waited_s: f64,
    },
    /// The physics went non-finite or out of its limits: no number is reported.
    Diverged {
        /// What went wrong.
        reason: String,
    },
    /// The motion was stopped on request before it ended (the robot server's
    /// STOP, EMERGENCY, MANUAL or an injected fault); the motors hold.
    Stopped,
    /// The tissue pushed back harder than the insertion motor's effort: the
    /// needle stopped short of its setpoint.
    Stalled {
        /// The insertion reached, m.
        depth: f64,
        /// The tissue's force on the needle then, N.
        force: f64,
    },
}

impl Outcome {
    /// Its name in reports: `settled`, `held_at_limit`, `not_settled`, `diverged` or `stalled`.
    pub fn kind(&self) -> &'static str {
        match self {
            Outcome::Settled => "settled",
            Outcome::HeldAtLimit { .. } => "held_at_limit",
            Outcome::NotSettled { .. } => "not_settled",
            Outcome::Diverged { .. } => "diverged",
            Outcome::Stalled { .. } => "stalled",
            Outcome::Stopped => "stopped",
        }
    }

    /// Whether the run produced a trustworthy measurement.
    pub fn measured(&self) -> bool {
        matches!(self, Outcome::Settled | Outcome::HeldAtLimit { .. })
    }
}

/// What one target's execution measured.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetRun {
    /// The setpoints, SI.
    pub commanded: JointValues,
    /// The joint values the physics reached, SI (at the measurement).
    pub achieved: JointValues,
    /// The simulated tip at the measurement, robot frame, metres.
    pub tip: Point3<f64>,
    /// The closed-form FK of the commanded joints, robot frame, metres.
    pub fk_commanded: Point3<f64>,
    /// Seconds from the end of the insertion trajectory to settled (none when it diverged).
    pub settle_time: Option<f64>,
    /// Simulated time at the start and at the measurement, seconds.
    pub time_span: (f64, f64),
    /// How it ended.
    pub outcome: Outcome,
    /// The contacts the physics reported during the whole sequence, withdrawal included.
    pub events: Vec<SimEvent>,
    /// Simulated time when the sequence ended (after the withdrawal), seconds.
    pub ended_at: f64,
    /// The tip of the straight needle link at the measurement (equal to
    /// `tip` without tissue), robot frame, metres.
    pub tip_straight: Point3<f64>,
    /// The gland's displacement from rest at the measurement, `now * rest^-1`
    /// (identity without tissue).
    pub gland_motion: nalgebra::Isometry3<f64>,
    /// How far the gland's centre moved from rest at the measurement, robot
    /// frame, m (zero without tissue).
    pub gland_shift: nalgebra::Vector3<f64>,
    /// The tissue's axial force on the needle at the measurement, and its
    /// largest value over the sequence, N (0 without tissue).
    pub tissue_force: (f64, f64),
    /// The needle at the measurement, pivot to tip, robot frame, metres.
    pub needle_shape: Vec<Point3<f64>>,
    /// The needle's direction at the tip at the measurement, robot frame,
    /// unit: the line a confirmation image shows the tip on.
    pub tip_direction: Vector3<f64>,
}

/// A contact event of the physics, timed and placed in the motion sequence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimEvent {
    /// Simulated time, s: the start of the step that found it.
    pub time: f64,
    /// What happened.
    pub kind: EventKind,
    /// The phase it happened in.
    pub phase: Phase,
    /// The simulated needle tip then (at that step's start), robot frame, metres.
    pub tip: Point3<f64>,
}

impl TargetRun {
    /// Distance of the simulated tip from the closed-form FK of the setpoints, metres.
    pub fn tip_deviation(&self) -> f64 {
        (self.tip - self.fk_commanded).norm()
    }
}
