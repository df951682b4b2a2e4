//! The physics twin (issue 3): Rapier executes IK setpoints loaded from the
//! same URDF; the tip read from the simulated needle link must land on the
//! closed-form FK of the setpoints, joints must stop at their limits, and the
//! same inputs must give bit-identical results.
use crate::common::scenario;

use crate::common;

use common::{assert_close, model};
use nalgebra::Point3;
use needle_twin::geometry::{Sampling, sample_in_gland};
use needle_twin::kinematics::{JointValues, Kinematics};
use needle_twin::model::JointId;
use needle_twin::sim::{
    ControlConfig, Controller, EventKind, Outcome, Phase, Planned, SimConfig, SimWorld, Trapezoid,
    simulate,
};
use rand::SeedableRng;
use rand::rngs::StdRng;

fn gland_plan(n: usize, seed: u64) -> Vec<Planned> {
    let m = model();
    let k = Kinematics::new(&m);
    let s = scenario();
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let p = sample_in_gland(&s.gland(), Sampling::Volume, &mut rng);
            let solution = k.ik(&p);
            Planned {
                target: Some(p),
                solution,
                execute: solution.limits.ok(),
                bend: None,
                prior_motion: None,
            }
        })
        .collect()
}

/// Runs `plan` with the default physics and control, under the scenario's gravity.
fn run_default(plan: &[Planned]) -> (Vec<Option<needle_twin::sim::TargetRun>>, f64) {
    let config = SimConfig::with_gravity(scenario().gravity_robot());
    simulate(
        &model(),
        config,
        ControlConfig::default(),
        plan,
        &mut |_, _, _| {},
    )
    .unwrap()
}

/// Executes one setpoint in a fresh world under the scenario's gravity.
fn execute_fresh(control: ControlConfig, q: &JointValues) -> needle_twin::sim::TargetRun {
    let m = model();
    let mut world = SimWorld::new(&m, SimConfig::with_gravity(scenario().gravity_robot())).unwrap();
    Controller::new(&m, control).execute(&mut world, q, &mut |_, _, _| {})
}

#[test]
fn gland_targets_settle_with_the_simulated_tip_within_0_001_mm_of_the_fk_under_gravity() {
    let s = scenario();
    let g = s.gravity_robot();
    assert!(g.norm() > 9.8, "gravity is on: {g:?}");
    let plan = gland_plan(8, 42);
    let (runs, _) = run_default(&plan);
    for (i, (p, run)) in plan.iter().zip(&runs).enumerate() {
        assert!(p.execute, "target {i} in the default gland is reachable");
        let run = run.as_ref().expect("executed");
        assert_eq!(run.outcome, Outcome::Settled, "target {i}");
        // The twin reaches about 1e-5 mm; 1e-3 mm catches a needle angle loaded
        // 0.03 deg off (0.024 mm at 45 mm depth), which 0.05 mm let pass.
        let dev_mm = run.tip_deviation() * 1e3;
        assert!(
            dev_mm <= 1e-3,
            "target {i}: simulated tip {dev_mm} mm from the FK of its setpoints"
        );
        // The FK of the setpoints is the target itself (IK then FK).
        let target = p.target.unwrap();
        assert_close(
            &format!("target {i} FK vs target mm"),
            (run.fk_commanded - target).norm() * 1e3,
            0.0,
            1e-9,
        );
        let settle = run.settle_time.expect("settled");
        assert!(
            settle > 0.0 && settle < 2.0,
            "target {i}: settle time {settle} s"
        );
    }
}

#[test]
fn a_setpoint_beyond_the_insertion_limit_is_held_at_the_limit_and_reported() {
    // 130 mm asked; the URDF upper limit is 120 mm.
    let q = JointValues::from_user(0.0, 0.0, 130.0);
    let run = execute_fresh(ControlConfig::default(), &q);
    assert_eq!(
        run.outcome,
        Outcome::HeldAtLimit {
            joints: vec![JointId::Insertion]
        }
    );
    assert_close(
        "held insertion mm",
        run.achieved.insertion * 1e3,
        120.0,
        0.01,
    );
    // The tip then sits 10 mm short of where the setpoint would put it.
    assert_close("shortfall mm", run.tip_deviation() * 1e3, 10.0, 0.01);
}

