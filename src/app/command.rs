//! The command surface: every command as data ([`Command`], parsed by clap
//! from the command line's words) and the one function that runs it
//! ([`execute`]), answering with the report as text and as JSON and with
//! its status. The command line (`main.rs`) and the Python package are
//! both thin over it: neither runs a command, decides a verdict or renders
//! a report of its own.

use super::{
    AppError, CalibrateRequest, CalibrateResult, FkRequest, IkRequest, InitRequest, Inputs,
    MergeRequest, ReachRequest, RunRequest, ServeRequest, SimulateRequest, SweepRequest,
    ValidateRequest,
};
use clap::Subcommand;
use serde::Serialize;
use std::path::PathBuf;

/// A command of `needle-twin`, with its request.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// The main job: the scenario end to end (calibration, planning, physics, errors), with a summary, a results CSV and a recording.
    Run(RunRequest),
    /// Forward kinematics: the tip and every frame (markers included) in the robot frame.
    Fk(FkRequest),
    /// Inverse kinematics: the joint values that put the tip on a target.
    Ik(IkRequest),
    /// Ranges of motion the gland needs, derived from the geometry, beside the course notes' figures.
    Rom,
    /// Which part of the gland the robot reaches, what stops the rest, and the ranges the gland needs.
    Reach(ReachRequest),
    /// Robot-to-MRI calibration from markers: Monte Carlo of both methods, or from an observations file.
    Calibrate(Box<CalibrateRequest>),
    /// Execute IK solutions in the physics and measure where the simulated tip lands.
    Simulate(SimulateRequest),
    /// Stand in for the robot: serve navigation software (3D Slicer) over OpenIGTLink with the ProstateBRP robot protocol, moving the physics.
    Serve(Box<ServeRequest>),
    /// A design study: axes over scenario fields, each point the main job without a recording; tables as Parquet.
    Sweep(SweepRequest),
    /// Join the shards of a study (`sweep --shard I/N`) into the tables the unsharded study writes.
    Merge(MergeRequest),
    /// Summarise a recording: entities, timelines, final tip error per target.
    Inspect {
        /// The recording, or a run's results CSV (its run and whether its set of files matches its manifest).
        file: PathBuf,
        /// Also write its time series as Parquet tables in this folder (NAME.scalars, NAME.motion, NAME.events; docs/recordings.md).
        #[arg(long, value_name = "DIR")]
        export: Option<PathBuf>,
    },
    /// Re-run what a recording recorded and say whether the physics reproduces it exactly.
    Replay {
        /// The recording.
        file: PathBuf,
    },
    /// Validate a URDF as a needle guide.
    Check {
        /// The URDF file.
        file: PathBuf,
    },
    /// The range of every number a scenario, a flag or a study axis gives, and why (docs/limits.md's table).
    Limits,
    /// Every tissue parameter of the presets, with where its value comes from: measured, derived or free (docs/tissue.md's table).
    Params,
    /// Run the published experiments (assets/validation/published.toml) and hold the twin's errors against them; exit 1 when one misses.
    Validate(ValidateRequest),
    /// Write the built-in scenario, its URDF, the presets, the example study and the validation data into a folder, as files to edit.
    Init(InitRequest),
}

impl Command {
    /// Whether the command reads the scenario (`--scenario`, else the
    /// working folder's assets/scenario.toml, else the built-in one).
    pub fn reads_scenario(&self) -> bool {
        // `validate` of the published series reads the scenarios its data
        // file names; only `--measured` reads `--scenario`'s.
        if let Command::Validate(req) = self {
            return req.measured.is_some();
        }
        !matches!(
            self,
            Command::Sweep(_)
                | Command::Merge(_)
                | Command::Inspect { .. }
                | Command::Replay { .. }
                | Command::Check { .. }
                | Command::Limits
                | Command::Params
                | Command::Init(_)
        )
    }
}

/// How a command that answered ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Status {
    /// Done (exit code 0).
    Done,
    /// The answer is also a failure (exit code 1): a published figure the
    /// twin misses, a recording the physics does not reproduce, a set of
    /// files that does not match its manifest. `message` is said on stderr
    /// after the answer, and the JSON carries it as `error`.
    Failed {
        /// Why, when the report itself does not say it.
        message: Option<String>,
    },
}

/// A command's answer: its report, rendered as text or as `--json` prints
/// it only when asked (one of the two is wanted, and a large report's
/// other rendering would be work thrown away), and its status.
pub struct Outcome {
    answer: Box<dyn Answer>,
    /// Done, or an answer that is also a failure.
    pub status: Status,
}

/// A report with the ways to render it.
trait Answer {
    fn text(&self) -> String;
    fn json(&self) -> Result<String, AppError>;
}

/// `report`, its text `render`ing, and why it is a failure too, if it is.
struct Report<T, F> {
    report: T,
    render: F,
    failed: Option<String>,
}

impl<T: Serialize, F: Fn(&T) -> String> Answer for Report<T, F> {
    fn text(&self) -> String {
        (self.render)(&self.report)
    }

    /// Pretty JSON with its final newline; a failure's carries `error` and
    /// `exit_code` 1.
    fn json(&self) -> Result<String, AppError> {
        let Some(message) = &self.failed else {
            return pretty(&self.report);
        };
        let mut v = serde_json::to_value(&self.report).map_err(unserialisable)?;
        v["error"] = serde_json::json!(message);
        v["exit_code"] = serde_json::json!(1);
        pretty(&v)
    }
}

