//! Putting the robot where its joints say without the physics: the joint
//! coordinates set, and each moved link's body composed from its parent's
//! pose and its joint's, as Rapier's forward kinematics would.

use super::SimWorld;
use crate::kinematics::JointValues;
use crate::model::JointId;
use rapier3d::math::Pose;

/// Puts each link's body where `mb`'s joint coordinates put it, root
/// outwards: the poses Rapier's own forward kinematics composes (the
/// parent's pose times the joint's), without its body Jacobians (two
/// thirds of a glide's cost, and rebuilt by the next physics step, which
/// redoes the forward kinematics from the joint coordinates before it uses
/// them). A link whose joint did not move (its bit in `moved`, by link id)
/// under a parent that stayed keeps its body's pose, which is already
/// where its coordinates put it: a physics step ends with the bodies on the
/// forward kinematics of its joints. The multibody's own link poses stay
/// those of the last physics step; nothing reads them before the next.
fn place_links(
    mb: &rapier3d::dynamics::Multibody,
    moved: u64,
    bodies: &mut rapier3d::dynamics::RigidBodySet,
) {
    let mut placed = 0u64;
    for (i, link) in mb.links().enumerate() {
        let Some(p) = link.parent_id() else {
            continue; // The root: the fixed base.
        };
        // Past 64 links every link counts as moved.
        if i < 64 && moved & bit(i) == 0 && placed & bit(p) == 0 {
            continue;
        }
        let Some(parent) = mb.link(p).and_then(|l| bodies.get(l.rigid_body_handle())) else {
            continue;
        };
        let pose = *parent.position() * link.joint().body_to_parent();
        if let Some(rb) = bodies.get_mut(link.rigid_body_handle()) {
            // Not woken: the robot's bodies never sleep while it moves.
            rb.set_position(pose, false);
        }
        placed |= bit(i);
    }
}

/// Link `i`'s bit in a set of links (none past 64).
fn bit(i: usize) -> u64 {
    1u64.checked_shl(i as u32).unwrap_or(0)
}

impl SimWorld {
    /// Puts every joint on `position` (SI) with `velocity`, and the links
    /// where the joints put them.
    pub(super) fn place_joints(&mut self, position: &JointValues, velocity: &JointValues) {
        let mut moved = 0u64;
        for id in JointId::ALL {
            let j = self.joints[id as usize];
            let Some((mb, link)) = self.world.multibody_joints.get_mut(j.handle) else {
                continue;
            };
            let Some(l) = mb.link_mut(link) else {
                continue;
            };
            let now = l.joint.coords()[j.coord];
            let to = position.get(id) as f32;
            let by = to - now;
            if by != 0.0 {
                l.joint.apply_displacement(&[by]);
                // Once more from where that landed, so that the coordinate
                // is `to` however far it came (a leap's one jump, or a
                // step's), as a glide's small steps leave it.
                let rest = to - l.joint.coords()[j.coord];
                if rest != 0.0 {
                    l.joint.apply_displacement(&[rest]);
                }
                moved |= bit(link);
            }
            let dof = l.assembly_id();
            mb.generalized_velocity_mut()[dof] = velocity.get(id) as f32;
        }
        let handle = self.joints[0].handle;
        if let Some((mb, _)) = self.world.multibody_joints.get(handle) {
            place_links(mb, moved, &mut self.world.bodies);
        }
        // Rapier moves the colliders with their bodies at its next step;
        // a glide measures them from the bodies ([`SimWorld::collider_pose`]).
    }

    /// Where collider `co` is now: its body's pose times its place on it.
    pub(super) fn collider_pose(&self, co: &rapier3d::geometry::Collider) -> Pose {
        match (
            co.parent().and_then(|b| self.world.bodies.get(b)),
            co.position_wrt_parent(),
        ) {
            (Some(rb), Some(rel)) => *rb.position() * *rel,
            _ => *co.position(),
        }
    }
}
