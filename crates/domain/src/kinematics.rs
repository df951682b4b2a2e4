//! Closed-form forward and inverse kinematics of the needle guide (docs/model.md S6),
//! in the robot frame, SI units, for whatever needle angle the URDF gives.
//!
//! FK: `x = (d + l) sin(a) cos(theta)`, `y = (d + l) sin(a) sin(theta)`,
//! `z = t + z_p + (d + l) cos(a)`, with `z_p` the pivot height and `l` the tip
//! offset from the URDF (both 0 for the shipped guide).
//! IK: `theta = atan2(y, x)`, `d = hypot(x, y) / sin(a) - l`,
//! `t = z - z_p - (d + l) cos(a)`.

use crate::frames::{Frame, FrameGraph, Transform};
use crate::model::{JointId, MARKER_COUNT, RobotModel};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};

/// Joint values in SI units: metres and radians.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct JointValues {
    /// Translation along robot z, metres.
    pub translation: f64,
    /// Rotation about robot z, radians.
    pub rotation: f64,
    /// Needle insertion along the needle, metres.
    pub insertion: f64,
}

impl JointValues {
    /// From user units: millimetres, degrees, millimetres.
    pub fn from_user(translation_mm: f64, rotation_deg: f64, insertion_mm: f64) -> Self {
        Self {
            translation: crate::geometry::m(translation_mm),
            rotation: rotation_deg.to_radians(),
            insertion: crate::geometry::m(insertion_mm),
        }
    }

    /// The value of joint `id`, SI.
    pub fn get(&self, id: JointId) -> f64 {
        match id {
            JointId::Translation => self.translation,
            JointId::Rotation => self.rotation,
            JointId::Insertion => self.insertion,
        }
    }

    /// Sets the value of joint `id`, SI.
    pub fn set(&mut self, id: JointId, value: f64) {
        match id {
            JointId::Translation => self.translation = value,
            JointId::Rotation => self.rotation = value,
            JointId::Insertion => self.insertion = value,
        }
    }

    /// The course notes' home position: the centre of every range (S5 step 1).
    pub fn home(model: &RobotModel) -> Self {
        Self {
            translation: model.translation.limits.centre(),
            rotation: model.rotation.limits.centre(),
            insertion: model.insertion.limits.centre(),
        }
    }

    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        self.translation.is_finite() && self.rotation.is_finite() && self.insertion.is_finite()
    }
}

/// Which side of its range a joint value falls off.
#[derive(Copy, Clone, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LimitSide {
    /// Below the lower limit.
    Lower,
    /// Above the upper limit.
    Upper,
}

/// A joint value outside its URDF limits.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct LimitViolation {
    /// The joint.
    pub joint: JointId,
    /// The value asked for, SI.
    pub value: f64,
    /// The limit it passes, SI.
    pub limit: f64,
    /// Which limit.
    pub side: LimitSide,
}

impl LimitViolation {
    /// How far past the limit, SI (always positive).
    pub fn excess(&self) -> f64 {
        (self.value - self.limit).abs()
    }
}

impl std::fmt::Display for LimitViolation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let j = self.joint;
        let u = j.user_unit();
        let side = match self.side {
            LimitSide::Lower => "below its lower",
            LimitSide::Upper => "above its upper",
        };
        write!(
            f,
            "{j} {:.3} {u} is {side} limit {:.3} {u} by {:.3} {u}",
            j.to_user(self.value),
            j.to_user(self.limit),
            j.to_user(self.excess())
        )
    }
}

/// The joint-limit check of a configuration: at most one violation per joint.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct LimitCheck([Option<LimitViolation>; 3]);

impl LimitCheck {
    /// Whether every joint is within its limits.
    pub fn ok(&self) -> bool {
        self.0.iter().all(Option::is_none)
    }

    /// The violations, in chain order.
    pub fn violations(&self) -> impl Iterator<Item = &LimitViolation> {
        self.0.iter().flatten()
    }
}

/// The inverse kinematics of one tip target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkSolution {
    /// The joint values that put the tip on the target.
    pub joints: JointValues,
    /// Where they leave the URDF limits.
    pub limits: LimitCheck,
}

/// The guide's kinematic constants, read once from the model so that FK and IK
/// are a handful of flops with no allocation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics {
    sin_a: f64,
    cos_a: f64,
    pivot_z: f64,
    tip_offset: f64,
    lower: [f64; 3],
    upper: [f64; 3],
}

