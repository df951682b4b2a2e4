//! Joint control: velocity-limited trapezoidal trajectories into the position
//! motors, and the clinical motion sequence per target (retract, align,
//! insert, settle, measure, retract).
//!
//! Rapier's URDF loader ignores `<limit effort velocity>`: the effort becomes
//! each motor's force limit (in [`super::world::SimWorld::new`]) and the velocity
//! bounds every trajectory here.

mod insertion;
mod outcome;
mod trajectory;

pub use insertion::{THROW_RAMP, THROW_STEP_LENGTH, Throw};
pub use outcome::{Outcome, Phase, SimEvent, TargetRun};
pub use trajectory::Trapezoid;

use super::config::Schedule;
use super::world::{Ahead, SimWorld};
use crate::kinematics::{JointValues, Kinematics};
use crate::model::{JointId, RobotModel};
use nalgebra::Point3;

/// Thresholds and timing of the motion sequence.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ControlConfig {
    /// Time to reach full speed, seconds (sets the acceleration from the URDF velocity).
    pub accel_time: f64,
    /// Settled when the tip moves slower than this, m/s, measured over
    /// [`ControlConfig::settle_window_s`].
    pub settle_tip_speed: f64,
    /// Time the tip speed is measured over, s (whole steps, at least one):
    /// one f32 rounding of a tip 64 mm out (7.5e-9 m) over one 1 ms step
    /// would read as 7.5e-6 m/s, above the threshold; over 20 ms it reads
    /// 3.7e-7 m/s. In time, not steps, so that a settle time does not grow
    /// with the step.
    #[serde(default = "default_settle_window_s")]
    pub settle_window_s: f64,
    /// ... and every prismatic joint is this close to its setpoint, m.
    pub settle_error_linear: f64,
    /// ... and the revolute joint this close, rad.
    pub settle_error_angular: f64,
    /// Longest wait for settling after the insertion, seconds: past it the target is a fault.
    pub settle_timeout: f64,
    /// A joint further than this outside its limits is a divergence, m (rad for rotation).
    pub limit_tolerance: f64,
    /// Integral gain on the tracking error, 1/s: removes the motors' gravity
    /// sag (g / stiffness). 0 leaves a pure position motor.
    pub integral_gain: f64,
    /// Largest integral correction, m (rad for rotation): anti-windup, for a
    /// joint held at a limit.
    pub integral_limit: f64,
    /// The needle's speed during the insertion, m/s (none: the URDF's
    /// velocity limit of the insertion joint). With a rate-dependent
    /// friction ([`crate::tissue::TissueModel::friction_viscous`]) it sets
    /// the friction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub insertion_speed: Option<f64>,
    /// A biopsy gun's fired throw at the end of the insertion (none: the
    /// needle is pushed all the way).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub throw: Option<Throw>,
}

fn default_settle_window_s() -> f64 {
    0.02
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            accel_time: 0.1,
            // 0.001 mm/s and 0.1 um: far below the 0.01 mm the twin reports.
            settle_tip_speed: 1e-6,
            settle_window_s: default_settle_window_s(),
            settle_error_linear: 1e-7,
            // 1e-6 rad is 0.11 um of tip motion at the deepest 113 mm reach
            settle_error_angular: 1e-6,
            settle_timeout: 2.0,
            limit_tolerance: 1e-4,
            integral_gain: 50.0,
            integral_limit: 1e-4,
            insertion_speed: None,
            throw: None,
        }
    }
}

/// The motor commands of one step: the setpoint plus an integral correction
/// of the tracking error, which cancels the sag a spring-like motor shows
/// under a steady load such as gravity.
struct Drive {
    bias: JointValues,
    gain: f64,
    limit: f64,
    events: Vec<SimEvent>,
    peak_force: f64,
}

impl Drive {
    fn new(config: &ControlConfig) -> Self {
        Self {
            bias: JointValues::default(),
            gain: config.integral_gain,
            limit: config.integral_limit,
            events: Vec::new(),
            peak_force: 0.0,
        }
    }

    /// Whether the integral correction of `id` is pinned at its limit: the
    /// controller can do no more against a steady load.
    fn saturated(&self, id: JointId) -> bool {
        self.gain > 0.0 && self.bias.get(id).abs() >= self.limit * (1.0 - 1e-9)
    }

