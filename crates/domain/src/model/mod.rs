//! The URDF of the needle guide, parsed once and validated into a [`RobotModel`].
//!
//! Every dimension the twin uses (needle angle, pivot, end-effector cylinder,
//! needle diameter, marker positions, joint limits) is read from the URDF here
//! and nowhere else. Validation names the joint or link at fault.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use std::path::Path;
use validate::Validator;

mod design;
mod validate;

pub use design::Design;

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

/// The one table's `limits::counts::URDF_BYTES`, under this module's name for it.
pub use crate::limits::counts::URDF_BYTES as MAX_URDF_BYTES;
/// The one table's `limits::counts::URDF_NESTING`, under this module's name for it.
pub use crate::limits::counts::URDF_NESTING as MAX_URDF_DEPTH;

/// How deep `text`'s elements nest, walked without recursion, or where it
/// passes `max` or a second root element opens (`urdf-rs` reads the first
/// `<robot>` and ignores the rest). Comments, processing instructions, CDATA
/// and declarations do not nest; a self-closing element does not either.
fn xml_depth(text: &str, max: usize) -> Result<usize, String> {
    let b = text.as_bytes();
    let (mut depth, mut deepest, mut i, mut roots) = (0usize, 0usize, 0usize, 0usize);
    let skip_to = |from: usize, end: &str| text[from..].find(end).map(|k| from + k + end.len());
    while let Some(k) = text[i..].find('<') {
        let at = i + k;
        let rest = &text[at..];
        i = if rest.starts_with("<!--") {
            skip_to(at, "-->").unwrap_or(b.len())
        } else if rest.starts_with("<![CDATA[") {
            skip_to(at, "]]>").unwrap_or(b.len())
        } else if rest.starts_with("<?") || rest.starts_with("<!") {
            skip_to(at, ">").unwrap_or(b.len())
        } else {
            let end = skip_to(at, ">").unwrap_or(b.len());
            let tag = &text[at..end];
            let line = || text[..at].matches('\n').count() + 1;
            if depth == 0 && !tag.starts_with("</") {
                roots += 1;
                if roots > 1 {
                    return Err(format!(
                        "line {}: a second root element (an XML document, and a URDF, has one <robot>)",
                        line()
                    ));
                }
            }
            if tag.starts_with("</") {
                depth = depth.saturating_sub(1);
            } else if !tag.ends_with("/>") {
                depth += 1;
                deepest = deepest.max(depth);
                if depth > max {
                    return Err(format!(
                        "line {}: elements nest more than {max} deep (a URDF nests about 6)",
                        line()
                    ));
                }
            }
            end
        };
    }
    Ok(deepest)
}

/// The shipped needle guide, for the domain's tests.
#[cfg(test)]
pub(crate) fn shipped() -> RobotModel {
    RobotModel::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../urdf/needle_guide.urdf"
    ))
    .expect("shipped URDF is valid")
}

impl RobotModel {
    /// The radius of the markers' spheres as the URDF draws them, metres:
    /// none when a marker has no sphere or the four differ.
    pub fn marker_sphere_radius(&self) -> Option<f64> {
        let radius = |k: u8| {
            let name = format!("marker_{k}");
            let link = self.urdf.links.iter().find(|l| l.name == name)?;
            link.visual.iter().find_map(|v| match v.geometry {
                urdf_rs::Geometry::Sphere { radius } => Some(radius),
                _ => None,
            })
        };
        let first = radius(self.markers[0].index)?;
        self.markers
            .iter()
            .all(|m| radius(m.index) == Some(first))
            .then_some(first)
    }

    /// Reads, parses and validates a URDF file (at most [`MAX_URDF_BYTES`]),
    /// on disk or built in ([`crate::builtin`]).
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let read_err = |source| ModelError::Read {
            file: file.clone(),
            source,
        };
        if let Some(text) = crate::builtin::text(path) {
            return Self::from_urdf_str(text, &file);
        }
        let size = std::fs::metadata(path).map_err(read_err)?.len();
        if size > MAX_URDF_BYTES {
            return Err(ModelError::Parse {
                file: file.clone(),
                message: format!(
                    "{size} bytes: a URDF of a needle guide is kilobytes; at most {MAX_URDF_BYTES} are read"
                ),
            });
        }
        let text = std::fs::read_to_string(path).map_err(read_err)?;
        Self::from_urdf_str(&text, &file)
    }

    /// Parses and validates URDF text; `source` names it in messages.
    pub fn from_urdf_str(text: &str, source: &str) -> Result<Self, ModelError> {
        let parse = |message: String| ModelError::Parse {
            file: source.to_string(),
            message,
        };
        if text.len() as u64 > MAX_URDF_BYTES {
            return Err(parse(format!(
                "{} bytes: a URDF of a needle guide is kilobytes; at most {MAX_URDF_BYTES} are read",
                text.len()
            )));
        }
        xml_depth(text, MAX_URDF_DEPTH).map_err(parse)?;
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
        v.no_other_moving_joint(&robot);
        let [Some(translation), Some(rotation), Some(insertion)] = joints else {
            return Err(invalid(v.problems));
        };
        for link in ["carriage", "end_effector", "needle"] {
            v.inertial(&robot, link);
        }
        let end_effector = v.z_cylinder(&robot, "end_effector");
        let needle = v.z_cylinder(&robot, "needle");
        let tip = v.fixed_child(&robot, "needle_tip", &[MarkerParent::Needle]);
        let markers = v.markers(&robot);
        let needle_direction = v.needle_line(&insertion);
        let (tip_offset, needle_from_tip) = v.tip(tip);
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
