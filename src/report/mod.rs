//! What the command line prints: serialisable reports in user units (mm, deg)
//! and their terminal rendering. No computation beyond unit conversion.

pub mod calibration;
pub mod campaign;
pub mod collision;
pub mod inspect;
pub mod reach;

use crate::collision::{Assessment, Constraint, Reason};
use crate::frames::Frame;
use crate::geometry::{Gland, mm, point_mm};
use crate::kinematics::{JointValues, LimitCheck, LimitSide, LimitViolation, fk_frames};
use crate::model::{JointId, RobotModel};
use crate::rom::{Interval, NotesFigures, RangeOfMotion, urdf_interval};
use crate::sim::EventKind;
use collision::CollisionUser;
use nalgebra::Point3;
use serde::Serialize;
use std::fmt::Write as _;

/// Joint values in user units.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct JointsUser {
    /// Translation, mm.
    pub translation_mm: f64,
    /// Rotation, degrees.
    pub rotation_deg: f64,
    /// Insertion, mm.
    pub insertion_mm: f64,
}

impl From<&JointValues> for JointsUser {
    fn from(q: &JointValues) -> Self {
        Self {
            translation_mm: mm(q.translation),
            rotation_deg: q.rotation.to_degrees(),
            insertion_mm: mm(q.insertion),
        }
    }
}

/// Why a target or configuration is refused, for JSON.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ReasonUser {
    /// What stops it: `joint_limit`, `needle_inside_end_effector` or `clearance`.
    pub kind: &'static str,
    /// The constraint, as the reach report counts it.
    pub constraint: Constraint,
    /// The joint at fault, for a joint limit.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub joint: Option<JointId>,
    /// The value asked for (joint value, insertion, least clearance), in `unit`.
    pub value: f64,
    /// The bound it breaks (limit, insertion at which the tip emerges, gap), same unit.
    pub limit: f64,
    /// How far past the bound, same unit.
    pub excess: f64,
    /// `lower` or `upper`, for a joint limit.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub side: Option<LimitSide>,
    /// `mm` or `deg`.
    pub unit: &'static str,
    /// One sentence.
    pub message: String,
}

impl From<&Reason> for ReasonUser {
    fn from(r: &Reason) -> Self {
        let (value, limit, excess, unit) = r.user_numbers();
        let (kind, joint, side) = match r {
            Reason::Limit(v) => ("joint_limit", Some(v.joint), Some(v.side)),
            Reason::NeedleInsideEndEffector { .. } => ("needle_inside_end_effector", None, None),
            Reason::Clearance { .. } => ("clearance", None, None),
        };
        Self {
            kind,
            constraint: r.constraint(),
            joint,
            value,
            limit,
            excess,
            side,
            unit,
            message: r.to_string(),
        }
    }
}

impl From<&LimitViolation> for ReasonUser {
    fn from(v: &LimitViolation) -> Self {
        Self::from(&Reason::Limit(*v))
    }
}

fn reasons(check: &LimitCheck) -> Vec<ReasonUser> {
    check.violations().map(ReasonUser::from).collect()
}

/// Every reason of an assessment, for JSON.
pub fn assessment_reasons(a: &Assessment) -> Vec<ReasonUser> {
    a.reasons().map(ReasonUser::from).collect()
}

/// A frame's pose in the robot frame.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct FramePose {
    /// The frame's name (URDF link name).
    pub frame: String,
    /// Origin, robot frame, mm.
    pub position_mm: [f64; 3],
    /// Orientation as a unit quaternion `[x, y, z, w]`.
    pub quaternion_xyzw: [f64; 4],
}

/// `fk`: every frame at one configuration.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct FkReport {
    /// The configuration.
    pub joints: JointsUser,
    /// Whether every joint is within its URDF limits.
    pub within_limits: bool,
    /// The joints outside their limits.
    pub reasons: Vec<ReasonUser>,
    /// The needle tip, robot frame, mm.
    pub tip_mm: [f64; 3],
    /// The markers `marker_1..4`, robot frame, mm.
    pub markers_mm: Vec<[f64; 3]>,
    /// Every frame, robot frame.
    pub frames: Vec<FramePose>,
}

