//! `inspect --export DIR`: a recording's time series written as Parquet
//! tables (`record::export` makes them), `NAME.scalars.parquet`,
//! `NAME.motion.parquet` and `NAME.events.parquet`, together or not at all.

use super::AppError;
use crate::record::Recording;
use std::path::{Path, PathBuf};

/// Writes `recording`'s series into `dir` as the three tables named after
/// the recording's file; returns their paths.
pub(crate) fn export(recording: &Recording, dir: &Path) -> Result<Vec<PathBuf>, AppError> {
    let stem = Path::new(&recording.file)
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "recording".into());
    let path = |kind: &str| dir.join(format!("{stem}.{kind}.parquet"));
    let tables = crate::record::export::tables(recording).map_err(|(kind, problem)| {
        AppError::Output(crate::problem::Unwritten::new(
            path(kind).display(),
            problem,
        ))
    })?;
    std::fs::create_dir_all(dir).map_err(|e| {
        super::argument(
            "--export",
            format!("{}: cannot create the export folder: {e}", dir.display()),
        )
    })?;
    let mut staged = Vec::new();
    for (kind, bytes) in tables {
        staged.push(crate::files::stage_bytes(&path(kind), &bytes)?);
    }
    Ok(crate::files::commit_all(staged)?)
}
