//! Output files written completely or not at all.

use std::path::{Path, PathBuf};

/// `path` with `.partial` appended: where a file is written before it is complete.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut p = path.as_os_str().to_owned();
    p.push(".partial");
    PathBuf::from(p)
}

/// Runs `write` on a `.partial` file beside `path` and renames it to `path`
/// only when `write` succeeded; on any failure the partial file is removed
/// and nothing is left under `path`.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), String> {
    let partial = partial_path(path);
    let result =
        write(&partial).and_then(|()| std::fs::rename(&partial, path).map_err(|e| e.to_string()));
    if result.is_err() {
        let _ = std::fs::remove_file(&partial);
    }
    result
}
