//! The twin's safety checks (docs/model.md S2, S8) on Parry shapes built from the
//! model and the scenario: the gland ball, the end-effector cylinder and the
//! needle as a capsule of the URDF's diameter, all in the robot frame.
//!
//! - needle versus gland: where the needle axis enters and leaves the gland,
//!   whether the tip is inside, how much needle is inside;
//! - needle versus end effector: where the needle leaves the cylinder, hence
//!   the exposed length; a tip still inside the end effector is refused;
//! - end effector versus gland: the clearance, which must stay at or above
//!   the rectal wall gap over the whole motion, not only at its end.
//!
//! Parry here is `parry3d-f64`, the same Parry release as the physics' but in
//! double precision: the analytic side of the twin is f64 (docs/model.md, conventions),
//! and f32 would round a point 64 mm from the origin to 0.000008 mm.
//! [`exact`] holds the same geometry in closed form; the two agree on random
//! configurations (`tests/it/collision.rs`), and the reach analysis uses the
//! closed form for speed.

mod assess;
pub mod exact;

pub use assess::{Assessment, Constraint, Constraints, Reason};

use crate::geometry::Gland;
use crate::kinematics::{JointValues, Kinematics};
use crate::model::RobotModel;
use exact::AxisCylinder;
use nalgebra::{Point3, Vector3};
use parry3d_f64::math::{Pose, Rot3, Vector as PVec};
use parry3d_f64::query::{self, PointQuery, Ray, RayCast};
use parry3d_f64::shape::{Ball, Capsule, Cylinder};

/// Clearances within this of the rectal wall gap pass, metres (1 nm): the
/// default gland sits exactly on the gap, and rounding must not decide it.
pub const CLEARANCE_TOLERANCE: f64 = 1e-9;

/// Parry's `contact` reports pairs up to this far apart, metres: far beyond
/// any robot-gland distance, so the signed distance always comes back.
const CONTACT_RANGE: f64 = 10.0;

/// The needle of one configuration: the part ahead of the pivot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeedleLine {
    /// The pivot, robot frame, metres.
    pub pivot: Point3<f64>,
    /// Unit direction of the needle, robot frame.
    pub direction: Vector3<f64>,
    /// Distance of the tip ahead of the pivot, metres.
    pub reach: f64,
}

impl NeedleLine {
    /// The tip, robot frame, metres.
    pub fn tip(&self) -> Point3<f64> {
        self.point_at(self.reach)
    }

    /// The point `s` metres along the needle from the pivot.
    pub fn point_at(&self, s: f64) -> Point3<f64> {
        self.pivot + self.direction * s
    }
}

/// The needle against the gland.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeedleGland {
    /// Where the needle axis enters the gland between pivot and tip, robot frame, metres.
    pub entry: Option<Point3<f64>>,
    /// Where the axis leaves it again, when the tip is beyond the gland.
    pub exit: Option<Point3<f64>>,
    /// Whether the tip is inside or on the gland.
    pub tip_inside: bool,
    /// Length of needle axis inside the gland, metres.
    pub length_inside: f64,
    /// Signed distance from the needle surface (capsule of the URDF diameter)
    /// to the gland, metres: negative when the needle is in it.
    pub surface_distance: f64,
}

/// The needle against the end effector it runs through.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeedleEndEffector {
    /// Where the needle axis leaves the end-effector cylinder, robot frame, metres.
    pub wall_exit: Point3<f64>,
    /// Length of needle ahead of the pivot at that point, metres.
    pub exit_depth: f64,
    /// Needle outside the end effector, from the wall to the tip, metres.
    pub exposed_length: f64,
    /// Whether the tip is still inside the end effector.
    pub tip_inside: bool,
}

/// Every check of one configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Collisions {
    /// The needle of the configuration.
    pub needle: NeedleLine,
    /// Needle versus gland.
    pub needle_gland: NeedleGland,
    /// Needle versus end effector.
    pub needle_end_effector: NeedleEndEffector,
    /// Signed distance from the end effector to the gland, metres.
    pub clearance: f64,
}

/// The least clearance over a translation sweep, and where it occurs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweptClearance {
    /// Signed distance, metres.
    pub min: f64,
    /// The translation at which it occurs, metres.
    pub at_translation: f64,
}

