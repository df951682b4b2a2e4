//! The robot's markers found in a calibration scan: the scan's bright blobs
//! named as markers 1 to 4 from the commanded pose, giving the observations
//! the calibration takes.
//!
//! A blob is a marker candidate when it lies away from the scan's edge and
//! holds about one marker's volume (0.3 to 1.6 times a ball of the marker's
//! radius). Which candidate is which marker follows from the pose: the
//! markers' positions in the robot's frame at the commanded joint values
//! are fitted rigidly to every assignment of candidates, and the one that
//! names the most markers, each within [`Finding::tolerance_mm`] of the
//! fit, with the least squared residual, wins. The rigid fit needs no
//! registration: it is what the pattern of the markers says. A marker
//! the winner leaves out is named with the reason its fitted position
//! gives: outside the field of view, cut by its edge, merged with a
//! neighbour, or missing (too faint, or between slices).

use super::{Observation, register};
use crate::imaging::Blob;
use crate::kinematics::{JointValues, marker_positions};
use crate::model::{MARKER_COUNT, RobotModel};
use nalgebra::{Matrix4, Point3};

/// Candidates beyond this many are too many to name (a scan of more than
/// the robot, or noise bright enough to pass the threshold).
pub const MAX_CANDIDATES: usize = 8;

/// What a scan's markers are matched against.
#[derive(Clone, Copy, Debug)]
pub struct Finding<'a> {
    /// The robot.
    pub model: &'a RobotModel,
    /// The markers' radius, mm.
    pub radius_mm: f64,
    /// The slices' thickness, mm (their spacing is the grid's).
    pub slice_mm: f64,
    /// The scan's index-to-RAS map (mm).
    pub ras_from_ijk: &'a Matrix4<f64>,
    /// The scan's size, voxels.
    pub size: [usize; 3],
}

/// Why a marker was not found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Why {
    /// Its position lies outside the scan.
    OutsideView,
    /// It lies across the scan's edge.
    CutByView,
    /// Its blob joins a neighbour's.
    Merged,
    /// No blob where it should be.
    Missing,
}

/// A scan whose markers cannot all be named.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FindError {
    /// One marker is not in the scan.
    #[error("calibration scan {pose}: marker {marker} {}", describe(*why))]
    NotFound {
        /// The pose, 0-based.
        pose: usize,
        /// The marker, 1-based.
        marker: u8,
        /// Why.
        why: Why,
    },
    /// Too few candidates to name any, or none three of which lie in the
    /// markers' pattern.
    #[error("calibration scan {pose}: {}", too_few(*found, *at_edge, *too_large))]
    TooFew {
        /// The pose, 0-based.
        pose: usize,
        /// Candidates found.
        found: usize,
        /// Bright blobs at the scan's edge.
        at_edge: usize,
        /// Bright blobs too large for one marker.
        too_large: usize,
    },
    /// Too many candidates.
    #[error(
        "calibration scan {pose}: {found} marker-sized bright blobs, more than {MAX_CANDIDATES}: \
         the scan holds more than the robot's markers"
    )]
    TooMany {
        /// The pose, 0-based.
        pose: usize,
        /// Candidates found.
        found: usize,
    },
}

fn too_few(found: usize, at_edge: usize, too_large: usize) -> String {
    let mut out = if found >= 3 {
        format!(
            "{found} marker-sized bright blobs away from the scan's edge, but no 3 of them where the markers' pattern at the commanded pose puts them"
        )
    } else {
        format!(
            "{found} marker-sized bright blob(s) away from the scan's edge, too few to tell which marker is which (3 of the 4 are needed)"
        )
    };
    if at_edge > 0 {
        out += &format!("; {at_edge} at its edge: the field of view does not hold the markers");
    }
    if too_large > 0 {
        out += &format!("; {too_large} too large for one marker: markers merged");
    }
    out
}

