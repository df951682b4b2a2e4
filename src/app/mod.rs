//! One function per command: a typed request in, its report out, and the
//! command surface over them ([`Command`], [`execute`]). The command line
//! (`main.rs`) and the Python package parse their words into a
//! [`Command`], print or return the [`Outcome`] and turn its status or an
//! [`AppError`] into an exit code; neither holds logic of its own.

pub(crate) mod args;
pub use args::triple_hint;
mod batch;
mod calibrate;
mod campaign;
pub mod cli;
mod command;
mod error;
mod export;
mod init;
mod inputs;
mod kinematics;
mod live;
mod measured;
mod provenance;
mod reach;
mod replay;
mod scans;
mod serve;
mod simulate;
mod sweep;
mod validate;
mod zframe;

pub(crate) use crate::limits::counts;
pub use crate::report::PLOT_PANEL;
pub use batch::{FkBatch, IkBatch, fk_batch, ik_batch};
pub use calibrate::{CalibrateRequest, CalibrateResult, Methods, calibrate};
pub use campaign::{RunRequest, results, run};
pub use command::{Command, Outcome, Status, execute};
pub use error::{AppError, ExitClass};
pub(crate) use error::{argument, finite, in_range};
pub use init::{InitReport, InitRequest, init};
pub use inputs::Inputs;
pub use kinematics::{FkRequest, IkRequest, check, fk, ik, rom};
pub use live::LiveViewer;
pub(crate) use provenance::{Provenance, program};
pub use reach::{ReachRequest, reach};
pub use replay::{Inspected, inspect, replay};
pub use serve::{ServeReport, ServeRequest, serve};
pub use simulate::{SimulateRequest, simulate};
pub use sweep::{MergeRequest, SweepRequest, merge, sweep};
pub use validate::{ValidateRequest, validate};
