//! The static scene: the robot's links as an entity tree mirroring the URDF,
//! their visual geometry, the gland, the markers and the targets.

use super::{ROBOT, Recorder, mm3, transform_mm};
use crate::geometry::Gland;
use crate::kinematics::JointValues;
use crate::model::{JointId, RobotModel, urdf_pose};
use nalgebra::{Isometry3, Point3, UnitQuaternion};
use std::collections::HashMap;

/// Entity paths of the URDF links: `world/robot/<root>/<child>/...`.
#[derive(Clone, Debug)]
pub struct LinkTree {
    paths: HashMap<String, String>,
}

impl LinkTree {
    /// The tree of `robot`.
    pub fn new(robot: &urdf_rs::Robot) -> Self {
        let parents: HashMap<String, String> = robot
            .joints
            .iter()
            .map(|j| (j.child.link.clone(), j.parent.link.clone()))
            .collect();
        let mut paths = HashMap::new();
        for link in &robot.links {
            let mut chain = vec![link.name.clone()];
            let mut cur = link.name.clone();
            while let Some(p) = parents.get(&cur) {
                if chain.len() > robot.links.len() {
                    break;
                }
                chain.push(p.clone());
                cur = p.clone();
            }
            chain.reverse();
            paths.insert(link.name.clone(), format!("{ROBOT}/{}", chain.join("/")));
        }
        Self { paths }
    }

    /// The entity path of `link`.
    pub fn path(&self, link: &str) -> Option<&str> {
        self.paths.get(link).map(String::as_str)
    }
}

/// Each link's pose relative to its parent link at joint values `q`
/// (metres), in the URDF's order of links; the root's is the identity. A
/// link on a fixed joint has the same pose at every `q`.
pub fn link_poses(model: &RobotModel, q: &JointValues) -> Vec<(Isometry3<f64>, bool)> {
    model
        .urdf
        .links
        .iter()
        .map(|link| {
            let Some(j) = model.urdf.joints.iter().find(|j| j.child.link == link.name) else {
                return (Isometry3::identity(), false);
            };
            let origin = urdf_pose(&j.origin);
            let moving = JointId::ALL.iter().find(|id| {
                let m = model.joint(**id);
                let kind = if id.is_angular() {
                    urdf_rs::JointType::Revolute
                } else {
                    urdf_rs::JointType::Prismatic
                };
                m.origin == origin
                    && j.joint_type == kind
                    && (m.axis - nalgebra::Vector3::from(j.axis.xyz.0)).norm() < 1e-12
            });
            match moving {
                None => (origin, false),
                Some(id) => {
                    let m = model.joint(*id);
                    let v = q.get(*id);
                    let motion = if id.is_angular() {
                        Isometry3::from_parts(
                            nalgebra::Translation3::identity(),
                            UnitQuaternion::from_scaled_axis(m.axis * v),
                        )
                    } else {
                        Isometry3::from_parts(
                            nalgebra::Translation3::from(m.axis * v),
                            UnitQuaternion::identity(),
                        )
                    };
                    (origin * motion, true)
                }
            }
        })
        .collect()
}

/// Logs every link's pose at `q` as static transforms (a robot that does
/// not move in the recording: a calibration's home).
pub(crate) fn robot_at(rec: &mut Recorder, model: &RobotModel, tree: &LinkTree, q: &JointValues) {
    for (link, (pose, _)) in model.urdf.links.iter().zip(link_poses(model, q)) {
        if let Some(path) = tree.path(&link.name) {
            rec.log_static(path, &transform_mm(&pose));
        }
    }
}

/// Light grey for the robot, a soft red for the gland, blue for targets.
const ROBOT_COLOUR: [u8; 4] = [170, 176, 186, 255];
const GLAND_COLOUR: [u8; 4] = [220, 90, 90, 70];
const TARGET_COLOUR: [u8; 4] = [40, 110, 230, 255];

/// Logs each link's visual geometry (static, in the link's frame, mm).
pub(crate) fn robot_geometry(rec: &mut Recorder, model: &RobotModel, tree: &LinkTree) {
    for link in &model.urdf.links {
        let Some(path) = tree.path(&link.name) else {
            continue;
        };
        for (i, v) in link.visual.iter().enumerate() {
            let entity = format!("{path}/visual_{i}");
            rec.log_static(&entity, &transform_mm(&urdf_pose(&v.origin)));
            let colour = v
                .material
                .as_ref()
                .and_then(|m| material_colour(&model.urdf, m))
                .unwrap_or(ROBOT_COLOUR);
            let mm = |x: f64| (x * 1e3) as f32;
            match &v.geometry {
                urdf_rs::Geometry::Box { size } => rec.log_static(
                    &entity,
                    &rerun::Boxes3D::from_half_sizes([[
                        mm(size[0] / 2.0),
                        mm(size[1] / 2.0),
                        mm(size[2] / 2.0),
                    ]])
                    .with_colors([colour]),
                ),
                urdf_rs::Geometry::Cylinder { radius, length } => rec.log_static(
                    &entity,
                    &rerun::Cylinders3D::from_lengths_and_radii([mm(*length)], [mm(*radius)])
                        .with_colors([colour]),
                ),
                urdf_rs::Geometry::Capsule { radius, length } => rec.log_static(
                    &entity,
                    &rerun::Capsules3D::from_lengths_and_radii([mm(*length)], [mm(*radius)])
                        .with_translations([[0.0, 0.0, -mm(*length) / 2.0]])
                        .with_colors([colour]),
                ),
                urdf_rs::Geometry::Sphere { radius } => rec.log_static(
                    &entity,
                    &rerun::Ellipsoids3D::from_radii([mm(*radius)]).with_colors([colour]),
                ),
                urdf_rs::Geometry::Mesh { .. } => {}
            }
        }
    }
}

