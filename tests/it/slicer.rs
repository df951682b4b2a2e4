//! 3D Slicer's files: point lists (`.mrk.json`, `.fcsv`) as targets, ITK
//! transform files (`.tfm`) as registrations, and the landed tips written
//! back as a point list. An LPS file gives the same answers as its RAS twin.
use crate::common::json;

use crate::common::{self, run_ok};

/// MRI targets in the default gland (its centre is MRI (0, 20, -30) mm).
const TARGETS_RAS: [(&str, [f64; 3]); 3] = [
    ("apex", [2.0, 19.9, -31.0]),
    ("left", [-6.5, 22.25, -27.0]),
    ("base", [4.0, 14.0, -36.5]),
];

fn ras_csv(dir: &std::path::Path) -> std::path::PathBuf {
    let path = dir.join("targets.csv");
    let mut text = String::from("label,x_mm,y_mm,z_mm,frame\n");
    for (l, p) in TARGETS_RAS {
        text += &format!("{l},{},{},{},mri\n", p[0], p[1], p[2]);
    }
    std::fs::write(&path, text).unwrap();
    path
}

/// The same targets as Slicer saves them: LPS, x and y negated.
fn lps_markups(dir: &std::path::Path) -> std::path::PathBuf {
    let path = dir.join("targets.mrk.json");
    let points: Vec<String> = TARGETS_RAS
        .iter()
        .map(|(l, p)| {
            format!(
                r#"{{"id": "{l}", "label": "{l}", "position": [{}, {}, {}], "positionStatus": "defined"}}"#,
                -p[0], -p[1], p[2]
            )
        })
        .collect();
    std::fs::write(
        &path,
        format!(
            r#"{{"@schema": "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#",
"markups": [{{"type": "Fiducial", "coordinateSystem": "LPS", "coordinateUnits": "mm", "controlPoints": [{}]}}]}}"#,
            points.join(",\n")
        ),
    )
    .unwrap();
    path
}

fn lps_fcsv(dir: &std::path::Path) -> std::path::PathBuf {
    let path = dir.join("targets.fcsv");
    let mut text = String::from(
        "# Markups fiducial file version = 4.11\n# CoordinateSystem = LPS\n\
         # columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\n",
    );
    for (i, (l, p)) in TARGETS_RAS.iter().enumerate() {
        text += &format!(
            "vtkMRMLMarkupsFiducialNode_{i},{},{},{},0,0,0,1,1,1,0,{l},,\n",
            -p[0], -p[1], p[2]
        );
    }
    std::fs::write(&path, text).unwrap();
    path
}

