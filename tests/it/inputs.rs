//! What a user hands the twin (issue 17): targets CSVs with comments,
//! labels and frames; the registration file from a measured calibration
//! and the commands that take it; a scenario's registration as a 4x4
//! matrix; observation outliers; flags that do not apply; one definition
//! of reachable.
use crate::common::json;

use crate::common;

use common::{assert_close, assert_fails, root, run_ok};
use nalgebra::{Isometry3, Matrix4, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde_json::Value;
use std::collections::HashMap;

/// The default scenario's true registration, by hand: Rz(90) Ry(15) and
/// (2, -45, -80) mm (rpy (0, 15, 90) about fixed X, Y, Z).
fn truth_by_hand() -> Isometry3<f64> {
    let r = Rotation3::from_axis_angle(&Vector3::z_axis(), 90f64.to_radians())
        * Rotation3::from_axis_angle(&Vector3::y_axis(), 15f64.to_radians());
    Isometry3::from_parts(
        Translation3::new(2.0, -45.0, -80.0),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

fn matrix_of(v: &Value) -> Matrix4<f64> {
    Matrix4::from_fn(|r, c| v[r][c].as_f64().unwrap())
}

fn triple(v: &Value) -> [f64; 3] {
    [0, 1, 2].map(|k| v[k].as_f64().unwrap())
}

#[test]
fn a_targets_csv_takes_comments_blank_lines_labels_and_frames() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("targets.csv");
    // The gland centre twice: in the robot frame, and carried to MRI by
    // hand (truth_by_hand applied to (50, 0, 64.142) mm).
    let centre_mri = truth_by_hand() * Point3::new(50.0, 0.0, 64.142);
    std::fs::write(
        &csv,
        format!(
            "# two views of the gland centre\n\nlabel , frame, x_mm,y_mm,z_mm\n\ncentre, robot, 50, 0, 64.142\n# the same point as the scanner sees it\nseen, mri, {}, {}, {}\n",
            centre_mri.x, centre_mri.y, centre_mri.z
        ),
    )
    .unwrap();
    let rrd = dir.path().join("labels.rrd");
    let v = json(&[
        "--scenario",
        "assets/rigid.toml",
        "simulate",
        "--targets-csv",
        csv.to_str().unwrap(),
        "--record",
        rrd.to_str().unwrap(),
        "--json",
    ]);
    // The labels name the targets in the recording's texts too.
    let rec = needle_twin::record::read(&rrd).unwrap();
    let log: Vec<String> = rec
        .text_log(needle_twin::record::EVENTS)
        .into_iter()
        .map(|(_, t)| t)
        .collect();
    for label in ["centre", "seen"] {
        assert!(
            log.iter()
                .any(|l| l.starts_with(&format!("target {label}: "))),
            "{log:?}"
        );
        assert!(
            log.iter()
                .any(|l| l.starts_with(&format!("{label}: settled"))),
            "{log:?}"
        );
    }
    let r = &v["results"];
    assert_eq!(r[0]["label"], "centre");
    assert_eq!(r[1]["label"], "seen");
    // Both rows are the same robot target (to rounding of the text).
    common::assert_point_mm(
        "seen",
        triple(&r[1]["target_mm"]),
        [50.0, 0.0, 64.142],
        1e-9,
    );
    // Only the MRI row has its MRI tip and error: the rigid world's tip is
    // off its target by the scenario's fixed 0.25 deg bend at the pivot, as
    // in `run` (the chord 2 L sin(theta / 2) of a needle of length L, the
    // insertion), within the control error (the truth is the belief here).
    assert!(r[0].get("error_mri_mm").is_none());
    let e = r[1]["error_mri_mm"].as_f64().unwrap();
    let length = r[1]["achieved"]["insertion_mm"].as_f64().unwrap();
    let chord = 2.0 * length * (0.25f64.to_radians() / 2.0).sin();
    common::assert_close("MRI error", e, chord, 1e-3);
    common::assert_point_mm(
        "tip in MRI",
        triple(&r[1]["tip_mri_mm"]),
        centre_mri.coords.into(),
        chord + 1e-3,
    );
    // The bend is across the needle: all of it is placement error.
    common::assert_close(
        "placement",
        r[1]["clinical"]["placement_mm"].as_f64().unwrap(),
        chord,
        1e-3,
    );

    // A bad value after comments and blank lines names its physical line and column.
    std::fs::write(&csv, "x_mm,y_mm,z_mm\n# c\n\n50,0,64\n\n50,0,x\n").unwrap();
    assert_fails(
        &["simulate", "--targets-csv", csv.to_str().unwrap()],
        2,
        &["targets.csv: line 6, column z_mm: 'x' is not a number"],
    );
    for (text, needle) in [
        (
            "50,0,64\n",
            "line 1: '50,0,64' is a row of numbers, not the header",
        ),
        ("x_mm,y_mm,z_mm,colour\n", "column 'colour' is not known"),
        (
            "label,x_mm,y_mm,z_mm\na,50,0,64\na,50,0,65\n",
            "line 3, column label: 'a' is already the label of line 2",
        ),
        (
            "frame,x_mm,y_mm,z_mm\nworld,50,0,64\n",
            "line 2, column frame: 'world' is not a frame: robot, mri (or ras), or lps",
        ),
        ("# nothing\n\n", "is empty"),
    ] {
        std::fs::write(&csv, text).unwrap();
        assert_fails(
            &["simulate", "--targets-csv", csv.to_str().unwrap()],
            2,
            &[needle],
        );
    }
}

#[test]
fn a_measured_registration_is_written_and_becomes_the_robots_belief() {
    let dir = tempfile::tempdir().unwrap();
    let reg = dir.path().join("registration.json");
    let reg_s = reg.to_str().unwrap();
    let v = json(&[
        "calibrate",
        "--observations",
        "assets/observations.csv",
        "--write-registration",
        reg_s,
        "--json",
    ]);
    assert_eq!(v["registration_file"], reg_s);
    let file: Value = serde_json::from_str(&std::fs::read_to_string(&reg).unwrap()).unwrap();
    assert_eq!(file["format"], "needle-twin registration");
    assert_eq!(file["method"], "least-squares");
    assert_eq!(file["source"], "assets/observations.csv");
    assert_eq!(file["residuals"].as_array().unwrap().len(), 12);
    // The file holds the least-squares estimate made again by the library.
    let model = common::model();
    let obs = needle_twin::observations::read_observations(&root().join("assets/observations.csv"))
        .unwrap();
    let ls = needle_twin::calibration::least_squares(&model, &obs).unwrap();
    let mut expected = ls.mri_from_robot.iso.to_homogeneous();
    for r in 0..3 {
        expected[(r, 3)] *= 1e3;
    }
    let est = matrix_of(&file["mri_from_robot_mm"]);
    assert!((est - expected).abs().max() < 1e-12, "{est} vs {expected}");
    assert_close("FRE", file["fre_mm"].as_f64().unwrap(), ls.fre * 1e3, 1e-12);

    // ik: the MRI target through the belief; the truth says where it really is.
    let target = [2.0, 20.0, -31.0];
    let v = json(&[
        "ik",
        "--frame",
        "mri",
        "--registration",
        reg_s,
        "2",
        "20",
        "-31",
        "--json",
    ]);
    let p = Point3::from(target);
    let est_iso = Isometry3::from_parts(
        Translation3::new(est[(0, 3)], est[(1, 3)], est[(2, 3)]),
        UnitQuaternion::from_matrix(&est.fixed_view::<3, 3>(0, 0).into_owned()),
    );
    let believed = est_iso.inverse() * p;
    let real = truth_by_hand().inverse() * p;
    common::assert_point_mm(
        "believed",
        triple(&v["target_robot_mm"]),
        believed.coords.into(),
        1e-6,
    );
    common::assert_point_mm(
        "real",
        triple(&v["true_target_robot_mm"]),
        real.coords.into(),
        1e-3,
    );
    assert_close(
        "registration error",
        v["registration_error_mm"].as_f64().unwrap(),
        (believed - real).norm(),
        1e-3,
    );
    assert!(
        v["registration"]
            .as_str()
            .unwrap()
            .contains("registration.json")
    );

    // run: the file replaces the simulated calibration.
    let out = dir.path().join("out");
    let v = json(&[
        "--scenario",
        "assets/rigid.toml",
        "run",
        "--targets",
        "3",
        "--registration",
        reg_s,
        "--out",
        out.to_str().unwrap(),
        "--no-record",
        "--json",
    ]);
    assert_eq!(v["registration_file"], reg_s);
    let origin_off = (Vector3::new(est[(0, 3)], est[(1, 3)], est[(2, 3)])
        - Vector3::new(2.0, -45.0, -80.0))
    .norm();
    assert_close(
        "origin error",
        v["registration_origin_error_mm"].as_f64().unwrap(),
        origin_off,
        1e-9,
    );
    // Every reached target's registration part is T_true T_est^-1 p - p.
    let mut rows = crate::common::csv_reader(v["results_csv"].as_str().unwrap());
    let mut checked = 0;
    for row in rows.deserialize::<HashMap<String, String>>() {
        let row = row.unwrap();
        if row["error_registration_x_mm"].is_empty() {
            continue;
        }
        let n = |k: &str| row[k].parse::<f64>().unwrap();
        let p = Point3::new(
            n("target_mri_x_mm"),
            n("target_mri_y_mm"),
            n("target_mri_z_mm"),
        );
        let part = truth_by_hand() * (est_iso.inverse() * p) - p;
        for (k, a) in ["x", "y", "z"].iter().enumerate() {
            assert_close(
                &format!("{} registration {a}", row["label"]),
                n(&format!("error_registration_{a}_mm")),
                part[k],
                1e-3,
            );
        }
        checked += 1;
    }
    assert!(checked >= 3, "{checked} targets checked");
}

#[test]
fn a_registration_file_or_matrix_that_is_not_rigid_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let reg = dir.path().join("bad.json");
    let reg_s = reg.to_str().unwrap();
    let ik_with = [
        "ik",
        "--frame",
        "mri",
        "--registration",
        reg_s,
        "0",
        "0",
        "0",
    ];
    for (rows, needle) in [
        (
            "[[2,0,0,0],[0,2,0,0],[0,0,2,0],[0,0,0,1]]",
            "not orthonormal",
        ),
        ("[[-1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]", "a mirror"),
        (
            "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,1,1]]",
            "the last row must be 0, 0, 0, 1",
        ),
        ("[[1,0,0,0],[0,1,0,0],[0,0,1,0]]", "expected 4 rows"),
    ] {
        std::fs::write(&reg, format!("{{\"mri_from_robot_mm\": {rows}}}")).unwrap();
        assert_fails(&ik_with, 2, &["bad.json: field mri_from_robot_mm", needle]);
        let scenario = dir.path().join("s.toml");
        common::write_scenario(
            &scenario,
            &[(
                "{ translation_mm = [2.0, -45.0, -80.0], rpy_deg = [0.0, 15.0, 90.0] }",
                &format!("{{ matrix_mm = {rows} }}"),
            )],
        );
        assert_fails(
            &[
                "--scenario",
                scenario.to_str().unwrap(),
                "ik",
                "0",
                "0",
                "0",
            ],
            2,
            &["registration.mri_from_robot_true.matrix_mm", needle],
        );
    }
    std::fs::write(
        &reg,
        "{\"format\": \"something else\", \"mri_from_robot_mm\": []}",
    )
    .unwrap();
    assert_fails(&ik_with, 2, &["format is 'something else'"]);
    // A robot-frame target does not use a registration: saying so, not ignoring it.
    assert_fails(
        &["ik", "--registration", reg_s, "0", "0", "0"],
        2,
        &["argument --registration", "--frame mri"],
    );
}

#[test]
fn a_scenario_registration_as_a_matrix_is_the_same_as_its_roll_pitch_yaw() {
    let dir = tempfile::tempdir().unwrap();
    // The matrix by hand, printed to six decimals as `calibrate` prints it.
    let t = truth_by_hand().to_homogeneous();
    let rows: Vec<String> = (0..4)
        .map(|r| {
            let row: Vec<String> = (0..4).map(|c| format!("{:.6}", t[(r, c)])).collect();
            format!("[{}]", row.join(", "))
        })
        .collect();
    let scenario = dir.path().join("matrix.toml");
    common::write_scenario(
        &scenario,
        &[(
            "{ translation_mm = [2.0, -45.0, -80.0], rpy_deg = [0.0, 15.0, 90.0] }",
            &format!("{{ matrix_mm = [{}] }}", rows.join(", ")),
        )],
    );
    let a = json(&["ik", "--frame", "mri", "2", "20", "-31", "--json"]);
    let b = json(&[
        "--scenario",
        scenario.to_str().unwrap(),
        "ik",
        "--frame",
        "mri",
        "2",
        "20",
        "-31",
        "--json",
    ]);
    // Six decimals of a rotation are 5e-7 off: at 100 mm, 1e-4 mm.
    common::assert_point_mm(
        "matrix vs rpy",
        triple(&b["target_robot_mm"]),
        triple(&a["target_robot_mm"]),
        2e-4,
    );
    // Both forms at once is ambiguous.
    common::write_scenario(
        &scenario,
        &[(
            "rpy_deg = [0.0, 15.0, 90.0] }",
            "rpy_deg = [0.0, 15.0, 90.0], matrix_mm = [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]] }",
        )],
    );
    assert_fails(
        &["--scenario", scenario.to_str().unwrap(), "rom"],
        2,
        &["registration.mri_from_robot_true", "not both"],
    );
}

#[test]
fn an_observation_far_off_is_reported_by_marker_and_pose_and_max_fre_refuses_it() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("assets/observations.csv")).unwrap();
    let v = json(&[
        "calibrate",
        "--observations",
        "assets/observations.csv",
        "--json",
    ]);
    // The example's residuals are all under 0.4 mm: no outlier at 3 x 1 mm.
    assert_eq!(v["outliers"].as_array().unwrap().len(), 0);
    assert_close(
        "threshold",
        v["outlier_threshold_mm"].as_f64().unwrap(),
        3.0,
        1e-12,
    );
    // Pose 1, marker 2 moved by 100 mm in x.
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let k = lines
        .iter()
        .position(|l| l.starts_with("1,") && l.split(',').nth(4) == Some("2"))
        .unwrap();
    let mut f: Vec<String> = lines[k].split(',').map(str::to_string).collect();
    f[5] = format!("{}", f[5].parse::<f64>().unwrap() + 100.0);
    lines[k] = f.join(",");
    let bad = dir.path().join("moved.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let v = json(&[
        "calibrate",
        "--observations",
        bad.to_str().unwrap(),
        "--json",
    ]);
    // Least squares spreads the 100 mm over every residual (several beyond
    // 3 mm); against the fit of the other 11 it stands alone: the 100 mm in
    // x plus its own noise (the example's residuals are under 0.4 mm).
    let all = v["residuals"].as_array().unwrap();
    assert!(
        all.iter()
            .filter(|r| r["residual_mm"].as_f64().unwrap() > 3.0)
            .count()
            > 1
    );
    let out = v["outliers"].as_array().unwrap();
    assert_eq!(out.len(), 1, "{out:?}");
    assert_eq!(
        (out[0]["pose"].as_u64(), out[0]["marker"].as_u64()),
        (Some(1), Some(2))
    );
    common::assert_point_mm(
        "outlier",
        triple(&out[0]["vector_mm"]),
        [100.0, 0.0, 0.0],
        1.0,
    );
    assert!(v["fre_without_outliers_mm"].as_f64().unwrap() < 0.4);
    let text =
        String::from_utf8(run_ok(&["calibrate", "--observations", bad.to_str().unwrap()]).stdout)
            .unwrap();
    assert!(
        text.contains("warning:") && text.contains("pose 1 marker 2"),
        "{text}"
    );
    let reg = dir.path().join("reg.json");
    assert_fails(
        &[
            "calibrate",
            "--observations",
            bad.to_str().unwrap(),
            "--max-fre-mm",
            "1",
            "--write-registration",
            reg.to_str().unwrap(),
        ],
        2,
        &[
            "moved.csv: FRE",
            "exceeds --max-fre-mm 1 mm",
            "pose 1 marker 2",
        ],
    );
    assert!(!reg.exists(), "no registration written");
}