impl FkReport {
    /// Forward kinematics of every frame of `model` at `q`.
    pub fn new(model: &RobotModel, q: &JointValues, check: LimitCheck) -> Self {
        let g = fk_frames(model, q);
        let frames: Vec<FramePose> = g
            .frames()
            .filter_map(|f| {
                let t = g.get(Frame::Robot, f).ok()?;
                let qn = t.iso.rotation.quaternion();
                Some(FramePose {
                    frame: f.to_string(),
                    position_mm: point_mm(&t.origin()),
                    quaternion_xyzw: [qn.i, qn.j, qn.k, qn.w],
                })
            })
            .collect();
        let pos = |f: Frame| {
            g.get(Frame::Robot, f)
                .map(|t| point_mm(&t.origin()))
                .unwrap_or([0.0; 3])
        };
        Self {
            joints: q.into(),
            within_limits: check.ok(),
            reasons: reasons(&check),
            tip_mm: pos(Frame::NeedleTip),
            markers_mm: model
                .markers
                .iter()
                .map(|mk| pos(Frame::MarkerPoint(mk.index)))
                .collect(),
            frames,
        }
    }

    /// The terminal table.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let j = &self.joints;
        let _ = writeln!(
            s,
            "joints: translation {:.3} mm, rotation {:.3} deg, insertion {:.3} mm: {}",
            j.translation_mm,
            j.rotation_deg,
            j.insertion_mm,
            if self.within_limits {
                "within limits"
            } else {
                "OUTSIDE LIMITS"
            }
        );
        for r in &self.reasons {
            let _ = writeln!(s, "  {}", r.message);
        }
        let _ = writeln!(
            s,
            "{:<14}{:>11}{:>11}{:>11}   (robot frame, mm)",
            "frame", "x", "y", "z"
        );
        for f in &self.frames {
            let p = f.position_mm;
            let _ = writeln!(
                s,
                "{:<14}{:>11.3}{:>11.3}{:>11.3}",
                f.frame, p[0], p[1], p[2]
            );
        }
        s
    }
}

/// `ik`: the joint values for one target, and every check on them.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct IkReport {
    /// The target in the robot frame, mm.
    pub target_robot_mm: [f64; 3],
    /// The target as given in MRI coordinates, mm, when it was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_mri_mm: Option<[f64; 3]>,
    /// Translation, mm.
    pub translation_mm: f64,
    /// Rotation, degrees.
    pub rotation_deg: f64,
    /// Insertion, mm.
    pub insertion_mm: f64,
    /// Whether the robot can put its tip there (limits and collisions).
    pub reachable: bool,
    /// Every reason it cannot (empty when reachable).
    pub reasons: Vec<ReasonUser>,
    /// Needle, end effector and gland at the setpoint, reached from the rest position.
    pub collisions: CollisionUser,
}

impl IkReport {
    /// The report of one assessed target.
    pub fn new(
        target_robot: &Point3<f64>,
        target_mri: Option<&Point3<f64>>,
        a: &Assessment,
    ) -> Self {
        let j = JointsUser::from(&a.solution.joints);
        Self {
            target_robot_mm: point_mm(target_robot),
            target_mri_mm: target_mri.map(point_mm),
            translation_mm: j.translation_mm,
            rotation_deg: j.rotation_deg,
            insertion_mm: j.insertion_mm,
            reachable: a.ok(),
            reasons: assessment_reasons(a),
            collisions: a.into(),
        }
    }

    /// The terminal lines.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let t = self.target_robot_mm;
        if let Some(p) = self.target_mri_mm {
            let _ = writeln!(
                s,
                "target (MRI):   ({:.3}, {:.3}, {:.3}) mm",
                p[0], p[1], p[2]
            );
        }
        let _ = writeln!(
            s,
            "target (robot): ({:.3}, {:.3}, {:.3}) mm",
            t[0], t[1], t[2]
        );
        let _ = writeln!(s, "translation {:>10.3} mm", self.translation_mm);
        let _ = writeln!(s, "rotation    {:>10.3} deg", self.rotation_deg);
        let _ = writeln!(s, "insertion   {:>10.3} mm", self.insertion_mm);
        if self.reachable {
            let _ = writeln!(s, "reachable: yes");
        } else {
            let _ = writeln!(s, "reachable: no");
            for r in &self.reasons {
                let _ = writeln!(s, "  {}", r.message);
            }
        }
        let _ = writeln!(s, "collision checks:");
        s.push_str(&self.collisions.render());
        s
    }
}

