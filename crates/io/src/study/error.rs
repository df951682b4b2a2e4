//! Why a study cannot be read, run into tables or written: the same classes
//! as the commands' errors (bad input, a fault writing outputs), so that
//! `app` passes them on unchanged.

/// Why a study, its tables or its files failed.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// An input file (the study, a shard's table) is unusable.
    #[error("{file}: {problem}")]
    Input {
        /// The file.
        file: String,
        /// What is wrong, naming the line and field where known.
        problem: String,
    },
    /// The base scenario.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// A table or the plot could not be staged or moved into place.
    #[error(transparent)]
    Write(#[from] crate::files::WriteError),
    /// An output file that cannot be written.
    #[error("{file}: {problem}")]
    Output {
        /// The file.
        file: String,
        /// What failed.
        problem: String,
    },
    /// The program itself failed (a table that cannot be built from valid rows).
    #[error("{0}")]
    Internal(String),
}

impl StudyError {
    /// Bad input in `file`.
    pub fn input(file: impl std::fmt::Display, problem: impl std::fmt::Display) -> Self {
        StudyError::Input {
            file: file.to_string(),
            problem: problem.to_string(),
        }
    }

    /// `file` could not be written.
    pub fn output(file: impl std::fmt::Display, problem: impl std::fmt::Display) -> Self {
        StudyError::Output {
            file: file.to_string(),
            problem: problem.to_string(),
        }
    }
}
