//! The URDF of the needle guide, parsed once and validated into a [`RobotModel`].
//!
//! Every dimension the twin uses (needle angle, pivot, end-effector cylinder,
//! needle diameter, marker positions, joint limits) is read from the URDF here
//! and nowhere else. Validation names the joint or link at fault.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rapier3d_urdf::urdf_rs;
use std::path::Path;

/// Tolerance for "exactly along an axis" and "exactly zero" checks on URDF numbers.
const AXIS_TOL: f64 = 1e-9;
/// Smallest triangle three markers on one rigid link must span, m^2 (1 mm^2).
const MIN_MARKER_TRIANGLE_M2: f64 = 1e-6;

/// The number of fiducial markers the course notes' calibration uses.
pub const MARKER_COUNT: usize = 4;

/// Why a URDF is not a valid needle guide.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{file}: cannot read the URDF: {source}")]
    Read {
        /// The file.
        file: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The text is not a URDF document urdf-rs can parse.
    #[error("{file}: not a valid URDF document: {message}")]
    Parse {
        /// The file.
        file: String,
        /// The parser's message.
        message: String,
    },
    /// The document parses but is not the needle guide docs/model.md describes.
    #[error("{file}: not a valid needle guide:\n  - {}", problems.join("\n  - "))]
    Invalid {
        /// The file.
        file: String,
        /// One line per problem, each naming its joint or link.
        problems: Vec<String>,
    },
}

/// One of the guide's three actuated joints.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JointId {
    /// Prismatic, along the robot z axis.
    Translation,
    /// Revolute, about the robot z axis.
    Rotation,
    /// Prismatic, along the needle.
    Insertion,
}

impl JointId {
    /// All three, in chain order.
    pub const ALL: [JointId; 3] = [JointId::Translation, JointId::Rotation, JointId::Insertion];

    /// The joint's name in the URDF.
    pub fn name(self) -> &'static str {
        match self {
            JointId::Translation => "translation",
            JointId::Rotation => "rotation",
            JointId::Insertion => "insertion",
        }
    }

    /// Whether the joint is revolute (angles) rather than prismatic (lengths).
    pub fn is_angular(self) -> bool {
        self == JointId::Rotation
    }

    /// SI value to the user-facing unit (mm or deg).
    pub fn to_user(self, si: f64) -> f64 {
        if self.is_angular() {
            si.to_degrees()
        } else {
            crate::geometry::mm(si)
        }
    }

    /// The user-facing unit's symbol.
    pub fn user_unit(self) -> &'static str {
        if self.is_angular() { "deg" } else { "mm" }
    }

    fn parent_child(self) -> (&'static str, &'static str) {
        match self {
            JointId::Translation => ("base_link", "carriage"),
            JointId::Rotation => ("carriage", "end_effector"),
            JointId::Insertion => ("end_effector", "needle"),
        }
    }

    fn urdf_type(self) -> urdf_rs::JointType {
        match self {
            JointId::Rotation => urdf_rs::JointType::Revolute,
            _ => urdf_rs::JointType::Prismatic,
        }
    }
}

/// A URDF joint type as URDF spells it.
fn type_name(t: &urdf_rs::JointType) -> &'static str {
    use urdf_rs::JointType::*;
    match t {
        Revolute => "revolute",
        Continuous => "continuous",
        Prismatic => "prismatic",
        Fixed => "fixed",
        Floating => "floating",
        Planar => "planar",
        Spherical => "spherical",
    }
}

impl std::fmt::Display for JointId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A joint's limits in SI units (m or rad, N or N m, m/s or rad/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Lower position limit.
    pub lower: f64,
    /// Upper position limit.
    pub upper: f64,
    /// Largest force (N) or torque (N m) the actuator gives.
    pub effort: f64,
    /// Largest speed (m/s or rad/s).
    pub velocity: f64,
}

impl Limits {
    /// The middle of the range: the course notes' home position.
    pub fn centre(&self) -> f64 {
        0.5 * (self.lower + self.upper)
    }
}

