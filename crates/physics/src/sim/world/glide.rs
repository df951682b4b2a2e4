//! Steps without the physics: where nothing can happen (the needle inside
//! the end effector, the tissue at rest, every robot collider clear of the
//! gland), the stiff motors would only follow their setpoints, so the joints
//! are put on them and the clock moves one step ([`SimWorld::glide`]), or
//! a withdrawal's glides in one ([`SimWorld::leap`]) once the tissue has let
//! go of the needle ([`SimWorld::release_tissue`]). Putting the links where
//! the joints say is `posing`'s; the look-ahead's geometry is `reach`'s.
//!
//! Rapier's narrow phase does not run in a glide. So that no contact is
//! missed, each robot collider's distance to the gland is kept, with a bound
//! on how far the collider moved since it was measured (its translation
//! plus its turn times its reach); a glide is refused before any collider
//! other than the needle can come within [`NEAR`] of the gland, and the
//! needle's entering or leaving the gland (a sensor, so exact: no
//! prediction distance) is found by Parry at the step's start, as Rapier
//! would find it, and reported once.

use super::{EventKind, SimWorld};
use crate::kinematics::JointValues;
use crate::model::JointId;
use rapier3d::geometry::ColliderHandle;
use rapier3d::math::Pose;
use rapier3d::parry::shape::Ball;
use reach::{amplitude, moved, turning_reach};

mod posing;
mod reach;

/// A robot collider this close to the gland beyond Rapier's prediction
/// distance (m) ends the glide: a millimetre, 25 steps of the carriage at
/// its full 20 mm/s in 2 ms steps, so the physics takes over steps before
/// any contact the narrow phase would report.
const NEAR: f32 = 1e-3;

/// A gland whose motion about its anchor stays this close to it (m; its
/// surface this close in turn) is at rest on it: a few f32 roundings of a
/// pose 0.1 m from the origin, about which Rapier's f32 state keeps the
/// suspension in a limit cycle (measured: 2e-9 m off, 5e-8 m/s, after
/// physics steps of an align beside the gland). A glide leaves the gland
/// where it is, so it errs by at most this much, 1e-4 mm.
const ON_ANCHOR: f64 = 1e-7;

/// How far the robot may move before the physics that takes over from a
/// glide has settled into its own motion: the carriage's travel (m) and the
/// end effector's turn (rad) in that time. A glide is refused while a
/// collider could come within Rapier's prediction distance and 1 mm of
/// the gland after that much motion, so that the physics reports its
/// contacts as if it had stepped throughout.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Ahead {
    /// Travel, m.
    pub linear: f32,
    /// Turn, rad.
    pub angular: f32,
}

/// What a glide keeps of one robot collider.
#[derive(Clone, Copy, Debug)]
pub(super) struct Watched {
    collider: ColliderHandle,
    /// The needle's (seen by the gland's sensor) or another link's (by its solid).
    needle: bool,
    /// The farthest point of the shape from its own origin, m.
    reach: f32,
    /// The farthest point of the shape from the rotation joint's axis, m:
    /// how far a turn of one radian could carry it. The robot's motion
    /// keeps it (the axis moves with the carriage, the links beyond it
    /// turn about it); the needle's, which the insertion moves across the
    /// axis, is its [`Watched::reach`] plus its origin's distance; 0 for a
    /// link the rotation does not turn.
    turn_reach: f32,
    /// Where the collider was when its distance was last measured.
    at: Pose,
    /// Where the gland's centre was then.
    ball_at: rapier3d::math::Vector,
    /// That distance to the gland's ball, m (0: touching or inside; 0 too
    /// before the first measurement).
    distance: f32,
    /// Whether Rapier sees the collider now (see [`SimWorld::watch_contacts`]).
    enabled: bool,
}

/// The robot's colliders as the glides watch them, and whether Rapier
/// last saw the needle in the gland's sensor.
#[derive(Clone, Debug, Default)]
pub(super) struct Watch {
    colliders: Vec<Watched>,
    /// None until measured.
    needle_in_gland: Option<bool>,
}

impl Watch {
    /// Keeps the needle's state as Rapier reports it in a physics step, and
    /// whether that event was already reported by a glide (then it is dropped).
    pub(super) fn heard(&mut self, kind: EventKind) -> bool {
        let now = match kind {
            EventKind::NeedleEntersGland => true,
            EventKind::NeedleLeavesGland => false,
            _ => return true,
        };
        let fresh = self.needle_in_gland != Some(now);
        self.needle_in_gland = Some(now);
        fresh
    }
}

