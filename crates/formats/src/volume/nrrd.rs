//! NRRD (teem's "nearly raw raster data", <http://teem.sourceforge.net/nrrd/format.html>),
//! as 3D Slicer reads and writes it: a text header of `field: value` lines
//! (`key:=value` pairs and `#` comments kept out of the way), an empty
//! line, then the voxels, raw or gzip, little- or big-endian; three
//! spatial axes with `space`, `space directions` and `space origin`.
//!
//! A header that is wrong or does not fit its data is refused with the
//! field and its line: an unknown type, sizes that disagree with the data's
//! length, directions in one plane or not numbers, gzip data cut short.
//! Detached data (`data file`, a `.nhdr`) is refused, named.

use super::{Scalar, Space, Volume};
use crate::problem::Located;
use nalgebra::Matrix4;
use std::io::Read;
use std::path::Path;

/// A header's fields, each with its line, and the file they are in.
struct Header {
    what: String,
    fields: Vec<(String, String, usize)>,
}

impl Header {
    fn get(&self, name: &str) -> Option<(&str, usize)> {
        self.fields
            .iter()
            .find(|(f, _, _)| f == name)
            .map(|(_, v, l)| (v.as_str(), *l))
    }
}

/// The fields the reader knows: those it uses and those that say nothing
/// about the voxels' values or places.
const KNOWN: [&str; 24] = [
    "type",
    "dimension",
    "space",
    "space dimension",
    "sizes",
    "space directions",
    "space origin",
    "kinds",
    "endian",
    "encoding",
    "space units",
    "measurement frame",
    "centerings",
    "centers",
    "content",
    "thicknesses",
    "labels",
    "units",
    "min",
    "max",
    "old min",
    "old max",
    "sample units",
    "data file",
];

/// Reads the NRRD file at `path`.
pub fn read(path: &Path) -> Result<Volume, Located> {
    let what = path.display().to_string();
    let bytes =
        std::fs::read(path).map_err(|e| Located::new(&what, format!("cannot be read: {e}")))?;
    from_bytes(&what, &bytes)
}

/// The volume of a whole NRRD file's `bytes`; `what` names it in a problem.
pub fn from_bytes(what: &str, bytes: &[u8]) -> Result<Volume, Located> {
    let (header, data) = split(what, bytes)?;
    header.check_fields()?;
    let scalar = header.scalar()?;
    let size = header.size()?;
    let (space, ras_from_ijk) = header.placement()?;
    let big = header.big_endian()?;
    let raw = header.payload(data, size, scalar)?;
    let voxels = decode(&raw, scalar, big);
    Volume::new(what, size, ras_from_ijk, space, scalar, voxels)
}

impl Header {
    /// The field `name` and its line, or why a scan needs it.
    fn field(&self, name: &str) -> Result<(&str, usize), Located> {
        self.get(name).ok_or_else(|| {
            Located::new(&self.what, "missing: a 3D scan's header has it").in_field(name)
        })
    }

    /// `problem` with field `name` on `line`.
    fn bad(&self, name: &str, line: usize, problem: String) -> Located {
        Located::new(&self.what, problem)
            .at_line(Some(line))
            .in_field(name)
    }

    /// Every field one this reader knows, and the data in this file.
    fn check_fields(&self) -> Result<(), Located> {
        for (name, _, line) in &self.fields {
            if !KNOWN.contains(&name.as_str()) {
                return Err(self.bad(
                    name,
                    *line,
                    "not a field read here (a key of one's own is written `key:=value`)".into(),
                ));
            }
        }
        if let Some((_, line)) = self.get("data file") {
            return Err(self.bad(
                "data file",
                line,
                "detached data (a .nhdr beside its .raw) is not read: save the volume as one .nrrd"
                    .into(),
            ));
        }
        let (dimension, line) = self.field("dimension")?;
        if dimension.trim() != "3" {
            return Err(self.bad(
                "dimension",
                line,
                format!("'{dimension}': a scan here has three axes"),
            ));
        }
        Ok(())
    }