/// An actuated joint as the URDF gives it.
#[derive(Clone, Debug)]
pub struct JointModel {
    /// Which joint.
    pub id: JointId,
    /// `parent_from_joint` at zero joint value (the URDF `<origin>`), metres.
    pub origin: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Position, effort and velocity limits.
    pub limits: Limits,
}

/// A cylinder along the z axis of its link, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ZCylinder {
    /// Radius.
    pub radius: f64,
    /// Full length along z.
    pub length: f64,
    /// z of the cylinder's centre in the link frame.
    pub centre_z: f64,
}

impl ZCylinder {
    /// z of the end nearer to -z.
    pub fn z_min(&self) -> f64 {
        self.centre_z - 0.5 * self.length
    }
    /// z of the end nearer to +z.
    pub fn z_max(&self) -> f64 {
        self.centre_z + 0.5 * self.length
    }
}

/// The link a fixed marker frame is attached to.
#[derive(Copy, Clone, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MarkerParent {
    /// The translating carriage.
    Carriage,
    /// The rotating end effector.
    EndEffector,
    /// The inserting needle.
    Needle,
}

impl MarkerParent {
    /// The parent link's frame.
    pub fn frame(self) -> crate::frames::Frame {
        use crate::frames::Frame;
        match self {
            MarkerParent::Carriage => Frame::Carriage,
            MarkerParent::EndEffector => Frame::EndEffector,
            MarkerParent::Needle => Frame::Needle,
        }
    }

    fn link_name(self) -> &'static str {
        match self {
            MarkerParent::Carriage => "carriage",
            MarkerParent::EndEffector => "end_effector",
            MarkerParent::Needle => "needle",
        }
    }
}

/// A fiducial marker: a fixed point on a moving link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkerModel {
    /// 1-based index, as in `marker_k`.
    pub index: u8,
    /// The link it is fixed to.
    pub parent: MarkerParent,
    /// Position in the parent link's frame, metres.
    pub position: Point3<f64>,
}

/// The validated needle guide: everything the twin knows about the robot.
#[derive(Clone, Debug)]
pub struct RobotModel {
    /// Where the URDF came from (a path, or a label for text).
    pub source: String,
    /// The URDF text as read, for recordings that must carry it.
    pub urdf_text: String,
    /// The parsed URDF, handed unchanged to the physics loader.
    pub urdf: urdf_rs::Robot,
    /// Prismatic joint along robot z.
    pub translation: JointModel,
    /// Revolute joint about robot z.
    pub rotation: JointModel,
    /// Prismatic joint along the needle.
    pub insertion: JointModel,
    /// Angle between the needle and the end-effector axis, radians.
    pub needle_angle: f64,
    /// Unit needle direction in the end-effector frame: `(sin a, 0, cos a)`.
    pub needle_direction: Vector3<f64>,
    /// z of the needle pivot in the robot frame at translation 0, metres.
    pub pivot_z: f64,
    /// `needle_from_tip`: the tip frame in the needle link, metres.
    pub needle_from_tip: Isometry3<f64>,
    /// Distance of the tip ahead of the needle frame origin along the needle, metres.
    pub tip_offset: f64,
    /// The end-effector collision cylinder, in the end-effector frame.
    pub end_effector: ZCylinder,
    /// The needle collision cylinder, in the needle frame (z along the needle).
    pub needle: ZCylinder,
    /// The four fiducial markers.
    pub markers: [MarkerModel; MARKER_COUNT],
}

/// A URDF `<origin>` as an isometry.
pub fn urdf_pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        // URDF rpy are fixed-axis X, Y, Z: R = Rz(yaw) Ry(pitch) Rx(roll), as nalgebra builds it.
        UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
    )
}

