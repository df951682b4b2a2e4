//! Monte Carlo study of the calibration (docs/model.md S5): many noisy
//! observation sets of the course notes' pose sequence, each calibrated by the
//! stepwise procedure and by least squares, against the ground truth and
//! beside the FWM predictions. Each trial draws from its own generator,
//! seeded from the study's seed and the trial's index, so the numbers do not
//! depend on the thread count.

use super::{
    FiducialConfig, Noise, least_squares, observe, rotation_error, s5_poses, stepwise,
    translation_error,
};
use crate::frames::Transform;
use crate::geometry::rng_stream;
use crate::model::{MARKER_COUNT, RobotModel};
use nalgebra::Point3;
use rayon::prelude::*;

pub use super::Method;

/// What to run.
#[derive(Clone, Debug, PartialEq)]
pub struct StudyConfig {
    /// Trials.
    pub trials: usize,
    /// Seed.
    pub seed: u64,
    /// Fiducial localisation error.
    pub noise: Noise,
    /// Which markers get it (index k - 1).
    pub noisy: [bool; MARKER_COUNT],
    /// The step `d` of the pose sequence, metres.
    pub step: f64,
    /// The methods to run.
    pub methods: Vec<Method>,
    /// Targets for TRE, robot frame, metres; the first is the gland centre.
    pub targets: Vec<Point3<f64>>,
}

/// One method's errors in one trial, SI; none when the method failed.
#[derive(Clone, Debug, PartialEq)]
pub struct MethodTrial {
    /// Rotation error, radians.
    pub rotation: f64,
    /// Origin error, metres.
    pub translation: f64,
    /// Needle-angle error, radians (none when the method gives no angle).
    pub needle_angle: Option<f64>,
    /// TRE at each target, metres.
    pub tre: Vec<f64>,
}

/// The study's raw results.
#[derive(Clone, Debug, PartialEq)]
pub struct Study {
    /// Per method, per trial (none: the method refused that trial's data).
    pub results: Vec<(Method, Vec<Option<MethodTrial>>)>,
    /// Least-squares FRE per trial, metres, when least squares ran.
    pub fre: Vec<f64>,
    /// FWM predictions for the fiducial configuration.
    pub predicted: Prediction,
}

/// FWM's predictions (RMS values), metres.
#[derive(Clone, Debug, PartialEq)]
pub struct Prediction {
    /// Fiducials: markers times poses.
    pub fiducials: usize,
    /// RMS FLE.
    pub fle_rms: f64,
    /// Eq. 10.
    pub fre_rms: f64,
    /// Eq. 46 at each target.
    pub tre_rms: Vec<f64>,
    /// Whether the formulas' assumption holds: every marker has the same FLE.
    pub applies: bool,
}

/// The observations of trial `trial`, as [`run`] draws them.
pub fn trial_observations(
    model: &RobotModel,
    truth: &Transform,
    config: &StudyConfig,
    trial: usize,
) -> Vec<super::Observation> {
    let mut rng = rng_stream(config.seed, 0, trial as u64 + 1);
    observe(
        model,
        truth,
        &s5_poses(model, config.step),
        config.noise,
        config.noisy,
        &mut rng,
    )
}

/// One trial's estimate by method `m` (none if it fails, or for `Given`,
/// which has nothing to estimate from the markers); a least-squares
/// estimate's FRE goes to `fre`.
fn estimate(
    model: &RobotModel,
    obs: &[super::Observation],
    step: f64,
    m: Method,
    fre: &mut Option<f64>,
) -> Option<super::Estimate> {
    match m {
        Method::Stepwise => stepwise(model, obs, step).ok(),
        Method::LeastSquares => least_squares(model, obs).ok().map(|r| {
            *fre = Some(r.fre);
            super::Estimate {
                mri_from_robot: r.mri_from_robot,
                needle_angle: r.needle_angle,
            }
        }),
        Method::Given => None,
    }
}

/// An estimate's errors against the truth: rotation, translation, needle
/// angle, and the TRE at each target.
fn judge(
    model: &RobotModel,
    truth: &Transform,
    targets: &[Point3<f64>],
    estimate: &super::Estimate,
) -> MethodTrial {
    let e = &estimate.mri_from_robot;
    MethodTrial {
        rotation: rotation_error(e, truth),
        translation: translation_error(e, truth),
        needle_angle: estimate
            .needle_angle
            .map(|a| (a - model.needle_angle).abs()),
        tre: targets
            .iter()
            .map(|t| (e.apply(t) - truth.apply(t)).norm())
            .collect(),
    }
}

/// Runs the study. `tick` is called once per finished trial (for a progress bar).
pub fn run(
    model: &RobotModel,
    truth: &Transform,
    config: &StudyConfig,
    tick: &(dyn Fn() + Sync),
) -> Result<Study, super::CalibrationError> {
    let poses = s5_poses(model, config.step);
    let exact = observe(
        model,
        truth,
        &poses,
        Noise::None,
        [false; MARKER_COUNT],
        &mut rng_stream(0, 0, 0),
    );
    let fiducials: Vec<Point3<f64>> = super::least_squares::robot_points(model, &exact);
    let fid = FiducialConfig::new(&fiducials)?;
    let fle2 = config.noise.fle2();
    let predicted = Prediction {
        fiducials: fid.n,
        fle_rms: fle2.sqrt(),
        fre_rms: fid.fre2(fle2).sqrt(),
        tre_rms: config
            .targets
            .iter()
            .map(|t| fid.tre2(fle2, t).sqrt())
            .collect(),
        applies: config.noisy.iter().all(|b| *b),
    };
    let per_trial: Vec<(Vec<Option<MethodTrial>>, Option<f64>)> = (0..config.trials)
        .into_par_iter()
        .map(|trial| {
            let obs = trial_observations(model, truth, config, trial);
            let mut fre = None;
            let row = config
                .methods
                .iter()
                .map(|m| {
                    let estimate = estimate(model, &obs, config.step, *m, &mut fre)?;
                    Some(judge(model, truth, &config.targets, &estimate))
                })
                .collect();
            tick();
            (row, fre)
        })
        .collect();
    let results = config
        .methods
        .iter()
        .enumerate()
        .map(|(i, m)| {
            (
                *m,
                per_trial.iter().map(|(row, _)| row[i].clone()).collect(),
            )
        })
        .collect();
    Ok(Study {
        results,
        fre: per_trial.iter().filter_map(|(_, f)| *f).collect(),
        predicted,
    })
}
