//! The command line: the global flags around [`Command`], the outcome
//! printed as text or `--json`, progress bars, exit codes and the Ctrl-C
//! handler. `src/main.rs` is only a call of [`main`].

use super::{self as app, AppError, Command, Inputs, RunRequest, Status};
use clap::Parser;
use std::path::PathBuf;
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

/// Runs the command line of this process: parses its arguments, runs the
/// command and says how it ended. It installs the process's Ctrl-C and
/// SIGTERM handler, so it is for a program's `main`, called once.
pub fn main() -> ExitCode {
    // Ctrl-C and SIGTERM: remove the partial outputs, then exit as a shell
    // expects of an interrupted command (128 + SIGINT).
    let _ = crate::files::remove_partials_on_interrupt();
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
                let v = serde_json::json!({ "error": hint, "kind": e.kind().to_string(), "exit_code": 2 });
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
    let outcome = app::execute(&inputs, command, &|unit| progress_bar(json, unit))?;
    let text = if json {
        outcome.json()?
    } else {
        outcome.text()
    };
    write_out(&text).map_err(|e| {
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            say_error(&format!("cannot write the output: {e}"));
        }
        Failure::Reported(1)
    })?;
    let code = outcome.exit_code();
    match outcome.status {
        Status::Done => Ok(()),
        Status::Failed { message } => {
            if let Some(message) = message {
                say_error(&message);
            }
            Err(Failure::Reported(code))
        }
    }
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