/// The commanded joints and labels `simulate` plans for a targets file.
fn planned(file: &std::path::Path) -> Vec<(serde_json::Value, serde_json::Value)> {
    let v = json(&[
        "simulate",
        "--targets-csv",
        file.to_str().unwrap(),
        "--dt-ms",
        "2",
    ]);
    v["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r["commanded"].clone(), r["target_mm"].clone()))
        .collect()
}

#[test]
fn an_lps_point_list_plans_as_its_ras_twin_does() {
    let dir = tempfile::tempdir().unwrap();
    let ras = planned(&ras_csv(dir.path()));
    assert_eq!(ras.len(), 3);
    // Negating x and y is exact, so the plans are equal to the last bit.
    assert_eq!(planned(&lps_markups(dir.path())), ras, ".mrk.json");
    assert_eq!(planned(&lps_fcsv(dir.path())), ras, ".fcsv");
    // And through a CSV whose frame column says LPS.
    let lps_csv = dir.path().join("lps.csv");
    let mut text = String::from("label,x_mm,y_mm,z_mm,frame\n");
    for (l, p) in TARGETS_RAS {
        text += &format!("{l},{},{},{},LPS\n", -p[0], -p[1], p[2]);
    }
    std::fs::write(&lps_csv, text).unwrap();
    assert_eq!(planned(&lps_csv), ras, "frame LPS");
}

#[test]
fn a_point_list_without_a_coordinate_system_or_with_a_repeated_label_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.mrk.json");
    std::fs::write(&bad, r#"{"markups": [{"type": "Fiducial", "controlPoints": [{"label": "a", "position": [1, 2, 3]}]}]}"#).unwrap();
    common::assert_fails(
        &["simulate", "--targets-csv", bad.to_str().unwrap()],
        2,
        &[
            "bad.mrk.json",
            "markups[0]: no 'coordinateSystem' (LPS or RAS)",
        ],
    );
    std::fs::write(
        &bad,
        r#"{"markups": [{"type": "Fiducial", "coordinateSystem": "LPS", "controlPoints": [{"label": "a", "position": [1, 2, 3]}, {"label": "a", "position": [1, 2, 4]}]}]}"#,
    )
    .unwrap();
    common::assert_fails(
        &["simulate", "--targets-csv", bad.to_str().unwrap()],
        2,
        &["point 2 is labelled 'a', as point 1 is"],
    );
}

#[test]
fn a_registration_written_as_an_itk_transform_reads_back_as_the_json_one() {
    let dir = tempfile::tempdir().unwrap();
    let obs = common::root().join("assets/observations.csv");
    let (reg_json, reg_tfm) = (dir.path().join("r.json"), dir.path().join("r.tfm"));
    for out in [&reg_json, &reg_tfm] {
        run_ok(&[
            "calibrate",
            "--observations",
            obs.to_str().unwrap(),
            "--write-registration",
            out.to_str().unwrap(),
        ]);
    }
    let text = std::fs::read_to_string(&reg_tfm).unwrap();
    assert!(text.starts_with("#Insight Transform File V1.0\n"), "{text}");
    let ik = |reg: &std::path::Path| {
        json(&[
            "ik",
            "--frame",
            "MRI",
            "--registration",
            reg.to_str().unwrap(),
            "--",
            "2",
            "19.9",
            "-31",
        ])
    };
    let (a, b) = (ik(&reg_json), ik(&reg_tfm));
    for k in 0..3 {
        let (x, y) = (
            a["target_robot_mm"][k].as_f64().unwrap(),
            b["target_robot_mm"][k].as_f64().unwrap(),
        );
        common::assert_close("target through the .tfm", y, x, 1e-9);
    }
    assert!(
        b["registration"]
            .as_str()
            .unwrap()
            .ends_with("r.tfm (given)"),
        "{}",
        b["registration"]
    );
}

#[test]
fn a_slicer_transform_by_hand_places_the_robot_where_its_matrix_says() {
    // The robot node 10, 20, 30 mm from the scanner's origin, turned 90
    // degrees about S; Slicer saves its transform from the parent in LPS
    // (derived by hand in crates/formats/src/slicer/itk.rs's unit test). A robot point p lands
    // at R p + t in the scanner, so the MRI point (10, 20, 30) + R (5, 0, 0)
    // = (10, 25, 30) is the robot point (5, 0, 0).
    let dir = tempfile::tempdir().unwrap();
    let tfm = dir.path().join("robot.tfm");
    std::fs::write(
        &tfm,
        "#Insight Transform File V1.0\n#Transform 0\nTransform: AffineTransform_double_3_3\n\
         Parameters: 0 1 0 -1 0 0 0 0 1 20 -10 -30\nFixedParameters: 0 0 0\n",
    )
    .unwrap();
    let v = json(&[
        "ik",
        "--frame",
        "mri",
        "--registration",
        tfm.to_str().unwrap(),
        "--",
        "10",
        "25",
        "30",
    ]);
    common::assert_point_mm(
        "robot point",
        [0, 1, 2].map(|k| v["target_robot_mm"][k].as_f64().unwrap()),
        [5.0, 0.0, 0.0],
        1e-12,
    );
}

#[test]
fn run_writes_the_landed_tips_as_a_point_list_slicer_reads() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let summary = json(&[
        "run",
        "--targets",
        "3",
        "--no-record",
        "--markups",
        "--out",
        out.to_str().unwrap(),
    ]);
    let markups = std::path::PathBuf::from(summary["markups"].as_str().unwrap());
    let csv_path = summary["results_csv"].as_str().unwrap();
    assert_eq!(
        markups.display().to_string(),
        csv_path.replace(".csv", ".tips.mrk.json"),
        "the tips beside the CSV, of its run"
    );
    let points = needle_twin::slicer::read_points(&markups).unwrap();
    let mut csv = crate::common::csv_reader(summary["results_csv"].as_str().unwrap());
    let rows: Vec<needle_twin::report::TargetRow> = csv.deserialize().map(Result::unwrap).collect();
    let landed: Vec<_> = rows.iter().filter(|r| r.tip_mri_x_mm.is_some()).collect();
    assert_eq!(points.len(), landed.len());
    assert!(points.len() >= 3);
    for (p, r) in points.iter().zip(landed) {
        assert_eq!(p.label, r.label);
        // Written in LPS and read back into RAS: the same numbers exactly.
        assert_eq!(
            p.ras_mm,
            [
                r.tip_mri_x_mm.unwrap(),
                r.tip_mri_y_mm.unwrap(),
                r.tip_mri_z_mm.unwrap()
            ]
        );
    }
}