fn describe(why: Why) -> &'static str {
    match why {
        Why::OutsideView => "lies outside the field of view",
        Why::CutByView => "is cut by the edge of the field of view",
        Why::Merged => "is merged with a neighbouring marker's blob",
        Why::Missing => {
            "is missing: no bright blob where it should be (too faint, or between slices)"
        }
    }
}

impl Finding<'_> {
    /// How far a named marker may lie from the pattern's fit: its radius
    /// plus a voxel's diagonal, mm.
    pub fn tolerance_mm(&self) -> f64 {
        let m = self.ras_from_ijk.fixed_view::<3, 3>(0, 0);
        self.radius_mm + (m.column(0) + m.column(1) + m.column(2)).norm()
    }

    /// The volume a marker's blob shows, mm^3: the ball's over the
    /// fraction of a voxel centred on it that it fills (a blob's volume is
    /// its signal over the brightest voxel's, and a ball smaller than a
    /// voxel fills none of them: a 2 mm ball, 0.77 of a 1 x 1 x 5 mm voxel).
    fn marker_volume(&self) -> f64 {
        let ball = 4.0 / 3.0 * std::f64::consts::PI * self.radius_mm.powi(3);
        let m = self.ras_from_ijk.fixed_view::<3, 3>(0, 0);
        let spacing = m.column(2).norm();
        // A voxel's fill is over the slice's profile; its volume in a blob
        // is over the spacing: a gap makes the blob larger by their ratio.
        let edges = [m.column(0).norm(), m.column(1).norm(), self.slice_mm];
        const N: usize = 16;
        let at = |n: usize, edge: f64| ((n as f64 + 0.5) / N as f64 - 0.5) * edge;
        let inside = (0..N * N * N)
            .filter(|n| {
                let (x, y, z) = (
                    at(n % N, edges[0]),
                    at(n / N % N, edges[1]),
                    at(n / (N * N), edges[2]),
                );
                x * x + y * y + z * z < self.radius_mm * self.radius_mm
            })
            .count();
        ball / (inside as f64 / (N * N * N) as f64).max(f64::MIN_POSITIVE) * spacing
            / self.slice_mm.max(f64::MIN_POSITIVE)
    }

    /// The observations of the markers among `blobs` in the scan of pose
    /// `pose` made at the commanded joint values `q`, or which marker is
    /// not there and why.
    pub fn observe(
        &self,
        pose: usize,
        q: &JointValues,
        blobs: &[Blob],
    ) -> Result<Vec<Observation>, FindError> {
        let expected = self.marker_volume();
        let candidates: Vec<Point3<f64>> = blobs
            .iter()
            .filter(|b| !b.at_edge && (0.3..=1.6).contains(&(b.volume_mm3 / expected)))
            .map(|b| b.centre)
            .collect();
        if candidates.len() > MAX_CANDIDATES {
            return Err(FindError::TooMany {
                pose,
                found: candidates.len(),
            });
        }
        let robot_mm = marker_positions(self.model, q).map(|p| p * 1e3);
        let best = self
            .best_assignment(&robot_mm, &candidates)
            .ok_or(FindError::TooFew {
                pose,
                found: candidates.len(),
                at_edge: blobs.iter().filter(|b| b.at_edge).count(),
                too_large: blobs
                    .iter()
                    .filter(|b| !b.at_edge && b.volume_mm3 > 1.6 * expected)
                    .count(),
            })?;
        if let Some(k) = best.iter().position(Option::is_none) {
            let fit = self
                .fit(&robot_mm, &candidates, &best)
                .expect("a winner fits");
            return Err(FindError::NotFound {
                pose,
                marker: self.model.markers[k].index,
                why: self.why_missing(&(fit * robot_mm[k]), blobs),
            });
        }
        Ok(best
            .iter()
            .enumerate()
            .map(|(k, c)| Observation {
                pose,
                joints: *q,
                marker: self.model.markers[k].index,
                mri: candidates[c.expect("all named")] / 1e3,
            })
            .collect())
    }

    /// The assignment of candidates to markers that names the most, each
    /// within the tolerance, with the least squared residual; none when
    /// fewer than 3 can be named.
    fn best_assignment(
        &self,
        robot_mm: &[Point3<f64>; MARKER_COUNT],
        candidates: &[Point3<f64>],
    ) -> Option<[Option<usize>; MARKER_COUNT]> {
        let mut best: Option<(usize, f64, [Option<usize>; MARKER_COUNT])> = None;
        let mut each = |a: &[Option<usize>; MARKER_COUNT]| {
            let named = a.iter().flatten().count();
            if named < 3 || best.is_some_and(|(n, _, _)| n > named) {
                return;
            }
            let Some(fit) = self.fit(robot_mm, candidates, a) else {
                return;
            };
            let residuals: Vec<f64> = (0..MARKER_COUNT)
                .filter_map(|k| a[k].map(|c| (candidates[c] - fit * robot_mm[k]).norm()))
                .collect();
            if residuals.iter().any(|r| *r > self.tolerance_mm()) {
                return;
            }
            let sse = residuals.iter().map(|r| r * r).sum::<f64>();
            if best.is_none_or(|(n, s, _)| named > n || sse < s) {
                best = Some((named, sse, *a));
            }
        };
        assignments(candidates.len(), &mut [None; MARKER_COUNT], 0, &mut each);
        best.map(|(_, _, a)| a)
    }

    /// The rigid fit of the named markers to their candidates.
    fn fit(
        &self,
        robot_mm: &[Point3<f64>; MARKER_COUNT],
        candidates: &[Point3<f64>],
        a: &[Option<usize>; MARKER_COUNT],
    ) -> Option<nalgebra::Isometry3<f64>> {
        let (robot, seen): (Vec<_>, Vec<_>) = (0..MARKER_COUNT)
            .filter_map(|k| a[k].map(|c| (robot_mm[k], candidates[c])))
            .unzip();
        register(&robot, &seen).ok()
    }

    /// Why no candidate lies at `at` (RAS, mm), where a marker should be.
    fn why_missing(&self, at: &Point3<f64>, blobs: &[Blob]) -> Why {
        let ijk = self
            .ras_from_ijk
            .try_inverse()
            .map(|m| m.transform_point(at))
            .unwrap_or(*at);
        let outside = (0..3).any(|a| ijk[a] < -0.5 || ijk[a] > self.size[a] as f64 - 0.5);
        let near = |b: &&Blob| (b.centre - at).norm() < 2.0 * self.radius_mm + self.tolerance_mm();
        if outside {
            Why::OutsideView
        } else if blobs.iter().filter(near).any(|b| b.at_edge) {
            Why::CutByView
        } else if blobs
            .iter()
            .filter(near)
            .any(|b| b.volume_mm3 > 1.6 * self.marker_volume())
        {
            Why::Merged
        } else {
            Why::Missing
        }
    }
}

