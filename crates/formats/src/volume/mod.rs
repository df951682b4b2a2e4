//! Scanner volumes: a 3D grid of voxel values and the geometry that places
//! each voxel in the patient (the scanner's RAS frame, mm), read from and
//! written to NRRD ([`nrrd`], 3D Slicer's default format) or NIfTI-1
//! ([`nifti`]); [`read`] takes either by its name, [`Format`] names the one
//! written.
//!
//! The geometry is kept exactly as the file gives it: `ras_from_ijk` maps a
//! voxel index `(i, j, k)` (i fastest in memory) to its centre in RAS, mm;
//! its columns are the file's `space directions` (oblique ones included),
//! its translation the `space origin`. A file in LPS has its first two rows
//! negated, which is exact in floating point, and is written back in the
//! space it came in.

pub mod nifti;
pub mod nrrd;

use crate::problem::Located;
use nalgebra::{Matrix3, Matrix4, Point3, Vector3};

/// The format a volume is written in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    /// NRRD, gzip (`.nrrd`): the geometry to the last bit.
    #[default]
    Nrrd,
    /// NIfTI-1, gzip (`.nii.gz`): the geometry in 32-bit floats.
    Nifti,
}

impl Format {
    /// The file name's ending, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Nrrd => "nrrd",
            Format::Nifti => "nii.gz",
        }
    }

    /// `v` as a file of this format.
    pub fn to_bytes(self, v: &Volume) -> Vec<u8> {
        match self {
            Format::Nrrd => nrrd::to_bytes(v),
            Format::Nifti => nifti::to_bytes(v, true),
        }
    }
}

/// Reads the volume at `path`: NIfTI-1 for `.nii` and `.nii.gz`, else NRRD.
pub fn read(path: &std::path::Path) -> Result<Volume, Located> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if name.ends_with(".nii") || name.ends_with(".nii.gz") {
        nifti::read(path)
    } else {
        nrrd::read(path)
    }
}

/// The anatomical space a file's coordinates are written in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Space {
    /// Right, anterior, superior: the twin's MRI frame.
    Ras,
    /// Left, posterior, superior: DICOM's and ITK's.
    Lps,
}

/// The type of a voxel value on disk.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scalar {
    /// `signed char`.
    I8,
    /// `unsigned char`.
    U8,
    /// `short`.
    I16,
    /// `unsigned short`.
    U16,
    /// `int`.
    I32,
    /// `unsigned int`.
    U32,
    /// `float`.
    F32,
    /// `double`.
    F64,
}

impl Scalar {
    /// Bytes per value.
    pub fn bytes(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
}

/// A volume: its voxels (as `f32`, i fastest, then j, then k) and where
/// they are.
#[derive(Clone, Debug, PartialEq)]
pub struct Volume {
    size: [usize; 3],
    ras_from_ijk: Matrix4<f64>,
    space: Space,
    scalar: Scalar,
    voxels: Vec<f32>,
}

/// The largest volume read or made, voxels along i, j and k
/// ([`crate::limits::counts::VOLUME_SIZE`]).
pub use crate::limits::counts::VOLUME_SIZE;

impl Volume {
    /// A volume of `size` voxels placed by `ras_from_ijk` (an affine map:
    /// its 3x3 part the directions times the spacing, non-singular, its
    /// last row `0 0 0 1`), with `voxels` in i-fastest order, written back
    /// in `space` as `scalar`. `what` names the volume in a problem.
    pub fn new(
        what: &str,
        size: [usize; 3],
        ras_from_ijk: Matrix4<f64>,
        space: Space,
        scalar: Scalar,
        voxels: Vec<f32>,
    ) -> Result<Self, Located> {
        check_size(what, size)?;
        check_geometry(what, &ras_from_ijk)?;
        let n = size.iter().product::<usize>();
        if voxels.len() != n {
            return Err(Located::new(
                what,
                format!(
                    "{} voxel values for {} x {} x {} = {n} voxels",
                    voxels.len(),
                    size[0],
                    size[1],
                    size[2]
                ),
            )
            .in_field("sizes"));
        }
        Ok(Self {
            size,
            ras_from_ijk,
            space,
            scalar,
            voxels,
        })
    }

    /// Voxels along i, j, k.
    pub fn size(&self) -> [usize; 3] {
        self.size
    }

