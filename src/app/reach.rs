//! `reach`: which part of the gland the robot reaches, and what stops the rest.

use super::error::count;
use super::{AppError, Inputs};
use crate::collision::Scene;
use crate::geometry::Sampling;
use crate::limits::counts;
use crate::model::JointId;
use crate::reach::{Limits, Ranges, ReachConfig, analyse, place_spans};
use crate::report::ReachReport;
use crate::rom::{notes_figures, range_of_motion, urdf_interval};

/// What `reach` is asked.
#[derive(Clone, Copy, Debug, clap::Args)]
pub struct ReachRequest {
    /// Gland samples.
    #[arg(long, value_name = "N", default_value_t = 1_000_000, allow_negative_numbers = true,
          value_parser = super::args::parse_count::<1, { super::counts::REACH_SAMPLES }>)]
    pub samples: usize,
    /// Seed of the samples (default: the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// How the samples are drawn.
    #[arg(long, value_enum, default_value_t = Sampling::Volume)]
    pub sampling: Sampling,
    /// The ranges of motion to hold the samples to.
    #[arg(long, value_enum, default_value_t = Limits::Urdf)]
    pub limits: Limits,
}

/// Runs the reach analysis.
pub fn reach(inputs: &Inputs, req: &ReachRequest) -> Result<ReachReport, AppError> {
    count("--samples", req.samples, counts::REACH_SAMPLES)?;
    let (scenario, model) = inputs.load()?;
    let gland = scenario.gland();
    let rom =
        range_of_motion(&model, &gland).map_err(|e| AppError::input(scenario.path.display(), e))?;
    let derived = Ranges {
        translation: rom.translation,
        rotation: rom.rotation,
        insertion: rom.insertion,
    };
    let scene = Scene::new(&model, gland, scenario.rectal_wall_gap());
    let config = ReachConfig {
        samples: req.samples,
        seed: req.seed.unwrap_or(scenario.seed),
        sampling: req.sampling,
    };
    let (ranges, tally) = match req.limits {
        Limits::Urdf => {
            let r = Ranges {
                translation: urdf_interval(&model, JointId::Translation),
                rotation: urdf_interval(&model, JointId::Rotation),
                insertion: urdf_interval(&model, JointId::Insertion),
            };
            (r, analyse(&scene, &r, &config))
        }
        Limits::Derived => (derived, analyse(&scene, &derived, &config)),
        Limits::Seed => {
            let notes = notes_figures(&model, gland.radius, scenario.rectal_wall_gap());
            let spans = [
                notes.translation_span,
                notes.rotation_span,
                notes.insertion_depth,
            ];
            place_spans(&scene, spans, &derived, &config)
        }
    };
    Ok(ReachReport::new(
        &gland,
        scenario.rectal_wall_gap(),
        config.seed,
        config.sampling,
        req.limits.name(),
        &ranges,
        &tally,
        &derived,
    ))
}
