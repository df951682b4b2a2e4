//! `calibrate`: the Monte Carlo study of both calibration methods under the
//! scenario's marker noise, a least-squares registration from an
//! observations file, or one simulated observation set written out.

use super::error::count;
use super::provenance::to_compact;
use super::{AppError, Inputs, Provenance, argument};
use crate::calibration::study::{Method, Study, StudyConfig, trial_observations};
use crate::calibration::{least_squares, stepwise, study};
use crate::frames::Transform;
use crate::geometry::{Gland, Sampling, sample_in_gland};
use crate::kinematics::JointValues;
use crate::limits::counts;
use crate::model::RobotModel;
use crate::observations::{read_observations, write_observations};
use crate::record::{self, Recorder};
use crate::report::{CalibrateReport, ObservationsReport};
use crate::scenario::{NoiseModelName, Scenario};
use rand::SeedableRng;
use rand::rngs::StdRng;
use serde::Serialize;
use std::path::PathBuf;

/// Which calibration methods a study compares.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Methods {
    /// The course notes' six-step procedure.
    Stepwise,
    /// Least-squares rigid registration over all markers and poses.
    LeastSquares,
    /// Both, side by side.
    Both,
}

/// What `calibrate` is asked. Marker settings left out come from the
/// scenario's `[markers]`.
#[derive(Clone, Debug, clap::Args)]
pub struct CalibrateRequest {
    /// Marker noise: the displacement (fixed) or its RMS (gaussian), mm (default: the scenario's `[markers]`, 1 mm).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub noise_mm: Option<f64>,
    /// The noise model (default: the scenario's `[markers]`, fixed).
    #[arg(long, value_enum)]
    pub noise_model: Option<NoiseModelName>,
    /// Monte Carlo trials.
    #[arg(long, value_name = "N", default_value_t = 10_000, allow_negative_numbers = true,
          value_parser = super::args::parse_count::<1, { super::counts::TRIAL_TARGETS }>)]
    pub trials: usize,
    /// Seed (default: the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Which method(s) (default: both; with --observations, least squares, the only one that takes any poses).
    #[arg(long = "method", value_enum)]
    pub methods: Option<Methods>,
    /// The markers that get noise, e.g. 1,2,3 (the course notes' choice; default: the scenario's `[markers]`, all four).
    #[arg(long, value_name = "LIST", value_parser = super::args::parse_markers)]
    pub noisy_markers: Option<[bool; 4]>,
    /// The step d of the pose sequence (translation and needle extension), mm (default: the scenario's `[markers]`, 10 mm).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub step_mm: Option<f64>,
    /// Gland targets (volume-uniform) over which TRE is measured, besides the centre.
    #[arg(long, value_name = "N", default_value_t = 100, allow_negative_numbers = true,
          value_parser = super::args::parse_count::<1, { super::counts::TRIAL_TARGETS }>)]
    pub gland_targets: usize,
    /// Calibrate from this observations CSV instead of simulating (the study's flags do not apply).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["write_observations", "noise_mm", "noise_model", "trials", "seed", "noisy_markers", "step_mm", "gland_targets"])]
    pub observations: Option<PathBuf>,
    /// A calibration scan of a Z-frame (.nrrd, or NIfTI .nii/.nii.gz): the frame's pose in the scanner from the cross-sections of its rods on each slice (docs/calibration.md); the study's flags do not apply.
    #[arg(long, value_name = "VOLUME", conflicts_with_all = ["observations", "write_observations", "noise_mm", "noise_model", "trials", "seed", "noisy_markers", "step_mm", "gland_targets", "methods"])]
    pub image: Option<PathBuf>,
    /// With --image: the Z-frame scanned (z003: the ProstateBRP nine-fiducial template; z001: its seven-fiducial frame; z002, z004, z005: the ProstateBRP registration's other nine-rod topologies).
    #[arg(long, value_name = "FRAME", default_value = "z003", requires = "image")]
    pub fiducials: String,
    /// With --observations: write the estimate (matrix, FRE, method, source, residuals) as a registration file (.json) for `--registration`, which also reads a 3D Slicer/ITK transform (.tfm). With --image: the frame's pose through its mount on the robot (the scenario's `[registration] robot_from_zframe`).
    #[arg(long, value_name = "FILE.json")]
    pub write_registration: Option<PathBuf>,
    /// With --observations: a residual beyond this is reported as an outlier (default: 3 times the scenario's markers.noise_mm, at least 0.1 mm).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub outlier_mm: Option<f64>,
    /// With --observations: refuse the observations (exit 2, no registration written) if their FRE exceeds this (default: with --write-registration, 3 times the FRE the scenario's markers.noise_mm predicts, at least 0.1 mm).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub max_fre_mm: Option<f64>,
    /// With --write-registration: write the registration even if it fails its checks (FRE above --max-fre-mm or the bound the noise predicts); the report says why.
    #[arg(long, requires = "write_registration")]
    pub force: bool,
    /// Render the calibration scans of the markers as the scenario's `[imaging]` says (one a calibration pose, the robot where it truly is), find the markers in them, and write the scans into this folder as NRRD (`scan_0.nrrd`, ...), which 3D Slicer opens in place; the report names every marker found, its error, the measured FLE and the registration the scans give. Nothing is written if a marker cannot be found.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["observations", "image", "write_observations", "write_registration", "record", "noise_mm", "noise_model", "trials", "noisy_markers", "step_mm", "gland_targets", "methods"])]
    pub write_volume: Option<PathBuf>,
    /// With --write-volume: the scans' format (nrrd, the geometry to the last bit; nifti, `.nii.gz`, the geometry in 32-bit floats).
    #[arg(long, value_enum, default_value = "nrrd", requires = "write_volume")]
    pub volume_format: crate::volume::Format,
    /// Write one simulated observation set (the study's first trial) as CSV, and stop.
    #[arg(long, value_name = "FILE")]
    pub write_observations: Option<PathBuf>,
    /// Record the calibration to this Rerun file (.rrd): the study, or with --image the frame's fit, slice by slice.
    #[arg(long, value_name = "FILE.rrd")]
    pub record: Option<PathBuf>,
    /// Stream the recording to a viewer as it is written.
    #[command(flatten)]
    pub live: super::LiveViewer,
}

