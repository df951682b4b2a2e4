//! The error of one insertion, as the clinic measures it.
//!
//! Clinical series measure the error on the confirmation image, against the
//! needle's line and against the target where the gland has carried it
//! (Xu et al., MICCAI 2010, the NCI transrectal robot, 82 biopsies in 21
//! patients):
//!
//! - *target displacement*: from the planned target to where it is at the
//!   insertion;
//! - *needle placement error*: from the planned target to the needle's line;
//! - *biopsy error*: from the moved target to the needle's line.
//!
//! Beside them the twin keeps the 3D error (tip to moved target), the depth
//! error along the needle and the displacement split into its parts along
//! and across the needle. `run`, `simulate`, `serve --true-tip` and
//! `validate` all measure an insertion through [`land`] and
//! [`ClinicalError::of`], so one target gives one answer whichever door it
//! came in by.

use crate::calibration::{deflected_tip, deflection_rotation};
use crate::frames::Transform;
use crate::sim::{SimWorld, TargetRun};
use nalgebra::{Isometry3, Point3, Vector3};

/// The needle as the physics left it at the measurement, robot frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeedleAt {
    /// The tip, metres.
    pub tip: Point3<f64>,
    /// The needle's direction at the tip, unit.
    pub direction: Vector3<f64>,
    /// The translation stage's position, metres (the pivot rides on it).
    pub translation: f64,
    /// The gland's displacement from rest (identity without tissue).
    pub gland_motion: Isometry3<f64>,
}

impl From<&TargetRun> for NeedleAt {
    fn from(run: &TargetRun) -> Self {
        Self {
            tip: run.tip,
            direction: run.tip_direction,
            translation: run.achieved.translation,
            gland_motion: run.gland_motion,
        }
    }
}

impl NeedleAt {
    /// The needle in `world` now (what `serve` measures at a move's end).
    pub fn of_world(world: &SimWorld) -> Self {
        Self {
            tip: world.tip(),
            direction: world.tip_direction(),
            translation: world.joint_positions().translation,
            gland_motion: world.gland_motion(),
        }
    }
}

/// Where one insertion put the needle, and where its target is then.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Landing {
    /// The tip where it ends up (the physics' tip turned by the deflection
    /// at the pivot), robot frame, metres.
    pub tip_robot: Point3<f64>,
    /// The same in MRI (true registration), metres.
    pub tip_mri: Point3<f64>,
    /// The needle's direction at the tip, MRI, unit.
    pub direction_mri: Vector3<f64>,
    /// The target where the gland has carried it at the measurement, MRI,
    /// metres (where the scanner saw it, without tissue).
    pub target_now_mri: Point3<f64>,
}

/// Where the needle `at` landed, seen through the true registration `truth`,
/// for a target truly at `target_mri` (`target_robot` in the robot frame):
/// the tip turned by `pivot_bend` (angle and azimuth, radians) about the
/// pivot `pivot_z` above the translation stage, and the target carried by
/// the gland's motion (none without tissue, where that motion is the
/// identity).
pub fn land(
    at: &NeedleAt,
    pivot_z: f64,
    pivot_bend: Option<(f64, f64)>,
    truth: &Transform,
    (target_mri, target_robot): (&Point3<f64>, &Point3<f64>),
) -> Landing {
    let pivot = Point3::new(0.0, 0.0, at.translation + pivot_z);
    let (tip, direction) = match pivot_bend {
        Some((theta, azimuth)) => (
            deflected_tip(&pivot, &at.tip, theta, azimuth, &Vector3::z()),
            deflection_rotation(&pivot, &at.tip, theta, azimuth, &Vector3::z()) * at.direction,
        ),
        None => (at.tip, at.direction),
    };
    let target_now_mri = if at.gland_motion == Isometry3::identity() {
        *target_mri
    } else {
        truth.apply(&(at.gland_motion * target_robot))
    };
    Landing {
        tip_robot: tip,
        tip_mri: truth.apply(&tip),
        direction_mri: (truth.iso.rotation * direction).normalize(),
        target_now_mri,
    }
}

