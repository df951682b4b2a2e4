//! Reach analysis (docs/model.md S8): Monte Carlo coverage of the gland, checked
//! against the closed-form ranges of `rom`, the course notes' ranges, a quadrature of
//! the volume one constraint removes, and Wilson's interval as published.
use crate::common::scenario;

use crate::common;

use common::{assert_close, model};
use needle_twin::collision::{Constraint, Scene};
use needle_twin::geometry::{Gland, Sampling, point_m};
use needle_twin::model::JointId;
use needle_twin::reach::{Fraction, Ranges, ReachConfig, analyse, place_spans};
use needle_twin::rom::{notes_figures, range_of_motion, urdf_interval};

fn derived() -> Ranges {
    let rom = range_of_motion(&model(), &scenario().gland()).unwrap();
    Ranges {
        translation: rom.translation,
        rotation: rom.rotation,
        insertion: rom.insertion,
    }
}

fn config(samples: usize) -> ReachConfig {
    ReachConfig {
        samples,
        seed: 20231118,
        sampling: Sampling::Volume,
    }
}

fn index(c: Constraint) -> usize {
    Constraint::ALL.iter().position(|x| *x == c).unwrap()
}

#[test]
fn with_the_derived_ranges_every_sample_is_reachable_and_needs_no_more() {
    let t = analyse(&common::default_scene(), &derived(), &config(300_000));
    assert_eq!(t.reachable, t.samples);
    assert_eq!(t.worst(), None);
    let d = derived();
    for id in JointId::ALL {
        let (need, closed) = (t.needed.get(id), d.get(id));
        assert!(
            closed.covers(&need, 1e-12),
            "{id}: sampled {need:?} outside closed form {closed:?}"
        );
        // The extremes sit on the surface; 300k volume samples come within a
        // fraction of a millimetre (or degree) of them.
        let gap = id
            .to_user(need.lo - closed.lo)
            .max(id.to_user(closed.hi - need.hi));
        assert!(
            gap < 0.5,
            "{id}: sampled extent {gap} short of the closed form"
        );
    }
}

#[test]
fn the_urdf_limits_reach_the_whole_default_gland() {
    let m = model();
    let urdf = Ranges {
        translation: urdf_interval(&m, JointId::Translation),
        rotation: urdf_interval(&m, JointId::Rotation),
        insertion: urdf_interval(&m, JointId::Insertion),
    };
    let t = analyse(&common::default_scene(), &urdf, &config(100_000));
    assert_eq!(t.reachable, t.samples);
}

#[test]
fn the_notes_ranges_miss_part_of_the_gland_and_translation_loses_the_most() {
    let s = scenario();
    let m = model();
    let notes = notes_figures(&m, s.gland().radius, s.rectal_wall_gap());
    let spans = [
        notes.translation_span,
        notes.rotation_span,
        notes.insertion_depth,
    ];
    let (ranges, t) = place_spans(
        &common::default_scene(),
        spans,
        &derived(),
        &config(200_000),
    );
    for (id, span) in JointId::ALL.into_iter().zip(spans) {
        assert_close(&format!("{id} span"), ranges.get(id).span(), span, 1e-12);
    }
    let f = t.fraction();
    assert!(f.ci95_hi < 1.0, "coverage {f:?}");
    assert!(f.value > 0.5, "the placement is a sensible one: {f:?}");
    assert_eq!(t.worst(), Some(Constraint::Translation));
    assert!(t.stopped_by[index(Constraint::Rotation)] > 0);
    // The course notes' depth is the deepest point itself: insertion stops nothing.
    assert_eq!(t.stopped_by[index(Constraint::Insertion)], 0);
    // No placement of a 60 mm window can beat the best one: sliding it 1 mm
    // either way covers fewer samples.
    for shift in [-1e-3, 1e-3] {
        let mut moved = ranges;
        moved.translation.lo += shift;
        moved.translation.hi += shift;
        let other = analyse(&common::default_scene(), &moved, &config(200_000));
        assert!(
            other.reachable <= t.reachable,
            "shift {shift}: {} > {}",
            other.reachable,
            t.reachable
        );
    }
}

