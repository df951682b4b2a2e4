//! The Z-frame: a frame of MR-visible rods, three faces each a "Z" (two
//! parallel rods and the diagonal between them), whose cross-sections on
//! one axial slice give the frame's pose (DiMaio et al., MICCAI 2007;
//! Susil et al., MICCAI 1999). On a slice at height `z` of the frame, a
//! face's diagonal crosses at the fraction `t` of the way from its first
//! rod to its second, and `t` is linear in `z`: the three faces give the
//! frame coordinates of all nine cross-sections, and a rigid fit of those
//! to where the scan shows them is that slice's pose. The slices that
//! show all nine, in the frame's geometry, are fitted together.
//!
//! The pattern alone cannot tell the frame from itself turned 180 degrees
//! about its y axis (the turned frame's cross-sections fall in the same
//! places); of the two poses the one nearer the frame's mounting as
//! designed (its axes along the scanner's RAS, the identity) is taken, as
//! the clinic's software does with its "orientation base".
//!
//! Units: millimetres, the scanner's RAS frame.

use crate::calibration::register;
use nalgebra::{Isometry3, Matrix4, Point3, Vector3};

/// A Z-frame's rods, in its own frame (mm), in the order around its "U":
/// the first face's first rod, its diagonal, its second rod, then the
/// second face's and the third's. Nine of them when each face has its own
/// rods; seven when neighbouring faces share the rod at their corner (the
/// first face's second rod is the second face's first). Each diagonal runs
/// from one end of its face's first rod to the other end of its second.
#[derive(Clone, Debug, PartialEq)]
pub struct ZFrame {
    /// Its name (`z003`).
    pub name: &'static str,
    /// The rods, each `[start, end]`: 7 or 9.
    pub rods: &'static [[[f64; 3]; 2]],
}

impl ZFrame {
    /// Each face's three segments (first rod, diagonal, second rod), as
    /// indices into [`ZFrame::rods`].
    fn faces(&self) -> [[usize; 3]; 3] {
        // 9 rods: 0-1-2, 3-4-5, 6-7-8; 7 rods share corners: 0-1-2, 2-3-4, 4-5-6.
        let step = (self.rods.len() - 3) / 2;
        [0, 1, 2].map(|f| [f * step, f * step + 1, f * step + 2])
    }

    /// Its rods as the scanner images them, at `ras_from_frame` (mm), each
    /// of `radius`.
    pub fn shapes(
        &self,
        ras_from_frame: &Isometry3<f64>,
        radius: f64,
    ) -> Vec<crate::imaging::Shape> {
        self.rods
            .iter()
            .map(|[a, b]| crate::imaging::Shape::Capsule {
                a: ras_from_frame * Point3::from(*a),
                b: ras_from_frame * Point3::from(*b),
                radius,
            })
            .collect()
    }

    /// Whether segment `i` is a rod along the frame's z (not a diagonal).
    fn is_rod(&self, i: usize) -> bool {
        let [a, b] = self.rods[i];
        a[0] == b[0] && a[1] == b[1]
    }
}

mod frames;
pub use frames::{FRAMES, Z001, Z002, Z003, Z004, Z005, frame};

/// A scan as the registration reads it: voxels i fastest, the
/// index-to-RAS map (mm). Slices are the planes of constant `k`.
#[derive(Clone, Copy, Debug)]
pub struct Scan<'a> {
    /// Voxels along i, j, k.
    pub size: [usize; 3],
    /// Index to RAS, mm.
    pub ras_from_ijk: &'a Matrix4<f64>,
    /// Every value, i fastest.
    pub voxels: &'a [f32],
}

/// Why a slice is not used.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "code", rename_all = "kebab-case")]
pub enum SliceProblem {
    /// Nothing stands out of the noise: the brightest spot is below
    /// [`MIN_PEAK_SNR`] times the slice's noise.
    TooWeak {
        /// The brightest spot over the background, in noise SDs.
        peak_snr: f64,
    },
    /// Not every rod is seen (outside the rods' length, merged, cut off).
    Incomplete {
        /// Spots of a rod's size found.
        found: usize,
        /// The frame's rods.
        of: usize,
    },
    /// More spots of a rod's size than the frame has rods.
    TooMany {
        /// Spots found.
        found: usize,
        /// The frame's rods.
        of: usize,
    },
    /// Nine spots, but not where the frame's rods could be.
    BadGeometry {
        /// What is off.
        problem: String,
    },
}

