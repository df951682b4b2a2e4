//! needle-twin's runs over the physics: the world file, the clinic's
//! error, the main job's campaign, and the robot protocol server. No
//! recording, report or table (those are the io crate's).
//!
//! - [`accuracy`]: the error of one insertion as the clinic measures it
//!   (across the needle, against the target where the gland carried it);
//! - [`scenario`]: the world file (gland, ground-truth registration, noise,
//!   physics, outputs) and its typed settings, which name the calibration,
//!   physics and tissue settings of the layers below;
//! - [`campaign`]: the main job's error chain, target by target;
//! - [`serve`]: the ProstateBRP robot protocol server on the physics.

#![warn(missing_docs)]

// The lower crates' modules, named at this crate's root as they are in
// theirs, so that `crate::model` reads the same in every crate.
use needle_twin_domain::{
    builtin, calibration, collision, frames, geometry, imaging, kinematics, limits, model, problem,
    tissue, units,
};
use needle_twin_formats::{csv_input, igtl, slicer};
use needle_twin_physics::sim;

pub mod accuracy;
pub mod campaign;
pub mod scenario;
pub mod serve;