    /// `type`.
    fn scalar(&self) -> Result<Scalar, Located> {
        let (t, line) = self.field("type")?;
        scalar(t).ok_or_else(|| {
            self.bad(
                "type",
                line,
                format!("'{t}' is not a voxel type read here: (un)signed 8-, 16- or 32-bit integers, float or double"),
            )
        })
    }

    /// `sizes`, within the limit: refused before the data are decoded.
    fn size(&self) -> Result<[usize; 3], Located> {
        let (sizes, line) = self.field("sizes")?;
        let size = sizes_of(sizes).map_err(|p| self.bad("sizes", line, p))?;
        super::check_size(&self.what, size).map_err(|e| e.at_line(Some(line)))?;
        Ok(size)
    }

    /// `space`, `space directions` and `space origin`, as index to RAS.
    fn placement(&self) -> Result<(Space, Matrix4<f64>), Located> {
        let (space_name, line) = self.field("space")?;
        let space = match space_name.trim().to_ascii_lowercase().as_str() {
            "right-anterior-superior" | "ras" => Space::Ras,
            "left-posterior-superior" | "lps" => Space::Lps,
            other => {
                return Err(self.bad(
                    "space",
                    line,
                    format!(
                        "'{other}': right-anterior-superior (RAS) or left-posterior-superior (LPS)"
                    ),
                ));
            }
        };
        let (dirs, dline) = self.field("space directions")?;
        let directions = vectors(dirs).map_err(|p| self.bad("space directions", dline, p))?;
        if directions.len() != 3 {
            return Err(self.bad(
                "space directions",
                dline,
                format!("{} vectors: one per axis, three", directions.len()),
            ));
        }
        let origin = match self.get("space origin") {
            Some((o, line)) => match vectors(o).map_err(|p| self.bad("space origin", line, p))?[..]
            {
                [o] => o,
                _ => return Err(self.bad("space origin", line, "one vector (x,y,z)".into())),
            },
            None => [0.0; 3],
        };
        // Into RAS: LPS's x and y negated.
        let flip = if space == Space::Lps {
            [-1.0, -1.0, 1.0]
        } else {
            [1.0; 3]
        };
        let mut m = Matrix4::identity();
        for (c, d) in directions.iter().enumerate() {
            for r in 0..3 {
                m[(r, c)] = flip[r] * d[r];
            }
        }
        for r in 0..3 {
            m[(r, 3)] = flip[r] * origin[r];
        }
        super::check_geometry(&self.what, &m).map_err(|e| e.at_line(Some(dline)))?;
        Ok((space, m))
    }

    /// `endian`: whether the values are big-endian.
    fn big_endian(&self) -> Result<bool, Located> {
        match self.get("endian") {
            None => Ok(false),
            Some((e, line)) => match e.trim() {
                "little" => Ok(false),
                "big" => Ok(true),
                other => Err(self.bad("endian", line, format!("'{other}': little or big"))),
            },
        }
    }

    /// The voxels' bytes, decoded as `encoding` says, exactly as many as
    /// `size` voxels of `scalar` take.
    fn payload<'a>(
        &self,
        data: &'a [u8],
        size: [usize; 3],
        scalar: Scalar,
    ) -> Result<std::borrow::Cow<'a, [u8]>, Located> {
        let expected = size.iter().product::<usize>() * scalar.bytes();
        let (encoding, line) = self.field("encoding")?;
        let raw: std::borrow::Cow<[u8]> = match encoding.trim() {
            "raw" => std::borrow::Cow::Borrowed(data),
            "gzip" | "gz" => std::borrow::Cow::Owned(
                gunzip(data, expected).map_err(|p| self.bad("encoding", line, p))?,
            ),
            other => {
                return Err(self.bad(
                    "encoding",
                    line,
                    format!(
                        "'{other}': raw or gzip (Slicer's two; save the volume again in one of them)"
                    ),
                ));
            }
        };
        if raw.len() != expected {
            let (_, sline) = self.field("sizes")?;
            return Err(self.bad(
                "sizes",
                sline,
                format!(
                    "{} x {} x {} voxels of {} bytes are {expected} bytes; the data hold {}",
                    size[0],
                    size[1],
                    size[2],
                    scalar.bytes(),
                    raw.len()
                ),
            ));
        }
        Ok(raw)
    }
}