/// One joint's row of the `rom` report, user units.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct RomRow {
    /// The joint.
    pub joint: JointId,
    /// `mm` or `deg`.
    pub unit: &'static str,
    /// The range the gland needs, `[lo, hi]`.
    pub needed: [f64; 2],
    /// Its span.
    pub needed_span: f64,
    /// The course notes' figure (a span for translation and rotation, the depth for insertion).
    pub notes: f64,
    /// The figure of ours to compare with the course notes' one.
    pub derived: f64,
    /// Whether the course notes' figure holds to 0.01 of its unit.
    pub notes_hold: bool,
    /// The URDF's limits `[lower, upper]`.
    pub urdf_limits: [f64; 2],
    /// Whether the URDF limits contain the needed range.
    pub urdf_covers: bool,
    /// One line on the difference.
    pub explanation: String,
}

/// `rom`: the ranges of motion the gland needs, beside the course notes and the URDF.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct RomReport {
    /// Gland centre, robot frame, mm.
    pub gland_centre_mm: [f64; 3],
    /// Gland radius, mm.
    pub gland_radius_mm: f64,
    /// Needle angle from the URDF, degrees.
    pub needle_angle_deg: f64,
    /// Depth at which the tip leaves the end effector, mm.
    pub needle_exit_depth_mm: f64,
    /// End-effector to gland clearance, mm.
    pub clearance_mm: f64,
    /// The rectal wall gap the clearance must respect, mm.
    pub rectal_wall_gap_mm: f64,
    /// One row per joint.
    pub joints: Vec<RomRow>,
}

/// Two figures agree when they round to the same hundredth.
const NOTES_TOL: f64 = 0.01;

impl RomReport {
    /// Builds the report from the closed-form ranges.
    pub fn new(
        model: &RobotModel,
        gland: &Gland,
        gap: f64,
        rom: &RangeOfMotion,
        notes: &NotesFigures,
    ) -> Self {
        let row = |id: JointId,
                   needed: &Interval,
                   notes_si: f64,
                   derived_si: f64,
                   explanation: String| {
            let urdf = urdf_interval(model, id);
            let u = |x: f64| id.to_user(x);
            RomRow {
                joint: id,
                unit: id.user_unit(),
                needed: [u(needed.lo), u(needed.hi)],
                needed_span: u(needed.span()),
                notes: u(notes_si),
                derived: u(derived_si),
                notes_hold: (u(notes_si) - u(derived_si)).abs() <= NOTES_TOL,
                urdf_limits: [u(urdf.lo), u(urdf.hi)],
                urdf_covers: urdf.covers(needed, 1e-12),
                explanation,
            }
        };
        let a_deg = model.needle_angle.to_degrees();
        let joints = vec![
            row(
                JointId::Translation,
                &rom.translation,
                notes.translation_span,
                rom.translation.span(),
                format!(
                    "the course notes take 2 R; the tip also rises d cos({a_deg:.0} deg) with depth, so t = z - rho cot(a) spans 2 R / sin(a)"
                ),
            ),
            row(
                JointId::Rotation,
                &rom.rotation,
                notes.rotation_span,
                rom.rotation.span(),
                "the course notes use 2 atan(R / D); the tangent from the axis to the sphere is at asin(R / D), so 2 asin(R / D)"
                    .to_string(),
            ),
            row(
                JointId::Insertion,
                &rom.insertion,
                notes.insertion_depth,
                rom.insertion.hi,
                format!(
                    "the course notes' deepest point (D + R) / sin(a) holds; the shallowest is (D - R) / sin(a), and the needle must retract below {:.3} mm to clear the end effector",
                    mm(rom.needle_exit_depth)
                ),
            ),
        ];
        Self {
            gland_centre_mm: point_mm(&gland.centre),
            gland_radius_mm: mm(gland.radius),
            needle_angle_deg: a_deg,
            needle_exit_depth_mm: mm(rom.needle_exit_depth),
            clearance_mm: mm(rom.clearance),
            rectal_wall_gap_mm: mm(gap),
            joints,
        }
    }

