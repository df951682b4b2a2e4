//! A sharded study's tables read back and joined: each shard's tables
//! gathered by name, then concatenated and put in point order, so that
//! `merge` writes the very tables the unsharded study writes.

use super::parquet::read_parquet;
use super::tables::u64_column;
use super::{Meta, StudyError, Table, Tables};
use arrow_array::RecordBatch;
use std::path::Path;

/// One shard's table read back: its rows and what its metadata says.
#[derive(Clone, Debug)]
pub struct TableRead {
    batch: RecordBatch,
    /// Its metadata.
    pub meta: Meta,
}

impl TableRead {
    /// Reads the Parquet table at `path`.
    pub fn read(path: &Path) -> Result<Self, StudyError> {
        let (batch, meta) = read_parquet(path)?;
        Ok(Self { batch, meta })
    }
}

/// The shards' tables, gathered by name until they are joined.
#[derive(Clone, Debug, Default)]
pub struct Shards {
    targets: Vec<RecordBatch>,
    points: Vec<RecordBatch>,
}

impl Shards {
    /// Adds a shard's `table`.
    pub fn push(&mut self, table: Table, read: TableRead) {
        match table {
            Table::Targets => self.targets.push(read.batch),
            Table::Points => self.points.push(read.batch),
        }
    }

    /// The shards joined into the tables the unsharded study writes: each
    /// table's rows in point, trial (and index) order. `first` names the
    /// first shard in messages.
    pub fn join(self, first: &Path) -> Result<Tables, StudyError> {
        let join = |batches: &[RecordBatch]| -> Result<RecordBatch, StudyError> {
            let schema = batches[0].schema();
            let all = arrow_select::concat::concat_batches(&schema, batches).map_err(|e| {
                StudyError::input(first.display(), format!("the shards' columns differ: {e}"))
            })?;
            sorted(&all, first)
        };
        Ok(Tables {
            targets: join(&self.targets)?,
            points: join(&self.points)?,
        })
    }
}

/// `batch`'s rows ordered by its point, trial (and index, in the target table) columns.
fn sorted(batch: &RecordBatch, file: &Path) -> Result<RecordBatch, StudyError> {
    let bad = |e: String| StudyError::input(file.display(), e);
    let col = |name: &str| u64_column(batch, name);
    let point = col("point").ok_or_else(|| bad("no 'point' column".into()))?;
    let trial = col("trial").ok_or_else(|| bad("no 'trial' column".into()))?;
    let index = col("index").unwrap_or_else(|| vec![0; batch.num_rows()]);
    let mut order: Vec<u32> = (0..batch.num_rows() as u32).collect();
    order.sort_by_key(|&i| (point[i as usize], trial[i as usize], index[i as usize]));
    let take = arrow_array::UInt32Array::from(order);
    arrow_select::take::take_record_batch(batch, &take).map_err(|e| bad(e.to_string()))
}