#[test]
fn a_setpoint_beyond_the_rotation_limit_is_held_at_the_limit() {
    let q = JointValues::from_user(10.0, -55.0, 30.0);
    let run = execute_fresh(ControlConfig::default(), &q);
    assert_eq!(
        run.outcome,
        Outcome::HeldAtLimit {
            joints: vec![JointId::Rotation]
        }
    );
    assert_close(
        "held rotation deg",
        run.achieved.rotation.to_degrees(),
        -40.0,
        1e-3,
    );
}

#[test]
fn the_same_targets_give_bit_identical_results_twice() {
    let plan = gland_plan(3, 9);
    let once = || {
        let (runs, t) = run_default(&plan);
        let bits: Vec<u64> = runs
            .iter()
            .flatten()
            .flat_map(|r| {
                [
                    r.tip.x,
                    r.tip.y,
                    r.tip.z,
                    r.achieved.insertion,
                    r.settle_time.unwrap_or(-1.0),
                ]
            })
            .map(f64::to_bits)
            .collect();
        (bits, t.to_bits())
    };
    assert_eq!(once(), once());
}

#[test]
fn a_joint_leaving_its_limits_is_a_fault_with_the_joint_named_not_a_number() {
    // A negative tolerance makes every position count as outside: the guard must fire.
    let control = ControlConfig {
        limit_tolerance: -1.0,
        ..ControlConfig::default()
    };
    let run = execute_fresh(control, &JointValues::from_user(0.0, 0.0, 50.0));
    match run.outcome {
        Outcome::Diverged { reason } => assert!(reason.contains("left its limits"), "{reason}"),
        other => panic!("expected a fault, got {other:?}"),
    }
    assert!(run.settle_time.is_none());
}

#[test]
fn gravity_in_the_robot_frame_is_the_supine_patients_gravity_turned_by_the_inverse_registration() {
    // The default scenario: mri_from_robot = Rz(90) Ry(15), g_mri = (0, -9.81, 0).
    // g_robot = R^T g_mri = Ry(-15) Rz(-90) g_mri; Rz(-90) (x, y, z) = (y, -x, z)
    // gives (-9.81, 0, 0); Ry(-15) (x, 0, z) = (x cos 15 - z sin 15, 0, x sin 15 + z cos 15)
    // gives (-9.476, 0, -2.539). R instead of R^T would give (9.81, 0, 0).
    let g = scenario().gravity_robot();
    let (c, s) = (15f64.to_radians().cos(), 15f64.to_radians().sin());
    for (axis, got, want) in [
        ("x", g.x, -9.81 * c),
        ("y", g.y, 0.0),
        ("z", g.z, -9.81 * s),
    ] {
        assert_close(&format!("g_robot {axis} m/s^2"), got, want, 1e-12);
    }
    assert_close("g_robot x to 3 places", g.x, -9.476, 5e-4);
    assert_close("g_robot z to 3 places", g.z, -2.539, 5e-4);
}

#[test]
fn without_integral_action_the_motor_sags_by_gravity_over_stiffness() {
    // Rapier's acceleration-based motor is a spring of stiffness k per unit
    // mass: a steady load g along the joint leaves an error g / k. Along the
    // needle, gravity is g . n with n = (sin 45, 0, cos 45); with k = 1e6 1/s^2:
    // By hand (see `gravity_in_the_robot_frame_...` below): g_robot =
    // (-9.81 cos 15, 0, -9.81 sin 15), so g . n = -9.81 (cos 15 + sin 15) / sqrt 2
    // = -8.496 m/s^2 and the sag is -8.50 um.
    let expected_sag = -9.81
        * (15f64.to_radians().cos() + 15f64.to_radians().sin())
        * std::f64::consts::FRAC_1_SQRT_2
        / 1e6;
    assert_close("hand sag um", expected_sag * 1e6, -8.496, 1e-3);
    let control = ControlConfig {
        integral_gain: 0.0,
        settle_timeout: 0.5,
        ..ControlConfig::default()
    };
    let run = execute_fresh(control, &JointValues::from_user(0.0, 0.0, 60.0));
    assert!(
        matches!(run.outcome, Outcome::NotSettled { .. }),
        "{:?}",
        run.outcome
    );
    let sag = run.achieved.insertion - 0.060;
    assert_close(
        "insertion sag um",
        sag * 1e6,
        expected_sag * 1e6,
        0.05 * expected_sag.abs() * 1e6,
    );
}