/// One slice's part in the registration.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SliceFit {
    /// The slice's index `k`.
    pub slice: usize,
    /// The rods' cross-sections found, in the order of [`ZFrame::rods`], RAS mm.
    pub points_ras_mm: Vec<[f64; 3]>,
    /// The same points' frame coordinates from this slice's diagonals, mm.
    pub points_frame_mm: Vec<[f64; 3]>,
    /// RMS distance of its points from the frame fitted to every slice used, mm.
    pub residual_mm: f64,
    /// The frame's height `z` this slice cuts it at, mm (the faces' mean).
    pub frame_z_mm: f64,
}

/// A Z-frame's pose from a scan.
#[derive(Clone, Debug, PartialEq)]
pub struct ZFrameFit {
    /// The frame in the scanner, mm: `ras = ras_from_frame * frame`.
    pub ras_from_frame: Isometry3<f64>,
    /// The slices used, each with its points and residual.
    pub used: Vec<SliceFit>,
    /// The slices not used, each with why.
    pub refused: Vec<(usize, SliceProblem)>,
    /// RMS distance of every point used from the fitted frame, mm.
    pub rms_mm: f64,
}

/// Why no pose could be found: every slice refused (each with why).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("no slice shows all the frame's rods in its geometry ({})", summary(.0))]
pub struct NoSlice(pub Vec<(usize, SliceProblem)>);

fn summary(refused: &[(usize, SliceProblem)]) -> String {
    refused
        .iter()
        .map(|(k, p)| format!("slice {k}: {}", p.describe()))
        .collect::<Vec<_>>()
        .join("; ")
}

impl SliceProblem {
    /// The problem in words.
    pub fn describe(&self) -> String {
        match self {
            SliceProblem::TooWeak { peak_snr } => {
                format!("too weak (brightest spot {peak_snr:.1} noise SDs over the background)")
            }
            SliceProblem::Incomplete { found, of } => format!("incomplete ({found} of {of} rods)"),
            SliceProblem::TooMany { found, of } => format!("{found} rod-sized spots, {of} rods"),
            SliceProblem::BadGeometry { problem } => format!("bad geometry ({problem})"),
        }
    }
}

/// The brightest spot must stand this many noise SDs over the background.
pub const MIN_PEAK_SNR: f64 = 10.0;
/// A threshold at this fraction of the way from the background to the
/// slice's brightest spot separates the rods from the background.
const THRESHOLD: f64 = 0.15;
/// A rod's cross-section, mm^2: the template's rods are a few mm across
/// (the fixture's spots about 25 mm^2); smaller is noise, larger is not a rod.
const ROD_AREA_MM2: (f64, f64) = (5.0, 200.0);
/// A face's rods this close to the frame's spacing, mm; its diagonal's
/// cross-section this close to the line through them, mm.
const FACE_TOLERANCE_MM: (f64, f64) = (5.0, 3.0);

/// The pose of `frame` in `scan`: every slice's rods found, the slices that
/// show all nine in the frame's geometry fitted together.
pub fn register_scan(frame: &ZFrame, scan: &Scan) -> Result<ZFrameFit, NoSlice> {
    // A scan whose voxels do not fill its size has no slice to read.
    if scan.size.contains(&0) || scan.voxels.len() != scan.size.iter().product::<usize>() {
        return Err(NoSlice(Vec::new()));
    }
    let mut found = Vec::new();
    let mut refused = Vec::new();
    for k in 0..scan.size[2] {
        match slice_points(frame, scan, k) {
            Ok(p) => found.push((k, p)),
            Err(problem) => refused.push((k, problem)),
        }
    }
    let best = [false, true]
        .into_iter()
        .filter_map(|reversed| orient(frame, &found, reversed))
        .reduce(|a, b| if b.better_than(&a) { b } else { a });
    // Slices whose nine spots are not in the frame's geometry.
    for (k, p) in &found {
        if !best
            .as_ref()
            .is_some_and(|b| b.pairs.iter().any(|(j, _)| j == k))
        {
            refused.push((*k, geometry_problem(frame, p)));
        }
    }
    refused.sort_by_key(|(k, _)| *k);
    let Some(best) = best else {
        return Err(NoSlice(refused));
    };
    let (used, rms_mm) = residuals(&best);
    Ok(ZFrameFit {
        ras_from_frame: best.ras_from_frame,
        used,
        refused,
        rms_mm,
    })
}

/// The frame fitted to the slices that fit one direction around its "U".
struct Orientation {
    ras_from_frame: Isometry3<f64>,
    pairs: Vec<(usize, SliceCorrespondence)>,
}

