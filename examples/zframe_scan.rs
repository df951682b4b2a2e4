//! A Z-frame calibration scan made by the twin: the z003 template at a
//! known pose, imaged as the ProstateBRP project's T2 scan of it was
//! (256 x 256 x 20 axial voxels of 0.703 x 0.703 x 2.4 mm, LPS, unsigned
//! short), rods 2.5 mm in radius, partial volume over each voxel and across
//! the slice's profile, Rician noise at an SNR of 30. Writes the scan as
//! NRRD and prints the pose it was made at (`ras_from_frame`, row-major,
//! mm) as JSON: `tests/interop/zframe.sh` has the clinic's registration and
//! the twin's find it.
//!
//! `cargo run --release --example zframe_scan -- OUT.nrrd`

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use needle_twin::imaging::{T2_CALIBRATION, axial, render, zframe_rods};
use needle_twin::volume::{Scalar, Space, Volume, nrrd};

fn main() -> anyhow::Result<()> {
    let out = std::env::args()
        .nth(1)
        .ok_or_else(|| anyhow::anyhow!("usage: zframe_scan OUT.nrrd"))?;
    // The real scan's geometry.
    let m = axial(
        0.703125,
        2.4,
        [-85.831593513489, -123.67441177368, -121.28337669373],
    );
    let size = [256, 256, 20];
    // About where the fixture's frame is, turned 2 degrees.
    let truth = Isometry3::from_parts(
        Translation3::new(-6.5, 67.5, -98.5),
        UnitQuaternion::from_axis_angle(
            &Unit::new_normalize(Vector3::new(1.0, -0.5, 0.3)),
            2f64.to_radians(),
        ),
    );
    let voxels = render(
        &zframe_rods(&needle_twin::zframe::Z003, &truth, 2.5),
        &m,
        size,
        &T2_CALIBRATION,
        7,
    );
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
