//! `[imaging]`: the calibration scans the twin makes of the robot's markers
//! when `[markers] source = "image"` (and `calibrate --write-volume`): where
//! the field of view lies, its voxels and slices, and the signal and noise.

use crate::imaging::{Acquisition, Plane, View};
use nalgebra::{Matrix3, Point3};
use serde::Deserialize;

/// `[imaging]`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ImagingSection {
    /// The in-plane pixel's side, mm.
    pub pixel_mm: f64,
    /// The slice's thickness, mm.
    pub slice_mm: f64,
    /// The gap between slices, mm (0: contiguous).
    pub gap_mm: f64,
    /// The field of view along i, j and k (in-plane, in-plane, across the
    /// slices), mm.
    pub fov_mm: [f64; 3],
    /// The slices' plane: `axial`, `sagittal` or `coronal` (axial when
    /// neither it nor `directions` is given).
    pub orientation: Option<Plane>,
    /// The directions of i, j and k in RAS, rows of an orthonormal matrix,
    /// for an oblique scan (instead of `orientation`).
    pub directions: Option<[[f64; 3]; 3]>,
    /// The field of view's centre, RAS, mm (none: the markers' centroid at
    /// the first calibration pose, where a technologist centres it).
    pub centre_mm: Option<[f64; 3]>,
    /// The markers' signal over the noise's SD.
    pub snr: f64,
    /// A voxel the markers fill.
    pub signal: f64,
    /// A voxel of the background.
    pub background: f64,
    /// The markers' radius, mm (none: the URDF's marker spheres).
    pub marker_radius_mm: Option<f64>,
}

impl Default for ImagingSection {
    fn default() -> Self {
        Self {
            pixel_mm: 1.0,
            slice_mm: 1.0,
            gap_mm: 0.0,
            fov_mm: [96.0, 96.0, 96.0],
            orientation: None,
            directions: None,
            centre_mm: None,
            snr: 20.0,
            signal: 240.0,
            background: 10.0,
            marker_radius_mm: None,
        }
    }
}

impl ImagingSection {
    /// Every number of the section, by field, with its range.
    pub(super) fn numbers(&self) -> Vec<(&'static str, &'static crate::limits::Range, Vec<f64>)> {
        use crate::limits as l;
        let mut rows = vec![
            (
                "imaging.pixel_mm",
                &l::IMAGING_PIXEL_MM,
                vec![self.pixel_mm],
            ),
            (
                "imaging.slice_mm",
                &l::IMAGING_SLICE_MM,
                vec![self.slice_mm],
            ),
            ("imaging.gap_mm", &l::IMAGING_GAP_MM, vec![self.gap_mm]),
            ("imaging.fov_mm", &l::IMAGING_FOV_MM, self.fov_mm.to_vec()),
            ("imaging.snr", &l::IMAGING_SNR, vec![self.snr]),
            ("imaging.signal", &l::IMAGING_SIGNAL, vec![self.signal]),
            (
                "imaging.background",
                &l::IMAGING_BACKGROUND,
                vec![self.background],
            ),
        ];
        if let Some(c) = self.centre_mm {
            rows.push(("imaging.centre_mm", &l::IMAGING_CENTRE_MM, c.to_vec()));
        }
        if let Some(r) = self.marker_radius_mm {
            rows.push((
                "imaging.marker_radius_mm",
                &l::IMAGING_MARKER_RADIUS_MM,
                vec![r],
            ));
        }
        rows
    }

    /// What the ranges alone cannot say, as (field, problem).
    pub(super) fn check(&self) -> Result<(), (&'static str, String)> {
        if self.background >= self.signal {
            return Err((
                "imaging.background",
                format!(
                    "{} is not below imaging.signal ({}): the markers would not stand out",
                    self.background, self.signal
                ),
            ));
        }
        if self.orientation.is_some() && self.directions.is_some() {
            return Err((
                "imaging.directions",
                "give either orientation or directions, not both".into(),
            ));
        }
        if let Some(d) = self.directions {
            let m = Matrix3::from_fn(|r, c| d[r][c]);
            let off = (m * m.transpose() - Matrix3::identity()).abs().max();
            if !off.is_finite() || off > 1e-6 {
                return Err((
                    "imaging.directions",
                    format!(
                        "the rows {d:?} are not orthonormal (|D D^T - I| = {off:.3e}): each is a unit direction, at right angles to the others"
                    ),
                ));
            }
        }
        let size = self.view(Point3::origin()).size();
        let most = crate::limits::counts::VOLUME_SIZE;
        if (0..3).any(|a| size[a] > most[a]) {
            return Err((
                "imaging.fov_mm",
                format!(
                    "{:?} mm makes a scan of {size:?} voxels, more than the {most:?} a volume may hold",
                    self.fov_mm
                ),
            ));
        }
        Ok(())
    }

    /// The scan's grid about `centre` (RAS, mm) unless the section names
    /// its own.
    pub fn view(&self, centre: Point3<f64>) -> View {
        View {
            directions: self
                .directions
                .unwrap_or_else(|| self.orientation.unwrap_or(Plane::Axial).directions()),
            pixel_mm: self.pixel_mm,
            spacing_mm: self.slice_mm + self.gap_mm,
            fov_mm: self.fov_mm,
            centre: self.centre_mm.map(Point3::from).unwrap_or(centre),
        }
    }

    /// How the scan is made.
    pub fn acquisition(&self) -> Acquisition {
        Acquisition {
            slice_mm: self.slice_mm,
            signal: self.signal,
            background: self.background,
            snr: self.snr,
        }
    }
}
