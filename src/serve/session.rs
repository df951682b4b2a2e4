//! One navigation session: the robot protocol's workphases on the twin.

use super::{Incoming, ServeConfig, read_messages};
use crate::collision::Scene;
use crate::igtl::{Body, Message};
use crate::kinematics::JointValues;
use crate::model::{JointId, RobotModel};
use crate::scenario::Scenario;
use crate::sim::{ControlConfig, Controller, Outcome, Phase, SimWorld};
use nalgebra::{Matrix3, Point3, Vector3};
use std::io::Write;
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Which way a message went.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// From the navigation software.
    In,
    /// From the robot.
    Out,
    /// Not a message: something the robot noted (a dropped message, the end).
    Note,
}

/// One line of a session's log.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SessionEntry {
    /// Wall seconds since the session began.
    pub wall_s: f64,
    /// Simulated seconds of the robot's physics then.
    pub sim_s: f64,
    /// In, out or a note.
    pub direction: Direction,
    /// The message (type, device, content) or the note.
    pub text: String,
    /// The robot's believed tip then, RAS mm (when calibrated).
    pub tip_ras_mm: Option<[f64; 3]>,
}

/// Everything a session said and heard, and how the robot moved.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct SessionLog {
    /// The client's address.
    pub peer: String,
    /// In order.
    pub entries: Vec<SessionEntry>,
    /// The robot at each streamed position while it moved (for the recording).
    #[serde(skip)]
    pub motion: Vec<crate::sim::StepSample>,
}

/// The protocol's state beside the world.
struct Protocol<'a> {
    model: &'a RobotModel,
    scene: Scene,
    config: &'a ServeConfig,
    truth: crate::frames::Transform,
    writer: TcpStream,
    rx: mpsc::Receiver<Incoming>,
    started: Instant,
    log: SessionLog,
    /// `mri_from_robot` as the navigation software sent it (metres).
    calibration: Option<crate::frames::Transform>,
    /// The setpoint of the accepted target.
    target: Option<JointValues>,
    open: bool,
    /// Messages that came during a move, to answer after it, and whether
    /// they were acknowledged already.
    deferred: Vec<(Message, bool)>,
    sim_s: f64,
    believed_tip: Option<[f64; 3]>,
    /// An EMERGENCY came during the motion: the motors go limp when it stops.
    limp: bool,
    /// The scenario's seed and the insertions made: each draws its own bend.
    seed: u64,
    moves: usize,
    /// Samples the robot for the recording.
    sampler: crate::sim::Sampler,
}

/// Runs a session on `stream` until the client leaves.
pub fn run(
    stream: TcpStream,
    model: &RobotModel,
    scenario: &Scenario,
    config: &ServeConfig,
) -> SessionLog {
    let peer = stream
        .peer_addr()
        .map(|a| a.to_string())
        .unwrap_or_default();
    let (tx, rx) = mpsc::sync_channel(super::QUEUE);
    let reader = match stream.try_clone() {
        Ok(r) => r,
        Err(e) => {
            return SessionLog {
                peer,
                entries: vec![note(0.0, format!("cannot read the connection: {e}"))],
                motion: Vec::new(),
            };
        }
    };
    let _ = stream.set_write_timeout(Some(Duration::from_secs(2)));
    std::thread::spawn(move || read_messages(reader, tx));
    let mut world = match SimWorld::new(model, scenario.sim_config()) {
        Ok(w) => w,
        Err(e) => {
            return SessionLog {
                peer,
                entries: vec![note(0.0, format!("the physics refused its settings: {e}"))],
                motion: Vec::new(),
            };
        }
    };
    let mut p = Protocol {
        model,
        scene: Scene::new(model, scenario.gland(), scenario.rectal_wall_gap()),
        config,
        truth: scenario.mri_from_robot_true(),
        writer: stream,
        rx,
        started: Instant::now(),
        log: SessionLog {
            peer,
            entries: Vec::new(),
            motion: Vec::new(),
        },
        calibration: config.calibration,
        target: None,
        open: true,
        deferred: Vec::new(),
        sim_s: 0.0,
        believed_tip: None,
        limp: false,
        seed: scenario.seed,
        moves: 0,
        sampler: crate::sim::Sampler::new(model, 1),
    };
    while p.open {
        if !p.deferred.is_empty() {
            let (m, acked) = p.deferred.remove(0);
            p.handle(&mut world, m, acked);
            continue;
        }
        let Ok(next) = p.rx.recv() else { break };
        match next {
            Incoming::Message(m) => {
                p.received(&m);
                p.handle(&mut world, m, false);
            }
            Incoming::Dropped(why) => p.note(format!("dropped: {why}")),
            Incoming::Closed(why) => {
                p.note(format!("connection closed: {why}"));
                p.open = false;
            }
        }
    }
    let _ = p.writer.shutdown(std::net::Shutdown::Both);
    p.log
}

