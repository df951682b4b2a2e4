//! The planner's verdict on a target: which constraints stop it (a joint
//! limit, the tip inside the end effector, the clearance along the motion),
//! each with its reason in numbers, from the Parry checks of [`Scene`].

use super::{CLEARANCE_TOLERANCE, Collisions, Scene, SweptClearance, exact};
use crate::kinematics::{IkSolution, JointValues, LimitViolation};
use crate::model::JointId;
use nalgebra::Point3;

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
    /// The set as bits, `1 << k` for `Constraint::ALL[k]`.
    pub fn bits(self) -> u8 {
        self.0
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
    /// Each constraint's slack in [`Constraint::ALL`] order, metres:
    /// positive while it holds, minus its excess when it is broken.
    margins: [f64; 5],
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

    /// How far the verdict is from flipping, metres: the smallest slack of
    /// any constraint. For a target nothing stops it is the slack of the
    /// tightest one (>= 0); for a refused target it is minus the excess of
    /// its worst violation (every violation must go for it to pass). The
    /// joints' slacks are their own (mm of stroke); the rotation's is the
    /// arc it sweeps at the tip's distance from the axis; the needle's is
    /// the insertion past where the tip leaves the end effector; the
    /// clearance's is the least clearance along the motion less the gap.
    pub fn margin(&self) -> f64 {
        self.margins.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// The constraint whose slack is [`Assessment::margin`], and each
    /// constraint's slack, metres, in [`Constraint::ALL`] order.
    pub fn margins(&self) -> (Constraint, [f64; 5]) {
        let k = (0..5)
            .min_by(|a, b| self.margins[*a].total_cmp(&self.margins[*b]))
            .unwrap_or(0);
        (Constraint::ALL[k], self.margins)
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

impl Scene {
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
        let emerges_at = collisions.needle_end_effector.exit_depth - self.tip_offset;
        let margins = self.margins(q, emerges_at, swept.min);
        Assessment {
            solution: *solution,
            collisions,
            swept,
            gap: self.gap,
            reasons,
            margins,
        }
    }

    /// Each constraint's slack at joints `q` (see [`Assessment::margin`]),
    /// in [`Constraint::ALL`] order, metres.
    fn margins(&self, q: &JointValues, emerges_at: f64, clearance: f64) -> [f64; 5] {
        let slack = |v: f64, (lo, hi): (f64, f64)| (v - lo).min(hi - v);
        let tip = self.kin.fk(q);
        let lever = tip.x.hypot(tip.y);
        [
            slack(q.translation, self.limits[0]),
            slack(q.rotation, self.limits[1]) * lever,
            slack(q.insertion, self.limits[2]),
            q.insertion - emerges_at,
            clearance - self.gap,
        ]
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
        self.classify_solved(from_translation, p, &self.kin.ik(p))
    }

    /// [`Scene::classify`] of `p` whose IK `sol` is already solved.
    #[inline]
    pub fn classify_solved(
        &self,
        from_translation: f64,
        p: &Point3<f64>,
        sol: &crate::kinematics::IkSolution,
    ) -> Constraints {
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
