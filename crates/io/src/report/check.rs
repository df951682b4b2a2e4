//! The report of `check`: a summary of a valid URDF.

use super::JointsUser;
use crate::geometry::{mm, point_mm};
use crate::model::{JointId, RobotModel};
use serde::Serialize;
use std::fmt::Write as _;

/// `check`: a summary of a valid URDF.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CheckReport {
    /// The file.
    pub file: String,
    /// Always true: an invalid file is an error, exit 2.
    pub valid: bool,
    /// Needle angle from the end-effector axis, degrees.
    pub needle_angle_deg: f64,
    /// End-effector diameter, mm.
    pub end_effector_diameter_mm: f64,
    /// Needle diameter, mm.
    pub needle_diameter_mm: f64,
    /// Depth at which the tip leaves the end effector, mm.
    pub needle_exit_depth_mm: f64,
    /// Per joint: `[lower, upper]` in mm or deg, effort (N or N m), velocity (mm/s or deg/s).
    pub joints: Vec<CheckJoint>,
    /// The home pose the markers are given at: the calibration's first pose
    /// (translation and rotation mid-range, the needle retracted).
    pub home: JointsUser,
    /// Marker positions at that home, robot frame, mm.
    pub markers_home_mm: Vec<[f64; 3]>,
}

/// One joint of the `check` report.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CheckJoint {
    /// The joint.
    pub joint: JointId,
    /// `[lower, upper]`, mm or deg.
    pub limits: [f64; 2],
    /// `mm` or `deg`.
    pub unit: &'static str,
    /// N for prismatic, N m for revolute.
    pub effort: f64,
    /// mm/s or deg/s.
    pub velocity: f64,
}

impl CheckReport {
    /// Summarises a validated model.
    pub fn new(model: &RobotModel) -> Self {
        // Where `calibrate` sees the markers first, so that the two agree.
        let home = crate::calibration::s5_poses(model, 0.0)[0];
        Self {
            file: model.source.clone(),
            home: (&home).into(),
            valid: true,
            needle_angle_deg: model.needle_angle.to_degrees(),
            end_effector_diameter_mm: mm(2.0 * model.end_effector.radius),
            needle_diameter_mm: mm(2.0 * model.needle.radius),
            needle_exit_depth_mm: mm(model.needle_exit_depth()),
            joints: JointId::ALL
                .iter()
                .map(|&id| {
                    let l = model.joint(id).limits;
                    CheckJoint {
                        joint: id,
                        limits: [id.to_user(l.lower), id.to_user(l.upper)],
                        unit: id.user_unit(),
                        effort: l.effort,
                        velocity: id.to_user(l.velocity),
                    }
                })
                .collect(),
            markers_home_mm: crate::kinematics::marker_positions(model, &home)
                .iter()
                .map(point_mm)
                .collect(),
        }
    }

    /// The terminal lines.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "{}: a valid needle guide", self.file);
        let _ = writeln!(
            s,
            "needle angle {:.3} deg; end effector diameter {:.3} mm; needle {:.3} mm, leaves the end effector at {:.3} mm",
            self.needle_angle_deg,
            self.end_effector_diameter_mm,
            self.needle_diameter_mm,
            self.needle_exit_depth_mm
        );
        for j in &self.joints {
            let _ = writeln!(
                s,
                "joint {:<12} [{:.3}, {:.3}] {}, effort {} {}, velocity {:.3} {}/s",
                j.joint.name(),
                j.limits[0],
                j.limits[1],
                j.unit,
                j.effort,
                if j.joint.is_angular() { "N m" } else { "N" },
                j.velocity,
                j.unit
            );
        }
        let h = &self.home;
        let _ = writeln!(
            s,
            "markers at the calibration's home (translation {:.3} mm, rotation {:.3} deg, insertion {:.3} mm: mid-range, needle retracted):",
            h.translation_mm, h.rotation_deg, h.insertion_mm
        );
        for (k, p) in self.markers_home_mm.iter().enumerate() {
            let _ = writeln!(
                s,
                "marker_{} at home: ({:.3}, {:.3}, {:.3}) mm",
                k + 1,
                p[0],
                p[1],
                p[2]
            );
        }
        s
    }
}
