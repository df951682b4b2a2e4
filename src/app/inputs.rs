//! Where a command's scenario and URDF come from: the scenario file (default
//! `assets/scenario.toml` in the working folder, else the built-in one) and
//! the URDF it names, unless `--urdf` overrides it.

use super::AppError;
use crate::model::RobotModel;
use crate::scenario::Scenario;
use std::path::{Path, PathBuf};

/// The scenario and URDF files a command was pointed at.
#[derive(Clone, Debug, Default)]
pub struct Inputs {
    /// `--scenario`, or none for the default.
    pub scenario: Option<PathBuf>,
    /// `--urdf`, or none for the scenario's.
    pub urdf: Option<PathBuf>,
    /// A scenario already read (and perhaps changed field by field, as the
    /// Python package's `Scenario.set` does), used instead of `scenario`'s file.
    pub loaded: Option<Scenario>,
}

impl Inputs {
    /// The scenario.
    pub fn scenario(&self) -> Result<Scenario, AppError> {
        if let Some(s) = &self.loaded {
            return Ok(s.clone());
        }
        let path = match &self.scenario {
            Some(p) => p.clone(),
            None => crate::builtin::default_path(crate::builtin::SCENARIO).0,
        };
        Ok(Scenario::from_file(path)?)
    }

    /// What to tell a user whose command takes the built-in scenario: none
    /// when a scenario was given, or the working folder has
    /// `assets/scenario.toml` (the command's output names it then).
    pub fn builtin_note(&self) -> Option<String> {
        let given = self.scenario.is_some() || self.loaded.is_some();
        let (path, builtin) = crate::builtin::default_path(crate::builtin::SCENARIO);
        (!given && builtin).then(|| {
            format!(
                "note: no {} in this folder: the built-in scenario ({}) is used; `needle-twin init` writes it out to edit",
                crate::builtin::SCENARIO,
                path.display()
            )
        })
    }

    /// The URDF given with `--urdf`, or the scenario's; with a scenario
    /// given, its `[robot]` overrides applied.
    pub fn model(&self) -> Result<RobotModel, AppError> {
        match &self.urdf {
            Some(p) if self.scenario.is_none() && self.loaded.is_none() => {
                Ok(RobotModel::from_file(p)?)
            }
            _ => self.model_for(&self.scenario()?),
        }
    }

    /// The URDF given with `--urdf`, or `scenario`'s. A scenario's URDF that
    /// cannot be read is reported with the scenario's field and line and the
    /// path it resolved to (a copied scenario keeps its relative `urdf`).
    pub fn model_for(&self, scenario: &Scenario) -> Result<RobotModel, AppError> {
        let model = self.urdf_model(scenario)?.with_design(&scenario.robot)?;
        check_gland_units(scenario, &model)?;
        Ok(model)
    }

    /// The URDF as written: `--urdf`, else the scenario's.
    fn urdf_model(&self, scenario: &Scenario) -> Result<RobotModel, AppError> {
        if let Some(p) = &self.urdf {
            return Ok(RobotModel::from_file(p)?);
        }
        let path = scenario.urdf_path();
        match RobotModel::from_file(&path) {
            Err(crate::model::ModelError::Read { source, .. }) => {
                let line = crate::scenario::field_line(&scenario.text, "urdf")
                    .map(|l| format!("line {l}: "))
                    .unwrap_or_default();
                let relative = if scenario.urdf.is_relative() {
                    " (a relative urdf is taken from the scenario's folder)"
                } else {
                    ""
                };
                Err(AppError::input(
                    scenario.path.display(),
                    format!(
                        "{line}field 'urdf' = {:?} is {}{relative}, which cannot be read: {source}",
                        scenario.urdf.display().to_string(),
                        tidy(&path).display()
                    ),
                ))
            }
            other => Ok(other?),
        }
    }

    /// Both.
    pub fn load(&self) -> Result<(Scenario, RobotModel), AppError> {
        let scenario = self.scenario()?;
        let model = self.model_for(&scenario)?;
        Ok((scenario, model))
    }
}

/// Refuses a gland centre that encloses the end effector and would clear
/// it read in another unit (`units::gland`), naming the field and line.
fn check_gland_units(scenario: &Scenario, model: &RobotModel) -> Result<(), AppError> {
    let truth = scenario.mri_from_robot_true();
    let frame = scenario.gland.frame;
    crate::units::gland(
        model,
        scenario.gland.centre_mm,
        scenario.gland.radius_mm,
        |p| match frame {
            crate::scenario::GivenFrame::Robot => p,
            crate::scenario::GivenFrame::Mri => truth.inverse().apply(&p),
        },
    )
    .map_err(|problem| {
        let line = crate::scenario::field_line(&scenario.text, "gland.centre_mm")
            .map(|l| format!("line {l}: "))
            .unwrap_or_default();
        AppError::input(
            scenario.path.display(),
            format!(
                "{line}field 'gland.centre_mm' (frame {}): {problem}",
                match frame {
                    crate::scenario::GivenFrame::Robot => "robot",
                    crate::scenario::GivenFrame::Mri => "mri",
                }
            ),
        )
    })
}

/// Logged steps per simulated second: `given` on the command line, else the
/// scenario's `[output]`; positive and finite.
pub(crate) fn record_hz(given: Option<f64>, scenario: &Scenario) -> Result<f64, AppError> {
    let hz = given.unwrap_or(scenario.output.record_hz);
    super::in_range(&crate::limits::OUTPUT_RECORD_HZ, hz)?;
    Ok(hz)
}

/// `path` with its `.` and `..` resolved by name (it need not exist).
fn tidy(path: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir
                if matches!(out.components().next_back(), Some(Component::Normal(_))) =>
            {
                out.pop();
            }
            other => out.push(other),
        }
    }
    out
}
