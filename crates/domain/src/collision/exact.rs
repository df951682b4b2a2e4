//! The closed-form f64 geometry of the three collision checks: a second,
//! independent route beside Parry's queries (tests hold them to each other),
//! and the allocation-free fast path the reach analysis runs a million times.
//!
//! Shapes: the gland is a sphere; the end effector a cylinder coaxial with the
//! robot z axis (x = y = 0), given by its radius and z span; the needle a
//! segment from the pivot (on that axis) along a unit direction.

use nalgebra::{Point3, Vector3};

/// Where the line `origin + s * dir` (unit `dir`) crosses the sphere, as
/// `(s_in, s_out)` with `s_in <= s_out`; none when it misses or only grazes it.
pub(crate) fn ray_sphere(
    origin: &Point3<f64>,
    dir: &Vector3<f64>,
    centre: &Point3<f64>,
    radius: f64,
) -> Option<(f64, f64)> {
    let oc = centre - origin;
    let b = dir.dot(&oc);
    let c = oc.norm_squared() - radius * radius;
    let disc = b * b - c;
    if disc <= 0.0 {
        return None;
    }
    let root = disc.sqrt();
    // The product of the roots is c: take the one without cancellation first.
    let (s1, s2) = if b >= 0.0 {
        let far = b + root;
        (c / far, far)
    } else {
        let near = b - root;
        (near, c / near)
    };
    Some((s1.min(s2), s1.max(s2)))
}

/// Signed distance from the segment `[a, b]` to the sphere: the gap between
/// them when positive, the depth of the segment inside it when negative.
pub(crate) fn segment_sphere_distance(
    a: &Point3<f64>,
    b: &Point3<f64>,
    centre: &Point3<f64>,
    radius: f64,
) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let s = if len2 > 0.0 {
        ((centre - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * s - centre).norm() - radius
}

/// A cylinder coaxial with the robot z axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisCylinder {
    /// Radius, metres.
    pub radius: f64,
    /// Lower end, z in the robot frame, metres.
    pub z_lo: f64,
    /// Upper end, z in the robot frame, metres.
    pub z_hi: f64,
}

impl AxisCylinder {
    /// Whether `p` lies inside or on the cylinder.
    pub fn contains(&self, p: &Point3<f64>) -> bool {
        p.x.hypot(p.y) <= self.radius && p.z >= self.z_lo && p.z <= self.z_hi
    }

    /// How far along the unit `dir` a ray from `origin` on the axis, inside
    /// the cylinder, leaves it (side wall or end cap, whichever comes first).
    pub fn exit_along(&self, origin: &Point3<f64>, dir: &Vector3<f64>) -> f64 {
        let radial = dir.x.hypot(dir.y);
        let through_wall = if radial > 0.0 {
            self.radius / radial
        } else {
            f64::INFINITY
        };
        let through_cap = if dir.z > 0.0 {
            (self.z_hi - origin.z) / dir.z
        } else if dir.z < 0.0 {
            (self.z_lo - origin.z) / dir.z
        } else {
            f64::INFINITY
        };
        through_wall.min(through_cap)
    }

    /// How far `z` lies outside the cylinder's z span (0 within it).
    pub fn z_gap(&self, z: f64) -> f64 {
        (self.z_lo - z).max(z - self.z_hi).max(0.0)
    }

    /// Signed distance to the sphere: the gap when positive, the overlap
    /// depth along the line of centres when negative.
    pub fn sphere_distance(&self, centre: &Point3<f64>, radius: f64) -> f64 {
        let rho = centre.x.hypot(centre.y);
        let dz = self.z_gap(centre.z);
        let radial = rho - self.radius;
        let to_centre = if radial <= 0.0 && dz == 0.0 {
            // The sphere's centre is inside: minus its depth below the nearest face.
            -(-radial)
                .min(centre.z - self.z_lo)
                .min(self.z_hi - centre.z)
        } else {
            radial.max(0.0).hypot(dz)
        };
        to_centre - radius
    }

    /// The same cylinder moved by `dz` along z.
    pub fn shifted(&self, dz: f64) -> Self {
        Self {
            z_lo: self.z_lo + dz,
            z_hi: self.z_hi + dz,
            ..*self
        }
    }
}

/// The shift `t` in `[from, to]` (either order) that brings `cylinder` (at
/// shift 0) nearest to a sphere centred at height `centre_z`: the distance to
/// a sphere grows with the z gap alone, so this is where the z gap is least.
pub(crate) fn nearest_shift(cylinder: &AxisCylinder, centre_z: f64, from: f64, to: f64) -> f64 {
    let (lo, hi) = if from <= to { (from, to) } else { (to, from) };
    // The z gap is zero for shifts in [centre_z - z_hi, centre_z - z_lo].
    let best_lo = centre_z - cylinder.z_hi;
    let best_hi = centre_z - cylinder.z_lo;
    if hi < best_lo {
        hi
    } else if lo > best_hi {
        lo
    } else {
        // Overlap: any shift in it is nearest; take the one nearest the destination.
        to.clamp(best_lo.max(lo), best_hi.min(hi))
    }
}
