//! The event schedule (issue 32): the physics steps only where something
//! can happen, and the answers are the fixed schedule's, every step taken:
//! the same events at the same steps, landed tips within 0.005 mm.
use crate::common::scenario;

use crate::common::{self, model, run_ok};
use nalgebra::Point3;
use needle_twin::kinematics::{JointValues, Kinematics};
use needle_twin::scenario::Scenario;
use needle_twin::sim::{
    ControlConfig, Controller, EventKind, Schedule, SimConfig, SimWorld, TargetRun,
};

/// The scenario's physics without tissue: the rigid world.
fn rigid(s: &Scenario) -> SimConfig {
    s.sim_config().with_tissue_of(None)
}

/// Two insertions of `q` in one world under `schedule`: the runs, and the
/// physics steps of all the steps taken.
fn twice(config: SimConfig, schedule: Schedule, q: &JointValues) -> (Vec<TargetRun>, u64, u64) {
    let m = model();
    let controller = Controller::new(&m, ControlConfig::default());
    let mut world = SimWorld::new(&m, config.with_schedule(schedule)).unwrap();
    let runs = (0..2)
        .map(|_| controller.execute(&mut world, q, &mut |_, _, _| {}))
        .collect();
    (runs, world.physics_steps(), world.steps())
}

/// The farthest the tip moves in one 2 ms step: the insertion's 20 mm/s,
/// or the carriage's 20 mm/s and the 30 deg/s turn at the 71 mm of the
/// deepest tip from the axis (0.04 mm + 0.074 mm), m.
const ONE_STEP: f64 = 1.14e-4;

fn assert_same_answers(config: SimConfig, q: &JointValues, what: &str) -> (u64, u64, u64) {
    let (fixed, fixed_physics, all) = twice(config, Schedule::Fixed, q);
    let (events_run, physics, _) = twice(config, Schedule::Events, q);
    assert_eq!(
        fixed_physics, all,
        "{what}: the fixed schedule steps every step"
    );
    for (k, (a, b)) in fixed.iter().zip(&events_run).enumerate() {
        assert_eq!(a.outcome, b.outcome, "{what}, insertion {k}");
        let moved = (a.tip - b.tip).norm();
        assert!(
            moved <= 5e-6,
            "{what}, insertion {k}: the tip moved {:.6} mm",
            moved * 1e3
        );
        // Each event where the fixed schedule found it: the needle's tip at
        // the start of the step that found it within one step of the
        // motion of the steps around it. (The second target's events come
        // some steps later under the fixed schedule, after a retract of the
        // microns its withdrawal left the needle short of its lower limit.)
        let (ea, eb) = (&a.events, &b.events);
        let kinds = |e: &[needle_twin::sim::SimEvent]| e.iter().map(|e| e.kind).collect::<Vec<_>>();
        assert_eq!(kinds(ea), kinds(eb), "{what}, insertion {k}");
        for (x, y) in ea.iter().zip(eb) {
            let apart = (x.tip - y.tip).norm();
            assert!(
                apart <= ONE_STEP,
                "{what}, insertion {k}: {:?} {:.4} mm from where the fixed schedule found it",
                x.kind,
                apart * 1e3
            );
        }
    }
    (fixed_physics, physics, all)
}

#[test]
fn the_gland_centre_with_tissue_lands_alike_and_steps_the_physics_a_third_as_often() {
    // The needle is in the end effector for 21.21 mm of its 70.71 mm (15 mm
    // / sin 45), in the tissue for the rest at 20 mm/s: 2.47 s, 1237 steps
    // of 2 ms, plus the settle and the 0.1 s lead; the align (0.82 s) and
    // the withdrawal (3.6 s) need none.
    let s = scenario();
    let m = model();
    let q = Kinematics::new(&m).ik_joints(&s.gland().centre);
    let (fixed, events, all) = assert_same_answers(s.sim_config(), &q, "tissue");
    // The first from rest, 4063 steps; the second to the same target, with
    // no align: 4063 - 404 = 3659, and a retract of a few steps.
    assert!(
        (7720..=7730).contains(&fixed),
        "two insertions, got {fixed} steps"
    );
    let per_insertion = events as f64 / 2.0;
    assert!(
        (1237.0..=1500.0).contains(&per_insertion),
        "{per_insertion} physics steps per insertion of {}",
        all / 2
    );
}