impl Outcome {
    /// The report as text.
    pub fn text(&self) -> String {
        self.answer.text()
    }

    /// The report as one pretty-printed JSON object, with its final newline.
    pub fn json(&self) -> Result<String, AppError> {
        self.answer.json()
    }

    /// The command line's exit code for this answer: 0, or 1 for a failure.
    pub fn exit_code(&self) -> u8 {
        match self.status {
            Status::Done => 0,
            Status::Failed { .. } => 1,
        }
    }

    /// A report, done.
    fn done<T: Serialize + 'static>(report: T, render: impl Fn(&T) -> String + 'static) -> Self {
        Self::verdict(report, None, render)
    }

    /// A report that is a failure too when `failed` says why.
    fn verdict<T: Serialize + 'static>(
        report: T,
        failed: Option<String>,
        render: impl Fn(&T) -> String + 'static,
    ) -> Self {
        let status = match &failed {
            None => Status::Done,
            Some(message) => Status::Failed {
                message: Some(message.clone()),
            },
        };
        Outcome {
            answer: Box::new(Report {
                report,
                render,
                failed,
            }),
            status,
        }
    }
}

fn unserialisable(e: serde_json::Error) -> AppError {
    AppError::Internal(format!("the report cannot be serialised: {e}"))
}

fn pretty<T: Serialize + ?Sized>(report: &T) -> Result<String, AppError> {
    Ok(serde_json::to_string_pretty(report).map_err(unserialisable)? + "\n")
}

/// Runs `command` on `inputs`; `progress` makes the progress bar of a
/// long command, given the unit it counts (`targets`, `trials`, `points`).
pub fn execute(
    inputs: &Inputs,
    command: Command,
    progress: &dyn Fn(&str) -> indicatif::ProgressBar,
) -> Result<Outcome, AppError> {
    Ok(match command {
        Command::Run(req) => Outcome::done(super::run(inputs, &req, &progress("targets"))?, |r| {
            r.render()
        }),
        Command::Fk(req) => Outcome::done(super::fk(inputs, &req)?, |r| r.render()),
        Command::Ik(req) => Outcome::done(super::ik(inputs, &req)?, |r| r.render()),
        Command::Rom => Outcome::done(super::rom(inputs)?, |r| r.render()),
        Command::Reach(req) => Outcome::done(super::reach(inputs, &req)?, |r| r.render()),
        Command::Calibrate(req) => calibrate(inputs, &req, &progress("trials"))?,
        Command::Simulate(req) => Outcome::done(super::simulate(inputs, &req)?, |r| r.render()),
        Command::Serve(req) => Outcome::done(super::serve(inputs, &req)?, |r| r.render()),
        Command::Sweep(req) => {
            Outcome::done(super::sweep(inputs, &req, &progress("points"))?, |r| {
                r.render()
            })
        }
        Command::Merge(req) => Outcome::done(super::merge(&req)?, |r| r.render()),
        Command::Inspect { file, export } => {
            let report = super::inspect(&file, export.as_deref())?;
            let failed = (!report.matches()).then(|| {
                format!(
                    "{}: its set of files does not match its manifest (files of different runs, or changed)",
                    file.display()
                )
            });
            Outcome::verdict(report, failed, |r| r.render())
        }
        Command::Replay { file } => {
            let report = super::replay(&file)?;
            let failed = (!report.reproduced).then(|| {
                format!(
                    "{}: the physics did not reproduce the recorded tips",
                    file.display()
                )
            });
            Outcome::verdict(report, failed, |r| r.render())
        }
        Command::Check { file } => Outcome::done(super::check(&file)?, |r| r.render()),
        Command::Limits => Outcome::done(crate::limits::RANGES, |_| crate::limits::markdown()),
        Command::Params => Outcome::done(crate::tissue::provenance::json(), |_| {
            crate::tissue::provenance::markdown()
        }),
        Command::Validate(req) => {
            // A published figure the twin misses is an answer: the table
            // says which, so there is nothing more to say on stderr.
            let report = super::validate(inputs, &req)?;
            let all_hold = report.all_hold;
            let mut outcome = Outcome::done(report, |r| r.render());
            if !all_hold {
                outcome.status = Status::Failed { message: None };
            }
            outcome
        }
        Command::Init(req) => Outcome::done(super::init(&req)?, |r| r.render()),
    })
}

/// `calibrate`: a study, a registration from observations, or the
/// observations written.
fn calibrate(
    inputs: &Inputs,
    req: &CalibrateRequest,
    bar: &indicatif::ProgressBar,
) -> Result<Outcome, AppError> {
    Ok(match super::calibrate(inputs, req, bar)? {
        CalibrateResult::Study(r) => Outcome::done(r, |r| r.render()),
        CalibrateResult::Observations(r) => Outcome::done(r, |r| r.render()),
        CalibrateResult::Frame(r) => Outcome::done(r, |r| r.render()),
        CalibrateResult::Scans(r) => Outcome::done(r, |r| r.render()),
        CalibrateResult::Written { file, observations } => {
            let text = format!("{file}: {observations} observations written\n");
            Outcome::done(
                serde_json::json!({ "file": file, "observations": observations }),
                move |_| text.clone(),
            )
        }
    })
}
