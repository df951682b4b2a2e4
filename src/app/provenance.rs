//! What every recording keeps of how it was made: the program, the command
//! line, the scenario and URDF files and their texts; for a simulation also
//! the physics and control settings and the plan, so that `replay` can run it
//! again. One builder makes all of them.

use super::AppError;
use crate::model::RobotModel;
use crate::record::{PlanEntry, SimProvenance, SimSettings};
use crate::scenario::Scenario;
use crate::sim::{ControlConfig, Planned, SimConfig};

/// `needle-twin <version>`.
pub(crate) fn program() -> String {
    format!("needle-twin {}", env!("CARGO_PKG_VERSION"))
}

/// The inputs a run was made from.
#[derive(Clone, Debug)]
pub(crate) struct Provenance {
    /// `needle-twin <version>`.
    pub program: String,
    /// The command line as given.
    pub command_line: Vec<String>,
    /// The scenario file.
    pub scenario_file: String,
    /// Its text as read.
    pub scenario_text: String,
    /// The URDF file.
    pub urdf_file: String,
    /// Its text as read.
    pub urdf_text: String,
}

impl Provenance {
    /// The provenance of a run of this process on `scenario` and `model`.
    pub fn new(scenario: &Scenario, model: &RobotModel) -> Self {
        Self {
            program: program(),
            command_line: std::env::args_os()
                .map(|a| a.to_string_lossy().into_owned())
                .collect(),
            scenario_file: scenario.path.display().to_string(),
            scenario_text: scenario.text.clone(),
            urdf_file: model.source.clone(),
            urdf_text: model.urdf_text.clone(),
        }
    }

    /// The provenance of a simulation: everything `replay` needs.
    pub fn simulation(
        &self,
        seed: u64,
        sim: &SimConfig,
        control: &ControlConfig,
        plan: &[Planned],
        separate_worlds: bool,
    ) -> SimProvenance {
        SimProvenance {
            program: self.program.clone(),
            command_line: self.command_line.clone(),
            seed,
            scenario_file: self.scenario_file.clone(),
            scenario_text: self.scenario_text.clone(),
            urdf_file: self.urdf_file.clone(),
            urdf_text: self.urdf_text.clone(),
            sim: SimSettings::from(sim),
            control: *control,
            plan: plan.iter().map(PlanEntry::from).collect(),
            separate_worlds,
            run_id: None,
        }
    }

    /// The provenance of a calibration of `kind` with its `config`, as JSON text.
    pub fn calibration(&self, kind: &str, config: &serde_json::Value) -> Result<String, AppError> {
        let value = serde_json::json!({
            "program": self.program,
            "command_line": self.command_line,
            "kind": kind,
            "config": config,
            "scenario_file": self.scenario_file,
            "scenario_text": self.scenario_text,
            "urdf_file": self.urdf_file,
            "urdf_text": self.urdf_text,
        });
        to_text(&value)
    }

    /// The recording id of `command` on these inputs and `extra` (the
    /// command's own settings): the same inputs give the same id.
    pub fn recording_id(&self, command: &str, extra: &str) -> String {
        crate::record::recording_id(
            command,
            &[
                self.scenario_text.as_bytes(),
                self.urdf_text.as_bytes(),
                extra.as_bytes(),
            ],
        )
    }
}

/// `value` as pretty JSON text; a value that cannot be serialised is a fault.
pub(crate) fn to_text<T: serde::Serialize>(value: &T) -> Result<String, AppError> {
    serde_json::to_string_pretty(value)
        .map_err(|e| AppError::Internal(format!("provenance cannot be serialised: {e}")))
}

/// `value` as compact JSON text, for recording ids.
pub(crate) fn to_compact<T: serde::Serialize>(value: &T) -> Result<String, AppError> {
    serde_json::to_string(value)
        .map_err(|e| AppError::Internal(format!("provenance cannot be serialised: {e}")))
}

/// The commit this binary was built from (`build.rs`), if it was built in a
/// git checkout.
pub(crate) fn commit() -> Option<String> {
    option_env!("NEEDLE_TWIN_COMMIT")
        .filter(|c| !c.is_empty())
        .map(str::to_string)
}

/// What this process's manifest says of it: the commit, the command line.
pub(crate) fn built() -> crate::manifest::Built {
    crate::manifest::Built {
        commit: commit(),
        command_line: std::env::args_os()
            .map(|a| a.to_string_lossy().into_owned())
            .collect(),
    }
}