/// The header's fields and the data after the empty line.
fn split<'a>(what: &str, bytes: &'a [u8]) -> Result<(Header, &'a [u8]), Located> {
    let mut fields = Vec::new();
    let mut at = 0;
    let mut line_no = 0;
    loop {
        let Some(len) = bytes[at..].iter().position(|b| *b == b'\n') else {
            return Err(Located::new(
                what,
                "the header has no end (an empty line before the data)",
            ));
        };
        line_no += 1;
        let line = String::from_utf8_lossy(&bytes[at..at + len]);
        let line = line.trim_end_matches('\r');
        at += len + 1;
        if line_no == 1 {
            if !line.starts_with("NRRD000") {
                return Err(Located::new(
                    what,
                    format!(
                        "'{}' is not an NRRD file's first line (NRRD0001 to NRRD0005)",
                        line.chars().take(40).collect::<String>()
                    ),
                )
                .at_line(Some(1)));
            }
            continue;
        }
        if line.is_empty() {
            break;
        }
        if line.starts_with('#') || line.contains(":=") {
            continue;
        }
        match line.split_once(": ") {
            Some((f, v)) => {
                fields.push((f.trim().to_ascii_lowercase(), v.trim().to_string(), line_no))
            }
            None => {
                return Err(
                    Located::new(what, format!("'{line}' is not `field: value`"))
                        .at_line(Some(line_no)),
                );
            }
        }
    }
    Ok((
        Header {
            what: what.to_string(),
            fields,
        },
        &bytes[at..],
    ))
}

/// A type's names as teem accepts them.
fn scalar(name: &str) -> Option<Scalar> {
    Some(match name.trim() {
        "signed char" | "int8" | "int8_t" => Scalar::I8,
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => Scalar::U8,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => {
            Scalar::I16
        }
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => Scalar::U16,
        "int" | "signed int" | "int32" | "int32_t" => Scalar::I32,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => Scalar::U32,
        "float" => Scalar::F32,
        "double" => Scalar::F64,
        _ => return None,
    })
}

fn scalar_name(s: Scalar) -> &'static str {
    match s {
        Scalar::I8 => "signed char",
        Scalar::U8 => "unsigned char",
        Scalar::I16 => "short",
        Scalar::U16 => "unsigned short",
        Scalar::I32 => "int",
        Scalar::U32 => "unsigned int",
        Scalar::F32 => "float",
        Scalar::F64 => "double",
    }
}

fn sizes_of(v: &str) -> Result<[usize; 3], String> {
    let n: Vec<usize> = v
        .split_whitespace()
        .map(|s| {
            s.parse::<usize>()
                .map_err(|_| format!("'{s}' is not a whole number of voxels"))
        })
        .collect::<Result<_, _>>()?;
    n.try_into()
        .map_err(|n: Vec<usize>| format!("{} sizes: three, one per axis", n.len()))
}

/// `(a,b,c) (d,e,f) ...`; `none` is refused (every axis here is spatial).
fn vectors(v: &str) -> Result<Vec<[f64; 3]>, String> {
    let mut out = Vec::new();
    for part in v.split(')') {
        let part = part.trim();
        if part.is_empty() {
            continue;
        }
        let Some(inner) = part.strip_prefix('(') else {
            return Err(format!("'{part}' is not a vector (x,y,z)"));
        };
        let c: Vec<f64> = inner
            .split(',')
            .map(|s| {
                s.trim()
                    .parse::<f64>()
                    .map_err(|_| format!("'{}' is not a number", s.trim()))
            })
            .collect::<Result<_, _>>()?;
        let c: [f64; 3] = c
            .try_into()
            .map_err(|c: Vec<f64>| format!("({inner}) has {} components, not three", c.len()))?;
        if c.iter().any(|x| !x.is_finite()) {
            return Err(format!("({inner}) is not three finite numbers"));
        }
        out.push(c);
    }
    Ok(out)
}

