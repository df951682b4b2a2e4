//! needle-twin's file formats and wire, over the domain: the CSV inputs
//! read alike, 3D Slicer's point lists and ITK transforms, outputs written
//! completely or not at all, the OpenIGTLink codec, the marker
//! observations file and scanner volumes. No recording, table or physics.
//!
//! - [`csv_input`]: the targets and observations CSVs read alike, problems
//!   named by physical line and column;
//! - [`slicer`]: 3D Slicer's point lists (markups, LPS or RAS) and linear
//!   transforms (`.tfm`);
//! - [`files`]: atomic file writes, the writability probe, the partial
//!   files removed on SIGINT/SIGTERM;
//! - [`igtl`]: the OpenIGTLink codec (the only module that knows the wire);
//! - [`observations`]: the marker observations file, read and written;
//! - [`measured_tips`]: a user's measured needle tips (`validate --measured`);
//! - [`volume`]: scanner volumes and their geometry, NRRD and NIfTI read
//!   and written.

#![warn(missing_docs)]

// The domain's modules, named at this crate's root as they are in the
// domain's, so that `crate::model` reads the same in every crate.
use needle_twin_domain::{builtin, calibration, geometry, kinematics, limits, model, problem};

pub mod csv_input;
pub mod files;
pub mod igtl;
pub mod measured_tips;
pub mod observations;
pub mod slicer;
pub mod volume;
