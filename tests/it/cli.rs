//! The command line as a user types it: negative numbers as plain arguments,
//! `--json` on every subcommand, exit 2 with the culprit named on bad input.
use crate::common::json;

use crate::common;

use common::{assert_close, root, run};
use serde_json::Value;

fn f(v: &Value) -> f64 {
    v.as_f64().expect("a number")
}

#[test]
fn ik_takes_negative_coordinates_and_names_the_joint_out_of_range() {
    let v = json(&["ik", "30", "-20", "-50", "--json"]);
    assert_eq!(v["reachable"], Value::Bool(false));
    assert_close("translation_mm", f(&v["translation_mm"]), -86.055_513, 1e-3);
    assert_close("rotation_deg", f(&v["rotation_deg"]), -33.690_068, 1e-3);
    assert_close("insertion_mm", f(&v["insertion_mm"]), 50.990_195, 1e-3);
    let reasons = v["reasons"].as_array().unwrap();
    assert_eq!(reasons.len(), 1);
    assert_eq!(reasons[0]["joint"], "translation");
    assert_eq!(reasons[0]["side"], "lower");
}

#[test]
fn ik_of_case_3_is_reachable_with_depth_45_translation_10_rotation_30() {
    let v = json(&["ik", "27.557", "15.910", "41.820", "--json"]);
    assert_eq!(v["reachable"], Value::Bool(true));
    assert_close("insertion_mm", f(&v["insertion_mm"]), 45.0, 1e-3);
    assert_close("translation_mm", f(&v["translation_mm"]), 10.0, 1e-3);
    assert_close("rotation_deg", f(&v["rotation_deg"]), 30.0, 1e-3);
}

#[test]
fn ik_in_mri_coordinates_goes_through_the_scenario_registration() {
    // The default scenario puts the robot at (2, -45, -80) mm, yaw 90 and pitch 15 deg.
    // Take the robot point of case 1, (31.820, 0, 31.820), to MRI by hand:
    // R = Rz(90) Ry(15); Ry(15) (31.82, 0, 31.82) = (31.82 cos15 + 31.82 sin15, 0, -31.82 sin15 + 31.82 cos15)
    //   = (38.971, 0, 22.500); Rz(90) (x, y, z) = (-y, x, z) = (0, 38.971, 22.500);
    // plus the translation: (2.000, -6.02886, -57.500).
    let v = json(&["ik", "2.0", "-6.02886", "-57.5", "--frame", "mri", "--json"]);
    assert_close("insertion_mm", f(&v["insertion_mm"]), 45.0, 1e-3);
    assert_close("translation_mm", f(&v["translation_mm"]), 0.0, 1e-3);
    assert_close("rotation_deg", f(&v["rotation_deg"]), 0.0, 1e-2);
}

#[test]
fn fk_reports_the_tip_every_marker_and_the_limit_check() {
    let v = json(&[
        "fk",
        "--translation-mm",
        "0",
        "--rotation-deg",
        "0",
        "--insertion-mm",
        "45",
        "--json",
    ]);
    assert_eq!(v["within_limits"], Value::Bool(true));
    let tip = v["tip_mm"].as_array().unwrap();
    assert_close("tip x", f(&tip[0]), 31.820, 1e-3);
    assert_close("tip z", f(&tip[2]), 31.820, 1e-3);
    assert_eq!(v["markers_mm"].as_array().unwrap().len(), 4);
    // marker_4 rides the needle at its tip frame: at depth 45 it is at the tip.
    assert_close("marker_4 x", f(&v["markers_mm"][3][0]), 31.820, 1e-3);

    let out = json(&[
        "fk",
        "--translation-mm",
        "-50",
        "--rotation-deg",
        "0",
        "--insertion-mm",
        "10",
        "--json",
    ]);
    assert_eq!(out["within_limits"], Value::Bool(false));
    assert_eq!(out["reasons"][0]["joint"], "translation");
}