impl Orientation {
    /// More slices fit, or as many and nearer the identity (the frame
    /// mounted as designed).
    fn better_than(&self, other: &Orientation) -> bool {
        let angle = |o: &Orientation| o.ras_from_frame.rotation.angle();
        self.pairs.len() > other.pairs.len()
            || (self.pairs.len() == other.pairs.len() && angle(self) < angle(other))
    }
}

/// The frame fitted to every slice of `found` whose spots, taken around
/// the "U" in order (or `reversed`), lie as the frame's rods do.
///
/// A diagonal's cross-section is a point of the frame (its height is where
/// it crosses); a rod's is only somewhere on its rod (a rod runs along the
/// frame's z, so where the slice cuts it says nothing of z). The fit starts
/// from every rod's point at its face's diagonal's height (exact for a
/// slice square to the rods) and then moves each along its rod to where the
/// fitted frame puts it, fitting again, until the frame moves less than a
/// nanometre (a few rounds for a slice tilted by degrees).
fn orient(
    frame: &ZFrame,
    found: &[(usize, Vec<Point3<f64>>)],
    reversed: bool,
) -> Option<Orientation> {
    let mut pairs: Vec<(usize, SliceCorrespondence)> = found
        .iter()
        .filter_map(|(k, p)| correspond(frame, p, reversed).map(|c| (*k, c)))
        .collect();
    let mut ras_from_frame = fit(&pairs)?;
    for _ in 0..50 {
        let frame_from_ras = ras_from_frame.inverse();
        for (_, c) in &mut pairs {
            for (i, (r, f)) in c.ras.iter().zip(c.frame.iter_mut()).enumerate() {
                if frame.is_rod(i) {
                    f.z = (frame_from_ras * r).z;
                }
            }
        }
        let next = fit(&pairs)?;
        let moved = (next.translation.vector - ras_from_frame.translation.vector).norm()
            + next.rotation.angle_to(&ras_from_frame.rotation) * 100.0;
        ras_from_frame = next;
        if moved < 1e-6 {
            break;
        }
    }
    Some(Orientation {
        ras_from_frame,
        pairs,
    })
}

/// The rigid fit of every pair's frame points to its scan points, mm.
fn fit(pairs: &[(usize, SliceCorrespondence)]) -> Option<Isometry3<f64>> {
    // In metres, as the calibration's registration takes points.
    let (ras, fr): (Vec<Point3<f64>>, Vec<Point3<f64>>) = pairs
        .iter()
        .flat_map(|(_, c)| {
            c.ras
                .iter()
                .zip(&c.frame)
                .map(|(a, b)| (*a / 1e3, *b / 1e3))
        })
        .unzip();
    let iso = register(&fr, &ras).ok()?;
    Some(Isometry3::from_parts(
        (iso.translation.vector * 1e3).into(),
        iso.rotation,
    ))
}

/// Each slice's fit and residual against the frame fitted to all, and the
/// RMS over every point.
fn residuals(o: &Orientation) -> (Vec<SliceFit>, f64) {
    let mut all = Vec::new();
    let used = o
        .pairs
        .iter()
        .map(|(k, c)| {
            let d2: Vec<f64> = c
                .ras
                .iter()
                .zip(&c.frame)
                .map(|(r, f)| (o.ras_from_frame * f - r).norm_squared())
                .collect();
            all.extend(&d2);
            SliceFit {
                slice: *k,
                points_ras_mm: c.ras.iter().map(|p| p.coords.into()).collect(),
                points_frame_mm: c.frame.iter().map(|p| p.coords.into()).collect(),
                residual_mm: (d2.iter().sum::<f64>() / d2.len() as f64).sqrt(),
                frame_z_mm: c.frame.iter().map(|p| p.z).sum::<f64>() / c.frame.len() as f64,
            }
        })
        .collect();
    (used, (all.iter().sum::<f64>() / all.len() as f64).sqrt())
}

/// A slice's nine cross-sections (RAS) and their frame coordinates.
#[derive(Clone, Debug)]
struct SliceCorrespondence {
    ras: Vec<Point3<f64>>,
    frame: Vec<Point3<f64>>,
}