/// Calls `each` with every injective assignment of `n` candidates (or none)
/// to the markers from `k` on.
fn assignments(
    n: usize,
    a: &mut [Option<usize>; MARKER_COUNT],
    k: usize,
    each: &mut impl FnMut(&[Option<usize>; MARKER_COUNT]),
) {
    if k == MARKER_COUNT {
        each(a);
        return;
    }
    for c in std::iter::once(None).chain((0..n).map(Some)) {
        if c.is_some() && a[..k].contains(&c) {
            continue;
        }
        a[k] = c;
        assignments(n, a, k + 1, each);
    }
    a[k] = None;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::s5_poses;
    use crate::imaging::{Acquisition, Plane, Shape, View, bright_blobs, render};
    use nalgebra::{Isometry3, Vector3};

    fn model() -> RobotModel {
        crate::model::shipped()
    }

    const ACQ: Acquisition = Acquisition {
        slice_mm: 1.0,
        signal: 240.0,
        background: 10.0,
        snr: 20.0,
    };

    /// The markers (RAS, mm) of pose `q` with the robot at `mri_from_robot`.
    fn truth(model: &RobotModel, ras: &Isometry3<f64>, q: &JointValues) -> [Point3<f64>; 4] {
        marker_positions(model, q).map(|p| ras * (p * 1e3))
    }

    fn scan(view: &View, markers: &[Point3<f64>; 4], seed: u64) -> Vec<Blob> {
        let shapes = markers.map(|centre| Shape::Sphere {
            centre,
            radius: 2.0,
        });
        let (m, n) = (view.ras_from_ijk(), view.size());
        bright_blobs(&render(&shapes, &m, n, &ACQ, seed), &m, n)
    }

    #[test]
    fn each_marker_is_named_within_a_fifth_of_a_millimetre_at_snr_20() {
        // The robot turned 30 degrees about a tilted axis and 80 mm away:
        // the markers' pattern alone names them, and each detected centre
        // lies within 0.2 mm of the true one (1 mm voxels, SNR 20).
        let model = model();
        let ras = Isometry3::new(
            Vector3::new(12.0, -80.0, 40.0),
            Vector3::new(0.3, -0.2, 0.4).normalize() * 30f64.to_radians(),
        );
        let poses = s5_poses(&model, 0.01);
        let home = truth(&model, &ras, &poses[0]);
        let centre = Point3::from(home.iter().map(|p| p.coords).sum::<Vector3<f64>>() / 4.0);
        let view = View {
            directions: Plane::Axial.directions(),
            pixel_mm: 1.0,
            spacing_mm: 1.0,
            fov_mm: [96.0, 96.0, 96.0],
            centre,
        };
        let (m, size) = (view.ras_from_ijk(), view.size());
        let finding = Finding {
            model: &model,
            radius_mm: 2.0,
            slice_mm: 1.0,
            ras_from_ijk: &m,
            size,
        };
        let mut worst: f64 = 0.0;
        for (pose, q) in poses.iter().enumerate() {
            let true_mm = truth(&model, &ras, q);
            let seen = finding
                .observe(pose, q, &scan(&view, &true_mm, pose as u64))
                .expect("all four found");
            assert_eq!(
                seen.iter().map(|o| o.marker).collect::<Vec<_>>(),
                [1, 2, 3, 4]
            );
            for o in &seen {
                worst = worst.max((o.mri * 1e3 - true_mm[o.marker as usize - 1]).norm());
            }
        }
        assert!(worst < 0.2, "worst {worst} mm");
    }

    #[test]
    fn a_marker_outside_or_across_the_field_of_view_is_named() {
        // The robot unrotated: marker 3 is the lowest (z = -50 mm in the
        // end effector, 20 mm below marker 2). A field of view whose lower
        // edge is 10 mm above it leaves it out; one whose edge passes
        // through its centre cuts it.
        let model = model();
        let ras = Isometry3::translation(0.0, 0.0, 100.0);
        let q = s5_poses(&model, 0.01)[0];
        let true_mm = truth(&model, &ras, &q);
        let lowest = true_mm[2].z;
        assert!(
            true_mm
                .iter()
                .take(2)
                .chain(true_mm.iter().skip(3))
                .all(|p| p.z > lowest + 15.0)
        );
        for (edge, why) in [(10.0, Why::OutsideView), (0.0, Why::CutByView)] {
            // Slices from `lowest + edge` up 100 mm.
            let view = View {
                directions: Plane::Axial.directions(),
                pixel_mm: 1.0,
                spacing_mm: 1.0,
                fov_mm: [120.0, 120.0, 100.0],
                centre: Point3::new(0.0, 0.0, lowest + edge + 49.5),
            };
            let (m, size) = (view.ras_from_ijk(), view.size());
            let finding = Finding {
                model: &model,
                radius_mm: 2.0,
                slice_mm: 1.0,
                ras_from_ijk: &m,
                size,
            };
            let got = finding.observe(0, &q, &scan(&view, &true_mm, 1));
            assert_eq!(
                got,
                Err(FindError::NotFound {
                    pose: 0,
                    marker: 3,
                    why
                })
            );
        }
    }
}
