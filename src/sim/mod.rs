//! The physics twin: the URDF in Rapier, driven by motors along the clinical
//! motion sequence (SPEC.md section 4, steps 2 and 3). The tip position comes
//! from the simulated needle link, not from the closed-form FK.

pub mod control;
pub mod world;

pub use control::SimEvent;
pub use control::{ControlConfig, Controller, Outcome, Phase, TargetRun, Trapezoid};
pub use world::{EventKind, SimConfig, SimError, SimWorld};

use crate::kinematics::IkSolution;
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
    let mut world = SimWorld::new(model, sim)?;
    let controller = Controller::new(model, control);
    let runs = plan
        .iter()
        .map(|p| {
            p.execute
                .then(|| controller.execute(&mut world, &p.solution.joints, observe))
        })
        .collect();
    Ok((runs, world.time()))
}
