//! The scenario file (`assets/scenario.toml`): the world around the robot.
//!
//! The URDF describes the robot; the scenario holds everything else: where the
//! gland is, where the robot truly sits in the scanner, and (as the twin grows)
//! noise, targets and physics. Every field carries its unit in its name;
//! unknown keys are rejected, and errors name the file, the field and the line.

use crate::frames::{Frame, Transform};
use crate::geometry::{Gland, m, point_m};
use nalgebra::{UnitQuaternion, Vector3};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Why a scenario cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read the scenario: {source}")]
    Read {
        /// The file.
        file: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// TOML syntax, a wrong type, a missing or an unknown field (the message has the line).
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// The TOML parser's message, with line and column.
        message: String,
    },
    /// A field whose value is out of range.
    #[error("{file}: field '{field}': {problem}")]
    Invalid {
        /// The file.
        file: String,
        /// The dotted field name.
        field: String,
        /// What is wrong with it.
        problem: String,
    },
}

/// A rigid transform as a user writes it: millimetres and URDF-style
/// roll-pitch-yaw in degrees (fixed axes X, Y, Z).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RigidMm {
    /// Translation, mm.
    pub translation_mm: [f64; 3],
    /// Roll, pitch, yaw about fixed X, Y, Z, degrees.
    pub rpy_deg: [f64; 3],
}

impl RigidMm {
    /// As a `to_from_from` transform, metres.
    pub fn to_transform(&self, to: Frame, from: Frame) -> Transform {
        let [r, p, y] = self.rpy_deg.map(f64::to_radians);
        Transform::from_parts(
            to,
            from,
            Vector3::from(self.translation_mm.map(m)),
            UnitQuaternion::from_euler_angles(r, p, y),
        )
    }
}

/// `[gland]`: the prostate sphere, in the robot frame.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GlandSection {
    /// Centre in the robot frame, mm.
    pub centre_mm: [f64; 3],
    /// Radius, mm.
    pub radius_mm: f64,
    /// Smallest allowed distance between end effector and gland (the rectal wall), mm.
    pub rectal_wall_gap_mm: f64,
}

/// `[registration]`: where the robot really is in the scanner.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RegistrationSection {
    /// The ground truth `mri_from_robot`.
    pub mri_from_robot_true: RigidMm,
}

/// The scenario file as written.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Path of the robot's URDF, relative to the scenario file.
    pub urdf: PathBuf,
    /// Seed of the run's one random number generator.
    pub seed: u64,
    /// The gland.
    pub gland: GlandSection,
    /// The ground-truth registration.
    pub registration: RegistrationSection,
    /// Where the file was read from (not a TOML field).
    #[serde(skip)]
    pub path: PathBuf,
}

impl Scenario {
    /// Reads, parses and validates a scenario file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            file: file.clone(),
            source,
        })?;
        let mut s = Self::from_toml_str(&text, &file)?;
        s.path = path.to_path_buf();
        Ok(s)
    }

    /// Parses and validates scenario text; `file` names it in messages.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ScenarioError> {
        let s: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            file: file.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        s.validate(file)?;
        Ok(s)
    }

    fn validate(&self, file: &str) -> Result<(), ScenarioError> {
        let bad = |field: &str, problem: String| ScenarioError::Invalid {
            file: file.to_string(),
            field: field.to_string(),
            problem,
        };
        let finite = |field: &str, v: &[f64]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(bad(field, format!("must be finite numbers, got {v:?}")))
            }
        };
        let g = &self.gland;
        finite("gland.centre_mm", &g.centre_mm)?;
        finite("gland.radius_mm", &[g.radius_mm])?;
        finite("gland.rectal_wall_gap_mm", &[g.rectal_wall_gap_mm])?;
        if g.radius_mm <= 0.0 {
            return Err(bad(
                "gland.radius_mm",
                format!("must be positive, got {}", g.radius_mm),
            ));
        }
        if g.rectal_wall_gap_mm < 0.0 {
            return Err(bad(
                "gland.rectal_wall_gap_mm",
                format!("must not be negative, got {}", g.rectal_wall_gap_mm),
            ));
        }
        let t = &self.registration.mri_from_robot_true;
        finite(
            "registration.mri_from_robot_true.translation_mm",
            &t.translation_mm,
        )?;
        finite("registration.mri_from_robot_true.rpy_deg", &t.rpy_deg)?;
        Ok(())
    }

    /// The URDF path, resolved against the scenario file's folder.
    pub fn urdf_path(&self) -> PathBuf {
        match self.path.parent() {
            Some(dir) if self.urdf.is_relative() => dir.join(&self.urdf),
            _ => self.urdf.clone(),
        }
    }

    /// The gland in the robot frame, metres.
    pub fn gland(&self) -> Gland {
        Gland {
            centre: point_m(self.gland.centre_mm),
            radius: m(self.gland.radius_mm),
        }
    }

    /// The rectal wall gap, metres.
    pub fn rectal_wall_gap(&self) -> f64 {
        m(self.gland.rectal_wall_gap_mm)
    }

    /// Gravity in the robot frame, m/s^2: the supine patient's (0, -9.81, 0) in
    /// MRI coordinates, turned by the true registration.
    pub fn gravity_robot(&self) -> Vector3<f64> {
        self.mri_from_robot_true()
            .inverse()
            .apply_vector(&Vector3::new(0.0, -9.81, 0.0))
    }

    /// The ground truth `mri_from_robot`.
    pub fn mri_from_robot_true(&self) -> Transform {
        self.registration
            .mri_from_robot_true
            .to_transform(Frame::Mri, Frame::Robot)
    }
}
