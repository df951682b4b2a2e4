//! Recordings that read at a glance (issue 18): the layout shipped with
//! each, the URDF's colours, targets coloured by outcome, the belief beside
//! the truth, a trail that grows with time, links fixed to their parent
//! logged once, events in time order.

use crate::common;

use needle_twin::kinematics::JointValues;
use needle_twin::record::{self, EVENTS, TIP, layout::TRAIL_S, read, target_path};
use needle_twin::sim::{Phase, Sampler, SimWorld};

fn simulate_recording(dir: &std::path::Path, name: &str) -> record::Recording {
    let rrd = dir.join(name);
    common::run_ok(&[
        "--scenario",
        "assets/rigid.toml",
        "simulate",
        "--target",
        "50,0,64.142",
        "--target",
        "30,-20,-50",
        "--target",
        "40,-10,70",
        "--record",
        rrd.to_str().unwrap(),
    ]);
    read(&rrd).unwrap()
}

/// The main job with `args`, writing into `dir`: its JSON summary and its recording.
fn run_recording(dir: &std::path::Path, args: &[&str]) -> (serde_json::Value, record::Recording) {
    let mut all = args.to_vec();
    all.extend(["--out", dir.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&common::run_ok(&all).stdout).unwrap();
    let rec = read(std::path::Path::new(v["recording"].as_str().unwrap())).unwrap();
    (v, rec)
}

/// `rgba` from the URDF's 0..1 floats, as Rerun stores colours.
fn rgba(r: f64, g: f64, b: f64) -> [u8; 4] {
    [r, g, b, 1.0].map(|x| (x * 255.0).round() as u8)
}

#[test]
fn a_recording_carries_its_layout_colours_and_a_growing_trail() {
    let dir = tempfile::tempdir().unwrap();
    let rec = simulate_recording(dir.path(), "a.rrd");

    // The layout: a viewport, its containers and five views (scene, joints,
    // errors, tissue, events), the 3D one with a visible time range; none of
    // it mixed into the content.
    let bp = rec.blueprint_entities();
    assert!(bp.contains(&"viewport".to_string()), "{bp:?}");
    let views = bp
        .iter()
        .filter(|e| e.starts_with("view/") && e.matches('/').count() == 1)
        .count();
    assert_eq!(views, 5, "{bp:?}");
    assert_eq!(
        bp.iter()
            .filter(|e| e.ends_with("/VisibleTimeRanges"))
            .count(),
        1
    );
    assert!(rec.entities().keys().all(|e| !e.starts_with("view/")));
    // The same run lays out the same (ids derived from the recording's).
    let again = simulate_recording(dir.path(), "b.rrd");
    assert_eq!(again.blueprint_entities(), bp);

    // The URDF's named materials (needle_guide.urdf defines them once at the
    // top and the visuals name them): the end effector probe_white
    // (0.9, 0.9, 0.85), the markers marker_yellow (1.0, 0.85, 0.1).
    let entity = |suffix: &str| {
        rec.entities()
            .into_keys()
            .find(|e| e.ends_with(suffix))
            .unwrap_or_else(|| panic!("no {suffix}"))
    };
    assert_eq!(
        rec.colours(&entity("/end_effector/visual_0")),
        [rgba(0.9, 0.9, 0.85)]
    );
    assert_eq!(
        rec.colours(&entity("/marker_1/visual_0")),
        [rgba(1.0, 0.85, 0.1)]
    );

    // Targets by outcome: the gland centre and (40, -10, 70) settle (green),
    // the course notes' case 4 is refused before any motion (grey).
    let settled = record::outcome_colour(Some("settled"));
    let rejected = record::outcome_colour(Some("rejected"));
    assert_ne!(settled, rejected);
    assert_eq!(rec.colours(&target_path(0))[0], settled);
    assert_eq!(rec.colours(&target_path(1))[0], rejected);
    assert_eq!(rec.colours(&target_path(2))[0], settled);

    // The trail: the tip's samples within TRAIL_S before the cursor, as the
    // 3D view shows them. Its length grows while the needle goes in.
    let tips: Vec<(f64, [f32; 3])> = rec
        .points(TIP)
        .into_iter()
        .filter_map(|(t, p)| Some((t?, *p.first()?)))
        .collect();
    let length_at = |cursor: f64| -> f64 {
        let shown: Vec<[f32; 3]> = tips
            .iter()
            .filter(|(t, _)| *t <= cursor && *t >= cursor - TRAIL_S)
            .map(|(_, p)| *p)
            .collect();
        shown
            .windows(2)
            .map(|w| {
                let d: Vec<f64> = (0..3).map(|k| f64::from(w[1][k] - w[0][k])).collect();
                (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
            })
            .sum()
    };
    let lengths: Vec<f64> = [1.0, 2.0, 4.0, 6.0].iter().map(|t| length_at(*t)).collect();
    assert!(
        lengths.windows(2).all(|w| w[1] > w[0]),
        "trail lengths {lengths:?} mm"
    );
    // The first target's insertion alone is 50 / sin 45 = 70.7 mm of travel.
    assert!(lengths[3] > 70.0, "{lengths:?}");

    // Every chunk in time order, the events included.
    assert!(!rec.text_log(EVENTS).is_empty());
    assert_eq!(rec.unsorted("sim_time"), Vec::<String>::new());
}

#[test]
fn links_fixed_to_their_parent_are_logged_once_where_the_physics_holds_them() {
    let dir = tempfile::tempdir().unwrap();
    let rec = simulate_recording(dir.path(), "c.rrd");
    let rows = rec.entities();
    // The root, the needle tip and the four markers: one static transform;
    // the carriage, end effector and needle: one per logged step.
    for link in [
        "base_link",
        "needle_tip",
        "marker_1",
        "marker_2",
        "marker_3",
        "marker_4",
    ] {
        let (name, r) = rows
            .iter()
            .find(|(e, _)| e.ends_with(&format!("/{link}")))
            .unwrap();
        assert_eq!((r.static_rows, r.temporal_rows), (1, 0), "{name}");
    }
    for link in ["carriage", "end_effector", "needle"] {
        let (name, r) = rows
            .iter()
            .find(|(e, _)| e.ends_with(&format!("/{link}")))
            .unwrap();
        assert!(r.temporal_rows > 100, "{name}: {r:?}");
    }
    // What is logged once is what the physics holds: each fixed link's pose
    // relative to its parent in a world moved to some joint values, against
    // the URDF's, to 1 um and 1e-6 rad.
    let model = common::model();
    let scenario =
        needle_twin::scenario::Scenario::from_file(common::root().join("assets/rigid.toml"))
            .unwrap();
    let mut world = SimWorld::new(&model, scenario.sim_config()).unwrap();
    let q = JointValues::from_user(20.0, 15.0, 40.0);
    world.set_targets(&q, &JointValues::from_user(0.0, 0.0, 0.0));
    for _ in 0..3000 {
        world.step();
    }
    let sample = Sampler::new(&model, 1).sample(&world, Phase::Settle, &q);
    for (k, (pose, moving)) in record::link_poses(&model, &q).iter().enumerate() {
        let (t, r) = sample.links[k];
        let name = &model.urdf.links[k].name;
        let dt = (0..3)
            .map(|i| (f64::from(t[i]) - pose.translation.vector[i] * 1e3).abs())
            .fold(0.0, f64::max);
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            f64::from(r[3]),
            f64::from(r[0]),
            f64::from(r[1]),
            f64::from(r[2]),
        ));
        let dr = q.angle_to(&pose.rotation);
        // Moving links settle on their setpoints within the motors' error.
        let (tol_mm, tol_rad) = if *moving { (0.05, 1e-3) } else { (1e-3, 1e-6) };
        assert!(dt < tol_mm && dr < tol_rad, "{name}: {dt} mm, {dr} rad");
    }
}

