//! Validation of a parsed URDF as a needle guide: every problem found is
//! listed, naming the joint or link.

use super::*;

mod joints;

/// Largest length (and joint range) a needle guide can have, m: ten metres.
const MAX_LENGTH_M: f64 = 10.0;
/// Largest link mass, kg.
const MAX_MASS_KG: f64 = 1000.0;
/// Largest joint effort, N (N m).
const MAX_EFFORT_N: f64 = 1e5;
/// Largest joint velocity, m/s (rad/s).
const MAX_VELOCITY: f64 = 100.0;
/// Smallest joint velocity, m/s (rad/s): 0.1 mm/s.
const MIN_VELOCITY: f64 = 1e-4;
/// The one table's `limits::counts::URDF_LINKS`, under this module's name for it.
pub use crate::limits::counts::URDF_LINKS as MAX_LINKS;
/// The one table's `limits::counts::URDF_TREE_DEPTH`, under this module's name for it.
pub use crate::limits::counts::URDF_TREE_DEPTH as MAX_TREE_DEPTH;
/// How far marker 4 may sit off the needle axis, m: 1 um.
const MARKER_AXIS_TOL_M: f64 = 1e-6;

/// Collects the problems of one URDF.
#[derive(Default)]
pub(super) struct Validator {
    pub(super) problems: Vec<String>,
}

impl Validator {
    /// The four markers, each fixed to a moving link.
    pub(super) fn markers(&mut self, robot: &urdf_rs::Robot) -> Vec<Option<MarkerModel>> {
        (1..=MARKER_COUNT as u8)
            .map(|k| {
                self.fixed_child(
                    robot,
                    &format!("marker_{k}"),
                    &[
                        MarkerParent::Carriage,
                        MarkerParent::EndEffector,
                        MarkerParent::Needle,
                    ],
                )
                .map(|(parent, origin)| MarkerModel {
                    index: k,
                    parent,
                    position: Point3::from(origin.translation.vector),
                })
                .filter(|m| k != 4 || self.marker_4_on_needle_axis(m))
            })
            .collect()
    }

    /// Marker 4 rides on the needle axis: the calibration reads the needle's
    /// pivot and angle from its positions (steps 2 and 4).
    fn marker_4_on_needle_axis(&mut self, m: &MarkerModel) -> bool {
        let p = m.position;
        if m.parent != MarkerParent::Needle
            || p.x.abs() > MARKER_AXIS_TOL_M
            || p.y.abs() > MARKER_AXIS_TOL_M
        {
            self.problem(format!(
                "link 'marker_4': must ride on the needle axis (fixed to 'needle' at x = y = 0), the calibration reads the needle from it; it is on '{}' at ({:.3}, {:.3}) mm",
                m.parent.link_name(),
                p.x * 1e3,
                p.y * 1e3
            ));
            return false;
        }
        true
    }

    /// The needle line: the insertion axis seen from the end effector, in
    /// its x-z plane, pointing up and out, from a pivot on the axis.
    pub(super) fn needle_line(&mut self, insertion: &JointModel) -> Vector3<f64> {
        let needle_direction = insertion.origin.rotation * insertion.axis;
        if needle_direction.y.abs() > AXIS_TOL {
            self.problem(format!(
                "joint 'insertion': the needle axis {:?} (in end_effector) is not in the end effector's x-z plane (y = {:.3e})",
                needle_direction.as_slice(),
                needle_direction.y
            ));
        }
        if !(needle_direction.x > AXIS_TOL && needle_direction.z > AXIS_TOL) {
            self.problem(format!(
                "joint 'insertion': the needle axis {:?} must point towards +x and +z of end_effector (an angle strictly between 0 and 90 degrees from the axis)",
                needle_direction.as_slice()
            ));
        }
        if (insertion.axis - Vector3::z()).norm() > AXIS_TOL {
            self.problem(
                "joint 'insertion': <axis> must be the needle link's z (0 0 1); tilt the needle with <origin rpy>"
                    .into(),
            );
        }
        let pivot = insertion.origin.translation.vector;
        if pivot.x.abs() > AXIS_TOL || pivot.y.abs() > AXIS_TOL {
            self.problem(format!(
                "joint 'insertion': the pivot <origin xyz> must lie on the end-effector axis (x = y = 0), got ({}, {})",
                pivot.x, pivot.y
            ));
        }
        needle_direction
    }

