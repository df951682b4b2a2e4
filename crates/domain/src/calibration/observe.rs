//! Simulated marker observations in MRI coordinates (docs/model.md S5): the model's
//! marker frames at each pose, carried into the scanner by the ground truth,
//! plus fiducial localisation error.

use crate::frames::Transform;
use crate::geometry::random_unit_vector;
use crate::kinematics::{JointValues, marker_positions};
use crate::model::{MARKER_COUNT, RobotModel};
use nalgebra::{Point3, Vector3};
use rand::{Rng, RngExt};
use rand_distr::StandardNormal;

/// Fiducial localisation error.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Noise {
    /// Exact observations.
    None,
    /// The course notes' model: each noisy marker displaced by exactly `radius`
    /// metres in a uniformly random direction.
    Fixed {
        /// Displacement, metres.
        radius: f64,
    },
    /// Isotropic Gaussian with the given RMS displacement (each axis
    /// `rms / sqrt(3)`), metres.
    Gaussian {
        /// RMS of the displacement length, metres.
        rms: f64,
    },
}

impl Noise {
    /// The mean squared displacement, m^2: the FLE^2 of FWM's formulas.
    pub fn fle2(&self) -> f64 {
        match *self {
            Noise::None => 0.0,
            Noise::Fixed { radius } => radius * radius,
            Noise::Gaussian { rms } => rms * rms,
        }
    }

    /// One displacement drawn from the model.
    pub fn draw<R: Rng + ?Sized>(&self, rng: &mut R) -> Vector3<f64> {
        match *self {
            Noise::None => Vector3::zeros(),
            Noise::Fixed { radius } => random_unit_vector(rng) * radius,
            Noise::Gaussian { rms } => {
                let s = rms / 3f64.sqrt();
                Vector3::new(
                    rng.sample::<f64, _>(StandardNormal) * s,
                    rng.sample::<f64, _>(StandardNormal) * s,
                    rng.sample::<f64, _>(StandardNormal) * s,
                )
            }
        }
    }
}

/// One marker seen in the scanner at one pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    /// 0-based pose index.
    pub pose: usize,
    /// The joint values of the pose, SI.
    pub joints: JointValues,
    /// Marker index, 1-based as in the URDF.
    pub marker: u8,
    /// Where the scanner saw it, MRI frame, metres.
    pub mri: Point3<f64>,
}

/// The markers of `model` at each of `poses`, seen through `mri_from_robot`,
/// with `noise` added to the markers whose `noisy[k - 1]` is set. Draws are
/// in pose order, then marker order, from `rng`.
pub fn observe<R: Rng + ?Sized>(
    model: &RobotModel,
    mri_from_robot: &Transform,
    poses: &[JointValues],
    noise: Noise,
    noisy: [bool; MARKER_COUNT],
    rng: &mut R,
) -> Vec<Observation> {
    let mut out = Vec::with_capacity(poses.len() * MARKER_COUNT);
    for (pose, q) in poses.iter().enumerate() {
        let markers = marker_positions(model, q);
        for (k, p) in markers.iter().enumerate() {
            let mut seen = mri_from_robot.apply(p);
            if noisy[k] {
                seen += noise.draw(rng);
            }
            out.push(Observation {
                pose,
                joints: *q,
                marker: model.markers[k].index,
                mri: seen,
            });
        }
    }
    out
}
