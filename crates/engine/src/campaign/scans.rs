//! The calibration scans of the robot's markers (`[markers] source =
//! "image"`): at each calibration pose the markers rendered where the robot
//! truly is, as `[imaging]` says the scanner images them, then found in the
//! image and named from the commanded pose. What they were found at against
//! where they truly are is the measured fiducial localisation error.

use crate::calibration::{Finding, Observation, s5_poses};
use crate::geometry::rng_stream;
use crate::imaging::{Shape, bright_blobs, render};
use crate::kinematics::{JointValues, marker_positions};
use crate::model::RobotModel;
use crate::scenario::Scenario;
use nalgebra::{Matrix4, Point3, Vector3};
use rand::Rng;

/// The scans' noise: one stream per pose.
const SCANS_STREAM: u64 = 5;

/// One calibration scan.
#[derive(Clone, Debug, PartialEq)]
pub struct Scan {
    /// The pose, 0-based.
    pub pose: usize,
    /// The commanded joint values, SI.
    pub joints: JointValues,
    /// The index-to-RAS map, mm.
    pub ras_from_ijk: Matrix4<f64>,
    /// Voxels along i, j and k.
    pub size: [usize; 3],
    /// The magnitude image, i fastest.
    pub values: Vec<f32>,
    /// Where the markers truly are, MRI, metres (markers 1 to 4).
    pub truth: Vec<Point3<f64>>,
}

/// The markers found in the scans.
#[derive(Clone, Debug, PartialEq)]
pub struct Found {
    /// The observations the calibration takes.
    pub observations: Vec<Observation>,
    /// Each observation's localisation error (found minus true), MRI, metres.
    pub errors: Vec<Vector3<f64>>,
}

impl Found {
    /// The measured FLE^2: the mean squared localisation error, m^2.
    pub fn fle2(&self) -> f64 {
        self.errors.iter().map(|e| e.norm_squared()).sum::<f64>() / self.errors.len().max(1) as f64
    }
}

/// Why the scans give no observations.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScanError {
    /// The markers' size is not known.
    #[error(
        "imaging.marker_radius_mm: the URDF's markers are not spheres of one radius, so name the markers' radius"
    )]
    Radius,
    /// A marker could not be found.
    #[error("{find} ({hint})", find = .0, hint = hint(.0))]
    Find(#[from] crate::calibration::FindError),
}

/// The `[imaging]` fields that decide what a scan failed on.
fn hint(e: &crate::calibration::FindError) -> &'static str {
    use crate::calibration::{FindError, Why};
    match e {
        FindError::NotFound {
            why: Why::OutsideView | Why::CutByView,
            ..
        } => "the scans' field of view: imaging.fov_mm, imaging.centre_mm",
        FindError::NotFound {
            why: Why::Merged, ..
        } => "the scans' resolution: imaging.pixel_mm, imaging.slice_mm",
        FindError::NotFound { .. } | FindError::TooFew { .. } | FindError::TooMany { .. } => {
            "the scans: imaging.snr, imaging.slice_mm, imaging.fov_mm, imaging.centre_mm"
        }
    }
}

/// The markers' radius the scans image, mm.
pub fn marker_radius_mm(model: &RobotModel, scenario: &Scenario) -> Result<f64, ScanError> {
    scenario
        .imaging
        .marker_radius_mm
        .or(model.marker_sphere_radius().map(|r| r * 1e3))
        .ok_or(ScanError::Radius)
}

/// The calibration scans of the scenario, noise drawn from `seed`.
pub fn render_scans(
    model: &RobotModel,
    scenario: &Scenario,
    seed: u64,
) -> Result<Vec<Scan>, ScanError> {
    let radius = marker_radius_mm(model, scenario)?;
    let truth = scenario.mri_from_robot_true();
    let poses = s5_poses(model, scenario.markers.step_mm / 1e3);
    let markers_mm = |q: &JointValues| marker_positions(model, q).map(|p| truth.apply(&p) * 1e3);
    let home = markers_mm(&poses[0]);
    let centroid = Point3::from(home.iter().map(|p| p.coords).sum::<Vector3<f64>>() / 4.0);
    let view = scenario.imaging.view(centroid);
    let (ras_from_ijk, size) = (view.ras_from_ijk(), view.size());
    let acquisition = scenario.imaging.acquisition();
    Ok(poses
        .iter()
        .enumerate()
        .map(|(pose, q)| {
            let at = markers_mm(q);
            let shapes = at.map(|centre| Shape::Sphere { centre, radius });
            let noise = rng_stream(seed, SCANS_STREAM, pose as u64).next_u64();
            Scan {
                pose,
                joints: *q,
                ras_from_ijk,
                size,
                values: render(&shapes, &ras_from_ijk, size, &acquisition, noise),
                truth: at.iter().map(|p| p / 1e3).collect(),
            }
        })
        .collect())
}

/// The markers found in `scans`, named from their commanded poses.
pub fn find_markers(
    model: &RobotModel,
    scenario: &Scenario,
    scans: &[Scan],
) -> Result<Found, ScanError> {
    let radius_mm = marker_radius_mm(model, scenario)?;
    let mut found = Found {
        observations: Vec::new(),
        errors: Vec::new(),
    };
    for scan in scans {
        let finding = Finding {
            model,
            radius_mm,
            slice_mm: scenario.imaging.slice_mm,
            ras_from_ijk: &scan.ras_from_ijk,
            size: scan.size,
        };
        let blobs = bright_blobs(&scan.values, &scan.ras_from_ijk, scan.size);
        for o in finding.observe(scan.pose, &scan.joints, &blobs)? {
            let k = model
                .markers
                .iter()
                .position(|m| m.index == o.marker)
                .expect("named from the model");
            found.errors.push(o.mri - scan.truth[k]);
            found.observations.push(o);
        }
    }
    Ok(found)
}
