//! Recording a calibration: the true and estimated robot frames, the
//! observed markers with their least-squares residuals, the TRE at each
//! gland target, and per trial the TRE at the gland centre and the FRE.

use super::{Recorder, WORLD, mm3, transform_mm};
use crate::calibration::study::Study;
use crate::calibration::{Estimate, Observation, Registration};
use crate::frames::Transform;
use crate::geometry::Gland;
use nalgebra::Point3;

const TRUE_ROBOT: &str = "world/robot_true";

fn frame(rec: &mut Recorder, entity: &str, mri_from_robot: &Transform, axis_mm: f32) {
    rec.log_static(entity, &transform_mm(&mri_from_robot.iso));
    rec.log_static(entity, &rerun::TransformAxes3D::new(axis_mm));
}

/// The scanner, the true robot frame and the gland in it. (The scanner's
/// view coordinates come with the robot, [`robot`], logged once: a static
/// row logged twice is one row to the viewer but two in the file.)
pub fn truth(rec: &mut Recorder, truth: &Transform, gland: &Gland) {
    rec.log_static(WORLD, &rerun::TransformAxes3D::new(50.0));
    frame(rec, TRUE_ROBOT, truth, 30.0);
    let r = (gland.radius * 1e3) as f32;
    rec.log_static(
        &format!("{TRUE_ROBOT}/gland"),
        &rerun::Ellipsoids3D::from_centers_and_half_sizes([mm3(&gland.centre)], [[r, r, r]])
            .with_colors([[220, 90, 90, 70]]),
    );
}

/// An estimated robot frame, named (`stepwise`, `least_squares`).
pub(crate) fn estimated_frame(rec: &mut Recorder, name: &str, mri_from_robot: &Transform) {
    frame(
        rec,
        &format!("world/robot_estimated/{name}"),
        mri_from_robot,
        25.0,
    );
}

/// The observed markers (MRI frame), labelled by marker and pose.
pub(crate) fn observed_markers(rec: &mut Recorder, observations: &[Observation]) {
    let points: Vec<[f32; 3]> = observations.iter().map(|o| mm3(&o.mri)).collect();
    let labels: Vec<String> = observations
        .iter()
        .map(|o| format!("M{} pose {}", o.marker, o.pose))
        .collect();
    rec.log_static(
        "world/markers/observed",
        &rerun::Points3D::new(points)
            .with_radii([0.7])
            .with_colors([[255, 160, 0, 255]])
            .with_labels(labels)
            .with_show_labels(false),
    );
}

/// With markers found in calibration scans: where each truly is
/// (`world/markers/true`), labelled with how far from it it was found (the
/// observations are `world/markers/observed`); nothing without `errors`.
pub(crate) fn found_markers(
    rec: &mut Recorder,
    observations: &[Observation],
    errors: &[nalgebra::Vector3<f64>],
) {
    if errors.is_empty() {
        return;
    }
    let truth: Vec<[f32; 3]> = observations
        .iter()
        .zip(errors)
        .map(|(o, e)| mm3(&(o.mri - e)))
        .collect();
    let labels: Vec<String> = observations
        .iter()
        .zip(errors)
        .map(|(o, e)| {
            format!(
                "M{} pose {}: found {:.3} mm off",
                o.marker,
                o.pose,
                e.norm() * 1e3
            )
        })
        .collect();
    rec.log_static(
        "world/markers/true",
        &rerun::Points3D::new(truth)
            .with_radii([0.5])
            .with_colors([[80, 200, 120, 255]])
            .with_labels(labels)
            .with_show_labels(false),
    );
}

/// One set of observations and the estimates made from it.
pub fn observations(
    rec: &mut Recorder,
    observations: &[Observation],
    stepwise: Option<&Estimate>,
    least_squares: Option<&Registration>,
) {
    observed_markers(rec, observations);
    if let Some(e) = stepwise {
        frame(
            rec,
            "world/robot_estimated/stepwise",
            &e.mri_from_robot,
            25.0,
        );
    }
    if let Some(r) = least_squares {
        frame(
            rec,
            "world/robot_estimated/least_squares",
            &r.mri_from_robot,
            25.0,
        );
        let fitted: Vec<[f32; 3]> = observations
            .iter()
            .zip(&r.residuals)
            .map(|(o, res)| mm3(&(o.mri - res.vector)))
            .collect();
        let vectors: Vec<[f32; 3]> = r
            .residuals
            .iter()
            .map(|res| mm3(&Point3::from(res.vector)))
            .collect();
        rec.log_static(
            "world/markers/fitted",
            &rerun::Points3D::new(fitted.clone()).with_radii([0.5]),
        );
        rec.log_static(
            "world/markers/residuals",
            &rerun::Arrows3D::from_vectors(vectors)
                .with_origins(fitted)
                .with_colors([[255, 60, 60, 255]]),
        );
    }
}

/// The robot itself at the calibration's home pose (the first of the
/// course notes' poses), placed by the true registration.
pub fn robot(rec: &mut Recorder, model: &crate::model::RobotModel, truth: &Transform) {
    let tree = super::scene::LinkTree::new(&model.urdf);
    rec.robot_in_world(truth);
    super::scene::robot_geometry(rec, model, &tree);
    let home = crate::calibration::s5_poses(model, 0.0)[0];
    super::scene::robot_at(rec, model, &tree, &home);
}

/// The Monte Carlo results: TRE per gland target (RMS over trials, as labels
/// on the targets, robot frame) and per trial the TRE at the centre and the FRE.
pub fn study(rec: &mut Recorder, study: &Study, targets: &[Point3<f64>]) {
    for (method, rows) in &study.results {
        let name = method.entity();
        let rms: Vec<f64> = (0..targets.len())
            .map(|k| {
                let v: Vec<f64> = rows.iter().flatten().map(|t| t.tre[k]).collect();
                (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt() * 1e3
            })
            .collect();
        rec.log_static(
            &format!("{TRUE_ROBOT}/tre/{name}"),
            &rerun::Points3D::new(targets.iter().map(mm3))
                .with_radii(rms.iter().map(|r| (*r as f32).max(0.2) * 0.5))
                .with_labels(rms.iter().map(|r| format!("RMS TRE {r:.3} mm"))),
        );
        for (trial, row) in rows.iter().enumerate() {
            if let Some(t) = row {
                rec.set_sequence("trial", trial as i64);
                rec.log(
                    &format!("plots/tre_centre_mm/{name}"),
                    &rerun::Scalars::single(t.tre[0] * 1e3),
                );
            }
        }
    }
    for (trial, f) in study.fre.iter().enumerate() {
        rec.set_sequence("trial", trial as i64);
        rec.log("plots/fre_mm", &rerun::Scalars::single(f * 1e3));
    }
}
