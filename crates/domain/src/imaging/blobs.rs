//! Bright blobs in a scan: where small MR-visible markers are.
//!
//! The background level is the image's median (a marker scan is mostly
//! background) and its noise the median absolute deviation about it. A
//! blob starts at a voxel [`NOISE_FLOOR`] noise SDs or more above the
//! background, and takes in every voxel joined to it by a face down to a
//! quarter of the way from the background to the brightest voxel (and 3
//! noise SDs; no higher than where it starts): a marker split between two
//! thick slices still shows, noise alone seldom starts a blob, and what it
//! starts stays a voxel or two, far smaller than a marker. Its centre is the intensity-weighted
//! centroid (the signal above the background) over the blob and the voxels
//! that touch it (which hold the partial volume at its surface), so it
//! falls between voxels, not on one; its volume is the same weights over
//! the brightest voxel's, times a voxel's volume: the volume the object
//! fills, however the slices cut it.

use nalgebra::{Matrix4, Point3, Vector3};

/// A bright blob.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Blob {
    /// Its intensity-weighted centre, RAS, mm.
    pub centre: Point3<f64>,
    /// The volume it fills, mm^3: its signal above the background over the
    /// brightest voxel's (a partial-volume image's voxels hold the fraction
    /// of them the object fills).
    pub volume_mm3: f64,
    /// It reaches the edge of the scan, so part of it may lie outside.
    pub at_edge: bool,
}

/// A bright voxel is at least this many noise SDs above the background, so
/// that an image of noise alone has no blobs.
pub const NOISE_FLOOR: f64 = 6.0;

/// The bright blobs of `values` on the grid `ras_from_ijk` of `size` voxels
/// (i fastest), in the order of their first voxel.
pub fn bright_blobs(values: &[f32], ras_from_ijk: &Matrix4<f64>, size: [usize; 3]) -> Vec<Blob> {
    let Some(Levels {
        background,
        peak,
        start,
        join,
    }) = levels(values)
    else {
        return Vec::new();
    };
    let voxel_mm3 = voxel_volume(ras_from_ijk);
    let mut label = vec![u32::MAX; values.len()];
    let mut out = Vec::new();
    for seed in 0..values.len() {
        if label[seed] != u32::MAX || f64::from(values[seed]) <= start {
            continue;
        }
        let id = out.len() as u32;
        let members = flood(values, size, join, seed, id, &mut label);
        let (centre, signal, at_edge) = centroid(values, size, &members, background);
        out.push(Blob {
            centre: ras_from_ijk.transform_point(&centre),
            volume_mm3: signal / (peak - background) * voxel_mm3,
            at_edge,
        });
    }
    out
}

/// An image's levels.
struct Levels {
    /// The background (the median).
    background: f64,
    /// The brightest voxel.
    peak: f64,
    /// Where a blob may start.
    start: f64,
    /// Down to where it takes in its neighbours.
    join: f64,
}

/// The levels of `values`; none for an image without a finite value.
fn levels(values: &[f32]) -> Option<Levels> {
    let mut v: Vec<f32> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    let median = |v: &mut Vec<f32>| {
        let mid = v.len() / 2;
        *v.select_nth_unstable_by(mid, f32::total_cmp).1 as f64
    };
    let background = median(&mut v);
    let peak = v.iter().copied().fold(f32::MIN, f32::max) as f64;
    let mut deviations: Vec<f32> = v
        .iter()
        .map(|x| (*x as f64 - background).abs() as f32)
        .collect();
    let sd = 1.4826 * median(&mut deviations);
    let start = background + NOISE_FLOOR * sd;
    let join = (background + 0.25 * (peak - background)).max(background + 3.0 * sd);
    Some(Levels {
        background,
        peak,
        start,
        join: join.min(start),
    })
}

/// The volume of one voxel, mm^3.
fn voxel_volume(m: &Matrix4<f64>) -> f64 {
    m.fixed_view::<3, 3>(0, 0).determinant().abs()
}

/// The voxel indices of `at`.
fn ijk(at: usize, size: [usize; 3]) -> [usize; 3] {
    [
        at % size[0],
        at / size[0] % size[1],
        at / (size[0] * size[1]),
    ]
}

/// The voxels above `threshold` joined by faces to `seed`, labelled `id`.
fn flood(
    values: &[f32],
    size: [usize; 3],
    threshold: f64,
    seed: usize,
    id: u32,
    label: &mut [u32],
) -> Vec<usize> {
    let mut members = vec![seed];
    label[seed] = id;
    let mut next = 0;
    while next < members.len() {
        let at = members[next];
        next += 1;
        for n in neighbours(at, size, false) {
            if label[n] == u32::MAX && f64::from(values[n]) > threshold {
                label[n] = id;
                members.push(n);
            }
        }
    }
    members
}

/// The face (6) or face, edge and corner (26) neighbours of `at` in the grid.
fn neighbours(at: usize, size: [usize; 3], all: bool) -> impl Iterator<Item = usize> {
    let c = ijk(at, size);
    let offsets = (-1i64..=1)
        .flat_map(|z| (-1i64..=1).flat_map(move |y| (-1i64..=1).map(move |x| [x, y, z])));
    offsets.filter_map(move |d| {
        let steps = d.iter().filter(|x| **x != 0).count();
        if steps == 0 || (!all && steps > 1) {
            return None;
        }
        let mut n = [0usize; 3];
        for a in 0..3 {
            let q = c[a] as i64 + d[a];
            if q < 0 || q >= size[a] as i64 {
                return None;
            }
            n[a] = q as usize;
        }
        Some(n[0] + size[0] * (n[1] + size[1] * n[2]))
    })
}