    /// The tip's offset along the needle and its frame in the needle link;
    /// the tip must lie on the needle axis.
    pub(super) fn tip(
        &mut self,
        tip: Option<(MarkerParent, Isometry3<f64>)>,
    ) -> (f64, Isometry3<f64>) {
        let Some((_, origin)) = tip else {
            return (0.0, Isometry3::identity());
        };
        let t = origin.translation.vector;
        if t.x.abs() > AXIS_TOL || t.y.abs() > AXIS_TOL {
            self.problem(format!(
                "joint to 'needle_tip': the tip must lie on the needle axis (x = y = 0 in needle), got ({}, {})",
                t.x, t.y
            ));
        }
        (t.z, origin)
    }

    pub(super) fn problem(&mut self, p: String) {
        self.problems.push(p);
    }

    pub(super) fn check_finite(&mut self, subject: &str, field: &str, values: &[f64]) {
        if values.iter().any(|x| !x.is_finite()) {
            self.problem(format!(
                "{subject}: {field} is not a finite number: {values:?}"
            ));
        }
    }

    /// Every value finite and within `max` in size: the physics is f32 and
    /// the analytic side squares lengths, so a 1e308 would overflow later.
    fn check_size(&mut self, subject: &str, field: &str, values: &[f64], max: f64, unit: &str) {
        self.check_finite(subject, field, values);
        if let Some(v) = values.iter().find(|v| v.is_finite() && v.abs() > max) {
            self.problem(format!(
                "{subject}: {field} {v:e} is beyond {max} {unit}, far outside a needle guide"
            ));
        }
    }

    pub(super) fn finite_numbers(&mut self, robot: &urdf_rs::Robot) {
        for j in &robot.joints {
            let s = format!("joint '{}'", j.name);
            self.check_size(&s, "<origin xyz>", &j.origin.xyz.0, MAX_LENGTH_M, "m");
            self.check_finite(&s, "<origin rpy>", &j.origin.rpy.0);
            self.check_finite(&s, "<axis xyz>", &j.axis.xyz.0);
            let l = &j.limit;
            self.check_size(
                &s,
                "<limit> lower/upper",
                &[l.lower, l.upper],
                MAX_LENGTH_M,
                "m or rad",
            );
            self.check_size(&s, "<limit> effort", &[l.effort], MAX_EFFORT_N, "N");
            self.check_size(
                &s,
                "<limit> velocity",
                &[l.velocity],
                MAX_VELOCITY,
                "m/s or rad/s",
            );
        }
        for l in &robot.links {
            let s = format!("link '{}'", l.name);
            let i = &l.inertial;
            self.check_size(
                &s,
                "<inertial><origin xyz>",
                &i.origin.xyz.0,
                MAX_LENGTH_M,
                "m",
            );
            self.check_finite(&s, "<inertial><origin rpy>", &i.origin.rpy.0);
            self.check_size(&s, "<mass>", &[i.mass.value], MAX_MASS_KG, "kg");
            let m = &i.inertia;
            self.check_size(
                &s,
                "<inertia>",
                &[m.ixx, m.ixy, m.ixz, m.iyy, m.iyz, m.izz],
                MAX_MASS_KG * MAX_LENGTH_M * MAX_LENGTH_M,
                "kg m^2",
            );
            let shapes = l
                .visual
                .iter()
                .map(|v| ("<visual>", &v.origin, &v.geometry))
                .chain(
                    l.collision
                        .iter()
                        .map(|c| ("<collision>", &c.origin, &c.geometry)),
                );
            for (what, origin, geometry) in shapes {
                self.check_size(
                    &s,
                    &format!("{what}<origin xyz>"),
                    &origin.xyz.0,
                    MAX_LENGTH_M,
                    "m",
                );
                self.check_finite(&s, &format!("{what}<origin rpy>"), &origin.rpy.0);
                let dims: Vec<f64> = match geometry {
                    urdf_rs::Geometry::Box { size } => size.0.to_vec(),
                    urdf_rs::Geometry::Cylinder { radius, length }
                    | urdf_rs::Geometry::Capsule { radius, length } => vec![*radius, *length],
                    urdf_rs::Geometry::Sphere { radius } => vec![*radius],
                    urdf_rs::Geometry::Mesh { .. } => vec![],
                };
                self.check_size(&s, &format!("{what}<geometry>"), &dims, MAX_LENGTH_M, "m");
                if dims.iter().any(|d| *d < 0.0) {
                    self.problem(format!(
                        "{s}: {what}<geometry> has a negative size: {dims:?}"
                    ));
                }
            }
        }
    }