#[test]
fn the_rigid_world_reports_the_needle_in_and_out_of_the_gland_at_the_same_steps() {
    let s = scenario();
    let m = model();
    let q = Kinematics::new(&m).ik_joints(&s.gland().centre);
    let config = rigid(&s);
    let (fixed, _, _) = twice(config, Schedule::Fixed, &q);
    let kinds: Vec<EventKind> = fixed[0].events.iter().map(|e| e.kind).collect();
    assert_eq!(
        kinds,
        [EventKind::NeedleEntersGland, EventKind::NeedleLeavesGland],
        "the needle's way in and out"
    );
    assert_same_answers(config, &q, "rigid");
}

#[test]
fn an_end_effector_near_the_gland_is_left_to_the_physics_and_touches_it_alike() {
    // The gland 0.1 mm from the end effector's side at rest (centre 30.1 mm
    // off its axis, both radii 15 mm): inside Rapier's 0.2 mm prediction
    // distance, so it touches at once and every glide near it is refused.
    let s = scenario();
    let gland = needle_twin::geometry::Gland {
        centre: Point3::new(0.0301, 0.0, 0.064142),
        ..s.gland()
    };
    let config = s.sim_config().with_tissue_of(None).with_gland(gland);
    let q = JointValues {
        translation: 0.014142,
        rotation: 0.2,
        insertion: 0.0,
    };
    let (fixed, _, _) = twice(config, Schedule::Fixed, &q);
    assert_eq!(fixed[0].outcome, needle_twin::sim::Outcome::Settled);
    assert!(
        fixed[0]
            .events
            .iter()
            .any(|e| e.kind == EventKind::EndEffectorTouchesGland),
        "the touch the physics reports: {:?}",
        fixed[0].events
    );
    assert_same_answers(config, &q, "touching");
}

#[test]
fn the_default_run_under_the_event_schedule_is_the_fixed_one_within_5_um() {
    let dir = tempfile::tempdir().unwrap();
    let fixed = dir.path().join("fixed.toml");
    common::write_scenario(&fixed, &[("schedule = \"events\"", "schedule = \"fixed\"")]);
    let table = |args: &[&str], out: &str| {
        let out = dir.path().join(out);
        run_ok(
            &[
                args,
                &["run", "--no-record", "--out", out.to_str().unwrap()],
            ]
            .concat(),
        );
        let mut reader = common::csv_reader(common::only_file(&out, ".csv"));
        let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
        let rows: Vec<Vec<String>> = reader
            .records()
            .map(|r| r.unwrap().iter().map(String::from).collect())
            .collect();
        (header, rows)
    };
    let (header, events) = table(&[], "events");
    let (header_fixed, fixed) = table(&["--scenario", fixed.to_str().unwrap()], "fixed");
    assert_eq!(header, header_fixed);
    assert_eq!(events.len(), fixed.len());
    let mut tips = 0;
    for (a, b) in events.iter().zip(&fixed) {
        for ((name, x), y) in header.iter().zip(a).zip(b) {
            let (Ok(u), Ok(v)) = (x.parse::<f64>(), y.parse::<f64>()) else {
                assert_eq!(x, y, "row {}: {name}", a[0]);
                continue;
            };
            let tol = match name.as_str() {
                n if n.starts_with("settle_time") => 10.0,
                n if n.ends_with("_n") => 1e-3,
                n if n.ends_with("_deg") => 1e-3,
                _ => 0.005,
            };
            if name.starts_with("tip_mri") {
                tips += 1;
            }
            assert!(
                (u - v).abs() <= tol,
                "row {}: {name} {x} against {y} (the fixed schedule's)",
                a[0]
            );
        }
    }
    assert!(tips >= 300, "the reached targets' tips, x, y and z: {tips}");
}