#[test]
fn flags_an_observations_file_does_not_use_are_refused_not_ignored() {
    for (flags, needle) in [
        (vec!["--trials", "5"], "--trials"),
        (vec!["--noise-mm", "2"], "--noise-mm"),
        (vec!["--seed", "3"], "--seed"),
        (vec!["--method", "stepwise"], "argument --method"),
        (vec!["--method", "both"], "argument --method"),
    ] {
        let mut args = vec!["calibrate", "--observations", "assets/observations.csv"];
        args.extend(flags);
        assert_fails(&args, 2, &[needle]);
    }
    run_ok(&[
        "calibrate",
        "--observations",
        "assets/observations.csv",
        "--method",
        "least-squares",
    ]);
    assert_fails(
        &[
            "calibrate",
            "--write-registration",
            "/tmp/x.json",
            "--trials",
            "10",
        ],
        2,
        &["--observations"],
    );
}

#[test]
fn reachable_means_the_same_in_ik_and_in_run_and_in_gland_is_apart() {
    let dir = tempfile::tempdir().unwrap();
    let v = json(&[
        "run",
        "--targets",
        "0",
        "--out",
        dir.path().to_str().unwrap(),
        "--no-record",
        "--json",
    ]);
    // The course notes' cases 1-3 are the FK of joint values inside every
    // limit, so reachable, and outside the gland (README: 7.084, 12.445,
    // 5.427 mm); case 4 is neither; the gland centre is both.
    assert_eq!(v["targets"], 5);
    assert_eq!(v["in_gland"], 1);
    assert_eq!(v["inserted"], 1);
    let mut rows = crate::common::csv_reader(v["results_csv"].as_str().unwrap());
    let rows: Vec<HashMap<String, String>> = rows.deserialize().map(|r| r.unwrap()).collect();
    for (i, row) in rows.iter().enumerate() {
        let n = |k: &str| row[k].parse::<f64>().unwrap();
        let (x, y, z) = (
            n("target_mri_x_mm"),
            n("target_mri_y_mm"),
            n("target_mri_z_mm"),
        );
        let ik = json(&[
            "ik",
            "--frame",
            "mri",
            &x.to_string(),
            &y.to_string(),
            &z.to_string(),
            "--json",
        ]);
        assert_eq!(
            row["in_gland"],
            ik["in_gland"].to_string(),
            "{}",
            row["label"]
        );
        assert_eq!(
            row["reachable"],
            ik["reachable"].to_string(),
            "{}",
            row["label"]
        );
        assert_eq!(
            row["inserted"],
            ik["would_run"].to_string(),
            "{}",
            row["label"]
        );
        let expected_reachable = i < 3 || i == 4;
        assert_eq!(
            row["reachable"],
            expected_reachable.to_string(),
            "{}",
            row["label"]
        );
    }
    let outside = rows[0]["reasons"]
        .split(' ')
        .next()
        .unwrap()
        .parse::<f64>()
        .unwrap();
    assert_close("t1 outside", outside, 7.084, 5e-4);
}

