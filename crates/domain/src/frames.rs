//! Named rigid transforms in f64 (docs/model.md S1 and section 3).
//!
//! A [`Transform`] is `a_from_b`: it maps coordinates given in frame `b` to
//! coordinates in frame `a`, so composition reads right to left:
//! `a_from_c = a_from_b * b_from_c`. A [`FrameGraph`] holds a tree of such
//! transforms and answers any `a_from_b` by composing and inverting along the
//! tree; nothing else in the crate multiplies matrices by hand.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;
use std::fmt;

/// How far from orthonormal a given rotation matrix may be
/// (`max |R^T R - I|`): six printed decimals are off by up to 5e-7 each.
pub const RIGID_TOLERANCE: f64 = 1e-5;

/// A named coordinate frame of the twin.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Frame {
    /// The MRI scanner frame, RAS (x right, y anterior, z superior).
    Mri,
    /// The frame of the fiducial marker set (the course notes' F_mark).
    Marker,
    /// The robot frame: `base_link` of the URDF.
    Robot,
    /// The translating carriage.
    Carriage,
    /// The rotating 30 mm end effector.
    EndEffector,
    /// The needle link (origin on the needle axis).
    Needle,
    /// The needle tip.
    NeedleTip,
    /// Fiducial marker `k` (1-based, as in the URDF's `marker_k`).
    MarkerPoint(u8),
}

impl fmt::Display for Frame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Frame::Mri => write!(f, "mri"),
            Frame::Marker => write!(f, "marker"),
            Frame::Robot => write!(f, "robot"),
            Frame::Carriage => write!(f, "carriage"),
            Frame::EndEffector => write!(f, "end_effector"),
            Frame::Needle => write!(f, "needle"),
            Frame::NeedleTip => write!(f, "needle_tip"),
            Frame::MarkerPoint(k) => write!(f, "marker_{k}"),
        }
    }
}

/// Composition or look-up of frames that do not chain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// `a_from_b * c_from_d` with `b != c`.
    #[error("cannot compose {left_to}_from_{left_from} with {right_to}_from_{right_from}")]
    Mismatch {
        /// Target frame of the left factor.
        left_to: Frame,
        /// Source frame of the left factor.
        left_from: Frame,
        /// Target frame of the right factor.
        right_to: Frame,
        /// Source frame of the right factor.
        right_from: Frame,
    },
    /// A frame that the graph does not hold.
    #[error("frame '{0}' is not in the frame graph")]
    Unknown(Frame),
    /// A frame added twice to the graph.
    #[error("frame '{0}' is already in the frame graph")]
    Duplicate(Frame),
}

/// A rigid transform `to_from_from` in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// The frame the transform maps into (`a` of `a_from_b`).
    pub to: Frame,
    /// The frame the transform maps from (`b` of `a_from_b`).
    pub from: Frame,
    /// The isometry itself, metres.
    pub iso: Isometry3<f64>,
}

impl Transform {
    /// `to_from_from` from an isometry.
    pub fn new(to: Frame, from: Frame, iso: Isometry3<f64>) -> Self {
        Self { to, from, iso }
    }

    /// The identity, from a frame to itself.
    pub fn identity(frame: Frame) -> Self {
        Self::new(frame, frame, Isometry3::identity())
    }

    /// `to_from_from` from a translation (metres) and a rotation.
    pub fn from_parts(
        to: Frame,
        from: Frame,
        translation_m: Vector3<f64>,
        rotation: UnitQuaternion<f64>,
    ) -> Self {
        Self::new(
            to,
            from,
            Isometry3::from_parts(Translation3::from(translation_m), rotation),
        )
    }

    /// `to_from_from` from a 4x4 homogeneous matrix given by rows, its
    /// translation in millimetres, checked as rigid: finite, the last row
    /// `0 0 0 1`, the rotation part orthonormal to [`RIGID_TOLERANCE`] (a
    /// matrix printed to six decimals passes) with determinant +1 (no
    /// mirror). What passes is snapped to the nearest rotation. The error
    /// says what is wrong, in words.
    pub fn from_matrix_mm(to: Frame, from: Frame, rows: &[[f64; 4]; 4]) -> Result<Self, String> {
        Self::from_matrix_mm_within(to, from, rows, RIGID_TOLERANCE)
    }