#[test]
fn a_gland_the_physics_holds_on_its_anchor_is_at_rest_for_a_glide() {
    // Nothing touches the gland: the robot at home, the needle retracted,
    // the gland moved before the insertion as the clinic's motion moves it
    // (1.234567 mm, no f32 value from its rest). Rapier's f32 state keeps
    // the suspension in a limit cycle about the f64 anchor, nanometres off
    // at tens of nm/s, so the gland is never exactly still; a glide must
    // still take it as at rest (it did not, and an insertion after an
    // align beside the gland stepped the physics all through the end
    // effector).
    let s = scenario();
    let mut world = SimWorld::new(&model(), s.sim_config()).unwrap();
    world.set_prior_motion(&nalgebra::Vector3::new(1.234567e-3, -0.7654321e-3, 0.3e-3));
    let moved = world.gland_shift();
    let mut fastest: f64 = 0.0;
    let mut farthest: f64 = 0.0;
    for _ in 0..500 {
        world.step();
        fastest = fastest.max(world.gland_velocity().unwrap().0.norm());
        farthest = farthest.max((world.gland_shift() - moved).norm());
    }
    // It moves, faster than a still gland's 1e-9 m/s ...
    assert!(fastest > 1e-9, "the gland's fastest: {fastest:e} m/s");
    // ... yet no farther than 1e-7 m (1e-4 mm) from its new rest in 1 s.
    assert!(farthest <= 1e-7, "the gland's farthest: {farthest:e} m");
    assert!(world.tissue_at_rest());
}

/// Two insertions of `q` in one world under the event schedule, the
/// withdrawal's steps observed or leapt over: the runs, every step's
/// count, and how often the observer was called.
fn observed_or_not(
    config: SimConfig,
    q: &JointValues,
    leap: bool,
) -> (Vec<TargetRun>, u64, u64, u64) {
    let m = model();
    let mut controller = Controller::new(&m, ControlConfig::default());
    if leap {
        controller = controller.unobserved_withdrawal();
    }
    let mut world = SimWorld::new(&m, config).unwrap();
    let mut calls = 0;
    let runs = (0..2)
        .map(|_| controller.execute(&mut world, q, &mut |_, _, _| calls += 1))
        .collect();
    (runs, world.steps(), world.physics_steps(), calls)
}

#[test]
fn a_withdrawal_nobody_watches_leaps_to_the_same_runs_and_steps() {
    let s = scenario();
    let m = model();
    let centre = Kinematics::new(&m).ik_joints(&s.gland().centre);
    for (what, config) in [("tissue", s.sim_config()), ("rigid", rigid(&s))] {
        let (each, steps, physics, calls) = observed_or_not(config, &centre, false);
        let (leapt, steps_leapt, physics_leapt, calls_leapt) =
            observed_or_not(config, &centre, true);
        // Bit for bit: the tips, the events (the needle's leaving the gland
        // in the withdrawal at the same step, time and tip), the end times;
        // and the second insertion, which starts where the first's
        // withdrawal left the needle.
        assert_eq!(each, leapt, "{what}");
        assert_eq!((steps, physics), (steps_leapt, physics_leapt), "{what}");
        let leaves = each[1]
            .events
            .iter()
            .filter(|e| {
                e.kind == EventKind::NeedleLeavesGland
                    && e.phase == needle_twin::sim::Phase::Withdraw
            })
            .count();
        assert_eq!(leaves, 1, "{what}: {:?}", each[1].events);
        // The withdrawal: 70.7 mm at 20 mm/s, about 3.6 s or 1800 steps of
        // 2 ms, each observed in one run; in the other its first step, the
        // needle's leaving the gland, the step after it and its last.
        let unseen = calls - calls_leapt;
        assert!(
            (2 * 1700..=2 * 2000).contains(&unseen),
            "{what}: {calls} observer calls against {calls_leapt}"
        );
    }
}
