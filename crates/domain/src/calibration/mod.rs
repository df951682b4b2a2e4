//! Where the robot stands in the scanner (docs/model.md S4, S5): simulated marker
//! observations, the course notes' six-step procedure, a least-squares rigid
//! registration over every marker and pose, the Fitzpatrick-West-Maurer
//! error predictions, and the needle-deflection geometry. The observations
//! file is read and written above the domain (`needle_twin::observations`).

mod image;
mod least_squares;
mod method;
mod needle;
mod observe;
mod stepwise;
pub mod study;
mod tre;

pub use image::{FindError, Finding, MAX_CANDIDATES, Why};
pub use least_squares::robot_points;
pub use method::Method;
pub use needle::{chord, deflected_tip, deflection_rotation, max_deflection};

pub use least_squares::{Outliers, Registration, Residual, least_squares, outliers, register};
pub use observe::{Noise, Observation, observe};
pub use stepwise::stepwise;
pub use tre::FiducialConfig;

use crate::frames::Transform;
use crate::kinematics::JointValues;
use crate::model::RobotModel;

/// Why a calibration cannot be computed from its input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// Fewer points than a rigid registration needs.
    #[error("calibration needs at least 3 distinct marker points, got {got}")]
    TooFewPoints {
        /// Distinct points given.
        got: usize,
    },
    /// The two point lists differ in length.
    #[error("calibration: {robot} robot-frame points but {mri} MRI observations")]
    CountMismatch {
        /// Robot-frame points.
        robot: usize,
        /// MRI observations.
        mri: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("calibration: {what} {index} has a non-finite coordinate")]
    NonFinite {
        /// Which list.
        what: &'static str,
        /// 0-based position in it.
        index: usize,
    },
    /// The points lie on one line (or all coincide), so a rotation about it is free.
    #[error(
        "calibration: the {what} points are collinear (spread {spread_mm:.6} mm across their best line): a rotation about that line cannot be recovered"
    )]
    Collinear {
        /// Which list.
        what: &'static str,
        /// RMS distance of the points from their best-fit line, mm.
        spread_mm: f64,
    },
    /// An observation the stepwise procedure needs is missing or unusable.
    #[error("stepwise calibration: {0}")]
    Stepwise(String),
}

/// What a calibration estimates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// The robot in the scanner.
    pub mri_from_robot: Transform,
    /// The needle angle from the robot axis, radians (none when the poses do not show it).
    pub needle_angle: Option<f64>,
}

/// The course notes' pose sequence (S5): home with the needle retracted, then the
/// guide translated by `step` along +z, then back with the needle extended
/// by `step`. Home is the centre of the translation and rotation ranges.
pub fn s5_poses(model: &RobotModel, step: f64) -> [JointValues; 3] {
    let home = JointValues {
        insertion: model.insertion.limits.lower,
        ..JointValues::home(model)
    };
    let mut translated = home;
    translated.translation += step;
    let mut extended = home;
    extended.insertion += step;
    [home, translated, extended]
}

/// Angle between two estimates' rotations, radians.
pub fn rotation_error(estimate: &Transform, truth: &Transform) -> f64 {
    estimate.iso.rotation.angle_to(&truth.iso.rotation)
}

/// Distance between two estimates' origins, metres.
pub fn translation_error(estimate: &Transform, truth: &Transform) -> f64 {
    (estimate.iso.translation.vector - truth.iso.translation.vector).norm()
}
