//! Samples of a running world for a recording: each link's pose relative to
//! its parent, the tip and the joints, taken at the recording's rate and
//! kept as plain data, so that runs made in parallel can be logged afterwards.

use super::{Phase, SimWorld};
use crate::kinematics::JointValues;
use crate::model::RobotModel;
use nalgebra::{Isometry3, Point3};
use std::collections::HashMap;

/// What one logged step shows: each link's pose relative to its parent
/// link (mm, f32, as Rerun stores it), the tip, the setpoint and the joints.
#[derive(Clone, Debug, PartialEq)]
pub struct StepSample {
    /// Simulated time of the target's own run, s.
    pub time: f64,
    /// Motion phase.
    pub phase: Phase,
    /// Per link, in the URDF's order of links: translation (mm) and rotation (x, y, z, w).
    pub links: Vec<([f32; 3], [f32; 4])>,
    /// The simulated tip, robot frame, m.
    pub tip: Point3<f64>,
    /// The setpoint of the step.
    pub setpoint: JointValues,
    /// The joints as the physics holds them.
    pub achieved: JointValues,
    /// With tissue in the world, what it does.
    pub tissue: Option<TissueSample>,
}

/// The tissue in one logged step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TissueSample {
    /// The tissue's axial force on the needle, N.
    pub force: f64,
    /// The gland's displacement from rest, `now * rest^-1`: translation (mm)
    /// and rotation (x, y, z, w).
    pub gland: ([f32; 3], [f32; 4]),
    /// How far its centre moved, mm.
    pub shift_mm: f64,
}

impl TissueSample {
    /// Of `world` now (none without tissue).
    pub fn of(world: &SimWorld) -> Option<Self> {
        world.tissue_model()?;
        let m = world.gland_motion();
        let t = m.translation.vector * 1e3;
        let q = m.rotation;
        Some(Self {
            force: world.tissue_force(),
            shift_mm: world.gland_shift().norm() * 1e3,
            gland: (
                [t.x as f32, t.y as f32, t.z as f32],
                [q.i as f32, q.j as f32, q.k as f32, q.w as f32],
            ),
        })
    }
}

/// Samples a world at the recording rate: what a recording logs, kept
/// so that runs made in parallel can be logged one after another afterwards.
pub struct Sampler {
    links: Vec<String>,
    parents: Vec<Option<usize>>,
    every: u64,
    /// Where each of `links` comes in [`SimWorld::link_poses`], found at
    /// the first sample (every world of a model lists its links alike).
    order: std::sync::OnceLock<Vec<Option<usize>>>,
}

impl Sampler {
    /// For `model`'s links, logging every `every` steps.
    pub fn new(model: &RobotModel, every: u64) -> Self {
        let links: Vec<String> = model.urdf.links.iter().map(|l| l.name.clone()).collect();
        let parent_of: HashMap<&str, &str> = model
            .urdf
            .joints
            .iter()
            .map(|j| (j.child.link.as_str(), j.parent.link.as_str()))
            .collect();
        let parents = links
            .iter()
            .map(|l| {
                parent_of
                    .get(l.as_str())
                    .and_then(|p| links.iter().position(|x| x == p))
            })
            .collect();
        Self {
            links,
            parents,
            every: every.max(1),
            order: std::sync::OnceLock::new(),
        }
    }

    /// Steps between samples for `hz` at time step `dt` (every step when `hz >= 1 / dt`).
    pub fn every_for(hz: f64, dt: f64) -> u64 {
        if hz > 0.0 && hz * dt < 1.0 {
            (1.0 / (hz * dt)).round().max(1.0) as u64
        } else {
            1
        }
    }

    /// Whether the world's current step is one to log: every `every`-th of
    /// the configured step, and every step of another size (a fired throw's
    /// microseconds, logged whole, off the grid the rest keeps).
    pub fn due(&self, world: &SimWorld) -> bool {
        world.step_dt() != world.config().dt || world.configured_steps().is_multiple_of(self.every)
    }

    /// The sample of the world now.
    pub fn sample(&self, world: &SimWorld, phase: Phase, setpoint: &JointValues) -> StepSample {
        let named: Vec<(&str, Isometry3<f64>)> = world.link_poses().collect();
        let order = self.order.get_or_init(|| {
            self.links
                .iter()
                .map(|l| named.iter().position(|(n, _)| n == l))
                .collect()
        });
        let poses: Vec<Option<Isometry3<f64>>> = order
            .iter()
            .map(|at| at.and_then(|i| named.get(i)).map(|(_, p)| *p))
            .collect();
        let links = poses
            .iter()
            .zip(&self.parents)
            .map(|(pose, parent)| {
                let pose = pose.unwrap_or_else(Isometry3::identity);
                let relative = match parent.and_then(|p| poses[p]) {
                    Some(pp) => pp.inverse() * pose,
                    None => pose,
                };
                let t = relative.translation.vector * 1e3;
                let q = relative.rotation;
                (
                    [t.x as f32, t.y as f32, t.z as f32],
                    [q.i as f32, q.j as f32, q.k as f32, q.w as f32],
                )
            })
            .collect();
        StepSample {
            time: world.time(),
            phase,
            links,
            tip: world.tip(),
            setpoint: *setpoint,
            achieved: world.joint_positions(),
            tissue: TissueSample::of(world),
        }
    }
}
