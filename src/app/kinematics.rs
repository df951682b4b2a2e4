//! `fk`, `ik`, `rom` and `check`: the analytic commands.

use super::{AppError, Inputs, argument, finite};
use crate::collision::Scene;
use crate::geometry::{mm, point_m};
use crate::kinematics::{JointValues, Kinematics};
use crate::model::RobotModel;
use crate::registration;
use crate::report::{CheckReport, FkReport, IkReport, RomReport};
use crate::rom::{notes_figures, range_of_motion};
use crate::scenario::GivenFrame;
use nalgebra::Point3;
use std::path::{Path, PathBuf};

/// What `fk` is asked.
#[derive(Clone, Copy, Debug, clap::Args)]
pub struct FkRequest {
    /// Translation along the robot z axis, mm.
    #[arg(long, allow_negative_numbers = true, value_name = "MM")]
    pub translation_mm: f64,
    /// Rotation about the robot z axis, degrees.
    #[arg(long, allow_negative_numbers = true, value_name = "DEG")]
    pub rotation_deg: f64,
    /// Needle insertion along the needle, mm.
    #[arg(long, allow_negative_numbers = true, value_name = "MM")]
    pub insertion_mm: f64,
}

/// What `ik` is asked.
#[derive(Clone, Debug, clap::Args)]
pub struct IkRequest {
    /// Target x, mm.
    #[arg(allow_negative_numbers = true)]
    pub x: f64,
    /// Target y, mm.
    #[arg(allow_negative_numbers = true)]
    pub y: f64,
    /// Target z, mm.
    #[arg(allow_negative_numbers = true)]
    pub z: f64,
    /// The frame the target is given in (mri goes through --registration, else the scenario's mri_from_robot_true).
    #[arg(long, value_enum, ignore_case = true, default_value_t = GivenFrame::Robot)]
    pub frame: GivenFrame,
    /// The robot's registration for an MRI target: the .json `calibrate --write-registration` writes, or a 3D Slicer/ITK transform (.tfm); the scenario's stays the truth.
    #[arg(long, value_name = "FILE")]
    pub registration: Option<PathBuf>,
}

/// `fk`: the tip and every frame for joint values in mm, deg, mm.
pub fn fk(inputs: &Inputs, req: &FkRequest) -> Result<FkReport, AppError> {
    let FkRequest {
        translation_mm,
        rotation_deg,
        insertion_mm,
    } = *req;
    finite(&[
        ("--translation-mm", translation_mm),
        ("--rotation-deg", rotation_deg),
        ("--insertion-mm", insertion_mm),
    ])?;
    let model = inputs.model()?;
    let q = JointValues::from_user(translation_mm, rotation_deg, insertion_mm);
    let check = Kinematics::new(&model).check_limits(&q);
    Ok(FkReport::new(&model, &q, check))
}

/// `ik`: the joint values and every check for a tip target in mm.
pub fn ik(inputs: &Inputs, req: &IkRequest) -> Result<IkReport, AppError> {
    let (target_mm, frame) = ([req.x, req.y, req.z], req.frame);
    finite(&[
        ("X", target_mm[0]),
        ("Y", target_mm[1]),
        ("Z", target_mm[2]),
    ])?;
    if req.registration.is_some() && frame == GivenFrame::Robot {
        return Err(argument(
            "--registration",
            "maps MRI targets into the robot frame: give the target with --frame mri".to_string(),
        ));
    }
    let (scenario, model) = inputs.load()?;
    let belief = req
        .registration
        .as_deref()
        .map(registration::read)
        .transpose()?;
    let truth = scenario.mri_from_robot_true();
    let believed = belief.as_ref().map_or(truth, |b| b.mri_from_robot);
    let given = point_m(target_mm);
    let (robot_p, mri_p) = match frame {
        GivenFrame::Robot => (given, None),
        GivenFrame::Mri => (believed.inverse().apply(&given), Some(given)),
    };
    let gland = scenario.believed_gland(&believed);
    let to_robot = |p: Point3<f64>| match frame {
        GivenFrame::Robot => p,
        GivenFrame::Mri => believed.inverse().apply(&p),
    };
    crate::units::point("X Y Z", target_mm, |scale| {
        gland.contains(&to_robot(Point3::from(given.coords * scale)))
    })
    .map_err(|e| argument("X Y Z", e))?;
    let beyond = (robot_p - gland.centre).norm() - gland.radius;
    let scene = Scene::new(&model, gland, scenario.rectal_wall_gap());
    let a = scene.assess_target(&scene.rest(), &robot_p);
    let mut report = IkReport::new(
        &robot_p,
        mri_p.as_ref(),
        (beyond > 0.0).then_some(beyond),
        &a,
    );
    report.predicted_tre_mm = match &belief {
        Some(b) => b.predicted_tre(&model, &scenario),
        None => crate::campaign::predicted_tre(
            &model,
            &scenario,
            crate::campaign::stated_fle2(&scenario),
        ),
    }
    .map(mm);
    report.fragile = report.predicted_tre_mm.map(|t| report.margin_mm.abs() < t);
    if frame == GivenFrame::Mri {
        report.registration = Some(match &belief {
            None => "the scenario's mri_from_robot_true".into(),
            Some(b) => format!("{} ({})", b.file, b.method.name()),
        });
    }
    if belief.is_some() {
        let real = truth.inverse().apply(&given);
        report.true_target_robot_mm = Some([mm(real.x), mm(real.y), mm(real.z)]);
        report.registration_error_mm = Some(mm((robot_p - real).norm()));
    }
    Ok(report)
}

/// `rom`: the ranges of motion the gland needs, beside the course notes' figures.
pub fn rom(inputs: &Inputs) -> Result<RomReport, AppError> {
    let (scenario, model) = inputs.load()?;
    let gland = scenario.gland();
    let rom =
        range_of_motion(&model, &gland).map_err(|e| AppError::input(scenario.path.display(), e))?;
    let notes = notes_figures(&model, gland.radius, scenario.rectal_wall_gap());
    Ok(RomReport::new(
        &model,
        &gland,
        scenario.rectal_wall_gap(),
        &rom,
        &notes,
    ))
}

/// `check`: a URDF validated as a needle guide.
pub fn check(file: &Path) -> Result<CheckReport, AppError> {
    let model = RobotModel::from_file(file)?;
    Ok(CheckReport::new(&model))
}