#[test]
fn a_copied_scenario_whose_urdf_is_missing_says_the_field_line_and_resolved_path() {
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("copy");
    std::fs::create_dir(&sub).unwrap();
    // The default scenario copied as it is: its urdf is relative to its folder.
    let text = std::fs::read_to_string(root().join("assets/scenario.toml")).unwrap();
    let line = 1 + text.lines().position(|l| l.starts_with("urdf = ")).unwrap();
    let scenario = sub.join("s.toml");
    std::fs::write(&scenario, &text).unwrap();
    let resolved = dir.path().join("urdf/needle_guide.urdf");
    let err = assert_fails(
        &[
            "--scenario",
            scenario.to_str().unwrap(),
            "ik",
            "50",
            "0",
            "64",
        ],
        2,
        &[
            &format!("s.toml: line {line}: field 'urdf' = \"../urdf/needle_guide.urdf\""),
            &format!("is {}", resolved.display()),
            "taken from the scenario's folder",
        ],
    );
    assert_eq!(err.matches("os error").count(), 1, "{err}");
}

#[test]
fn check_gives_the_markers_at_the_home_calibrate_uses() {
    let v = json(&["check", "urdf/needle_guide.urdf", "--json"]);
    // Mid-range translation [-35, 65] and rotation [-40, 40], the needle at
    // its lower limit 0: the calibration's first pose.
    let h = &v["home"];
    for (k, want) in [
        ("translation_mm", 15.0),
        ("rotation_deg", 0.0),
        ("insertion_mm", 0.0),
    ] {
        assert_close(k, h[k].as_f64().unwrap(), want, 1e-12);
    }
    // Marker 4 rides on the needle at the pivot, (0, 0, t) at insertion 0;
    // the first marker, on the end effector, at (-15, 0, t - 10).
    let m = &v["markers_home_mm"];
    common::assert_point_mm("marker 4", triple(&m[3]), [0.0, 0.0, 15.0], 1e-9);
    common::assert_point_mm("marker 1", triple(&m[0]), [-15.0, 0.0, 5.0], 1e-9);
}