impl Kinematics {
    /// The constants of `model`.
    pub fn new(model: &RobotModel) -> Self {
        let lim = |id: JointId| model.joint(id).limits;
        Self {
            sin_a: model.needle_angle.sin(),
            cos_a: model.needle_angle.cos(),
            pivot_z: model.pivot_z,
            tip_offset: model.tip_offset,
            lower: JointId::ALL.map(|id| lim(id).lower),
            upper: JointId::ALL.map(|id| lim(id).upper),
        }
    }

    /// Tip position in the robot frame, metres (closed form).
    #[inline]
    pub fn fk(&self, q: &JointValues) -> Point3<f64> {
        let reach = q.insertion + self.tip_offset;
        let rho = reach * self.sin_a;
        let (s, c) = q.rotation.sin_cos();
        Point3::new(
            rho * c,
            rho * s,
            q.translation + self.pivot_z + reach * self.cos_a,
        )
    }

    /// Joint values that put the tip on `p` (robot frame, metres), closed form.
    #[inline]
    pub fn ik_joints(&self, p: &Point3<f64>) -> JointValues {
        let rho = p.x.hypot(p.y);
        let reach = rho / self.sin_a;
        JointValues {
            translation: p.z - self.pivot_z - reach * self.cos_a,
            rotation: p.y.atan2(p.x),
            insertion: reach - self.tip_offset,
        }
    }

    /// [`Kinematics::ik_joints`] of every point of `points` into `out` (same
    /// length; extra entries of either are left alone): one tight loop with
    /// no allocation, for Monte Carlo batches.
    pub fn ik_batch(&self, points: &[Point3<f64>], out: &mut [JointValues]) {
        for (p, q) in points.iter().zip(out.iter_mut()) {
            *q = self.ik_joints(p);
        }
    }

    /// Inverse kinematics with the joint-limit check.
    #[inline]
    pub fn ik(&self, p: &Point3<f64>) -> IkSolution {
        let joints = self.ik_joints(p);
        IkSolution {
            joints,
            limits: self.check_limits(&joints),
        }
    }

    /// `q` with every joint brought inside its URDF limits: where the physics holds it.
    #[inline]
    pub fn clamp(&self, q: &JointValues) -> JointValues {
        let mut out = *q;
        for (i, id) in JointId::ALL.into_iter().enumerate() {
            out.set(id, q.get(id).clamp(self.lower[i], self.upper[i]));
        }
        out
    }

    /// Which joints of `q` lie outside the URDF limits.
    #[inline]
    pub fn check_limits(&self, q: &JointValues) -> LimitCheck {
        let mut out = [None; 3];
        for (i, id) in JointId::ALL.into_iter().enumerate() {
            let value = q.get(id);
            let (side, limit) = if value < self.lower[i] {
                (LimitSide::Lower, self.lower[i])
            } else if value > self.upper[i] {
                (LimitSide::Upper, self.upper[i])
            } else {
                continue;
            };
            out[i] = Some(LimitViolation {
                joint: id,
                value,
                limit,
                side,
            });
        }
        LimitCheck(out)
    }
}

/// Every frame of the robot at configuration `q`, rooted at [`Frame::Robot`]:
/// carriage, end effector, needle, needle tip and the four markers.
pub fn fk_frames(model: &RobotModel, q: &JointValues) -> FrameGraph {
    let joint_iso = |id: JointId, value: f64| -> Isometry3<f64> {
        let j = model.joint(id);
        let motion = if id.is_angular() {
            Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_unchecked(j.axis), value),
            )
        } else {
            Isometry3::from_parts(
                Translation3::from(j.axis * value),
                UnitQuaternion::identity(),
            )
        };
        j.origin * motion
    };
    let mut g = FrameGraph::new(Frame::Robot);
    let edges = [
        Transform::new(
            Frame::Robot,
            Frame::Carriage,
            joint_iso(JointId::Translation, q.translation),
        ),
        Transform::new(
            Frame::Carriage,
            Frame::EndEffector,
            joint_iso(JointId::Rotation, q.rotation),
        ),
        Transform::new(
            Frame::EndEffector,
            Frame::Needle,
            joint_iso(JointId::Insertion, q.insertion),
        ),
        Transform::new(Frame::Needle, Frame::NeedleTip, model.needle_from_tip),
    ];
    for e in edges {
        // The edges above chain by construction.
        let _ = g.insert(e);
    }
    for mk in &model.markers {
        let _ = g.insert(Transform::new(
            mk.parent.frame(),
            Frame::MarkerPoint(mk.index),
            Isometry3::translation(mk.position.x, mk.position.y, mk.position.z),
        ));
    }
    g
}

