//! Output files written completely or not at all.
//!
//! Every output is written to a partial file of its own (`NAME.<pid>-<n>.partial`,
//! so that two runs writing one path never share one) and renamed to its name
//! only once it, and every file written with it, is complete ([`Staged`]).
//! The partial files alive are registered, so that an interrupted run
//! (SIGINT, SIGTERM) removes them before it exits, once a program's `main`
//! has asked for it ([`remove_partials_on_interrupt`]); a library user (the
//! Python extension) keeps its host's own signal handling.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
static NEXT: AtomicUsize = AtomicUsize::new(0);
/// The folders outputs are being written into that did not exist before
/// ([`NewFolders`]), deepest first.
static NEW_FOLDERS: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn unregister(p: &Path) {
    if let Ok(mut live) = LIVE.lock() {
        live.retain(|q| q != p);
    }
}

/// Where a file for `path` is written before it is complete: beside it,
/// unique to this process and call, and registered for removal on a signal.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut p = path.as_os_str().to_owned();
    p.push(format!(
        ".{}-{}.partial",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    ));
    let p = PathBuf::from(p);
    if let Ok(mut live) = LIVE.lock() {
        live.push(p.clone());
    }
    p
}

/// Removes a partial file and forgets it.
pub fn discard_partial(p: &Path) {
    let _ = std::fs::remove_file(p);
    unregister(p);
}

/// Makes Ctrl-C and SIGTERM remove every partial file and new folder this
/// process still has, then exit as a shell expects of an interrupted
/// command (130, 128 + SIGINT). For a program's `main`, once: the handler
/// is the process's.
pub fn remove_partials_on_interrupt() -> Result<(), String> {
    ctrlc::set_handler(|| exit_removing_partials(130)).map_err(|e| e.to_string())
}

/// Removes every partial file this process still has and exits with
/// `code` (an interrupted run). The registry stays locked until the exit,
/// so that no other thread starts a partial file after the removal.
fn exit_removing_partials(code: i32) -> ! {
    let live = LIVE.lock();
    if let Ok(live) = &live {
        for p in live.iter() {
            let _ = std::fs::remove_file(p);
        }
    }
    if let Ok(folders) = NEW_FOLDERS.lock() {
        remove_empty(&folders);
    }
    std::process::exit(code)
}

/// Removes each of `folders` that is empty, in order (deepest first, so
/// that a parent is empty once its new children are gone).
fn remove_empty(folders: &[PathBuf]) {
    for d in folders {
        let _ = std::fs::remove_dir(d);
    }
}

/// The folders that writing into `dir` will create, for outputs written
/// before the run has finished (a recording written while the physics
/// runs): a run that fails ([`Drop`]) or is interrupted
/// ([`remove_partials_on_interrupt`]) before it keeps them leaves each folder it
/// created removed again, when empty.
#[derive(Debug)]
pub struct NewFolders {
    folders: Vec<PathBuf>,
}

impl NewFolders {
    /// Those of `dir` and its parents that do not exist yet, registered.
    pub fn before_writing_into(dir: &Path) -> Self {
        Self::before_writing_into_all(&[dir])
    }

    /// Those of `dirs` and their parents that do not exist yet, registered,
    /// the deepest first (so that each is empty when its turn comes).
    pub fn before_writing_into_all(dirs: &[&Path]) -> Self {
        let mut folders: Vec<PathBuf> = dirs
            .iter()
            .flat_map(|dir| {
                dir.ancestors()
                    .filter(|d| !d.as_os_str().is_empty())
                    .take_while(|d| !d.exists())
                    .map(Path::to_path_buf)
            })
            .collect();
        folders.sort_by_key(|d| std::cmp::Reverse(d.components().count()));
        folders.dedup();
        if let Ok(mut all) = NEW_FOLDERS.lock() {
            all.extend(folders.iter().cloned());
        }
        Self { folders }
    }

    /// The run's outputs are in place: the folders stay.
    pub fn keep(mut self) {
        self.forget();
        self.folders.clear();
    }

