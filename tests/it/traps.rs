//! The traps a new user fell into with no word from the twin (issue 44):
//! each is refused with exit 2, naming the file or flag and the frame or
//! unit the input looks like, with nothing written; the same data given
//! correctly runs.
//!
//! The MRI points are computed here by hand from the default scenario's
//! `mri_from_robot_true` (translation (2, -45, -80) mm, rpy (0, 15, 90)
//! deg, fixed axes: R = Rz(90) Ry(15)), not by the twin's transforms:
//! `mri = (2 - y, c x + s z - 45, -s x + c z - 80)`, c = cos 15, s = sin 15.

use crate::common::{self, assert_fails, run, run_ok};
use std::path::Path;

/// A robot-frame point (mm) in MRI coordinates (RAS, mm), by hand.
fn mri_of(p: [f64; 3]) -> [f64; 3] {
    let (s, c) = 15f64.to_radians().sin_cos();
    [
        2.0 - p[1],
        c * p[0] + s * p[2] - 45.0,
        -s * p[0] + c * p[2] - 80.0,
    ]
}

/// Six targets in the default gland (centre (50, 0, 64.142) mm robot,
/// radius 30 mm): the centre moved 8 mm either way along each robot axis.
fn gland_targets_robot() -> Vec<[f64; 3]> {
    let c = [50.0, 0.0, 64.142];
    let mut out = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            let mut p = c;
            p[axis] += sign * 8.0;
            out.push(p);
        }
    }
    out
}

fn csv(points: &[[f64; 3]], frame: Option<&str>) -> String {
    let mut s = String::from(if frame.is_some() {
        "x_mm,y_mm,z_mm,frame\n"
    } else {
        "x_mm,y_mm,z_mm\n"
    });
    for p in points {
        s.push_str(&format!("{},{},{}", p[0], p[1], p[2]));
        if let Some(f) = frame {
            s.push_str(&format!(",{f}"));
        }
        s.push('\n');
    }
    s
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn the_hand_made_mri_point_of_the_gland_centre_is_the_one_the_docs_use() {
    // docs/accuracy.md simulates the MRI target (2, 19.9, -31): the centre.
    let m = mri_of([50.0, 0.0, 64.142]);
    common::assert_point_mm("gland centre in MRI", m, [2.0, 19.897, -30.984], 1e-3);
}

#[test]
fn mri_rows_read_in_the_robot_frame_are_refused_naming_the_frame_and_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let mri: Vec<[f64; 3]> = gland_targets_robot().into_iter().map(mri_of).collect();
    let file = dir.path().join("plan.csv");
    std::fs::write(&file, csv(&mri, None)).unwrap();
    let f = file.to_str().unwrap();
    let rrd = dir.path().join("out.rrd");
    let r = rrd.to_str().unwrap();
    assert_fails(
        &["simulate", "--targets-csv", f, "--record", r],
        2,
        &[
            f,
            "read in the robot frame",
            "--frame robot",
            "look like MRI coordinates",
        ],
    );
    assert_eq!(files_in(dir.path()), ["plan.csv"], "nothing written");
    // Read as what they are, they run, all in the gland.
    let out = run_ok(&["simulate", "--targets-csv", f, "--frame", "mri", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["results"].as_array().unwrap().len(), 6, "{v}");
}

#[test]
fn lps_rows_without_a_frame_column_are_refused_naming_lps_and_the_column() {
    let dir = tempfile::tempdir().unwrap();
    let lps: Vec<[f64; 3]> = gland_targets_robot()
        .into_iter()
        .map(mri_of)
        .map(|m| [-m[0], -m[1], m[2]])
        .collect();
    std::fs::write(dir.path().join("lps.csv"), csv(&lps, None)).unwrap();
    std::fs::write(dir.path().join("lps-said.csv"), csv(&lps, Some("lps"))).unwrap();
    let scenario = |name: &str, targets: &str| {
        let path = dir.path().join(name);
        common::write_scenario(
            &path,
            &[(
                "[targets]",
                &format!(
                    "[targets]\ncsv_mri = {:?}",
                    dir.path().join(targets).display().to_string()
                ),
            )],
        );
        path.display().to_string()
    };
    let bad = scenario("bad.toml", "lps.csv");
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let csv_path = dir.path().join("lps.csv");
    assert_fails(
        &["run", "--scenario", &bad, "--targets", "0", "--out", o],
        2,
        &[
            csv_path.to_str().unwrap(),
            "read in the MRI frame",
            "targets.csv_mri",
            "look like LPS",
            "frame column",
        ],
    );
    assert!(!out.exists(), "nothing written");
    // Said to be LPS, the same numbers run: every target in the gland.
    let good = scenario("good.toml", "lps-said.csv");
    let v: serde_json::Value = serde_json::from_slice(
        &run_ok(&[
            "run",
            "--scenario",
            &good,
            "--targets",
            "0",
            "--no-record",
            "--out",
            o,
            "--json",
        ])
        .stdout,
    )
    .unwrap();
    assert_eq!(v["in_gland"], 7, "the notes' gland centre and the six: {v}");
}

#[test]
fn a_command_line_target_in_metres_is_refused_naming_the_argument_and_the_unit() {
    assert_fails(
        &["ik", "0.05", "0", "0.0641"],
        2,
        &["X Y Z", "look like metres"],
    );
    assert_fails(
        &["ik", "--frame", "mri", "0.002", "0.0199", "-0.031"],
        2,
        &["X Y Z", "look like metres"],
    );
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("m.rrd");
    assert_fails(
        &[
            "simulate",
            "--target",
            "0.05,0,0.0641",
            "--record",
            rrd.to_str().unwrap(),
        ],
        2,
        &["--target", "look like metres"],
    );
    assert!(!rrd.exists());
    // In millimetres the same target is an answer; a target 10 mm from the
    // pivot, inside the end effector, is one too (its metre reading is
    // nowhere near the gland).
    run_ok(&["ik", "50", "0", "64.1"]);
    run_ok(&["ik", "7.0711", "0", "7.0711"]);
    run_ok(&["ik", "--frame", "mri", "2", "19.9", "-31"]);
}

#[test]
fn an_hdf5_or_mat_registration_says_to_save_a_tfm() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["Transform.h5", "T.mat"] {
        let p = dir.path().join(name);
        std::fs::write(&p, b"\x89HDF\r\n\x1a\n\0\0\0binary").unwrap();
        assert_fails(
            &[
                "ik",
                "--frame",
                "mri",
                "--registration",
                p.to_str().unwrap(),
                "2",
                "19.9",
                "-31",
            ],
            2,
            &[
                name,
                "HDF5/MAT transforms are not read",
                "save the transform as .tfm",
            ],
        );
    }
    let tfm = dir.path().join("T.tfm");
    run_ok(&[
        "calibrate",
        "--observations",
        "assets/observations.csv",
        "--write-registration",
        tfm.to_str().unwrap(),
    ]);
    run_ok(&[
        "ik",
        "--frame",
        "mri",
        "--registration",
        tfm.to_str().unwrap(),
        "2",
        "19.9",
        "-31",
    ]);
}

