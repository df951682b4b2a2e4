//! Needle deflection (docs/model.md S4): a needle bent by `theta` at its base moves
//! its tip along the chord `2 L sin(theta / 2)`.

use nalgebra::{Point3, Unit, UnitQuaternion, Vector3};

/// Tip displacement of a needle of free length `length` deflected by `theta`
/// radians at its base, metres.
pub fn chord(length: f64, theta: f64) -> f64 {
    2.0 * length * (0.5 * theta).sin()
}

/// The largest deflection angle, radians, that keeps the tip within
/// `tolerance` at free length `length`: `2 asin(tolerance / (2 L))`. None when
/// any angle would do (the tolerance is at least the needle's diameter of reach).
pub fn max_deflection(tolerance: f64, length: f64) -> Option<f64> {
    let s = tolerance / (2.0 * length);
    (s < 1.0).then(|| 2.0 * s.asin())
}

/// The tip of a needle from `base` to `tip` deflected by `theta` radians at its
/// base, towards the direction at `azimuth` radians about the needle (measured
/// from the component of `reference` perpendicular to the needle).
pub fn deflected_tip(
    base: &Point3<f64>,
    tip: &Point3<f64>,
    theta: f64,
    azimuth: f64,
    reference: &Vector3<f64>,
) -> Point3<f64> {
    base + deflection_rotation(base, tip, theta, azimuth, reference) * (tip - base)
}

/// The rotation about `base` that [`deflected_tip`] applies: it turns the
/// whole needle, so it turns the needle's direction at the tip as well.
/// Identity for a needle of no length or no angle.
pub fn deflection_rotation(
    base: &Point3<f64>,
    tip: &Point3<f64>,
    theta: f64,
    azimuth: f64,
    reference: &Vector3<f64>,
) -> UnitQuaternion<f64> {
    let along = tip - base;
    let length = along.norm();
    if length == 0.0 || theta == 0.0 {
        return UnitQuaternion::identity();
    }
    let n = along / length;
    // A unit vector perpendicular to the needle, at `azimuth` from `reference`.
    let mut e1 = reference - n * reference.dot(&n);
    if e1.norm() < 1e-12 {
        e1 = n.cross(&Vector3::x());
        if e1.norm() < 1e-12 {
            e1 = n.cross(&Vector3::y());
        }
    }
    let e1 = e1.normalize();
    let e2 = n.cross(&e1);
    let towards = e1 * azimuth.cos() + e2 * azimuth.sin();
    // Bending towards `towards` is a rotation about n x towards.
    let axis = Unit::new_normalize(n.cross(&towards));
    UnitQuaternion::from_axis_angle(&axis, theta)
}
