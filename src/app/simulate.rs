//! `simulate`: tip targets (robot frame) or raw setpoints executed one after
//! another in one world, optionally recorded.

use super::error::count;
use super::inputs::record_hz;
use super::provenance::{to_compact, to_text};
use super::{AppError, Inputs, Provenance, argument};
use crate::accuracy::{ClinicalError, land};
use crate::campaign::{pivot_bend, read_targets_csv};
use crate::collision::{Assessment, Scene};
use crate::frames::Transform;
use crate::geometry::{Sampling, point_m, point_mm, sample_in_gland};
use crate::kinematics::{JointValues, Kinematics};
use crate::limits::counts;
use crate::model::RobotModel;
use crate::record::Recorder;
use crate::record::{Live, PROVENANCE, SimProvenance, SimRecorder};
use crate::report::{SimReport, SimTargetReport};
use crate::scenario::GivenFrame;
use crate::sim::{
    Planned, SimConfig, TargetRun, plan_targets, simulate as run_plan, simulate_observed,
};
use nalgebra::Point3;
use rand::SeedableRng;
use rand::rngs::StdRng;
use std::path::PathBuf;

/// What `simulate` is asked.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct SimulateRequest {
    /// A tip target, mm, as X,Y,Z in the --frame (repeatable).
    #[arg(long = "target", value_name = "X,Y,Z", allow_hyphen_values = true, value_parser = super::args::parse_triple)]
    pub targets: Vec<[f64; 3]>,
    /// A CSV of tip targets: header x_mm,y_mm,z_mm, optional label and frame (robot, mri or ras, lps; any case; rows without it are in the --frame); or a 3D Slicer point list (.mrk.json, .fcsv: MRI targets, LPS turned into RAS).
    #[arg(long, value_name = "FILE")]
    pub targets_csv: Option<PathBuf>,
    /// The frame of --target and of CSV rows without a frame column.
    #[arg(long, value_enum, ignore_case = true, default_value_t = GivenFrame::Robot)]
    pub frame: GivenFrame,
    /// The robot's registration for MRI targets: the .json `calibrate --write-registration` writes, or a 3D Slicer/ITK transform (.tfm) (default: the scenario's true one).
    #[arg(long, value_name = "FILE")]
    pub registration: Option<PathBuf>,
    /// N random targets in the scenario's gland, uniform in volume.
    #[arg(long, value_name = "N", default_value_t = 0, allow_negative_numbers = true,
          value_parser = super::args::parse_count::<0, { counts::TARGETS }>)]
    pub random: usize,
    /// Seed of the random targets (default: the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Raw setpoints T,R,D (mm, deg, mm), run even beyond the limits (repeatable).
    #[arg(long = "joints", value_name = "T,R,D", allow_hyphen_values = true, value_parser = super::args::parse_triple)]
    pub joints: Vec<[f64; 3]>,
    /// Motor stiffness, 1/s^2 (damping follows as critical, 2 sqrt(k)).
    #[arg(long, value_name = "K", allow_negative_numbers = true)]
    pub stiffness: Option<f64>,
    /// Physics time step, ms.
    #[arg(long, value_name = "MS", allow_negative_numbers = true)]
    pub dt_ms: Option<f64>,
    /// Rapier's solver iterations per step (default: the scenario's, 1).
    #[arg(long, value_name = "N", allow_negative_numbers = true,
          value_parser = super::args::parse_count::<0, { u32::MAX as usize }>)]
    pub solver_iterations: Option<usize>,
    /// Record the run to this Rerun file (.rrd).
    #[arg(long, value_name = "FILE.rrd")]
    pub record: Option<PathBuf>,
    /// Steps logged per simulated second in the recording (at least the physics rate: every step; default: the scenario's `[output]`, 100).
    #[arg(long, value_name = "HZ", allow_negative_numbers = true)]
    pub record_hz: Option<f64>,
    /// Stream the recording to a viewer as the physics runs.
    #[command(flatten)]
    pub live: super::LiveViewer,
}

/// A target as given: its label, its frame and the point in that frame.
type Given = (Option<String>, GivenFrame, Point3<f64>);