/// The example observations, a point list per pose as Slicer saves them:
/// LPS, even poses as `.mrk.json` and odd ones as `.fcsv`, the markers
/// labelled `M1`..`M4`, listed in reverse so that order cannot matter, and
/// a poses CSV naming them (`poses/` from the CSV's folder).
fn observations_as_point_lists(dir: &std::path::Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(common::root().join("assets/observations.csv")).unwrap();
    // Each pose's joints (as the CSV writes them) and labelled points.
    type Pose = (String, Vec<(String, [f64; 3])>);
    let mut poses: std::collections::BTreeMap<u64, Pose> = Default::default();
    for line in text.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let p: Vec<f64> = c[5..8].iter().map(|v| v.parse().unwrap()).collect();
        let entry = poses
            .entry(c[0].parse().unwrap())
            .or_insert_with(|| (c[1..4].join(","), Vec::new()));
        entry.1.push((format!("M{}", c[4]), [-p[0], -p[1], p[2]]));
    }
    std::fs::create_dir_all(dir.join("poses")).unwrap();
    let mut csv = String::from("pose,translation_mm,rotation_deg,insertion_mm,markups\n");
    for (pose, (joints, points)) in &poses {
        let name = if pose % 2 == 0 {
            let cps: Vec<String> = points
                .iter()
                .rev()
                .map(|(l, p)| {
                    format!(
                        r#"{{"label": "{l}", "position": [{}, {}, {}]}}"#,
                        p[0], p[1], p[2]
                    )
                })
                .collect();
            let name = format!("poses/pose{pose}.mrk.json");
            std::fs::write(
                dir.join(&name),
                format!(
                    r#"{{"markups": [{{"type": "Fiducial", "coordinateSystem": "LPS", "controlPoints": [{}]}}]}}"#,
                    cps.join(",")
                ),
            )
            .unwrap();
            name
        } else {
            let mut f = String::from(
                "# CoordinateSystem = LPS\n# columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\n",
            );
            for (i, (l, p)) in points.iter().rev().enumerate() {
                f += &format!("{i},{},{},{},0,0,0,1,1,1,0,{l},,\n", p[0], p[1], p[2]);
            }
            let name = format!("poses/pose{pose}.fcsv");
            std::fs::write(dir.join(&name), f).unwrap();
            name
        };
        csv += &format!("{pose},{joints},{name}\n");
    }
    let path = dir.join("poses.csv");
    std::fs::write(&path, csv).unwrap();
    path
}

#[test]
fn observations_from_a_point_list_per_pose_register_as_the_marker_rows_do() {
    let dir = tempfile::tempdir().unwrap();
    let poses = observations_as_point_lists(dir.path());
    let rows = json(&["calibrate", "--observations", "assets/observations.csv"]);
    let lists = json(&["calibrate", "--observations", poses.to_str().unwrap()]);
    assert_eq!(
        (lists["observations"].as_u64(), lists["poses"].as_u64()),
        (Some(12), Some(3))
    );
    let m = |v: &serde_json::Value| -> Vec<f64> {
        v["mri_from_robot_mm"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
            .collect()
    };
    for (a, b) in m(&rows).iter().zip(m(&lists)) {
        assert!((a - b).abs() < 1e-9, "{a} against {b}");
    }
    let fre = |v: &serde_json::Value| v["fre_mm"].as_f64().unwrap();
    assert!((fre(&rows) - fre(&lists)).abs() < 1e-9);
    assert!(
        (fre(&rows) - 0.258374).abs() < 1e-6,
        "the example's FRE, as docs/commands.md shows it"
    );

    // A point that names no marker is refused with its file and label.
    let list = dir.path().join("poses/pose0.mrk.json");
    let text = std::fs::read_to_string(&list)
        .unwrap()
        .replacen("\"M4\"", "\"tip\"", 1);
    std::fs::write(&list, text).unwrap();
    common::assert_fails(
        &["calibrate", "--observations", poses.to_str().unwrap()],
        2,
        &[
            "poses.csv",
            "line 2, column markups",
            "pose0.mrk.json",
            "labelled 'tip', not a marker 1..4",
        ],
    );
}