    fn step(
        &mut self,
        world: &mut SimWorld,
        position: &JointValues,
        velocity: &JointValues,
        phase: Phase,
    ) {
        let q = world.joint_positions();
        let dt = world.step_dt();
        let mut target = *position;
        for id in JointId::ALL {
            let b = self.bias.get(id) + self.gain * dt * (position.get(id) - q.get(id));
            let b = b.clamp(-self.limit, self.limit);
            self.bias.set(id, b);
            target.set(id, position.get(id) + b);
        }
        world.set_targets(&target, velocity);
        let started = world.time();
        world.step();
        self.peak_force = self.peak_force.max(world.tissue_force());
        self.heard(world, phase, started);
    }

    /// The events of the step that started at `started`, s: each at the
    /// start of the step that found it.
    fn heard(&mut self, world: &SimWorld, phase: Phase, started: f64) {
        for &kind in world.step_events() {
            self.events.push(SimEvent {
                time: started,
                kind,
                phase,
                tip: world.step_start_tip(),
            });
        }
    }
}

/// Drives the simulated robot through the motion sequence for one setpoint.
pub struct Controller<'a> {
    model: &'a RobotModel,
    kin: Kinematics,
    config: ControlConfig,
    abort: Option<&'a std::sync::atomic::AtomicBool>,
    withdraw: bool,
    /// Whether the observer sees every step of a withdrawal that glides
    /// (else it leaps: [`Controller::unobserved_withdrawal`]).
    observe_withdrawal: bool,
}

/// Why a run can no longer be trusted: it ends as [`Outcome::Diverged`].
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
enum Fault {
    /// A body went non-finite or Rapier quarantined it.
    #[error("{0}")]
    Unhealthy(String),
    /// A joint moved past a limit by more than the tolerance (SI).
    #[error("joint '{joint}' at {:.4} {} left its limits [{:.4}, {:.4}]", joint.to_user(*value), joint.user_unit(), joint.to_user(*lower), joint.to_user(*upper))]
    LeftLimits {
        /// The joint.
        joint: JointId,
        /// Where it is.
        value: f64,
        /// Its lower limit.
        lower: f64,
        /// Its upper limit.
        upper: f64,
    },
    /// The motion was asked to stop (a STOP, EMERGENCY or fault of the robot server).
    #[error("stopped on request")]
    Aborted,
}

/// A needle this far short of its setpoint (m) while still, with the tissue at
/// [`STALL_FRACTION`] of the motor's effort or more, has stalled.
const STALL_SHORTFALL: f64 = 1e-5;
/// See [`STALL_SHORTFALL`]: gravity along the needle takes part of the effort.
const STALL_FRACTION: f64 = 0.9;

/// Called after every step, a glide's too, with the world and the current
/// phase and setpoint (once for the steps of a leap, [`Controller::unobserved_withdrawal`]).
pub type Observer<'o> = dyn FnMut(&SimWorld, Phase, &JointValues) + 'o;

impl<'a> Controller<'a> {
    /// A controller for `model`.
    pub fn new(model: &'a RobotModel, config: ControlConfig) -> Self {
        Self {
            model,
            kin: Kinematics::new(model),
            config,
            abort: None,
            withdraw: true,
            observe_withdrawal: true,
        }
    }

    /// The same controller for an observer that needs no step of the
    /// withdrawal (a study's, or a run without a recording): under the
    /// event schedule the needle's glide out, after its tip is measured,
    /// is taken in leaps ([`SimWorld::leap`]) between its first step, its
    /// leaving the gland and its last, which the observer sees. Every
    /// answer is the same; the withdrawal's other steps cost nothing.
    pub fn unobserved_withdrawal(self) -> Self {
        Self {
            observe_withdrawal: false,
            ..self
        }
    }

    /// The same controller, leaving the needle in at the measurement (the
    /// robot server's MOVE_TO_TARGET) instead of withdrawing it.
    pub fn without_withdrawal(self) -> Self {
        Self {
            withdraw: false,
            ..self
        }
    }

    /// The same controller, stopping any motion (as [`Outcome::Stopped`])
    /// at the first step after `abort` is set; the motors hold there.
    pub fn with_abort(self, abort: &'a std::sync::atomic::AtomicBool) -> Self {
        Self {
            abort: Some(abort),
            ..self
        }
    }