/// At most `expected + 1` bytes of the gzip stream (so that a stream that
/// would inflate to far more than the sizes say is stopped early).
fn gunzip(data: &[u8], expected: usize) -> Result<Vec<u8>, String> {
    // Grown as the stream inflates: a stream cut short reserves no more than it holds.
    let mut out = Vec::with_capacity(expected.min(1 << 24));
    flate2::read::MultiGzDecoder::new(data)
        .take(expected as u64 + 1)
        .read_to_end(&mut out)
        .map_err(|e| {
            format!("gzip data that cannot be read to its end (truncated or damaged): {e}")
        })?;
    Ok(out)
}

fn decode(raw: &[u8], scalar: Scalar, big: bool) -> Vec<f32> {
    macro_rules! each {
        ($t:ty, $n:expr) => {
            raw.chunks_exact($n)
                .map(|c| {
                    let b: [u8; $n] = c.try_into().expect("chunks of the type's size");
                    (if big {
                        <$t>::from_be_bytes(b)
                    } else {
                        <$t>::from_le_bytes(b)
                    }) as f32
                })
                .collect()
        };
    }
    match scalar {
        Scalar::I8 => raw.iter().map(|b| *b as i8 as f32).collect(),
        Scalar::U8 => raw.iter().map(|b| *b as f32).collect(),
        Scalar::I16 => each!(i16, 2),
        Scalar::U16 => each!(u16, 2),
        Scalar::I32 => each!(i32, 4),
        Scalar::U32 => each!(u32, 4),
        Scalar::F32 => each!(f32, 4),
        Scalar::F64 => each!(f64, 8),
    }
}

fn encode(v: f32, scalar: Scalar, out: &mut Vec<u8>) {
    // Integers saturate (and round to nearest): the rendered signal is
    // scaled to the type by its maker.
    match scalar {
        Scalar::I8 => out.push((v.round() as i8) as u8),
        Scalar::U8 => out.push(v.round() as u8),
        Scalar::I16 => out.extend((v.round() as i16).to_le_bytes()),
        Scalar::U16 => out.extend((v.round() as u16).to_le_bytes()),
        Scalar::I32 => out.extend((v.round() as i32).to_le_bytes()),
        Scalar::U32 => out.extend((v.round() as u32).to_le_bytes()),
        Scalar::F32 => out.extend(v.to_le_bytes()),
        Scalar::F64 => out.extend((v as f64).to_le_bytes()),
    }
}

