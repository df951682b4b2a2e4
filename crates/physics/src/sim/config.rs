//! The physics settings of a world, checked before any world is built.

use crate::geometry::Gland;
use nalgebra::Vector3;

/// Settings of the physics world: made by [`SimConfig::with_gravity`],
/// changed by its `with_*` methods, read by its getters, and checked as a
/// whole ([`SimConfig::validate`]) by every world built from them, so that
/// no world runs on settings the table of limits refuses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimConfig {
    /// Fixed time step, seconds.
    pub(crate) dt: f64,
    /// Gravity in the robot frame, m/s^2.
    pub(crate) gravity_robot: Vector3<f64>,
    /// Motor stiffness (Rapier's acceleration-based model: 1/s^2).
    pub(crate) stiffness: f64,
    /// Motor damping (1/s).
    pub(crate) damping: f64,
    /// Rapier's length unit, metres: the typical size of the bodies.
    pub(crate) length_unit: f64,
    /// Solver iterations per step.
    pub(crate) solver_iterations: usize,
    /// The gland, robot frame: a sensor the needle enters and a solid the end
    /// effector must not touch. None: a robot alone.
    pub(crate) gland: Option<Gland>,
    /// The tissue around the needle and the gland (needs a gland). None:
    /// the rigid world, where nothing pushes back.
    pub(crate) tissue: Option<crate::tissue::TissueModel>,
    /// Which steps the physics takes (the rest glide).
    pub(crate) schedule: Schedule,
}

/// Which steps of a motion the physics takes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Schedule {
    /// Every step, at the configured time step.
    Fixed,
    /// Only where something can happen: in free air, with the tissue at
    /// rest and the robot clear of the gland, the joints are put on their
    /// setpoints without a physics step, up to a lead before the needle
    /// leaves the end effector; once the needle's tip is measured the
    /// tissue lets go of it and it is withdrawn so. Landed tips within
    /// 0.005 mm of [`Schedule::Fixed`] (BENCHMARKS.md, "Step schedule").
    #[default]
    Events,
}

impl SimConfig {
    /// The defaults for this millimetre-sized robot, with gravity `gravity_robot`.
    ///
    /// Length unit 0.01 m: Rapier scales its allowed contact penetration
    /// (0.005 length units), prediction distance and sleep threshold
    /// (0.05 length units/s) by it. Its default of 1 m, a body the size of a
    /// person, would let the 1.27 mm needle sink 5 mm into a contact and would
    /// call a carriage moving at its full 20 mm/s at rest.
    /// Stiffness and damping: see the gain table in docs/commands.md (`simulate`), measured by
    /// `cargo run --release --example motor_gains`.
    /// Time step 2 ms and one solver iteration (Rapier's default is 4, each a
    /// substep of dt/4 that redoes the multibody's kinematics and mass
    /// matrix). The joints are reduced coordinates, exact by construction,
    /// and the motors are implicit, so neither buys accuracy here: against
    /// 1 ms and 4 iterations, the default run's 101 landed tips, errors and
    /// gland motions move by at most 0.008 mm and its forces by 0.006 N,
    /// at 3.4 times the speed (BENCHMARKS.md, "Step and iterations").
    /// A settle detector's window is counted in steps, so settle times
    /// grow with dt (20 steps: 40 ms at the least).
    pub fn with_gravity(gravity_robot: Vector3<f64>) -> Self {
        Self {
            dt: 2e-3,
            gravity_robot,
            stiffness: 1e6,
            damping: 2e3,
            length_unit: 0.01,
            solver_iterations: 1,
            gland: None,
            tissue: None,
            schedule: Schedule::Events,
        }
    }

    /// The same settings with motor stiffness `k` (1/s^2) and critical
    /// damping `2 sqrt(k)`.
    pub fn with_stiffness(self, k: f64) -> Self {
        Self {
            stiffness: k,
            damping: 2.0 * k.max(0.0).sqrt(),
            ..self
        }
    }

    /// Fixed time step, seconds.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Gravity in the robot frame, m/s^2.
    pub fn gravity_robot(&self) -> Vector3<f64> {
        self.gravity_robot
    }

    /// Motor stiffness (1/s^2).
    pub fn stiffness(&self) -> f64 {
        self.stiffness
    }

    /// Motor damping (1/s).
    pub fn damping(&self) -> f64 {
        self.damping
    }

    /// Rapier's length unit, metres.
    pub fn length_unit(&self) -> f64 {
        self.length_unit
    }

    /// Solver iterations per step.
    pub fn solver_iterations(&self) -> usize {
        self.solver_iterations
    }

    /// The gland, robot frame (none: a robot alone).
    pub fn gland(&self) -> Option<Gland> {
        self.gland
    }

