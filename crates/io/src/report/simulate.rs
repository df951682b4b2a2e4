//! The report of `simulate`.

use super::{JointsUser, ReasonUser, Stats, assessment_reasons};
use crate::collision::Assessment;
use crate::geometry::{mm, point_mm};
use crate::sim::EventKind;
use nalgebra::Point3;
use serde::Serialize;
use std::fmt::Write as _;

/// One target of `simulate`.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SimTargetReport {
    /// 1-based position in the run.
    pub index: usize,
    /// The target's label from its CSV's `label` column.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// The target as given in MRI coordinates, mm (`--frame mri` or a CSV row's frame).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_mri_mm: Option<[f64; 3]>,
    /// The simulated tip carried to MRI by the scenario's true registration, mm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tip_mri_mm: Option<[f64; 3]>,
    /// |tip - target| in MRI, mm, against the target where the gland has
    /// carried it: control, bending, the gland's motion and the
    /// registration's error together (the `total_mm` of `clinical`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_mri_mm: Option<f64>,
    /// Where the target is at the measurement (carried by the gland), MRI, mm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target_now_mri_mm: Option<[f64; 3]>,
    /// The errors as the clinic measures them (the same function as `run`'s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clinical: Option<crate::accuracy::ClinicalUser>,
    /// The tip target, robot frame, mm (none when joints were given directly).
    pub target_mm: Option<[f64; 3]>,
    /// The setpoints.
    pub commanded: JointsUser,
    /// Whether the setpoints are within every limit (a target that is not is
    /// rejected before any motion; raw `--joints` setpoints run regardless).
    pub reachable: bool,
    /// Why not, when not.
    pub reasons: Vec<ReasonUser>,
    /// Whether the physics ran it.
    pub executed: bool,
    /// The joint values the physics reached.
    pub achieved: Option<JointsUser>,
    /// The simulated tip, robot frame, mm.
    pub tip_mm: Option<[f64; 3]>,
    /// The closed-form FK of the setpoints, robot frame, mm.
    pub fk_commanded_mm: [f64; 3],
    /// Distance of the simulated tip from that FK, mm.
    pub tip_deviation_mm: Option<f64>,
    /// From the end of the insertion to settled, ms.
    pub settle_time_ms: Option<f64>,
    /// `settled`, `held_at_limit`, `not_settled`, `diverged`, `stalled` or `rejected`.
    #[serde(skip)]
    pub kind: &'static str,
    /// The outcome with its details (`kind` and, per kind, the joints held,
    /// the time waited or the reason).
    pub outcome: serde_json::Value,
    /// Contacts the physics reported while running it, in time order.
    pub events: Vec<SimEventUser>,
    /// What the tissue did, when the world has tissue and the tip was measured.
    pub tissue: Option<SimTissueUser>,
}

/// What the tissue did to one insertion, user units.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct SimTissueUser {
    /// The largest axial force of the tissue on the needle, N.
    pub peak_force_n: f64,
    /// The force at the measurement, N.
    pub force_at_measurement_n: f64,
    /// The straight needle's tip against the FK of the setpoints (the
    /// control error of a drive under load), mm.
    pub straight_tip_deviation_mm: f64,
    /// The bent tip against the straight one, mm.
    pub bending_mm: f64,
    /// How far the gland's centre moved, mm.
    pub gland_shift_mm: f64,
    /// How far it turned, degrees.
    pub gland_rotation_deg: f64,
}

/// A contact event of the physics, user units.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SimEventUser {
    /// Simulated time, s.
    pub time_s: f64,
    /// `needle_enters_gland`, `needle_leaves_gland`, `end_effector_touches_gland`, ...
    pub kind: crate::sim::EventKind,
    /// The motion phase it happened in.
    pub phase: crate::sim::Phase,
    /// The needle tip then, robot frame, mm.
    pub tip_mm: [f64; 3],
}

impl From<&crate::sim::SimEvent> for SimEventUser {
    fn from(e: &crate::sim::SimEvent) -> Self {
        Self {
            time_s: e.time,
            kind: e.kind,
            phase: e.phase,
            tip_mm: point_mm(&e.tip),
        }
    }
}

/// The summary of a `simulate` run.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SimSummary {
    /// Targets given.
    pub targets: usize,
    /// Rejected before any motion.
    pub rejected: usize,
    /// Run in the physics.
    pub executed: usize,
    /// Settled on their setpoints.
    pub settled: usize,
    /// Held at a joint limit.
    pub held_at_limit: usize,
    /// Did not settle or diverged.
    pub faults: usize,
    /// Stopped short by the tissue at the insertion motor's effort.
    pub stalled: usize,
    /// Per measured target with tissue: peak force (N), bending (mm) and gland shift (mm).
    pub tissue: Option<[Stats; 3]>,
    /// Tip deviation from the FK of the setpoints, mm, over settled targets.
    pub tip_deviation_mm: Option<Stats>,
    /// Settling time, ms, over settled targets.
    pub settle_time_ms: Option<Stats>,
    /// Simulated time, s.
    pub simulated_s: f64,
    /// Times the physics saw the needle enter the gland.
    pub needle_entries: usize,
    /// Times it saw the end effector (or another robot link) touch the gland.
    pub robot_gland_contacts: usize,
}

