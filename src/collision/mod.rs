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
//! configurations (`tests/collision.rs`), and the reach analysis uses the
//! closed form for speed.

pub mod exact;

use crate::geometry::Gland;
use crate::kinematics::{IkSolution, JointValues, Kinematics, LimitViolation};
use crate::model::{JointId, RobotModel};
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

/// A constraint that can stop a target (docs/model.md S8).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Constraint {
    /// The translation joint's limits.
    Translation,
    /// The rotation joint's limits.
    Rotation,
    /// The insertion joint's limits.
    Insertion,
    /// The tip would still be inside the end effector.
    NeedleInsideEndEffector,
    /// The end effector would come closer to the gland than the rectal wall gap.
    Clearance,
}

impl Constraint {
    /// All of them, in report order.
    pub const ALL: [Constraint; 5] = [
        Constraint::Translation,
        Constraint::Rotation,
        Constraint::Insertion,
        Constraint::NeedleInsideEndEffector,
        Constraint::Clearance,
    ];

    /// The name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Constraint::Translation => "translation",
            Constraint::Rotation => "rotation",
            Constraint::Insertion => "insertion",
            Constraint::NeedleInsideEndEffector => "needle_inside_end_effector",
            Constraint::Clearance => "clearance",
        }
    }

    /// The limit constraint of a joint.
    pub fn of_joint(id: JointId) -> Self {
        match id {
            JointId::Translation => Constraint::Translation,
            JointId::Rotation => Constraint::Rotation,
            JointId::Insertion => Constraint::Insertion,
        }
    }

    fn bit(self) -> u8 {
        1 << (self as u8)
    }
}

impl std::fmt::Display for Constraint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A set of constraints, as bits: no allocation on the hot path.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default, Hash)]
pub struct Constraints(u8);

impl Constraints {
    /// Whether no constraint is violated.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// Whether `c` is in the set.
    pub fn contains(self, c: Constraint) -> bool {
        self.0 & c.bit() != 0
    }
    /// Adds `c`.
    pub fn insert(&mut self, c: Constraint) {
        self.0 |= c.bit();
    }
    /// The members, in report order.
    pub fn iter(self) -> impl Iterator<Item = Constraint> {
        Constraint::ALL
            .into_iter()
            .filter(move |c| self.contains(*c))
    }
    /// How many.
    pub fn len(self) -> usize {
        self.0.count_ones() as usize
    }
}

/// Why a target is refused, with the numbers that decide it (SI).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reason {
    /// A joint value outside its URDF limits.
    Limit(LimitViolation),
    /// The tip would stop inside the end effector.
    NeedleInsideEndEffector {
        /// The insertion asked for, metres.
        insertion: f64,
        /// The insertion at which the tip leaves the end effector, metres.
        emerges_at: f64,
    },
    /// The end effector would pass closer to the gland than the gap.
    Clearance {
        /// The least clearance along the motion, metres (negative: inside the gland).
        clearance: f64,
        /// The rectal wall gap it must keep, metres.
        gap: f64,
        /// The translation at which the least clearance occurs, metres.
        translation: f64,
    },
}

impl Reason {
    /// The constraint it violates.
    pub fn constraint(&self) -> Constraint {
        match self {
            Reason::Limit(v) => Constraint::of_joint(v.joint),
            Reason::NeedleInsideEndEffector { .. } => Constraint::NeedleInsideEndEffector,
            Reason::Clearance { .. } => Constraint::Clearance,
        }
    }

    /// The value asked for, the bound it breaks and how far, in the user unit
    /// (mm or deg), with that unit.
    pub fn user_numbers(&self) -> (f64, f64, f64, &'static str) {
        use crate::geometry::mm;
        match *self {
            Reason::Limit(v) => (
                v.joint.to_user(v.value),
                v.joint.to_user(v.limit),
                v.joint.to_user(v.excess()),
                v.joint.user_unit(),
            ),
            Reason::NeedleInsideEndEffector {
                insertion,
                emerges_at,
            } => (
                mm(insertion),
                mm(emerges_at),
                mm(emerges_at - insertion),
                "mm",
            ),
            Reason::Clearance { clearance, gap, .. } => {
                (mm(clearance), mm(gap), mm(gap - clearance), "mm")
            }
        }
    }
}

