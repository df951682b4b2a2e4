//! Output files written completely or not at all.

use std::path::{Path, PathBuf};

/// `path` with `.partial` appended: where a file is written before it is complete.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut p = path.as_os_str().to_owned();
    p.push(".partial");
    PathBuf::from(p)
}

/// An output file that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// Writing the rows failed.
    #[error("{file}: cannot write: {cause}")]
    Write {
        /// The file.
        file: String,
        /// Why.
        cause: csv::Error,
    },
    /// The finished file could not be moved to its name.
    #[error("{file}: cannot move the finished file into place: {cause}")]
    Rename {
        /// The file.
        file: String,
        /// Why.
        cause: std::io::Error,
    },
}

/// Writes `rows` as a CSV with a header to a `.partial` file beside `path`
/// and renames it to `path` only when every row is written; on any failure
/// the partial file is removed and nothing is left under `path`.
pub fn write_csv<T: serde::Serialize>(
    path: &Path,
    rows: impl IntoIterator<Item = T>,
) -> Result<(), WriteError> {
    let file = path.display().to_string();
    let partial = partial_path(path);
    let write = || -> Result<(), csv::Error> {
        let mut w = csv::Writer::from_path(&partial)?;
        for r in rows {
            w.serialize(r)?;
        }
        w.flush()?;
        Ok(())
    };
    let result = write()
        .map_err(|cause| WriteError::Write {
            file: file.clone(),
            cause,
        })
        .and_then(|()| {
            std::fs::rename(&partial, path).map_err(|cause| WriteError::Rename {
                file: file.clone(),
                cause,
            })
        });
    if result.is_err() {
        let _ = std::fs::remove_file(&partial);
    }
    result
}
