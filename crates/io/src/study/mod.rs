//! Design studies: the study file (a base scenario, axes over its fields,
//! a design, targets and trials per point) read and checked, the points
//! its design gives, and the study's tables. The tables are the only module
//! that knows Arrow and Parquet, as `record` is for Rerun: the rows of each
//! point built into record batches, written as Parquet (CSV beside on
//! request), read back and joined for `merge`; each finished point's
//! tables kept in the study's journal, so that a stopped study resumes.
//! Running the points is the command's (`app::sweep`); what it reports and
//! the plot are `report`'s.

mod axis;
mod design;
mod error;
mod file;
mod journal;
pub mod parquet;
mod shards;
mod tables;

pub(crate) use axis::{Axis, ColumnKind};
pub use design::MAX_POINTS;
pub use error::StudyError;
pub use file::Study;
pub use journal::{Entries, Journal};
pub use parquet::{BUILD_KEY, Meta};
pub use shards::{Shards, TableRead};
pub use tables::{Format, Run, Table, TableFiles, Tables};
