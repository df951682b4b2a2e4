//! The Rapier world of the needle guide, built from the same parsed URDF as
//! the model, with one position motor per joint.
//!
//! This is the one boundary where the f64 analytic side meets Rapier's f32
//! (glam) side: every conversion goes through [`to_iso`] and [`to_vec3`].

use super::{SimConfig, SimError};
use crate::kinematics::JointValues;
use crate::model::{JointId, RobotModel};
use crate::tissue::{Bend, Interaction, NeedleTissue, TissueModel};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::dynamics::{JointAxis, MultibodyJointHandle, RigidBodyHandle};
use rapier3d::geometry::{ColliderHandle, Group};
use rapier3d::math::{Pose, Vector};
use rapier3d::pipeline::PhysicsWorld;

mod build;
mod events;
mod glide;
mod tissue;

use build::{FixedFrame, LoadedRobot, group_robot_colliders, insert_gland, load_robot, tissue_sim};
pub use events::EventKind;
use events::EventLog;
pub use glide::Ahead;

/// Collision groups: the needle passes through the solid gland and is the
/// only thing the gland sensor watches.
const ROBOT_GROUP: Group = Group::GROUP_1;
const NEEDLE_GROUP: Group = Group::GROUP_2;
const GLAND_GROUP: Group = Group::GROUP_3;

#[derive(Clone, Copy, Debug)]
struct GlandColliders {
    body: RigidBodyHandle,
    sensor: ColliderHandle,
    solid: ColliderHandle,
}

#[derive(Clone, Copy, Debug)]
struct MotorJoint {
    handle: MultibodyJointHandle,
    axis: JointAxis,
    coord: usize,
}

/// The simulated robot.
pub struct SimWorld {
    world: PhysicsWorld,
    joints: [MotorJoint; 3],
    links: Vec<(String, RigidBodyHandle)>,
    needle: RigidBodyHandle,
    end_effector: Option<RigidBodyHandle>,
    frames: Vec<FixedFrame>,
    /// Each frame's parent body, looked up once (None: a parent that is itself a frame).
    frame_parents: Vec<Option<RigidBodyHandle>>,
    needle_from_tip: Isometry3<f64>,
    config: SimConfig,
    steps: u64,
    /// Of `steps`, those that glided ([`SimWorld::glide`]).
    glided: u64,
    /// The steps taken at another step than the configured one
    /// ([`SimWorld::set_step`]) and the time they covered, s.
    other_steps: (u64, f64),
    /// The step the world takes now, s.
    step_dt: f64,
    /// The insertion motor's stiffness and damping while a fired throw
    /// drives it (none: the configured ones, as every other motor).
    insertion_gains: Option<(f64, f64)>,
    /// The motors' last position and velocity targets.
    targets: (JointValues, JointValues),
    gland: Option<GlandColliders>,
    log: EventLog,
    step_events: Vec<EventKind>,
    step_start_tip: Point3<f64>,
    tissue: Option<TissueSim>,
    ee_radius: f64,
    watch: glide::Watch,
}

/// The tissue in the world: its model, the needle's state in it and the
/// gland as a dynamic body held to its rest pose.
struct TissueSim {
    model: TissueModel,
    state: NeedleTissue,
    gland: RigidBodyHandle,
    rest: Isometry3<f64>,
    /// Where the suspension holds the gland now: the rest pose moved by the
    /// motion before the insertion (`rest` without it).
    anchor: Isometry3<f64>,
    radius: f64,
    damping: (f64, f64),
    bend: Bend,
    /// The realisation of the bend's wander along the path, when it has one.
    wander: Option<crate::tissue::WanderPath>,
    last: Interaction,
    push: (Vector3<f64>, Vector3<f64>),
    /// Let go of the needle after its measurement ([`SimWorld::release_tissue`]).
    released: bool,
}

/// A glam pose to an f64 isometry.
pub fn to_iso(p: &Pose) -> Isometry3<f64> {
    let t = p.translation;
    let q = p.rotation;
    Isometry3::from_parts(
        Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        UnitQuaternion::from_quaternion(Quaternion::new(
            q.w as f64, q.x as f64, q.y as f64, q.z as f64,
        )),
    )
}

