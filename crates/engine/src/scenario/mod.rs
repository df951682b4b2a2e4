//! The scenario file (`assets/scenario.toml`): the world around the robot.
//!
//! The URDF describes the robot; the scenario holds everything else: where the
//! gland is, where the robot truly sits in the scanner, the marker noise, the
//! calibration method, the needle deflection, the targets, the physics and the
//! outputs. Every field carries its unit in its name;
//! unknown keys are rejected, and errors name the file, the field and the line.

use crate::frames::{Frame, Transform};
use crate::geometry::{Gland, m, point_m};
use nalgebra::{UnitQuaternion, Vector3};
use serde::Deserialize;
use std::path::{Path, PathBuf};

mod imaging;
mod sections;
mod serve;
mod tissue;
pub use imaging::ImagingSection;
pub use sections::MarkerSource;
pub use sections::{
    CalibrationSection, DeflectionModelName, DeflectionSection, FIRING_SPEED_MM_S, GivenFrame,
    GlandSection, InsertionMode, MarkersSection, NoiseModelName, OutputSection, PhysicsSection,
    RegistrationSection, THROW_MM, TargetsSection,
};
pub use serve::{FaultSpec, ServeSection, parse_fault};
pub use tissue::{BendingFields, LayerFields, SuspensionFields, TissueSection};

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
    /// A field whose value is out of range: the file, the dotted field,
    /// its line when it is in the file (not a default).
    #[error(transparent)]
    Invalid(crate::problem::Located),
}

/// The 1-based line of the dotted `field` in TOML `text`, if it is there.
pub fn field_line(text: &str, field: &str) -> Option<usize> {
    key_line(text, &field.split('.').collect::<Vec<_>>())
}

/// The 1-based line of the value at the key path `keys` in TOML `text`
/// (each key whole: `["axes", "markers.noise_mm"]` is the quoted key
/// under `[axes]`), if it can be found.
pub fn key_line(text: &str, keys: &[&str]) -> Option<usize> {
    let root = toml::de::DeTable::parse(text).ok()?;
    let (first, rest) = keys.split_first()?;
    let mut node = root.get_ref().get(*first)?;
    for key in rest {
        node = node.get_ref().get(*key)?;
    }
    let start = node.span().start;
    Some(text[..start.min(text.len())].matches('\n').count() + 1)
}

/// A rigid transform as a user writes it: millimetres and URDF-style
/// roll-pitch-yaw in degrees (fixed axes X, Y, Z), or a 4x4 homogeneous
/// matrix by rows with its translation in millimetres (as `calibrate`
/// prints it), checked as rigid.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RigidMm {
    /// Translation, mm.
    #[serde(default, deserialize_with = "three_opt")]
    pub translation_mm: Option<[f64; 3]>,
    /// Roll, pitch, yaw about fixed X, Y, Z, degrees.
    #[serde(default, deserialize_with = "three_opt")]
    pub rpy_deg: Option<[f64; 3]>,
    /// The whole transform as four rows of four numbers, translation in mm.
    #[serde(default)]
    pub matrix_mm: Option<Vec<Vec<f64>>>,
}

impl RigidMm {
    /// Translation and roll-pitch-yaw.
    pub fn from_rpy(translation_mm: [f64; 3], rpy_deg: [f64; 3]) -> Self {
        Self {
            translation_mm: Some(translation_mm),
            rpy_deg: Some(rpy_deg),
            matrix_mm: None,
        }
    }