/// What `calibrate` produced.
#[derive(Clone, Debug)]
pub enum CalibrateResult {
    /// The Monte Carlo study.
    Study(Box<CalibrateReport>),
    /// A registration from an observations file.
    Observations(Box<ObservationsReport>),
    /// A Z-frame's pose from a calibration scan.
    Frame(Box<crate::report::ZFrameReport>),
    /// The markers' calibration scans written, the markers found in them.
    Scans(Box<crate::report::ScansReport>),
    /// Observations written to a file.
    Written {
        /// The file.
        file: String,
        /// How many observations.
        observations: usize,
    },
}

/// Runs `calibrate`.
pub fn calibrate(
    inputs: &Inputs,
    req: &CalibrateRequest,
    bar: &indicatif::ProgressBar,
) -> Result<CalibrateResult, AppError> {
    if let Some(path) = &req.image {
        return super::zframe::from_image(
            inputs,
            path,
            &req.fiducials,
            req.write_registration.as_deref(),
            req.record.as_deref(),
        )
        .map(|r| CalibrateResult::Frame(Box::new(r)));
    }
    if let Some(dir) = &req.write_volume {
        return super::scans::write_volumes(inputs, dir, req.volume_format, req.seed)
            .map(|r| CalibrateResult::Scans(Box::new(r)));
    }
    let (scenario, model) = inputs.load()?;
    for p in [
        &req.record,
        &req.write_observations,
        &req.write_registration,
    ]
    .into_iter()
    .flatten()
    {
        crate::files::check_writable(p)?;
    }
    let viewer = req.live.viewer()?;
    let recorded = (req.record.as_deref(), viewer.as_ref());
    if let Some(path) = &req.observations {
        return from_file(&scenario, &model, path, req, recorded);
    }
    refuse_file_flags(req)?;
    let methods = req.methods.unwrap_or(Methods::Both);
    let Markers {
        noise_mm,
        noise_model,
        step_mm,
        step,
        noisy,
    } = markers(&scenario, &model, req)?;
    let seed = req.seed.unwrap_or(scenario.seed);
    let truth = scenario.mri_from_robot_true();
    let gland = scenario.gland();
    let config = StudyConfig {
        trials: req.trials,
        seed,
        noise: noise_model.noise(noise_mm),
        noisy,
        step,
        methods: methods.list(),
        targets: study_targets(&gland, seed, req.gland_targets),
    };
    if let Some(path) = &req.write_observations {
        // Exactly the study's first trial.
        let obs = trial_observations(&model, &truth, &config, 0);
        write_observations(path, &obs)?;
        return Ok(CalibrateResult::Written {
            file: path.display().to_string(),
            observations: obs.len(),
        });
    }
    bar.set_length(req.trials as u64);
    let study = study::run(&model, &truth, &config, &|| bar.inc(1))
        .map_err(|e| AppError::Internal(format!("the study failed: {e}")))?;
    bar.finish_and_clear();
    let noisy_list: Vec<u8> = (1..=4u8).filter(|k| noisy[*k as usize - 1]).collect();
    let mut report = CalibrateReport::new(
        &study,
        seed,
        noise_model.name(),
        noise_mm,
        noisy_list.clone(),
        step_mm,
    );
    if scenario.markers.source == crate::scenario::MarkerSource::Image {
        report.scans_note = Some(format!(
            "note: {} registers from calibration scans (markers.source = \"image\"); this study draws the point noise above. The scans' registration: `calibrate --write-volume DIR` (one realisation), a study of it: `sweep` with trials",
            scenario.path.display()
        ));
    }
    if recorded.0.is_some() || recorded.1.is_some() {
        let settings = serde_json::json!({
            "trials": req.trials,
            "seed": seed,
            "noise_model": noise_model.name(),
            "noise_mm": noise_mm,
            "noisy_markers": noisy_list,
            "step_mm": step_mm,
            "gland_targets": req.gland_targets,
            "method": methods,
        });
        let rec = open(&scenario, &model, recorded, "calibrate", &settings)?;
        report.recording = record_study(rec, &model, &truth, &config, &study)?;
    }
    Ok(CalibrateResult::Study(Box::new(report)))
}

