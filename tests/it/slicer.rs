//! 3D Slicer's files: point lists (`.mrk.json`, `.fcsv`) as targets, ITK
//! transform files (`.tfm`) as registrations, and the landed tips written
//! back as a point list. An LPS file gives the same answers as its RAS twin.

use crate::common::{self, run_ok};

fn json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["--json"];
    all.extend_from_slice(args);
    serde_json::from_slice(&run_ok(&all).stdout).unwrap()
}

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
    // (derived by hand in src/slicer/itk.rs's unit test). A robot point p lands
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
    assert!(markups.ends_with("scenario-seed20231118.tips.mrk.json"));
    let points = needle_twin::slicer::read_points(&markups).unwrap();
    let mut csv = csv::Reader::from_path(summary["results_csv"].as_str().unwrap()).unwrap();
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
