//! The needle-twin command line: argument parsing and output; no logic of its own.

use anyhow::Context as _;
use clap::{Parser, Subcommand, ValueEnum};
use nalgebra::Point3;
use needle_twin::geometry::point_m;
use needle_twin::kinematics::{JointValues, Kinematics};
use needle_twin::model::RobotModel;
use needle_twin::report::{CheckReport, FkReport, IkReport, RomReport};
use needle_twin::rom::{notes_figures, range_of_motion};
use needle_twin::scenario::Scenario;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The default scenario, relative to the repository root.
const DEFAULT_SCENARIO: &str = "assets/scenario.toml";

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
        #[arg(long, value_enum, default_value_t = TargetFrame::Robot)]
        frame: TargetFrame,
    },
    /// Ranges of motion the gland needs, derived from the geometry, beside the notes' figures.
    Rom,
    /// Validate a URDF as a needle guide.
    Check {
        /// The URDF file.
        file: PathBuf,
    },
}

#[derive(Copy, Clone, Debug, ValueEnum, PartialEq, Eq)]
enum TargetFrame {
    /// The robot frame.
    Robot,
    /// The MRI scanner frame (RAS).
    Mri,
}

/// A failure and the exit code it earns.
enum Failure {
    /// Bad input: the message names the file, field or argument. Exit 2.
    Input(anyhow::Error),
    /// A fault of the program itself. Exit 1.
    Internal(anyhow::Error),
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure::Input(e.into())
    }
}

type Outcome = Result<(), Failure>;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let json = cli.json;
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            let (code, e) = match f {
                Failure::Input(e) => (2, e),
                Failure::Internal(e) => (1, e),
            };
            let message = format!("{e:#}");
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

fn run(cli: Cli) -> Outcome {
    let ctx = Context {
        scenario: cli.scenario.clone(),
        urdf: cli.urdf.clone(),
    };
    let Some(command) = cli.command else {
        use clap::CommandFactory;
        let mut cmd = Cli::command();
        cmd.print_long_help()
            .map_err(|e| Failure::Internal(e.into()))?;
        return Ok(());
    };
    match command {
        Command::Fk {
            translation_mm,
            rotation_deg,
            insertion_mm,
        } => {
            finite_args(&[
                ("--translation-mm", translation_mm),
                ("--rotation-deg", rotation_deg),
                ("--insertion-mm", insertion_mm),
            ])?;
            let model = ctx.model()?;
            let q = JointValues::from_user(translation_mm, rotation_deg, insertion_mm);
            let check = Kinematics::new(&model).check_limits(&q);
            emit(
                cli.json,
                &FkReport::new(&model, &q, check),
                FkReport::render,
            )
        }
        Command::Ik { x, y, z, frame } => {
            finite_args(&[("X", x), ("Y", y), ("Z", z)])?;
            let model = ctx.model()?;
            let given = point_m([x, y, z]);
            let (robot_p, mri_p): (Point3<f64>, Option<Point3<f64>>) = match frame {
                TargetFrame::Robot => (given, None),
                TargetFrame::Mri => {
                    let scenario = ctx.scenario()?;
                    let robot_from_mri = scenario.mri_from_robot_true().inverse();
                    (robot_from_mri.apply(&given), Some(given))
                }
            };
            let sol = Kinematics::new(&model).ik(&robot_p);
            emit(
                cli.json,
                &IkReport::new(&robot_p, mri_p.as_ref(), &sol),
                IkReport::render,
            )
        }
        Command::Rom => {
            let scenario = ctx.scenario()?;
            let model = ctx.model_for(&scenario)?;
            let gland = scenario.gland();
            let rom = range_of_motion(&model, &gland)
                .with_context(|| format!("{}", scenario.path.display()))?;
            let notes = notes_figures(&model, gland.radius, scenario.rectal_wall_gap());
            let report = RomReport::new(&model, &gland, scenario.rectal_wall_gap(), &rom, &notes);
            emit(cli.json, &report, RomReport::render)
        }
        Command::Check { file } => {
            let model = RobotModel::from_file(&file)?;
            emit(cli.json, &CheckReport::new(&model), CheckReport::render)
        }
    }
}

/// Where the scenario and the URDF come from.
struct Context {
    scenario: Option<PathBuf>,
    urdf: Option<PathBuf>,
}

impl Context {
    fn scenario(&self) -> Result<Scenario, Failure> {
        let path = match &self.scenario {
            Some(p) => p.clone(),
            None => default_path(DEFAULT_SCENARIO),
        };
        Ok(Scenario::from_file(path)?)
    }

    fn model(&self) -> Result<RobotModel, Failure> {
        match &self.urdf {
            Some(p) => Ok(RobotModel::from_file(p)?),
            None => self.model_for(&self.scenario()?),
        }
    }

    fn model_for(&self, scenario: &Scenario) -> Result<RobotModel, Failure> {
        let path = self.urdf.clone().unwrap_or_else(|| scenario.urdf_path());
        Ok(RobotModel::from_file(path)?)
    }
}

/// A default path relative to the working directory, or else to the
/// repository the binary was built from, so that the defaults work from anywhere.
fn default_path(relative: &str) -> PathBuf {
    let here = Path::new(relative);
    if here.exists() {
        return here.to_path_buf();
    }
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join(relative);
    if built.exists() {
        built
    } else {
        here.to_path_buf()
    }
}

fn finite_args(args: &[(&str, f64)]) -> Outcome {
    for (name, v) in args {
        if !v.is_finite() {
            return Err(Failure::Input(anyhow::anyhow!(
                "argument {name}: must be a finite number, got {v}"
            )));
        }
    }
    Ok(())
}

fn emit<T: Serialize>(json: bool, report: &T, render: fn(&T) -> String) -> Outcome {
    if json {
        let text = serde_json::to_string_pretty(report).map_err(|e| Failure::Internal(e.into()))?;
        println!("{text}");
    } else {
        print!("{}", render(report));
    }
    Ok(())
}
