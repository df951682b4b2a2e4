//! Recording a simulation: the robot's links moving on the `sim_time`
//! timeline (and the `target` sequence), the tip trail, joint values and
//! tracking error as scalar plots, contact and outcome events as a text log;
//! and, as static data, everything needed to run it again
//! ([`super::SimProvenance`]) and what it measured ([`super::SimResults`]),
//! which `needle-twin replay` (`app::replay`) compares.

use super::provenance::{RESULTS, SimResults};
use super::scene::{self, LinkTree};
use super::{Recorder, mm3};
use crate::kinematics::{JointValues, Kinematics};
use crate::model::RobotModel;
use crate::sim::{EventKind, Phase, Planned, Sampler, SimConfig, StepSample, TargetRun};
use nalgebra::Point3;

mod live;

pub use live::Live;

/// Entity of the event log.
pub const EVENTS: &str = "events";
/// Entity of the moving tip.
pub const TIP: &str = "world/robot/tip";

/// Makes the time columns of one target's samples (sim_time and target),
/// afresh for each entity sent.
type Indexes<'a> = dyn Fn() -> Vec<rerun::log::TimeColumn> + 'a;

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
    /// The current target's events (time, text, level), logged in time
    /// order when it ends: the physics reports some after the measurement
    /// that ends a target's run.
    pending: Vec<(f64, String, &'static str)>,
    /// The targets, drawn at the end in the colour of their outcome.
    targets: Vec<(usize, Point3<f64>)>,
    outcomes: Vec<Option<&'static str>>,
    /// Height of the needle's pivot above the carriage, m.
    pivot_z: f64,
    /// Each plan entry's name in the recording's texts (`t1`, ... unless set).
    labels: Vec<String>,
    /// With tissue, the targets are drawn again in the gland.
    in_gland: bool,
    /// Added to every time logged.
    pub offset: f64,
}