impl Watched {
    /// Measures the collider `co`, at `pose`, against the gland's `ball` at
    /// `ball_at`, and keeps where both were: the distance, m.
    fn measure(
        &mut self,
        co: &rapier3d::geometry::Collider,
        pose: Pose,
        ball_at: &Pose,
        ball: &Ball,
    ) -> f32 {
        self.distance = rapier3d::parry::query::distance(&pose, co.shape(), ball_at, ball)
            .map_or(0.0, |d| d.distance);
        self.at = pose;
        self.ball_at = ball_at.translation;
        self.distance
    }

    /// Whether the collider could have come within `margin` of the gland
    /// since it was measured (its motion and the gland's bound the change).
    fn may_be_within(&self, pose: &Pose, ball_at: rapier3d::math::Vector, margin: f32) -> bool {
        let closer = moved(&self.at, pose, self.reach) + (ball_at - self.ball_at).length();
        closer >= self.distance - margin
    }
}

impl SimWorld {
    /// The robot's colliders, for [`SimWorld::glide`] to watch.
    pub(super) fn watch_colliders(&mut self) {
        let needle = self.needle;
        let axis = self.turning_axis();
        let turned = self.turned_bodies();
        self.watch.colliders = self
            .world
            .colliders
            .iter()
            .filter_map(|(handle, co)| {
                let parent = co.parent()?;
                let is_link = self.links.iter().any(|(_, h)| *h == parent);
                let sphere = co.shape().compute_local_bounding_sphere();
                let reach = sphere.center.length() + sphere.radius;
                let pose = self.collider_pose(co);
                let needle = parent == needle;
                is_link.then(|| Watched {
                    collider: handle,
                    needle,
                    reach,
                    turn_reach: if turned.contains(&parent) {
                        turning_reach(co, &pose, axis, reach, !needle)
                    } else {
                        0.0
                    },
                    at: pose,
                    ball_at: Default::default(),
                    distance: 0.0,
                    enabled: true,
                })
            })
            .collect();
    }

    /// The bodies the rotation joint turns: its link's and those below it.
    fn turned_bodies(&self) -> Vec<rapier3d::dynamics::RigidBodyHandle> {
        let j = self.joints[JointId::Rotation as usize];
        let Some((mb, link)) = self.world.multibody_joints.get(j.handle) else {
            return Vec::new();
        };
        // Parents come before their children.
        let mut below = vec![false; mb.num_links()];
        let mut turned = Vec::new();
        for (i, l) in mb.links().enumerate() {
            below[i] = i == link || l.parent_id().is_some_and(|p| below[p]);
            if below[i] {
                turned.push(l.rigid_body_handle());
            }
        }
        turned
    }

    /// The rotation joint's axis in the world now: a point on it and its
    /// direction (none if the joint turns about no principal axis).
    fn turning_axis(&self) -> Option<(rapier3d::math::Vector, rapier3d::math::Vector)> {
        use rapier3d::dynamics::JointAxis;
        use rapier3d::math::Vector;
        let j = self.joints[JointId::Rotation as usize];
        let (mb, link) = self.world.multibody_joints.get(j.handle)?;
        let l = mb.link(link)?;
        let frame =
            *self.world.bodies.get(l.rigid_body_handle())?.position() * l.joint().data.local_frame2;
        let along = match j.axis {
            JointAxis::AngX => Vector::X,
            JointAxis::AngY => Vector::Y,
            JointAxis::AngZ => Vector::Z,
            _ => return None,
        };
        Some((frame.translation, frame.rotation * along))
    }