/// `simulate`: every target and the summary.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SimReport {
    /// Physics settings: time step, ms.
    pub dt_ms: f64,
    /// Rapier's solver iterations per step.
    pub solver_iterations: usize,
    /// Motor stiffness, 1/s^2.
    pub stiffness_per_s2: f64,
    /// Gravity in the robot frame, m/s^2.
    pub gravity_robot_m_per_s2: [f64; 3],
    /// Per target.
    pub results: Vec<SimTargetReport>,
    /// Summary.
    pub summary: SimSummary,
    /// The recording written, when one was asked for.
    pub recording: Option<String>,
}

impl SimReport {
    /// Collects the per-target reports into the run's report.
    pub fn new(
        config: &crate::sim::SimConfig,
        results: Vec<SimTargetReport>,
        simulated_s: f64,
    ) -> Self {
        let kind = |r: &SimTargetReport| r.kind;
        // Statistics over settled targets only: a joint held at a limit deviates by design.
        let measured: Vec<&SimTargetReport> =
            results.iter().filter(|r| kind(r) == "settled").collect();
        let count = |k: &str| results.iter().filter(|r| kind(r) == k).count();
        let devs: Vec<f64> = measured.iter().filter_map(|r| r.tip_deviation_mm).collect();
        let settles: Vec<f64> = measured.iter().filter_map(|r| r.settle_time_ms).collect();
        let g = config.gravity_robot();
        Self {
            dt_ms: config.dt() * 1e3,
            solver_iterations: config.solver_iterations(),
            stiffness_per_s2: config.stiffness(),
            gravity_robot_m_per_s2: [g.x, g.y, g.z],
            summary: SimSummary {
                targets: results.len(),
                rejected: count("rejected"),
                executed: results.iter().filter(|r| r.executed).count(),
                settled: count("settled"),
                held_at_limit: count("held_at_limit"),
                faults: count("not_settled") + count("diverged"),
                stalled: count("stalled"),
                tissue: tissue_stats(&results),
                tip_deviation_mm: Stats::of(&devs),
                settle_time_ms: Stats::of(&settles),
                simulated_s,
                needle_entries: count_events(&results, &[EventKind::NeedleEntersGland]),
                robot_gland_contacts: count_events(
                    &results,
                    &[
                        EventKind::EndEffectorTouchesGland,
                        EventKind::RobotTouchesGland,
                    ],
                ),
            },
            results,
            recording: None,
        }
    }

    /// The terminal table.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:>4} {:>26} {:>27} {:>10} {:>9}  outcome",
            "#", "target (robot, mm)", "achieved t/r/d (mm/deg/mm)", "dev_mm", "settle_ms"
        );
        for r in &self.results {
            let _ = writeln!(s, "{}", row(r));
        }
        self.render_summary(&mut s);
        s
    }

    /// The lines under the table: the counts, the physics events, the
    /// deviations, the tissue, the settling and the recording.
    fn render_summary(&self, s: &mut String) {
        let m = &self.summary;
        let _ = writeln!(
            s,
            "{}: {} settled, {} held at a limit, {} rejected, {}; {:.1} s simulated",
            super::plural(m.targets, "target"),
            m.settled,
            m.held_at_limit,
            m.rejected,
            super::plural(m.faults, "fault"),
            m.simulated_s
        );
        let _ = writeln!(
            s,
            "physics events: needle entries into the gland {}, robot contacts with the gland {}",
            m.needle_entries, m.robot_gland_contacts
        );
        if let Some(d) = m.tip_deviation_mm {
            let _ = writeln!(
                s,
                "tip vs FK of the setpoints: mean {:.5} mm, p95 {:.5} mm, max {:.5} mm",
                d.mean, d.p95, d.max
            );
        }
        if let Some([f, b, g]) = m.tissue {
            let _ = writeln!(
                s,
                "tissue: peak needle force mean {:.3} N (max {:.3}), needle bent mean {:.3} mm (max {:.3}), gland moved mean {:.3} mm (max {:.3}){}",
                f.mean,
                f.max,
                b.mean,
                b.max,
                g.mean,
                g.max,
                if m.stalled > 0 {
                    format!("; {} stalled", m.stalled)
                } else {
                    String::new()
                }
            );
        }
        if let Some(t) = m.settle_time_ms {
            let _ = writeln!(
                s,
                "settling: mean {:.0} ms, p95 {:.0} ms, max {:.0} ms",
                t.mean, t.p95, t.max
            );
        }
        if let Some(r) = &self.recording {
            let _ = writeln!(s, "recording: {r} (open with: rerun {r})");
        }
    }
}

