//! Ranges of motion (docs/model.md S3): the closed form against a brute-force sweep
//! of the gland through the IK, and the course notes' three figures judged.

use crate::common;

use common::{assert_close, model};
use nalgebra::Point3;
use needle_twin::geometry::{Gland, random_unit_vector};
use needle_twin::kinematics::Kinematics;
use needle_twin::rom::{notes_figures, range_of_motion};
use rand::SeedableRng;
use rand::rngs::StdRng;

fn default_gland() -> Gland {
    let s = needle_twin::scenario::Scenario::from_file(common::root().join("assets/scenario.toml"))
        .unwrap();
    s.gland()
}

#[test]
fn the_closed_form_ranges_are_the_extremes_of_the_ik_over_the_gland_surface() {
    let m = model();
    let k = Kinematics::new(&m);
    let gland = default_gland();
    let rom = range_of_motion(&m, &gland).unwrap();
    let mut rng = StdRng::seed_from_u64(11);
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for _ in 0..400_000 {
        // Extremes of a continuous function over a ball lie on its surface here
        // (each joint value is monotone along some direction through the ball).
        let p: Point3<f64> = gland.centre + random_unit_vector(&mut rng) * gland.radius;
        let q = k.ik_joints(&p);
        for (i, v) in [q.translation, q.rotation, q.insertion]
            .into_iter()
            .enumerate()
        {
            lo[i] = lo[i].min(v);
            hi[i] = hi[i].max(v);
        }
    }
    let closed = [rom.translation, rom.rotation, rom.insertion];
    let names = ["translation mm", "rotation mdeg", "insertion mm"];
    // 400,000 surface samples lie about 0.17 mm apart; near an extremum the
    // shortfall grows with the square of that: ~1e-3 mm for lengths, and for the
    // rotation, whose extremum sits at a tangent point, ~0.3 mdeg (tolerance 1 mdeg).
    let scale = [1e3, 1e3 * 180.0 / std::f64::consts::PI, 1e3];
    let tol = [5e-3, 1.0, 5e-3];
    for i in 0..3 {
        assert!(
            lo[i] >= closed[i].lo - 1e-12 && hi[i] <= closed[i].hi + 1e-12,
            "{}: sampled outside the closed form",
            names[i]
        );
        assert_close(
            &format!("{} lower", names[i]),
            lo[i] * scale[i],
            closed[i].lo * scale[i],
            tol[i],
        );
        assert_close(
            &format!("{} upper", names[i]),
            hi[i] * scale[i],
            closed[i].hi * scale[i],
            tol[i],
        );
    }
}

#[test]
fn the_derived_ranges_for_the_default_gland_match_the_hand_figures() {
    let m = model();
    let rom = range_of_motion(&m, &default_gland()).unwrap();
    // t = z - rho over the disk centred (50, 64.142) mm, radius 30: 14.142 -/+ 30 sqrt 2.
    assert_close(
        "translation lo mm",
        rom.translation.lo * 1e3,
        14.142 - 42.426_406_871,
        1e-9,
    );
    assert_close(
        "translation span mm",
        rom.translation.span() * 1e3,
        84.852_813_742,
        1e-9,
    );
    // 2 asin(30 / 50) = 73.7398 deg
    assert_close(
        "rotation span deg",
        rom.rotation.span().to_degrees(),
        73.739_795_292,
        1e-9,
    );
    // (50 -/+ 30) / sin 45 = 28.2843, 113.1371 mm
    assert_close(
        "insertion lo mm",
        rom.insertion.lo * 1e3,
        28.284_271_247,
        1e-9,
    );
    assert_close(
        "insertion hi mm",
        rom.insertion.hi * 1e3,
        113.137_084_990,
        1e-9,
    );
    assert_close("clearance mm", rom.clearance * 1e3, 5.0, 1e-9);
}

#[test]
fn the_notes_figures_are_recomputed_and_only_the_depth_holds() {
    let m = model();
    let gland = default_gland();
    let notes = notes_figures(&m, gland.radius, 5e-3);
    let rom = range_of_motion(&m, &gland).unwrap();
    assert_close(
        "notes translation mm",
        notes.translation_span * 1e3,
        60.0,
        1e-9,
    );
    assert_close(
        "notes rotation deg",
        notes.rotation_span.to_degrees(),
        61.927_513,
        1e-6,
    );
    assert_close(
        "notes depth mm",
        notes.insertion_depth * 1e3,
        113.137_085,
        1e-6,
    );
    assert!((notes.translation_span - rom.translation.span()).abs() > 1e-3);
    assert!((notes.rotation_span - rom.rotation.span()).abs() > 1e-3);
    assert!((notes.insertion_depth - rom.insertion.hi).abs() < 1e-12);
}

#[test]
fn the_shipped_urdf_limits_cover_the_derived_ranges() {
    let m = model();
    let rom = range_of_motion(&m, &default_gland()).unwrap();
    for (id, needed) in [
        (needle_twin::model::JointId::Translation, rom.translation),
        (needle_twin::model::JointId::Rotation, rom.rotation),
        (needle_twin::model::JointId::Insertion, rom.insertion),
    ] {
        let urdf = needle_twin::rom::urdf_interval(&m, id);
        assert!(
            urdf.covers(&needed, 0.0),
            "{id}: URDF {urdf:?} does not cover {needed:?}"
        );
    }
}

#[test]
fn a_gland_around_the_axis_is_an_error_not_a_nan() {
    let m = model();
    let g = Gland {
        centre: Point3::new(0.01, 0.0, 0.05),
        radius: 0.03,
    };
    let e = range_of_motion(&m, &g).unwrap_err();
    assert!(e.to_string().contains("gland"), "{e}");
}