    /// The terminal table.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let c = self.gland_centre_mm;
        let _ = writeln!(
            s,
            "gland: centre ({:.3}, {:.3}, {:.3}) mm (robot frame), radius {:.3} mm; needle angle {:.3} deg",
            c[0], c[1], c[2], self.gland_radius_mm, self.needle_angle_deg
        );
        let _ = writeln!(
            s,
            "{:<12} {:>22} {:>9} {:>9} {:>9} {:>6} {:>22} {:>7}",
            "joint", "needed", "span", "notes", "derived", "holds", "URDF limits", "covers"
        );
        for r in &self.joints {
            let _ = writeln!(
                s,
                "{:<12} {:>22} {:>9.3} {:>9.3} {:>9.3} {:>6} {:>22} {:>7}",
                r.joint.name(),
                format!("[{:.3}, {:.3}] {}", r.needed[0], r.needed[1], r.unit),
                r.needed_span,
                r.notes,
                r.derived,
                if r.notes_hold { "yes" } else { "no" },
                format!(
                    "[{:.3}, {:.3}] {}",
                    r.urdf_limits[0], r.urdf_limits[1], r.unit
                ),
                if r.urdf_covers { "yes" } else { "NO" },
            );
        }
        let _ = writeln!(
            s,
            "(notes/derived: span for translation and rotation, deepest depth for insertion)"
        );
        for r in &self.joints {
            let _ = writeln!(s, "{}: {}", r.joint.name(), r.explanation);
        }
        let _ = writeln!(
            s,
            "clearance end effector to gland: {:.3} mm (rectal wall gap {:.3} mm: {})",
            self.clearance_mm,
            self.rectal_wall_gap_mm,
            if self.clearance_mm >= self.rectal_wall_gap_mm - 1e-9 {
                "ok"
            } else {
                "TOO CLOSE"
            }
        );
        s
    }
}

/// `check`: a summary of a valid URDF.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CheckReport {
    /// The file.
    pub file: String,
    /// Always true: an invalid file is an error, exit 2.
    pub valid: bool,
    /// Needle angle from the end-effector axis, degrees.
    pub needle_angle_deg: f64,
    /// End-effector diameter, mm.
    pub end_effector_diameter_mm: f64,
    /// Needle diameter, mm.
    pub needle_diameter_mm: f64,
    /// Depth at which the tip leaves the end effector, mm.
    pub needle_exit_depth_mm: f64,
    /// Per joint: `[lower, upper]` in mm or deg, effort (N or N m), velocity (mm/s or deg/s).
    pub joints: Vec<CheckJoint>,
    /// Marker positions at home, robot frame, mm.
    pub markers_home_mm: Vec<[f64; 3]>,
}

/// One joint of the `check` report.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CheckJoint {
    /// The joint.
    pub joint: JointId,
    /// `[lower, upper]`, mm or deg.
    pub limits: [f64; 2],
    /// `mm` or `deg`.
    pub unit: &'static str,
    /// N for prismatic, N m for revolute.
    pub effort: f64,
    /// mm/s or deg/s.
    pub velocity: f64,
}

impl CheckReport {
    /// Summarises a validated model.
    pub fn new(model: &RobotModel) -> Self {
        let home = JointValues::home(model);
        Self {
            file: model.source.clone(),
            valid: true,
            needle_angle_deg: model.needle_angle.to_degrees(),
            end_effector_diameter_mm: mm(2.0 * model.end_effector.radius),
            needle_diameter_mm: mm(2.0 * model.needle.radius),
            needle_exit_depth_mm: mm(model.needle_exit_depth()),
            joints: JointId::ALL
                .iter()
                .map(|&id| {
                    let l = model.joint(id).limits;
                    CheckJoint {
                        joint: id,
                        limits: [id.to_user(l.lower), id.to_user(l.upper)],
                        unit: id.user_unit(),
                        effort: l.effort,
                        velocity: id.to_user(l.velocity),
                    }
                })
                .collect(),
            markers_home_mm: crate::kinematics::marker_positions(model, &home)
                .iter()
                .map(point_mm)
                .collect(),
        }
    }