    /// The tissue (none: the rigid world).
    pub fn tissue(&self) -> Option<crate::tissue::TissueModel> {
        self.tissue
    }

    /// Which steps the physics takes.
    pub fn schedule(&self) -> Schedule {
        self.schedule
    }

    /// The same settings with `dt` set (checked when a world is built).
    pub fn with_dt(self, dt: f64) -> Self {
        Self { dt, ..self }
    }

    /// The same settings with `damping` set (checked when a world is built).
    pub fn with_damping(self, damping: f64) -> Self {
        Self { damping, ..self }
    }

    /// The same settings with `length_unit` set (checked when a world is built).
    pub fn with_length_unit(self, length_unit: f64) -> Self {
        Self {
            length_unit,
            ..self
        }
    }

    /// The same settings with `solver_iterations` set (checked when a world is built).
    pub fn with_solver_iterations(self, solver_iterations: usize) -> Self {
        Self {
            solver_iterations,
            ..self
        }
    }

    /// The same settings with `schedule` set (checked when a world is built).
    pub fn with_schedule(self, schedule: Schedule) -> Self {
        Self { schedule, ..self }
    }

    /// Every setting runnable, or the first that is not.
    pub fn validate(&self) -> Result<(), SimError> {
        let config = self;
        let setting = |field, ok: bool, problem: String| {
            if ok {
                Ok(())
            } else {
                Err(SimError::Setting { field, problem })
            }
        };
        // The ranges of the quantities these settings are made from, in
        // the units the table gives them.
        for (field, quantity, values) in [
            ("dt", &crate::limits::PHYSICS_DT_MS, vec![config.dt * 1e3]),
            (
                "stiffness",
                &crate::limits::PHYSICS_STIFFNESS_PER_S2,
                vec![config.stiffness],
            ),
            (
                "length_unit",
                &crate::limits::PHYSICS_LENGTH_UNIT_M,
                vec![config.length_unit],
            ),
            (
                "gravity",
                &crate::limits::PHYSICS_GRAVITY_MRI_M_PER_S2,
                config.gravity_robot.iter().copied().collect(),
            ),
            (
                "solver_iterations",
                &crate::limits::PHYSICS_SOLVER_ITERATIONS,
                vec![config.solver_iterations as f64],
            ),
        ] {
            quantity
                .check(&values)
                .map_err(|problem| SimError::Setting { field, problem })?;
        }
        setting(
            "damping",
            config.damping.is_finite() && config.damping >= 0.0,
            format!("must not be negative, got {}", config.damping),
        )?;
        if let Some(t) = &config.tissue {
            // The scenario checks the wall against the gap; here only that it can run.
            t.validate(f64::INFINITY).map_err(|e| SimError::Setting {
                field: "tissue",
                problem: e.to_string(),
            })?;
            setting(
                "tissue",
                config.gland.is_some(),
                "needs a gland to act on".into(),
            )?;
        }

        Ok(())
    }

    /// Rapier's integration parameters for these settings.
    pub fn integration_parameters(&self) -> rapier3d::dynamics::IntegrationParameters {
        rapier3d::dynamics::IntegrationParameters {
            dt: self.dt as f32,
            length_unit: self.length_unit as f32,
            num_solver_iterations: self.solver_iterations,
            // No CCD: nothing here moves far enough in a step to tunnel (the
            // needle 0.04 mm a 2 ms step at its 20 mm/s, against its own
            // 1.27 mm and the 30 mm end effector), yet Rapier's automatic
            // CCD tested every body's motion each step: 13 % of the default
            // run, whose results are bit-identical without it.
            max_ccd_substeps: 0,
            ..Default::default()
        }
    }

    /// The same settings with `tissue` around the needle and the gland.
    pub fn with_tissue(self, tissue: crate::tissue::TissueModel) -> Self {
        Self {
            tissue: Some(tissue),
            ..self
        }
    }

    /// The same settings with the gland `gland` (none: the robot alone).
    pub fn with_gland_of(self, gland: Option<Gland>) -> Self {
        Self { gland, ..self }
    }

    /// The same settings in the rigid world: no tissue, or `tissue`'s.
    pub fn with_tissue_of(self, tissue: Option<crate::tissue::TissueModel>) -> Self {
        Self { tissue, ..self }
    }

    /// The same settings with `gland` (robot frame) in the world.
    pub fn with_gland(self, gland: Gland) -> Self {
        Self {
            gland: Some(gland),
            ..self
        }
    }
}

/// Why a world cannot be built from a model.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The loader did not produce a body or joint the model has.
    #[error("{file}: the physics loader produced no {what}")]
    Missing {
        /// The URDF.
        file: String,
        /// What is missing, with its URDF name.
        what: String,
    },
    /// A setting that cannot run.
    #[error("physics setting '{field}': {problem}")]
    Setting {
        /// The setting.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
}
