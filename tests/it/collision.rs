//! Collision checks (docs/model.md S2, S8): Parry's answers against geometry worked
//! by hand, and against the closed form on random configurations, so that
//! either can be trusted for the other.
//!
//! Hand geometry for the shipped guide (needle at 45 degrees from the pivot,
//! end effector of radius 15 mm from 75 mm below the pivot to 25 mm above it)
//! and the default gland (centre (50, 0, 64.142136) mm, radius 30 mm):
//! the tip on the gland centre needs rotation 0, depth 50 / sin 45 =
//! 70.710678 mm and translation 64.142136 - 50 = 14.142136 mm.

use crate::common;

use common::{assert_close, assert_point_mm, mm3, model};
use nalgebra::Point3;
use needle_twin::collision::{Constraint, Reason, Scene};
use needle_twin::geometry::{Gland, point_m};
use needle_twin::kinematics::{JointValues, Kinematics};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

const SQRT_HALF: f64 = std::f64::consts::FRAC_1_SQRT_2;
/// The default gland centre height, mm: 20 cos 45 + 50.
const CZ_MM: f64 = 20.0 * SQRT_HALF + 50.0;

fn gland_mm(centre: [f64; 3], radius_mm: f64) -> Gland {
    Gland {
        centre: point_m(centre),
        radius: radius_mm / 1e3,
    }
}

fn scene_by_hand() -> Scene {
    Scene::new(&model(), gland_mm([50.0, 0.0, CZ_MM], 30.0), 5e-3)
}

#[test]
fn a_tip_at_the_gland_centre_is_inside_and_enters_where_the_line_meets_the_sphere() {
    let scene = scene_by_hand();
    let target = point_m([50.0, 0.0, CZ_MM]);
    let a = scene.assess_target(&scene.rest(), &target);
    assert!(a.ok(), "reasons: {:?}", a.reasons().collect::<Vec<_>>());
    let q = a.solution.joints;
    assert_close("translation mm", q.translation * 1e3, CZ_MM - 50.0, 1e-9);
    assert_close("insertion mm", q.insertion * 1e3, 50.0 / SQRT_HALF, 1e-9);

    let ng = a.collisions.needle_gland;
    assert!(ng.tip_inside);
    // The centre is on the needle line, so the line enters 30 mm before it.
    let entry = [50.0 - 30.0 * SQRT_HALF, 0.0, CZ_MM - 30.0 * SQRT_HALF];
    assert_point_mm("entry point", mm3(&ng.entry.unwrap()), entry, 1e-6);
    assert!(ng.exit.is_none(), "the tip stops inside, so no exit");
    assert_close(
        "needle inside the gland mm",
        ng.length_inside * 1e3,
        30.0,
        1e-6,
    );
    // The needle axis reaches the centre: the capsule is R + r_needle deep.
    assert_close(
        "needle surface distance mm",
        ng.surface_distance * 1e3,
        -(30.0 + 0.635),
        1e-6,
    );

    let ne = a.collisions.needle_end_effector;
    assert!(!ne.tip_inside);
    assert_close(
        "wall exit depth mm",
        ne.exit_depth * 1e3,
        15.0 / SQRT_HALF,
        1e-6,
    );
    assert_close(
        "exposed needle mm",
        ne.exposed_length * 1e3,
        (50.0 - 15.0) / SQRT_HALF,
        1e-6,
    );
    // End-effector top at 14.142 + 25 = 39.142 mm, 25 mm below the centre;
    // radially 50 - 15 = 35 mm away: hypot(35, 25) - 30.
    assert_close(
        "clearance mm",
        a.collisions.clearance * 1e3,
        (35.0f64).hypot(25.0) - 30.0,
        1e-6,
    );
}

#[test]
fn a_needle_through_the_gland_enters_and_leaves_it_on_the_sphere() {
    let scene = scene_by_hand();
    // Through the centre and 10 mm beyond the far side: 100 mm of needle.
    let q = JointValues {
        translation: (CZ_MM - 50.0) / 1e3,
        rotation: 0.0,
        insertion: (50.0 / SQRT_HALF + 40.0) / 1e3,
    };
    let ng = scene.needle_vs_gland(&q);
    assert!(!ng.tip_inside);
    let exit = [50.0 + 30.0 * SQRT_HALF, 0.0, CZ_MM + 30.0 * SQRT_HALF];
    assert_point_mm("exit point", mm3(&ng.exit.unwrap()), exit, 1e-6);
    assert_close("length inside mm", ng.length_inside * 1e3, 60.0, 1e-6);
}

