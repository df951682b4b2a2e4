//! The planner of `simulate`: tip targets and raw setpoints in order, each
//! checked along the motion from where the previous entry that runs left the
//! guide.

use super::Planned;
use crate::collision::{Assessment, Scene};
use crate::kinematics::{IkSolution, JointValues, Kinematics};
use nalgebra::Point3;

/// Plans `targets` (robot frame, m) and then the raw setpoints `raw`, one
/// after another in one world: each is assessed by `scene` from where the
/// previous one that runs leaves the guide (rest at first). Targets the
/// checks refuse do not run; raw setpoints run regardless (they are how a
/// user probes the limits). Returns each entry's assessment and plan.
pub fn plan_targets(
    scene: &Scene,
    kin: &Kinematics,
    targets: &[Point3<f64>],
    raw: &[JointValues],
) -> (Vec<Assessment>, Vec<Planned>) {
    let mut from = scene.rest();
    let mut assessed = Vec::with_capacity(targets.len() + raw.len());
    let mut plan = Vec::with_capacity(targets.len() + raw.len());
    let raw = raw.iter().map(|q| {
        (
            None,
            IkSolution {
                joints: *q,
                limits: kin.check_limits(q),
            },
        )
    });
    for (target, solution) in targets.iter().map(|p| (Some(*p), kin.ik(p))).chain(raw) {
        let a = scene.assess(&from, &solution);
        let execute = a.ok() || target.is_none();
        if execute {
            from = kin.clamp(&solution.joints);
        }
        assessed.push(a);
        plan.push(Planned {
            target,
            solution,
            execute,
            bend: None,
            prior_motion: None,
        });
    }
    (assessed, plan)
}