    /// The terminal lines.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "{}: a valid needle guide", self.file);
        let _ = writeln!(
            s,
            "needle angle {:.3} deg; end effector diameter {:.3} mm; needle {:.3} mm, leaves the end effector at {:.3} mm",
            self.needle_angle_deg,
            self.end_effector_diameter_mm,
            self.needle_diameter_mm,
            self.needle_exit_depth_mm
        );
        for j in &self.joints {
            let _ = writeln!(
                s,
                "joint {:<12} [{:.3}, {:.3}] {}, effort {} {}, velocity {:.3} {}/s",
                j.joint.name(),
                j.limits[0],
                j.limits[1],
                j.unit,
                j.effort,
                if j.joint.is_angular() { "N m" } else { "N" },
                j.velocity,
                j.unit
            );
        }
        for (k, p) in self.markers_home_mm.iter().enumerate() {
            let _ = writeln!(
                s,
                "marker_{} at home: ({:.3}, {:.3}, {:.3}) mm",
                k + 1,
                p[0],
                p[1],
                p[2]
            );
        }
        s
    }
}

/// Mean, 95th percentile (nearest rank), maximum and RMS of a sample.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Stats {
    /// Arithmetic mean.
    pub mean: f64,
    /// 95th percentile, nearest rank.
    pub p95: f64,
    /// Largest value.
    pub max: f64,
    /// Root mean square.
    pub rms: f64,
}

impl Stats {
    /// The statistics of `values`, none for an empty sample.
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let rank = ((0.95 * v.len() as f64).ceil() as usize).clamp(1, v.len());
        Some(Self {
            mean: v.iter().sum::<f64>() / v.len() as f64,
            p95: v[rank - 1],
            max: v[v.len() - 1],
            rms: (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt(),
        })
    }
}

/// One target of `simulate`.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SimTargetReport {
    /// 1-based position in the run.
    pub index: usize,
    /// The tip target, robot frame, mm (none when joints were given directly).
    pub target_mm: Option<[f64; 3]>,
    /// The setpoints.
    pub commanded: JointsUser,
    /// Whether the setpoints are within every limit (a target that is not is
    /// rejected before any motion; raw `--joints` setpoints run regardless).
    pub reachable: bool,
    /// Why not, when not.
    pub reasons: Vec<ReasonUser>,
    /// Whether the physics ran it.
    pub executed: bool,
    /// The joint values the physics reached.
    pub achieved: Option<JointsUser>,
    /// The simulated tip, robot frame, mm.
    pub tip_mm: Option<[f64; 3]>,
    /// The closed-form FK of the setpoints, robot frame, mm.
    pub fk_commanded_mm: [f64; 3],
    /// Distance of the simulated tip from that FK, mm.
    pub tip_deviation_mm: Option<f64>,
    /// From the end of the insertion to settled, ms.
    pub settle_time_ms: Option<f64>,
    /// `settled`, `held_at_limit`, `not_settled`, `diverged` or `rejected`.
    #[serde(skip)]
    pub kind: &'static str,
    /// The outcome with its details (`kind` and, per kind, the joints held,
    /// the time waited or the reason).
    pub outcome: serde_json::Value,
    /// Contacts the physics reported while running it, in time order.
    pub events: Vec<SimEventUser>,
}

/// A contact event of the physics, user units.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SimEventUser {
    /// Simulated time, s.
    pub time_s: f64,
    /// `needle_enters_gland`, `needle_leaves_gland`, `end_effector_touches_gland`, ...
    pub kind: crate::sim::EventKind,
    /// The motion phase it happened in.
    pub phase: crate::sim::Phase,
    /// The needle tip then, robot frame, mm.
    pub tip_mm: [f64; 3],
}