/// The robot and the gland as collision shapes, built once and queried per configuration.
#[derive(Clone, Debug)]
pub struct Scene {
    kin: Kinematics,
    gland: Gland,
    gap: f64,
    sin_a: f64,
    cos_a: f64,
    pivot_z: f64,
    tip_offset: f64,
    /// The end effector at translation 0, robot frame.
    end_effector: AxisCylinder,
    needle_radius: f64,
    ball: Ball,
    cylinder: Cylinder,
    /// The joints' position limits (translation, rotation, insertion), for
    /// the verdicts' margins.
    limits: [(f64, f64); 3],
}

fn pvec(p: &Point3<f64>) -> PVec {
    PVec::new(p.x, p.y, p.z)
}

fn pdir(v: &Vector3<f64>) -> PVec {
    PVec::new(v.x, v.y, v.z)
}

impl Scene {
    /// The shapes of `model` and `gland` (robot frame), with the rectal wall `gap` (metres).
    pub fn new(model: &RobotModel, gland: Gland, gap: f64) -> Self {
        let ee = model.end_effector;
        // The end-effector frame sits on the robot axis below the pivot by the insertion origin.
        let ee_z = model.pivot_z - model.insertion.origin.translation.z;
        Self {
            kin: Kinematics::new(model),
            gland,
            gap,
            sin_a: model.needle_angle.sin(),
            cos_a: model.needle_angle.cos(),
            pivot_z: model.pivot_z,
            tip_offset: model.tip_offset,
            end_effector: AxisCylinder {
                radius: ee.radius,
                z_lo: ee_z + ee.z_min(),
                z_hi: ee_z + ee.z_max(),
            },
            needle_radius: model.needle.radius,
            ball: Ball::new(gland.radius),
            cylinder: Cylinder::new(0.5 * ee.length, ee.radius),
            limits: [&model.translation, &model.rotation, &model.insertion]
                .map(|j| (j.limits.lower, j.limits.upper)),
        }
    }

    /// The gland, robot frame.
    pub fn gland(&self) -> &Gland {
        &self.gland
    }

    /// The rectal wall gap, metres.
    pub fn gap(&self) -> f64 {
        self.gap
    }

    /// The kinematics the checks use.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// The end-effector cylinder at `translation`, robot frame.
    pub fn end_effector_at(&self, translation: f64) -> AxisCylinder {
        self.end_effector.shifted(translation)
    }

    /// The needle at `q`.
    pub fn needle(&self, q: &JointValues) -> NeedleLine {
        let (s, c) = q.rotation.sin_cos();
        NeedleLine {
            pivot: Point3::new(0.0, 0.0, q.translation + self.pivot_z),
            direction: Vector3::new(self.sin_a * c, self.sin_a * s, self.cos_a),
            reach: q.insertion + self.tip_offset,
        }
    }

    fn gland_pose(&self) -> Pose {
        Pose::translation(
            self.gland.centre.x,
            self.gland.centre.y,
            self.gland.centre.z,
        )
    }

    /// Parry's cylinder is along its y axis: turn it onto the robot z axis.
    fn cylinder_pose(&self, translation: f64) -> Pose {
        let c = self.end_effector_at(translation);
        Pose::from_parts(
            PVec::new(0.0, 0.0, 0.5 * (c.z_lo + c.z_hi)),
            Rot3::from_rotation_x(std::f64::consts::FRAC_PI_2),
        )
    }

    /// Needle versus gland at `q` (Parry ray casts and a capsule contact).
    pub fn needle_vs_gland(&self, q: &JointValues) -> NeedleGland {
        let line = self.needle(q);
        let pose = self.gland_pose();
        let reach = line.reach.max(0.0);
        let ray = Ray::new(pvec(&line.pivot), pdir(&line.direction));
        let entry_s = self.ball.cast_ray(&pose, &ray, reach, true);
        // The exit is the entry of the same line cast back from beyond the ball
        // (a hollow cast from the entry itself would start on the surface).
        let exit_s = entry_s.and_then(|s_in| {
            let far = s_in + 2.0 * self.gland.radius + 1.0;
            let back = Ray::new(pvec(&line.point_at(far)), -ray.dir);
            self.ball
                .cast_ray(&pose, &back, f64::MAX, true)
                .map(|s| far - s)
        });
        let tip_inside = self.ball.contains_point(&pose, pvec(&line.tip()));
        let length_inside = match (entry_s, exit_s) {
            (Some(s_in), Some(s_out)) => reach.min(s_out) - s_in,
            _ => 0.0,
        };
        let capsule = Capsule::new(
            pvec(&line.pivot),
            pvec(&line.point_at(reach)),
            self.needle_radius,
        );
        NeedleGland {
            entry: entry_s.map(|s| line.point_at(s)),
            exit: exit_s.filter(|s| *s < reach).map(|s| line.point_at(s)),
            tip_inside,
            length_inside,
            surface_distance: self.signed_distance(&Pose::IDENTITY, &capsule, &pose, &self.ball),
        }
    }

