//! The contacts the physics reports: Rapier's collision events of a step,
//! and what each means for the robot and the gland.

use super::{GlandColliders, SimWorld};
use crate::tissue::LayerKind;
use rapier3d::geometry::CollisionEvent;
use rapier3d::pipeline::EventHandler;

/// A contact the physics reported during a step.
#[derive(Copy, Clone, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// The needle started to intersect the gland.
    NeedleEntersGland,
    /// The needle stopped intersecting the gland.
    NeedleLeavesGland,
    /// The end effector came into contact with the gland (within Rapier's
    /// prediction distance, 0.02 length units).
    EndEffectorTouchesGland,
    /// That contact ended.
    EndEffectorLeavesGland,
    /// Another robot link (the carriage) came into contact with the gland.
    RobotTouchesGland,
    /// That contact ended.
    RobotLeavesGland,
    /// The needle tip punctured the surface of a tissue layer.
    Puncture(LayerKind),
}

/// Rapier's collision events of one step, as it hands them over.
#[derive(Default)]
pub(super) struct EventLog(pub(super) std::sync::Mutex<Vec<CollisionEvent>>);

impl EventHandler for EventLog {
    fn handle_collision_event(
        &self,
        _bodies: &rapier3d::dynamics::RigidBodySet,
        _colliders: &rapier3d::geometry::ColliderSet,
        event: CollisionEvent,
        _pair: Option<&rapier3d::geometry::ContactPair>,
    ) {
        if let Ok(mut v) = self.0.lock() {
            v.push(event);
        }
    }

    fn handle_contact_force_event(
        &self,
        _dt: f32,
        _bodies: &rapier3d::dynamics::RigidBodySet,
        _colliders: &rapier3d::geometry::ColliderSet,
        _pair: &rapier3d::geometry::ContactPair,
        _total_force_magnitude: f32,
    ) {
    }

    fn handle_soft_body_tear_event(
        &self,
        _soft_bodies: &rapier3d::dynamics::SoftBodySet,
        _event: &rapier3d::dynamics::SoftBodyTearEvent,
    ) {
    }
}

impl SimWorld {
    pub(super) fn classify(&self, gland: &GlandColliders, e: CollisionEvent) -> Option<EventKind> {
        let (a, b) = (e.collider1(), e.collider2());
        let (mine, other) = if a == gland.sensor || a == gland.solid {
            (a, b)
        } else if b == gland.sensor || b == gland.solid {
            (b, a)
        } else {
            return None;
        };
        let body = self.world.colliders.get(other)?.parent()?;
        let started = e.started();
        Some(if mine == gland.sensor {
            if body != self.needle {
                return None;
            }
            if started {
                EventKind::NeedleEntersGland
            } else {
                EventKind::NeedleLeavesGland
            }
        } else if Some(body) == self.end_effector {
            if started {
                EventKind::EndEffectorTouchesGland
            } else {
                EventKind::EndEffectorLeavesGland
            }
        } else if started {
            EventKind::RobotTouchesGland
        } else {
            EventKind::RobotLeavesGland
        })
    }
}
