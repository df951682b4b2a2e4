//! Inputs in the wrong unit are named as such: observations, targets and a
//! gland centre in metres exit 2 with "metres" in the message and write
//! nothing, while the same files in millimetres pass; a registration that
//! fails its own FRE check is written only with `--force`.

use crate::common::{self, root, run, run_ok};
use std::path::Path;

/// `file`'s CSV with the columns `cols` (0-based) divided by 1000.
fn divided(file: &Path, cols: &[usize], to: &Path) {
    let text = std::fs::read_to_string(file).unwrap();
    let mut out = String::new();
    for (i, line) in text.lines().enumerate() {
        if i == 0 || line.starts_with('#') {
            out += line;
        } else {
            let cells: Vec<String> = line
                .split(',')
                .enumerate()
                .map(|(k, c)| {
                    if cols.contains(&k) {
                        format!("{}", c.parse::<f64>().unwrap() / 1000.0)
                    } else {
                        c.to_string()
                    }
                })
                .collect();
            out += &cells.join(",");
        }
        out += "\n";
    }
    std::fs::write(to, out).unwrap();
}

fn assert_refused_as_metres(args: &[&str], file: &str, nothing_at: &Path) {
    let o = run(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(file) && err.contains("look like metres"),
        "{err}"
    );
    assert!(!nothing_at.exists(), "{} written", nothing_at.display());
}

#[test]
fn observations_in_metres_are_refused_as_metres_and_in_millimetres_pass() {
    let dir = tempfile::tempdir().unwrap();
    let obs = root().join("assets/observations.csv");
    let metres = dir.path().join("obs_m.csv");
    divided(&obs, &[5, 6, 7], &metres);
    let reg = dir.path().join("reg.json");
    assert_refused_as_metres(
        &[
            "calibrate",
            "--observations",
            metres.to_str().unwrap(),
            "--write-registration",
            reg.to_str().unwrap(),
        ],
        "obs_m.csv",
        &reg,
    );
    // The message gives the ratio: the markers 1/1000 as far apart as the geometry puts them.
    let err = String::from_utf8_lossy(
        &run(&["calibrate", "--observations", metres.to_str().unwrap()]).stderr,
    )
    .to_string();
    assert!(
        err.contains("1/1000 as far apart") || err.contains("1/999 as far apart"),
        "{err}"
    );
    run_ok(&[
        "calibrate",
        "--observations",
        obs.to_str().unwrap(),
        "--write-registration",
        reg.to_str().unwrap(),
    ]);
    assert!(reg.exists());
}

const TARGETS: &str = "label,x_mm,y_mm,z_mm,frame\napex,2.0,19.9,-31.0,mri\nleft,-6.5,22.25,-27.0,mri\nbase,4.0,14.0,-36.5,mri\n";

#[test]
fn targets_in_metres_are_refused_as_metres_for_run_and_simulate_and_in_millimetres_pass() {
    let dir = tempfile::tempdir().unwrap();
    let mm = dir.path().join("targets.csv");
    std::fs::write(&mm, TARGETS).unwrap();
    let metres = dir.path().join("targets_m.csv");
    divided(&mm, &[1, 2, 3], &metres);
    let scenario = |csv: &Path| {
        let path = dir.path().join(format!(
            "{}.toml",
            csv.file_stem().unwrap().to_string_lossy()
        ));
        common::write_scenario(
            &path,
            &[(
                "# csv_mri = \"targets.csv\"",
                &format!("csv_mri = {:?}", csv.to_str().unwrap()),
            )],
        );
        path
    };
    let out = dir.path().join("out");
    let s_m = scenario(&metres);
    assert_refused_as_metres(
        &[
            "--scenario",
            s_m.to_str().unwrap(),
            "run",
            "--no-record",
            "--out",
            out.to_str().unwrap(),
        ],
        "targets_m.csv",
        &out,
    );
    assert_refused_as_metres(
        &["simulate", "--targets-csv", metres.to_str().unwrap()],
        "targets_m.csv",
        &out,
    );
    let s_mm = scenario(&mm);
    let v: serde_json::Value = serde_json::from_slice(
        &run_ok(&[
            "--scenario",
            s_mm.to_str().unwrap(),
            "run",
            "--targets",
            "0",
            "--no-record",
            "--out",
            out.to_str().unwrap(),
            "--json",
        ])
        .stdout,
    )
    .unwrap();
    // The notes' five targets and the file's three, all three of its in the gland.
    assert_eq!(v["targets"], 8, "{v}");
    run_ok(&["simulate", "--targets-csv", mm.to_str().unwrap()]);
}

