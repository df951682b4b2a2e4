//! The study's two tables, each chosen by its name: the target table (one
//! row per target of each point and trial: the main job's CSV columns) and
//! the point table (one summary row per point and trial). Both lead with
//! the point, trial and seed, then a column per axis named by its field.
//! Built from the runs, written with the plot in one commit, and the plot's
//! columns found by name.

use super::parquet::{csv_of, parquet_of};
use super::{ColumnKind, Meta, Study, StudyError};
use crate::report::{AxisValues, PlotAxis, PointRow, TargetRow};
use arrow_array::{ArrayRef, BooleanArray, Float64Array, RecordBatch, StringArray, UInt64Array};
use arrow_schema::{DataType, Field, Schema};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A study table, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Table {
    /// One row per target of each point and trial.
    Targets,
    /// One summary row per point and trial.
    Points,
}

/// The format of a table's file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Apache Parquet, with the study's identity in its metadata.
    Parquet,
    /// A CSV copy.
    Csv,
}

impl Table {
    /// Both, in the order their files are listed.
    pub const ALL: [Table; 2] = [Table::Targets, Table::Points];

    /// Its file's name for the study (or shard) `stem`: `STEM.targets.parquet`.
    pub fn file_name(self, stem: &str, format: Format) -> String {
        let table = match self {
            Table::Targets => "targets",
            Table::Points => "points",
        };
        let extension = match format {
            Format::Parquet => "parquet",
            Format::Csv => "csv",
        };
        format!("{stem}.{table}.{extension}")
    }
}

/// Where a study's files go: `DIR/STEM.targets.parquet` and the rest.
#[derive(Clone, Debug)]
pub struct TableFiles {
    dir: PathBuf,
    stem: String,
    csv: bool,
}

impl TableFiles {
    /// The files of study (or shard) `stem` in `dir`, with CSV copies if `csv`.
    pub fn new(dir: &Path, stem: &str, csv: bool) -> Self {
        Self {
            dir: dir.to_path_buf(),
            stem: stem.to_string(),
            csv,
        }
    }

    /// Every table's file: the Parquet tables, then the CSV copies.
    pub fn tables(&self) -> Vec<(Table, Format, PathBuf)> {
        let formats: &[Format] = if self.csv {
            &[Format::Parquet, Format::Csv]
        } else {
            &[Format::Parquet]
        };
        formats
            .iter()
            .flat_map(|&f| Table::ALL.map(|t| (t, f, self.dir.join(t.file_name(&self.stem, f)))))
            .collect()
    }

    /// The plot's file, `DIR/STEM.png`.
    pub fn picture(&self) -> PathBuf {
        self.beside("png")
    }

    /// `DIR/STEM.EXTENSION`.
    pub(super) fn beside(&self, extension: &str) -> PathBuf {
        self.dir.join(format!("{}.{extension}", self.stem))
    }
}

/// The rows of one point and trial.
#[derive(Clone, Debug)]
pub struct Run {
    /// The point's index in the design.
    pub point: u64,
    /// The trial, 0-based.
    pub trial: u64,
    /// Its seed.
    pub seed: u64,
    /// One row per target.
    pub rows: Vec<TargetRow>,
    /// Their summary.
    pub summary: PointRow,
}

/// A study's tables: the target table and the point table.
#[derive(Clone, Debug)]
pub struct Tables {
    pub(super) targets: RecordBatch,
    pub(super) points: RecordBatch,
}

/// The leading columns of both tables: point, trial, seed, each axis.
fn key_columns(study: &Study, keys: &[(u64, u64, u64)]) -> Vec<(Field, ArrayRef)> {
    let key = |name: &str, k: fn(&(u64, u64, u64)) -> u64| -> (Field, ArrayRef) {
        (
            Field::new(name, DataType::UInt64, false),
            Arc::new(UInt64Array::from_iter_values(keys.iter().map(k))),
        )
    };
    let mut cols = vec![
        key("point", |k| k.0),
        key("trial", |k| k.1),
        key("seed", |k| k.2),
    ];
    for (k, a) in study.axes().iter().enumerate() {
        let vals = keys.iter().map(|key| &study.point(key.0 as usize)[k]);
        let (dt, arr): (DataType, ArrayRef) = match a.kind {
            ColumnKind::Number => (
                DataType::Float64,
                Arc::new(Float64Array::from_iter_values(vals.map(|v| {
                    v.as_float()
                        .or(v.as_integer().map(|i| i as f64))
                        .unwrap_or(f64::NAN)
                }))),
            ),
            ColumnKind::Bool => (
                DataType::Boolean,
                Arc::new(BooleanArray::from(
                    vals.map(|v| v.as_bool()).collect::<Vec<_>>(),
                )),
            ),
            ColumnKind::Text => (
                DataType::Utf8,
                Arc::new(StringArray::from_iter(vals.map(|v| v.as_str()))),
            ),
        };
        cols.push((Field::new(&a.field, dt, false), arr));
    }
    cols
}

