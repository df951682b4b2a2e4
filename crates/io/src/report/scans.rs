//! `calibrate --write-volume DIR`: the calibration scans of the markers
//! written as NRRD, every marker found in them against where it truly is,
//! and the registration they give.

use serde::Serialize;

/// One marker found in one scan.
#[derive(Clone, Debug, Serialize)]
pub struct FoundMarker {
    /// The scan (the calibration pose), 0-based.
    pub scan: usize,
    /// The marker, 1-based.
    pub marker: u8,
    /// Where it was found, RAS, mm.
    pub found_mm: [f64; 3],
    /// Where it truly is, RAS, mm.
    pub true_mm: [f64; 3],
    /// The distance between the two, mm.
    pub error_mm: f64,
}

/// The scans, the markers and the registration.
#[derive(Clone, Debug, Serialize)]
pub struct ScansReport {
    /// The files written, one a calibration pose.
    pub files: Vec<String>,
    /// Voxels along i, j and k.
    pub size: [usize; 3],
    /// The voxel's spacing along i, j and k, mm.
    pub spacing_mm: [f64; 3],
    /// Every marker of every scan.
    pub markers: Vec<FoundMarker>,
    /// The markers' RMS localisation error, mm: the measured FLE.
    pub measured_fle_mm: f64,
    /// The least-squares registration's FRE, mm.
    pub fre_mm: f64,
    /// Its rotation's error against the true registration, degrees.
    pub rotation_error_deg: f64,
    /// Its origin's error, mm.
    pub origin_error_mm: f64,
    /// The TRE at the gland's centre the measured FLE predicts, mm.
    pub predicted_tre_mm: Option<f64>,
}

impl ScansReport {
    /// As the command line prints it.
    pub fn render(&self) -> String {
        let [a, b, c] = self.size;
        let [x, y, z] = self.spacing_mm;
        let mut out = format!(
            "{} calibration scans of the markers, {a} x {b} x {c} voxels of {x:.2} x {y:.2} x {z:.2} mm:\n",
            self.files.len()
        );
        for f in &self.files {
            out += &format!("  {f}\n");
        }
        out += "scan  marker      found x      found y      found z   error_mm\n";
        for m in &self.markers {
            out += &format!(
                "{:>4}  {:>6}  {:>11.3}  {:>11.3}  {:>11.3}  {:>9.3}\n",
                m.scan, m.marker, m.found_mm[0], m.found_mm[1], m.found_mm[2], m.error_mm
            );
        }
        out += &format!(
            "measured FLE {:.3} mm (RMS); least squares: FRE {:.3} mm, registration off by {:.3} deg and {:.3} mm",
            self.measured_fle_mm, self.fre_mm, self.rotation_error_deg, self.origin_error_mm
        );
        if let Some(t) = self.predicted_tre_mm {
            out += &format!(", predicted TRE at the gland {t:.3} mm");
        }
        out + "\n"
    }
}