/// The four marker positions in the robot frame at `q`, metres.
pub fn marker_positions(model: &RobotModel, q: &JointValues) -> [Point3<f64>; MARKER_COUNT] {
    let g = fk_frames(model, q);
    model.markers.map(|mk| {
        g.get(Frame::Robot, Frame::MarkerPoint(mk.index))
            .map(|t| t.origin())
            .unwrap_or_else(|_| Point3::origin())
    })
}

/// The closed form against a second route: the raw URDF joint transforms
/// composed generically, link by link.
#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::Frame;
    use crate::model::RobotModel;
    use nalgebra::Vector3;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    fn model() -> RobotModel {
        crate::model::shipped()
    }

    fn mm3(p: &Point3<f64>) -> [f64; 3] {
        [p.x * 1e3, p.y * 1e3, p.z * 1e3]
    }

    #[track_caller]
    fn assert_point_mm(what: &str, got: [f64; 3], expected: [f64; 3], tol_mm: f64) {
        let d = (0..3)
            .map(|k| (got[k] - expected[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(
            d <= tol_mm,
            "{what}: got {got:?} mm, expected {expected:?} mm, {d:e} apart"
        );
    }

    /// A link's pose in the root link's frame, composed generically from the raw
    /// URDF joint transforms (origin, then motion along the axis): an independent
    /// route to check the closed form against. Unknown links give `None`.
    fn urdf_link_pose(
        robot: &urdf_rs::Robot,
        q: &JointValues,
        link: &str,
    ) -> Option<Isometry3<f64>> {
        let mut pose = Isometry3::identity();
        let mut current = link.to_string();
        let mut guard = 0;
        while let Some(j) = robot.joints.iter().find(|j| j.child.link == current) {
            guard += 1;
            if guard > robot.joints.len() {
                return None;
            }
            let axis = Vector3::from(j.axis.xyz.0);
            let value = match j.name.as_str() {
                "translation" => q.translation,
                "rotation" => q.rotation,
                "insertion" => q.insertion,
                _ => 0.0,
            };
            let motion = match j.joint_type {
                urdf_rs::JointType::Prismatic => Isometry3::translation(
                    axis.x / axis.norm() * value,
                    axis.y / axis.norm() * value,
                    axis.z / axis.norm() * value,
                ),
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    Isometry3::rotation(axis.normalize() * value)
                }
                _ => Isometry3::identity(),
            };
            pose = crate::model::urdf_pose(&j.origin) * motion * pose;
            current = j.parent.link.clone();
        }
        robot.links.iter().any(|l| l.name == link).then_some(pose)
    }

    #[test]
    fn generic_urdf_chain_agrees_with_the_closed_form_for_tip_and_markers() {
        let m = model();
        let k = Kinematics::new(&m);
        let mut rng = StdRng::seed_from_u64(3);
        for i in 0..2_000 {
            let q = JointValues {
                translation: rng.random_range(-0.1..0.1),
                rotation: rng.random_range(-3.0..3.0),
                insertion: rng.random_range(0.0..0.15),
            };
            let generic_tip = urdf_link_pose(&m.urdf, &q, "needle_tip").expect("needle_tip exists");
            let generic_tip = Point3::from(generic_tip.translation.vector);
            assert_point_mm(
                &format!("#{i} tip"),
                mm3(&k.fk(&q)),
                mm3(&generic_tip),
                1e-9,
            );

            let g = fk_frames(&m, &q);
            for mk in 1..=4u8 {
                let generic =
                    urdf_link_pose(&m.urdf, &q, &format!("marker_{mk}")).expect("marker exists");
                let composed = g
                    .get(Frame::Robot, Frame::MarkerPoint(mk))
                    .expect("marker frame")
                    .origin();
                assert_point_mm(
                    &format!("#{i} marker_{mk}"),
                    mm3(&composed),
                    mm3(&Point3::from(generic.translation.vector)),
                    1e-9,
                );
            }
            let tip_from_graph = g
                .get(Frame::Robot, Frame::NeedleTip)
                .expect("tip frame")
                .origin();
            assert_point_mm(
                &format!("#{i} tip via frame graph"),
                mm3(&tip_from_graph),
                mm3(&generic_tip),
                1e-9,
            );
        }
    }
}
