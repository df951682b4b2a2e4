//! Recording a run as it happens, one world's observer.

use super::SimRecorder;
use crate::kinematics::JointValues;
use crate::sim::{Phase, Planned, SimObserver, SimWorld, StepSample, TargetRun};

/// Records a run in one world as it happens: events at once, samples
/// gathered per target and logged as columns when the target ends.
pub struct Live<'a, 'r> {
    recorder: &'a mut SimRecorder<'r>,
    samples: Vec<StepSample>,
}

impl<'a, 'r> Live<'a, 'r> {
    /// An observer that records onto `recorder`.
    pub fn new(recorder: &'a mut SimRecorder<'r>) -> Self {
        Self {
            recorder,
            samples: Vec::new(),
        }
    }
}

impl SimObserver for Live<'_, '_> {
    fn target_started(&mut self, index: usize, planned: &Planned, world: &SimWorld) {
        self.recorder.start_target(index, planned, world.time());
        self.samples.clear();
        if index == 0 {
            let q = &planned.solution.joints;
            self.samples
                .push(self.recorder.sampler.sample(world, Phase::Retract, q));
        }
    }

    fn step(&mut self, world: &SimWorld, phase: Phase, setpoint: &JointValues) {
        for kind in world.step_events() {
            self.recorder
                .log_event(world.time(), *kind, phase, &world.tip());
        }
        if self.recorder.sampler.due(world) {
            self.samples
                .push(self.recorder.sampler.sample(world, phase, setpoint));
        }
    }

    fn target_finished(&mut self, index: usize, _planned: &Planned, run: Option<&TargetRun>) {
        self.recorder.log_samples(index, &self.samples);
        if let Some(run) = run {
            self.recorder.finish_target(index, run, &run.tip);
        }
    }
}