    /// Unregisters these folders, once each: another run of this process
    /// may have registered the same ones.
    fn forget(&mut self) {
        if let Ok(mut all) = NEW_FOLDERS.lock() {
            for d in &self.folders {
                if let Some(at) = all.iter().position(|a| a == d) {
                    all.remove(at);
                }
            }
        }
    }
}

impl Drop for NewFolders {
    fn drop(&mut self) {
        if self.folders.is_empty() {
            return;
        }
        self.forget();
        remove_empty(&self.folders);
    }
}

/// Whether `name` is a partial file's (see [`partial_path`]).
pub(crate) fn is_partial(name: &str) -> bool {
    name.ends_with(".partial")
}

/// Removes the partial files in `dir` that an earlier run, killed without
/// a chance to clean up (SIGKILL, a lost node), left there.
pub fn remove_stale_partials(dir: &Path) {
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        if is_partial(&e.file_name().to_string_lossy()) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// `bytes` written to `path` durably: to a partial file, synced to disk,
/// renamed into place, and the rename synced with its folder. A kill at
/// any instant leaves the whole file at `path` or none.
pub fn write_durable(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let fail = |cause: std::io::Error| WriteError::Io {
        file: path.display().to_string(),
        cause,
    };
    let partial = partial_path(path);
    let written = std::fs::File::create(&partial).and_then(|mut f| {
        std::io::Write::write_all(&mut f, bytes)?;
        f.sync_all()
    });
    if let Err(cause) = written {
        discard_partial(&partial);
        return Err(fail(cause));
    }
    commit_all(vec![Staged::new(partial, path.to_path_buf())])?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::File::open(dir)
            .and_then(|d| d.sync_all())
            .map_err(fail)?;
    }
    Ok(())
}

/// A complete file under its partial name, waiting to be renamed with the
/// others of its run; dropped uncommitted, it is removed.
#[derive(Debug)]
pub struct Staged {
    partial: PathBuf,
    path: PathBuf,
    committed: bool,
}

impl Staged {
    /// `partial`, complete, to become `path`.
    pub fn new(partial: PathBuf, path: PathBuf) -> Self {
        Self {
            partial,
            path,
            committed: false,
        }
    }

    /// The final name.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Where it is until it is committed.
    pub fn partial(&self) -> &Path {
        &self.partial
    }

    /// Moves it to its name.
    pub fn commit(mut self) -> Result<PathBuf, std::io::Error> {
        std::fs::rename(&self.partial, &self.path)?;
        unregister(&self.partial);
        self.committed = true;
        Ok(self.path.clone())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.committed {
            discard_partial(&self.partial);
        }
    }
}

