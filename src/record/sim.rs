//! Recording a simulation: the robot's links moving on the `sim_time`
//! timeline (and the `target` sequence), the tip trail, joint values and
//! tracking error as scalar plots, contact and outcome events as a text log;
//! and, as static data, everything needed to run it again ([`SimProvenance`])
//! and what it measured ([`SimResults`]), which [`replay`] compares.

use super::scene::{self, LinkTree};
use super::{Recorder, mm3};
use crate::geometry::Gland;
use crate::kinematics::{IkSolution, JointValues, Kinematics};
use crate::model::RobotModel;
use crate::sim::{
    ControlConfig, EventKind, Phase, Planned, SimConfig, SimObserver, SimWorld, TargetRun,
    simulate_observed,
};
use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

/// Entity of the static inputs of the run.
pub const PROVENANCE: &str = "run/provenance";
/// Entity of the measured tips.
pub const RESULTS: &str = "run/results";
/// Entity of the event log.
pub const EVENTS: &str = "events";
/// Entity of the moving tip.
pub const TIP: &str = "world/robot/tip";

/// One planned entry as the recording keeps it (SI).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanEntry {
    /// The tip target, robot frame, m (none for raw joint setpoints).
    pub target_m: Option<[f64; 3]>,
    /// Setpoint: translation m, rotation rad, insertion m.
    pub joints: [f64; 3],
    /// Whether it ran.
    pub execute: bool,
}

/// The physics settings as the recording keeps them (SI).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimSettings {
    /// Time step, s.
    pub dt_s: f64,
    /// Gravity, robot frame, m/s^2.
    pub gravity_robot: [f64; 3],
    /// Motor stiffness, 1/s^2.
    pub stiffness: f64,
    /// Motor damping, 1/s.
    pub damping: f64,
    /// Rapier length unit, m.
    pub length_unit_m: f64,
    /// Solver iterations.
    pub solver_iterations: usize,
    /// Gland centre (robot frame, m) and radius (m).
    pub gland: Option<([f64; 3], f64)>,
}

impl From<&SimConfig> for SimSettings {
    fn from(c: &SimConfig) -> Self {
        let g = c.gravity_robot;
        Self {
            dt_s: c.dt,
            gravity_robot: [g.x, g.y, g.z],
            stiffness: c.stiffness,
            damping: c.damping,
            length_unit_m: c.length_unit,
            solver_iterations: c.solver_iterations,
            gland: c
                .gland
                .map(|g| ([g.centre.x, g.centre.y, g.centre.z], g.radius)),
        }
    }
}

impl SimSettings {
    /// Back to a physics configuration.
    pub fn to_config(&self) -> SimConfig {
        let mut c = SimConfig::with_gravity(Vector3::from(self.gravity_robot));
        c.dt = self.dt_s;
        c.stiffness = self.stiffness;
        c.damping = self.damping;
        c.length_unit = self.length_unit_m;
        c.solver_iterations = self.solver_iterations;
        c.gland = self.gland.map(|(centre, radius)| Gland {
            centre: Point3::from(centre),
            radius,
        });
        c
    }
}

/// Everything a simulation run needs to be run again.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimProvenance {
    /// `needle-twin <version>`.
    pub program: String,
    /// The command line as given.
    pub command_line: Vec<String>,
    /// The seed of the run.
    pub seed: u64,
    /// The scenario file and its text.
    pub scenario_file: String,
    /// The scenario text as read.
    pub scenario_text: String,
    /// The URDF file and its text.
    pub urdf_file: String,
    /// The URDF text as read.
    pub urdf_text: String,
    /// The physics settings.
    pub sim: SimSettings,
    /// The plan, in order.
    pub plan: Vec<PlanEntry>,
    /// Each entry ran in a fresh world from rest (the main job), not one
    /// after another in one world (`simulate`).
    #[serde(default)]
    pub separate_worlds: bool,
}

/// What the run measured: per plan entry the simulated tip at the
/// measurement (robot frame, m), none when it was rejected or diverged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimResults {
    /// Per plan entry.
    pub tips_m: Vec<Option<[f64; 3]>>,
}

