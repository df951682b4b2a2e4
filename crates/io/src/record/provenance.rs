//! What a simulation's recording keeps to be run again and checked: its
//! provenance ([`SimProvenance`]: the model, the physics, the control and
//! the plan, SI) and the tips it measured ([`SimResults`]), each a text
//! document on its own entity. `needle-twin replay` reads both back.

use crate::geometry::Gland;
use crate::sim::{ControlConfig, Planned, SimConfig};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// Entity of the static inputs of the run.
pub const PROVENANCE: &str = "run/provenance";
/// Entity of the measured tips.
pub const RESULTS: &str = "run/results";
/// One planned entry as the recording keeps it (SI).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanEntry {
    /// The tip target, robot frame, m (none for raw joint setpoints).
    pub target_m: Option<[f64; 3]>,
    /// Setpoint: translation m, rotation rad, insertion m.
    pub joints: [f64; 3],
    /// Whether it ran.
    pub execute: bool,
    /// The needle's curvature in tissue (recordings without tissue have none).
    #[serde(default)]
    pub bend: Option<crate::tissue::Bend>,
    /// The gland's motion from rest before the insertion, robot frame, m
    /// (recordings without it have none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prior_motion_m: Option<[f64; 3]>,
}

/// The physics settings as the recording keeps them (SI).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimSettings {
    /// Time step, s.
    pub dt_s: f64,
    /// Gravity, robot frame, m/s^2.
    pub gravity_robot: [f64; 3],
    /// Motor stiffness, 1/s^2.
    pub stiffness: f64,
    /// Motor damping, 1/s.
    pub damping: f64,
    /// Rapier length unit, m.
    pub length_unit_m: f64,
    /// Solver iterations.
    pub solver_iterations: usize,
    /// Gland centre (robot frame, m) and radius (m).
    pub gland: Option<([f64; 3], f64)>,
    /// The tissue (recordings of the rigid world have none).
    #[serde(default)]
    pub tissue: Option<crate::tissue::TissueModel>,
}

impl From<&SimConfig> for SimSettings {
    fn from(c: &SimConfig) -> Self {
        let g = c.gravity_robot();
        Self {
            dt_s: c.dt(),
            gravity_robot: [g.x, g.y, g.z],
            stiffness: c.stiffness(),
            damping: c.damping(),
            length_unit_m: c.length_unit(),
            solver_iterations: c.solver_iterations(),
            gland: c
                .gland()
                .map(|g| ([g.centre.x, g.centre.y, g.centre.z], g.radius)),
            tissue: c.tissue(),
        }
    }
}

impl SimSettings {
    /// Back to a physics configuration.
    pub fn to_config(&self) -> SimConfig {
        let c = SimConfig::with_gravity(Vector3::from(self.gravity_robot))
            .with_dt(self.dt_s)
            .with_stiffness(self.stiffness)
            .with_damping(self.damping)
            .with_length_unit(self.length_unit_m)
            .with_solver_iterations(self.solver_iterations)
            .with_tissue_of(self.tissue);
        match self.gland {
            Some((centre, radius)) => c.with_gland(Gland {
                centre: Point3::from(centre),
                radius,
            }),
            None => c,
        }
    }
}

/// Everything a simulation run needs to be run again.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimProvenance {
    /// `needle-twin <version>`.
    pub program: String,
    /// The command line as given.
    pub command_line: Vec<String>,
    /// The seed of the run.
    pub seed: u64,
    /// The scenario file and its text.
    pub scenario_file: String,
    /// The scenario text as read.
    pub scenario_text: String,
    /// The URDF file and its text.
    pub urdf_file: String,
    /// The URDF text as read.
    pub urdf_text: String,
    /// The physics settings.
    pub sim: SimSettings,
    /// The controller's settings (recordings made before they were kept
    /// used the defaults).
    #[serde(default)]
    pub control: ControlConfig,
    /// The plan, in order.
    pub plan: Vec<PlanEntry>,
    /// Each entry ran in a fresh world from rest (the main job), not one
    /// after another in one world (`simulate`).
    #[serde(default)]
    pub separate_worlds: bool,
    /// The run whose set of files the recording belongs to (`run`'s
    /// manifest), none for other commands and for recordings made before
    /// runs had ids.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_id: Option<String>,
}

/// What the run measured: per plan entry the simulated tip at the
/// measurement (robot frame, m), none when it was rejected or diverged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimResults {
    /// Per plan entry.
    pub tips_m: Vec<Option<[f64; 3]>>,
}

impl From<&Planned> for PlanEntry {
    fn from(p: &Planned) -> Self {
        PlanEntry {
            target_m: p.target.map(|t| [t.x, t.y, t.z]),
            joints: [
                p.solution.joints.translation,
                p.solution.joints.rotation,
                p.solution.joints.insertion,
            ],
            execute: p.execute,
            bend: p.bend,
            prior_motion_m: p.prior_motion.map(|m| [m.x, m.y, m.z]),
        }
    }
}