#[test]
fn negative_and_fractional_counts_name_the_flag_and_the_range() {
    for bad in ["-5", "2.5", "many"] {
        assert_fails(
            &["run", "--targets", bad, "--no-record"],
            2,
            &["--targets", "a count is a whole number from 0 to 100000"],
        );
    }
    assert_fails(
        &["calibrate", "--trials", "-1"],
        2,
        &["--trials", "whole number from 1 to 10000000"],
    );
    assert_fails(
        &["reach", "--samples", "1e6"],
        2,
        &["--samples", "whole number"],
    );
    assert_fails(
        &["simulate", "--random", "-2"],
        2,
        &["--random", "whole number"],
    );
}

#[test]
fn three_numbers_after_target_say_to_join_them_with_commas() {
    assert_fails(
        &["simulate", "--target", "50", "0", "64"],
        2,
        &["--target", "joined with commas", "--target 50,0,64"],
    );
    assert_fails(
        &["simulate", "--joints", "0", "0", "130"],
        2,
        &["--joints 0,0,130"],
    );
    let out = run(&["simulate", "--target", "50", "0", "64", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["exit_code"], 2);
}

#[test]
fn a_study_file_given_as_a_scenario_and_the_reverse_are_named_as_such() {
    assert_fails(
        &["run", "--scenario", "assets/study.toml", "--no-record"],
        2,
        &["assets/study.toml", "a study file", "needle-twin sweep"],
    );
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("s");
    assert_fails(
        &[
            "sweep",
            "assets/scenario.toml",
            "--out",
            o.to_str().unwrap(),
        ],
        2,
        &["assets/scenario.toml", "a scenario", "--scenario"],
    );
    assert!(!o.exists());
}

#[test]
fn a_slicer_3_fcsv_without_a_coordinate_system_says_what_to_add() {
    let dir = tempfile::tempdir().unwrap();
    // Slicer 3's fiducial list: no CoordinateSystem line; the points RAS.
    let centre = mri_of([50.0, 0.0, 64.142]);
    let row = format!(
        "F-1,{},{},{},0,0,0,1,1,1,0,centre,,\n",
        centre[0], centre[1], centre[2]
    );
    let old = dir.path().join("old.fcsv");
    std::fs::write(&old, format!("# Fiducial List file\n{row}")).unwrap();
    assert_fails(
        &["simulate", "--targets-csv", old.to_str().unwrap()],
        2,
        &[
            "old.fcsv",
            "line 2",
            "# CoordinateSystem = RAS",
            "Slicer itself reads such files as RAS",
        ],
    );
    let new = dir.path().join("new.fcsv");
    std::fs::write(&new, format!("# CoordinateSystem = RAS\n{row}")).unwrap();
    let v: serde_json::Value = serde_json::from_slice(
        &run_ok(&["simulate", "--targets-csv", new.to_str().unwrap(), "--json"]).stdout,
    )
    .unwrap();
    assert_eq!(v["results"].as_array().unwrap().len(), 1);
}

/// Robot rows have no LPS or RAS: mirrored through the robot's axis they
/// are not taken for LPS (the mirrored reading is of MRI rows alone), and
/// `simulate` answers each as the planner does.
#[test]
fn robot_rows_mirrored_are_not_called_lps() {
    let dir = tempfile::tempdir().unwrap();
    let mirrored: Vec<[f64; 3]> = gland_targets_robot()
        .into_iter()
        .map(|p| [-p[0], -p[1], p[2]])
        .collect();
    let path = dir.path().join("mirrored.csv");
    std::fs::write(&path, csv(&mirrored, None)).unwrap();
    let out = common::run(&["simulate", "--targets-csv", path.to_str().unwrap()]);
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(!text.contains("LPS"), "{text}");
    assert_eq!(out.status.code(), Some(0), "{text}");
}
