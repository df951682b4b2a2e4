//! Building the world: the robot's colliders in their groups, the gland's
//! body and balls, and the URDF's fixed frames left out of the physics.

use super::{GLAND_GROUP, GlandColliders, MotorJoint, NEEDLE_GROUP, ROBOT_GROUP, TissueSim};
use crate::geometry::Gland;
use crate::model::{JointId, RobotModel};
use crate::sim::SimConfig;
use crate::sim::SimError;
use crate::tissue::TissueModel;
use crate::tissue::{Bend, Interaction, NeedleTissue};
use nalgebra::Isometry3;
use nalgebra::Vector3;
use rapier3d::dynamics::JointAxis;
use rapier3d::dynamics::{RigidBodyBuilder, RigidBodyHandle};
use rapier3d::geometry::{ColliderBuilder, Group, InteractionGroups, InteractionTestMode};
use rapier3d::math::Vector;
use rapier3d::pipeline::{ActiveEvents, PhysicsWorld};
use rapier3d_urdf::urdf_rs;
use rapier3d_urdf::{UrdfJointHandle, UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};

/// Puts every robot collider in one group, the needle's in its own, and
/// lets them meet the gland alone: the links of the chain never collide
/// with each other (the URDF's links overlap at their joints), and a pair
/// the groups exclude is dropped before Rapier's narrow phase looks at it.
/// Letting them meet each other and dropping the pairs later, per joint,
/// cost 5 % of a step (`cargo bench --bench hot_paths -- physics/step_`).
pub(super) fn group_robot_colliders(world: &mut PhysicsWorld, needle: RigidBodyHandle) {
    for (_, c) in world.colliders.iter_mut() {
        let group = if c.parent() == Some(needle) {
            NEEDLE_GROUP
        } else {
            ROBOT_GROUP
        };
        c.set_collision_groups(InteractionGroups::new(
            group,
            GLAND_GROUP,
            InteractionTestMode::And,
        ));
    }
}

/// Puts the gland in the world as a fixed body with two balls: a sensor that
/// only the needle is seen by, and a solid that everything but the needle
/// touches. The needle's colliders join their own group for that.
pub(super) fn insert_gland(
    world: &mut PhysicsWorld,
    gland: &Gland,
    tissue: Option<&TissueModel>,
) -> Result<GlandColliders, SimError> {
    if !(gland.radius.is_finite()
        && gland.radius > 0.0
        && gland.centre.iter().all(|c| c.is_finite()))
    {
        return Err(SimError::Setting {
            field: "gland",
            problem: format!("needs a finite centre and a positive radius, got {gland:?}"),
        });
    }
    let c = gland.centre;
    let at = Vector::new(c.x as f32, c.y as f32, c.z as f32);
    let r = gland.radius as f32;
    let body = world.insert_body(match tissue {
        // Held by the tissue around it, not by gravity: its rest pose is the equilibrium.
        Some(t) => RigidBodyBuilder::dynamic()
            .translation(at)
            .gravity_scale(0.0)
            .can_sleep(false)
            .additional_mass_properties(
                rapier3d::parry::mass_properties::MassProperties::from_ball(
                    t.suspension.density as f32,
                    r,
                ),
            ),
        None => RigidBodyBuilder::fixed().translation(at),
    });
    let sensor = world.insert_collider(
        ColliderBuilder::ball(r)
            .density(0.0)
            .sensor(true)
            .active_events(ActiveEvents::COLLISION_EVENTS)
            .collision_groups(InteractionGroups::new(
                GLAND_GROUP,
                NEEDLE_GROUP,
                InteractionTestMode::And,
            )),
        Some(body),
    );
    let solid = world.insert_collider(
        ColliderBuilder::ball(r)
            .density(0.0)
            .active_events(ActiveEvents::COLLISION_EVENTS)
            .collision_groups(InteractionGroups::new(
                GLAND_GROUP,
                Group::ALL.difference(NEEDLE_GROUP),
                InteractionTestMode::And,
            )),
        Some(body),
    );
    Ok(GlandColliders {
        body,
        sensor,
        solid,
    })
}

/// A link fixed to its parent with nothing of its own for the physics to
/// simulate (no collision geometry, no children): a frame, posed from its parent.
#[derive(Clone, Debug)]
pub(super) struct FixedFrame {
    pub(super) name: String,
    pub(super) parent: String,
    pub(super) parent_from_frame: Isometry3<f64>,
}

