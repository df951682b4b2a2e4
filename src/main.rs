//! The needle-twin command line: argument parsing and output; no logic of its own.

use anyhow::Context as _;
use clap::{Parser, Subcommand, ValueEnum};
use nalgebra::Point3;
use needle_twin::calibration::file::{
    read_observations, write_observations as write_observations_csv,
};
use needle_twin::calibration::study::{Method, StudyConfig};
use needle_twin::calibration::{self, Noise, least_squares, observe, s5_poses, stepwise};
use needle_twin::campaign;
use needle_twin::collision::{Assessment, Scene};
use needle_twin::geometry::{Sampling, point_m, sample_in_gland};
use needle_twin::kinematics::{IkSolution, JointValues, Kinematics};
use needle_twin::model::RobotModel;
use needle_twin::reach::{Ranges, ReachConfig, analyse, place_spans};
use needle_twin::record::sim::Sampler;
use needle_twin::record::sim::{
    ReplayReport, SimProvenance, SimSettings, plan_entries, simulate_recorded,
};
use needle_twin::record::{self, Recorder};
use needle_twin::report::calibration::{CalibrateReport, ObservationsReport};
use needle_twin::report::campaign::{CampaignSummary, TargetRow, write_csv};
use needle_twin::report::inspect::InspectReport;
use needle_twin::report::reach::ReachReport;
use needle_twin::report::{CheckReport, FkReport, IkReport, RomReport};
use needle_twin::report::{SimReport, SimTargetReport};
use needle_twin::rom::{notes_figures, range_of_motion, urdf_interval};
use needle_twin::scenario::Scenario;
use needle_twin::sim::{ControlConfig, Planned, simulate};
use rand::SeedableRng;
use rand::rngs::StdRng;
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
        #[arg(long, value_enum, default_value_t = TargetFrame::Robot)]
        frame: TargetFrame,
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
        #[arg(long, value_enum, default_value_t = SamplingArg::Volume)]
        sampling: SamplingArg,
        /// The ranges of motion to hold the samples to.
        #[arg(long, value_enum, default_value_t = LimitsArg::Urdf)]
        limits: LimitsArg,
    },
    /// Robot-to-MRI calibration from markers: Monte Carlo of both methods, or from an observations file.
    Calibrate {
        /// Marker noise: the displacement (fixed) or its RMS (gaussian), mm.
        #[arg(
            long,
            value_name = "MM",
            default_value_t = 1.0,
            allow_negative_numbers = true
        )]
        noise_mm: f64,
        /// The noise model.
        #[arg(long, value_enum, default_value_t = NoiseArg::Fixed)]
        noise_model: NoiseArg,
        /// Monte Carlo trials.
        #[arg(long, value_name = "N", default_value_t = 10_000)]
        trials: usize,
        /// Seed (default: the scenario's).
        #[arg(long)]
        seed: Option<u64>,
        /// Which method(s).
        #[arg(long, value_enum, default_value_t = MethodArg::Both)]
        method: MethodArg,
        /// The markers that get noise, e.g. 1,2,3 (the course notes' choice).
        #[arg(long, value_name = "LIST", default_value = "1,2,3,4", value_parser = parse_markers)]
        noisy_markers: [bool; 4],
        /// The step d of the pose sequence (translation and needle extension), mm.
        #[arg(
            long,
            value_name = "MM",
            default_value_t = 10.0,
            allow_negative_numbers = true
        )]
        step_mm: f64,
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
        /// Steps logged per simulated second in the recording (at least the physics rate: every step).
        #[arg(long, value_name = "HZ", default_value_t = 100.0)]
        record_hz: f64,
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

#[derive(Copy, Clone, Debug, ValueEnum, PartialEq, Eq)]
enum SamplingArg {
    /// Uniform in volume (distance R cbrt(u)).
    Volume,
    /// The course notes' sampling: distance uniform in [0, R], which crowds the centre.
    UniformLength,
}

#[derive(Copy, Clone, Debug, ValueEnum, PartialEq, Eq)]
enum NoiseArg {
    /// Exactly the given displacement in a uniformly random direction (the course notes').
    Fixed,
    /// Isotropic Gaussian with the given RMS displacement.
    Gaussian,
}