    /// Needle versus end effector at `q` (a Parry ray cast from inside the cylinder).
    pub fn needle_vs_end_effector(&self, q: &JointValues) -> NeedleEndEffector {
        let line = self.needle(q);
        let pose = self.cylinder_pose(q.translation);
        let ray = Ray::new(pvec(&line.pivot), pdir(&line.direction));
        let exit_depth = self
            .cylinder
            .cast_ray(&pose, &ray, f64::MAX, false)
            .unwrap_or(0.0);
        let tip_inside = self.cylinder.contains_point(&pose, pvec(&line.tip()));
        NeedleEndEffector {
            wall_exit: line.point_at(exit_depth),
            exit_depth,
            exposed_length: (line.reach - exit_depth).max(0.0),
            tip_inside,
        }
    }

    /// Signed distance from the end effector at `translation` to the gland (Parry), metres.
    pub fn clearance(&self, translation: f64) -> f64 {
        self.signed_distance(
            &self.cylinder_pose(translation),
            &self.cylinder,
            &self.gland_pose(),
            &self.ball,
        )
    }

    /// The least clearance while the translation moves from `from` to `to`.
    /// Only translation moves the end effector relative to the gland (it is
    /// axisymmetric, and the needle is retracted while the guide moves), and
    /// the distance grows with the z gap alone, so the least clearance is at
    /// the translation with the least z gap; Parry measures it there.
    pub fn swept_clearance(&self, from: f64, to: f64) -> SweptClearance {
        let at = exact::nearest_shift(&self.end_effector, self.gland.centre.z, from, to);
        SweptClearance {
            min: self.clearance(at),
            at_translation: at,
        }
    }

    fn signed_distance(
        &self,
        pos1: &Pose,
        g1: &dyn parry3d_f64::shape::Shape,
        pos2: &Pose,
        g2: &dyn parry3d_f64::shape::Shape,
    ) -> f64 {
        match query::contact(pos1, g1, pos2, g2, CONTACT_RANGE) {
            Ok(Some(c)) => c.dist,
            // Out of range or a pair Parry cannot handle: farther than anything here.
            _ => CONTACT_RANGE,
        }
    }

    /// Every check at `q`, by Parry.
    pub fn check(&self, q: &JointValues) -> Collisions {
        Collisions {
            needle: self.needle(q),
            needle_gland: self.needle_vs_gland(q),
            needle_end_effector: self.needle_vs_end_effector(q),
            clearance: self.clearance(q.translation),
        }
    }

    /// Every check at `q`, in closed form ([`exact`]).
    pub fn check_exact(&self, q: &JointValues) -> Collisions {
        let line = self.needle(q);
        let reach = line.reach.max(0.0);
        let g = &self.gland;
        let crossing = exact::ray_sphere(&line.pivot, &line.direction, &g.centre, g.radius)
            .filter(|(s_in, s_out)| *s_out >= 0.0 && *s_in <= reach)
            .map(|(s_in, s_out)| (s_in.max(0.0), s_out));
        let ee = self.end_effector_at(q.translation);
        let exit_depth = ee.exit_along(&line.pivot, &line.direction);
        let tip = line.point_at(reach);
        Collisions {
            needle: line,
            needle_gland: NeedleGland {
                entry: crossing.map(|(s_in, _)| line.point_at(s_in)),
                exit: crossing
                    .filter(|(_, s_out)| *s_out < reach)
                    .map(|(_, s_out)| line.point_at(s_out)),
                tip_inside: g.contains(&tip),
                length_inside: crossing.map_or(0.0, |(s_in, s_out)| reach.min(s_out) - s_in),
                surface_distance: exact::segment_sphere_distance(
                    &line.pivot,
                    &tip,
                    &g.centre,
                    g.radius,
                ) - self.needle_radius,
            },
            needle_end_effector: NeedleEndEffector {
                wall_exit: line.point_at(exit_depth),
                exit_depth,
                exposed_length: (line.reach - exit_depth).max(0.0),
                tip_inside: ee.contains(&line.tip()),
            },
            clearance: ee.sphere_distance(&g.centre, g.radius),
        }
    }
}