    /// [`Transform::from_matrix_mm`] with the rotation orthonormal to
    /// `tolerance` instead (an OpenIGTLink matrix travels as f32).
    pub fn from_matrix_mm_within(
        to: Frame,
        from: Frame,
        rows: &[[f64; 4]; 4],
        tolerance: f64,
    ) -> Result<Self, String> {
        if let Some((r, c)) = (0..4)
            .flat_map(|r| (0..4).map(move |c| (r, c)))
            .find(|&(r, c)| !rows[r][c].is_finite())
        {
            return Err(format!(
                "row {}, column {} is not a finite number",
                r + 1,
                c + 1
            ));
        }
        if rows[3] != [0.0, 0.0, 0.0, 1.0] {
            return Err(format!(
                "the last row must be 0, 0, 0, 1 (a rigid transform), got {:?}",
                rows[3]
            ));
        }
        let r = Matrix3::from_fn(|i, j| rows[i][j]);
        let off = (r.transpose() * r - Matrix3::identity()).abs().max();
        if off > tolerance {
            return Err(format!(
                "the rotation part is not orthonormal: R^T R differs from the identity by {off:.2e} (at most {tolerance:e}); scaling or shear is not a rigid transform"
            ));
        }
        if r.determinant() < 0.0 {
            return Err(
                "the rotation part has determinant -1: a mirror, not a rotation (a right-handed frame became left-handed)"
                    .into(),
            );
        }
        // The nearest rotation (polar decomposition by SVD).
        let svd = r.svd(true, true);
        let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
            return Err("the rotation part cannot be decomposed".into());
        };
        let rotation =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(u * v_t));
        let t = Vector3::new(rows[0][3], rows[1][3], rows[2][3]) / 1e3;
        Ok(Self::from_parts(to, from, t, rotation))
    }

    /// The 4x4 homogeneous matrix by rows, translation in millimetres.
    pub fn to_matrix_mm(&self) -> [[f64; 4]; 4] {
        let m = self.iso.to_homogeneous();
        let mut out = [[0.0; 4]; 4];
        for (r, row) in out.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = if c == 3 && r < 3 {
                    m[(r, c)] * 1e3
                } else {
                    m[(r, c)]
                };
            }
        }
        out
    }

    /// `b_from_a` from `a_from_b`.
    pub fn inverse(&self) -> Self {
        Self::new(self.from, self.to, self.iso.inverse())
    }

    /// `a_from_c = self * rhs` where `self` is `a_from_b` and `rhs` is `b_from_c`.
    pub fn compose(&self, rhs: &Transform) -> Result<Transform, FrameError> {
        if self.from != rhs.to {
            return Err(FrameError::Mismatch {
                left_to: self.to,
                left_from: self.from,
                right_to: rhs.to,
                right_from: rhs.from,
            });
        }
        Ok(Self::new(self.to, rhs.from, self.iso * rhs.iso))
    }

    /// Maps a point given in `from` to `to` coordinates.
    pub fn apply(&self, p: &Point3<f64>) -> Point3<f64> {
        self.iso.transform_point(p)
    }

    /// Maps a direction given in `from` to `to` coordinates.
    pub fn apply_vector(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.iso.transform_vector(v)
    }

    /// The origin of `from`, in `to` coordinates (metres).
    pub fn origin(&self) -> Point3<f64> {
        Point3::from(self.iso.translation.vector)
    }
}

impl std::ops::Mul for Transform {
    type Output = Transform;
    /// Composition; frames that do not chain are a programming error here,
    /// use [`Transform::compose`] where they come from input.
    fn mul(self, rhs: Transform) -> Transform {
        match self.compose(&rhs) {
            Ok(t) => t,
            Err(e) => panic!("{e}"),
        }
    }
}

/// The course notes' chain (S1): `robot_from_mri = robot_from_marker * marker_from_mri`.
pub fn robot_from_mri(
    robot_from_marker: &Transform,
    marker_from_mri: &Transform,
) -> Result<Transform, FrameError> {
    robot_from_marker.compose(marker_from_mri)
}

/// A tree of named frames, each stored as `parent_from_child`.
#[derive(Clone, Debug)]
pub struct FrameGraph {
    root: Frame,
    // (child, parent_from_child); small, so a vector beats a map.
    edges: Vec<Transform>,
}

impl FrameGraph {
    /// A graph holding only its root frame.
    pub fn new(root: Frame) -> Self {
        Self {
            root,
            edges: Vec::new(),
        }
    }

    /// The root frame.
    pub fn root(&self) -> Frame {
        self.root
    }

    /// Adds frame `t.from` below `t.to`, with `t` as `parent_from_child`.
    pub fn insert(&mut self, parent_from_child: Transform) -> Result<(), FrameError> {
        let child = parent_from_child.from;
        if child == self.root || self.edges.iter().any(|e| e.from == child) {
            return Err(FrameError::Duplicate(child));
        }
        if !self.contains(parent_from_child.to) {
            return Err(FrameError::Unknown(parent_from_child.to));
        }
        self.edges.push(parent_from_child);
        Ok(())
    }

    /// Whether the graph holds `frame`.
    pub fn contains(&self, frame: Frame) -> bool {
        frame == self.root || self.edges.iter().any(|e| e.from == frame)
    }

    /// Every frame of the graph, root first, in insertion order.
    pub fn frames(&self) -> impl Iterator<Item = Frame> + '_ {
        std::iter::once(self.root).chain(self.edges.iter().map(|e| e.from))
    }

    fn root_from(&self, frame: Frame) -> Result<Transform, FrameError> {
        let mut acc = Transform::identity(frame);
        let mut current = frame;
        while current != self.root {
            let edge = self
                .edges
                .iter()
                .find(|e| e.from == current)
                .ok_or(FrameError::Unknown(current))?;
            acc = edge.compose(&acc)?;
            current = edge.to;
        }
        Ok(acc)
    }

    /// `a_from_b`, composed and inverted along the tree.
    pub fn get(&self, a: Frame, b: Frame) -> Result<Transform, FrameError> {
        let root_from_a = self.root_from(a)?;
        let root_from_b = self.root_from(b)?;
        root_from_a.inverse().compose(&root_from_b)
    }
}