#[derive(Copy, Clone, Debug, ValueEnum, PartialEq, Eq)]
enum MethodArg {
    /// The course notes' six-step procedure.
    Stepwise,
    /// Least-squares rigid registration over all markers and poses.
    LeastSquares,
    /// Both, side by side.
    Both,
}

#[derive(Copy, Clone, Debug, ValueEnum, PartialEq, Eq)]
enum LimitsArg {
    /// The URDF's joint limits.
    Urdf,
    /// The closed-form ranges the gland needs (as `rom` derives them).
    Derived,
    /// The course notes' spans (2 R, 2 atan(R / D), (r + gap + 2 R) / sin a), placed to reach the most.
    Seed,
}

impl LimitsArg {
    fn name(self) -> &'static str {
        match self {
            LimitsArg::Urdf => "urdf",
            LimitsArg::Derived => "derived",
            LimitsArg::Seed => "seed",
        }
    }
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
    /// Already reported on stdout and stderr: only the exit code is left.
    Reported(u8),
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
                Failure::Reported(code) => return ExitCode::from(code),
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
        } => run_campaign(&ctx, cli.json, targets, seed, out, no_record, record_hz),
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
            let scenario = ctx.scenario()?;
            let model = ctx.model_for(&scenario)?;
            let given = point_m([x, y, z]);
            let (robot_p, mri_p): (Point3<f64>, Option<Point3<f64>>) = match frame {
                TargetFrame::Robot => (given, None),
                TargetFrame::Mri => {
                    let robot_from_mri = scenario.mri_from_robot_true().inverse();
                    (robot_from_mri.apply(&given), Some(given))
                }
            };
            let scene = Scene::new(&model, scenario.gland(), scenario.rectal_wall_gap());
            let a = scene.assess_target(&scene.rest(), &robot_p);
            emit(
                cli.json,
                &IkReport::new(&robot_p, mri_p.as_ref(), &a),
                IkReport::render,
            )
        }
        Command::Reach {
            samples,
            seed,
            sampling,
            limits,
        } => {
            if samples == 0 {
                return Err(Failure::Input(anyhow::anyhow!(
                    "argument --samples: must be at least 1"
                )));
            }
            let scenario = ctx.scenario()?;
            let model = ctx.model_for(&scenario)?;
            let gland = scenario.gland();
            let rom = range_of_motion(&model, &gland)
                .with_context(|| format!("{}", scenario.path.display()))?;
            let derived = Ranges {
                translation: rom.translation,
                rotation: rom.rotation,
                insertion: rom.insertion,
            };
            let scene = Scene::new(&model, gland, scenario.rectal_wall_gap());
            let config = ReachConfig {
                samples,
                seed: seed.unwrap_or(scenario.seed),
                sampling: match sampling {
                    SamplingArg::Volume => Sampling::Volume,
                    SamplingArg::UniformLength => Sampling::UniformLength,
                },
            };
            let (ranges, tally) = match limits {
                LimitsArg::Urdf => {
                    let r = Ranges {
                        translation: urdf_interval(
                            &model,
                            needle_twin::model::JointId::Translation,
                        ),
                        rotation: urdf_interval(&model, needle_twin::model::JointId::Rotation),
                        insertion: urdf_interval(&model, needle_twin::model::JointId::Insertion),
                    };
                    (r, analyse(&scene, &r, &config))
                }
                LimitsArg::Derived => (derived, analyse(&scene, &derived, &config)),
                LimitsArg::Seed => {
                    let notes = notes_figures(&model, gland.radius, scenario.rectal_wall_gap());
                    place_spans(
                        &scene,
                        [
                            notes.translation_span,
                            notes.rotation_span,
                            notes.insertion_depth,
                        ],
                        &derived,
                        &config,
                    )
                }
            };
            let report = ReachReport::new(
                &gland,
                scenario.rectal_wall_gap(),
                config.seed,
                config.sampling,
                limits.name(),
                &ranges,
                &tally,
                &derived,
            );
            emit(cli.json, &report, ReachReport::render)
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
            let scenario = ctx.scenario()?;
            let model = ctx.model_for(&scenario)?;
            let scenario_text = scenario.text.clone();
            let open_recording =
                |what: &str, config: serde_json::Value| -> Result<Option<Recorder>, Failure> {
                    let Some(path) = &record else {
                        return Ok(None);
                    };
                    let provenance = serde_json::json!({
                        "program": record::sim::program(),
                        "command_line": std::env::args().collect::<Vec<_>>(),
                        "kind": what,
                        "config": config,
                        "scenario_file": scenario.path.display().to_string(),
                        "scenario_text": scenario_text,
                        "urdf_file": model.source,
                        "urdf_text": model.urdf_text,
                    });
                    let config_text = config.to_string();
                    let id = record::recording_id(
                        what,
                        &[
                            scenario_text.as_bytes(),
                            model.urdf_text.as_bytes(),
                            config_text.as_bytes(),
                        ],
                    );
                    let mut rec = Recorder::create(path, &id)?;
                    rec.document(
                        record::sim::PROVENANCE,
                        &serde_json::to_string_pretty(&provenance).unwrap_or_default(),
                        "text/plain",
                    );
                    record::calibration::truth(
                        &mut rec,
                        &scenario.mri_from_robot_true(),
                        &scenario.gland(),
                    );
                    Ok(Some(rec))
                };
            if let Some(path) = observations {
                let obs = read_observations(&path)?;
                let reg =
                    least_squares(&model, &obs).with_context(|| format!("{}", path.display()))?;
                let mut report = ObservationsReport::new(&path.display().to_string(), &reg);
                if let Some(mut rec) = open_recording(
                    "calibrate-observations",
                    serde_json::json!({ "observations": path.display().to_string() }),
                )? {
                    record::calibration::observations(&mut rec, &obs, None, Some(&reg));
                    report.recording = Some(rec.finish()?.display().to_string());
                }
                return emit(cli.json, &report, ObservationsReport::render);
            }
            finite_args(&[("--noise-mm", noise_mm), ("--step-mm", step_mm)])?;
            if noise_mm < 0.0 {
                return Err(Failure::Input(anyhow::anyhow!(
                    "argument --noise-mm: must not be negative, got {noise_mm}"
                )));
            }
            if trials == 0 {
                return Err(Failure::Input(anyhow::anyhow!(
                    "argument --trials: must be at least 1"
                )));
            }
            let step = needle_twin::geometry::m(step_mm);
            let home = JointValues::home(&model);
            let room_t = model.translation.limits.upper - home.translation;
            let room_d = model.insertion.limits.upper - model.insertion.limits.lower;
            if !(step > 0.0 && step <= room_t && step <= room_d) {
                return Err(Failure::Input(anyhow::anyhow!(
                    "argument --step-mm: must be positive and leave the poses inside the joint limits (at most {:.3} mm here), got {step_mm}",
                    1e3 * room_t.min(room_d)
                )));
            }
            let noise = match noise_model {
                NoiseArg::Fixed => Noise::Fixed {
                    radius: noise_mm / 1e3,
                },
                NoiseArg::Gaussian => Noise::Gaussian {
                    rms: noise_mm / 1e3,
                },
            };
            let seed = seed.unwrap_or(scenario.seed);
            let truth = scenario.mri_from_robot_true();
            if let Some(path) = write_observations {
                let mut rng = StdRng::seed_from_u64(seed);
                let obs = observe(
                    &model,
                    &truth,
                    &s5_poses(&model, step),
                    noise,
                    noisy_markers,
                    &mut rng,
                );
                write_observations_csv(&path, &obs)?;
                if !cli.json {
                    println!("{}: {} observations written", path.display(), obs.len());
                } else {
                    println!(
                        "{}",
                        serde_json::json!({ "file": path.display().to_string(), "observations": obs.len() })
                    );
                }
                return Ok(());
            }
            let gland = scenario.gland();
            let mut target_rng = StdRng::seed_from_u64(seed ^ 0x7A56_E7F1);
            let mut targets = vec![gland.centre];
            targets.extend(
                (0..gland_targets)
                    .map(|_| sample_in_gland(&gland, Sampling::Volume, &mut target_rng)),
            );
            let methods = match method {
                MethodArg::Stepwise => vec![Method::Stepwise],
                MethodArg::LeastSquares => vec![Method::LeastSquares],
                MethodArg::Both => vec![Method::Stepwise, Method::LeastSquares],
            };
            let config = StudyConfig {
                trials,
                seed,
                noise,
                noisy: noisy_markers,
                step,
                methods,
                targets,
            };
            let bar = progress_bar(trials as u64, cli.json, "trials");
            let study = calibration::study::run(&model, &truth, &config, &|| bar.inc(1))
                .map_err(|e| Failure::Internal(e.into()))?;
            bar.finish_and_clear();
            let recording = match open_recording(
                "calibrate",
                serde_json::json!({
                    "trials": trials,
                    "seed": seed,
                    "noise_model": format!("{noise_model:?}"),
                    "noise_mm": noise_mm,
                    "noisy_markers": noisy_markers,
                    "step_mm": step_mm,
                    "gland_targets": gland_targets,
                    "method": format!("{method:?}"),
                }),
            )? {
                None => None,
                Some(mut rec) => {
                    let obs = calibration::study::trial_observations(&model, &truth, &config, 0);
                    let sw = stepwise(&model, &obs, step).ok();
                    let ls = least_squares(&model, &obs).ok();
                    record::calibration::observations(&mut rec, &obs, sw.as_ref(), ls.as_ref());
                    record::calibration::study(&mut rec, &study, &config.targets);
                    Some(rec.finish()?.display().to_string())
                }
            };
            let mut report = CalibrateReport::new(
                &study,
                seed,
                match noise_model {
                    NoiseArg::Fixed => "fixed",
                    NoiseArg::Gaussian => "gaussian",
                },
                noise_mm,
                (1..=4u8)
                    .filter(|k| noisy_markers[*k as usize - 1])
                    .collect(),
                step_mm,
            );
            report.recording = recording;
            emit(cli.json, &report, CalibrateReport::render)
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
            finite_args(&[("--record-hz", record_hz)])?;
            if record_hz <= 0.0 {
                return Err(Failure::Input(anyhow::anyhow!(
                    "argument --record-hz: must be positive, got {record_hz}"
                )));
            }
            let scenario = ctx.scenario()?;
            let model = ctx.model_for(&scenario)?;
            let mut tip_targets: Vec<Point3<f64>> = targets.iter().map(|t| point_m(*t)).collect();
            if let Some(path) = &targets_csv {
                tip_targets.extend(campaign::read_points_csv(path)?);
            }
            let mut rng = StdRng::seed_from_u64(seed.unwrap_or(scenario.seed));
            let gland = scenario.gland();
            tip_targets
                .extend((0..random).map(|_| sample_in_gland(&gland, Sampling::Volume, &mut rng)));
            if tip_targets.is_empty() && joints.is_empty() {
                return Err(Failure::Input(anyhow::anyhow!(
                    "simulate: give targets with --target X,Y,Z, --targets-csv FILE, --random N or --joints T,R,D"
                )));
            }
            let mut config = scenario.sim_config();
            if let Some(k) = stiffness {
                finite_args(&[("--stiffness", k)])?;
                config.stiffness = k;
                config.damping = 2.0 * k.max(0.0).sqrt();
            }
            if let Some(dt) = dt_ms {
                finite_args(&[("--dt-ms", dt)])?;
                config.dt = dt / 1e3;
            }
            let gland = scenario.gland();
            let scene = Scene::new(&model, gland, scenario.rectal_wall_gap());
            let kin = Kinematics::new(&model);
            // Each target is checked along the motion from where the previous
            // one that runs leaves the guide.
            let mut from = scene.rest();
            let mut assessed: Vec<Assessment> = Vec::new();
            let mut plan: Vec<Planned> = Vec::new();
            let raw = joints.iter().map(|j| {
                let q = JointValues::from_user(j[0], j[1], j[2]);
                (
                    None,
                    IkSolution {
                        joints: q,
                        limits: kin.check_limits(&q),
                    },
                )
            });
            for (target, solution) in tip_targets.iter().map(|p| (Some(*p), kin.ik(p))).chain(raw) {
                let a = scene.assess(&from, &solution);
                // Raw setpoints run regardless: they are how a user probes the limits.
                let execute = a.ok() || target.is_none();
                if execute {
                    from = kin.clamp(&solution.joints);
                }
                assessed.push(a);
                plan.push(Planned {
                    target,
                    solution,
                    execute,
                });
            }
            let mut recorder = None;
            let (runs, simulated_s) = match &record {
                None => simulate(
                    &model,
                    config,
                    ControlConfig::default(),
                    &plan,
                    &mut |_, _, _| {},
                )?,
                Some(path) => {
                    let scenario_text = scenario.text.clone();
                    let provenance = SimProvenance {
                        program: record::sim::program(),
                        command_line: std::env::args().collect(),
                        seed: seed.unwrap_or(scenario.seed),
                        scenario_file: scenario.path.display().to_string(),
                        scenario_text,
                        urdf_file: model.source.clone(),
                        urdf_text: model.urdf_text.clone(),
                        sim: SimSettings::from(&config),
                        plan: plan_entries(&plan),
                        separate_worlds: false,
                    };
                    let id_inputs = serde_json::to_string(&(
                        &provenance.sim,
                        &provenance.plan,
                        provenance.seed,
                        record_hz,
                    ))
                    .map_err(|e| Failure::Internal(e.into()))?;
                    let id = record::recording_id(
                        "simulate",
                        &[
                            provenance.scenario_text.as_bytes(),
                            provenance.urdf_text.as_bytes(),
                            id_inputs.as_bytes(),
                        ],
                    );
                    let mut rec = Recorder::create(path, &id)?;
                    let notes = assessed
                        .iter()
                        .zip(&plan)
                        .map(|(a, p)| {
                            if p.execute {
                                Vec::new()
                            } else {
                                a.reasons().map(|r| r.to_string()).collect()
                            }
                        })
                        .collect();
                    let out = simulate_recorded(
                        &mut rec,
                        &model,
                        &scenario.mri_from_robot_true(),
                        config,
                        &plan,
                        notes,
                        record_hz,
                        &provenance,
                    )?;
                    recorder = Some(rec);
                    out
                }
            };
            let results = plan
                .iter()
                .zip(&runs)
                .zip(&assessed)
                .enumerate()
                .map(|(i, ((p, run), a))| match run {
                    Some(run) => SimTargetReport::executed(i + 1, p.target.as_ref(), a, run),
                    None => SimTargetReport::rejected(i + 1, p.target.as_ref(), a),
                })
                .collect();
            let mut report = SimReport::new(&config, results, simulated_s);
            if let Some(rec) = recorder {
                report.recording = Some(rec.finish()?.display().to_string());
            }
            emit(cli.json, &report, SimReport::render)
        }
        Command::Inspect { file } => {
            let recording = record::read::read(&file)?;
            let bytes = std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0);
            emit(
                cli.json,
                &InspectReport::new(&recording, bytes),
                InspectReport::render,
            )
        }
        Command::Replay { file } => {
            let report = record::sim::replay(&file)?;
            if report.reproduced {
                return emit(cli.json, &report, ReplayReport::render);
            }
            // A mismatch is the answer and a failure at once: one JSON object
            // carries both, and the exit code is 1.
            let message = format!(
                "{}: the physics did not reproduce the recorded tips",
                file.display()
            );
            if cli.json {
                let mut v =
                    serde_json::to_value(&report).map_err(|e| Failure::Internal(e.into()))?;
                v["error"] = serde_json::json!(message);
                v["exit_code"] = serde_json::json!(1);
                println!("{v:#}");
            } else {
                print!("{}", report.render());
            }
            eprintln!("error: {message}");
            Err(Failure::Reported(1))
        }
        Command::Check { file } => {
            let model = RobotModel::from_file(&file)?;
            emit(cli.json, &CheckReport::new(&model), CheckReport::render)
        }
    }
}

