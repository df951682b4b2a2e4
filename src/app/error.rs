//! The error of a command, and its class: bad input (exit 2) or a fault of
//! the program or its environment while writing outputs (exit 1).

pub use crate::problem::ExitClass;
use crate::problem::Located;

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
    /// An input file is unusable (an observations file, a registration;
    /// the problem names the file, and the line and field where known).
    #[error(transparent)]
    Input(#[from] Located),
    /// The URDF.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    /// The scenario.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// The campaign's targets or calibration.
    #[error(transparent)]
    Campaign(#[from] crate::campaign::CampaignError),
    /// The physics settings.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// A recording that cannot be read.
    #[error(transparent)]
    Read(#[from] crate::record::ReadError),
    /// A recording that cannot be written.
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
    /// A study: its class is its own.
    #[error(transparent)]
    Study(#[from] crate::study::StudyError),
    /// A results or observations file that cannot be written.
    #[error(transparent)]
    Write(#[from] crate::files::WriteError),
    /// An output file that cannot be written.
    #[error(transparent)]
    Output(#[from] crate::problem::Unwritten),
    /// The program itself failed (a report that cannot be serialised, a
    /// study that failed on valid input).
    #[error("{0}")]
    Internal(String),
}

impl AppError {
    /// The process exit code: 2 for bad input, 1 for a fault of the program
    /// or of writing its outputs.
    pub fn exit_code(&self) -> u8 {
        self.class().code()
    }

    /// Whose the failure is: the input's or the program's. Every variant
    /// is named, so a new one must be given its class.
    pub fn class(&self) -> ExitClass {
        match self {
            AppError::Argument { .. }
            | AppError::Usage(_)
            | AppError::Input { .. }
            | AppError::Model(_)
            | AppError::Scenario(_)
            | AppError::Campaign(_)
            | AppError::Sim(_)
            | AppError::Read(_) => ExitClass::BadInput,
            AppError::Study(e) => e.class(),
            AppError::Record(_)
            | AppError::Write(_)
            | AppError::Output(_)
            | AppError::Internal(_) => ExitClass::Fault,
        }
    }

    /// Bad input in `file`.
    pub fn input(file: impl std::fmt::Display, problem: impl std::fmt::Display) -> Self {
        AppError::Input(Located::new(file, problem))
    }
}

/// A bad argument.
pub(crate) fn argument(arg: &str, problem: impl std::fmt::Display) -> AppError {
    AppError::Argument {
        arg: arg.to_string(),
        problem: problem.to_string(),
    }
}

/// `value` of argument `name` within `1..=max`.
pub(crate) fn count(name: &str, value: usize, max: usize) -> Result<(), AppError> {
    if value == 0 {
        return Err(argument(name, "must be at least 1"));
    }
    if value > max {
        return Err(argument(name, format!("at most {max}, got {value}")));
    }
    Ok(())
}

/// Every `(name, value)` finite, or the first that is not, as a bad argument.
pub(crate) fn finite(args: &[(&str, f64)]) -> Result<(), AppError> {
    match args.iter().find(|(_, v)| !v.is_finite()) {
        Some((name, v)) => Err(argument(name, format!("must be a finite number, got {v}"))),
        None => Ok(()),
    }
}

/// `value` of the flag that sets `range`'s quantity within that range, or
/// a bad argument naming the flag, the range and why.
pub(crate) fn in_range(range: &crate::limits::Range, value: f64) -> Result<(), AppError> {
    match range.flags.first() {
        Some(flag) => range.check(&[value]).map_err(|p| argument(flag, p)),
        None => Err(AppError::Internal(format!(
            "{} is set by no flag",
            range.name
        ))),
    }
}
