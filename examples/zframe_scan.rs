//! A Z-frame calibration scan made by the twin: the z003 template (or the
//! seven-rod z001 frame, `FRAME` = `z001`) at a known pose, imaged as the ProstateBRP project's T2 scan of it was
//! (256 x 256 x 20 axial voxels of 0.703 x 0.703 x 2.4 mm, LPS, unsigned
//! short), rods 2.5 mm in radius, partial volume over each voxel and across
//! the slice's profile, Rician noise at an SNR of 30. Writes the scan as
//! NRRD and prints the pose it was made at (`ras_from_frame`, row-major,
//! mm) as JSON: `tests/interop/zframe.sh` has the clinic's registration and
//! the twin's find it.
//!
//! `cargo run --release --example zframe_scan -- OUT.nrrd [FRAME]`

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use needle_twin::imaging::{T2_CALIBRATION, axial, render};
use needle_twin::volume::{Scalar, Space, Volume, nrrd};

fn main() -> anyhow::Result<()> {
    let usage = || anyhow::anyhow!("usage: zframe_scan OUT.nrrd [z003|z001]");
    let out = std::env::args().nth(1).ok_or_else(usage)?;
    let frame = match std::env::args().nth(2) {
        Some(name) => needle_twin::zframe::frame(&name).ok_or_else(usage)?,
        None => &needle_twin::zframe::Z003,
    };
    // The real scan's geometry; for z001, whose diagonals meet its corner
    // rods at its ends (60 mm apart), its 12 middle slices (26.4 mm about
    // the frame's centre), where the seven rods' cross-sections stand apart.
    let (first_z, slices) = if frame.name == "z001" {
        (-98.5 - 5.5 * 2.4, 12)
    } else {
        (-121.28337669373, 20)
    };
    let m = axial(0.703125, 2.4, [-85.831593513489, -123.67441177368, first_z]);
    let size = [256, 256, slices];
    // About where the fixture's frame is, turned 2 degrees.
    let truth = Isometry3::from_parts(
        Translation3::new(-6.5, 67.5, -98.5),
        UnitQuaternion::from_axis_angle(
            &Unit::new_normalize(Vector3::new(1.0, -0.5, 0.3)),
            2f64.to_radians(),
        ),
    );
    let voxels = render(&frame.shapes(&truth, 2.5), &m, size, &T2_CALIBRATION, 7);
    let volume = Volume::new(&out, size, m, Space::Lps, Scalar::U16, voxels)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    std::fs::write(&out, nrrd::to_bytes(&volume))?;
    let h = truth.to_homogeneous();
    let rows: Vec<Vec<f64>> = (0..4)
        .map(|r| (0..4).map(|c| h[(r, c)]).collect())
        .collect();
    println!(
        "{}",
        serde_json::json!({ "file": out, "ras_from_frame": rows })
    );
    Ok(())
}
