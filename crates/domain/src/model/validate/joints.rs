//! The three actuated joints: each where the needle guide has it, of its
//! type, along z, with usable limits.

use super::super::*;
use super::{MIN_VELOCITY, Validator};

impl Validator {
    pub(in crate::model) fn actuated_joint(
        &mut self,
        robot: &urdf_rs::Robot,
        id: JointId,
    ) -> Option<JointModel> {
        let (parent, child) = id.parent_child();
        let kind = match id.urdf_type() {
            urdf_rs::JointType::Revolute => "revolute",
            _ => "prismatic",
        };
        let Some(j) = robot.joints.iter().find(|j| j.name == id.name()) else {
            self.problem(format!(
                "joint '{id}' is missing (expected a {kind} joint from '{parent}' to '{child}')"
            ));
            return None;
        };
        let before = self.problems.len();
        if j.joint_type != id.urdf_type() {
            self.problem(format!(
                "joint '{id}' must be {kind}, but it is {}",
                type_name(&j.joint_type)
            ));
        }
        if j.parent.link != parent || j.child.link != child {
            self.problem(format!(
                "joint '{id}' must connect '{parent}' to '{child}', but it connects '{}' to '{}'",
                j.parent.link, j.child.link
            ));
        }
        let l = &j.limit;
        self.joint_limit(id, l);
        let axis = Vector3::from(j.axis.xyz.0);
        let norm = axis.norm();
        if norm < AXIS_TOL {
            self.problem(format!("joint '{id}': <axis xyz> is zero"));
            return None;
        }
        let axis = axis / norm;
        let origin = urdf_pose(&j.origin);
        if id != JointId::Insertion {
            self.joint_along_z(j, id, parent, &axis, &origin);
        }
        if self.problems.len() > before {
            return None;
        }
        Some(JointModel {
            id,
            origin,
            axis,
            limits: Limits {
                lower: l.lower,
                upper: l.upper,
                effort: l.effort,
                velocity: l.velocity,
            },
        })
    }

    /// Checks a joint's `<limit>`: present, lower below upper, a positive
    /// effort and a velocity a move can be made at.
    fn joint_limit(&mut self, id: JointId, l: &urdf_rs::JointLimit) {
        if l.lower == 0.0 && l.upper == 0.0 && l.effort == 0.0 && l.velocity == 0.0 {
            self.problem(format!(
                "joint '{id}' has no <limit> (lower, upper, effort and velocity are required)"
            ));
        } else {
            if l.lower >= l.upper {
                self.problem(format!(
                    "joint '{id}': <limit> lower {} must be below upper {}",
                    l.lower, l.upper
                ));
            }
            if l.effort <= 0.0 {
                // urdf-rs reads a missing effort as 0.
                let unit = if id == JointId::Rotation { "N m" } else { "N" };
                self.problem(if l.effort == 0.0 {
                    format!(
                        "joint '{id}': <limit> effort is missing or 0: give the drive's force limit in {unit} (it bounds the force the joint can push with)"
                    )
                } else {
                    format!(
                        "joint '{id}': <limit> effort must be positive ({unit}), got {}",
                        l.effort
                    )
                });
            }
            if l.velocity <= 0.0 {
                self.problem(format!(
                    "joint '{id}': <limit> velocity must be positive, got {}",
                    l.velocity
                ));
            } else if l.velocity < MIN_VELOCITY {
                self.problem(format!(
                    "joint '{id}': <limit> velocity {:e} is below {MIN_VELOCITY} (m/s or rad/s): a move of 1 mm would take hours",
                    l.velocity
                ));
            }
        }
    }

    /// Checks that a joint before the insertion moves along and sits on
    /// its parent's z axis.
    fn joint_along_z(
        &mut self,
        j: &urdf_rs::Joint,
        id: JointId,
        parent: &str,
        axis: &Vector3<f64>,
        origin: &Isometry3<f64>,
    ) {
        if (axis - Vector3::z()).norm() > AXIS_TOL {
            self.problem(format!(
                "joint '{id}': <axis> must be +z (0 0 1) of '{parent}', got {:?}",
                j.axis.xyz.0
            ));
        }
        let t = origin.translation.vector;
        if t.x.abs() > AXIS_TOL || t.y.abs() > AXIS_TOL || origin.rotation.angle() > AXIS_TOL {
            self.problem(format!(
                "joint '{id}': <origin> may only offset along z (no x, y or rotation), got xyz {:?} rpy {:?}",
                j.origin.xyz.0, j.origin.rpy.0
            ));
        }
    }
}
