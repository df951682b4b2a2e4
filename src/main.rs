//! The needle-twin command line: argument parsing, output and exit codes.
//! Every command is a function of `needle_twin::app`.

use clap::{Parser, Subcommand};
use needle_twin::app::{
    self, AppError, CalibrateRequest, CalibrateResult, FkRequest, IkRequest, Inputs, MergeRequest,
    ReachRequest, RunRequest, ServeRequest, SimulateRequest, SweepRequest,
};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "needle-twin",
    version,
    about = "Digital twin of an MRI-guided 3-DoF prostate-biopsy needle guide",
    long_about = "Digital twin of an MRI-guided 3-DoF prostate-biopsy needle guide.\n\
                  Units at this surface: millimetres and degrees. Frames: robot (origin at the needle \
                  pivot at translation 0, z along the end effector, x towards the needle) and mri (RAS)."
)]
struct Cli {
    /// Print one JSON object on stdout instead of text.
    #[arg(long, global = true)]
    json: bool,

    /// The scenario file (gland, ground-truth registration, URDF path).
    #[arg(long, global = true, value_name = "FILE")]
    scenario: Option<PathBuf>,

    /// Use this URDF instead of the scenario's.
    #[arg(long, global = true, value_name = "FILE")]
    urdf: Option<PathBuf>,

    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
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
    Validate(app::ValidateRequest),
    /// Write the built-in scenario, its URDF, the presets, the example study and the validation data into a folder, as files to edit.
    Init(app::InitRequest),
}

impl Command {
    /// Whether the command reads the scenario (`--scenario`, else the
    /// working folder's assets/scenario.toml, else the built-in one).
    fn reads_scenario(&self) -> bool {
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

fn main() -> ExitCode {
    // Ctrl-C and SIGTERM: remove the partial outputs, then exit as a shell
    // expects of an interrupted command (128 + SIGINT).
    let _ = ctrlc::set_handler(|| needle_twin::files::exit_removing_partials(130));
    // Lossy: a path that is not UTF-8 is the parser's to judge, not a panic.
    let args: Vec<String> = std::env::args_os()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    let hint = app::triple_hint(&args);
    let json_asked = std::env::args_os().any(|a| a == "--json");
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // `--target 50 0 64`: what clap says of it ("unexpected argument
        // '0'") does not say what to do.
        Err(e) if e.kind() == clap::error::ErrorKind::UnknownArgument && hint.is_some() => {
            let hint = hint.unwrap_or_default();
            if json_asked {
                let v = serde_json::json!({ "error": hint, "exit_code": 2 });
                let _ = write_out(&format!("{v}\n"));
            }
            say_error(&hint);
            return ExitCode::from(2);
        }
        // --help and --version, and argument errors without --json, as clap says them.
        Err(e) if !e.use_stderr() || !json_asked => e.exit(),
        Err(e) => {
            let message = e.kind().to_string();
            let rendered = e.render().to_string();
            let detail = rendered.trim().trim_start_matches("error: ");
            let _ = write_out(&format!(
                "{}\n",
                serde_json::json!({ "error": detail, "kind": message, "exit_code": 2 })
            ));
            let _ = e.print();
            return ExitCode::from(2);
        }
    };
    let json = cli.json;
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Reported(code)) => ExitCode::from(code),
        Err(Failure::App(e)) => {
            let code = e.exit_code();
            let message = e.to_string();
            say_error(&message);
            if json {
                let v = serde_json::json!({ "error": message, "exit_code": code });
                // Nothing more can be said if stdout is gone too.
                let _ = write_out(&format!("{v}\n"));
            }
            ExitCode::from(code)
        }
    }
}

/// How a command failed.
enum Failure {
    /// An error still to be reported.
    App(AppError),
    /// Already reported on stdout and stderr: only the exit code is left.
    Reported(u8),
}

impl From<AppError> for Failure {
    fn from(e: AppError) -> Self {
        Failure::App(e)
    }
}

/// How a command ends: done, or a failure already said (with its exit code).
type Exit = Result<(), Failure>;