impl Methods {
    /// The methods a study of these runs.
    fn list(self) -> Vec<Method> {
        match self {
            Methods::Stepwise => vec![Method::Stepwise],
            Methods::LeastSquares => vec![Method::LeastSquares],
            Methods::Both => Method::FROM_MARKERS.to_vec(),
        }
    }
}

/// Refuses the flags that apply to a registration from a file only.
fn refuse_file_flags(req: &CalibrateRequest) -> Result<(), AppError> {
    for (flag, given) in [
        ("--write-registration", req.write_registration.is_some()),
        ("--outlier-mm", req.outlier_mm.is_some()),
        ("--max-fre-mm", req.max_fre_mm.is_some()),
    ] {
        if given {
            return Err(argument(
                flag,
                "applies to a registration from a file: give --observations FILE (a study makes thousands of registrations)".to_string(),
            ));
        }
    }
    Ok(())
}

/// Records the study onto `rec`: its first trial's observations with both
/// registrations of them, then the study's results; returns the file (if
/// one).
fn record_study(
    mut rec: Recorder,
    model: &RobotModel,
    truth: &Transform,
    config: &StudyConfig,
    study: &Study,
) -> Result<Option<String>, AppError> {
    let obs = trial_observations(model, truth, config, 0);
    let sw = stepwise(model, &obs, config.step).ok();
    let ls = least_squares(model, &obs).ok();
    record::calibration::observations(&mut rec, &obs, sw.as_ref(), ls.as_ref());
    record::calibration::study(&mut rec, study, &config.targets);
    Ok(rec.finish()?.map(|p| p.display().to_string()))
}

/// The marker settings of a study: the command line's, else the scenario's.
struct Markers {
    noise_mm: f64,
    noise_model: NoiseModelName,
    step_mm: f64,
    /// The step, m.
    step: f64,
    noisy: [bool; 4],
}