/// Runs `simulate`: checks the request, plans its targets, runs the plan
/// (recorded or not) and reports each target.
pub fn simulate(inputs: &Inputs, req: &SimulateRequest) -> Result<SimReport, AppError> {
    let (scenario, model) = inputs.load()?;
    let hz = check_outputs(req, &scenario)?;
    let viewer = req.live.viewer()?;
    let belief = req
        .registration
        .as_deref()
        .map(crate::registration::read)
        .transpose()?;
    let truth = scenario.mri_from_robot_true();
    let believed = belief.as_ref().map_or(truth, |b| b.mri_from_robot);
    let given = given_targets(req, &scenario)?;
    if belief.is_some() && !given.iter().any(|g| g.1 == GivenFrame::Mri) {
        return Err(argument(
            "--registration",
            "maps MRI targets into the robot frame, and no target is in MRI: give --frame mri or a frame column"
                .to_string(),
        ));
    }
    let seed = req.seed.unwrap_or(scenario.seed);
    let tip_targets = tip_targets(req, &given, &believed, &scenario, seed)?;
    let config = sim_config(req, &scenario)?;
    let control = scenario.control_config();
    // The planner sees the gland where the robot believes it (the same as
    // the truth without --registration).
    let scene = Scene::new(
        &model,
        scenario.believed_gland(&believed),
        scenario.rectal_wall_gap(),
    );
    let raw: Vec<JointValues> = req
        .joints
        .iter()
        .map(|j| JointValues::from_user(j[0], j[1], j[2]))
        .collect();
    let (assessed, mut plan) = plan_targets(&scene, &Kinematics::new(&model), &tip_targets, &raw);
    bend_insertions(&config, seed, &mut plan);
    check_recordable(req, plan.len())?;
    let (runs, simulated_s, recording) = match (&req.record, &viewer) {
        (None, None) => {
            let (runs, t) = run_plan(&model, config, control, &plan, &mut |_, _, _| {})?;
            (runs, t, None)
        }
        (path, viewer) => {
            let annotations = (notes(&assessed, &plan), labels(&given, plan.len()));
            let (runs, t, path) = record_run(
                (path.as_deref(), viewer.as_ref()),
                (&scenario, &model),
                seed,
                (config, control),
                &plan,
                annotations,
                hz,
            )?;
            (runs, t, path)
        }
    };
    let at = Landing {
        scenario: &scenario,
        model: &model,
        truth: &truth,
        seed,
    };
    let tissue = config.tissue().is_some();
    let results = plan
        .iter()
        .zip(&runs)
        .zip(&assessed)
        .enumerate()
        .map(|(i, ((p, run), a))| target_report(i, (p, run.as_ref(), a), given.get(i), tissue, &at))
        .collect();
    let mut report = SimReport::new(&config, results, simulated_s);
    report.recording = recording;
    Ok(report)
}

/// Checks what the request writes (the recording's path and rate) and the
/// number of random targets; returns the recording's rate.
fn check_outputs(
    req: &SimulateRequest,
    scenario: &crate::scenario::Scenario,
) -> Result<f64, AppError> {
    let hz = record_hz(req.record_hz, scenario)?;
    if let Some(p) = &req.record {
        crate::files::check_writable(p)?;
    }
    if req.random > 0 {
        count("--random", req.random, counts::TARGETS)?;
    }
    Ok(hz)
}

/// Refuses a recording of more entries than one recording holds.
fn check_recordable(req: &SimulateRequest, entries: usize) -> Result<(), AppError> {
    let streamed = req.live.connect.is_some() || req.live.spawn;
    if (req.record.is_some() || streamed) && entries > counts::RECORDED_TARGETS {
        let recorder = if req.record.is_some() {
            "--record"
        } else if req.live.spawn {
            "--spawn"
        } else {
            "--connect"
        };
        // Named by what set the count: the largest of the sources given.
        let listed = req.targets.len() + req.random + req.joints.len();
        let sources = [
            ("--random", req.random),
            ("--targets-csv", entries.saturating_sub(listed)),
            ("--target", req.targets.len()),
            ("--joints", req.joints.len()),
        ];
        let (flag, _) = sources
            .iter()
            .copied()
            .max_by_key(|(_, n)| *n)
            .unwrap_or(("--random", 0));
        let given: Vec<String> = sources
            .iter()
            .filter(|(_, n)| *n > 0)
            .map(|(f, n)| format!("{n} from {f}"))
            .collect();
        return Err(argument(
            flag,
            format!(
                "{entries} targets to record ({}): one recording holds at most {} (docs/limits.md); give fewer, or leave out {recorder}",
                given.join(", "),
                counts::RECORDED_TARGETS
            ),
        ));
    }
    Ok(())
}

