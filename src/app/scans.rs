//! `calibrate --write-volume DIR`: the calibration scans of the robot's
//! markers rendered as the scenario's `[imaging]` says, the markers found in
//! them and named, the registration they give, and the scans written as
//! NRRD (LPS, as 3D Slicer keeps them) or NIfTI-1 once every marker is
//! found.

use super::{AppError, Inputs};
use crate::calibration::{least_squares, rotation_error, translation_error};
use crate::campaign::scans::{self, Scan};
use crate::report::{FoundMarker, ScansReport};
use crate::volume::{Format, Scalar, Space, Volume};
use std::path::Path;

/// The scans of `inputs`' scenario at `seed` (none: the scenario's),
/// written into `dir` as `format`.
pub(crate) fn write_volumes(
    inputs: &Inputs,
    dir: &Path,
    format: Format,
    seed: Option<u64>,
) -> Result<ScansReport, AppError> {
    let (scenario, model) = inputs.load()?;
    let refused = |e: scans::ScanError| AppError::input(scenario.path.display(), e);
    let all =
        scans::render_scans(&model, &scenario, seed.unwrap_or(scenario.seed)).map_err(refused)?;
    let found = scans::find_markers(&model, &scenario, &all).map_err(refused)?;
    let registration = least_squares(&model, &found.observations)
        .map_err(|e| AppError::input(scenario.path.display(), e))?;
    let truth = scenario.mri_from_robot_true();
    let fle2 = found.fle2();
    let files = write(dir, &all, format)?;
    let mm = |p: nalgebra::Point3<f64>| [p.x * 1e3, p.y * 1e3, p.z * 1e3];
    let m = all[0].ras_from_ijk;
    Ok(ScansReport {
        files,
        size: all[0].size,
        spacing_mm: [0, 1, 2].map(|c| m.fixed_view::<3, 1>(0, c).norm()),
        markers: found
            .observations
            .iter()
            .zip(&found.errors)
            .map(|(o, e)| FoundMarker {
                scan: o.pose,
                marker: o.marker,
                found_mm: mm(o.mri),
                true_mm: mm(o.mri - e),
                error_mm: e.norm() * 1e3,
            })
            .collect(),
        measured_fle_mm: fle2.sqrt() * 1e3,
        fre_mm: registration.fre * 1e3,
        rotation_error_deg: rotation_error(&registration.mri_from_robot, &truth).to_degrees(),
        origin_error_mm: translation_error(&registration.mri_from_robot, &truth) * 1e3,
        predicted_tre_mm: crate::campaign::predicted_tre(&model, &scenario, fle2).map(|t| t * 1e3),
    })
}

/// `scans` written into `dir` as `scan_K.nrrd` (or `.nii.gz`), all or none.
fn write(dir: &Path, scans: &[Scan], format: Format) -> Result<Vec<String>, AppError> {
    let folders = crate::files::NewFolders::before_writing_into(dir);
    std::fs::create_dir_all(dir).map_err(|cause| crate::files::WriteError::Unwritable {
        file: dir.display().to_string(),
        cause,
    })?;
    let mut staged = Vec::with_capacity(scans.len());
    for s in scans {
        let path = dir.join(format!("scan_{}.{}", s.pose, format.extension()));
        let volume = Volume::new(
            &path.display().to_string(),
            s.size,
            s.ras_from_ijk,
            Space::Lps,
            Scalar::F32,
            s.values.clone(),
        )?;
        staged.push(crate::files::stage_bytes(&path, &format.to_bytes(&volume))?);
    }
    let written = crate::files::commit_all(staged)?;
    folders.keep();
    Ok(written.iter().map(|p| p.display().to_string()).collect())
}