/// The values of `batch`'s unsigned column `name` (a key column), if it has one.
pub(super) fn u64_column(batch: &RecordBatch, name: &str) -> Option<Vec<u64>> {
    let c = batch.column_by_name(name)?;
    c.as_any()
        .downcast_ref::<UInt64Array>()
        .map(|a| a.values().to_vec())
}

/// Key columns followed by the serialised rows' columns.
fn batch_of<T: Serialize + for<'de> Deserialize<'de>>(
    keys: Vec<(Field, ArrayRef)>,
    rows: &[T],
) -> Result<RecordBatch, StudyError> {
    use serde_arrow::schema::{SchemaLike, TracingOptions};
    let fault = |e: String| StudyError::Internal(format!("study table: {e}"));
    let fields = Vec::<arrow_schema::FieldRef>::from_type::<T>(TracingOptions::default())
        .map_err(|e| fault(e.to_string()))?;
    let body = serde_arrow::to_record_batch(&fields, &rows).map_err(|e| fault(e.to_string()))?;
    let (mut f, mut c): (Vec<Field>, Vec<ArrayRef>) = keys.into_iter().unzip();
    for (field, col) in body.schema().fields().iter().zip(body.columns()) {
        f.push(field.as_ref().clone());
        c.push(col.clone());
    }
    RecordBatch::try_new(Arc::new(Schema::new(f)), c).map_err(|e| fault(e.to_string()))
}

impl Tables {
    /// The tables of `runs` of `study`, in the runs' order.
    pub fn of(study: &Study, runs: &[Run]) -> Result<Self, StudyError> {
        let mut keys = Vec::new();
        let mut rows = Vec::new();
        for r in runs {
            for row in &r.rows {
                keys.push((r.point, r.trial, r.seed));
                rows.push(row.clone());
            }
        }
        let targets = batch_of(key_columns(study, &keys), &rows)?;
        let pkeys: Vec<(u64, u64, u64)> = runs.iter().map(|r| (r.point, r.trial, r.seed)).collect();
        let prows: Vec<PointRow> = runs.iter().map(|r| r.summary.clone()).collect();
        let points = batch_of(key_columns(study, &pkeys), &prows)?;
        Ok(Self { targets, points })
    }

    pub(super) fn get(&self, table: Table) -> &RecordBatch {
        match table {
            Table::Targets => &self.targets,
            Table::Points => &self.points,
        }
    }

