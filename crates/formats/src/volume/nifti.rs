//! NIfTI-1 (`.nii`, `.nii.gz`; <https://nifti.nimh.nih.gov/nifti-1/>), read
//! with the `nifti` crate. Its world coordinates are RAS already: the
//! voxels' place is the `sform` when `sform_code` says it is set, else the
//! `qform` (a quaternion, the voxel sizes and `qfac`), computed here as the
//! standard gives it, each checked; a file with neither is refused, since
//! its voxels have no place in the patient. `scl_slope` and `scl_inter`
//! rescale the values.

use super::{Scalar, Space, Volume};
use crate::problem::Located;
use nalgebra::{Matrix3, Matrix4, Vector3};
use nifti::{InMemNiftiVolume, NiftiHeader, NiftiType};
use std::io::Read;
use std::path::Path;

/// Reads the NIfTI-1 file at `path` (gzip when it is).
pub fn read(path: &Path) -> Result<Volume, Located> {
    let what = path.display().to_string();
    let bad = |field: &str, problem: String| Located::new(&what, problem).in_field(field);
    let bytes =
        std::fs::read(path).map_err(|e| Located::new(&what, format!("cannot be read: {e}")))?;
    let gz = bytes.starts_with(&[0x1f, 0x8b]);
    let open = || -> Box<dyn Read + '_> {
        if gz {
            Box::new(flate2::read::MultiGzDecoder::new(&bytes[..]))
        } else {
            Box::new(&bytes[..])
        }
    };
    // The header alone first: a volume too large is refused before its
    // data are inflated.
    let header = NiftiHeader::from_reader(open())
        .map_err(|e| Located::new(&what, format!("not a NIfTI-1 file: {e}")))?;
    let size = size_of(&header).map_err(|p| bad("dim", p))?;
    super::check_size(&what, size)?;
    let scalar = scalar(&header).map_err(|p| bad("datatype", p))?;
    let ras_from_ijk = placement(&header).map_err(|(field, p)| bad(field, p))?;
    let n: usize = size.iter().product();
    let data =
        voxel_bytes(&header, open(), size, scalar.bytes()).map_err(|(field, p)| match field {
            Some(field) => bad(field, p),
            None => Located::new(&what, p),
        })?;
    let volume = InMemNiftiVolume::from_reader(&data[..], &header)
        .map_err(|e| Located::new(&what, format!("its voxels cannot be read: {e}")))?;
    let values = values(volume, scalar)
        .map_err(|e| Located::new(&what, format!("its voxels cannot be read: {e}")))?;
    if values.len() < n {
        return Err(bad(
            "dim",
            format!(
                "{} x {} x {} voxels, the data hold {}",
                size[0],
                size[1],
                size[2],
                values.len()
            ),
        ));
    }
    let (voxels, rescaled) = rescale(&header, &values[..n]);
    // Rescaled values are no longer the type's integers.
    let scalar = if rescaled { Scalar::F32 } else { scalar };
    Volume::new(&what, size, ras_from_ijk, Space::Ras, scalar, voxels)
}

/// The bytes of `size` voxels of `per_voxel` bytes, which start at
/// `vox_offset` (after the header and any extensions), read from `stream` no
/// further than they reach; the field that is wrong, if a field is.
fn voxel_bytes(
    header: &NiftiHeader,
    stream: impl Read,
    size: [usize; 3],
    per_voxel: usize,
) -> Result<Vec<u8>, (Option<&'static str>, String)> {
    let bytes = size.iter().product::<usize>() * per_voxel;
    let offset = header.vox_offset;
    if !(offset.is_finite() && offset >= 352.0 && offset.fract() == 0.0) {
        return Err((
            Some("vox_offset"),
            format!("{offset}: a whole number of bytes, at least 352 (the header's size)"),
        ));
    }
    let offset = offset as usize;
    let mut raw = Vec::new();
    stream
        .take((offset + bytes) as u64)
        .read_to_end(&mut raw)
        .map_err(|e| {
            (
                None,
                format!("its voxels cannot be read (truncated or damaged): {e}"),
            )
        })?;
    let data = raw.get(offset..).unwrap_or_default();
    if data.len() < bytes {
        return Err((
            Some("dim"),
            format!(
                "{} x {} x {} voxels of {per_voxel} bytes from byte {offset}; the file holds {}",
                size[0],
                size[1],
                size[2],
                data.len()
            ),
        ));
    }
    Ok(data.to_vec())
}