#[test]
fn a_campaign_recording_shows_the_belief_beside_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    // The clinical tissue: punctures and the needle leaving the tissue come
    // after the measurement that ends each target's run.
    let (_, rec) = run_recording(dir.path(), &["run", "--targets", "2"]);
    // The believed gland sits the registration's error away from the true
    // one: within a few mm, not on it (the default registration is 0.5 mm
    // and 0.7 deg off).
    let believed = rec.colours(record::BELIEVED_GLAND);
    assert_eq!(believed.len(), 1);
    let aimed = rec.points(record::BELIEVED_TARGETS);
    let truth = rec.points(&target_path(4));
    let (a, t) = (aimed[0].1[4], truth[0].1[0]);
    let d = ((0..3).map(|k| f64::from(a[k] - t[k]).powi(2)).sum::<f64>()).sqrt();
    assert!(
        d > 0.1 && d < 3.0,
        "believed gland centre target {d} mm from the truth"
    );
    // Every chunk in time order (the events were not: the physics reports
    // some after the measurement that ends a target's run).
    assert_eq!(rec.unsorted("sim_time"), Vec::<String>::new());
}

#[test]
fn the_needle_bent_at_its_pivot_is_drawn_as_it_is() {
    // The rigid world bends the needle 0.25 deg at its pivot: the drawn
    // needle runs from the pivot to where the tip landed, and is as long as
    // the straight one (a rotation about the pivot keeps its length).
    let dir = tempfile::tempdir().unwrap();
    let (v, rec) = run_recording(
        dir.path(),
        &["--scenario", "assets/rigid.toml", "run", "--targets", "0"],
    );
    // t5 is the gland centre, the only target inserted.
    let path = target_path(4);
    let strips = rec.strips(&format!("{path}/needle"));
    let needle = &strips.last().unwrap().1[0];
    let landed = rec.points(&format!("{path}/landed"))[0].1[0];
    let end = needle[needle.len() - 1];
    let d = |a: [f32; 3], b: [f32; 3]| {
        ((0..3).map(|k| f64::from(a[k] - b[k]).powi(2)).sum::<f64>()).sqrt()
    };
    assert!(d(end, landed) < 1e-4, "{end:?} vs {landed:?}");
    // Pivot at (0, 0, t + pivot_z) and the tip at the insertion d along the
    // needle: d is the setpoint the CSV gives (the believed target's IK; the
    // drive settles within 0.1 mm of it), plus the tip's offset past the pivot.
    let model = common::model();
    let mut csv = crate::common::csv_reader(v["results_csv"].as_str().unwrap());
    let row: std::collections::HashMap<String, String> = csv.deserialize().nth(4).unwrap().unwrap();
    let setpoint: f64 = row["insertion_mm"].parse().unwrap();
    let length = d(needle[0], end);
    let straight = setpoint + model.tip_offset * 1e3;
    assert!(
        (length - straight).abs() < 0.1,
        "{length} mm against {straight} mm"
    );
}