    fn check_abort(&self) -> Result<(), Fault> {
        match self.abort {
            Some(a) if a.load(std::sync::atomic::Ordering::Relaxed) => Err(Fault::Aborted),
            _ => Ok(()),
        }
    }

    /// Moves the joints in `moving` from their current setpoint to `goal`
    /// along trapezoids, the others held. Under the event schedule the
    /// steps where nothing can happen glide ([`SimWorld::glide`]): those
    /// before the physics is needed again, which it is for the rest of the
    /// move from the first step a glide is refused or [`Controller::lead`]
    /// before the needle would leave the end effector.
    fn move_joints(
        &self,
        world: &mut SimWorld,
        drive: &mut Drive,
        from: &JointValues,
        goal: &JointValues,
        phase: Phase,
        observe: &mut Observer,
    ) -> Result<(), Fault> {
        let profiles = JointId::ALL.map(|id| {
            let (v, a) = self.profile(id, phase);
            Trapezoid::new(from.get(id), goal.get(id), v, a)
        });
        let duration = profiles.iter().map(Trapezoid::duration).fold(0.0, f64::max);
        let dt = world.step_dt();
        let steps = (duration / dt).ceil() as u64;
        let setpoint = |t: f64| {
            let mut pos = JointValues::default();
            let mut vel = JointValues::default();
            for (i, id) in JointId::ALL.into_iter().enumerate() {
                let (p, v) = profiles[i].sample(t);
                pos.set(id, p);
                vel.set(id, v);
            }
            (pos, vel)
        };
        let glide_to = self.glide_bound(world, phase);
        let lead = self.lead(world);
        // What the carriage and the end effector can move in the lead, in
        // this move: nothing while they are held (inserting, withdrawing).
        let top_speed = |id: JointId| {
            let moves = profiles[id as usize].duration() > 0.0;
            if moves {
                self.profile(id, phase).0
            } else {
                0.0
            }
        };
        let ahead = Ahead {
            linear: (lead * top_speed(JointId::Translation)) as f32,
            angular: (lead * top_speed(JointId::Rotation)) as f32,
        };
        let leaps = self.leaps(phase, &profiles);
        let mut gliding = glide_to.is_some();
        let mut k = 1;
        while k <= steps {
            let t = k as f64 * dt;
            let (mut pos, vel) = setpoint(t);
            let started = world.time();
            gliding = gliding
                && glide_to.is_some_and(|depth| setpoint(t + lead).0.insertion <= depth)
                && world.glide(&pos, &vel, ahead);
            if gliding {
                drive.heard(world, phase, started);
                if leaps {
                    let at = |j: u64| setpoint(j as f64 * dt);
                    k = world.leap(k + 1, steps, &at).max(k);
                    pos = at(k).0;
                }
            } else {
                drive.step(world, &pos, &vel, phase);
            }
            self.guard(world)?;
            observe(world, phase, &pos);
            self.check_abort()?;
            k += 1;
        }
        Ok(())
    }

    /// Whether a move in `phase` along `profiles` may leap over its glides:
    /// a withdrawal nobody watches step by step, the needle alone moving.
    fn leaps(&self, phase: Phase, profiles: &[Trapezoid; 3]) -> bool {
        let needle_alone = JointId::ALL
            .into_iter()
            .all(|id| id == JointId::Insertion || profiles[id as usize].duration() == 0.0);
        phase == Phase::Withdraw && !self.observe_withdrawal && needle_alone
    }

    /// How deep the needle may be and the move still glide, m (none: it
    /// steps the physics throughout). Under the event schedule: in free
    /// air up to where the needle leaves the end effector, and anywhere in
    /// a withdrawal (the tissue has let go of the needle); never in a
    /// fired throw or under the fixed schedule.
    fn glide_bound(&self, world: &SimWorld, phase: Phase) -> Option<f64> {
        if world.config().schedule != Schedule::Events {
            return None;
        }
        match phase {
            Phase::Retract | Phase::Align | Phase::Insert => Some(world.end_effector_exit()),
            Phase::Withdraw => Some(f64::INFINITY),
            Phase::Fire | Phase::Settle => None,
        }
    }