#[test]
fn rom_prints_derived_ranges_beside_the_notes_figures() {
    let v = json(&["rom", "--json"]);
    let rows = v["joints"].as_array().unwrap();
    assert_eq!(rows[0]["joint"], "translation");
    assert_close("translation span", f(&rows[0]["needed_span"]), 84.853, 1e-3);
    assert_close("translation notes", f(&rows[0]["notes"]), 60.0, 1e-9);
    assert_eq!(rows[0]["notes_hold"], Value::Bool(false));
    assert_close("rotation span", f(&rows[1]["needed_span"]), 73.740, 1e-3);
    assert_close("rotation notes", f(&rows[1]["notes"]), 61.928, 1e-3);
    assert_eq!(rows[2]["notes_hold"], Value::Bool(true));
    assert_close("insertion deepest", f(&rows[2]["derived"]), 113.137, 1e-3);
    let text = String::from_utf8(run(&["rom"]).stdout).unwrap();
    assert!(text.contains("asin(R / D)"), "{text}");
}

#[test]
fn check_accepts_the_shipped_urdf() {
    let v = json(&["check", "urdf/needle_guide.urdf", "--json"]);
    assert_eq!(v["valid"], Value::Bool(true));
    assert_close("needle angle", f(&v["needle_angle_deg"]), 45.0, 1e-9);
}

fn broken(name: &str, text: &str) -> (i32, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, text).unwrap();
    let out = run(&["check", path.to_str().unwrap()]);
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        path.display().to_string(),
    )
}