/// The targets given with --target and --targets-csv, in that order.
/// A targets file that looks like another unit is refused by name.
fn given_targets(
    req: &SimulateRequest,
    scenario: &crate::scenario::Scenario,
) -> Result<Vec<Given>, AppError> {
    let (truth, gland) = (scenario.mri_from_robot_true(), scenario.gland());
    for t in &req.targets {
        crate::units::point("--target", *t, |scale| {
            let p = point_m(*t) * scale;
            gland.contains(&match req.frame {
                GivenFrame::Robot => p,
                GivenFrame::Mri => truth.inverse().apply(&p),
            })
        })
        .map_err(|e| argument("--target", e))?;
    }
    let mut given: Vec<Given> = req
        .targets
        .iter()
        .map(|t| (None, req.frame, point_m(*t)))
        .collect();
    if let Some(path) = &req.targets_csv {
        let rows = read_targets_csv(path)?;
        let default = crate::campaign::DefaultFrame {
            frame: req.frame,
            said_by: match req.frame {
                GivenFrame::Robot => "--frame robot, the default",
                GivenFrame::Mri => "--frame mri",
            },
        };
        // The unit first, then the frame, as `run` checks a targets file;
        // the frame check needs to know which rows gave no frame.
        let filled: Vec<_> = rows
            .iter()
            .cloned()
            .map(|mut t| {
                t.frame = Some(t.frame.unwrap_or(req.frame));
                t
            })
            .collect();
        crate::campaign::check_units(&filled, &truth, &gland)
            .map_err(|e| AppError::input(path.display(), e))?;
        crate::campaign::check_frames(&rows, default, &truth, &gland)
            .map_err(|e| AppError::input(path.display(), e))?;
        given.extend(
            filled
                .into_iter()
                .map(|t| (t.label, t.frame.unwrap_or(req.frame), t.point)),
        );
    }
    Ok(given)
}

/// The tip targets in the robot frame: the given ones (MRI ones through the
/// believed registration), then --random ones sampled in the gland with
/// `seed`; refuses too many together, and none at all without --joints.
fn tip_targets(
    req: &SimulateRequest,
    given: &[Given],
    believed: &Transform,
    scenario: &crate::scenario::Scenario,
    seed: u64,
) -> Result<Vec<Point3<f64>>, AppError> {
    let mut tip_targets: Vec<Point3<f64>> = given
        .iter()
        .map(|(_, frame, p)| match frame {
            GivenFrame::Robot => *p,
            GivenFrame::Mri => believed.inverse().apply(p),
        })
        .collect();
    if tip_targets.len().saturating_add(req.random) > counts::TARGETS {
        return Err(argument(
            "--random",
            format!(
                "{} targets with --target and --targets-csv and {} random: at most {} together",
                tip_targets.len(),
                req.random,
                counts::TARGETS
            ),
        ));
    }
    let mut rng = StdRng::seed_from_u64(seed);
    let gland = scenario.gland();
    tip_targets
        .extend((0..req.random).map(|_| sample_in_gland(&gland, Sampling::Volume, &mut rng)));
    if tip_targets.is_empty() && req.joints.is_empty() {
        return Err(AppError::Usage(
            "simulate: give targets with --target X,Y,Z, --targets-csv FILE, --random N or --joints T,R,D".into(),
        ));
    }
    Ok(tip_targets)
}

/// The scenario's physics with the request's overrides, each checked.
fn sim_config(
    req: &SimulateRequest,
    scenario: &crate::scenario::Scenario,
) -> Result<SimConfig, AppError> {
    let mut config = scenario.sim_config();
    if let Some(k) = req.stiffness {
        super::in_range(&crate::limits::PHYSICS_STIFFNESS_PER_S2, k)?;
        config = config.with_stiffness(k);
    }
    if let Some(dt) = req.dt_ms {
        super::in_range(&crate::limits::PHYSICS_DT_MS, dt)?;
        config = config.with_dt(dt / 1e3);
    }
    if let Some(n) = req.solver_iterations {
        super::in_range(&crate::limits::PHYSICS_SOLVER_ITERATIONS, n as f64)?;
        config = config.with_solver_iterations(n);
    }
    Ok(config)
}

/// Each insertion bends as the main job's would with the same seed (and the
/// gland moves before it, when the tissue says it does).
fn bend_insertions(config: &SimConfig, seed: u64, plan: &mut [Planned]) {
    if let Some(t) = config.tissue() {
        for (i, p) in plan.iter_mut().enumerate() {
            p.bend = Some(t.bend(seed, i));
            if t.motion_rms > 0.0 {
                p.prior_motion = Some(t.prior_motion(seed, i));
            }
        }
    }
}

/// Per entry of the plan, the reasons it was refused (none if it runs).
fn notes(assessed: &[Assessment], plan: &[Planned]) -> Vec<Vec<String>> {
    assessed
        .iter()
        .zip(plan)
        .map(|(a, p)| {
            if p.execute {
                Vec::new()
            } else {
                a.reasons().map(|r| r.to_string()).collect()
            }
        })
        .collect()
}

/// A CSV's labels name its targets in the recording's texts; the others
/// are t1, t2, ...
fn labels(given: &[Given], n: usize) -> Vec<String> {
    (0..n)
        .map(|i| {
            given
                .get(i)
                .and_then(|g| g.0.clone())
                .unwrap_or_else(|| format!("t{}", i + 1))
        })
        .collect()
}