/// Resolves and checks the marker settings and the trial count; a bad value
/// names where it came from, the flag or the scenario's field.
fn markers(
    scenario: &Scenario,
    model: &RobotModel,
    req: &CalibrateRequest,
) -> Result<Markers, AppError> {
    let markers = &scenario.markers;
    let noise_mm = req.noise_mm.unwrap_or(markers.noise_mm);
    let noise_model = req.noise_model.unwrap_or(markers.noise_model);
    let step_mm = req.step_mm.unwrap_or(markers.step_mm);
    let noisy = req.noisy_markers.unwrap_or_else(|| markers.noisy_mask());
    let bad = |flag: &str, field: &str, given: bool, problem: String| {
        if given {
            argument(flag, problem)
        } else {
            AppError::input(
                scenario.path.display(),
                format!("field '{field}': {problem}"),
            )
        }
    };
    for (flag, field, given, v) in [
        (
            "--noise-mm",
            "markers.noise_mm",
            req.noise_mm.is_some(),
            noise_mm,
        ),
        (
            "--step-mm",
            "markers.step_mm",
            req.step_mm.is_some(),
            step_mm,
        ),
    ] {
        if !v.is_finite() {
            return Err(bad(
                flag,
                field,
                given,
                format!("must be a finite number, got {v}"),
            ));
        }
    }
    if let Err(problem) = crate::limits::MARKERS_NOISE_MM.check(&[noise_mm]) {
        return Err(bad(
            "--noise-mm",
            "markers.noise_mm",
            req.noise_mm.is_some(),
            problem,
        ));
    }
    check_study_size(req)?;
    let step = step_mm / 1e3;
    let home = JointValues::home(model);
    let room_t = model.translation.limits.upper - home.translation;
    let room_d = model.insertion.limits.upper - model.insertion.limits.lower;
    if !(step > 0.0 && step <= room_t && step <= room_d) {
        return Err(bad(
            "--step-mm",
            "markers.step_mm",
            req.step_mm.is_some(),
            format!(
                "must be positive and leave the poses inside the joint limits (at most {:.3} mm here), got {step_mm}",
                1e3 * room_t.min(room_d)
            ),
        ));
    }
    Ok(Markers {
        noise_mm,
        noise_model,
        step_mm,
        step,
        noisy,
    })
}

/// Refuses a study larger than it may keep in memory: its trials times
/// the targets of each (--gland-targets and the centre).
fn check_study_size(req: &CalibrateRequest) -> Result<(), AppError> {
    count("--trials", req.trials, counts::TRIAL_TARGETS)?;
    count("--gland-targets", req.gland_targets, counts::TRIAL_TARGETS)?;
    let per_trial = req.gland_targets.saturating_add(1);
    if req.trials.saturating_mul(per_trial) > counts::TRIAL_TARGETS {
        return Err(argument(
            "--trials",
            format!(
                "{} trials of {per_trial} targets (--gland-targets + 1) exceed the {} trial-targets a study may keep in memory",
                req.trials,
                counts::TRIAL_TARGETS
            ),
        ));
    }
    Ok(())
}

/// The gland centre and `n` volume-uniform gland targets, seeded.
fn study_targets(gland: &Gland, seed: u64, n: usize) -> Vec<nalgebra::Point3<f64>> {
    let mut rng = StdRng::seed_from_u64(seed ^ 0x7A56_E7F1);
    let mut targets = vec![gland.centre];
    targets.extend((0..n).map(|_| sample_in_gland(gland, Sampling::Volume, &mut rng)));
    targets
}

/// The one table's `limits::counts::OUTLIERS`, under this module's name for it.
pub use crate::limits::counts::OUTLIERS as MAX_OUTLIERS;

/// The smallest default outlier threshold, mm: with noiseless markers
/// rounding alone would make outliers of every residual.
pub const MIN_OUTLIER_MM: f64 = 0.1;

/// The FRE beyond which a registration fails its own check, mm, and where
/// the bound came from: `--max-fre-mm`, else 3 times the RMS FRE that
/// markers.noise_mm (the fiducial localisation error, RMS) predicts for `n`
/// points, `FLE sqrt(1 - 2/n)` (Fitzpatrick, West and Maurer 1998), at
/// least [`MIN_OUTLIER_MM`]. For Gaussian noise FRE^2 / (FLE^2 / 3) is
/// chi-square with 3n - 6 degrees of freedom, so 3 times its RMS is beyond
/// any chance value.
fn fre_bound(given: Option<f64>, scenario: &Scenario, n: usize) -> (f64, String) {
    if let Some(max) = given {
        return (max, format!("--max-fre-mm {max} mm"));
    }
    let fle = scenario.markers.noise_mm;
    let predicted = fle * (1.0 - 2.0 / n.max(3) as f64).sqrt();
    let bound = (3.0 * predicted).max(MIN_OUTLIER_MM);
    (
        bound,
        format!(
            "{bound:.4} mm, 3 times the {predicted:.4} mm FRE that markers.noise_mm {fle} mm of {} predicts for {n} observations (at least {MIN_OUTLIER_MM} mm): the observations are noisier than the scenario says, or some are wrong",
            scenario.path.display()
        ),
    )
}

