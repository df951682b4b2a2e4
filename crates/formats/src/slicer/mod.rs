//! 3D Slicer's files: point lists, markups JSON (`.mrk.json`, schema v1)
//! and the older fiducial CSV (`.fcsv`), read and written (`markups.rs`),
//! and ITK transform files (`.tfm`) as registrations (`itk.rs`).
//!
//! A file says its coordinate system: `LPS` (Slicer's default on disk since
//! 4.11), `RAS`, or, in an old `.fcsv`, `0` (RAS) or `1` (LPS). The twin's
//! MRI frame is RAS, so LPS points are turned by `(x, y, z) -> (-x, -y, z)`
//! on the way in and out; a file without a coordinate system is refused
//! rather than guessed. Positions are millimetres (`coordinateUnits`, when
//! given, must say `mm`). Only point lists (`Fiducial`, Slicer's "point
//! list") carry targets; the other markups types are refused by name.
//!
//! Sources: Slicer's markups schema
//! (`Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json`)
//! and its developer guide's "Markups json file format" and "fcsv" pages.

mod itk;
mod markups;

pub use itk::{itk_transform, read_itk_transform};
pub use markups::{Coordinates, MarkupPoint, is_markups, markups_json, read_points};
