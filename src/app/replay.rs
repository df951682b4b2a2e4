//! `replay` and `inspect`: a recording read back, and its simulation run again.

use super::{AppError, program};
use crate::kinematics::{IkSolution, JointValues, Kinematics};
use crate::manifest::{self as run_set, ResultsReport, SetCheck};
use crate::model::RobotModel;
use crate::record::read;
use crate::record::{PROVENANCE, RESULTS, SimProvenance, SimResults};
use crate::report::{InspectReport, ReplayReport};
use crate::sim::{Planned, TargetRun, simulate};
use nalgebra::{Point3, Vector3};
use std::path::Path;

/// What `inspect` found: a recording, or a run's results CSV, each with
/// the set of files it belongs to checked against its manifest
/// (`app::run_set`).
#[derive(Clone, Debug, serde::Serialize)]
#[serde(untagged)]
pub enum Inspected {
    /// A recording.
    Recording {
        /// What it holds.
        #[serde(flatten)]
        report: InspectReport,
        /// The run it names (`run`'s recordings).
        run_id: Option<String>,
        /// Its set, checked, when a manifest lies beside it.
        set: Option<SetCheck>,
    },
    /// A results CSV.
    Results(ResultsReport),
}

impl Inspected {
    /// Whether the file and its set agree (true without a manifest).
    pub fn matches(&self) -> bool {
        let set = match self {
            Self::Recording { set, .. } => set,
            Self::Results(r) => &r.set,
        };
        set.as_ref().is_none_or(|s| s.matches)
    }

    /// The report as text.
    pub fn render(&self) -> String {
        match self {
            Self::Recording {
                report,
                run_id,
                set,
            } => {
                let mut out = report.render();
                if let Some(id) = run_id {
                    out += &format!("run: {id}\n");
                    out += &run_set::render_set(set.as_ref(), Some(id));
                }
                out
            }
            Self::Results(r) => r.render(),
        }
    }
}

/// `inspect`: what a recording holds, or a results CSV; with `export` (a
/// recording's), its time series written there as Parquet tables
/// (`app::export`).
pub fn inspect(file: &Path, export: Option<&Path>) -> Result<Inspected, AppError> {
    let is_csv = file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    if is_csv {
        if export.is_some() {
            return Err(super::argument(
                "--export",
                format!(
                    "{} is a results CSV: --export writes a recording's time series",
                    file.display()
                ),
            ));
        }
        return Ok(Inspected::Results(ResultsReport::of(file)?));
    }
    let recording = read(file)?;
    let bytes = std::fs::metadata(file).map(|m| m.len()).unwrap_or(0);
    let mut report = InspectReport::new(&recording, bytes);
    if let Some(dir) = export {
        report.exported = super::export::export(&recording, dir)?
            .iter()
            .map(|p| p.display().to_string())
            .collect();
    }
    let run_id = recording.run_id();
    let set = match &run_id {
        Some(id) => run_set::check_set(file, Some(id))?,
        None => None,
    };
    Ok(Inspected::Recording {
        report,
        run_id,
        set,
    })
}

/// Re-runs the simulation a recording describes and compares its tips with the recorded ones.
pub fn replay(path: &Path) -> Result<ReplayReport, AppError> {
    let recording = read(path)?;
    let file = recording.file.clone();
    let (provenance, recorded) = documents(&recording)?;
    let model = RobotModel::from_urdf_str(&provenance.urdf_text, &provenance.urdf_file)?;
    let plan = plan_of(&provenance, &Kinematics::new(&model));
    let runs = rerun(&model, &provenance, &plan)?;
    let c = compare(&recorded, &runs);
    let targets = plan.len();
    Ok(ReplayReport {
        file,
        recorded_by: provenance.program.clone(),
        replayed_by: program(),
        targets,
        identical: c.identical,
        tips_both: c.tips_both,
        tips_identical: c.tips_identical,
        max_difference_mm: c.max_diff,
        mismatched: c.mismatched,
        reproduced: c.identical == targets && recorded.tips_m.len() == targets,
    })
}