    pub(super) fn structure(&mut self, robot: &urdf_rs::Robot) {
        let mut names = std::collections::HashSet::new();
        for l in &robot.links {
            if !names.insert(l.name.as_str()) {
                self.problem(format!("link '{}' is defined twice", l.name));
            }
        }
        let mut joint_names = std::collections::HashSet::new();
        let mut children = std::collections::HashSet::new();
        for j in &robot.joints {
            if !joint_names.insert(j.name.as_str()) {
                self.problem(format!("joint '{}' is defined twice", j.name));
            }
            for (role, link) in [("parent", &j.parent.link), ("child", &j.child.link)] {
                if !names.contains(link.as_str()) {
                    self.problem(format!(
                        "joint '{}': {role} link '{link}' does not exist",
                        j.name
                    ));
                }
            }
            if !children.insert(j.child.link.as_str()) {
                self.problem(format!(
                    "link '{}' is the child of more than one joint",
                    j.child.link
                ));
            }
        }
        let required = [
            "base_link",
            "carriage",
            "end_effector",
            "needle",
            "needle_tip",
            "marker_1",
            "marker_2",
            "marker_3",
            "marker_4",
        ];
        for link in required {
            if !names.contains(link) {
                self.problem(format!("link '{link}' is missing"));
            }
        }
        if children.contains("base_link") {
            self.problem(
                "link 'base_link' must be the root, but it is the child of a joint".into(),
            );
        }
        for l in &robot.links {
            if l.name != "base_link" && !children.contains(l.name.as_str()) {
                self.problem(format!(
                    "link '{}' is attached by no joint: a URDF is one tree with 'base_link' at its root",
                    l.name
                ));
            }
        }
        self.tree_size(robot);
    }

    /// Every joint but the three of [`JointId`] must be fixed.
    pub(super) fn no_other_moving_joint(&mut self, robot: &urdf_rs::Robot) {
        let moving = JointId::ALL.map(|id| id.name());
        for j in &robot.joints {
            if j.joint_type != urdf_rs::JointType::Fixed && !moving.contains(&j.name.as_str()) {
                self.problem(format!(
                    "joint '{}' is {}: a needle guide moves by its three joints {moving:?} only, every other joint must be fixed",
                    j.name,
                    type_name(&j.joint_type)
                ));
            }
        }
    }

    /// The link count and the tree's depth, walked parent by parent
    /// (without recursion; a cycle stops the walk at the link count).
    fn tree_size(&mut self, robot: &urdf_rs::Robot) {
        if robot.links.len() > MAX_LINKS {
            self.problem(format!(
                "{} links: a needle guide has tens, at most {MAX_LINKS} are taken",
                robot.links.len()
            ));
            return;
        }
        let parent: std::collections::HashMap<&str, &str> = robot
            .joints
            .iter()
            .map(|j| (j.child.link.as_str(), j.parent.link.as_str()))
            .collect();
        let mut depth: std::collections::HashMap<&str, usize> = std::collections::HashMap::new();
        for l in &robot.links {
            // Climb to a link of known depth (or the root), then fill in on the way back.
            let mut chain = vec![l.name.as_str()];
            while let Some(p) = parent.get(chain[chain.len() - 1]) {
                if depth.contains_key(p) || chain.len() > robot.links.len() {
                    break;
                }
                chain.push(p);
            }
            let top = chain[chain.len() - 1];
            let d0 = parent
                .get(top)
                .and_then(|p| depth.get(p))
                .map_or(0, |d| d + 1);
            for (k, name) in chain.iter().rev().enumerate() {
                depth.insert(name, d0 + k);
            }
        }
        if let Some((name, d)) = depth
            .iter()
            .max_by_key(|(n, d)| (**d, std::cmp::Reverse(**n)))
            && *d > MAX_TREE_DEPTH
        {
            self.problem(format!(
                "link '{name}' hangs {d} joints below the root: a needle guide's tree is at most {MAX_TREE_DEPTH} deep"
            ));
        }
    }