    /// How long before the tissue the physics takes over from a glide, s:
    /// five time constants of the slowest mode of the drive, the integral
    /// correction (1 / gain: 20 ms at the default 50 1/s) or the motor
    /// itself (1 / sqrt(k)). A glide puts the joints on their setpoints,
    /// where the physics would have them lag by up to v c / k (40 um at
    /// 20 mm/s) and sag by g / k; after five time constants e^-5 of that
    /// is left, 0.27 um, against the 0.005 mm a landed tip may move
    /// (measured: the default run's tips within 0.00004 mm of the fixed
    /// schedule's, 0.000014 mm with eight, whose longer lead also refused
    /// the glides of aligns ending 5 mm from the gland).
    fn lead(&self, world: &SimWorld) -> f64 {
        const TIME_CONSTANTS: f64 = 5.0;
        let integral = if self.config.integral_gain > 0.0 {
            1.0 / self.config.integral_gain
        } else {
            0.0
        };
        TIME_CONSTANTS * integral.max(1.0 / world.config().stiffness.max(1.0).sqrt())
    }

    fn guard(&self, world: &SimWorld) -> Result<(), Fault> {
        if let Some(r) = world.health() {
            return Err(Fault::Unhealthy(r));
        }
        let q = world.joint_positions();
        for id in JointId::ALL {
            let l = self.model.joint(id).limits;
            let v = q.get(id);
            if !v.is_finite()
                || v < l.lower - self.config.limit_tolerance
                || v > l.upper + self.config.limit_tolerance
            {
                return Err(Fault::LeftLimits {
                    joint: id,
                    value: v,
                    lower: l.lower,
                    upper: l.upper,
                });
            }
        }
        Ok(())
    }

    /// Still, and every joint on its setpoint, or as close as the integral
    /// correction at its limit holds it against a steady load (the rest is
    /// the control error of a finite-stiffness drive).
    fn settled(
        &self,
        world: &SimWorld,
        drive: &Drive,
        target: &JointValues,
        tip_speed: f64,
    ) -> bool {
        let q = world.joint_positions();
        let ok = |id: JointId| {
            let tol = if id.is_angular() {
                self.config.settle_error_angular
            } else {
                self.config.settle_error_linear
            };
            (q.get(id) - target.get(id)).abs() <= tol || drive.saturated(id)
        };
        tip_speed <= self.config.settle_tip_speed && JointId::ALL.into_iter().all(ok)
    }

    /// Still, short of the insertion setpoint, with the tissue pushing back
    /// at the insertion motor's effort.
    fn stalled(&self, world: &SimWorld, target: &JointValues, tip_speed: f64) -> Option<Outcome> {
        let depth = world.joint_positions().insertion;
        let force = world.tissue_force();
        let effort = self.model.insertion.limits.effort;
        (tip_speed <= self.config.settle_tip_speed
            && target.insertion - depth > STALL_SHORTFALL
            && force >= STALL_FRACTION * effort)
            .then_some(Outcome::Stalled { depth, force })
    }

    /// Holds `goal` until the needle is still on it (or stalled, or out of
    /// time): the seconds it took and how it ended.
    fn settle(
        &self,
        world: &mut SimWorld,
        drive: &mut Drive,
        goal: &JointValues,
        held: &[JointId],
        observe: &mut Observer,
    ) -> Result<(f64, Outcome), Fault> {
        // Counted in steps: a difference of two clock readings read 89.00000000000041 ms.
        let start = world.steps();
        let dt = world.config().dt;
        let waited = |w: &SimWorld| (w.steps() - start) as f64 * dt;
        let window = ((self.config.settle_window_s / dt).round() as usize).max(1);
        let mut recent: std::collections::VecDeque<Point3<f64>> =
            std::collections::VecDeque::with_capacity(window + 1);
        recent.push_back(world.tip());
        let mut tip_speed = f64::INFINITY;
        loop {
            if let Some(stall) = self.stalled(world, goal, tip_speed) {
                return Ok((waited(world), stall));
            }
            if self.settled(world, drive, goal, tip_speed) {
                let outcome = if held.is_empty() {
                    Outcome::Settled
                } else {
                    Outcome::HeldAtLimit {
                        joints: held.to_vec(),
                    }
                };
                return Ok((waited(world), outcome));
            }
            if waited(world) >= self.config.settle_timeout {
                return Ok((
                    waited(world),
                    Outcome::NotSettled {
                        waited_s: waited(world),
                    },
                ));
            }
            drive.step(world, goal, &JointValues::default(), Phase::Settle);
            self.guard(world)?;
            recent.push_back(world.tip());
            if recent.len() > window {
                let oldest = recent.pop_front().unwrap_or_else(|| world.tip());
                tip_speed = (world.tip() - oldest).norm() / (window as f64 * world.config().dt);
            }
            observe(world, Phase::Settle, goal);
            self.check_abort()?;
        }
    }