/// The voxels' values as `scalar`, converted to `f32`.
fn values(volume: InMemNiftiVolume, scalar: Scalar) -> nifti::Result<Vec<f32>> {
    match scalar {
        Scalar::U8 => typed::<u8>(volume),
        Scalar::I8 => typed::<i8>(volume),
        Scalar::U16 => typed::<u16>(volume),
        Scalar::I16 => typed::<i16>(volume),
        Scalar::U32 => typed::<u32>(volume),
        Scalar::I32 => typed::<i32>(volume),
        Scalar::F32 => typed::<f32>(volume),
        Scalar::F64 => typed::<f64>(volume),
    }
}

/// `values` through `scl_slope` and `scl_inter` when they rescale (a slope
/// of 0 or the identity does not), and whether they did.
fn rescale(header: &NiftiHeader, values: &[f32]) -> (Vec<f32>, bool) {
    let (slope, inter) = (header.scl_slope as f64, header.scl_inter as f64);
    let rescaled =
        slope != 0.0 && slope.is_finite() && inter.is_finite() && (slope, inter) != (1.0, 0.0);
    if rescaled {
        let v = values
            .iter()
            .map(|v| (*v as f64 * slope + inter) as f32)
            .collect();
        (v, true)
    } else {
        (values.to_vec(), false)
    }
}

fn typed<T: nifti::DataElement + Into<f64>>(v: nifti::InMemNiftiVolume) -> nifti::Result<Vec<f32>> {
    Ok(v.into_nifti_typed_data::<T>()?
        .into_iter()
        .map(|x| x.into() as f32)
        .collect())
}

/// `dim`: three spatial axes (a fourth of length 1 is a 3D volume too).
fn size_of(h: &NiftiHeader) -> Result<[usize; 3], String> {
    let rank = h.dim[0] as usize;
    if !(3..=7).contains(&rank) {
        return Err(format!("dim[0] = {rank}: a scan here has three axes"));
    }
    if h.dim[4..=rank.max(3)].iter().any(|d| *d > 1) {
        return Err(format!(
            "{:?}: a volume over time or with components; one 3D volume is read",
            &h.dim[1..=rank]
        ));
    }
    Ok([h.dim[1] as usize, h.dim[2] as usize, h.dim[3] as usize])
}

fn scalar(h: &NiftiHeader) -> Result<Scalar, String> {
    let s = scalar_of(h)?;
    // The crate sizes the data by `bitpix`: it must be the type's.
    if h.bitpix as usize != 8 * s.bytes() {
        return Err(format!(
            "{} with bitpix {}: the type has {} bits",
            h.datatype,
            h.bitpix,
            8 * s.bytes()
        ));
    }
    Ok(s)
}

fn scalar_of(h: &NiftiHeader) -> Result<Scalar, String> {
    Ok(match h.data_type() {
        Ok(NiftiType::Uint8) => Scalar::U8,
        Ok(NiftiType::Int8) => Scalar::I8,
        Ok(NiftiType::Uint16) => Scalar::U16,
        Ok(NiftiType::Int16) => Scalar::I16,
        Ok(NiftiType::Uint32) => Scalar::U32,
        Ok(NiftiType::Int32) => Scalar::I32,
        Ok(NiftiType::Float32) => Scalar::F32,
        Ok(NiftiType::Float64) => Scalar::F64,
        _ => {
            return Err(format!(
                "{}: not a voxel type read here: (un)signed 8-, 16- or 32-bit integers, float or double",
                h.datatype
            ));
        }
    })
}