/// One target's line of the table: its target, what it achieved, its
/// deviation and settling, and its outcome with the reasons.
fn row(r: &SimTargetReport) -> String {
    let target = r
        .target_mm
        .map(|p| format!("({:.2}, {:.2}, {:.2})", p[0], p[1], p[2]))
        .unwrap_or_else(|| "(joints given)".into());
    let achieved = r
        .achieved
        .map(|a| {
            format!(
                "{:.3} / {:.3} / {:.3}",
                a.translation_mm, a.rotation_deg, a.insertion_mm
            )
        })
        .unwrap_or_else(|| "-".into());
    let dev = r
        .tip_deviation_mm
        .map(|d| format!("{d:.5}"))
        .unwrap_or_else(|| "-".into());
    let settle = r
        .settle_time_ms
        .map(|d| format!("{d:.0}"))
        .unwrap_or_else(|| "-".into());
    let mut outcome = r.kind.to_string();
    for reason in &r.reasons {
        outcome.push_str(&format!("; {}", reason.message));
    }
    if let Some(why) = r.outcome.get("reason").and_then(|v| v.as_str()) {
        outcome.push_str(&format!(": {why}"));
    }
    if let Some(c) = &r.clinical {
        outcome.push_str(&format!("; {}", c.line()));
    }
    let name = r.label.clone().unwrap_or_else(|| r.index.to_string());
    format!("{name:>4} {target:>26} {achieved:>27} {dev:>10} {settle:>9}  {outcome}")
}

fn tissue_stats(results: &[SimTargetReport]) -> Option<[Stats; 3]> {
    let t: Vec<&SimTissueUser> = results.iter().filter_map(|r| r.tissue.as_ref()).collect();
    let of = |f: fn(&SimTissueUser) -> f64| Stats::of(&t.iter().map(|x| f(x)).collect::<Vec<_>>());
    Some([
        of(|x| x.peak_force_n)?,
        of(|x| x.bending_mm)?,
        of(|x| x.gland_shift_mm)?,
    ])
}

fn count_events(results: &[SimTargetReport], kinds: &[EventKind]) -> usize {
    results
        .iter()
        .flat_map(|r| &r.events)
        .filter(|e| kinds.contains(&e.kind))
        .count()
}

impl SimTargetReport {
    /// A target refused before any motion, with every reason.
    pub fn rejected(index: usize, target: Option<&Point3<f64>>, a: &Assessment) -> Self {
        Self {
            index,
            label: None,
            target_mri_mm: None,
            tip_mri_mm: None,
            error_mri_mm: None,
            target_now_mri_mm: None,
            clinical: None,
            target_mm: target.map(point_mm),
            commanded: (&a.solution.joints).into(),
            reachable: false,
            reasons: assessment_reasons(a),
            executed: false,
            achieved: None,
            tip_mm: None,
            fk_commanded_mm: point_mm(&a.collisions.needle.tip()),
            tip_deviation_mm: None,
            settle_time_ms: None,
            kind: "rejected",
            outcome: serde_json::json!({ "kind": "rejected" }),
            events: Vec::new(),
            tissue: None,
        }
    }

    /// A target the physics ran; numbers only where the run measured them.
    /// `a` is its assessment (raw joint setpoints run even when it fails);
    /// `tissue`: the world had tissue.
    pub fn executed(
        index: usize,
        target: Option<&Point3<f64>>,
        a: &Assessment,
        run: &crate::sim::TargetRun,
        tissue: bool,
    ) -> Self {
        let measured = run.outcome.measured()
            || matches!(
                run.outcome,
                crate::sim::Outcome::NotSettled { .. } | crate::sim::Outcome::Stalled { .. }
            );
        Self {
            index,
            label: None,
            target_mri_mm: None,
            tip_mri_mm: None,
            error_mri_mm: None,
            target_now_mri_mm: None,
            clinical: None,
            target_mm: target.map(point_mm),
            commanded: (&run.commanded).into(),
            reachable: a.ok(),
            reasons: assessment_reasons(a),
            executed: true,
            achieved: measured.then(|| (&run.achieved).into()),
            tip_mm: measured.then(|| point_mm(&run.tip)),
            fk_commanded_mm: point_mm(&run.fk_commanded),
            tip_deviation_mm: measured.then(|| mm(run.tip_deviation())),
            settle_time_ms: run
                .settle_time
                .filter(|_| run.outcome.measured())
                .map(super::ms_of),
            kind: run.outcome.kind(),
            outcome: serde_json::to_value(&run.outcome).unwrap_or(serde_json::Value::Null),
            events: run.events.iter().map(SimEventUser::from).collect(),
            tissue: (tissue && run.outcome.measured()).then(|| SimTissueUser {
                peak_force_n: run.tissue_force.1,
                force_at_measurement_n: run.tissue_force.0,
                straight_tip_deviation_mm: mm((run.tip_straight - run.fk_commanded).norm()),
                bending_mm: mm((run.tip - run.tip_straight).norm()),
                gland_shift_mm: mm(run.gland_shift.norm()),
                gland_rotation_deg: run.gland_motion.rotation.angle().to_degrees(),
            }),
        }
    }
}