    /// Retract, align, insert and settle on `goal`: the settle time and how
    /// it ended, or the fault that stopped it.
    fn sequence(
        &self,
        world: &mut SimWorld,
        drive: &mut Drive,
        goal: &JointValues,
        held: &[JointId],
        observe: &mut Observer,
    ) -> Result<(f64, Outcome), Fault> {
        let current = self.kin.clamp(&world.joint_positions());
        let mut retracted = current;
        retracted.insertion = self.model.insertion.limits.lower;
        self.move_joints(world, drive, &current, &retracted, Phase::Retract, observe)?;
        let mut aligned = retracted;
        aligned.translation = goal.translation;
        aligned.rotation = goal.rotation;
        self.move_joints(world, drive, &retracted, &aligned, Phase::Align, observe)?;
        self.insert(world, drive, &aligned, goal, observe)?;
        self.settle(world, drive, goal, held, observe)
    }

    /// The needle back from `goal` to its lower limit after the measurement.
    fn withdraw_from(
        &self,
        world: &mut SimWorld,
        drive: &mut Drive,
        goal: &JointValues,
        observe: &mut Observer,
    ) {
        let mut withdrawn = *goal;
        withdrawn.insertion = self.model.insertion.limits.lower;
        // What was measured is measured: under the event schedule the
        // tissue lets go and the needle glides out.
        if world.config().schedule == Schedule::Events {
            world.release_tissue();
        }
        // A fault while withdrawing does not change what was measured; the
        // next target's guard sees it.
        let _ = self.move_joints(world, drive, goal, &withdrawn, Phase::Withdraw, observe);
    }

    /// Runs the motion sequence for `commanded` from the world's current
    /// state, calling `observe` after every step.
    pub fn execute(
        &self,
        world: &mut SimWorld,
        commanded: &JointValues,
        observe: &mut Observer,
    ) -> TargetRun {
        let start_time = world.time();
        let fk_commanded = self.kin.fk(commanded);
        // The physics cannot pass a limit: plan to the reachable setpoint.
        let goal = self.kin.clamp(commanded);
        let held: Vec<JointId> = JointId::ALL
            .into_iter()
            .filter(|&id| goal.get(id) != commanded.get(id))
            .collect();
        let mut drive = Drive::new(&self.config);
        let result = self.sequence(world, &mut drive, &goal, &held, observe);
        let measured_at = world.time();
        let tip = world.tip();
        let tip_straight = world.straight_tip();
        let gland_motion = world.gland_motion();
        let gland_shift = world.gland_shift();
        let force_now = world.tissue_force();
        let needle_shape = world.needle_shape();
        let tip_direction = world.tip_direction();
        let achieved = world.joint_positions();
        let (settle_time, outcome) = match result {
            Ok((t, o)) => (Some(t), o),
            Err(Fault::Aborted) => (None, Outcome::Stopped),
            Err(fault) => (
                None,
                Outcome::Diverged {
                    reason: fault.to_string(),
                },
            ),
        };
        if self.withdraw && (outcome.measured() || matches!(outcome, Outcome::Stalled { .. })) {
            self.withdraw_from(world, &mut drive, &goal, observe);
        }
        TargetRun {
            commanded: *commanded,
            achieved,
            tip,
            fk_commanded,
            settle_time,
            time_span: (start_time, measured_at),
            outcome,
            tissue_force: (force_now, drive.peak_force),
            events: drive.events,
            ended_at: world.time(),
            tip_straight,
            gland_motion,
            gland_shift,
            needle_shape,
            tip_direction,
        }
    }
}