/// A port on this machine that nothing listens on (bound, then let go).
fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

/// `--connect` to an address where no viewer listens is refused before any
/// work, naming the flag, exit 2, nothing written; so is an address that is
/// not a viewer's proxy, and `--connect` beside `--spawn`. (The stream
/// itself is checked against the real `rerun` by tests/interop/live.sh.)
#[test]
fn a_viewer_that_is_not_there_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let rrd = dir.path().join("x.rrd");
    let rrd = rrd.to_str().unwrap();
    let url = format!("rerun+http://127.0.0.1:{}/proxy", free_port());
    let cases: [&[&str]; 4] = [
        &["run", "--targets", "2", "--out", out, "--connect", &url],
        &[
            "simulate",
            "--target",
            "50,0,64.142",
            "--record",
            rrd,
            "--connect",
            &url,
        ],
        &[
            "calibrate",
            "--trials",
            "2",
            "--record",
            rrd,
            "--connect",
            &url,
        ],
        &[
            "serve",
            "--port",
            "0",
            "--sessions",
            "1",
            "--record",
            rrd,
            "--connect",
            &url,
        ],
    ];
    for args in cases {
        common::assert_fails(args, 2, &["--connect", "no Rerun viewer listens at", &url]);
    }
    common::assert_fails(
        &[
            "run",
            "--targets",
            "2",
            "--out",
            out,
            "--connect",
            "rerun+http://127.0.0.1:9876/catalog",
        ],
        2,
        &["--connect", "/proxy"],
    );
    common::assert_fails(
        &[
            "run",
            "--targets",
            "2",
            "--out",
            out,
            "--connect",
            "--spawn",
        ],
        2,
        &["--connect", "--spawn"],
    );
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(left.is_empty(), "nothing is written: {left:?}");
}