/// The plan entries of `plan`.
pub fn plan_entries(plan: &[Planned]) -> Vec<PlanEntry> {
    plan.iter()
        .map(|p| PlanEntry {
            target_m: p.target.map(|t| [t.x, t.y, t.z]),
            joints: [
                p.solution.joints.translation,
                p.solution.joints.rotation,
                p.solution.joints.insertion,
            ],
            execute: p.execute,
        })
        .collect()
}

/// What one logged step shows: each link's pose relative to its parent
/// link (mm, f32, as Rerun stores it), the tip, the setpoint and the joints.
#[derive(Clone, Debug, PartialEq)]
pub struct StepSample {
    /// Simulated time of the target's own run, s.
    pub time: f64,
    /// Motion phase.
    pub phase: Phase,
    /// Per link of the [`LinkTree`] order: translation (mm) and rotation (x, y, z, w).
    pub links: Vec<([f32; 3], [f32; 4])>,
    /// The simulated tip, robot frame, m.
    pub tip: Point3<f64>,
    /// The setpoint of the step.
    pub setpoint: JointValues,
    /// The joints as the physics holds them.
    pub achieved: JointValues,
}

/// Samples a world at the recording rate: what [`SimRecorder`] logs, kept
/// so that runs made in parallel can be logged one after another afterwards.
pub struct Sampler {
    links: Vec<String>,
    parents: Vec<Option<usize>>,
    every: u64,
}

impl Sampler {
    /// For `model`'s links, logging every `every` steps.
    pub fn new(model: &RobotModel, every: u64) -> Self {
        let tree = LinkTree::new(&model.urdf);
        let links: Vec<String> = model.urdf.links.iter().map(|l| l.name.clone()).collect();
        let parents = links
            .iter()
            .map(|l| {
                tree.parent(l)
                    .and_then(|p| links.iter().position(|x| x == p))
            })
            .collect();
        Self {
            links,
            parents,
            every: every.max(1),
        }
    }

    /// Steps between samples for `hz` at time step `dt` (every step when `hz >= 1 / dt`).
    pub fn every_for(hz: f64, dt: f64) -> u64 {
        if hz > 0.0 && hz * dt < 1.0 {
            (1.0 / (hz * dt)).round().max(1.0) as u64
        } else {
            1
        }
    }

    /// Whether the world's current step is one to log.
    pub fn due(&self, world: &SimWorld) -> bool {
        world.steps().is_multiple_of(self.every)
    }

    /// The sample of the world now.
    pub fn sample(&self, world: &SimWorld, phase: Phase, setpoint: &JointValues) -> StepSample {
        let poses: HashMap<&str, Isometry3<f64>> = world.link_poses().collect();
        let links = self
            .links
            .iter()
            .zip(&self.parents)
            .map(|(l, parent)| {
                let pose = poses
                    .get(l.as_str())
                    .copied()
                    .unwrap_or_else(Isometry3::identity);
                let relative = match parent.and_then(|p| poses.get(self.links[p].as_str())) {
                    Some(pp) => pp.inverse() * pose,
                    None => pose,
                };
                let t = relative.translation.vector * 1e3;
                let q = relative.rotation;
                (
                    [t.x as f32, t.y as f32, t.z as f32],
                    [q.i as f32, q.j as f32, q.k as f32, q.w as f32],
                )
            })
            .collect();
        StepSample {
            time: world.time(),
            phase,
            links,
            tip: world.tip(),
            setpoint: *setpoint,
            achieved: world.joint_positions(),
        }
    }
}

/// Logs a simulation; see the module docs. Times are the run's own plus an
/// offset, so runs made in separate worlds follow one another on `sim_time`.
pub struct SimRecorder<'r> {
    rec: &'r mut Recorder,
    paths: Vec<Option<String>>,
    kin: Kinematics,
    sampler: Sampler,
    notes: Vec<Vec<String>>,
    trail: Vec<[f32; 3]>,
    tips: Vec<Option<[f64; 3]>>,
    /// Added to every time logged.
    pub offset: f64,
}

/// Scalar plot entities.
const PLOT_COMMANDED: &str = "plots/joints/commanded";
const PLOT_ACHIEVED: &str = "plots/joints/achieved";
/// Distance of the simulated tip from the FK of the step's setpoint, mm.
pub const PLOT_TIP_ERROR: &str = "plots/tip_error_mm";