    /// Index to RAS, mm: each column a voxel step, the translation the
    /// centre of voxel `(0, 0, 0)`.
    pub fn ras_from_ijk(&self) -> &Matrix4<f64> {
        &self.ras_from_ijk
    }

    /// The space the file was (or will be) written in.
    pub fn space(&self) -> Space {
        self.space
    }

    /// The voxel type on disk.
    pub fn scalar(&self) -> Scalar {
        self.scalar
    }

    /// Every value, i fastest.
    pub fn voxels(&self) -> &[f32] {
        &self.voxels
    }

    /// The value at `(i, j, k)`.
    pub fn at(&self, [i, j, k]: [usize; 3]) -> f32 {
        self.voxels[i + self.size[0] * (j + self.size[1] * k)]
    }

    /// The spacing along i, j, k, mm (each direction's length).
    pub fn spacing(&self) -> [f64; 3] {
        let m = self.ras_from_ijk.fixed_view::<3, 3>(0, 0);
        [m.column(0).norm(), m.column(1).norm(), m.column(2).norm()]
    }

    /// The unit directions of i, j, k in RAS (the columns).
    pub fn directions(&self) -> Matrix3<f64> {
        let mut d: Matrix3<f64> = self.ras_from_ijk.fixed_view::<3, 3>(0, 0).into();
        for (c, s) in self.spacing().into_iter().enumerate() {
            d.column_mut(c).unscale_mut(s);
        }
        d
    }

    /// The centre of voxel `(0, 0, 0)` in RAS, mm.
    pub fn origin(&self) -> Point3<f64> {
        Point3::from(self.ras_from_ijk.fixed_view::<3, 1>(0, 3).into_owned())
    }

    /// Where the continuous index `ijk` is in RAS, mm.
    pub fn ras(&self, ijk: Vector3<f64>) -> Point3<f64> {
        self.ras_from_ijk.transform_point(&Point3::from(ijk))
    }
}

/// Each extent at least 1 and at most [`VOLUME_SIZE`]'s.
fn check_size(what: &str, size: [usize; 3]) -> Result<(), Located> {
    let bad = |p: String| Err(Located::new(what, p).in_field("sizes"));
    if size.contains(&0) {
        return bad(format!(
            "{size:?}: a volume has at least one voxel along each axis"
        ));
    }
    if size.iter().zip(VOLUME_SIZE).any(|(n, max)| *n > max) {
        return bad(format!(
            "{} x {} x {} voxels: at most {} x {} x {} are read (a clinical scan is 256 x 256 x tens; a larger one is refused before its data are read)",
            size[0], size[1], size[2], VOLUME_SIZE[0], VOLUME_SIZE[1], VOLUME_SIZE[2]
        ));
    }
    Ok(())
}

/// Every entry finite, no direction of zero length, the directions not in
/// one plane, the last row `0 0 0 1`.
fn check_geometry(what: &str, m: &Matrix4<f64>) -> Result<(), Located> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(
            Located::new(what, "a direction or the origin is not a finite number")
                .in_field("space directions"),
        );
    }
    let d = m.fixed_view::<3, 3>(0, 0);
    let lengths: Vec<f64> = (0..3).map(|c| d.column(c).norm()).collect();
    if let Some(c) = lengths.iter().position(|l| *l <= 0.0) {
        return Err(Located::new(
            what,
            format!("axis {c}'s direction has zero length: no spacing"),
        )
        .in_field("space directions"));
    }
    // The volume of the unit directions' parallelepiped: 1 when
    // orthogonal, 0 when in one plane.
    let unit_det = d.determinant() / (lengths[0] * lengths[1] * lengths[2]);
    // Directions so long that their norms overflow make a NaN: refused too.
    if unit_det.is_nan() || unit_det.abs() < 1e-6 || lengths.iter().any(|l| !l.is_finite()) {
        return Err(Located::new(
            what,
            "the three directions lie in one plane (a singular matrix): the voxels have no place",
        )
        .in_field("space directions"));
    }
    if m.fixed_view::<1, 4>(3, 0) != nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0) {
        return Err(
            Located::new(what, "not an affine map (last row 0 0 0 1)").in_field("space directions")
        );
    }
    Ok(())
}
