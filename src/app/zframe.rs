//! `calibrate --image VOLUME --fiducials FRAME`: the scan read, the
//! frame's pose found on its slices, and with `--write-registration` the
//! robot's registration through the frame's mount
//! (`[registration] robot_from_zframe`); the report.

use super::{AppError, Inputs, argument};
use crate::frames::{Frame, Transform};
use crate::report::ZFrameReport;
use std::path::Path;

/// The pose of the Z-frame `fiducials` in the scan at `path`; with
/// `write_registration`, the registration written there; with `record`,
/// the fit recorded there.
pub(crate) fn from_image(
    inputs: &Inputs,
    path: &Path,
    fiducials: &str,
    write_registration: Option<&Path>,
    record: Option<&Path>,
) -> Result<ZFrameReport, AppError> {
    let frame = crate::zframe::frame(fiducials).ok_or_else(|| {
        let known: Vec<&str> = crate::zframe::FRAMES.iter().map(|f| f.name).collect();
        argument(
            "--fiducials",
            format!(
                "'{fiducials}' is not a Z-frame the twin knows: {}",
                known.join(", ")
            ),
        )
    })?;
    let mount = match write_registration {
        Some(out) => Some((out, mount(inputs)?)),
        None => None,
    };
    for out in mount.iter().map(|(out, _)| *out).chain(record) {
        crate::files::check_writable(out)?;
    }
    let volume = crate::volume::read(path)?;
    let scan = crate::zframe::Scan {
        size: volume.size(),
        ras_from_ijk: volume.ras_from_ijk(),
        voxels: volume.voxels(),
    };
    let fit = crate::zframe::register_scan(frame, &scan)
        .map_err(|e| AppError::input(path.display(), e))?;
    let file = path.display().to_string();
    let mut report = ZFrameReport::new(&file, frame.name, &fit);
    if let Some(out) = record {
        report.recording = Some(record_fit(out, path, frame, &fit)?);
    }
    if let Some((out, robot_from_zframe)) = mount {
        let ras_from_frame = Transform::new(
            Frame::Mri,
            Frame::Marker,
            nalgebra::Isometry3::from_parts(
                (fit.ras_from_frame.translation.vector / 1e3).into(),
                fit.ras_from_frame.rotation,
            ),
        );
        let mri_from_robot = ras_from_frame
            .compose(&robot_from_zframe.inverse())
            .map_err(|e| AppError::Internal(e.to_string()))?;
        crate::registration::write_zframe(out, &mri_from_robot, &file, fit.rms_mm)?;
        report.set_registration(&out.display().to_string(), mri_from_robot.to_matrix_mm());
    }
    Ok(report)
}

/// The fit recorded to `out`, its id the scan's digest and the frame; the
/// file written.
fn record_fit(
    out: &Path,
    scan: &Path,
    frame: &crate::zframe::ZFrame,
    fit: &crate::zframe::ZFrameFit,
) -> Result<String, AppError> {
    let bytes = std::fs::read(scan).map_err(|e| AppError::input(scan.display(), e))?;
    let digest = crate::manifest::sha256_hex(&bytes);
    let id = format!("calibrate-zframe-{}-{}", frame.name, &digest[..16]);
    let mut rec = crate::record::Recorder::open(Some(out), &id, None)?;
    let origin = fit.ras_from_frame.translation.vector / 1e3;
    rec.layout(
        crate::record::Layout::Calibration,
        &id,
        Some(nalgebra::Point3::from(origin)),
    );
    let built = super::provenance::built();
    let provenance = format!(
        "needle-twin {} (commit {})\ncommand line: {}\nscan: {} (SHA-256 {digest})\nframe: {}\n",
        env!("CARGO_PKG_VERSION"),
        built.commit.as_deref().unwrap_or("unknown"),
        built.command_line.join(" "),
        scan.display(),
        frame.name
    );
    crate::record::zframe::zframe(&mut rec, frame, fit, &provenance);
    Ok(rec
        .finish()?
        .map(|p| p.display().to_string())
        .unwrap_or_default())
}

/// The scenario's `robot_from_zframe`, which a registration from the frame needs.
fn mount(inputs: &Inputs) -> Result<Transform, AppError> {
    let scenario = inputs.scenario()?;
    scenario.robot_from_zframe().ok_or_else(|| {
        argument(
            "--write-registration",
            format!(
                "a registration from a Z-frame needs where the frame sits on the robot: {} has no [registration] robot_from_zframe",
                scenario.path.display()
            ),
        )
    })
}