/// A visual's colour: its own `<color>`, else that of the robot's material
/// of the same name (URDF lets a visual name a material defined once at
/// the top).
fn material_colour(robot: &urdf_rs::Robot, m: &urdf_rs::Material) -> Option<[u8; 4]> {
    let colour = m.color.as_ref().or_else(|| {
        robot
            .materials
            .iter()
            .find(|r| r.name == m.name)
            .and_then(|r| r.color.as_ref())
    })?;
    let [r, g, b, a] = colour.rgba.0;
    Some([r, g, b, a].map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8))
}

/// The colour of a target by what became of it, and the word for it.
pub fn outcome_colour(kind: Option<&str>) -> [u8; 4] {
    match kind {
        Some("settled") => [40, 200, 90, 255],
        Some("held_at_limit") => [240, 180, 40, 255],
        Some("stalled") => [240, 120, 30, 255],
        Some("not_settled" | "diverged") => [220, 40, 40, 255],
        Some("rejected") => [140, 140, 150, 255],
        _ => TARGET_COLOUR,
    }
}

/// Logs the gland (robot frame) as a translucent ellipsoid.
pub fn gland(rec: &mut Recorder, gland: &Gland) {
    let r = (gland.radius * 1e3) as f32;
    rec.log_static(
        &format!("{ROBOT}/gland"),
        &rerun::Ellipsoids3D::from_centers_and_half_sizes([mm3(&gland.centre)], [[r, r, r]])
            .with_colors([GLAND_COLOUR])
            .with_fill_mode(rerun::FillMode::Solid),
    );
}

/// The gland's entity: with tissue, its transform is its displacement from rest.
pub(crate) const GLAND: &str = "world/robot/gland";

/// The label of plan entry `index` among `labels` (`t1`, `t2`, ... past them).
pub fn label(labels: &[String], index: usize) -> String {
    labels
        .get(index)
        .cloned()
        .unwrap_or_else(|| format!("t{}", index + 1))
}

/// Logs each target again as a child of the gland, where the tissue carries it.
pub(crate) fn targets_in_gland(
    rec: &mut Recorder,
    targets: &[(usize, Point3<f64>)],
    labels: &[String],
) {
    // The gland's transform carries each.
    let entity = format!("{GLAND}/targets");
    let look = ("now", 0.6, [250, 120, 40, 255]);
    target_cloud(rec, &entity, targets, labels, look);
}

/// Logs `targets` as one entity of points (an entity's chunk costs
/// kilobytes of schema, a point twelve bytes), each labelled with its
/// target's label and `word` (labels hidden: there are many), at `radius`
/// (mm) in `colour`.
fn target_cloud(
    rec: &mut Recorder,
    entity: &str,
    targets: &[(usize, Point3<f64>)],
    labels: &[String],
    (word, radius, colour): (&str, f32, [u8; 4]),
) {
    rec.log_static(
        entity,
        &rerun::Points3D::new(targets.iter().map(|(_, p)| mm3(p)))
            .with_radii([radius])
            .with_colors([colour])
            .with_labels(
                targets
                    .iter()
                    .map(|(index, _)| format!("{} {word}", label(labels, *index))),
            )
            .with_show_labels(false),
    );
}

/// The entity of target `index` (0-based): `world/robot/targets/t001`...
pub fn target_path(index: usize) -> String {
    format!("{ROBOT}/targets/t{:03}", index + 1)
}

/// Logs each target (robot frame) as a labelled point coloured by what
/// became of it (`outcomes[index]`: `settled`, `rejected`, ...; none: blue).
pub fn targets(
    rec: &mut Recorder,
    targets: &[(usize, Point3<f64>)],
    outcomes: &[Option<&str>],
    labels: &[String],
) {
    for (index, p) in targets {
        let kind = outcomes.get(*index).copied().flatten();
        rec.log_static(
            &target_path(*index),
            &rerun::Points3D::new([mm3(p)])
                .with_radii([0.8])
                .with_colors([outcome_colour(kind)])
                .with_labels([match kind {
                    Some(k) => format!("{} {}", label(labels, *index), k.replace('_', " ")),
                    None => label(labels, *index),
                }]),
        );
    }
}

/// Where the robot believes the gland and the targets are (robot frame):
/// a wireframe gland and a small violet point per target.
pub fn belief(
    rec: &mut Recorder,
    gland: &Gland,
    targets: &[(usize, Point3<f64>)],
    labels: &[String],
) {
    let r = (gland.radius * 1e3) as f32;
    rec.log_static(
        BELIEVED_GLAND,
        &rerun::Ellipsoids3D::from_centers_and_half_sizes([mm3(&gland.centre)], [[r, r, r]])
            .with_colors([[160, 110, 230, 160]])
            .with_fill_mode(rerun::FillMode::MajorWireframe),
    );
    let look = ("believed", 0.5, [160, 110, 230, 255]);
    target_cloud(rec, BELIEVED_TARGETS, targets, labels, look);
}

/// Where the robot aimed at each target, one point per target in plan order.
pub const BELIEVED_TARGETS: &str = "world/robot/belief/targets";

/// The gland where the robot believes it is (campaign recordings).
pub const BELIEVED_GLAND: &str = "world/robot/belief/gland";