/// The rods' cross-sections on slice `k`, in order around the frame's "U"
/// (one of its two directions), RAS mm.
fn slice_points(frame: &ZFrame, scan: &Scan, k: usize) -> Result<Vec<Point3<f64>>, SliceProblem> {
    let [ni, nj, _] = scan.size;
    let slice = &scan.voxels[k * ni * nj..(k + 1) * ni * nj];
    let smooth = box3(slice, ni, nj);
    let (background, noise) = background(slice);
    let peak = smooth.iter().copied().fold(f32::MIN, f32::max) as f64;
    // A 3 x 3 mean's noise is a third of the voxels'.
    let peak_snr = (peak - background) / (noise / 3.0).max(f64::MIN_POSITIVE);
    // Not `<`: a slice of NaN voxels is too weak too.
    if peak_snr.is_nan() || peak_snr < MIN_PEAK_SNR {
        return Err(SliceProblem::TooWeak {
            peak_snr: (peak_snr * 10.0).round() / 10.0,
        });
    }
    let m = scan.ras_from_ijk;
    let du = Vector3::new(m[(0, 0)], m[(1, 0)], m[(2, 0)]);
    let dv = Vector3::new(m[(0, 1)], m[(1, 1)], m[(2, 1)]);
    let pixel_mm2 = du.cross(&dv).norm();
    // Over the noise too: 5 SDs of the smoothed slice's.
    let level = (background + (THRESHOLD * (peak - background)).max(5.0 * noise / 3.0)) as f32;
    let spots: Vec<Point3<f64>> = components(&smooth, ni, nj, level)
        .into_iter()
        .filter(|c| {
            let area = c.len() as f64 * pixel_mm2;
            area >= ROD_AREA_MM2.0 && area <= ROD_AREA_MM2.1
        })
        .map(|c| centroid(&c, slice, ni, background, k, m))
        .collect();
    let n = frame.rods.len();
    match spots.len() {
        s if s < n => return Err(SliceProblem::Incomplete { found: s, of: n }),
        s if s > n => return Err(SliceProblem::TooMany { found: s, of: n }),
        _ => {}
    }
    Ok(around(&spots, &du, &dv))
}

/// The slice's background level and its noise SD, from the median and
/// the median absolute deviation (the rods are a few hundred of its
/// tens of thousands of voxels).
fn background(slice: &[f32]) -> (f64, f64) {
    let mut v: Vec<f32> = slice.to_vec();
    let mid = v.len() / 2;
    let median = *v.select_nth_unstable_by(mid, f32::total_cmp).1 as f64;
    let mut dev: Vec<f64> = slice.iter().map(|x| (*x as f64 - median).abs()).collect();
    let mad = *dev.select_nth_unstable_by(mid, f64::total_cmp).1;
    (median, 1.4826 * mad)
}

/// The 3 x 3 mean of each pixel (the edges over the pixels there are).
fn box3(slice: &[f32], ni: usize, nj: usize) -> Vec<f32> {
    let mut out = vec![0.0; slice.len()];
    for j in 0..nj {
        for i in 0..ni {
            let (mut sum, mut n) = (0.0, 0.0);
            for jj in j.saturating_sub(1)..(j + 2).min(nj) {
                for ii in i.saturating_sub(1)..(i + 2).min(ni) {
                    sum += slice[ii + ni * jj];
                    n += 1.0;
                }
            }
            out[i + ni * j] = sum / n;
        }
    }
    out
}

/// The 8-connected regions at or over `level`, each its pixels `(i, j)`.
fn components(smooth: &[f32], ni: usize, nj: usize, level: f32) -> Vec<Vec<(usize, usize)>> {
    let mut seen = vec![false; smooth.len()];
    let mut out = Vec::new();
    for start in 0..smooth.len() {
        if seen[start] || smooth[start] < level {
            continue;
        }
        seen[start] = true;
        let mut stack = vec![(start % ni, start / ni)];
        let mut region = Vec::new();
        while let Some((i, j)) = stack.pop() {
            region.push((i, j));
            for jj in j.saturating_sub(1)..(j + 2).min(nj) {
                for ii in i.saturating_sub(1)..(i + 2).min(ni) {
                    let at = ii + ni * jj;
                    if !seen[at] && smooth[at] >= level {
                        seen[at] = true;
                        stack.push((ii, jj));
                    }
                }
            }
        }
        out.push(region);
    }
    out
}

/// The intensity-weighted centre of a region (weights: the raw values over
/// the background), in RAS mm.
fn centroid(
    region: &[(usize, usize)],
    slice: &[f32],
    ni: usize,
    background: f64,
    k: usize,
    m: &Matrix4<f64>,
) -> Point3<f64> {
    let (mut w, mut si, mut sj) = (0.0, 0.0, 0.0);
    for &(i, j) in region {
        let v = (slice[i + ni * j] as f64 - background).max(0.0);
        w += v;
        si += v * i as f64;
        sj += v * j as f64;
    }
    let (ci, cj) = if w > 0.0 {
        (si / w, sj / w)
    } else {
        let n = region.len() as f64;
        (
            region.iter().map(|p| p.0 as f64).sum::<f64>() / n,
            region.iter().map(|p| p.1 as f64).sum::<f64>() / n,
        )
    };
    m.transform_point(&Point3::new(ci, cj, k as f64))
}

