//! The physics twin: the URDF in Rapier, driven by motors along the clinical
//! motion sequence (docs/model.md, the error chain, steps 2 and 3). The tip position comes
//! from the simulated needle link, not from the closed-form FK.

mod config;
mod control;
mod plan;
mod sample;
mod world;

pub use plan::plan_targets;
pub use sample::{Sampler, StepSample, TissueSample};

pub use config::{Schedule, SimConfig, SimError};
pub use control::{ControlConfig, Controller, Outcome, Phase, TargetRun, Throw, Trapezoid};
pub use control::{Observer, SimEvent, THROW_RAMP, THROW_STEP_LENGTH};
pub use world::{Ahead, EventKind, SimWorld};

use crate::kinematics::{IkSolution, JointValues};
use crate::model::RobotModel;
use nalgebra::Point3;

/// One entry of a simulation run: a setpoint, the tip target it came from
/// (none for raw joint setpoints), and whether to run it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Planned {
    /// The tip target, robot frame, metres.
    pub target: Option<Point3<f64>>,
    /// The setpoint and its limit check.
    pub solution: IkSolution,
    /// Run it in the physics (false: rejected before any motion).
    pub execute: bool,
    /// The needle's curvature in tissue for this insertion (none: the
    /// world's current one, the bevel's own without a random part).
    pub bend: Option<crate::tissue::Bend>,
    /// How far the gland moved from rest before this insertion, robot
    /// frame, m (none: it stays where the last one left it).
    pub prior_motion: Option<nalgebra::Vector3<f64>>,
}

/// Watches a simulation run: each target's start and end, and every step.
pub trait SimObserver {
    /// Target `index` (0-based in the plan) is about to run (or be skipped, when rejected).
    fn target_started(&mut self, _index: usize, _planned: &Planned, _world: &SimWorld) {}
    /// After every physics step, with the phase and the setpoint of that step.
    fn step(&mut self, _world: &SimWorld, _phase: Phase, _setpoint: &JointValues) {}
    /// Target `index` ended (`run` is none when it was rejected).
    fn target_finished(&mut self, _index: usize, _planned: &Planned, _run: Option<&TargetRun>) {}
}

/// A step callback alone is an observer.
struct StepOnly<'o, 'a>(&'o mut control::Observer<'a>);

impl SimObserver for StepOnly<'_, '_> {
    fn step(&mut self, world: &SimWorld, phase: Phase, setpoint: &JointValues) {
        (self.0)(world, phase, setpoint);
    }
}

/// Executes the planned setpoints one after another in one world, as the
/// robot would: each starts where the previous one left the guide. Rejected
/// entries give `None` and cost no motion. Also returns the simulated time, s.
pub fn simulate(
    model: &RobotModel,
    sim: SimConfig,
    control: ControlConfig,
    plan: &[Planned],
    observe: &mut control::Observer,
) -> Result<(Vec<Option<TargetRun>>, f64), SimError> {
    simulate_observed(model, sim, control, plan, &mut StepOnly(observe))
}

/// [`simulate`] with an observer that also hears each target's start and end.
pub fn simulate_observed(
    model: &RobotModel,
    sim: SimConfig,
    control: ControlConfig,
    plan: &[Planned],
    observer: &mut dyn SimObserver,
) -> Result<(Vec<Option<TargetRun>>, f64), SimError> {
    let mut world = SimWorld::new(model, sim)?;
    let controller = Controller::new(model, control);
    let mut runs = Vec::with_capacity(plan.len());
    for (i, p) in plan.iter().enumerate() {
        observer.target_started(i, p, &world);
        if let Some(b) = p.bend {
            world.set_bend(b);
        }
        if let Some(m) = p.prior_motion {
            world.set_prior_motion(&m);
        }
        let run = p.execute.then(|| {
            controller.execute(&mut world, &p.solution.joints, &mut |w, phase, q| {
                observer.step(w, phase, q)
            })
        });
        observer.target_finished(i, p, run.as_ref());
        runs.push(run);
    }
    Ok((runs, world.time()))
}
