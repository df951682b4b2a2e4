//! `calibrate --image`: a Z-frame's pose from a calibration scan, with
//! every slice's part (used, with its residual, or refused, with why).

use crate::zframe::{SliceProblem, ZFrameFit};
use serde::Serialize;

/// One slice of the scan.
#[derive(Clone, Debug, Serialize)]
pub struct ZFrameSlice {
    /// Its index `k` in the volume.
    pub slice: usize,
    /// Whether its rods were fitted.
    pub used: bool,
    /// With `used`: the RMS distance of its nine points from the fitted
    /// frame, mm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub residual_mm: Option<f64>,
    /// With `used`: the frame's height it cuts, mm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame_z_mm: Option<f64>,
    /// Without: why not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub problem: Option<SliceProblem>,
}

/// The frame's pose.
#[derive(Clone, Debug, Serialize)]
pub struct ZFrameReport {
    /// The scan.
    pub file: String,
    /// The frame (`z003`).
    pub fiducials: String,
    /// The frame in the scanner, a 4x4 by rows, mm: `ras = ras_from_frame * frame`.
    pub ras_from_frame: [[f64; 4]; 4],
    /// The slices fitted.
    pub slices_used: Vec<usize>,
    /// RMS distance of every point fitted from the frame, mm.
    pub rms_mm: f64,
    /// Every slice, used or not.
    pub slices: Vec<ZFrameSlice>,
    /// With `--write-registration`: the file written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub registration: Option<String>,
    /// With `--write-registration`: the robot's registration, a 4x4 by
    /// rows, mm: `ras_from_frame * zframe_from_robot`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mri_from_robot_mm: Option<[[f64; 4]; 4]>,
    /// With `--record`: the recording written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recording: Option<String>,
}

impl ZFrameReport {
    /// The report of `fit` of frame `fiducials` in the scan `file`.
    pub fn new(file: &str, fiducials: &str, fit: &ZFrameFit) -> Self {
        let m = fit.ras_from_frame.to_homogeneous();
        let ras_from_frame = std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]));
        let mut slices: Vec<ZFrameSlice> = fit
            .used
            .iter()
            .map(|s| ZFrameSlice {
                slice: s.slice,
                used: true,
                residual_mm: Some(s.residual_mm),
                frame_z_mm: Some(s.frame_z_mm),
                problem: None,
            })
            .chain(fit.refused.iter().map(|(k, p)| ZFrameSlice {
                slice: *k,
                used: false,
                residual_mm: None,
                frame_z_mm: None,
                problem: Some(p.clone()),
            }))
            .collect();
        slices.sort_by_key(|s| s.slice);
        Self {
            file: file.to_string(),
            fiducials: fiducials.to_string(),
            ras_from_frame,
            slices_used: fit.used.iter().map(|s| s.slice).collect(),
            rms_mm: fit.rms_mm,
            slices,
            registration: None,
            mri_from_robot_mm: None,
            recording: None,
        }
    }

    /// The registration written to `file`, `mri_from_robot_mm`.
    pub fn set_registration(&mut self, file: &str, mri_from_robot_mm: [[f64; 4]; 4]) {
        self.registration = Some(file.to_string());
        self.mri_from_robot_mm = Some(mri_from_robot_mm);
    }

    /// As the command line prints it.
    pub fn render(&self) -> String {
        let mut out = format!(
            "{}: Z-frame {} found on {} of {} slices, RMS residual {:.3} mm\nras_from_frame (mm):\n",
            self.file,
            self.fiducials,
            self.slices_used.len(),
            self.slices.len(),
            self.rms_mm
        );
        for r in &self.ras_from_frame {
            out += &format!(
                "  {:>10.4} {:>10.4} {:>10.4} {:>10.3}\n",
                r[0], r[1], r[2], r[3]
            );
        }
        out += "slice  used  residual_mm  frame_z_mm\n";
        for s in &self.slices {
            match (&s.residual_mm, &s.frame_z_mm, &s.problem) {
                (Some(r), Some(z), _) => {
                    out += &format!("{:>5}  yes   {r:>11.3}  {z:>10.2}\n", s.slice)
                }
                (_, _, Some(p)) => out += &format!("{:>5}  no    {}\n", s.slice, p.describe()),
                _ => {}
            }
        }
        if let (Some(file), Some(m)) = (&self.registration, &self.mri_from_robot_mm) {
            out += &format!(
                "registration written to {file}: mri_from_robot (mm), through the frame's mount on the robot:\n"
            );
            for r in m {
                out += &format!(
                    "  {:>10.4} {:>10.4} {:>10.4} {:>10.3}\n",
                    r[0], r[1], r[2], r[3]
                );
            }
        }
        if let Some(file) = &self.recording {
            out += &format!("recording: {file}\n");
        }
        out
    }
}
