//! How far a robot collider can carry in a glide's look-ahead: a spring's
//! amplitude, a shape's distance from the axis it turns about, and a bound
//! on how far its points moved between two poses. Geometry only; the glide
//! decides with it ([`super::SimWorld::glide`]).

use rapier3d::math::Pose;

/// The farthest an undamped spring of angular frequency `omega` (rad/s)
/// carries a body `off` from its rest at `speed`: its amplitude,
/// `sqrt(off^2 + (speed / omega)^2)`. Damping only shortens it.
pub(super) fn amplitude(off: f64, speed: f64, omega: f64) -> f64 {
    if speed == 0.0 {
        return off;
    }
    off.hypot(speed / omega)
}

/// An upper bound on the distance of collider `co`, at `pose`, from the
/// line through `axis.0` along the unit `axis.1`, m: the largest of its
/// support in 32 directions across the line, over cos(pi / 32) (a point
/// at distance r has support r cos(pi / 32) or more in one of them). Its
/// origin's distance plus `reach` for a shape without a support map or
/// when `exact` is false (a shape that moves across the axis); `reach`
/// itself without an axis.
pub(super) fn turning_reach(
    co: &rapier3d::geometry::Collider,
    pose: &Pose,
    axis: Option<(rapier3d::math::Vector, rapier3d::math::Vector)>,
    reach: f32,
    exact: bool,
) -> f32 {
    const DIRECTIONS: usize = 32;
    let Some((a, u)) = axis else {
        return reach;
    };
    let off = pose.translation - a;
    let across = (off - u * off.dot(u)).length() + reach;
    let Some(support) = co.shape().as_support_map().filter(|_| exact) else {
        return across;
    };
    let e1 = u.any_orthonormal_vector();
    let e2 = u.cross(e1);
    let step = std::f32::consts::TAU / DIRECTIONS as f32;
    let widest = (0..DIRECTIONS)
        .map(|k| {
            let (sin, cos) = (k as f32 * step).sin_cos();
            let d = e1 * cos + e2 * sin;
            (support.support_point(pose, d) - a).dot(d)
        })
        .fold(f32::NEG_INFINITY, f32::max);
    (widest / (step / 2.0).cos()).min(across)
}

/// An upper bound on how far any point within `reach` of a collider's
/// origin moved from `from` to `to`, m.
pub(super) fn moved(from: &Pose, to: &Pose, reach: f32) -> f32 {
    (to.translation - from.translation).length() + from.rotation.angle_between(to.rotation) * reach
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier3d::geometry::{ColliderBuilder, SharedShape};
    use rapier3d::math::{Rotation, Vector};

    /// A cylinder of radius 15 mm and height 100 mm along z (Rapier's are
    /// along y), its centre `off` from the z axis.
    fn end_effector(off: Vector) -> (rapier3d::geometry::Collider, Pose) {
        let co = ColliderBuilder::new(SharedShape::cylinder(0.05, 0.015)).build();
        let pose = Pose::from_parts(off, Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2));
        (co, pose)
    }

    #[test]
    fn a_coaxial_cylinder_turns_within_its_radius_of_the_axis() {
        let axis = Some((Vector::ZERO, Vector::Z));
        // Its farthest point from the centre: sqrt(15^2 + 50^2) = 52.2 mm.
        let reach = (0.015f32.powi(2) + 0.05f32.powi(2)).sqrt();
        let (co, pose) = end_effector(Vector::ZERO);
        let r = turning_reach(&co, &pose, axis, reach, true);
        // 15 mm, over cos(pi / 32) at most: 15.0727 mm.
        assert!((0.015..=0.015 * 1.00484).contains(&r), "{r} m");
        // 10 mm off the axis: 25 mm to 25.12 mm.
        let (co, pose) = end_effector(Vector::new(0.006, 0.008, 0.0));
        let r = turning_reach(&co, &pose, axis, reach, true);
        assert!((0.025..=0.025 * 1.00484).contains(&r), "{r} m");
        // Inexact (a shape moving across the axis): its centre's 10 mm
        // from the axis plus its whole reach.
        let r = turning_reach(&co, &pose, axis, reach, false);
        assert!((r - (0.01 + reach)).abs() < 1e-6, "{r} m");
    }
}