    /// Whether the tissue is at rest: no layer holds the needle, nothing
    /// pushes the gland, and its motion on the suspension cannot carry it
    /// farther than 1e-7 m from its anchor (true without tissue). A
    /// glide leaves the gland where it is, which is right only then.
    pub fn tissue_at_rest(&self) -> bool {
        let Some(t) = self.tissue.as_ref() else {
            return true;
        };
        if t.released {
            return true;
        }
        let Some(rb) = self.world.bodies.get(t.gland) else {
            return true;
        };
        let free = crate::tissue::LayerKind::ALL
            .into_iter()
            .all(|k| !t.state.punctured(k));
        let gland = super::to_iso(rb.position());
        let off = (gland.translation.vector - t.anchor.translation.vector).norm();
        let turned = gland.rotation.angle_to(&t.anchor.rotation);
        let (omega, omega_turn) = t.model.suspension_frequencies(t.radius);
        let near = amplitude(off, rb.linvel().length() as f64, omega) <= ON_ANCHOR;
        let square = amplitude(turned, rb.angvel().length() as f64, omega_turn) * t.radius;
        free && near
            && square <= ON_ANCHOR
            && t.last.needle == 0.0
            && t.push.0 == nalgebra::Vector3::zeros()
            && t.push.1 == nalgebra::Vector3::zeros()
    }

    /// The needle's depth (m, from its pivot) at which its straight tip
    /// leaves the end effector's side wall into the tissue, in the pose now.
    pub fn end_effector_exit(&self) -> f64 {
        let line = self.needle_line();
        super::tissue::leaves_cylinder(&line.pivot, &line.n, self.ee_radius)
    }

    /// One step without the physics, when nothing can happen in it: the
    /// joints put on `position` (SI) moving at `velocity`, the motors aimed
    /// there, the clock one configured step on. Refused (false, nothing
    /// changed) when a robot collider could be near the gland, when the
    /// tissue is not at rest, or off the configured step; the caller steps
    /// the physics instead.
    pub fn glide(&mut self, position: &JointValues, velocity: &JointValues, ahead: Ahead) -> bool {
        if self.step_dt != self.config.dt || !self.tissue_at_rest() {
            return false;
        }
        let Some(entered) = self.watch_gland(ahead) else {
            return false;
        };
        self.step_events.clear();
        if let Some(kind) = entered {
            // Only an event reads it ([`SimWorld::step_start_tip`]).
            self.step_start_tip = self.tip();
            self.step_events.push(kind);
        }
        self.place_joints(position, velocity);
        // The motors themselves are aimed by the physics step that follows
        // ([`SimWorld::set_targets`] before every one); until then nothing
        // reads them.
        self.targets = (*position, *velocity);
        self.steps += 1;
        self.glided += 1;
        true
    }

    /// Takes the glides `first..=last` of a withdrawal in one, when only
    /// the needle moves and the tissue has let go of it: `at(j)` is where
    /// glide `j` puts the joints, and glide `first - 1` was taken (so the
    /// joints are on `at(first - 1)` and the needle's state in the gland is
    /// known). Each of those glides would only have put the joints on
    /// their setpoints, until the one whose start finds the needle out of
    /// (or into) the gland: the leap stops before it, and that glide is
    /// taken as any other, at the step it would have been. The needle's
    /// way along its own line crosses the gland's ball once, so the step is
    /// found by bisection. The last glide taken, or `first - 1` when none
    /// could be (the needle's state not yet known).
    pub fn leap(
        &mut self,
        first: u64,
        last: u64,
        at: &dyn Fn(u64) -> (JointValues, JointValues),
    ) -> u64 {
        let taken = first - 1;
        if last < first || !self.tissue.as_ref().is_none_or(|t| t.released) {
            return taken;
        }
        let Some(was) = self.watch.needle_in_gland else {
            return taken;
        };
        // Glide j finds the needle's state where glide j - 1 left it.
        let changed = |w: &mut Self, j: u64| {
            let (position, velocity) = at(j);
            w.place_joints(&position, &velocity);
            w.needle_inside() != Some(was)
        };
        let end = if changed(self, last - 1) {
            // The first pose with the state changed, between the one the
            // joints were on (unchanged) and at(last - 1).
            let (mut lo, mut hi) = (taken, last - 1);
            while hi - lo > 1 {
                let mid = lo + (hi - lo) / 2;
                if changed(self, mid) {
                    hi = mid
                } else {
                    lo = mid
                }
            }
            hi
        } else {
            last
        };
        let (position, velocity) = at(end);
        self.place_joints(&position, &velocity);
        self.targets = (position, velocity);
        self.step_events.clear();
        let n = end - taken;
        self.steps += n;
        self.glided += n;
        end
    }