/// Index to RAS: the sform if set, else the qform; the field that is wrong otherwise.
fn placement(h: &NiftiHeader) -> Result<Matrix4<f64>, (&'static str, String)> {
    let mut sform = None;
    if h.sform_code > 0 {
        let rows = [h.srow_x, h.srow_y, h.srow_z];
        let mut m = Matrix4::identity();
        for (r, row) in rows.iter().enumerate() {
            for c in 0..4 {
                m[(r, c)] = row[c] as f64;
            }
        }
        // A usable sform wins; an unusable one gives way to the qform, as
        // the standard's reference reader does.
        match super::check_geometry("", &m) {
            Ok(()) => return Ok(m),
            Err(e) => sform = Some(e.problem),
        }
    }
    if h.qform_code > 0 {
        return qform(h);
    }
    if let Some(problem) = sform {
        return Err((
            "srow_x",
            format!("the sform (srow_x, srow_y, srow_z): {problem}; and no qform"),
        ));
    }
    Err((
        "qform_code",
        "0, and sform_code 0: the file does not say where its voxels are in the patient (save it with its orientation)".into(),
    ))
}

/// The qform of NIfTI-1: rotation from the quaternion `(a, b, c, d)` with
/// `a = sqrt(1 - b^2 - c^2 - d^2)`, columns scaled by `pixdim[1..4]`, the
/// third by `qfac = pixdim[0]` (`+-1`; 0 read as 1), offset `qoffset`.
fn qform(h: &NiftiHeader) -> Result<Matrix4<f64>, (&'static str, String)> {
    let (b, c, d) = (h.quatern_b as f64, h.quatern_c as f64, h.quatern_d as f64);
    let s = b * b + c * c + d * d;
    if !s.is_finite() || s > 1.0 + 1e-6 {
        return Err((
            "quatern_b",
            format!("({b}, {c}, {d}) is not the vector part of a unit quaternion"),
        ));
    }
    let a = (1.0 - s).max(0.0).sqrt();
    let r = Matrix3::new(
        a * a + b * b - c * c - d * d,
        2.0 * (b * c - a * d),
        2.0 * (b * d + a * c),
        2.0 * (b * c + a * d),
        a * a + c * c - b * b - d * d,
        2.0 * (c * d - a * b),
        2.0 * (b * d - a * c),
        2.0 * (c * d + a * b),
        a * a + d * d - c * c - b * b,
    );
    let q = h.pixdim[0];
    let qfac = if q == 0.0 || q == 1.0 {
        1.0
    } else if q == -1.0 {
        -1.0
    } else {
        return Err(("pixdim", format!("pixdim[0] (qfac) is {q}: 1 or -1")));
    };
    let spacing = Vector3::new(
        h.pixdim[1] as f64,
        h.pixdim[2] as f64,
        h.pixdim[3] as f64 * qfac,
    );
    if spacing.iter().any(|v| !v.is_finite() || *v == 0.0)
        || h.pixdim[1..4].iter().any(|v| *v < 0.0)
    {
        return Err((
            "pixdim",
            format!("voxel sizes {:?}: each a positive number", &h.pixdim[1..4]),
        ));
    }
    let mut m = Matrix4::identity();
    for col in 0..3 {
        for row in 0..3 {
            m[(row, col)] = r[(row, col)] * spacing[col];
        }
    }
    m[(0, 3)] = h.quatern_x as f64;
    m[(1, 3)] = h.quatern_y as f64;
    m[(2, 3)] = h.quatern_z as f64;
    Ok(m)
}