#[test]
fn a_gland_centre_in_metres_is_refused_as_metres_naming_its_field_and_line() {
    let dir = tempfile::tempdir().unwrap();
    // The default gland, given in the MRI frame (its centre is MRI
    // (0, 20, -30) mm to a few micrometres), then in metres.
    let in_mri = |centre: &str| {
        common::scenario_text(&[
            (
                "centre_mm = [50.0, 0.0, 64.142]",
                &format!("centre_mm = {centre}"),
            ),
            ("frame = \"robot\"", "frame = \"mri\""),
        ])
    };
    let metres = dir.path().join("metres.toml");
    std::fs::write(&metres, in_mri("[0.0, 0.020, -0.030]")).unwrap();
    let out = dir.path().join("out");
    let o = run(&[
        "--scenario",
        metres.to_str().unwrap(),
        "run",
        "--targets",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("metres.toml")
            && err.contains("field 'gland.centre_mm'")
            && err.contains("look like metres"),
        "{err}"
    );
    assert!(err.contains("line 20"), "the centre's line: {err}");
    assert!(!out.exists());
    // In millimetres it runs. (The gland sits 5 mm from the end effector in
    // the robot frame, 4.88 mm from these rounded MRI numbers: within the
    // 5 mm gap the few targets near it are refused, which is an answer.)
    let mm = dir.path().join("mm.toml");
    std::fs::write(&mm, in_mri("[0.0, 20.0, -30.0]")).unwrap();
    run_ok(&[
        "--scenario",
        mm.to_str().unwrap(),
        "run",
        "--targets",
        "3",
        "--no-record",
        "--out",
        out.to_str().unwrap(),
    ]);
    // And a radius in metres is out of its range, which says so.
    let radius = dir.path().join("radius.toml");
    common::write_scenario(&radius, &[("radius_mm = 30.0", "radius_mm = 0.03")]);
    common::assert_fails(
        &[
            "--scenario",
            radius.to_str().unwrap(),
            "ik",
            "50",
            "0",
            "64",
        ],
        2,
        &["gland.radius_mm", "metres"],
    );
}

#[test]
fn a_registration_that_fails_its_fre_check_is_written_only_with_force() {
    let dir = tempfile::tempdir().unwrap();
    // Pose 0 marker 2 moved 30 mm: FRE 8.1 mm against the 2.74 mm bound
    // (3 x 1 mm x sqrt(1 - 2/12), markers.noise_mm 1 mm, 12 observations).
    let text = std::fs::read_to_string(root().join("assets/observations.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut cells: Vec<String> = lines[2].split(',').map(str::to_string).collect();
    cells[5] = format!("{}", cells[5].parse::<f64>().unwrap() + 30.0);
    lines[2] = cells.join(",");
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let reg = dir.path().join("reg.json");
    let args = [
        "calibrate",
        "--observations",
        bad.to_str().unwrap(),
        "--write-registration",
        reg.to_str().unwrap(),
    ];
    let err = common::assert_fails(
        &args,
        2,
        &[
            "bad.csv",
            "exceeds 2.7386 mm",
            "no registration written",
            "--force",
        ],
    );
    assert!(!reg.exists(), "{err}");
    let forced = run_ok(&[&args[..], &["--force"]].concat());
    let said = String::from_utf8_lossy(&forced.stdout);
    assert!(
        said.contains("FAILS ITS CHECK") && said.contains("written with --force"),
        "{said}"
    );
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&reg).unwrap()).unwrap();
    assert!(
        written["failed_check"]
            .as_str()
            .unwrap()
            .contains("exceeds 2.7386 mm")
    );
    // Without a file to write, the same check is reported, exit 0.
    let told = run_ok(&["calibrate", "--observations", bad.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&told.stdout).contains("FAILS ITS CHECK"));
}