/// `spots` in order around their centre, starting after the widest gap
/// between neighbours (the frame's open side).
fn around(spots: &[Point3<f64>], du: &Vector3<f64>, dv: &Vector3<f64>) -> Vec<Point3<f64>> {
    let n = spots.len();
    let centre = spots.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n as f64;
    let (u, v) = (du.normalize(), dv.normalize());
    let mut sorted: Vec<(f64, Point3<f64>)> = spots
        .iter()
        .map(|p| {
            let d = p.coords - centre;
            (d.dot(&v).atan2(d.dot(&u)), *p)
        })
        .collect();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let gap = |i: usize| (sorted[(i + 1) % n].1 - sorted[i].1).norm();
    let widest = (0..n)
        .max_by(|a, b| gap(*a).total_cmp(&gap(*b)))
        .unwrap_or(0);
    (1..=n).map(|s| sorted[(widest + s) % n].1).collect()
}

/// The frame coordinates of a slice's nine ordered cross-sections, taken
/// in order (or reversed), when each face's three lie as a face's do.
fn correspond(
    frame: &ZFrame,
    points: &[Point3<f64>],
    reversed: bool,
) -> Option<SliceCorrespondence> {
    let ras: Vec<Point3<f64>> = if reversed {
        points.iter().rev().copied().collect()
    } else {
        points.to_vec()
    };
    // A shared corner rod takes the first of its faces' heights; the fit
    // moves it along its rod in any case.
    let mut fr: Vec<Option<Point3<f64>>> = vec![None; ras.len()];
    for (f, [ia, ib, ic]) in frame.faces().into_iter().enumerate() {
        let face = face(frame, f);
        let t = face_fraction(&ras[ia], &ras[ib], &ras[ic], face.spacing).ok()?;
        let z = face.diagonal_start.z + t * (face.diagonal_end.z - face.diagonal_start.z);
        fr[ia].get_or_insert(Point3::new(face.first.x, face.first.y, z));
        fr[ib] = Some(face.diagonal_start + t * (face.diagonal_end - face.diagonal_start));
        fr[ic].get_or_insert(Point3::new(face.second.x, face.second.y, z));
    }
    let frame_points = fr.into_iter().collect::<Option<Vec<_>>>()?;
    Some(SliceCorrespondence {
        ras,
        frame: frame_points,
    })
}

/// Why nine spots are not a slice of the frame.
fn geometry_problem(frame: &ZFrame, points: &[Point3<f64>]) -> SliceProblem {
    for (f, [ia, ib, ic]) in frame.faces().into_iter().enumerate() {
        let (a, b, c) = (points[ia], points[ib], points[ic]);
        if let Err(problem) = face_fraction(&a, &b, &c, face(frame, f).spacing) {
            return SliceProblem::BadGeometry {
                problem: format!("face {}: {problem}", f + 1),
            };
        }
    }
    SliceProblem::BadGeometry {
        problem: "the faces do not fit one frame".into(),
    }
}

/// A face of the frame: its rods' (x, y), its diagonal's ends (the start
/// at the first rod), the rods' spacing.
struct Face {
    first: Point3<f64>,
    second: Point3<f64>,
    diagonal_start: Point3<f64>,
    diagonal_end: Point3<f64>,
    spacing: f64,
}

fn face(frame: &ZFrame, f: usize) -> Face {
    let p = |a: [f64; 3]| Point3::from(a);
    let [ia, ib, ic] = frame.faces()[f];
    let first = p(frame.rods[ia][0]);
    let second = p(frame.rods[ic][0]);
    let [d0, d1] = frame.rods[ib].map(p);
    let xy = |q: &Point3<f64>| Vector3::new(q.x, q.y, 0.0);
    // The diagonal's start is the end over the first rod.
    let (diagonal_start, diagonal_end) =
        if (xy(&d0) - xy(&first)).norm() < (xy(&d1) - xy(&first)).norm() {
            (d0, d1)
        } else {
            (d1, d0)
        };
    Face {
        spacing: (xy(&second) - xy(&first)).norm(),
        first,
        second,
        diagonal_start,
        diagonal_end,
    }
}