/// The volume as a NIfTI-1 file (`n+1`, one file), its voxels 32-bit
/// floats, little-endian, gzip when `gzip`. The place is written twice, as
/// the standard's readers expect: the sform (`sform_code` 1, scanner) holds
/// `ras_from_ijk` as it is, the qform (`qform_code` 1) its rotation as a
/// quaternion with the voxel sizes and `qfac`. NIfTI keeps them in 32-bit
/// floats, so the geometry comes back to about 1e-7 of itself, not to the
/// last bit as NRRD's text does.
pub fn to_bytes(v: &Volume, gzip: bool) -> Vec<u8> {
    let mut h = vec![0u8; 352];
    let put_i16 = |h: &mut [u8], at: usize, x: i16| h[at..at + 2].copy_from_slice(&x.to_le_bytes());
    let put_f32 =
        |h: &mut [u8], at: usize, x: f64| h[at..at + 4].copy_from_slice(&(x as f32).to_le_bytes());
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    h[38] = b'r';
    let size = v.size();
    let dim = [3, size[0], size[1], size[2], 1, 1, 1, 1];
    for (n, d) in dim.iter().enumerate() {
        put_i16(&mut h, 40 + 2 * n, *d as i16);
    }
    put_i16(&mut h, 70, 16); // float32
    put_i16(&mut h, 72, 32);
    let m = v.ras_from_ijk();
    let spacing = v.spacing();
    let mut rotation = v.directions();
    // qfac: a left-handed grid's third axis is stored flipped.
    let qfac = if rotation.determinant() < 0.0 {
        -1.0
    } else {
        1.0
    };
    rotation.column_mut(2).scale_mut(qfac);
    let pixdim = [qfac, spacing[0], spacing[1], spacing[2], 1.0, 1.0, 1.0, 1.0];
    for (n, p) in pixdim.iter().enumerate() {
        put_f32(&mut h, 76 + 4 * n, *p);
    }
    put_f32(&mut h, 108, 352.0); // vox_offset
    put_f32(&mut h, 112, 1.0); // scl_slope
    h[123] = 2; // xyzt_units: mm
    put_i16(&mut h, 252, 1); // qform_code: scanner
    put_i16(&mut h, 254, 1); // sform_code: scanner
    // The nearest rotation (a bounded iteration: a grid whose directions
    // are not at right angles has none exactly).
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_eps(
        &rotation,
        1e-12,
        100,
        nalgebra::Rotation3::identity(),
    ));
    // The standard's a = w >= 0.
    let q = if q.w < 0.0 {
        -q.into_inner()
    } else {
        q.into_inner()
    };
    for (n, x) in [q.i, q.j, q.k, m[(0, 3)], m[(1, 3)], m[(2, 3)]]
        .iter()
        .enumerate()
    {
        put_f32(&mut h, 256 + 4 * n, *x);
    }
    for r in 0..3 {
        for c in 0..4 {
            put_f32(&mut h, 280 + 16 * r + 4 * c, m[(r, c)]);
        }
    }
    h[344..348].copy_from_slice(b"n+1\0");
    h.reserve(v.voxels().len() * 4);
    for x in v.voxels() {
        h.extend(x.to_le_bytes());
    }
    if !gzip {
        return h;
    }
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut gz, &h).expect("writing to memory cannot fail");
    gz.finish().expect("writing to memory cannot fail")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A NIfTI-1 single file written byte by byte from the standard's
    /// layout (not by the crate that reads it): 4 x 3 x 2 unsigned shorts,
    /// voxel (i, j, k) holding i + 10 j + 100 k.
    fn file(qform_code: i16, sform_code: i16, quatern: [f32; 3], pixdim: [f32; 4]) -> Vec<u8> {
        let mut h = vec![0u8; 352];
        let put = |h: &mut Vec<u8>, at: usize, b: &[u8]| h[at..at + b.len()].copy_from_slice(b);
        put(&mut h, 0, &348i32.to_le_bytes());
        for (i, d) in [3i16, 4, 3, 2, 1, 1, 1, 1].iter().enumerate() {
            put(&mut h, 40 + 2 * i, &d.to_le_bytes());
        }
        put(&mut h, 70, &512i16.to_le_bytes()); // uint16
        put(&mut h, 72, &16i16.to_le_bytes());
        for (i, p) in pixdim.iter().enumerate() {
            put(&mut h, 76 + 4 * i, &p.to_le_bytes());
        }
        put(&mut h, 108, &352f32.to_le_bytes());
        put(&mut h, 252, &qform_code.to_le_bytes());
        put(&mut h, 254, &sform_code.to_le_bytes());
        for (i, q) in quatern.iter().chain(&[10.0f32, 20.0, 30.0]).enumerate() {
            put(&mut h, 256 + 4 * i, &q.to_le_bytes());
        }
        // srow: 2 mm along x, 3 along y, 4 along z, origin (-1, -2, -3).
        for (r, row) in [
            [2.0f32, 0.0, 0.0, -1.0],
            [0.0, 3.0, 0.0, -2.0],
            [0.0, 0.0, 4.0, -3.0],
        ]
        .iter()
        .enumerate()
        {
            for (c, v) in row.iter().enumerate() {
                put(&mut h, 280 + 16 * r + 4 * c, &v.to_le_bytes());
            }
        }
        put(&mut h, 344, b"n+1\0");
        for k in 0..2u16 {
            for j in 0..3u16 {
                for i in 0..4u16 {
                    h.extend((i + 10 * j + 100 * k).to_le_bytes());
                }
            }
        }
        h
    }

    fn read_bytes(name: &str, bytes: &[u8]) -> Result<Volume, Located> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        super::super::read(&path).map_err(|e| Located {
            file: name.into(),
            ..e
        })
    }

    #[test]
    fn the_qform_places_the_voxels_as_the_standard_says() {
        // 90 degrees about z: (a, b, c, d) = (cos 45, 0, 0, sin 45).
        let s = std::f32::consts::FRAC_1_SQRT_2;
        let v = read_bytes("q.nii", &file(1, 0, [0.0, 0.0, s], [1.0, 0.7, 0.8, 2.4])).unwrap();
        assert_eq!(v.size(), [4, 3, 2]);
        assert_eq!(v.at([3, 2, 1]), 123.0);
        // By hand: i (0.7 mm) turns to +y, j (0.8 mm) to -x.
        let p = v.ras(Vector3::new(1.0, 1.0, 1.0));
        let expect = [10.0 - 0.8, 20.0 + 0.7, 30.0 + 2.4];
        for a in 0..3 {
            assert!(
                (p[a] - expect[a]).abs() < 1e-5,
                "{a}: {} vs {}",
                p[a],
                expect[a]
            );
        }
        // qfac -1 turns k around.
        let v = read_bytes("q.nii", &file(1, 0, [0.0, 0.0, s], [-1.0, 0.7, 0.8, 2.4])).unwrap();
        assert!((v.ras(Vector3::new(0.0, 0.0, 1.0))[2] - (30.0 - 2.4)).abs() < 1e-5);
        // The sform, when set, wins; gzip reads alike.
        let sform = file(1, 2, [0.0, 0.0, s], [1.0, 0.7, 0.8, 2.4]);
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        std::io::Write::write_all(&mut gz, &sform).unwrap();
        let v = read_bytes("s.nii.gz", &gz.finish().unwrap()).unwrap();
        let p = v.ras(Vector3::new(1.0, 1.0, 1.0));
        assert_eq!([p.x, p.y, p.z], [1.0, 1.0, 1.0]);
        assert_eq!(v.at([1, 2, 1]), 121.0);
    }

    #[test]
    fn a_nifti_without_a_place_or_with_a_bad_one_is_refused_naming_the_field() {
        let e = read_bytes("n.nii", &file(0, 0, [0.0; 3], [1.0, 0.7, 0.8, 2.4])).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("n.nii: field 'qform_code': 0, and sform_code 0"),
            "{e}"
        );
        let e =
            read_bytes("n.nii", &file(1, 0, [0.9, 0.9, 0.0], [1.0, 0.7, 0.8, 2.4])).unwrap_err();
        assert!(e.to_string().contains("field 'quatern_b'"), "{e}");
        let e = read_bytes("n.nii", &file(1, 0, [0.0; 3], [1.0, 0.7, f32::NAN, 2.4])).unwrap_err();
        assert!(e.to_string().contains("field 'pixdim'"), "{e}");
        let e = read_bytes("n.nii", &file(1, 0, [0.0; 3], [0.5, 0.7, 0.8, 2.4])).unwrap_err();
        assert!(e.to_string().contains("pixdim[0] (qfac) is 0.5"), "{e}");
        // bitpix that is not the type's (the crate would size the data by it).
        let mut b = file(1, 0, [0.0; 3], [1.0, 0.7, 0.8, 2.4]);
        b[72..74].copy_from_slice(&8i16.to_le_bytes());
        let e = read_bytes("n.nii", &b).unwrap_err();
        assert!(
            e.to_string()
                .contains("field 'datatype': 512 with bitpix 8"),
            "{e}"
        );
        // The voxels where vox_offset says, after padding.
        let mut b = file(1, 0, [0.0; 3], [1.0, 0.7, 0.8, 2.4]);
        b[108..112].copy_from_slice(&356f32.to_le_bytes());
        b.splice(352..352, [9u8; 4]);
        assert_eq!(read_bytes("p.nii", &b).unwrap().at([3, 2, 1]), 123.0);
        // An unusable sform gives way to the qform.
        let mut b = file(1, 2, [0.0; 3], [1.0, 0.7, 0.8, 2.4]);
        b[280..328].fill(0);
        let v = read_bytes("z.nii", &b).unwrap();
        assert!((v.spacing()[0] - 0.7).abs() < 1e-6);
        let mut cut = file(1, 0, [0.0; 3], [1.0, 0.7, 0.8, 2.4]);
        cut.truncate(360);
        let e = read_bytes("n.nii", &cut).unwrap_err();
        assert!(e.to_string().starts_with("n.nii: "), "{e}");
    }

    #[test]
    fn a_volume_written_comes_back_by_its_sform_and_by_its_qform_alone() {
        // An oblique, left-handed grid (30 degrees about z, then the third
        // axis flipped: qfac -1), 0.7 x 0.8 x 2.4 mm voxels. Read back by
        // the sform, and with the sform's code cleared by the qform alone
        // (the quaternion decoded by the standard's formula, `qform`), both
        // within 1e-4 mm of the grid (32-bit floats of values about 100),
        // the voxels exact.
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let mut m = Matrix4::identity();
        let cols = [
            [c * 0.7, s * 0.7, 0.0],
            [-s * 0.8, c * 0.8, 0.0],
            [0.0, 0.0, -2.4],
        ];
        for (col, v) in cols.iter().enumerate() {
            for r in 0..3 {
                m[(r, col)] = v[r];
            }
        }
        m[(0, 3)] = -85.8;
        m[(1, 3)] = 123.7;
        m[(2, 3)] = -21.3;
        let voxels: Vec<f32> = (0..4 * 3 * 2).map(|n| n as f32 * 1.5 - 3.0).collect();
        let v = Volume::new("v", [4, 3, 2], m, Space::Ras, Scalar::F32, voxels.clone()).unwrap();
        for gzip in [false, true] {
            let mut bytes = to_bytes(&v, gzip);
            let name = if gzip { "v.nii.gz" } else { "v.nii" };
            let back = read_bytes(name, &bytes).unwrap();
            assert_eq!(back.size(), [4, 3, 2]);
            assert_eq!(back.voxels(), &voxels[..]);
            let off = (back.ras_from_ijk() - m).abs().max();
            assert!(off < 1e-4, "sform: {off}");
            if !gzip {
                bytes[254..256].copy_from_slice(&0i16.to_le_bytes());
                let q = read_bytes(name, &bytes).unwrap();
                let off = (q.ras_from_ijk() - m).abs().max();
                assert!(off < 1e-4, "qform: {off}");
            }
        }
    }
}