    /// The point table's rows, in its order: each point, trial and summary.
    pub fn summaries(&self) -> Result<Vec<(u64, u64, PointRow)>, StudyError> {
        use serde_arrow::schema::{SchemaLike, TracingOptions};
        let fault = |e: String| StudyError::Internal(format!("study point table: {e}"));
        let fields =
            Vec::<arrow_schema::FieldRef>::from_type::<PointRow>(TracingOptions::default())
                .map_err(|e| fault(e.to_string()))?;
        let schema = self.points.schema();
        let columns = fields
            .iter()
            .map(|f| schema.index_of(f.name()))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| fault(e.to_string()))?;
        let body = self
            .points
            .project(&columns)
            .map_err(|e| fault(e.to_string()))?;
        let rows: Vec<PointRow> =
            serde_arrow::from_record_batch(&body).map_err(|e| fault(e.to_string()))?;
        let key = |name: &str| {
            u64_column(&self.points, name).ok_or_else(|| fault(format!("no '{name}' column")))
        };
        let (point, trial) = (key("point")?, key("trial")?);
        Ok(point
            .into_iter()
            .zip(trial)
            .zip(rows)
            .map(|((p, t), r)| (p, t, r))
            .collect())
    }

    /// Rows of `table`.
    pub fn rows(&self, table: Table) -> usize {
        self.get(table).num_rows()
    }

    /// Writes the tables to `files` (Parquet with `meta` as metadata, then
    /// the CSV copies) and the `picture` (its file and PNG bytes), each
    /// staged and all renamed together; the files written.
    pub fn write(
        &self,
        files: &TableFiles,
        meta: &Meta,
        picture: Option<(&Path, &[u8])>,
    ) -> Result<Vec<String>, StudyError> {
        let mut staged = Vec::new();
        let mut written = Vec::new();
        for (table, format, path) in files.tables() {
            let out = |e: String| StudyError::output(path.display(), e);
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|e| {
                    StudyError::output(dir.display(), format!("cannot create the folder: {e}"))
                })?;
            }
            let batch = self.get(table);
            let bytes = match format {
                Format::Parquet => parquet_of(batch, meta),
                Format::Csv => csv_of(batch),
            }
            .map_err(out)?;
            staged.push(crate::files::stage_bytes(&path, &bytes)?);
            written.push(path.display().to_string());
        }
        if let Some((path, png)) = picture {
            staged.push(crate::files::stage_bytes(path, png)?);
            written.push(path.display().to_string());
        }
        crate::files::commit_all(staged)?;
        Ok(written)
    }

    /// What the plot draws: each of `axes`' values, its column found by the
    /// axis' name, and the mean error of each point and trial (none where
    /// no target was reached).
    pub fn plot_columns(
        &self,
        axes: &[String],
    ) -> Result<(Vec<PlotAxis>, crate::report::PlotSeries), String> {
        use arrow_array::Array;
        let column = |name: &str| {
            self.points
                .column_by_name(name)
                .ok_or_else(|| format!("the point table has no '{name}' column"))
        };
        let numbers = |name: &str| -> Result<Vec<Option<f64>>, String> {
            let c = column(name)?;
            let any = c.as_any();
            if let Some(y) = any.downcast_ref::<Float64Array>() {
                return Ok((0..y.len())
                    .map(|i| (!y.is_null(i)).then(|| y.value(i)))
                    .collect());
            }
            if let Some(y) = any.downcast_ref::<arrow_array::UInt64Array>() {
                return Ok((0..y.len())
                    .map(|i| (!y.is_null(i)).then(|| y.value(i) as f64))
                    .collect());
            }
            Err(format!("the point table's '{name}' is not a number column"))
        };
        let (reached, targets) = (numbers("reached")?, numbers("targets")?);
        let series = crate::report::PlotSeries {
            mean_mm: numbers("error_total_mean_mm")?,
            p95_mm: numbers("error_total_p95_mm")?,
            parts: [
                ("registration", "error_registration_mean_mm"),
                ("control", "error_control_mean_mm"),
                ("deflection", "error_deflection_mean_mm"),
                ("gland motion", "error_gland_motion_mean_mm"),
            ]
            .into_iter()
            .map(|(name, column)| Ok((name.to_string(), numbers(column)?)))
            .collect::<Result<_, String>>()?,
            reached_fraction: reached
                .iter()
                .zip(&targets)
                .map(|(r, t)| match (r, t) {
                    (Some(r), Some(t)) if *t > 0.0 => Some(r / t),
                    _ => None,
                })
                .collect(),
        };
        let mut out = Vec::new();
        for name in axes {
            out.push(PlotAxis {
                name: name.clone(),
                values: axis_values(column(name)?),
            });
        }
        Ok((out, series))
    }
}

/// An axis column as the plot takes it: numbers, or bools and text as text.
fn axis_values(c: &ArrayRef) -> AxisValues {
    use arrow_array::Array;
    let any = c.as_any();
    if let Some(a) = any.downcast_ref::<Float64Array>() {
        return AxisValues::Numbers(a.values().to_vec());
    }
    AxisValues::Labels(
        (0..c.len())
            .map(|i| {
                if let Some(b) = any.downcast_ref::<BooleanArray>() {
                    b.value(i).to_string()
                } else if let Some(s) = any.downcast_ref::<StringArray>() {
                    s.value(i).to_string()
                } else {
                    String::new()
                }
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_file_is_named_by_its_table_the_parquet_tables_first_then_the_csv_copies() {
        let files = TableFiles::new(Path::new("out"), "s.shard-1-of-2", true);
        let listed: Vec<(Table, Format, String)> = files
            .tables()
            .into_iter()
            .map(|(t, f, p)| (t, f, p.display().to_string()))
            .collect();
        assert_eq!(
            listed,
            [
                (
                    Table::Targets,
                    Format::Parquet,
                    "out/s.shard-1-of-2.targets.parquet"
                ),
                (
                    Table::Points,
                    Format::Parquet,
                    "out/s.shard-1-of-2.points.parquet"
                ),
                (
                    Table::Targets,
                    Format::Csv,
                    "out/s.shard-1-of-2.targets.csv"
                ),
                (Table::Points, Format::Csv, "out/s.shard-1-of-2.points.csv"),
            ]
            .map(|(t, f, p)| (t, f, p.to_string()))
        );
        assert_eq!(
            TableFiles::new(Path::new("out"), "s", false).tables().len(),
            2
        );
        assert_eq!(files.picture(), Path::new("out/s.shard-1-of-2.png"));
    }
}
