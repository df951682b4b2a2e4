//! The needle-twin command line: argument parsing, output and exit codes.
//! Every command is a function of `needle_twin::app`.

use clap::{Parser, Subcommand};
use needle_twin::app::Methods;
use needle_twin::app::{
    self, AppError, CalibrateRequest, CalibrateResult, Inputs, ReachRequest, RunRequest,
    SimulateRequest,
};
use needle_twin::geometry::Sampling;
use needle_twin::reach::Limits;
use needle_twin::scenario::{GivenFrame, NoiseModelName};
use serde::Serialize;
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

#[derive(Subcommand, Debug)]
enum Command {
    /// The main job: the scenario end to end (calibration, planning, physics, errors), with a summary, a results CSV and a recording.
    Run {
        /// Random gland targets (default: the scenario's).
        #[arg(long, value_name = "N")]
        targets: Option<usize>,
        /// Seed (default: the scenario's).
        #[arg(long)]
        seed: Option<u64>,
        /// Folder for the results and the recording (default: the scenario's, `runs`).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Do not write a recording.
        #[arg(long)]
        no_record: bool,
        /// Logged steps per simulated second in the recording (default: the scenario's).
        #[arg(long, value_name = "HZ")]
        record_hz: Option<f64>,
    },
    /// Forward kinematics: the tip and every frame (markers included) in the robot frame.
    Fk {
        /// Translation along the robot z axis, mm.
        #[arg(long, allow_negative_numbers = true, value_name = "MM")]
        translation_mm: f64,
        /// Rotation about the robot z axis, degrees.
        #[arg(long, allow_negative_numbers = true, value_name = "DEG")]
        rotation_deg: f64,
        /// Needle insertion along the needle, mm.
        #[arg(long, allow_negative_numbers = true, value_name = "MM")]
        insertion_mm: f64,
    },
    /// Inverse kinematics: the joint values that put the tip on a target.
    Ik {
        /// Target x, mm.
        #[arg(allow_negative_numbers = true)]
        x: f64,
        /// Target y, mm.
        #[arg(allow_negative_numbers = true)]
        y: f64,
        /// Target z, mm.
        #[arg(allow_negative_numbers = true)]
        z: f64,
        /// The frame the target is given in (mri uses the scenario's mri_from_robot_true).
        #[arg(long, value_enum, default_value_t = GivenFrame::Robot)]
        frame: GivenFrame,
    },
    /// Ranges of motion the gland needs, derived from the geometry, beside the course notes' figures.
    Rom,
    /// Which part of the gland the robot reaches, what stops the rest, and the ranges the gland needs.
    Reach {
        /// Gland samples.
        #[arg(long, value_name = "N", default_value_t = 1_000_000)]
        samples: usize,
        /// Seed of the samples (default: the scenario's).
        #[arg(long)]
        seed: Option<u64>,
        /// How the samples are drawn.
        #[arg(long, value_enum, default_value_t = Sampling::Volume)]
        sampling: Sampling,
        /// The ranges of motion to hold the samples to.
        #[arg(long, value_enum, default_value_t = Limits::Urdf)]
        limits: Limits,
    },
    /// Robot-to-MRI calibration from markers: Monte Carlo of both methods, or from an observations file.
    Calibrate {
        /// Marker noise: the displacement (fixed) or its RMS (gaussian), mm (default: the scenario's `[markers]`, 1 mm).
        #[arg(long, value_name = "MM", allow_negative_numbers = true)]
        noise_mm: Option<f64>,
        /// The noise model (default: the scenario's `[markers]`, fixed).
        #[arg(long, value_enum)]
        noise_model: Option<NoiseModelName>,
        /// Monte Carlo trials.
        #[arg(long, value_name = "N", default_value_t = 10_000)]
        trials: usize,
        /// Seed (default: the scenario's).
        #[arg(long)]
        seed: Option<u64>,
        /// Which method(s).
        #[arg(long, value_enum, default_value_t = Methods::Both)]
        method: Methods,
        /// The markers that get noise, e.g. 1,2,3 (the course notes' choice; default: the scenario's `[markers]`, all four).
        #[arg(long, value_name = "LIST", value_parser = parse_markers)]
        noisy_markers: Option<[bool; 4]>,
        /// The step d of the pose sequence (translation and needle extension), mm (default: the scenario's `[markers]`, 10 mm).
        #[arg(long, value_name = "MM", allow_negative_numbers = true)]
        step_mm: Option<f64>,
        /// Gland targets (volume-uniform) over which TRE is measured, besides the centre.
        #[arg(long, value_name = "N", default_value_t = 100)]
        gland_targets: usize,
        /// Calibrate from this observations CSV instead of simulating.
        #[arg(long, value_name = "FILE", conflicts_with = "write_observations")]
        observations: Option<PathBuf>,
        /// Write one simulated observation set (the seed's first trial) as CSV, and stop.
        #[arg(long, value_name = "FILE")]
        write_observations: Option<PathBuf>,
        /// Record the calibration to this Rerun file (.rrd).
        #[arg(long, value_name = "FILE.rrd")]
        record: Option<PathBuf>,
    },
    /// Execute IK solutions in the physics and measure where the simulated tip lands.
    Simulate {
        /// A tip target in the robot frame, mm, as X,Y,Z (repeatable).
        #[arg(long = "target", value_name = "X,Y,Z", allow_hyphen_values = true, value_parser = parse_triple)]
        targets: Vec<[f64; 3]>,
        /// A CSV of tip targets in the robot frame with header x_mm,y_mm,z_mm.
        #[arg(long, value_name = "FILE")]
        targets_csv: Option<PathBuf>,
        /// N random targets in the scenario's gland, uniform in volume.
        #[arg(long, value_name = "N", default_value_t = 0)]
        random: usize,
        /// Seed of the random targets (default: the scenario's).
        #[arg(long)]
        seed: Option<u64>,
        /// Raw setpoints T,R,D (mm, deg, mm), run even beyond the limits (repeatable).
        #[arg(long = "joints", value_name = "T,R,D", allow_hyphen_values = true, value_parser = parse_triple)]
        joints: Vec<[f64; 3]>,
        /// Motor stiffness, 1/s^2 (damping follows as critical, 2 sqrt(k)).
        #[arg(long, value_name = "K")]
        stiffness: Option<f64>,
        /// Physics time step, ms.
        #[arg(long, value_name = "MS")]
        dt_ms: Option<f64>,
        /// Record the run to this Rerun file (.rrd).
        #[arg(long, value_name = "FILE.rrd")]
        record: Option<PathBuf>,
        /// Steps logged per simulated second in the recording (at least the physics rate: every step; default: the scenario's `[output]`, 100).
        #[arg(long, value_name = "HZ")]
        record_hz: Option<f64>,
    },
    /// Summarise a recording: entities, timelines, final tip error per target.
    Inspect {
        /// The recording.
        file: PathBuf,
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
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let json = cli.json;
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Reported(code)) => ExitCode::from(code),
        Err(Failure::App(e)) => {
            let code = e.exit_code();
            let message = e.to_string();
            eprintln!("error: {message}");
            if json {
                println!(
                    "{}",
                    serde_json::json!({ "error": message, "exit_code": code })
                );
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

type Outcome = Result<(), Failure>;

fn run(cli: Cli) -> Outcome {
    let inputs = Inputs {
        scenario: cli.scenario.clone(),
        urdf: cli.urdf.clone(),
    };
    let json = cli.json;
    let command = cli.command.unwrap_or(Command::Run {
        targets: None,
        seed: None,
        out: None,
        no_record: false,
        record_hz: None,
    });
    match command {
        Command::Run {
            targets,
            seed,
            out,
            no_record,
            record_hz,
        } => {
            let req = RunRequest {
                targets,
                seed,
                out,
                no_record,
                record_hz,
            };
            let summary = app::run(&inputs, &req, &progress_bar(json, "targets"))?;
            emit(json, &summary, |s| s.render())
        }
        Command::Fk {
            translation_mm,
            rotation_deg,
            insertion_mm,
        } => {
            let report = app::fk(&inputs, translation_mm, rotation_deg, insertion_mm)?;
            emit(json, &report, |r| r.render())
        }
        Command::Ik { x, y, z, frame } => {
            emit(json, &app::ik(&inputs, [x, y, z], frame)?, |r| r.render())
        }
        Command::Reach {
            samples,
            seed,
            sampling,
            limits,
        } => {
            let req = ReachRequest {
                samples,
                seed,
                sampling,
                limits,
            };
            emit(json, &app::reach(&inputs, &req)?, |r| r.render())
        }
        Command::Rom => emit(json, &app::rom(&inputs)?, |r| r.render()),
        Command::Calibrate {
            noise_mm,
            noise_model,
            trials,
            seed,
            method,
            noisy_markers,
            step_mm,
            gland_targets,
            observations,
            write_observations,
            record,
        } => {
            let req = CalibrateRequest {
                noise_mm,
                noise_model,
                trials,
                seed,
                methods: method,
                noisy_markers,
                step_mm,
                gland_targets,
                observations,
                write_observations,
                record,
            };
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
        Command::Simulate {
            targets,
            targets_csv,
            random,
            seed,
            joints,
            stiffness,
            dt_ms,
            record,
            record_hz,
        } => {
            let req = SimulateRequest {
                targets,
                targets_csv,
                random,
                seed,
                joints,
                stiffness,
                dt_ms,
                record,
                record_hz,
            };
            emit(json, &app::simulate(&inputs, &req)?, |r| r.render())
        }
        Command::Inspect { file } => emit(json, &app::inspect(&file)?, |r| r.render()),
        Command::Replay { file } => {
            let report = app::replay(&file)?;
            if report.reproduced {
                return emit(json, &report, |r| r.render());
            }
            // A mismatch is the answer and a failure at once: one JSON object
            // carries both, and the exit code is 1.
            let message = format!(
                "{}: the physics did not reproduce the recorded tips",
                file.display()
            );
            let mut v = serde_json::to_value(&report)
                .map_err(|e| AppError::Internal(format!("the report cannot be serialised: {e}")))?;
            v["error"] = serde_json::json!(message);
            v["exit_code"] = serde_json::json!(1);
            emit(json, &v, |_| report.render())?;
            eprintln!("error: {message}");
            Err(Failure::Reported(1))
        }
        Command::Check { file } => emit(json, &app::check(&file)?, |r| r.render()),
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

/// A marker list like `1,2,3` as a mask over markers 1..4.
fn parse_markers(s: &str) -> Result<[bool; 4], String> {
    let mut out = [false; 4];
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let k: usize = part
            .parse()
            .map_err(|_| format!("'{part}' is not a marker number 1..4"))?;
        if !(1..=4).contains(&k) {
            return Err(format!("marker {k} does not exist: markers are 1..4"));
        }
        out[k - 1] = true;
    }
    Ok(out)
}

/// `X,Y,Z` as three finite numbers.
fn parse_triple(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("expected three comma-separated numbers, got '{s}'"));
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p.parse::<f64>().map_err(|e| format!("'{p}': {e}"))?;
        if !o.is_finite() {
            return Err(format!("'{p}' is not a finite number"));
        }
    }
    Ok(out)
}

/// Prints `report`: pretty JSON with `--json`, else its text.
fn emit<T: Serialize>(json: bool, report: &T, render: impl Fn(&T) -> String) -> Outcome {
    if json {
        let text = serde_json::to_string_pretty(report)
            .map_err(|e| AppError::Internal(format!("the report cannot be serialised: {e}")))?;
        println!("{text}");
    } else {
        print!("{}", render(report));
    }
    Ok(())
}