    /// Whether the needle is inside the gland's sensor now (none without
    /// a gland), measured as a glide measures it, without keeping it.
    fn needle_inside(&self) -> Option<bool> {
        let gland = self.gland?;
        let ball_at = *self.world.bodies[gland.body].position();
        let ball = self.gland_ball();
        let w = self.watch.colliders.iter().find(|w| w.needle)?;
        let co = self.world.colliders.get(w.collider)?;
        let d =
            rapier3d::parry::query::distance(&self.collider_pose(co), co.shape(), &ball_at, &ball)
                .map_or(0.0, |d| d.distance);
        Some(d <= 0.0)
    }

    /// Measures what must be measured of the watched colliders at the
    /// step's start: none when one other than the needle could be within
    /// [`NEAR`] of the gland, or reach that `ahead`; else the needle's
    /// entering or leaving it, if it did since last seen.
    fn watch_gland(&mut self, ahead: Ahead) -> Option<Option<EventKind>> {
        let Some(gland) = self.gland else {
            return Some(None);
        };
        let ball_at = *self.world.bodies[gland.body].position();
        let ball = self.gland_ball();
        let prediction = self.world.integration_parameters.prediction_distance();
        let mut change = None;
        let mut watch = std::mem::take(&mut self.watch);
        // The needle's state is kept only if the glide goes ahead: refused,
        // the physics step reports the change itself.
        let mut needle_in_gland = watch.needle_in_gland;
        for w in &mut watch.colliders {
            let Some(co) = self.world.colliders.get(w.collider) else {
                continue;
            };
            let pose = self.collider_pose(co);
            let margin = if w.needle {
                0.0
            } else {
                prediction + NEAR + ahead.linear + ahead.angular * w.turn_reach
            };
            // A link that stayed beside a gland that stayed (a held joint's,
            // in an insertion or a withdrawal) is as far as it was measured.
            let stayed = !w.needle && pose == w.at && ball_at.translation == w.ball_at;
            if stayed && w.distance > margin {
                continue;
            }
            if !stayed && !w.may_be_within(&pose, ball_at.translation, margin) {
                continue;
            }
            let d = w.measure(co, pose, &ball_at, &ball);
            if !w.needle {
                if d <= margin {
                    self.watch = watch;
                    return None;
                }
                continue;
            }
            let inside = d <= 0.0;
            if needle_in_gland != Some(inside) {
                // First seen: Rapier reported no start, so neither does a glide.
                if needle_in_gland.is_some() {
                    change = Some(if inside {
                        EventKind::NeedleEntersGland
                    } else {
                        EventKind::NeedleLeavesGland
                    });
                }
                needle_in_gland = Some(inside);
            }
        }
        watch.needle_in_gland = needle_in_gland;
        self.watch = watch;
        Some(change)
    }

    /// Before a physics step under the event schedule: Rapier sees only the
    /// robot colliders that could be within [`NEAR`] of the gland (beyond
    /// its prediction distance); the others are disabled, which spares
    /// their bounding boxes and pairs (a cylinder's box is six support
    /// points, 11 % of a step). None is disabled while Rapier could report
    /// a contact of it, so the events are Rapier's, at the same steps.
    pub(super) fn watch_contacts(&mut self) {
        let Some(gland) = self.gland else {
            return;
        };
        let ball_at = *self.world.bodies[gland.body].position();
        let ball = self.gland_ball();
        let margin = self.world.integration_parameters.prediction_distance() + NEAR;
        let mut watch = std::mem::take(&mut self.watch);
        for w in &mut watch.colliders {
            let Some(co) = self.world.colliders.get(w.collider) else {
                continue;
            };
            let pose = self.collider_pose(co);
            if w.may_be_within(&pose, ball_at.translation, margin) {
                w.measure(co, pose, &ball_at, &ball);
            }
            let near = w.distance <= margin;
            if near != w.enabled {
                w.enabled = near;
                if let Some(co) = self.world.colliders.get_mut(w.collider) {
                    co.set_enabled(near);
                }
            }
        }
        self.watch = watch;
    }

    /// The gland's ball, as its colliders have it.
    fn gland_ball(&self) -> Ball {
        let radius = self
            .gland
            .and_then(|g| self.world.colliders.get(g.solid))
            .and_then(|c| c.shape().as_ball())
            .map_or(0.0, |b| b.radius);
        Ball::new(radius)
    }
}