fn run(cli: Cli) -> Exit {
    let inputs = Inputs {
        scenario: cli.scenario.clone(),
        urdf: cli.urdf.clone(),
        loaded: None,
    };
    let json = cli.json;
    let command = cli
        .command
        .unwrap_or_else(|| Command::Run(RunRequest::default()));
    if command.reads_scenario()
        && let Some(note) = inputs.builtin_note()
    {
        say(&note);
    }
    match command {
        Command::Run(req) => emit(
            json,
            &app::run(&inputs, &req, &progress_bar(json, "targets"))?,
            |r| r.render(),
        ),
        Command::Fk(req) => emit(json, &app::fk(&inputs, &req)?, |r| r.render()),
        Command::Ik(req) => emit(json, &app::ik(&inputs, &req)?, |r| r.render()),
        Command::Rom => emit(json, &app::rom(&inputs)?, |r| r.render()),
        Command::Reach(req) => emit(json, &app::reach(&inputs, &req)?, |r| r.render()),
        Command::Calibrate(req) => {
            match app::calibrate(&inputs, &req, &progress_bar(json, "trials"))? {
                CalibrateResult::Study(r) => emit(json, &*r, |r| r.render()),
                CalibrateResult::Observations(r) => emit(json, &*r, |r| r.render()),
                CalibrateResult::Written { file, observations } => emit(
                    json,
                    &serde_json::json!({ "file": file, "observations": observations }),
                    |_| format!("{file}: {observations} observations written\n"),
                ),
            }
        }
        Command::Simulate(req) => emit(json, &app::simulate(&inputs, &req)?, |r| r.render()),
        Command::Serve(req) => emit(json, &app::serve(&inputs, &req)?, |r| r.render()),
        Command::Sweep(req) => emit(
            json,
            &app::sweep(&inputs, &req, &progress_bar(json, "points"))?,
            |r| r.render(),
        ),
        Command::Merge(req) => emit(json, &app::merge(&req)?, |r| r.render()),
        Command::Inspect { file, export } => inspect(json, &file, export.as_deref()),
        Command::Replay { file } => replay(json, &file),
        Command::Check { file } => emit(json, &app::check(&file)?, |r| r.render()),
        Command::Limits => emit(json, &needle_twin::limits::RANGES, |_| {
            needle_twin::limits::markdown()
        }),
        Command::Params => emit(json, &needle_twin::tissue::provenance::json(), |_| {
            needle_twin::tissue::provenance::markdown()
        }),
        Command::Validate(req) => validate(json, &inputs, &req),
        Command::Init(req) => emit(json, &app::init(&req)?, |r| r.render()),
    }
}

/// `validate`: a published figure the twin misses is an answer (exit 1),
/// not an error; the table says which.
fn validate(json: bool, inputs: &app::Inputs, req: &app::ValidateRequest) -> Exit {
    let report = app::validate(inputs, req)?;
    emit(json, &report, |r| r.render())?;
    if report.all_hold {
        Ok(())
    } else {
        Err(Failure::Reported(1))
    }
}

/// `replay`: a mismatch is the answer and a failure at once.
fn replay(json: bool, file: &Path) -> Exit {
    let report = app::replay(file)?;
    let failed = (!report.reproduced).then(|| {
        format!(
            "{}: the physics did not reproduce the recorded tips",
            file.display()
        )
    });
    emit_verdict(json, &report, failed, |r| r.render())
}

/// `inspect`: a file whose set does not match its manifest is reported
/// and fails with exit code 1, as `replay`'s mismatch does.
fn inspect(json: bool, file: &Path, export: Option<&Path>) -> Exit {
    let report = app::inspect(file, export)?;
    let failed = (!report.matches()).then(|| {
        format!(
            "{}: its set of files does not match its manifest (files of different runs, or changed)",
            file.display()
        )
    });
    emit_verdict(json, &report, failed, |r| r.render())
}

/// Prints a report that is an answer and, when `failed` says why, a
/// failure at once: one JSON object carries both (`error`, `exit_code`
/// 1), the text is followed by the error on stderr, and the exit code is 1.
fn emit_verdict<T: Serialize>(
    json: bool,
    report: &T,
    failed: Option<String>,
    render: impl Fn(&T) -> String,
) -> Exit {
    let Some(message) = failed else {
        return emit(json, report, render);
    };
    let mut v = serde_json::to_value(report)
        .map_err(|e| AppError::Internal(format!("the report cannot be serialised: {e}")))?;
    v["error"] = serde_json::json!(message);
    v["exit_code"] = serde_json::json!(1);
    emit(json, &v, |_| render(report))?;
    say_error(&message);
    Err(Failure::Reported(1))
}

/// A progress bar on stderr, drawn only when stderr is a terminal and the
/// output is not JSON; the command sets its length.
fn progress_bar(json: bool, unit: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal as _;
    if json || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(0);
    if let Ok(style) = indicatif::ProgressStyle::with_template(&format!(
        "{{bar:40}} {{pos}}/{{len}} {unit} {{elapsed}} (eta {{eta}})"
    )) {
        bar.set_style(style);
    }
    bar
}

/// Prints `report`: pretty JSON with `--json`, else its text. A closed pipe
/// or a full disk ends the command with exit 1 and a word on stderr, never a
/// panic.
fn emit<T: Serialize>(json: bool, report: &T, render: impl Fn(&T) -> String) -> Exit {
    let text = if json {
        let text = serde_json::to_string_pretty(report)
            .map_err(|e| AppError::Internal(format!("the report cannot be serialised: {e}")))?;
        text + "\n"
    } else {
        render(report)
    };
    write_out(&text).map_err(|e| {
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            say_error(&format!("cannot write the output: {e}"));
        }
        Failure::Reported(1)
    })
}

/// Writes `text` to stdout and flushes it.
fn write_out(text: &str) -> std::io::Result<()> {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())?;
    out.flush()
}

/// `error: message` on stderr, if stderr is still there.
fn say_error(message: &str) {
    say(&format!("error: {message}"));
}

/// A line on stderr, if stderr is still there.
fn say(line: &str) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stderr().lock(), "{line}");
}