#[test]
fn a_target_10_mm_from_the_pivot_is_rejected_because_the_tip_is_inside_the_end_effector() {
    let scene = scene_by_hand();
    let target = point_m([10.0 * SQRT_HALF, 0.0, 10.0 * SQRT_HALF]);
    let a = scene.assess_target(&scene.rest(), &target);
    assert!(!a.ok());
    let reasons: Vec<&Reason> = a.reasons().collect();
    assert_eq!(reasons.len(), 1, "{reasons:?}");
    match *reasons[0] {
        Reason::NeedleInsideEndEffector {
            insertion,
            emerges_at,
        } => {
            assert_close("insertion mm", insertion * 1e3, 10.0, 1e-9);
            // The wall is 15 mm from the axis: 15 / sin 45 along the needle.
            assert_close("emerges at mm", emerges_at * 1e3, 15.0 / SQRT_HALF, 1e-6);
        }
        ref other => panic!("expected the needle inside the end effector, got {other}"),
    }
    assert!(a.collisions.needle_end_effector.tip_inside);
    assert_close(
        "exposed length mm",
        a.collisions.needle_end_effector.exposed_length,
        0.0,
        0.0,
    );
}

#[test]
fn an_end_effector_driven_into_the_gland_is_rejected_with_the_clearance_it_would_have() {
    let m = model();
    // A gland 40 mm from the axis: the 15 mm end effector reaches 5 mm into it
    // wherever its z span covers the centre height (translation 39.142 mm and up).
    let scene = Scene::new(&m, gland_mm([40.0, 0.0, CZ_MM], 30.0), 5e-3);
    let q = JointValues::from_user(50.0, 0.0, 60.0);
    let sol = Kinematics::new(&m).ik(&Kinematics::new(&m).fk(&q));
    let a = scene.assess(&scene.rest(), &sol);
    let clearance = a
        .reasons()
        .find_map(|r| match *r {
            Reason::Clearance { clearance, .. } => Some(clearance),
            _ => None,
        })
        .expect("a clearance reason");
    assert_close("clearance mm", clearance * 1e3, 40.0 - 15.0 - 30.0, 1e-6);
    assert_close(
        "clearance at the end mm",
        a.collisions.clearance * 1e3,
        -5.0,
        1e-6,
    );
    let text: Vec<String> = a.reasons().map(|r| r.to_string()).collect();
    assert!(
        text.iter().any(|t| t.contains("within -5.000 mm")),
        "{text:?}"
    );
}

#[test]
fn the_clearance_is_checked_along_the_motion_not_only_at_its_end() {
    let m = model();
    let scene = Scene::new(&m, gland_mm([40.0, 0.0, CZ_MM], 30.0), 5e-3);
    let kin = Kinematics::new(&m);
    // Coming down from translation 50 mm to 0: at the end the end effector's
    // top (25 mm) is 39.142 mm below the centre, hypot(25, 39.142) - 30 =
    // 16.444 mm away; on the way it passes through the gland.
    let from = JointValues::from_user(50.0, 0.0, 0.0);
    let to = kin.ik(&kin.fk(&JointValues::from_user(0.0, 0.0, 60.0)));
    let a = scene.assess(&from, &to);
    assert_close(
        "final clearance mm",
        a.collisions.clearance * 1e3,
        25.0f64.hypot(CZ_MM - 25.0) - 30.0,
        1e-6,
    );
    assert_close("least clearance mm", a.swept.min * 1e3, -5.0, 1e-6);
    assert_close("where mm", a.swept.at_translation * 1e3, CZ_MM - 25.0, 1e-9);
    assert!(a.constraints().contains(Constraint::Clearance));
    // The same target from the rest position never passes the gland.
    assert!(scene.assess(&scene.rest(), &to).ok());
}

#[test]
fn the_default_gland_sits_exactly_on_the_rectal_wall_gap_and_passes() {
    let scene = scene_by_hand();
    // Translation 50 mm: the end effector spans the centre height, so the
    // clearance is 50 - 15 - 30 = 5 mm, the gap itself.
    let q = JointValues::from_user(50.0, 0.0, 60.0);
    assert_close(
        "clearance mm",
        scene.clearance(q.translation) * 1e3,
        5.0,
        1e-9,
    );
    let sol = scene.kinematics().ik(&scene.kinematics().fk(&q));
    assert!(scene.assess(&scene.rest(), &sol).ok());
    // A 5.001 mm gap is one micrometre too much.
    let strict = Scene::new(&model(), *scene.gland(), 5.001e-3);
    assert!(
        strict
            .assess(&scene.rest(), &sol)
            .constraints()
            .contains(Constraint::Clearance)
    );
}