#[test]
fn the_trapezoid_respects_speed_and_acceleration_and_arrives() {
    let (v, a) = (0.02, 0.2);
    let t = Trapezoid::new(0.01, 0.09, v, a);
    // 80 mm at 20 mm/s with 0.1 s ramps: 4 s cruising-equivalent plus one ramp time.
    assert_close("duration s", t.duration(), 0.08 / v + v / a, 1e-12);
    let dt = 1e-4;
    let mut prev = t.sample(0.0);
    let mut integral = 0.01;
    let mut k = 1;
    while (k as f64) * dt <= t.duration() + dt {
        let s = t.sample(k as f64 * dt);
        assert!(s.1.abs() <= v + 1e-12, "speed {} at step {k}", s.1);
        assert!(
            ((s.1 - prev.1) / dt).abs() <= a * (1.0 + 1e-9),
            "acceleration at step {k}"
        );
        integral += 0.5 * (s.1 + prev.1) * dt;
        prev = s;
        k += 1;
    }
    assert_eq!(t.sample(t.duration() + 1.0), (0.09, 0.0));
    assert_close(
        "integral of velocity = distance mm",
        integral * 1e3,
        90.0,
        1e-6,
    );
    // Too short for full speed: triangular, peak sqrt(d a).
    let short = Trapezoid::new(0.0, 0.001, v, a);
    assert_close(
        "triangular peak",
        short.sample(short.duration() / 2.0).1,
        (0.001 * a).sqrt(),
        1e-9,
    );
}

#[test]
fn targets_the_planner_rejects_cost_no_motion() {
    // The planner's checks decide: the course notes' case 4 breaks the translation
    // limit, a tip at 10 mm along the needle is still inside the end
    // effector; only the gland centre runs.
    let m = model();
    let s = scenario();
    let scene = common::default_scene();
    let k = Kinematics::new(&m);
    let targets = [
        Point3::new(0.030, -0.020, -0.050),
        Point3::new(0.0070711, 0.0, 0.0070711),
        s.gland().centre,
    ];
    let plan: Vec<Planned> = targets
        .iter()
        .map(|p| {
            let a = scene.assess(&scene.rest(), &k.ik(p));
            Planned {
                target: Some(*p),
                solution: a.solution,
                execute: a.ok(),
                bend: None,
                prior_motion: None,
            }
        })
        .collect();
    assert_eq!(
        plan.iter().map(|p| p.execute).collect::<Vec<_>>(),
        [false, false, true]
    );
    let (runs, t) = run_default(&plan);
    assert!(runs[0].is_none() && runs[1].is_none());
    let centre = runs[2].as_ref().expect("the centre runs");
    assert_eq!(centre.outcome, Outcome::Settled);
    // The rejected targets before it took no time: the centre starts at 0.
    assert_eq!(centre.time_span.0, 0.0);
    assert!(t >= centre.time_span.1, "{t} s simulated");
    // Only the rejected targets: no motion at all.
    let (runs, t) = run_default(&plan[..2]);
    assert!(runs.iter().all(Option::is_none));
    assert_eq!(t, 0.0);
}

/// Executes tip target `p` (robot frame, mm from the gland centre) in a fresh
/// world with the scenario's gland and Rapier length unit `length_unit`.
fn execute_with_gland(offset_mm: [f64; 3], length_unit: f64) -> needle_twin::sim::TargetRun {
    let m = model();
    let s = scenario();
    let config = SimConfig::with_gravity(s.gravity_robot())
        .with_gland(s.gland())
        .with_length_unit(length_unit);
    let mut world = SimWorld::new(&m, config).unwrap();
    let p = s.gland().centre + nalgebra::Vector3::from(offset_mm) / 1e3;
    let q = Kinematics::new(&m).ik_joints(&p);
    Controller::new(&m, ControlConfig::default()).execute(&mut world, &q, &mut |_, _, _| {})
}