/// The main job: every input checked before any output is written.
fn run_campaign(
    ctx: &Context,
    json: bool,
    n_targets: Option<usize>,
    seed: Option<u64>,
    out: Option<PathBuf>,
    no_record: bool,
    record_hz: Option<f64>,
) -> Outcome {
    let started = std::time::Instant::now();
    let scenario = ctx.scenario()?;
    let model = ctx.model_for(&scenario)?;
    let seed = seed.unwrap_or(scenario.seed);
    let hz = record_hz.unwrap_or(scenario.output.record_hz);
    finite_args(&[("--record-hz", hz)])?;
    if hz <= 0.0 {
        return Err(Failure::Input(anyhow::anyhow!(
            "argument --record-hz: must be positive, got {hz}"
        )));
    }
    let truth = scenario.mri_from_robot_true();
    let targets = campaign::targets(&model, &scenario, n_targets, seed)?;
    if targets.is_empty() {
        return Err(Failure::Input(anyhow::anyhow!(
            "{}: no targets: set targets.random, targets.notes_cases or targets.csv_mri",
            scenario.path.display()
        )));
    }
    let calibration = campaign::calibrate(&model, &scenario, seed)
        .with_context(|| format!("{}", scenario.path.display()))?;
    let config = scenario.sim_config();
    let record = !no_record && scenario.output.record;
    let sampler = record.then(|| Sampler::new(&model, Sampler::every_for(hz, config.dt)));
    let bar = progress_bar(targets.len() as u64, json, "targets");
    let outcomes = campaign::execute(
        &model,
        &scenario,
        &calibration,
        &targets,
        &config,
        seed,
        sampler.as_ref(),
        &|| bar.inc(1),
    )?;
    bar.finish_and_clear();
    let simulated_s: f64 = outcomes
        .iter()
        .filter_map(|o| o.run.as_ref().map(|r| r.ended_at))
        .sum();
    let rows: Vec<TargetRow> = outcomes
        .iter()
        .enumerate()
        .map(|(i, o)| TargetRow::new(i + 1, o))
        .collect();

    // Outputs, now that everything ran.
    let dir = out.unwrap_or_else(|| scenario.output.dir.clone());
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("{}: cannot create the output folder", dir.display()))?;
    let stem = scenario
        .path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "scenario".into());
    let name = format!("{stem}-seed{seed}");
    let csv_path = dir.join(format!("{name}.csv"));
    write_csv(&csv_path, &rows).map_err(|e| Failure::Input(anyhow::anyhow!(e)))?;
    let mut recording = None;
    if record {
        let plan: Vec<Planned> = outcomes
            .iter()
            .map(|o| Planned {
                target: Some(o.believed_robot),
                solution: o.assessment.solution,
                execute: o.reachable(),
            })
            .collect();
        let provenance = SimProvenance {
            program: record::sim::program(),
            command_line: std::env::args().collect(),
            seed,
            scenario_file: scenario.path.display().to_string(),
            scenario_text: scenario.text.clone(),
            urdf_file: model.source.clone(),
            urdf_text: model.urdf_text.clone(),
            sim: SimSettings::from(&config),
            plan: plan_entries(&plan),
            separate_worlds: true,
        };
        let id_inputs = serde_json::to_string(&(&provenance.sim, &provenance.plan, seed, hz))
            .map_err(|e| Failure::Internal(e.into()))?;
        let id = record::recording_id(
            "run",
            &[
                scenario.text.as_bytes(),
                model.urdf_text.as_bytes(),
                id_inputs.as_bytes(),
            ],
        );
        let rrd = dir.join(format!("{name}.rrd"));
        let mut rec = Recorder::create(&rrd, &id)?;
        record::campaign::campaign(
            &mut rec,
            &model,
            &truth,
            &config,
            &calibration,
            &outcomes,
            hz,
            &provenance,
        );
        recording = Some(rec.finish()?.display().to_string());
    }
    let mut summary = CampaignSummary::new(
        &scenario.path.display().to_string(),
        seed,
        &rows,
        &calibration,
        &truth,
        simulated_s,
        started.elapsed().as_secs_f64(),
    );
    summary.results_csv = Some(csv_path.display().to_string());
    summary.recording = recording;
    emit(json, &summary, CampaignSummary::render)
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

/// A progress bar on stderr, drawn only when stderr is a terminal and the
/// output is not JSON.
fn progress_bar(len: u64, json: bool, unit: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal as _;
    if json || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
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