/// Area of the intersection of two disks of radii `a` and `b` whose centres are `d` apart.
fn disk_overlap(a: f64, b: f64, d: f64) -> f64 {
    if d >= a + b {
        return 0.0;
    }
    if d <= (a - b).abs() {
        return std::f64::consts::PI * a.min(b).powi(2);
    }
    let alpha = ((d * d + a * a - b * b) / (2.0 * d * a)).acos();
    let beta = ((d * d + b * b - a * a) / (2.0 * d * b)).acos();
    a * a * (alpha - alpha.sin() * alpha.cos()) + b * b * (beta - beta.sin() * beta.cos())
}

#[test]
fn the_volume_lost_to_the_end_effector_matches_a_quadrature_of_the_gland_inside_it() {
    // A gland 40 mm from the axis reaches 15 mm inside the end effector's
    // radius: a tip there is still inside it (its height is always within
    // the end effector's span at the translation the IK picks).
    let m = model();
    let gland = Gland {
        centre: point_m([40.0, 0.0, 64.142]),
        radius: 0.030,
    };
    let scene = Scene::new(&m, gland, 5e-3);
    let n = 400_000;
    let t = analyse(&scene, &derived(), &config(n));
    let mc = t.stopped_by[index(Constraint::NeedleInsideEndEffector)] as f64 / n as f64;
    // Independently: slice the ball along z; each slice is a disk of radius
    // sqrt(R^2 - h^2) centred 40 mm from the axis, overlapping the 15 mm disk.
    let (r, d, r_ee) = (30.0f64, 40.0, 15.0);
    let k = 20_000;
    let mut vol = 0.0;
    for i in 0..k {
        let h = -r + (i as f64 + 0.5) * 2.0 * r / k as f64;
        vol += disk_overlap((r * r - h * h).sqrt(), r_ee, d) * 2.0 * r / k as f64;
    }
    let exact = vol / (4.0 / 3.0 * std::f64::consts::PI * r.powi(3));
    let sigma = (exact * (1.0 - exact) / n as f64).sqrt();
    assert!(exact > 0.001, "the case exercises the constraint: {exact}");
    assert!(
        (mc - exact).abs() < 4.0 * sigma,
        "Monte Carlo {mc} vs quadrature {exact} (4 sigma = {})",
        4.0 * sigma
    );
    // That gland also breaks the 5 mm clearance for every target whose motion
    // passes translation 39.142 mm.
    assert!(t.stopped_by[index(Constraint::Clearance)] > 0);
}

#[test]
fn wilsons_interval_matches_the_published_values() {
    // Newcombe (1998), Statistics in Medicine 17, table I: 81/263 gives
    // 0.2553 to 0.3662; 15/148 gives 0.0624 to 0.1605; 0/20 gives 0 to 0.1611.
    for (k, n, lo, hi) in [
        (81, 263, 0.2553, 0.3662),
        (15, 148, 0.0624, 0.1605),
        (0, 20, 0.0, 0.1611),
    ] {
        let f = Fraction::wilson(k, n);
        assert_close(&format!("{k}/{n} lower"), f.ci95_lo, lo, 5e-5);
        assert_close(&format!("{k}/{n} upper"), f.ci95_hi, hi, 5e-5);
    }
}

#[test]
fn the_tally_does_not_depend_on_the_thread_count() {
    let scene = common::default_scene();
    let (ranges, _) = place_spans(&scene, [0.06, 1.08, 0.113], &derived(), &config(1000));
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| analyse(&scene, &ranges, &config(100_000)))
    };
    let one = run(1);
    assert!(one.reachable < one.samples, "the ranges stop some samples");
    assert_eq!(one, run(2));
    assert_eq!(one, run(5));
}

