//! `calibrate --image VOLUME --fiducials FRAME`: the scan read, the
//! frame's pose found on its slices, the report.

use super::{AppError, argument};
use crate::report::ZFrameReport;
use std::path::Path;

/// The pose of the Z-frame `fiducials` in the scan at `path`.
pub(crate) fn from_image(path: &Path, fiducials: &str) -> Result<ZFrameReport, AppError> {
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
    let volume = crate::volume::read(path)?;
    let scan = crate::zframe::Scan {
        size: volume.size(),
        ras_from_ijk: volume.ras_from_ijk(),
        voxels: volume.voxels(),
    };
    let fit = crate::zframe::register_scan(frame, &scan)
        .map_err(|e| AppError::input(path.display(), e))?;
    Ok(ZFrameReport::new(
        &path.display().to_string(),
        frame.name,
        &fit,
    ))
}
