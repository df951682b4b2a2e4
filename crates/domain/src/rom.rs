//! Ranges of motion that cover the gland, in closed form from the geometry
//! (docs/model.md S3), beside the course notes' hand-derived figures.
//!
//! In the half-plane through the robot axis and the gland centre, the gland is
//! a disk of radius `R` centred `D` from the axis at height `c_z`. With depth
//! `d = rho / sin(a)` and height `z = t + z_p + d cos(a)`:
//! - rotation: the tangents from the axis to the sphere, `phi0 -/+ asin(R / D)`;
//! - insertion: `rho` runs over `[D - R, D + R]`, so `d` over `(D -/+ R) / sin(a)`;
//! - translation: `t = z - z_p - rho cot(a)` is linear in `(rho, z)` with a
//!   gradient of norm `1 / sin(a)`, so over the disk it spans
//!   `c_z - z_p - D cot(a) -/+ R / sin(a)`; off that half-plane the cross
//!   sections are smaller disks nearer the axis, which stay inside that span
//!   whenever `D >= R`.

use crate::geometry::Gland;
use crate::model::{JointId, RobotModel};
use serde::Serialize;

/// A closed interval `[lo, hi]`, SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Interval {
    /// `hi - lo`.
    pub fn span(&self) -> f64 {
        self.hi - self.lo
    }
    /// Whether `other` lies within `self`, allowing `tol` at either end.
    pub fn covers(&self, other: &Interval, tol: f64) -> bool {
        self.lo <= other.lo + tol && self.hi >= other.hi - tol
    }
}

/// Why the closed form does not apply.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RomError {
    /// The gland surrounds the robot axis, so no finite rotation range covers it.
    #[error(
        "gland: its centre is {distance_mm:.3} mm from the robot axis, not more than its radius {radius_mm:.3} mm: the end effector would be inside the gland"
    )]
    AxisInsideGland {
        /// Distance of the gland centre from the robot z axis, mm.
        distance_mm: f64,
        /// Gland radius, mm.
        radius_mm: f64,
    },
}

/// The ranges each joint must span for the needle tip to reach every point of the gland.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeOfMotion {
    /// Translation, metres.
    pub translation: Interval,
    /// Rotation, radians.
    pub rotation: Interval,
    /// Insertion depth, metres.
    pub insertion: Interval,
    /// Depth at which the tip leaves the end effector, metres: the needle must
    /// retract at least this far before the guide moves.
    pub needle_exit_depth: f64,
    /// Distance from the end-effector side wall to the gland, metres.
    pub clearance: f64,
}

/// The course notes' hand-derived figures (S3), evaluated on the same geometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NotesFigures {
    /// `2 R`, metres.
    pub translation_span: f64,
    /// `2 atan(R / (r_ee + gap + R))`, radians.
    pub rotation_span: f64,
    /// `(r_ee + gap + 2 R) / sin(a)`, metres.
    pub insertion_depth: f64,
}

/// Closed-form ranges of motion for `gland` (robot frame).
pub fn range_of_motion(model: &RobotModel, gland: &Gland) -> Result<RangeOfMotion, RomError> {
    let c = gland.centre;
    let r = gland.radius;
    let d = c.x.hypot(c.y);
    if d <= r {
        return Err(RomError::AxisInsideGland {
            distance_mm: crate::geometry::mm(d),
            radius_mm: crate::geometry::mm(r),
        });
    }
    let a = model.needle_angle;
    let (sin_a, cos_a) = a.sin_cos();
    let phi0 = c.y.atan2(c.x);
    let half = (r / d).asin();
    let t_mid = c.z - model.pivot_z - d * cos_a / sin_a;
    Ok(RangeOfMotion {
        translation: Interval {
            lo: t_mid - r / sin_a,
            hi: t_mid + r / sin_a,
        },
        rotation: Interval {
            lo: phi0 - half,
            hi: phi0 + half,
        },
        insertion: Interval {
            lo: (d - r) / sin_a - model.tip_offset,
            hi: (d + r) / sin_a - model.tip_offset,
        },
        needle_exit_depth: model.needle_exit_depth() - model.tip_offset,
        clearance: d - r - model.end_effector.radius,
    })
}

/// The course notes' figures for the same end effector, gap and gland radius.
pub fn notes_figures(model: &RobotModel, gland_radius: f64, rectal_wall_gap: f64) -> NotesFigures {
    let r_ee = model.end_effector.radius;
    let r = gland_radius;
    NotesFigures {
        translation_span: 2.0 * r,
        rotation_span: 2.0 * (r / (r_ee + rectal_wall_gap + r)).atan(),
        insertion_depth: (r_ee + rectal_wall_gap + 2.0 * r) / model.needle_angle.sin(),
    }
}

/// The URDF limits of `id` as an interval, SI.
pub fn urdf_interval(model: &RobotModel, id: JointId) -> Interval {
    let l = model.joint(id).limits;
    Interval {
        lo: l.lower,
        hi: l.upper,
    }
}