/// The URDF the physics loads, and the frames left out of it. Each fixed
/// link without collision geometry or children (the needle tip, the four
/// markers) would be one more multibody link whose mass matrix, Jacobian and
/// kinematics Rapier recomputes every step, for a frame that never moves
/// relative to its parent; they are posed from their parents instead. Their
/// inertia leaves the physics with them: the markers' 1 g each against the
/// 200 g end effector and 10 g needle.
pub(super) fn split_frames(urdf: &urdf_rs::Robot) -> (urdf_rs::Robot, Vec<FixedFrame>) {
    let is_parent = |link: &str| urdf.joints.iter().any(|j| j.parent.link == link);
    let mut frames = Vec::new();
    let mut physical = urdf.clone();
    physical.joints.retain(|j| {
        let child = urdf.links.iter().find(|l| l.name == j.child.link);
        let frame_only = j.joint_type == urdf_rs::JointType::Fixed
            && child.is_some_and(|l| l.collision.is_empty())
            && !is_parent(&j.child.link);
        if frame_only {
            frames.push(FixedFrame {
                name: j.child.link.clone(),
                parent: j.parent.link.clone(),
                parent_from_frame: crate::model::urdf_pose(&j.origin),
            });
        }
        !frame_only
    });
    physical
        .links
        .retain(|l| !frames.iter().any(|f| f.name == l.name));
    (physical, frames)
}

/// The robot a world is built of, in a new world.
pub(super) struct LoadedRobot {
    /// The world, with the scenario's gravity and integration settings.
    pub world: PhysicsWorld,
    /// Each physical link's body, by its URDF name.
    pub links: Vec<(String, RigidBodyHandle)>,
    /// The three motors.
    pub joints: [MotorJoint; 3],
    /// The URDF's fixed frames, left out of the physics.
    pub frames: Vec<FixedFrame>,
}

/// Loads `model`'s physical links into a new world as a fixed-base
/// multibody (reduced coordinates) that never sleeps; a link or joint the
/// twin needs and cannot find is an error `missing` words.
pub(super) fn load_robot(
    model: &RobotModel,
    config: &SimConfig,
    missing: &dyn Fn(String) -> SimError,
) -> Result<LoadedRobot, SimError> {
    let options = UrdfLoaderOptions {
        make_roots_fixed: true,
        // Bodies that fall asleep step for free and stop answering motors.
        rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
        ..UrdfLoaderOptions::default()
    };
    let (physical, frames) = split_frames(&model.urdf);
    let robot = UrdfRobot::from_robot(&physical, options, std::path::Path::new("."));
    let name_of_link = |l: &rapier3d_urdf::UrdfLink| physical.links[l.urdf_link_index].name.clone();
    let link_names: Vec<String> = robot.links.iter().map(name_of_link).collect();
    let joint_names: Vec<String> = robot
        .joints
        .iter()
        .map(|j| physical.joints[j.source_urdf_joint_index()].name.clone())
        .collect();
    let mut world = PhysicsWorld::new();
    world.gravity = super::to_vec3(&config.gravity_robot);
    world.integration_parameters = config.integration_parameters();
    let handles = robot.insert_using_multibody_joints(
        &mut world.bodies,
        &mut world.colliders,
        &mut world.multibody_joints,
        UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
    );
    let links = link_names
        .into_iter()
        .zip(handles.links.iter().map(|l| l.body))
        .collect();
    let joints = motor_joints(&joint_names, &handles.joints, missing)?;
    Ok(LoadedRobot {
        world,
        links,
        joints,
        frames,
    })
}

/// The three motors, by the URDF's joint names (`joint_names[i]` is
/// `handles[i]`'s); a joint missing is an error `missing` words.
pub(super) fn motor_joints(
    joint_names: &[String],
    handles: &[UrdfJointHandle<Option<rapier3d::dynamics::MultibodyJointHandle>>],
    missing: &dyn Fn(String) -> SimError,
) -> Result<[MotorJoint; 3], SimError> {
    let mut joints = Vec::with_capacity(3);
    for id in JointId::ALL {
        let i = joint_names
            .iter()
            .position(|n| n == id.name())
            .ok_or_else(|| missing(format!("joint '{id}'")))?;
        let handle = handles[i]
            .joint
            .ok_or_else(|| missing(format!("multibody joint '{id}'")))?;
        let (axis, coord) = if id.is_angular() {
            (JointAxis::AngX, 3)
        } else {
            (JointAxis::LinX, 0)
        };
        joints.push(MotorJoint {
            handle,
            axis,
            coord,
        });
    }
    Ok([joints[0], joints[1], joints[2]])
}

/// The tissue's state in a world with a gland and a tissue model (none
/// otherwise): the needle outside it, the gland at rest.
pub(super) fn tissue_sim(config: &SimConfig, gland: Option<&GlandColliders>) -> Option<TissueSim> {
    let (Some(model), Some(g), Some(colliders)) = (config.tissue, config.gland, gland) else {
        return None;
    };
    let rest = Isometry3::translation(g.centre.x, g.centre.y, g.centre.z);
    Some(TissueSim {
        model,
        state: NeedleTissue::default(),
        gland: colliders.body,
        rest,
        anchor: rest,
        radius: g.radius,
        damping: model.suspension_damping(g.radius),
        bend: Bend::new(model.bending.curvature, model.bending.roll, (0.0, 0.0)),
        wander: None,
        last: Interaction::default(),
        push: (Vector3::zeros(), Vector3::zeros()),
        released: false,
    })
}