/// Moves every staged file to its name, once all of them are complete. A
/// name that is a folder is refused before anything moves; a rename that
/// fails anyway removes those already moved and the rest, so that a run
/// leaves all its files or none.
pub fn commit_all(staged: Vec<Staged>) -> Result<Vec<PathBuf>, WriteError> {
    if let Some(s) = staged.iter().find(|s| s.path.is_dir()) {
        return Err(WriteError::Rename {
            file: s.path.display().to_string(),
            cause: std::io::Error::new(
                std::io::ErrorKind::IsADirectory,
                "a folder has the output's name",
            ),
        });
    }
    let mut out: Vec<PathBuf> = Vec::with_capacity(staged.len());
    for s in staged {
        let file = s.path.display().to_string();
        match s.commit() {
            Ok(p) => out.push(p),
            Err(cause) => {
                for p in &out {
                    let _ = std::fs::remove_file(p);
                }
                return Err(WriteError::Rename { file, cause });
            }
        }
    }
    Ok(out)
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
    /// The output cannot be written at all: found before any work.
    #[error("{file}: cannot be written (checked before starting): {cause}")]
    Unwritable {
        /// The file.
        file: String,
        /// Why.
        cause: std::io::Error,
    },
    /// A file written in the course of the work failed.
    #[error("{file}: cannot write: {cause}")]
    Io {
        /// The file.
        file: String,
        /// Why.
        cause: std::io::Error,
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

/// Checks, before any work is done, that `path` can be written: it is not
/// a folder, and the nearest folder above it that exists takes a new file
/// (a probe, created and removed at once). Nothing is left behind: the
/// missing folders are made only when the output is written.
pub fn check_writable(path: &Path) -> Result<(), WriteError> {
    let fail = |cause: std::io::Error| WriteError::Unwritable {
        file: path.display().to_string(),
        cause,
    };
    if path.is_dir() {
        return Err(fail(std::io::Error::new(
            std::io::ErrorKind::IsADirectory,
            "a folder has the output's name",
        )));
    }
    let mut dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    while !dir.exists() {
        match dir.parent().filter(|d| !d.as_os_str().is_empty()) {
            Some(p) => dir = p,
            None => {
                dir = Path::new(".");
                break;
            }
        }
    }
    if !dir.is_dir() {
        return Err(fail(std::io::Error::new(
            std::io::ErrorKind::NotADirectory,
            format!("{} is not a folder", dir.display()),
        )));
    }
    let probe = dir.join(format!(".needle-twin-probe.{}", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .map_err(|e| {
            fail(std::io::Error::new(
                e.kind(),
                format!("cannot create a file in {}: {e}", dir.display()),
            ))
        })?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Writes `rows` as a CSV with a header to a partial file beside `path`
/// and renames it to `path` only when every row is written; on any failure
/// the partial file is removed and nothing is left under `path`.
pub(crate) fn write_csv<T: serde::Serialize>(
    path: &Path,
    rows: impl IntoIterator<Item = T>,
) -> Result<(), WriteError> {
    let staged = stage_csv(path, rows)?;
    commit_all(vec![staged]).map(|_| ())
}

/// Writes `text` to `path` completely or not at all (a partial file renamed
/// once written).
pub fn write_text(path: &Path, text: &str) -> Result<(), WriteError> {
    // The folders `check_writable` found missing are made now; a write that
    // fails leaves none of them.
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
    let made = dir.map(NewFolders::before_writing_into);
    if let Some(d) = dir {
        std::fs::create_dir_all(d).map_err(|cause| WriteError::Io {
            file: path.display().to_string(),
            cause,
        })?;
    }
    let partial = partial_path(path);
    if let Err(e) = std::fs::write(&partial, text) {
        discard_partial(&partial);
        return Err(WriteError::Write {
            file: path.display().to_string(),
            cause: csv::Error::from(e),
        });
    }
    commit_all(vec![Staged::new(partial, path.to_path_buf())])?;
    if let Some(m) = made {
        m.keep();
    }
    Ok(())
}

/// `bytes` written to a partial file for `path`, to be committed with the rest.
pub fn stage_bytes(path: &Path, bytes: &[u8]) -> Result<Staged, WriteError> {
    let partial = partial_path(path);
    match std::fs::write(&partial, bytes) {
        Ok(()) => Ok(Staged::new(partial, path.to_path_buf())),
        Err(cause) => {
            discard_partial(&partial);
            Err(WriteError::Unwritable {
                file: path.display().to_string(),
                cause,
            })
        }
    }
}

/// Rows written as CSV to a partial file for `path`.
pub fn stage_csv<T: serde::Serialize>(
    path: &Path,
    rows: impl IntoIterator<Item = T>,
) -> Result<Staged, WriteError> {
    stage_commented_csv(path, "", rows)
}

/// Rows written as CSV to a partial file for `path`, after `comment` (whole
/// `# ...` lines, or nothing).
pub fn stage_commented_csv<T: serde::Serialize>(
    path: &Path,
    comment: &str,
    rows: impl IntoIterator<Item = T>,
) -> Result<Staged, WriteError> {
    let file = path.display().to_string();
    let partial = partial_path(path);
    let write = || -> Result<(), csv::Error> {
        use std::io::Write as _;
        let mut f = std::fs::File::create(&partial)?;
        f.write_all(comment.as_bytes())?;
        let mut w = csv::Writer::from_writer(f);
        for r in rows {
            w.serialize(r)?;
        }
        w.flush()?;
        Ok(())
    };
    match write() {
        Ok(()) => Ok(Staged::new(partial, path.to_path_buf())),
        Err(cause) => {
            discard_partial(&partial);
            Err(WriteError::Write { file, cause })
        }
    }
}
