//! `inspect --export DIR`: a recording's time series as Parquet tables, so
//! that force against depth, the joints and the tip's trail can be read by
//! pandas or polars without the viewer. Three tables, each a long table of
//! every entity's temporal rows (docs/recordings.md gives their columns):
//! `NAME.scalars.parquet`, `NAME.motion.parquet` and `NAME.events.parquet`,
//! each with the recording's id in its metadata (`needle-twin.recording`)
//! and, for a recording of `run`, its run id (`needle-twin.run`).
//! Written together or not at all (by `app::export`).

use super::{Recording, Series};
use arrow_array::{ArrayRef, Float64Array, RecordBatch, StringArray, UInt32Array};
use arrow_schema::{DataType, Field, Schema};

use std::sync::Arc;

/// The metadata key of the recording's id.
const RECORDING_KEY: &str = "needle-twin.recording";
/// The metadata key of the run id (`app::run_set`).
const RUN_KEY: &str = "needle-twin.run";

/// One table: its kind and its Parquet bytes.
pub type Table = (&'static str, Vec<u8>);

/// `recording`'s series as the three tables' Parquet bytes, each named by
/// its kind (`scalars`, `motion`, `events`) and carrying the recording's id
/// and run in its metadata, or the kind that could not be made and why;
/// `app::export` names and writes the files.
pub fn tables(recording: &Recording) -> Result<Vec<Table>, (&'static str, String)> {
    let series = recording.series();
    let tables = [
        ("scalars", scalars(&series)),
        ("motion", motion(&series)),
        ("events", events(&series)),
    ];
    let mut pairs = vec![parquet::file::metadata::KeyValue::new(
        RECORDING_KEY.to_string(),
        recording.recording_id.clone(),
    )];
    if let Some(run_id) = recording.run_id() {
        pairs.push(parquet::file::metadata::KeyValue::new(
            RUN_KEY.to_string(),
            run_id,
        ));
    }
    tables
        .into_iter()
        .map(|(kind, batch)| {
            let batch = batch.map_err(|e| (kind, e.to_string()))?;
            let bytes = crate::study::parquet::parquet_with(&batch, pairs.clone())
                .map_err(|e| (kind, e))?;
            Ok((kind, bytes))
        })
        .collect()
}

fn string_col(v: Vec<String>) -> ArrayRef {
    Arc::new(StringArray::from(v))
}

fn time_field() -> Field {
    Field::new("sim_time_s", DataType::Float64, true)
}

/// One row per scalar value: entity, sim_time_s, series (its index at the
/// entity: the viewer's line), value.
fn scalars(series: &[Series]) -> Result<RecordBatch, arrow_schema::ArrowError> {
    let (mut entity, mut time, mut index, mut value) = (vec![], vec![], vec![], vec![]);
    for s in series.iter().filter(|s| s.kind == "scalars") {
        for (t, row) in s.time_s.iter().zip(&s.values) {
            for (k, v) in row.iter().enumerate() {
                entity.push(s.entity.clone());
                time.push(*t);
                index.push(k as u32);
                value.push(*v);
            }
        }
    }
    let schema = Schema::new(vec![
        Field::new("entity", DataType::Utf8, false),
        time_field(),
        Field::new("series", DataType::UInt32, false),
        Field::new("value", DataType::Float64, false),
    ]);
    RecordBatch::try_new(
        Arc::new(schema),
        vec![
            string_col(entity),
            Arc::new(Float64Array::from(time)),
            Arc::new(UInt32Array::from(index)),
            Arc::new(Float64Array::from(value)),
        ],
    )
}

/// One row per pose or point: entity, kind (`translation`, mm; `rotation`,
/// a quaternion; `points`, the first point, mm), sim_time_s, x, y, z, w
/// (w for a rotation only).
fn motion(series: &[Series]) -> Result<RecordBatch, arrow_schema::ArrowError> {
    let (mut entity, mut kind, mut time) = (vec![], vec![], vec![]);
    let mut xyzw: [Vec<Option<f64>>; 4] = Default::default();
    for s in series
        .iter()
        .filter(|s| matches!(s.kind, "translation" | "rotation" | "points"))
    {
        for (t, row) in s.time_s.iter().zip(&s.values) {
            entity.push(s.entity.clone());
            kind.push(s.kind.to_string());
            time.push(*t);
            for (k, col) in xyzw.iter_mut().enumerate() {
                col.push(row.get(k).copied());
            }
        }
    }
    let [x, y, z, w] = xyzw;
    let schema = Schema::new(vec![
        Field::new("entity", DataType::Utf8, false),
        Field::new("kind", DataType::Utf8, false),
        time_field(),
        Field::new("x", DataType::Float64, true),
        Field::new("y", DataType::Float64, true),
        Field::new("z", DataType::Float64, true),
        Field::new("w", DataType::Float64, true),
    ]);
    RecordBatch::try_new(
        Arc::new(schema),
        vec![
            string_col(entity),
            string_col(kind),
            Arc::new(Float64Array::from(time)),
            Arc::new(Float64Array::from(x)),
            Arc::new(Float64Array::from(y)),
            Arc::new(Float64Array::from(z)),
            Arc::new(Float64Array::from(w)),
        ],
    )
}

/// One row per text-log line: entity, sim_time_s, text.
fn events(series: &[Series]) -> Result<RecordBatch, arrow_schema::ArrowError> {
    let (mut entity, mut time, mut text) = (vec![], vec![], vec![]);
    for s in series.iter().filter(|s| s.kind == "text") {
        for (t, line) in s.time_s.iter().zip(&s.text) {
            entity.push(s.entity.clone());
            time.push(*t);
            text.push(line.clone());
        }
    }
    let schema = Schema::new(vec![
        Field::new("entity", DataType::Utf8, false),
        time_field(),
        Field::new("text", DataType::Utf8, false),
    ]);
    RecordBatch::try_new(
        Arc::new(schema),
        vec![
            string_col(entity),
            Arc::new(Float64Array::from(time)),
            string_col(text),
        ],
    )
}