    /// As a `to_from_from` transform, metres; `field` names it in the error.
    pub fn checked(&self, to: Frame, from: Frame, field: &str) -> Result<Transform, String> {
        match (&self.matrix_mm, self.translation_mm, self.rpy_deg) {
            (Some(rows), None, None) => {
                let m = four_by_four(rows).map_err(|e| format!("{field}.matrix_mm: {e}"))?;
                Transform::from_matrix_mm(to, from, &m)
                    .map_err(|e| format!("{field}.matrix_mm: {e}"))
            }
            (None, Some(t), Some(rpy)) => {
                if let Some(v) = t.iter().find(|v| !v.is_finite()) {
                    return Err(format!(
                        "{field}.translation_mm: {v} is not a finite number"
                    ));
                }
                if let Some(v) = rpy.iter().find(|v| !v.is_finite()) {
                    return Err(format!("{field}.rpy_deg: {v} is not a finite number"));
                }
                let [r, p, y] = rpy.map(f64::to_radians);
                Ok(Transform::from_parts(
                    to,
                    from,
                    Vector3::from(t.map(m)),
                    UnitQuaternion::from_euler_angles(r, p, y),
                ))
            }
            (Some(_), _, _) => Err(format!(
                "{field}: give either matrix_mm or translation_mm and rpy_deg, not both"
            )),
            (None, None, _) => Err(format!(
                "{field}: translation_mm is missing (give translation_mm and rpy_deg, or matrix_mm)"
            )),
            (None, _, None) => Err(format!(
                "{field}: rpy_deg is missing (give translation_mm and rpy_deg, or matrix_mm)"
            )),
        }
    }
}

/// Four rows of four numbers.
pub fn four_by_four(rows: &[Vec<f64>]) -> Result<[[f64; 4]; 4], String> {
    if rows.len() != 4 {
        return Err(format!(
            "expected 4 rows of 4 numbers, got {} rows",
            rows.len()
        ));
    }
    let mut out = [[0.0; 4]; 4];
    for (k, (o, r)) in out.iter_mut().zip(rows).enumerate() {
        *o = <[f64; 4]>::try_from(r.as_slice())
            .map_err(|_| format!("row {} has {} numbers, expected 4", k + 1, r.len()))?;
    }
    Ok(out)
}

fn three_opt<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<[f64; 3]>, D::Error> {
    three(d).map(Some)
}

/// Exactly three numbers: serde would take the first three of a longer
/// array and drop the rest.
fn three<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    let v: Vec<f64> = Vec::deserialize(d)?;
    <[f64; 3]>::try_from(v.as_slice()).map_err(|_| {
        serde::de::Error::custom(format!("expected exactly 3 numbers, got {}", v.len()))
    })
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
    /// Marker observation noise.
    #[serde(default)]
    pub markers: MarkersSection,
    /// The calibration scans of the markers (`markers.source = "image"`).
    #[serde(default)]
    pub imaging: ImagingSection,
    /// The calibration method.
    #[serde(default)]
    pub calibration: CalibrationSection,
    /// Needle deflection.
    #[serde(default)]
    pub deflection: DeflectionSection,
    /// The tissue around the needle and the gland.
    #[serde(default)]
    pub tissue: TissueSection,
    /// The campaign's targets.
    #[serde(default)]
    pub targets: TargetsSection,
    /// Physics settings.
    #[serde(default)]
    pub physics: PhysicsSection,
    /// Output paths.
    #[serde(default)]
    pub output: OutputSection,
    /// The robot server.
    #[serde(default)]
    pub serve: ServeSection,
    /// Design overrides of the URDF (none: the URDF as written).
    #[serde(default)]
    pub robot: crate::model::Design,
    /// The text as read (not a TOML field).
    #[serde(skip)]
    pub text: String,
    /// Where the file was read from (not a TOML field).
    #[serde(skip)]
    pub path: PathBuf,
}