#[test]
fn check_refuses_broken_urdfs_with_exit_2_naming_the_problem() {
    let good = common::urdf_text();
    let cases = [
        (
            "missing_joint.urdf",
            good.replace(r#"name="insertion""#, r#"name="push""#),
            "joint 'insertion' is missing",
        ),
        (
            "lower_above_upper.urdf",
            good.replace(
                r#"lower="-0.035" upper="0.065""#,
                r#"lower="0.07" upper="0.065""#,
            ),
            "lower 0.07 must be below upper 0.065",
        ),
        (
            "nan.urdf",
            good.replace(r#"effort="50""#, r#"effort="nan""#),
            "not a finite number",
        ),
        (
            "xml.urdf",
            good.replace("<robot name", "<robot <name"),
            "not a valid URDF document",
        ),
        // A velocity of 1e-30 m/s would make simulate run forever.
        (
            "slow.urdf",
            good.replace(r#"velocity="0.02""#, r#"velocity="1e-30""#),
            "velocity 1e-30 is below",
        ),
        // A missing effort reads as 0 in urdf-rs: say so, with the unit (issue 17).
        (
            "no_effort.urdf",
            good.replacen(r#"effort="50" "#, "", 1),
            "joint 'translation': <limit> effort is missing or 0: give the drive's force limit in N",
        ),
        // An end effector of radius 1e308 is not a needle guide (it printed "inf mm").
        (
            "huge.urdf",
            good.replace(r#"cylinder radius="0.015""#, r#"cylinder radius="1e308""#),
            "beyond 10 m",
        ),
    ];
    for (name, text, expected) in cases {
        let (code, stderr, path) = broken(name, &text);
        assert_eq!(code, 2, "{name}: {stderr}");
        assert!(stderr.contains(expected), "{name}: {stderr}");
        assert!(stderr.contains(&path), "{name} names the file: {stderr}");
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
    }
}

#[test]
fn non_finite_arguments_and_missing_files_exit_2_without_panicking() {
    for (args, culprit) in [
        (vec!["ik", "nan", "0", "0"], "argument X"),
        (vec!["ik", "1", "inf", "0"], "argument Y"),
        (
            vec![
                "fk",
                "--translation-mm",
                "0",
                "--rotation-deg",
                "NaN",
                "--insertion-mm",
                "1",
            ],
            "argument --rotation-deg",
        ),
        (vec!["check", "does/not/exist.urdf"], "does/not/exist.urdf"),
        (
            vec!["rom", "--scenario", "does/not/exist.toml"],
            "does/not/exist.toml",
        ),
        (vec!["ik", "1", "2"], "<Z>"),
    ] {
        common::assert_fails(&args, 2, &[culprit]);
    }
}

#[test]
fn a_scenario_with_an_unknown_field_exits_2_naming_the_field_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let text = common::scenario_text(&[("radius_mm = 30.0", "radius_mm = 30.0\nradius_cm = 3.0")]);
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, text).unwrap();
    let out = run(&["rom", "--scenario", path.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("radius_cm") && stderr.contains("line"),
        "{stderr}"
    );
}

#[test]
fn json_errors_are_one_object_on_stdout_too() {
    let out = run(&["check", "does/not/exist.urdf", "--json"]);
    assert_eq!(out.status.code(), Some(2));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["exit_code"], 2);
    assert!(v["error"].as_str().unwrap().contains("does/not/exist.urdf"));
}

#[test]
fn simulate_runs_targets_rejects_the_unreachable_and_summarises() {
    // The rigid world: no tissue bends the needle off the FK.
    let dir = tempfile::tempdir().unwrap();
    let rigid = common::rigid_scenario(dir.path());
    let v = json(&[
        "simulate",
        "--scenario",
        &rigid,
        "--target",
        "50,0,64.142",
        "--target",
        "30,-20,-50",
        "--json",
    ]);
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 2);
    assert_eq!(results[0]["outcome"]["kind"], "settled");
    // The physics lands within about 1e-5 mm of the FK; 1e-3 mm bites on a
    // needle angle loaded 0.03 deg off (0.037 mm at this 70.7 mm depth).
    assert!(f(&results[0]["tip_deviation_mm"]) <= 1e-3);
    for (k, want) in [50.0, 0.0, 64.142].into_iter().enumerate() {
        assert_close(&format!("tip {k}"), f(&results[0]["tip_mm"][k]), want, 1e-3);
    }
    // The settling time is a whole number of 1 ms steps, printed as such
    // (it read 89.00000000000041 ms: a difference of two clock readings).
    // n * 0.001 * 1e3 is not n for 643 of n < 5000 (9 gives 9.000000000000002).
    let settle = f(&results[0]["settle_time_ms"]);
    assert!(settle > 0.0 && settle.fract() == 0.0, "{settle}");
    let more = json(&["simulate", "--random", "8", "--seed", "4", "--json"]);
    for r in more["results"].as_array().unwrap() {
        let t = f(&r["settle_time_ms"]);
        assert!(t > 0.0 && t.fract() == 0.0, "{t}");
    }
    assert_eq!(results[1]["outcome"]["kind"], "rejected");
    assert_eq!(results[1]["reasons"][0]["joint"], "translation");
    assert_eq!(v["summary"]["settled"], 1);
    assert_eq!(v["summary"]["rejected"], 1);
    assert!(f(&v["summary"]["tip_deviation_mm"]["max"]) <= 1e-3);
}

#[test]
fn simulate_refuses_a_malformed_target_with_exit_2() {
    for bad in ["1,2", "1,nan,3", "a,b,c"] {
        let out = run(&["simulate", "--target", bad]);
        assert_eq!(out.status.code(), Some(2), "{bad}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("--target"),
            "{bad}"
        );
    }
    let out = run(&["simulate"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn ik_reports_where_the_needle_enters_the_gland_and_the_clearance() {
    // The default gland centre, as assets/scenario.toml gives it.
    let v = json(&["ik", "50", "0", "64.142", "--json"]);
    assert_eq!(v["reachable"], Value::Bool(true));
    let c = &v["collisions"];
    assert_eq!(c["tip_in_gland"], Value::Bool(true));
    // 30 mm back along the 45-degree needle from the gland centre.
    let h = 30.0 * std::f64::consts::FRAC_1_SQRT_2;
    assert_close("entry x", f(&c["gland_entry_mm"][0]), 50.0 - h, 1e-5);
    assert_close("entry z", f(&c["gland_entry_mm"][2]), 64.142 - h, 1e-5);
    assert_close(
        "clearance",
        f(&c["clearance_mm"]),
        35f64.hypot(25.0) - 30.0,
        1e-5,
    );
}

#[test]
fn simulate_rejects_a_tip_inside_the_end_effector_before_any_motion_with_the_reason() {
    let v = json(&["simulate", "--target", "7.0711,0,7.0711", "--json"]);
    let r = &v["results"][0];
    assert_eq!(r["executed"], Value::Bool(false));
    assert_eq!(r["reasons"][0]["kind"], "needle_inside_end_effector");
    assert_close("emerges at", f(&r["reasons"][0]["limit"]), 21.213_203, 1e-5);
    assert_eq!(v["summary"]["simulated_s"], 0.0);
}

#[test]
fn reach_covers_the_gland_with_the_derived_ranges_but_not_with_the_notes() {
    let derived = json(&[
        "reach",
        "--samples",
        "50000",
        "--limits",
        "derived",
        "--json",
    ]);
    assert_eq!(derived["fraction"]["value"], 1.0);
    assert_eq!(derived["worst"], Value::Null);
    let seed = json(&["reach", "--samples", "50000", "--limits", "seed", "--json"]);
    assert!(
        f(&seed["fraction"]["ci95_hi"]) < 1.0,
        "{}",
        seed["fraction"]
    );
    assert_eq!(seed["worst"], "translation");
    assert_close(
        "seed translation span",
        f(&seed["ranges"][0]["span"]),
        60.0,
        1e-9,
    );
    let notes = json(&[
        "reach",
        "--samples",
        "50000",
        "--sampling",
        "uniform-length",
        "--json",
    ]);
    assert_eq!(notes["sampling"], "uniform-length");
    let bad = run(&["reach", "--samples", "0"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--samples"));
}

#[test]
fn calibrating_from_observations_made_from_fk_and_a_known_transform_recovers_it() {
    use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
    // A transform of our own choosing, unrelated to the scenario's.
    let known = Isometry3::from_parts(
        Translation3::new(12.0, -30.0, 101.5),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
    );
    let poses = [
        (0.0, 0.0, 0.0),
        (20.0, 0.0, 0.0),
        (0.0, 25.0, 0.0),
        (0.0, 25.0, 40.0),
    ];
    let mut csv =
        String::from("pose,translation_mm,rotation_deg,insertion_mm,marker,x_mm,y_mm,z_mm\n");
    for (i, (t, r, d)) in poses.iter().enumerate() {
        let fk = json(&[
            "fk",
            "--translation-mm",
            &t.to_string(),
            "--rotation-deg",
            &r.to_string(),
            "--insertion-mm",
            &d.to_string(),
            "--json",
        ]);
        for (k, m) in fk["markers_mm"].as_array().unwrap().iter().enumerate() {
            let p = known * Point3::new(f(&m[0]), f(&m[1]), f(&m[2]));
            csv.push_str(&format!(
                "{i},{t},{r},{d},{},{:.9},{:.9},{:.9}\n",
                k + 1,
                p.x,
                p.y,
                p.z
            ));
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("obs.csv");
    std::fs::write(&file, csv).unwrap();
    let v = json(&[
        "calibrate",
        "--observations",
        file.to_str().unwrap(),
        "--json",
    ]);
    let m = &v["mri_from_robot_mm"];
    let expected = known.to_homogeneous();
    for r in 0..4 {
        for c in 0..4 {
            assert_close(
                &format!("matrix [{r}][{c}]"),
                f(&m[r][c]),
                expected[(r, c)],
                1e-6,
            );
        }
    }
    assert!(f(&v["fre_mm"]) < 1e-6);
    assert_close("needle angle", f(&v["needle_angle_deg"]), 45.0, 1e-6);
}

#[test]
fn the_shipped_observations_example_calibrates_near_the_scenario_truth() {
    let v = json(&[
        "calibrate",
        "--observations",
        "assets/observations.csv",
        "--json",
    ]);
    assert_eq!(v["observations"], 12);
    // The example was drawn from the scenario's truth with Gaussian noise of
    // 0.3 mm RMS (README). Eq. 46 predicts the RMS TRE at any point from the
    // fiducial layout (tests/it/calibration.rs checks it by Monte Carlo); the
    // estimate must land within 3 predicted RMS at the robot origin (the
    // translation) and at the gland centre and 30 mm around it (the rotation
    // shows there), and turn less than S4's 0.506 deg (1 mm at full depth).
    use nalgebra::{Matrix4, Point3, Vector3};
    use needle_twin::calibration::FiducialConfig;
    use needle_twin::calibration::robot_points;
    use needle_twin::observations::read_observations;
    let obs = read_observations(&root().join("assets/observations.csv")).unwrap();
    let fiducials = FiducialConfig::new(&robot_points(&common::model(), &obs)).unwrap();
    let m = &v["mri_from_robot_mm"];
    let est = Matrix4::from_fn(|r, c| f(&m[r][c]));
    let s =
        needle_twin::scenario::Scenario::from_file(root().join("assets/scenario.toml")).unwrap();
    let mut truth = s.mri_from_robot_true().iso.to_homogeneous();
    for r in 0..3 {
        truth[(r, 3)] *= 1e3; // metres to mm, as the report gives it
    }
    let centre = s.gland().centre * 1e3;
    let mut points = vec![Point3::origin(), centre];
    for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
        points.push(centre + axis * 30.0);
        points.push(centre - axis * 30.0);
    }
    for p in points {
        let (a, b) = (
            est.transform_point(&p),
            Point3::from_homogeneous(truth * p.to_homogeneous()).unwrap(),
        );
        let err = (a - b).norm();
        let rms = fiducials.tre2(0.3f64.powi(2), &(p / 1e3)).sqrt();
        assert!(
            err < 3.0 * rms,
            "at {p:?} mm (robot): {err:.4} mm off, 3 x predicted RMS TRE = {:.4} mm",
            3.0 * rms
        );
    }
    let r_est = est.fixed_view::<3, 3>(0, 0).into_owned();
    let r_true = truth.fixed_view::<3, 3>(0, 0).into_owned();
    let cos = (((r_est.transpose() * r_true).trace() - 1.0) / 2.0).clamp(-1.0, 1.0);
    let angle = cos.acos().to_degrees();
    assert!(angle < 0.5064, "rotation {angle} deg off");
}

#[test]
fn calibrate_refuses_bad_arguments_and_bad_files_naming_them() {
    for (args, needle) in [
        (vec!["calibrate", "--noisy-markers", "1,5"], "marker 5"),
        (vec!["calibrate", "--step-mm", "0"], "--step-mm"),
        (vec!["calibrate", "--trials", "0"], "--trials"),
        (vec!["calibrate", "--noise-mm", "-1"], "--noise-mm"),
        (
            vec!["calibrate", "--observations", "no/such.csv"],
            "no/such.csv",
        ),
    ] {
        let out = run(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("line.csv");
    std::fs::write(
        &file,
        "pose,translation_mm,rotation_deg,insertion_mm,marker,x_mm,y_mm,z_mm\n\
         0,0,0,0,4,0,0,0\n1,10,0,0,4,0,0,10\n2,20,0,0,4,0,0,20\n",
    )
    .unwrap();
    let out = run(&["calibrate", "--observations", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("collinear"));
    std::fs::write(
        &file,
        "pose,translation_mm,rotation_deg,insertion_mm,marker,x_mm,y_mm,z_mm\n0,0,0,0,7,0,0,0\n",
    )
    .unwrap();
    let out = run(&["calibrate", "--observations", file.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("line 2") && err.contains("marker"), "{err}");
}

#[test]
fn simulate_reads_targets_from_a_csv_and_names_a_bad_line() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("t.csv");
    std::fs::write(&good, "x_mm,y_mm,z_mm\n50,0,64.142\n").unwrap();
    let v = json(&[
        "simulate",
        "--targets-csv",
        good.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(v["summary"]["settled"], 1);
    assert_close(
        "target z",
        f(&v["results"][0]["target_mm"][2]),
        64.142,
        1e-9,
    );
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "x_mm,y_mm,z_mm\n50,0,64.142\n50,zero,64\n").unwrap();
    let out = run(&["simulate", "--targets-csv", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.csv") && err.contains("line 3"), "{err}");
}

#[test]
fn write_observations_writes_exactly_the_first_trial_of_the_study_it_names() {
    use needle_twin::calibration::Noise;
    use needle_twin::calibration::study::{StudyConfig, trial_observations};
    use needle_twin::observations::read_observations;
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("obs.csv");
    common::run_ok(&[
        "calibrate",
        "--noise-model",
        "gaussian",
        "--noise-mm",
        "0.3",
        "--seed",
        "7",
        "--write-observations",
        file.to_str().unwrap(),
    ]);
    let written = read_observations(&file).unwrap();
    let s =
        needle_twin::scenario::Scenario::from_file(root().join("assets/scenario.toml")).unwrap();
    let config = StudyConfig {
        trials: 1,
        seed: 7,
        noise: Noise::Gaussian { rms: 0.3e-3 },
        noisy: [true; 4],
        step: 0.010,
        methods: Vec::new(),
        targets: Vec::new(),
    };
    let trial0 = trial_observations(&common::model(), &s.mri_from_robot_true(), &config, 0);
    assert_eq!(written.len(), trial0.len());
    for (w, t) in written.iter().zip(&trial0) {
        assert_eq!((w.pose, w.marker), (t.pose, t.marker));
        common::assert_point_mm(
            &format!("pose {} marker {}", w.pose, w.marker),
            common::mm3(&w.mri),
            common::mm3(&t.mri),
            1e-9,
        );
    }
}

#[test]
fn calibrate_takes_its_marker_settings_from_the_scenario_unless_overridden() {
    let dir = tempfile::tempdir().unwrap();
    let text = common::scenario_text(&[
        ("noise_model = \"fixed\"", "noise_model = \"gaussian\""),
        ("noise_mm = 1.0", "noise_mm = 0.5"),
        ("noisy = [1, 2, 3, 4]", "noisy = [1, 2, 3]"),
    ]);
    let path = dir.path().join("s.toml");
    std::fs::write(&path, text).unwrap();
    let v = json(&[
        "calibrate",
        "--scenario",
        path.to_str().unwrap(),
        "--trials",
        "50",
        "--json",
    ]);
    assert_eq!(v["noise_model"], "gaussian");
    assert_close("noise mm", f(&v["noise_mm"]), 0.5, 0.0);
    assert_eq!(v["noisy_markers"], serde_json::json!([1, 2, 3]));
    let v = json(&[
        "calibrate",
        "--scenario",
        path.to_str().unwrap(),
        "--trials",
        "50",
        "--noise-mm",
        "2",
        "--json",
    ]);
    assert_close("noise mm, overridden", f(&v["noise_mm"]), 2.0, 0.0);
    assert_eq!(v["noise_model"], "gaussian");
}

#[test]
fn an_output_that_cannot_be_written_is_a_fault_exit_1_not_bad_input() {
    // /dev/null is a file: nothing can be created below it.
    for args in [
        vec![
            "simulate",
            "--target",
            "50,0,64.142",
            "--record",
            "/dev/null/x.rrd",
        ],
        vec!["calibrate", "--write-observations", "/dev/null/x.csv"],
        vec![
            "calibrate",
            "--trials",
            "100000",
            "--record",
            "/dev/null/x.rrd",
        ],
        vec![
            "run",
            "--targets",
            "0",
            "--no-record",
            "--out",
            "/dev/null/out",
        ],
        // The default run: 105 targets, found before any of them runs.
        vec!["run", "--out", "/dev/null/out"],
    ] {
        // Checked before any work (issue 17): no report on stdout, and the
        // message says so (before, it came after the whole computation).
        let err = common::assert_fails(&args, 1, &["/dev/null/", "checked before starting"]);
        assert!(err.contains("/dev/null is not a folder"), "{args:?}: {err}");
        let out = run(&args);
        assert!(
            out.stdout.is_empty(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stdout)
        );
    }
}

#[test]
fn without_marker_noise_both_methods_are_exact_and_no_ratio_is_claimed() {
    // With no noise on the markers both registrations are the truth (to
    // rounding), so "0.5 times more accurate (0.000 mm against 0.000 mm)"
    // was a ratio of rounding errors (issue 17).
    let v = json(&["calibrate", "--trials", "5", "--noise-mm", "0", "--json"]);
    for m in v["methods"].as_array().unwrap() {
        assert!(f(&m["translation_error_mm"]["max"]) < 1e-9, "{m}");
        assert!(f(&m["rotation_error_deg"]["max"]) < 1e-9, "{m}");
    }
    let verdict = v["verdict"].as_str().unwrap();
    assert!(
        verdict.starts_with("both methods recover the registration exactly"),
        "{verdict}"
    );
    // With noise, the ratio is there.
    let v = json(&["calibrate", "--trials", "20", "--json"]);
    assert!(
        v["verdict"]
            .as_str()
            .unwrap()
            .contains("times more accurate"),
        "{v}"
    );
}

#[test]
fn a_bad_marker_setting_names_the_scenario_field_it_came_from_or_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("far.toml");
    common::write_scenario(&path, &[("step_mm = 10.0", "step_mm = 1000.0")]);
    let p = path.to_str().unwrap();
    common::assert_fails(
        &["calibrate", "--scenario", p, "--trials", "10"],
        2,
        &["markers.step_mm", p],
    );
    common::assert_fails(
        &["calibrate", "--step-mm", "1000", "--trials", "10"],
        2,
        &["argument --step-mm"],
    );
}

#[test]
fn a_targets_csv_must_start_with_its_header_and_may_space_its_values() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    // A headerless row would become the header and vanish; an empty file and
    // a folder hold no targets at all. Each is refused, naming the file.
    let folder = dir.path().display().to_string();
    for (file, why) in [
        (
            write("headerless.csv", "50,0,64.142\n"),
            "must be the header x_mm,y_mm,z_mm",
        ),
        (write("empty.csv", ""), "is empty"),
        (folder, "is a folder"),
    ] {
        let out = run(&["simulate", "--targets-csv", &file]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{file}: {err}");
        assert!(err.contains(&file) && err.contains(why), "{file}: {err}");
    }
    let spaced = write("spaced.csv", "x_mm, y_mm, z_mm\n50, 0, 64.142\n");
    let v = json(&["simulate", "--targets-csv", &spaced, "--json"]);
    assert_eq!(v["summary"]["settled"], 1);
    assert_close(
        "target z",
        f(&v["results"][0]["target_mm"][2]),
        64.142,
        1e-9,
    );
}

#[test]
fn a_full_disk_or_a_closed_pipe_on_stdout_ends_with_exit_1_not_a_panic() {
    use std::process::{Command, Stdio};
    let bin = env!("CARGO_BIN_EXE_needle-twin");
    // /dev/full: every write fails with ENOSPC.
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = Command::new(bin)
        .arg("rom")
        .current_dir(root())
        .stdout(Stdio::from(full))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        !err.contains("panicked") && err.contains("No space left"),
        "{err}"
    );
    // A reader that went away before the report was written: EPIPE, quietly.
    let mut child = Command::new(bin)
        .args(["simulate", "--random", "1", "--json"])
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn argument_errors_name_the_flag_and_with_json_are_one_object_on_stdout() {
    // clap's own errors (a missing argument) with --json: one object, exit 2.
    let out = run(&["ik", "1", "2", "--json"]);
    assert_eq!(out.status.code(), Some(2));
    let v: Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["exit_code"], 2);
    assert!(v["error"].as_str().unwrap().contains("<Z>"), "{v}");
    // Out-of-range physics flags name the flag and its unit, negative or tiny.
    for (args, culprit) in [
        (
            vec!["simulate", "--random", "1", "--dt-ms", "-1"],
            "argument --dt-ms",
        ),
        (
            vec!["simulate", "--random", "1", "--dt-ms=1e-300"],
            "argument --dt-ms",
        ),
        (
            vec!["simulate", "--random", "1", "--stiffness", "-5"],
            "argument --stiffness",
        ),
        (
            vec!["simulate", "--random", "1", "--record-hz", "-3"],
            "argument --record-hz",
        ),
        (
            vec!["simulate", "--random", "1", "--solver-iterations", "0"],
            "argument --solver-iterations",
        ),
        (
            vec!["simulate", "--random", "1", "--solver-iterations", "65"],
            "argument --solver-iterations",
        ),
    ] {
        common::assert_fails(&args, 2, &[culprit]);
    }
}

#[test]
fn counts_past_their_stated_maximum_are_refused_before_anything_is_allocated() {
    let huge = "18446744073709551615";
    for (args, culprit) in [
        (vec!["calibrate", "--trials", huge], "'--trials <N>'"),
        (
            vec!["calibrate", "--trials", "10", "--gland-targets", huge],
            "'--gland-targets <N>'",
        ),
        (
            vec!["calibrate", "--trials", "1000", "--gland-targets", "100000"],
            "argument --trials",
        ),
        (vec!["simulate", "--random", huge], "'--random <N>'"),
        (vec!["reach", "--samples", huge], "'--samples <N>'"),
        (
            vec!["run", "--targets", "1000000000", "--no-record"],
            "'--targets <N>'",
        ),
    ] {
        common::assert_fails(&args, 2, &[culprit]);
    }
}
