//! The course notes' six-step calibration (docs/model.md S5), as written, on the pose
//! sequence of [`super::s5_poses`]:
//! 1. home (centre of every range); 2. needle retracted: marker 4 gives the
//!    origin; 3. guide translated by `d` along +z: z axis = the markers'
//!    displacement, averaged; 4. back, needle extended by `d`: the isosceles
//!    triangle of marker 4's three positions gives the needle angle
//!    `2 asin(A / (2 d))`; 5. that needle displacement, its z part removed,
//!    points along x; 6. y = z cross x (right-handed).
//!
//! Two readings the course notes leave implicit: the robot frame's origin is the
//! pivot at translation 0, so the origin is marker 4 minus where the model
//! puts it at home (the home translation along z); and the x displacement of
//! step 5 is the needle extension of step 4, since this guide cannot move
//! sideways.

use super::{CalibrationError, Estimate, Observation};
use crate::frames::{Frame, Transform};
use crate::kinematics::marker_positions;
use crate::model::{MarkerParent, RobotModel};
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

fn at(
    observations: &[Observation],
    pose: usize,
    marker: u8,
) -> Result<Point3<f64>, CalibrationError> {
    observations
        .iter()
        .find(|o| o.pose == pose && o.marker == marker)
        .map(|o| o.mri)
        .ok_or_else(|| {
            CalibrationError::Stepwise(format!("no observation of marker {marker} at pose {pose}"))
        })
}

/// The stepwise estimate from observations of the three poses of
/// [`super::s5_poses`] taken with step `d` (metres).
pub fn stepwise(
    model: &RobotModel,
    observations: &[Observation],
    d: f64,
) -> Result<Estimate, CalibrationError> {
    if !(d.is_finite() && d > 0.0) {
        return Err(CalibrationError::Stepwise(format!(
            "the step d must be a positive length, got {d} m"
        )));
    }
    let needle_marker = model
        .markers
        .iter()
        .find(|m| m.parent == MarkerParent::Needle)
        .ok_or_else(|| CalibrationError::Stepwise("no marker on the needle".into()))?;
    let m4 = needle_marker.index;
    let home = observations
        .iter()
        .find(|o| o.pose == 0)
        .map(|o| o.joints)
        .ok_or_else(|| CalibrationError::Stepwise("no observation at pose 0 (home)".into()))?;
    if let Some(o) = observations
        .iter()
        .find(|o| !o.mri.iter().all(|c| c.is_finite()))
    {
        return Err(CalibrationError::Stepwise(format!(
            "marker {} at pose {} has a non-finite coordinate",
            o.marker, o.pose
        )));
    }

    // Step 3: z from every marker's displacement under the translation.
    let mut sum = Vector3::zeros();
    for mk in &model.markers {
        sum += at(observations, 1, mk.index)? - at(observations, 0, mk.index)?;
    }
    let z = sum.try_normalize(1e-12).ok_or_else(|| {
        CalibrationError::Stepwise("the markers did not move with the translation".into())
    })?;

    // Step 4: the needle angle from the chord between the two marker-4 positions.
    let o = at(observations, 0, m4)?;
    let translated = at(observations, 1, m4)?;
    let extended = at(observations, 2, m4)?;
    let chord = (translated - extended).norm();
    let s = chord / (2.0 * d);
    if s > 1.0 {
        return Err(CalibrationError::Stepwise(format!(
            "marker {m4}'s chord {:.3} mm is longer than 2 d = {:.3} mm",
            chord * 1e3,
            2e3 * d
        )));
    }
    let needle_angle = 2.0 * s.asin();

    // Step 5: x from the needle's displacement with its z part removed.
    let v = extended - o;
    let x = (v - z * v.dot(&z)).try_normalize(1e-12).ok_or_else(|| {
        CalibrationError::Stepwise("the needle moved along z only: no x axis".into())
    })?;
    // Step 6.
    let y = z.cross(&x);

    let r = Matrix3::from_columns(&[x, y, z]);
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    // Marker 4 at home sits where the model puts it; the origin is behind it.
    let model_m4 = marker_positions(model, &home)[model
        .markers
        .iter()
        .position(|mk| mk.index == m4)
        .unwrap_or(3)];
    let origin = o - rotation * model_m4.coords;
    Ok(Estimate {
        mri_from_robot: Transform::new(
            Frame::Mri,
            Frame::Robot,
            Isometry3::from_parts(Translation3::from(origin.coords), rotation),
        ),
        needle_angle: Some(needle_angle),
    })
}