fn note(wall_s: f64, text: String) -> SessionEntry {
    SessionEntry {
        wall_s,
        sim_s: 0.0,
        direction: Direction::Note,
        text,
        tip_ras_mm: None,
    }
}

/// The id of a device name `<prefix>_<id>`.
fn id_of<'m>(device: &'m str, prefix: &str) -> Option<&'m str> {
    device
        .strip_prefix(prefix)
        .and_then(|rest| rest.strip_prefix('_'))
}

/// The calibration a TRANSFORM carries, checked as rigid: the twin's one
/// check of a 4x4 ([`crate::frames::Transform::from_matrix_mm`]), with the
/// wire's f32 rounding allowed (orthonormal to about 1e-7; 1e-4 allows a
/// rounded matrix).
fn rigid(rows: &[[f64; 4]; 3]) -> Result<crate::frames::Transform, String> {
    let [a, b, c] = *rows;
    crate::frames::Transform::from_matrix_mm_within(
        crate::frames::Frame::Mri,
        crate::frames::Frame::Robot,
        &[a, b, c, [0.0, 0.0, 0.0, 1.0]],
        1e-4,
    )
}

impl Protocol<'_> {
    fn wall(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    fn note(&mut self, text: String) {
        let mut e = note(self.wall(), text);
        e.sim_s = self.sim_s;
        self.keep(e);
    }

    fn send(&mut self, m: Message) {
        let bytes = m.encode();
        self.keep(SessionEntry {
            wall_s: self.started.elapsed().as_secs_f64(),
            sim_s: self.sim_s,
            direction: Direction::Out,
            text: m.describe(),
            tip_ras_mm: self.believed_tip,
        });
        if self.open && self.writer.write_all(&bytes).is_err() {
            self.open = false;
        }
    }

    fn status(&mut self, name: &str, code: u16, message: &str) {
        self.send(Message::status(name, code, name, message));
    }

    /// The needle-tip pose (robot frame) at `q`: translation the tip, z along the needle.
    fn tip_pose(&self, q: &JointValues) -> (Point3<f64>, Matrix3<f64>) {
        let line = self.scene.needle(q);
        let z = line.direction;
        let x = Vector3::z().cross(&z);
        let x = if x.norm() > 1e-9 {
            x.normalize()
        } else {
            Vector3::x()
        };
        let y = z.cross(&x);
        (line.tip(), Matrix3::from_columns(&[x, y, z]))
    }

    /// A pose message of `q` through the calibration (identity without one), RAS mm.
    fn pose_message(&self, device: &str, q: &JointValues) -> Message {
        let (tip, r) = self.tip_pose(q);
        let (tip, r) = match &self.calibration {
            Some(c) => (
                c.apply(&tip),
                c.iso.rotation.to_rotation_matrix().matrix() * r,
            ),
            None => (tip, r),
        };
        let rows = [0, 1, 2].map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)], tip[i] * 1e3]);
        Message::transform(device, &rows)
    }

    fn current_position(&mut self, world: &SimWorld) {
        let q = world.joint_positions();
        let m = self.pose_message("CURRENT_POSITION", &q);
        self.believed_tip = m.matrix().map(|r| [r[0][3], r[1][3], r[2][3]]);
        self.send(m);
        if self.config.true_tip {
            let t = self.truth.apply(&world.tip()) * 1e3;
            let rows = [
                [1.0, 0.0, 0.0, t.x],
                [0.0, 1.0, 0.0, t.y],
                [0.0, 0.0, 1.0, t.z],
            ];
            self.send(Message::transform("TRUE_TIP", &rows));
        }
    }

    fn received(&mut self, m: &Message) {
        self.keep(SessionEntry {
            wall_s: self.wall(),
            sim_s: self.sim_s,
            direction: Direction::In,
            text: m.describe(),
            tip_ras_mm: self.believed_tip,
        });
    }

    /// Answers one message (idle: the robot is not moving); `acked`: its
    /// ACK went out already, while the robot moved.
    fn handle(&mut self, world: &mut SimWorld, m: Message, acked: bool) {
        match (&m.body, m.device.as_str()) {
            (Body::String { text, .. }, device) if id_of(device, "CMD").is_some() => {
                let id = id_of(device, "CMD").unwrap_or_default().to_string();
                let phase = text.trim().to_string();
                if !acked {
                    self.acknowledge(&id, &phase);
                }
                self.answer(world, &phase);
            }
            (Body::Transform(_), device) if id_of(device, "CLB").is_some() => {
                let id = id_of(device, "CLB").unwrap_or_default().to_string();
                self.calibrate(&id, &m);
            }
            (Body::Transform(_), device) if id_of(device, "TGT").is_some() => {
                let id = id_of(device, "TGT").unwrap_or_default().to_string();
                self.targeting(&id, &m);
            }
            _ => self.note(format!("ignored: {}", m.describe())),
        }
    }

    fn acknowledge(&mut self, id: &str, phase: &str) {
        self.send(Message::string(&format!("ACK_{id}"), phase));
        let known = matches!(
            phase,
            "START_UP"
                | "PLANNING"
                | "CALIBRATION"
                | "TARGETING"
                | "MOVE_TO_TARGET"
                | "MANUAL"
                | "STOP"
                | "EMERGENCY"
        );
        let code = if known { 1 } else { 10 };
        self.send(Message::status("CURRENT_STATUS", code, phase, ""));
    }

    fn answer(&mut self, world: &mut SimWorld, phase: &str) {
        match phase {
            "START_UP" => {
                if self.config.faults.startup_not_ready {
                    self.status(
                        "START_UP",
                        13,
                        "injected start-up fault: the robot is not ready",
                    );
                } else {
                    let outcome = self.motion(world, &JointValues::default());
                    match outcome {
                        Outcome::Settled | Outcome::HeldAtLimit { .. } => {
                            self.status("START_UP", 1, "homed")
                        }
                        other => {
                            self.status("START_UP", 13, &format!("homing ended {}", other.kind()))
                        }
                    }
                }
            }
            "PLANNING" | "CALIBRATION" => {}
            "TARGETING" => {
                if self.calibration.is_some() {
                    self.status("TARGETING", 1, "");
                } else {
                    self.status("TARGETING", 13, "not calibrated: send CALIBRATION first");
                }
            }
            "MOVE_TO_TARGET" => self.move_to_target(world),
            "MANUAL" => {
                self.target = None;
                self.status("MANUAL", 1, "");
            }
            "STOP" => {
                self.target = None;
                hold(world);
                self.status("STOP", 1, "");
            }
            "EMERGENCY" => {
                self.target = None;
                world.release_motors(&JointId::ALL);
                self.status("EMERGENCY", 1, "");
            }
            other => self.note(format!("unknown workphase '{other}'")),
        }
    }

    fn calibrate(&mut self, id: &str, m: &Message) {
        let rows = m.matrix().unwrap_or_default();
        self.send(Message::transform(&format!("ACK_{id}"), &rows));
        match rigid(&rows) {
            Ok(t) => {
                self.calibration = Some(t);
                self.status("CALIBRATION", 1, "");
            }
            Err(why) => self.status("CALIBRATION", 10, &why),
        }
    }

    fn targeting(&mut self, id: &str, m: &Message) {
        let rows = m.matrix().unwrap_or_default();
        self.send(Message::transform(&format!("ACK_{id}"), &rows));
        let Some(cal) = self.calibration else {
            self.target = None;
            self.status("TARGET", 13, "not calibrated: send CALIBRATION first");
            return;
        };
        let ras = Point3::new(rows[0][3], rows[1][3], rows[2][3]) / 1e3;
        if !ras.iter().all(|v| v.is_finite()) {
            self.target = None;
            self.status("TARGET", 10, "the target is not finite");
            return;
        }
        let p = cal.inverse().apply(&ras);
        let a = self.scene.assess_target(&self.scene.rest(), &p);
        if a.ok() {
            let q = a.solution.joints;
            self.target = Some(q);
            self.status("TARGET", 1, "");
            let pose = self.pose_message("TARGET", &q);
            self.send(pose);
        } else {
            self.target = None;
            let why: Vec<String> = a.reasons().map(|r| r.to_string()).collect();
            self.status("TARGET", 10, &why.join("; "));
        }
    }

    fn move_to_target(&mut self, world: &mut SimWorld) {
        let Some(q) = self.target else {
            self.status("MOVE_TO_TARGET", 13, "no target accepted");
            self.current_position(world);
            return;
        };
        // Each insertion bends as the main job's would with the scenario's seed.
        if let Some(t) = world.tissue_model().copied() {
            world.set_bend(crate::campaign::bend(&t, self.seed, self.moves));
        }
        self.moves += 1;
        match self.motion(world, &q) {
            Outcome::Settled | Outcome::HeldAtLimit { .. } => {
                self.status("MOVE_TO_TARGET", 1, "");
                self.current_position(world);
            }
            Outcome::Stopped => self.current_position(world),
            other => {
                self.status(
                    "MOVE_TO_TARGET",
                    18,
                    &format!("the move ended {}", other.kind()),
                );
                self.current_position(world);
            }
        }
    }

    /// Runs the physics to `q` at wall-clock pace (times the speed),
    /// streaming the position and answering commands as they come.
    fn motion(&mut self, world: &mut SimWorld, q: &JointValues) -> Outcome {
        let abort = AtomicBool::new(false);
        let controller = Controller::new(self.model, ControlConfig::default())
            .with_abort(&abort)
            .without_withdrawal();
        let wall0 = Instant::now();
        let sim0 = world.time();
        let period = Duration::from_secs_f64(1.0 / self.config.stream_hz.max(0.1));
        let mut next_stream = wall0;
        let speed = self.config.speed.max(1e-3);
        let fault = self.config.faults.hardware;
        let mut faulted: Option<JointId> = None;
        let run = controller.execute(world, q, &mut |w: &SimWorld, phase: Phase, sp| {
            self.sim_s = w.time();
            let elapsed = w.time() - sim0;
            let due = wall0 + Duration::from_secs_f64(elapsed / speed);
            let now = Instant::now();
            if due > now + Duration::from_millis(1) {
                std::thread::sleep(due - now);
            }
            if Instant::now() >= next_stream {
                self.current_position(w);
                if self.log.motion.len() < super::MAX_LOG {
                    self.log.motion.push(self.sampler.sample(w, phase, sp));
                }
                next_stream += period;
            }
            while let Ok(inc) = self.rx.try_recv() {
                if self.during_motion(inc) {
                    abort.store(true, Ordering::Relaxed);
                }
            }
            if let Some((joint, after)) = fault
                && faulted.is_none()
                && elapsed >= after
            {
                faulted = Some(joint);
                abort.store(true, Ordering::Relaxed);
            }
        });
        if let Some(joint) = faulted {
            world.release_motors(&[joint]);
            self.send(Message::status(
                "MOVE_TO_TARGET",
                18,
                joint.name(),
                &format!(
                    "injected hardware fault: the {} motor stopped responding",
                    joint.name()
                ),
            ));
            self.target = None;
            return Outcome::Diverged {
                reason: format!("hardware fault on {}", joint.name()),
            };
        }
        if run.outcome == Outcome::Stopped {
            if std::mem::take(&mut self.limp) {
                world.release_motors(&JointId::ALL);
            } else {
                hold(world);
            }
        }
        run.outcome
    }

    fn defer(&mut self, m: Message, acked: bool) {
        if self.deferred.len() < super::QUEUE {
            self.deferred.push((m, acked));
        } else {
            self.note(format!(
                "dropped: {} (already {} waiting for the end of the move)",
                m.describe(),
                super::QUEUE
            ));
        }
    }

    /// Keeps `e` in the log while it has room.
    fn keep(&mut self, e: SessionEntry) {
        if self.log.entries.len() < super::MAX_LOG {
            self.log.entries.push(e);
        }
    }

    /// A message that came while the robot moves. True: stop the motion.
    fn during_motion(&mut self, inc: Incoming) -> bool {
        match inc {
            Incoming::Message(m) => {
                self.received(&m);
                let command = match (&m.body, id_of(&m.device, "CMD")) {
                    (Body::String { text, .. }, Some(id)) => {
                        Some((id.to_string(), text.trim().to_string()))
                    }
                    _ => None,
                };
                match command {
                    Some((id, phase))
                        if matches!(phase.as_str(), "STOP" | "EMERGENCY" | "MANUAL") =>
                    {
                        self.acknowledge(&id, &phase);
                        self.target = None;
                        self.status(&phase, 1, "");
                        if phase == "EMERGENCY" {
                            self.limp = true;
                        }
                        true
                    }
                    Some((id, phase)) => {
                        // Acknowledged now, answered once the motion ends.
                        self.acknowledge(&id, &phase);
                        self.defer(m, true);
                        false
                    }
                    None => {
                        self.defer(m, false);
                        false
                    }
                }
            }
            Incoming::Dropped(why) => {
                self.note(format!("dropped: {why}"));
                false
            }
            Incoming::Closed(why) => {
                self.note(format!(
                    "connection closed during a move: {why}; the robot stops"
                ));
                self.open = false;
                true
            }
        }
    }
}

/// Holds every joint where it is.
fn hold(world: &mut SimWorld) {
    let q = world.joint_positions();
    world.set_targets(&q, &JointValues::default());
}
