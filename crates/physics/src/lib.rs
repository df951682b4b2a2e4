//! needle-twin's physics: the URDF in Rapier, its motors and tissue, the
//! motion sequence and the planner of a sequence of targets, over the
//! domain crate. The only crate of the workspace that depends on Rapier.

#![warn(missing_docs)]

// The domain's modules, named at this crate's root as they are in the
// domain's, so that `crate::model` reads the same in both.
use needle_twin_domain::{collision, geometry, kinematics, limits, model, tissue};

pub mod sim;