fn random_configuration(rng: &mut StdRng) -> JointValues {
    JointValues::from_user(
        rng.random_range(-35.0..65.0),
        rng.random_range(-40.0..40.0),
        rng.random_range(0.0..120.0),
    )
}

#[test]
fn parry_and_the_closed_form_agree_on_10000_random_configurations() {
    let scene = scene_by_hand();
    let mut rng = StdRng::seed_from_u64(4);
    let tol = 1e-9; // metres: 1e-6 mm
    let (mut entries, mut exits, mut inside) = (0, 0, 0);
    for i in 0..10_000 {
        let q = random_configuration(&mut rng);
        let p = scene.check(&q);
        let e = scene.check_exact(&q);
        let what = |s: &str| format!("configuration {i} {q:?}: {s}");
        let (pg, eg) = (p.needle_gland, e.needle_gland);
        // Boundary cases (a tip within 1 nm of the surface) may fall either way.
        let on_surface =
            ((e.needle.tip() - scene.gland().centre).norm() - scene.gland().radius).abs() < tol;
        if !on_surface {
            assert_eq!(
                pg.tip_inside,
                eg.tip_inside,
                "{}",
                what("tip inside the gland")
            );
            assert_eq!(pg.entry.is_some(), eg.entry.is_some(), "{}", what("entry"));
            assert_eq!(pg.exit.is_some(), eg.exit.is_some(), "{}", what("exit"));
        }
        if let (Some(a), Some(b)) = (pg.entry, eg.entry) {
            assert!((a - b).norm() < tol, "{}: {a} vs {b}", what("entry point"));
            entries += 1;
        }
        if let (Some(a), Some(b)) = (pg.exit, eg.exit) {
            assert!((a - b).norm() < tol, "{}: {a} vs {b}", what("exit point"));
            exits += 1;
        }
        inside += usize::from(eg.tip_inside);
        assert_close(
            &what("length inside"),
            pg.length_inside,
            eg.length_inside,
            tol,
        );
        assert_close(
            &what("needle-gland surface distance"),
            pg.surface_distance,
            eg.surface_distance,
            tol,
        );
        let (pe, ee) = (p.needle_end_effector, e.needle_end_effector);
        assert_close(&what("wall exit depth"), pe.exit_depth, ee.exit_depth, tol);
        assert_close(
            &what("exposed length"),
            pe.exposed_length,
            ee.exposed_length,
            tol,
        );
        if (ee.exposed_length).abs() > tol {
            assert_eq!(
                pe.tip_inside,
                ee.tip_inside,
                "{}",
                what("tip inside the end effector")
            );
        }
        assert_close(&what("clearance"), p.clearance, e.clearance, tol);
    }
    // The sample exercises every branch.
    assert!(
        entries > 3000 && exits > 300 && inside > 300,
        "{entries} {exits} {inside}"
    );
}

#[test]
fn the_fast_classification_agrees_with_the_parry_assessment() {
    let m = model();
    let mut rng = StdRng::seed_from_u64(5);
    // A gland close enough to the axis that the clearance constraint bites.
    for scene in [
        scene_by_hand(),
        Scene::new(&m, gland_mm([44.0, 3.0, 60.0], 30.0), 5e-3),
    ] {
        let mut seen = std::collections::HashSet::new();
        for _ in 0..10_000 {
            let from = rng.random_range(-0.035..0.065);
            let p: Point3<f64> = Point3::new(
                rng.random_range(-0.02..0.12),
                rng.random_range(-0.08..0.08),
                rng.random_range(-0.05..0.15),
            );
            let fast = scene.classify(from, &p);
            let a = scene.assess_target(&JointValues::from_user(from * 1e3, 0.0, 0.0), &p);
            assert_eq!(
                fast,
                a.constraints(),
                "target {p:?} from translation {from}"
            );
            seen.extend(fast.iter());
        }
        assert!(seen.len() >= 4, "constraints exercised: {seen:?}");
    }
}
