//! `fk` and `ik` over many targets at once, as columns: what the Python
//! package's `Robot.fk` and `Robot.ik` return. Each target gets the answer
//! the one-target commands give it (the same joints, the same verdict and
//! reasons), without the per-target report.

use super::{AppError, Inputs, argument, counts};
use crate::collision::{Constraint, Scene};
use crate::geometry::{point_m, point_mm};
use crate::kinematics::{JointValues, Kinematics};
use crate::registration;
use crate::report::JointsUser;
use crate::scenario::GivenFrame;
use nalgebra::Point3;
use rayon::prelude::*;
use std::path::Path;

/// `fk` of many joint values.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FkBatch {
    /// The tip in the robot frame, mm.
    pub tip_mm: Vec<[f64; 3]>,
    /// Whether the joint values are within the URDF's limits.
    pub within_limits: Vec<bool>,
}

/// `ik` of many targets.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IkBatch {
    /// The target in the robot frame, mm (through the registration for MRI targets).
    pub target_robot_mm: Vec<[f64; 3]>,
    /// Translation mm, rotation degrees, insertion mm.
    pub joints: Vec<[f64; 3]>,
    /// Whether the target lies in the gland as the robot believes it.
    pub in_gland: Vec<bool>,
    /// Whether the robot can put its tip there (limits and collisions).
    pub reachable: Vec<bool>,
    /// What stops it, one bit per [`Constraint`] (`1 << k` for
    /// `Constraint::ALL[k]`); 0 when reachable.
    pub reasons: Vec<u8>,
}

impl IkBatch {
    /// The constraint names, in bit order of [`IkBatch::reasons`].
    pub fn reason_names() -> Vec<&'static str> {
        Constraint::ALL.iter().map(|c| c.name()).collect()
    }
}

/// `fk` of each `[translation mm, rotation deg, insertion mm]`, in the
/// closed form `ik` inverts (`fk`'s report walks the URDF's frame graph;
/// the two agree to rounding, 1e-12 mm: `tests/it/library.rs`).
pub fn fk_batch(inputs: &Inputs, joints: &[[f64; 3]]) -> Result<FkBatch, AppError> {
    check_len("q", joints.len())?;
    check_finite("q", joints)?;
    let model = inputs.model()?;
    let k = Kinematics::new(&model);
    let (tip_mm, within_limits) = joints
        .par_iter()
        .map(|&[t, r, i]| {
            let q = JointValues::from_user(t, r, i);
            let tip = k.fk(&q);
            (point_mm(&tip), k.check_limits(&q).ok())
        })
        .unzip();
    Ok(FkBatch {
        tip_mm,
        within_limits,
    })
}

/// `ik` of each target (mm, in `frame`; MRI targets go through
/// `registration`, else the scenario's true registration), assessed from
/// the rest position as `ik` assesses one.
pub fn ik_batch(
    inputs: &Inputs,
    targets_mm: &[[f64; 3]],
    frame: GivenFrame,
    registration: Option<&Path>,
) -> Result<IkBatch, AppError> {
    check_len("points", targets_mm.len())?;
    check_finite("points", targets_mm)?;
    if registration.is_some() && frame == GivenFrame::Robot {
        return Err(argument(
            "registration",
            "maps MRI targets into the robot frame: give the targets with frame=\"mri\""
                .to_string(),
        ));
    }
    let (scenario, model) = inputs.load()?;
    let believed = match registration {
        Some(path) => registration::read(path)?.mri_from_robot,
        None => scenario.mri_from_robot_true(),
    };
    let robot_from_mri = believed.inverse();
    let gland = scenario.believed_gland(&believed);
    let scene = Scene::new(&model, gland, scenario.rectal_wall_gap());
    let kin = Kinematics::new(&model);
    let from = scene.rest().translation;
    let n = targets_mm.len();
    let mut out = IkBatch {
        target_robot_mm: vec![[0.0; 3]; n],
        joints: vec![[0.0; 3]; n],
        in_gland: vec![false; n],
        reachable: vec![false; n],
        reasons: vec![0; n],
    };
    // Each target's answer written in place, in parallel, with no
    // per-target allocation.
    targets_mm
        .par_iter()
        .zip(out.target_robot_mm.par_iter_mut())
        .zip(out.joints.par_iter_mut())
        .zip(out.in_gland.par_iter_mut())
        .zip(out.reachable.par_iter_mut())
        .zip(out.reasons.par_iter_mut())
        .for_each(|(((((&t, robot), joints), inside), reachable), reasons)| {
            let given = point_m(t);
            let p: Point3<f64> = match frame {
                GivenFrame::Robot => given,
                GivenFrame::Mri => robot_from_mri.apply(&given),
            };
            let sol = kin.ik(&p);
            let j = JointsUser::from(&sol.joints);
            let stops = scene.classify_solved(from, &p, &sol);
            *robot = point_mm(&p);
            *joints = [j.translation_mm, j.rotation_deg, j.insertion_mm];
            *inside = (p - gland.centre).norm() - gland.radius <= 0.0;
            *reachable = stops.is_empty();
            *reasons = stops.bits();
        });
    Ok(out)
}

fn check_len(arg: &str, n: usize) -> Result<(), AppError> {
    if n > counts::BATCH_ROWS {
        return Err(argument(
            arg,
            format!("at most {} rows, got {n}", counts::BATCH_ROWS),
        ));
    }
    Ok(())
}

/// Every value finite, the first that is not named by row and column.
fn check_finite(arg: &str, rows: &[[f64; 3]]) -> Result<(), AppError> {
    for (i, row) in rows.iter().enumerate() {
        if let Some(j) = row.iter().position(|v| !v.is_finite()) {
            return Err(argument(
                arg,
                format!("row {i}, column {j}: {} is not a finite number", row[j]),
            ));
        }
    }
    Ok(())
}
