//! Why a study cannot be read, run into tables or written, and whose the
//! failure is ([`StudyError::class`]): `app` passes it on unchanged.

use crate::problem::{ExitClass, Located, Unwritten};

/// Why a study, its tables or its files failed.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// An input file (the study, a shard's table) is unusable.
    #[error(transparent)]
    Input(#[from] Located),
    /// The base scenario.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// A table or the plot could not be staged or moved into place.
    #[error(transparent)]
    Write(#[from] crate::files::WriteError),
    /// An output file that cannot be written.
    #[error(transparent)]
    Output(#[from] Unwritten),
    /// The program itself failed (a table that cannot be built from valid rows).
    #[error("{0}")]
    Internal(String),
}

impl StudyError {
    /// Bad input in `file`.
    pub fn input(file: impl std::fmt::Display, problem: impl std::fmt::Display) -> Self {
        StudyError::Input(Located::new(file, problem))
    }

    /// Whose the failure is: bad input stays bad input (exit 2), a table
    /// that cannot be written stays an output fault (exit 1).
    pub fn class(&self) -> ExitClass {
        match self {
            StudyError::Input(_) | StudyError::Scenario(_) => ExitClass::BadInput,
            StudyError::Write(_) | StudyError::Output(_) | StudyError::Internal(_) => {
                ExitClass::Fault
            }
        }
    }

    /// `file` could not be written.
    pub fn output(file: impl std::fmt::Display, problem: impl std::fmt::Display) -> Self {
        StudyError::Output(Unwritten::new(file, problem))
    }
}