impl<'r> SimRecorder<'r> {
    /// Starts recording onto `rec`: logs the static scene (MRI frame, robot
    /// in it, link geometry, gland, targets). Steps are logged at `hz`
    /// (every step when `hz` is at least the physics rate). `notes` holds,
    /// per plan entry, the reasons it was refused (empty when it runs).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        rec: &'r mut Recorder,
        model: &RobotModel,
        mri_from_robot: &crate::frames::Transform,
        config: &SimConfig,
        targets: &[(usize, Point3<f64>)],
        entries: usize,
        notes: Vec<Vec<String>>,
        hz: f64,
    ) -> Self {
        let tree = LinkTree::new(&model.urdf);
        rec.robot_in_world(mri_from_robot);
        scene::robot_geometry(rec, model, &tree);
        if let Some(g) = &config.gland {
            scene::gland(rec, g);
        }
        scene::targets(rec, targets);
        let paths = model
            .urdf
            .links
            .iter()
            .map(|l| tree.path(&l.name).map(str::to_string))
            .collect();
        Self {
            rec,
            paths,
            kin: Kinematics::new(model),
            sampler: Sampler::new(model, Sampler::every_for(hz, config.dt)),
            notes,
            trail: Vec::new(),
            tips: vec![None; entries],
            offset: 0.0,
        }
    }

    /// Logs one scalar at the current time.
    pub fn scalar(&mut self, entity: &str, value: f64) {
        self.rec.log(entity, &rerun::Scalars::single(value));
    }

    /// Logs the samples of plan entry `index` as columns: every link's
    /// transform relative to its parent, the tip, the joints and the tracking
    /// error, one Rerun call per entity for the whole target.
    pub fn log_samples(&mut self, index: usize, samples: &[StepSample]) {
        if samples.is_empty() {
            return;
        }
        let times: Vec<f64> = samples.iter().map(|s| self.offset + s.time).collect();
        let indexes = || {
            vec![
                rerun::log::TimeColumn::new_duration_secs("sim_time", times.iter().copied()),
                rerun::log::TimeColumn::new_sequence(
                    "target",
                    std::iter::repeat_n(index as i64 + 1, times.len()),
                ),
            ]
        };
        for (k, path) in self.paths.clone().iter().enumerate() {
            let Some(path) = path else {
                continue;
            };
            let columns = rerun::Transform3D::update_fields()
                .with_many_translation(samples.iter().map(|s| s.links[k].0))
                .with_many_quaternion(
                    samples
                        .iter()
                        .map(|s| rerun::Quaternion::from_xyzw(s.links[k].1)),
                )
                .columns_of_unit_batches();
            self.send(path, indexes(), columns);
        }
        let tips = rerun::Points3D::update_fields()
            .with_positions(samples.iter().map(|s| mm3(&s.tip)))
            .columns_of_unit_batches();
        self.send(TIP, indexes(), tips);
        let column =
            |f: &dyn Fn(&StepSample) -> f64| -> Vec<f64> { samples.iter().map(f).collect() };
        let series = [
            (
                format!("{PLOT_COMMANDED}/translation_mm"),
                column(&|s| s.setpoint.translation * 1e3),
            ),
            (
                format!("{PLOT_COMMANDED}/rotation_deg"),
                column(&|s| s.setpoint.rotation.to_degrees()),
            ),
            (
                format!("{PLOT_COMMANDED}/insertion_mm"),
                column(&|s| s.setpoint.insertion * 1e3),
            ),
            (
                format!("{PLOT_ACHIEVED}/translation_mm"),
                column(&|s| s.achieved.translation * 1e3),
            ),
            (
                format!("{PLOT_ACHIEVED}/rotation_deg"),
                column(&|s| s.achieved.rotation.to_degrees()),
            ),
            (
                format!("{PLOT_ACHIEVED}/insertion_mm"),
                column(&|s| s.achieved.insertion * 1e3),
            ),
            (
                PLOT_TIP_ERROR.to_string(),
                column(&|s| (s.tip - self.kin.fk(&s.setpoint)).norm() * 1e3),
            ),
        ];
        for (entity, values) in series {
            let columns = rerun::Scalars::update_fields()
                .with_scalars(values)
                .columns_of_unit_batches();
            self.send(&entity, indexes(), columns);
        }
        for s in samples {
            if s.phase != Phase::Withdraw {
                self.trail.push(mm3(&s.tip));
            }
        }
    }

    fn send<I: IntoIterator<Item = rerun::SerializedComponentColumn>>(
        &mut self,
        entity: &str,
        indexes: Vec<rerun::log::TimeColumn>,
        columns: Result<I, rerun::SerializationError>,
    ) {
        match columns {
            Ok(c) => self.rec.send_columns(entity, indexes, c),
            Err(e) => self.rec.note_serialization(e),
        }
    }

    /// Logs a contact event at run time `time`.
    pub fn log_event(&mut self, time: f64, kind: EventKind, phase: Phase, tip: &Point3<f64>) {
        self.rec.set_sim_time(self.offset + time);
        let level = match kind {
            EventKind::EndEffectorTouchesGland | EventKind::RobotTouchesGland => "WARN",
            _ => "INFO",
        };
        self.event(
            format!(
                "{} ({phase:?}), tip ({:.3}, {:.3}, {:.3}) mm",
                event_text(kind),
                tip.x * 1e3,
                tip.y * 1e3,
                tip.z * 1e3
            ),
            level,
        );
    }

    fn event(&mut self, text: String, level: &str) {
        self.rec.log(
            EVENTS,
            &rerun::TextLog::new(text).with_level(rerun::TextLogLevel::from(level)),
        );
    }

    /// Marks the start of plan entry `index` at run time `time`.
    pub fn start_target(&mut self, index: usize, planned: &Planned, time: f64) {
        self.rec.set_sequence("target", index as i64 + 1);
        self.rec.set_sim_time(self.offset + time);
        self.trail.clear();
        let q = &planned.solution.joints;
        let what = match planned.target {
            Some(t) => format!(
                "target t{}: ({:.3}, {:.3}, {:.3}) mm",
                index + 1,
                t.x * 1e3,
                t.y * 1e3,
                t.z * 1e3
            ),
            None => format!("setpoint t{}", index + 1),
        };
        let setpoint = format!(
            "translation {:.3} mm, rotation {:.3} deg, insertion {:.3} mm",
            q.translation * 1e3,
            q.rotation.to_degrees(),
            q.insertion * 1e3
        );
        if planned.execute {
            self.event(format!("{what}: start, {setpoint}"), "INFO");
        } else {
            let why = self
                .notes
                .get(index)
                .map(|n| n.join("; "))
                .unwrap_or_default();
            self.event(format!("{what}: rejected before any motion: {why}"), "WARN");
        }
    }

    /// Logs the end of plan entry `index`: its trail and landing at the
    /// measurement, and its outcome. `landed` is where the tip ends up in
    /// the robot frame (the simulated tip, or the deflected one).
    pub fn finish_target(&mut self, index: usize, run: &TargetRun, landed: &Point3<f64>) {
        self.rec.set_sim_time(self.offset + run.time_span.1);
        let path = scene::target_path(index);
        let measured = run.outcome.measured();
        if measured {
            self.trail.push(mm3(&run.tip));
            if landed != &run.tip {
                self.trail.push(mm3(landed));
            }
            self.tips[index] = Some([run.tip.x, run.tip.y, run.tip.z]);
            self.rec.log(
                &format!("{path}/landed"),
                &rerun::Points3D::new([mm3(landed)])
                    .with_radii([0.8])
                    .with_colors([[40, 200, 90, 255]])
                    .with_labels([format!("t{} landed", index + 1)]),
            );
        }
        let trail = std::mem::take(&mut self.trail);
        self.rec.log(
            &format!("{path}/trail"),
            &rerun::LineStrips3D::new([trail]).with_radii([0.15]),
        );
        let text = format!(
            "t{}: {} at {:.3} s, tip {:.5} mm from the FK of its setpoint",
            index + 1,
            serde_json::to_value(&run.outcome)
                .ok()
                .and_then(|v| v["kind"].as_str().map(str::to_string))
                .unwrap_or_default(),
            self.offset + run.time_span.1,
            run.tip_deviation() * 1e3
        );
        self.event(text, if measured { "INFO" } else { "ERROR" });
    }

    /// Logs the measured tips as a static document and hands the recorder back.
    pub fn finish(self) -> &'r mut Recorder {
        let results = SimResults { tips_m: self.tips };
        let text = serde_json::to_string_pretty(&results).unwrap_or_default();
        self.rec.document(RESULTS, &text, "text/plain");
        self.rec
    }
}