/// A least-squares registration from an observations file, its outliers
/// reported, refused beyond `--max-fre-mm`, and written as a registration
/// file if asked.
fn from_file(
    scenario: &Scenario,
    model: &RobotModel,
    path: &std::path::Path,
    req: &CalibrateRequest,
    recorded: Recorded,
) -> Result<CalibrateResult, AppError> {
    if let Some(m @ (Methods::Stepwise | Methods::Both)) = req.methods {
        return Err(argument(
            "--method",
            format!(
                "{} needs the course notes' pose sequence, which a file of observations need not follow: a file is calibrated by least squares (--method least-squares)",
                if m == Methods::Stepwise {
                    "stepwise"
                } else {
                    "both"
                }
            ),
        ));
    }
    let positive = |flag: &str, v: Option<f64>| -> Result<(), AppError> {
        match v {
            Some(x) if !(x.is_finite() && x > 0.0) => Err(argument(
                flag,
                format!("must be a positive number of mm, got {x}"),
            )),
            _ => Ok(()),
        }
    };
    positive("--outlier-mm", req.outlier_mm)?;
    positive("--max-fre-mm", req.max_fre_mm)?;
    let obs = read_observations(path)?;
    crate::units::observations(model, &obs).map_err(|e| AppError::input(path.display(), e))?;
    let reg = least_squares(model, &obs).map_err(|e| AppError::input(path.display(), e))?;
    let mut report = ObservationsReport::new(&path.display().to_string(), &reg);
    let (threshold, basis) = match req.outlier_mm {
        Some(t) => (t, "--outlier-mm".to_string()),
        None if 3.0 * scenario.markers.noise_mm >= MIN_OUTLIER_MM => (
            3.0 * scenario.markers.noise_mm,
            format!(
                "3 x markers.noise_mm {} mm of {}",
                scenario.markers.noise_mm,
                scenario.path.display()
            ),
        ),
        None => (
            MIN_OUTLIER_MM,
            format!(
                "the floor of {MIN_OUTLIER_MM} mm: markers.noise_mm of {} is {} mm",
                scenario.path.display(),
                scenario.markers.noise_mm
            ),
        ),
    };
    let found = crate::calibration::outliers(model, &obs, threshold / 1e3, MAX_OUTLIERS)
        .map_err(|e| AppError::input(path.display(), e))?;
    report.set_outliers(&found, threshold, &basis);
    let (bound, bound_from) = fre_bound(req.max_fre_mm, scenario, obs.len());
    if report.fre_mm > bound {
        let why = format!(
            "FRE {:.4} mm exceeds {bound_from}{}",
            report.fre_mm,
            report.outlier_summary()
        );
        // A bound the user set refuses outright; the default one refuses
        // to write, and is reported otherwise.
        let refused = req.max_fre_mm.is_some() || req.write_registration.is_some();
        if refused && !req.force {
            return Err(AppError::input(
                path.display(),
                format!("{why}; no registration written (--force writes it anyway)"),
            ));
        }
        report.failed_check = Some(why);
    }
    if let Some(out) = &req.write_registration {
        crate::registration::write(out, &report, crate::calibration::Method::LeastSquares)?;
        report.registration_file = Some(out.display().to_string());
    }
    if recorded.0.is_some() || recorded.1.is_some() {
        let settings = serde_json::json!({ "observations": path.display().to_string() });
        let mut rec = open(
            scenario,
            model,
            recorded,
            "calibrate-observations",
            &settings,
        )?;
        record::calibration::observations(&mut rec, &obs, None, Some(&reg));
        report.recording = rec.finish()?.map(|p| p.display().to_string());
    }
    Ok(CalibrateResult::Observations(Box::new(report)))
}

/// Where a calibration is recorded: a file, a viewer, both or neither.
type Recorded<'a> = (
    Option<&'a std::path::Path>,
    Option<&'a crate::record::Viewer>,
);

/// Opens a calibration recording with its provenance and the true frames.
fn open(
    scenario: &Scenario,
    model: &RobotModel,
    (path, viewer): Recorded,
    kind: &str,
    settings: &serde_json::Value,
) -> Result<Recorder, AppError> {
    let provenance = Provenance::new(scenario, model);
    let id = provenance.recording_id(kind, &to_compact(settings)?);
    let mut rec = Recorder::open(path, &id, viewer)?;
    rec.layout(
        crate::record::Layout::Calibration,
        &id,
        Some(scenario.gland_mri()),
    );
    rec.document(
        record::PROVENANCE,
        &provenance.calibration(kind, settings)?,
        "text/plain",
    );
    let truth: Transform = scenario.mri_from_robot_true();
    record::calibration::truth(&mut rec, &truth, &scenario.gland());
    record::calibration::robot(&mut rec, model, &truth);
    Ok(rec)
}