/// One insertion's errors as the clinic reports them, metres.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ClinicalError {
    /// The tip to the moved target, in 3D.
    pub total: f64,
    /// Needle placement error: the planned target to the needle's line.
    pub placement: f64,
    /// Biopsy error: the moved target to the needle's line.
    pub biopsy: f64,
    /// Target displacement: the planned target to the moved one.
    pub displacement: f64,
    /// The tip beyond the moved target along the needle (negative: short of it).
    pub depth: f64,
    /// The displacement's part along the needle, signed (positive: the
    /// target moved on, away from the needle's entry).
    pub displacement_along: f64,
    /// The size of the displacement's part across the needle.
    pub displacement_across: f64,
}

impl ClinicalError {
    /// The errors of `landing` for a target planned at `planned` (MRI, m).
    pub fn of(landing: &Landing, planned: &Point3<f64>) -> Self {
        let (tip, d) = (&landing.tip_mri, &landing.direction_mri);
        let moved = &landing.target_now_mri;
        let (along, across) = split(&(moved - planned), d);
        Self {
            total: (tip - moved).norm(),
            placement: from_line(planned, tip, d),
            biopsy: from_line(moved, tip, d),
            displacement: (moved - planned).norm(),
            depth: (tip - moved).dot(d),
            displacement_along: along,
            displacement_across: across.norm(),
        }
    }
}

/// The distance from `p` to the line through `on` along the unit `d`.
pub fn from_line(p: &Point3<f64>, on: &Point3<f64>, d: &Vector3<f64>) -> f64 {
    split(&(p - on), d).1.norm()
}

/// `v` as its signed length along the unit `d` and its part across `d`:
/// `v = along * d + across`.
pub fn split(v: &Vector3<f64>, d: &Vector3<f64>) -> (f64, Vector3<f64>) {
    let along = v.dot(d);
    (along, v - d * along)
}

/// One insertion's errors as the clinic measures them, in the user's unit
/// (mm): a [`ClinicalError`] as the reports and `serve` give it.
#[derive(Clone, Copy, Debug, serde::Serialize, PartialEq)]
pub struct ClinicalUser {
    /// The tip to the moved target, in 3D.
    pub total_mm: f64,
    /// Needle placement error: the planned target to the needle's line.
    pub placement_mm: f64,
    /// Biopsy error: the moved target to the needle's line.
    pub biopsy_mm: f64,
    /// Target displacement: the planned target to the moved one.
    pub displacement_mm: f64,
    /// The tip beyond the moved target along the needle (negative: short).
    pub depth_mm: f64,
    /// The displacement along the needle, signed.
    pub displacement_along_mm: f64,
    /// The displacement across the needle.
    pub displacement_across_mm: f64,
}

impl From<&ClinicalError> for ClinicalUser {
    fn from(c: &ClinicalError) -> Self {
        Self {
            total_mm: crate::geometry::mm(c.total),
            placement_mm: crate::geometry::mm(c.placement),
            biopsy_mm: crate::geometry::mm(c.biopsy),
            displacement_mm: crate::geometry::mm(c.displacement),
            depth_mm: crate::geometry::mm(c.depth),
            displacement_along_mm: crate::geometry::mm(c.displacement_along),
            displacement_across_mm: crate::geometry::mm(c.displacement_across),
        }
    }
}