fn event_text(kind: EventKind) -> &'static str {
    match kind {
        EventKind::NeedleEntersGland => "needle enters the gland",
        EventKind::NeedleLeavesGland => "needle leaves the gland",
        EventKind::EndEffectorTouchesGland => "END EFFECTOR TOUCHES THE GLAND",
        EventKind::EndEffectorLeavesGland => "end effector leaves the gland",
        EventKind::RobotTouchesGland => "ROBOT TOUCHES THE GLAND",
        EventKind::RobotLeavesGland => "robot leaves the gland",
    }
}

/// Records a run in one world as it happens: events at once, samples
/// gathered per target and logged as columns when the target ends.
struct Live<'a, 'r> {
    recorder: &'a mut SimRecorder<'r>,
    samples: Vec<StepSample>,
}

impl SimObserver for Live<'_, '_> {
    fn target_started(&mut self, index: usize, planned: &Planned, world: &SimWorld) {
        self.recorder.start_target(index, planned, world.time());
        self.samples.clear();
        if index == 0 {
            let q = &planned.solution.joints;
            self.samples
                .push(self.recorder.sampler.sample(world, Phase::Retract, q));
        }
    }

    fn step(&mut self, world: &SimWorld, phase: Phase, setpoint: &JointValues) {
        for kind in world.step_events() {
            self.recorder
                .log_event(world.time(), *kind, phase, &world.tip());
        }
        if self.recorder.sampler.due(world) {
            self.samples
                .push(self.recorder.sampler.sample(world, phase, setpoint));
        }
    }