impl RobotModel {
    /// Reads, parses and validates a URDF file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Read {
            file: file.clone(),
            source,
        })?;
        Self::from_urdf_str(&text, &file)
    }

    /// Parses and validates URDF text; `source` names it in messages.
    pub fn from_urdf_str(text: &str, source: &str) -> Result<Self, ModelError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| ModelError::Parse {
            file: source.to_string(),
            message: e.to_string(),
        })?;
        Self::from_robot(robot, text, source)
    }

    /// Validates an already parsed URDF.
    pub fn from_robot(robot: urdf_rs::Robot, text: &str, source: &str) -> Result<Self, ModelError> {
        let invalid = |problems: Vec<String>| ModelError::Invalid {
            file: source.to_string(),
            problems,
        };
        let mut v = Validator::default();
        v.finite_numbers(&robot);
        v.structure(&robot);
        if !v.problems.is_empty() {
            return Err(invalid(v.problems));
        }
        let joints = JointId::ALL.map(|id| v.actuated_joint(&robot, id));
        let [Some(translation), Some(rotation), Some(insertion)] = joints else {
            return Err(invalid(v.problems));
        };
        for link in ["carriage", "end_effector", "needle"] {
            v.inertial(&robot, link);
        }
        let end_effector = v.z_cylinder(&robot, "end_effector");
        let needle = v.z_cylinder(&robot, "needle");
        let tip = v.fixed_child(&robot, "needle_tip", &[MarkerParent::Needle]);
        let markers: Vec<Option<MarkerModel>> = (1..=MARKER_COUNT as u8)
            .map(|k| {
                v.fixed_child(
                    &robot,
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
            })
            .collect();

        // The needle line: the insertion axis seen from the end effector.
        let needle_direction = insertion.origin.rotation * insertion.axis;
        if needle_direction.y.abs() > AXIS_TOL {
            v.problem(format!(
                "joint 'insertion': the needle axis {:?} (in end_effector) is not in the end effector's x-z plane (y = {:.3e})",
                needle_direction.as_slice(),
                needle_direction.y
            ));
        }
        if !(needle_direction.x > AXIS_TOL && needle_direction.z > AXIS_TOL) {
            v.problem(format!(
                "joint 'insertion': the needle axis {:?} must point towards +x and +z of end_effector (an angle strictly between 0 and 90 degrees from the axis)",
                needle_direction.as_slice()
            ));
        }
        if (insertion.axis - Vector3::z()).norm() > AXIS_TOL {
            v.problem(
                "joint 'insertion': <axis> must be the needle link's z (0 0 1); tilt the needle with <origin rpy>"
                    .into(),
            );
        }
        let pivot = insertion.origin.translation.vector;
        if pivot.x.abs() > AXIS_TOL || pivot.y.abs() > AXIS_TOL {
            v.problem(format!(
                "joint 'insertion': the pivot <origin xyz> must lie on the end-effector axis (x = y = 0), got ({}, {})",
                pivot.x, pivot.y
            ));
        }
        let mut tip_offset = 0.0;
        let mut needle_from_tip = Isometry3::identity();
        if let Some((_, origin)) = tip {
            let t = origin.translation.vector;
            if t.x.abs() > AXIS_TOL || t.y.abs() > AXIS_TOL {
                v.problem(format!(
                    "joint to 'needle_tip': the tip must lie on the needle axis (x = y = 0 in needle), got ({}, {})",
                    t.x, t.y
                ));
            }
            tip_offset = t.z;
            needle_from_tip = origin;
        }
        let markers: Vec<MarkerModel> = markers.into_iter().flatten().collect();
        if markers.len() == MARKER_COUNT {
            v.marker_spread(&markers);
        }
        if !v.problems.is_empty() {
            return Err(invalid(v.problems));
        }
        let (Some(end_effector), Some(needle)) = (end_effector, needle) else {
            return Err(invalid(vec![
                "internal: cylinder missing without a problem".into(),
            ]));
        };
        let markers: [MarkerModel; MARKER_COUNT] = match markers.try_into() {
            Ok(m) => m,
            Err(_) => {
                return Err(invalid(vec![
                    "internal: marker missing without a problem".into(),
                ]));
            }
        };
        let pivot_z = translation.origin.translation.z
            + rotation.origin.translation.z
            + insertion.origin.translation.z;
        let needle_angle = needle_direction.x.atan2(needle_direction.z);
        Ok(Self {
            source: source.to_string(),
            urdf_text: text.to_string(),
            urdf: robot,
            translation,
            rotation,
            insertion,
            needle_angle,
            needle_direction,
            pivot_z,
            needle_from_tip,
            tip_offset,
            end_effector,
            needle,
            markers,
        })
    }

    /// The joint model of `id`.
    pub fn joint(&self, id: JointId) -> &JointModel {
        match id {
            JointId::Translation => &self.translation,
            JointId::Rotation => &self.rotation,
            JointId::Insertion => &self.insertion,
        }
    }

    /// The needle length ahead of the pivot at which the tip leaves the
    /// end-effector cylinder through its side wall, metres.
    pub fn needle_exit_depth(&self) -> f64 {
        self.end_effector.radius / self.needle_angle.sin()
    }
}