impl ClinicalUser {
    /// The line a terminal shows: the 3D error, then the clinic's.
    pub fn line(&self) -> String {
        format!(
            "{:.3} mm from the moved target (biopsy {:.3}, placement {:.3}, depth {:+.3}; target moved {:.3})",
            self.total_mm, self.biopsy_mm, self.placement_mm, self.depth_mm, self.displacement_mm
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MM: f64 = 1e-3;

    /// A landing by hand: the tip at `tip_mm` on a needle along `d`, the
    /// target moved to `moved_mm`.
    fn landing(tip_mm: [f64; 3], d: Vector3<f64>, moved_mm: [f64; 3]) -> Landing {
        let p = |v: [f64; 3]| Point3::new(v[0], v[1], v[2]) * MM;
        Landing {
            tip_robot: p(tip_mm),
            tip_mri: p(tip_mm),
            direction_mri: d.normalize(),
            target_now_mri: p(moved_mm),
        }
    }

    /// A tip 1 mm beside the needle's line through the target: 1 mm of
    /// placement error, none in depth.
    #[test]
    fn a_tip_beside_the_line() {
        let planned = Point3::new(10.0, 20.0, 30.0) * MM;
        let l = landing([11.0, 20.0, 30.0], Vector3::z(), [10.0, 20.0, 30.0]);
        let e = ClinicalError::of(&l, &planned);
        assert!((e.placement - 1.0 * MM).abs() < 1e-12, "{e:?}");
        assert!((e.biopsy - 1.0 * MM).abs() < 1e-12);
        assert!(e.depth.abs() < 1e-12);
        assert!((e.total - 1.0 * MM).abs() < 1e-12);
        assert_eq!(e.displacement, 0.0);
    }

    /// A tip on the line but 5 mm deep, on a needle at 45 degrees: no
    /// placement error, 5 mm of depth error, 5 mm in 3D.
    #[test]
    fn a_tip_on_the_line_too_deep() {
        let d = Vector3::new(0.0, 1.0, 1.0).normalize();
        let planned = Point3::new(50.0, 0.0, 64.0) * MM;
        let tip = planned + d * 5.0 * MM;
        let l = landing((tip.coords / MM).into(), d, [50.0, 0.0, 64.0]);
        let e = ClinicalError::of(&l, &planned);
        assert!(e.placement < 1e-12, "{e:?}");
        assert!((e.depth - 5.0 * MM).abs() < 1e-12);
        assert!((e.total - 5.0 * MM).abs() < 1e-12);
        // Short of the target: negative.
        let l = landing(
            ((planned - d * 2.0 * MM).coords / MM).into(),
            d,
            [50.0, 0.0, 64.0],
        );
        assert!((ClinicalError::of(&l, &planned).depth + 2.0 * MM).abs() < 1e-12);
    }

    /// A target carried 3 mm across and 4 mm along the needle: 5 mm of
    /// displacement, split 4 along and 3 across; the needle placed on the
    /// planned target misses the moved one by its 3 mm across (the biopsy
    /// error), and not by the 4 along.
    #[test]
    fn displacement_splits_along_and_across() {
        let planned = Point3::origin();
        let l = landing([0.0, 0.0, 0.0], Vector3::z(), [3.0, 0.0, 4.0]);
        let e = ClinicalError::of(&l, &planned);
        assert!((e.displacement - 5.0 * MM).abs() < 1e-12, "{e:?}");
        assert!((e.displacement_along - 4.0 * MM).abs() < 1e-12);
        assert!((e.displacement_across - 3.0 * MM).abs() < 1e-12);
        assert!(e.placement < 1e-12);
        assert!((e.biopsy - 3.0 * MM).abs() < 1e-12);
        assert!((e.depth + 4.0 * MM).abs() < 1e-12);
        // The parts add up as vectors, whatever the direction.
        let d = Vector3::new(0.3, -0.5, 0.8).normalize();
        let v = Vector3::new(1.7, 2.2, -0.9) * MM;
        let (along, across) = split(&v, &d);
        assert!((d * along + across - v).norm() < 1e-12 * MM);
        assert!(across.dot(&d).abs() < 1e-15);
        // A pure push along the needle has nothing across.
        let (along, across) = split(&(d * 3.0 * MM), &d);
        assert!((along - 3.0 * MM).abs() < 1e-15 && across.norm() < 1e-15);
    }
}