    fn target_finished(&mut self, index: usize, _planned: &Planned, run: Option<&TargetRun>) {
        self.recorder.log_samples(index, &self.samples);
        if let Some(run) = run {
            self.recorder.finish_target(index, run, &run.tip);
        }
    }
}

/// Runs `plan` in the physics while recording it onto `rec` (see
/// [`SimRecorder::new`]), then logs the provenance and the results.
#[allow(clippy::too_many_arguments)]
pub fn simulate_recorded(
    rec: &mut Recorder,
    model: &RobotModel,
    mri_from_robot: &crate::frames::Transform,
    config: SimConfig,
    plan: &[Planned],
    notes: Vec<Vec<String>>,
    hz: f64,
    provenance: &SimProvenance,
) -> Result<(Vec<Option<TargetRun>>, f64), crate::sim::SimError> {
    let text = serde_json::to_string_pretty(provenance).unwrap_or_default();
    rec.document(PROVENANCE, &text, "text/plain");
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
    let out = simulate_observed(
        model,
        config,
        ControlConfig::default(),
        plan,
        &mut Live {
            recorder: &mut recorder,
            samples: Vec::new(),
        },
    )?;
    recorder.finish();
    Ok(out)
}

/// How a replay compared with its recording.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReplayReport {
    /// The recording.
    pub file: String,
    /// The program that recorded it.
    pub recorded_by: String,
    /// The program replaying it.
    pub replayed_by: String,
    /// Plan entries.
    pub targets: usize,
    /// Entries whose measured tips are bit for bit the same.
    pub identical: usize,
    /// Largest tip difference, mm (0 when identical).
    pub max_difference_mm: f64,
    /// Entries measured in one run but not the other.
    pub mismatched: usize,
    /// Whether the physics reproduced the recording exactly.
    pub reproduced: bool,
}

impl ReplayReport {
    /// One paragraph.
    pub fn render(&self) -> String {
        format!(
            "{}: recorded by {}, replayed by {}\n{} of {} targets reproduced bit for bit; largest tip difference {:.9} mm; {} measured in one run only\n{}\n",
            self.file,
            self.recorded_by,
            self.replayed_by,
            self.identical,
            self.targets,
            self.max_difference_mm,
            self.mismatched,
            if self.reproduced {
                "reproduced: yes"
            } else {
                "reproduced: NO"
            }
        )
    }
}

