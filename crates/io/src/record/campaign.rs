//! Recording the main job: the targets as the MRI shows them (in the true
//! robot frame), each target's run one after another on `sim_time` (they
//! ran in separate worlds, in parallel), where each tip landed, the error
//! split per target, and the calibration the robot worked with.

use super::Recorder;
use super::sim::SimRecorder;
use crate::campaign::{Calibration, TargetOutcome};
use crate::model::RobotModel;
use crate::sim::SimConfig;
use nalgebra::Point3;

/// The main job's recording as its targets come: what is known before any
/// physics first ([`CampaignLog::start`]), then each target's run in target
/// order ([`CampaignLog::target`]), then the targets in the colour of their
/// outcome ([`CampaignLog::finish`]).
pub struct CampaignLog<'r> {
    r: SimRecorder<'r>,
    /// The next target's index.
    next: usize,
    /// Where the next target's run starts on `sim_time`, s.
    offset: f64,
}

impl<'r> CampaignLog<'r> {
    /// Logs onto `rec` the provenance, the calibration, the gland as the
    /// robot believes it and every target as `planned` ([`crate::campaign::Job::plan`]).
    #[allow(clippy::too_many_arguments)]
    pub fn start(
        rec: &'r mut Recorder,
        model: &RobotModel,
        truth: &crate::frames::Transform,
        config: &SimConfig,
        calibration: &Calibration,
        planned: &[TargetOutcome],
        hz: f64,
        provenance: &str,
    ) -> Self {
        rec.document(super::PROVENANCE, provenance, "text/plain");
        super::calibration::estimated_frame(
            rec,
            calibration.method.entity(),
            &calibration.estimate,
        );
        if let Some(g) = &config.gland() {
            belief(rec, g, truth, calibration, planned);
        }
        if !calibration.observations.is_empty() {
            super::calibration::observed_markers(rec, &calibration.observations);
        }
        super::calibration::found_markers(
            rec,
            &calibration.observations,
            &calibration.found_errors,
        );
        let targets: Vec<(usize, Point3<f64>)> = planned
            .iter()
            .enumerate()
            .map(|(i, o)| (i, o.true_robot))
            .collect();
        let notes = planned.iter().map(|o| o.reasons()).collect();
        let mut r = SimRecorder::new(
            rec,
            model,
            truth,
            config,
            &targets,
            planned.len(),
            notes,
            hz,
        );
        r.set_labels(planned.iter().map(|o| o.spec.label.clone()).collect());
        Self {
            r,
            next: 0,
            offset: 0.0,
        }
    }

    /// Logs the next target's outcome: its plan and, when it ran, its
    /// samples, events, landed tip and errors, after the runs before it.
    pub fn target(&mut self, o: &TargetOutcome) {
        let (r, i) = (&mut self.r, self.next);
        self.next += 1;
        r.offset = self.offset;
        r.start_target(i, &o.planned(), 0.0);
        let Some(run) = &o.run else {
            return;
        };
        r.log_samples(i, &o.samples);
        for e in &run.events {
            r.log_event(e.time, e.kind, e.phase, &e.tip);
        }
        let landed = o.tip_robot.unwrap_or(run.tip);
        r.finish_target(i, run, &landed);
        errors(r, o);
        self.offset += run.ended_at;
    }

    /// Ends the recording of the campaign.
    pub fn finish(self) {
        self.r.finish();
    }
}

/// The robot's belief beside the truth: the gland `g` where its
/// registration puts it in its frame, and each target where it aimed.
fn belief(
    rec: &mut Recorder,
    g: &crate::geometry::Gland,
    truth: &crate::frames::Transform,
    calibration: &Calibration,
    outcomes: &[TargetOutcome],
) {
    let seen = truth.apply(&g.centre);
    let believed = crate::geometry::Gland {
        centre: calibration.estimate.inverse().apply(&seen),
        radius: g.radius,
    };
    let aimed: Vec<(usize, Point3<f64>)> = outcomes
        .iter()
        .enumerate()
        .map(|(i, o)| (i, o.believed_robot))
        .collect();
    let labels: Vec<String> = outcomes.iter().map(|o| o.spec.label.clone()).collect();
    super::scene::belief(rec, &believed, &aimed, &labels);
}

/// A landed target's errors: the total and its parts, and the clinical ones.
fn errors(r: &mut SimRecorder, o: &TargetOutcome) {
    if let Some(e) = o.errors {
        r.scalar("plots/error/total_mm", e.total.norm() * 1e3);
        r.scalar("plots/error/registration_mm", e.registration.norm() * 1e3);
        r.scalar("plots/error/control_mm", e.control.norm() * 1e3);
        r.scalar("plots/error/deflection_mm", e.deflection.norm() * 1e3);
        r.scalar("plots/error/gland_motion_mm", e.gland_motion.norm() * 1e3);
    }
    if let Some(c) = o.clinical {
        r.scalar("plots/clinical/placement_mm", c.placement * 1e3);
        r.scalar("plots/clinical/biopsy_mm", c.biopsy * 1e3);
        r.scalar("plots/clinical/displacement_mm", c.displacement * 1e3);
        r.scalar(
            "plots/clinical/displacement_across_mm",
            c.displacement_across * 1e3,
        );
    }
}
