//! Registration error predictions of Fitzpatrick, West and Maurer (1998),
//! "Predicting error in rigid-body point-based registration", IEEE TMI 17(5):
//! eq. 10, `<FRE^2> = (1 - 2 / N) <FLE^2>`, and eq. 46,
//! `<TRE^2(r)> = <FLE^2> / N * (1 + 1/3 * sum_k d_k^2 / f_k^2)`, with `d_k` the
//! target's distance from principal axis `k` of the fiducials and `f_k` the
//! fiducials' RMS distance from it. Both assume independent, identical,
//! isotropic fiducial localisation error.

use super::CalibrationError;
use nalgebra::{Matrix3, Point3, Vector3};

/// The fiducial configuration the predictions need: centroid, principal axes
/// and the mean squared distance of the fiducials from each axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FiducialConfig {
    /// Number of fiducials.
    pub n: usize,
    /// Centroid, metres.
    pub centroid: Point3<f64>,
    /// Unit principal axes.
    pub axes: [Vector3<f64>; 3],
    /// `f_k^2`, m^2.
    pub f2: [f64; 3],
}

fn axis_distance2(v: &Vector3<f64>, axis: &Vector3<f64>) -> f64 {
    (v - axis * v.dot(axis)).norm_squared()
}

impl FiducialConfig {
    /// The configuration of `fiducials` (any frame, metres).
    pub fn new(fiducials: &[Point3<f64>]) -> Result<Self, CalibrationError> {
        let n = fiducials.len();
        if n < 3 {
            return Err(CalibrationError::TooFewPoints { got: n });
        }
        let c = fiducials.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n as f64;
        let cov = fiducials.iter().fold(Matrix3::zeros(), |a, p| {
            let d = p.coords - c;
            a + d * d.transpose()
        });
        let eig = cov.symmetric_eigen();
        let axes = [0, 1, 2].map(|k| eig.eigenvectors.column(k).into_owned());
        let f2 = axes.map(|a| {
            fiducials
                .iter()
                .map(|p| axis_distance2(&(p.coords - c), &a))
                .sum::<f64>()
                / n as f64
        });
        if f2.iter().any(|f| *f < 1e-18) {
            return Err(CalibrationError::Collinear {
                what: "fiducial",
                spread_mm: f2.iter().copied().fold(f64::INFINITY, f64::min).sqrt() * 1e3,
            });
        }
        Ok(Self {
            n,
            centroid: Point3::from(c),
            axes,
            f2,
        })
    }

    /// Eq. 46: expected squared TRE at `target` (same frame) for `fle2` (m^2).
    pub fn tre2(&self, fle2: f64, target: &Point3<f64>) -> f64 {
        let v = target - self.centroid;
        let sum: f64 = (0..3)
            .map(|k| axis_distance2(&v, &self.axes[k]) / self.f2[k])
            .sum();
        fle2 / self.n as f64 * (1.0 + sum / 3.0)
    }

    /// Eq. 10: expected squared FRE for `fle2` (m^2).
    pub fn fre2(&self, fle2: f64) -> f64 {
        (1.0 - 2.0 / self.n as f64) * fle2
    }
}
