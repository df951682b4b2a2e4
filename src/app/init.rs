//! `init [DIR]`: the built-in project files ([`crate::builtin`]) written
//! out as files to edit: a folder in which `needle-twin run` reads
//! `assets/scenario.toml` and gives the numbers the built-in scenario gives.

use super::AppError;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// `init`'s arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct InitRequest {
    /// The folder to write the project's files into (made when missing).
    #[arg(value_name = "DIR", default_value = ".")]
    pub dir: PathBuf,
    /// Replace the files of the same names already there (else nothing is written).
    #[arg(long)]
    pub force: bool,
}

impl Default for InitRequest {
    fn default() -> Self {
        Self {
            dir: PathBuf::from("."),
            force: false,
        }
    }
}

/// What `init` wrote.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct InitReport {
    /// The folder.
    pub dir: String,
    /// Each file written, as a path under `dir`.
    pub files: Vec<String>,
}

impl InitReport {
    /// The text report.
    pub fn render(&self) -> String {
        let mut s = format!("wrote {} files into {}:\n", self.files.len(), self.dir);
        for f in &self.files {
            s.push_str(&format!("  {f}\n"));
        }
        s.push_str(
            "run there: `needle-twin run` reads assets/scenario.toml, which names urdf/needle_guide.urdf\n",
        );
        s
    }
}

/// Writes every built-in file under `req.dir`: all of them or, when one is
/// already there (without `--force`) or cannot be written, none.
pub fn init(req: &InitRequest) -> Result<InitReport, AppError> {
    let paths: Vec<(PathBuf, &str)> = crate::builtin::FILES
        .iter()
        .map(|(name, text)| (req.dir.join(name), *text))
        .collect();
    if !req.force
        && let Some((there, _)) = paths.iter().find(|(p, _)| p.exists())
    {
        return Err(AppError::input(
            there.display(),
            "is already there: init writes nothing over a project's files (--force replaces them)",
        ));
    }
    for (p, _) in &paths {
        crate::files::check_writable(p)?;
    }
    let made = make_folders(&paths)?;
    let staged = paths
        .iter()
        .map(|(p, text)| crate::files::stage_bytes(p, text.as_bytes()))
        .collect::<Result<Vec<_>, _>>()?;
    crate::files::commit_all(staged)?;
    made.keep();
    Ok(InitReport {
        dir: req.dir.display().to_string(),
        files: crate::builtin::FILES
            .iter()
            .map(|(name, _)| name.to_string())
            .collect(),
    })
}

/// The folders the files go into, made (and removed again, when empty, if
/// the writing fails before the files are in place).
fn make_folders(paths: &[(PathBuf, &str)]) -> Result<crate::files::NewFolders, AppError> {
    let dirs: Vec<&Path> = paths.iter().filter_map(|(p, _)| p.parent()).collect();
    let made = crate::files::NewFolders::before_writing_into_all(&dirs);
    for d in dirs {
        std::fs::create_dir_all(d).map_err(|e| {
            AppError::Output(crate::problem::Unwritten::new(
                d.display(),
                format!("cannot make the folder: {e}"),
            ))
        })?;
    }
    Ok(made)
}