#[test]
fn a_registration_made_elsewhere_is_reported_as_given_and_a_scenario_cannot_calibrate_with_it() {
    // A registration file of another tool: the true matrix, method `given`
    // (a Z-frame registration, say) or none at all; the twin's own files say
    // `least-squares`. Each is reported as it says, in the summary and as the
    // recording's estimated frame.
    let dir = tempfile::tempdir().unwrap();
    let rows = serde_json::json!([
        [0.0, -1.0, 0.0, 2.0],
        [0.9659258262890683, 0.0, 0.25881904510252074, -45.0],
        [-0.25881904510252074, 0.0, 0.9659258262890683, -80.0],
        [0.0, 0.0, 0.0, 1.0]
    ]);
    for (stated, reported) in [
        (Some("given"), "given"),
        (None, "given"),
        (Some("z-frame"), "given"),
        (Some("least-squares"), "least-squares"),
    ] {
        let mut file = serde_json::json!({ "mri_from_robot_mm": rows });
        if let Some(m) = stated {
            file["method"] = serde_json::json!(m);
        }
        let reg = dir.path().join("registration.json");
        std::fs::write(&reg, file.to_string()).unwrap();
        let out = dir
            .path()
            .join(format!("out-{reported}-{}", stated.unwrap_or("none")));
        let v = json(&[
            "--scenario",
            "assets/rigid.toml",
            "run",
            "--targets",
            "1",
            "--registration",
            reg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--json",
        ]);
        assert_eq!(v["calibration_method"], reported, "{stated:?}");
        let rrd = v["recording"].as_str().unwrap().to_string();
        let inspected = json(&["inspect", &rrd, "--json"]);
        let entity = format!("world/robot_estimated/{}", reported.replace('-', "_"));
        assert!(
            inspected["entities"].get(&entity).is_some(),
            "{stated:?}: no {entity} in {}",
            inspected["entities"]
        );
    }
    let bad = dir.path().join("given.toml");
    common::write_scenario(
        &bad,
        &[("method = \"least-squares\"", "method = \"given\"")],
    );
    common::assert_fails(
        &["--scenario", bad.to_str().unwrap(), "run", "--no-record"],
        2,
        &[
            "given.toml",
            "calibration.method",
            "line ",
            "--registration",
        ],
    );
}