/// `value` at the dotted `field` of `table`, creating tables on the way.
pub fn set_field(table: &mut toml::Table, field: &str, value: toml::Value) -> Result<(), String> {
    let mut keys: Vec<&str> = field.split('.').collect();
    let last = keys
        .pop()
        .filter(|k| !k.is_empty())
        .ok_or("an empty field name")?;
    let mut node = table;
    for k in keys {
        let entry = node
            .entry(k.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        node = match entry {
            toml::Value::Table(t) => t,
            _ => return Err(format!("'{k}' is a value, not a section")),
        };
    }
    node.insert(last.to_string(), value);
    Ok(())
}

impl Scenario {
    /// Reads, parses and validates a scenario file (on disk or built in:
    /// [`crate::builtin`]).
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = crate::builtin::read_to_string(path).map_err(|source| ScenarioError::Read {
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
            message: match text.parse::<toml::Table>() {
                Ok(t) if t.contains_key("axes") => "a study file (it has [axes]), not a scenario: run it with `needle-twin sweep FILE`, which reads the scenario its `scenario = ...` names".to_string(),
                _ => e.to_string().trim_end().to_string(),
            },
        })?;
        let mut s = s;
        s.text = text.to_string();
        s.validate(file)?;
        Ok(s)
    }

    /// This scenario with the dotted `field` set to `value` (as a study's
    /// `[set]` or a notebook's override does), checked as the file is. A bad
    /// value of `field` itself is named without a line: it is not in the file.
    pub fn with_field(&self, field: &str, value: toml::Value) -> Result<Self, ScenarioError> {
        let file = self.path.display().to_string();
        let invalid = |problem: String| {
            ScenarioError::Invalid(crate::problem::Located::new(&file, problem).in_field(field))
        };
        let mut table: toml::Table =
            toml::from_str(&self.text).map_err(|e| ScenarioError::Parse {
                file: file.clone(),
                message: e.to_string().trim_end().to_string(),
            })?;
        set_field(&mut table, field, value).map_err(&invalid)?;
        let text = toml::to_string(&table).map_err(|e| invalid(e.to_string()))?;
        let mut s = Self::from_toml_str(&text, &file).map_err(|e| match e {
            ScenarioError::Invalid(p) if p.field.as_deref() == Some(field) => invalid(p.problem),
            ScenarioError::Parse { message, .. } => invalid(message),
            other => other,
        })?;
        s.path = self.path.clone();
        Ok(s)
    }

    /// `field` of `file` refused for `problem`, at its line in the text.
    fn invalid(&self, file: &str, field: &str, problem: String) -> ScenarioError {
        ScenarioError::Invalid(
            crate::problem::Located::new(file, problem)
                .at_line(field_line(&self.text, field))
                .in_field(field),
        )
    }

    fn validate(&self, file: &str) -> Result<(), ScenarioError> {
        let bad = |field: &str, problem: String| self.invalid(file, field, problem);
        for (field, range, values) in self.numbers().into_iter().chain(self.imaging.numbers()) {
            range.check(&values).map_err(|p| bad(field, p))?;
        }
        self.robot
            .check_ranges()
            .map_err(|(field, p)| bad(field, p))?;
        self.registration
            .mri_from_robot_true
            .checked(Frame::Mri, Frame::Robot, "registration.mri_from_robot_true")
            .map_err(|e| {
                let (field, problem) = e.split_once(": ").unwrap_or((&e, ""));
                bad(field, problem.to_string())
            })?;
        if let Some(mount) = &self.registration.robot_from_zframe {
            mount
                .checked(
                    Frame::Robot,
                    Frame::Marker,
                    "registration.robot_from_zframe",
                )
                .map_err(|e| {
                    let (field, problem) = e.split_once(": ").unwrap_or((&e, ""));
                    bad(field, problem.to_string())
                })?;
        }
        if self.calibration.method == crate::calibration::Method::Given {
            return Err(bad(
                "calibration.method",
                "'given' is a registration read from a file (--registration FILE), not a \
                 way to calibrate from the scenario's markers: stepwise or least-squares"
                    .into(),
            ));
        }
        if let Some(k) = self.markers.noisy.iter().find(|k| !(1..=4).contains(*k)) {
            return Err(bad(
                "markers.noisy",
                format!("marker {k} does not exist: markers are 1..4"),
            ));
        }
        self.imaging.check().map_err(|(field, p)| bad(field, p))?;
        self.validate_tissue(file)?;
        for f in &self.serve.faults {
            parse_fault(f).map_err(|problem| bad("serve.faults", problem))?;
        }
        Ok(())
    }

    /// Every number of the scenario outside `[tissue]` (which
    /// `validate_tissue` checks), by field: each has its range in
    /// [`crate::limits`].
    fn numbers(&self) -> Vec<(&'static str, &'static crate::limits::Range, Vec<f64>)> {
        let (g, mk, ph) = (&self.gland, &self.markers, &self.physics);
        vec![
            (
                "gland.centre_mm",
                &crate::limits::GLAND_CENTRE_MM,
                g.centre_mm.to_vec(),
            ),
            (
                "gland.radius_mm",
                &crate::limits::GLAND_RADIUS_MM,
                vec![g.radius_mm],
            ),
            (
                "gland.rectal_wall_gap_mm",
                &crate::limits::GLAND_RECTAL_WALL_GAP_MM,
                vec![g.rectal_wall_gap_mm],
            ),
            (
                "markers.noise_mm",
                &crate::limits::MARKERS_NOISE_MM,
                vec![mk.noise_mm],
            ),
            (
                "markers.step_mm",
                &crate::limits::MARKERS_STEP_MM,
                vec![mk.step_mm],
            ),
            (
                "deflection.angle_deg",
                &crate::limits::DEFLECTION_ANGLE_DEG,
                vec![self.deflection.angle_deg],
            ),
            (
                "physics.dt_ms",
                &crate::limits::PHYSICS_DT_MS,
                vec![ph.dt_ms],
            ),
            (
                "physics.solver_iterations",
                &crate::limits::PHYSICS_SOLVER_ITERATIONS,
                vec![ph.solver_iterations as f64],
            ),
            (
                "physics.stiffness_per_s2",
                &crate::limits::PHYSICS_STIFFNESS_PER_S2,
                vec![ph.stiffness_per_s2],
            ),
            (
                "physics.length_unit_m",
                &crate::limits::PHYSICS_LENGTH_UNIT_M,
                vec![ph.length_unit_m],
            ),
            (
                "physics.gravity_mri_m_per_s2",
                &crate::limits::PHYSICS_GRAVITY_MRI_M_PER_S2,
                ph.gravity_mri_m_per_s2.to_vec(),
            ),
            (
                "physics.insertion_speed_mm_s",
                &crate::limits::PHYSICS_INSERTION_SPEED_MM_S,
                ph.insertion_speed_mm_s.into_iter().collect(),
            ),
            (
                "physics.throw_mm",
                &crate::limits::PHYSICS_THROW_MM,
                vec![ph.throw_mm],
            ),
            (
                "physics.firing_speed_mm_s",
                &crate::limits::PHYSICS_FIRING_SPEED_MM_S,
                vec![ph.firing_speed_mm_s],
            ),
            (
                "serve.speed",
                &crate::limits::SERVE_SPEED,
                vec![self.serve.speed],
            ),
            (
                "serve.stream_hz",
                &crate::limits::SERVE_STREAM_HZ,
                vec![self.serve.stream_hz],
            ),
            (
                "output.record_hz",
                &crate::limits::OUTPUT_RECORD_HZ,
                vec![self.output.record_hz],
            ),
        ]
        .into_iter()
        .chain(self.robot.numbers())
        .collect()
    }

    /// The motion sequence's settings: the defaults, with the insertion
    /// speed and mode `[physics]` asks for.
    pub fn control_config(&self) -> crate::sim::ControlConfig {
        let ph = &self.physics;
        crate::sim::ControlConfig {
            insertion_speed: ph.insertion_speed_mm_s.map(|v| v / 1e3),
            throw: (ph.insertion == InsertionMode::Fired).then(|| crate::sim::Throw {
                stroke: ph.throw_mm / 1e3,
                speed: ph.firing_speed_mm_s / 1e3,
            }),
            ..Default::default()
        }
    }

    /// The tissue model of `[tissue]`, SI (none: the rigid world).
    pub fn tissue(&self) -> Option<crate::tissue::TissueModel> {
        self.tissue.model()
    }

    /// A path given in the scenario, resolved against the scenario file's folder.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        match self.path.parent() {
            Some(dir) if p.is_relative() => dir.join(p),
            _ => p.to_path_buf(),
        }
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
        let given = point_m(self.gland.centre_mm);
        let centre = match self.gland.frame {
            GivenFrame::Robot => given,
            GivenFrame::Mri => self.mri_from_robot_true().inverse().apply(&given),
        };
        Gland {
            centre,
            radius: m(self.gland.radius_mm),
        }
    }

    /// The gland's centre as the scanner sees it (MRI frame), metres.
    pub fn gland_mri(&self) -> nalgebra::Point3<f64> {
        self.mri_from_robot_true().apply(&self.gland().centre)
    }

    /// The gland where a robot with the registration `belief` places it in
    /// its own frame: seen in the image, carried back by its belief (the
    /// true gland when the belief is the truth).
    pub fn believed_gland(&self, belief: &Transform) -> Gland {
        Gland {
            centre: belief.inverse().apply(&self.gland_mri()),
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
            .apply_vector(&Vector3::from(self.physics.gravity_mri_m_per_s2))
    }

    /// The physics settings of `[physics]`, with this scenario's gravity and
    /// gland (robot frame); damping is critical, `2 sqrt(k)`.
    pub fn sim_config(&self) -> crate::sim::SimConfig {
        let ph = &self.physics;
        crate::sim::SimConfig::with_gravity(self.gravity_robot())
            .with_gland(self.gland())
            .with_stiffness(ph.stiffness_per_s2)
            .with_dt(ph.dt_ms / 1e3)
            .with_length_unit(ph.length_unit_m)
            .with_solver_iterations(ph.solver_iterations)
            .with_schedule(ph.schedule)
            .with_tissue_of(self.tissue())
    }

    /// Where the Z-frame sits on the robot, `robot_from_zframe` (the
    /// fiducial frame, [`Frame::Marker`]); none when the scenario gives none.
    pub fn robot_from_zframe(&self) -> Option<Transform> {
        // Checked when the scenario was read.
        self.registration
            .robot_from_zframe
            .as_ref()
            .and_then(|r| r.checked(Frame::Robot, Frame::Marker, "").ok())
    }

    /// The ground truth `mri_from_robot`.
    pub fn mri_from_robot_true(&self) -> Transform {
        // Checked when the scenario was read.
        self.registration
            .mri_from_robot_true
            .checked(Frame::Mri, Frame::Robot, "")
            .unwrap_or_else(|_| {
                Transform::new(Frame::Mri, Frame::Robot, nalgebra::Isometry3::identity())
            })
    }
}

#[cfg(test)]
mod tests {
    use super::Scenario;

    /// Each number's typed range is the table's row for the field it is
    /// checked as (a row pasted under the wrong field would check it
    /// against another quantity's bounds), and every scenario number outside
    /// `[tissue]` is there: the shipped scenario with every `[robot]` field
    /// lists 17 fields outside `[robot]`
    /// and its 13 (each listed even when unset).
    #[test]
    fn each_number_is_checked_against_its_own_fields_range() {
        let path = crate::builtin::path(crate::builtin::SCENARIO);
        let text = crate::builtin::read_to_string(&path).unwrap();
        let s = Scenario::from_toml_str(&text, "scenario.toml").unwrap();
        let numbers = s.numbers();
        for (field, range, _) in &numbers {
            let row = crate::limits::range(field).unwrap();
            assert_eq!(row.name, range.name, "{field}");
            assert_eq!(row, *range, "{field}");
        }
        assert_eq!(numbers.len(), 17 + 13);
    }
}