/// What a recorded plan gave: each entry's run, the simulated time and the
/// recording's path (if a file).
type Recorded = (Vec<Option<TargetRun>>, f64, Option<String>);

/// Runs `plan` recorded to a file, a viewer or both, under an id made of
/// its provenance; returns the runs, the simulated time and the
/// recording's path (if a file).
fn record_run(
    (path, viewer): (Option<&std::path::Path>, Option<&crate::record::Viewer>),
    (scenario, model): (&crate::scenario::Scenario, &RobotModel),
    seed: u64,
    (config, control): (SimConfig, crate::sim::ControlConfig),
    plan: &[Planned],
    annotations: (Vec<Vec<String>>, Vec<String>),
    hz: f64,
) -> Result<Recorded, AppError> {
    let base = Provenance::new(scenario, model);
    let provenance = base.simulation(seed, &config, &control, plan, false);
    let id_inputs = to_compact(&(&provenance.sim, &provenance.plan, provenance.seed, hz))?;
    let id = base.recording_id("simulate", &id_inputs);
    let mut rec = Recorder::open(path, &id, viewer)?;
    rec.layout(
        crate::record::Layout::Simulation,
        &id,
        Some(scenario.gland_mri()),
    );
    let (runs, t) = record_plan(
        &mut rec,
        model,
        &scenario.mri_from_robot_true(),
        config,
        plan,
        annotations,
        hz,
        &provenance,
    )?;
    let file = rec.finish()?.map(|p| p.display().to_string());
    Ok((runs, t, file))
}

/// What landing a run's tip needs: the scenario's truth and the seed of
/// its bends.
struct Landing<'a> {
    scenario: &'a crate::scenario::Scenario,
    model: &'a RobotModel,
    truth: &'a Transform,
    seed: u64,
}

/// The report of entry `i`: executed or rejected, with its label and, when
/// its run was measured, where the tip landed against the planned target
/// (in MRI too when the target was given there).
fn target_report(
    i: usize,
    (p, run, a): (&Planned, Option<&TargetRun>, &Assessment),
    given: Option<&Given>,
    tissue: bool,
    at: &Landing,
) -> SimTargetReport {
    let mut r = match run {
        Some(run) => SimTargetReport::executed(i + 1, p.target.as_ref(), a, run, tissue),
        None => SimTargetReport::rejected(i + 1, p.target.as_ref(), a),
    };
    r.label = given.and_then(|g| g.0.clone());
    if let (Some(run), Some(target)) = (run.filter(|r| r.outcome.measured()), p.target) {
        let truth = at.truth;
        let planned = match given {
            Some((_, GivenFrame::Mri, point)) => *point,
            _ => truth.apply(&target),
        };
        let landing = land(
            &run.into(),
            at.model.pivot_z,
            pivot_bend(at.scenario, at.seed, i),
            truth,
            (&planned, &truth.inverse().apply(&planned)),
        );
        r.clinical = Some((&ClinicalError::of(&landing, &planned)).into());
        if let Some((_, GivenFrame::Mri, _)) = given {
            // Where the tip really is: the scenario's truth, not the belief.
            r.target_mri_mm = Some(point_mm(&planned));
            r.tip_mri_mm = Some(point_mm(&landing.tip_mri));
            r.target_now_mri_mm = Some(point_mm(&landing.target_now_mri));
            r.error_mri_mm = r.clinical.map(|c| c.total_mm);
        }
    } else if let Some((_, GivenFrame::Mri, point)) = given {
        r.target_mri_mm = Some(point_mm(point));
    }
    r
}

/// Runs `plan` in the physics while recording it onto `rec` (see
/// [`SimRecorder::new`]), after logging its provenance, each entry named by
/// its label (beside the reasons it was refused); the recorder logs the
/// results when it finishes.
#[allow(clippy::too_many_arguments)]
fn record_plan(
    rec: &mut Recorder,
    model: &RobotModel,
    mri_from_robot: &Transform,
    config: SimConfig,
    plan: &[Planned],
    (notes, labels): (Vec<Vec<String>>, Vec<String>),
    hz: f64,
    provenance: &SimProvenance,
) -> Result<(Vec<Option<TargetRun>>, f64), AppError> {
    rec.document(PROVENANCE, &to_text(provenance)?, "text/plain");
    let targets: Vec<(usize, Point3<f64>)> = plan
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.target.map(|t| (i, t)))
        .collect();
    let mut recorder = SimRecorder::new(
        rec,
        model,
        mri_from_robot,
        &config,
        &targets,
        plan.len(),
        notes,
        hz,
    );
    recorder.set_labels(labels);
    let out = simulate_observed(
        model,
        config,
        provenance.control,
        plan,
        &mut Live::new(&mut recorder),
    )?;
    recorder.finish();
    Ok(out)
}
