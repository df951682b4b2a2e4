//! Reports of `fk`, `ik` and `rom` (`check`'s is in `check.rs`).

use super::collision::CollisionUser;
use super::{JointsUser, ReasonUser, assessment_reasons, reasons};
use crate::collision::Assessment;
use crate::frames::Frame;
use crate::geometry::{Gland, mm, point_mm};
use crate::kinematics::{JointValues, LimitCheck, fk_frames};
use crate::model::{JointId, RobotModel};
use crate::rom::{Interval, NotesFigures, RangeOfMotion, urdf_interval};
use nalgebra::Point3;
use serde::Serialize;
use std::fmt::Write as _;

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
    /// Whether the target lies in the gland (as the robot believes the gland).
    pub in_gland: bool,
    /// How far outside the gland's surface, mm, when it is outside.
    pub outside_gland_mm: Option<f64>,
    /// Whether the robot can put its tip there (limits and collisions).
    pub reachable: bool,
    /// Every reason it cannot (empty when reachable).
    pub reasons: Vec<ReasonUser>,
    /// How far the reachability verdict is from flipping, mm: the slack of
    /// the tightest constraint when reachable, minus the excess of the worst
    /// violation when not.
    pub margin_mm: f64,
    /// The constraint that margin is of.
    pub margin_of: &'static str,
    /// The registration's predicted TRE at the gland, mm (none when a
    /// registration file gives no FRE).
    pub predicted_tre_mm: Option<f64>,
    /// Whether the verdict lies closer to its limit than that TRE.
    pub fragile: Option<bool>,
    /// Whether `run` would insert towards it: in the gland and reachable.
    pub would_run: bool,
    /// The registration an MRI target went through: the scenario's
    /// `mri_from_robot_true`, or a registration file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub registration: Option<String>,
    /// With a registration file: where the target really is in the robot
    /// frame (the scenario's truth), mm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_target_robot_mm: Option<[f64; 3]>,
    /// With a registration file: how far a perfect insertion to the believed
    /// target lands from the real one, mm (the registration's error there).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub registration_error_mm: Option<f64>,
    /// Needle, end effector and gland at the setpoint, reached from the rest position.
    pub collisions: CollisionUser,
}

impl IkReport {
    /// The report of one assessed target.
    /// `outside_gland` is how far outside the gland the target lies
    /// (metres, none inside).
    pub fn new(
        target_robot: &Point3<f64>,
        target_mri: Option<&Point3<f64>>,
        outside_gland: Option<f64>,
        a: &Assessment,
    ) -> Self {
        let j = JointsUser::from(&a.solution.joints);
        Self {
            target_robot_mm: point_mm(target_robot),
            target_mri_mm: target_mri.map(point_mm),
            translation_mm: j.translation_mm,
            rotation_deg: j.rotation_deg,
            insertion_mm: j.insertion_mm,
            in_gland: outside_gland.is_none(),
            outside_gland_mm: outside_gland.map(mm),
            reachable: a.ok(),
            reasons: assessment_reasons(a),
            margin_mm: mm(a.margin()),
            margin_of: a.margins().0.name(),
            predicted_tre_mm: None,
            fragile: None,
            would_run: outside_gland.is_none() && a.ok(),
            registration: None,
            true_target_robot_mm: None,
            registration_error_mm: None,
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
        if let Some(r) = &self.registration {
            let _ = writeln!(s, "registration: {r}");
        }
        let _ = writeln!(
            s,
            "target (robot): ({:.3}, {:.3}, {:.3}) mm",
            t[0], t[1], t[2]
        );
        if let (Some(p), Some(e)) = (self.true_target_robot_mm, self.registration_error_mm) {
            let _ = writeln!(
                s,
                "truly at:       ({:.3}, {:.3}, {:.3}) mm in the robot frame (the scenario's truth): a perfect insertion misses by {e:.3} mm",
                p[0], p[1], p[2]
            );
        }
        let _ = writeln!(s, "translation {:>10.3} mm", self.translation_mm);
        let _ = writeln!(s, "rotation    {:>10.3} deg", self.rotation_deg);
        let _ = writeln!(s, "insertion   {:>10.3} mm", self.insertion_mm);
        match self.outside_gland_mm {
            None => {
                let _ = writeln!(s, "in gland: yes");
            }
            Some(d) => {
                let _ = writeln!(s, "in gland: no, {d:.3} mm outside its surface");
            }
        }
        if self.reachable {
            let _ = writeln!(s, "reachable: yes");
        } else {
            let _ = writeln!(s, "reachable: no");
            for r in &self.reasons {
                let _ = writeln!(s, "  {}", r.message);
            }
        }
        let side = if self.reachable {
            "reachable"
        } else {
            "refused"
        };
        let _ = write!(
            s,
            "margin: {side} by {:.3} mm ({})",
            self.margin_mm.abs(),
            self.margin_of
        );
        let _ = match (self.predicted_tre_mm, self.fragile) {
            (Some(tre), Some(true)) => writeln!(
                s,
                ", less than the registration's predicted {tre:.3} mm TRE at the gland: FRAGILE, the registration's own uncertainty could flip it"
            ),
            (Some(tre), _) => writeln!(
                s,
                ", more than the registration's predicted {tre:.3} mm TRE at the gland"
            ),
            (None, _) => writeln!(
                s,
                " (no TRE to judge it by: the registration file gives no FRE)"
            ),
        };
        let _ = writeln!(
            s,
            "run would insert: {}",
            if self.would_run {
                "yes"
            } else {
                "no (it inserts only towards targets in the gland that are reachable)"
            }
        );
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