impl std::fmt::Display for Reason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use crate::geometry::mm;
        match *self {
            Reason::Limit(v) => v.fmt(f),
            Reason::NeedleInsideEndEffector {
                insertion,
                emerges_at,
            } => write!(
                f,
                "needle: at insertion {:.3} mm the tip is still inside the end effector, which it leaves at {:.3} mm",
                mm(insertion),
                mm(emerges_at)
            ),
            Reason::Clearance {
                clearance,
                gap,
                translation,
            } => write!(
                f,
                "clearance: the end effector comes within {:.3} mm of the gland (at translation {:.3} mm), less than the {:.3} mm rectal wall gap",
                mm(clearance),
                mm(translation),
                mm(gap)
            ),
        }
    }
}

/// A target or setpoint checked against the limits and every collision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Assessment {
    /// The setpoint and its limit check.
    pub solution: IkSolution,
    /// The checks at the setpoint.
    pub collisions: Collisions,
    /// The least clearance along the motion that brings the guide there.
    pub swept: SweptClearance,
    /// The rectal wall gap it was held to, metres.
    pub gap: f64,
    reasons: [Option<Reason>; 5],
}

impl Assessment {
    /// Whether nothing stops it.
    pub fn ok(&self) -> bool {
        self.reasons.iter().all(Option::is_none)
    }

    /// Every reason it is refused, in report order.
    pub fn reasons(&self) -> impl Iterator<Item = &Reason> {
        self.reasons.iter().flatten()
    }

    /// The constraints it violates.
    pub fn constraints(&self) -> Constraints {
        let mut c = Constraints::default();
        for r in self.reasons() {
            c.insert(r.constraint());
        }
        c
    }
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

    /// Checks the setpoint `solution` reached from configuration `from`:
    /// limits, the tip inside the end effector, and the clearance over the
    /// motion (retract, move the guide, insert). Uses Parry.
    pub fn assess(&self, from: &JointValues, solution: &IkSolution) -> Assessment {
        let q = &solution.joints;
        let collisions = self.check(q);
        let swept = self.swept_clearance(from.translation, q.translation);
        let mut reasons = [None; 5];
        for (slot, v) in reasons.iter_mut().zip(solution.limits.violations()) {
            *slot = Some(Reason::Limit(*v));
        }
        // Limit violations fill slots in chain order; the collision reasons go after them.
        let mut next = solution.limits.violations().count();
        if collisions.needle_end_effector.tip_inside {
            reasons[next] = Some(Reason::NeedleInsideEndEffector {
                insertion: q.insertion,
                emerges_at: collisions.needle_end_effector.exit_depth - self.tip_offset,
            });
            next += 1;
        }
        if swept.min < self.gap - CLEARANCE_TOLERANCE {
            reasons[next] = Some(Reason::Clearance {
                clearance: swept.min,
                gap: self.gap,
                translation: swept.at_translation,
            });
        }
        Assessment {
            solution: *solution,
            collisions,
            swept,
            gap: self.gap,
            reasons,
        }
    }

    /// The IK of tip target `p` (robot frame, metres) assessed from `from`.
    pub fn assess_target(&self, from: &JointValues, p: &Point3<f64>) -> Assessment {
        self.assess(from, &self.kin.ik(p))
    }

    /// The constraints that stop tip target `p` when the guide comes from
    /// translation `from_translation`, in closed form with no allocation.
    /// Agrees with [`Scene::assess_target`].
    #[inline]
    pub fn classify(&self, from_translation: f64, p: &Point3<f64>) -> Constraints {
        let sol = self.kin.ik(p);
        let mut out = self.geometric_constraints(from_translation, p, &sol.joints);
        for v in sol.limits.violations() {
            out.insert(Constraint::of_joint(v.joint));
        }
        out
    }

    /// The constraints on tip target `p` that do not depend on the joint
    /// limits (the tip inside the end effector, the clearance along the
    /// motion from `from_translation`), given its IK `q`: the reach analysis's
    /// inner loop, which applies limits of its own.
    #[inline]
    pub fn geometric_constraints(
        &self,
        from_translation: f64,
        p: &Point3<f64>,
        q: &JointValues,
    ) -> Constraints {
        let mut out = Constraints::default();
        // The tip is on the needle line, so it is inside the cylinder exactly
        // when the point is.
        if self.end_effector_at(q.translation).contains(p) {
            out.insert(Constraint::NeedleInsideEndEffector);
        }
        let at = exact::nearest_shift(
            &self.end_effector,
            self.gland.centre.z,
            from_translation,
            q.translation,
        );
        let clearance = self
            .end_effector_at(at)
            .sphere_distance(&self.gland.centre, self.gland.radius);
        if clearance < self.gap - CLEARANCE_TOLERANCE {
            out.insert(Constraint::Clearance);
        }
        out
    }

    /// Where the guide rests before its first motion: the URDF zero of every
    /// joint, where the physics world starts.
    pub fn rest(&self) -> JointValues {
        JointValues::default()
    }
}