/// The intensity-weighted centroid (in voxel indices) of `members` and the
/// voxels touching them, their signal above the background, and whether any
/// of them lies on the grid's edge.
fn centroid(
    values: &[f32],
    size: [usize; 3],
    members: &[usize],
    background: f64,
) -> (Point3<f64>, f64, bool) {
    let mut region: Vec<usize> = members
        .iter()
        .flat_map(|at| std::iter::once(*at).chain(neighbours(*at, size, true)))
        .collect();
    region.sort_unstable();
    region.dedup();
    let (mut sum, mut weighted) = (0.0, Vector3::zeros());
    let mut at_edge = false;
    for at in region {
        let c = ijk(at, size);
        at_edge |= (0..3).any(|a| c[a] == 0 || c[a] + 1 == size[a]);
        let w = f64::from(values[at]) - background;
        sum += w;
        weighted += Vector3::new(c[0] as f64, c[1] as f64, c[2] as f64) * w;
    }
    (Point3::from(weighted / sum), sum, at_edge)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imaging::{Acquisition, Shape, render};

    #[test]
    fn a_ball_is_found_at_its_centre_and_noise_alone_makes_no_blob() {
        // A 2 mm ball, 1 mm voxels, SNR 20 (the case): its centre
        // found within 0.2 mm over 20 noise realisations (0.077 mm at
        // worst), and its volume 4/3 pi 2^3 = 33.5 mm^3 within 20 % (the
        // brightest voxel carries its noise: 29 to 33 mm^3 here).
        let m = crate::imaging::axial(1.0, 1.0, [0.0, 0.0, 0.0]);
        let acq = Acquisition {
            slice_mm: 1.0,
            signal: 240.0,
            background: 10.0,
            snr: 20.0,
        };
        let centre = Point3::new(-10.37, -9.81, 10.23);
        let ball = [Shape::Sphere {
            centre,
            radius: 2.0,
        }];
        let mut worst: f64 = 0.0;
        for seed in 0..20 {
            let v = render(&ball, &m, [20, 20, 20], &acq, seed);
            let blobs = bright_blobs(&v, &m, [20, 20, 20]);
            assert_eq!(blobs.len(), 1, "seed {seed}: {blobs:?}");
            worst = worst.max((blobs[0].centre - centre).norm());
            assert!((26.8..40.2).contains(&blobs[0].volume_mm3), "{blobs:?}");
            assert!(!blobs[0].at_edge);
        }
        assert!(worst < 0.2, "worst {worst} mm");
        let noise = render(&[], &m, [20, 20, 20], &acq, 1);
        assert!(bright_blobs(&noise, &m, [20, 20, 20]).is_empty());
        // A ball half outside the scan is at its edge.
        let cut = [Shape::Sphere {
            centre: Point3::new(-10.0, -10.0, 0.3),
            radius: 2.0,
        }];
        let v = render(&cut, &m, [20, 20, 20], &acq, 1);
        let blobs = bright_blobs(&v, &m, [20, 20, 20]);
        assert!(blobs.len() == 1 && blobs[0].at_edge, "{blobs:?}");
    }

    #[test]
    fn a_ball_across_thick_slices_is_found_where_its_fill_fractions_put_it() {
        // 1 x 1 mm pixels, contiguous 5 mm slices centred at z = 0, 5, ...;
        // a 2 mm ball whose centre is 1 mm above the slice at z = 0, no
        // noise. By hand: the slice at 0 (its profile -2.5 to 2.5) holds
        // all of the ball but the cap above 2.5 (height 0.5 mm, volume
        // pi h^2 (3r - h) / 3 = 1.440 mm^3), the slice at 5 that cap; the
        // weighted centre's z is (0 x 32.07 + 5 x 1.440) / 33.51 = 0.215 mm,
        // 0.785 mm below the truth: what thick slices cost, in-plane
        // nothing. The volume is the ball's over the brightest voxel's
        // fill: 0.678 (the voxel at x = -10, y = -11, integrated on a
        // 60 x 60 x 200 grid apart from the renderer), 49.40 mm^3.
        let mut m = crate::imaging::axial(1.0, 5.0, [0.0, 0.0, -10.0]);
        m[(2, 3)] = -10.0;
        let acq = Acquisition {
            slice_mm: 5.0,
            signal: 100.0,
            background: 0.0,
            snr: f64::INFINITY,
        };
        let centre = Point3::new(-10.3, -10.6, 1.0);
        let ball = [Shape::Sphere {
            centre,
            radius: 2.0,
        }];
        let v = render(&ball, &m, [20, 20, 5], &acq, 1);
        let blobs = bright_blobs(&v, &m, [20, 20, 5]);
        assert_eq!(blobs.len(), 1, "{blobs:?}");
        let c = blobs[0].centre;
        assert!((c.z - 0.215).abs() < 0.02, "{c:?}");
        assert!(
            (c.x - centre.x).abs() < 0.02 && (c.y - centre.y).abs() < 0.02,
            "{c:?}"
        );
        assert!(
            (blobs[0].volume_mm3 / 49.40 - 1.0).abs() < 0.01,
            "{blobs:?}"
        );
    }
}
