//! Pure f64 geometry: unit conversions, the gland sphere and how targets are
//! drawn inside it (docs/model.md S2, S7).

use nalgebra::{Point3, Vector3};
use rand::{Rng, RngExt};
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Millimetres per metre: the one place user-facing mm meet internal metres.
pub const MM_PER_M: f64 = 1000.0;

/// Metres to millimetres.
#[inline]
pub fn mm(metres: f64) -> f64 {
    metres * MM_PER_M
}

/// Millimetres to metres.
#[inline]
pub fn m(millimetres: f64) -> f64 {
    millimetres / MM_PER_M
}

/// A point in metres to an `[x, y, z]` array in millimetres.
#[inline]
pub fn point_mm(p: &Point3<f64>) -> [f64; 3] {
    [mm(p.x), mm(p.y), mm(p.z)]
}

/// An `[x, y, z]` array in millimetres to a point in metres.
#[inline]
pub fn point_m(p_mm: [f64; 3]) -> Point3<f64> {
    Point3::new(m(p_mm[0]), m(p_mm[1]), m(p_mm[2]))
}

/// The prostate gland, modelled as a sphere (docs/model.md S2), in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gland {
    /// Centre, in the frame the gland is given in (metres).
    pub centre: Point3<f64>,
    /// Radius, metres.
    pub radius: f64,
}

impl Gland {
    /// Whether `p` lies inside or on the sphere.
    pub fn contains(&self, p: &Point3<f64>) -> bool {
        (p - self.centre).norm_squared() <= self.radius * self.radius
    }

    /// Volume, cubic metres.
    pub fn volume(&self) -> f64 {
        4.0 / 3.0 * std::f64::consts::PI * self.radius.powi(3)
    }
}

/// How the distance of a sampled target from the gland centre is drawn (S7).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Sampling {
    /// Uniform in volume: distance `R * cbrt(u)`.
    #[default]
    Volume,
    /// The course notes' sampling: distance uniform in `[0, R]`, which crowds the centre.
    UniformLength,
}

/// An independent generator for one part of a run: `purpose` and `index`
/// (a chunk, a trial, a target) mixed into the run's `seed`, so that work
/// split over threads draws the same numbers whatever the thread count.
/// Distinct inputs to `seed_from_u64` give unrelated streams.
pub fn rng_stream(seed: u64, purpose: u64, index: u64) -> rand::rngs::StdRng {
    use rand::SeedableRng;
    rand::rngs::StdRng::seed_from_u64(
        seed ^ purpose.wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03),
    )
}

/// A unit vector in a uniformly random direction: a standard-normal 3-vector,
/// normalised, as the course notes prescribe (docs/model.md S5).
pub fn random_unit_vector<R: Rng + ?Sized>(rng: &mut R) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.sample::<f64, _>(StandardNormal),
            rng.sample::<f64, _>(StandardNormal),
            rng.sample::<f64, _>(StandardNormal),
        );
        let n = v.norm();
        // A draw this short has no reliable direction; it happens about once in 1e13.
        if n > 1e-12 {
            return v / n;
        }
    }
}

/// A random target in the gland (docs/model.md S7): the centre plus a random unit
/// vector times a distance drawn as `sampling` says.
pub fn sample_in_gland<R: Rng + ?Sized>(
    gland: &Gland,
    sampling: Sampling,
    rng: &mut R,
) -> Point3<f64> {
    let u: f64 = rng.random();
    let r = match sampling {
        Sampling::Volume => gland.radius * u.cbrt(),
        Sampling::UniformLength => gland.radius * u,
    };
    gland.centre + random_unit_vector(rng) * r
}