/// The commanded joints: three series, translation (mm), rotation (deg),
/// insertion (mm).
pub const PLOT_COMMANDED: &str = "plots/joints/commanded";
/// The achieved joints, as [`PLOT_COMMANDED`].
pub const PLOT_ACHIEVED: &str = "plots/joints/achieved";
/// The names of the joint series, in order.
pub const JOINT_SERIES: [&str; 3] = ["translation (mm)", "rotation (deg)", "insertion (mm)"];
/// Distance of the simulated tip from the FK of the step's setpoint, mm.
pub const PLOT_TIP_ERROR: &str = "plots/tip_error_mm";
/// The tissue: two series, the axial force on the needle (N) and how far
/// the gland's centre moved from rest (mm).
pub const PLOT_TISSUE: &str = "plots/tissue";
/// The names of the tissue series, in order.
pub const TISSUE_SERIES: [&str; 2] = ["needle force (N)", "gland displacement (mm)"];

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
        if let Some(g) = &config.gland() {
            scene::gland(rec, g);
        }
        let in_gland = config.tissue().is_some();
        // Links fixed to their parent (and the root) are logged once, as
        // static transforms; only the moving ones are logged per step.
        let poses = scene::link_poses(model, &JointValues::home(model));
        let paths = model
            .urdf
            .links
            .iter()
            .zip(&poses)
            .map(|(l, (pose, moving))| {
                let path = tree.path(&l.name)?;
                if *moving {
                    Some(path.to_string())
                } else {
                    rec.log_static(path, &super::transform_mm(pose));
                    None
                }
            })
            .collect();
        for (entity, names) in [
            (PLOT_COMMANDED, &JOINT_SERIES[..]),
            (PLOT_ACHIEVED, &JOINT_SERIES[..]),
            (PLOT_TISSUE, &TISSUE_SERIES[..]),
        ] {
            rec.log_static(
                entity,
                &rerun::SeriesLines::new().with_names(names.iter().copied()),
            );
        }
        Self {
            rec,
            paths,
            kin: Kinematics::new(model),
            sampler: Sampler::new(model, Sampler::every_for(hz, config.dt())),
            notes,
            trail: Vec::new(),
            tips: vec![None; entries],
            pending: Vec::new(),
            targets: targets.to_vec(),
            outcomes: vec![None; entries],
            pivot_z: model.pivot_z,
            labels: (1..=entries).map(|k| format!("t{k}")).collect(),
            in_gland,
            offset: 0.0,
        }
    }

    /// Names the plan entries in the recording's texts (a CSV's labels);
    /// entity paths keep their numbers.
    pub fn set_labels(&mut self, labels: Vec<String>) {
        for (l, given) in self.labels.iter_mut().zip(labels) {
            *l = given;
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
        self.log_links(samples, &indexes);
        let tips = rerun::Points3D::update_fields()
            .with_positions(samples.iter().map(|s| mm3(&s.tip)))
            .columns_of_unit_batches();
        self.send(TIP, indexes(), tips);
        self.log_series(samples, &indexes);
        self.log_tissue(samples, &indexes);
        for s in samples {
            if s.phase != Phase::Withdraw {
                self.trail.push(mm3(&s.tip));
            }
        }
    }

    /// Every link's transform relative to its parent, one column each.
    fn log_links(&mut self, samples: &[StepSample], indexes: &Indexes<'_>) {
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
    }

    /// The plots' series: the joints commanded and achieved, and the tip's
    /// distance from the setpoints' FK.
    fn log_series(&mut self, samples: &[StepSample], indexes: &Indexes<'_>) {
        // The joints as one entity of three series each (commanded and
        // achieved): every entity's row costs its own row id and times, so
        // three series in one row take a third of the overhead.
        let joints = |get: &dyn Fn(&StepSample) -> JointValues| -> Vec<f64> {
            samples
                .iter()
                .flat_map(|s| {
                    let q = get(s);
                    [
                        q.translation * 1e3,
                        q.rotation.to_degrees(),
                        q.insertion * 1e3,
                    ]
                })
                .collect()
        };
        let tip_error: Vec<f64> = samples
            .iter()
            .map(|s| (s.tip - self.kin.fk(&s.setpoint)).norm() * 1e3)
            .collect();
        let n = samples.len();
        let series = [
            (PLOT_COMMANDED, joints(&|s| s.setpoint), 3),
            (PLOT_ACHIEVED, joints(&|s| s.achieved), 3),
            (PLOT_TIP_ERROR, tip_error, 1),
        ];
        for (entity, values, width) in series {
            let columns = rerun::Scalars::update_fields()
                .with_scalars(values)
                .columns(std::iter::repeat_n(width, n));
            self.send(entity, indexes(), columns);
        }
    }

    /// The gland's pose and the tissue's plot, when every sample has them.
    fn log_tissue(&mut self, samples: &[StepSample], indexes: &Indexes<'_>) {
        let n = samples.len();
        let tissue: Vec<&crate::sim::TissueSample> =
            samples.iter().filter_map(|s| s.tissue.as_ref()).collect();
        if tissue.len() == samples.len() {
            let columns = rerun::Transform3D::update_fields()
                .with_many_translation(tissue.iter().map(|t| t.gland.0))
                .with_many_quaternion(
                    tissue
                        .iter()
                        .map(|t| rerun::Quaternion::from_xyzw(t.gland.1)),
                )
                .columns_of_unit_batches();
            self.send(scene::GLAND, indexes(), columns);
            let values: Vec<f64> = tissue.iter().flat_map(|t| [t.force, t.shift_mm]).collect();
            let columns = rerun::Scalars::update_fields()
                .with_scalars(values)
                .columns(std::iter::repeat_n(2, n));
            self.send(PLOT_TISSUE, indexes(), columns);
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
        let level = match kind {
            EventKind::EndEffectorTouchesGland | EventKind::RobotTouchesGland => "WARN",
            _ => "INFO",
        };
        self.event(
            self.offset + time,
            format!(
                "{} ({}), tip ({:.3}, {:.3}, {:.3}) mm",
                event_text(kind),
                phase.name(),
                tip.x * 1e3,
                tip.y * 1e3,
                tip.z * 1e3
            ),
            level,
        );
    }

    fn event(&mut self, time: f64, text: String, level: &'static str) {
        self.pending.push((time, text, level));
    }

    /// Logs the pending events in time order (ties in the order they came).
    fn flush_events(&mut self) {
        let mut events = std::mem::take(&mut self.pending);
        events.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (time, text, level) in events {
            self.rec.set_sim_time(time);
            self.rec.log(
                EVENTS,
                &rerun::TextLog::new(text).with_level(rerun::TextLogLevel::from(level)),
            );
        }
    }

    /// Marks the start of plan entry `index` at run time `time`.
    pub fn start_target(&mut self, index: usize, planned: &Planned, time: f64) {
        self.flush_events();
        self.rec.set_sequence("target", index as i64 + 1);
        self.rec.set_sim_time(self.offset + time);
        self.trail.clear();
        let q = &planned.solution.joints;
        let what = match planned.target {
            Some(t) => format!(
                "target {}: ({:.3}, {:.3}, {:.3}) mm",
                scene::label(&self.labels, index),
                t.x * 1e3,
                t.y * 1e3,
                t.z * 1e3
            ),
            None => format!("setpoint {}", scene::label(&self.labels, index)),
        };
        let setpoint = format!(
            "translation {:.3} mm, rotation {:.3} deg, insertion {:.3} mm",
            q.translation * 1e3,
            q.rotation.to_degrees(),
            q.insertion * 1e3
        );
        let at = self.offset + time;
        if planned.execute {
            self.event(at, format!("{what}: start, {setpoint}"), "INFO");
        } else {
            let why = self
                .notes
                .get(index)
                .map(|n| n.join("; "))
                .unwrap_or_default();
            self.event(
                at,
                format!("{what}: rejected before any motion: {why}"),
                "WARN",
            );
            if let Some(o) = self.outcomes.get_mut(index) {
                *o = Some("rejected");
            }
        }
    }

    /// Logs the end of plan entry `index`: its trail and landing at the
    /// measurement, and its outcome. `landed` is where the tip ends up in
    /// the robot frame (the simulated tip, or the deflected one).
    pub fn finish_target(&mut self, index: usize, run: &TargetRun, landed: &Point3<f64>) {
        self.rec.set_sim_time(self.offset + run.time_span.1);
        let path = scene::target_path(index);
        let measured = run.outcome.measured();
        if let Some(o) = self.outcomes.get_mut(index) {
            *o = Some(run.outcome.kind());
        }
        if run.needle_shape.len() > 2 {
            let m = run.gland_motion;
            let t = m.translation.vector * 1e3;
            let q = m.rotation;
            self.rec.log(
                scene::GLAND,
                &rerun::Transform3D::from_translation_rotation(
                    [t.x as f32, t.y as f32, t.z as f32],
                    rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
                ),
            );
            self.rec.log(
                &format!("{path}/needle"),
                &rerun::LineStrips3D::new([run.needle_shape.iter().map(mm3).collect::<Vec<_>>()])
                    .with_radii([0.635])
                    .with_colors([[190, 190, 205, 255]]),
            );
        } else if measured && landed != &run.tip {
            // Bent at its pivot (the rigid world's deflection): the needle
            // as it is, a straight line from the pivot to where it landed.
            let pivot = Point3::new(0.0, 0.0, run.achieved.translation + self.pivot_z);
            self.rec.log(
                &format!("{path}/needle"),
                &rerun::LineStrips3D::new([[mm3(&pivot), mm3(landed)]])
                    .with_radii([0.635])
                    .with_colors([[190, 190, 205, 255]]),
            );
        }
        if measured {
            self.trail.push(mm3(&run.tip));
            if landed != &run.tip {
                self.trail.push(mm3(landed));
            }
            self.tips[index] = Some([run.tip.x, run.tip.y, run.tip.z]);
            self.rec.log(
                &format!("{path}/landed"),
                &rerun::Points3D::new([mm3(landed)])
                    .with_radii([0.5])
                    .with_colors([[250, 250, 250, 255]])
                    .with_labels([format!("{} landed", scene::label(&self.labels, index))])
                    .with_show_labels(false),
            );
        }
        let trail = std::mem::take(&mut self.trail);
        self.rec.log(
            &format!("{path}/trail"),
            &rerun::LineStrips3D::new([trail]).with_radii([0.15]),
        );
        let text = format!(
            "{}: {} at {:.3} s, tip {:.5} mm from the FK of its setpoint",
            scene::label(&self.labels, index),
            run.outcome.kind(),
            self.offset + run.time_span.1,
            run.tip_deviation() * 1e3
        );
        self.event(
            self.offset + run.time_span.1,
            text,
            if measured { "INFO" } else { "ERROR" },
        );
        self.flush_events();
        // What the caller logs next belongs to the measurement.
        self.rec.set_sim_time(self.offset + run.time_span.1);
        // Each target's data on disk before the next: the stream would
        // otherwise queue in memory as fast as the physics logs it.
        self.rec.flush();
    }

    /// Logs the measured tips as a static document and hands the recorder back.
    pub fn finish(mut self) -> &'r mut Recorder {
        self.flush_events();
        scene::targets(self.rec, &self.targets, &self.outcomes, &self.labels);
        if self.in_gland {
            // Fixed in the gland: its transform carries them where it moves.
            scene::targets_in_gland(self.rec, &self.targets, &self.labels);
        }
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
        EventKind::Puncture(crate::tissue::LayerKind::RectalWall) => "puncture: rectal wall",
        EventKind::Puncture(crate::tissue::LayerKind::Periprostatic) => {
            "puncture: peri-prostatic tissue"
        }
        EventKind::Puncture(crate::tissue::LayerKind::Gland) => "puncture: gland capsule",
    }
}