/// The fraction of the gland's volume whose IK lies inside `ranges` (joint
/// limits only), by a quadrature independent of the sampler: on an (x, y)
/// grid of `k` x `k` columns through the ball, rotation atan2(y, x) and depth
/// rho / sin(a) are fixed per column, and translation z - rho cot(a) in
/// `[lo, hi]` keeps the column's z in `[lo + rho cot a, hi + rho cot a]`, whose
/// overlap with the ball's chord is exact.
fn limits_quadrature(gland: &Gland, ranges: &Ranges, pivot_z: f64, alpha: f64, k: usize) -> f64 {
    let (c, r) = (gland.centre, gland.radius);
    let h = 2.0 * r / k as f64;
    let mut vol = 0.0;
    for i in 0..k {
        let x = c.x - r + (i as f64 + 0.5) * h;
        for j in 0..k {
            let y = c.y - r + (j as f64 + 0.5) * h;
            let s2 = r * r - (x - c.x).powi(2) - (y - c.y).powi(2);
            if s2 <= 0.0 {
                continue;
            }
            let rho = x.hypot(y);
            let (theta, depth) = (y.atan2(x), rho / alpha.sin());
            let inside = |iv: &needle_twin::rom::Interval, v: f64| iv.lo <= v && v <= iv.hi;
            if !inside(&ranges.rotation, theta) || !inside(&ranges.insertion, depth) {
                continue;
            }
            let shift = pivot_z + rho / alpha.tan();
            let s = s2.sqrt();
            let lo = (c.z - s).max(ranges.translation.lo + shift);
            let hi = (c.z + s).min(ranges.translation.hi + shift);
            vol += (hi - lo).max(0.0) * h * h;
        }
    }
    vol / (4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
}

#[test]
fn a_translation_limit_cut_just_inside_the_closed_form_loses_the_volume_a_quadrature_predicts() {
    // The gland needs translation up to 56.568 mm; a limit of 56.0 mm loses a
    // thin cap (about 1e-4 of the volume), and only to translation.
    let m = model();
    let mut urdf = Ranges {
        translation: urdf_interval(&m, JointId::Translation),
        rotation: urdf_interval(&m, JointId::Rotation),
        insertion: urdf_interval(&m, JointId::Insertion),
    };
    urdf.translation.hi = 0.056;
    let n = 1_000_000;
    let t = analyse(&common::default_scene(), &urdf, &config(n));
    let lost = (t.samples - t.reachable) as f64 / n as f64;
    let exact =
        1.0 - limits_quadrature(&scenario().gland(), &urdf, m.pivot_z, m.needle_angle, 3000);
    let sigma = (exact * (1.0 - exact) / n as f64).sqrt();
    assert!(
        exact > 5e-5 && exact < 5e-4,
        "the cut is a thin cap: {exact}"
    );
    assert!(
        (lost - exact).abs() < 4.0 * sigma,
        "lost {lost} vs quadrature {exact} (4 sigma = {:e})",
        4.0 * sigma
    );
    let all_lost = t.samples - t.reachable;
    assert_eq!(t.stopped_by[index(Constraint::Translation)], all_lost);
    assert_eq!(t.only[index(Constraint::Translation)], all_lost);
    assert_eq!(t.worst(), Some(Constraint::Translation));
    // The sampled extent of the needed translation still reaches past the cut.
    assert!(t.needed.translation.hi > 0.056);
}

#[test]
fn the_notes_spans_reach_86_percent_of_the_gland_as_a_quadrature_of_the_same_windows_says() {
    // The README's figure: 86.00 % (1e6 samples). The windows are placed by
    // the code; the fraction they cover is measured twice, by the sampler and
    // by the quadrature, and must be the README's.
    let s = scenario();
    let m = model();
    let notes = notes_figures(&m, s.gland().radius, s.rectal_wall_gap());
    let n = 400_000;
    let (ranges, t) = place_spans(
        &common::default_scene(),
        [
            notes.translation_span,
            notes.rotation_span,
            notes.insertion_depth,
        ],
        &derived(),
        &config(n),
    );
    let mc = t.fraction().value;
    let exact = limits_quadrature(&s.gland(), &ranges, m.pivot_z, m.needle_angle, 3000);
    let sigma = (exact * (1.0 - exact) / n as f64).sqrt();
    assert!(
        (mc - exact).abs() < 4.0 * sigma,
        "sampled {mc} vs quadrature {exact} (4 sigma = {:e})",
        4.0 * sigma
    );
    assert_close(
        "coverage against the README's 86.00 %",
        exact,
        0.8600,
        1.5e-3,
    );
}