#[test]
fn scenario_numbers_beyond_any_plausible_range_are_refused_by_field_and_line() {
    // Issue 27's examples: each ran to the end and gave a "result".
    let dir = tempfile::tempdir().unwrap();
    for (from, to, field) in [
        ("radius_mm = 30.0", "radius_mm = 1e308", "gland.radius_mm"),
        (
            "centre_mm = [50.0, 0.0, 64.142]",
            "centre_mm = [1e308, 0.0, 64.142]",
            "gland.centre_mm",
        ),
        (
            "stiffness_per_s2 = 1e6",
            "stiffness_per_s2 = 1e308",
            "physics.stiffness_per_s2",
        ),
        (
            "length_unit_m = 0.01",
            "length_unit_m = 1e308",
            "physics.length_unit_m",
        ),
        ("record_hz = ", "record_hz = 1e308 #", "output.record_hz"),
    ] {
        let file = dir.path().join("wide.toml");
        common::write_scenario(&file, &[(from, to)]);
        let err = assert_fails(
            &["--scenario", file.to_str().unwrap(), "run", "--no-record"],
            2,
            &["wide.toml", "line ", field, "must be", "got 1e308"],
        );
        // The range the table gives, with its reason.
        let range = needle_twin::limits::range(field).unwrap();
        assert!(
            err.contains(&range.describe()) && err.contains(range.reason),
            "{err}"
        );
    }
    // The same table behind the flags.
    for (args, flag) in [
        (
            vec!["simulate", "--joints", "0,0,0", "--dt-ms", "1e308"],
            "--dt-ms",
        ),
        (
            vec!["simulate", "--joints", "0,0,0", "--stiffness", "1e308"],
            "--stiffness",
        ),
        (vec!["run", "--record-hz", "1e308"], "--record-hz"),
    ] {
        assert_fails(&args, 2, &[flag, "must be", "got 1e308"]);
    }
}