/// The recording's provenance and results, refused when it is not a
/// simulation's (or did not finish).
fn documents(
    recording: &crate::record::Recording,
) -> Result<(SimProvenance, SimResults), AppError> {
    let bad = |message: String| AppError::input(&recording.file, message);
    let text = recording.document(PROVENANCE).ok_or_else(|| {
        bad(format!(
            "no {PROVENANCE}: not a recording needle-twin wrote"
        ))
    })?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| bad(format!("{PROVENANCE}: {e}")))?;
    if let Some(kind) = value.get("kind").and_then(|k| k.as_str()) {
        return Err(bad(format!(
            "a recording of `{kind}`: replay re-runs simulations (`simulate --record` and the main job)"
        )));
    }
    let provenance: SimProvenance =
        serde_json::from_value(value).map_err(|e| bad(format!("{PROVENANCE}: {e}")))?;
    let recorded: SimResults = recording
        .document(RESULTS)
        .ok_or_else(|| bad(format!("no {RESULTS}: the run did not finish")))
        .and_then(|t| serde_json::from_str(&t).map_err(|e| bad(format!("{RESULTS}: {e}"))))?;
    Ok((provenance, recorded))
}

/// The plan the provenance records, its limits checked again.
fn plan_of(provenance: &SimProvenance, kin: &Kinematics) -> Vec<Planned> {
    provenance
        .plan
        .iter()
        .map(|e| {
            let joints = JointValues {
                translation: e.joints[0],
                rotation: e.joints[1],
                insertion: e.joints[2],
            };
            Planned {
                target: e.target_m.map(Point3::from),
                solution: IkSolution {
                    joints,
                    limits: kin.check_limits(&joints),
                },
                execute: e.execute,
                bend: e.bend,
                prior_motion: e.prior_motion_m.map(nalgebra::Vector3::from),
            }
        })
        .collect()
}

/// Runs `plan` again as the recording ran it: in one world, or each
/// target in its own.
fn rerun(
    model: &RobotModel,
    provenance: &SimProvenance,
    plan: &[Planned],
) -> Result<Vec<Option<TargetRun>>, AppError> {
    let config = provenance.sim.to_config();
    let control = provenance.control;
    Ok(if provenance.separate_worlds {
        // Each target in its own world from rest, as the main job ran them:
        // on every core, each result in its place.
        use rayon::prelude::*;
        plan.par_iter()
            .map(|p| {
                simulate(
                    model,
                    config,
                    control,
                    std::slice::from_ref(p),
                    &mut |_, _, _| {},
                )
                .map(|(mut r, _)| r.pop().flatten())
            })
            .collect::<Result<_, _>>()?
    } else {
        simulate(model, config, control, plan, &mut |_, _, _| {})?.0
    })
}

/// How the tips of a replay compare with the recorded ones.
struct Comparison {
    /// Entries alike: the same tip, or neither measured.
    identical: usize,
    /// Entries with a tip in both.
    tips_both: usize,
    /// Of those, the ones with the same tip.
    tips_identical: usize,
    /// Entries measured in one and not the other.
    mismatched: usize,
    /// The largest distance between two tips, mm.
    max_diff: f64,
}

/// Compares the replay's `runs` with the recorded tips, entry by entry.
fn compare(recorded: &SimResults, runs: &[Option<TargetRun>]) -> Comparison {
    let mut c = Comparison {
        identical: 0,
        tips_both: 0,
        tips_identical: 0,
        mismatched: 0,
        max_diff: 0.0,
    };
    for (i, run) in runs.iter().enumerate() {
        let now = run
            .as_ref()
            .filter(|r| r.outcome.measured())
            .map(|r| [r.tip.x, r.tip.y, r.tip.z]);
        match (recorded.tips_m.get(i).copied().flatten(), now) {
            (Some(a), Some(b)) => {
                c.tips_both += 1;
                if a == b {
                    c.identical += 1;
                    c.tips_identical += 1;
                } else {
                    let d = (Vector3::from(a) - Vector3::from(b)).norm() * 1e3;
                    c.max_diff = c.max_diff.max(d);
                }
            }
            (None, None) => c.identical += 1,
            _ => c.mismatched += 1,
        }
    }
    c
}