impl From<&crate::sim::SimEvent> for SimEventUser {
    fn from(e: &crate::sim::SimEvent) -> Self {
        Self {
            time_s: e.time,
            kind: e.kind,
            phase: e.phase,
            tip_mm: point_mm(&e.tip),
        }
    }
}

/// The summary of a `simulate` run.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SimSummary {
    /// Targets given.
    pub targets: usize,
    /// Rejected before any motion.
    pub rejected: usize,
    /// Run in the physics.
    pub executed: usize,
    /// Settled on their setpoints.
    pub settled: usize,
    /// Held at a joint limit.
    pub held_at_limit: usize,
    /// Did not settle or diverged.
    pub faults: usize,
    /// Tip deviation from the FK of the setpoints, mm, over settled targets.
    pub tip_deviation_mm: Option<Stats>,
    /// Settling time, ms, over settled targets.
    pub settle_time_ms: Option<Stats>,
    /// Simulated time, s.
    pub simulated_s: f64,
    /// Times the physics saw the needle enter the gland.
    pub needle_entries: usize,
    /// Times it saw the end effector (or another robot link) touch the gland.
    pub robot_gland_contacts: usize,
}

/// `simulate`: every target and the summary.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SimReport {
    /// Physics settings: time step, ms.
    pub dt_ms: f64,
    /// Motor stiffness, 1/s^2.
    pub stiffness_per_s2: f64,
    /// Gravity in the robot frame, m/s^2.
    pub gravity_robot_m_per_s2: [f64; 3],
    /// Per target.
    pub results: Vec<SimTargetReport>,
    /// Summary.
    pub summary: SimSummary,
    /// The recording written, when one was asked for.
    pub recording: Option<String>,
}

impl SimReport {
    /// Collects the per-target reports into the run's report.
    pub fn new(
        config: &crate::sim::SimConfig,
        results: Vec<SimTargetReport>,
        simulated_s: f64,
    ) -> Self {
        let kind = |r: &SimTargetReport| r.kind;
        // Statistics over settled targets only: a joint held at a limit deviates by design.
        let measured: Vec<&SimTargetReport> =
            results.iter().filter(|r| kind(r) == "settled").collect();
        let count = |k: &str| results.iter().filter(|r| kind(r) == k).count();
        let devs: Vec<f64> = measured.iter().filter_map(|r| r.tip_deviation_mm).collect();
        let settles: Vec<f64> = measured.iter().filter_map(|r| r.settle_time_ms).collect();
        let g = config.gravity_robot;
        Self {
            dt_ms: config.dt * 1e3,
            stiffness_per_s2: config.stiffness,
            gravity_robot_m_per_s2: [g.x, g.y, g.z],
            summary: SimSummary {
                targets: results.len(),
                rejected: count("rejected"),
                executed: results.iter().filter(|r| r.executed).count(),
                settled: count("settled"),
                held_at_limit: count("held_at_limit"),
                faults: count("not_settled") + count("diverged"),
                tip_deviation_mm: Stats::of(&devs),
                settle_time_ms: Stats::of(&settles),
                simulated_s,
                needle_entries: count_events(&results, &[EventKind::NeedleEntersGland]),
                robot_gland_contacts: count_events(
                    &results,
                    &[
                        EventKind::EndEffectorTouchesGland,
                        EventKind::RobotTouchesGland,
                    ],
                ),
            },
            results,
            recording: None,
        }
    }