/// Where the diagonal's cross-section `b` lies between the rods' `a` and
/// `c`, as a fraction of the way from `a`; a face whose rods are not the
/// frame's `spacing` apart, or whose diagonal is off their line or beyond
/// them, is not one.
fn face_fraction(
    a: &Point3<f64>,
    b: &Point3<f64>,
    c: &Point3<f64>,
    spacing: f64,
) -> Result<f64, String> {
    let ac = c - a;
    let len = ac.norm();
    if (len - spacing).abs() > FACE_TOLERANCE_MM.0 {
        return Err(format!(
            "its rods are {len:.1} mm apart, the frame's {spacing:.1} mm"
        ));
    }
    let t = (b - a).dot(&ac) / (len * len);
    let off = ((b - a) - ac * t).norm();
    if off > FACE_TOLERANCE_MM.1 {
        return Err(format!(
            "its diagonal is {off:.1} mm off the line of its rods"
        ));
    }
    if !(-0.02..=1.02).contains(&t) {
        return Err(format!(
            "its diagonal is beyond its rods (at {t:.2} of the way)"
        ));
    }
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, Unit, UnitQuaternion};
    use rand_distr::{Distribution, Normal};

    /// The fixture scan's geometry (0.703 mm pixels, 2.4 mm slices, LPS
    /// written as RAS): index to RAS.
    fn fixture_geometry() -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m[(0, 0)] = -0.703125;
        m[(1, 1)] = -0.703125;
        m[(2, 2)] = 2.4;
        m[(0, 3)] = 85.831593513489;
        m[(1, 3)] = 123.67441177368;
        m[(2, 3)] = -121.28337669373;
        m
    }

    fn distance_to_segment(p: &Point3<f64>, a: &Point3<f64>, b: &Point3<f64>) -> f64 {
        let ab = b - a;
        let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
        (p - (a + ab * t)).norm()
    }

    /// A renderer of this test's own, independent of the detection: each
    /// voxel's rod fraction by 5 x 5 x 5 samples over its box (where a rod's
    /// surface passes through it), magnitude (Rician) noise of `sd`.
    fn render(
        frame: &ZFrame,
        pose: &Isometry3<f64>,
        m: &Matrix4<f64>,
        size: [usize; 3],
        radius: f64,
        sd: f64,
    ) -> Vec<f32> {
        let rods: Vec<(Point3<f64>, Point3<f64>)> = frame
            .rods
            .iter()
            .map(|[a, b]| (pose * Point3::from(*a), pose * Point3::from(*b)))
            .collect();
        let half = 0.5 * (m[(0, 0)].powi(2) + m[(1, 1)].powi(2) + m[(2, 2)].powi(2)).sqrt();
        let noise = Normal::new(0.0, sd).unwrap();
        let mut rng = crate::geometry::rng_stream(7, 1, 0);
        let (signal, background) = (240.0, 10.0);
        let mut out = Vec::with_capacity(size.iter().product());
        for k in 0..size[2] {
            for j in 0..size[1] {
                for i in 0..size[0] {
                    let c = m.transform_point(&Point3::new(i as f64, j as f64, k as f64));
                    let near = rods
                        .iter()
                        .any(|(a, b)| distance_to_segment(&c, a, b) < radius + half);
                    let fraction = if !near {
                        0.0
                    } else {
                        let mut inside = 0;
                        for s in 0..125 {
                            let o = |n: usize| (n as f64 + 0.5) / 5.0 - 0.5;
                            let q = m.transform_point(&Point3::new(
                                i as f64 + o(s % 5),
                                j as f64 + o(s / 5 % 5),
                                k as f64 + o(s / 25),
                            ));
                            if rods
                                .iter()
                                .any(|(a, b)| distance_to_segment(&q, a, b) < radius)
                            {
                                inside += 1;
                            }
                        }
                        inside as f64 / 125.0
                    };
                    let re = background + signal * fraction + noise.sample(&mut rng);
                    let im: f64 = noise.sample(&mut rng);
                    out.push((re * re + im * im).sqrt() as f32);
                }
            }
        }
        out
    }

    /// How far `fit` is from `truth`: mm at the frame's origin, degrees.
    fn off(fit: &ZFrameFit, truth: &Isometry3<f64>) -> (f64, f64) {
        (
            (fit.ras_from_frame.translation.vector - truth.translation.vector).norm(),
            fit.ras_from_frame
                .rotation
                .angle_to(&truth.rotation)
                .to_degrees(),
        )
    }

    /// The frame height slice `k`'s centre is at.
    fn frame_z(truth: &Isometry3<f64>, m: &Matrix4<f64>, k: usize) -> f64 {
        (truth.inverse() * m.transform_point(&Point3::new(127.5, 127.5, k as f64))).z
    }

    /// The fixture's geometry rendered with `frame` at `truth`: rods 2.5 mm
    /// in radius, noise SD 4 over a background of 10, signal 240.
    struct Rendered {
        m: Matrix4<f64>,
        size: [usize; 3],
        truth: Isometry3<f64>,
        voxels: Vec<f32>,
    }

    impl Rendered {
        fn at(truth: Isometry3<f64>) -> Self {
            Self::of(&Z003, truth)
        }

        fn of(frame: &ZFrame, truth: Isometry3<f64>) -> Self {
            let (m, size) = (fixture_geometry(), [256, 256, 20]);
            let voxels = render(frame, &truth, &m, size, 2.5, 4.0);
            Self {
                m,
                size,
                truth,
                voxels,
            }
        }

        fn scan(&self) -> Scan<'_> {
            Scan {
                size: self.size,
                ras_from_ijk: &self.m,
                voxels: &self.voxels,
            }
        }
    }

    fn pose() -> Isometry3<f64> {
        let axis = Unit::new_normalize(Vector3::new(0.3, 1.0, 0.2));
        Isometry3::from_parts(
            Translation3::new(-7.0, 68.0, -106.0),
            UnitQuaternion::from_axis_angle(&axis, 2f64.to_radians()),
        )
    }

    #[test]
    fn every_other_topology_gives_back_its_pose() {
        // z002, z004 and z005, each centred in the fixture's scan (the
        // middle of its rods' span) and turned 3 degrees: within 0.3 mm and
        // 0.3 degrees, every used slice showing its nine rods.
        let centre = fixture_geometry().transform_point(&Point3::new(127.5, 127.5, 9.5));
        for frame in [&Z002, &Z004, &Z005] {
            let (lo, hi) =
                frame
                    .rods
                    .iter()
                    .flatten()
                    .fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| {
                        (
                            [lo[0].min(p[0]), lo[1].min(p[1])],
                            [hi[0].max(p[0]), hi[1].max(p[1])],
                        )
                    });
            let middle = Vector3::new((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, 0.0);
            let rotation = UnitQuaternion::from_axis_angle(
                &Unit::new_normalize(Vector3::new(1.0, 0.4, -0.3)),
                3f64.to_radians(),
            );
            let truth = Isometry3::from_parts(
                Translation3::from(centre.coords - rotation * middle),
                rotation,
            );
            let r = Rendered::of(frame, truth);
            let fit = register_scan(frame, &r.scan()).unwrap();
            let (dt, da) = off(&fit, &truth);
            assert!(
                dt < 0.3 && da < 0.3,
                "{}: {dt:.3} mm, {da:.3} deg; {:?}",
                frame.name,
                fit.refused
            );
            assert!(fit.used.len() >= 12, "{}: {:?}", frame.name, fit.refused);
            assert!(fit.used.iter().all(|s| s.points_ras_mm.len() == 9));
        }
    }

    #[test]
    fn the_seven_rod_frame_with_shared_corners_gives_back_its_pose_too() {
        // z001, a 60 mm cube, centred in the scan and turned 3 degrees.
        let centre = fixture_geometry().transform_point(&Point3::new(127.5, 127.5, 9.5));
        let truth = Isometry3::from_parts(
            Translation3::from(centre.coords),
            UnitQuaternion::from_axis_angle(
                &Unit::new_normalize(Vector3::new(1.0, 0.4, -0.3)),
                3f64.to_radians(),
            ),
        );
        let r = Rendered::of(&Z001, truth);
        let scan = r.scan();
        let fit = register_scan(&Z001, &scan).unwrap();
        let (dt, da) = off(&fit, &truth);
        eprintln!(
            "z001 rendered at a known pose: {dt:.3} mm, {da:.3} deg, {} slices",
            fit.used.len()
        );
        assert!(
            dt < 0.3 && da < 0.3,
            "{dt:.3} mm, {da:.3} deg; {:?}",
            fit.refused
        );
        assert!(fit.used.len() >= 12, "{:?}", fit.refused);
        assert!(fit.used.iter().all(|s| s.points_ras_mm.len() == 7));
        // Read as the nine-rod frame it is refused, each slice with why.
        let e = register_scan(&Z003, &scan).unwrap_err();
        assert!(
            e.0.iter()
                .any(|(_, p)| *p == SliceProblem::Incomplete { found: 7, of: 9 }),
            "{e}"
        );
        assert!(e.to_string().contains("of 9 rods"), "{e}");
    }

    #[test]
    fn a_rendered_scan_gives_back_the_pose_it_was_rendered_at() {
        let r = Rendered::at(pose());
        let (m, truth) = (r.m, r.truth);
        let scan = r.scan();
        let fit = register_scan(&Z003, &scan).unwrap();
        let (dt, da) = off(&fit, &truth);
        eprintln!(
            "rendered at a known pose: {dt:.3} mm, {da:.3} deg, RMS {:.3} mm",
            fit.rms_mm
        );
        // The bound for the twin on a scan of the fixture's geometry: 0.3 mm, 0.3 deg.
        assert!(
            dt < 0.3 && da < 0.3,
            "{dt:.3} mm, {da:.3} deg; {:?}",
            fit.refused
        );
        // Every slice crosses all nine rods (frame z -15 to 30 mm of +-35),
        // but within about 10 mm of the rods' ends a diagonal's spot (5 mm
        // across, 7 along the face) runs into its rod's: only those merge.
        assert!(fit.used.len() >= 16, "{:?}", fit.refused);
        for (k, problem) in &fit.refused {
            assert!(
                matches!(problem, SliceProblem::Incomplete { .. }),
                "slice {k}: {problem:?}"
            );
            assert!(frame_z(&truth, &m, *k) > 25.0, "slice {k}");
        }
        // Each slice's frame height steps by the slice spacing (2.4 mm,
        // times the frame's tilt's cosine: 2 degrees, 0.9994).
        for w in fit.used.windows(2) {
            let step = w[1].frame_z_mm - w[0].frame_z_mm;
            assert!((step - 2.4).abs() < 0.1, "{step}");
        }
    }

    #[test]
    fn the_frame_turned_about_its_y_axis_fits_as_well_and_the_mounted_one_is_taken() {
        let r = Rendered::at(pose());
        let (size, truth) = (r.size, r.truth);
        let scan = r.scan();
        let found: Vec<(usize, Vec<Point3<f64>>)> = (0..size[2])
            .filter_map(|k| slice_points(&Z003, &scan, k).ok().map(|p| (k, p)))
            .collect();
        let [a, b] = [false, true].map(|r| orient(&Z003, &found, r).unwrap());
        let (ra, rb) = (residuals(&a).1, residuals(&b).1);
        // Both directions around the "U" fit alike ...
        assert!((ra - rb).abs() < 0.05, "{ra} vs {rb}");
        // ... one is the truth, the other the truth turned about its y axis.
        let turned =
            truth * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI);
        let (near, far) = if a.ras_from_frame.rotation.angle() < b.ras_from_frame.rotation.angle() {
            (&a, &b)
        } else {
            (&b, &a)
        };
        assert!(
            near.ras_from_frame
                .rotation
                .angle_to(&truth.rotation)
                .to_degrees()
                < 0.3
        );
        assert!(
            far.ras_from_frame
                .rotation
                .angle_to(&turned.rotation)
                .to_degrees()
                < 0.3
        );
        let fit = register_scan(&Z003, &scan).unwrap();
        assert_eq!(fit.ras_from_frame, near.ras_from_frame);
    }

    #[test]
    fn a_slice_without_a_rod_is_refused_and_named() {
        let mut r = Rendered::at(pose());
        let (m, size, truth) = (r.m, r.size, r.truth);
        // Rod 4 (the base's first) erased from slices 5 to 7: each of them
        // sees eight.
        let [a, b] = Z003.rods[3].map(|p| truth * Point3::from(p));
        for k in 5..8 {
            for j in 0..size[1] {
                for i in 0..size[0] {
                    let c = m.transform_point(&Point3::new(i as f64, j as f64, k as f64));
                    if distance_to_segment(&c, &a, &b) < 6.0 {
                        r.voxels[i + size[0] * (j + size[1] * k)] = 10.0;
                    }
                }
            }
        }
        let fit = register_scan(&Z003, &r.scan()).unwrap();
        let erased: Vec<(usize, SliceProblem)> = fit
            .refused
            .iter()
            .filter(|(k, _)| frame_z(&truth, &m, *k) < 25.0)
            .cloned()
            .collect();
        let expected: Vec<(usize, SliceProblem)> = (5..8)
            .map(|k| (k, SliceProblem::Incomplete { found: 8, of: 9 }))
            .collect();
        assert_eq!(erased, expected);
        let (dt, _) = off(&fit, &truth);
        assert!(dt < 0.3, "{dt}");
        // A scan of noise alone: every slice refused, each with why.
        let noise = Rendered::at(Isometry3::translation(0.0, 0.0, 1e4));
        let e = register_scan(&Z003, &noise.scan()).unwrap_err();
        assert_eq!(e.0.len(), 20);
        assert!(
            e.0.iter()
                .all(|(_, p)| matches!(p, SliceProblem::TooWeak { .. })),
            "{e}"
        );
    }
}
