//! The tables as files: Parquet (one row group, Snappy, the study's
//! identity in the key-value metadata) and CSV copies, written to bytes;
//! a Parquet table read back with its metadata.

use super::StudyError;
use arrow_array::{BooleanArray, Float64Array, RecordBatch, StringArray, UInt64Array};
use arrow_schema::Schema;
use std::path::Path;
use std::sync::Arc;

/// The metadata key of the study's identity (`Study::provenance`).
const STUDY_KEY: &str = "needle-twin.study";
/// The metadata key of a shard's `I/N`.
const SHARD_KEY: &str = "needle-twin.shard";
/// The metadata key of what else a study's points depend on (`Meta::build`):
/// in the journal's entries and in the tables.
pub const BUILD_KEY: &str = "needle-twin.build";

/// What a table's Parquet metadata says of the study it comes from.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Meta {
    /// The study's identity (`Study::provenance`): none in a table that is
    /// not a study's.
    pub study: Option<String>,
    /// The shard, `I/N`: none in an unsharded or merged table.
    pub shard: Option<String>,
    /// The program's commit and the digests of the files the points read
    /// (the robot description, the targets' CSV), which the study's
    /// identity does not hold (a rebuilt program, another `--urdf`): in a
    /// journal's entries, so that a run resumes only the same build's
    /// points, and in the tables, so that `merge` joins only the same
    /// build's shards. None in tables written before it was kept there.
    pub build: Option<String>,
}

impl Meta {
    /// The key-value pairs written: the study, then the shard.
    fn pairs(&self) -> Vec<parquet::file::metadata::KeyValue> {
        use parquet::file::metadata::KeyValue;
        [
            (STUDY_KEY, &self.study),
            (SHARD_KEY, &self.shard),
            (BUILD_KEY, &self.build),
        ]
        .into_iter()
        .filter_map(|(k, v)| Some(KeyValue::new(k.to_string(), v.clone()?)))
        .collect()
    }

    /// From the key-value pairs read (the first of each key).
    fn of(pairs: &[(String, String)]) -> Self {
        let get = |key: &str| pairs.iter().find(|(k, _)| k == key).map(|(_, v)| v.clone());
        Meta {
            study: get(STUDY_KEY),
            shard: get(SHARD_KEY),
            build: get(BUILD_KEY),
        }
    }
}

/// `batch` as Parquet bytes: one row group, Snappy, `meta` as key-value
/// metadata.
pub(crate) fn parquet_of(batch: &RecordBatch, meta: &Meta) -> Result<Vec<u8>, String> {
    parquet_with(batch, meta.pairs())
}

/// `batch` as Parquet bytes: one row group, Snappy, `pairs` as key-value
/// metadata.
pub fn parquet_with(
    batch: &RecordBatch,
    pairs: Vec<parquet::file::metadata::KeyValue>,
) -> Result<Vec<u8>, String> {
    use parquet::arrow::ArrowWriter;
    use parquet::file::properties::WriterProperties;
    let props = WriterProperties::builder()
        .set_compression(parquet::basic::Compression::SNAPPY)
        .set_max_row_group_row_count(Some(batch.num_rows().max(1)))
        .set_key_value_metadata(Some(pairs))
        .build();
    let mut bytes = Vec::new();
    let mut w =
        ArrowWriter::try_new(&mut bytes, batch.schema(), Some(props)).map_err(|e| e.to_string())?;
    w.write(batch).map_err(|e| e.to_string())?;
    w.close().map_err(|e| e.to_string())?;
    Ok(bytes)
}

/// A table as CSV: a header of its column names, then each value as Rust
/// prints it (the shortest text that reads back to the same f64), empty for
/// a missing one.
pub(crate) fn csv_of(batch: &RecordBatch) -> Result<Vec<u8>, String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let schema = batch.schema();
    w.write_record(schema.fields().iter().map(|f| f.name().as_str()))
        .map_err(|e| e.to_string())?;
    for row in 0..batch.num_rows() {
        let cells: Vec<String> = batch.columns().iter().map(|c| cell(c, row)).collect();
        w.write_record(&cells).map_err(|e| e.to_string())?;
    }
    w.into_inner().map_err(|e| e.to_string())
}

/// Value `row` of column `c` as CSV text.
fn cell(c: &arrow_array::ArrayRef, row: usize) -> String {
    use arrow_array::Array;
    if c.is_null(row) {
        return String::new();
    }
    let any = c.as_any();
    if let Some(a) = any.downcast_ref::<Float64Array>() {
        // As the csv crate writes an f64 (the main job's CSV).
        ryu::Buffer::new().format(a.value(row)).to_string()
    } else if let Some(a) = any.downcast_ref::<UInt64Array>() {
        a.value(row).to_string()
    } else if let Some(a) = any.downcast_ref::<BooleanArray>() {
        a.value(row).to_string()
    } else if let Some(a) = any.downcast_ref::<StringArray>() {
        a.value(row).to_string()
    } else if let Some(a) = any.downcast_ref::<arrow_array::LargeStringArray>() {
        a.value(row).to_string()
    } else {
        format!("{:?}", c.data_type())
    }
}

/// The reader of the Parquet table at `path`, its footer read.
fn open_parquet(
    path: &Path,
) -> Result<parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder<std::fs::File>, StudyError>
{
    let bad = |e: String| StudyError::input(path.display(), e);
    let file = std::fs::File::open(path).map_err(|e| bad(format!("cannot be read: {e}")))?;
    parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file)
        .map_err(|e| bad(format!("not a Parquet table: {e}")))
}

/// What the metadata of `builder`'s table says.
fn meta_of(
    builder: &parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder<std::fs::File>,
) -> Meta {
    let pairs: Vec<(String, String)> = builder
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .map(|kv| {
            kv.iter()
                .map(|k| (k.key.clone(), k.value.clone().unwrap_or_default()))
                .collect()
        })
        .unwrap_or_default();
    Meta::of(&pairs)
}

/// What the metadata of the Parquet table at `path` says, its rows unread.
pub(crate) fn read_meta(path: &Path) -> Result<Meta, StudyError> {
    Ok(meta_of(&open_parquet(path)?))
}

/// Reads a Parquet table: its one batch and what its metadata says.
pub(crate) fn read_parquet(path: &Path) -> Result<(RecordBatch, Meta), StudyError> {
    let bad = |e: String| StudyError::input(path.display(), e);
    let builder = open_parquet(path)?;
    let meta = meta_of(&builder);
    // The reader puts the file's key-value metadata into the schema: without
    // it, the batch is what was written.
    let schema = Arc::new(Schema::new(builder.schema().fields().clone()));
    let reader = builder.build().map_err(|e| bad(e.to_string()))?;
    let batches: Vec<RecordBatch> = reader
        .map(|b| b.and_then(|b| b.with_schema(schema.clone())))
        .collect::<Result<_, _>>()
        .map_err(|e| bad(e.to_string()))?;
    let batch =
        arrow_select::concat::concat_batches(&schema, &batches).map_err(|e| bad(e.to_string()))?;
    Ok((batch, meta))
}