    /// The terminal table.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:>4} {:>26} {:>27} {:>10} {:>9}  outcome",
            "#", "target (robot, mm)", "achieved t/r/d (mm/deg/mm)", "dev_mm", "settle_ms"
        );
        for r in &self.results {
            let target = r
                .target_mm
                .map(|p| format!("({:.2}, {:.2}, {:.2})", p[0], p[1], p[2]))
                .unwrap_or_else(|| "(joints given)".into());
            let achieved = r
                .achieved
                .map(|a| {
                    format!(
                        "{:.3} / {:.3} / {:.3}",
                        a.translation_mm, a.rotation_deg, a.insertion_mm
                    )
                })
                .unwrap_or_else(|| "-".into());
            let dev = r
                .tip_deviation_mm
                .map(|d| format!("{d:.5}"))
                .unwrap_or_else(|| "-".into());
            let settle = r
                .settle_time_ms
                .map(|d| format!("{d:.0}"))
                .unwrap_or_else(|| "-".into());
            let mut outcome = r.kind.to_string();
            for reason in &r.reasons {
                outcome.push_str(&format!("; {}", reason.message));
            }
            if let Some(why) = r.outcome.get("reason").and_then(|v| v.as_str()) {
                outcome.push_str(&format!(": {why}"));
            }
            let _ = writeln!(
                s,
                "{:>4} {target:>26} {achieved:>27} {dev:>10} {settle:>9}  {outcome}",
                r.index
            );
        }
        let m = &self.summary;
        let _ = writeln!(
            s,
            "{} targets: {} settled, {} held at a limit, {} rejected, {} faults; {:.1} s simulated",
            m.targets, m.settled, m.held_at_limit, m.rejected, m.faults, m.simulated_s
        );
        let _ = writeln!(
            s,
            "physics events: needle entries into the gland {}, robot contacts with the gland {}",
            m.needle_entries, m.robot_gland_contacts
        );
        if let Some(d) = m.tip_deviation_mm {
            let _ = writeln!(
                s,
                "tip vs FK of the setpoints: mean {:.5} mm, p95 {:.5} mm, max {:.5} mm",
                d.mean, d.p95, d.max
            );
        }
        if let Some(t) = m.settle_time_ms {
            let _ = writeln!(
                s,
                "settling: mean {:.0} ms, p95 {:.0} ms, max {:.0} ms",
                t.mean, t.p95, t.max
            );
        }
        if let Some(r) = &self.recording {
            let _ = writeln!(s, "recording: {r} (open with: rerun {r})");
        }
        s
    }
}

fn count_events(results: &[SimTargetReport], kinds: &[EventKind]) -> usize {
    results
        .iter()
        .flat_map(|r| &r.events)
        .filter(|e| kinds.contains(&e.kind))
        .count()
}

impl SimTargetReport {
    /// A target refused before any motion, with every reason.
    pub fn rejected(index: usize, target: Option<&Point3<f64>>, a: &Assessment) -> Self {
        Self {
            index,
            target_mm: target.map(point_mm),
            commanded: (&a.solution.joints).into(),
            reachable: false,
            reasons: assessment_reasons(a),
            executed: false,
            achieved: None,
            tip_mm: None,
            fk_commanded_mm: point_mm(&a.collisions.needle.tip()),
            tip_deviation_mm: None,
            settle_time_ms: None,
            kind: "rejected",
            outcome: serde_json::json!({ "kind": "rejected" }),
            events: Vec::new(),
        }
    }

    /// A target the physics ran; numbers only where the run measured them.
    /// `a` is its assessment (raw joint setpoints run even when it fails).
    pub fn executed(
        index: usize,
        target: Option<&Point3<f64>>,
        a: &Assessment,
        run: &crate::sim::TargetRun,
    ) -> Self {
        let measured =
            run.outcome.measured() || matches!(run.outcome, crate::sim::Outcome::NotSettled { .. });
        Self {
            index,
            target_mm: target.map(point_mm),
            commanded: (&run.commanded).into(),
            reachable: a.ok(),
            reasons: assessment_reasons(a),
            executed: true,
            achieved: measured.then(|| (&run.achieved).into()),
            tip_mm: measured.then(|| point_mm(&run.tip)),
            fk_commanded_mm: point_mm(&run.fk_commanded),
            tip_deviation_mm: measured.then(|| mm(run.tip_deviation())),
            settle_time_ms: run
                .settle_time
                .filter(|_| run.outcome.measured())
                .map(|t| t * 1e3),
            kind: run.outcome.kind(),
            outcome: serde_json::to_value(&run.outcome).unwrap_or(serde_json::Value::Null),
            events: run.events.iter().map(SimEventUser::from).collect(),
        }
    }
}