/// The volume as an NRRD file: in the space it came in, directions and
/// origin to the last bit (Rust's shortest round-trip decimal), its voxels
/// little-endian, gzip.
pub fn to_bytes(v: &Volume) -> Vec<u8> {
    let flip = if v.space() == Space::Lps {
        [-1.0, -1.0, 1.0]
    } else {
        [1.0; 3]
    };
    let m = v.ras_from_ijk();
    let vector = |c: usize| {
        format!(
            "({:?},{:?},{:?})",
            flip[0] * m[(0, c)] + 0.0,
            flip[1] * m[(1, c)] + 0.0,
            flip[2] * m[(2, c)] + 0.0
        )
    };
    let [a, b, c] = v.size();
    let header = format!(
        "NRRD0004\n# needle-twin\ntype: {}\ndimension: 3\nspace: {}\nsizes: {a} {b} {c}\nspace directions: {} {} {}\nkinds: domain domain domain\nendian: little\nencoding: gzip\nspace origin: {}\n\n",
        scalar_name(v.scalar()),
        match v.space() {
            Space::Ras => "right-anterior-superior",
            Space::Lps => "left-posterior-superior",
        },
        vector(0),
        vector(1),
        vector(2),
        vector(3),
    );
    let mut raw = Vec::with_capacity(v.voxels().len() * v.scalar().bytes());
    for x in v.voxels() {
        encode(*x, v.scalar(), &mut raw);
    }
    let mut gz = flate2::write::GzEncoder::new(header.into_bytes(), flate2::Compression::fast());
    std::io::Write::write_all(&mut gz, &raw).expect("writing into memory");
    gz.finish().expect("writing into memory")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fixture scan's header (an axial T2 scan of a Z-frame, Slicer's
    /// LPS), over raw data of 4 x 3 x 2 voxels.
    fn header(sizes: &str, directions: &str, encoding: &str, endian: &str, t: &str) -> String {
        format!(
            "NRRD0004\n# Complete NRRD file format specification at:\ntype: {t}\ndimension: 3\nspace: left-posterior-superior\nsizes: {sizes}\nspace directions: {directions}\nkinds: domain domain domain\nendian: {endian}\nencoding: {encoding}\nspace origin: (-85.831593513488997,-123.67441177367996,-121.28337669372998)\nkey:=value\n\n"
        )
    }

    const AXIAL: &str =
        "(0.70312499999999989,0,0) (0,0.70312499999999989,0) (0,0,2.4000000200775786)";

    /// Voxel (i, j, k) holds i + 10 j + 100 k.
    fn values() -> Vec<u16> {
        (0..2)
            .flat_map(|k| (0..3).flat_map(move |j| (0..4).map(move |i| i + 10 * j + 100 * k)))
            .collect()
    }

    #[test]
    // The header's own digits, as Slicer wrote them.
    #[allow(clippy::excessive_precision)]
    fn the_header_places_each_voxel_where_lps_says_in_ras() {
        for endian in ["little", "big"] {
            let mut bytes = header("4 3 2", AXIAL, "raw", endian, "unsigned short").into_bytes();
            for v in values() {
                bytes.extend(if endian == "big" {
                    v.to_be_bytes()
                } else {
                    v.to_le_bytes()
                });
            }
            let vol = from_bytes("scan.nrrd", &bytes).unwrap();
            assert_eq!(vol.size(), [4, 3, 2]);
            assert_eq!(vol.at([3, 2, 1]), 123.0, "{endian}");
            assert_eq!(vol.at([1, 0, 1]), 101.0, "{endian}");
            // By hand: LPS x and y negated; i steps 0.703 mm to the left
            // (RAS -x), k 2.4 mm up.
            let p = vol.ras(nalgebra::Vector3::new(2.0, 1.0, 1.0));
            let expect = [
                85.831593513488997 - 2.0 * 0.70312499999999989,
                123.67441177367996 - 0.70312499999999989,
                -121.28337669372998 + 2.4000000200775786,
            ];
            for a in 0..3 {
                assert!(
                    (p[a] - expect[a]).abs() < 1e-12,
                    "{a}: {} vs {}",
                    p[a],
                    expect[a]
                );
            }
            assert_eq!(vol.space(), Space::Lps);
            assert!((vol.spacing()[2] - 2.4000000200775786).abs() < 1e-15);
        }
    }

    #[test]
    fn a_volume_written_reads_back_to_the_last_bit_oblique_directions_included() {
        // An oblique scan: 20 degrees about (1, 2, 3), spacings 0.7, 0.9, 2.4.
        let axis = nalgebra::Unit::new_normalize(nalgebra::Vector3::new(1.0, 2.0, 3.0));
        let r = nalgebra::Rotation3::from_axis_angle(&axis, 20f64.to_radians());
        let mut m = Matrix4::identity();
        for (c, s) in [0.7, 0.9, 2.4].into_iter().enumerate() {
            for row in 0..3 {
                m[(row, c)] = r[(row, c)] * s;
            }
        }
        m[(0, 3)] = -12.345678901234567;
        m[(1, 3)] = 101.1;
        m[(2, 3)] = -0.3;
        for (space, scalar) in [
            (Space::Lps, Scalar::U16),
            (Space::Ras, Scalar::F32),
            (Space::Ras, Scalar::I8),
        ] {
            let voxels: Vec<f32> = (0..60)
                .map(|v| {
                    if scalar == Scalar::F32 {
                        v as f32 * 0.37
                    } else {
                        (v % 100) as f32
                    }
                })
                .collect();
            let vol = Volume::new("v", [5, 4, 3], m, space, scalar, voxels).unwrap();
            let back = from_bytes("v.nrrd", &to_bytes(&vol)).unwrap();
            assert_eq!(back, vol, "{space:?} {scalar:?}");
        }
    }

    fn refused(bytes: &[u8]) -> String {
        from_bytes("scan.nrrd", bytes).unwrap_err().to_string()
    }

    fn gz(bytes: &[u8]) -> Vec<u8> {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        std::io::Write::write_all(&mut e, bytes).unwrap();
        e.finish().unwrap()
    }

    #[test]
    fn a_wrong_header_is_refused_naming_its_field_and_line() {
        let data: Vec<u8> = values().iter().flat_map(|v| v.to_le_bytes()).collect();
        // Sizes against the data's length.
        let mut b = header("4 3 3", AXIAL, "raw", "little", "ushort").into_bytes();
        b.extend(&data);
        let e = refused(&b);
        assert!(e.starts_with("scan.nrrd: line 6: field 'sizes': 4 x 3 x 3 voxels of 2 bytes are 72 bytes; the data hold 48"), "{e}");
        // Gzip cut short.
        let mut b = header("4 3 2", AXIAL, "gzip", "little", "ushort").into_bytes();
        let z = gz(&data);
        b.extend(&z[..z.len() - 9]);
        let e = refused(&b);
        assert!(
            e.starts_with(
                "scan.nrrd: line 10: field 'encoding': gzip data that cannot be read to its end"
            ),
            "{e}"
        );
        // Whole gzip reads.
        let mut b = header("4 3 2", AXIAL, "gzip", "little", "ushort").into_bytes();
        b.extend(&z);
        assert_eq!(from_bytes("scan.nrrd", &b).unwrap().at([3, 2, 1]), 123.0);
        // Directions in one plane, NaN spacing, a zero-length axis.
        for (dirs, says) in [
            ("(0.7,0,0) (0,0.7,0) (0.7,0.7,0)", "lie in one plane"),
            (
                "(0.7,0,0) (0,NaN,0) (0,0,2.4)",
                "is not three finite numbers",
            ),
            (
                "(0.7,0,0) (0,0,0) (0,0,2.4)",
                "axis 1's direction has zero length",
            ),
            ("(0.7,0,0) (0,0.7,0)", "2 vectors"),
        ] {
            let mut b = header("4 3 2", dirs, "raw", "little", "ushort").into_bytes();
            b.extend(&data);
            let e = refused(&b);
            assert!(
                e.starts_with("scan.nrrd: line 7: field 'space directions': "),
                "{e}"
            );
            assert!(e.contains(says), "{e}");
        }
        // An unknown type; a volume too large, refused by its header alone.
        let e = refused(header("4 3 2", AXIAL, "raw", "little", "complex").as_bytes());
        assert!(
            e.starts_with("scan.nrrd: line 3: field 'type': 'complex' is not a voxel type"),
            "{e}"
        );
        let e = refused(header("513 512 20", AXIAL, "raw", "little", "ushort").as_bytes());
        assert!(
            e.starts_with(
                "scan.nrrd: line 6: field 'sizes': 513 x 512 x 20 voxels: at most 512 x 512 x 200"
            ),
            "{e}"
        );
        // Not NRRD; no end of header.
        assert!(
            refused(b"P6\n")
                .starts_with("scan.nrrd: line 1: 'P6' is not an NRRD file's first line")
        );
        assert!(refused(b"NRRD0004\ntype: float").contains("the header has no end"));
    }
}