/// Why a replay cannot run.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The file is not a readable recording.
    #[error(transparent)]
    Read(#[from] super::read::ReadError),
    /// It holds no (valid) provenance.
    #[error("{file}: {message}")]
    Provenance {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// The recorded URDF no longer loads.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    /// The physics refused the recorded settings.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
}

/// Re-runs the simulation a recording describes and compares its tips with the recorded ones.
pub fn replay(path: &Path) -> Result<ReplayReport, ReplayError> {
    let recording = super::read::read(path)?;
    let file = recording.file.clone();
    let bad = |message: String| ReplayError::Provenance {
        file: file.clone(),
        message,
    };
    let text = recording.document(PROVENANCE).ok_or_else(|| {
        bad(format!(
            "no {PROVENANCE}: not a recording needle-twin wrote"
        ))
    })?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(format!("{PROVENANCE}: {e}")))?;
    if let Some(kind) = value.get("kind").and_then(|k| k.as_str()) {
        return Err(bad(format!(
            "a recording of `{kind}`: replay re-runs simulations (`simulate --record` and the main job)"
        )));
    }
    let provenance: SimProvenance =
        serde_json::from_value(value).map_err(|e| bad(format!("{PROVENANCE}: {e}")))?;
    let recorded: SimResults = recording
        .document(RESULTS)
        .ok_or_else(|| bad(format!("no {RESULTS}: the run did not finish")))
        .and_then(|t| serde_json::from_str(&t).map_err(|e| bad(format!("{RESULTS}: {e}"))))?;
    let model = RobotModel::from_urdf_str(&provenance.urdf_text, &provenance.urdf_file)?;
    let kin = Kinematics::new(&model);
    let plan: Vec<Planned> = provenance
        .plan
        .iter()
        .map(|e| {
            let joints = JointValues {
                translation: e.joints[0],
                rotation: e.joints[1],
                insertion: e.joints[2],
            };
            Planned {
                target: e.target_m.map(Point3::from),
                solution: IkSolution {
                    joints,
                    limits: kin.check_limits(&joints),
                },
                execute: e.execute,
            }
        })
        .collect();
    let config = provenance.sim.to_config();
    let runs: Vec<Option<TargetRun>> = if provenance.separate_worlds {
        let mut runs = Vec::with_capacity(plan.len());
        for p in &plan {
            let (mut r, _) = crate::sim::simulate(
                &model,
                config,
                ControlConfig::default(),
                std::slice::from_ref(p),
                &mut |_, _, _| {},
            )?;
            runs.push(r.pop().flatten());
        }
        runs
    } else {
        crate::sim::simulate(
            &model,
            config,
            ControlConfig::default(),
            &plan,
            &mut |_, _, _| {},
        )?
        .0
    };
    let mut identical = 0;
    let mut mismatched = 0;
    let mut max_diff: f64 = 0.0;
    for (i, run) in runs.iter().enumerate() {
        let now = run
            .as_ref()
            .filter(|r| r.outcome.measured())
            .map(|r| [r.tip.x, r.tip.y, r.tip.z]);
        match (recorded.tips_m.get(i).copied().flatten(), now) {
            (Some(a), Some(b)) => {
                if a == b {
                    identical += 1;
                } else {
                    let d = (Vector3::from(a) - Vector3::from(b)).norm() * 1e3;
                    max_diff = max_diff.max(d);
                }
            }
            (None, None) => identical += 1,
            _ => mismatched += 1,
        }
    }
    let targets = plan.len();
    Ok(ReplayReport {
        file,
        recorded_by: provenance.program.clone(),
        replayed_by: program(),
        targets,
        identical,
        max_difference_mm: max_diff,
        mismatched,
        reproduced: identical == targets && recorded.tips_m.len() == targets,
    })
}

/// `needle-twin <version>`.
pub fn program() -> String {
    format!("needle-twin {}", env!("CARGO_PKG_VERSION"))
}

/// The recorded target and landed tip of entry `index` (0-based), robot frame, mm.
pub fn target_and_landing(
    recording: &super::read::Recording,
    index: usize,
) -> (Option<[f32; 3]>, Option<[f32; 3]>) {
    let path = scene::target_path(index);
    let first =
        |rows: Vec<(Option<f64>, Vec<[f32; 3]>)>| rows.last().and_then(|(_, p)| p.first().copied());
    (
        first(recording.points(&path)),
        first(recording.points(&format!("{path}/landed"))),
    )
}
