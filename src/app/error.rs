//! The error of a command, and its class: bad input (exit 2) or a fault of
//! the program or its environment while writing outputs (exit 1).

/// Why a command failed.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// A command-line argument is unusable.
    #[error("argument {arg}: {problem}")]
    Argument {
        /// The argument, as typed (`--trials`, `X`).
        arg: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The command was given nothing to do, or contradictory instructions.
    #[error("{0}")]
    Usage(String),
    /// An input file is unusable (the message names the file and field).
    #[error("{file}: {problem}")]
    Input {
        /// The file.
        file: String,
        /// What is wrong, naming the line and field where known.
        problem: String,
    },
    /// The URDF.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    /// The scenario.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// The campaign's targets or calibration.
    #[error(transparent)]
    Campaign(#[from] crate::campaign::CampaignError),
    /// An observations file.
    #[error(transparent)]
    Observations(#[from] crate::calibration::ObservationsError),
    /// The physics settings.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// A recording that cannot be read.
    #[error(transparent)]
    Read(#[from] crate::record::ReadError),
    /// A recording that cannot be written.
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
    /// A results or observations file that cannot be written.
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
    /// The program itself failed (a report that cannot be serialised, a
    /// study that failed on valid input).
    #[error("{0}")]
    Internal(String),
}

impl AppError {
    /// The process exit code: 2 for bad input, 1 for a fault of the program
    /// or of writing its outputs.
    pub fn exit_code(&self) -> u8 {
        match self {
            AppError::Record(_)
            | AppError::Write(_)
            | AppError::Output { .. }
            | AppError::Internal(_) => 1,
            _ => 2,
        }
    }

    /// Bad input in `file`.
    pub fn input(file: impl std::fmt::Display, problem: impl std::fmt::Display) -> Self {
        AppError::Input {
            file: file.to_string(),
            problem: problem.to_string(),
        }
    }
}

/// A bad argument.
pub fn argument(arg: &str, problem: impl std::fmt::Display) -> AppError {
    AppError::Argument {
        arg: arg.to_string(),
        problem: problem.to_string(),
    }
}

/// Every `(name, value)` finite, or the first that is not, as a bad argument.
pub fn finite(args: &[(&str, f64)]) -> Result<(), AppError> {
    match args.iter().find(|(_, v)| !v.is_finite()) {
        Some((name, v)) => Err(argument(name, format!("must be a finite number, got {v}"))),
        None => Ok(()),
    }
}