/// An f64 vector to a glam vector.
pub fn to_vec3(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

impl SimWorld {
    /// Loads `model`'s URDF into a fixed-base multibody (reduced coordinates).
    pub fn new(model: &RobotModel, config: SimConfig) -> Result<Self, SimError> {
        config.validate()?;
        let missing = |what: String| SimError::Missing {
            file: model.source.clone(),
            what,
        };
        let LoadedRobot {
            mut world,
            links,
            joints,
            frames,
        } = load_robot(model, &config, &missing)?;
        let needle = links
            .iter()
            .find(|(n, _)| n == "needle")
            .map(|(_, h)| *h)
            .ok_or_else(|| missing("body for link 'needle'".into()))?;
        let end_effector = links
            .iter()
            .find(|(n, _)| n == "end_effector")
            .map(|(_, h)| *h);
        group_robot_colliders(&mut world, needle);
        let gland = config
            .gland
            .map(|g| insert_gland(&mut world, &g, config.tissue.as_ref()))
            .transpose()?;
        let tissue = tissue_sim(&config, gland.as_ref());
        let frame_parents = frames
            .iter()
            .map(|f| links.iter().find(|(n, _)| *n == f.parent).map(|(_, h)| *h))
            .collect();
        let mut sim = Self {
            world,
            joints,
            links,
            needle,
            end_effector,
            frame_parents,
            frames,
            needle_from_tip: model.needle_from_tip,
            config,
            steps: 0,
            glided: 0,
            other_steps: (0, 0.0),
            step_dt: config.dt,
            insertion_gains: None,
            targets: (JointValues::default(), JointValues::default()),
            gland,
            log: EventLog::default(),
            step_events: Vec::new(),
            step_start_tip: Point3::origin(),
            tissue,
            ee_radius: model.end_effector.radius,
            watch: glide::Watch::default(),
        };
        sim.watch_colliders();
        for id in JointId::ALL {
            sim.set_motor_max_force(id, model.joint(id).limits.effort);
        }
        sim.set_targets(&JointValues::default(), &JointValues::default());
        Ok(sim)
    }

    fn with_joint(
        &mut self,
        id: JointId,
        f: impl FnOnce(&mut rapier3d::dynamics::GenericJoint, JointAxis),
    ) {
        let j = self.joints[id as usize];
        if let Some((mb, link)) = self.world.multibody_joints.get_mut(j.handle)
            && let Some(l) = mb.link_mut(link)
        {
            f(&mut l.joint.data, j.axis);
        }
    }

    /// Sets every motor's position and velocity target (SI).
    pub fn set_targets(&mut self, position: &JointValues, velocity: &JointValues) {
        self.targets = (*position, *velocity);
        for id in JointId::ALL {
            let (k, c) = match (id, self.insertion_gains) {
                (JointId::Insertion, Some(g)) => g,
                _ => (self.config.stiffness, self.config.damping),
            };
            let (k, c) = (k as f32, c as f32);
            let (p, v) = (position.get(id) as f32, velocity.get(id) as f32);
            self.with_joint(id, |data, axis| {
                data.set_motor(axis, p, v, k, c);
            });
        }
    }

    /// Lets the motors of `joints` go limp (no stiffness, no damping) until
    /// the next [`SimWorld::set_targets`]: an emergency stop, or a motor
    /// that stopped responding.
    pub fn release_motors(&mut self, joints: &[JointId]) {
        for &id in joints {
            self.with_joint(id, |data, axis| {
                data.set_motor(axis, 0.0, 0.0, 0.0, 0.0);
            });
        }
    }

    /// Advances the world by one time step.
    pub fn step(&mut self) {
        self.step_events.clear();
        // Rapier finds this step's contacts, and the tissue its punctures,
        // from the poses the step starts with: that is where they happened
        // (the tissue sets the bent tip it computes anyway).
        if self.gland.is_some() && self.tissue.is_none() {
            self.step_start_tip = self.straight_tip();
        }
        self.apply_tissue();
        if self.config.schedule == super::Schedule::Events {
            self.watch_contacts();
        }
        match self.gland {
            None => self.world.step(),
            Some(gland) => {
                self.world.step_with_events(&(), &self.log);
                let raw = self.log.0.get_mut().map(std::mem::take).unwrap_or_default();
                for e in raw {
                    if let Some(kind) = self.classify(&gland, e)
                        && self.watch.heard(kind)
                    {
                        self.step_events.push(kind);
                    }
                }
            }
        }
        self.steps += 1;
        if self.step_dt != self.config.dt {
            self.other_steps.0 += 1;
            self.other_steps.1 += self.step_dt;
        }
    }

    /// Takes steps of `dt` seconds from now on (the configured step:
    /// [`SimConfig::dt`]): a fired throw moves the needle metres per second,
    /// which the tissue's explicit coupling follows only in microsecond steps.
    pub fn set_step(&mut self, dt: f64) {
        self.step_dt = dt;
        self.world.integration_parameters.dt = dt as f32;
    }

    /// The step the world takes now, s.
    pub fn step_dt(&self) -> f64 {
        self.step_dt
    }

    /// Sets the insertion motor's stiffness (1/s^2) and damping (1/s) at
    /// once, on its last targets (none: the configured ones).
    pub fn set_insertion_gains(&mut self, gains: Option<(f64, f64)>) {
        self.insertion_gains = gains;
        let (p, v) = self.targets;
        self.set_targets(&p, &v);
    }

    /// The insertion motor's stiffness and damping now.
    pub fn insertion_gains(&self) -> (f64, f64) {
        self.insertion_gains
            .unwrap_or((self.config.stiffness, self.config.damping))
    }

    /// The largest force of joint `id`'s motor now, N (N m).
    pub fn motor_max_force(&self, id: JointId) -> f64 {
        let j = self.joints[id as usize];
        self.world
            .multibody_joints
            .get(j.handle)
            .and_then(|(mb, link)| mb.link(link))
            .and_then(|l| {
                l.joint
                    .data
                    .motors
                    .get(j.axis as usize)
                    .map(|m| m.max_force as f64)
            })
            .unwrap_or(f64::NAN)
    }

    /// Sets the largest force of joint `id`'s motor, N (N m): the URDF's
    /// effort, or the biopsy gun's spring while it fires.
    pub fn set_motor_max_force(&mut self, id: JointId, force: f64) {
        self.with_joint(id, |data, axis| {
            data.set_motor_max_force(axis, force as f32);
        });
    }

    /// The contacts the physics reported in the last step.
    pub fn step_events(&self) -> &[EventKind] {
        &self.step_events
    }

    /// Where the needle tip was when the last step's events were found: at
    /// the step's start, one step of motion before [`SimWorld::tip`]
    /// (after a glide, at the last glide that found an event)
    /// (robot frame, metres; the origin in a world without a gland).
    pub fn step_start_tip(&self) -> Point3<f64> {
        self.step_start_tip
    }

    /// Simulated time since the world was built, seconds.
    pub fn time(&self) -> f64 {
        let (n, t) = self.other_steps;
        (self.steps - n) as f64 * self.config.dt + t
    }

    /// Steps taken since the world was built, glided or not.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Of [`SimWorld::steps`], those Rapier took (the others glided).
    pub fn physics_steps(&self) -> u64 {
        self.steps - self.glided
    }

    /// Of [`SimWorld::steps`], those of the configured step: the grid a
    /// recording's rate is counted on.
    pub fn configured_steps(&self) -> u64 {
        self.steps - self.other_steps.0
    }

    /// The settings the world runs with.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// One joint's coordinate as the physics holds it (SI).
    pub fn joint_position(&self, id: JointId) -> f64 {
        let j = self.joints[id as usize];
        match self.world.multibody_joints.get(j.handle) {
            Some((mb, link)) => mb
                .link(link)
                .map_or(0.0, |l| l.joint.coords()[j.coord] as f64),
            None => 0.0,
        }
    }

    /// The joint coordinates as the physics holds them (SI).
    pub fn joint_positions(&self) -> JointValues {
        let mut q = JointValues::default();
        for id in JointId::ALL {
            let j = self.joints[id as usize];
            if let Some((mb, link)) = self.world.multibody_joints.get(j.handle)
                && let Some(l) = mb.link(link)
            {
                q.set(id, l.joint.coords()[j.coord] as f64);
            }
        }
        q
    }

    /// The needle tip in the robot frame, read from the simulated needle link, metres.
    /// With tissue in the world, the tip of the bent needle (see [`SimWorld::straight_tip`]).
    pub fn tip(&self) -> Point3<f64> {
        match self.bent_tip() {
            Some(t) => t,
            None => self.straight_tip(),
        }
    }

    /// The tip of the straight needle link as the physics holds it, robot frame, metres.
    pub fn straight_tip(&self) -> Point3<f64> {
        let needle = to_iso(self.world.bodies[self.needle].position());
        (needle * self.needle_from_tip).translation.vector.into()
    }

    /// Every simulated link's pose in the robot frame, by URDF link name.
    pub fn link_poses(&self) -> impl Iterator<Item = (&str, Isometry3<f64>)> {
        let bodies = self
            .links
            .iter()
            .map(|(n, h)| (n.as_str(), to_iso(self.world.bodies[*h].position())));
        let frames = self
            .frames
            .iter()
            .zip(&self.frame_parents)
            .filter_map(|(f, parent)| {
                Some((
                    f.name.as_str(),
                    to_iso(self.world.bodies[(*parent)?].position()) * f.parent_from_frame,
                ))
            });
        bodies.chain(frames)
    }

    /// A reason the world can no longer be trusted, if any: a body that went
    /// non-finite or that Rapier quarantined.
    pub fn health(&self) -> Option<String> {
        let q = self.world.quarantine();
        if !q.bodies().is_empty() {
            return Some(format!(
                "Rapier quarantined {} bodies (non-finite state)",
                q.bodies().len()
            ));
        }
        for (name, h) in &self.links {
            let b = &self.world.bodies[*h];
            let p = b.position();
            let v = b.linvel();
            let finite = p.translation.is_finite() && p.rotation.is_finite() && v.is_finite();
            if !finite {
                return Some(format!("link '{name}' has a non-finite pose or velocity"));
            }
        }
        None
    }
}