#[test]
fn the_needle_entering_and_leaving_the_gland_is_reported_as_timed_events() {
    let m = model();
    let run = execute_with_gland([0.0; 3], 0.01);
    assert_eq!(run.outcome, Outcome::Settled);
    let kinds: Vec<(EventKind, Phase)> = run.events.iter().map(|e| (e.kind, e.phase)).collect();
    assert_eq!(
        kinds,
        [
            (EventKind::NeedleEntersGland, Phase::Insert),
            (EventKind::NeedleLeavesGland, Phase::Withdraw)
        ]
    );
    let (enter, leave) = (run.events[0], run.events[1]);
    assert!(enter.time < run.time_span.1 && leave.time > run.time_span.1);
    // The needle runs through the gland centre, so its axis meets the sphere
    // 30 mm before the target. Rapier finds contacts from the poses a step
    // starts with, and the event carries the tip of that start, so it lies
    // within one step of needle travel (20 mm/s for the step's 2 ms) of that
    // point, on either side (a tip read at the step's end came up to two
    // steps past it).
    let centre = scenario().gland().centre;
    let dir = (centre - Point3::new(0.0, 0.0, run.commanded.translation + m.pivot_z)).normalize();
    let entry = centre - dir * 0.030;
    let dt = SimConfig::with_gravity(scenario().gravity_robot()).dt();
    let one_step = m.insertion.limits.velocity * dt;
    for (what, e) in [("entry", enter), ("exit", leave)] {
        let along = (e.tip - entry).dot(&dir);
        let across = ((e.tip - entry) - dir * along).norm();
        assert!(
            along.abs() <= one_step + 1e-6 && across < 1e-5,
            "{what}: tip {:.4} mm along and {:.4} mm across the needle from the entry point",
            along * 1e3,
            across * 1e3
        );
    }
}

#[test]
fn with_rapiers_default_length_unit_the_5_mm_rectal_wall_gap_would_count_as_a_contact() {
    // Target 10 mm nearer the axis and 20 mm up from the gland centre: IK
    // translation 44.142 mm, where the end effector spans the centre height
    // and stands exactly the 5 mm gap off the gland (tests/it/collision.rs).
    // Rapier keeps contacts within 0.02 length units: 0.2 mm at this robot's
    // 0.01 m, but 20 mm at Rapier's default of 1 m, where the gap itself
    // becomes a contact that pushes the guide off its setpoint.
    let offset = [-10.0, 0.0, 20.0];
    let touching = |run: &needle_twin::sim::TargetRun| {
        run.events
            .iter()
            .any(|e| e.kind == EventKind::EndEffectorTouchesGland)
    };
    let right = execute_with_gland(offset, 0.01);
    assert!(!touching(&right), "{:?}", right.events);
    assert_eq!(right.outcome, Outcome::Settled);
    let metre = execute_with_gland(offset, 1.0);
    assert!(touching(&metre), "{:?}", metre.events);
    // The contact pushes the guide off its setpoint further than the
    // integral correction (0.1 mm) takes back: the tip lands off the FK.
    assert!(right.tip_deviation() < 1e-7, "{}", right.tip_deviation());
    assert!(
        metre.tip_deviation() > 1e-5,
        "{:?} {}",
        metre.outcome,
        metre.tip_deviation()
    );
}

/// The insertion speed setting: the Insert phase is a trapezoid of top
/// speed v and acceleration v / accel_time over the insertion's length d,
/// so it lasts d / v + accel_time (d >= v accel_time here), whole steps of
/// the physics: at 5 mm/s and at the URDF's speed, to within one 2 ms step.
#[test]
fn the_insertion_runs_at_the_speed_asked_for() {
    let m = model();
    let s = scenario();
    let q = Kinematics::new(&m).ik_joints(&s.gland().centre);
    let d = q.insertion - m.insertion.limits.lower;
    for v in [Some(0.005), None] {
        let control = ControlConfig {
            insertion_speed: v,
            ..ControlConfig::default()
        };
        let mut world = SimWorld::new(&m, SimConfig::with_gravity(s.gravity_robot())).unwrap();
        let mut span: Option<(f64, f64)> = None;
        Controller::new(&m, control).execute(&mut world, &q, &mut |w, phase, _| {
            if phase == Phase::Insert {
                let t = w.time();
                span = Some(span.map_or((t, t), |(a, _)| (a, t)));
            }
        });
        let (a, b) = span.unwrap();
        let speed = v.unwrap_or(m.insertion.limits.velocity);
        let expect = d / speed + control.accel_time;
        // The first step observed ends one step into the phase.
        assert_close("insert phase, s", b - a + 2e-3, expect, 2e-3);
    }
}