    pub(super) fn inertial(&mut self, robot: &urdf_rs::Robot, link: &str) {
        let Some(l) = robot.links.iter().find(|l| l.name == link) else {
            return;
        };
        let i = &l.inertial;
        if i.mass.value <= 0.0 {
            self.problem(format!(
                "link '{link}': a moving link needs an <inertial> with positive <mass>, got {}",
                i.mass.value
            ));
        }
        let m = &i.inertia;
        let (a, b, c) = (m.ixx, m.iyy, m.izz);
        if a <= 0.0 || b <= 0.0 || c <= 0.0 || a + b < c || b + c < a || a + c < b {
            self.problem(format!(
                "link '{link}': <inertia> ixx {a}, iyy {b}, izz {c} are not the principal moments of a real body (positive, each at most the sum of the other two)"
            ));
        }
    }

    pub(super) fn z_cylinder(&mut self, robot: &urdf_rs::Robot, link: &str) -> Option<ZCylinder> {
        let l = robot.links.iter().find(|l| l.name == link)?;
        let Some(c) = l.collision.first() else {
            self.problem(format!("link '{link}': needs a <collision> cylinder"));
            return None;
        };
        let urdf_rs::Geometry::Cylinder { radius, length } = c.geometry else {
            self.problem(format!(
                "link '{link}': the first <collision> must be a <cylinder>"
            ));
            return None;
        };
        if radius <= 0.0 || length <= 0.0 {
            self.problem(format!(
                "link '{link}': the collision cylinder needs positive radius and length, got {radius} and {length}"
            ));
            return None;
        }
        let o = urdf_pose(&c.origin);
        let t = o.translation.vector;
        if t.x.abs() > AXIS_TOL || t.y.abs() > AXIS_TOL || o.rotation.angle() > AXIS_TOL {
            self.problem(format!(
                "link '{link}': the collision cylinder must lie along the link's z axis (origin x = y = 0, no rotation)"
            ));
            return None;
        }
        Some(ZCylinder {
            radius,
            length,
            centre_z: t.z,
        })
    }

    pub(super) fn fixed_child(
        &mut self,
        robot: &urdf_rs::Robot,
        link: &str,
        parents: &[MarkerParent],
    ) -> Option<(MarkerParent, Isometry3<f64>)> {
        let Some(j) = robot.joints.iter().find(|j| j.child.link == link) else {
            self.problem(format!("link '{link}' is not attached by any joint"));
            return None;
        };
        if j.joint_type != urdf_rs::JointType::Fixed {
            self.problem(format!(
                "joint '{}': '{link}' must be attached by a fixed joint, not {}",
                j.name,
                type_name(&j.joint_type)
            ));
            return None;
        }
        let Some(parent) = parents
            .iter()
            .copied()
            .find(|p| p.link_name() == j.parent.link)
        else {
            let allowed: Vec<&str> = parents.iter().map(|p| p.link_name()).collect();
            self.problem(format!(
                "joint '{}': '{link}' must be fixed to one of {allowed:?}, not '{}'",
                j.name, j.parent.link
            ));
            return None;
        };
        Some((parent, urdf_pose(&j.origin)))
    }

    pub(super) fn marker_spread(&mut self, markers: &[MarkerModel]) {
        let mut best = 0.0_f64;
        for (i, a) in markers.iter().enumerate() {
            for (j, b) in markers.iter().enumerate().skip(i + 1) {
                if a.parent == b.parent && (a.position - b.position).norm() < 1e-6 {
                    self.problem(format!(
                        "links 'marker_{}' and 'marker_{}' coincide",
                        a.index, b.index
                    ));
                }
                for c in markers.iter().skip(j + 1) {
                    if a.parent == b.parent && b.parent == c.parent {
                        let area = 0.5
                            * (b.position - a.position)
                                .cross(&(c.position - a.position))
                                .norm();
                        best = best.max(area);
                    }
                }
            }
        }
        if best < MIN_MARKER_TRIANGLE_M2 {
            self.problem(format!(
                "markers: no three markers on one link span a triangle of at least 1 mm^2 (largest {:.3} mm^2); registration needs three non-collinear markers on a rigid part",
                best * 1e6
            ));
        }
    }
}