#[derive(Default)]
struct Validator {
    problems: Vec<String>,
}

impl Validator {
    fn problem(&mut self, p: String) {
        self.problems.push(p);
    }

    fn check_finite(&mut self, subject: &str, field: &str, values: &[f64]) {
        if values.iter().any(|x| !x.is_finite()) {
            self.problem(format!(
                "{subject}: {field} is not a finite number: {values:?}"
            ));
        }
    }

    fn finite_numbers(&mut self, robot: &urdf_rs::Robot) {
        for j in &robot.joints {
            let s = format!("joint '{}'", j.name);
            self.check_finite(&s, "<origin xyz>", &j.origin.xyz.0);
            self.check_finite(&s, "<origin rpy>", &j.origin.rpy.0);
            self.check_finite(&s, "<axis xyz>", &j.axis.xyz.0);
            let l = &j.limit;
            self.check_finite(&s, "<limit>", &[l.lower, l.upper, l.effort, l.velocity]);
        }
        for l in &robot.links {
            let s = format!("link '{}'", l.name);
            let i = &l.inertial;
            self.check_finite(&s, "<inertial><origin xyz>", &i.origin.xyz.0);
            self.check_finite(&s, "<inertial><origin rpy>", &i.origin.rpy.0);
            self.check_finite(&s, "<mass>", &[i.mass.value]);
            let m = &i.inertia;
            self.check_finite(&s, "<inertia>", &[m.ixx, m.ixy, m.ixz, m.iyy, m.iyz, m.izz]);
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
                self.check_finite(&s, &format!("{what}<origin xyz>"), &origin.xyz.0);
                self.check_finite(&s, &format!("{what}<origin rpy>"), &origin.rpy.0);
                let dims: Vec<f64> = match geometry {
                    urdf_rs::Geometry::Box { size } => size.0.to_vec(),
                    urdf_rs::Geometry::Cylinder { radius, length }
                    | urdf_rs::Geometry::Capsule { radius, length } => vec![*radius, *length],
                    urdf_rs::Geometry::Sphere { radius } => vec![*radius],
                    urdf_rs::Geometry::Mesh { .. } => vec![],
                };
                self.check_finite(&s, &format!("{what}<geometry>"), &dims);
                if dims.iter().any(|d| *d < 0.0) {
                    self.problem(format!(
                        "{s}: {what}<geometry> has a negative size: {dims:?}"
                    ));
                }
            }
        }
    }

    fn structure(&mut self, robot: &urdf_rs::Robot) {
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
    }

    fn actuated_joint(&mut self, robot: &urdf_rs::Robot, id: JointId) -> Option<JointModel> {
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
                self.problem(format!(
                    "joint '{id}': <limit> effort must be positive, got {}",
                    l.effort
                ));
            }
            if l.velocity <= 0.0 {
                self.problem(format!(
                    "joint '{id}': <limit> velocity must be positive, got {}",
                    l.velocity
                ));
            }
        }
        let axis = Vector3::from(j.axis.xyz.0);
        let norm = axis.norm();
        if norm < AXIS_TOL {
            self.problem(format!("joint '{id}': <axis xyz> is zero"));
            return None;
        }
        let axis = axis / norm;
        let origin = urdf_pose(&j.origin);
        if id != JointId::Insertion {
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

    fn inertial(&mut self, robot: &urdf_rs::Robot, link: &str) {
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

    fn z_cylinder(&mut self, robot: &urdf_rs::Robot, link: &str) -> Option<ZCylinder> {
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

    fn fixed_child(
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

    fn marker_spread(&mut self, markers: &[MarkerModel]) {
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
